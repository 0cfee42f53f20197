"""Is the MAP the mode? The posterior's draws are a second search of the same density.

The exported material is the MAP's. An optimizer that stops short (NIST PTFE 1.064 µm, one
session: SLSQP "roundoff limited" 73 nats below the maximum) leaves no trace in the MAP's own
record, but the sampler then finds draws far above it. :func:`mode_check` takes the chain's
highest draws (by the sampler's density), evaluates the MAP objective and its constraints there —
the very functions the optimizer maximized — and reports the gap. A feasible draw more than
:data:`MODE_GAP_NATS` above the MAP makes the verdict amber
(:func:`~pbrdf_fit.fit.verdict.verdict`): the material was exported from a point that is not the
best fit. One nat: a 7-dimensional Gaussian posterior's best of 16,000 draws lies within ~0.5 nat
of its mode, and a MAP short by a nat is off by more than a posterior standard deviation along
some direction; smaller gaps are the optimizer's tolerance.
"""

from __future__ import annotations

import numpy as np

from .optimize import CONSTRAINT_TOL

__all__ = ["MODE_GAP_NATS", "MODE_CANDIDATES", "mode_check"]

MODE_GAP_NATS = 1.0
#: the chain's highest draws (by the sampler's density) evaluated with the MAP objective
MODE_CANDIDATES = 8


def mode_check(objective, u_map, chain, log_prob, tol=MODE_GAP_NATS,
               candidates=MODE_CANDIDATES, constraint_tol=CONSTRAINT_TOL) -> dict:
    """The gap between the best feasible posterior draw and the MAP, in the MAP objective.

    ``chain`` (steps, walkers, ndim) and ``log_prob`` (steps, walkers) are the sampler's; the
    ``candidates`` draws of highest ``log_prob`` are evaluated with ``objective.logpost`` and
    ``objective.constraint_values`` (feasible: ≤ ``constraint_tol``, the MAP's own tolerance:
    :func:`~pbrdf_fit.fit.optimize.find_map`'s). Returns ``{"mode"`` (False when the gap
    exceeds ``tol``), ``"gap_nats"`` (None when no candidate is feasible), ``"map_logpost"``,
    ``"best_logpost"``, ``"step"``, ``"walker"``, ``"u"`` (the best draw), ``"checked"``,
    ``"tolerance_nats"}``."""
    lp = np.asarray(log_prob, dtype=np.float64)
    flat = np.where(np.isfinite(lp), lp, -np.inf).ravel()
    top = np.argsort(-flat, kind="stable")[:int(candidates)]
    top = top[np.isfinite(flat[top])]
    v_map = float(objective.logpost(np.asarray(u_map, dtype=np.float64))[0])
    best = None
    for i in top:
        step, walker = np.unravel_index(int(i), lp.shape)
        u = np.asarray(chain[step, walker], dtype=np.float64)
        v = float(objective.logpost(u)[0])
        feasible = np.all(objective.constraint_values(u) <= constraint_tol)
        if np.isfinite(v) and feasible and (best is None or v > best[0]):
            best = (v, int(step), int(walker), u)
    out = {"map_logpost": v_map, "checked": int(top.size), "tolerance_nats": float(tol),
           "gap_nats": None, "best_logpost": None, "step": None, "walker": None, "u": None,
           "mode": True}
    if best is not None:
        gap = best[0] - v_map
        out.update(gap_nats=gap, best_logpost=best[0], step=best[1], walker=best[2],
                   u=best[3].tolist(), mode=bool(gap <= tol))
    return out
