"""Suitability tests T0–T3 (DESIGN §7; paper §4.1–4.3).

Each test returns a :class:`CheckResult` with its worst case (value, θ, λ), pass/fail, the
tolerance used and the integration error at the worst case. ``SuitabilityReport`` collects them
for reports and exports (``to_dict``).

A *material* for T2/T3 is a wavelength grid and parameters that broadcast against it: values of
shape ``(n_λ,)`` (or scalars) — e.g. the output of a spectral interpolation. The θ grid defaults to
0° … 89.9°; the worst grid point is then refined on a finer local grid, so the reported worst
angle is not limited to the grid spacing.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from .._json import jsonable as _jsonable
from ..errors import ModelError
from ..hemisphere.dhr import hemispherical_reflectance
from ..hemisphere.emissivity import dolp, emissivity_from_first_row, polarized_bound

__all__ = ["CheckResult", "SuitabilityReport", "t0_index_plausibility", "t1_reference_dhr",
           "t2_interpolated_dhr", "t3_emission_polarization", "t2_score", "t3_score", "t2_scores",
           "t0_index_range",
           "run_suitability", "worst_bound", "DEFAULT_THETA_DEG", "decided", "bound_error",
           "DECISION_MARGIN", "REPORT_RTOL", "refine_worst", "dolp_of_rows"]

DEFAULT_THETA_DEG = np.concatenate([np.arange(0.0, 89.0, 1.0), [89.0, 89.5, 89.9]])


@dataclass
class CheckResult:
    """Outcome of one suitability test (worst case first, then the verdict)."""

    name: str
    passed: bool
    worst_value: float
    worst_theta_deg: float | None
    worst_wavelength_um: float | None
    tolerance: float
    criterion: str
    integration_error: float = 0.0
    details: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return _jsonable(asdict(self))

    @property
    def code(self) -> str:
        """``"T0"`` … ``"T3"``."""
        return self.name.split()[0]

    def summary(self) -> str:
        where = []
        if self.worst_theta_deg is not None:
            where.append(f"θ = {self.worst_theta_deg:.3f}°")
        if self.worst_wavelength_um is not None:
            where.append(f"λ = {self.worst_wavelength_um:.4g} µm")
        verdict = "PASS" if self.passed else "FAIL"
        return (f"{self.name}: {verdict} — worst {self.worst_value:.6g} at {', '.join(where)} "
                f"({self.criterion}, tol {self.tolerance:g})")


@dataclass
class SuitabilityReport:
    """All tests run on one material; ``passed`` only if every test passed."""

    results: list[CheckResult]

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.results)

    def __getitem__(self, name: str) -> CheckResult:
        for r in self.results:
            if r.name.split()[0] == name or r.name == name:
                return r
        raise KeyError(f"no test {name!r}; have {[r.name for r in self.results]}")

    def to_dict(self) -> dict:
        return {"passed": self.passed, "tests": [r.to_dict() for r in self.results]}

    @classmethod
    def from_dict(cls, d) -> SuitabilityReport:
        """The inverse of :meth:`to_dict` (``passed`` is recomputed from the tests)."""
        return cls([CheckResult(**t) for t in d["tests"]])

    def only(self, *codes) -> SuitabilityReport:
        """The tests whose code (``"T0"`` … ``"T3"``) is among ``codes``, in order."""
        return SuitabilityReport([r for r in self.results if r.name.split()[0] in codes])

    def summary(self) -> str:
        return "\n".join(r.summary() for r in self.results)


# -- T0 ------------------------------------------------------------------------------------------
def t0_index_plausibility(n_fit, k_fit, wavelength, n_lit, k_lit, n_sigma=None, k_sigma=None,
                          max_z=3.0, rel_range=0.1) -> CheckResult:
    """Fitted n, k against literature values at the same wavelengths.

    With literature uncertainties (``n_sigma``, ``k_sigma``) the score is |fit − lit|/σ and must
    be ≤ ``max_z``; without them the relative deviation |fit − lit|/max(|lit|, 0.01) must be
    ≤ ``rel_range`` (scored as a z-like ratio deviation/rel_range ≤ 1). Worst over λ and n/k.
    """
    wl = np.atleast_1d(np.asarray(wavelength, float))
    arrs = [np.broadcast_to(np.asarray(a, float), wl.shape) for a in (n_fit, k_fit, n_lit, k_lit)]
    n_fit, k_fit, n_lit, k_lit = arrs
    scores = {}
    for label, fit, lit, sig in (("n", n_fit, n_lit, n_sigma), ("k", k_fit, k_lit, k_sigma)):
        if sig is not None:
            s = np.broadcast_to(np.asarray(sig, float), wl.shape)
            if np.any(s <= 0):
                raise ModelError(f"T0: literature uncertainty of {label} must be > 0, got {s.min()}")
            scores[label] = (np.abs(fit - lit) / s, max_z, "z")
        else:
            dev = np.abs(fit - lit) / np.maximum(np.abs(lit), 0.01)
            scores[label] = (dev / rel_range, 1.0, "relative/range")
    worst_label = max(scores, key=lambda k: np.max(scores[k][0] / scores[k][1]))
    vals, lim, kind = scores[worst_label]
    i = int(np.argmax(vals))
    passed = all(np.all(v <= lim_) for v, lim_, _ in scores.values())
    return CheckResult(
        "T0 index plausibility", bool(passed), float(vals[i]), None, float(wl[i]), float(lim),
        f"{worst_label}: {kind} score ≤ {lim:g}",
        details={"n_fit": n_fit, "k_fit": k_fit, "n_lit": n_lit, "k_lit": k_lit,
                 "wavelength_um": wl, "worst_parameter": worst_label})


def t0_index_range(name, values, wavelength, allowed) -> CheckResult:
    """A fitted index (``n``, ``k`` or a bulk ``n_b``) against a literature range ``[lo, hi]``.

    For materials the shipped database lacks (PTFE: n ≈ 1.35, k ≈ 0): the range comes from the
    run file. The score is the distance outside the range in units of its width (0 inside); it
    passes when every wavelength's value lies in ``[lo, hi]``.
    """
    lo, hi = (float(x) for x in allowed)
    if not hi >= lo:
        raise ModelError(f"T0: literature range of {name!r} has lower {lo:g} > upper {hi:g}")
    wl = np.atleast_1d(np.asarray(wavelength, float))
    v = np.broadcast_to(np.asarray(values, float), wl.shape)
    width = max(hi - lo, 1e-12)
    score = np.maximum(lo - v, v - hi).clip(min=0.0) / width
    i = int(np.argmax(score))
    return CheckResult(
        f"T0 index plausibility ({name})", bool(np.all((v >= lo) & (v <= hi))), float(v[i]), None,
        float(wl[i]), 0.0, f"{name} in [{lo:g}, {hi:g}] (literature)",
        details={"values": v, "wavelength_um": wl, "range": [lo, hi], "score": score})


# -- T1 ------------------------------------------------------------------------------------------
def t1_reference_dhr(model, params, wavelengths, dhr_lab, dhr_lab_sigma, theta_lab_deg=8.0,
                     n_sigma=2.0, rtol=1e-6) -> CheckResult:
    """DHR of the fitted (not interpolated) model at each reference λ and θ_lab vs the sphere.

    Passes if |DHR_model − DHR_lab| ≤ n_sigma · sqrt(σ_lab² + err_int²) at every λk.
    ``params`` broadcast against ``wavelengths`` (one parameter set per reference wavelength).
    """
    wl = np.atleast_1d(np.asarray(wavelengths, float))
    lab = np.broadcast_to(np.asarray(dhr_lab, float), wl.shape)
    sig = np.broadcast_to(np.asarray(dhr_lab_sigma, float), wl.shape)
    if np.any(sig <= 0):
        raise ModelError(f"T1: DHR uncertainty must be > 0 (got {sig.min()}); pass the sphere's "
                         f"stated uncertainty")
    res = hemispherical_reflectance(model, _per_wavelength(params, wl), math.radians(theta_lab_deg),
                                    wl, rtol=rtol)
    dhr = np.broadcast_to(np.asarray(res.value)[..., 0], wl.shape)
    err = np.broadcast_to(np.asarray(res.error)[..., 0], wl.shape)
    z = np.abs(dhr - lab) / np.sqrt(sig**2 + err**2)
    i = int(np.argmax(z))
    return CheckResult(
        "T1 reference DHR", bool(np.all(z <= n_sigma)), float(z[i]), float(theta_lab_deg),
        float(wl[i]), float(n_sigma), "|DHR_model − DHR_lab| / σ ≤ tol",
        integration_error=float(err[i]),
        details={"wavelength_um": wl, "dhr_model": dhr, "dhr_lab": lab, "dhr_lab_sigma": sig,
                 "rule": res.rule, "order": res.order})


def _per_wavelength(params, wl):
    out = {}
    for k, v in params.items():
        a = np.asarray(v, float)
        if a.ndim and a.shape[-1] not in (1, wl.shape[-1]):
            raise ModelError(f"parameter {k!r} has {a.shape[-1]} values on its last axis but there "
                             f"are {wl.shape[-1]} wavelengths")
        out[k] = a
    return out


# Decisions computed to certainty (issue: accuracy that matches its use). A grid point stops
# refining once its T2/T3 verdict cannot flip, |score − tol| > DECISION_MARGIN · e (e the error
# bound of r_0 + |r⃗|), and it is either known to REPORT_RTOL or provably not a worst case (the
# reported worst values are then known to REPORT_RTOL); points near the decision keep climbing
# to the requested rtol.
DECISION_MARGIN = 2.0
REPORT_RTOL = 1e-3


def bound_error(err):
    """Error bound of r_0 + |r⃗| (and of the T2 score) from element errors (..., 4):
    |Δ(r_0 + |r⃗|)| ≤ |Δr_0| + |Δr⃗|."""
    err = np.asarray(err)
    return err[..., 0] + np.sqrt(np.sum(err[..., 1:] ** 2, axis=-1))


def _worst_keys(r, err):
    """(value, error bound) of each quantity whose maximum a T2/T3 result reports: the bound
    r_0 + |r⃗|, r_0 (the most negative e0) and the emission DoLP |r_lin|/(1 − r_0) (where e0 > 0;
    its bound is |Δr_lin| + DoLP |Δr_0| over e0, infinite where e0 − |Δr_0| ≤ 0)."""
    r, err = np.asarray(r), np.asarray(err)
    lin = np.hypot(r[..., 1], r[..., 2])
    dlin = np.hypot(err[..., 1], err[..., 2])
    e0 = 1.0 - r[..., 0]
    ok = e0 - err[..., 0] > 0
    safe = np.where(ok, e0, 1.0)
    d = np.where(ok, lin / safe, np.inf)
    dd = np.where(ok, (dlin + d * err[..., 0]) / np.where(ok, e0 - err[..., 0], 1.0), np.inf)
    return ((polarized_bound(r), bound_error(err)), (r[..., 0], err[..., 0]), (d, dd))


def decided(tol, margin=DECISION_MARGIN, report_rtol=REPORT_RTOL):
    """``settle(r, err)`` for :func:`~pbrdf_fit.hemisphere.dhr.hemispherical_reflectance`: True
    where the T2 score (which also decides T3: DoLP ≤ 1 ⟺ r_0 + |r⃗| ≤ 1, and e0 > 0 follows) is
    farther than ``margin`` error bounds from ``tol``, and the point is either known to
    ``report_rtol`` or cannot be the worst case of any reported quantity (bound, r_0, DoLP: its
    value plus error lies below the largest value minus error seen so far, in this call or an
    earlier one of the same ladder).

    The closure keeps those running lower bounds of the maxima, so make one per integral."""
    best = [-np.inf, -np.inf, -np.inf]

    def settle(r, err):
        eb = bound_error(err)
        far = np.abs(t2_scores(r) - tol) > margin * eb
        known = eb <= report_rtol * np.maximum(np.abs(polarized_bound(r)), 1e-300)
        beaten = np.ones(eb.shape, bool)
        for j, (v, e) in enumerate(_worst_keys(r, err)):
            finite = np.isfinite(v) & np.isfinite(e)
            lower = np.where(finite, v - np.where(finite, e, 0.0), -np.inf)
            if lower.size:
                best[j] = max(best[j], float(np.max(lower)))
            beaten &= finite & (np.where(finite, v + np.where(finite, e, 0.0), np.inf) < best[j])
        return far & (known | beaten)
    return settle


def _first_row_grid(model, params, wavelengths, theta_deg, rtol, order=None, decide_tol=None):
    """r (n_θ, n_λ, 4) and its error on the θ × λ grid (``order`` fixes the quadrature order;
    ``decide_tol``: stop refining points whose T2/T3 verdict at that tolerance is decided)."""
    wl = np.atleast_1d(np.asarray(wavelengths, float))
    th = np.radians(np.asarray(theta_deg, float))
    p = {k: np.asarray(v, float)[None, ...] if np.ndim(v) else v
         for k, v in _per_wavelength(params, wl).items()}
    settle = None if decide_tol is None else decided(decide_tol)
    res = hemispherical_reflectance(model, p, th[:, None], wl[None, :], rtol=rtol, order=order,
                                    settle=settle)
    res.decision = None if decide_tol is None else {
        "margin": DECISION_MARGIN, "report_rtol": REPORT_RTOL, "tolerance": float(decide_tol)}
    shape = (th.size, wl.size, 4)
    return (np.broadcast_to(np.asarray(res.value), shape), np.broadcast_to(np.asarray(res.error), shape),
            res)


def _local_score(model, params, wl, il, rtol, order, score_of_row):
    """θ (deg) → score at wavelength index ``il``, at the grid's quadrature order."""
    p_l = {k: np.atleast_1d(np.asarray(v, float)[..., il] if np.ndim(v) else v)
           for k, v in _per_wavelength(params, wl).items()}

    def fn(local):
        rr, _, _ = _first_row_grid(model, p_l, wl[il:il + 1], local, rtol, order=order or None)
        return score_of_row(rr)

    return fn


def refine_worst(theta_deg, i, score_fn):
    """Refine the worst grid angle on a local grid of 41 points between its neighbours (at the
    quadrature order the grid needed, so no new order ladder is climbed)."""
    th = np.asarray(theta_deg, float)
    lo = th[max(i - 1, 0)]
    hi = th[min(i + 1, th.size - 1)]
    local = np.linspace(lo, hi, 41)
    vals = score_fn(local)
    j = int(np.argmax(vals))
    return float(local[j]), float(vals[j])


# -- T2 ------------------------------------------------------------------------------------------
def t2_scores(r):
    """Per-point T2 score max(r_0 + |r⃗| − 1, −r_0) of first rows r (..., 4); ≤ 0 is physical."""
    r = np.asarray(r)
    return np.maximum(polarized_bound(r) - 1.0, -r[..., 0])


def t2_score(r, err, theta_deg, wavelengths, tol=1e-6, refined=None, integration=None) -> CheckResult:
    """The T2 verdict from first rows ``r`` (n_θ, n_λ, 4) on a θ × λ grid and their error ``err``.

    Pure: no integration happens here. ``refined`` is an optional ``(θ_deg, score)`` found by
    refining the worst grid point (it replaces the grid's worst when it is worse);
    ``integration`` (``rule``, ``order``, ``converged``) describes how ``r`` was computed.
    """
    theta_deg = np.asarray(theta_deg, float)
    wl = np.atleast_1d(np.asarray(wavelengths, float))
    r, err = np.asarray(r), np.asarray(err)
    score = t2_scores(r)
    it, il = np.unravel_index(int(np.argmax(score)), score.shape)
    worst_theta, worst_score = float(theta_deg[it]), float(score[it, il])
    if refined is not None and refined[1] > worst_score:
        worst_theta, worst_score = float(refined[0]), float(refined[1])
    negative = worst_score == float(-r[it, il, 0]) and r[it, il, 0] < 0
    value = -worst_score if negative else worst_score + 1.0
    return CheckResult(
        "T2 interpolated DHR", bool(worst_score <= tol), float(value), worst_theta, float(wl[il]),
        float(tol), "0 ≤ r_0 and r_0 + |r⃗| ≤ 1 + tol",
        integration_error=float(bound_error(err)[it, il]),
        details={"max_dhr": float(np.max(r[..., 0])), "min_dhr": float(np.min(r[..., 0])),
                 "max_polarized_bound": float(np.max(polarized_bound(r))),
                 "max_integration_error": float(np.max(err)), **(integration or {})})


def t2_interpolated_dhr(model, params, wavelengths, theta_deg=None, tol=1e-6, rtol=1e-6,
                        refine=True, grid=None) -> CheckResult:
    """0 ≤ DHR(θ, λ) and the polarized-input bound r_0 + |r⃗| ≤ 1 for all θ in [0°, 90°), all λ.

    The score is max(r_0 + |r⃗| − 1, −r_0) (≤ 0 is physical); passes if ≤ ``tol``. The reported
    worst value is r_0 + |r⃗| (or r_0 when negativity is the worse violation).
    """
    theta_deg = DEFAULT_THETA_DEG if theta_deg is None else np.asarray(theta_deg, float)
    wl = np.atleast_1d(np.asarray(wavelengths, float))
    r, err, res = grid or _first_row_grid(model, params, wl, theta_deg, rtol, decide_tol=tol)
    refined = None
    if refine:
        it, il = np.unravel_index(int(np.argmax(t2_scores(r))), r.shape[:2])
        refined = refine_worst(theta_deg, it, _local_score(
            model, params, wl, il, rtol, res.order, lambda rr: t2_scores(rr)[:, 0]))
    return t2_score(r, err, theta_deg, wl, tol, refined, _integration(res))


def _integration(res):
    out = {"rule": res.rule, "order": res.order, "converged": bool(res.converged)}
    if getattr(res, "decision", None):
        out["decided_to_certainty"] = res.decision
    return out


# -- T3 ------------------------------------------------------------------------------------------
def dolp_of_rows(r):
    return dolp(np.asarray(emissivity_from_first_row(r)))


def t3_score(r, err, theta_deg, wavelengths, tol=1e-6, refined=None, integration=None) -> CheckResult:
    """The T3 verdict from first rows ``r`` (n_θ, n_λ, 4) on a θ × λ grid (pure; see
    :func:`t2_score` for ``refined`` and ``integration``). e0 ≤ 0 anywhere is a failure in
    itself, reported at the most negative e0; otherwise the worst DoLP."""
    theta_deg = np.asarray(theta_deg, float)
    wl = np.atleast_1d(np.asarray(wavelengths, float))
    e = np.asarray(emissivity_from_first_row(np.asarray(r)))
    d = dolp(e)
    err = np.broadcast_to(np.asarray(err), np.shape(r))
    max_err = float(np.max(err))
    bad_e0 = e[..., 0] <= 0
    if np.any(bad_e0):
        # the most negative e0 is the worst case
        idx = np.unravel_index(int(np.argmin(np.where(bad_e0, e[..., 0], np.inf))), bad_e0.shape)
        return CheckResult(
            "T3 emission polarization", False, float(e[idx][0]), float(theta_deg[idx[0]]),
            float(wl[idx[1]]), float(tol), "e0 > 0 (here e0 ≤ 0: emission undefined)",
            integration_error=float(err[idx][0]),
            details={"failure": "e0 <= 0", "n_points_e0_nonpositive": int(bad_e0.sum()),
                     "max_dolp_where_defined": float(np.max(np.where(bad_e0, 0.0, d)))})
    it, il = np.unravel_index(int(np.argmax(d)), d.shape)
    worst_theta, worst = float(theta_deg[it]), float(d[it, il])
    # |ΔDoLP| ≤ (|Δr⃗| + DoLP |Δr_0|) / e0 at the worst grid point
    ew = err[it, il]
    worst_err = float((np.sqrt(np.sum(ew[1:] ** 2)) + d[it, il] * ew[0]) / e[it, il, 0])
    if refined is not None and refined[1] > worst:
        worst_theta, worst = float(refined[0]), float(refined[1])
    if not math.isfinite(worst):
        return CheckResult("T3 emission polarization", False, -0.0, worst_theta, float(wl[il]),
                           float(tol), "e0 > 0 (here e0 ≤ 0 found on refinement)",
                           integration_error=max_err)
    return CheckResult(
        "T3 emission polarization", bool(worst <= 1.0 + tol), worst, worst_theta, float(wl[il]),
        float(tol), "DoLP(e) ≤ 1 + tol with e0 > 0", integration_error=worst_err,
        details={"min_e0": float(np.min(e[..., 0])), "max_integration_error": max_err,
                 **{k: v for k, v in (integration or {}).items() if k != "converged"}})


def t3_emission_polarization(model, params, wavelengths, theta_deg=None, tol=1e-6, rtol=1e-6,
                             refine=True, grid=None) -> CheckResult:
    """e0 > 0 and DoLP(e) ≤ 1 for all θ, λ. e0 ≤ 0 is a failure in itself (DoLP undefined).

    Score per point: DoLP − 1 where e0 > 0, +inf where e0 ≤ 0 (reported as the e0 value).
    """
    theta_deg = DEFAULT_THETA_DEG if theta_deg is None else np.asarray(theta_deg, float)
    wl = np.atleast_1d(np.asarray(wavelengths, float))
    r, err, res = grid or _first_row_grid(model, params, wl, theta_deg, rtol, decide_tol=tol)
    refined = None
    e0 = np.asarray(emissivity_from_first_row(r))[..., 0]
    if refine and not np.any(e0 <= 0):
        it, il = np.unravel_index(int(np.argmax(dolp_of_rows(r))), r.shape[:2])
        refined = refine_worst(theta_deg, it, _local_score(
            model, params, wl, il, rtol, res.order, lambda rr: dolp_of_rows(rr)[:, 0]))
    return t3_score(r, err, theta_deg, wl, tol, refined, _integration(res))


def worst_bound(model, params, wavelengths, theta_deg=None, rtol=1e-6) -> dict:
    """Where the polarized bound r_0 + |r⃗| is largest, per wavelength, on the continuum.

    The accurate adaptive integral on the θ grid (default :data:`DEFAULT_THETA_DEG`), then the
    worst grid angle of each wavelength refined on 41 points between its neighbours. Returns
    ``{"theta_deg", "bound", "error"}``, arrays (n_λ,): the worst angle, the bound there and the
    largest integration error of that wavelength's grid. What the fit's exchange loop adds to its
    constraint set (:func:`pbrdf_fit.fit.fit`).
    """
    theta_deg = DEFAULT_THETA_DEG if theta_deg is None else np.asarray(theta_deg, float)
    wl = np.atleast_1d(np.asarray(wavelengths, float))
    r, err, res = _first_row_grid(model, params, wl, theta_deg, rtol)
    bound = polarized_bound(r)                                         # (n_θ, n_λ)
    out = {"theta_deg": np.empty(wl.size), "bound": np.empty(wl.size),
           "error": np.max(np.asarray(err), axis=(0, 2))}
    for il in range(wl.size):
        it = int(np.argmax(bound[:, il]))
        t_ref, b_ref = refine_worst(theta_deg, it, _local_score(
            model, params, wl, il, rtol, res.order, lambda rr: polarized_bound(rr)[:, 0]))
        if b_ref > bound[it, il]:
            out["theta_deg"][il], out["bound"][il] = t_ref, b_ref
        else:
            out["theta_deg"][il], out["bound"][il] = theta_deg[it], bound[it, il]
    return out


def run_suitability(model, params, wavelengths, *, theta_lab_deg=8.0, dhr_lab=None,
                    dhr_lab_sigma=None, index_literature=None, theta_deg=None, tol=1e-6,
                    rtol=1e-6) -> SuitabilityReport:
    """Run the applicable tests: T0 if ``index_literature`` (dict n, k[, n_sigma, k_sigma]) is
    given, T1 if ``dhr_lab`` is given, and always T2 and T3 on (``params``, ``wavelengths``)."""
    results = []
    wl = np.atleast_1d(np.asarray(wavelengths, float))
    if index_literature is not None:
        lit = dict(index_literature)
        results.append(t0_index_plausibility(params["n"], params.get("k", 0.0), wl, lit.pop("n"),
                                             lit.pop("k", 0.0), **lit))
    if dhr_lab is not None:
        results.append(t1_reference_dhr(model, params, wl, dhr_lab, dhr_lab_sigma, theta_lab_deg,
                                        rtol=rtol))
    theta_deg = DEFAULT_THETA_DEG if theta_deg is None else np.asarray(theta_deg, float)
    grid = _first_row_grid(model, params, wl, theta_deg, rtol, decide_tol=tol)  # T2 and T3 share it
    results.append(t2_interpolated_dhr(model, params, wl, theta_deg, tol, rtol, grid=grid))
    results.append(t3_emission_polarization(model, params, wl, theta_deg, tol, rtol, grid=grid))
    return SuitabilityReport(results)
