"""The physical bound on the continuum: an exchange (cutting-plane) loop around the MAP.

r_0 + |r⃗| ≤ 1 must hold at every θ ∈ [0°, 89.9°] and every fit wavelength — a semi-infinite
constraint. The optimizer can only enforce it at finitely many angles (``theta_grid_deg``), and a
bound checked on a fixed grid is only as good as the grid: on NIST PTFE every polarized-bulk MAP
on the default grid (0, 40, 60, 75, 84, 88, 89.9°) broke it at θ ≈ 68–74°, between grid angles.

So after each solve the accurate adaptive integral looks for the worst angle of every wavelength
on the continuum (:func:`~pbrdf_fit.checks.suitability.worst_bound`: a 92-angle grid, then local
refinement). Every worst angle whose bound exceeds 1 − ``margin``/2 and that is not yet in the
set is added to the constraint angles, and the MAP is solved again from the previous one, with the
constrained algorithm directly (no unconstrained first pass). The loop
ends when no wavelength has such an angle (the accurate bound then holds with half the margin to
spare, everywhere the refinement can see), or after ``max_exchange_rounds`` added rounds. Each
round is recorded (``FitResult.map["exchange"]``) and the final angle set is the one the sampler's
boundary uses. The angles are data to the compiled functions (:meth:`Objective.with_theta_grid`):
adding one recompiles nothing unless it needs a new bucket of slots, and never the log posterior.
"""

from __future__ import annotations

import time

import numpy as np

from ..checks.suitability import worst_bound
from .optimize import find_map

__all__ = ["exchange_map"]

#: angles closer than this (degrees) to one already in the set are not added again
_SAME_ANGLE_DEG = 1e-3


def exchange_map(obj, mp, *, seed=0, optimizer=None, progress=False, rtol=1e-6):
    """(objective with the final angle set, its MAP, rounds) starting from ``mp`` on ``obj``.

    ``optimizer`` are :func:`~pbrdf_fit.fit.optimize.find_map` options; the re-solves start from
    the previous MAP alone (no new screen).
    """
    opts = obj.options
    # the previous MAP is feasible on the previous angles and close to the new optimum: the
    # constrained algorithm starts from it directly (an unconstrained L-BFGS first would walk to
    # the far, infeasible unconstrained optimum — on NIST PTFE at literature indices SLSQP then
    # ended 0.014 over the bound and the loop stopped on an infeasible MAP)
    kw = {k: v for k, v in dict(optimizer or {}).items() if k not in ("start", "n_starts", "progress")}
    kw["unconstrained_first"] = False
    rounds = []
    for k in range(opts.max_exchange_rounds + 1):
        t0 = time.perf_counter()
        grid = np.asarray(obj.options.theta_grid_deg, float)
        worst = worst_bound(obj.model, obj.space.params_numpy(mp.u), obj.data.wavelengths, rtol=rtol)
        check_s = time.perf_counter() - t0
        add = sorted({float(np.round(t, 4)) for t, b in zip(worst["theta_deg"], worst["bound"])
                      if b > 1.0 - 0.5 * opts.margin and np.min(np.abs(grid - t)) > _SAME_ANGLE_DEG})
        rounds.append({"round": k, "theta_grid_deg": grid.tolist(), "logpost": float(mp.logpost),
                       "feasible": bool(mp.feasible),
                       "worst_theta_deg": worst["theta_deg"].tolist(),
                       "worst_bound": worst["bound"].tolist(),
                       "integration_error": worst["error"].tolist(), "added_deg": add,
                       "check_s": check_s})
        if not add or k == opts.max_exchange_rounds:
            break
        t0 = time.perf_counter()
        obj = obj.with_theta_grid(np.concatenate([grid, add]))
        mp = find_map(obj, start=obj.space.natural(mp.u), n_starts=1, seed=seed, progress=progress,
                      **kw)
        rounds[-1]["solve_s"] = time.perf_counter() - t0
    return obj, mp, rounds
