"""Fit against the baseline a user would write without this toolkit: scipy + pySCATMECH.

    .venv/bin/python benchmarks/fit_baseline.py [--quick] [--stride 1] [--repeats 3] [--out PATH]

Writes reports/benchmarks/fit_baseline.json (issue #9): on the same data and the same
unconstrained least-squares problem, the time this toolkit needs to reach the objective value the
baseline reaches, the baseline's own time, and beside them the toolkit's constrained MAP and
posterior times for the same material (read from reports/benchmarks/fit.json, not rerun).

The problem (both sides solve exactly this)
    NIST PTFE regular grid at 0.532 µm (1,824 geometries; ``--stride s`` keeps every s-th row,
    ``--quick`` = stride 8), model ``priest_germer_shadowed`` with a Lambertian bulk — Gaussian
    facets + Torrance–Sparrow V-groove shadowing + ρL/π — which SCATMECH represents exactly as
    ``Shadowed_Facet_BRDF_Model`` (Gaussian_Slope_Distribution_Function s = √2 σ,
    Torrance_Sparrow_Shadow_Function, substrate n + ik) plus ``Lambertian_BRDF_Model``
    (Table_Reflectance = ρL), both ``type=0`` (BRDF, no cos θ factor) at the data's core geometry
    (θi, θr, φ; φ = 0 forward, as in tests/test_scatmech.py). Residuals on F00 only, those of the
    toolkit's likelihood (``f00_residual="log"``): r = (log F − log d)/(σ_d/d); cost = ½ Σ r².
    Free: n ∈ [1.1, 2], k ∈ [0, 0.1], σ ∈ [0.02, 2], ρL ∈ [0, 1.5] (the boxes of benchmarks/fit.py),
    start (1.55, 0.05, 0.2, 0.75) — fit.py's default start (box centres; σ at the geometric centre
    of its log-uniform box). No physical bound, no DHR, no Mueller elements: the common ground.
    Both implementations are evaluated at common points and their residual vectors compared.

Baseline
    ``scipy.optimize.least_squares(method="trf", bounds=...)`` with its default 2-point
    finite-difference Jacobian and tolerances, over a residual function that builds the two
    SCATMECH models for the parameter vector and loops ``MuellerBRDF(θi, θr, φ)`` over the
    geometries (pySCATMECH's API: one geometry per call; the model construction is timed apart
    too). Its final cost is the target; median wall time of ``--repeats`` runs. The substrate is
    passed as the string "(n,k)" at 17 digits: pySCATMECH formats a Python ``complex`` with "%16g"
    (six significant digits), which swallows the finite-difference step in n and k — that naive
    variant (n, k never move, worse cost) is run once and reported beside it.

Toolkit routes, each timed three ways: cold (in this process, from building the objective, jit
compile included; the one-off JAX backend start is measured apart), warm (compiled functions
reused; median of ``--repeats``) and in a fresh process with the toolkit's persistent compile
cache (``pbrdf_fit.enable_compile_cache``, as the CLI and batch engine use; a private temporary
directory) first empty, then filled — the second fit of the same problem shape on a machine
    * ``least_squares_jax``: the same scipy call with the toolkit's jitted residuals
      (``Model.components``) and their forward-mode JAX Jacobian, compiled as two functions;
    * ``least_squares_jax_fused``: the same, residuals and Jacobian from one compiled
      ``jacfwd(has_aux=True)`` function (one compilation instead of two);
    * ``find_map``: the toolkit's own MAP optimizer (nlopt LD_SLSQP with the JAX gradient of the
      log posterior) on a ``pbrdf_fit.fit.prepare`` objective with uniform priors on the same
      boxes (log posterior = constant − cost, traced per call), the declared start only;
    * ``find_map_multistart``: the same with find_map's defaults (start + best 3 of 64 prior draws).
    The time to target is the wall time until the first evaluated cost ≤ the baseline's final
    cost (every evaluation is logged with its time). The baseline's time to first reach its own
    final cost is reported too (a conservative comparison: it ignores the baseline's last,
    convergence-checking iterations). Acceptance (``acceptance_met_by``): a route faster than the
    baseline's wall time both cold and warm; every route's numbers are in ``comparison``.

The baseline and the in-process toolkit runs share one process, one after the other, on this
2-core machine (shared with other jobs; the load average is recorded). Reported honestly, met or
not.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "reports" / "benchmarks" / "fit_baseline.json"
FIT_JSON = ROOT / "reports" / "benchmarks" / "fit.json"
NIST = ROOT.parent / "shared" / "data" / "nist_ptfe_mueller_brdf"

WAVELENGTH = 0.532
PRESET, OPTIONS = "priest_germer_shadowed", {"bulk": ("lambertian",)}
NAMES = ("n", "k", "sigma", "rho_L")
LOWER = np.array([1.1, 0.0, 0.02, 0.0])
UPPER = np.array([2.0, 0.1, 2.0, 1.5])
START = np.array([1.55, 0.05, 0.2, 0.75])
F_FLOOR = 1e-200  # the toolkit likelihood's floor under log F (unreached here: ρL/π > 0 dominates)


class Trace:
    """Wall time (from ``t0``) and cost of every objective evaluation."""

    def __init__(self, t0=None):
        self.t0 = time.perf_counter() if t0 is None else t0
        self.t, self.cost = [], []

    def record(self, cost):
        self.t.append(time.perf_counter() - self.t0)
        self.cost.append(float(cost))

    def first_reach(self, target):
        """(seconds, evaluation number) of the first cost ≤ target, or (None, None)."""
        for i, c in enumerate(self.cost):
            if c <= target:
                return self.t[i], i + 1
        return None, None


# ----------------------------------------------------------------------------- data
def load(stride):
    import pbrdf_fit as pf

    table = pf.load_goniometer(NIST / "PTFE.data.csv")
    table = table[np.abs(table["wavelength_um"] - WAVELENGTH) < 1e-9].reset_index(drop=True)
    return table.iloc[::stride].reset_index(drop=True)


def priors():
    return {k: {"prior": "uniform", "lower": float(lo), "upper": float(hi)}
            for k, lo, hi in zip(NAMES, LOWER, UPPER)}


# ----------------------------------------------------------------------------- baseline
def _substrate(n, k, naive=False):
    """SCATMECH substrate n + ik. pySCATMECH formats a Python complex with "%16g" — six
    significant digits — so a finite-difference step of ~1e-8 in n or k is lost (zero derivative:
    least_squares never moves n, k). The baseline passes the string at full precision instead;
    ``naive=True`` keeps the complex (reported as a variant)."""
    return complex(n, k) if naive else f"({n:.17g},{k:.17g})"


def scatmech_residual_fn(theta_i, theta_r, phi, f00, f00_sigma, trace=None, naive=False):
    """What a user writes: build the SCATMECH models for x, loop over the geometries."""
    from pySCATMECH.brdf import BRDF_Model

    geoms = list(zip(theta_i.tolist(), theta_r.tolist(), phi.tolist()))
    log_d, rel = np.log(f00), f00_sigma / f00

    def f00_model(x):
        n, k, sigma, rho_l = (float(v) for v in x)
        facet = BRDF_Model("Shadowed_Facet_BRDF_Model", wavelength=WAVELENGTH, type=0,
                           substrate=_substrate(n, k, naive),
                           sdf={None: "Gaussian_Slope_Distribution_Function", "s": math.sqrt(2) * sigma},
                           shadow={None: "Torrance_Sparrow_Shadow_Function"})
        lamb = BRDF_Model("Lambertian_BRDF_Model", wavelength=WAVELENGTH, type=0,
                          reflectance={None: "Table_Reflectance", "table": rho_l})
        return np.array([facet.MuellerBRDF(a, b, c)[0][0] + lamb.MuellerBRDF(a, b, c)[0][0]
                         for a, b, c in geoms])

    def residuals(x):
        r = (np.log(np.maximum(f00_model(x), F_FLOOR)) - log_d) / rel
        if trace is not None:
            trace.record(0.5 * float(r @ r))
        return r

    residuals.f00_model = f00_model
    return residuals


def run_baseline(data, naive=False):
    from scipy.optimize import least_squares

    trace = Trace()
    fun = scatmech_residual_fn(data.theta_i, data.theta_r, data.phi, data.f00, data.f00_sigma, trace,
                               naive)
    t0 = time.perf_counter()
    trace.t0 = t0
    res = least_squares(fun, START, bounds=(LOWER, UPPER), method="trf")
    wall = time.perf_counter() - t0
    t_own, i_own = trace.first_reach(res.cost)
    return res, {
        "method": "scipy.optimize.least_squares(method='trf', jac='2-point', default tolerances)",
        "substrate_passed_as": "Python complex (pySCATMECH formats it with 6 significant digits)"
                               if naive else "string '(n,k)' with 17 significant digits",
        "final_cost": float(res.cost), "x": dict(zip(NAMES, res.x.tolist())),
        "wall_s": wall, "nfev": int(res.nfev), "njev": int(res.njev),
        "residual_calls": len(trace.cost), "seconds_per_residual_call": wall / len(trace.cost),
        "status": int(res.status), "message": res.message,
        "active_bounds": dict(zip(NAMES, res.active_mask.tolist())),
        "time_to_first_reach_own_final_cost_s": t_own, "calls_to_first_reach_own_final_cost": i_own,
    }


def model_build_cost(reps=200):
    """Seconds per SCATMECH model pair construction (part of every baseline residual call)."""
    from pySCATMECH.brdf import BRDF_Model

    t = time.perf_counter()
    for i in range(reps):
        BRDF_Model("Shadowed_Facet_BRDF_Model", wavelength=WAVELENGTH, type=0, substrate=1.5 + 0.01j,
                   sdf={None: "Gaussian_Slope_Distribution_Function", "s": 0.3 + 1e-4 * i},
                   shadow={None: "Torrance_Sparrow_Shadow_Function"})
        BRDF_Model("Lambertian_BRDF_Model", wavelength=WAVELENGTH, type=0,
                   reflectance={None: "Table_Reflectance", "table": 0.5})
    return (time.perf_counter() - t) / reps


# ----------------------------------------------------------------------------- toolkit
def jax_residuals(model, data):
    import jax.numpy as jnp

    ti, tr, ph = (jnp.asarray(v) for v in (data.theta_i, data.theta_r, data.phi))
    log_d, rel = jnp.log(jnp.asarray(data.f00)), jnp.asarray(data.f00_sigma / data.f00)

    def residuals(x):
        f = model.components(dict(zip(NAMES, x)), ti, tr, ph)[(0, 0)]
        return (jnp.log(jnp.maximum(f, F_FLOOR)) - log_d) / rel

    return residuals


def jax_fns(model, data, fused):
    """Jitted (residuals, Jacobian), or one jitted x -> (Jacobian, residuals) when ``fused``."""
    import jax

    residuals = jax_residuals(model, data)
    if fused:
        return jax.jit(jax.jacfwd(lambda x: (residuals(x), residuals(x)), has_aux=True))
    return jax.jit(residuals), jax.jit(jax.jacfwd(residuals))


def run_least_squares_jax(table, data, fns=None, fused=False):
    """scipy least_squares with the toolkit's jitted residuals and JAX Jacobian.

    ``fused``: one compiled function gives residuals and Jacobian together (one compilation
    instead of two); the Jacobian of each evaluated point is kept for least_squares' jac call.
    """
    import jax.numpy as jnp
    from scipy.optimize import least_squares

    import pbrdf_fit as pf

    trace = Trace()
    cold = fns is None
    if cold:
        fns = jax_fns(pf.model(PRESET, **OPTIONS), data, fused)
    first_jac, kept = {}, {}
    if fused:
        def fun(x):
            J, r = fns(jnp.asarray(x))
            r = np.asarray(r)
            kept.clear()
            kept[np.asarray(x, dtype=np.float64).tobytes()] = np.asarray(J)
            trace.record(0.5 * float(r @ r))
            return r

        def jac(x):
            key = np.asarray(x, dtype=np.float64).tobytes()
            if key not in kept:
                fun(x)
            return kept[key]
    else:
        res_fn, jac_fn = fns

        def fun(x):
            r = np.asarray(res_fn(jnp.asarray(x)))
            trace.record(0.5 * float(r @ r))
            return r

        def jac(x):
            t = time.perf_counter()
            out = np.asarray(jac_fn(jnp.asarray(x)))
            first_jac.setdefault("s", time.perf_counter() - t)
            return out

    res = least_squares(fun, START, jac=jac, bounds=(LOWER, UPPER), method="trf")
    wall = time.perf_counter() - trace.t0
    return fns, trace, {"final_cost": float(res.cost), "x": dict(zip(NAMES, res.x.tolist())),
                        "wall_s": wall, "nfev": int(res.nfev), "njev": int(res.njev),
                        "status": int(res.status), "cold": cold,
                        "first_jacobian_call_s": first_jac.get("s")}


def _cost_constant(obj):
    """log posterior = constant − cost for uniform priors and Gaussian log-F00 residuals."""
    d = obj.data
    rel = d.f00_sigma / d.f00
    return float(-np.sum(np.log(rel)) - 0.5 * rel.size * math.log(2 * math.pi)
                 - np.sum(np.log(UPPER - LOWER)))


def run_find_map(table, obj=None, n_starts=1, n_screen=0):
    """The toolkit's MAP optimizer (nlopt LD_SLSQP, JAX gradient) on the same objective."""
    from pbrdf_fit.fit import prepare
    from pbrdf_fit.fit.optimize import find_map

    trace = Trace()
    cold = obj is None
    prepare_s = None
    if cold:
        obj = prepare(table, PRESET, priors(), model_options=OPTIONS, wavelengths=[WAVELENGTH],
                      likelihood={"dhr": "none", "bound": False, "use_elements": False})
        prepare_s = time.perf_counter() - trace.t0
        assert obj.space.labels == [f"{k}@{WAVELENGTH:g}" for k in NAMES], obj.space.labels
        obj._raw_logpost = obj.logpost
    const = _cost_constant(obj)

    def logpost(u):
        v, g = obj._raw_logpost(u)
        trace.record(const - v)
        return v, g

    obj.logpost = logpost  # instance attribute: find_map's calls go through the tracker
    mp = find_map(obj, start=START, n_starts=n_starts, n_screen=n_screen)
    wall = time.perf_counter() - trace.t0
    x = np.asarray(obj.space.natural(mp.u))
    return obj, trace, {"final_cost": const - mp.logpost, "x": dict(zip(NAMES, x.tolist())),
                        "wall_s": wall, "find_map_seconds": mp.seconds, "evaluations": len(trace.cost),
                        "termination": mp.termination, "algorithm": mp.algorithm,
                        "starts": mp.starts, "n_starts": n_starts, "n_screen": n_screen,
                        "prepare_s": prepare_s, "cold": cold}


def _timed(trace, summary, target):
    t, i = trace.first_reach(target)
    return dict(summary, time_to_target_s=t, evaluations_to_target=i, reached_target=t is not None,
                first_evaluation_s=trace.t[0] if trace.t else None)


ROUTES = {  # name -> (function of (table, data, state), description)
    "least_squares_jax": (lambda table, data, state=None: run_least_squares_jax(table, data, state),
                          ("scipy least_squares trf with the toolkit's jitted residuals and JAX "
                          "forward-mode Jacobian (same start, bounds, tolerances as the baseline); "
                          "residuals and Jacobian compiled as two functions")),
    "least_squares_jax_fused": (
        lambda table, data, state=None: run_least_squares_jax(table, data, state, fused=True),
        ("as least_squares_jax, residuals and Jacobian from one compiled jacfwd(has_aux) function "
        "(one compilation; the Jacobian is computed at every trial point and kept for the jac call)")),
    "find_map": (lambda table, data, state=None: run_find_map(table, state),
                 ("pbrdf_fit.fit.optimize.find_map: nlopt LD_SLSQP + JAX gradient, the declared "
                 "start only (n_starts=1, n_screen=0)")),
    "find_map_multistart": (lambda table, data, state=None: run_find_map(table, state, 4, 64),
                            ("find_map with its defaults: the declared start plus the best 3 of 64 "
                            "prior draws (n_starts=4, n_screen=64); only the local runs' log-"
                            "posterior calls are traced (the screen is one batched call)")),
}


def _child(route, stride, cache_dir):
    """One cold run of ``route`` in a fresh process with the persistent compile cache at ``cache_dir``."""
    import subprocess

    cmd = [sys.executable, __file__, "--child-route", route, "--stride", str(stride),
           "--child-cache", cache_dir]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    doc = json.loads(out.stdout.strip().splitlines()[-1])
    trace = Trace(0.0)
    trace.t, trace.cost = doc["t"], doc["cost"]
    return trace, doc["summary"]


def fresh_process_runs(stride, target):
    """Per route: a fresh process with an empty persistent compile cache, then one with it filled
    (pbrdf_fit.enable_compile_cache, as the CLI and batch engine use; a private temporary dir)."""
    import tempfile

    out = {}
    for name in ROUTES:
        with tempfile.TemporaryDirectory(prefix="pbrdf_fit_cache_") as d:
            empty = _timed(*_child(name, stride, d), target)
            n_files = sum(1 for _ in Path(d).rglob("*") if _.is_file())
            hit = _timed(*_child(name, stride, d), target)
        out[name] = {"cache_empty": empty, "cache_hit": hit, "cache_files": n_files}
        print(f"  {name}: fresh process, cache empty {empty['time_to_target_s']} s, "
              f"cache hit {hit['time_to_target_s']} s", flush=True)
    return out


def child_main(route, stride, cache_dir):
    import jax

    import pbrdf_fit as pf
    from pbrdf_fit._json import jsonable
    from pbrdf_fit.fit.data import fit_data

    pf.enable_x64()
    pf.enable_compile_cache(cache_dir)
    table = load(stride)
    data = fit_data(table, [WAVELENGTH], elements=False)
    jax.numpy.zeros(1).block_until_ready()
    _, trace, summary = ROUTES[route][0](table, data)
    print(json.dumps(jsonable({"t": trace.t, "cost": trace.cost, "summary": summary})))
    return 0


def run_toolkit(table, data, target, repeats, cold_runs):
    out = {}
    for name, (fn, what) in ROUTES.items():
        state, trace, summary = cold_runs[name]
        cold = _timed(trace, summary, target)
        warm = []
        for _ in range(repeats):
            _, tr, sm = fn(table, data, state)
            warm.append(_timed(tr, sm, target))
        times = [w["time_to_target_s"] for w in warm if w["time_to_target_s"] is not None]
        out[name] = {"what": what, "cold_including_compile": cold, "warm_runs": warm,
                     "warm_time_to_target_median_s":
                         statistics.median(times) if len(times) == len(warm) else None,
                     "warm_wall_median_s": statistics.median(w["wall_s"] for w in warm)}
    return out


# ----------------------------------------------------------------------------- agreement
def agreement(data, points):
    import jax.numpy as jnp

    import pbrdf_fit as pf

    sm = scatmech_residual_fn(data.theta_i, data.theta_r, data.phi, data.f00, data.f00_sigma)
    res_fn, _ = jax_fns(pf.model(PRESET, **OPTIONS), data, fused=False)
    out = {}
    for label, x in points.items():
        x = np.asarray(x, dtype=np.float64)
        r_sm, r_ours = sm(x), np.asarray(res_fn(jnp.asarray(x)))
        f_sm = sm.f00_model(x)
        f_ours = np.asarray(pf.mueller_brdf(pf.model(PRESET, **OPTIONS), dict(zip(NAMES, x)),
                                            data.theta_i, data.theta_r, data.phi)[..., 0, 0])
        out[label] = {"x": dict(zip(NAMES, x.tolist())),
                      "max_abs_residual_difference": float(np.max(np.abs(r_sm - r_ours))),
                      "max_abs_residual": float(np.max(np.abs(r_sm))),
                      "max_rel_f00_difference": float(np.max(np.abs(f_ours / f_sm - 1))),
                      "cost_scatmech": 0.5 * float(r_sm @ r_sm),
                      "cost_toolkit": 0.5 * float(r_ours @ r_ours)}
    return out


# ----------------------------------------------------------------------------- fit.json
def constrained_timings(path=FIT_JSON):
    """The toolkit's constrained MAP and posterior times for PTFE 0.532 µm, from fit.json."""
    if not path.is_file():
        return {"source": str(path.relative_to(ROOT)), "available": False}
    doc = json.loads(path.read_text(encoding="utf-8"))
    case = doc.get("cases", {}).get("ptfe_532", {})
    key = "lambertian_constrained" if "lambertian_constrained" in case else "constrained"
    e = case.get(key)
    if e is None:
        return {"source": str(path.relative_to(ROOT)), "available": False}
    tm = e.get("timings", {})
    smp = e.get("sampling") or {}
    return {
        "source": f"{path.relative_to(ROOT)} cases.ptfe_532.{key}",
        "available": True,
        "file_modified_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(path.stat().st_mtime)),
        "problem": "the PTFE fit of benchmarks/fit.py as run when that file was written: F00 + "
                   "15 normalized Mueller elements, log-uniform σ prior, physical bound "
                   "r0 + |r| <= 1 (SLSQP constraints), then emcee (autocorrelation stopping rule, "
                   "capped at steps_max) — a larger problem than the unconstrained F00 least "
                   "squares above; times from that run, not rerun here",
        "map_s": tm.get("map_s"), "compile_s": tm.get("compile_s"), "prepare_s": tm.get("prepare_s"),
        "sample_s": tm.get("sample_s"), "total_s": e.get("total_s"),
        "map_params": e.get("map_params"), "feasible": e.get("feasible"),
        "sampling": ({k: smp.get(k) for k in ("steps", "walkers", "converged", "acceptance_mean")}
                     if smp else None),
        "steps_max": doc.get("steps_max"),
    }


# ----------------------------------------------------------------------------- main
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="smoke test: every 8th geometry, 1 repeat")
    ap.add_argument("--stride", type=int, default=None, help="keep every s-th geometry (default 1)")
    ap.add_argument("--repeats", type=int, default=None,
                    help="baseline runs and warm toolkit runs, medians reported (default 3)")
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--child-route", help=argparse.SUPPRESS)
    ap.add_argument("--child-cache", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    stride = args.stride or (8 if args.quick else 1)
    if args.child_route:
        return child_main(args.child_route, stride, args.child_cache)
    repeats = args.repeats or (1 if args.quick else 3)

    import jax
    import scipy

    import pbrdf_fit as pf
    from pbrdf_fit._io_util import write_text_atomic
    from pbrdf_fit._json import jsonable
    from pbrdf_fit.fit.data import fit_data

    pf.enable_x64()
    load_start = os.getloadavg()
    table = load(stride)
    data = fit_data(table, [WAVELENGTH], elements=False)
    print(f"PTFE {WAVELENGTH} µm: {data.n_rows} geometries (stride {stride})", flush=True)

    t = time.perf_counter()
    jax.numpy.zeros(1).block_until_ready()
    jax_init = time.perf_counter() - t
    # toolkit cold first (jit compile included; the one-off JAX backend start is measured apart)
    cold = {name: fn(table, data) for name, (fn, _) in ROUTES.items()}
    for k, (_, tr, sm) in cold.items():
        print(f"toolkit {k} cold: cost {sm['final_cost']:.6f} in {sm['wall_s']:.2f} s", flush=True)

    runs = [run_baseline(data) for _ in range(repeats)]
    res, baseline = runs[0]
    assert all(r[1]["final_cost"] == baseline["final_cost"] for r in runs)  # deterministic
    baseline["wall_s_runs"] = [r[1]["wall_s"] for r in runs]
    baseline["wall_s"] = statistics.median(baseline["wall_s_runs"])
    baseline["time_to_first_reach_own_final_cost_s_runs"] = [
        r[1]["time_to_first_reach_own_final_cost_s"] for r in runs]
    baseline["time_to_first_reach_own_final_cost_s"] = statistics.median(
        baseline["time_to_first_reach_own_final_cost_s_runs"])
    baseline["seconds_per_residual_call"] = baseline["wall_s"] / baseline["residual_calls"]
    baseline["repeats"] = repeats
    target = baseline["final_cost"]
    print(f"baseline: cost {target:.6f}, {baseline['residual_calls']} residual calls "
          f"(nfev {baseline['nfev']}, njev {baseline['njev']}), {baseline['wall_s']:.2f} s", flush=True)
    baseline["scatmech_model_pair_build_s"] = model_build_cost()
    _, naive = run_baseline(data, naive=True)
    print(f"baseline, complex substrate (6 digits): cost {naive['final_cost']:.6f} in "
          f"{naive['wall_s']:.2f} s", flush=True)

    toolkit = run_toolkit(table, data, target, repeats, cold)
    print("fresh processes (persistent compile cache empty, then filled):", flush=True)
    for k, v in fresh_process_runs(stride, target).items():
        toolkit[k]["fresh_process"] = v
    agree = agreement(data, {"start": START, "baseline_final": res.x,
                             "toolkit_least_squares_jax_final":
                                 list(cold["least_squares_jax"][2]["x"].values())})

    b_total, b_own = baseline["wall_s"], baseline["time_to_first_reach_own_final_cost_s"]
    comparison = {}
    for k, v in toolkit.items():
        c = v["cold_including_compile"]["time_to_target_s"]
        w = v["warm_time_to_target_median_s"]
        fp = v["fresh_process"]
        h = fp["cache_hit"]["time_to_target_s"]
        comparison[k] = {
            "time_to_target_cold_s": c, "time_to_target_warm_s": w,
            "time_to_target_fresh_process_cache_empty_s": fp["cache_empty"]["time_to_target_s"],
            "time_to_target_fresh_process_cache_hit_s": h,
            "speedup_vs_baseline_wall_fresh_process_cache_hit": b_total / h if h else None,
            "speedup_vs_baseline_wall_cold": b_total / c if c else None,
            "speedup_vs_baseline_wall_warm": b_total / w if w else None,
            "speedup_vs_baseline_first_reach_cold": b_own / c if c and b_own else None,
            "speedup_vs_baseline_first_reach_warm": b_own / w if w and b_own else None,
            "final_cost_minus_target": v["cold_including_compile"]["final_cost"] - target,
        }
        comparison[k]["faster_than_baseline_cold_and_warm"] = bool(
            c is not None and w is not None and c < b_total and w < b_total)
    met_by = [k for k, v in comparison.items() if v["faster_than_baseline_cold_and_warm"]]
    met = bool(met_by)
    notes = []
    for k, v in toolkit.items():
        c = v["cold_including_compile"]
        if not c["reached_target"]:
            notes.append(f"{k} did not reach the target: final cost {c['final_cost']:.6g} at "
                         f"{c['x']} after {c['evaluations']} log-posterior calls, termination "
                         f"{c['termination']!r}")
    spread = (max(baseline["wall_s_runs"]) - min(baseline["wall_s_runs"])) / b_total
    for k, v in comparison.items():
        c = v["time_to_target_cold_s"]
        if c is not None and abs(b_total / c - 1) < max(0.2, spread):
            notes.append(f"{k}: cold (compile included) {c:.3g} s against the baseline's {b_total:.3g} s "
                         f"differs by {abs(b_total / c - 1):.0%}, within this contended machine's "
                         f"run-to-run noise (baseline runs {baseline['wall_s_runs']}; 20% assumed "
                         "at least): the cold comparison is a tie, not a win or a loss")
    if not naive["final_cost"] <= target:
        notes.append(f"the naive baseline (complex substrate, 6 digits in pySCATMECH) stops at cost "
                     f"{naive['final_cost']:.6g} > {target:.6g} with n, k at {naive['x']['n']}, "
                     f"{naive['x']['k']}: its finite-difference derivatives in n, k are zero")
    doc = {
        "benchmark": "fit_baseline",
        "issue": 9,
        "requirement": "on the same data and unconstrained least-squares problem, time for the toolkit "
                       "to reach the objective the scipy.optimize.least_squares + pySCATMECH baseline "
                       "reaches, the baseline's own time; the constrained MAP and posterior beside them",
        "acceptance": "the toolkit reaches the baseline's objective faster than the baseline",
        "acceptance_met": met,
        "acceptance_met_by": met_by,
        "acceptance_basis": "a toolkit route whose time to the baseline's final cost, cold (jit "
                            "compile included) and warm, is each below the baseline's wall time; "
                            "every route is listed in 'comparison', met or not",
        "problem": {
            "data": f"NIST PTFE regular grid (PTFE.data.csv) at {WAVELENGTH} µm, every {stride}-th "
                    f"geometry: {data.n_rows} geometries",
            "model": "priest_germer_shadowed + lambertian  ==  SCATMECH Shadowed_Facet_BRDF_Model "
                     "(Gaussian_Slope_Distribution_Function s = sqrt(2) sigma, "
                     "Torrance_Sparrow_Shadow_Function, substrate n+ik) + Lambertian_BRDF_Model "
                     "(Table_Reflectance = rho_L), type 0 (BRDF, no cos factor)",
            "residuals": "F00 only: r = (log F - log d) / (sigma_d / d); cost = 0.5 sum r^2",
            "parameters": NAMES, "lower": LOWER, "upper": UPPER, "start": START,
            "stride": stride, "n_geometries": data.n_rows,
        },
        "residual_agreement": agree,
        "baseline": baseline,
        "baseline_naive_complex_substrate": naive,
        "target_cost": target,
        "toolkit": toolkit,
        "comparison": comparison,
        "constrained_map_and_posterior": constrained_timings(),
        "notes": notes,
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpus": os.cpu_count(), "jax": jax.__version__, "scipy": scipy.__version__,
                    "pbrdf_fit": pf.__version__, "loadavg_start": load_start,
                    "jax_backend_init_s": jax_init,
                    "loadavg_end": os.getloadavg(), "quick": args.quick},
    }
    write_text_atomic(Path(args.out), json.dumps(jsonable(doc), indent=1) + "\n")
    for k, v in comparison.items():
        print(f"{k}: to target cold {v['time_to_target_cold_s']} s, warm {v['time_to_target_warm_s']} s; "
              f"baseline {b_total:.2f} s (first reach {b_own})")
    print("max |Δr|:", {k: v["max_abs_residual_difference"] for k, v in agree.items()})
    print(f"acceptance met: {met}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
