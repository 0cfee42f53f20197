"""The MAP separated by wavelength (pbrdf_fit.fit.separable) equals the joint one."""

import numpy as np
import pandas as pd

import pbrdf_fit as pf
from pbrdf_fit.fit.data import fit_data
from pbrdf_fit.fit.likelihood import LikelihoodOptions, Objective
from pbrdf_fit.fit.optimize import find_map
from pbrdf_fit.fit.parameters import ParameterSpace
from pbrdf_fit.fit.separable import _joint_index, is_separable, wavelength_objective
from fit_cases import synthetic_table

MODEL = pf.model("priest_germer", bulk=("lambertian",))
TRUTH = dict(n=1.52, k=0.01, sigma=0.15, rho_L=0.6)
PRIORS = dict(n={"prior": "uniform", "lower": 1.2, "upper": 2.2},
              k={"prior": "uniform", "lower": 0.0, "upper": 0.3},
              sigma={"prior": "log_uniform", "lower": 0.02, "upper": 1.0},
              rho_L={"prior": "uniform", "lower": 0.0, "upper": 1.0})


def _objective(priors, dhr=(0.45, 0.45)):
    """The synthetic paint at two wavelengths with a lab DHR each that the data disagree with
    (the DHR constraint is active at the MAP)."""
    rng = np.random.default_rng(11)
    table = pd.concat([synthetic_table(MODEL, TRUTH, wl, rng) for wl in (0.5, 0.6328)])
    data = fit_data(table)
    data = type(data)(**{**data.__dict__, "dhr": np.asarray(dhr), "dhr_sigma": np.array([0.02, 0.02]),
                         "dhr_theta_i": float(np.deg2rad(8.0))})
    return Objective(MODEL, ParameterSpace(MODEL, data.wavelengths, priors), data,
                     LikelihoodOptions(bound=False, dhr="constraint"))


def test_only_unshared_problems_separate():
    assert is_separable(_objective(PRIORS))
    assert not is_separable(_objective({**PRIORS, "sigma": {**PRIORS["sigma"], "shared": True}}))


def test_the_log_posterior_and_constraints_decompose_by_wavelength():
    """What makes the separation exact, checked on the compiled functions themselves."""
    obj = _objective(PRIORS)
    u = obj.space.to_u(np.asarray([1.5, 1.6, 0.01, 0.05, 0.2, 0.3, 0.5, 0.7]))
    total, parts = obj.logpost(u)[0], 0.0
    g = obj.constraint_values(u)
    for j in range(2):
        sub, idx = wavelength_objective(obj, j), _joint_index(obj, j)
        parts += sub.logpost(u[idx])[0]
        gj = sub.constraint_values(u[idx])
        np.testing.assert_allclose(gj, g[[j, 2 + j]], rtol=1e-12, atol=1e-15)   # DHR upper, lower
    np.testing.assert_allclose(parts, total, rtol=1e-12)


def test_separable_map_equals_the_joint_map():
    obj = _objective(PRIORS)
    sep = find_map(obj, n_starts=2, n_screen=512, seed=0)  # (jointly, few draws meet both DHRs)
    joint = find_map(obj, n_starts=2, n_screen=512, seed=0, separable=False)
    assert sep.algorithm.startswith("per wavelength") and not joint.algorithm.startswith("per")
    assert sep.feasible and joint.feasible
    assert sep.max_violation > -1e-6                    # on the active DHR constraint
    assert sep.logpost >= joint.logpost - 1e-7 * abs(joint.logpost)
    np.testing.assert_allclose(sep.natural(obj.space), joint.natural(obj.space), rtol=2e-3)
    np.testing.assert_allclose(sep.logpost, obj.logpost(sep.u)[0], rtol=1e-14)
    assert {s["wavelength_um"] for s in sep.starts} == {0.5, 0.6328}
    assert sep.termination.count("µm:") == 2
