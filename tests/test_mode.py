"""Is the MAP the mode (pbrdf_fit/fit/mode.py)? A feasible posterior draw well above the MAP, in
the objective the optimizer maximized, is reported and makes the verdict amber; a draw that beats
the MAP only by breaking a constraint does not count."""

import numpy as np
import pytest

from pbrdf_fit.fit.mode import MODE_GAP_NATS, mode_check
from pbrdf_fit.fit.verdict import verdict
from fit_cases import glossy_fit

@pytest.fixture(scope="module")
def fitted():
    return glossy_fit()      # the physical bound is active at the MAP (near grazing)


def _chain(points):
    """A chain (steps, 2 walkers, ndim) holding ``points``, each walker's log density its own
    objective value (what ranks the candidates)."""
    pts = np.asarray(points, dtype=np.float64)
    chain = np.repeat(pts[:, None, :], 2, axis=1)
    return chain, np.repeat(np.arange(len(pts), 0, -1, dtype=float)[:, None], 2, axis=1)


def _below(obj, u, nats):
    """A feasible point ``nats`` or more below ``u`` in the objective (along −∇, halving steps)."""
    v0, g = obj.logpost(u)
    step = 1e-3 * g / np.linalg.norm(g)
    while True:
        w = u - step
        if obj.logpost(w)[0] < v0 - nats and np.all(obj.constraint_values(w) <= 0.0):
            return w
        step = 2.0 * step


def test_the_map_is_the_mode_of_draws_around_it(fitted):
    obj, u = fitted
    rng = np.random.default_rng(0)
    chain, lp = _chain([u + 1e-4 * rng.standard_normal(u.size) for _ in range(5)] + [u])
    rec = mode_check(obj, u, chain, lp)
    assert rec["mode"] and rec["gap_nats"] <= 1e-9 and rec["checked"] == 8


def test_a_map_short_of_a_feasible_draw_is_not_the_mode(fitted):
    obj, u = fitted
    short = _below(obj, u, 5.0)
    chain, lp = _chain([short, u, short])
    rec = mode_check(obj, short, chain, lp)
    gap = obj.logpost(u)[0] - obj.logpost(short)[0]
    assert not rec["mode"] and rec["gap_nats"] == pytest.approx(gap, rel=1e-12) and gap > 5.0
    assert (rec["step"], rec["walker"]) == (1, 0) and np.allclose(rec["u"], u)
    v = verdict(_passing(), type("R", (), {"sampling": None, "convergence": None,
                                           "draw_checks": None, "map": {"mode_check": rec}})())
    assert v["state"] == "warn" and "the MAP is not the mode" in v["headline"]


def test_a_draw_above_the_map_only_by_breaking_a_constraint_does_not_count(fitted):
    obj, u = fitted
    g = obj.constraint_values(u)
    assert g.max() > -1e-6, "the case needs the physical bound active at the MAP"
    _, grad = obj.logpost(u)
    out = None
    for t in 10.0 ** np.arange(-6, 0):           # along the gradient: higher, and infeasible
        w = u + t * grad / np.linalg.norm(grad)
        if obj.logpost(w)[0] > obj.logpost(u)[0] + 2 * MODE_GAP_NATS and obj.constraint_values(w).max() > 0:
            out = w
            break
    assert out is not None
    chain, lp = _chain([out])
    rec = mode_check(obj, u, chain, lp)
    assert rec["mode"] and rec["gap_nats"] is None
    chain, lp = _chain([out, u])
    rec = mode_check(obj, u, chain, lp)
    assert rec["mode"] and rec["gap_nats"] == 0.0 and rec["step"] == 1


def _passing():
    from pbrdf_fit.checks.suitability import CheckResult, SuitabilityReport

    return SuitabilityReport([CheckResult("T2 interpolated DHR", True, 0.9, 70.0, 0.6328, 1e-6, "c")])
