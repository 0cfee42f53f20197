"""Stokes emissivity by Kirchhoff's law and its degree of linear polarization (DESIGN §5).

e_j(θ) = δ_j0 − q_j r_j(θ), q = (1, 1, −1, 1). (Exact column form:
e_j = δ_j0 − ∫ F_j0(ωi → ωe) cos θi dΩi; :func:`emissivity_column_form` evaluates it directly and
the tests check the two agree.) DoLP = sqrt(e1² + e2²)/e0 is defined only for e0 > 0.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .dhr import Integral, hemispherical_reflectance
from .quadrature import gauss_legendre_01, periodic_nodes, expand_params

__all__ = ["Q_SIGNS", "emissivity", "emissivity_from_first_row", "dolp",
           "emissivity_column_form", "polarized_bound"]

Q_SIGNS = (1.0, 1.0, -1.0, 1.0)


def emissivity_from_first_row(r):
    """e (..., 4) from the first row r (..., 4)."""
    q = jnp.asarray(Q_SIGNS)
    delta = jnp.asarray([1.0, 0.0, 0.0, 0.0])
    return delta - q * r


def emissivity(model, params, theta, wavelength=0.55, rtol=1e-6, **kw) -> Integral:
    """Stokes emissivity e(θ) (..., 4) with its error estimate (same as that of r)."""
    r = hemispherical_reflectance(model, params, theta, wavelength, rtol=rtol, **kw)
    out = Integral(emissivity_from_first_row(r.value), r.error, r.rule, r.order, r.seconds)
    out.converged = r.converged
    return out


def polarized_bound(r, smooth=0.0):
    """r_0 + |r⃗| (..., ): the largest reflectance over fully polarized inputs (must be ≤ 1).

    The one place the bound is written (DESIGN §5): numpy in, numpy out; a JAX array (or tracer)
    in, JAX out. ``smooth`` > 0 adds it under the square root, which keeps the gradient finite
    where r⃗ = 0 (the fit's constraints use 1e-30: a change below 1e-15 in the bound).
    """
    xp = jnp if isinstance(r, jax.Array) else np
    r = xp.asarray(r)
    return r[..., 0] + xp.sqrt(xp.sum(r[..., 1:] ** 2, axis=-1) + smooth)


def dolp(e):
    """DoLP = sqrt(e1² + e2²)/e0; +inf marks e0 ≤ 0, where it is undefined (a failure itself)."""
    e = np.asarray(e)
    lin = np.hypot(e[..., 1], e[..., 2])
    e0 = e[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(e0 > 0, lin / np.where(e0 > 0, e0, 1.0), np.inf)


def emissivity_column_form(model, params, theta_e, order=128):
    """e_j = δ_j0 − ∫ F_j0(ωi → ωe) cos θi dΩi by a product Gauss–Legendre × trapezoid rule over
    incident directions (independent of the row form; for tests and reports)."""
    x, w = gauss_legendre_01(order)
    phi, wphi = periodic_nodes(2 * order)
    te = jnp.asarray(theta_e)[..., None, None]
    mu = jnp.asarray(x)[:, None]
    ti = jnp.arccos(mu)
    comps = model.components(expand_params(params, 2), ti, te, jnp.asarray(phi)[None, :])
    weight = (mu * jnp.asarray(w)[:, None]) * jnp.asarray(wphi)[None, :]
    col = []
    for j in range(4):
        v = comps.get((j, 0))
        col.append(jnp.zeros(jnp.shape(te)[:-2]) if v is None else
                   jnp.sum(jnp.broadcast_to(v, jnp.broadcast_shapes(v.shape, weight.shape)) * weight,
                           axis=(-2, -1)))
    c = jnp.stack(col, -1)
    return jnp.asarray([1.0, 0.0, 0.0, 0.0]) - c
