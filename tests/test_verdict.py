"""The run's verdict tells the whole truth (pbrdf_fit/fit/verdict.py): a PASS at the MAP with an
unconverged posterior or failing draws is amber, never green."""

from types import SimpleNamespace

from pbrdf_fit.checks.suitability import CheckResult, SuitabilityReport
from pbrdf_fit.fit.verdict import ESS_MIN, R_HAT_MAX, verdict


def _report(passed=True):
    return SuitabilityReport([CheckResult("T2 interpolated DHR", passed, 0.99, 70.0, 0.6328, 1e-6, "c"),
                              CheckResult("T3 emission polarization", True, 0.5, 70.0, 0.6328, 1e-6, "c")])


def _result(r_hat=1.001, ess=900.0, rule=True, draws=(10, 1.0), sampled=True):
    conv = {"n": {"r_hat": r_hat, "ess_bulk": ess, "ess_tail": ess}, "sigma": {"r_hat": 1.0,
                                                                            "ess_bulk": 2 * ess,
                                                                            "ess_tail": ess}}
    return SimpleNamespace(
        sampling={"converged": rule, "steps": 300, "moves": "stretch"} if sampled else None,
        convergence=conv if sampled else None,
        draw_checks={"n": draws[0], "pass_fraction": draws[1]} if draws else None)


def test_green_only_when_converged_and_every_draw_passes():
    v = verdict(_report(), _result())
    assert v["state"] == "pass" and v["headline"] == "PASS (MAP and 10/10 draws)"
    assert v["posterior"]["converged"] and v["posterior"]["max_r_hat"] == 1.001


def test_unconverged_posterior_is_amber_and_says_why():
    v = verdict(_report(), _result(r_hat=1.35, ess=100.0, rule=False))
    assert v["state"] == "warn"
    assert v["headline"] == "PASS (MAP and 10/10 draws) — posterior not converged: R-hat 1.35, bulk ESS 100"
    assert "step budget reached (300 steps)" in v["posterior"]["stop_reason"]


def test_the_sampler_rule_alone_is_not_convergence():
    v = verdict(_report(), _result(r_hat=R_HAT_MAX + 0.01, ess=ESS_MIN + 1, rule=True))
    assert v["state"] == "warn" and not v["posterior"]["converged"]
    assert v["posterior"]["sampler_rule_met"]


def test_failing_draws_are_amber_and_a_failing_test_is_red():
    v = verdict(_report(), _result(draws=(10, 0.8)))
    assert v["state"] == "warn" and "2 posterior draw(s) fail the tests" in v["headline"]
    red = verdict(_report(passed=False), _result())
    assert red["state"] == "fail" and red["headline"] == "FAIL (T2)"


def test_map_only_run_says_so():
    v = verdict(_report(), _result(sampled=False, draws=None))
    assert v["state"] == "pass" and v["headline"] == "PASS (MAP only, no posterior)"
    assert v["posterior"] is None


def test_a_chain_sampled_again_says_so_and_why():
    """When the draws broke the bound at an angle the sampler had left out and the posterior was
    sampled again with every angle, the posterior record says it, with the reason and the first
    chain's cost (that chain is not the one judged)."""
    res = _result(r_hat=1.3, ess=50.0, rule=False)
    res.integrals = {"sampler_bound": {"resampled": {
        "reason": "3 of 128 checked draws broke the bound at an angle the sampler had left out",
        "first_seconds": 601.0}}}
    p = verdict(_report(), res)["posterior"]
    assert p["resampled"] and "sampled again with every bound angle: 3 of 128" in p["stop_reason"]
    assert "the first chain took 601 s" in p["stop_reason"]
    assert not verdict(_report(), _result())["posterior"]["resampled"]
