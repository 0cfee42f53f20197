"""Maximum a posteriori fit with nlopt: a multistart screen, then gradient-based local refinement.

Stage 1 (global): ``n_screen`` draws from the prior are scored with the MAP objective, ``-inf``
where a constraint is violated (:meth:`~pbrdf_fit.fit.likelihood.Objective.screen_logpost`); the
best ``n_starts`` feasible ones, plus the declared start, go to stage 2. If no draw is feasible
the constraints are reported as (probably) infeasible before any long computation. Stage 2
(local): each start is first refined without the constraints (``LD_LBFGS`` on the log posterior
alone: ~10 ms an evaluation on the 5-λ paint, against ~0.3 s for the constraint Jacobian); when
that optimum is feasible it is the answer. Otherwise nlopt ``LD_SLSQP`` (inequality constraints
with JAX gradients; ``LD_MMA`` as a fallback when SLSQP fails) continues from it and maximizes
the natural-space log posterior in the prior's coordinates (and ``LD_MMA`` continues a SLSQP run
that ended "roundoff limited" with no constraint active: :func:`_refine`). The returned point is the best
*feasible* local result; :attr:`MapResult.feasible` says whether it satisfies every constraint to
``constraint_tol`` — nlopt can stop on an infeasible point, and the result never hides that.

A local run also stops when it creeps (``stall_nats``, ``stall_window``): SLSQP on an active bound
can alternate between points just inside and just outside the constraint tolerance, gaining
~1e-3 nats an iteration, and ``ftol_rel`` (relative to a log posterior of ~4e4) never fires.
Measured on NIST PTFE at 1.064 µm (GGX + ``subsurface_hg``, 8 bound angles): the best feasible
log posterior moved by 3e-4 nats over 70 evaluations after reaching its optimum, and the start ran
towards ``maxeval`` (3,000 evaluations, ~45 min). A gain below 1e-3 nats locates the MAP to about
0.05 σ along every direction (½ δᵀHδ = 1e-3), far inside any posterior width; the stop is
recorded as ``"stalled"``.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import nlopt
import numpy as np

from ..errors import FitError
from .separable import is_separable, separable_map

__all__ = ["MapResult", "find_map", "start_coordinates", "RESULT_CODES"]

RESULT_CODES = {
    nlopt.SUCCESS: "success", nlopt.STOPVAL_REACHED: "stopval reached",
    nlopt.FTOL_REACHED: "ftol reached", nlopt.XTOL_REACHED: "xtol reached",
    nlopt.MAXEVAL_REACHED: "maxeval reached", nlopt.MAXTIME_REACHED: "maxtime reached",
    nlopt.FAILURE: "failure", nlopt.INVALID_ARGS: "invalid arguments",
    nlopt.OUT_OF_MEMORY: "out of memory", nlopt.ROUNDOFF_LIMITED: "roundoff limited",
    nlopt.FORCED_STOP: "forced stop",
}
#: the termination recorded when the stall rule stopped a local run (module docstring)
STALLED = "stalled"
#: largest constraint value a point may have and count as feasible (find_map's default)
CONSTRAINT_TOL = 1e-9


# nlopt ≥ 2.8 raises its own ``nlopt.runtime_error`` (not a RuntimeError) for a generic failure
_NLOPT_FAILURES = (RuntimeError, ValueError) + tuple(
    c for c in (getattr(nlopt, n, None) for n in ("exception", "runtime_error")) if isinstance(c, type))


@dataclass
class MapResult:
    """The MAP point with how it was found and how it satisfies the constraints."""

    u: np.ndarray
    labels: list
    logpost: float
    loglik: float
    constraints: np.ndarray
    max_violation: float
    feasible: bool
    termination: str
    algorithm: str
    n_evaluations: int
    seconds: float
    starts: list = field(default_factory=list)

    def natural(self, space) -> np.ndarray:
        return np.asarray(space.natural(self.u))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["u"] = self.u.tolist()
        d["constraints"] = self.constraints.tolist()
        return d

    @classmethod
    def from_dict(cls, d) -> "MapResult":
        d = dict(d)
        d["u"] = np.asarray(d["u"], dtype=np.float64)
        d["constraints"] = np.asarray(d["constraints"], dtype=np.float64)
        for k in ("logpost", "loglik", "max_violation", "seconds"):
            d[k] = float(d[k])              # JSON keeps ±inf as text ("-inf")
        return cls(**d)


class _Stall:
    """The best feasible log posterior of one local run, and whether it has stopped improving.

    nlopt calls the objective and the constraints at the same points (in either order); a point
    counts once both are known. ``stalled`` is true once ``window`` evaluations passed without
    the best feasible value gaining more than ``nats``.
    """

    def __init__(self, u0, constrained, constraint_tol, nats, window):
        self.u, self.f = np.array(u0, dtype=np.float64), -np.inf
        self.constrained, self.tol, self.nats, self.window = constrained, constraint_tol, nats, window
        self.pending, self.n, self.last_gain = {}, 0, 0

    def _seen(self, u, key, value):
        entry = self.pending.setdefault(u.tobytes(), {})
        entry[key] = value
        if "f" in entry and ("c" in entry or not self.constrained):
            del self.pending[u.tobytes()]
            if entry.get("c", -np.inf) <= self.tol and entry["f"] > self.f:
                if entry["f"] > self.f + self.nats:
                    self.last_gain = self.n
                self.u, self.f = np.array(u), entry["f"]
        if len(self.pending) > 8:               # points nlopt evaluated one way only
            self.pending.pop(next(iter(self.pending)))

    def value(self, u, f):
        self.n += 1
        self._seen(u, "f", f)

    def violation(self, u, c):
        self._seen(u, "c", c)

    @property
    def stalled(self) -> bool:
        return np.isfinite(self.f) and self.n - self.last_gain > self.window


def _local(objective, u0, lo, hi, algorithm, xtol_rel, ftol_rel, maxeval, constraint_tol,
           stall_nats, stall_window, constrained=True):
    n = objective.space.ndim
    opt = nlopt.opt(getattr(nlopt, algorithm), n)
    count = {"f": 0}
    constrained = bool(constrained and objective.n_constraints)
    best = _Stall(u0, constrained, constraint_tol, stall_nats, stall_window)
    # SLSQP starts from an identity Hessian, so its first step is the raw gradient: with a log
    # posterior of ~1e4 and gradients of ~1e5 (1,824 PTFE points) it leaves the box, the line
    # search fails and it stops after one evaluation claiming "ftol reached" at the start. The
    # objective is therefore divided by |log posterior| at the start (ftol_rel is unaffected).
    # Measured on PTFE at 0.532 µm from the declared start: unscaled, F00 only stops at the start
    # (log posterior −119,276 after 1 evaluation; scaled: −2,064 after 41) and the constrained
    # full-Mueller fit ends on an infeasible point (scaled: the feasible optimum in 9).
    v0, _ = objective.logpost(np.clip(u0, lo, hi))
    scale = max(1.0, abs(float(v0))) if np.isfinite(v0) else 1.0

    def f(u, grad):
        count["f"] += 1
        val, g = objective.logpost(u)
        if not np.isfinite(val):
            if grad.size:
                grad[:] = 0.0
            return -1e300
        if grad.size:
            grad[:] = np.nan_to_num(g) / scale
        best.value(u, float(val))
        if best.stalled:        # at once: opt.force_stop() lets SLSQP finish its iteration first
            raise nlopt.ForcedStop
        return val / scale

    opt.set_max_objective(f)
    opt.set_lower_bounds(np.where(np.isfinite(lo), lo, -np.inf))
    opt.set_upper_bounds(np.where(np.isfinite(hi), hi, np.inf))
    if constrained:
        def c(result, u, grad):
            val, jac = objective.constraints(u)
            best.violation(u, float(np.max(val, initial=-np.inf)))
            result[:] = val
            if grad.size:
                grad[:] = jac
        opt.add_inequality_mconstraint(c, np.full(objective.n_constraints, constraint_tol))
    opt.set_xtol_rel(xtol_rel)
    opt.set_ftol_rel(ftol_rel)
    opt.set_maxeval(maxeval)
    try:
        u = opt.optimize(np.clip(u0, lo, hi))
        code = opt.last_optimize_result()
    except nlopt.RoundoffLimited:  # nlopt drops x here: keep the best point it evaluated
        u, code = best.u, nlopt.ROUNDOFF_LIMITED
    except nlopt.ForcedStop:       # the stall rule: the best feasible point it evaluated
        return best.u, nlopt.FORCED_STOP, count["f"], STALLED
    except _NLOPT_FAILURES as e:  # nlopt.Failure and invalid-argument cases
        return np.asarray(u0), nlopt.FAILURE, count["f"], str(e) or type(e).__name__
    return np.asarray(u), code, count["f"], ""


def find_map(objective, *, start=None, n_starts=4, n_screen=64, algorithm="LD_SLSQP",
             xtol_rel=1e-9, ftol_rel=1e-12, maxeval=3000, constraint_tol=CONSTRAINT_TOL, seed=0,
             unconstrained_first=True, stall_nats=1e-3, stall_window=50, separable=True,
             progress=False) -> MapResult:
    """Find the MAP of ``objective`` (a :class:`~pbrdf_fit.fit.likelihood.Objective`).

    Parameters
    ----------
    start : array_like, optional
        Natural-space starting values (one per free coordinate, in ``space.labels`` order);
        default the centre of each prior's box (or its mean). A start outside the prior support
        is a :class:`FitError`.
    n_starts, n_screen : int
        Local refinements from the declared start plus the best ``n_starts - 1`` of ``n_screen``
        prior draws.
    unconstrained_first : bool
        Refine each start without the constraints first (``LD_LBFGS``, log posterior only); if
        that optimum satisfies every constraint it is the constrained optimum too (all
        multipliers zero) and the constraint Jacobian is never evaluated. Otherwise
        ``algorithm`` continues from it with the constraints.
    stall_nats, stall_window : float, int
        A local run stops once its best feasible log posterior gained less than ``stall_nats``
        over the last ``stall_window`` evaluations (module docstring); termination ``"stalled"``.
    separable : bool
        When no free parameter is shared across wavelengths, solve one problem per wavelength
        (exact: :mod:`~pbrdf_fit.fit.separable`); the screen, the starts and the local runs are
        then per wavelength and the result is assembled on the joint objective.
    """
    t0 = time.perf_counter()
    space = objective.space
    lo, hi = space.bounds_u()
    rng = np.random.default_rng(seed)
    u_start = start_coordinates(space, start)
    if u_start.shape != (space.ndim,):
        raise FitError(f"start has {u_start.size} values; the fit has {space.ndim} free "
                       f"coordinates {space.labels}")
    # a start on a bound (e.g. a previous MAP) may come back from natural space one ulp outside
    u_start = np.where(np.abs(u_start - lo) < 1e-12, lo, np.where(np.abs(u_start - hi) < 1e-12, hi, u_start))
    outside = [space.labels[i] for i in np.flatnonzero((u_start < lo) | (u_start > hi))]
    if outside:
        raise FitError(f"the start lies outside the prior support for {outside}: start "
                       f"{space.natural(u_start)[np.isin(space.labels, outside)]}, supports "
                       f"{[(e.lower, e.upper) for e in space.entries if e.label in outside]}")
    v0, _ = objective.logpost(u_start)
    if np.isnan(v0):
        raise FitError(f"the log posterior is NaN at the start {dict(zip(space.labels, space.natural(u_start).tolist()))}; "
                       "check the data (F00 > 0 for log residuals) and the parameter values")
    if separable and is_separable(objective):
        return separable_map(objective, u_start, find_map, n_starts=n_starts, n_screen=n_screen,
                             algorithm=algorithm, xtol_rel=xtol_rel, ftol_rel=ftol_rel,
                             maxeval=maxeval, constraint_tol=constraint_tol, seed=seed,
                             unconstrained_first=unconstrained_first, stall_nats=stall_nats,
                             stall_window=stall_window, progress=progress)
    starts = [u_start]
    if n_screen > 0 and n_starts > 1:
        U = space.sample_prior(rng, n_screen)
        val = objective.screen_logpost(U)
        order = np.argsort(-val)
        feasible = order[np.isfinite(val[order])]
        if feasible.size == 0 and objective.n_constraints:
            g0 = objective.constraint_values(u_start)
            raise FitError(f"none of {n_screen} prior draws (nor the start, max constraint value "
                           f"{np.max(g0):.3g}) satisfies the constraints: they look infeasible "
                           "under these priors (e.g. a DHR constraint no parameter value can meet)")
        starts += [U[i] for i in feasible[: n_starts - 1]]
    runs = []
    from tqdm import tqdm

    tol = dict(xtol_rel=xtol_rel, ftol_rel=ftol_rel, maxeval=maxeval, constraint_tol=constraint_tol,
               stall_nats=stall_nats, stall_window=stall_window)
    for u0 in tqdm(starts, desc="MAP starts", leave=False, disable=not progress):
        u, code, nev, msg, alg = _refine(objective, u0, lo, hi, algorithm, unconstrained_first, tol)
        val, _ = objective.logpost(u)
        g = objective.constraint_values(u)
        viol = float(np.max(g, initial=-np.inf))
        runs.append(dict(u=u, logpost=val, violation=viol, code=code, n=nev, alg=alg, msg=msg))
    ok = [r for r in runs if r["violation"] <= constraint_tol and np.isfinite(r["logpost"])]
    pick = max(ok or runs, key=(lambda r: r["logpost"]) if ok else (lambda r: -r["violation"]))
    g = objective.constraint_values(pick["u"])
    return MapResult(
        u=np.asarray(pick["u"]), labels=list(space.labels), logpost=float(pick["logpost"]),
        loglik=objective.loglik(pick["u"]), constraints=g,
        max_violation=float(np.max(g, initial=-np.inf)), feasible=bool(ok),
        termination=RESULT_CODES.get(pick["code"], str(pick["code"])) + (f" ({pick['msg']})" if pick["msg"] else ""),
        algorithm=pick["alg"], n_evaluations=int(sum(r["n"] for r in runs)),
        seconds=time.perf_counter() - t0,
        starts=[{"logpost": float(r["logpost"]), "max_violation": r["violation"],
                 "termination": RESULT_CODES.get(r["code"], str(r["code"]))
                 + (f" ({r['msg']})" if r["msg"] else "")} for r in runs])


def _finished(code, msg) -> bool:
    """A local run that ended on its own tolerances or on the stall rule (not on a failure)."""
    return code > 0 or msg == STALLED


def _refine(objective, u0, lo, hi, algorithm, unconstrained_first, tol):
    """One start's local refinement → (u, nlopt code, evaluations, message, algorithm used)."""
    nev0, label = 0, algorithm
    if unconstrained_first and objective.n_constraints:
        u, code, nev0, msg = _local(objective, u0, lo, hi, "LD_LBFGS", constrained=False, **tol)
        if _finished(code, msg) and np.max(objective.constraint_values(u)) <= tol["constraint_tol"]:
            return u, code, nev0, msg, "LD_LBFGS (constraints inactive)"
        if _finished(code, msg) and np.isfinite(objective.logpost(u)[0]):
            u0, label = u, f"LD_LBFGS->{algorithm}"
    u, code, nev, msg = _local(objective, u0, lo, hi, algorithm, **tol)
    if algorithm != "LD_MMA" and (code == nlopt.FAILURE or _violation(objective, u) > tol["constraint_tol"]):
        # SLSQP failed, or stopped outside the constraints (e.g. "roundoff limited" from an
        # infeasible start: NIST PTFE at literature indices ended 0.014 over the bound). MMA's
        # conservative steps keep a feasible point feasible; the better feasible result is kept.
        u2, code2, nev2, msg2 = _local(objective, u0, lo, hi, "LD_MMA", **tol)
        nev, label = nev + nev2, f"{label}->LD_MMA"
        if code == nlopt.FAILURE or _better(objective, u2, u, tol["constraint_tol"]):
            u, code, msg = u2, code2, msg2
    elif (algorithm != "LD_MMA" and code == nlopt.ROUNDOFF_LIMITED and objective.n_constraints
          and _violation(objective, u) < -ROUNDOFF_SLACK):
        # SLSQP "roundoff limited" with every constraint slack: no constrained optimum stops
        # there, the badly scaled problem stopped SLSQP (NIST PTFE at 1.064 µm, the exchange
        # loop's re-solve: 73 nats below the MAP, max g −7e-5, ∂/∂ω_b 5e6, and SLSQP restarted
        # from it stops again after 17 evaluations). MMA continues from SLSQP's point (there:
        # the MAP in 89 evaluations, 15 s); the better feasible result is kept.
        u2, code2, nev2, msg2 = _local(objective, u, lo, hi, "LD_MMA", **tol)
        nev, label = nev + nev2, f"{label}->LD_MMA"
        if _better(objective, u2, u, tol["constraint_tol"]):
            u, code, msg = u2, code2, msg2
    return u, code, nev0 + nev, msg, label


#: a constrained local run that ends "roundoff limited" with every constraint below −this (no
#: constraint active) is continued by ``LD_MMA`` (see :func:`_refine`)
ROUNDOFF_SLACK = 1e-6


def _violation(objective, u) -> float:
    return float(np.max(objective.constraint_values(u), initial=-np.inf))


def _better(objective, a, b, constraint_tol) -> bool:
    """Whether point ``a`` beats ``b``: feasible over infeasible, then the higher log posterior
    (or, both infeasible, the smaller violation)."""
    va, vb = _violation(objective, a), _violation(objective, b)
    if (va <= constraint_tol) != (vb <= constraint_tol):
        return va <= constraint_tol
    if va > constraint_tol:
        return va < vb
    return float(objective.logpost(a)[0]) > float(objective.logpost(b)[0])


def start_coordinates(space, start=None) -> np.ndarray:
    """Coordinates of a natural-space ``start`` (default: each prior's mean or box centre)."""
    return space.to_u(_default_start(space) if start is None else np.asarray(start, float))


def _default_start(space):
    out = []
    for e in space.entries:
        p = e.prior
        if hasattr(p, "mu") and e.lower <= p.mu <= e.upper:
            out.append(p.mu)
        elif e.coordinate == "log":
            out.append(float(np.sqrt(e.lower * e.upper)))
        elif np.isfinite(e.lower) and np.isfinite(e.upper):
            out.append(0.5 * (e.lower + e.upper))
        else:
            out.append(e.lower + 1.0 if np.isfinite(e.lower) else 0.0)
    return np.asarray(out, dtype=np.float64)
