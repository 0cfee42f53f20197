"""Batch engine: speed-up from 1 to 2 Dask workers on this machine, and the engine's overhead.

    .venv/bin/python benchmarks/batch.py [--materials 6]

A catalogue of ``--materials`` small fits (configs/fast_diffuse.yaml with different seeds; report
and scenes off, a 60-step sampler) runs three times into fresh folders: serially in this process
(no Dask), on a local Dask cluster of 1 worker process and of 2. The JAX compilation cache is warmed
first, so every variant finds the same compiled code. Overhead per material is the 1-worker wall
time minus the time spent inside the tasks, divided by the number of materials (scheduling,
pickling, result transfer, cluster start-up spread over the batch; cluster start-up is also
reported alone). Writes ``reports/benchmarks/batch.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "reports" / "benchmarks" / "batch.json"
FAST = ROOT / "configs" / "fast_diffuse.yaml"
QUICK = {"report": {"enabled": False}, "scenes": [],
         "fit": {"sampler": {"max_steps": 60, "check_every": 30, "nwalkers": 12}, "n_check_draws": 1}}


def _catalogue(folder: Path, n: int) -> Path:
    mats = [{"config": str(FAST), "name": f"m{i}", "overrides": {"seed": i}} for i in range(1, n + 1)]
    path = folder / "catalogue.yaml"
    path.write_text(yaml.safe_dump({"name": "bench", "output": "out", "defaults": QUICK, "materials": mats}))
    return path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--materials", type=int, default=6)
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args()
    import pbrdf_fit as pf
    from pbrdf_fit._io_util import write_text_atomic
    from pbrdf_fit.batch import load_catalogue, local_cluster, run_batch

    pf.enable_x64()
    quiet = lambda *a: None  # noqa: E731
    res = {"benchmark": "batch", "python": platform.python_version(), "machine": platform.machine(),
           "cpus": len(os.sched_getaffinity(0)), "materials": args.materials, "runs": {}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        path = _catalogue(tmp, args.materials)
        run_batch(load_catalogue(path, output=tmp / "warm"), serial=True, progress=False, echo=quiet)
        for label, workers in (("serial", None), ("dask_1_worker", 1), ("dask_2_workers", 2)):
            cat = load_catalogue(path, output=tmp / label)
            t = time.perf_counter()
            if workers is None:
                s = run_batch(cat, serial=True, progress=False, echo=quiet)
                startup = 0.0
            else:
                with local_cluster(workers) as client:
                    startup = time.perf_counter() - t
                    s = run_batch(cat, client=client, progress=False, echo=quiet)
            wall = time.perf_counter() - t
            tasks = [r["timings"]["task_s"] for r in s["materials"]]
            assert s["counts"]["done"] == args.materials, s["counts"]
            res["runs"][label] = {"wall_s": wall, "cluster_start_s": startup, "task_s_sum": sum(tasks),
                                  "task_s_median": statistics.median(tasks),
                                  "overhead_per_material_s": (wall - sum(tasks) / (workers or 1)) / args.materials}
            print(label, json.dumps(res["runs"][label]), flush=True)
    r = res["runs"]
    res["speedup_1_to_2_workers"] = r["dask_1_worker"]["wall_s"] / r["dask_2_workers"]["wall_s"]
    res["engine_overhead_per_material_s"] = r["dask_1_worker"]["overhead_per_material_s"]
    res["dask_1_worker_vs_serial"] = r["dask_1_worker"]["wall_s"] / r["serial"]["wall_s"]
    write_text_atomic(Path(args.out), json.dumps(res, indent=1) + "\n")
    print(f"speed-up 1→2 workers {res['speedup_1_to_2_workers']:.2f}×; engine overhead "
          f"{res['engine_overhead_per_material_s']:.2f} s/material; wrote {args.out}")


if __name__ == "__main__":
    main()
