"""Render a check scene: Stokes images of a sphere with only the requested effects (DESIGN §8).

:func:`render` traces the geometry once, lets each requested effect (:data:`~.effects.EFFECTS`)
add its local Stokes radiance, and only for ``polarization: stokes`` rotates the sum into the
camera frame and applies the mirror's Mueller matrix to the mirror-image samples. Work is counted
where it is done (``SceneImages.counts``):

``table_integrals``   hemispherical first-row integrals r_j(θ) (one per θ node, per wavelength
                      for λ-dependent parameters; per reference λ and term group for an
                      interpolated material)
``brdf_evaluations``  point evaluations of the BRDF outside those integrals: the ``sun`` effect
                      (one per lit sphere sample and wavelength) and the self-image correction of
                      ``sky`` on ``mirror_sphere`` (its cone quadrature nodes, per wavelength;
                      ``SceneImages.self_image["brdf_evaluations"]``); 0 for emission scenes and
                      sky on kind ``sphere``
``stokes_rotations``  Stokes vectors rotated from the local to the target frame
``mueller_products``  4×4 Mueller–Stokes products (the mirror bounce of mirror-image samples)

:func:`virtual_dhr_curve` reads (θv, virtual DHR) pairs back off the image — by reciprocity the
sky-only radiance at view angle θv is DHR(θv) (paper §4.2, Fig. 5–6).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ModelError
from .effects import EFFECTS, RenderContext
from .geometry import REGIONS, rotation_angle, trace
from .material import as_scene_material
from .spec import KINDS, SceneSpec
from .stokes import MIRROR, apply_mueller, dolp_aop, new_counts, rotate

__all__ = ["SceneImages", "VirtualDHRCurve", "render", "virtual_dhr_curve", "ABOVE_ONE_TOL",
           "DISPLAY", "DECISION"]

#: a virtual DHR or an emission DoLP counts as "above one" beyond 1 + ABOVE_ONE_TOL + the
#: table's own error (:func:`render`)
ABOVE_ONE_TOL = 1e-9
#: the θ table of a picture (issue #20): integrals to 1e-4 relative — a 40th of an 8-bit grey
#: level — on 65 spline nodes (spline error ~1e-6 on the test materials)
DISPLAY = {"rtol": 1e-4, "table_nodes": 65}
#: the θ table when a display-accuracy mask could flip within its error (a virtual DHR or an
#: emission DoLP that close to 1): the accuracy of the suitability tests
DECISION = {"rtol": 1e-6, "table_nodes": 181}


@dataclass
class SceneImages:
    """The images of one render (float64, NaN-free; masks mark where quantities apply).

    Attributes
    ----------
    spec : SceneSpec
    wavelengths_um : (n_λ,)
    stokes : (n_λ, n_c, H, W)
        Stokes radiance in the camera frame (n_c = 4), or S0 alone (n_c = 1) for ``s0`` scenes.
    region : (H, W) uint8
        Pixel classes (:data:`pbrdf_fit.scene.geometry.REGIONS`).
    theta_v_deg : (H, W)
        Local view zenith of sphere pixels (direct and mirror image), 0 elsewhere.
    dolp, aop : (n_λ, H, W) or None
        Of the rendered Stokes image, where ``polarization_defined`` (S0 > 0), else 0; None for
        ``s0`` scenes. AoP in radians from image-right towards image-up.
    virtual_dhr : (n_λ, H, W) or None
        DHR(θv) on sphere pixels read off the θ table, 1 on sky/ground pixels: the S0 of a
        sky-only render without the sphere's self-image (for ``mirror_sphere`` the rendered S0 is
        lower than it where the normal faces the mirror, :mod:`.selfimage`); available
        when the θ table was built (effects sky or emission), else None.
    above_one : (n_λ, H, W) bool or None
        Sphere pixels whose virtual DHR exceeds 1 + :data:`ABOVE_ONE_TOL`.
    emission_dolp : (n_λ, H, W) or None
        DoLP of the Stokes emissivity e(θv) where e0 > 0 (0 elsewhere); ``stokes`` scenes with
        effect emission only.
    dolp_above_one, emission_nonpositive : (n_λ, H, W) bool or None
        Sphere pixels with emission DoLP > 1 + ABOVE_ONE_TOL, and with e0 ≤ 0 (a failure of its
        own, never counted as DoLP ≤ 1; DESIGN §7).
    counts : dict
        Work counters (module docstring).
    table_theta_deg : (n_θ,) or None, table_error : float
        The θ table's nodes and its largest quadrature error estimate.
    accuracy : dict
        How the θ table was computed and why: ``rtol``, ``table_nodes``, ``table_error`` (largest
        quadrature error estimate), ``spline_error`` (largest estimate of the cubic spline's error
        at a sphere sample; each pixel is judged with its own), ``undecided_pixels`` (sphere
        pixels whose above-one or e0 ≤ 0 verdict lies within those errors) and ``refined`` (True
        when a display-accuracy render had undecided pixels and was redone at :data:`DECISION`
        accuracy; ``undecided_at_display`` then counts them).
    timings : dict
        ``table_s`` (building the θ table), ``self_image_s`` (where computed) and ``total_s``.
    self_image : dict or None
        The record of the self-image correction (:func:`pbrdf_fit.scene.selfimage.self_image`:
        iterations, accuracy, what polarization it leaves out) where the scene's kind has a mirror
        and effect sky is asked; None elsewhere (nothing to correct).
    """

    spec: SceneSpec
    wavelengths_um: np.ndarray
    stokes: np.ndarray
    region: np.ndarray
    theta_v_deg: np.ndarray
    counts: dict
    material: str = ""
    dolp: np.ndarray | None = None
    aop: np.ndarray | None = None
    polarization_defined: np.ndarray | None = None
    virtual_dhr: np.ndarray | None = None
    above_one: np.ndarray | None = None
    emission_dolp: np.ndarray | None = None
    dolp_above_one: np.ndarray | None = None
    emission_nonpositive: np.ndarray | None = None
    table_theta_deg: np.ndarray | None = None
    table_error: float = 0.0
    timings: dict = field(default_factory=dict)
    self_image: dict | None = None
    accuracy: dict = field(default_factory=dict)

    def component(self, j: int):
        """S_j images (n_λ, H, W); None for j > 0 in an ``s0`` scene."""
        return self.stokes[:, j] if j < self.stokes.shape[1] else None

    s0 = property(lambda self: self.component(0))
    s1 = property(lambda self: self.component(1))
    s2 = property(lambda self: self.component(2))
    s3 = property(lambda self: self.component(3))

    @property
    def sphere_mask(self) -> np.ndarray:
        """Pixels showing the sphere, directly or in the mirror."""
        return (self.region == REGIONS["sphere"]) | (self.region == REGIONS["mirror_image"])


def _scatter(values, index, shape, fill=0.0):
    out = np.full(values.shape[:-1] + (shape[0] * shape[1],), fill, dtype=values.dtype)
    out[..., index] = values
    return out.reshape(values.shape[:-1] + tuple(shape))


def render(material, spec: SceneSpec, *, table_nodes: int | None = None, rtol: float | None = None,
           order: int | None = None) -> SceneImages:
    """Render ``spec`` with ``material``.

    By default the θ table is computed to display accuracy (:data:`DISPLAY`) and every mask
    verdict (virtual DHR above one, emission DoLP above one, e0 ≤ 0) is judged against the
    table's error: a pixel whose value lies within that error of its threshold is *undecided*,
    and then the whole render is redone at :data:`DECISION` accuracy (``accuracy["refined"]``),
    so a mask never flips on integration error. Given ``rtol``, ``table_nodes`` or ``order``,
    that accuracy is used as is (the unset ones at :data:`DECISION`; undecided pixels are still
    counted in ``accuracy``).

    Parameters
    ----------
    material : InterpolatedMaterial, (Model, params) or SceneMaterial
        See :mod:`pbrdf_fit.scene.material`; a ``SceneMaterial`` from ``as_scene_material``
        reuses its θ tables across renders of the same geometry.
    spec : SceneSpec
    table_nodes : int, optional
        Nodes of the θ table (uniform on [0, θ_top]; cubic spline between them), ≥ 8. The spline
        error falls as h⁴: on the test materials the emission DoLP read off the table differs from
        the direct integral by ~1e-6 at 65 nodes, ~1e-8 at 129 and ~1e-9 at 257.
    rtol, order : float, int or None
        Accuracy of the table integrals (``pf.hemispherical_reflectance``); a fixed ``order``
        (``(model, params)`` materials only) skips the adaptive ladder.

    Returns
    -------
    SceneImages
    """
    if not isinstance(spec, SceneSpec):
        raise ModelError(f"spec must be a SceneSpec (scene_spec_from_dict), got "
                         f"{type(spec).__name__}")
    if table_nodes is not None and (isinstance(table_nodes, bool) or not isinstance(table_nodes, int)
                                    or table_nodes < 8):
        raise ModelError(f"table_nodes = {table_nodes!r}; allowed an integer ≥ 8")
    t0 = time.perf_counter()
    mat = as_scene_material(material, spec.wavelengths_um)
    display = rtol is None and table_nodes is None and order is None
    first = DISPLAY if display else {"rtol": DECISION["rtol"] if rtol is None else rtol,
                                     "table_nodes": table_nodes or DECISION["table_nodes"]}
    out = _render(mat, spec, first["table_nodes"], first["rtol"], order)
    if display and out.accuracy.get("undecided_pixels"):
        undecided = out.accuracy["undecided_pixels"]
        out = _render(mat, spec, DECISION["table_nodes"], DECISION["rtol"], order)
        out.accuracy.update(refined=True, undecided_at_display=undecided)
    out.timings["total_s"] = time.perf_counter() - t0
    return out


def _render(mat, spec, table_nodes, rtol, order) -> SceneImages:
    t0 = time.perf_counter()
    geom = trace(spec.size, spec.view_zenith_deg, KINDS[spec.kind].mirror)
    ctx = RenderContext(spec, geom, mat, new_counts(), table_nodes, rtol, order)
    nl, shape = spec.wavelengths.size, geom.shape
    local = np.zeros((nl, ctx.ncomp, geom.n_samples))
    background = np.zeros((nl, ctx.background_index.size))
    for name in spec.effects:
        part = EFFECTS[name].fn(ctx)
        local += part.local
        if part.background is not None:
            background += part.background
    if spec.stokes and geom.n_samples:
        local = rotate(local, rotation_angle(geom.s_local, geom.p_target), ctx.counts)
        m = geom.mirrored
        if m.any():
            local[..., m] = apply_mueller(MIRROR, local[..., m], ctx.counts)
    img = _scatter(local, geom.index, shape)
    img.reshape(nl, ctx.ncomp, -1)[:, 0, ctx.background_index] += background   # a view of img
    out = SceneImages(spec, spec.wavelengths, img, geom.region,
                      _scatter(np.degrees(geom.theta_v), geom.index, shape), ctx.counts, mat.label)
    if spec.stokes:
        out.dolp, out.aop, out.polarization_defined = dolp_aop(img)
    out.accuracy = {"rtol": rtol, "table_nodes": table_nodes, "order": order, "refined": False}
    if ctx._table is not None:
        _table_products(out, ctx)
    out.self_image = ctx.self_image
    out.timings = dict(ctx.timings, total_s=time.perf_counter() - t0)
    return out


def _table_products(out: SceneImages, ctx: RenderContext) -> None:
    """Virtual DHR and emission-DoLP images from the θ table (no further integrals)."""
    geom, shape = ctx.geom, ctx.geom.shape
    theta, _, err = ctx.table()
    out.table_theta_deg, out.table_error = np.degrees(theta), err
    spline_err = ctx.spline_error()
    # absolute error of every r_j (and so of every e_j = δ_j0 − r_j) read off the table, per sample
    tol = ABOVE_ONE_TOL + err + spline_err
    r0 = ctx.lookup()[:, 0]
    undecided = np.abs(r0 - 1.0) <= tol
    vd = _scatter(r0, geom.index, shape, fill=0.0).reshape(r0.shape[0], -1)
    vd[:, ctx.background_index] = 1.0
    out.virtual_dhr = vd.reshape((r0.shape[0],) + shape)
    out.above_one = _scatter(r0 > 1.0 + tol, geom.index, shape, fill=False)
    if "emission" in ctx.spec.effects and ctx.spec.stokes:
        e = ctx.emissivity()
        pos = e[:, 0] > 0
        d = np.where(pos, np.hypot(e[:, 1], e[:, 2]) / np.where(pos, e[:, 0], 1.0), 0.0)
        # |δd| ≤ (|δe_lin| + d |δe0|) / e0 with |δe_j| ≤ tol (|δe_lin| ≤ √2 tol)
        d_err = np.where(pos, (np.sqrt(2.0) + d) * tol / np.where(pos, e[:, 0], 1.0), np.inf)
        undecided |= np.abs(e[:, 0]) <= tol                         # the sign of e0
        undecided |= pos & (np.abs(d - 1.0) <= d_err)
        out.emission_dolp = _scatter(d, geom.index, shape)
        out.emission_nonpositive = _scatter(~pos, geom.index, shape, fill=False)
        out.dolp_above_one = _scatter(pos & (d > 1.0 + d_err), geom.index, shape, fill=False)
    out.accuracy.update(table_error=float(err),
                        spline_error=float(np.max(spline_err, initial=0.0)),
                        undecided_pixels=int(np.count_nonzero(undecided.any(axis=0))))


@dataclass
class VirtualDHRCurve:
    """Binned DHR(θ) read off a render: per bin the mean θv (deg), mean and spread of the virtual
    DHR, the pixel count and the bin edges (deg)."""

    theta_deg: np.ndarray
    dhr: np.ndarray
    spread: np.ndarray
    count: np.ndarray
    edges_deg: np.ndarray


def virtual_dhr_curve(images: SceneImages, bin_deg: float = 2.0, wavelength_index: int = 0,
                      max_theta_deg: float = 90.0) -> VirtualDHRCurve:
    """Bin the sphere pixels' (θv, virtual DHR) pairs into a DHR(θ) curve.

    Within a bin of width w the mean of a smooth DHR differs from DHR at the bin's mean angle by at
    most ½ max|DHR''| (w/2)² (second-order Taylor bound), which is what a comparison with
    ``pf.hemispherical_reflectance`` at ``theta_deg`` should allow for. Empty bins are dropped.

    Raises
    ------
    ModelError
        When the render has no virtual DHR (neither sky nor emission was requested), or a bad bin
        width or wavelength index.
    """
    if images.virtual_dhr is None:
        raise ModelError("this render has no virtual DHR image: request effect 'sky' (or "
                         "'emission') in the scene")
    if not (isinstance(bin_deg, (int, float)) and 0 < bin_deg <= 90):
        raise ModelError(f"bin_deg = {bin_deg!r}; allowed a width in (0, 90] degrees")
    if not 0 <= wavelength_index < images.virtual_dhr.shape[0]:
        raise ModelError(f"wavelength_index = {wavelength_index!r}; allowed 0 … "
                         f"{images.virtual_dhr.shape[0] - 1}")
    m = images.sphere_mask
    th = images.theta_v_deg[m]
    v = images.virtual_dhr[wavelength_index][m]
    keep = th <= max_theta_deg
    th, v = th[keep], v[keep]
    edges = np.arange(0.0, 90.0 + bin_deg, bin_deg)
    b = np.clip(np.digitize(th, edges) - 1, 0, edges.size - 2)
    count = np.bincount(b, minlength=edges.size - 1)
    s_t = np.bincount(b, th, minlength=edges.size - 1)
    s_v = np.bincount(b, v, minlength=edges.size - 1)
    s_vv = np.bincount(b, v * v, minlength=edges.size - 1)
    ok = count > 0
    n = count[ok]
    mean = s_v[ok] / n
    spread = np.sqrt(np.maximum(s_vv[ok] / n - mean ** 2, 0.0))
    return VirtualDHRCurve(s_t[ok] / n, mean, spread, n, edges)
