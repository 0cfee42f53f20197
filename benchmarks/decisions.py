"""What each T2/T3 decision needs and what it costs: decided to certainty against fully accurate.

    .venv/bin/python benchmarks/decisions.py

For each material, `run_suitability`'s shared θ × λ grid (the default 92 angles) integrated twice,
side by side in one process: (a) to rtol 1e-6 everywhere (the former behaviour: `settle` off) and
(b) decided to certainty (`checks.suitability.decided`: a point stops once |score − tol| > 2 × its
error bound and its bound is known to 1e-3). Recorded: wall time (median of 3, after one warm-up
call that compiles), the highest quadrature order used, the verdict of each, and the largest
difference of r0 + |r⃗| between the two. Writes ``reports/benchmarks/decisions.json``.
"""

from __future__ import annotations

import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "reports" / "benchmarks" / "decisions.json"
MD = ROOT / "reports" / "decisions.md"


def markdown(doc) -> str:
    lines = ["# What each T2/T3 decision needs and costs (benchmarks/decisions.py)", "",
             f"Machine: {doc['machine']}; {doc['date']}; the suitability grid of {doc['grid_angles']} "
             "angles at one wavelength, warm (compiled) medians of 3. *Accurate*: every point to "
             "rtol 1e-6. *Decided*: a point stops once its verdict cannot flip (|score − tol| > 2 × "
             "error bound) and r0 + |r⃗| is known to 1e-3 relative; points near the decision still "
             "climb to 1e-6.", "",
             "| material | verdict | accurate: s (order) | decided: s (order) | speed-up | max Δ bound |",
             "|---|---|---|---|---|---|"]
    for c in doc["cases"]:
        same = c["accurate_passed"] == c["decided_passed"]
        verdict = ("pass" if c["decided_passed"] else "FAIL") + ("" if same else " (differs!)")
        lines.append(f"| {c['material']} | {verdict} | {c['accurate_seconds']:.2f} ({c['accurate_order']}) | "
                     f"{c['decided_seconds']:.2f} ({c['decided_order']}) | {c['speed_up']:.1f}× | "
                     f"{c['max_bound_difference']:.2g} |")
    return "\n".join(lines) + "\n"

CASES = {
    "failing: rho_s 1.3 (bound 1.84 at grazing)": (
        "priest_germer_shadowed", {"rho_s": "free"},
        dict(n=1.5, k=0.0, sigma=0.1, rho_s=1.3, rho_L=0.85)),
    "physical: PTFE-like polarized bulk": (
        "beckmann_smith", {"bulk": ("polarized_bulk",)}, dict(n=1.35, k=0.0, alpha=0.3, rho_B=0.99)),
    "near the bound: NIST PTFE baseline MAP (T2 0.99928)": (
        "ggx_smith", {"bulk": ("polarized_bulk",)},
        dict(n=1.041452, k=0.237718, alpha=0.527790, rho_B=0.966965)),
    "metal: n 1.2 + 7i, Smith": ("beckmann_smith", {}, dict(n=1.2, k=7.0, alpha=0.3)),
}


def main() -> int:
    import pbrdf_fit as pf
    from pbrdf_fit._io_util import write_text_atomic
    from pbrdf_fit.checks.suitability import DEFAULT_THETA_DEG, decided, t2_scores
    from pbrdf_fit.hemisphere.emissivity import polarized_bound

    pf.enable_x64()
    th = np.radians(DEFAULT_THETA_DEG)
    rows = []
    for label, (preset, opts, params) in CASES.items():
        m = pf.model(preset, **opts)

        def once(settle):
            t = time.perf_counter()
            r = pf.hemispherical_reflectance(m, params, th, 0.6, rtol=1e-6, settle=settle)
            np.asarray(r.value)
            return time.perf_counter() - t, r

        out = {}
        for name, settle in (("accurate", None), ("decided", decided(1e-6))):
            once(settle)                                       # compile
            times, res = [], None
            for _ in range(3):
                s, res = once(settle)
                times.append(s)
            r = np.asarray(res.value)
            out[name] = {"seconds": statistics.median(times), "order": int(res.order),
                         "passed": bool(np.max(t2_scores(r)) <= 1e-6),
                         "worst_bound": float(np.max(polarized_bound(r))), "bound": polarized_bound(r)}
        diff = float(np.max(np.abs(out["accurate"].pop("bound") - out["decided"].pop("bound"))))
        rows.append({"material": label, **{f"{k}_{q}": v for k, d in out.items() for q, v in d.items()},
                     "max_bound_difference": diff,
                     "speed_up": out["accurate"]["seconds"] / out["decided"]["seconds"]})
        print(json.dumps(rows[-1]), flush=True)
    doc = {"benchmark": "decisions", "machine": platform.platform(), "grid_angles": int(th.size),
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cases": rows}
    write_text_atomic(OUT, json.dumps(doc, indent=1) + "\n")
    write_text_atomic(MD, markdown(doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
