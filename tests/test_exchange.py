"""The physical bound enforced on the continuum (exchange loop, pbrdf_fit/fit/exchange.py).

A bound checked on a fixed θ grid is only as good as the grid: these cases put the violation
strictly between the grid's angles, show that the fixed-grid MAP fails the accurate T2/T3 there,
and that the exchange loop's MAP passes them, on synthetic data and on the NIST PTFE measurement.
"""

import numpy as np
import pytest

import pbrdf_fit as pf
from pbrdf_fit.checks.suitability import run_suitability, worst_bound
from pbrdf_fit.fit import fit

from fit_cases import synthetic_table

# DESIGN §7's glossy paint (G = 1): r0 + |r⃗| = 1.058 at θ = 80°, physical below ~70°; with no
# shadowing its DHR grows without bound toward grazing, so no parameter value is physical there
PAINT = ("priest_germer", {"bulk": ("lambertian",)})
TRUTH = {"n": 1.5, "k": 0.0, "sigma": 0.05, "rho_L": 0.55}
PRIORS = {"n": {"prior": "uniform", "lower": 1.2, "upper": 2.0},
          "k": {"fixed": 0.0},
          "sigma": {"prior": "log_uniform", "lower": 0.01, "upper": 0.5},
          "rho_L": {"prior": "uniform", "lower": 0.0, "upper": 1.0}}
COARSE = (0.0, 40.0, 60.0)     # every angle where the truth is physical
OLD_DEFAULT_GRID = (0.0, 40.0, 60.0, 75.0, 84.0, 88.0, 89.9)   # the default before 70° was added


def _paint_table():
    rng = np.random.default_rng(3)
    geo = np.array([(ti, tr, ph) for ti in (10.0, 30.0, 50.0) for tr in np.linspace(0, 70, 15)
                    for ph in (0.0, 180.0)])
    return synthetic_table(pf.model(PAINT[0], **PAINT[1]), TRUTH, 0.6328, rng, geo=geo, rel=0.01)


# a PTFE-like surface (the shape of the NIST PTFE MAPs): the bound peaks at ~72°, strictly
# between the default grid's 70° and 75°, and is below 1 at 84° and beyond
PEAKED = ("ggx_smith", {"bulk": ("polarized_bulk",)})
PEAKED_TRUTH = {"n": 1.04, "k": 0.2, "alpha": 0.3, "rho_B": 0.97}


def test_worst_bound_finds_the_peak_between_grid_angles():
    m = pf.model(PEAKED[0], **PEAKED[1])
    w = worst_bound(m, PEAKED_TRUTH, [0.532])
    assert 70.0 < w["theta_deg"][0] < 75.0 and w["theta_deg"][0] != 72.0 and w["bound"][0] > 1.03
    # an independent accurate integral at the reported angle and 0.3° either side
    th = w["theta_deg"][0] + np.array([-0.3, 0.0, 0.3])
    r, _ = pf.hemispherical_reflectance(m, PEAKED_TRUTH, np.radians(th), 0.532, rtol=1e-9)
    b = np.asarray(r)[..., 0] + np.linalg.norm(np.asarray(r)[..., 1:], axis=-1)
    np.testing.assert_allclose(b[1], w["bound"][0], rtol=0, atol=1e-6)
    assert b[1] >= b[0] - 1e-6 and b[1] >= b[2] - 1e-6          # it is the local maximum


def test_a_new_angle_is_data_not_a_recompile():
    """Angles within one bucket of slots reuse every compiled function; padding is inactive."""
    from pbrdf_fit.fit import prepare

    obj = prepare(_paint_table(), PAINT[0], PRIORS, model_options=PAINT[1],
                  likelihood={"dhr": "none", "use_elements": False, "theta_grid_deg": COARSE})
    u = obj.space.to_u([1.5, 0.05, 0.55])
    g3 = obj.constraint_values(u)
    assert obj.n_constraints == 4 and g3[3] == -1.0                 # 3 angles in 4 slots
    one_more = obj.with_theta_grid([*COARSE, 80.0])
    assert one_more.j_constraints is obj.j_constraints and one_more.j_logpost is obj.j_logpost
    g4 = one_more.constraint_values(u)
    np.testing.assert_array_equal(g4[:3], g3[:3])
    assert g4[3] > 0.05                                              # the §7 paint breaks it at 80°
    two_more = obj.with_theta_grid([*COARSE, 80.0, 85.0])          # a new bucket: new constraints,
    assert two_more.n_constraints == 8 and two_more.j_logpost is obj.j_logpost   # same posterior
    assert obj.options.theta_grid_deg == COARSE                      # the original is unchanged


@pytest.mark.slow
def test_peaked_bound_breaks_between_default_angles_and_the_exchange_fixes_it():
    """Synthetic data from the peaked surface, default grid: the fixed-grid MAP fails the accurate
    T2/T3 near 68° (between 60° and 70°, measured 1.0055 / DoLP 1.76); the exchange MAP passes."""
    m = pf.model(PEAKED[0], **PEAKED[1])
    rng = np.random.default_rng(3)
    geo = np.array([(ti, tr, ph) for ti in (10.0, 30.0, 50.0) for tr in np.linspace(0, 70, 15)
                    for ph in (0.0, 90.0, 180.0)])
    table = synthetic_table(m, PEAKED_TRUTH, 0.532, rng, geo=geo, rel=0.01)
    priors = {"n": {"prior": "uniform", "lower": 1.0001, "upper": 2.5},
              "k": {"prior": "uniform", "lower": 0.0, "upper": 0.5},
              "alpha": {"prior": "log_uniform", "lower": 0.01, "upper": 2.0},
              "rho_B": {"prior": "uniform", "lower": 0.0, "upper": 0.999}}
    kw = dict(optimizer={"n_starts": 1}, sampler=False, progress=False)
    fixed = fit(table, m, priors, likelihood={"dhr": "none", "use_elements": False,
                                             "continuum": False}, **kw)
    t2 = fixed.suitability.only("T2").results[0]
    default = fixed.integrals["inner"]["theta_grid_deg"]
    assert not t2.passed and not fixed.suitability.only("T3").passed
    assert min(abs(t2.worst_theta_deg - a) for a in default) > 1.0    # strictly between angles
    assert fixed.map["exchange"] == []
    res = fit(table, m, priors, likelihood={"dhr": "none", "use_elements": False}, **kw)
    assert res.feasible and res.suitability.passed, res.suitability.summary()
    rounds = res.map["exchange"]
    assert len(rounds) >= 2 and rounds[0]["added_deg"] and not set(rounds[0]["added_deg"]) & set(default)
    assert rounds[-1]["added_deg"] == [] and max(rounds[-1]["worst_bound"]) <= 1.0 - 0.5e-3
    final = res.integrals["inner"]["theta_grid_deg"]
    assert set(default) < set(final) and final == rounds[-1]["theta_grid_deg"]
    # the price in fit quality is paid honestly: the constrained optimum is lower than the fixed one
    assert res.map["logpost"] < fixed.map["logpost"]


@pytest.mark.slow
def test_ptfe_polarized_bulk_passes_t2_t3_at_every_angle(shared_data):
    """NIST PTFE at 0.532 µm, ggx_smith + polarized_bulk, wide priors (issue #19): on the former
    default grid (no 70°) the MAP breaks the bound near 69° (issue: T2 1.0007, T3 DoLP 1.08); the
    exchange loop started from that grid adds the angle and the accurate T2 and T3 pass. (The
    default grid now includes 70°, which alone happens to suffice here: T2 0.99928 at 68.6°.)"""
    table = pf.load_goniometer(shared_data / "nist_ptfe_mueller_brdf" / "PTFE.data.csv")
    priors = {"n": {"prior": "uniform", "lower": 1.0001, "upper": 2.5},
              "k": {"prior": "uniform", "lower": 0.0, "upper": 0.5},
              "alpha": {"prior": "log_uniform", "lower": 0.01, "upper": 2.0},
              "rho_B": {"prior": "uniform", "lower": 0.0, "upper": 0.999}}
    kw = dict(model_options={"bulk": ("polarized_bulk",)}, wavelengths=[0.532], sampler=False,
              progress=False, optimizer={"n_starts": 2})
    lik = {"dhr": "none", "use_elements": True, "theta_grid_deg": OLD_DEFAULT_GRID}
    fixed = fit(table, "ggx_smith", priors, likelihood={**lik, "continuum": False}, **kw)
    res = fit(table, "ggx_smith", priors, likelihood=lik, **kw)
    assert not fixed.suitability.passed, fixed.suitability.summary()
    assert res.feasible and res.suitability.passed, res.suitability.summary()
    added = [a for r in res.map["exchange"] for a in r["added_deg"]]
    assert added and all(a not in fixed.integrals["inner"]["theta_grid_deg"] for a in added)
    # the accurate check agrees independently of the loop's own record
    rep = run_suitability(res.model(), {k: np.asarray(v) for k, v in res.map_params.items()}, [0.532])
    assert rep.passed
