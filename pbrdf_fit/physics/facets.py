"""Facet (microfacet normal) distributions D(θh), normalised over projected area.

Every distribution satisfies ∫ D(θh) cos θh dΩh = 1 (tested numerically), i.e. D = P(slope)/cos⁴θh
with P a probability density over the slope plane. With that normalisation ρs = 1 is the physical
specular gain. Each entry declares its roughness parameter by name, because the names mean
different things: σ (one-axis slope standard deviation) is not the Beckmann α = √2 σ.

Registered (``DISTRIBUTIONS``):

``gaussian``  Priest–Germer Gaussian slope distribution, parameter ``sigma`` (one-axis slope std):
    D = exp(−tan²θh / 2σ²) / (2π σ² cos⁴θh). Priest & Germer, Proc. SPIE 4100 (2000) use this.
``beckmann``  Beckmann, parameter ``alpha`` (= √2 σ = RMS slope of the surface, SCATMECH's
    ``Gaussian_Slope_Distribution_Function`` parameter ``s``): D = exp(−tan²θh/α²)/(π α² cos⁴θh).
``ggx``  Trowbridge–Reitz / GGX (Walter et al. 2007), parameter ``alpha``:
    D = α² / (π cos⁴θh (α² + tan²θh)²). (Its slope density is a bivariate Student-t with ν = 2.)
``cauchy``  the *bivariate* Cauchy slope density P(s) = g / (2π (g² + |s|²)^{3/2}) (the isotropic
    bivariate Student-t with ν = 1; its marginals are one-dimensional Cauchy with scale g),
    parameter ``g``: D = g / (2π cos⁴θh (g² + tan²θh)^{3/2}). Not to be confused with the
    Lorentzian-in-tan² lobes that other papers call "Cauchy" (those are GGX-like).

Smith Λ functions (Walter et al. 2007, Heitz 2014) are provided for the distributions that have a
closed form: ``gaussian``/``beckmann`` (Λ = [erf(a) − 1]/2 + e^{−a²}/(2a√π), a = 1/(α tan θ)) and
``ggx`` (Λ = [√(1 + α² tan²θ) − 1]/2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import jax.numpy as jnp
from jax.scipy.special import erfc

from ..params import ParamSpec
from ..registry import Registry

__all__ = ["Distribution", "DISTRIBUTIONS", "distribution"]

_PI = math.pi
_SQRT_PI = math.sqrt(math.pi)


@dataclass(frozen=True)
class Distribution:
    """A facet distribution: ``D(tan2, cos_th, roughness)``, optional Smith ``Λ(cot, r)``, and
    ``slope_scale(r)``, the slope |tan θh| below which about half of the facets lie (used by the
    half-vector quadrature to place its nodes)."""

    name: str
    roughness: ParamSpec
    D: Callable
    smith_lambda: Callable | None
    doc: str
    slope_scale: Callable = lambda r: r


def _rough(name, doc):
    return ParamSpec(name, "1", 0.0, math.inf, lower_open=True, doc=doc)


def _d_gaussian(t2, c, s):
    c4 = (c * c) ** 2
    return jnp.exp(-t2 / (2 * s * s)) / (2 * _PI * s * s * c4)


def _d_beckmann(t2, c, a):
    c4 = (c * c) ** 2
    return jnp.exp(-t2 / (a * a)) / (_PI * a * a * c4)


def _d_ggx(t2, c, a):
    c4 = (c * c) ** 2
    a2 = a * a
    return a2 / (_PI * c4 * (a2 + t2) ** 2)


def _d_cauchy(t2, c, g):
    c4 = (c * c) ** 2
    return g / (2 * _PI * c4 * (g * g + t2) ** 1.5)


def _lambda_beckmann(cot, alpha):
    """Smith Λ for Beckmann; ``cot`` = cot θ ≥ 0 (may be huge at θ → 0)."""
    a = cot / alpha
    a_safe = jnp.maximum(a, 1e-300)
    # For a > 26, erfc(a) and exp(−a²) underflow: Λ = 0 to double precision.
    big = a > 26.0
    a_c = jnp.where(big, 1.0, a_safe)
    lam = 0.5 * (jnp.exp(-a_c * a_c) / (a_c * _SQRT_PI) - erfc(a_c))
    return jnp.where(big, 0.0, lam)


def _lambda_gaussian(cot, sigma):
    return _lambda_beckmann(cot, math.sqrt(2.0) * sigma)


def _lambda_ggx(cot, alpha):
    # Λ = (√(1 + α² tan²θ) − 1)/2 = α² tan² / (2 (1 + √(1 + α² tan²))), tan = 1/cot
    cot_safe = jnp.maximum(cot, 1e-150)
    x = (alpha / cot_safe) ** 2
    return x / (2.0 * (1.0 + jnp.sqrt(1.0 + x)))


DISTRIBUTIONS: Registry[Distribution] = Registry("facet distribution")
for _d in (
    Distribution("gaussian", _rough("sigma", "one-axis RMS slope σ (Priest–Germer)"), _d_gaussian,
                 _lambda_gaussian, "Gaussian slope distribution (Priest–Germer)",
                 lambda s: math.sqrt(2.0) * s),
    Distribution("beckmann", _rough("alpha", "Beckmann α = √2 σ (surface RMS slope)"), _d_beckmann,
                 _lambda_beckmann, "Beckmann distribution"),
    Distribution("ggx", _rough("alpha", "GGX / Trowbridge–Reitz width α"), _d_ggx, _lambda_ggx,
                 "GGX (Trowbridge–Reitz) distribution"),
    Distribution("cauchy", _rough("g", "bivariate Cauchy scale g (slope units)"), _d_cauchy, None,
                 "bivariate Cauchy slope distribution"),
):
    DISTRIBUTIONS.register(_d.name, _d)


def distribution(name: str) -> Distribution:
    """Look up a facet distribution by exact name (raises ``ModelError`` listing valid names)."""
    return DISTRIBUTIONS.get_checked(name)
