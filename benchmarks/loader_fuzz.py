"""Unit mix-ups over every loader format, many seeds (the big version of tests/test_loader_fuzz.py).

    .venv/bin/python benchmarks/loader_fuzz.py [--seeds 60]

Builds every applicable (format, mix-up) case of tests/loader_cases.py for seeds 0 .. N-1 (a seed
whose drawn declaration does not admit the mix-up, e.g. nm numbers under an nm declaration, is
skipped and counted as not applicable) and writes reports/benchmarks/loader_fuzz.json: counts of
cases and of each outcome (ok, traceback, unclear, silent, wrong) overall, per format and per
mix-up, the first few non-ok cases, and the wall time.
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
OUT = ROOT / "reports" / "benchmarks" / "loader_fuzz.json"

import loader_cases as lc  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=60)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    total = collections.Counter()
    by_format = collections.defaultdict(collections.Counter)
    by_mixup = collections.defaultdict(collections.Counter)
    failures, skipped = [], 0
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for fmt in lc.FORMATS:
            for mixup in lc.MIXUPS:
                if not lc.applicable(fmt, mixup):
                    continue
                for seed in range(args.seeds):
                    case = lc.build(fmt, mixup, seed, Path(tmp) / f"{fmt}-{mixup}-{seed}")
                    if case is None:
                        skipped += 1
                        continue
                    outcome, detail = lc.run_case(case)
                    total[outcome] += 1
                    by_format[fmt][outcome] += 1
                    by_mixup[mixup][outcome] += 1
                    if outcome != "ok" and len(failures) < 20:
                        failures.append(dict(format=fmt, mixup=mixup, seed=seed, outcome=outcome,
                                             detail=detail))
    wall = time.perf_counter() - t0
    n = sum(total.values())
    report = dict(
        benchmark="loader_fuzz", seeds=args.seeds, cases=n, not_applicable=skipped,
        tracebacks=total["traceback"], unclear_messages=total["unclear"],
        silent_acceptances=total["silent"], wrong_faithful=total["wrong"], ok=total["ok"],
        by_format={k: dict(v) for k, v in by_format.items()},
        by_mixup={k: dict(v) for k, v in by_mixup.items()}, failures=failures,
        wall_s=round(wall, 2), python=platform.python_version(), machine=platform.machine(),
        note="cm⁻¹ numbers under an nm declaration are not generated: they land at 10/λ µm, "
             "inside 0.1-100 µm, and no range check can catch them (pbrdf_fit.io._units).")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    print(f"{n} cases ({skipped} not applicable) in {wall:.1f} s: ok {total['ok']}, tracebacks "
          f"{total['traceback']}, unclear {total['unclear']}, silent {total['silent']}, wrong "
          f"{total['wrong']} -> {args.out}")
    return 0 if n == total["ok"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
