"""The sampler's boundary at the angles the posterior can reach (pbrdf_fit.fit.sampler_bound)."""

import types

import jax
import numpy as np
import pytest

from pbrdf_fit.errors import FitError
from pbrdf_fit.fit import sampler_bound
from pbrdf_fit.fit.likelihood import LikelihoodOptions
from fit_cases import GLOSSY_PRIORS, glossy_fit

@pytest.fixture(scope="module")
def fitted():
    return glossy_fit()


def _dense(obj, u):
    hess = np.asarray(jax.hessian(obj.logpost_fn)(u, obj.arrays))
    jac = np.asarray(jax.jacfwd(obj.constraints_fn)(u, obj.arrays, obj.bound_slots))[:obj.n_bound]
    return hess, jac


def test_laplace_sigma_of_the_bound_matches_the_dense_computation(fitted):
    """σ_g² = J (−H)⁻¹ Jᵀ with H from jax.hessian and J from jax.jacfwd (the module: central
    differences of the compiled gradient and a Cholesky solve)."""
    obj, u = fitted
    g, sigma = sampler_bound.laplace_bound_sigma(obj, u)
    hess, jac = _dense(obj, u)
    assert np.all(np.linalg.eigvalsh(hess) < 0)                     # an interior maximum
    dense = np.sqrt(np.diag(jac @ np.linalg.inv(-hess) @ jac.T))
    np.testing.assert_allclose(sigma, dense, rtol=1e-4, atol=1e-12)
    np.testing.assert_allclose(g, obj.constraint_values(u)[:obj.n_bound], rtol=1e-12, atol=1e-14)


def test_a_coordinate_pinned_on_its_prior_bound_spreads_by_its_gradient():
    """ρ_L's prior ends below the truth: the MAP sits on it, the gradient pushing outwards. Its
    truncated spread is 1/|∂ log p/∂ρ_L|; the other coordinates keep their Laplace covariance."""
    obj, u = glossy_fit({**GLOSSY_PRIORS, "rho_L": {"prior": "uniform", "lower": 0.0, "upper": 0.45}})
    i = [e.param for e in obj.space.entries].index("rho_L")
    assert u[i] == 0.45
    grad = obj.logpost(u)[1]
    assert grad[i] > 1e3                                             # leaning on the bound
    g, sigma = sampler_bound.laplace_bound_sigma(obj, u)
    hess, jac = _dense(obj, u)
    rest = np.arange(u.size) != i
    inner = np.diag(jac[:, rest] @ np.linalg.inv(-hess[np.ix_(rest, rest)]) @ jac[:, rest].T)
    np.testing.assert_allclose(sigma ** 2, inner + (jac[:, i] / grad[i]) ** 2, rtol=1e-4)


def test_the_sampler_drops_only_angles_out_of_reach_and_keeps_the_same_density(fitted):
    obj, u = fitted
    grid = np.asarray(obj.options.theta_grid_deg)
    g, sigma = sampler_bound.laplace_bound_sigma(obj, u)
    distance = (-g / sigma)[:grid.size]
    density, rec = sampler_bound.sampler_density(obj, u)
    reach = obj.options.sampler_sigmas
    expect = (distance < reach)
    assert rec["mode"] == "active" and rec["theta_deg"] == grid[expect].tolist()
    assert rec["dropped_deg"] == grid[~expect].tolist() and rec["dropped_deg"]       # some dropped
    assert rec["min_distance_sigmas_dropped"] >= reach
    assert density.objective.bound_slots["theta"].size == expect.sum()               # no padding
    # inside the reached region the densities agree: same likelihood, same prior
    U = u[None, :] + 1e-4 * np.random.default_rng(0).standard_normal((6, u.size))
    full, _ = obj.sampler_density().batch_logprob(U)
    cheap, _ = density.batch_logprob(U)
    assert np.all(np.isfinite(full))
    np.testing.assert_allclose(cheap, full, rtol=1e-12)
    everything, rec_all = sampler_bound.sampler_density(obj, u, mode="all")
    assert everything.objective is obj and rec_all["dropped_deg"] == []
    # the sampler-order correction follows its angles
    off = np.arange(obj.n_bound, dtype=float)
    sub, _ = sampler_bound.sampler_density(obj, u, off)
    slots = obj.bound_slots["theta"].size
    np.testing.assert_array_equal(sub.bound_offset, off.reshape(-1, slots)[:, :grid.size][:, expect].ravel())


def _out_of_reach(monkeypatch):
    """Make the Laplace step report every angle far from its limit (g − 1, σ = 1e-9)."""
    real = sampler_bound.laplace_bound_sigma

    def far(obj, u):
        g, _ = real(obj, u)
        return g - 1.0, np.full_like(g, 1e-9)
    monkeypatch.setattr(sampler_bound, "laplace_bound_sigma", far)


def test_a_posterior_that_reaches_no_angle_samples_without_a_bound(fitted, monkeypatch):
    obj, u = fitted
    _out_of_reach(monkeypatch)
    density, rec = sampler_bound.sampler_density(obj, u, np.arange(obj.n_bound, dtype=float))
    assert rec["theta_deg"] == [] and rec["dropped_deg"] == list(obj.options.theta_grid_deg)
    sub = density.objective
    assert sub.n_bound == 0 and sub.n_constraints == 0 and not sub.options.bound
    assert density.bound_offset.shape == (0,)
    U = u[None, :] + 1e-4 * np.random.default_rng(3).standard_normal((5, u.size))
    U[-1, [e.param for e in obj.space.entries].index("rho_L")] += 0.1    # beyond the bound
    full, _ = obj.sampler_density().batch_logprob(U)
    cheap, _ = density.batch_logprob(U)
    ok = np.isfinite(full)
    assert ok[:-1].all() and not ok[-1] and np.all(np.isfinite(cheap))
    np.testing.assert_allclose(cheap[ok], full[ok], rtol=1e-12)


def test_draws_that_break_a_left_out_angle_are_caught_and_sampled_again(monkeypatch):
    """The Laplace reach is an approximation: told that no angle is reachable (false here: the
    MAP of this coat sits on its grazing bound), the sampler draws without a bound, the check on
    the kept draws finds draws beyond it, and the posterior is sampled again with every angle.
    (The fit's default orders: at the fixture's order 8 the MAP is infeasible for the sampler's
    order-4 bound even after its correction, so no walker could start.)"""
    obj, u = glossy_fit(GLOSSY_PRIORS, order=16, sampler_order=8)
    offset = obj.calibrate_margin(u).sampler_offset
    _out_of_reach(monkeypatch)
    density, rec = sampler_bound.sampler_density(obj, u, offset, nwalkers=8)
    assert rec["theta_deg"] == [] and density.objective.n_bound == 0
    smp, rec = sampler_bound.sample_within_reach(obj, u, density, rec, offset, max_steps=40,
                                                 nwalkers=8, check_every=20, progress=False)
    first = rec["resampled"]["first"]
    assert first["theta_deg"] == [] and first["draws"]["violations"] > 0
    assert first["draws"]["draws_checked"] <= sampler_bound.DRAWS_CHECKED
    assert "broke the bound" in rec["resampled"]["reason"] and rec["resampled"]["first_seconds"] > 0
    assert rec["mode"] == "all" and rec["dropped_deg"] == [] and "draws" not in rec
    assert smp.steps == 40 and smp.resumed_from == 0
    # the second chain keeps to the bound: the same check finds nothing
    assert sampler_bound.bound_on_draws(obj, smp.chain[20:])["violations"] == 0


def test_the_second_chain_gets_what_is_left_of_the_time_budget(monkeypatch):
    """Both chains share ``max_seconds``: after a first chain of 70 s of a 100 s budget the
    second gets 30 s; after one that used it all, RESAMPLE_MIN_BUDGET of it (not a fresh 100 s)."""
    import importlib

    sample_mod = importlib.import_module("pbrdf_fit.fit.sample")   # pbrdf_fit.fit is also fit()
    calls = []

    def fake(density, u, **kw):
        calls.append(kw)
        return types.SimpleNamespace(seconds=spent, chain=np.zeros((4, 2, 1)))

    monkeypatch.setattr(sample_mod, "sample_posterior", fake)
    monkeypatch.setattr(sampler_bound, "bound_on_draws",
                        lambda obj, draws, **kw: {"violations": 1, "draws_checked": 8, "max_g": 0.1})
    monkeypatch.setattr(sampler_bound, "sampler_density", lambda *a, **kw: (None, {"dropped_deg": []}))
    monkeypatch.setattr(importlib.import_module("pbrdf_fit.fit.diagnostics"), "kept_draws",
                        lambda smp: (smp.chain, None))
    obj = types.SimpleNamespace(space=types.SimpleNamespace(ndim=1))
    for spent, second in ((70.0, 30.0), (150.0, 100.0 * sampler_bound.RESAMPLE_MIN_BUDGET)):
        calls.clear()
        _, rec = sampler_bound.sample_within_reach(obj, np.zeros(1), None, {"dropped_deg": [40.0]},
                                                   None, max_seconds=100.0, nwalkers=2)
        assert [c["max_seconds"] for c in calls] == [100.0, second]
        assert calls[1]["resume"] is False and rec["resampled"]["max_seconds"] == second


def test_a_posterior_without_curvature_keeps_every_angle(fitted, monkeypatch):
    obj, u = fitted
    saddle = types.SimpleNamespace(constraint_values=obj.constraint_values, n_bound=obj.n_bound,
                                   space=obj.space,
                                   logpost=lambda v: (0.0, np.concatenate([[v[0]], -v[1:]])))
    assert sampler_bound.laplace_bound_sigma(saddle, u)[1] is None
    monkeypatch.setattr(sampler_bound, "laplace_bound_sigma", lambda o, v: (None, None))
    density, rec = sampler_bound.sampler_density(obj, u)
    assert density.objective is obj and rec["mode"] == "all" and "not negative definite" in rec["reason"]


@pytest.mark.parametrize("bad", [{"sampler_angles": "some"}, {"sampler_sigmas": 0.0},
                                 {"sampler_sigmas": float("inf")}, {"sampler_sigmas": True}])
def test_bad_sampler_bound_options_are_refused(bad):
    with pytest.raises(FitError, match=next(iter(bad))):
        LikelihoodOptions(**bad)


def test_the_sampler_density_runs_one_compiled_shape_for_every_batch(fitted):
    """The screen, the walkers' ball, an ensemble and a half-ensemble have different row counts;
    every one runs the same compiled chunk (padding rows never leak into the values)."""
    from pbrdf_fit._jax import compile_stats
    from pbrdf_fit.fit.likelihood import SAMPLER_CHUNK, sampler_chunk

    obj, u = fitted
    U = u[None, :] + 1e-3 * np.random.default_rng(1).standard_normal((2 * SAMPLER_CHUNK + 1, u.size))
    one_by_one = np.array([obj.batch_logprob(row[None, :])[0][0] for row in U])
    before = compile_stats()
    for n in (SAMPLER_CHUNK, 3, 2 * SAMPLER_CHUNK + 1):
        val, nan = obj.batch_logprob(U[:n])
        assert val.shape == (n,) and not nan.any()
        np.testing.assert_allclose(val, one_by_one[:n], rtol=1e-12)
    assert compile_stats()["compiles"] == before["compiles"]
    # the sampler's density follows its ensemble: half of it, a multiple of 8 rows
    assert [sampler_chunk(n) for n in (12, 16, 32, 34, 50)] == [8, 8, 16, 24, 32]
    dens = obj.sampler_density(nwalkers=16)
    val, _ = dens.batch_logprob(U[:11])
    assert dens.chunk == 8
    np.testing.assert_allclose(val, one_by_one[:11], rtol=1e-12)


def _paint_at_truth(**options):
    from fit_cases import PAINT_TRUTH, two_wavelength_paint

    obj = two_wavelength_paint({"dhr": "data", "bound": False, **options})   # PG: no shadowing
    return obj, np.asarray(obj.space.to_u([PAINT_TRUTH[e.param] for e in obj.space.entries]))


def test_the_sampler_dhr_term_uses_the_lowest_order_within_its_tolerance():
    """Against the adaptive DHR (rtol 1e-10), the chosen order's error is within
    sampler_dhr_tol · σ at both wavelengths and every cheaper candidate's is not; the sampler's
    density then moves by at most what that error can move a Gaussian term."""
    from pbrdf_fit.hemisphere.dhr import first_row_fixed_jit, hemispherical_reflectance

    obj, u = _paint_at_truth()
    order, rec = sampler_bound.sampler_dhr_order(obj, u)
    d, tol = obj.data, obj.options.sampler_dhr_tol
    p = obj.space.params_numpy(u)
    exact = np.asarray(hemispherical_reflectance(obj.model, p, d.dhr_theta_i, rtol=1e-10).value)[:, 0]

    def err(o):
        value = np.asarray(first_row_fixed_jit(obj.model, p, d.dhr_theta_i, "gauss_legendre", o))[:, 0]
        return np.max(np.abs(value - exact) / d.dhr_sigma)

    assert order < obj.options.dhr_order and rec["order"] == order
    assert err(order) <= tol
    assert all(err(o) > tol for o in sampler_bound.DHR_ORDERS if o < order)
    density, record = sampler_bound.sampler_density(obj, u, mode="all")
    assert record["dhr"]["order"] == order and density.objective.options.dhr_order == order
    U = u[None, :] + 1e-4 * np.random.default_rng(2).standard_normal((4, u.size))
    full, cheap = obj.batch_logprob(U)[0], density.batch_logprob(U)[0]
    assert np.all(np.isfinite(full)) and np.all(np.isfinite(cheap))
    r = np.abs(exact - d.dhr) / d.dhr_sigma
    assert np.all(np.abs(cheap - full) <= np.sum(r + 1.0) * 2 * tol + 2 * tol ** 2)


def test_the_sampler_dhr_order_stays_without_a_dhr_term_or_a_tolerance(fitted):
    obj, u = fitted                                                   # dhr: none
    assert sampler_bound.sampler_dhr_order(obj, u) == (obj.options.dhr_order, None)
    paint, v = _paint_at_truth(sampler_dhr_tol=0.0)
    assert sampler_bound.sampler_dhr_order(paint, v) == (paint.options.dhr_order, None)
    with pytest.raises(FitError, match="sampler_dhr_tol"):
        LikelihoodOptions(sampler_dhr_tol=-1.0)


def test_only_a_left_out_angle_counts_as_a_reason_to_sample_again():
    """A draw over the optimizer's bound at an angle the sampler evaluated (its cheaper order's
    calibration residual) is recorded, not counted: sampling again with every angle cannot change
    it. One over it at a left-out angle is counted, with its angle and wavelength."""
    from types import SimpleNamespace

    theta = np.deg2rad([40.0, 68.0, 70.0, 70.0])             # the last slot: padding
    g_of = {0: np.array([-0.5, 1e-7, -0.1, -1.0]), 1: np.array([2e-3, -0.2, -0.1, -1.0])}
    obj = SimpleNamespace(space=SimpleNamespace(ndim=1), n_bound=4,
                          bound_slots={"theta": theta}, data=SimpleNamespace(wavelengths=np.array([0.633])),
                          constraint_values=lambda u: g_of[int(u[0])])
    first = sampler_bound.bound_on_draws(obj, np.zeros((5, 1)), left_out_deg=[40.0])
    assert first["violations"] == 0 and first["max_g_evaluated"] == 1e-7
    second = sampler_bound.bound_on_draws(obj, np.ones((5, 1)), left_out_deg=[40.0])
    assert second["violations"] == 5 and second["worst_theta_deg"] == 40.0
    assert second["worst_wavelength_um"] == 0.633
    assert sampler_bound.bound_on_draws(obj, np.zeros((5, 1)))["violations"] == 5   # every angle


def test_the_laplace_start_reads_the_maps_kernel_and_gets_the_batched_values(fitted):
    """The sampler density's smooth points come from the MAP objective's own value-and-gradient
    kernel, one point per call: the same values and gradients as the batched smooth density, and
    nothing new compiled when the MAP's kernel is loaded."""
    from pbrdf_fit._jax import compile_stats

    obj, u = fitted
    density, _ = sampler_bound.sampler_density(obj, u)
    U = u[None, :] + 1e-3 * np.random.default_rng(1).standard_normal((2 * u.size + 1, u.size))
    obj.logpost(u)                                        # the MAP's kernel, as after find_map
    before = compile_stats()["compiles"]
    val, grad = density.smooth_logprob_points(U)
    assert compile_stats()["compiles"] == before
    bval, bgrad = density.batch_smooth_logprob(U)
    np.testing.assert_allclose(val, bval, rtol=1e-12)
    np.testing.assert_allclose(grad, bgrad, rtol=1e-10, atol=1e-10 * np.max(np.abs(bgrad)))
