"""What display accuracy saves in a check scene: the default render (θ table to 1e-4 on 65 nodes,
masks judged against the table's error, redone at decision accuracy only where a verdict is
undecided) against the same render at the suitability tests' accuracy (1e-6 on 181 nodes).

    .venv/bin/python benchmarks/scene_accuracy.py [--repeats 3] [--size 128]

Materials: the sample white paint and the sample aluminium at their 0.6328 µm anchor (as
``benchmarks/scene.py``) and DESIGN §7's glossy paint (its emission DoLP crosses 1 on the sphere,
so its display render is always redone). Scenes: the run's ``mirror_sphere`` virtual DHR
(stokes, sky) and the emission sphere (stokes, 300 K, 10 µm for the paint, the anchor for the
others). Every render builds its own θ table (a fresh material adapter), the two accuracies
interleaved; medians of ``repeats`` after one warm-up each. Recorded: wall times, their ratio, the
largest virtual-DHR and emission-DoLP difference between the two images against the display
render's recorded error — over the pixels the picture shades (values ≤ 1; above 1 is a flat
marking colour) and, for the virtual DHR, over all sphere pixels — whether it was refined, and its
undecided pixels.

Writes ``reports/benchmarks/scene_accuracy.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
OUT = ROOT / "reports" / "benchmarks" / "scene_accuracy.json"

SCENES = {
    "virtual_dhr": dict(kind="mirror_sphere", effects=["sky"], polarization="stokes"),
    "emission": dict(kind="sphere", effects=["emission"], polarization="stokes",
                     temperature_k=300.0),
}


def _materials():
    import pbrdf_fit as pf
    from scene import WAVELENGTH, _material

    paint = (pf.model("priest_germer", bulk=("lambertian",)),
             dict(n=1.5, k=0.0, sigma=0.05, rho_L=0.55))
    return {"white_paint": (_material("white_paint"), WAVELENGTH),
            "aluminium": (_material("aluminium"), WAVELENGTH),
            "design7_glossy_paint": (paint, 10.0)}


def _diff(a, b, mask):
    if a is None or b is None:
        return None
    return float(np.max(np.abs(a[:, mask] - b[:, mask]), initial=0.0))


def _shown(values, mask):
    """Pixels whose value the picture shows as a shade (≤ 1; above 1 is a flat marking colour)."""
    return None if values is None else mask & np.all(values <= 1.0, axis=0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--size", type=int, default=128)
    args = ap.parse_args()
    import pbrdf_fit as pf
    from pbrdf_fit._io_util import write_text_atomic
    from pbrdf_fit.scene import render, scene_spec_from_dict
    from pbrdf_fit.scene.render import DECISION

    pf.enable_x64()
    rows = []
    for mname, ((model, params), wl) in _materials().items():
        for sname, kw in SCENES.items():
            spec = scene_spec_from_dict({"name": sname, "wavelengths_um": [wl], "size": args.size,
                                         **kw})
            runs = {"display": lambda: render((model, params), spec),
                    "decision": lambda: render((model, params), spec, **DECISION)}
            last = {k: f() for k, f in runs.items()}           # warm-up (JAX compilation)
            times = {k: [] for k in runs}
            for _ in range(args.repeats):
                for k, f in runs.items():
                    t0 = time.perf_counter()
                    last[k] = f()
                    times[k].append(time.perf_counter() - t0)
            shown, exact = last["display"], last["decision"]
            m = shown.sphere_mask
            med = {k: statistics.median(v) for k, v in times.items()}
            row = {"material": mname, "scene": sname, "wavelength_um": wl,
                   "display_s": med["display"], "decision_s": med["decision"],
                   "ratio": med["decision"] / med["display"], "accuracy": shown.accuracy,
                   "max_diff_virtual_dhr": _diff(shown.virtual_dhr, exact.virtual_dhr,
                                                 _shown(exact.virtual_dhr, m)),
                   "max_diff_virtual_dhr_all": _diff(shown.virtual_dhr, exact.virtual_dhr, m),
                   "max_diff_emission_dolp": None if exact.emission_dolp is None else _diff(
                       shown.emission_dolp, exact.emission_dolp,
                       _shown(exact.emission_dolp, m & ~exact.emission_nonpositive[0])),
                   "masks_equal": bool(np.array_equal(shown.above_one, exact.above_one)
                                       and (shown.dolp_above_one is None
                                            or np.array_equal(shown.dolp_above_one,
                                                              exact.dolp_above_one))),
                   "times": times}
            rows.append(row)
            print(json.dumps({k: row[k] for k in ("material", "scene", "display_s", "decision_s",
                                                  "ratio", "max_diff_virtual_dhr", "masks_equal")}),
                  flush=True)
    doc = {"machine": f"{platform.node()} {platform.machine()}, {pf.__version__}",
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "size": args.size,
           "repeats": args.repeats, "rows": rows}
    write_text_atomic(OUT, json.dumps(doc, indent=1, default=float) + "\n")


if __name__ == "__main__":
    main()
