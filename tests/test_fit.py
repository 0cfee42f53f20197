"""Fitting: inject-recover, calibration of credible intervals, prior recovery, resume, bad input."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import stats

import pbrdf_fit as pf
from pbrdf_fit.errors import FitError
from pbrdf_fit.fit.sample import ChainFile
from pbrdf_fit.fit import (FitResult, LikelihoodOptions, Objective, ParameterSpace, fit, fit_data, prepare,
                           find_map, sample_posterior)

from fit_cases import PAINT, PAINT_PRIORS, PAINT_TRUTH, synthetic_table, two_wavelength_paint

FAST = dict(bound=False, dhr="none")  # no hemispherical integrals: the statistics tests stay fast
METAL = ("ggx_smith", {})
METAL_TRUTH = dict(n=1.45, k=7.5, alpha=0.12)
METAL_PRIORS = dict(n={"prior": "uniform", "lower": 0.1, "upper": 5.0},
                    k={"prior": "uniform", "lower": 1.0, "upper": 15.0},
                    alpha={"prior": "log_uniform", "lower": 0.01, "upper": 1.0, "shared": True})
ELEMENTS = ("m01", "m22", "m23")


def _objective(case, truth, priors, rng, options=FAST):
    preset, opts = case
    model = pf.model(preset, **opts)
    table = synthetic_table(model, truth, 0.6328, rng, elements=ELEMENTS)
    data = fit_data(table)
    space = ParameterSpace(model, data.wavelengths, priors)
    return Objective(model, space, data, LikelihoodOptions(**options)), model


def _posterior(obj, seed, steps=1500):
    mp = find_map(obj, seed=seed, n_starts=3, n_screen=32)
    assert mp.feasible and np.isfinite(mp.logpost)
    smp = sample_posterior(obj, mp.u, seed=seed, max_steps=steps, progress=False, nwalkers=24)
    burn, thin = smp.burn_thin()
    X = np.asarray(obj.space.natural(smp.chain[burn::thin].reshape(-1, obj.space.ndim)))
    return mp, X


@pytest.mark.parametrize("case, truth, priors", [(PAINT, PAINT_TRUTH, PAINT_PRIORS),
                                                 (METAL, METAL_TRUTH, METAL_PRIORS)],
                         ids=["glossy_paint", "metal"])
def test_inject_recover_map_within_two_sigma(case, truth, priors):
    rng = np.random.default_rng(7)
    obj, _ = _objective(case, truth, priors, rng)
    mp, X = _posterior(obj, seed=1)
    x_map = np.asarray(obj.space.natural(mp.u))
    sd = X.std(axis=0)
    for i, e in enumerate(obj.space.entries):
        assert abs(x_map[i] - truth[e.param]) < 2 * sd[i], (e.label, x_map[i], truth[e.param], sd[i])


# the calibration of credible intervals over 50 data sets is benchmarks/calibration.py (minutes)


def test_zero_likelihood_returns_the_prior():
    rng = np.random.default_rng(3)
    priors = dict(n={"prior": "truncated_normal", "mu": 1.5, "sd": 0.2, "lower": 1.0, "upper": 2.5},
                  k={"prior": "uniform", "lower": 0.0, "upper": 0.3},
                  sigma={"prior": "log_uniform", "lower": 0.02, "upper": 1.0, "shared": True},
                  rho_L={"prior": "uniform", "lower": 0.0, "upper": 1.0})
    obj, _ = _objective(PAINT, PAINT_TRUTH, priors, rng, options=dict(FAST, tempering=0.0))
    mp = find_map(obj, n_starts=1)
    smp = sample_posterior(obj, mp.u, seed=5, max_steps=4000, progress=False, nwalkers=32,
                           init_scale=0.3)
    burn, thin = smp.burn_thin()
    X = np.asarray(obj.space.natural(smp.chain[burn::max(thin, 20)].reshape(-1, obj.space.ndim)))
    refs = {"n": stats.truncnorm(-2.5, 5.0, loc=1.5, scale=0.2), "k": stats.uniform(0, 0.3),
            "sigma": stats.loguniform(0.02, 1.0), "rho_L": stats.uniform(0, 1)}
    for i, e in enumerate(obj.space.entries):
        assert stats.kstest(X[:, i], refs[e.param].cdf).pvalue > 0.01, e.label


def test_fit_result_round_trips_through_netcdf(tmp_path):
    rng = np.random.default_rng(11)
    model = pf.model(*PAINT[:1], **PAINT[1])
    table = synthetic_table(model, PAINT_TRUTH, 0.6328, rng, elements=ELEMENTS)
    res = fit(table, PAINT[0], PAINT_PRIORS, model_options=PAINT[1], likelihood=FAST,
              sampler=dict(max_steps=300, nwalkers=16), n_check_draws=0, progress=False)
    assert res.feasible and res.idata is not None and "posterior" in res.idata.groups()
    assert res.suitability.results and res.ppc["f00"]["n"] == len(table)
    path = res.save(tmp_path / "fit.nc")
    back = FitResult.load(path)
    assert back.record() == res.record()
    # fit.nc is a complete arviz record: the posterior holds every draw the convergence table
    # judged, so arviz on the reloaded file reproduces it
    import arviz as az

    post = back.idata.posterior
    assert post.attrs["inference_library"] == "emcee" and "inference_library_version" in post.attrs
    rhat, ess = az.rhat(back.idata), az.ess(back.idata, method="bulk")
    for label, row in res.convergence.items():
        name, _, wl = label.partition("@")
        sel = {"wavelength": float(wl)} if wl else {}
        assert float(rhat[name].sel(sel)) == pytest.approx(row["r_hat"], rel=1e-12)
        assert float(ess[name].sel(sel)) == pytest.approx(row["ess_bulk"], rel=1e-12)
    stats = back.idata.sample_stats
    assert set(stats.data_vars) >= {"lp", "accepted"} and stats.lp.shape == post.n.shape[:2]
    assert 0 < float(stats.accepted.mean()) < 1
    ll = back.idata.log_likelihood
    assert "selection" in ll.attrs and set(ll.draw.values) <= set(post.draw.values)
    assert "warmup_posterior" in back.idata.groups()
    np.testing.assert_array_equal(back.idata.posterior["n"].values, res.idata.posterior["n"].values)
    assert back.params_at(0.6328) == res.params_at(0.6328)


RESUME_SCRIPT = textwrap.dedent("""
    import sys, numpy as np
    sys.path.insert(0, {tests!r})
    import pbrdf_fit as pf
    pf.enable_x64()
    from test_fit import _objective, PAINT, PAINT_TRUTH, PAINT_PRIORS
    from pbrdf_fit.fit import find_map, sample_posterior
    obj, _ = _objective(PAINT, PAINT_TRUTH, PAINT_PRIORS, np.random.default_rng(5))
    mp = find_map(obj, n_starts=1)
    np.save({start!r}, mp.u)
    sample_posterior(obj, mp.u, backend_path={path!r}, max_steps=100000, check_every=10**9,
                     progress=False, nwalkers=16, seed=3)
""")


def test_killed_sampler_resumes_without_losing_steps(tmp_path):
    path, start = tmp_path / "chain.h5", tmp_path / "u.npy"
    tests = os.path.dirname(__file__)
    script = RESUME_SCRIPT.format(tests=tests, start=str(start), path=str(path))
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=tests)
    try:
        deadline = time.time() + 240
        saved = 0
        while time.time() < deadline and proc.poll() is None:
            time.sleep(0.5)
            if path.exists():
                try:   # reading locks the file: the sampler's ChainFile must wait, not die
                    saved = ChainFile(str(path), name="mcmc", read_only=True).iteration
                except (OSError, KeyError, FitError):
                    continue
                if saved >= 40:
                    break
        assert saved >= 40, f"the sampler subprocess did not save 40 steps (rc={proc.poll()})"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    before = ChainFile(str(path), name="mcmc", read_only=True)
    n_before, chain_before = before.iteration, before.get_chain()
    last = before.get_last_sample().coords
    obj, _ = _objective(PAINT, PAINT_TRUTH, PAINT_PRIORS, np.random.default_rng(5))
    res = sample_posterior(obj, np.load(start), backend_path=path, max_steps=n_before + 30,
                           check_every=10**9, progress=False, nwalkers=16, seed=3)
    assert res.resumed_from == n_before and res.steps == n_before + 30
    np.testing.assert_array_equal(res.chain[:n_before], chain_before)   # nothing saved is lost
    moved = np.any(res.chain[n_before] != last, axis=1)
    # each walker's first new position is its last saved one or a stretch-move proposal from it
    assert np.all(np.isfinite(res.log_prob[n_before:])) and moved.any()


def test_chain_file_waits_for_a_reader_instead_of_dying(tmp_path):
    """A second process reading the chain (a monitor, a report) locks the HDF5 file; a save waits."""
    path = tmp_path / "chain.h5"
    backend = ChainFile(str(path), name="mcmc")
    backend.reset(4, 2)
    hold = ("import h5py, sys, time; f = h5py.File(sys.argv[1], 'r'); print('open', flush=True); "
            "time.sleep(1.5); f.close()")
    proc = subprocess.Popen([sys.executable, "-c", hold, str(path)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "open"
        with backend.open("a") as f:       # emcee's own HDFBackend raises BlockingIOError here
            f["mcmc"].attrs["touched"] = 1
    finally:
        proc.communicate()
    assert proc.returncode == 0
    with ChainFile(str(path), name="mcmc", read_only=True).open() as f:
        assert f["mcmc"].attrs["touched"] == 1


def test_buffered_chain_file_matches_the_in_memory_chain_and_is_flushed_however_sampling_ends(tmp_path):
    """The sampler's file backend keeps the chain in memory and writes it in batches; the file
    (read by emcee's own HDFBackend) holds exactly the chain an in-memory run takes, and an error
    in the density still leaves every step taken before it in the file."""
    import emcee

    from pbrdf_fit.fit.sample import BufferedChainFile

    class Gauss:
        space = SimpleNamespace(ndim=2, bounds_u=lambda: (np.full(2, -np.inf), np.full(2, np.inf)))
        calls = [0]

        def batch_logprob(self, U):
            self.calls[0] += 1
            if self.calls[0] == self.fail_at:
                raise RuntimeError("density failed")
            return -0.5 * np.sum(np.asarray(U) ** 2, axis=1), np.zeros(len(U), bool)

    kw = dict(max_steps=60, check_every=10**9, progress=False, nwalkers=8, seed=4, init_scale=1.0)
    g = Gauss()
    g.fail_at = -1
    mem = sample_posterior(g, np.zeros(2), **kw)
    path = tmp_path / "chain.h5"
    b = BufferedChainFile(path, flush_seconds=3600.0)   # only the final flush writes
    b.reset(8, 2)
    assert b.file.iteration == 0
    filed = sample_posterior(g, np.zeros(2), backend_path=path, **kw)
    np.testing.assert_array_equal(filed.chain, mem.chain)
    h = emcee.backends.HDFBackend(str(path), name="mcmc", read_only=True)
    assert h.iteration == 60
    np.testing.assert_array_equal(h.get_chain(), mem.chain)
    np.testing.assert_array_equal(h.get_log_prob(), mem.log_prob)
    np.testing.assert_array_equal(h.accepted, mem.acceptance * 60)
    # resumed: the chain continues from the file's last step
    more = sample_posterior(g, np.zeros(2), backend_path=path, **{**kw, "max_steps": 80})
    assert more.resumed_from == 60 and more.steps == 80
    np.testing.assert_array_equal(more.chain[:60], mem.chain)
    # a density error after 15 more steps (the stretch move calls it twice a step): they are in the file
    g.calls[0], g.fail_at = 0, 31
    with pytest.raises(RuntimeError, match="density failed"):
        sample_posterior(g, np.zeros(2), backend_path=path, **{**kw, "max_steps": 200})
    assert emcee.backends.HDFBackend(str(path), name="mcmc", read_only=True).iteration == 95


def test_bad_input_raises_fit_error_before_long_work():
    rng = np.random.default_rng(1)
    model = pf.model(PAINT[0], **PAINT[1])
    table = synthetic_table(model, PAINT_TRUTH, 0.6328, rng)
    with pytest.raises(FitError, match=r"zero data points"):
        fit_data(table.iloc[:0])
    with pytest.raises(FitError, match=r"fit wavelength 1.06 µm has no goniometer data"):
        fit_data(table, wavelengths=[0.6328, 1.06])
    bad = table.copy()
    bad.loc[3, "f00"] = np.nan
    with pytest.raises(FitError, match=r"column 'f00' has a non-finite value"):
        fit_data(bad)
    priors = dict(PAINT_PRIORS)
    del priors["rho_L"]
    with pytest.raises(FitError, match=r"parameter\(s\) \['rho_L'\] have no prior"):
        fit(table, PAINT[0], priors, model_options=PAINT[1], likelihood=FAST, sampler=False)
    with pytest.raises(FitError, match=r"start lies outside the prior support for \['n@0.6328'\]"):
        fit(table, PAINT[0], PAINT_PRIORS, model_options=PAINT[1], likelihood=FAST, sampler=False,
            optimizer=dict(start=[3.0, 0.01, 0.15, 0.6]))
    with pytest.raises(FitError, match=r"does not overlap the model's domain"):
        fit(table, PAINT[0], dict(PAINT_PRIORS, k={"prior": "uniform", "lower": -2, "upper": -1}),
            model_options=PAINT[1], likelihood=FAST, sampler=False)
    with pytest.raises(FitError, match=r"likelihood: unknown option\(s\) \['noise_model'\]"):
        fit(table, PAINT[0], PAINT_PRIORS, model_options=PAINT[1], likelihood={"noise_model": "t"})
    neg = table.copy()
    neg.loc[0, "f00"] = 0.0
    with pytest.raises(FitError, match=r"log residuals need F00 > 0"):
        fit(neg, PAINT[0], PAINT_PRIORS, model_options=PAINT[1], likelihood=FAST, sampler=False)


def test_infeasible_dhr_constraint_is_reported_before_the_optimizer():
    """A lab DHR of 1.4 with a 1% uncertainty cannot be met by any physical parameter value."""
    rng = np.random.default_rng(1)
    model = pf.model(PAINT[0], **PAINT[1])
    data = fit_data(synthetic_table(model, PAINT_TRUTH, 0.6328, rng))
    data = type(data)(**{**data.__dict__, "dhr": np.array([1.4]), "dhr_sigma": np.array([0.01]),
                         "dhr_theta_i": float(np.deg2rad(8.0))})
    space = ParameterSpace(model, data.wavelengths, PAINT_PRIORS)
    obj = Objective(model, space, data, LikelihoodOptions(bound=False, dhr="constraint"))
    t = time.perf_counter()
    with pytest.raises(FitError, match=r"satisfies the constraints: they look infeasible"):
        find_map(obj)
    assert time.perf_counter() - t < 120


def test_coloured_constraint_jacobian_equals_the_dense_one():
    """One forward pass per parameter (not per coordinate) recovers the whole Jacobian: the
    coordinates of one parameter at different wavelengths never share a constraint row."""
    import jax

    obj = two_wavelength_paint(dict(bound=True, dhr="constraint", order=8, sampler_order=4))
    assert obj.space.ndim == 7 and obj._seeds.shape[0] == 4          # n, k, ρ_L per λ; σ shared
    u = obj.space.to_u([1.5, 1.6, 0.01, 0.05, 0.2, 0.5, 0.7])
    dense = np.asarray(jax.jit(jax.jacfwd(obj.constraints_fn))(u, obj.arrays, obj.bound_slots))
    g, jac = obj.constraints(u)
    assert jac.shape == dense.shape == (obj.n_constraints, 7) and np.all(np.isfinite(jac))
    np.testing.assert_allclose(jac, dense, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(g, obj.constraint_values(u), rtol=1e-12, atol=1e-14)  # round-off
    assert np.count_nonzero(dense * (1 - obj._jac_mask)) == 0


def test_map_skips_inactive_constraints_and_enforces_active_ones():
    """Constraints far from active: the unconstrained L-BFGS optimum is returned as is (the same
    optimum SLSQP with the constraints finds). A lab DHR the data disagree with makes the DHR
    constraint active: the result sits on it, feasible."""
    # (the Lambertian paint breaks r0 + |r⃗| ≤ 1 at grazing: the bound would be active)
    obj = two_wavelength_paint(dict(bound=False, dhr="constraint"), dhr=(0.62, 0.62))
    quick = find_map(obj, n_starts=1)
    slow = find_map(obj, n_starts=1, unconstrained_first=False)
    assert quick.algorithm == "LD_LBFGS (constraints inactive)" and quick.feasible
    assert slow.algorithm.startswith("LD_SLSQP") and slow.feasible
    assert quick.logpost >= slow.logpost - 1e-6 * abs(slow.logpost)
    np.testing.assert_allclose(quick.natural(obj.space), slow.natural(obj.space), rtol=1e-3)
    pinned = two_wavelength_paint(dict(bound=False, dhr="constraint"), dhr=(0.45, 0.45))
    mp = find_map(pinned, n_starts=1)
    assert mp.algorithm.startswith("LD_LBFGS->LD_SLSQP") and mp.feasible
    assert mp.max_violation > -1e-6                                  # on the constraint


def test_stall_rule_counts_only_feasible_gains_above_its_threshold():
    """SLSQP creeping on an active bound (NIST PTFE at 1.064 µm: 3e-4 nats over 70 evaluations,
    heading for 3,000) is stopped: the best *feasible* value must gain more than ``nats`` within
    ``window`` evaluations. Infeasible points never count, whatever their value."""
    from pbrdf_fit.fit.optimize import _Stall

    st = _Stall(np.zeros(1), constrained=True, constraint_tol=1e-9, nats=1e-3, window=5)
    for i in range(20):                          # far better but infeasible: never the best
        u = np.array([float(i)])
        st.violation(u, 1e-3)
        st.value(u, 1e6 + i)
    assert not st.stalled and st.f == -np.inf
    st.value(np.array([100.0]), 10.0)            # value first, then constraint (either order)
    st.violation(np.array([100.0]), -1.0)
    for i in range(5):                           # creeping: 1e-4 nats per feasible evaluation
        u = np.array([200.0 + i])
        st.violation(u, 0.0)
        st.value(u, 10.0 + 1e-4 * (i + 1))
        assert not st.stalled
    u = np.array([300.0])
    st.violation(u, 0.0)
    st.value(u, 10.0 + 6e-4)
    assert st.stalled and st.u[0] == 300.0 and st.f == pytest.approx(10.0006)
    st.violation(np.array([400.0]), 0.0)         # a real gain starts the window again
    st.value(np.array([400.0]), 11.0)
    assert not st.stalled
    free = _Stall(np.zeros(1), constrained=False, constraint_tol=1e-9, nats=1e-3, window=2)
    for i in range(4):                           # unconstrained: the value alone decides
        free.value(np.array([float(i)]), 1.0)
    assert free.stalled and free.f == 1.0


def test_stalled_local_run_returns_its_best_feasible_point():
    """The stall stop goes through nlopt's forced stop: the run ends early, says so, and returns
    the best feasible point it evaluated (an active DHR constraint, SLSQP from the start).
    (The lab DHR of (0.45, 0.45) made a poor case: its first feasible point came 4 evaluations
    before SLSQP's own convergence, at 39 evaluations both ways, with numpy 2.4 / nlopt here; at
    the default (0.55, 0.7) the full run takes 82 and the cut one 37.)"""
    pinned = two_wavelength_paint(dict(bound=False, dhr="constraint"))
    full = find_map(pinned, n_starts=1, unconstrained_first=False)
    cut = find_map(pinned, n_starts=1, unconstrained_first=False, stall_nats=1e9, stall_window=3)
    assert "stalled" not in full.termination and "stalled" in cut.termination
    assert cut.feasible and cut.n_evaluations < full.n_evaluations
    assert np.max(full.constraints) > -1e-6                  # the DHR constraint is active
    assert cut.logpost <= full.logpost + 1e-9 * abs(full.logpost)
    np.testing.assert_allclose(cut.logpost, pinned.logpost(cut.u)[0], rtol=1e-12)



@pytest.mark.parametrize("slack", [True, False])
def test_roundoff_limited_slsqp_away_from_every_constraint_is_continued_by_mma(monkeypatch, slack):
    """SLSQP "roundoff limited" with every constraint slack stopped at no constrained optimum
    (NIST PTFE 1.064 µm: 73 nats below the MAP); MMA continues from SLSQP's point and the better
    feasible point is kept. At an active constraint the result stands (no MMA run)."""
    import nlopt

    from pbrdf_fit.fit import optimize

    class _Obj:
        n_constraints = 1

        @staticmethod
        def constraint_values(u):
            return np.array([u[0] - 1.0])

        @staticmethod
        def logpost(u):
            return -(u[0] - 0.9) ** 2, None

    end = np.array([0.0 if slack else 1.0])
    calls = []

    def fake_local(objective, u0, lo, hi, algorithm, **kw):
        calls.append((algorithm, np.array(u0)))
        if algorithm == "LD_SLSQP":
            return end.copy(), nlopt.ROUNDOFF_LIMITED, 17, ""
        return np.array([0.9]), nlopt.FTOL_REACHED, 89, ""

    monkeypatch.setattr(optimize, "_local", fake_local)
    tol = dict(xtol_rel=1e-9, ftol_rel=1e-12, maxeval=100, constraint_tol=1e-9, stall_nats=1e-3,
               stall_window=50)
    u, code, nev, msg, label = optimize._refine(_Obj(), np.array([0.5]), np.array([-2.0]),
                                                np.array([2.0]), "LD_SLSQP", False, tol)
    if slack:
        assert [c[0] for c in calls] == ["LD_SLSQP", "LD_MMA"]
        assert calls[1][1][0] == 0.0                       # from SLSQP's point, not the start
        assert u[0] == 0.9 and code == nlopt.FTOL_REACHED and nev == 106
        assert label == "LD_SLSQP->LD_MMA"
    else:
        assert [c[0] for c in calls] == ["LD_SLSQP"]
        assert u[0] == 1.0 and code == nlopt.ROUNDOFF_LIMITED and label == "LD_SLSQP"

class _GaussianObjective:
    """A correlated 2-D Gaussian posterior in the sampler's interface (closed-form moments)."""

    def __init__(self, cov):
        self.cov = np.asarray(cov)
        self.prec = np.linalg.inv(self.cov)

        d = len(self.cov)

        class _Space:
            ndim = d

            @staticmethod
            def bounds_u():
                return np.full(d, -np.inf), np.full(d, np.inf)

        self.space = _Space()

    def batch_logprob(self, U):
        U = np.atleast_2d(U)
        return -0.5 * np.einsum("ni,ij,nj->n", U, self.prec, U), np.zeros(len(U), bool)

    def batch_smooth_logprob(self, U):
        return self.batch_logprob(U)[0], -np.atleast_2d(U) @ self.prec


@pytest.mark.parametrize("moves", ["stretch", "de_snooker", "independence_t", "hmc"])
def test_sampler_moves_recover_a_correlated_gaussian(moves):
    cov = [[1.0, 0.95 * 0.1], [0.95 * 0.1, 0.01]]   # correlation 0.95, scales 1 and 0.1
    res = sample_posterior(_GaussianObjective(cov), np.zeros(2), nwalkers=16, max_steps=4000,
                           check_every=500, progress=False, seed=4, moves=moves, init_scale=0.5)
    burn, thin = res.burn_thin()
    X = res.chain[burn::thin].reshape(-1, 2)
    n_eff = len(X)
    se = np.sqrt(np.diag(cov) / n_eff) * 4        # generous: thinned draws are nearly independent
    assert np.all(np.abs(X.mean(axis=0)) < 4 * se), (X.mean(axis=0), se)
    np.testing.assert_allclose(np.cov(X.T), cov, rtol=0.15, atol=0.02 * 0.01)
    with pytest.raises(FitError, match="unknown emcee move 'nuts'"):
        sample_posterior(_GaussianObjective(cov), np.zeros(2), nwalkers=16, max_steps=10,
                         progress=False, moves="nuts")


def test_the_convergence_rule_stops_the_sampler_on_the_draws_the_verdict_judges():
    """With ess_above the sampler stops at the first check where the draws burn_thin keeps
    (those the run's verdict judges) have R-hat < 1.01 and bulk ESS ≥ 400 on every coordinate,
    before a strict τ-stability rule would."""
    import arviz as az

    obj = _GaussianObjective([[1.0, 0.5], [0.5, 1.0]])
    kw = dict(nwalkers=16, max_steps=5000, check_every=50, progress=False, seed=3,
              init_scale=0.5)
    rule = sample_posterior(obj, np.zeros(2), ess_above=400, **kw)
    assert rule.converged and rule.stopped_by == "rule" and rule.steps % 50 == 0
    burn, thin = rule.burn_thin()
    kept = az.convert_to_dataset(np.transpose(rule.chain[burn::thin], (1, 0, 2)))
    assert float(az.rhat(kept)["x"].max()) < 1.01
    assert float(az.ess(kept, method="bulk")["x"].min()) >= 400
    tau_rule = sample_posterior(obj, np.zeros(2), tau_rtol=1e-4, **kw)
    assert tau_rule.steps > rule.steps



def test_the_convergence_rule_is_quiet_with_more_walkers_than_kept_draws():
    """A check of the ess_above rule on fewer kept draws per walker than walkers (NIST PTFE: 32
    walkers at 16–25 draws each) runs without arviz's "more chains than draws" layout warning,
    an error under the suite's warning filter (it printed at every check)."""
    res = sample_posterior(_GaussianObjective(np.eye(2)), np.zeros(2), nwalkers=64, max_steps=40,
                           check_every=20, progress=False, seed=1, init_scale=0.5, ess_above=400)
    burn, thin = res.burn_thin()
    assert res.steps == 40 and not res.converged
    assert len(res.chain[burn::thin]) < 64          # the case the warning was about was checked

def test_hmc_records_energy_for_bfmi():
    """An HMC run records its energy, leapfrog steps, step size and divergences per step (NaN in
    the pilot's stretch phase); on a Gaussian E-BFMI is near its ideal (iid energies give 2, a sticky
    sampler far below 0.3) and nothing diverges."""
    from pbrdf_fit.fit.diagnostics import bfmi

    res = sample_posterior(_GaussianObjective(np.eye(3)), np.zeros(3), nwalkers=8, max_steps=700,
                           check_every=10**6, progress=False, seed=2, moves="hmc", adapt_steps=200,
                           init_scale=0.5)
    st = res.move_stats
    assert set(st) == {"energy", "n_steps", "step_size", "diverging"}
    assert st["energy"].shape == res.chain.shape[:2]
    # stretch for the first quarter of the pilot, HMC from then on (rebuilt at 100 and 200)
    assert np.all(np.isnan(st["energy"][:50])) and np.all(np.isfinite(st["energy"][50:]))
    assert np.all(st["n_steps"][200:] >= 1) and not st["diverging"].any()
    b = bfmi(st["energy"][200:].T)
    assert b.shape == (8,) and np.all(b > 0.6), b
    plain = sample_posterior(_GaussianObjective(np.eye(3)), np.zeros(3), nwalkers=8, max_steps=20,
                             check_every=10**6, progress=False, seed=2)
    assert plain.move_stats == {}


def test_independence_t_decorrelates_and_resumes_to_the_same_chain(tmp_path):
    """After its pilot the independence-t mixture has a far shorter τ than the stretch move on a
    correlated 6-D Gaussian; a run stopped after the pilot and resumed from its file is the
    uninterrupted chain exactly (the proposal is rebuilt from the saved pilot, the random state
    from the file)."""
    r = np.random.default_rng(0)
    a = r.normal(size=(6, 6))
    cov = a @ a.T + 0.1 * np.eye(6)
    obj = _GaussianObjective(cov)
    kw = dict(nwalkers=16, check_every=100, tau_factor=1e9, progress=False, seed=2, init_scale=0.1)
    taus = {}
    for moves in ("stretch", "independence_t", "hmc"):
        res = sample_posterior(obj, np.zeros(6), max_steps=1600, moves=moves, adapt_steps=400, **kw)
        assert res.adapt_steps == (0 if moves == "stretch" else 400)
        taus[moves] = np.max(res.tau)
        if moves != "stretch":
            burn, _ = res.burn_thin()
            assert burn >= 400                                    # the pilot is always discarded
            X = res.chain[burn:].reshape(-1, 6)
            np.testing.assert_allclose(np.cov(X.T), cov, atol=0.15 * np.max(np.diag(cov)))
    assert taus["independence_t"] < taus["stretch"] / 4, taus
    assert taus["hmc"] < taus["stretch"] / 4, taus
    for moves in ("independence_t", "hmc"):
        whole = sample_posterior(obj, np.zeros(6), max_steps=700, moves=moves, adapt_steps=400, **kw)
        path = tmp_path / f"chain_{moves}.h5"
        part = sample_posterior(obj, np.zeros(6), max_steps=550, moves=moves, adapt_steps=400,
                                backend_path=path, **kw)
        assert part.steps == 550
        resumed = sample_posterior(obj, np.zeros(6), max_steps=700, moves=moves, adapt_steps=400,
                                   backend_path=path, **kw)
        assert resumed.resumed_from == 550
        np.testing.assert_array_equal(resumed.chain, whole.chain)
    with pytest.raises(FitError, match="adapt_steps"):
        sample_posterior(obj, np.zeros(6), max_steps=100, moves="independence_t", adapt_steps=100,
                         **kw)


class _BananaObjective:
    """A curved ridge: x ~ N(0, 1), y | x ~ N(x², 0.1²), and two standard normals (a t covers
    it poorly: the mass is a thin parabola)."""

    class space:
        ndim = 4

        @staticmethod
        def bounds_u():
            return np.full(4, -np.inf), np.full(4, np.inf)

    # a diverging trial trajectory (the step tuning tries long ones) overflows: inf, as a JAX
    # density gives it, without numpy's warning
    @np.errstate(over="ignore", invalid="ignore")
    def batch_logprob(self, U):
        U = np.atleast_2d(U)
        x, y = U[:, 0], U[:, 1]
        return (-0.5 * x**2 - 0.5 * ((y - x**2) / 0.1) ** 2 - 0.5 * np.sum(U[:, 2:] ** 2, 1),
                np.zeros(len(U), bool))

    @np.errstate(over="ignore", invalid="ignore")
    def batch_smooth_logprob(self, U):
        U = np.atleast_2d(U)
        x, y = U[:, 0], U[:, 1]
        r = (y - x**2) / 0.01
        grad = np.column_stack([-x + 2 * x * r, -r, -U[:, 2], -U[:, 3]])
        return self.batch_logprob(U)[0], grad


def test_auto_moves_judge_by_the_weights_of_the_independence_t():
    """The statistic of ``moves: auto``: on exact samples of a correlated Gaussian the
    independence-t's weight-ESS fraction is 0.69–0.73 over proposal seeds, on exact samples of a
    curved ridge 0.04–0.07: far on either side of AUTO_MIN_ESS."""
    from pbrdf_fit.fit.moves import AUTO_MIN_ESS, weight_ess_fraction

    r = np.random.default_rng(0)
    a = r.normal(size=(6, 6))
    cov = a @ a.T + 0.1 * np.eye(6)
    X = np.random.default_rng(1).multivariate_normal(np.zeros(6), cov, size=3200)
    assert weight_ess_fraction(_GaussianObjective(cov), X) > 2 * AUTO_MIN_ESS
    r = np.random.default_rng(2)
    x = r.normal(size=3200)
    ridge = np.column_stack([x, x**2 + 0.1 * r.normal(size=3200), r.normal(size=(3200, 2))])
    assert weight_ess_fraction(_BananaObjective(), ridge) < AUTO_MIN_ESS / 2


def test_auto_moves_keep_hmc_only_where_its_pilot_moved():
    """A ridge whose pilot window [adapt/4, adapt/2) moved: the weights say hmc and it is kept.
    The same second half frozen (every walker stuck, as HMC's pilot on the constrained PTFE fit):
    no sample to judge on, and HMC could not move, so the independence-t is picked."""
    from pbrdf_fit.fit.moves import AUTO_HMC_MOVED, AUTO_MIN_ESS, PilotAuto

    r = np.random.default_rng(4)
    x = r.normal(size=(200, 16))
    pilot = np.stack([x, x**2 + 0.1 * r.normal(size=(200, 16)), r.normal(size=(200, 16)),
                      r.normal(size=(200, 16))], -1)                     # exact ridge draws
    auto = PilotAuto()
    sched, rec = auto.resolve(pilot, _BananaObjective(), 400)
    assert rec["moves"] == "hmc" and rec["hmc_pilot_moved"] == 1.0
    assert rec["weight_ess_fraction"] < AUTO_MIN_ESS and sched is not auto
    stuck = pilot.copy()
    stuck[100:] = pilot[100]                                             # nothing moved
    _, rec = auto.resolve(stuck, _BananaObjective(), 400)
    assert rec["moves"] == "independence_t" and rec["hmc_pilot_moved"] < AUTO_HMC_MOVED
    assert auto.resolve(pilot[:150], _BananaObjective(), 400) == (auto, None)   # before adapt/2


def test_auto_moves_run_hmcs_pilot_then_keep_hmc_or_switch(monkeypatch):
    """``moves: auto`` runs hmc's pilot; from adapt/2 on it keeps HMC (then its chain is
    ``hmc``'s bit for bit) or switches to the independence-t's moves (the chain is ``hmc``'s up to
    adapt/2, then no HMC step), by the recorded weight-ESS fraction against its threshold. On a
    correlated Gaussian the default threshold switches, and the independence-t's τ is short."""
    from pbrdf_fit.fit.moves import AUTO_MIN_ESS, MOVES, PilotAuto

    r = np.random.default_rng(0)
    a = r.normal(size=(6, 6))
    gauss = _GaussianObjective(a @ a.T + 0.1 * np.eye(6))
    kw = dict(nwalkers=16, check_every=100, tau_factor=1e9, progress=False, seed=2, init_scale=0.1,
              max_steps=800, adapt_steps=400)
    hmc = sample_posterior(gauss, np.zeros(6), moves="hmc", **kw)
    auto = sample_posterior(gauss, np.zeros(6), moves="auto", **kw)
    assert auto.moves == "auto" and hmc.move_choice == []
    assert [(c["step"], c["moves"]) for c in auto.move_choice] == [(200, "independence_t"),
                                                                  (400, "independence_t")]
    assert all(c["weight_ess_fraction"] >= AUTO_MIN_ESS for c in auto.move_choice)
    np.testing.assert_array_equal(auto.chain[:200], hmc.chain[:200])
    assert np.all(np.isfinite(auto.move_stats["energy"][100:200]))    # HMC in the pilot ...
    assert np.all(np.isnan(auto.move_stats["energy"][200:]))          # ... none after the switch
    assert np.max(auto.tau) < 5, auto.tau
    monkeypatch.setitem(MOVES._items, "auto", PilotAuto(min_ess=2.0))  # a fraction is ≤ 1: keep HMC
    kept = sample_posterior(gauss, np.zeros(6), moves="auto", **kw)
    assert [c["moves"] for c in kept.move_choice] == ["hmc", "hmc"]
    np.testing.assert_array_equal(kept.chain, hmc.chain)


def test_stopping_rule_can_also_require_r_hat():
    """With ``r_hat_below`` the autocorrelation rule alone no longer stops the chain: an
    unreachable R-hat (below 1) runs it to max_steps unconverged, a loose one stops where the
    τ rule does."""
    obj = _GaussianObjective(np.eye(2))
    kw = dict(nwalkers=16, max_steps=3000, check_every=100, progress=False, seed=1, init_scale=0.5)
    plain = sample_posterior(obj, np.zeros(2), **kw)
    assert plain.converged and plain.steps < 3000
    loose = sample_posterior(obj, np.zeros(2), r_hat_below=1.5, **kw)
    assert loose.converged and loose.steps == plain.steps
    strict = sample_posterior(obj, np.zeros(2), r_hat_below=0.5, **kw)
    assert not strict.converged and strict.steps == 3000


def test_time_budget_stops_the_chain_and_says_so():
    """``max_seconds`` ends sampling after the step in progress: fewer steps than max_steps, not
    converged, ``stopped_by`` recorded, and the verdict's stop reason names the time budget."""
    from pbrdf_fit.fit.verdict import posterior_status

    class _Slow(_GaussianObjective):
        def batch_logprob(self, U):
            time.sleep(0.01)
            return super().batch_logprob(U)

    res = sample_posterior(_Slow(np.eye(2)), np.zeros(2), nwalkers=8, max_steps=100000,
                           check_every=100000, progress=False, seed=1, max_seconds=0.5)
    assert 5 < res.steps < 200 and not res.converged and res.stopped_by == "max_seconds"
    full = sample_posterior(_GaussianObjective(np.eye(2)), np.zeros(2), nwalkers=8, max_steps=50,
                            check_every=1000, progress=False, seed=1)
    assert full.stopped_by == "max_steps" and full.steps == 50
    status = posterior_status(SimpleNamespace(
        sampling={"converged": False, "steps": res.steps, "moves": "stretch", "stopped_by": "max_seconds"},
        convergence={"x": {"r_hat": 1.2, "ess_bulk": 50.0, "ess_tail": 50.0}}))
    assert "time budget (max_seconds)" in status["stop_reason"] and not status["converged"]


class _BoundedObjective:
    """x0 ~ Exponential(mean 0.01) on the box [0, 1] (piled against its lower bound) and an
    independent standard normal x1: closed-form moments."""

    class space:
        ndim = 2

        @staticmethod
        def bounds_u():
            return np.array([0.0, -np.inf]), np.array([1.0, np.inf])

    def batch_logprob(self, U):
        U = np.atleast_2d(U)
        inside = (U[:, 0] >= 0) & (U[:, 0] <= 1)
        val = np.where(inside, -U[:, 0] / 0.01 - 0.5 * U[:, 1] ** 2, -np.inf)
        return val, np.zeros(len(U), bool)

    def batch_smooth_logprob(self, U):
        U = np.atleast_2d(U)
        return (_BoundedObjective.batch_logprob(self, U)[0],
                np.stack([np.full(len(U), -100.0), -U[:, 1]], -1))


class _ConstrainedObjective(_BoundedObjective):
    """:class:`_BoundedObjective` with the constraint x1 ≤ 0.3 as an indicator of the sampler
    density only (no gradient, as the physical bound): x1 is a truncated standard normal."""

    def batch_logprob(self, U):
        val, nan = super().batch_logprob(U)
        return np.where(np.atleast_2d(U)[:, 1] <= 0.3, val, -np.inf), nan


def test_hmc_reflecting_leapfrog_is_reversible_and_volume_preserving():
    """The leapfrog map with reflections off the box (whitened by a correlated factor, so the faces
    are oblique) is an involution up to the momentum flip and has |det J| = 1 — what makes the
    HMC acceptance test exact — including trajectories that bounce several times."""
    from pbrdf_fit.fit.hmc import Whitened, _leapfrog

    chol = np.array([[1.0, 0.0], [0.8, 0.6]])
    obj = _BoundedObjective()
    target = Whitened(obj.batch_smooth_logprob, np.array([0.02, 0.0]), chol * [[0.02], [1.0]],
                      obj.space.bounds_u())
    rng = np.random.default_rng(1)
    X = target.x_of_u(np.column_stack([rng.uniform(0, 0.05, 50), rng.normal(size=50)]))
    P = rng.normal(size=(50, 2)) * 3

    def flow(z):
        lp, g, _, _ = target(z[:, :2])
        x1, p1, *_ = _leapfrog(target, z[:, :2], z[:, 2:], g, 0.3, 7)
        return np.hstack([x1, p1])

    Z = np.hstack([X, P])
    Z1 = flow(Z)
    back = flow(np.hstack([Z1[:, :2], -Z1[:, 2:]]))
    np.testing.assert_allclose(back[:, :2], X, atol=1e-9)
    np.testing.assert_allclose(-back[:, 2:], P, atol=1e-9)
    assert np.all(target.u_of_x(Z1[:, :2])[:, 0] >= 0)
    # the same trajectories without the box end outside it: the reflections were exercised
    free = Whitened(obj.batch_smooth_logprob, target.mu, target.chol, ([-np.inf] * 2, [np.inf] * 2))
    x_free = _leapfrog(free, X, P, free(X)[1], 0.3, 7)[0]
    assert np.mean(free.u_of_x(x_free)[:, 0] < 0) > 0.5
    h = 1e-6
    for z in Z[:10]:
        J = np.empty((4, 4))
        for j in range(4):
            e = np.zeros(4)
            e[j] = h
            J[:, j] = (flow((z + e)[None])[0] - flow((z - e)[None])[0]) / (2 * h)
        assert abs(abs(np.linalg.det(J)) - 1.0) < 1e-5


def test_hmc_samples_a_bound_piled_and_constrained_posterior():
    """HMC with reflection at the box and the constraint only in the acceptance test leaves the
    target exact: x0 ~ Exponential(0.01) against its bound keeps mean and sd 0.01 (clipping instead
    of reflecting piles mass on the bound), and x1 is the standard normal truncated at 0.3
    (ignoring the constraint would give mean 0, sd 1)."""
    from scipy import stats

    res = sample_posterior(_ConstrainedObjective(), np.array([0.01, 0.0]), nwalkers=16,
                           max_steps=2000, check_every=100, tau_factor=1e9, progress=False, seed=5,
                           init_scale=0.005, moves="hmc", adapt_steps=400)
    burn, thin = res.burn_thin()
    X = res.chain[burn::thin].reshape(-1, 2)
    n = len(X)
    truth = stats.truncnorm(-np.inf, 0.3)
    assert abs(X[:, 0].mean() - 0.01) < 4 * 0.01 / np.sqrt(n) + 5e-4, (X[:, 0].mean(), n)
    np.testing.assert_allclose(X[:, 0].std(), 0.01, rtol=0.1)
    assert abs(X[:, 1].mean() - truth.mean()) < 4 * truth.std() / np.sqrt(n) + 0.02, X[:, 1].mean()
    np.testing.assert_allclose(X[:, 1].std(), truth.std(), rtol=0.1)
    assert X[:, 1].max() <= 0.3


def test_independence_t_log_map_samples_a_bound_piled_posterior():
    """The log map to the bound (with its Jacobian in the MH ratio) leaves the target exact: an
    exponential against x0 = 0 keeps its mean 0.01 and sd 0.01 (a wrong Jacobian biases them),
    and the fitted proposal maps x0 to log distance."""
    from pbrdf_fit.fit.moves import IndependenceT

    res = sample_posterior(_BoundedObjective(), np.array([0.01, 0.0]), nwalkers=16, max_steps=3000,
                           check_every=100, tau_factor=1e9, progress=False, seed=5, init_scale=0.005,
                           moves="independence_t", adapt_steps=400)
    burn, thin = res.burn_thin()
    X = res.chain[burn::thin].reshape(-1, 2)
    n = len(X)
    assert abs(X[:, 0].mean() - 0.01) < 4 * 0.01 / np.sqrt(n) + 5e-4, (X[:, 0].mean(), n)
    np.testing.assert_allclose(X[:, 0].std(), 0.01, rtol=0.1)
    np.testing.assert_allclose([X[:, 1].mean(), X[:, 1].std()], [0.0, 1.0], atol=0.1)
    q = IndependenceT.from_samples(X, _BoundedObjective.space.bounds_u())
    assert q.edges == {0: (0.0, 1.0)}
    y = q(np.zeros((4000, 2)) + 0.01, np.random.RandomState(0))[0]
    assert np.all(y[:, 0] > 0)                                     # never outside the box


class _WalledObjective:
    """A unit Gaussian centred 5 σ beyond the oblique wall z = (x0 + x1)/√2 ≤ 0 (a constraint, not
    a coordinate bound): z is a standard normal truncated above 0 with location 5 (piled on the
    wall, nearly exponential), the tangential t = (x1 − x0)/√2 a standard normal. ``walls`` is
    the constraint, linearized exactly, as :func:`sampler_density` gives it."""

    n = np.array([1.0, 1.0]) / np.sqrt(2.0)

    def walls(self):
        return np.zeros(2), np.zeros(1), self.n[None, :]

    class space:
        ndim = 2

        @staticmethod
        def bounds_u():
            return np.array([-np.inf, -np.inf]), np.array([np.inf, np.inf])

    def batch_logprob(self, U):
        U = np.atleast_2d(U)
        z = U @ self.n
        val = np.where(z <= 0.0, -0.5 * np.sum((U - 5.0 * self.n) ** 2, axis=1), -np.inf)
        return val, np.zeros(len(U), bool)

    def batch_smooth_logprob(self, U):
        U = np.atleast_2d(U)
        return -0.5 * np.sum((U - 5.0 * self.n) ** 2, axis=1), -(U - 5.0 * self.n)


def _walled_exact(n, seed):
    from scipy import stats

    r = np.random.default_rng(seed)
    z = stats.truncnorm(-np.inf, -5.0, loc=5.0).rvs(n, random_state=r)
    t = r.normal(size=n)
    return np.column_stack([z - t, z + t]) / np.sqrt(2.0)


def test_wall_coordinate_map_inverts_and_its_jacobian_is_the_determinant():
    """The wall's map x → y (the slack in log, a bound's log map on another coordinate)
    inverts by its linear solve, and log|dy/dx| is the finite-difference log-determinant."""
    from pbrdf_fit.fit.moves import IndependenceT, Walls

    r = np.random.default_rng(0)
    jac = np.array([[0.3, -1.2, 0.5], [0.0, 0.0, 0.0]])
    walls = Walls([1], np.array([0.1, 0.2, 0.3]), np.array([-0.05]), jac[:1])
    q = IndependenceT(np.zeros(3), np.eye(3), edges={0: (0.0, 1.0)}, walls=walls)
    X = np.column_stack([r.uniform(0.01, 1, 20), r.normal(size=20), r.normal(size=20)])
    X[:, 1] = walls.solve(X, r.uniform(0.01, 2, (20, 1)))[:, 1]        # inside the wall
    Y, logjac = q.to_y(X)
    np.testing.assert_allclose(q.to_x(Y), X, rtol=1e-12, atol=1e-12)
    h = 1e-6
    for x, lj in zip(X, logjac):
        J = np.column_stack([(q.to_y((x + e)[None])[0][0] - q.to_y((x - e)[None])[0][0]) / (2 * h)
                             for e in np.eye(3) * h])
        np.testing.assert_allclose(np.linalg.slogdet(J)[1], lj, rtol=0, atol=1e-6)
    beyond = walls.solve(X[:3], -np.ones((3, 1)))                     # slack −1: q = 0
    assert np.all(q.log_q(beyond) == -np.inf)
    assert np.all(walls.slack(q.draw(500, np.random.RandomState(1))) > 0)


def test_wall_picks_the_constraint_the_samples_pile_on_and_the_t_then_fits():
    """On exact samples of a posterior piled on an oblique constraint, the fitted t takes the
    constraint's slack as a coordinate (a row far from every sample is not picked) and its
    importance weights have a higher ESS fraction than the plain t's, which puts a fifth of its
    draws beyond the constraint (on NIST PTFE's 6-D posterior, piled on a curved bound, a
    Laplace t: 0.42 against 0.009)."""
    from pbrdf_fit.fit.moves import IndependenceT

    obj = _WalledObjective()
    X = _walled_exact(4000, 1)
    far = (np.zeros(2), np.array([0.0, -50.0]), np.vstack([obj.n, [1.0, 0.0]]))

    def ess(q):
        y = q.draw(4000, np.random.RandomState(2))
        lw = obj.batch_logprob(y)[0] - q.log_q(y)
        w = np.exp(lw - np.max(lw[np.isfinite(lw)]))
        return w.sum() ** 2 / (len(w) * np.sum(w * w)), np.mean(np.isfinite(lw))

    walled = IndependenceT.from_samples(X, obj.space.bounds_u(), walls=far)
    assert walled.walls is not None and walled.walls.g0.tolist() == [0.0]
    plain = IndependenceT.from_samples(X, obj.space.bounds_u())
    (e_wall, in_wall), (e_plain, in_plain) = ess(walled), ess(plain)
    assert in_wall == 1.0 and in_plain < 0.85, (in_wall, in_plain)     # measured 1.0, 0.81
    assert e_wall > 0.7 and e_plain < 0.6, (e_wall, e_plain)           # measured 0.77, 0.51


def test_independence_t_with_a_wall_samples_a_constraint_piled_posterior():
    """The chain with the wall coordinate (its Jacobian in the MH ratio, q = 0 beyond the
    linearized wall) leaves the target exact: z keeps the truncated normal's mean and sd, the
    tangential coordinate its N(0, 1)."""
    from scipy import stats

    res = sample_posterior(_WalledObjective(), -0.2 * _WalledObjective.n, nwalkers=16,
                           max_steps=2500, check_every=100, tau_factor=1e9, progress=False,
                           seed=5, init_scale=0.05, moves="independence_t", adapt_steps=400)
    burn, thin = res.burn_thin()
    X = res.chain[burn::thin].reshape(-1, 2)
    n = len(X)
    z, t = X @ _WalledObjective.n, (X[:, 1] - X[:, 0]) / np.sqrt(2.0)
    truth = stats.truncnorm(-np.inf, -5.0, loc=5.0)
    assert abs(z.mean() - truth.mean()) < 4 * truth.std() / np.sqrt(n), (z.mean(), truth.mean(), n)
    np.testing.assert_allclose(z.std(), truth.std(), rtol=0.08)
    np.testing.assert_allclose([t.mean(), t.std()], [0.0, 1.0], atol=0.08)
    assert z.max() <= 0.0
    assert np.mean(res.acceptance) > 0.5, np.mean(res.acceptance)


def test_laplace_t_at_a_constrained_map_takes_the_wall_and_the_bound():
    """At a MAP on a constraint (the walled posterior) the Laplace t proposes the slack in log
    with the multiplier as its rate (μ = 5: mean −log 5 − γ); at a MAP on a box bound (the
    exponential against x0 = 0, rate 100) it proposes x0 in log distance with that rate. Both
    fit their posterior well enough to start an independence chain (IS ESS fraction; measured
    0.75 and 0.77)."""
    from pbrdf_fit.fit.moves import laplace_t

    euler = 0.5772156649015329
    for obj, u, rate, coord in ((_WalledObjective(), np.zeros(2), 5.0, "wall"),
                                (_BoundedObjective(), np.zeros(2), 100.0, "edge")):
        q = laplace_t(obj, u)
        if coord == "wall":
            assert q.walls is not None and q.edges == {}
            j = int(q.walls.index[0])
        else:
            assert q.walls is None and q.edges == {0: (0.0, 1.0)}
            j = 0
        np.testing.assert_allclose(q.mean[j], -np.log(rate) - euler, rtol=1e-6)
        y = q.draw(4000, np.random.RandomState(2))
        lw = obj.batch_logprob(y)[0] - q.log_q(y)
        w = np.exp(lw - lw.max())
        assert w.sum() ** 2 / (len(w) * np.sum(w * w)) > 0.6, coord


class _JointSpace:
    def __init__(self, *blocks):
        self.parts = [b.space.bounds_u() for b in blocks]
        self.ndim = sum(len(lo) for lo, _ in self.parts)

    def bounds_u(self):
        return (np.concatenate([lo for lo, _ in self.parts]),
                np.concatenate([hi for _, hi in self.parts]))


def _three_blocks():
    """A BlockDensity of two walled posteriors and a bound-piled one (coordinates 0–1, 2–3,
    4–5), and the index of each block."""
    from pbrdf_fit.fit.blocks import BlockDensity

    parts = [_WalledObjective(), _WalledObjective(), _BoundedObjective()]
    index = [[0, 1], [2, 3], [4, 5]]
    return BlockDensity(_JointSpace(*parts), index, parts), index


def test_block_density_is_the_product_and_remembers_its_factors():
    """The joint log density is the sum of the blocks' (−inf where one block is outside its
    support), and the factors of an evaluated point come back without evaluating again."""
    dens, index = _three_blocks()
    r = np.random.default_rng(0)
    U = np.column_stack([r.normal(-1, 0.3, (8, 4)), r.uniform(0, 0.1, 8), r.normal(size=8)])
    U[3, :2] = [1.0, 1.0]                                   # block 0 beyond its wall
    val, nan = dens.batch_logprob(U)
    ref = sum(b.batch_logprob(U[:, i])[0] for b, i in zip(dens.blocks, index))
    np.testing.assert_array_equal(val, ref)
    assert val[3] == -np.inf and not nan.any()
    calls = []
    for b in dens.blocks:
        b.batch_logprob = (lambda f: lambda X: calls.append(1) or f(X))(b.batch_logprob)
    F = dens.factors(U)
    assert not calls                                        # remembered
    np.testing.assert_array_equal(dens.total(F), val)
    F2 = dens.factors(U + 1e-3)                             # new points: evaluated
    assert len(calls) == 3 and F2.shape == (8, 3)


def test_blockwise_independence_t_samples_each_block_exactly_and_accepts_per_block():
    """independence_t on a BlockDensity (a t per block with its wall or bound map, a test per
    block) keeps every block's exact marginals, and a walker moves at most steps where a joint
    proposal (accepted only when all three blocks are) would stay."""
    from scipy import stats

    dens, index = _three_blocks()
    start = np.concatenate([-0.2 * _WalledObjective.n, -0.2 * _WalledObjective.n, [0.01, 0.0]])
    res = sample_posterior(dens, start, nwalkers=16, max_steps=2500, check_every=100,
                           tau_factor=1e9, progress=False, seed=5, init_scale=0.01,
                           moves="independence_t", adapt_steps=400)
    burn, thin = res.burn_thin()
    X = res.chain[burn::thin].reshape(-1, 6)
    n = len(X)
    truth = stats.truncnorm(-np.inf, -5.0, loc=5.0)
    for idx in index[:2]:
        z = X[:, idx] @ _WalledObjective.n
        assert abs(z.mean() - truth.mean()) < 4 * truth.std() / np.sqrt(n), (z.mean(), n)
        np.testing.assert_allclose(z.std(), truth.std(), rtol=0.08)
        assert z.max() <= 0.0
    assert abs(X[:, 4].mean() - 0.01) < 4 * 0.01 / np.sqrt(n) + 5e-4, (X[:, 4].mean(), n)
    np.testing.assert_allclose(X[:, 4].std(), 0.01, rtol=0.1)
    np.testing.assert_allclose([X[:, 5].mean(), X[:, 5].std()], [0.0, 1.0], atol=0.1)
    # measured 0.97 (τ 2.5 steps); the same moves on the joint density: 0.39 (τ 7)
    assert np.mean(res.acceptance) > 0.8, np.mean(res.acceptance)
    calls = []
    for b in dens.blocks:
        b.batch_logprob = (lambda f: lambda X: calls.append(1) or f(X))(b.batch_logprob)
    F = dens.factors(res.chain[-1])
    assert not calls                          # the mixed points' factors were remembered
    lp = dens.batch_logprob(res.chain[-1])[0]
    np.testing.assert_array_equal(res.log_prob[-1], lp)     # the move's totals are the density's
    np.testing.assert_array_equal(dens.total(F), lp)


def test_blockwise_moves_need_walkers_per_block_not_per_joint_coordinate():
    """Per block, 2 walkers per coordinate of a block suffice: 4 walkers sample the 6-D product
    of three 2-D blocks (emcee's joint linear-independence check of the start would refuse them),
    and the joint floor still holds for a joint move set."""
    dens, _ = _three_blocks()
    start = np.concatenate([-0.2 * _WalledObjective.n, -0.2 * _WalledObjective.n, [0.01, 0.0]])
    res = sample_posterior(dens, start, nwalkers=4, max_steps=60, check_every=100, tau_factor=1e9,
                           progress=False, seed=1, init_scale=0.01, moves="independence_t",
                           adapt_steps=20)
    assert res.chain.shape == (60, 4, 6) and np.all(np.isfinite(res.log_prob))
    with pytest.raises(FitError, match="at least 2·ndim = 12 walkers"):
        sample_posterior(dens, start, nwalkers=4, max_steps=60, progress=False, moves="stretch")


def test_vectorized_nanquantile_matches_numpy():
    """The posterior predictive check's one-sort quantile equals np.nanquantile (linear method),
    NaN columns included (numpy warns and gives NaN there; so must we, silently)."""
    import warnings

    from pbrdf_fit.fit.diagnostics import _nanquantile0

    r = np.random.default_rng(3)
    a = r.normal(size=(97, 40, 3))
    a[r.random(a.shape) < 0.2] = np.nan
    a[:, 7, 1] = np.nan
    a[:96, 8, 2] = np.nan                                # one finite value
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ref = np.nanquantile(a, [0.05, 0.5, 0.95], axis=0)
    got = _nanquantile0(a, [0.05, 0.5, 0.95])
    for q in range(3):
        np.testing.assert_array_equal(np.isnan(got[q]), np.isnan(ref[q]))
        np.testing.assert_allclose(got[q], ref[q], rtol=0, atol=1e-15, equal_nan=True)


def _ptfe_f00_objective(shared_data, sigma_prior, bound):
    """NIST PTFE at 0.532 µm, F00 only, the prior boxes of benchmarks/fit.py."""
    table = pf.load_goniometer(shared_data / "nist_ptfe_mueller_brdf" / "PTFE.data.csv")
    priors = dict(n={"prior": "uniform", "lower": 1.1, "upper": 2.0},
                  k={"prior": "uniform", "lower": 0.0, "upper": 0.1},
                  sigma={"prior": sigma_prior, "lower": 0.02, "upper": 2.0},
                  rho_L={"prior": "uniform", "lower": 0.0, "upper": 1.5})
    return prepare(table, "priest_germer_shadowed", priors, model_options={"bulk": ("lambertian",)},
                   wavelengths=[0.532], likelihood={"dhr": "none", "bound": bound, "use_elements": False})


def test_map_single_start_moves_on_a_large_real_objective(shared_data):
    """1,824 PTFE points: log posterior ~1e5 and gradients ~1e5 at the declared start. Unscaled,
    SLSQP's identity-Hessian first step left the box and it stopped after one evaluation at the
    start, claiming "ftol reached" (found by benchmarks/fit_baseline.py)."""
    obj = _ptfe_f00_objective(shared_data, sigma_prior="uniform", bound=False)
    start = [1.55, 0.05, 0.2, 0.75]
    v0, _ = obj.logpost(obj.space.to_u(np.asarray(start)))
    mp = find_map(obj, start=start, n_starts=1, n_screen=0)
    assert v0 < -1e5 and mp.n_evaluations > 5
    assert mp.logpost > 0.9 * v0 + 0.1 * abs(v0) and mp.logpost - v0 > 1e5, (v0, mp.logpost)
    many = find_map(obj, start=start)                     # the multistart default finds the same
    assert abs(many.logpost - mp.logpost) < 1e-6 * abs(mp.logpost)


def test_sampler_boundary_is_corrected_by_its_error_at_the_map(shared_data):
    """PTFE near its constrained MAP (σ at 2, DHR at the bound): the sampler's order-8 bound is off
    by more than the margin (uncorrected, 10 of 10 posterior draws failed the accurate T2/T3 in
    benchmarks/fit.py); after calibrate_margin it agrees with the order-16 bound, which agrees with
    the adaptive integral to ~2e-5."""
    obj = _ptfe_f00_objective(shared_data, sigma_prior="log_uniform", bound=True)
    o = obj.options
    u = obj.space.to_u(np.asarray([1.1, 1.4e-4, 2.0, 0.91]))
    n_bound = len(o.theta_grid_deg)
    accurate = np.asarray(obj.constraints_fn(u, obj.arrays, obj.bound_slots, o.order))[:n_bound]
    cheap = np.asarray(obj.constraints_fn(u, obj.arrays, obj.bound_slots, o.sampler_order))[:n_bound]
    assert np.max(np.abs(cheap - accurate)) > o.margin          # uncorrected: not conservative
    calib = obj.calibrate_margin(u)
    assert calib.record["max_abs_error"] < 1e-4 < o.margin < calib.record["sampler_max_abs_error"]
    assert calib.sampler_offset.shape == (n_bound,)
    corrected = np.asarray(obj.constraints_fn(u, obj.arrays, obj.bound_slots, o.sampler_order,
                                            calib.sampler_offset))
    np.testing.assert_allclose(corrected[:n_bound], accurate, rtol=0, atol=1e-4)
    # the sampler density uses the corrected boundary: feasible exactly where the corrected g ≤ 0
    val, _ = obj.sampler_density(calib.sampler_offset).batch_logprob(np.asarray(u)[None, :])
    assert np.isfinite(val[0]) == bool(np.all(corrected <= 0.0))
    # calibration is a value: the objective itself is unchanged (its plain density has no offset)
    plain, _ = obj.batch_logprob(np.asarray(u)[None, :])
    assert np.isfinite(plain[0]) == bool(np.all(np.asarray(obj.constraints_fn(
        u, obj.arrays, obj.bound_slots, o.sampler_order)) <= 0.0))


def test_t1_judges_the_sphere_spectrum_even_when_the_likelihood_leaves_it_out():
    """``likelihood.dhr: none`` keeps the sphere out of the fit, not out of T1; a spectrum T1
    cannot use (no uncertainty column) skips T1 with the reason instead of failing the fit."""
    import colour

    from pbrdf_fit.io.dhr_spectra import DHRSpectrum

    rng = np.random.default_rng(2)
    model = pf.model(PAINT[0], **PAINT[1])
    table = synthetic_table(model, PAINT_TRUTH, 0.6328, rng)
    nm = np.arange(500.0, 701.0, 10.0)
    sd = colour.SpectralDistribution(np.full(nm.size, 0.7), nm)
    sigma = colour.SpectralDistribution(np.full(nm.size, 0.01), nm)
    kw = dict(model_options=PAINT[1], likelihood=FAST, sampler=False, optimizer={"n_starts": 1})
    with_sigma = DHRSpectrum(sd, sigma, 8.0, True, "sphere.txt", "two-column")
    res = fit(table, PAINT[0], PAINT_PRIORS, dhr=with_sigma, **kw)
    t1 = [r for r in res.suitability.results if r.name.startswith("T1")]
    assert len(t1) == 1 and res.data_summary["dhr"] is None
    assert res.data_summary["t1"] == {"lab_dhr": [0.7], "in_likelihood": False, "note": None}
    np.testing.assert_allclose(t1[0].details["dhr_lab"], [0.7])
    assert "not in the likelihood" in res.summary()
    without = DHRSpectrum(sd, None, 8.0, True, "sphere.txt", "two-column")
    res = fit(table, PAINT[0], PAINT_PRIORS, dhr=without, **kw)
    assert not [r for r in res.suitability.results if r.name.startswith("T1")]
    assert "no uncertainty column" in res.data_summary["t1"]["note"] and "T1 not computed" in res.summary()
    res = fit(table, PAINT[0], PAINT_PRIORS, dhr=with_sigma, t1_reference=False, **kw)
    assert not [r for r in res.suitability.results if r.name.startswith("T1")]
    assert "not T1's reference" in res.data_summary["t1"]["note"] and res.data_summary["t1"]["lab_dhr"] is None
    with pytest.raises(FitError, match=r"t1_reference=False .* likelihood.dhr = 'data' fits it"):
        fit(table, PAINT[0], PAINT_PRIORS, dhr=with_sigma, t1_reference=False,
            **{**kw, "likelihood": {**FAST, "dhr": "data"}})


def test_pointwise_and_predictions_of_a_batch_equal_those_of_each_point():
    """The InferenceData's log-likelihood and predictions come from one batched evaluation (5 rows
    in chunks of 4: the last one padded); they equal the single-point pointwise log-likelihood
    and the batched predictions, and ``loglik`` (the MAP objective less the log prior) is their
    sum, as is its own kernel's value outside the prior's support."""
    from fit_cases import PAINT_TRUTH

    obj = two_wavelength_paint({"dhr": "data", "bound": False})
    u = np.asarray(obj.space.to_u([PAINT_TRUTH[e.param] for e in obj.space.entries]))
    U = u[None, :] + 1e-3 * np.random.default_rng(3).standard_normal((5, u.size))
    pw, (f, m) = obj.pointwise_predict_batch(U, chunk=4)
    f_ref, m_ref = obj.predict_batch(U)
    np.testing.assert_allclose(f, f_ref, rtol=1e-12)
    np.testing.assert_allclose(m, m_ref, rtol=1e-12, atol=1e-15)
    for i, row in enumerate(U):
        one = obj.pointwise(row)
        assert set(one) == set(pw) and {"f00", "dhr"} <= set(one)
        for k, v in one.items():
            np.testing.assert_allclose(pw[k][i], v, rtol=1e-12, atol=1e-12)
        total = sum(float(np.sum(v)) for v in one.values())
        np.testing.assert_allclose(obj.loglik(row), total, rtol=1e-12)
    outside = u.copy()
    outside[0] = obj.space.bounds_u()[1][0] + 1.0               # n beyond its upper bound
    assert not np.isfinite(obj.logpost(outside)[0]) and np.isfinite(obj.loglik(outside))


@pytest.mark.parametrize("bulk", ["lambertian", "polarized_bulk"])
def test_likelihood_predictions_equal_the_model_at_each_row(bulk):
    """The likelihood evaluates a model whose terms are costly per parameter value (the polarized
    bulk's r_i quadrature; the HG half-space, whose per-angle gather test_subsurface checks) with
    one parameter set per wavelength on the rows grouped per wavelength, then scatters them back;
    other models row by row. Either way its F00 and normalized elements at every data row are the
    public ``mueller_brdf`` at that row's angles with that row's wavelength's parameters (two
    wavelengths with unequal row counts, so the grouped layout is padded)."""
    import pandas as pd

    model = pf.model("priest_germer", bulk=(bulk,))
    truth = {"n": 1.5, "k": 0.01, "sigma": 0.2, "rho_L": 0.6, "rho_B": 0.7}
    truth = {k: v for k, v in truth.items() if k in model.parameters}
    rng = np.random.default_rng(5)
    tables = [synthetic_table(model, truth, wl, rng, elements=ELEMENTS) for wl in (0.5, 0.6328)]
    tables[1] = tables[1].iloc[: len(tables[1]) // 2 + 3]
    data = fit_data(pd.concat(tables))
    priors = {k: {"prior": "uniform", "lower": 0.5 * v, "upper": 1.5 * v + 0.01} for k, v in truth.items()}
    priors["n"] = {"prior": "uniform", "lower": 1.2, "upper": 2.0}
    obj = Objective(model, ParameterSpace(model, data.wavelengths, priors), data, LikelihoodOptions(**FAST))
    assert obj.model.parameter_heavy == (bulk == "polarized_bulk")
    x = np.array([truth[e.param] for e in obj.space.entries])
    U = np.stack([np.asarray(obj.space.to_u(x * (1.0 + 0.1 * rng.uniform(-1, 1, x.size)))) for _ in range(2)])
    f, m = obj.predict_batch(U)
    for k, u in enumerate(U):
        p = obj.space.params_numpy(u)
        prow = {name: v[data.wl_index] for name, v in p.items()}
        F = np.asarray(pf.mueller_brdf(model, prow, data.theta_i, data.theta_r, data.phi))
        np.testing.assert_allclose(f[k], F[:, 0, 0], rtol=1e-12)
        ref = np.stack([F[:, i, j] / F[:, 0, 0] for i, j in data.element_index()], -1)
        np.testing.assert_allclose(m[k], ref, rtol=1e-10, atol=1e-13)


def test_autocorrelation_time_of_a_walker_that_never_moved_is_nan_without_a_warning():
    """A coordinate one walker kept constant has no autocorrelation estimate (0/0 in emcee):
    its τ is NaN, silently (the suite turns warnings into errors), the other coordinates keep
    theirs, and the kept draws' thinning ignores the NaN."""
    import emcee

    from pbrdf_fit.fit.sample import autocorr_time, burn_thin

    rng = np.random.default_rng(0)
    chain = rng.standard_normal((400, 6, 2))
    chain[:, 3, 1] = 0.25                                  # walker 3 never moved in coordinate 1
    backend = emcee.backends.Backend()
    backend.reset(6, 2)
    backend.grow(400, None)
    for x in chain:
        backend.save_step(emcee.State(x, log_prob=np.zeros(6)), np.ones(6, bool))
    tau = autocorr_time(backend, 100)
    assert np.isfinite(tau[0]) and 0.5 < tau[0] < 2.0 and np.isnan(tau[1])
    assert burn_thin(tau, 400, 100) == burn_thin(tau[:1], 400, 100)
