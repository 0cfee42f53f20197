"""First row r_j(θi) of the subsurface HG term (:mod:`pbrdf_fit.models.subsurface`) by a
dedicated fixed-order rule (DESIGN §5: no closed form; dispatched where the closed forms are).

With F = K/n_b² · t(θr) t(θi)ᵀ and μr dΩr = n_b² μr' dΩr' (Snell), the first row is

    r_j(θi) = t_j(θi) [ ω E(μi') + M(μi') m_T/(π M̄) + q(μi') η q_T'/q_T ],
    E(μ0) = ∫ p/(4π) T'(μ) μ/(μ + μ0) dΩ  over the escape cone μ > μc = sqrt(1 − 1/n_b²),

with M, q, M̄, η, q_T the term's (module docstring), m_T and q_T' the same cone integrals as the
term's m_T, q_T but at the rule's ``order`` (the model's own constants use a fixed node count).
E uses :func:`~pbrdf_fit.models.subsurface.escape_integral` (panels at the cone edges, graded HG
variable: converges for any g ∈ (−1, 1)); the cone integrals a Gauss–Legendre rule in x with
μ = μc + (1 − μc) x² (T' has a √ edge at μc). The driver's error estimate compares two orders
``order`` with ``order // 2``
(:data:`SUBSURFACE_ORDERS`). r_2 = r_3 = 0. Since E ≤ a, m_T/π ≤ M̄ and η ≤ 1,
r_0 + |r⃗| ≤ max(Ts, Tp)(θi) A(μi') ≤ 1 for ω ≤ 1.
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp

from ..models.subsurface import (
    escape_integral,
    first_pass,
    internal_kernel_parts,
    loop_escape,
    ratio0,
    sqrt0,
    transmittances,
)

__all__ = ["TERM_RULES", "SUBSURFACE_ORDERS", "FIXED_ORDER", "subsurface_first_row", "term_rule_jit"]

SUBSURFACE_ORDERS = (32, 64)  # ladder of the adaptive driver (each step also evaluates order // 2)
FIXED_ORDER = 32


def subsurface_first_row(term, p, theta_i, order=FIXED_ORDER, index=None):
    """r_j (..., 4) of the ``subsurface_hg`` term at one static order (pure; jittable).

    The model's constants (M̄, m_T, Ā, α_T, q_T at their fixed node count) stay as defined; the
    integrals over outgoing directions (E at μi', m_T and q_T of the outgoing side) use ``order``.
    With ``index`` (int, the shape of ``theta_i``), ``p`` holds distinct parameter sets and point
    j uses set ``index[j]``: the parameter-only constants (an H-function and ~130 escape
    integrals per set) are computed once per set, not once per point (measured on NIST PTFE's
    MAP, 128 points of one set: 3.0 s per call against 0.07 s).
    """
    n, om, g = p["n_b"], p["omega_b"], p["g_hg"]
    consts = internal_kernel_parts(n, om, g, term.order, n_cone=order)
    if index is not None:
        n, om, g = (v[index] for v in (n, om, g))
        consts = tuple(c[index] for c in consts)
    Mbar, m_T, Abar, a_T, q_T, m_out, q_out = consts
    ti = jnp.asarray(theta_i)
    ci, si = jnp.maximum(jnp.cos(ti), 0.0), jnp.sin(ti)
    mi = sqrt0(1.0 - si * si / (n * n))
    t0, t1 = transmittances(n, ci, mi)
    M, q = first_pass(n, om, g, mi, term.order, Mbar, m_T)
    X = om * escape_integral(mi, g, order, n=n) + ratio0(M * m_out, math.pi * Mbar) + \
        ratio0(q * q_out, q_T) * loop_escape(Abar, a_T)
    z = jnp.zeros_like(t0 * X)
    return jnp.stack([t0 * X, t1 * X, z, z], -1)


TERM_RULES = {"subsurface_hg": subsurface_first_row}


@partial(jax.jit, static_argnums=(0, 3))
def term_rule_jit(term, params, theta_i, order, index=None):
    """(r at ``order``, |r(order) − r(order // 2)|) of ``term``'s :data:`TERM_RULES` entry, one
    compilation per (term, order, shape); ``index`` as for :func:`subsurface_first_row`."""
    f = TERM_RULES[term.name]
    hi = f(term, params, theta_i, order, index)
    return hi, jnp.abs(hi - f(term, params, theta_i, order // 2, index))
