"""What the sampler's boundary at reached angles saves per ensemble step (issue #20, item 2).

    .venv/bin/python benchmarks/sampler_bound.py [--repeats 7]

Two problems at their MAP: the main job (``configs/white_paint.yaml``: its data, model, priors and
likelihood; the MAP with the exchange loop as the run finds it) and NIST PTFE at 0.532 µm with the
recommended model (``configs/ptfe_nist.yaml``'s model; the MAP recorded by
``benchmarks/ptfe_fidelity.py``, its final angle set). For each: the sampler density of one
ensemble of walkers (32 points in a ball of 1e-3 around the MAP, one jitted call, as emcee makes
it) with the bound at every angle of the final set against the bound at the angles the posterior
reaches (:mod:`pbrdf_fit.fit.sampler_bound`), interleaved, medians of ``repeats`` after a warm-up;
the angles kept and dropped, the Laplace distance of the nearest dropped one, the cost of the
Laplace step, and the largest difference between the two densities' values (finite in both).

Writes ``reports/benchmarks/sampler_bound.json``.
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
OUT = ROOT / "reports" / "benchmarks" / "sampler_bound.json"
FIDELITY = ROOT / "reports" / "benchmarks" / "ptfe_fidelity.json"


def white_paint():
    from pbrdf_fit.fit import prepare
    from pbrdf_fit.fit.api import _checkpointed_map
    from pbrdf_fit.run import check_run

    inputs = check_run(ROOT / "configs" / "white_paint.yaml")
    cfg, plan, tables, sd = inputs.cfg, inputs.plan, inputs.tables, inputs.dhr
    f = cfg["fit"]
    obj = prepare(tables, plan.model, plan.parameters, wavelengths=cfg["data"]["wavelengths"], dhr=sd,
                  dhr_theta_deg=cfg["data"]["dhr"].get("theta_i_deg"), likelihood=f["likelihood"])
    obj, mp, _ = _checkpointed_map(obj, None, cfg["seed"], dict(f["optimizer"]))
    return obj, mp.u


def ptfe():
    import pbrdf_fit as pf
    from pbrdf_fit.fit import prepare

    sys.path.insert(0, str(ROOT / "benchmarks"))
    import ptfe_fidelity as B

    case = next(c for c in json.loads(FIDELITY.read_text())["cases"]
                if c["model"] == "recommended" and c["wavelength_um"] == 0.532)
    spec = B.MODELS["recommended"]
    table = pf.load_goniometer(B.NIST / "PTFE.data.csv")
    train, _, _ = B._split(0.532, table, pf.load_goniometer(B.NIST / "PTFE.data.random.csv"))
    obj = prepare(train, spec["preset"], spec["parameters"], model_options=spec["options"],
                  wavelengths=[0.532], likelihood={"dhr": "none", "use_elements": True})
    if case["added_angles_deg"]:
        obj = obj.with_theta_grid(list(obj.options.theta_grid_deg) + case["added_angles_deg"])
    x = [case["map_params"][e.param][0] for e in obj.space.entries]
    return obj, np.asarray(obj.space.to_u(np.asarray(x)))


CASES = {"white_paint (main job)": white_paint, "NIST PTFE 0.532 µm (recommended)": ptfe}


def measure(name, build, repeats):
    from pbrdf_fit.fit.sampler_bound import sampler_density

    obj, u = build()
    calib = obj.calibrate_margin(u)
    t = time.perf_counter()
    active, rec = sampler_density(obj, u, calib.sampler_offset)
    laplace_s = time.perf_counter() - t
    full, _ = sampler_density(obj, u, calib.sampler_offset, mode="all")
    nwalkers = max(32, 2 * obj.space.ndim + 2)
    U = u[None, :] + 1e-3 * np.random.default_rng(0).standard_normal((nwalkers, u.size))
    lo = np.array([e.bounds_u()[0] for e in obj.space.entries])
    hi = np.array([e.bounds_u()[1] for e in obj.space.entries])
    U = np.clip(U, lo, hi)
    times = {"all": [], "active": []}
    vals = {}
    for d, key in ((full, "all"), (active, "active")):
        vals[key] = d.batch_logprob(U)[0]                            # warm-up (compiles)
    for _ in range(repeats):
        for d, key in ((full, "all"), (active, "active")):
            t = time.perf_counter()
            d.batch_logprob(U)
            times[key].append(time.perf_counter() - t)
    both = np.isfinite(vals["all"]) & np.isfinite(vals["active"])
    med = {k: statistics.median(v) for k, v in times.items()}
    return {"case": name, "ndim": obj.space.ndim, "walkers": nwalkers,
            "angles_all_deg": list(obj.options.theta_grid_deg), "angles_kept_deg": rec["theta_deg"],
            "angles_dropped_deg": rec["dropped_deg"], "mode": rec["mode"],
            "nearest_dropped_sigmas": rec.get("min_distance_sigmas_dropped"),
            "laplace_s": laplace_s, "step_s_all": med["all"], "step_s_active": med["active"],
            "speedup": med["all"] / med["active"],
            "finite_all": int(np.isfinite(vals["all"]).sum()),
            "finite_active": int(np.isfinite(vals["active"]).sum()),
            "max_abs_difference_where_both_finite": float(np.max(np.abs(vals["all"][both] - vals["active"][both])))
            if both.any() else None}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    import pbrdf_fit as pf
    from pbrdf_fit._io_util import write_text_atomic

    pf.enable_x64()
    pf.enable_compile_cache()
    rows = []
    for name, build in CASES.items():
        rows.append(measure(name, build, args.repeats))
        print(json.dumps(rows[-1]), flush=True)
    doc = {"machine": f"{platform.node()} {platform.machine()}, pbrdf_fit {pf.__version__}",
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "repeats": args.repeats,
           "cases": rows}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(OUT, json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
