"""The sphere's own image in the mirror: the self-image correction of the ``sky`` effect.

The ``sky`` effect gives every sphere point of ``mirror_sphere`` radiance 1 from its whole
hemisphere. A point x whose normal faces the mirror (n_z < 0; the image sphere is out of sight of
the tangent plane exactly when n_z ≥ 0, since max over the image of n·(p − x) = −2 n_z) also sees
the image of the sphere — the unit sphere centred at C' = (0, 0, −1) — in the mirror, whose
radiance is the sphere's own, not the sky's. The correction replaces the sky by it there:

    ΔL_j(x, ωv) = ∫_{Ω_self(x)} F_j0(ωi → ωv) cos θi (L_img(ωi) − 1) dωi

Ω_self(x) is the cone from x towards the image sphere (axis unit(C' − x), half-angle
arcsin(1 / |x − C'|)) cut by the local horizon n·ωi > 0. The cut is the real sphere's blocking: a
cone direction below the horizon goes into the sphere. Every cone direction crosses z = 0 before
it reaches the image (the image lies in z ≤ 0, x in z ≥ 0), and a direction above the horizon
never meets the convex real sphere on its way down, so nothing else is blocked. The unfolded hit
y' = x + t ωi on the image sphere is the mirror image of the real point y that is seen; the light
leaves y towards the mirror along d = (−ωx, −ωy, ωz) at the view angle θh = arccos(−ωi·n'(y')).

L_img is the radiance of y along d. The perfect mirror reflects S0 with reflectance 1. The
first-order solution takes L_img = r_0(θh) (the uncorrected sky-only radiance, the same θ table);
the full solution adds the correction at y itself, which is the same integral one bounce further:
the series converges as (albedo × projected cone fraction)^k. It is iterated on a *field table*
ΔL(γ, θ, φ) of S0 over the lower hemisphere of the sphere — γ the polar angle of the point from
the bottom (γ ≤ 90°: n_z ≤ 0; the field is 0 above; nodes uniform in sqrt γ), θ, φ the direction's local zenith and its
azimuth from the downward meridian (φ ∈ [0, π] by the scene's mirror symmetry about the point's
meridian plane) — trilinearly interpolated, until no node changes by more than ``ITERATION_TOL``
(below the display accuracy). The pixels then use the exact per-pixel cone quadrature with
L_img = r_0(θh) + ΔL_field(y, d).

Quadrature (a fixed product rule, :data:`CONE_RULES`): Gauss–Legendre in u = cos β (β the polar
angle about the cone axis, u ∈ [cos α, 1]) × Gauss–Legendre in the azimuth ψ about the axis over
the arc above the local horizon, |ψ| ≤ ψmax(u) (found in closed form: n·ωi = u a·n +
sin β |n_⊥| cos ψ), so the integrand vanishes at the arc's ends instead of being clipped.

Polarization — what is and is not included. The image light is taken as *unpolarized*: L_img is
S0 only, so ΔL_j uses the first column F_j0 of the Mueller BRDF (in the local basis
s = unit(n × v), the sky term's; the model's scattered s axis is exactly that wherever θv > 0),
and the field table is S0. Reflected sky light is partially polarized, so the terms
Σ_{k≥1} F_0k L_img,k (second order in the material's diattenuation × the image's DoLP) are left
out, in S0 as in S1–S3. ``info["polarization"]`` and ``scene.json`` say so.

A fixed rule cannot resolve a glossy lobe at grazing views (F00 ~ 1/cos θv on a narrow peak):
there its sum over the cone may exceed the albedo r_0(θv) that bounds it; such rows are scaled to
that bound (counted in ``info``), which keeps the iteration a contraction.

Accuracy is measured on every render and recorded in ``info`` (:func:`self_image`): the cone rule
against a rule of twice the nodes in each direction on a subsample of pixels, and the field
table's error (its interpolated value at the pixels' own coordinates against their exact
quadrature), with the estimate of what it propagates to the pixels.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.interpolate import CubicSpline

from .geometry import incidence_angles

__all__ = ["CONE_RULES", "FIELD_GRID", "ITERATION_TOL", "MAX_ITERATIONS", "ImageCone",
           "image_cone", "cone_max_theta", "self_image"]

#: (polar, azimuth) Gauss–Legendre nodes of the cone rule: ``pixel`` for the image pixels,
#: ``field`` for the nodes of the field table (it only enters one bounce later)
CONE_RULES = {"pixel": (12, 24), "field": (8, 12)}
#: nodes of the field table in γ ∈ [0, 90°], θ ∈ [0, 90°], φ ∈ [0, 180°]
FIELD_GRID = (33, 10, 9)
#: the iteration stops when the remaining change of every field node, estimated from the last
#: change δ_k and the contraction q = δ_k / δ_(k−1) as δ_k q / (1 − q), is below this (S0; display
#: accuracy)
ITERATION_TOL = 1e-4
MAX_ITERATIONS = 200
#: the iteration stops as diverging after this many steps in a row whose change did not shrink
DIVERGED_AFTER = 5
#: pixels of the accuracy check of the cone rule (a deterministic subsample)
CHECK_PIXELS = 48
_IMAGE_CENTRE = np.array([0.0, 0.0, -1.0])
_TINY = 1e-12
_CHUNK = 32768      # BRDF evaluations per call (a fixed shape: jit compiles once)
#: memory for the pixel rule's weights of the wavelengths evaluated together (those of one pass
#: share an interpolated material's reference evaluations): the main job's 3 λ at 128 px take
#: 87 MB; a 512-px scene takes ~460 MB per λ and then runs one λ at a time
WEIGHT_BYTES = 256 * 2**20


def _dot(a, b):
    return np.sum(a * b, axis=-1)


@dataclass
class ImageCone:
    """Quadrature of Ω_self at m samples (those with a non-empty cone), q nodes each.

    Attributes
    ----------
    sel : (m,) int
        Indices of the samples (into the points given to :func:`image_cone`).
    omega : (m, q, 3)
        Unit directions ωi from x towards the image.
    cos_i : (m, q)
        n·ωi ≥ 0.
    weight : (m, q)
        Solid-angle weights (sr); Σ weight cos_i is the projected solid angle of the cone.
    theta_h : (m, q)
        View angle at the point y seen in the mirror, of the light leaving it towards the mirror.
    hit_normal, hit_dir : (m, q, 3)
        Normal of y (real sphere) and the direction d in which the light leaves it.
    """

    sel: np.ndarray
    omega: np.ndarray
    cos_i: np.ndarray
    weight: np.ndarray
    theta_h: np.ndarray
    hit_normal: np.ndarray
    hit_dir: np.ndarray


def image_cone(points, normals, rule) -> ImageCone:
    """The product rule ``rule = (n_polar, n_azimuth)`` over Ω_self at each point (module
    docstring). Samples with n_z ≥ 0 see no image and are left out."""
    sel = np.flatnonzero(normals[:, 2] < 0.0)
    x, n = points[sel], normals[sel]
    a = _IMAGE_CENTRE - x
    dist = np.linalg.norm(a, axis=-1)
    a = a / dist[:, None]
    cos_alpha = np.sqrt(np.maximum(1.0 - 1.0 / dist ** 2, 0.0))
    tu, wu = np.polynomial.legendre.leggauss(rule[0])
    tp, wp = np.polynomial.legendre.leggauss(rule[1])
    half = 0.5 * (1.0 - cos_alpha)[:, None]
    u = cos_alpha[:, None] + half * (tu + 1.0)                          # (m, nu)
    sb = np.sqrt(np.maximum(1.0 - u * u, 0.0))
    an = _dot(a, n)
    perp = n - an[:, None] * a
    nt = np.linalg.norm(perp, axis=-1)
    other = np.where(np.abs(a[:, :1]) < 0.9, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    e1 = np.where(nt[:, None] > _TINY, perp / np.maximum(nt, _TINY)[:, None], np.cross(a, other))
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(a, e1)
    # n·ω = u (a·n) + sin β |n⊥| cos ψ > 0  ⇔  cos ψ > −u (a·n) / (sin β |n⊥|)
    den = sb * nt[:, None]
    c = np.where(den > _TINY, -u * an[:, None] / np.where(den > _TINY, den, 1.0),
                 np.where(u * an[:, None] > 0, -1.0, 1.0))
    psi_max = np.arccos(np.clip(c, -1.0, 1.0))                          # (m, nu)
    psi = psi_max[:, :, None] * tp                                      # (m, nu, np)
    w = (half * wu)[:, :, None] * (psi_max[:, :, None] * wp)
    cp, sp = np.cos(psi), np.sin(psi)
    omega = (u[:, :, None, None] * a[:, None, None, :]
             + sb[:, :, None, None] * (cp[..., None] * e1[:, None, None, :]
                                       + sp[..., None] * e2[:, None, None, :]))
    m, q = sel.size, rule[0] * rule[1]
    omega = omega.reshape(m, q, 3)
    w = w.reshape(m, q)
    cos_i = np.clip(_dot(omega, n[:, None, :]), 0.0, 1.0)
    oc = (x - _IMAGE_CENTRE)[:, None, :]
    b = _dot(omega, oc)
    disc = np.maximum(b * b - (dist ** 2 - 1.0)[:, None], 0.0)
    t = -b - np.sqrt(disc)
    n_img = x[:, None, :] + t[..., None] * omega - _IMAGE_CENTRE        # normal at y' (image)
    theta_h = np.arccos(np.clip(-_dot(omega, n_img), 0.0, 1.0))
    flip = np.array([1.0, 1.0, -1.0])
    return ImageCone(sel, omega, cos_i, w, theta_h, n_img * flip, -omega * flip)


def cone_max_theta(points, normals) -> float:
    """Largest θh that any rule of :func:`self_image` meets at these samples or at the field
    nodes (the θ table must reach it; the spline must not extrapolate).

    θh depends on a direction only through its angle β from the cone axis: by the sine rule in
    the triangle x, C', y' (radius 1), sin θh = |x − C'| sin β. The largest β of a rule is its
    outermost Gauss–Legendre polar node."""
    fx, fn, _ = _field_nodes(FIELD_GRID, 0.5 * np.pi)        # the points do not depend on θ
    top = 0.0
    for (pts, nrm), rule in (((points, normals), CONE_RULES["pixel"]),
                             ((points, normals), tuple(2 * r for r in CONE_RULES["pixel"])),
                             ((fx, fn), CONE_RULES["field"])):
        facing = nrm[:, 2] < 0.0
        if not facing.any():
            continue
        dist = np.linalg.norm(pts[facing] - _IMAGE_CENTRE, axis=-1)
        cos_alpha = np.sqrt(np.maximum(1.0 - 1.0 / dist ** 2, 0.0))
        u = cos_alpha + 0.5 * (1.0 - cos_alpha) * (np.polynomial.legendre.leggauss(rule[0])[0][0] + 1)
        sin_h = np.clip(dist * np.sqrt(np.maximum(1.0 - u * u, 0.0)), 0.0, 1.0)
        top = max(top, float(np.max(np.arcsin(sin_h))))
    return top


# ------------------------------------------------------------------------------- the field table
def field_coordinates(normal, d):
    """(γ, θ, φ) of light leaving a sphere point with ``normal`` along ``d`` (module docstring):
    γ = arccos(−n_z), θ = arccos(n·d), φ the azimuth of d from the downward meridian
    unit(−z + n_z n) in [0, π] (at the bottom pole, where that is undefined, the field does not
    depend on φ)."""
    nz = normal[..., 2]
    gamma = np.arccos(np.clip(-nz, -1.0, 1.0))
    cos_t = np.clip(_dot(normal, d), -1.0, 1.0)
    ref = nz[..., None] * normal
    ref[..., 2] -= 1.0
    ref_norm = np.linalg.norm(ref, axis=-1)
    dt = d - cos_t[..., None] * normal
    dt_norm = np.linalg.norm(dt, axis=-1)
    ok = (ref_norm > _TINY) & (dt_norm > _TINY)
    cos_p = np.where(ok, _dot(ref, dt) / np.where(ok, ref_norm * dt_norm, 1.0), 1.0)
    return gamma, np.arccos(np.clip(cos_t, 0.0, 1.0)), np.arccos(np.clip(cos_p, -1.0, 1.0))


def _field_axes(grid, theta_top):
    """Uniform axes in (σ, θ, φ), σ = sqrt(γ / 90°): the nodes crowd towards the contact point
    with the mirror, where the field falls steeply (the contact point sees nothing but itself).
    θ ends at ``theta_top``, the θ table's end (< 90°: the largest view angle of a pixel or of a
    cone node's hit), so that no node sits at the grazing 90° where G = 1 models diverge."""
    return (np.linspace(0.0, 1.0, grid[0]), np.linspace(0.0, theta_top, grid[1]),
            np.linspace(0.0, np.pi, grid[2]))


def _sigma(gamma):
    return np.sqrt(np.maximum(gamma, 0.0) / (0.5 * np.pi))


def _field_nodes(grid, theta_top):
    """Points, normals and view directions of the field nodes (azimuth 0 around z: the field
    is the same at every azimuth)."""
    g, t, p = np.meshgrid(*_field_axes(grid, theta_top), indexing="ij")
    g, t, p = 0.5 * np.pi * g.ravel() ** 2, t.ravel(), p.ravel()
    n = np.stack([np.sin(g), np.zeros_like(g), -np.cos(g)], -1)
    ref = np.stack([-np.cos(g), np.zeros_like(g), -np.sin(g)], -1)      # unit(−z + n_z n)
    side = np.cross(n, ref)
    v = (np.cos(t)[:, None] * n + np.sin(t)[:, None] * (np.cos(p)[:, None] * ref
                                                         + np.sin(p)[:, None] * side))
    return n + np.array([0.0, 0.0, 1.0]), n, v


def _trilinear(grid, theta_top, coords):
    """Corner indices and weights ``(..., 8)`` of trilinear interpolation on the field grid;
    zero weights above the equator (γ > 90°), where the field is 0."""
    axes = _field_axes(grid, theta_top)
    idx, frac = [], []
    for ax, c in zip(axes, (_sigma(coords[0]),) + tuple(coords[1:]), strict=True):
        h = ax[1] - ax[0]
        f = np.clip((c - ax[0]) / h, 0.0, ax.size - 1.0)
        i = np.minimum(np.floor(f).astype(np.int64), ax.size - 2)
        idx.append(i)
        frac.append(f - i)
    flat, weight = [], []
    for corner in range(8):
        bits = [(corner >> k) & 1 for k in range(3)]
        flat.append(np.ravel_multi_index(tuple(i + b for i, b in zip(idx, bits, strict=True)), grid))
        weight.append(np.prod([fr if b else 1.0 - fr for fr, b in zip(frac, bits, strict=True)],
                              axis=0))
    w = np.stack(weight, -1) * (coords[0] <= 0.5 * np.pi + 1e-12)[..., None]
    return np.stack(flat, -1), w


# ------------------------------------------------------------------------------- the integrals
@dataclass
class _ConeAngles:
    """The wavelength-independent part of :func:`_brdf_weights` for one cone (computed once per
    render, not once per wavelength): the model's angles at every node, flat, the solid-angle
    weights times cos θi, and the rotation angle 2η of S1/S2 into the local basis."""

    cone: ImageCone
    flat: tuple
    cos_weight: np.ndarray
    c2: np.ndarray
    s2: np.ndarray


def _cone_angles(cone, normals, views, theta_v) -> _ConeAngles:
    m, q = cone.cos_i.shape
    n = np.broadcast_to(normals[cone.sel][:, None, :], (m, q, 3))
    v = np.broadcast_to(views[cone.sel][:, None, :], (m, q, 3))
    theta_i, phi, s_out = incidence_angles(n, v, cone.omega)
    tr = np.broadcast_to(theta_v[cone.sel][:, None], (m, q))
    s_loc = np.cross(n, v)
    norm = np.linalg.norm(s_loc, axis=-1)
    s_loc = np.where(norm[..., None] > _TINY, s_loc / np.maximum(norm, _TINY)[..., None], s_out)
    eta = np.arctan2(_dot(s_out, np.cross(v, s_loc)), _dot(s_out, s_loc))
    return _ConeAngles(cone, tuple(a.reshape(-1) for a in (theta_i, tr, phi)),
                       cone.cos_i * cone.weight, np.cos(2 * eta), np.sin(2 * eta))


def _brdf_weights(material, angles: _ConeAngles, ks, wavelengths, s0_only, counts):
    """F_j0(ωi → v) cos θi dωi ``(n_λ, m, q, n_c)`` at the cone nodes, for the scene wavelengths
    ``wavelengths`` (their indices ``ks``; one call per chunk serves them all), S1/S2 in the local
    basis unit(n × v) (rotated from the model's s axis where θv → 0, elsewhere it is the same)."""
    m, q = angles.cos_weight.shape
    nc, nl = 1 if s0_only else 4, len(ks)
    col = np.empty((nl, m * q, nc))
    for lo in range(0, m * q, _CHUNK):
        part = [a[lo:lo + _CHUNK] for a in angles.flat]
        size = part[0].size
        pad = [np.pad(a, (0, _CHUNK - size), mode="edge") for a in part]
        got = material.first_columns(*pad, ks, wavelengths, s0_only, {"brdf_evaluations": 0})
        col[:, lo:lo + size] = got[:, :size]
        counts["brdf_evaluations"] += size * nl
    col = col.reshape(nl, m, q, nc) * angles.cos_weight[..., None]
    if not s0_only:
        c2, s2 = angles.c2, angles.s2
        s1_, s2_ = col[..., 1].copy(), col[..., 2].copy()
        col[..., 1], col[..., 2] = c2 * s1_ - s2 * s2_, s2 * s1_ + c2 * s2_
    return col


def _albedo_bound(w, albedo):
    """``w`` ``(m, q, n_c)`` scaled where its S0 sum over the cone exceeds ``albedo`` (m,) = r_0(θv),
    the integral over the whole hemisphere, which bounds the cone's part (F00 ≥ 0). A fixed rule
    overshoots it at grazing views of a glossy lobe (F00 ~ 1/cos θv over a narrow peak); scaled,
    every row sums to ≤ the albedo and the iteration contracts. Returns (w, rows scaled)."""
    total = w[..., 0].sum(-1)
    over = total > albedo
    scale = np.where(over, albedo / np.where(over, total, 1.0), 1.0)
    return w * scale[:, None, None], int(over.sum())


@dataclass
class _Field:
    """The converged S0 field table of one wavelength and how it got there."""

    values: np.ndarray
    iterations: int
    remaining: float
    first_order_max: float
    converged: bool
    scaled: int


@dataclass
class _FieldSetup:
    """The field table's wavelength-independent part: its nodes' cone angles and view angles,
    and the sparse structure of one step (each cone node's hit, 8 trilinear corners)."""

    angles: _ConeAngles
    theta_v: np.ndarray
    rows: np.ndarray
    idx: np.ndarray
    iw: np.ndarray
    size: int


def _field_setup(grid, theta_top) -> _FieldSetup:
    x, n, v = _field_nodes(grid, theta_top)
    cone = image_cone(x, n, CONE_RULES["field"])
    theta_v = np.arccos(np.clip(_dot(n, v), 0.0, 1.0))
    idx, iw = _trilinear(grid, theta_top, field_coordinates(cone.hit_normal, cone.hit_dir))
    rows = np.broadcast_to(cone.sel[:, None, None], idx.shape)
    return _FieldSetup(_cone_angles(cone, n, v, theta_v), theta_v, rows.ravel(), idx.ravel(), iw,
                       int(np.prod(grid)))


def _solve_field(weights, r0, setup: _FieldSetup):
    """Iterate ΔL_field = Σ W (r_0(θh) + ΔL_field(hit) − 1) from ΔL = 0 (module docstring);
    ``weights`` (m, q, 1) are the field rule's :func:`_brdf_weights` at one wavelength."""
    cone = setup.angles.cone
    w, scaled = _albedo_bound(weights, r0(setup.theta_v[cone.sel]))
    w = w[..., 0]
    base = r0(cone.theta_h) - 1.0
    # one step is affine in the field: new = c + M field, with
    # c[sel_i] = Σ_q w_iq base_iq and M[sel_i, idx_iqc] = Σ w_iq iw_iqc (a sparse matrix built
    # once per wavelength; its product replaces a gather of every node's 8 corners per step)
    c = np.zeros(setup.size)
    c[cone.sel] = np.sum(w * base, axis=-1)
    step = sparse.csr_matrix(((w[..., None] * setup.iw).ravel(), (setup.rows, setup.idx)),
                             shape=(setup.size, setup.size))
    field = np.zeros(setup.size)
    first, change, remaining, it, growing = 0.0, np.inf, np.inf, 0, 0
    while remaining > ITERATION_TOL and it < MAX_ITERATIONS and growing < DIVERGED_AFTER:
        new = c + step @ field
        prev, change = change, float(np.max(np.abs(new - field)))
        field, it = new, it + 1
        q = change / prev if 0.0 < prev < np.inf else 1.0          # no estimate after one step
        remaining = change * q / (1.0 - q) if q < 1.0 else np.inf
        growing = growing + 1 if it > 2 and q >= 1.0 else 0
        if it == 1:
            first = float(np.max(np.abs(field)))
        if change == 0.0:
            remaining = 0.0
    return _Field(field, it, remaining, first, remaining <= ITERATION_TOL, scaled)


def _r0_spline(ctx, k):
    theta, r, _ = ctx.table()
    return CubicSpline(theta, r[:, k, 0])


def self_image(ctx):
    """The correction ``(n_λ, n_c, n)`` at every sphere sample of ``ctx`` and its record.

    ``info`` holds:

    * ``included`` (True) and ``polarization`` (what is left out);
    * ``cone_rule_pixel``, ``cone_rule_field``, ``field_grid``, ``iteration_tol``;
    * ``iterations`` and ``remaining_change`` (the estimated change still to come) per
      wavelength, ``converged`` (False where MAX_ITERATIONS ran out or the change grew
      DIVERGED_AFTER times in a row: a material reflecting more than it receives, such as an
      unshadowed facet metal, makes the series diverge; the image is then the last iterate);
    * ``first_order_max`` (largest |ΔS0| of the field table after its first, first-order pass)
      and ``max_abs`` (largest |ΔS0| on the pixels, all orders);
    * ``cone_quadrature_error``: max |first-order ΔS0| difference to a rule of twice the nodes
      in each direction, on ≤ CHECK_PIXELS pixels;
    * ``field_error``: max |ΔL_field − exact quadrature| at the pixels' own coordinates, and
      ``field_error_estimate``: its effect on the pixels, that error × the largest Σ F00 cos dω
      over a cone. An estimate, not a bound: the hits also sample the field nearer the contact
      point, where it is less accurate; against a Lambertian brute force it holds at ρ = 0.7 and
      is exceeded ~2× at ρ = 0.95;
    * ``scaled_pixels``, ``scaled_field_nodes``: rows whose rule sum exceeded the albedo bound
      and were scaled to it (:func:`_albedo_bound`; summed over wavelengths) — where they are
      many, the rule does not resolve the material's lobe at grazing views;
    * ``brdf_evaluations`` (this correction's part of the render's count) and ``seconds``.
    """
    t0 = time.perf_counter()
    geom, spec = ctx.geom, ctx.spec
    s0_only = not spec.stokes
    nl, nc = spec.wavelengths.size, ctx.ncomp
    out = np.zeros((nl, nc, geom.n_samples))
    points = geom.normal + np.array([0.0, 0.0, 1.0])
    cone = image_cone(points, geom.normal, CONE_RULES["pixel"])
    check = cone.sel[np.linspace(0, cone.sel.size - 1, min(CHECK_PIXELS, cone.sel.size)).astype(int)] \
        if cone.sel.size else cone.sel
    fine = image_cone(points[check], geom.normal[check],
                      tuple(2 * r for r in CONE_RULES["pixel"]))
    top = float(ctx.table()[0][-1])
    if cone.sel.size:      # the wavelength-independent geometry, once
        pixel_angles = _cone_angles(cone, geom.normal, geom.view, geom.theta_v)
        pos = np.searchsorted(cone.sel, check)
        sub = ImageCone(np.arange(check.size), cone.omega[pos], cone.cos_i[pos], cone.weight[pos],
                        cone.theta_h[pos], cone.hit_normal[pos], cone.hit_dir[pos])
        check_args = (geom.normal[check], geom.view[check], geom.theta_v[check])
        check_angles = (_cone_angles(sub, *check_args), _cone_angles(fine, *check_args))
        setup = _field_setup(FIELD_GRID, top)
    hit_idx, hit_w = _trilinear(FIELD_GRID, top, field_coordinates(cone.hit_normal, cone.hit_dir))
    own_idx, own_w = _trilinear(FIELD_GRID, top, field_coordinates(geom.normal[cone.sel],
                                                              geom.view[cone.sel]))
    evaluations_before = ctx.counts["brdf_evaluations"]
    info = {"included": True,
            "polarization": ("image light treated as unpolarized: S0 of the image only, through "
                             "the first column F_j0; the image's own polarization (F_0k L_k, "
                             "k >= 1) is left out" if not s0_only else
                             "S0 render: F00 times the image's S0; the image's polarization "
                             "(F_0k L_k, k >= 1) is left out"),
            "cone_rule_pixel": list(CONE_RULES["pixel"]), "cone_rule_field": list(CONE_RULES["field"]),
            "field_grid": list(FIELD_GRID), "iteration_tol": ITERATION_TOL,
            "samples_with_image": int(cone.sel.size), "converged": True,
            "scaled_pixels": 0, "scaled_field_nodes": 0, "iterations": [], "remaining_change": [],
            "first_order_max": 0.0, "max_abs": 0.0, "cone_quadrature_error": 0.0,
            "field_error": 0.0, "field_error_estimate": 0.0}
    lams = spec.wavelengths
    if cone.sel.size:      # every wavelength's weights from one pass over each rule's nodes
        every = range(nl)
        w_field = _brdf_weights(ctx.material, setup.angles, every, lams, True, ctx.counts)
        w_check = [_brdf_weights(ctx.material, a, every, lams, True, ctx.counts)[..., 0]
                   for a in check_angles]
        # the pixel weights of as many wavelengths as fit in WEIGHT_BYTES at a time
        group = max(1, WEIGHT_BYTES // (8 * pixel_angles.cos_weight.size * nc))
    for k in range(nl):
        if not cone.sel.size:
            info["iterations"].append(0)
            info["remaining_change"].append(0.0)
            continue
        if k % group == 0:
            ks = range(k, min(k + group, nl))
            w_pixel = _brdf_weights(ctx.material, pixel_angles, ks, lams[k:k + group], s0_only,
                                    ctx.counts)
        r0 = _r0_spline(ctx, k)
        field = _solve_field(w_field[k], r0, setup)
        w, scaled = _albedo_bound(w_pixel[k % group], r0(geom.theta_v[cone.sel]))
        info["scaled_pixels"] += scaled
        info["scaled_field_nodes"] += field.scaled
        img = r0(cone.theta_h) - 1.0 + np.sum(hit_w * field.values[hit_idx], axis=-1)
        delta = np.einsum("mqc,mq->cm", w, img)
        out[k][:, cone.sel] = delta
        own = np.sum(own_w * field.values[own_idx], axis=-1)
        info["iterations"].append(field.iterations)
        info["remaining_change"].append(field.remaining)
        info["converged"] = info["converged"] and field.converged
        info["first_order_max"] = max(info["first_order_max"], field.first_order_max)
        info["max_abs"] = max(info["max_abs"], float(np.max(np.abs(delta[0]))))
        info["field_error"] = max(info["field_error"], float(np.max(np.abs(own - delta[0]))))
        info["field_error_estimate"] = max(info["field_error_estimate"], info["field_error"]
                                           * float(np.max(np.sum(w[..., 0], axis=-1))))
        info["cone_quadrature_error"] = max(info["cone_quadrature_error"], _rule_error(
            check_angles, [wc[k] for wc in w_check], r0))
    info["brdf_evaluations"] = ctx.counts["brdf_evaluations"] - evaluations_before
    info["seconds"] = time.perf_counter() - t0
    return out, info


def _rule_error(check_angles, weights, r0):
    """max |first-order ΔS0(pixel rule) − ΔS0(doubled rule)| at the check samples (their cone
    angles under both rules, ``check_angles``, and S0 weights at one wavelength, ``weights``)."""
    coarse, ref = (np.sum(w * (r0(a.cone.theta_h) - 1), -1) for a, w in zip(check_angles, weights,
                                                                            strict=True))
    return float(np.max(np.abs(coarse - ref), initial=0.0))
