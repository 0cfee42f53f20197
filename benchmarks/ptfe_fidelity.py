"""NIST sintered PTFE: how well physical, constrained models predict held-out measurements.

    .venv/bin/python benchmarks/ptfe_fidelity.py [--models baseline,recommended] [--lines 0.532,...]
    .venv/bin/python benchmarks/ptfe_fidelity.py --posterior --models recommended --lines 0.532

For each model and laser line: the constrained MAP (the physical bound on the continuum by the
exchange loop, accurate T2/T3 afterwards) on NIST's regular grid; at 0.532 µm it predicts NIST's
random-geometry file, at 0.351, 0.633 and 1.064 µm (no random set) the θi = 45° rows are left out
of the fit and predicted. Recorded per case: held-out rms of log F00 and of the normalized Mueller
elements, in-sample rms, the number of free parameters, T2/T3 at the MAP, every fitted index
against PTFE's literature range (``configs/ptfe_nist.yaml``: n 1.30–1.38, k ≤ 1e-3, for both the
surface and the bulk), parameters pinned on a prior bound, and times. NIST's own Zernike expansion
(hundreds of coefficients, not physical) on the same held-out set is quoted from
``../shared/data/README.md`` (scored there through pySCATMECH): rms log F00 0.015, elements 0.033.

``--posterior`` samples the posterior of a case that is already in the JSON (its MAP is the
start of a one-start refinement and of the exchange loop, so the multistart screen is not redone)
and runs the accurate T2/T3 on ``--draws`` posterior draws (the issue's target: ≥ 99% pass). It
records the sampler's convergence (R-hat, bulk ESS, steps, stop reason) beside the pass fraction,
so an unconverged chain is reported as such.

Writes ``reports/benchmarks/ptfe_fidelity.json`` and ``reports/fidelity.md``.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "reports" / "benchmarks" / "ptfe_fidelity.json"
MD = ROOT / "reports" / "fidelity.md"
NIST = ROOT.parent / "shared" / "data" / "nist_ptfe_mueller_brdf"
LINES = (0.351, 0.532, 0.633, 1.064)
LEAVE_OUT_THETA_I = 45.0
INDEX_RANGE = {"n": (1.30, 1.38), "k": (0.0, 1e-3)}

_WIDE = {"n": {"prior": "uniform", "lower": 1.0001, "upper": 2.5},
         "k": {"prior": "uniform", "lower": 0.0, "upper": 0.5}}
MODELS = {
    # today's best (issue #19): one index for the facets and the polarized bulk
    "baseline": dict(preset="ggx_smith", options={"bulk": ["polarized_bulk"]}, parameters={
        **_WIDE, "alpha": {"prior": "log_uniform", "lower": 0.01, "upper": 2.0},
        "rho_B": {"prior": "uniform", "lower": 0.0, "upper": 0.999}}),
    # the recommended physical model (configs/ptfe_nist.yaml): facets over a forward-scattering
    # HG half-space with its own bulk index
    "recommended": dict(preset="ggx_smith", options={"bulk": ["subsurface_hg"]}, parameters={
        **_WIDE, "alpha": {"prior": "log_uniform", "lower": 0.01, "upper": 2.0},
        "n_b": {"prior": "uniform", "lower": 1.0001, "upper": 2.5},
        "omega_b": {"prior": "uniform", "lower": 0.0, "upper": 1.0},
        "g_hg": {"prior": "uniform", "lower": -0.95, "upper": 0.95}}),
    # the same with every index held to PTFE's literature range: what physical indices cost
    "recommended_literature_index": dict(preset="ggx_smith", options={"bulk": ["subsurface_hg"]},
                                         parameters={
        "n": {"prior": "uniform", "lower": 1.30, "upper": 1.38},
        "k": {"prior": "uniform", "lower": 0.0, "upper": 1e-3},
        "alpha": {"prior": "log_uniform", "lower": 0.01, "upper": 2.0},
        "n_b": {"prior": "uniform", "lower": 1.30, "upper": 1.38},
        "omega_b": {"prior": "uniform", "lower": 0.0, "upper": 1.0},
        "g_hg": {"prior": "uniform", "lower": -0.95, "upper": 0.95}}),
    # literature indices, and a facet coverage ρs ∈ [0, 1] (rho_s: free): a porous sintered
    # surface whose smooth facets cover only part of it, so the facet lobe can be weaker than
    # n = 1.35 alone makes it
    "literature_index_facet_coverage": dict(
        preset="ggx_smith", options={"bulk": ["subsurface_hg"], "rho_s": "free"}, parameters={
            "n": {"prior": "uniform", "lower": 1.30, "upper": 1.38},
            "k": {"prior": "uniform", "lower": 0.0, "upper": 1e-3},
            "alpha": {"prior": "log_uniform", "lower": 0.01, "upper": 2.0},
            "rho_s": {"prior": "uniform", "lower": 0.0, "upper": 1.0},
            "n_b": {"prior": "uniform", "lower": 1.30, "upper": 1.38},
            "omega_b": {"prior": "uniform", "lower": 0.0, "upper": 1.0},
            "g_hg": {"prior": "uniform", "lower": -0.95, "upper": 0.95}}),
}


def _index_check(res):
    out, ok = {}, True
    for p, kind in (("n", "n"), ("k", "k"), ("n_b", "n")):
        if p in res.map_params:
            v = float(res.map_params[p][0])
            lo, hi = INDEX_RANGE[kind]
            out[p] = {"value": v, "range": [lo, hi], "inside": lo <= v <= hi}
            ok &= lo <= v <= hi
    return out, bool(ok)


#: the posterior run (``--posterior``): the adaptive independence proposal, the only move set of
#: benchmarks/fit_moves.py that converged on PTFE (R-hat 1.01 at 7,100 steps)
POSTERIOR = {"moves": "independence_t", "adapt_steps": 600, "max_steps": 8000, "check_every": 250,
             "r_hat_below": 1.01, "max_seconds": 2400.0}


def _split(wl, table, random):
    rows = table[np.abs(table["wavelength_um"] - wl) < 1e-9]
    if abs(wl - 0.532) < 1e-9:
        return rows, random, "NIST random-geometry file"
    out = np.abs(rows["theta_i_deg"] - LEAVE_OUT_THETA_I) < 1e-6
    return rows[~out], rows[out], f"θi = {LEAVE_OUT_THETA_I:g}° left out"


def run_posterior(case, table, random, n_draws, sampler):
    """The posterior of a recorded MAP case, and T2/T3 on ``n_draws`` of its draws."""
    import pbrdf_fit as pf
    from pbrdf_fit.fit import fit

    spec = MODELS[case["model"]]
    wl = case["wavelength_um"]
    train, _, _ = _split(wl, table, random)
    start = [case["map_params"][e][0] for e in _labels(spec, case)]
    t0 = time.perf_counter()
    res = fit(train, pf.model(spec["preset"], **spec["options"]), spec["parameters"],
              wavelengths=[wl], likelihood={"dhr": "none", "use_elements": True},
              optimizer={"start": start, "n_starts": 1}, sampler=dict(sampler),
              n_check_draws=n_draws, progress=True)
    conv = res.convergence
    return {"sampler": dict(sampler), "steps": res.sampling["steps"],
            "walkers": res.sampling["walkers"], "stopped_by": res.sampling["stopped_by"],
            "converged": bool(res.sampling["converged"]),
            "max_r_hat": max(v["r_hat"] for v in conv.values()),
            "min_ess_bulk": min(v["ess_bulk"] for v in conv.values()), "draws_checked": res.draw_checks["n"],
            "draw_pass_fraction": res.draw_checks["pass_fraction"],
            "draw_per_test": res.draw_checks["per_test"],
            "map_T2": res.suitability.only("T2").results[0].worst_value,
            "sample_s": res.timings["sample_s"],
            "draw_checks_s": res.timings.get("suitability_draws_s"),
            "seconds": time.perf_counter() - t0}


def loglik_at_map(case, table, random):
    """The log likelihood at a recorded MAP (cases recorded before ``map_loglik`` was kept): the
    same objective as :func:`run_case`, evaluated once at ``map_params``."""
    from pbrdf_fit.fit import prepare

    spec = MODELS[case["model"]]
    train, _, _ = _split(case["wavelength_um"], table, random)
    obj = prepare(train, spec["preset"], spec["parameters"], model_options=spec["options"],
                  wavelengths=[case["wavelength_um"]],
                  likelihood={"dhr": "none", "use_elements": True, "bound": False})
    x = [case["map_params"][e.param][0] for e in obj.space.entries]
    return obj.loglik(obj.space.to_u(np.asarray(x)))


def _labels(spec, case):
    return [p for p in spec["parameters"] if p in case["map_params"]]


def run_case(name, wl, table, random):
    import pbrdf_fit as pf
    from pbrdf_fit.fit import fit
    from pbrdf_fit.fit.compare import held_out_residuals, pinned_parameters

    spec = MODELS[name]
    train, held, how = _split(wl, table, random)
    t0 = time.perf_counter()
    res = fit(train, pf.model(spec["preset"], **spec["options"]), spec["parameters"],
              wavelengths=[wl], likelihood={"dhr": "none", "use_elements": True},
              optimizer={"n_starts": 4}, sampler=False, progress=False)
    seconds = time.perf_counter() - t0
    ins = held_out_residuals(res, [train])[0]
    ho = held_out_residuals(res, [held])[0]
    idx, idx_ok = _index_check(res)
    t2, t3 = res.suitability.only("T2").results[0], res.suitability.only("T3").results[0]
    return {"model": name, "preset": spec["preset"], "options": spec["options"], "wavelength_um": wl,
            "held_out": how, "n_train": int(len(train)), "n_held_out": int(len(held)),
            "n_parameters": len(res.parameters), "map_params": res.map_params,
            "rms_log_f00_held_out": ho["rms_log_f00"], "rms_elements_held_out": ho.get("rms_elements"),
            "rms_log_f00_in_sample": ins["rms_log_f00"], "rms_elements_in_sample": ins.get("rms_elements"),
            "T2": {"passed": t2.passed, "worst": t2.worst_value, "theta_deg": t2.worst_theta_deg},
            "T3": {"passed": t3.passed, "worst": t3.worst_value, "theta_deg": t3.worst_theta_deg},
            "feasible": res.feasible, "exchange_rounds": len(res.map["exchange"]),
            "added_angles_deg": [a for r in res.map["exchange"] for a in r["added_deg"]],
            "indices": idx, "indices_in_literature_range": idx_ok,
            "pinned": [p["label"] + " at " + p["bound"] for p in pinned_parameters(res)],
            "map_termination": res.map["termination"], "map_evaluations": res.map["n_evaluations"],
            "map_logpost": res.map["logpost"], "map_loglik": res.map["loglik"],
            "seconds": seconds}


def _index_section(doc):
    """What holding every index to PTFE's literature range costs, per line where both ran."""
    by = {(c["model"], c["wavelength_um"]): c for c in doc["cases"]}
    rows = []
    for (name, wl), c in sorted(by.items(), key=lambda kv: kv[0][1]):
        free = by.get(("recommended", wl))
        if name == "recommended" or free is None or not name.startswith(("recommended_literature",
                                                                          "literature")):
            continue
        dlp = (f"{free['map_loglik'] - c['map_loglik']:.0f}"
               if "map_loglik" in c and "map_loglik" in free else "–")
        rows.append(f"| {wl:g} | {name} | {c['rms_log_f00_held_out']:.4f} (wide: "
                    f"{free['rms_log_f00_held_out']:.4f}) | {c['rms_elements_held_out']:.4f} (wide: "
                    f"{free['rms_elements_held_out']:.4f}) | {c['rms_log_f00_in_sample']:.4f} (wide: "
                    f"{free['rms_log_f00_in_sample']:.4f}) | {dlp} | "
                    f"{', '.join(c['pinned']) or '–'} |")
    if not rows:
        return []
    return ["", "## Physical indices: what the data say", "",
            "With wide priors the recommended model puts the facet index on its lower bound "
            "(n → 1.0001, k ≈ 0.2) and the bulk index near 1.04; PTFE's is n ≈ 1.35, k ≈ 0. The "
            "rows below refit with every index (n, k, n_b) held to the literature range "
            "(n 1.30–1.38, k ≤ 1e-3). Δ log likelihood is the wide fit's at its MAP minus this "
            "one's (same data, same noise model): how strongly the measurement prefers the "
            "unphysical indices within this model family.", "",
            "| λ (µm) | model | held-out rms log F00 | held-out elements | in-sample F00 | "
            "Δ log likelihood (nats) | pinned |", "|---|---|---|---|---|---|---|", *rows, "",
            "Reading: at the literature indices the fit pins k on its upper bound, n_b on its "
            "lower one and ω on 1, and a free facet coverage ρs (the `literature_index_facet_"
            "coverage` row, where present) goes to its upper bound 1, so a weaker facet lobe is "
            "not what the data ask for. The measurement contradicts PTFE's index inside this "
            "model family; the wide-prior indices (facets n → 1 with k ≈ 0.2, bulk n_b ≈ 1.03–1.05) "
            "are effective parameters of a porous sintered surface — a volume lobe that sees "
            "almost no Fresnel interface, and a weak, partly depolarizing facet lobe — not PTFE's "
            "refractive index. T0 against the literature range therefore fails for the recommended "
            "material, and `configs/ptfe_nist.yaml`'s report and summary say so."]


def _markdown(doc):
    lines = ["# NIST PTFE fidelity (benchmarks/ptfe_fidelity.py)", "",
             f"Machine: {doc['machine']}; written {doc['date']}. Constrained MAP (the physical bound "
             "on the continuum), full Mueller data, wide priors. Targets (issue #19, at 0.532 µm): "
             "held-out rms log F00 ≤ 0.03 with ≤ 12 parameters, normalized elements ≤ 0.028, T2/T3 "
             "pass, every index within PTFE's literature range (n 1.30–1.38, k ≤ 1e-3).", "",
             "| model | λ (µm) | held out | params | rms log F00 held-out | elements held-out | "
             "in-sample F00 | T2 | T3 | indices in range | pinned | s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    order = list(MODELS)
    for c in sorted(doc["cases"], key=lambda c: (order.index(c["model"]) if c["model"] in order
                                                  else len(order), c["wavelength_um"])):
        idx = ", ".join(f"{k} {v['value']:.4g}" for k, v in c["indices"].items())
        lines.append(f"| {c['model']} | {c['wavelength_um']:g} | {c['held_out']} | {c['n_parameters']} | "
                     f"{c['rms_log_f00_held_out']:.4f} | {c['rms_elements_held_out']:.4f} | "
                     f"{c['rms_log_f00_in_sample']:.4f} | {'pass' if c['T2']['passed'] else 'FAIL'} "
                     f"({c['T2']['worst']:.5g}) | {'pass' if c['T3']['passed'] else 'FAIL'} "
                     f"({c['T3']['worst']:.4g}) | {'yes' if c['indices_in_literature_range'] else 'no'}"
                     f" ({idx}) | {', '.join(c['pinned']) or '–'} | {c['seconds']:.0f} |")
    post = [c for c in doc["cases"] if c.get("posterior")]
    if post:
        lines += ["", "Posterior (`--posterior`; target: accurate T2 and T3 pass on ≥ 99% of draws; "
                  "convergence rule R-hat < 1.01 and bulk ESS ≥ 400):", "",
                  "| model | λ (µm) | moves | steps × walkers | stopped by | converged | max R-hat | "
                  "min bulk ESS | draws checked | T2 pass | T3 pass | all pass | 95% lower bound | "
                  "sampling s | checks s |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for c in post:
            q = c["posterior"]
            # the per-test keys are the tests' full names ("T2 interpolated DHR")
            pt = {k.split()[0]: v for k, v in q["draw_per_test"].items()}
            n, k = q["draws_checked"], round(q["draw_pass_fraction"] * q["draws_checked"])
            lines.append(f"| {c['model']} | {c['wavelength_um']:g} | {q['sampler']['moves']} | "
                         f"{q['steps']} × {q['walkers']} | {q['stopped_by']} | "
                         f"{'yes' if q['converged'] else '**no**'} | {q['max_r_hat']:.3g} | "
                         f"{q['min_ess_bulk']:.0f} | {q['draws_checked']} | {pt.get('T2', float('nan')):.1%} | "
                         f"{pt.get('T3', float('nan')):.1%} | {q['draw_pass_fraction']:.1%} | "
                         f"{_pass_lower_bound(k, n):.1%} | "
                         f"{q['sample_s']:.0f} | {q['draw_checks_s'] or 0:.0f} |")
        if any(not c["posterior"]["converged"] for c in post):
            lines += ["", "A chain marked **no** stopped on its budget before the convergence rule: "
                      "its draws were checked all the same, but they are draws of an unconverged "
                      "chain (the posterior's tails may be under-visited), so the pass fraction is "
                      "theirs, not yet the posterior's. The 95% lower bound is the one-sided "
                      "Clopper–Pearson bound on the pass probability from the draws checked."]
    lines += _index_section(doc)
    lines += ["", "NIST's Zernike expansion at 0.532 µm (from `../shared/data/README.md`, scored "
              "through pySCATMECH there): rms log F00 0.015 on the random set, normalized elements "
              "0.033.", ""]
    return "\n".join(lines)


def _pass_lower_bound(k, n, level=0.95):
    """One-sided Clopper–Pearson lower bound on a pass probability from k passes in n draws."""
    from scipy.stats import beta

    return 0.0 if k == 0 else float(beta.ppf(1.0 - level, k, n - k + 1))


def _merge(doc, name, wl, update):
    """Write ``doc`` with the case (name, wl) replaced by ``update(old case or None)``, merged into
    the JSON as it is on disk now (two runs of this script may share the file: each rewrites only
    its own cases)."""
    from pbrdf_fit._io_util import write_text_atomic

    if OUT.is_file():
        doc = {**doc, "cases": json.loads(OUT.read_text())["cases"]}
    key = (name, wl)
    old = next((c for c in doc["cases"] if (c["model"], c["wavelength_um"]) == key), None)
    doc["cases"] = [c for c in doc["cases"] if (c["model"], c["wavelength_um"]) != key] + [update(old)]
    write_text_atomic(OUT, json.dumps(doc, indent=1) + "\n")
    write_text_atomic(MD, _markdown(doc))
    return doc


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", default="baseline,recommended")
    ap.add_argument("--lines", default=",".join(str(x) for x in LINES))
    ap.add_argument("--posterior", action="store_true",
                    help="sample the posterior of recorded cases and check T2/T3 on its draws")
    ap.add_argument("--draws", type=int, default=200, help="posterior draws checked (--posterior)")
    ap.add_argument("--max-seconds", type=float, default=POSTERIOR["max_seconds"],
                    help="wall-time budget of the sampler (--posterior)")
    ap.add_argument("--backfill-loglik", action="store_true",
                    help="add the log likelihood at the MAP to recorded cases that lack it")
    args = ap.parse_args(argv)
    import pbrdf_fit as pf

    pf.enable_x64()
    pf.enable_compile_cache()
    table = pf.load_goniometer(NIST / "PTFE.data.csv")
    random = pf.load_goniometer(NIST / "PTFE.data.random.csv")
    doc = {"machine": f"{platform.node()} {platform.machine()} ({platform.processor() or 'cpu'})",
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cases": []}
    if OUT.is_file():      # cases of earlier runs stay unless this run redoes them
        doc["cases"] = json.loads(OUT.read_text())["cases"]
    if args.backfill_loglik:
        for c in doc["cases"]:
            if "map_loglik" not in c and c["model"] in MODELS:
                ll = loglik_at_map(c, table, random)
                doc = _merge(doc, c["model"], c["wavelength_um"], lambda old, v=ll: {**old, "map_loglik": v})
        return
    for name in args.models.split(","):
        for wl in (float(x) for x in args.lines.split(",")):
            if args.posterior:
                case = next((c for c in doc["cases"] if (c["model"], c["wavelength_um"]) == (name, wl)),
                            None)
                if case is None:
                    raise SystemExit(f"--posterior: no recorded MAP for {name} at {wl} µm; run "
                                     "the benchmark without --posterior for it first")
                post = run_posterior(case, table, random, args.draws,
                                     {**POSTERIOR, "max_seconds": args.max_seconds})
                print(json.dumps({"model": name, "wavelength_um": wl, **post}), flush=True)
                doc = _merge(doc, name, wl, lambda c: {**c, "posterior": post})
                continue
            case = run_case(name, wl, table, random)
            doc = _merge(doc, name, wl, lambda c, new=case: new)
            print(json.dumps({k: case[k] for k in ("model", "wavelength_um", "rms_log_f00_held_out",
                                                   "rms_elements_held_out", "T2", "T3",
                                                   "indices_in_literature_range", "seconds")}),
                  flush=True)


if __name__ == "__main__":
    main()
