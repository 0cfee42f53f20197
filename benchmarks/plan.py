"""Does the planner choose better measurements than chance? (issue "Measurement planning")

Truth: DESIGN §7's glossy paint (Priest–Germer facets, G = 1, + Lambertian; n = 1.5, k = 0 (fitted free in [0, 0.3]),
σ = 0.05, ρL = 0.55 at 0.6328 µm), which breaks T3 at grazing (emission DoLP 1.66 at 80°, e0 < 0 at
85°). It is "measured" only up to θi, θr = 45° (30 rows; F00, 2% log-normal noise) and fitted without the
physical bound (so the data, not the constraint, decide the grazing behaviour), MAP + emcee. Then
N = 10 new measurements are added, simulated from the truth with the same noise:

- ``planner``: :func:`pbrdf_fit.plan.plan_measurements` on the first fit's posterior, told
  what is judged (``groups=("dhr",), theta_deg=(80, 85)``: ``pbrdf-fit plan --targets dhr
  --theta 80,85``);
- ``planner_default_targets``: the same with its default targets (every group on its θ grid),
  reported beside it;
- ``random``: N reachable geometries drawn uniformly from the same instrument's candidates;
- ``in_plane``: N reachable in-plane geometries drawn uniformly;

and each is refitted. Measured per seed: the posterior sd of DHR at 80° and 85° (the mean of the two
sd ratios' reductions is quoted), and whether the T3 verdict of the posterior (P(T3 fails) > 0.5)
is right (the truth fails T3). Target (issue): over ≥ 5 seeds, the planner's reduction of that sd
is ≥ 2× that of N random geometries, and its T3 verdict is right at least as often.

Writes ``reports/benchmarks/plan.json``. Usage: ``python benchmarks/plan.py [--seeds 5]``.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

import pbrdf_fit as pf
from pbrdf_fit.fit import fit, prepare
from pbrdf_fit.plan import Instrument, candidate_geometries, plan_measurements
from pbrdf_fit.plan.design import target_function
from pbrdf_fit.plan.folder import posterior_draws_u

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "reports" / "benchmarks" / "plan.json"
WL = 0.6328
TRUTH = {"n": 1.5, "k": 0.0, "sigma": 0.05, "rho_L": 0.55}
PARAMS = {"n": {"prior": "uniform", "lower": 1.2, "upper": 2.2},
          "k": {"prior": "uniform", "lower": 0.0, "upper": 0.3},
          "sigma": {"prior": "log_uniform", "lower": 0.01, "upper": 0.3},
          "rho_L": {"prior": "uniform", "lower": 0.0, "upper": 0.99}}
LIKELIHOOD = {"bound": False, "dhr": "none", "use_elements": False}
SAMPLER = {"max_steps": 4000, "check_every": 500, "nwalkers": 24}
REL = 0.02
N_NEW = 10
THETA_SD = (80.0, 85.0)
INSTRUMENT = Instrument(theta_i_deg=(0.0, 85.0), theta_r_deg=(0.0, 85.0), out_of_plane=True,
                        bistatic_gap_deg=5.0, laser_lines_um=(WL,), noise={"f00_relative": REL})


def model():
    return pf.model("priest_germer", bulk=("lambertian",))


def table(geo_deg, rng):
    """Canonical rows at (θi, θr, φ) degrees, F00 with log-normal noise REL."""
    ti, tr, ph = np.deg2rad(np.asarray(geo_deg, float).T)
    f = np.asarray(pf.mueller_brdf(model(), TRUTH, ti, tr, ph, WL))[:, 0, 0]
    fo = f * np.exp(rng.normal(0.0, REL, f.size))
    g = np.asarray(geo_deg, float)
    return pd.DataFrame({"wavelength_um": WL, "theta_i_deg": g[:, 0], "phi_i_deg": 180.0,
                         "theta_r_deg": g[:, 1], "phi_r_deg": g[:, 2], "phi_deg": g[:, 2],
                         "f00": fo, "f00_sigma": REL * fo, "source_line": np.arange(len(g)) + 1,
                         "source_file": "synthetic"})


def base_geometry():
    """A first session up to 45° (θi 15–45°, θr 0–45°, in and across the plane; 32 rows): the
    Fresnel factor barely changes there, so n and k trade off and the grazing behaviour is
    uncertain, while ρL is pinned by the many diffuse points."""
    return np.array([(ti, tr, ph) for ti in (15.0, 30.0, 45.0) for tr in (0.0, 15.0, 30.0, 45.0)
                     for ph in (0.0, 90.0, 180.0) if not (tr == 0 and ph > 0)])


def fit_table(t, seed):
    return fit(t, model(), PARAMS, likelihood=LIKELIHOOD, sampler=SAMPLER, n_check_draws=0,
               seed=seed, progress=False, optimizer={"n_starts": 3})


JUDGE_THETA = THETA_SD + (0.0, 40.0, 60.0, 70.0, 75.0, 82.5, 87.5, 89.9)
_JUDGE = {}


def judge(res, obj):
    """Posterior sd of DHR at THETA_SD, P(T3 fails) and the draws' count."""
    import jax
    import jax.numpy as jnp

    U = posterior_draws_u(res, obj.space)
    rng = np.random.default_rng(0)
    U = U[rng.choice(len(U), size=min(4000, len(U)), replace=False)]
    if "fn" not in _JUDGE:     # one compile: every fit has the same parameter layout
        _JUDGE["fn"] = jax.jit(jax.vmap(target_function(model(), obj.space, JUDGE_THETA,
                                                        "half_vector", 64)))
    th = JUDGE_THETA
    chunk = 100                # one compiled shape; memory ~1 GB per chunk at order 64
    pad = np.concatenate([U, np.repeat(U[-1:], -len(U) % chunk, axis=0)])
    v = np.concatenate([np.asarray(_JUDGE["fn"](jnp.asarray(pad[i:i + chunk])))[:, 0, :]
                        for i in range(0, len(pad), chunk)])[:len(U)]   # (S, 3·nθ + 2)
    nt = len(th)
    dhr, bound, dolp = v[:, :nt], v[:, nt:2 * nt], v[:, 2 * nt:3 * nt]
    fails_t3 = np.any((1.0 - dhr <= 0.0) | (dolp > 1.0), axis=1)
    return {"sd_dhr": {f"{t:g}": float(dhr[:, i].std()) for i, t in enumerate(THETA_SD)},
            "mean_dhr": {f"{t:g}": float(dhr[:, i].mean()) for i, t in enumerate(THETA_SD)},
            "p_t3_fails": float(np.mean(fails_t3)), "max_bound_mean": float(bound.max(1).mean()),
            "n_draws": int(len(U)), "r_hat_max": float(max(c["r_hat"] for c in res.convergence.values()))}


def truth_values():
    from pbrdf_fit.hemisphere.dhr import hemispherical_reflectance

    r = hemispherical_reflectance(model(), TRUTH, np.deg2rad(np.asarray(THETA_SD)), WL, rtol=1e-7).value
    return {f"{t:g}": float(r[i, 0]) for i, t in enumerate(THETA_SD)}


def one_seed(seed, log):
    rng = np.random.default_rng(1000 + seed)
    t0 = table(base_geometry(), rng)
    tic = time.perf_counter()
    res0 = fit_table(t0, seed)
    obj = prepare(t0, model(), PARAMS, likelihood=LIKELIHOOD)
    base = judge(res0, obj)
    fit_s = time.perf_counter() - tic
    tic = time.perf_counter()
    U0 = posterior_draws_u(res0, obj.space)
    noise = [{"f00_relative": REL, "elements": 0.01}]
    # the planner told what is judged (DHR at 80° and 85°), and with its default targets
    plan = plan_measurements(obj, U0, INSTRUMENT, N_NEW, noise=noise, seed=seed,
                             groups=("dhr",), theta_deg=THETA_SD)
    plan_s = time.perf_counter() - tic
    plan_all = plan_measurements(obj, U0, INSTRUMENT, N_NEW, noise=noise, seed=seed)
    cand = candidate_geometries(INSTRUMENT)
    allg = np.rad2deg(np.column_stack([cand["theta_i"], cand["theta_r"], cand["phi"]]))
    inplane = allg[np.isin(np.round(allg[:, 2], 6), (0.0, 180.0))]
    geo = lambda p: np.array([(r["theta_i_deg"], r["theta_r_deg"], r["phi_deg"]) for r in p.rows])  # noqa: E731
    designs = {"planner": geo(plan), "planner_default_targets": geo(plan_all),
               "random": allg[rng.choice(len(allg), N_NEW, replace=False)],
               "in_plane": inplane[rng.choice(len(inplane), N_NEW, replace=False)]}
    out = {"seed": seed, "base": base, "fit_s": fit_s, "plan_s": plan_s, "designs": {}}
    for name, geo in designs.items():
        t_new = table(geo, np.random.default_rng(2000 + seed))
        t = pd.concat([t0, t_new], ignore_index=True)
        t["source_line"] = np.arange(len(t)) + 1
        res = fit_table(t, seed)
        j = judge(res, prepare(t, model(), PARAMS, likelihood=LIKELIHOOD))
        red = {k: 1.0 - j["sd_dhr"][k] / base["sd_dhr"][k] for k in j["sd_dhr"]}
        out["designs"][name] = {**j, "geometry_deg": geo.tolist(), "sd_reduction": red,
                                "mean_reduction": float(np.mean(list(red.values()))),
                                "t3_verdict_right": j["p_t3_fails"] > 0.5}
        log(f"seed {seed} {name:9s}: sd DHR(80°) {j['sd_dhr']['80']:.4g} (base "
            f"{base['sd_dhr']['80']:.4g}), sd DHR(85°) {j['sd_dhr']['85']:.4g} (base "
            f"{base['sd_dhr']['85']:.4g}), mean reduction {out['designs'][name]['mean_reduction']:.3f}, "
            f"P(T3 fails) {j['p_t3_fails']:.2f}")
    return out


SEED_DIR = OUT.parent / "plan_seeds"
_LOG_LINE = re.compile(r"seed (\d+) (\S+)\s*: sd DHR\(80°\) (\S+) \(base (\S+)\), sd DHR\(85°\) (\S+) "
                       r"\(base (\S+)\), mean reduction (\S+), P\(T3 fails\) (\S+)")


def seeds_from_log(path):
    """Per-seed records rebuilt from this script's log lines (a run stopped before it wrote its
    JSON): sd of DHR at 80°/85° per design and before, reductions, P(T3 fails); no geometries."""
    out = {}
    for m in _LOG_LINE.finditer(Path(path).read_text(encoding="utf-8")):
        seed, name = int(m.group(1)), m.group(2)
        sd80, b80, sd85, b85, red, p3 = (float(m.group(i)) for i in range(3, 9))
        rec = out.setdefault(seed, {"seed": seed, "source": f"log {Path(path).name}",
                                    "base": {"sd_dhr": {"80": b80, "85": b85}}, "designs": {}})
        rec["designs"][name] = {"sd_dhr": {"80": sd80, "85": sd85}, "mean_reduction": red,
                                "sd_reduction": {"80": 1 - sd80 / b80, "85": 1 - sd85 / b85},
                                "p_t3_fails": p3, "t3_verdict_right": p3 > 0.5}
    return [r for r in out.values() if len(r["designs"]) == 4]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--only", default=None, help="comma-separated seeds to run, each written to "
                    "reports/benchmarks/plan_seeds/seed_N.json (to run seeds in parallel)")
    ap.add_argument("--merge", action="store_true", help="summarize the seed files (and --from-log) "
                    "into reports/benchmarks/plan.json instead of running")
    ap.add_argument("--from-log", default=None, help="with --merge: also take the complete seeds of "
                    "an earlier run's log")
    args = ap.parse_args(argv)
    pf.enable_x64()
    pf.enable_compile_cache()
    log = lambda s: print(s, flush=True)  # noqa: E731
    t0 = time.perf_counter()
    from pbrdf_fit._io_util import write_text_atomic
    from pbrdf_fit._json import jsonable

    if args.only:
        for s in (int(x) for x in args.only.split(",")):
            write_text_atomic(SEED_DIR / f"seed_{s}.json", json.dumps(jsonable(one_seed(s, log)), indent=1) + "\n")
        return
    if args.merge:
        found = {json.loads(p.read_text())["seed"]: json.loads(p.read_text())
                 for p in sorted(SEED_DIR.glob("seed_*.json"))}
        for r in seeds_from_log(args.from_log) if args.from_log else []:
            found.setdefault(r["seed"], r)
        seeds = [found[k] for k in sorted(found)]
    else:
        seeds = [one_seed(s, log) for s in range(args.seeds)]

    def ratios(other):
        a = np.array([s["designs"]["planner"]["mean_reduction"] for s in seeds])
        b = np.array([s["designs"][other]["mean_reduction"] for s in seeds])
        # per seed only where the other design reduced the sd at all (else the ratio is unbounded)
        per = [float(x / y) if y > 0 else None for x, y in zip(a, b)]
        ok = np.array([p for p in per if p is not None])
        return {"of_means": float(a.mean() / b.mean()) if b.mean() > 0 else None,
                "planner_mean_reduction": float(a.mean()), "planner_sd": float(a.std(ddof=1)) if len(a) > 1 else 0.0,
                f"{other}_mean_reduction": float(b.mean()), f"{other}_sd": float(b.std(ddof=1)) if len(b) > 1 else 0.0,
                "per_seed": per, "median_per_seed": float(np.median(ok)) if ok.size else None,
                "min_per_seed": float(ok.min()) if ok.size else None,
                "max_per_seed": float(ok.max()) if ok.size else None,
                "seeds_where_planner_wins": int(np.sum(a > b))}
    right = {k: int(sum(s["designs"][k]["t3_verdict_right"] for s in seeds))
             for k in ("planner", "planner_default_targets", "random", "in_plane")}
    base_right = int(sum(s["base"]["p_t3_fails"] > 0.5 for s in seeds if "p_t3_fails" in s["base"]))
    summary = {
        "planner_over_random": ratios("random"),
        "planner_over_in_plane": ratios("in_plane"),
        "planner_default_targets_over_random": {
            "of_means": float(np.mean([s["designs"]["planner_default_targets"]["mean_reduction"] for s in seeds])
                              / max(np.mean([s["designs"]["random"]["mean_reduction"] for s in seeds]), 1e-300)),
            "per_seed": [s["designs"]["planner_default_targets"]["mean_reduction"] for s in seeds]},
        "t3_verdict_right": {**right, "before": base_right,
                             "before_known_for": sum("p_t3_fails" in s["base"] for s in seeds),
                             "of": len(seeds)},
        "target": "planner's mean sd reduction >= 2x random's over >= 5 seeds, and its T3 verdict "
                  "right at least as often as random's",
    }
    r = summary["planner_over_random"]["of_means"]
    summary["met"] = bool(r is not None and r >= 2.0
                          and right["planner"] >= right["random"] and len(seeds) >= 5)
    record = {"benchmark": "plan", "truth": TRUTH, "wavelength_um": WL, "noise_rel": REL,
              "n_new": N_NEW, "theta_sd_deg": list(THETA_SD), "truth_dhr": truth_values(),
              "instrument": INSTRUMENT.describe(), "sampler": SAMPLER, "summary": summary,
              "seeds": seeds, "seconds": time.perf_counter() - t0,
              "machine": {"python": sys.version.split()[0]}}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(OUT, json.dumps(jsonable(record), indent=1) + "\n")
    log(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
