"""Closed-form first rows r_j(θi) = ∫ F_0j cos θr dΩr of the bulk terms (DESIGN §5).

* Lambertian: r = (ρL, 0, 0, 0) at every angle.
* Beard–Maxwell volume: r_0 = 4πρV [1 − μ ln(1 + 1/μ)], μ = cos θi (3.856 ρV at normal
  incidence, → 4πρV at grazing).
* Polarized bulk: F_B,0j = K t_0(θr) t_j(θi), so r_j = K t_j(θi) ∫ t_0 cos θr dΩr
  = K π (1 − r_e(n)) t_j(θi), with t = ((Ts + Tp)/2, (Ts − Tp)/2) and r_e the external
  cosine-weighted hemispherical reflectance (∫ T̄ sin 2θ dθ = 1 − r_e).
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from ..models.terms import (
    BULK_VARIANTS,
    external_hemispherical_reflectance,
    transmittance_column,
)
from ..physics.geometry import COS_FLOOR

__all__ = ["CLOSED_FORMS"]


def _zeros3(x):
    z = jnp.zeros_like(x)
    return z, z, z


def _lambertian(term, p, theta_i):
    r0 = p["rho_L"] * jnp.ones_like(theta_i)
    return jnp.stack([r0, *_zeros3(r0)], -1)


def _volume(term, p, theta_i):
    mu = jnp.maximum(jnp.cos(theta_i), COS_FLOOR)
    r0 = 4.0 * math.pi * p["rho_V"] * (1.0 - mu * jnp.log1p(1.0 / mu))
    return jnp.stack([r0, *_zeros3(r0)], -1)


def _polarized_bulk(term, p, theta_i):
    n, rho = p["n"], p["rho_B"]
    K = BULK_VARIANTS[term.variant](n, rho)
    t0, t1 = transmittance_column(n, jnp.maximum(jnp.cos(theta_i), COS_FLOOR))
    c = K * math.pi * (1.0 - external_hemispherical_reflectance(n))
    r0, r1 = c * t0, c * t1
    z = jnp.zeros_like(r0)
    return jnp.stack([r0, r1, z, z], -1)


CLOSED_FORMS = {"lambertian": _lambertian, "volume": _volume, "polarized_bulk": _polarized_bulk}
