"""The effects a scene can ask for, each computing only what it needs (DESIGN §5, §8).

Every sphere point sees a uniform unpolarized environment of radiance 1: the sky above and, for
``mirror_sphere``, the mirror below, which reflects the same sky (diag(1, 1, −1, −1) leaves
unpolarized light unpolarized) — except, for ``mirror_sphere`` with effect ``sky``, where a point
facing the mirror sees the sphere's own image in it: :mod:`.selfimage` replaces the sky by the
image there (S0 of the image through the first column F_j0; the image's own polarization is left
out). The virtual DHR image stays the sky-only DHR(θv) of the paper's construction. The mirror
image of the sun, sun glints on the mirror, and the self-image under ``emission`` or ``sun``
(the sphere's emitted or sunlit radiance seen in the mirror) are not rendered.

* ``sky``: by reciprocity the reflected Stokes radiance towards ``v`` is the exact column form
  L_j = ∫ F_j0(ωi → ωv) cos θi dΩi = δ_j0 − e_j(θv) = q_j r_j(θv), q = (1, 1, −1, 1) (Kirchhoff,
  :mod:`pbrdf_fit.hemisphere.emissivity`), in the local basis ``s = unit(n × v)``, plus for
  ``mirror_sphere`` the self-image correction (per-pixel cone quadrature: BRDF evaluations, counted
  in ``brdf_evaluations``). Sky and ground pixels add radiance 1 (S0 only).
* ``emission``: L_j = B(λ, T) e_j(θv), e_j = δ_j0 − q_j r_j, B the Planck radiance in
  W m⁻² sr⁻¹ µm⁻¹ (the sky's radiance 1 is in the same unit). The mirror emits nothing.
* ``sun``: a collimated unpolarized source of irradiance 1: L_j = F_j0(θi → θv, φ) cos θi at lit
  samples — the one effect that evaluates the BRDF per pixel (F00 alone for ``s0`` renders).

``sky`` (for kind ``sphere``) and ``emission`` need only r_j(θ) on one θ table per wavelength,
which every pixel looks up (:meth:`RenderContext.lookup`); no per-pixel integral and no per-pixel
BRDF evaluation. ``sky`` on ``mirror_sphere`` adds the self-image's cone integrals (DESIGN §8:
computed only where the kind has a mirror and the sky is asked).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from ..hemisphere.emissivity import Q_SIGNS
from ..registry import Registry
from .geometry import REGIONS, SceneGeometry, sun_geometry
from .material import SceneMaterial
from .selfimage import cone_max_theta, self_image
from .spec import KINDS, SceneSpec

__all__ = ["Effect", "EFFECTS", "RenderContext", "Contribution", "planck_radiance"]

# CODATA 2018: c1 = 2hc² (W m² sr⁻¹), c2 = hc/k (m K)
_C1 = 2.0 * 6.62607015e-34 * 299792458.0 ** 2
_C2 = 6.62607015e-34 * 299792458.0 / 1.380649e-23


def planck_radiance(wavelength_um, temperature_k):
    """Planck spectral radiance B(λ, T) in W m⁻² sr⁻¹ µm⁻¹ (λ in µm, T in K); underflows to 0,
    never overflows (computed as c1 λ⁻⁵ e^{−x} / (1 − e^{−x}), x = c2 / λT)."""
    lam = np.asarray(wavelength_um, dtype=np.float64) * 1e-6
    x = _C2 / (lam * float(temperature_k))
    return _C1 / lam ** 5 * np.exp(-x) / -np.expm1(-x) * 1e-6


@dataclass
class Contribution:
    """Local Stokes radiance ``(n_λ, n_c, n)`` at the sphere samples and S0 ``(n_λ, n_bg)`` at
    the background (sky/ground) pixels, or None where the effect adds nothing there."""

    local: np.ndarray
    background: np.ndarray | None = None


@dataclass
class RenderContext:
    """What the effects share: spec, geometry, material, counters and the lazily built θ table."""

    spec: SceneSpec
    geom: SceneGeometry
    material: SceneMaterial
    counts: dict
    table_nodes: int
    rtol: float
    order: int | None
    timings: dict = field(default_factory=dict)
    self_image: dict | None = None
    _table: tuple | None = None
    _lookup: np.ndarray | None = None

    @property
    def ncomp(self) -> int:
        return 4 if self.spec.stokes else 1

    @property
    def wants_self_image(self) -> bool:
        """True where the sky effect must add the sphere's image in the mirror
        (:mod:`.selfimage`): the kind has a mirror and effect 'sky' is asked."""
        return KINDS[self.spec.kind].mirror and "sky" in self.spec.effects

    @property
    def background_index(self) -> np.ndarray:
        flat = self.geom.region.ravel()
        return np.flatnonzero((flat == REGIONS["sky"]) | (flat == REGIONS["ground"]))

    def table(self):
        """(θ nodes (rad), r (n_θ, n_λ, 4), max error): built once, on the first request.

        The nodes are uniform on [0, θ_top], θ_top the largest view angle of any sphere sample
        (< 90°), so grazing divergences of G = 1 models exactly at 90° never enter the spline.
        Where the self-image is wanted (:attr:`wants_self_image`) and its quadrature meets larger
        view angles θh (< 90°) at the points seen in the mirror, nodes no further apart continue
        to the largest θh; the nodes up to θ_top stay where they were."""
        if self._table is None:
            t0 = time.perf_counter()
            top = max(float(np.max(self.geom.theta_v, initial=0.0)), np.radians(1.0))
            theta = np.linspace(0.0, top, self.table_nodes)
            if self.wants_self_image:
                theta = _extend(theta, cone_max_theta(
                    self.geom.normal + np.array([0.0, 0.0, 1.0]), self.geom.normal))
            r, err = self.material.cached_first_row(theta, self.spec.wavelengths, self.counts,
                                                    rtol=self.rtol, order=self.order)
            self._table = (theta, r, err)
            self.timings["table_s"] = time.perf_counter() - t0
        return self._table

    def spline_error(self) -> np.ndarray:
        """Estimated error of the cubic spline at every sphere sample ``(n,)``, from the θ
        table alone: the spline on every other node, evaluated at the nodes it skips, against
        their values (worst component and wavelength), divided by 2⁴ (the error falls as h⁴) and
        doubled for safety; each sample takes the estimate of the nearest skipped nodes on
        either side (a steep grazing end does not inflate the error at smaller angles)."""
        theta, r, _ = self.table()
        if theta.size < 9:
            return np.zeros(self.geom.n_samples)
        flat = r.reshape(theta.size, -1)
        coarse = CubicSpline(theta[::2], flat[::2], axis=0)
        node_err = 2.0 * np.max(np.abs(coarse(theta[1::2]) - flat[1::2]), axis=1) / 16.0
        mid = theta[1::2]
        k = np.clip(np.searchsorted(mid, self.geom.theta_v), 1, mid.size - 1)
        return np.maximum(node_err[k - 1], node_err[k])

    def lookup(self) -> np.ndarray:
        """r_j(θv) ``(n_λ, n_c, n)`` at every sphere sample (cubic spline in θ; r_0 alone for
        ``s0`` renders)."""
        if self._lookup is None:
            theta, r, _ = self.table()
            nc = self.ncomp
            spline = CubicSpline(theta, r[:, :, :nc].reshape(theta.size, -1), axis=0)
            vals = spline(self.geom.theta_v).reshape(-1, r.shape[1], nc)
            self._lookup = np.ascontiguousarray(np.transpose(vals, (1, 2, 0)))
        return self._lookup

    def emissivity(self) -> np.ndarray:
        """e_j(θv) ``(n_λ, n_c, n)`` by Kirchhoff from the looked-up first row."""
        r = self.lookup()
        q = np.asarray(Q_SIGNS[: self.ncomp])[None, :, None]
        delta = np.zeros(self.ncomp)
        delta[0] = 1.0
        return delta[None, :, None] - q * r


def _extend(theta, top):
    """``theta`` (uniform) continued to ``top`` by nodes no further apart than its own."""
    if top <= theta[-1]:
        return theta
    h = theta[1] - theta[0]
    n = int(np.ceil((top - theta[-1]) / h))
    return np.concatenate([theta, theta[-1] + (top - theta[-1]) * np.arange(1, n + 1) / n])


@dataclass(frozen=True)
class Effect:
    """A named effect: its contribution function and whether it needs the θ table or per-pixel
    BRDF evaluations."""

    name: str
    fn: Callable[[RenderContext], Contribution]
    needs_table: bool
    per_pixel_brdf: bool
    doc: str


def _sky(ctx: RenderContext) -> Contribution:
    q = np.asarray(Q_SIGNS[: ctx.ncomp])[None, :, None]
    nl = ctx.spec.wavelengths.size
    local = q * ctx.lookup()
    if ctx.wants_self_image:
        delta, ctx.self_image = self_image(ctx)
        local = local + delta
        ctx.timings["self_image_s"] = ctx.self_image["seconds"]
    return Contribution(local, np.ones((nl, ctx.background_index.size)))


def _emission(ctx: RenderContext) -> Contribution:
    b = planck_radiance(ctx.spec.wavelengths, ctx.spec.temperature_k)
    return Contribution(b[:, None, None] * ctx.emissivity())


def _sun(ctx: RenderContext) -> Contribution:
    spec, geom = ctx.spec, ctx.geom
    sun = sun_geometry(geom, spec.sun_zenith_deg, spec.sun_azimuth_deg)
    out = np.zeros((spec.wavelengths.size, ctx.ncomp, geom.n_samples))
    lit = np.flatnonzero(sun.lit)
    if lit.size:
        cols = ctx.material.first_columns(sun.theta_i, sun.theta_r, sun.phi,
                                          range(spec.wavelengths.size), spec.wavelengths,
                                          not spec.stokes, ctx.counts)      # (n_λ, n_lit, n_c)
        out[:, :, lit] = np.swapaxes(cols * np.cos(sun.theta_i)[:, None], 1, 2)
        # where θv = 0 the local basis is the model's θr → 0 limit along φ (elsewhere identical)
        normal_view = lit[sun.theta_r < 1e-9]
        geom.s_local[normal_view] = sun.s_out[sun.theta_r < 1e-9]
    return Contribution(out)


EFFECTS: Registry[Effect] = Registry("scene effect")
EFFECTS.register("sky", Effect("sky", _sky, True, False,
                               "uniform unpolarized sky of radiance 1 (mirror: the same below)"))
EFFECTS.register("emission", Effect("emission", _emission, True, False,
                                    "thermal emission B(λ, T) e(θv) (Kirchhoff)"))
EFFECTS.register("sun", Effect("sun", _sun, False, True,
                               "collimated unpolarized source of irradiance 1"))
