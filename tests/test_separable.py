"""The MAP separated by wavelength (pbrdf_fit.fit.separable) equals the joint one."""

import numpy as np

from pbrdf_fit.fit.optimize import find_map
from pbrdf_fit.fit.separable import joint_index, is_separable, wavelength_objective
from fit_cases import PAINT_PRIORS, two_wavelength_paint

# the fit tests' two-wavelength paint, with σ free per wavelength (nothing shared)
PRIORS = {**PAINT_PRIORS, "sigma": {k: v for k, v in PAINT_PRIORS["sigma"].items() if k != "shared"}}


def _objective(priors, dhr=(0.45, 0.45)):
    """A lab DHR at each wavelength that the data disagree with (the DHR constraint is active at
    the MAP)."""
    return two_wavelength_paint(dict(bound=False, dhr="constraint"), dhr=dhr, priors=priors)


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
        sub, idx = wavelength_objective(obj, j), joint_index(obj, j)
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
