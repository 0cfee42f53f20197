"""Calibration of credible intervals: 90% central intervals cover the truth for 80-97% of
(dataset, parameter) pairs over 50 synthetic data sets of the glossy paint.

    .venv/bin/python benchmarks/calibration.py [--datasets 50] [--steps 800]

A statistical property of the whole fit (MAP, emcee, burn-in and thinning), too slow for the test
suite (about 2-4 min on 2 cores); formerly ``tests/test_fit.py::test_credible_intervals_…``.
Exit code 1 when the coverage leaves [0.80, 0.97]. Writes ``reports/benchmarks/calibration.json``.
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
sys.path.insert(0, str(ROOT / "tests"))
OUT = ROOT / "reports" / "benchmarks" / "calibration.json"
COVERAGE_RANGE = (0.80, 0.97)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--datasets", type=int, default=50)
    ap.add_argument("--steps", type=int, default=800)
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)

    import pbrdf_fit as pf
    from pbrdf_fit._io_util import write_text_atomic
    from pbrdf_fit.fit import fit_data
    from tqdm import tqdm

    pf.enable_x64()
    from fit_cases import synthetic_table
    from test_fit import ELEMENTS, PAINT, PAINT_PRIORS, PAINT_TRUTH, _objective, _posterior

    t0 = time.perf_counter()
    rng = np.random.default_rng(2026)
    obj, model = _objective(PAINT, PAINT_TRUTH, PAINT_PRIORS, rng)
    hits, per_param = [], {}
    for k in tqdm(range(args.datasets), desc="data sets"):
        table = synthetic_table(model, PAINT_TRUTH, 0.6328, rng, elements=ELEMENTS)
        o = obj.with_data(fit_data(table))
        _, X = _posterior(o, seed=k, steps=args.steps)
        lo, hi = np.quantile(X, [0.05, 0.95], axis=0)
        truth = np.array([PAINT_TRUTH[e.param] for e in o.space.entries])
        inside = (lo <= truth) & (truth <= hi)
        hits.extend(inside)
        for e, ok in zip(o.space.entries, inside):
            per_param.setdefault(e.label, []).append(bool(ok))
    coverage = float(np.mean(hits))
    ok = COVERAGE_RANGE[0] <= coverage <= COVERAGE_RANGE[1]
    out = {"benchmark": "calibration", "datasets": args.datasets, "steps": args.steps,
           "nominal": 0.90, "coverage": coverage, "allowed": list(COVERAGE_RANGE), "passed": ok,
           "per_parameter": {k: float(np.mean(v)) for k, v in per_param.items()},
           "seconds": time.perf_counter() - t0, "machine": platform.platform(),
           "python": platform.python_version()}
    write_text_atomic(Path(args.out), json.dumps(out, indent=1) + "\n")
    print(f"coverage of the 90% intervals: {coverage:.3f} (allowed {COVERAGE_RANGE}) → "
          f"{'PASS' if ok else 'FAIL'}; {out['seconds']:.0f} s; wrote {args.out}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
