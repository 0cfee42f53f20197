"""The terms of the generalized pBRDF (DESIGN §4): specular facet term and bulk terms.

Each term declares its parameters (:class:`~pbrdf_fit.params.ParamSpec`) and returns its Mueller
BRDF as a *sparse* mapping ``{(row, col): array}`` so that depolarizing terms cost one element and
callers that need only F00 never form the rest.

Specular term — F_spec = ρs D(θh) G(θi, θr, φ) M(β; N) / (4 cos θi cos θr), where M is the facet
Fresnel reflection expressed in the incident and scattered beam bases. It equals
R(−ηr) M_R(β) R(ηi) of DESIGN §4, computed without the rotation angles (which are singular at exact
backscatter) from the reflection dyadic of a facet with unit normal h:

    r = rs (I − 2 h hᵀ) + C u vᵀ,   C = (rs + rp)/sin²β,
    u = −(cos 2β h + cos β k_i),     v = h + cos β k_i,

(rs s_l s_lᵀ + rp p_r p_iᵀ rewritten with s_l s_lᵀ − p_r p_iᵀ = I − 2hhᵀ on transverse fields and
p_r p_iᵀ = u vᵀ / sin²β), then J_ab = a_r · r · b_i for a, b ∈ {s, p}. C is finite at β = 0
(:func:`~pbrdf_fit.physics.fresnel.sum_rs_rp_over_sin2`), so the expression is regular everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from ..params import ParamSpec
from ..physics import fresnel
from ..physics.facets import distribution as get_distribution
from ..physics.geometry import Geometry, safe_cos
from ..physics.mueller import jones_pairs_to_mueller_components
from ..physics.shadowing import shadowing as get_shadowing
from ..registry import Registry

__all__ = [
    "Term",
    "Specular",
    "Lambertian",
    "Volume",
    "PolarizedBulk",
    "BULK_TERMS",
    "BULK_VARIANTS",
    "N_SPEC",
    "K_SPEC",
    "internal_hemispherical_reflectance",
    "external_hemispherical_reflectance",
    "transmittance_column",
]

_PI = math.pi

N_SPEC = ParamSpec("n", "1", 0.0, math.inf, lower_open=True, doc="real part of the complex index")
K_SPEC = ParamSpec("k", "1", 0.0, math.inf, doc="imaginary part of the complex index (k ≥ 0)")
_ALBEDO = dict(unit="1", lower=0.0, upper=math.inf)


class Term:
    """Base class: a term has ``name``, ``params`` (tuple of ParamSpec) and ``components``."""

    name: str = ""
    #: True where evaluating the term costs much per parameter value (tables solved from the
    #: parameters, e.g. the HG half-space's albedos): fits then evaluate it with one parameter set
    #: per wavelength instead of one per data row
    parameter_heavy = False

    @property
    def params(self) -> tuple[ParamSpec, ...]:
        raise NotImplementedError

    def components(self, g: Geometry, p: dict) -> dict:
        raise NotImplementedError


@dataclass(frozen=True)
class Specular(Term):
    """First-surface facet term.

    Parameters
    ----------
    distribution, shadowing : str
        Names in :data:`~pbrdf_fit.physics.facets.DISTRIBUTIONS` and
        :data:`~pbrdf_fit.physics.shadowing.SHADOWING`.
    gain : str or None
        Name of a free multiplicative gain parameter (``"rho_s"``, or ``"bias"`` for the
        Beard–Maxwell form) or None for the physical value 1.
    fresnel_normalized : bool
        Divide the Fresnel matrix by R(0) = |(N − 1)/(N + 1)|² (Beard–Maxwell "R(β)/R(0)").
    polarized : bool
        Full Mueller matrix (True) or the scalar F00 only (False).
    """

    distribution: str = "gaussian"
    shadowing: str = "none"
    gain: str | None = None
    fresnel_normalized: bool = False
    polarized: bool = True
    name: str = "specular"

    def __post_init__(self):
        d = get_distribution(self.distribution)
        s = get_shadowing(self.shadowing)
        s.check_distribution(d)

    @property
    def params(self):
        d = get_distribution(self.distribution)
        s = get_shadowing(self.shadowing)
        out = [N_SPEC, K_SPEC, d.roughness, *s.params]
        if self.gain is not None:
            out.append(ParamSpec(self.gain, "1", 0.0, math.inf,
                                 doc="specular gain (1 is physical; > 1 can push DHR above 1)"))
        return tuple(out)

    def scalar_factor(self, g: Geometry, p: dict):
        """ρs D G / (4 cos θi cos θr) [/ R(0)]: everything but the Fresnel/Jones part."""
        d = get_distribution(self.distribution)
        s = get_shadowing(self.shadowing)
        r = p[d.roughness.name]
        f = d.D(g.tan2_th, g.cos_th, r) * s.G(g, d, r, p)
        f = f / (4.0 * safe_cos(g.ci) * safe_cos(g.cr))
        if self.gain is not None:
            f = f * p[self.gain]
        if self.fresnel_normalized:
            N = fresnel.complex_index(p["n"], p["k"])
            f = f / jnp.abs((N - 1.0) / (N + 1.0)) ** 2
        return f

    def components(self, g: Geometry, p: dict) -> dict:
        scale = self.scalar_factor(g, p)
        rs, rp, C = fresnel.facet_reflection_pairs(p["n"], p["k"], g.cos_beta)
        if not self.polarized:
            r2 = rs[0] * rs[0] + rs[1] * rs[1] + rp[0] * rp[0] + rp[1] * rp[1]
            return {(0, 0): scale * 0.5 * r2}
        m = jones_pairs_to_mueller_components(*_facet_jones(g, rs, C))
        return {key: scale * val for key, val in m.items()}


def _facet_jones(g: Geometry, rs, C):
    """Jones matrix [[ss, sp], [ps, pp]] (rows: scattered s, p; columns: incident s, p), each
    element a (re, im) pair; ``rs`` and ``C`` are pairs too."""
    hn = 2.0 * g.cos_beta  # |H|
    nx, ny, nz = g.hx / hn, g.hy / hn, g.hz / hn
    ci, si, cr, sr, cp, sp = g.ci, g.si, g.cr, g.sr, g.cp, g.sp
    cb = g.cos_beta
    cos2b = 2.0 * cb * cb - 1.0
    # h·b for incident basis vectors, h·a and k_i·a for scattered ones
    n_si = ny
    n_pi = nx * ci + nz * si
    n_sr = -nx * sp + ny * cp
    n_pr = -cr * (cp * nx + sp * ny) + sr * nz
    k_sr = -si * sp
    k_pr = -si * cr * cp - ci * sr
    # a·b between scattered and incident basis vectors
    sr_si = cp
    sr_pi = -sp * ci
    pr_si = -cr * sp
    pr_pi = -cr * cp * ci + sr * si

    def elem(a_b, n_a, k_a, n_b):
        x = a_b - 2.0 * n_a * n_b
        y = (-cos2b * n_a - cb * k_a) * n_b
        return rs[0] * x + C[0] * y, rs[1] * x + C[1] * y

    return (
        elem(sr_si, n_sr, k_sr, n_si),
        elem(sr_pi, n_sr, k_sr, n_pi),
        elem(pr_si, n_pr, k_pr, n_si),
        elem(pr_pi, n_pr, k_pr, n_pi),
    )


@dataclass(frozen=True)
class Lambertian(Term):
    """F_L = (ρL/π) diag(1, 0, 0, 0); DHR = ρL at every angle."""

    name: str = "lambertian"

    @property
    def params(self):
        return (ParamSpec("rho_L", doc="Lambertian albedo ρL", **_ALBEDO),)

    def components(self, g, p):
        return {(0, 0): p["rho_L"] / _PI * jnp.ones_like(g.ci)}


@dataclass(frozen=True)
class Volume(Term):
    """Beard–Maxwell volume ("modified Lambertian") term F_V = 2ρV/(cos θi + cos θr) diag(1,0,0,0).

    ρV is not an albedo: DHR_V(θi) = 4πρV [1 − μ ln(1 + 1/μ)], μ = cos θi.
    """

    name: str = "volume"

    @property
    def params(self):
        return (ParamSpec("rho_V", doc="Beard–Maxwell volume coefficient ρV (sr⁻¹)", **_ALBEDO),)

    def components(self, g, p):
        return {(0, 0): 2.0 * p["rho_V"] / safe_cos(g.ci + g.cr)}


# Gauss–Legendre nodes on [0, π/2] for the external hemispherical reflectance r_e(n): the
# integrand R(θ) sin 2θ is analytic on the closed interval, so 48 nodes reach round-off
# (checked against 400 nodes in tests/test_terms.py).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(48)
_GL_THETA = 0.25 * _PI * (_GL_X + 1.0)
_GL_WEIGHT = 0.25 * _PI * _GL_W * np.sin(2.0 * _GL_THETA)


def internal_hemispherical_reflectance(n):
    """Cosine-weighted internal hemispherical reflectance r_i of a lossless medium of index n.

    r_i = 1 − (1 − r_e)/n², r_e = ∫₀^{π/2} R_ext(θ) sin 2θ dθ (R_ext: unpolarized reflectance from
    outside). The identity follows from Snell's law, n² sin θ1 cos θ1 dθ1 = sin θ0 cos θ0 dθ0,
    and total internal reflection beyond the critical angle; it avoids integrating across the
    kink at the critical angle. SCATMECH's ``Diffuse_Subsurface_BRDF_Model`` evaluates the same
    r_i with a 0.2° rectangle rule.
    """
    n = jnp.asarray(n)
    return 1.0 - (1.0 - external_hemispherical_reflectance(n)) / (n * n)


def external_hemispherical_reflectance(n):
    """r_e = ∫₀^{π/2} R_ext(θ) sin 2θ dθ for a lossless medium of index n (48-node Gauss–Legendre)."""
    n = jnp.asarray(n)[..., None]
    rs, rp = fresnel.reflection_coefficients(n + 0j, jnp.cos(_GL_THETA))
    R = 0.5 * (jnp.abs(rs) ** 2 + jnp.abs(rp) ** 2)
    return jnp.sum(R * _GL_WEIGHT, axis=-1)


def transmittance_column(n, c):
    """((Ts + Tp)/2, (Ts − Tp)/2): first column of M_T(θ) for real index n."""
    m = fresnel.transmission_mueller(jnp.asarray(n) + 0j, c)
    return m[..., 0, 0], m[..., 1, 0]


@dataclass(frozen=True)
class PolarizedBulk(Term):
    """Polarized bulk (subsurface diffuse) term.

    ``variant="scatmech"`` (default; SCATMECH ``Diffuse_Subsurface_BRDF_Model``):
    F_B = [ρB / (π n² (1 − ρB r_i))] M_T(θr) diag(1,0,0,0) M_T(θi), r_i from
    :func:`internal_hemispherical_reflectance`. ``variant="baek"`` (Baek et al. 2018, Mitsuba
    ``pplastic``) drops the 1/n² and the feedback factor: F_B = (ρB/π) M_T(θr) D M_T(θi).
    Uses the real index n only (the medium is taken as lossless, as SCATMECH does) and requires
    n ≥ 1. Emitted (and diffusely reflected) light is p-polarized (F_B[1, 0] < 0).
    """

    variant: str = "scatmech"
    name: str = "polarized_bulk"
    #: r_i is a 48-node quadrature of the Fresnel reflectance per value of n: per data row it was
    #: 77% of the 5-λ paint's likelihood (0.95 of 1.24 ms per point at 900 rows)
    parameter_heavy = True

    def __post_init__(self):
        BULK_VARIANTS.get_checked(self.variant, "polarized bulk variant")

    @property
    def params(self):
        return (
            ParamSpec("n", "1", 1.0, math.inf, doc="real part of the complex index (≥ 1 here)"),
            ParamSpec("rho_B", "1", 0.0, 1.0, upper_open=True, doc="bulk albedo ρB (< 1)"),
        )

    def components(self, g, p):
        n, rho = p["n"], p["rho_B"]
        K = BULK_VARIANTS[self.variant](n, rho)
        ti0, ti1 = transmittance_column(n, safe_cos(g.ci))
        tr0, tr1 = transmittance_column(n, safe_cos(g.cr))
        return {
            (0, 0): K * tr0 * ti0,
            (0, 1): K * tr0 * ti1,
            (1, 0): K * tr1 * ti0,
            (1, 1): K * tr1 * ti1,
        }


BULK_VARIANTS: Registry = Registry("polarized bulk variant")
BULK_VARIANTS.register(
    "scatmech", lambda n, rho: rho / (_PI * n * n * (1.0 - rho * internal_hemispherical_reflectance(n)))
)
BULK_VARIANTS.register("baek", lambda n, rho: rho / _PI)

BULK_TERMS: Registry = Registry("bulk term")
BULK_TERMS.register("lambertian", Lambertian)
BULK_TERMS.register("volume", Volume)
BULK_TERMS.register("polarized_bulk", PolarizedBulk)


def _register_subsurface():
    from .subsurface import SubsurfaceHG  # imports this module: registered after the classes above

    BULK_TERMS.register("subsurface_hg", SubsurfaceHG)


_register_subsurface()
