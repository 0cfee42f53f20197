"""Render times of the check scenes: the same sphere as S0 only, full Stokes, emission + reflection
and reflection + sun (median of repeats, modes interleaved in one run).

    .venv/bin/python benchmarks/scene.py [--repeats 3] [--shared-repeats 15] [--size 128]

Materials: the sample white paint (``data/white_paint/truth.json``: Priest–Germer with V-groove
shadowing and a polarized bulk term) and the sample aluminium (GGX + Smith), both at their
0.6328 µm anchor, on the ``mirror_sphere`` scene. Each mode is rendered once first (its time,
JAX compilation included, is reported as ``first_call_s``), then ``repeats`` times in turn.
Writes reports/benchmarks/scene.json: per material and mode the median / min wall time of a full
render, the part spent building the θ table, the median / min time with the table reused (one
``as_scene_material`` adapter: the per-pixel work of the mode alone), the work counters, image
size and sphere pixel count.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "reports" / "benchmarks" / "scene.json"
WAVELENGTH = 0.6328
ORDER = 32          # fixed quadrature order of the θ-table integrals (reported with its error)
TABLE_NODES = 181

MODES = {
    "s0_sky": dict(effects=["sky"], polarization="s0"),
    "stokes_sky": dict(effects=["sky"], polarization="stokes"),
    "stokes_sky_emission": dict(effects=["sky", "emission"], polarization="stokes",
                                temperature_k=1000.0),
    "stokes_sky_sun": dict(effects=["sky", "sun"], polarization="stokes", sun_zenith_deg=30.0,
                           sun_azimuth_deg=0.0),
}


def _material(name):
    import pbrdf_fit as pf

    truth = json.loads((ROOT / "data" / name / "truth.json").read_text())
    values = truth["anchors_um"][f"{WAVELENGTH:g}"]
    model = pf.model(truth["preset"], **{k: tuple(v) if isinstance(v, list) else v
                                         for k, v in truth["options"].items()})
    return model, dict(zip(truth["parameters"], values))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--shared-repeats", type=int, default=15,
                    help="repeats of the (cheap) renders that reuse the θ table")
    ap.add_argument("--size", type=int, default=128)
    args = ap.parse_args()
    import pbrdf_fit as pf
    from pbrdf_fit._io_util import write_text_atomic
    from pbrdf_fit.scene import as_scene_material, render, scene_spec_from_dict

    pf.enable_x64()
    results = {}
    for name in ("white_paint", "aluminium"):
        material = _material(name)
        specs = {mode: scene_spec_from_dict({"name": f"{name}_{mode}", "wavelengths_um": [WAVELENGTH],
                                             "size": args.size, **kw}) for mode, kw in MODES.items()}
        shared = as_scene_material(material, [WAVELENGTH])   # its θ table is built once
        entry = {}
        times = {m: {"cold": [], "table": [], "shared": []} for m in MODES}
        for mode, spec in specs.items():
            t = time.perf_counter()
            im = render(material, spec, table_nodes=TABLE_NODES, order=ORDER)
            entry[mode] = {"first_call_s": time.perf_counter() - t, "counts": im.counts,
                           "image": [args.size, args.size],
                           "sphere_pixels": int(im.sphere_mask.sum()),
                           "table_nodes": TABLE_NODES, "order": ORDER,
                           "table_error": im.table_error}
            render(shared, spec, table_nodes=TABLE_NODES, order=ORDER)     # warm the shared table
        for rep in range(max(args.repeats, args.shared_repeats)):
            for mode, spec in specs.items():       # interleaved: modes share machine conditions
                if rep < args.repeats:
                    t = time.perf_counter()
                    im = render(material, spec, table_nodes=TABLE_NODES, order=ORDER)
                    times[mode]["cold"].append(time.perf_counter() - t)
                    times[mode]["table"].append(im.timings.get("table_s", 0.0))
                if rep >= args.shared_repeats:
                    continue
                t = time.perf_counter()
                im = render(shared, spec, table_nodes=TABLE_NODES, order=ORDER)
                times[mode]["shared"].append(time.perf_counter() - t)
                entry[mode]["shared_counts"] = im.counts
        for mode in MODES:
            tm = times[mode]
            entry[mode].update(median_s=statistics.median(tm["cold"]), min_s=min(tm["cold"]),
                               table_median_s=statistics.median(tm["table"]),
                               shared_table_median_s=statistics.median(tm["shared"]),
                               shared_table_min_s=min(tm["shared"]), repeats=args.repeats,
                               shared_repeats=args.shared_repeats)
            e = entry[mode]
            print(f"{name} {mode}: median {e['median_s'] * 1e3:.1f} ms (table "
                  f"{e['table_median_s'] * 1e3:.1f} ms); table reused "
                  f"{e['shared_table_median_s'] * 1e3:.1f} ms; {e['counts']}")
        results[f"{name}@{WAVELENGTH:g}um"] = {"model": material[0].name, "params": material[1],
                                               "modes": entry}
    report = {"benchmark": "scene", "python": platform.python_version(),
              "machine": platform.machine(), "processor": platform.processor(),
              "scene": {"kind": "mirror_sphere", "view_zenith_deg": 60.0, "size": args.size,
                        "wavelength_um": WAVELENGTH},
              "results": results}
    write_text_atomic(OUT, json.dumps(report, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
