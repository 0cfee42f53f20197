"""Model comparison (pbrdf_fit/fit/compare.py): PSIS-LOO ranking, held-out residuals, parameters
pinned on a prior bound and T0 against a literature range, on data with a known truth."""

import numpy as np
import pytest

import pbrdf_fit as pf
from pbrdf_fit.checks.suitability import t0_index_range
from pbrdf_fit.errors import FitError, ModelError
from pbrdf_fit.fit.compare import Candidate, compare, held_out_residuals

from fit_cases import geometry, synthetic_table

pytestmark = pytest.mark.slow     # two sampled fits (about 2–5 minutes on 2 cores)

TRUE = ("priest_germer_shadowed", {})
TRUTH = {"n": 1.5, "k": 0.0, "sigma": 0.2, "rho_L": 0.3}
FIT = dict(likelihood={"dhr": "none", "bound": False, "use_elements": False},
           optimizer={"n_starts": 2}, sampler={"max_steps": 240, "nwalkers": 16},
           n_check_draws=0, seed=1)


@pytest.fixture(scope="module")
def tables():
    m = pf.model(TRUE[0], **TRUE[1])
    rng = np.random.default_rng(5)
    train = synthetic_table(m, TRUTH, 0.6328, rng, rel=0.03)
    held = synthetic_table(m, TRUTH, 0.6328, rng, geo=geometry(n_ti=2, n_tr=5, phis=(30.0, 160.0)),
                           rel=0.03)
    return train, held


@pytest.fixture(scope="module")
def result(tables):
    train, held = tables
    right = {"name": "true", "model": {"preset": TRUE[0]},
             "parameters": {"n": {"prior": "uniform", "lower": 1.2, "upper": 2.0}, "k": {"fixed": 0.0},
                            "sigma": {"prior": "log_uniform", "lower": 0.02, "upper": 1.0},
                            "rho_L": {"prior": "uniform", "lower": 0.0, "upper": 1.0}}}
    # the same model with a roughness box that excludes the truth (σ ≤ 0.08): misspecified
    narrow = Candidate.from_dict({**right, "name": "narrow", "parameters": {
        **right["parameters"], "sigma": {"prior": "log_uniform", "lower": 0.02, "upper": 0.08}}})
    return compare(train, [right, narrow], held_out=[held], index_literature={"n": [1.45, 1.55]},
                   fit_options=FIT)


def test_the_true_model_ranks_first_by_loo(result):
    rank = result["ranking"]
    assert [r["name"] for r in rank] == ["true", "narrow"]
    assert rank[1]["elpd_diff"] > 2 * rank[1]["dse"] > 0          # measured: 1,579 ± 505
    rows = {r["name"]: r for r in result["rows"]}
    assert np.isfinite(rows["true"]["elpd_loo"]) and rows["true"]["se"] > 0
    assert rows["true"]["p_loo"] == pytest.approx(3, abs=1.5)        # three free parameters


def test_held_out_rms_is_the_noise_for_the_truth_and_larger_otherwise(result):
    rows = {r["name"]: r for r in result["rows"]}
    good, bad = rows["true"]["held_out"][0], rows["narrow"]["held_out"][0]
    assert good["n"] == 20 and 0.015 < good["rms_log_f00"] < 0.05         # 3% log-normal noise
    assert bad["rms_log_f00"] > 2 * good["rms_log_f00"]


def test_pinned_parameters_and_t0_range_are_reported(result):
    rows = {r["name"]: r for r in result["rows"]}
    assert rows["true"]["pinned"] == []
    pinned = {p["label"]: p for p in rows["narrow"]["pinned"]}
    assert pinned["sigma@0.6328"]["bound"] == "upper"          # the box excludes the true σ = 0.2
    assert all("misspecified" in p["message"] for p in pinned.values())
    assert rows["true"]["T0_passed"] is True


def test_held_out_data_must_use_fitted_wavelengths(tables, result):
    train, held = tables

    class R:  # the minimum a result needs here
        wavelengths = [0.6328]
        map_params = {"n": [1.5], "k": [0.0], "sigma": [0.2], "rho_L": [0.3]}
        model_spec = {"preset": TRUE[0], "options": {}}

        def model(self):
            return pf.model(TRUE[0])

    other = held.copy()
    other["wavelength_um"] = 1.06
    with pytest.raises(FitError, match=r"wavelength\(s\) \[1.06\] µm were not fitted"):
        held_out_residuals(R(), [other])


def test_t0_range_scores_the_distance_outside():
    ok = t0_index_range("n", [1.36, 1.34], [0.5, 0.6], [1.33, 1.38])
    assert ok.passed and ok.worst_value in (1.36, 1.34)
    bad = t0_index_range("n", [1.04, 1.36], [0.5, 0.6], [1.33, 1.38])
    assert not bad.passed and bad.worst_value == 1.04 and bad.worst_wavelength_um == 0.5
    np.testing.assert_allclose(bad.details["score"][0], (1.33 - 1.04) / 0.05)
    with pytest.raises(ModelError, match="lower 1.4 > upper 1.3"):
        t0_index_range("n", 1.35, 0.5, [1.4, 1.3])
