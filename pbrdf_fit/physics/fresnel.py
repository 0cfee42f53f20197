"""Fresnel amplitude coefficients and Mueller matrices (DESIGN §4), SCATMECH sign convention.

Complex index N = n + ik with k ≥ 0 (time dependence exp(−iωt)); ambient index n0 = 1. With
c0 = cos θ and N c1 = sqrt(N² − sin²θ) (principal branch, Re ≥ 0, Im ≥ 0 for k ≥ 0):

    rs = (c0 − N c1)/(c0 + N c1),   rp = (N² c0 − N c1)/(N² c0 + N c1)

(the second is (N c0 − c1)/(N c0 + c1) multiplied through by N, avoiding c1 = sqrt(1 − sin²θ/N²)).
At normal incidence rp = −rs. Mueller matrices follow the Stokes convention S1 = |Es|² − |Ep|²,
S2 = 2 Re(Es Ep*), S3 = 2 Im(Es* Ep).

A tiny imaginary part (``SQRT_GUARD`` = 1e-30 i) is added under the square root so that the
derivative stays finite at the critical angle of a lossless medium with n < 1 (relative effect
1e-30, far below round-off).

The model's hot path uses :func:`facet_reflection_pairs`, the same rs, rp and (rs + rp)/sin²θ in
real arithmetic on (re, im) pairs. XLA's complex square root and division lower to a dozen
separate loops over the batch, each writing its array to memory; written with real operations
the whole Fresnel-and-Mueller chain fuses into a few loops (issue #9). The complex functions
above stay as the readable reference, and the tests check the pair form against them.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = [
    "SQRT_GUARD",
    "complex_index",
    "normal_component",
    "reflection_coefficients",
    "transmission_coefficients",
    "reflection_mueller",
    "transmission_mueller",
    "sum_rs_rp_over_sin2",
    "facet_reflection_pairs",
    "csqrt_upper",
]

SQRT_GUARD = 1e-30j


def complex_index(n, k):
    """N = n + ik as complex128."""
    return jnp.asarray(n) + 1j * jnp.asarray(k)


def normal_component(N, cos_theta):
    """N c1 = sqrt(N² − sin²θ) (principal branch, guarded)."""
    sin2 = 1.0 - cos_theta * cos_theta
    return jnp.sqrt(N * N - sin2 + SQRT_GUARD)


def reflection_coefficients(N, cos_theta):
    """Amplitude reflection coefficients ``(rs, rp)`` from ambient (n0 = 1) onto N."""
    c0 = cos_theta
    nc1 = normal_component(N, c0)
    rs = (c0 - nc1) / (c0 + nc1)
    n2c0 = N * N * c0
    rp = (n2c0 - nc1) / (n2c0 + nc1)
    return rs, rp


def sum_rs_rp_over_sin2(N, cos_theta):
    """(rs + rp)/sin²θ in closed form, finite at normal incidence.

    rs + rp = −2 sin²θ (N² − 1) / [N (c0 + N c1)(N c0 + c1)]; written with N c1 only:
    (rs + rp)/sin²θ = −2 (N² − 1) / [(c0 + N c1)(N² c0 + N c1)].
    """
    c0 = cos_theta
    nc1 = normal_component(N, c0)
    return -2.0 * (N * N - 1.0) / ((c0 + nc1) * (N * N * c0 + nc1))


def transmission_coefficients(N, cos_theta):
    """Amplitude transmission coefficients ``(ts, tp)`` from ambient onto N.

    ts = 2 c0/(c0 + N c1), tp = 2 N c0/(N² c0 + N c1) (= 2 c0/(N c0 + c1)).
    """
    c0 = cos_theta
    nc1 = normal_component(N, c0)
    ts = 2.0 * c0 / (c0 + nc1)
    tp = 2.0 * N * c0 / (N * N * c0 + nc1)
    return ts, tp


def _block_mueller(a, b, x):
    """Mueller matrix of a diagonal Jones matrix diag(js, jp) from |js|², |jp|², X = jp js*."""
    zero = jnp.zeros_like(a)
    m00 = 0.5 * (a + b)
    m01 = 0.5 * (a - b)
    return jnp.stack(
        [
            jnp.stack([m00, m01, zero, zero], -1),
            jnp.stack([m01, m00, zero, zero], -1),
            jnp.stack([zero, zero, x.real, -x.imag], -1),
            jnp.stack([zero, zero, x.imag, x.real], -1),
        ],
        -2,
    )


def reflection_mueller(N, cos_theta):
    """Fresnel reflection Mueller matrix M_R (..., 4, 4) of DESIGN §4."""
    rs, rp = reflection_coefficients(N, cos_theta)
    return _block_mueller(jnp.abs(rs) ** 2, jnp.abs(rp) ** 2, rp * jnp.conj(rs))


def transmission_mueller(N, cos_theta):
    """Fresnel transmission Mueller matrix M_T (..., 4, 4), power form.

    fac = Re(N c1)/(n0 c0) converts amplitude to power; for lossless N, R00 + T00 = 1.
    """
    ts, tp = transmission_coefficients(N, cos_theta)
    fac = normal_component(N, cos_theta).real / cos_theta
    return fac[..., None, None] * _block_mueller(
        jnp.abs(ts) ** 2, jnp.abs(tp) ** 2, tp * jnp.conj(ts)
    )


def csqrt_upper(x, y):
    """Principal square root of x + iy for y > 0, as a (re, im) pair in real arithmetic.

    t = √((|z| + |x|)/2); the root is (t, y/2t) for x ≥ 0 and (y/2t, t) for x < 0 (the usual
    cancellation-free form). |z| = √(x² + y²) does not overflow for |z| < 1e150 (|N|² < 1e150,
    i.e. any physical index). y > 0 keeps t > 0, so values and derivatives are finite.
    """
    r = jnp.sqrt(x * x + y * y)
    t = jnp.sqrt(0.5 * (r + jnp.abs(x)))
    u = y / (2.0 * t)
    pos = x >= 0.0
    return jnp.where(pos, t, u), jnp.where(pos, u, t)


def _cdiv(ar, ai, br, bi):
    """(ar + i ai)/(br + i bi) as a pair; |b|² > 0 here (see :func:`facet_reflection_pairs`)."""
    inv = 1.0 / (br * br + bi * bi)
    return (ar * br + ai * bi) * inv, (ai * br - ar * bi) * inv


def facet_reflection_pairs(n, k, cos_theta):
    """``(rs, rp, C)`` as (re, im) pairs, C = (rs + rp)/sin²θ; real arithmetic only.

    Same formulas as :func:`reflection_coefficients` and :func:`sum_rs_rp_over_sin2` with
    N = n + ik (k ≥ 0) and the same ``SQRT_GUARD``. The denominators A = c0 + N c1 and
    B = N² c0 + N c1 have Re ≥ 0 and vanish only for N = 1 at grazing incidence, as in the
    complex form.
    """
    c0 = cos_theta
    n2r, n2i = n * n - k * k, 2.0 * n * k
    qr, qi = csqrt_upper(n2r - (1.0 - c0 * c0), n2i + SQRT_GUARD.imag)  # N c1
    ar, ai = c0 + qr, qi  # A = c0 + N c1
    br, bi = n2r * c0 + qr, n2i * c0 + qi  # B = N² c0 + N c1
    rs = _cdiv(c0 - qr, -qi, ar, ai)
    rp = _cdiv(n2r * c0 - qr, n2i * c0 - qi, br, bi)
    pr, pi = ar * br - ai * bi, ar * bi + ai * br  # A B
    C = _cdiv(-2.0 * (n2r - 1.0), -2.0 * n2i, pr, pi)
    return rs, rp, C
