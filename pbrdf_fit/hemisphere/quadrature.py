"""Quadrature rules for the first row r_j(θi) = ∫ F_0j(θi → ωr) cos θr dΩr (DESIGN §5).

Every rule is a pure function ``rule(model, params, theta_i, order, terms) → r (..., 4)`` with a
static ``order`` (so it jits and differentiates); :func:`integrate` turns it into value + error by
comparing ``order`` with ``2 · order``. Registered (``RULES``):

``gauss_legendre``  product rule: Gauss–Legendre in μ = cos θr on [0, μi] and [μi, 1]
    (μi = cos θi, the specular row) with ``order`` nodes each, and the trapezoid rule in φ with
    ``2 · order`` nodes (spectrally accurate for a smooth periodic integrand). Good for smooth,
    wide lobes; cost grows with 1/σ for narrow ones.
``half_vector``  the specular term in half-vector space, dΩr = 4 cos β dΩh, with nodes that
    follow the lobe (facet slope s = w τ/(1 − τ), w the distribution's slope scale) and the
    horizon θr = 90° handled analytically (see :func:`_rule_half_vector`): a near-mirror lobe
    is as cheap as a diffuse one, and grazing incidence keeps spectral convergence.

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
from ..registry import Registry

__all__ = ["Rule", "RULES", "first_row", "integrate_fixed"]


@lru_cache(maxsize=None)
def _gl01(n: int):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


@lru_cache(maxsize=None)
def _periodic(n: int):
    phi = (np.arange(n) + 0.5) * (2.0 * math.pi / n)
    return phi, np.full(n, 2.0 * math.pi / n)


def first_row(model, params, theta_i, theta_r, phi, terms):
    """(F_00, F_01, F_02, F_03) of the chosen terms, stacked on a last axis."""
    comps = model.components(params, theta_i, theta_r, phi, terms=terms)
    zero = jnp.zeros(jnp.broadcast_shapes(jnp.shape(theta_i), jnp.shape(theta_r), jnp.shape(phi)))
    return jnp.stack([comps.get((0, j), zero) * jnp.ones_like(zero) for j in range(4)], -1)


def _expand(params, k):
    """Add k trailing singleton axes to every parameter (node axes)."""
    return {name: jnp.asarray(v)[(...,) + (None,) * k] for name, v in params.items()}


def _rule_gauss_legendre(model, params, theta_i, order, terms):
    x, w = _gl01(order)
    phi, wphi = _periodic(2 * order)
    ti = jnp.asarray(theta_i)[..., None, None]
    mu_i = jnp.cos(ti)
    # μ nodes on [0, μi] and [μi, 1]
    mu = jnp.concatenate([mu_i * x[:, None], mu_i + (1.0 - mu_i) * x[:, None]], axis=-2)
    wmu = jnp.concatenate([mu_i * w[:, None], (1.0 - mu_i) * w[:, None]], axis=-2)
    tr = jnp.arccos(jnp.clip(mu, 0.0, 1.0))
    F = first_row(model, _expand(params, 2), ti, tr, jnp.asarray(phi)[None, :], terms)
    weight = (mu * wmu) * jnp.asarray(wphi)[None, :]
    return jnp.sum(F * weight[..., None], axis=(-3, -2))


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
    # arcs are chosen so that krz ≥ 0 up to round-off; clip the round-off
    krz_c = jnp.clip(krz, 0.0, 1.0)
    tr = jnp.arccos(krz_c)
    ph = jnp.arctan2(kry, krx)
    # dΩh = sin θh dθh dφh, dθh = ds/(1 + s²)
    w = krz_c * 4.0 * jnp.maximum(cos_beta, 0.0) * sth * cth * cth * ds * wph
    return tr, ph, w


def _rule_half_vector(model, params, theta_i, order, terms):
    """Specular term in half-vector space, with the horizon handled analytically.

    With c* = cot θi cot 2θh, the scattered direction is above the horizon iff cos φh < c*, so
    facets with θh ≤ θh1 = π/4 − θi/2 are all valid (full circle in φh, trapezoid rule) and those
    with θh1 < θh < θh2 = π/4 + θi/2 are valid on the arc φh ∈ [a, 2π − a], a = arccos(c*)
    (Gauss–Legendre on the arc; the integrand vanishes linearly at its ends). In each band the
    slope is s = s_a + w τ/(1 − τ) (w: the distribution's slope scale) so that nodes follow the
    lobe; the outer band also uses a smoothstep in τ to absorb the square-root edges where the arc
    opens (θh1) and closes (θh2). Everything is smooth in the nodes, so convergence stays spectral at grazing.
    """
    spec = model.term("specular")
    dist = get_distribution(spec.distribution)
    x, wx = _gl01(order)
    phi_full, wphi_full = _periodic(2 * order)
    y, wy = _gl01(2 * order)
    p = _expand(params, 2)
    scale = dist.slope_scale(p[dist.roughness.name])
    ti = jnp.asarray(theta_i)[..., None, None]
    th1 = jnp.maximum(0.25 * math.pi - 0.5 * ti, 0.0)
    th2 = 0.25 * math.pi + 0.5 * ti
    s1, s2 = jnp.tan(th1), jnp.tan(th2)
    X, WX = jnp.asarray(x)[:, None], jnp.asarray(wx)[:, None]
    # band A: s ∈ [0, s1], full circle
    tau1 = s1 / (scale + s1)
    tau = tau1 * X
    sA = scale * tau / (1.0 - tau)
    dsA = scale / (1.0 - tau) ** 2 * tau1 * WX
    trA, phA, wA = _hv_weights(ti, sA, dsA, jnp.asarray(phi_full)[None, :],
                               jnp.asarray(wphi_full)[None, :])
    # band B: s ∈ [s1, s2], arc [a, 2π − a]
    tau2 = (s2 - s1) / (scale + s2 - s1)
    # smoothstep τ = τ2 (3v² − 2v³): the arc length has square-root edges at both ends of the band
    tau = tau2 * X * X * (3.0 - 2.0 * X)
    dtau = tau2 * 6.0 * X * (1.0 - X) * WX
    sB = s1 + scale * tau / (1.0 - tau)
    dsB = scale / (1.0 - tau) ** 2 * dtau
    # c* = cot θi cot 2θh; at θi → 0 band B is empty (θh1 = θh2 = π/4): use c* = 1 there, with
    # the double-where so that neither branch produces inf·0 in the gradient
    sin_i = jnp.sin(ti)
    tiny = sin_i < 1e-12
    cot_i = jnp.cos(ti) / jnp.where(tiny, 1.0, sin_i)
    cstar = jnp.where(tiny, 1.0, cot_i * (1.0 - sB * sB) / (2.0 * jnp.maximum(sB, 1e-300)))
    a = jnp.arccos(jnp.clip(cstar, -1.0, 1.0))
    arc = 2.0 * (math.pi - a)
    phB = a + arc * jnp.asarray(y)[None, :]
    trB, phB2, wB = _hv_weights(ti, sB, dsB, phB, arc * jnp.asarray(wy)[None, :])
    FA = first_row(model, p, ti, trA, phA, ("specular",))
    FB = first_row(model, p, ti, trB, phB2, ("specular",))
    return (jnp.sum(FA * wA[..., None], axis=(-3, -2))
            + jnp.sum(FB * wB[..., None], axis=(-3, -2)))


@dataclass(frozen=True)
class Rule:
    """A quadrature rule: ``fn(model, params, theta_i, order, terms)``, which terms it handles
    (None: any), its order ladder and a description."""

    name: str
    fn: Callable
    terms: tuple[str, ...] | None
    orders: tuple[int, ...]
    doc: str


RULES: Registry[Rule] = Registry("quadrature rule")
RULES.register("gauss_legendre", Rule(
    "gauss_legendre", _rule_gauss_legendre, None, (8, 16, 32, 64, 128, 256),
    "product Gauss–Legendre (cos θr, split at the specular row) × trapezoid (φ)"))
RULES.register("half_vector", Rule(
    "half_vector", _rule_half_vector, ("specular",), (8, 16, 32, 64, 128, 256),
    "specular term in half-vector space (dΩr = 4 cos β dΩh), nodes scaled to the lobe"))


@partial(jax.jit, static_argnums=(0, 1, 4, 5))
def _integrate_jit(model, rule_name, params, theta_i, order, terms):
    return RULES[rule_name].fn(model, params, theta_i, order, terms)


def integrate_fixed(model, params, theta_i, rule: str, order: int, terms: tuple[str, ...]):
    """r_j of ``terms`` with one rule at one order (pure; jittable; differentiable)."""
    return _integrate_jit(model, rule, params, theta_i, int(order), tuple(terms))
