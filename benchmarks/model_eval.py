"""Full 4×4 Mueller pBRDF evaluations per second, per preset, beside pySCATMECH (same run).

    .venv/bin/python benchmarks/model_eval.py [--quick]

Writes reports/benchmarks/model_eval.json. For each preset: median wall time of the jitted
evaluation (compile excluded, reported separately) on random batches of 1e4, 1e5, 1e6 and 1e7
geometries (1e7 as ten consecutive 1e6 calls), using the whole machine (XLA's threads) and pinned to one core (a child
process); and the per-geometry time of the closest SCATMECH model called through pySCATMECH
(one geometry per call — its API — single-threaded; 4,000 geometries, median of 5). Presets
without a SCATMECH counterpart are compared with the nearest one, named in the JSON
("scatmech_model"); presets sharing one SCATMECH configuration share its one timing
("shared_with").
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "reports" / "benchmarks" / "model_eval.json"
CHUNK = 10**6

PARAMS = dict(n=1.5, k=0.02, sigma=0.2, alpha=0.25, g=0.15, tau=0.3, omega=0.7, bias=0.04,
              rho_L=0.3, rho_V=0.05, rho_B=0.6)

_SDF = {None: "Gaussian_Slope_Distribution_Function", "s": 0.25}
_LAMBERT = ("Lambertian_BRDF_Model", dict(reflectance={None: "Table_Reflectance", "table": 0.3}))


def _shadowed(shadow: dict):
    return ("Shadowed_Facet_BRDF_Model", dict(sdf=_SDF, shadow=shadow))


_TS = _shadowed({None: "Torrance_Sparrow_Shadow_Function"})
_SMITH = _shadowed({None: "Smith_Shadow_Function", "w": 0.18})
_MB = _shadowed({None: "Maxwell_Beard_Shadow_Function"})
# preset → list of SCATMECH (model, parameters) whose sum is the closest equivalent
SCATMECH_EQUIV = {
    "priest_germer": [("Facet_BRDF_Model", dict(sdf=_SDF))],
    "priest_germer_shadowed": [_TS, _LAMBERT],
    "torrance_sparrow": [_TS, _LAMBERT],
    "beckmann_smith": [_SMITH],
    "ggx_smith": [_SMITH],
    "beard_maxwell": [_MB, _LAMBERT],
    "beard_maxwell_polarized": [_MB, _LAMBERT],
}


SCATMECH_REPEATS = 5


def time_ours(sizes, repeats):
    import jax
    import jax.numpy as jnp
    import numpy as np

    import pbrdf_fit as pf

    pf.enable_x64()
    rng = np.random.default_rng(0)
    out = {}
    for name in pf.PRESETS:
        m = pf.model(name)
        p = {k: jnp.asarray(PARAMS[k]) for k in m.parameter_names}
        f = jax.jit(m.evaluate)
        rows = {}
        for n in sizes:
            # above CHUNK geometries the batch runs as consecutive CHUNK-sized calls (a 1e7 batch
            # in one call would hold ~20 GB of intermediates); the chunks are generated up front
            m_chunks = max(1, n // CHUNK)
            size = n // m_chunks
            chunks = [[jnp.asarray(rng.uniform(0, 1.45, size)) for _ in range(3)] for _ in range(m_chunks)]

            def run():
                out = [f(p, *g) for g in chunks]
                out[-1].block_until_ready()
                return out

            t0 = time.perf_counter()
            run()
            compile_s = time.perf_counter() - t0
            ts = []
            for _ in range(repeats if m_chunks == 1 else max(3, repeats // 2)):
                t = time.perf_counter()
                r = run()
                for x in r:
                    x.block_until_ready()
                ts.append(time.perf_counter() - t)
                del r
            med = statistics.median(ts)
            rows[str(n)] = dict(median_s=med, us_per_geometry=med / n * 1e6,
                                evals_per_s=n / med, first_call_s=compile_s, repeats=len(ts),
                                chunks=m_chunks)
        out[name] = rows
    return out


def time_scatmech(n_geom):
    import numpy as np

    try:
        from pySCATMECH.brdf import BRDF_Model
    except ImportError:
        return None
    rng = np.random.default_rng(1)
    g = rng.uniform(0, 1.45, (n_geom, 3))
    out, timed = {}, {}
    for name, parts in SCATMECH_EQUIV.items():
        # one SCATMECH configuration is timed once and shared by the presets it stands for
        # (beckmann_smith and ggx_smith: timed apart, the same model measured 9.8 and 10.2 µs)
        key = repr(parts)
        if key not in timed:
            models = [BRDF_Model(mn, wavelength=0.6328, substrate=1.5 + 0.02j, type=0, **kw)
                      for mn, kw in parts]
            ts = []
            for _ in range(SCATMECH_REPEATS):
                t = time.perf_counter()
                for ti, tr, ph in g:
                    for mod in models:
                        mod.MuellerBRDF(ti, tr, ph)
                ts.append(time.perf_counter() - t)
            timed[key] = (statistics.median(ts), [x / n_geom * 1e6 for x in ts])
        med, per = timed[key]
        out[name] = dict(scatmech_model=" + ".join(mn for mn, _ in parts),
                         us_per_geometry=med / n_geom * 1e6, n_geometries=n_geom,
                         repeats_us_per_geometry=per,
                         shared_with=[n for n, q in SCATMECH_EQUIV.items() if repr(q) == key and n != name])
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="1e4 and 1e5 only, fewer repeats")
    ap.add_argument("--child-single-core", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    sizes = [10**4, 10**5] if args.quick else [10**4, 10**5, 10**6, 10**7]
    repeats = 3 if args.quick else 7
    if args.child_single_core:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
        json.dump(time_ours(sizes, repeats), sys.stdout)
        return 0

    import jax

    import pbrdf_fit as pf

    sm = time_scatmech(500 if args.quick else 4000)
    ours = time_ours(sizes, repeats)
    child = subprocess.run([sys.executable, __file__, "--child-single-core"]
                           + (["--quick"] if args.quick else []),
                           capture_output=True, text=True, check=True)
    ours_1 = json.loads(child.stdout)
    results = {}
    for name in ours:
        entry = {"ours_all_cores": ours[name], "ours_one_core": ours_1[name]}
        if sm is not None:
            entry["scatmech"] = sm[name]
            big = str(max(sizes))
            entry["speedup_all_cores"] = sm[name]["us_per_geometry"] / ours[name][big]["us_per_geometry"]
            entry["speedup_one_core"] = sm[name]["us_per_geometry"] / ours_1[name][big]["us_per_geometry"]
            entry["speedup_at_batch"] = int(big)
        results[name] = entry
    doc = {
        "benchmark": "model_eval",
        "what": "full 4x4 Mueller BRDF evaluations (geometries) per second",
        "target": ">= 20x pySCATMECH per geometry on this 2-core machine (issue #2)",
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpus": os.cpu_count(), "jax": jax.__version__, "pbrdf_fit": pf.__version__},
        "scatmech_available": sm is not None,
        "results": results,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    from pbrdf_fit._io_util import write_text_atomic

    write_text_atomic(OUT, json.dumps(doc, indent=1))
    for name, e in results.items():
        big = str(max(sizes))
        line = (f"{name:26s} ours {e['ours_all_cores'][big]['us_per_geometry']:.3f} µs "
                f"(1 core {e['ours_one_core'][big]['us_per_geometry']:.3f})")
        if "scatmech" in e:
            line += (f"  SCATMECH {e['scatmech']['us_per_geometry']:.2f} µs  → "
                     f"{e['speedup_all_cores']:.1f}× (1 core {e['speedup_one_core']:.1f}×)")
        print(line)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
