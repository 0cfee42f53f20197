"""Which emcee move set reaches a converged posterior sooner: stretch, differential evolution, or
the pilot + independence-t mixture.

    .venv/bin/python benchmarks/fit_moves.py [--steps 3000] [--every 250] [--cases ptfe_532 white_paint_5l]
                                             [--moves stretch de_snooker independence_t] [--adapt-steps 500]

For each case (the constrained PTFE fit at 0.532 µm and the 5-λ synthetic glossy paint of
``benchmarks/fit.py``, same data, priors and constraints) the MAP is found once (cached in a
``map.json`` beside the chain) and the sampler then runs ``--steps`` steps with each move set of
``pbrdf_fit.fit.moves.MOVES``, the autocorrelation stopping rule switched off so the chains have
the same length. Every ``--every`` steps the chain so far is judged the way a user would judge it:
the first half (and at least an adaptive set's pilot) is discarded, R-hat (rank-normalized, split)
and bulk/tail ESS come from arviz over the walkers. The first checkpoint where every parameter has
R-hat < 1.01 and bulk ESS ≥ 400 is the step (and, by the measured seconds per step, the time, pilot
included) to a converged posterior. Writes ``reports/benchmarks/fit_moves.json``; entries of cases
or moves not run this time are kept from the existing file (each entry records its own step count).
Move sets run in the same process one after the other, so their seconds per step are comparable;
the machine is noisy (2 cores), so quote the ratio.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
OUT = ROOT / "reports" / "benchmarks" / "fit_moves.json"
TARGET = {"r_hat_below": 1.01, "ess_bulk_at_least": 400}


def _ptfe():
    from fit import ptfe_problem

    return ptfe_problem(("lambertian",), bound=True)


def _paint():
    from fit import paint_problem

    return paint_problem()


CASES = {"ptfe_532": _ptfe, "white_paint_5l": _paint}


def judge(chain, every, pilot=0):
    """R-hat / ESS of the first ``s`` steps at s = every, 2·every, … past the pilot (an adaptive
    move set's burn-in); the first half, and at least the pilot, is discarded."""
    import arviz as az

    rows = []
    for s in range(pilot + every, chain.shape[0] + 1, every):
        kept = chain[max(s // 2, pilot):s]                       # (draws, walkers, ndim)
        ds = az.convert_to_dataset(np.transpose(kept, (1, 0, 2)))
        rhat = az.rhat(ds)["x"].values
        ess = az.ess(ds, method="bulk")["x"].values
        ess_t = az.ess(ds, method="tail")["x"].values
        ok = bool(np.all(rhat < TARGET["r_hat_below"]) and np.all(ess >= TARGET["ess_bulk_at_least"]))
        rows.append({"steps": s, "r_hat_max": float(np.max(rhat)), "ess_bulk_min": float(np.min(ess)),
                     "ess_tail_min": float(np.min(ess_t)), "converged": ok})
    return rows


def race(case, steps, every, folder, move_sets, out, adapt_steps=500):
    from pbrdf_fit.fit import fit

    spec = CASES[case]()
    for moves in move_sets:
        chain_file = folder / f"{case}_{moves}.h5"
        t = time.perf_counter()
        res = fit(**spec, sampler=dict(max_steps=steps, moves=moves, tau_factor=1e9,
                                       adapt_steps=adapt_steps),
                  n_check_draws=0, progress=False, backend_path=chain_file,
                  map_checkpoint=folder / f"{case}_map.json", seed=0)
        total = time.perf_counter() - t
        import emcee

        chain = emcee.backends.HDFBackend(str(chain_file), read_only=True).get_chain()
        pilot = res.sampling["adapt_steps"]
        rows = judge(chain, every, pilot)
        sps = res.timings["sample_s"] / chain.shape[0]
        first = next((r for r in rows if r["converged"]), None)
        out[moves] = {
            "walkers": int(chain.shape[1]), "ndim": int(chain.shape[2]), "steps": int(chain.shape[0]),
            "adapt_steps": pilot, "every": every,
            "acceptance_mean": res.sampling["acceptance_mean"], "tau_last": res.sampling.get("tau"),
            "seconds_per_step": sps, "sample_s": res.timings["sample_s"], "map_s": res.timings["map_s"],
            "total_s": total, "checkpoints": rows,
            "converged_at_step": first and first["steps"],
            "time_to_converged_s": first and first["steps"] * sps + res.timings["map_s"],
        }
        print(case, moves, json.dumps({k: out[moves][k] for k in
                                       ("seconds_per_step", "converged_at_step", "acceptance_mean")}),
              "last", rows[-1] if rows else None, flush=True)
    done = {m: e["time_to_converged_s"] for m, e in out.items()
            if isinstance(e, dict) and e.get("time_to_converged_s")}
    out["faster"] = min(done, key=done.get) if done else None
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--every", type=int, default=250)
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--adapt-steps", type=int, default=500, help="pilot of adaptive move sets")
    from pbrdf_fit.fit.moves import MOVES

    ap.add_argument("--moves", nargs="+", default=list(MOVES), choices=list(MOVES))
    args = ap.parse_args()
    import pbrdf_fit as pf
    from pbrdf_fit._io_util import write_text_atomic
    from pbrdf_fit._json import jsonable

    pf.enable_x64()
    out_path = Path(args.out)
    old = json.loads(out_path.read_text()) if out_path.exists() else {}
    report = {"benchmark": "fit_moves", "python": platform.python_version(),
              "machine": platform.machine(), "target": TARGET, "every": args.every,
              "cases": old.get("cases", {})}
    with tempfile.TemporaryDirectory() as tmp:
        for case in args.cases:
            entry = report["cases"].setdefault(case, {})
            race(case, args.steps, args.every, Path(tmp), args.moves, entry, args.adapt_steps)
            write_text_atomic(Path(args.out), json.dumps(jsonable(report), indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
