"""One verdict that tells the whole truth: suitability, posterior convergence and draw checks.

A material can pass T0–T3 at its MAP while its posterior has not converged, or while some
posterior draws fail the same tests; a green PASS alone would then mislead. The verdict has three
states:

``pass`` (green)
    Every test passes at the MAP and, when a posterior was sampled, it converged (the sampler's
    stopping rule met *and* max R-hat < :data:`R_HAT_MAX`, min bulk ESS ≥ :data:`ESS_MIN` over
    every coordinate, judged on all kept draws) and every checked draw passes.
``warn`` (amber)
    The tests pass at the MAP, but the posterior did not converge, some checked draws fail, or a
    feasible posterior draw is well above the MAP (:func:`~pbrdf_fit.fit.mode.mode_check`: the
    optimizer stopped short, so the material is not the best fit).
``fail`` (red)
    A test fails at the MAP.

The headline says which, e.g. ``PASS (MAP and 10/10 draws) — posterior not converged: R-hat
1.35``; the CLI's last line, ``summary.json`` and the report use the same text.
"""

from __future__ import annotations

__all__ = ["R_HAT_MAX", "ESS_MIN", "posterior_status", "verdict"]

R_HAT_MAX = 1.01
ESS_MIN = 400.0


def posterior_status(result) -> dict | None:
    """The ``posterior`` object of ``summary.json`` for a :class:`FitResult` (None: MAP only)."""
    s, c = result.sampling, result.convergence
    if not s or not c:
        return None
    max_r = max(v["r_hat"] for v in c.values())
    min_b = min(v["ess_bulk"] for v in c.values())
    min_t = min(v["ess_tail"] for v in c.values())
    rule = bool(s.get("converged"))
    converged = rule and max_r < R_HAT_MAX and min_b >= ESS_MIN
    if converged:
        why = "convergence rule met"
    elif rule:
        why = (f"the sampler's stopping rule was met, but R-hat {max_r:.3g} (< {R_HAT_MAX:g} needed) "
               f"/ bulk ESS {min_b:.0f} (≥ {ESS_MIN:g} needed) are not")
    elif s.get("stopped_by") == "max_seconds":
        why = f"time budget (max_seconds) reached after {s['steps']} steps, before the stopping rule"
    else:
        why = f"step budget reached ({s['steps']} steps) before the stopping rule"
    again = ((getattr(result, "integrals", None) or {}).get("sampler_bound") or {}).get("resampled")
    if again:           # the chain judged is a second one: say why and what the first cost
        why += (f" (sampled again with every bound angle: {again['reason']}; the first chain "
                f"took {again['first_seconds']:.0f} s)")
    return {"converged": converged, "max_r_hat": max_r, "min_ess_bulk": min_b, "min_ess_tail": min_t,
            "steps": int(s["steps"]), "moves": _moves_run(s), "stop_reason": why,
            "sampler_rule_met": rule, "resampled": bool(again)}


def _moves_run(sampling):
    """The move set the chain ran: its name, and for ``auto`` what the pilot picked."""
    choice = sampling.get("move_choice") or []
    return sampling.get("moves") + (f" → {choice[-1]['moves']}" if choice else "")


def verdict(report, result) -> dict:
    """``{"state", "headline", "posterior"}`` for a run whose tests are ``report``."""
    post = posterior_status(result)
    draws = result.draw_checks
    if not report.passed:
        failed = ", ".join(r.code for r in report.results if not r.passed)
        state, head = "fail", f"FAIL ({failed})"
    else:
        scope = "MAP"
        if draws and draws.get("n"):
            k = round(draws["pass_fraction"] * draws["n"])
            scope = f"MAP and {k}/{draws['n']} draws"
        state, head = "pass", f"PASS ({scope if post or draws else 'MAP only, no posterior'})"
        notes = []
        if post is not None and not post["converged"]:
            notes.append(f"posterior not converged: R-hat {post['max_r_hat']:.3g}, "
                         f"bulk ESS {post['min_ess_bulk']:.0f}")
        mode = (getattr(result, "map", None) or {}).get("mode_check") or {}
        if mode.get("mode") is False:
            notes.append(f"the MAP is not the mode: a feasible posterior draw is "
                         f"{mode['gap_nats']:.3g} nats higher")
        if draws and draws.get("n") and draws["pass_fraction"] < 1.0:
            notes.append(f"{draws['n'] - round(draws['pass_fraction'] * draws['n'])} posterior "
                         "draw(s) fail the tests")
        if notes:
            state, head = "warn", head + " — " + "; ".join(notes)
    return {"state": state, "headline": head, "posterior": post}
