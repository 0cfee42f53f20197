"""The main job (``configs/white_paint.yaml``, what ``make demo`` runs) cold and warm.

    .venv/bin/python benchmarks/main_job.py

Two runs of the shipped run file, each in a new process and a new output folder: *cold* with an
empty persistent compile cache (a fresh clone's first ``make demo``, installation excluded) and
*warm* with the cache the cold run filled (the issue's "same config rerun into a new output
folder"). Records per run: wall time, the run's step timings, JAX compilations (count, compile
and trace seconds, persistent-cache hits), the posterior's convergence (steps, R-hat, ESS, why it
stopped) and the verdict, in ``reports/benchmarks/main_job.json``, with the machine's load; the
targets of issue #20 are ≤ 150 s cold with a converged posterior and ≤ 45 s warm.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "reports" / "benchmarks" / "main_job.json"
CONFIG = ROOT / "configs" / "white_paint.yaml"
TARGETS = {"cold": 150.0, "warm": 45.0}


def _run(cache: Path, out: Path) -> dict:
    import yaml

    raw = yaml.safe_load(CONFIG.read_text())
    raw["output"] = str(out)
    cfg = CONFIG.parent / f".bench_{out.name}.yaml"     # its data paths are relative to configs/
    cfg.write_text(yaml.safe_dump(raw))
    try:
        env = {**os.environ, "PBRDF_FIT_CACHE": str(cache)}
        t = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "pbrdf_fit", "run", "--fresh", "--no-progress",
                               str(cfg)], env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t
    finally:
        cfg.unlink(missing_ok=True)
    summary = json.loads((out / "summary.json").read_text())
    return {"wall_s": wall, "exit_code": proc.returncode, "verdict": summary.get("verdict"),
            "posterior": summary.get("posterior"), "timings": summary.get("timings"),
            "compilation": (summary.get("compilation") or {}).get("total"),
            "compilation_by_step": (summary.get("compilation") or {}).get("steps"),
            "last_line": proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else ""}


def main():
    load = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="pbrdf_main_job_") as tmp:
        cache = Path(tmp) / "cache"
        cache.mkdir()
        runs = {name: _run(cache, Path(tmp) / name) for name in ("cold", "warm")}
    doc = {"machine": f"{platform.node()} {platform.machine()}, {os.cpu_count()} cpus",
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
           "load_before": load, "load_after": os.getloadavg(), "config": str(CONFIG.relative_to(ROOT)),
           "targets_s": TARGETS, "runs": runs}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    tmp = OUT.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(doc, indent=1))
    tmp.replace(OUT)
    for name, r in runs.items():
        p = r["posterior"] or {}
        print(f"{name}: {r['wall_s']:.0f} s wall, run {r['timings'].get('total_s', float('nan')):.0f} s, "
              f"{r['compilation']}, posterior {p.get('steps')} steps R-hat {p.get('max_r_hat')} "
              f"converged {p.get('converged')}")


if __name__ == "__main__":
    main()
