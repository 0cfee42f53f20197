"""Suitability tests T0–T3 catch seeded non-physical materials and pass physical ones (issue #3)."""


import numpy as np
import pytest

import pbrdf_fit as pf
from pbrdf_fit.checks import (run_suitability, t0_index_plausibility, t1_reference_dhr,
                              t2_interpolated_dhr, t3_emission_polarization)
from pbrdf_fit.checks.suitability import (REPORT_RTOL, _worst_keys, bound_error, decided,
                                          t2_scores)
from pbrdf_fit.hemisphere.emissivity import polarized_bound

# a coarser θ grid than the default keeps the suite fast; refinement still locates the worst angle
THETA = np.concatenate([np.arange(0.0, 85.0, 5.0), [85.0, 88.0, 89.0, 89.5, 89.9]])


def test_rho_s_above_one_fails_t2_at_grazing():
    m = pf.model("priest_germer_shadowed", rho_s="free")
    r = t2_interpolated_dhr(m, dict(n=1.5, k=0.0, sigma=0.1, rho_s=1.3, rho_L=0.85), [0.6],
                            theta_deg=THETA)
    assert not r.passed
    assert r.worst_value > 1.5 and r.worst_theta_deg > 85.0 and r.worst_wavelength_um == 0.6


def test_unshadowed_metal_fails_t2_and_reports_the_worst_angle():
    m = pf.model("priest_germer")
    r = t2_interpolated_dhr(m, dict(n=1.2, k=7.0, sigma=0.3), [0.6], theta_deg=THETA)
    assert not r.passed and r.worst_theta_deg >= 89.0 and r.worst_value > 10
    # the same metal with Smith shadowing is physical
    ok = t2_interpolated_dhr(pf.model("beckmann_smith"), dict(n=1.2, k=7.0, alpha=0.3), [0.6],
                             theta_deg=THETA)
    assert ok.passed and ok.worst_value < 1.0


def test_dolp_above_one_with_dhr_below_one_fails_t3():
    """DESIGN §7 worked example: n = 1.5, σ = 0.05, ρL = 0.55 up to 80°: r_0 < 1 everywhere but
    r_0 + |r⃗| = 1.058 and DoLP = 1.66 at 80°."""
    m = pf.model("priest_germer", bulk=("lambertian",))
    p = dict(n=1.5, k=0.0, sigma=0.05, rho_L=0.55)
    theta = np.arange(0.0, 80.5, 2.0)
    t3 = t3_emission_polarization(m, p, [0.6], theta_deg=theta, refine=False)
    t2 = t2_interpolated_dhr(m, p, [0.6], theta_deg=theta, refine=False)
    assert t2.details["max_dhr"] < 1.0  # DHR alone looks fine …
    assert not t3.passed and abs(t3.worst_value - 1.66) < 0.01 and t3.worst_theta_deg == 80.0
    assert not t2.passed and abs(t2.worst_value - 1.058) < 1e-3  # … the polarized bound is not


def test_negative_e0_is_a_failure_not_a_small_dolp():
    m = pf.model("priest_germer", bulk=("lambertian",))
    t3 = t3_emission_polarization(m, dict(n=1.5, k=0.0, sigma=0.05, rho_L=0.55), [0.6],
                                  theta_deg=[80.0, 85.0], refine=False)
    assert not t3.passed and t3.worst_value < 0 and t3.details["failure"] == "e0 <= 0"


@pytest.mark.parametrize("label,model,params", [
    ("lambertian 0.99", pf.model("priest_germer", specular=False, bulk=("lambertian",)),
     dict(rho_L=0.99)),
    ("PTFE-like polarized bulk", pf.model("beckmann_smith", bulk=("polarized_bulk",)),
     dict(n=1.35, k=0.0, alpha=0.3, rho_B=0.99)),
    ("PTFE-like Beard–Maxwell volume", pf.model("priest_germer", specular=False,
                                                bulk=("lambertian", "volume")),
     dict(rho_L=0.6, rho_V=0.03)),
])
def test_physical_materials_pass(label, model, params):
    rep = run_suitability(model, params, [0.4, 0.6], theta_deg=THETA)
    assert rep.passed, rep.summary()
    assert rep["T2"].worst_value <= 1.0 and rep["T3"].worst_value <= 1.0


def test_t1_agreement_and_disagreement():
    m = pf.model("priest_germer", specular=False, bulk=("lambertian",))
    wl = [0.325, 0.6328, 1.06]
    p = dict(rho_L=np.array([0.9, 0.95, 0.93]))
    ok = t1_reference_dhr(m, p, wl, [0.901, 0.949, 0.93], 0.005)
    assert ok.passed and ok.worst_wavelength_um == 0.325
    bad = t1_reference_dhr(m, p, wl, [0.9, 0.90, 0.93], 0.005)
    assert not bad.passed and bad.worst_wavelength_um == 0.6328 and abs(bad.worst_value - 10) < 1e-6


def test_t0_index_plausibility():
    ok = t0_index_plausibility([1.50, 1.49], [0.0, 0.0], [0.5, 1.0], [1.51, 1.50], [0.0, 0.0],
                               n_sigma=0.02)
    assert ok.passed and ok.worst_value == pytest.approx(0.5)
    bad = t0_index_plausibility([2.2], [0.0], [0.6], [1.5], [0.0])
    assert not bad.passed and bad.details["worst_parameter"] == "n"


def test_report_serialises():
    m = pf.model("priest_germer", specular=False, bulk=("lambertian",))
    rep = run_suitability(m, dict(rho_L=0.5), [0.6], theta_deg=[0.0, 45.0, 89.9],
                          dhr_lab=0.5, dhr_lab_sigma=0.01,
                          index_literature=None)
    d = rep.to_dict()
    assert d["passed"] and [t["name"].split()[0] for t in d["tests"]] == ["T1", "T2", "T3"]
    import json

    json.dumps(d)  # plain JSON types only


def _grid(model, params, settle=None, theta=THETA):
    th = np.radians(theta)
    return pf.hemispherical_reflectance(model, params, th, 0.6, rtol=1e-7, settle=settle)


DESIGN_EXAMPLE = (pf.model("priest_germer", bulk=("lambertian",)), dict(n=1.5, k=0.0, sigma=0.05))
UP_TO_80 = np.arange(0.0, 80.5, 2.0)     # the example is unshadowed: valid up to 80° (DESIGN §7)


def _marginal_params():
    """The DESIGN §7 example with ρL set so that the grid's worst r_0 + |r⃗| is 1 + 3e-6 (the
    Lambertian adds ρL to r_0 only): a verdict that only an accurate integral decides."""
    m, p = DESIGN_EXAMPLE
    spec = _grid(m, {**p, "rho_L": 0.0}, theta=UP_TO_80)
    return {**p, "rho_L": 1.0 + 3e-6 - float(np.max(polarized_bound(np.asarray(spec.value))))}


@pytest.mark.parametrize("case", ["failing", "physical", "marginal"])
def test_decisions_to_certainty_never_flip_a_verdict(case):
    """A point stops refining once its T2/T3 verdict cannot flip: compared with the accurate
    integral (rtol 1e-7) at every grid angle, the verdict is the same, the accurate bound lies
    within the decided run's own error bound, the points of the reported worst values (bound, r_0,
    DoLP) are known to REPORT_RTOL while any point left less accurate provably is not the worst
    of any of them, and the marginal point (score 3e-6 against tol 1e-6) is refined until decided."""
    tol = 1e-6
    model, params, theta = {
        "failing": (pf.model("priest_germer_shadowed", rho_s="free"),
                    dict(n=1.5, k=0.0, sigma=0.1, rho_s=1.3, rho_L=0.85), THETA),
        "physical": (pf.model("beckmann_smith", bulk=("polarized_bulk",)),
                     dict(n=1.35, k=0.0, alpha=0.3, rho_B=0.99), THETA),
        "marginal": (DESIGN_EXAMPLE[0], _marginal_params(), UP_TO_80),
    }[case]
    fast, accurate = _grid(model, params, decided(tol), theta), _grid(model, params, theta=theta)
    r_f, r_a = np.asarray(fast.value), np.asarray(accurate.value)
    eb = bound_error(np.asarray(fast.error))
    s_f, s_a = t2_scores(r_f), t2_scores(r_a)
    np.testing.assert_array_equal(s_f > tol, s_a > tol)                        # no verdict flips
    assert np.all(np.abs(polarized_bound(r_f) - polarized_bound(r_a)) <= eb + 1e-12)
    assert np.all(np.abs(s_f - tol) > 2.0 * eb)                                # each one decided
    known = eb <= REPORT_RTOL * np.abs(polarized_bound(r_f)) + 1e-12
    for v, e in _worst_keys(r_f, np.asarray(fast.error)):   # bound, r_0, DoLP: each reported worst
        finite = np.isfinite(v) & np.isfinite(e)
        if not finite.any():
            continue
        assert known[int(np.argmax(np.where(finite, v, -np.inf)))]       # … is known to REPORT_RTOL
        v0, e0 = np.where(finite, v, 0.0), np.where(finite, e, 0.0)
        top = np.max(np.where(finite, v0 - e0, -np.inf))
        # every point left less accurate provably is not the worst
        assert np.all(known | (finite & (v0 + e0 < top)))
    assert np.all(np.abs(polarized_bound(r_f) - polarized_bound(r_a))[~known] <= eb[~known] + 1e-12)
    assert fast.order <= accurate.order
    if case == "marginal":
        i = int(np.argmax(s_a))
        assert s_a[i] == pytest.approx(3e-6, abs=1e-9) and eb[i] < 1e-6
        r = t2_interpolated_dhr(model, params, [0.6], theta_deg=theta, refine=False)
        assert not r.passed and r.worst_value == pytest.approx(1.0 + 3e-6, abs=1e-9)
        assert r.details["decided_to_certainty"]["report_rtol"] == REPORT_RTOL
    if case == "failing":   # settled early: cheaper than the accurate integral
        assert fast.order < accurate.order
