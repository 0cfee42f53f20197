"""Shadowing / obscuration functions G(θi, θr, φ) of the specular term.

Registered (``SHADOWING``):

``none``  G = 1 (the Priest–Germer model).
``torrance_sparrow``  V-groove shadowing (Torrance & Sparrow 1967 in the simplified form of Cook &
    Torrance 1981, as in SCATMECH ``Torrance_Sparrow_Shadow_Function``):
    G = min(1, 2 cos θh cos θi / cos β, 2 cos θh cos θr / cos β).
``smith_separable``  Smith G = G1(θi) G1(θr), G1 = 1/(1 + Λ) (Walter et al. 2007, Heitz 2014) with
    the Λ of the facet distribution. SCATMECH's ``Smith_Shadow_Function`` multiplies each G1 by an
    extra unconditional factor 1 − erfc(a)/2 and is therefore lower near grazing; that difference
    is tested explicitly.
``smith_correlated``  height-correlated Smith G = 1/(1 + Λ(θi) + Λ(θr)) (Heitz 2014, eq. 99).
``maxwell_beard``  Maxwell–Beard shadowing/obscuration with parameters τ and Ω (radians):
    SO = [1 + (θh/Ω) e^{−2β/τ}] / [1 + θh/Ω] (Maxwell et al. 1973; SCATMECH
    ``Maxwell_Beard_Shadow_Function``, which also takes radians; NEF files quote degrees and the
    loaders convert).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import jax.numpy as jnp

from ..errors import ModelError
from ..params import ParamSpec
from ..registry import Registry
from .facets import Distribution
from .geometry import safe_sqrt

__all__ = ["Shadowing", "SHADOWING", "shadowing"]


@dataclass(frozen=True)
class Shadowing:
    """A shadowing function ``G(geom, distribution, roughness, params)`` and its own parameters."""

    name: str
    params: tuple[ParamSpec, ...]
    G: Callable
    needs_smith: bool
    doc: str

    def check_distribution(self, dist: Distribution) -> None:
        if self.needs_smith and dist.smith_lambda is None:
            ok = "', '".join(n for n in _smith_capable())
            raise ModelError(
                f"shadowing {self.name!r} needs a facet distribution with a closed-form Smith "
                f"Λ; {dist.name!r} has none. Use one of '{ok}' or another shadowing function."
            )


def _smith_capable():
    from .facets import DISTRIBUTIONS

    return [n for n, d in DISTRIBUTIONS.items() if d.smith_lambda is not None]


def _g_none(g, dist, r, p):
    return jnp.ones_like(g.cos_th)


def _g_torrance_sparrow(g, dist, r, p):
    t = 2.0 * g.cos_th / g.cos_beta
    return jnp.minimum(1.0, jnp.minimum(t * g.ci, t * g.cr))


def _cot(c, s):
    """cot θ with sin θ floored at 1e-100 (θ = 0 gives cot = 1e100, where every Λ is 0); the
    floor keeps d(cot)/d(sin) = −cos/sin² finite (1e200) instead of inf·0 = NaN."""
    return c / jnp.maximum(s, 1e-100)


def _g_smith_separable(g, dist, r, p):
    li = dist.smith_lambda(_cot(g.ci, g.si), r)
    lr = dist.smith_lambda(_cot(g.cr, g.sr), r)
    return 1.0 / ((1.0 + li) * (1.0 + lr))


def _g_smith_correlated(g, dist, r, p):
    li = dist.smith_lambda(_cot(g.ci, g.si), r)
    lr = dist.smith_lambda(_cot(g.cr, g.sr), r)
    return 1.0 / (1.0 + li + lr)


def _g_maxwell_beard(g, dist, r, p):
    tau, omega = p["tau"], p["omega"]
    # θh through a guarded square root (arctan(sqrt(tan²θh)) has an infinite slope at exact
    # specular) and β = atan2(sin β, cos β) with the accurate sin β of the geometry.
    theta_h = jnp.arctan(safe_sqrt(g.tan2_th))
    beta = jnp.arctan2(g.sin_beta, g.cos_beta)
    x = theta_h / omega
    return (1.0 + x * jnp.exp(-2.0 * beta / tau)) / (1.0 + x)


_TAU = ParamSpec("tau", "rad", 0.0, math.inf, lower_open=True,
                 doc="Maxwell–Beard τ (radians): angular scale of the β dependence")
_OMEGA = ParamSpec("omega", "rad", 0.0, math.inf, lower_open=True,
                   doc="Maxwell–Beard Ω (radians): angular scale of the θh dependence")

SHADOWING: Registry[Shadowing] = Registry("shadowing function")
for _s in (
    Shadowing("none", (), _g_none, False, "no shadowing (G = 1)"),
    Shadowing("torrance_sparrow", (), _g_torrance_sparrow, False, "V-groove (Torrance–Sparrow)"),
    Shadowing("smith_separable", (), _g_smith_separable, True, "separable Smith (Walter/Heitz)"),
    Shadowing("smith_correlated", (), _g_smith_correlated, True,
              "height-correlated Smith (Heitz)"),
    Shadowing("maxwell_beard", (_TAU, _OMEGA), _g_maxwell_beard, False,
              "Maxwell–Beard shadowing/obscuration"),
):
    SHADOWING.register(_s.name, _s)


def shadowing(name: str) -> Shadowing:
    """Look up a shadowing function by exact name (raises ``ModelError`` listing valid names)."""
    return SHADOWING.get_checked(name)
