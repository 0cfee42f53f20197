"""Fast subset of the hard-case stability sweep of issue #9 (benchmarks/stability_sweep.py runs
the same code, :mod:`pbrdf_fit.fit.stability`, at 1e5 points): zero non-finite values and
gradients at extreme geometry and parameters, fixed seeds."""

import numpy as np
import pytest

from pbrdf_fit.fit import stability as st

SEED = 9
N = 3000
# one model per distribution / shadowing family, all bulk terms covered
VALUE_MODELS = ["pg+all_bulk+rho_s", "preset:torrance_sparrow", "preset:ggx_smith",
                "preset:beard_maxwell_polarized"]


def _models(labels):
    return st.sweep_models(labels)


def test_sweep_hits_the_singular_points():
    rng = np.random.default_rng(SEED)
    ti, tr, ph = st.sample_angles(rng, N)
    c = st.singular_counts(ti, tr, ph)
    # every singular point of DESIGN §3 is hit exactly, many times
    for key in ("theta_i_zero", "theta_r_zero", "grazing_i", "grazing_r", "phi_pi", "phi_zero",
                "phi_tiny", "exact_specular", "exact_retro", "both_normal"):
        assert c[key] >= 20, (key, c)
    p = st.sample_params(_models(["pg+all_bulk+rho_s"])[0][1], rng, N)
    assert np.sum(p["k"] == 0.0) >= 100 and np.sum(p["rho_L"] == 0.0) >= 100
    assert np.sum(p["rho_B"] == 1.0 - 1e-12) >= 100 and np.sum(p["sigma"] == 1e-4) >= 100


@pytest.mark.parametrize("label,m", _models(VALUE_MODELS), ids=VALUE_MODELS)
def test_values_and_gradients_finite(label, m):
    r = st.sweep_mueller(m, N, seed=SEED, batch=N)
    assert r["points"] == N and r["nonfinite"] == 0, r["offenders"]
    g = st.sweep_grad(m, N, seed=SEED, batch=N)
    assert g["points"] == N and g["nonfinite"] == 0, (g["nonfinite_by_argument"], g["offenders"])


def test_first_row_emissivity_and_gradient_finite():
    (label, m), = _models(["preset:ggx_smith"])
    out = st.sweep_first_row(m, 200, seed=SEED, batch=200, order=4)
    r, e = out["first_row"], out["emissivity"]
    assert r["points"] == 200 and r["nonfinite"] == 0, r["offenders"]
    assert e["nonfinite"] == 0, e["offenders"]


def test_likelihood_gradient_finite_on_the_bounds():
    """ρL = 0 exactly with a narrow lobe made F00 ~ 1e-200 at data points: the gradient of the
    normalized elements F_ij/F00 was NaN there before the 1e-150 floor in likelihood.py."""
    (label, m), = _models(["preset:priest_germer_shadowed"])
    out = st.sweep_likelihood(m, 400, seed=SEED, batch=400, n_constraints=0)
    r = out["likelihood"]
    assert r["on_bounds"] >= 200
    assert r["points"] == 400 and r["nonfinite"] == 0, r["offenders"]
