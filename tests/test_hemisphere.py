"""Hemispherical integrals: closed forms, SCATMECH brute force, hard cases, emissivity forms."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

import pbrdf_fit as pf
from pbrdf_fit.hemisphere import first_row_fixed, polarized_bound
from pbrdf_fit.hemisphere.emissivity import emissivity_column_form
from pbrdf_fit.hemisphere.quadrature import integrate_fixed
from pbrdf_fit.physics import fresnel
from conftest import REFERENCE
from reference_impl import brute_force_first_row

THETAS = np.radians([0.0, 10.0, 30.0, 60.0, 75.0, 85.0])


def test_lambertian_dhr_closed_form_and_numeric():
    m = pf.model("priest_germer", bulk=("lambertian",))
    p = dict(n=1.5, k=0.0, sigma=0.1, rho_L=0.73)
    # closed form inside the driver
    r = np.asarray(first_row_fixed(m, p, THETAS, order=8)) - np.asarray(
        integrate_fixed(m, p, THETAS, "half_vector", 8, ("specular",)))
    np.testing.assert_allclose(r[:, 0], 0.73, atol=1e-12)
    # the same from numeric quadrature of the term itself
    num = np.asarray(integrate_fixed(m, p, THETAS, "gauss_legendre", 16, ("lambertian",)))
    np.testing.assert_allclose(num[:, 0], 0.73, atol=1e-12)
    assert np.abs(num[:, 1:]).max() < 1e-15


def test_volume_closed_form_matches_numeric():
    m = pf.model("priest_germer", bulk=("volume",))
    p = dict(n=1.5, k=0.0, sigma=0.1, rho_V=0.05)
    th = np.radians([0.0, 30.0, 60.0, 75.0])
    num = np.asarray(integrate_fixed(m, p, th, "gauss_legendre", 128, ("volume",)))[:, 0]
    mu = np.cos(th)
    closed = 4 * np.pi * 0.05 * (1 - mu * np.log1p(1 / mu))
    np.testing.assert_allclose(num, closed, rtol=0, atol=1e-10)
    assert abs(closed[0] - 3.856 * 0.05) < 1e-3 * 0.05  # DESIGN's 3.856 ρV at normal incidence
    r = pf.hemispherical_reflectance(pf.model("beard_maxwell", polarized=False),
                                     dict(n=1.5, k=0.0, g=0.1, tau=0.3, omega=0.7, bias=0.0,
                                          rho_L=0.0, rho_V=0.05), th)
    np.testing.assert_allclose(np.asarray(r.value)[:, 0], closed, atol=1e-10)


@pytest.mark.parametrize("variant", ["scatmech", "baek"])
def test_polarized_bulk_closed_form_matches_numeric(variant):
    m = pf.model("priest_germer", bulk=("polarized_bulk",), bulk_variant=variant)
    p = dict(n=1.5, k=0.0, sigma=0.1, rho_B=0.8)
    th = np.radians([0.0, 30.0, 60.0, 80.0])
    num = np.asarray(integrate_fixed(m, p, th, "gauss_legendre", 96, ("polarized_bulk",)))
    from pbrdf_fit.hemisphere.closed_forms import CLOSED_FORMS

    closed = np.asarray(CLOSED_FORMS["polarized_bulk"](m.term("polarized_bulk"),
                                                       {k: jnp.asarray(v) for k, v in p.items()},
                                                       jnp.asarray(th)))
    np.testing.assert_allclose(num, closed, rtol=0, atol=1e-10)
    assert closed[0, 1] == 0 and np.all(closed[1:, 1] < 0)  # p-polarized off normal


@pytest.fixture(scope="module")
def scatmech_dhr():
    return pd.read_csv(REFERENCE / "scatmech_dhr.csv")


def test_dhr_against_scatmech_brute_force(scatmech_dhr):
    """Issue #3: DHR of SCATMECH Facet / Shadowed (TS) facet models to 1e-6 (frozen brute force)."""
    worst = 0.0
    for (label, n, k, s), grp in scatmech_dhr.groupby(["model", "n", "k", "s"]):
        shadow = "torrance_sparrow" if label == "facet_ts" else "none"
        m = pf.model("beckmann_smith", shadowing=shadow)
        th = np.radians(grp["theta_i_deg"].to_numpy())
        r, err = pf.hemispherical_reflectance(m, dict(n=n, k=k, alpha=s), th, rtol=1e-8)
        rel = np.abs(np.asarray(r)[:, 0] / grp["r0"].to_numpy() - 1)
        assert np.all(rel < 1e-6), (label, n, k, s, rel)
        assert np.all(np.abs(np.asarray(r)[:, 1] - grp["r1"].to_numpy()) < 1e-6)
        worst = max(worst, rel.max())
    assert len(scatmech_dhr) == 60


@pytest.mark.parametrize("sigma,theta_deg", [(0.005, 30.0), (0.005, 89.9), (0.05, 89.9),
                                             (0.5, 89.9)])
@pytest.mark.parametrize("N", [1.5 + 0j, 1.2 + 7j])
def test_hard_cases_meet_requested_tolerance(sigma, theta_deg, N):
    """Near-specular and grazing: the requested rtol is met against an independent brute force."""
    m = pf.model("priest_germer", shadowing="smith_correlated")
    p = dict(n=N.real, k=N.imag, sigma=sigma)
    ti = math.radians(theta_deg)
    res = pf.hemispherical_reflectance(m, p, ti, rtol=1e-6)
    r = np.asarray(res.value)
    assert np.all(np.isfinite(r)) and res.converged
    ref_lo = brute_force_first_row(m, p, ti, math.sqrt(2) * sigma, 96)
    ref = brute_force_first_row(m, p, ti, math.sqrt(2) * sigma, 192)
    assert abs(ref[0] - ref_lo[0]) < 1e-8 * ref[0]  # the reference itself is converged
    assert abs(r[0] - ref[0]) <= 1e-6 * ref[0], (r[0], ref[0], res.order)
    # and the reported error estimate is honest (≥ the actual error, up to round-off)
    assert abs(r[0] - ref[0]) <= max(float(np.asarray(res.error)[0]), 1e-13)


def test_smooth_surface_emissivity_limit():
    m = pf.model("priest_germer")
    th = np.radians([10.0, 40.0, 70.0])
    N = 1.5 + 0j
    MR = np.asarray(fresnel.reflection_mueller(jnp.asarray(N), jnp.cos(jnp.asarray(th))))
    expected = np.stack([1 - MR[:, 0, 0], -MR[:, 0, 1], 0 * th, 0 * th], -1)
    errs = []
    for sigma in (1e-2, 1e-3):
        e, err = pf.emissivity(m, dict(n=1.5, k=0.0, sigma=sigma), th, rtol=1e-10)
        errs.append(np.abs(np.asarray(e) - expected).max())
    assert errs[1] < 1e-5 and errs[1] < errs[0] / 50, errs
    assert np.all(np.asarray(e)[:, 1] < 0)  # dielectric: p-polarized emission (e1 < 0)


@pytest.mark.parametrize("preset,opts,params", [
    ("ggx_smith", dict(bulk=("lambertian", "polarized_bulk")),
     dict(n=1.5, k=0.0, alpha=0.35, rho_L=0.2, rho_B=0.5)),
    ("beckmann_smith", {}, dict(n=1.2, k=7.0, alpha=0.4)),
])
def test_column_and_row_forms_agree(preset, opts, params):
    m = pf.model(preset, **opts)
    th = np.radians([10.0, 40.0, 70.0])
    e_row, _ = pf.emissivity(m, params, th, rtol=1e-11)
    p = {k: jnp.asarray(v) for k, v in params.items()}
    e_col = np.asarray(emissivity_column_form(m, p, jnp.asarray(th), order=256))
    np.testing.assert_allclose(np.asarray(e_row), e_col, atol=1e-8, rtol=0)
    assert np.all(np.asarray(e_row)[:, 1] < 0)


def test_batched_over_theta_wavelength_and_parameters():
    m = pf.model("priest_germer_shadowed")
    th = np.radians([0.0, 45.0, 80.0])[:, None]
    wl = np.array([0.4, 0.6])[None, :]
    p = dict(n=np.array([1.4, 1.6]), k=0.0, sigma=0.2, rho_L=0.3)
    # one fixed order for both: batching must not change the arithmetic (agreement to round-off)
    r, err = pf.hemispherical_reflectance(m, p, th, wl, order=64)
    assert np.shape(r) == (3, 2, 4) and np.shape(err) == (3, 2, 4)
    r1, _ = pf.hemispherical_reflectance(m, dict(p, n=1.6), th[2, 0], order=64)
    assert abs(float(np.asarray(r)[2, 1, 0]) - float(np.asarray(r1)[0])) < 1e-13


def test_polarized_bound_formula():
    r = np.array([[0.9, 0.1, 0.05, 0.0]])
    assert abs(polarized_bound(r)[0] - (0.9 + math.hypot(0.1, 0.05))) < 1e-15


def test_bad_requests_raise():
    m = pf.model("priest_germer")
    p = dict(n=1.5, k=0.0, sigma=0.1)
    with pytest.raises(pf.ModelError, match="quadrature rule"):
        pf.hemispherical_reflectance(m, p, 0.3, rule="simpson")
    with pytest.raises(pf.ModelError, match="theta_i"):
        pf.hemispherical_reflectance(m, p, 1.7)
    with pytest.raises(pf.ModelError, match="rtol"):
        pf.hemispherical_reflectance(m, p, 0.3, rtol=0, atol=0)
    mb = pf.model("priest_germer", bulk=("lambertian",))
    r = pf.hemispherical_reflectance(mb, dict(p, rho_L=0.2), 0.3, rule="half_vector")
    assert r.rule == "half_vector"


@pytest.mark.parametrize("preset", list(pf.PRESETS))
def test_dhr_gradients_finite_for_every_preset(preset):
    """Zero-width bands, h on the normal, the V-groove cuts and the Maxwell–Beard cusp must not
    leak NaN into gradients (θ = 0 exactly, oblique, 89.999°). Jitted, as every caller runs it
    (eagerly, each of the 7 presets took 15-50 s of op-by-op dispatch)."""
    from model_cases import params_for

    m = pf.model(preset)
    th = jnp.radians(jnp.array([0.0, 60.0, 89.999]))

    def f(p):
        return jnp.sum(first_row_fixed(m, p, th, order=8)[..., :2])

    # one compiled program for the values and the gradient (a separate value kernel compiled
    # the whole rule a second time)
    f_and_grad = jax.jit(jax.value_and_grad(f))
    p0 = {k: jnp.asarray(v) for k, v in params_for(m).items()}
    g = f_and_grad(p0)[1]
    assert all(np.isfinite(float(v)) for v in g.values()), g
    # and they are the derivatives: central differences of the same rule (interior parameters)
    h = 1e-6
    for k in ("n", "sigma", "alpha", "g"):
        if k in p0:
            fd = (float(f_and_grad({**p0, k: p0[k] + h})[0])
                  - float(f_and_grad({**p0, k: p0[k] - h})[0])) / (2 * h)
            assert abs(float(g[k]) - fd) < 1e-5 * max(1.0, abs(fd)), (k, float(g[k]), fd)


@pytest.mark.parametrize("preset,params", [
    ("priest_germer_shadowed", dict(n=1.5, k=0.0, sigma=0.1, rho_L=0.3)),   # V-groove: 4 φ panels
    ("ggx_smith", dict(n=1.2, k=7.0, alpha=0.3)),
])
def test_every_order_runs_through_one_compiled_tile_kernel(preset, params):
    """The adaptive driver's tiles (nodes as data) give the fixed-order rule to round-off, and
    climbing the order ladder compiles nothing after the first order (issue: compile once)."""
    from pbrdf_fit._jax import compile_stats
    from pbrdf_fit.hemisphere.quadrature import integrate_fixed, integrate_tiled

    m = pf.model(preset)
    ti = jnp.radians(jnp.linspace(0.0, 89.9, 16))
    p = {k: jnp.asarray(v) for k, v in params.items() if k != "rho_L"}
    integrate_tiled(m, p, ti, "half_vector", 8, ("specular",)).block_until_ready()
    before = compile_stats()
    tiled = {o: np.asarray(integrate_tiled(m, p, ti, "half_vector", o, ("specular",)))
             for o in (16, 32, 64)}
    assert compile_stats()["compiles"] == before["compiles"]
    fixed = jax.jit(integrate_fixed, static_argnums=(0, 3, 4, 5))   # op by op: ~3x slower
    for o, t in tiled.items():
        ref = np.asarray(fixed(m, p, ti, "half_vector", o, ("specular",)))
        np.testing.assert_allclose(t, ref, rtol=1e-13, atol=1e-15)


def test_padded_batches_integrate_only_their_real_points():
    """A batch padded to its bucket is cut into pieces of the chunk or 16·8ᵏ points covering its
    real points only: 184 points padded to 1024 cost 192 evaluations, never past the batch, and
    the kernel sees at most one shape per size class (compile once)."""
    from pbrdf_fit.hemisphere.dhr import bucket_size
    from pbrdf_fit.hemisphere.quadrature import _pieces

    assert _pieces(1024, 1024, 184) == [(0, 128)] + [(a, a + 16) for a in range(128, 192, 16)]
    for n_real in range(1, 3000, 7):
        n = bucket_size(n_real)
        for chunk in (16, 256, 1024, 4096):
            chunk = min(chunk, n)
            pieces = _pieces(n, chunk, n_real)
            starts = [a for a, _ in pieces]
            assert starts[0] == 0 and all(b == a2 for (_, b), a2 in zip(pieces, starts[1:]))
            sizes = [b - a for a, b in pieces]
            assert set(sizes) <= {chunk, 16, 128, 1024}
            assert all(sizes.count(s) < 8 for s in set(sizes) if s != chunk)
            assert n_real <= pieces[-1][1] <= min(n, -(-n_real // 16) * 16)
