"""Every single mutation of a run file and of a catalogue (the big version of
tests/test_config_fuzz.py).

    .venv/bin/python benchmarks/config_fuzz.py [--limit N]

Builds every mutant of tests/config_fuzz_cases.py — a wrong-typed value at every leaf of
configs/fast_diffuse.yaml, an unknown key in every mapping, every key removed, the hostile YAML
documents (alias bombs up to 9^9, ``!!python`` tags, duplicate and non-string keys, deep nesting,
a 2.1 MB file, a 1 MB token) and the same mutations of a two-material catalogue — runs each through
``pbrdf-fit validate`` and ``pbrdf-fit run`` (the work after the pre-flight stubbed) and writes
reports/benchmarks/config_fuzz.json: counts per outcome (rejected, accepted, traceback, disagree,
unclear), the non-ok cases, the files written before a rejection, and the wall time.
"""

from __future__ import annotations

import argparse
import collections
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
OUT = ROOT / "reports" / "benchmarks" / "config_fuzz.json"

import config_fuzz_cases as fc  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit", type=int, default=None, help="a sample of this many run mutants")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    from pbrdf_fit._jax import enable_x64

    enable_x64()
    t0 = time.perf_counter()
    counts = {"run_file": collections.Counter(), "hostile": collections.Counter(),
              "catalogue": collections.Counter()}
    problems, written = [], []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        marker = str(tmp / "OUT")
        cases = fc.sample(fc.mutants(fc.fast_raw(marker)), args.limit)
        for i, (mid, m) in enumerate(cases):
            folder = tmp / f"m{i}"
            folder.mkdir()
            path = folder / "run.yaml"
            path.write_text(yaml.safe_dump(m, allow_unicode=True).replace(marker, str(folder / "out")),
                            encoding="utf-8")
            r = fc.outcome(path)
            counts["run_file"][r["status"]] += 1
            if r["status"] not in ("rejected", "accepted"):
                problems.append({"kind": "run_file", "case": mid, **r})
            if r["status"] == "rejected" and (folder / "out").exists():
                written.append(mid)
        for j, (mid, text) in enumerate(fc.hostile(yaml.safe_dump(fc.fast_raw(marker)))):
            folder = tmp / f"h{j}"
            folder.mkdir()
            path = folder / "run.yaml"
            path.write_text(text.replace(marker, str(folder / "out")), encoding="utf-8")
            t = time.perf_counter()
            r = fc.outcome(path)
            r["seconds"] = round(time.perf_counter() - t, 3)
            counts["hostile"][r["status"]] += 1
            if r["status"] != "rejected":
                problems.append({"kind": "hostile", "case": mid, **r})
        run = tmp / "cat_run.yaml"
        run.write_text(yaml.safe_dump(fc.fast_raw(str(tmp / "cat_out"))))
        for k, (mid, m) in enumerate(fc.mutants(fc.catalogue_raw(tmp / "cat", run))):
            path = tmp / f"cat{k}.yaml"
            path.write_text(yaml.safe_dump(m, allow_unicode=True), encoding="utf-8")
            r = fc.catalogue_outcome(path)
            counts["catalogue"][r["status"]] += 1
            if r["status"] not in ("rejected", "accepted"):
                problems.append({"kind": "catalogue", "case": mid, **r})
    report = {
        "cases": {k: sum(v.values()) for k, v in counts.items()},
        "outcomes": {k: dict(v) for k, v in counts.items()},
        "tracebacks": sum(v["traceback"] for v in counts.values()),
        "validate_run_disagreements": counts["run_file"]["disagree"] + counts["hostile"]["disagree"],
        "written_before_rejection": written,
        "problems": problems[:50],
        "wall_s": round(time.perf_counter() - t0, 1),
        "python": platform.python_version(), "machine": platform.machine(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps({k: report[k] for k in ("cases", "outcomes", "tracebacks",
                                             "validate_run_disagreements", "wall_s")}))
    return 0 if not problems and not written else 1


if __name__ == "__main__":
    sys.exit(main())
