"""Fresnel, Mueller algebra and facet distributions: closed forms and identities."""

import math

import jax.numpy as jnp
import numpy as np
import pytest
from scipy import integrate

from pbrdf_fit.physics import fresnel, mueller
from pbrdf_fit.physics.facets import DISTRIBUTIONS
from reference_impl import fresnel_mr
from tolerances import D_NORMALIZATION, FRESNEL_ABS, REALIZABILITY

INDICES = [1.5 + 0j, 1.2 + 7j, 3.0 + 0.5j, 0.05 + 3.0j, 1 + 1e-9 + 0j]
ANGLES = np.radians([0, 10, 30, 45, 56.3, 60, 75, 85, 89, 89.9])


@pytest.mark.parametrize("N", INDICES)
def test_reflection_mueller_matches_design_formula(N):
    # the package writes rp with N c1 = sqrt(N² − sin²) — compare with the DESIGN's c1 form
    got = np.asarray(fresnel.reflection_mueller(jnp.asarray(N), jnp.cos(ANGLES)))
    np.testing.assert_allclose(got, fresnel_mr(N, np.cos(ANGLES)), atol=FRESNEL_ABS, rtol=0)


@pytest.mark.parametrize("N", INDICES[:3])
def test_normal_incidence_rp_equals_minus_rs(N):
    rs, rp = fresnel.reflection_coefficients(jnp.asarray(N), jnp.asarray(1.0))
    assert abs(complex(rs + rp)) < 1e-15
    M = np.asarray(fresnel.reflection_mueller(jnp.asarray(N), jnp.asarray(1.0)))
    R = abs((N - 1) / (N + 1)) ** 2
    np.testing.assert_allclose(M, np.diag([R, R, -R, -R]), atol=1e-15)


@pytest.mark.parametrize("n", [1.0 + 1e-9, 1.2, 1.5, 2.4, 4.0])
def test_lossless_energy_conservation(n):
    c = jnp.cos(ANGLES)
    R = np.asarray(fresnel.reflection_mueller(jnp.asarray(n + 0j), c))
    T = np.asarray(fresnel.transmission_mueller(jnp.asarray(n + 0j), c))
    np.testing.assert_allclose(R[..., 0, 0] + T[..., 0, 0], 1.0, atol=1e-14)
    np.testing.assert_allclose(R[..., 0, 1] + T[..., 0, 1], 0.0, atol=1e-14)


def test_sum_rs_rp_over_sin2_closed_form():
    N = jnp.asarray(1.2 + 7j)
    c = jnp.cos(jnp.radians(jnp.array([0.5, 5.0, 40.0, 80.0])))
    rs, rp = fresnel.reflection_coefficients(N, c)
    direct = (rs + rp) / (1 - c**2)
    np.testing.assert_allclose(np.asarray(fresnel.sum_rs_rp_over_sin2(N, c)), np.asarray(direct),
                               rtol=1e-10)
    assert np.isfinite(complex(fresnel.sum_rs_rp_over_sin2(N, jnp.asarray(1.0))))


@pytest.mark.parametrize("N", INDICES + [0.5 + 0j, 10 + 100j, 1.0 + 1e-12j])
def test_real_pair_fresnel_matches_complex_reference(N):
    """The model's real-arithmetic Fresnel kernel against the complex-dtype formulas, including
    total internal reflection (n < 1), k = 100, N ≈ 1, normal and grazing incidence."""
    c = jnp.asarray(np.concatenate([np.cos(ANGLES), [1e-12, 0.0, 1.0 - 1e-15]]))
    rs, rp = fresnel.reflection_coefficients(jnp.asarray(N), c)
    C = fresnel.sum_rs_rp_over_sin2(jnp.asarray(N), c)
    got = fresnel.facet_reflection_pairs(jnp.asarray(N.real), jnp.asarray(N.imag), c)
    for (re, im), ref in zip(got, (rs, rp, C)):
        ref = np.asarray(ref)
        scale = np.maximum(np.abs(ref), 1.0)
        np.testing.assert_allclose(np.asarray(re), ref.real, rtol=0, atol=1e-13 * scale.max())
        np.testing.assert_allclose(np.asarray(im), ref.imag, rtol=0, atol=1e-13 * scale.max())


def test_csqrt_upper_is_the_principal_root(rng):
    z = rng.normal(size=200) * 10.0 ** rng.uniform(-8, 4, 200) + 1j * 10.0 ** rng.uniform(-30, 4, 200)
    re, im = fresnel.csqrt_upper(jnp.asarray(z.real), jnp.asarray(z.imag))
    np.testing.assert_allclose(np.asarray(re) + 1j * np.asarray(im), np.sqrt(z), rtol=1e-14)


@pytest.mark.parametrize("N", INDICES[:3])
def test_fresnel_mueller_realizable_and_nondepolarizing(N):
    M = np.asarray(fresnel.reflection_mueller(jnp.asarray(N), jnp.cos(ANGLES)))
    ev = mueller.coherency_eigenvalues(M)
    assert ev.min() > -REALIZABILITY
    # non-depolarizing: rank one, the single eigenvalue is M00
    np.testing.assert_allclose(ev[..., -1], M[..., 0, 0], rtol=1e-12)
    assert np.abs(ev[..., :-1]).max() < 1e-12


def test_jones_to_mueller_matches_trace_formula(rng):
    J = rng.normal(size=(2, 2)) + 1j * rng.normal(size=(2, 2))
    comps = mueller.jones_to_mueller_components(*(jnp.asarray(J[i, j]) for i in (0, 1) for j in (0, 1)))
    sig = mueller._PAULI
    for (k, m), v in comps.items():
        ref = 0.5 * np.trace(J.conj().T @ sig[k] @ J @ sig[m])
        assert abs(float(v) - ref.real) < 1e-13 and abs(ref.imag) < 1e-13


def test_stokes_rotation_composes():
    a, b = 0.3, -1.1
    Ra, Rb, Rab = (np.asarray(mueller.stokes_rotation(jnp.asarray(x))) for x in (a, b, a + b))
    np.testing.assert_allclose(Ra @ Rb, Rab, atol=1e-15)


@pytest.mark.parametrize("name", list(DISTRIBUTIONS))
@pytest.mark.parametrize("r", [0.005, 0.05, 0.3, 1.0, 2.0])
def test_distribution_normalization(name, r):
    """∫ D(θh) cos θh dΩh = 1 over the upper hemisphere (to 1e-6).

    In slope magnitude t = tan θh: dΩ cos θh = 2π t dt / (1 + t²)², so the integral is
    ∫₀^∞ D(t) 2π t / (1 + t²)² dt, split where the lobe lives so quad resolves it.
    """
    dist = DISTRIBUTIONS[name]

    def f(t):
        c = 1.0 / math.sqrt(1.0 + t * t)
        return float(dist.D(jnp.asarray(t * t), jnp.asarray(c), r)) * 2 * math.pi * t / (1 + t * t) ** 2

    edges = [0.0] + [r * x for x in (0.5, 1, 2, 4, 8, 16, 64)] + [np.inf]
    total = sum(integrate.quad(f, a, b, epsabs=1e-13, epsrel=1e-12, limit=200)[0]
                for a, b in zip(edges[:-1], edges[1:]))
    assert abs(total - 1.0) < D_NORMALIZATION, total


def test_gaussian_is_beckmann_with_alpha_sqrt2_sigma():
    t2 = jnp.linspace(0, 3, 7)
    c = 1 / jnp.sqrt(1 + t2)
    s = 0.2
    np.testing.assert_allclose(np.asarray(DISTRIBUTIONS["gaussian"].D(t2, c, s)),
                               np.asarray(DISTRIBUTIONS["beckmann"].D(t2, c, math.sqrt(2) * s)),
                               rtol=1e-13)


def test_trig_once_equals_plain_trig_under_jit_vmap_and_grad(rng, monkeypatch):
    """The cond boundary that stops XLA recomputing sines and cosines changes no value or
    derivative, whether the angles are batched by vmap or not, and for empty batches."""
    import jax

    import pbrdf_fit as pf
    from pbrdf_fit.physics import geometry as geo

    m = pf.model("beckmann_smith")
    p = {"n": jnp.asarray(1.5), "k": jnp.asarray(0.1), "alpha": jnp.asarray(0.3)}
    ang = [jnp.asarray(rng.uniform(0, 1.5, (7, 5))) for _ in range(3)]

    def run():
        f = jax.jit(m.evaluate)
        v = jax.vmap(lambda a, b, c: m.evaluate(p, a, b, c))(*ang)
        g = jax.grad(lambda q: jnp.sum(m.evaluate(q, *ang)))(p)
        e = f(p, jnp.zeros(0), jnp.zeros(0), jnp.zeros(0))
        return np.asarray(f(p, *ang)), np.asarray(v), {k: float(x) for k, x in g.items()}, e.shape

    once = run()
    monkeypatch.setattr(geo, "_trig_once", geo._trig)
    plain = run()
    # the fused loops differ, so operation order (and FMA contraction) may differ: round-off only
    atol = 1e-14 * np.abs(plain[0]).max()
    np.testing.assert_allclose(once[0], plain[0], rtol=1e-13, atol=atol)
    np.testing.assert_allclose(once[1], plain[1], rtol=1e-13, atol=atol)
    for k in p:
        assert once[2][k] == pytest.approx(plain[2][k], rel=1e-12)
    assert once[3] == plain[3] == (0, 4, 4)
