"""Compose ``reports/performance.md`` from the benchmark JSON files (every number comes from them).

    .venv/bin/python benchmarks/performance_report.py

Run after the benchmarks (``make bench`` runs them and then this). A benchmark whose JSON is
missing is listed as not run; targets are marked met or missed with the measured ratio.
"""

from __future__ import annotations

import json
import platform
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
BENCH = ROOT / "reports" / "benchmarks"
OUT = ROOT / "reports" / "performance.md"


def _load(name):
    p = BENCH / f"{name}.json"
    return json.loads(p.read_text()) if p.is_file() else None


def _f(x, d=3):
    if x is None:
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        return f"{x:.{d}g}"
    return str(x)


def _mark(ok):
    return "**met**" if ok else "**missed**"


def _table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(_f(c) for c in r) + " |" for r in rows]
    return out


def model_eval(d):
    lines = ["## Model evaluation against pySCATMECH (`benchmarks/model_eval.py`)", "",
             f"Full 4×4 Mueller BRDF evaluations, random geometries; target {d['target']}. Ours: jitted, "
             "compile excluded, median of repeats; pySCATMECH: one geometry per call (its API), "
             "same run.", ""]
    rows = []
    for name, r in d["results"].items():
        big = max(r["ours_all_cores"], key=int)
        sm = r.get("scatmech") or {}
        sp = r.get("speedup_all_cores")
        s1 = r.get("speedup_one_core")
        rows.append([name, sm.get("scatmech_model"), r["ours_all_cores"][big]["us_per_geometry"],
                     r["ours_one_core"][big]["us_per_geometry"], sm.get("us_per_geometry"), sp,
                     s1, _mark(sp is not None and sp >= 20), _mark(s1 is not None and s1 >= 20)])
    lines += _table(["preset", "SCATMECH model", "ours µs/geom (all cores)", "ours µs/geom (1 core)",
                     "SCATMECH µs/geom", "speed-up", "speed-up 1 core", "≥ 20× (issue #2, all cores)",
                     "≥ 20× on 1 core (jitted)"], rows)
    sizes = sorted({int(b) for r in d["results"].values() for b in r["ours_all_cores"]})
    lines += ["", f"Batch sizes {', '.join(f'{s:.0e}' for s in sizes)}; the ratio is taken at the largest "
              "(1e7 as ten jitted calls of 1e6: one call's intermediates leave the cache; the public "
              "`pf.mueller_brdf` evaluates large batches in chunks of 65,536 and is the one-core "
              "target's path, in the public-API section)."]
    return lines


def dhr(d):
    s = d["summary"]
    lines = ["## DHR to 1e-4 and 1e-6 against the pySCATMECH route (`benchmarks/dhr_vs_scatmech.py`)", "",
             "Cheapest of our rules/orders reaching each relative accuracy (compiled, one DHR per call) "
             "against the fastest of several brute-force routes over pySCATMECH calls (product and "
             "split Gauss–Legendre, scipy dblquad, pySCATMECH's Integrator).", ""]
    rows = []
    for c in d["cases"]:
        k = c["key"]
        rows.append([c["case"], s["speedup_1e-4"].get(k), s["speedup_1e-6"].get(k)])
    lines += _table(["case", "speed-up at 1e-4", "speed-up at 1e-6"], rows)
    lines += ["", f"Smallest speed-up at 1e-6: {_f(s['min_speedup_1e-6'])}× — target ≥ 10×: "
              f"{_mark(s['meets_10x_at_1e-6'])}. Converged DHRs agree with pySCATMECH to "
              f"{_f(s['max_rel_diff_ours_vs_scatmech_converged'])} (relative)."]
    return lines


def fit_baseline(d):
    b, cmp = d["baseline"], d["comparison"]
    lines = ["## Fitting against scipy + pySCATMECH (`benchmarks/fit_baseline.py`)", "",
             f"Problem: {d['problem']['data']}; {d['problem']['residuals']}. Residuals of the two "
             f"implementations agree to {_f(d['residual_agreement']['start']['max_abs_residual_difference'])}.",
             "", f"Baseline ({b['method']}): cost {b['final_cost']:.6f} in {_f(b['wall_s'])} s "
             f"({b['residual_calls']} residual calls, {_f(b['seconds_per_residual_call'] * 1e3)} ms each).", ""]
    rows = [[name, r["time_to_target_warm_s"], r["time_to_target_fresh_process_cache_hit_s"],
             r["time_to_target_cold_s"], r["speedup_vs_baseline_wall_warm"],
             r["speedup_vs_baseline_wall_fresh_process_cache_hit"], r["speedup_vs_baseline_wall_cold"]]
            for name, r in cmp.items()]
    lines += _table(["toolkit route", "to target, warm (s)", "new process, compile cache hit (s)",
                     "cold, compile included (s)", "speed-up warm", "speed-up cache hit",
                     "speed-up cold"], rows)
    cm = d.get("constrained_map_and_posterior") or {}
    def verdict(key, what):
        ok = [n for n, r in cmp.items() if r[key] >= 1.0]
        no = [f"{n} ({_f(r[key])}×)" for n, r in cmp.items() if r[key] < 1.0]
        return (f"{what}: {_mark(bool(ok))}" + (f" by {', '.join(ok)}" if ok else "")
                + (f"; slower: {', '.join(no)}" if no else ""))

    lines += ["", "Target — reach the baseline's objective faster than the baseline. "
              + "; ".join([verdict("speedup_vs_baseline_wall_warm", "compiled (warm)"),
                           verdict("speedup_vs_baseline_wall_fresh_process_cache_hit",
                                   "new process, compile cache filled"),
                           verdict("speedup_vs_baseline_wall_cold",
                                   "very first run on a machine (JAX compilation included)")]) + ".",
              ""]
    if cm.get("available"):
        smp = cm.get("sampling") or {}
        lines.append(f"Beside them, the toolkit's constrained fit of the same data (F00 + 15 Mueller "
                     f"elements, physical bound; `fit.json`): compile {_f(sum(cm['compile_s'].values()))} s, "
                     f"MAP {_f(cm['map_s'])} s, posterior {_f(cm['sample_s'])} s for {smp.get('steps')} "
                     f"steps × {smp.get('walkers')} walkers (converged: {_f(smp.get('converged'))}), "
                     f"total {_f(cm['total_s'])} s.")
    return lines


def fit_posterior(fit, moves):
    lines = ["## MAP and posterior (`benchmarks/fit.py`, `benchmarks/fit_moves.py`)", ""]
    if fit:
        for case, variants in fit["cases"].items():
            for label, r in (variants.items() if "timings" not in variants else [("", variants)]):
                t = r.get("timings", {})
                conv = r.get("convergence") or {}
                rh = max((v["r_hat"] for v in conv.values()), default=None)
                ess = min((v["ess_bulk"] for v in conv.values()), default=None)
                lines.append(f"- {case} {label}: MAP {_f(t.get('map_s'))} s, sampling "
                             f"{_f(t.get('sample_s'))} s ({(r.get('sampling') or {}).get('steps', '–')} steps), "
                             f"max R-hat {_f(rh)}, min bulk ESS {_f(ess)}")
    if moves:
        lines += ["", f"Moves race (target R-hat < {moves['target']['r_hat_below']}, bulk ESS ≥ "
                  f"{moves['target']['ess_bulk_at_least']}, judged every `every` steps on the second half "
                  "of the chain, and never on an adaptive set's pilot):", ""]
        rows = []
        for case, r in moves["cases"].items():
            for mv, m in r.items():
                if isinstance(m, dict):
                    last = m["checkpoints"][-1] if m["checkpoints"] else {}
                    rows.append([case, mv, m["steps"], m.get("every", moves["every"]),
                                 m.get("adapt_steps", 0), m["seconds_per_step"], m["converged_at_step"],
                                 m["time_to_converged_s"], last.get("r_hat_max"), last.get("ess_bulk_min")])
        lines += _table(["case", "moves", "steps run", "every", "pilot", "s/step", "converged at step",
                         "time to converged (s, MAP included)",
                         "final max R-hat", "final min ESS"], rows)
        lines.append("")
        for case, target in MOVES_TARGETS_S.items():
            r = moves["cases"].get(case, {})
            done = {mv: m["time_to_converged_s"] for mv, m in r.items()
                    if isinstance(m, dict) and m.get("time_to_converged_s")}
            if not done:
                lines.append(f"- {case}: converged in ≤ {target / 60:g} min: **missed** (no move set "
                             "converged in the steps run)")
                continue
            best = min(done, key=done.get)
            lines.append(f"- {case}: converged in ≤ {target / 60:g} min: {_mark(done[best] <= target)} "
                         f"({best}: {done[best] / 60:.1f} min, {done[best] / target:.2f}× the target)")
    return lines


#: issue #20's posterior targets (seconds to a converged posterior, MAP included) per race case
#: (ptfe_532 is one line of the four-line PTFE run that the 15-min target is about: not judged)
MOVES_TARGETS_S = {"white_paint_5l": 600.0}


def scaling(d):
    lines = ["## Scaling (`benchmarks/scaling.py`)", "", "![scaling](scaling.png)", ""]
    rows = [[r["what"], r["x_label"], f"{r['x'][0]}–{r['x'][-1]}", r["slope"]] for r in d["sweeps"].values()]
    lines += _table(["what", "x", "range", "log–log slope (upper half)"], rows)
    return lines


def stability(d):
    lines = ["## Stability sweep (`benchmarks/stability_sweep.py`)", ""]
    rows = [[k, v["points"], v["nonfinite"], v["seconds"]] for k, v in d["totals"].items()]
    lines += _table(["quantity", "points", "non-finite", "seconds"], rows)
    bad = sum(v["nonfinite"] for v in d["totals"].values())
    lines += ["", f"Target zero non-finite: {_mark(bad == 0)} ({bad} found)."]
    return lines


def batch(d):
    r = d["runs"]
    return ["## Batch engine (`benchmarks/batch.py`)", "",
            f"{d['materials']} small materials on {d['cpus']} cores: serial {_f(r['serial']['wall_s'])} s, "
            f"Dask 1 worker {_f(r['dask_1_worker']['wall_s'])} s, 2 workers {_f(r['dask_2_workers']['wall_s'])} s; "
            f"speed-up 1 → 2 workers {_f(d['speedup_1_to_2_workers'])}×, engine overhead "
            f"{_f(d['engine_overhead_per_material_s'])} s per material (cluster start "
            f"{_f(r['dask_1_worker']['cluster_start_s'])} s included)."]


def scene(d):
    lines = ["## Scenes (`benchmarks/scene.py`)", ""]
    rows = []
    for mat, r in d["results"].items():
        for mode, m in r["modes"].items():
            rows.append([mat, mode, m.get("median_s"), m.get("table_median_s")])
    return lines + _table(["material", "mode", "median (s)", "θ table (s)"], rows)


def scene_accuracy(d):
    lines = ["## Scenes at display accuracy (`benchmarks/scene_accuracy.py`)", "",
             f"The default render (θ table to 1e-4 on 65 nodes; masks judged against the table's "
             f"error, redone at 1e-6 on 181 nodes where a verdict is undecided) against the render "
             f"at decision accuracy, {d['size']} px, fresh θ table each, medians of {d['repeats']} "
             "interleaved.", ""]
    rows = [[r["material"], r["scene"], r["display_s"], r["decision_s"], r["ratio"],
             "yes" if r["accuracy"].get("refined") else "no", r["max_diff_virtual_dhr"],
             r.get("max_diff_virtual_dhr_all"), r.get("max_diff_emission_dolp"),
             r["accuracy"].get("table_error", 0.0) + r["accuracy"].get("spline_error", 0.0),
             "yes" if r["masks_equal"] else "**no**"] for r in d["rows"]]
    return lines + _table(["material", "scene", "display (s)", "decision (s)", "saved ×",
                           "redone", "max |Δ virtual DHR| (shaded)", "(all pixels)",
                           "max |Δ DoLP| (shaded)", "recorded error (largest)", "masks equal"],
                          rows) + [
        "", "Shaded: pixels the picture shows as a shade (value ≤ 1; above 1 is a flat marking "
        "colour). The mirror-sphere scenes gain little: their time is the self-image correction, "
        "not the θ table. Where |Δ| exceeds the recorded error, the estimate was low by that ratio "
        "(it is an estimate, not a bound; the masks are what it decides)."]


def sampler_bound(d):
    lines = ["## The sampler's boundary at reached angles (`benchmarks/sampler_bound.py`)", "",
             f"One ensemble evaluation of the sampler density (one jitted call, walkers in a 1e-3 "
             f"ball around the MAP) with the bound at every angle of the final set against the bound "
             f"at the angles the posterior reaches (within 8 Laplace σ of the limit), medians of "
             f"{d['repeats']} interleaved.", ""]
    rows = [[r["case"], r["walkers"], len(r["angles_all_deg"]), ", ".join(f"{a:g}" for a in r["angles_kept_deg"]) or "none",
             r["nearest_dropped_sigmas"], r["step_s_all"], r["step_s_active"], r["speedup"],
             r["laplace_s"], r["max_abs_difference_where_both_finite"]] for r in d["cases"]]
    return lines + _table(["problem", "walkers", "angles (all)", "kept (deg)", "nearest dropped (σ)",
                           "step, all (s)", "step, kept (s)", "saved ×", "Laplace step (s)",
                           "max |Δ log p|"], rows)


def public_api(d):
    """The public ``mueller_brdf`` against a jitted ``Model.evaluate`` (issue #20: within 1.2×)
    and against pySCATMECH (issue #20: ≥ 20× on one core), side by side in one pinned process."""
    lines = ["## The public API on one core (`benchmarks/public_api.py`)", "",
             f"{d['n_geometries']:.0e} geometries, {d['pinned']}, median of {d['repeats']}; targets: "
             "the public path within 1.2× of one jitted call, and ≥ 20× pySCATMECH on one core "
             "(issue #20). pySCATMECH (its closest model, one geometry per call) is timed in the "
             "same pinned process. The public path evaluates a batch this large in chunks of "
             "65,536 geometries, whose intermediates stay in cache, so it beats one jitted call on "
             "the whole batch.", ""]
    rows = []
    for name, r in d["results"].items():
        ratio = r["ratio_public_over_jitted"]
        pub = r.get("public_speedup_over_scatmech")
        sm = (r.get("scatmech") or {}).get("us_per_geometry")
        rows.append([name, r["median_s"]["jitted"], r["median_s"]["public"], ratio, _mark(ratio <= 1.2),
                     sm, pub, "–" if pub is None else _mark(pub >= 20)])
    lines += _table(["preset", "jitted (s)", "public (s)", "public / jitted", "≤ 1.2×",
                     "pySCATMECH µs/geom", "public speed-up over pySCATMECH, 1 core", "≥ 20×"], rows)
    return lines


def main_job(d):
    lines = ["## The main job, cold and warm (`benchmarks/main_job.py`)", "",
             f"`{d['config']}` (what `make demo` runs) twice, each in a new process and output folder: "
             "cold with an empty persistent compile cache, warm with the cache the cold run filled. "
             f"Load average before/after: {_f(d['load_before'][0])} / {_f(d['load_after'][0])}.", ""]
    rows = []
    for name, r in d["runs"].items():
        t, c, p = r["timings"] or {}, r["compilation"] or {}, r["posterior"] or {}
        target = d["targets_s"][name]
        rows.append([name, r["wall_s"], t.get("map_s"), t.get("sample_s"), t.get("spectral_s"),
                     t.get("scenes_s"), t.get("report_s"), c.get("compiles"), c.get("compile_s"),
                     c.get("cache_hits"), c.get("trace_s"), p.get("steps"),
                     None if p.get("max_r_hat") is None else f"{p['max_r_hat']:.4f}",
                     None if p.get("min_ess_bulk") is None else round(p["min_ess_bulk"]),
                     p.get("converged"),
                     f"{_f(target)} s: {_mark(r['wall_s'] <= target and bool(p.get('converged')))}"])
    lines += _table(["run", "wall (s)", "MAP", "sampling", "spectral", "scenes", "report",
                     "compilations", "compile (s)", "cache hits", "tracing (s)", "steps",
                     "max R-hat", "min bulk ESS", "converged", "target"], rows)
    overlapped = sorted({s for r in d["runs"].values() for s in (r["timings"] or {}).get("overlapped", [])})
    if overlapped:
        lines += ["", f"{' and '.join(overlapped)} ran on a worker thread while the posterior was "
                  "sampled (their seconds overlap the sampling's; each thread slows the other)."]
    for name, r in d["runs"].items():
        target, t, c = d["targets_s"][name], r["timings"] or {}, r["compilation"] or {}
        if r["wall_s"] <= target:
            continue
        parts = {k[:-2]: v for k, v in t.items() if isinstance(v, (int, float)) and k != "total_s"
                 and k not in ("fit_s",)}
        parts["JAX compiling"] = c.get("compile_s") or 0.0
        parts["JAX tracing"] = c.get("trace_s") or 0.0
        top = sorted(parts.items(), key=lambda kv: -kv[1])[:4]
        lines += ["", f"{name}: {r['wall_s'] / target:.1f}× over its {target:g} s target; the largest "
                  "parts (overlapping: compiling and tracing happen inside the steps): "
                  + ", ".join(f"{k} {v:.0f} s" for k, v in top) + "."]
    return lines


#: issue #20's target for the PTFE four-line constrained run (``configs/ptfe_nist.yaml``)
PTFE_TARGET_S = 900.0


def ptfe_nist_run(d):
    """The shipped four-line PTFE run end to end (``benchmarks/ptfe_nist_run.py``) against issue
    #20's "converged in ≤ 15 min": met only with a converged posterior inside the time."""
    t, c, p = d.get("timings") or {}, d.get("compilation") or {}, d.get("posterior") or {}
    wall = d["wall_s"]
    if not p:
        why = f"{wall:.0f} s without a posterior (the profile is MAP-only)"
    else:
        ok = wall <= PTFE_TARGET_S and bool(p.get("converged"))
        why = (f"{wall:.0f} s, posterior {'converged' if p.get('converged') else 'not converged'} "
               f"after {p.get('steps')} steps (max R-hat {_f(p.get('max_r_hat'), 4)}, min bulk ESS "
               f"{_f(p.get('min_ess_bulk'))}, moves {p.get('moves')}: {p.get('stop_reason')})")
    title = "with a posterior" if d.get("sampler") else "the shipped MAP profile"
    lines = [f"## NIST PTFE, four lines, `{Path(d['config']).name}`, {title} (`benchmarks/ptfe_nist_run.py`)", "",
             f"`{d['config']}` as a user runs it ({d['date']}): verdict {d['verdict']}, exit "
             f"{d['exit_code']}, {d.get('exchange_rounds')} exchange round(s)"
             + (f"; sampler {d['sampler']}" if d.get("sampler") else "") + ".", ""]
    lines += _table(["wall (s)", "fit (s)", "MAP (s)", "sampling (s)", "spectral (s)", "report (s)",
                     "compilations", "compile (s)", "cache hits"],
                    [[wall, t.get("fit_s"), t.get("map_s"), t.get("sample_s"), t.get("spectral_s"),
                      t.get("report_s"), c.get("compiles"), c.get("compile_s"), c.get("cache_hits")]])
    if p:
        lines += ["", f"Target (issue #20): converged in ≤ {PTFE_TARGET_S:g} s: {_mark(ok)}: {why}."]
    else:               # the target is about a posterior: the run with one (below) is judged
        lines += ["", f"{why}: issue #20's target (converged in ≤ {PTFE_TARGET_S:g} s) is judged on "
                  "the run with a posterior."]
    return lines


SECTIONS = [("model_eval", model_eval), ("dhr_vs_scatmech", dhr), ("fit_baseline", fit_baseline),
            ("scaling", scaling), ("stability", stability), ("batch", batch), ("scene", scene),
            ("scene_accuracy", scene_accuracy), ("sampler_bound", sampler_bound),
            ("public_api", public_api), ("main_job", main_job),
            ("ptfe_nist_run", ptfe_nist_run), ("ptfe_nist_run_posterior", ptfe_nist_run),
            ("ptfe_nist_physical_run", ptfe_nist_run), ("ptfe_nist_physical_run_posterior", ptfe_nist_run)]


def main():
    from pbrdf_fit._io_util import write_text_atomic

    me = _load("model_eval")
    machine = (me or {}).get("machine") or {"platform": platform.platform(), "python": platform.python_version()}
    lines = ["# pbrdf_fit performance", "",
             "Generated by `benchmarks/performance_report.py` from `reports/benchmarks/*.json`; "
             "regenerate everything with `make bench` (the benchmarks, then this file). Machine: "
             + ", ".join(f"{k} {v}" for k, v in machine.items())
             + ". The machine is noisy (2 cores, other jobs): ratios are measured side by side in one "
             "run; each JSON records its own load and versions.", ""]
    for name, fn in SECTIONS:
        d = _load(name)
        lines += (fn(d) if d else [f"## {name}", "", f"`reports/benchmarks/{name}.json` not found: not run."])
        lines.append("")
    lines += fit_posterior(_load("fit"), _load("fit_moves")) + [""]
    lines += ["## What accuracy costs", "", "DHR error against time per rule and order: "
              "[accuracy_vs_time.md](accuracy_vs_time.md) (`benchmarks/accuracy_vs_time.py`).", ""]
    write_text_atomic(OUT, "\n".join(lines))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
