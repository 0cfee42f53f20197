"""Hard-case stability sweep (issue #9): count non-finite values and gradients at extreme inputs.

    .venv/bin/python benchmarks/stability_sweep.py [--n 100000] [--n-row 10000] [--n-lik 20000]

For every model of :data:`pbrdf_fit.fit.stability.SWEEP_MODELS` (each preset plus the main
bulk / shadowing combinations) it runs the sweeps of :mod:`pbrdf_fit.fit.stability`:
``mueller`` and ``grad`` at ``--n`` points, ``first_row`` / ``emissivity`` at ``--n-row`` points
(fixed-order quadrature with its gradient: compile-heavy), ``likelihood`` (log posterior and its
gradient) at ``--n-lik`` points of the fit's coordinate box and its ``constraints`` (+ Jacobian)
at ``--n-con`` points for the first ``--con-models`` models. Writes
reports/benchmarks/stability.json after every model (atomically), so a partial run leaves a
valid file; ``totals`` sums points and non-finite counts per quantity.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "reports" / "benchmarks" / "stability.json"
STAGES = ("values", "likelihood", "first_row", "constraints")


def _totals(results):
    tot = {}
    for per_model in results.values():
        for q, r in per_model.items():
            t = tot.setdefault(q, {"points": 0, "nonfinite": 0, "seconds": 0.0})
            t["points"] += r["points"]
            t["nonfinite"] += r["nonfinite"]
            t["seconds"] = round(t["seconds"] + r["seconds"], 3)
    return tot


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--n-row", type=int, default=10_000)
    ap.add_argument("--n-lik", type=int, default=20_000)
    ap.add_argument("--n-con", type=int, default=200)
    ap.add_argument("--con-models", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--models", nargs="*", default=None, help="labels (default: all)")
    ap.add_argument("--stages", nargs="*", default=list(STAGES), choices=list(STAGES),
                    help="which sweeps to run (default: all)")
    ap.add_argument("--merge", action="store_true", help="keep the results of the existing JSON "
                    "for the (model, quantity) pairs not rerun")
    args = ap.parse_args()
    import pbrdf_fit as pf
    from pbrdf_fit._io_util import write_text_atomic
    from pbrdf_fit.fit import stability as st

    pf.enable_x64()
    models = st.sweep_models(args.models)
    results = {lab: {} for lab, _ in models}
    if args.merge and OUT.is_file():
        for lab, per in json.loads(OUT.read_text())["results"].items():
            results.setdefault(lab, {}).update(per)
    t_start = time.perf_counter()

    def write(stage):
        report = {"benchmark": "stability_sweep", "python": platform.python_version(),
                  "machine": platform.machine(), "processor": platform.processor(),
                  "settings": {**vars(args), "stage": stage,
                               "wall_seconds": round(time.perf_counter() - t_start, 1)},
                  "totals": _totals(results), "results": results}
        write_text_atomic(OUT, json.dumps(report, indent=2) + "\n")

    def log(lab, q, r):
        results[lab][q] = r
        print(f"{lab:40s} {q:12s} points {r['points']:7d}  non-finite {r['nonfinite']:5d}  "
              f"{r['seconds']:.1f} s", flush=True)

    # cheap quantities first, so a partial run already covers every model
    for lab, m in models if "values" in args.stages else ():
        log(lab, "mueller", st.sweep_mueller(m, args.n, seed=args.seed))
        log(lab, "grad", st.sweep_grad(m, args.n, seed=args.seed))
        write("values+grad")
    for lab, m in models if "likelihood" in args.stages else ():
        r = st.sweep_likelihood(m, args.n_lik, seed=args.seed, n_constraints=0)
        log(lab, "likelihood", r["likelihood"])
        write("likelihood")
    for lab, m in models if "first_row" in args.stages else ():
        r = st.sweep_first_row(m, args.n_row, seed=args.seed)
        log(lab, "first_row", r["first_row"])
        log(lab, "emissivity", r["emissivity"])
        write("first_row")
    for lab, m in models[: args.con_models] if "constraints" in args.stages else ():
        r = st.sweep_likelihood(m, args.n_con, seed=args.seed, n_constraints=args.n_con)
        log(lab, "constraints", r["constraints"])
        write("constraints")
    write("done")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
