"""Quadrature rules for the first row r_j(θi) = ∫ F_0j(θi → ωr) cos θr dΩr (DESIGN §5).

Every rule is a pure function ``rule(model, params, theta_i, nodes, terms) → r (..., 4)`` of two
1-D node sets that its ``order`` fixes (:meth:`Rule.at_order`, static ``order``: it jits and
differentiates); the adaptive driver (:func:`pbrdf_fit.hemisphere.dhr.hemispherical_reflectance`)
compares ``order`` with ``2 · order`` and runs every order through one tile kernel whose nodes are
data (:func:`integrate_tiled`). Registered (``RULES``):

``gauss_legendre``  product rule: Gauss–Legendre in μ = cos θr on [0, μi] and [μi, 1]
    (μi = cos θi, the specular row) with ``order`` nodes each, and the trapezoid rule in φ with
    ``2 · order`` nodes (spectrally accurate for a smooth periodic integrand). Good for smooth,
    wide lobes; cost grows with 1/σ for narrow ones.
``half_vector``  the specular term in half-vector space, dΩr = 4 cos β dΩh, with nodes that
    follow the lobe (facet slope s = w τ/(1 − τ), w the distribution's slope scale), the horizon
    θr = 90° and the kinks of the V-groove shadowing handled analytically (see
    :func:`_rule_half_vector`): a near-mirror lobe is as cheap as a diffuse one, and grazing
    incidence keeps fast convergence. Assumes an isotropic model (all registered ones are).

Terms with closed forms (:mod:`.closed_forms`) are never integrated numerically by the drivers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache, partial
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from ..physics.facets import distribution as get_distribution
from ..physics.geometry import safe_sqrt
from ..registry import Registry

__all__ = ["Rule", "RULES", "first_row", "integrate_fixed", "integrate_tiled", "node_count",
           "MAX_NODES_PER_CHUNK", "TILE",
           "gauss_legendre_01", "periodic_nodes", "expand_params"]


@lru_cache(maxsize=None)
def gauss_legendre_01(n: int):
    """Gauss–Legendre nodes and weights on [0, 1] (cached per order)."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


@lru_cache(maxsize=None)
def periodic_nodes(n: int):
    """Midpoint nodes and weights on [0, 2π) (exact for trigonometric polynomials of degree < n)."""
    phi = (np.arange(n) + 0.5) * (2.0 * math.pi / n)
    return phi, np.full(n, 2.0 * math.pi / n)


def first_row(model, params, theta_i, theta_r, phi, terms):
    """[F_00, F_01, F_02, F_03] of the chosen terms (None where a term set leaves it zero)."""
    comps = model.components(params, theta_i, theta_r, phi, terms=terms)
    return [comps.get((0, j)) for j in range(4)]


def weighted_sum(row, weight, axes):
    """Σ F_0j · w over the node axes, per element, stacked to (..., 4).

    Each element is reduced on its own (no stacking before the reduction) so that XLA fuses the
    integrand into the reduction instead of materialising node-sized arrays.
    """
    out = []
    for v in row:
        if v is None:
            out.append(None)
        else:
            out.append(jnp.sum(v * weight, axis=axes))
    ref = next(o for o in out if o is not None)
    return jnp.stack([jnp.zeros_like(ref) if o is None else o for o in out], -1)


def expand_params(params, k):
    """Add k trailing singleton axes to every parameter (node axes)."""
    return {name: jnp.asarray(v)[(...,) + (None,) * k] for name, v in params.items()}


def _gauss_legendre_nodes(model, order):
    """(μ nodes on [0, 1] of each segment, φ nodes on [0, 2π)) of the product rule."""
    return gauss_legendre_01(order), periodic_nodes(2 * order)


def _rule_gauss_legendre(model, params, theta_i, nodes, terms):
    (x, w), (phi, wphi) = nodes
    ti = jnp.asarray(theta_i)[..., None, None]
    mu_i = jnp.cos(ti)
    # μ nodes on [0, μi] and [μi, 1]
    mu = jnp.concatenate([mu_i * x[:, None], mu_i + (1.0 - mu_i) * x[:, None]], axis=-2)
    wmu = jnp.concatenate([mu_i * w[:, None], (1.0 - mu_i) * w[:, None]], axis=-2)
    tr = jnp.arccos(jnp.clip(mu, 0.0, 1.0))
    row = first_row(model, expand_params(params, 2), ti, tr, jnp.asarray(phi)[None, :], terms)
    weight = (mu * wmu) * jnp.asarray(wphi)[None, :]
    return weighted_sum(row, weight, (-2, -1))


def _hv_weights(ti, s, ds, phih, wph):
    """Half-vector → scattered direction and the weight krz · 4 cos β · dΩh/(ds dφh) · ds · dφh."""
    cth = 1.0 / jnp.sqrt(1.0 + s * s)
    sth = s * cth
    cph, sph = jnp.cos(phih), jnp.sin(phih)
    hx, hy, hz = sth * cph, sth * sph, cth
    kix, kiz = jnp.sin(ti), -jnp.cos(ti)
    cos_beta = -(kix * hx + kiz * hz)
    krx = kix + 2.0 * cos_beta * hx
    kry = 2.0 * cos_beta * hy
    krz = kiz + 2.0 * cos_beta * hz
    # arcs are chosen so that krz ≥ 0 up to round-off; clip the round-off. θr and φ through
    # atan2 with guarded arguments: arccos(krz) and atan2(0, 0) have infinite/undefined
    # derivatives where a zero-width band puts h on the normal (k_r = z).
    krz_c = jnp.clip(krz, 0.0, 1.0)
    tr = jnp.arctan2(safe_sqrt(krx * krx + kry * kry), krz_c)
    at_pole = (krx == 0.0) & (kry == 0.0)
    ph = jnp.arctan2(kry, jnp.where(at_pole, 1.0, krx))
    # dΩh = sin θh dθh dφh, dθh = ds/(1 + s²)
    w = krz_c * 4.0 * jnp.maximum(cos_beta, 0.0) * sth * cth * cth * ds * wph
    return tr, ph, w


def _safe_arccos(c):
    """arccos of c clipped to [−1, 1], with a finite (zero) derivative outside (−1, 1): the plain
    arccos(clip(c)) has 0 · ∞ = NaN there (double-where)."""
    inside = jnp.abs(c) < 1.0
    return jnp.where(inside, jnp.arccos(jnp.where(inside, c, 0.0)),
                     jnp.where(c >= 1.0, 0.0, math.pi))


def _phi_panels(ti, s, nodes, kinked):
    """Azimuthal nodes and weights on [0, π] for facet slopes s (…, n_s, 1), mirrored (×2).

    The scattered direction leaves the surface iff cos φh < c_h = cot θi cot 2θh, so the valid arc
    is [a_h, π], a_h = arccos c_h. For the V-groove shadowing (``kinked``) the arc is also cut
    where the arms of its min() switch: cos φh = c_i = −cot θi cot θh (G_i = 1),
    c_r = cot θi cot 3θh (G_r = 1) and c_x = −cot θi tan θh (G_i = G_r), so the integrand is
    smooth on every panel. Isotropy makes F_00, F_01 even in φ, so [0, π] doubled gives r_0, r_1;
    F_02, F_03 are odd and r_2 = r_3 = 0.
    """
    X, W = (jnp.asarray(a) for a in nodes)
    sin_i = jnp.sin(ti)
    tiny = sin_i < 1e-12
    cot_i = jnp.cos(ti) / jnp.where(tiny, 1.0, sin_i)
    # s → 0 (h on the normal, only in zero-width bands): full circle, no cuts — the limits of the
    # c's below; double-where keeps 1/s out of the gradient there
    s_pos = s > 1e-150
    s_safe = jnp.where(s_pos, s, 1.0)
    flat = tiny | ~s_pos
    c_h = jnp.where(flat, 1.0, cot_i * (1.0 - s * s) / (2.0 * s_safe))
    a_h = _safe_arccos(c_h)
    cuts = [a_h]
    if kinked:
        c_i = jnp.where(flat, -1.0, -cot_i / s_safe)
        c_r = jnp.where(flat, 1.0, cot_i * (1.0 - 3.0 * s * s) / (s_safe * (3.0 - s * s)))
        c_x = jnp.where(tiny, -1.0, -cot_i * s)
        inner = jnp.sort(jnp.stack([jnp.clip(_safe_arccos(c), a_h, math.pi)
                                    for c in (c_i, c_r, c_x)], -1), axis=-1)
        cuts += [inner[..., j] for j in range(3)]
    cuts.append(jnp.full_like(a_h, math.pi))
    phis, wts = [], []
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        phis.append(lo + (hi - lo) * X)
        wts.append(2.0 * (hi - lo) * W)
    return jnp.concatenate(phis, -1), jnp.concatenate(wts, -1)


def _radial_breaks(ti, kinked, cusp):
    """θh break points in [0, θh2]: where an arc of :func:`_phi_panels` opens or closes.

    θh1 = π/4 − θi/2 (c_h = 1) always; for the V-groove also c_r = ±1 at
    θh = (π/2 ∓ θi)/3 and π/2 − θi/3, c_i = −1 at π/2 − θi, c_x = −1 at θi. With ``cusp``
    (Maxwell–Beard: e^{−2β/τ} has a cusp at exact backscatter, h = −k_i, i.e. θh = θi, φh = π)
    θh = θi is a break too, so that the cusp sits on a panel corner.
    """
    th2 = 0.25 * math.pi + 0.5 * ti
    pts = [jnp.maximum(0.25 * math.pi - 0.5 * ti, 0.0)]
    if kinked:
        pts += [(0.5 * math.pi - ti) / 3.0, (0.5 * math.pi + ti) / 3.0,
                0.5 * math.pi - ti / 3.0, 0.5 * math.pi - ti, ti]
    elif cusp:
        pts.append(ti)
    inner = jnp.sort(jnp.stack([jnp.clip(q, 0.0, th2) for q in pts], -1), axis=-1)
    return [jnp.zeros_like(ti)] + [inner[..., j] for j in range(len(pts))] + [th2]


def _half_vector_nodes(model, order):
    """(τ nodes of each band, φh nodes of each panel): Gauss–Legendre on [0, 1], ``order`` in τ
    and 2 × ``order`` in φh (``order`` per panel for the V-groove's 4 panels)."""
    kinked = model.term("specular").shadowing == "torrance_sparrow"
    return gauss_legendre_01(order), gauss_legendre_01(order if kinked else 2 * order)


def _rule_half_vector(model, params, theta_i, nodes, terms):
    """Specular term in half-vector space, horizon and V-groove kinks handled analytically.

    The facet-slope range s = tan θh ∈ [0, tan θh2], θh2 = π/4 + θi/2 (beyond it no facet
    scatters above the horizon), is split into bands at :func:`_radial_breaks`; in each band
    s = s_a + w τ/(1 − τ) (w: the distribution's slope scale, so nodes follow the lobe) with
    (beyond the first band) a smoothstep in τ absorbing the square-root edges where azimuthal arcs open or close, and
    :func:`_phi_panels` in φh. ``order`` nodes in τ per band; 2 × ``order`` in φh (4 panels of
    ``order`` for the V-groove).
    """
    spec = model.term("specular")
    dist = get_distribution(spec.distribution)
    kinked = spec.shadowing == "torrance_sparrow"
    cusp = spec.shadowing == "maxwell_beard"
    (x, wx), phi_nodes = nodes
    # every band in one evaluation of the model on (…, band, τ node, φh node). A loop over the
    # bands put one copy of the model per band into the program (7 for the V-groove), and XLA's
    # compile time grows with the program: the gradient of a 3-angle order-8 first row of
    # torrance_sparrow compiled in 32 s (13,984 HLO lines), now 6.4 s (2,354); priest_germer
    # 13 → 6 s. Values equal to round-off (≤ 2e-16 relative; 1.5e-14 at θi = 89.999° where
    # r0 ≈ 1,500), the same execution time.
    p = expand_params(params, 3)
    scale = dist.slope_scale(p[dist.roughness.name])
    ti = jnp.asarray(theta_i)[..., None, None, None]
    X, WX = jnp.asarray(x)[:, None], jnp.asarray(wx)[:, None]
    breaks = jnp.concatenate([jnp.tan(b) for b in _radial_breaks(ti, kinked, cusp)], axis=-3)
    sa, sb = breaks[..., :-1, :, :], breaks[..., 1:, :, :]
    tau_b = (sb - sa) / (scale + sb - sa)
    first = (np.arange(sa.shape[-3]) == 0)[:, None, None]   # [0, s1]: full circle, no arc edge
    tau = jnp.where(first, tau_b * X, tau_b * X * X * (3.0 - 2.0 * X))
    dtau = jnp.where(first, tau_b * WX, tau_b * 6.0 * X * (1.0 - X) * WX)
    sn = sa + scale * tau / (1.0 - tau)
    ds = scale / (1.0 - tau) ** 2 * dtau
    ph, wph = _phi_panels(ti, sn, phi_nodes, kinked)
    tr, phr, w = _hv_weights(ti, sn, ds, ph, wph)
    row = first_row(model, p, ti, tr, phr, ("specular",))
    row = [row[0], row[1], None, None]  # r_2 = r_3 = 0 by isotropy (see _phi_panels)
    return weighted_sum(row, w, (-3, -2, -1))


@dataclass(frozen=True)
class Rule:
    """A quadrature rule: ``fn(model, params, theta_i, nodes, terms)`` on two 1-D node sets
    ``nodes = ((x_a, w_a), (x_b, w_b))`` that ``nodes_at(model, order)`` builds, which terms it
    handles (None: any), its order ladder and a description.

    The rule is a sum over the product of the two node sets (each node's contribution carries its
    weights), so the sum over any partition of the sets into tiles is the same integral: the
    adaptive driver (:func:`integrate_tiled`) runs every order through one compiled tile kernel.
    """

    name: str
    fn: Callable
    nodes_at: Callable
    terms: tuple[str, ...] | None
    orders: tuple[int, ...]
    doc: str

    def at_order(self, model, params, theta_i, order, terms):
        """The rule at one ``order`` (pure; jittable with ``order`` static)."""
        return self.fn(model, params, theta_i, self.nodes_at(model, order), terms)


RULES: Registry[Rule] = Registry("quadrature rule")
RULES.register("gauss_legendre", Rule(
    "gauss_legendre", _rule_gauss_legendre, _gauss_legendre_nodes, None, (8, 16, 32, 64, 128, 256),
    "product Gauss–Legendre (cos θr, split at the specular row) × trapezoid (φ)"))
RULES.register("half_vector", Rule(
    "half_vector", _rule_half_vector, _half_vector_nodes, ("specular",), (8, 16, 32, 64, 128, 256),
    "specular term in half-vector space (dΩr = 4 cos β dΩh), nodes scaled to the lobe"))


# Node-sized intermediates are materialised by XLA, so memory grows as batch × nodes: batches are
# evaluated in chunks of at most this many (batch element × node) pairs (≈ 1 GB of temporaries).
MAX_NODES_PER_CHUNK = 1 << 22


def node_count(model, rule: str, order: int) -> int:
    """Number of integrand evaluations of ``rule`` at ``order`` for one incidence angle."""
    if rule == "gauss_legendre":
        return 2 * order * 2 * order
    spec = model.term("specular")
    if spec.shadowing == "torrance_sparrow":
        return 7 * order * 4 * order
    bands = 3 if spec.shadowing == "maxwell_beard" else 2
    return bands * order * 2 * order


@partial(jax.jit, static_argnums=(0, 1, 4, 5))
def _integrate_jit(model, rule_name, params, theta_i, order, terms):
    return RULES[rule_name].at_order(model, params, theta_i, order, terms)


@partial(jax.jit, static_argnums=(0, 1, 4, 5, 6))
def _integrate_chunked_jit(model, rule_name, params, theta_i, order, terms, chunk):
    n = theta_i.shape[0]
    k = n // chunk
    arrays = {name: v for name, v in params.items() if jnp.ndim(v) == 1}
    scalars = {name: v for name, v in params.items() if jnp.ndim(v) == 0}

    def one(args):
        ti, arr = args
        return RULES[rule_name].at_order(model, {**scalars, **arr}, ti, order, terms)

    out = jax.lax.map(one, (theta_i.reshape(k, chunk),
                            {name: v.reshape(k, chunk) for name, v in arrays.items()}))
    return out.reshape(n, 4)


def integrate_fixed(model, params, theta_i, rule: str, order: int, terms: tuple[str, ...]):
    """r_j of ``terms`` with one rule at one order (pure; jittable; differentiable).

    A 1-D batch of angles (parameters scalar or of the same length) is evaluated in chunks of at
    most ``MAX_NODES_PER_CHUNK`` integrand evaluations, padded to a whole number of chunks."""
    ti = jnp.asarray(theta_i)
    order, terms = int(order), tuple(terms)
    per = node_count(model, rule, order) if terms != ("lambertian",) else 1
    chunk = max(1, MAX_NODES_PER_CHUNK // per)
    chunk = 1 << (chunk.bit_length() - 1)
    flat_ok = ti.ndim == 1 and all(jnp.ndim(v) == 0 or jnp.shape(v) == ti.shape
                                   for v in params.values())
    if not flat_ok or ti.shape[0] <= chunk:
        return _integrate_jit(model, rule, params, ti, order, terms)
    n = ti.shape[0]
    pad = (-n) % chunk

    def padded(a):
        return jnp.concatenate([a, jnp.broadcast_to(a[-1:], (pad,))]) if pad else a

    p = {k: (padded(jnp.asarray(v)) if jnp.ndim(v) == 1 else v) for k, v in params.items()}
    out = _integrate_chunked_jit(model, rule, p, padded(ti), order, terms, chunk)
    return out[:n]


# -- every order through one kernel ---------------------------------------------------------------
TILE = 16   # nodes per axis of one tile (a set shorter than a tile is padded with zero weights)


def _tiles(x, w, tile=TILE):
    """A 1-D node set cut into rows of ``tile`` nodes; the last row padded with zero-weight nodes
    at x = 0.5 (interior, so the integrand is finite there and contributes exactly 0)."""
    x, w = np.asarray(x, np.float64), np.asarray(w, np.float64)
    n = -(-x.size // tile) * tile
    xp, wp = np.full(n, 0.5), np.zeros(n)
    xp[:x.size], wp[:w.size] = x, w
    return xp.reshape(-1, tile), wp.reshape(-1, tile)


@partial(jax.jit, static_argnums=(0, 1, 9))
def _tile_jit(model, rule_name, acc, params, theta_i, xa, wa, xb, wb, terms):
    """``acc`` plus one tile's sum (the accumulation inside the kernel: no other op compiles)."""
    return acc + RULES[rule_name].fn(model, params, theta_i, ((xa, wa), (xb, wb)), terms)


def _pieces(n, chunk, n_real=None, quantum=16, step=8):
    """(start, stop) pieces covering the first ``n_real`` of ``n`` points (all when None): chunks
    of ``chunk`` while they fit, then the rest rounded up to ``quantum`` (never past ``n``) in
    pieces of ``quantum · stepᵏ`` points, largest first. So the kernel sees at most three or four
    shapes per (model, rule, terms), not one per power of two (each costs 7-11 s to compile on
    the main job), at the price of at most ``step − 1`` calls per size."""
    if n_real is None or n_real >= n:
        return [(a, min(a + chunk, n)) for a in range(0, n, chunk)]
    if chunk < quantum:
        return [(a, min(a + chunk, n)) for a in range(0, min(n, int(n_real)), chunk)]
    want = min(n, -(-max(int(n_real), 1) // quantum) * quantum)
    sizes = [chunk]
    while sizes[-1] > quantum:
        sizes.append(_below(sizes[-1], quantum, step))
    out, start = [], 0
    for size in sizes:
        while want - start >= size:
            out.append((start, start + size))
            start += size
    return out


def _below(size, quantum, step):
    """The largest ``quantum · stepᵏ`` below ``size``."""
    b = quantum
    while b * step < size:
        b *= step
    return b


def integrate_tiled(model, params, theta_i, rule: str, order: int, terms: tuple[str, ...],
                    n_real: int | None = None):
    """:func:`integrate_fixed` through one compiled kernel for every order (not traceable).

    The two node sets of ``rule`` at ``order`` are cut into tiles of :data:`TILE` × :data:`TILE`
    nodes; one jitted kernel, whose nodes are data, sums each tile, so climbing the order ladder
    compiles nothing new (DESIGN §9; issue: compile once). A 1-D batch (parameters scalar or of
    its length) is cut into power-of-two chunks of at most ``MAX_NODES_PER_CHUNK`` evaluations per
    tile. Not differentiable through ``order``; the fit's traced bound uses
    :func:`integrate_fixed`.

    ``n_real``: only the first ``n_real`` points of a padded batch are wanted. They are cut into
    power-of-two pieces (largest first, the last rounded up to a multiple of 16, within the
    batch), so that a 184-point batch padded to 1024 costs 192 evaluations, not 1024, and the
    kernel still sees only power-of-two shapes; the result then has that rounded length.
    """
    rr = RULES[rule]
    ti = jnp.asarray(theta_i)
    terms = tuple(terms)
    if ti.ndim != 1 or any(jnp.ndim(v) not in (0, 1) or (jnp.ndim(v) == 1 and jnp.shape(v) != ti.shape)
                           for v in params.values()):
        return integrate_fixed(model, params, ti, rule, order, terms)
    (xa, wa), (xb, wb) = rr.nodes_at(model, int(order))
    ta, tb = _tiles(xa, wa), _tiles(xb, wb)
    n = ti.shape[0]
    per_tile = max(1, node_count(model, rule, TILE) if terms != ("lambertian",) else 1)
    chunk = max(1, MAX_NODES_PER_CHUNK // per_tile)
    chunk = min(n, 1 << (chunk.bit_length() - 1))
    # slices on the host, each piece sent once: an eager slice of a JAX array per tile cost
    # ~1.7 ms (2.4 s of a warm main job)
    ti_h = np.asarray(ti)
    p_h = {k: np.asarray(v) for k, v in params.items()}
    tiles = [tuple(jax.device_put(a) for a in (xa_t, wa_t, xb_t, wb_t))
             for xa_t, wa_t in zip(*ta) for xb_t, wb_t in zip(*tb)]
    parts = []
    for start, stop in _pieces(n, chunk, n_real):
        sl = slice(start, stop)
        p = {k: jax.device_put(v[sl] if v.ndim == 1 else v) for k, v in p_h.items()}
        t_sl = jax.device_put(ti_h[sl])
        acc = jax.device_put(np.zeros((stop - start, 4)))
        for tile in tiles:
            acc = _tile_jit(model, rule, acc, p, t_sl, *tile, terms)
        parts.append(acc)
    return parts[0] if len(parts) == 1 else jnp.concatenate(parts, 0)
