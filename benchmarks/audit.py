"""Audit throughput: materials per hour on a local Dask cluster (issue "A real renderer …", item 3).

A synthetic community table of ``--n`` materials (default 200), drawn with a fixed seed from the
families such databases hold — Lambertian; Priest–Germer facets (G = 1) + Lambertian; shadowed
Priest–Germer + Lambertian; GGX–Smith and Beckmann–Smith metals and dielectrics, alone or with a
Lambertian or a polarized bulk — with 1 to 3 wavelengths each and parameters spread so that
about half fail T2/T3. ``pbrdf_fit.audit.audit_materials`` audits it on a local cluster of
``--workers`` processes (default: one per core), with the emission-DoLP picture of every failure.
The table is audited twice into new folders, cold (an empty compilation cache) and then warm (the
persistent JAX cache kept), so both costs are on record. Target: ≥ 1,000 materials per hour on
2 cores.

Writes ``reports/benchmarks/audit.json``. Usage: ``python benchmarks/audit.py [--n 200]``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "reports" / "benchmarks" / "audit.json"

FAMILIES = [  # (preset, options, parameter sampler)
    ("priest_germer", "{specular: false, bulk: [lambertian]}",
     lambda g: {"rho_L": g.uniform(0.05, 1.05)}),
    ("priest_germer", "{bulk: [lambertian]}",
     lambda g: {"n": g.uniform(1.3, 1.8), "k": 0.0, "sigma": g.uniform(0.03, 0.4),
                "rho_L": g.uniform(0.05, 0.8)}),
    ("priest_germer_shadowed", "",
     lambda g: {"n": g.uniform(1.3, 1.8), "k": g.uniform(0, 0.05), "sigma": g.uniform(0.05, 0.5),
                "rho_L": g.uniform(0.05, 0.8)}),
    ("ggx_smith", "",
     lambda g: {"n": g.uniform(0.5, 3.0), "k": g.uniform(0.0, 9.0), "alpha": g.uniform(0.05, 0.6)}),
    ("ggx_smith", "{bulk: [lambertian]}",
     lambda g: {"n": g.uniform(1.3, 1.8), "k": 0.0, "alpha": g.uniform(0.05, 0.5),
                "rho_L": g.uniform(0.1, 0.9)}),
    ("beckmann_smith", "{bulk: [polarized_bulk]}",
     lambda g: {"n": g.uniform(1.3, 1.8), "k": 0.0, "alpha": g.uniform(0.1, 0.5),
                "rho_B": g.uniform(0.2, 0.99)}),
]
COLUMNS = ["material", "wavelength_um", "preset", "options", "n", "k", "sigma", "alpha", "rho_L",
           "rho_B"]


def table(path, n, seed=0):
    g = np.random.default_rng(seed)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, COLUMNS)
        w.writeheader()
        for i in range(n):
            preset, options, draw = FAMILIES[i % len(FAMILIES)]
            for wl in np.sort(g.choice([0.4, 0.55, 0.65, 0.9, 1.06, 1.55], g.integers(1, 4), replace=False)):
                w.writerow({"material": f"m{i:04d}", "wavelength_um": wl, "preset": preset,
                            "options": options, **{k: f"{v:.4f}" for k, v in draw(g).items()}})


def _run(rows, out, workers, cache):
    from pbrdf_fit.audit import audit_materials

    t = time.perf_counter()
    s = audit_materials([rows], out=out, workers=workers, cache_dir=cache, progress=True,
                        echo=lambda *_: None)
    wall = time.perf_counter() - t
    secs = [r["seconds"] for r in s["materials"] if r.get("seconds") is not None]
    return {"wall_s": wall, "materials_per_hour": len(s["materials"]) / wall * 3600.0,
            "counts": s["counts"], "engine": s["engine"],
            "task_s_median": float(np.median(secs)), "task_s_p90": float(np.percentile(secs, 90)),
            "images": sum(bool(r.get("image")) for r in s["materials"])}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="pbrdf-audit-bench-"))
    rows = work / "community.csv"
    table(rows, args.n)
    cache = work / "jax_cache"                      # empty: the cold run compiles everything
    res = {"n_materials": args.n, "cores": len(os.sched_getaffinity(0)), "python": platform.python_version(),
           "machine": platform.machine()}
    res["cold"] = _run(rows, work / "cold", args.workers, cache)
    res["warm"] = _run(rows, work / "warm", args.workers, cache)
    res["target_materials_per_hour"] = 1000.0
    res["target_met"] = {k: res[k]["materials_per_hour"] >= 1000.0 for k in ("cold", "warm")}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps({k: res[k] for k in ("cold", "warm", "target_met")}, indent=1))
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
