"""The public ``pf.mueller_brdf`` against a jitted ``Model.evaluate``, side by side in one run.

Issue "Accuracy that matches its use", item 4: the public path (validation of names, domains and
angles at the Python boundary) must stay within 1.2× of the jitted evaluation at 1e6 geometries,
on one core. This script re-executes itself pinned to one core (``taskset``, XLA told to use one
thread) and times, alternately and ``--repeats`` times each, on the same random 1e6 geometries:

- ``jitted``: ``jax.jit(model.evaluate)`` (no validation), result blocked until ready;
- ``public``: ``pf.mueller_brdf(model, params, θi, θr, φ, λ)``, the same blocked.

- ``pySCATMECH``: the closest SCATMECH model of each preset (``model_eval.SCATMECH_EQUIV``), one
  geometry per call (its API), 4,000 geometries, median of 5, in the same pinned process: the
  public path's speed-up over it is the issue's "≥ 20× pySCATMECH on one core", side by side.

Every preset. A batch this large runs through ``pf.mueller_brdf`` in chunks of 65,536
geometries, whose intermediates stay in cache; the single jitted call does not.

Writes ``reports/benchmarks/public_api.json`` (medians, the ratio, the speed-up, per preset).
Usage: ``python benchmarks/public_api.py [--n 1000000] [--repeats 9]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "reports" / "benchmarks" / "public_api.json"
#: every preset with model_eval's parameters (PARAMS) against its pySCATMECH model (SCATMECH_EQUIV)
SCATMECH_GEOMETRIES = 4000


def _child(n, repeats):
    import jax
    import numpy as np

    import pbrdf_fit as pf

    pf.enable_x64()
    rng = np.random.default_rng(0)
    ti, tr = rng.uniform(0, np.pi / 2, (2, n))
    ph = rng.uniform(-np.pi, np.pi, n)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from model_eval import PARAMS, time_scatmech       # same core, same process, same run

    scatmech = time_scatmech(SCATMECH_GEOMETRIES) or {}
    out = {}
    for preset in pf.PRESETS:
        m = pf.model(preset)
        params = {k: PARAMS[k] for k in m.parameter_names}
        jitted = jax.jit(m.evaluate)
        jp = {k: np.float64(v) for k, v in params.items()}
        runs = {"jitted": lambda: jitted(jp, ti, tr, ph, 0.6328).block_until_ready(),
                "public": lambda: pf.mueller_brdf(m, params, ti, tr, ph, 0.6328).block_until_ready()}
        for fn in runs.values():
            fn()                                               # compile and warm up
        times = {k: [] for k in runs}
        for _ in range(repeats):
            for k, fn in runs.items():                          # alternate: the same noise for both
                t = time.perf_counter()
                fn()
                times[k].append(time.perf_counter() - t)
        med = {k: statistics.median(v) for k, v in times.items()}
        out[preset] = {"median_s": med, "ratio_public_over_jitted": med["public"] / med["jitted"],
                       "times_s": times}
        if preset in scatmech:
            sm = scatmech[preset]
            out[preset]["scatmech"] = sm
            out[preset]["public_speedup_over_scatmech"] = sm["us_per_geometry"] / (med["public"] / n * 1e6)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=10**6)
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(_child(args.n, args.repeats)))
        return
    env = dict(os.environ, XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1",
               OMP_NUM_THREADS="1")
    cmd = ["taskset", "-c", "0", sys.executable, __file__, "--child", "--n", str(args.n),
           "--repeats", str(args.repeats)]
    res = json.loads(subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
                     .strip().splitlines()[-1])
    worst = max(r["ratio_public_over_jitted"] for r in res.values())
    speedups = [r["public_speedup_over_scatmech"] for r in res.values() if "public_speedup_over_scatmech" in r]
    doc = {"benchmark": "public_api", "n_geometries": args.n, "repeats": args.repeats,
           "pinned": "one core (taskset -c 0, XLA one thread)", "python": platform.python_version(),
           "target": "public within 1.2x of jitted; public >= 20x pySCATMECH on one core",
           "worst_ratio": worst, "target_met": worst <= 1.2,
           "min_public_speedup_over_scatmech": min(speedups) if speedups else None,
           "speedup_target_met": bool(speedups) and min(speedups) >= 20.0, "results": res}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(doc, indent=1) + "\n")
    for p, r in res.items():
        print(f"{p}: jitted {r['median_s']['jitted']:.3f} s, public {r['median_s']['public']:.3f} s, "
              f"ratio {r['ratio_public_over_jitted']:.2f}"
              + (f", {r['public_speedup_over_scatmech']:.1f}x pySCATMECH" if "scatmech" in r else ""))


if __name__ == "__main__":
    main()
