"""Time to a DHR at 1e-4 and 1e-6 relative accuracy: pbrdf_fit against pySCATMECH (issue #9).

    .venv/bin/python benchmarks/dhr_vs_scatmech.py [--quick] [--out PATH]

Acceptance (issue #9): DHR to 1e-6 at least 10× faster than the pySCATMECH route. Reported
honestly, met or not.

Materials: four cases where a pbrdf_fit preset and a SCATMECH model are the same physics, so that
both routes converge to the same DHR(θi) = ∫ F00 cos θr dΩr:

* white paint — Priest–Germer facets (σ = 0.05, N = 1.5, no shadowing) + Lambertian ρL = 0.96,
  θi = 8° ↔ ``Facet_BRDF_Model`` + ρL (the Lambertian DHR is ρL exactly on both sides, so neither
  route integrates it);
* glossy dielectric — σ = 0.2/√2, N = 1.5, V-groove (Torrance–Sparrow) shadowing, θi = 30° ↔
  ``Shadowed_Facet_BRDF_Model`` with ``Torrance_Sparrow_Shadow_Function``;
* near-mirror metal — σ = 0.01, N = 1.2 + 7i, no shadowing, θi = 30° ↔ ``Facet_BRDF_Model``;
* rough metal at grazing — σ = 0.5/√2, N = 1.2 + 7i, V-groove shadowing, θi = 85° ↔
  ``Shadowed_Facet_BRDF_Model`` (Torrance–Sparrow).

Parameter map (as tests/reference/scatmech_cases.py): SCATMECH's Gaussian slope-distribution
parameter ``s`` (RMS slope, = Beckmann α) is √2 σ; substrate = n + ik; SCATMECH's BRDF is the
ordinary BRDF (no cos θr), as ours; angles in radians; the wavelength does not enter these models.

Reference: our half-vector rule at a high order (self-checked against half that order), compared
with a converged pySCATMECH value (scipy ``nquad`` over its calls, epsrel 1e-10, limit 200) and,
where the case is in it, the frozen brute-force table tests/reference/scatmech_dhr.csv.

Ours: for each rule (``gauss_legendre``, ``half_vector``), orders 4, 8, 16, … until the error is
≤ 1e-6, plus one √2 step below the first order reaching each target; per order the relative error
against the reference and the median run time (7 runs) of the jitted ``first_row_fixed`` for one
incidence angle (compile time reported separately, excluded). Per rule the lowest order reaching a
target is re-timed (15 runs) and the faster rule kept; it is also timed on a batch of 8 angles
(per-DHR time reported beside it, not used for the speedup).

pySCATMECH routes (one ``MuellerBRDF``-type call per node, its API; single-threaded):
``gl_product`` — product Gauss–Legendre, θr ∈ [0, π/2] × φ ∈ [0, π] (×2, isotropy), n × n;
``gl_split`` — Gauss–Legendre in μ = cos θr and φ with panels around the specular lobe (the rule
of tests/reference/make_scatmech_dhr.py), which an expert would write;
``scipy_dblquad`` — adaptive ``scipy.integrate.dblquad`` over its calls, epsrel stepped down;
``integrator_type1`` / ``integrator_type3`` — pySCATMECH's own ``integrate.Integrator`` over a
``Hemisphere`` detector (even grids in angle / projected solid angle), gridsize stepped down (grid
setup time reported separately, excluded). Each route climbs its ladder (√2 steps in order, so the
baseline is not penalised by coarse doubling) until its error is ≤ 1e-6 or a per-route time cap is
hit (then "not reached at <setting>" with the time spent; nothing is extrapolated). The baseline at
a target is the fastest route reaching it (candidates within 3× of the fastest re-timed). Finally
the two chosen settings are re-timed alternately (5 rounds: 3 runs of ours, 1 of pySCATMECH) so that
load drift on a shared machine hits both alike; speedup = median pySCATMECH run time / median of
ours, one DHR per call on both sides (also kept: the ratio of the ladder timings, and against our
batch-of-8 per-DHR time).

Writes reports/benchmarks/dhr_vs_scatmech.json (or --out).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import platform
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "reports" / "benchmarks" / "dhr_vs_scatmech.json"
FROZEN = ROOT / "tests" / "reference" / "scatmech_dhr.csv"
TARGETS = (1e-4, 1e-6)
SQRT2 = math.sqrt(2.0)
TS_SHADOW = {None: "Torrance_Sparrow_Shadow_Function"}

CASES = [
    dict(key="white_paint", label="white paint (PG σ=0.05 + Lambertian 0.96, N=1.5, θi=8°)",
         n=1.5, k=0.0, s=0.05 * SQRT2, theta_i_deg=8.0, ts=False, rho_L=0.96),
    dict(key="glossy_dielectric_ts", label="glossy dielectric (σ=0.141, N=1.5, V-groove, θi=30°)",
         n=1.5, k=0.0, s=0.2, theta_i_deg=30.0, ts=True, rho_L=None),
    dict(key="near_mirror_metal", label="near-mirror metal (σ=0.01, N=1.2+7i, θi=30°)",
         n=1.2, k=7.0, s=0.01 * SQRT2, theta_i_deg=30.0, ts=False, rho_L=None),
    dict(key="rough_metal_grazing_ts",
         label="rough metal at grazing (σ=0.354, N=1.2+7i, V-groove, θi=85°)",
         n=1.2, k=7.0, s=0.5, theta_i_deg=85.0, ts=True, rho_L=None),
]
QUICK_CASES = ("white_paint", "near_mirror_metal")

OUR_RULES = ("gauss_legendre", "half_vector")
OUR_ORDERS = (4, 8, 16, 32, 64, 128, 256)
BATCH = 8
# √2 steps: the pySCATMECH routes are not made to overshoot the order they need by up to 2×
GL_PRODUCT_ORDERS = (8, 11, 16, 23, 32, 45, 64, 91, 128, 181, 256, 362, 512, 724, 1024)
GL_SPLIT_ORDERS = (4, 6, 8, 11, 16, 23, 32, 45, 64, 91, 128, 181, 256)
DBLQUAD_EPSREL = (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8)
GRIDSIZES = (0.08, 0.057, 0.04, 0.028, 0.02, 0.014, 0.01, 0.007, 0.005)


# --------------------------------------------------------------------------------------- ours
def our_model(case):
    import pbrdf_fit as pf

    opts = {}
    if case["ts"]:
        opts["shadowing"] = "torrance_sparrow"
    if case["rho_L"] is not None:
        opts["bulk"] = ("lambertian",)
    m = pf.model("priest_germer", **opts)
    p = dict(n=case["n"], k=case["k"], sigma=case["s"] / SQRT2)
    if case["rho_L"] is not None:
        p["rho_L"] = case["rho_L"]
    return m, p


class Kernels:
    """Jitted DHR kernels ``f(params, theta_i) → DHR`` per (rule, order, batch), compiled once."""

    def __init__(self, model, params):
        import jax.numpy as jnp

        self.m = model
        self.p = {k: jnp.asarray(v, dtype=jnp.float64) for k, v in params.items()}
        self.cache = {}

    def get(self, rule, order, batch):
        import jax

        from pbrdf_fit.hemisphere.dhr import first_row_fixed

        key = (rule, order, batch)
        if key not in self.cache:
            m = self.m
            self.cache[key] = jax.jit(
                lambda p, th: first_row_fixed(m, p, th, rule, order)[..., 0])
        return self.cache[key]

    def timed(self, rule, order, theta_i, batch=1, repeats=7):
        """(DHR, median run seconds per call, compile seconds) — the first call compiles."""
        import jax.numpy as jnp

        f = self.get(rule, order, batch)
        th = jnp.full((batch,), theta_i, dtype=jnp.float64)
        t0 = time.perf_counter()
        v = f(self.p, th)
        v.block_until_ready()
        first = time.perf_counter() - t0
        ts = []
        for _ in range(repeats):
            t = time.perf_counter()
            f(self.p, th).block_until_ready()
            ts.append(time.perf_counter() - t)
        med = statistics.median(ts)
        return float(np.asarray(v)[0]), med, max(first - med, 0.0)


def our_reference(kern, theta_i, ref_order):
    hi, _, c_hi = kern.timed("half_vector", ref_order, theta_i, repeats=1)
    lo, _, c_lo = kern.timed("half_vector", ref_order // 2, theta_i, repeats=1)
    return dict(dhr=hi, rule="half_vector", order=ref_order,
                self_check_rel=abs(hi - lo) / abs(hi),
                self_check=f"|HV{ref_order} − HV{ref_order // 2}| / DHR",
                compile_s=c_hi + c_lo)


def our_ladders(kern, theta_i, ref, orders, repeats):
    """Each rule's orders doubled until the error is ≤ 1e-6, then one √2 step below the first
    order reaching each target (so our ladder is as fine near a target as pySCATMECH's)."""
    from pbrdf_fit.hemisphere.quadrature import node_count

    rows = []
    for rule in OUR_RULES:
        errs = {}

        def measure(order):
            v, run_s, compile_s = kern.timed(rule, order, theta_i,
                                             repeats=repeats if order <= 64 else 3)
            err = abs(v - ref) / abs(ref)
            errs[order] = err
            rows.append(dict(rule=rule, order=order, nodes=node_count(kern.m, rule, order),
                             dhr=v, rel_error=err, run_s=run_s, compile_s=compile_s))
            print(f"  ours  {rule:15s} {order:4d}  err {err:.2e}  run {run_s * 1e3:8.3f} ms  "
                  f"compile {compile_s:5.2f} s", flush=True)

        for order in orders:
            measure(order)
            if errs[order] <= min(TARGETS):
                break
        for target in TARGETS:
            ladder = [o for o in orders if o in errs]
            first = next((i for i, o in enumerate(ladder) if errs[o] <= target), None)
            if not first:  # not reached, or already at the lowest order
                continue
            prev, hit = ladder[first - 1], ladder[first]
            mid = round(hit / SQRT2)
            if prev < mid < hit and mid not in errs:
                measure(mid)
    rows.sort(key=lambda r: (r["rule"], r["order"]))
    return rows


def cheapest_ours(kern, theta_i, rows, target, repeats):
    """Per rule the lowest order reaching ``target``; those candidates re-timed (15 runs) so that
    the choice between rules is not decided by one noisy ladder timing; then the batch-8 cost."""
    cands = []
    for rule in OUR_RULES:
        ok = [r for r in rows if r["rule"] == rule and r["rel_error"] <= target]
        if ok:
            cands.append(dict(min(ok, key=lambda r: r["order"])))
    if not cands:
        return None
    for c in cands:
        _, c["run_s"], _ = kern.timed(c["rule"], c["order"], theta_i, repeats=15)
    best = min(cands, key=lambda r: r["run_s"])
    best["other_candidates"] = [dict(rule=c["rule"], order=c["order"], run_s=c["run_s"])
                                for c in cands if c is not best]
    _, run_b, comp_b = kern.timed(best["rule"], best["order"], theta_i, batch=BATCH,
                                  repeats=repeats)
    best.update(batch8_run_s_per_dhr=run_b / BATCH, batch8_compile_s=comp_b)
    return best


# -------------------------------------------------------------------------------- pySCATMECH
def scatmech_model(case):
    from pySCATMECH.brdf import BRDF_Model

    name = "Shadowed_Facet_BRDF_Model" if case["ts"] else "Facet_BRDF_Model"
    kw = dict(substrate=complex(case["n"], case["k"]),
              sdf={None: "Gaussian_Slope_Distribution_Function", "s": case["s"]})
    if case["ts"]:
        kw["shadow"] = TS_SHADOW
    return BRDF_Model(name, wavelength=0.532, type=0, **kw), dict(model=name, **kw)


def _gl(a, b, n):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (b - a) * x + 0.5 * (a + b), 0.5 * (b - a) * w


def gl_product(model, ti, s, n):
    """Product Gauss–Legendre over θr ∈ [0, π/2] × φ ∈ [0, π], doubled (F00 even in φ)."""
    tr, wt = _gl(0.0, 0.5 * math.pi, n)
    ph, wp = _gl(0.0, math.pi, n)
    ph, wp = ph.tolist(), wp.tolist()
    f = model.MuellerBRDF
    total = 0.0
    for t, w in zip(tr.tolist(), wt.tolist()):
        acc = 0.0
        for p, v in zip(ph, wp):
            acc += v * f(ti, t, p)[0][0]
        total += w * math.cos(t) * math.sin(t) * acc
    return 2.0 * total, n * n


def gl_split(model, ti, s, n):
    """Gauss–Legendre in μ = cos θr on [0, μ−], [μ−, μ+], [μ+, 1] (μ± = cos(θi ∓ 6s)) × φ on
    [0, Δ], [Δ, π] (Δ = min(π, 8s / sin θi)), n and 2n nodes per panel, doubled in φ — the rule of
    tests/reference/make_scatmech_dhr.py."""
    lo, hi = max(ti - 6 * s, 0.0), min(ti + 6 * s, 0.5 * math.pi)
    edges = sorted({0.0, math.cos(hi), math.cos(lo), 1.0})
    mus, wms = zip(*(_gl(a, b, n) for a, b in zip(edges[:-1], edges[1:]) if b > a))
    mu, wmu = np.concatenate(mus), np.concatenate(wms)
    d = math.pi if ti < 1e-9 else min(math.pi, 8 * s / math.sin(ti))
    pe = [0.0, d, math.pi] if d < math.pi else [0.0, math.pi]
    phs, wps = zip(*(_gl(a, b, 2 * n) for a, b in zip(pe[:-1], pe[1:])))
    ph, wph = np.concatenate(phs).tolist(), (2.0 * np.concatenate(wps)).tolist()
    f = model.MuellerBRDF
    total = 0.0
    for m_, w_m in zip(mu.tolist(), wmu.tolist()):
        t = math.acos(m_)
        acc = 0.0
        for p, v in zip(ph, wph):
            acc += v * f(ti, t, p)[0][0]
        total += w_m * m_ * acc
    return total, len(mu) * len(ph)


def dblquad_dhr(model, ti, epsrel, limit=50):
    """scipy dblquad: outer φ ∈ [0, π], inner θr ∈ [0, π/2], doubled. (value, evals, est. error)"""
    from scipy import integrate

    f = model.MuellerBRDF
    count = [0]

    def g(t, p):
        count[0] += 1
        return f(ti, t, p)[0][0] * math.cos(t) * math.sin(t)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if limit == 50:
            v, e = integrate.dblquad(g, 0.0, math.pi, 0.0, 0.5 * math.pi, epsabs=0.0,
                                     epsrel=epsrel)
        else:
            opts = dict(epsabs=0.0, epsrel=epsrel, limit=limit)
            v, e = integrate.nquad(g, [(0.0, 0.5 * math.pi), (0.0, math.pi)],
                                   opts=[opts, opts])
    return 2.0 * v, count[0], 2.0 * e


def _time_py(fn, budget_s=0.3, max_runs=3):
    """Run ``fn`` once; if it was quick, up to ``max_runs`` in all within ``budget_s``: median."""
    t = time.perf_counter()
    out = fn()
    ts = [time.perf_counter() - t]
    while len(ts) < max_runs and sum(ts) + ts[0] <= budget_s:
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return out, statistics.median(ts), sum(ts)


def scatmech_routes(model, case, ti, ref, extra, cap_s, quick):
    """Every route's ladder: rows, time spent and how it stopped."""
    from pySCATMECH.integrate import Hemisphere, Integrator

    s = case["s"]
    target = min(TARGETS)
    routes, calls = [], {}

    def ladder(name, settings, setting_key, evaluate, per_eval_cost=None, setup=None):
        rows, spent, stop = [], 0.0, "ladder end"
        last_rate = None
        calls[name] = (evaluate, setup)
        for k in settings:
            if rows and per_eval_cost is not None and last_rate is not None:
                predicted = last_rate * per_eval_cost(k)
                if spent + predicted > cap_s:
                    stop = f"cap ({cap_s:g} s): next {setting_key} {k} predicted {predicted:.1f} s"
                    break
            if rows and spent > cap_s:
                stop = f"cap ({cap_s:g} s) spent"
                break
            setup_s = 0.0
            if setup is not None:
                t = time.perf_counter()
                aux = setup(k)
                setup_s = time.perf_counter() - t
                (v, evals), run_s, wall = _time_py(lambda: evaluate(k, aux))
            else:
                (v, evals), run_s, wall = _time_py(lambda: evaluate(k, None))
            spent += wall + setup_s
            err = abs(extra + v - ref) / abs(ref)
            row = {setting_key: k, "evals": evals, "dhr": extra + v, "rel_error": err,
                   "run_s": run_s, "us_per_eval": run_s / evals * 1e6}
            if setup is not None:
                row["setup_s"] = setup_s
            rows.append(row)
            last_rate = run_s / evals
            print(f"  {name:17s} {setting_key} {k:<8g} evals {evals:8d}  err {err:.2e}  "
                  f"run {run_s:8.3f} s", flush=True)
            if err <= target:
                stop = "target 1e-06 reached"
                break
        routes.append(dict(route=name, setting=setting_key, rows=rows, spent_s=spent,
                           stopped=stop))

    cut = (lambda seq, n: seq[:n]) if quick else (lambda seq, n: seq)
    ladder("gl_product", cut(GL_PRODUCT_ORDERS, 9), "order",
           lambda n, _: gl_product(model, ti, s, n), per_eval_cost=lambda n: n * n)
    ladder("gl_split", cut(GL_SPLIT_ORDERS, 8), "order",
           lambda n, _: gl_split(model, ti, s, n),
           per_eval_cost=lambda n: 12 * n * n)

    def dbl(e, _):
        v, evals, _est = dblquad_dhr(model, ti, e)
        return v, evals

    ladder("scipy_dblquad", cut(DBLQUAD_EPSREL, 7), "epsrel", dbl)
    for typ in (1, 3):
        def evaluate(g, integ):
            return float(integ.Reflectance(model, ti)), len(integ.w)

        ladder(f"integrator_type{typ}", cut(GRIDSIZES, 6), "gridsize", evaluate,
               per_eval_cost=lambda g: math.pi / (g * g),
               setup=lambda g, typ=typ: Integrator(g, Hemisphere(), type=typ))
    return routes, calls


def head_to_head(kern, ti, ours, call, setting, rounds, sm_budget_s=6.0):
    """Re-time the two chosen settings alternately (so that load drift on this shared machine hits
    both alike): per round 3 runs of ours and 1 of the pySCATMECH route (fewer rounds of the latter
    when one run is long); medians."""
    evaluate, setup = call
    aux = setup(setting) if setup is not None else None
    ours_ts, sm_ts = [], []
    for _ in range(rounds):
        for _ in range(3):
            _, run_s, _ = kern.timed(ours["rule"], ours["order"], ti, repeats=1)
            ours_ts.append(run_s)
        if not sm_ts or sum(sm_ts) + sm_ts[0] <= sm_budget_s:
            t = time.perf_counter()
            evaluate(setting, aux)
            sm_ts.append(time.perf_counter() - t)
    return dict(ours_run_s=statistics.median(ours_ts), ours_runs=len(ours_ts),
                scatmech_run_s=statistics.median(sm_ts), scatmech_runs=len(sm_ts))


def baseline(routes, calls, target, budget_s=3.0):
    """The fastest pySCATMECH route at ``target``: per route the lowest setting reaching it; the
    candidates within 3× of the fastest ladder time re-timed (median of up to 3 runs)."""
    cands = []
    for r in routes:
        ok = [row for row in r["rows"] if row["rel_error"] <= target]
        if ok:
            cands.append(dict(route=r["route"], setting=r["setting"], **ok[0]))
    if cands:
        fastest = min(c["run_s"] for c in cands)
        for c in cands:
            if c["run_s"] <= 3.0 * fastest:
                evaluate, setup = calls[c["route"]]
                aux = setup(c[c["setting"]]) if setup is not None else None
                _, c["run_s"], _ = _time_py(lambda: evaluate(c[c["setting"]], aux),
                                            budget_s=budget_s)
        best = min(cands, key=lambda c: c["run_s"])
        best["other_candidates"] = [
            {"route": c["route"], c["setting"]: c[c["setting"]], "run_s": c["run_s"]}
            for c in sorted(cands, key=lambda c: c["run_s"]) if c is not best]
        return best
    notes = []
    for r in routes:
        if r["rows"]:
            last = r["rows"][-1]
            notes.append(f"{r['route']}: not reached at {r['setting']} {last[r['setting']]:g} "
                         f"(error {last['rel_error']:.1e}; {r['spent_s']:.1f} s spent; "
                         f"{r['stopped']})")
    return dict(reached=False, notes=notes)


def frozen_value(case):
    if not FROZEN.exists():
        return None
    label = "facet_ts" if case["ts"] else "facet"
    with FROZEN.open() as fh:
        for row in csv.DictReader(fh):
            if (row["model"] == label and math.isclose(float(row["n"]), case["n"])
                    and math.isclose(float(row["k"]), case["k"])
                    and math.isclose(float(row["s"]), case["s"])
                    and math.isclose(float(row["theta_i_deg"]), case["theta_i_deg"])):
                return dict(r0=float(row["r0"]), err_r0=float(row["err_r0"]))
    return None


# ------------------------------------------------------------------------------------- driver
def run_case(case, quick):
    print(case["label"], flush=True)
    ti = math.radians(case["theta_i_deg"])
    extra = case["rho_L"] or 0.0  # the Lambertian DHR is ρL exactly, on both sides
    m, p = our_model(case)
    kern = Kernels(m, p)
    repeats = 3 if quick else 7

    ref = our_reference(kern, ti, 128 if quick else 256)
    print(f"  reference (ours, HV{ref['order']}): {ref['dhr']:.15f}  "
          f"self-check {ref['self_check_rel']:.1e}", flush=True)
    rows = our_ladders(kern, ti, ref["dhr"], OUR_ORDERS[:5] if quick else OUR_ORDERS,
                       repeats)

    smodel, spars = scatmech_model(case)
    eps_conv = 1e-8 if quick else 1e-10
    (v, evals, est), run_s, _ = _time_py(lambda: dblquad_dhr(smodel, ti, eps_conv, limit=200),
                                        budget_s=0.0, max_runs=1)
    sm_conv = dict(dhr=extra + v, route=f"scipy nquad epsrel {eps_conv:g}, limit 200",
                   estimated_abs_error=est, evals=evals, run_s=run_s)
    sm_conv["rel_diff_vs_ours"] = abs(sm_conv["dhr"] - ref["dhr"]) / abs(ref["dhr"])
    print(f"  reference (SCATMECH, nquad): {sm_conv['dhr']:.15f}  rel diff "
          f"{sm_conv['rel_diff_vs_ours']:.1e}", flush=True)
    frozen = frozen_value(case)
    if frozen is not None:
        frozen["rel_diff_vs_ours"] = abs(frozen["r0"] + extra - ref["dhr"]) / abs(ref["dhr"])

    routes, calls = scatmech_routes(smodel, case, ti, ref["dhr"], extra,
                                    cap_s=4.0 if quick else 25.0, quick=quick)

    targets = {}
    for target in TARGETS:
        ours = cheapest_ours(kern, ti, rows, target, repeats)
        base = baseline(routes, calls, target)
        entry = dict(ours=ours if ours is not None else dict(reached=False), scatmech=base)
        if ours is not None and base.get("reached", True):
            h2h = head_to_head(kern, ti, ours, calls[base["route"]], base[base["setting"]],
                               rounds=3 if quick else 5)
            entry["head_to_head"] = h2h
            entry["speedup"] = h2h["scatmech_run_s"] / h2h["ours_run_s"]
            entry["speedup_vs_our_batch8_per_dhr"] = (h2h["scatmech_run_s"]
                                                      / ours["batch8_run_s_per_dhr"])
            entry["speedup_ladder_timings"] = base["run_s"] / ours["run_s"]
        else:
            entry["speedup"] = None
        targets[f"{target:g}"] = entry
        sp = entry["speedup"]
        h = entry.get("head_to_head", {})
        o = (f"{ours['rule']} {ours['order']} {h.get('ours_run_s', ours['run_s']) * 1e3:.3f} ms"
             if ours is not None else "not reached")
        b = (f"{base['route']} {base['setting']} {base[base['setting']]:g} "
             f"{h.get('scatmech_run_s', base['run_s']):.4f} s" if "run_s" in base
             else "not reached")
        print(f"  target {target:g}: ours {o}; SCATMECH {b}; "
              f"speedup {'-' if sp is None else f'{sp:.1f}'}", flush=True)

    our_params = dict(p)
    return dict(
        key=case["key"], case=case["label"], theta_i_deg=case["theta_i_deg"],
        ours_model=dict(preset="priest_germer",
                        shadowing="torrance_sparrow" if case["ts"] else "none",
                        bulk=["lambertian"] if case["rho_L"] is not None else [],
                        params=our_params),
        scatmech_model=dict(spars, substrate=[case["n"], case["k"]], wavelength_um=0.532,
                            lambertian_added_exactly=case["rho_L"]),
        mapping="s = √2 σ; substrate = n + i k; DHR = ∫ F00 cos θr dΩr on both sides"
                + ("; Lambertian DHR = ρL added exactly to both routes (not integrated)"
                   if case["rho_L"] is not None else ""),
        reference=dict(ours=ref, scatmech_converged=sm_conv, scatmech_frozen_table=frozen),
        ours_rows=rows, scatmech_routes=routes, targets=targets)


def machine_info():
    import importlib.metadata as im

    import jax

    import pbrdf_fit as pf

    try:
        sm_version = im.version("pySCATMECH")
    except im.PackageNotFoundError:
        sm_version = None
    return {"platform": platform.platform(), "python": platform.python_version(),
            "cpus": os.cpu_count(), "jax": jax.__version__,
            "jax_devices": [str(d) for d in jax.devices()], "pbrdf_fit": pf.__version__,
            "pySCATMECH": sm_version, "loadavg_start": list(os.getloadavg())}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true",
                    help="two cases, shorter ladders and caps (smoke test)")
    ap.add_argument("--out", default=str(OUT), help="output JSON (default: %(default)s)")
    args = ap.parse_args(argv)
    try:
        import pySCATMECH.brdf  # noqa: F401
    except ImportError:
        print("pySCATMECH is not installed: nothing to compare against", file=sys.stderr)
        return 1

    import pbrdf_fit as pf

    pf.enable_x64()
    t_start = time.perf_counter()
    machine = machine_info()
    cases = [c for c in CASES if not args.quick or c["key"] in QUICK_CASES]
    results = [run_case(c, args.quick) for c in cases]
    machine["loadavg_end"] = list(os.getloadavg())

    sp6 = {r["key"]: r["targets"]["1e-06"]["speedup"] for r in results}
    sp4 = {r["key"]: r["targets"]["0.0001"]["speedup"] for r in results}
    reached = [v for v in sp6.values() if v is not None]
    summary = {
        "speedup_1e-6": sp6, "speedup_1e-4": sp4,
        "min_speedup_1e-6": min(reached) if reached else None,
        "cases_not_compared_1e-6": [k for k, v in sp6.items() if v is None],
        "meets_10x_at_1e-6": bool(reached) and len(reached) == len(sp6) and min(reached) >= 10.0,
        "max_rel_diff_ours_vs_scatmech_converged": max(
            r["reference"]["scatmech_converged"]["rel_diff_vs_ours"] for r in results),
    }
    doc = {
        "benchmark": "dhr_vs_scatmech",
        "what": "wall time to a DHR at 1e-4 and 1e-6 relative error: pbrdf_fit's jitted "
                "fixed-order quadrature (one incidence angle per call, compile excluded) against "
                "the fastest pySCATMECH route (brute force over its single-geometry calls, scipy "
                "dblquad over them, or its own Integrator)",
        "target": "DHR to 1e-6 at least 10x faster than the pySCATMECH route (issue #9)",
        "quick": args.quick,
        "notes": [
            "Errors are relative to our converged DHR (half-vector rule, high order); the "
            "pySCATMECH-converged DHR and its relative difference are recorded per case.",
            "Both sides pick the cheapest setting that reaches the target with hindsight (first "
            "order / epsrel / gridsize on its ladder whose error is at or below it); pySCATMECH "
            "ladders step by about sqrt(2); ours double, with one sqrt(2) step below the first "
            "order reaching each target. The pySCATMECH baseline is the fastest of five routes.",
            "Ours: XLA may use both cores; pySCATMECH calls are single-threaded Python loops. "
            "Both run under the same nice level on a shared 2-core machine (load averages "
            "recorded).",
            "White paint: the exact Lambertian DHR (0.96) is added on both sides, so relative "
            "error is of the total DHR (the specular part alone is ~4 % of it).",
            "pbrdf_fit's adaptive hemispherical_reflectance() is not timed: it pads a single "
            "angle to a bucket of 128 and climbs orders, so it is not the per-DHR cost.",
        ],
        "machine": machine,
        "wall_s": time.perf_counter() - t_start,
        "summary": summary,
        "cases": results,
    }
    from pbrdf_fit._io_util import write_text_atomic
    from pbrdf_fit._json import jsonable

    write_text_atomic(Path(args.out), json.dumps(jsonable(doc), indent=1) + "\n")
    print(json.dumps(jsonable(summary), indent=1))
    print(f"wrote {args.out} ({doc['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
