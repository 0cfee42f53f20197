"""Fit benchmarks: time to the MAP and to a converged posterior; PTFE real-data fit, constrained
against unconstrained, with in-sample and held-out residuals.

    .venv/bin/python benchmarks/fit.py [--steps 3000] [--skip-ptfe] [--skip-paint] [--map-only]
                                       [--moves hmc --adapt-steps 400 --r-hat-below 1.01]

Writes reports/benchmarks/fit.json. Cases:

* ``ptfe_532``: NIST PTFE regular grid at 0.532 µm (1,824 geometries, full Mueller), preset
  ``priest_germer_shadowed`` — a rough first surface (n ≈ 1.35 for PTFE; its forward lobe at
  grazing incidence) over a multiple-scattering bulk, which is what sintered PTFE is. The bulk is
  Lambertian (depolarizing, additive: it cannot know about the surface's Fresnel reflection, so a
  near-white fit breaks DHR ≤ 1 at grazing) fitted without and with the physical bound
  r0 + |r⃗| ≤ 1, and the polarized subsurface term (transmission through the interface, energy
  consistent) with the bound. All are checked with accurate adaptive integrals (T2/T3) and
  predict the held-out random-geometry file.
* ``white_paint_5l``: the embedded synthetic glossy paint at its five laser lines (roughness
  shared), bound constraint on, sphere DHR as data.

Times: compile (first call of each jitted function) separately from run; MAP; sampling with the
autocorrelation stopping rule; R-hat / ESS from arviz. Reported honestly, met or not.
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
OUT = ROOT / "reports" / "benchmarks" / "fit.json"
NIST = ROOT.parent / "shared" / "data" / "nist_ptfe_mueller_brdf"


def _residuals(obj, u):
    f, m = obj.predict_batch(np.asarray(u)[None, :])
    d = obj.data
    out = {"f00_rms_log": float(np.sqrt(np.mean(np.log(f[0] / d.f00) ** 2)))}
    if d.elements:
        r = np.where(d.m_mask, m[0] - d.m, np.nan)
        out["elements_rms"] = float(np.sqrt(np.nanmean(r**2)))
        out["elements_rms_each"] = {e: float(np.sqrt(np.nanmean(r[:, k] ** 2)))
                                    for k, e in enumerate(d.elements)}
    return out


def _bound_max(result):
    t2 = [t.to_dict() for t in result.suitability.only("T2").results]
    return t2[0] if t2 else None


def ptfe_problem(bulk=("lambertian",), bound=True):
    """Keyword arguments of ``pbrdf_fit.fit.fit`` for the PTFE case (also used by fit_moves.py)."""
    import pbrdf_fit as pf

    priors = dict(n={"prior": "uniform", "lower": 1.1, "upper": 2.0},
                  k={"prior": "uniform", "lower": 0.0, "upper": 0.1},
                  sigma={"prior": "log_uniform", "lower": 0.02, "upper": 2.0})
    if "lambertian" in bulk:
        priors["rho_L"] = {"prior": "uniform", "lower": 0.0, "upper": 1.5}
    else:
        priors["rho_B"] = {"prior": "uniform", "lower": 0.0, "upper": 0.999}
    return dict(tables=pf.load_goniometer(NIST / "PTFE.data.csv"), model="priest_germer_shadowed",
                parameters=priors, model_options={"bulk": tuple(bulk)}, wavelengths=[0.532],
                likelihood=dict(dhr="none", bound=bound))


def paint_problem():
    """Keyword arguments of ``pbrdf_fit.fit.fit`` for the 5-λ glossy paint (also fit_moves.py)."""
    import pbrdf_fit as pf

    folder = ROOT / "data" / "white_paint"
    tables = [pf.load_goniometer(folder / f) for f in ("goniometer_mueller.csv", "goniometer_scalar.csv")]
    sd = pf.load_dhr_spectrum(folder / "dhr.txt", format="two-column", theta_i_deg=8,
                              specular_included=True)
    priors = dict(n={"prior": "uniform", "lower": 1.2, "upper": 2.5},
                  k={"prior": "uniform", "lower": 0.0, "upper": 0.5},
                  sigma={"prior": "log_uniform", "lower": 0.01, "upper": 1.0, "shared": True},
                  rho_B={"prior": "uniform", "lower": 0.0, "upper": 0.99})
    return dict(tables=tables, model="priest_germer_shadowed", parameters=priors,
                model_options=dict(bulk=("polarized_bulk",)), dhr=sd)


def ptfe(steps, map_only=False):
    import pbrdf_fit as pf
    from pbrdf_fit.fit import fit, prepare

    test = pf.load_goniometer(NIST / "PTFE.data.random.csv")
    variants = [  # label, bulk, bound, sample
        ("lambertian_unconstrained", ("lambertian",), False, False),
        ("lambertian_constrained", ("lambertian",), True, True),
        ("polarized_bulk_constrained", ("polarized_bulk",), True, False),
    ]
    out = {}
    for label, bulk, bound, sample in variants:
        spec = ptfe_problem(bulk, bound)
        t = time.perf_counter()
        res = fit(**spec, sampler=dict(max_steps=steps) if sample and not map_only else False,
                  n_check_draws=10 if sample and not map_only else 0, progress=False)
        total = time.perf_counter() - t
        train, priors = spec["tables"], spec["parameters"]
        kw = dict(model_options=spec["model_options"], wavelengths=[0.532],
                  likelihood=dict(dhr="none", bound=False))
        obj = prepare(train, "priest_germer_shadowed", priors, **kw)
        held = prepare(test, "priest_germer_shadowed", priors, **kw)
        u = np.asarray(res.map["u"])
        out[label] = {"map_params": res.map_params, "feasible": res.feasible,
                      "termination": res.map["termination"], "timings": res.timings,
                      "total_s": total, "in_sample": _residuals(obj, u),
                      "held_out_random": _residuals(held, u),
                      "T2_worst": _bound_max(res), "suitability_passed": res.suitability.passed,
                      "integrals": res.integrals, "convergence": res.convergence,
                      "sampling": res.sampling, "draw_checks": res.draw_checks}
        print(label, json.dumps({k: out[label][k] for k in ("map_params", "suitability_passed", "total_s")}),
              "in", out[label]["in_sample"]["f00_rms_log"], "held", out[label]["held_out_random"]["f00_rms_log"],
              flush=True)
    return out


def white_paint(steps, moves="stretch", adapt_steps=500, r_hat_below=None):
    from pbrdf_fit.fit import fit

    t = time.perf_counter()
    res = fit(**paint_problem(), sampler=dict(max_steps=steps, moves=moves, adapt_steps=adapt_steps,
                                              r_hat_below=r_hat_below),
              n_check_draws=5, progress=False)
    truth = json.loads((ROOT / "data" / "white_paint" / "truth.json").read_text())
    return {"map_params": res.map_params, "truth_anchors": truth["anchors_um"], "timings": res.timings,
            "total_s": time.perf_counter() - t, "convergence": res.convergence,
            "map": {k: res.map[k] for k in ("algorithm", "termination", "n_evaluations", "starts")},
            "sampling": res.sampling, "ppc": res.ppc, "suitability_map": res.suitability.passed,
            "draw_checks": res.draw_checks}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--skip-ptfe", action="store_true")
    ap.add_argument("--skip-paint", action="store_true")
    ap.add_argument("--map-only", action="store_true", help="PTFE: MAP fits only (no posterior)")
    ap.add_argument("--moves", default="stretch", help="paint: sampler move set (pbrdf_fit.fit.MOVES)")
    ap.add_argument("--adapt-steps", type=int, default=500, help="paint: pilot of an adaptive move set")
    ap.add_argument("--r-hat-below", type=float, default=None,
                    help="paint: the stopping rule also waits for every R-hat below this")
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args()
    import pbrdf_fit as pf
    from pbrdf_fit._io_util import write_text_atomic
    from pbrdf_fit._json import jsonable as _jsonable

    pf.enable_x64()
    out_path = Path(args.out)
    # cases not run this time are kept from the existing file (each records its own settings)
    old = json.loads(out_path.read_text()).get("cases", {}) if out_path.exists() else {}
    report = {"benchmark": "fit", "python": platform.python_version(), "machine": platform.machine(),
              "steps_max": args.steps, "cases": old}
    if not args.skip_ptfe:
        report["cases"]["ptfe_532"] = ptfe(args.steps, args.map_only)
        write_text_atomic(Path(args.out), json.dumps(_jsonable(report), indent=1) + "\n")
    if not args.skip_paint:
        report["cases"]["white_paint_5l"] = white_paint(args.steps, args.moves, args.adapt_steps,
                                                        args.r_hat_below)
    write_text_atomic(Path(args.out), json.dumps(_jsonable(report), indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
