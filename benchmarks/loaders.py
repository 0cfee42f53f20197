"""Load times of the goniometer / DHR loaders on the real files in ../shared/data (median of repeats).

    .venv/bin/python benchmarks/loaders.py [--repeats 7]

Writes reports/benchmarks/loaders.json: per file, rows and the median / min wall time of a full
load (parse, convention mapping, validation incl. the duplicate-geometry check) and, for the full
NIST file, of a canonical CSV and Parquet write + read round trip. Imports are warmed first.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "reports" / "benchmarks" / "loaders.json"
DATA = ROOT.parent / "shared" / "data"

FILES = [
    ("nist_ptfe_mueller_brdf/PTFE.data.csv", "goniometer", {}),
    ("nist_ptfe_mueller_brdf/PTFE.data.random.csv", "goniometer", {}),
    ("scatterworks_532nm/chassis_brdf.csv", "goniometer", {}),
    ("spectralon_dhr/Spectralon_Num4.txt", "dhr", dict(wavelength_unit="nm", value_unit="fraction")),
    ("spectralon_dhr/Spectralon-panel-4-diffuse-reflectance_2023Jan18.txt", "dhr",
     dict(value_unit="fraction")),
]


def _time(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return out, {"median_s": statistics.median(times), "min_s": min(times), "repeats": repeats}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    import pbrdf_fit as pf
    from pbrdf_fit._io_util import write_text_atomic

    if not DATA.is_dir():
        raise SystemExit(f"shared data not found at {DATA}")
    results = {}
    for rel, kind, kw in FILES:
        path = DATA / rel
        load = pf.load_goniometer if kind == "goniometer" else pf.load_dhr_spectrum
        load(path, **kw)  # warm imports
        out, t = _time(lambda: load(path, **kw), args.repeats)
        results[rel] = {"rows": len(out), **t, "rows_per_s": len(out) / t["median_s"]}
        print(f"{rel}: {len(out)} rows, median {t['median_s'] * 1e3:.1f} ms")
    nist = pf.load_goniometer(DATA / FILES[0][0])
    with tempfile.TemporaryDirectory() as tmp:
        for suffix in (".csv", ".parquet"):
            p = Path(tmp) / f"t{suffix}"
            _, tw = _time(lambda: pf.write_goniometer(nist, p), args.repeats)
            _, tr = _time(lambda: pf.load_goniometer(p), args.repeats)
            results[f"canonical{suffix} round trip (NIST, {len(nist)} rows)"] = {
                "write_median_s": tw["median_s"], "read_median_s": tr["median_s"],
                "bytes": p.stat().st_size}
            print(f"canonical {suffix}: write {tw['median_s'] * 1e3:.1f} ms, "
                  f"read {tr['median_s'] * 1e3:.1f} ms")
    report = {"benchmark": "loaders", "python": platform.python_version(),
              "machine": platform.machine(), "processor": platform.processor(), "results": results}
    write_text_atomic(OUT, json.dumps(report, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
