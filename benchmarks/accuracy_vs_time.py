"""What accuracy costs in time: DHR error against wall time per quadrature rule and order.

    .venv/bin/python benchmarks/accuracy_vs_time.py

Cases (issue #3): a Lambertian white, two glossy white paints nominally at DHR = 1 at 8° (the
paper's Figure 6), a near-mirror metal (σ = 0.01), a rough metal at grazing, and the polarized
modified Beard–Maxwell preset. For each rule and order: the relative DHR error against a converged
reference (the half-vector rule at order 384, cross-checked against Gauss–Legendre at 256 where
that converges), the median run time of the compiled evaluation (3 runs, a batch of 8 DHRs,
reported per DHR) and its compile time.
Writes reports/accuracy_vs_time.md, reports/accuracy_vs_time.png and
reports/benchmarks/accuracy_vs_time.json.
"""

from __future__ import annotations

import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ORDERS = (4, 8, 16, 32, 64, 128, 256)
BATCH = 8
REF_ORDER = 384


def cases():
    import pbrdf_fit as pf
    from pbrdf_fit.hemisphere.quadrature import integrate_fixed

    th8 = math.radians(8.0)

    def spec_dhr(m, p, th):
        return float(np.asarray(integrate_fixed(m, p, th, "half_vector", REF_ORDER,
                                                ("specular",)))[0])

    paint1 = pf.model("priest_germer", bulk=("lambertian",))
    p1 = dict(n=1.5, k=0.0, sigma=0.05)
    p1["rho_L"] = 1.0 - spec_dhr(paint1, dict(p1, rho_L=0.0), th8)
    paint2 = pf.model("priest_germer_shadowed")
    p2 = dict(n=1.55, k=0.0, sigma=0.15)
    p2["rho_L"] = 1.0 - spec_dhr(paint2, dict(p2, rho_L=0.0), th8)
    return [
        ("lambertian white", pf.model("priest_germer", specular=False, bulk=("lambertian",)),
         dict(rho_L=0.99), 45.0, ("lambertian",)),
        ("glossy white paint A (PG σ=0.05 + Lambertian, DHR(8°)=1)", paint1, p1, 8.0,
         ("specular",)),
        ("glossy white paint B (PG σ=0.15 + V-groove + Lambertian, DHR(8°)=1)", paint2, p2, 8.0,
         ("specular",)),
        ("near-mirror metal (σ=0.01, N=1.2+7i)", pf.model("priest_germer"),
         dict(n=1.2, k=7.0, sigma=0.01), 30.0, ("specular",)),
        ("rough metal at grazing (σ=0.5, Smith, θi=85°)", pf.model("priest_germer",
                                                                   shadowing="smith_correlated"),
         dict(n=1.2, k=7.0, sigma=0.5), 85.0, ("specular",)),
        ("modified Beard–Maxwell (polarized)", pf.model("beard_maxwell_polarized"),
         dict(n=1.6, k=0.02, bias=0.05, g=0.12, tau=0.3, omega=0.7, rho_L=0.03, rho_V=0.005),
         60.0, ("specular",)),
    ]


def timed(fn, repeats=3):
    t0 = time.perf_counter()
    v = fn()
    first = time.perf_counter() - t0
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        v = fn()
        ts.append(time.perf_counter() - t)
    return v, statistics.median(ts), max(first - statistics.median(ts), 0.0)


def main():
    import jax

    import pbrdf_fit as pf
    from pbrdf_fit.hemisphere.closed_forms import CLOSED_FORMS
    from pbrdf_fit.hemisphere.dhr import first_row_fixed
    from pbrdf_fit.hemisphere.quadrature import integrate_fixed

    pf.enable_x64()
    out = {"benchmark": "accuracy_vs_time", "reference_order": REF_ORDER,
           "machine": {"jax": jax.__version__, "pbrdf_fit": pf.__version__}, "cases": []}
    for label, m, p, deg, terms in cases():
        # a batch of BATCH copies of the angle: the time per DHR is then the integration cost,
        # not the ~1 ms dispatch overhead of one call
        th = np.full(BATCH, math.radians(deg))
        closed = 0.0
        if terms == ("lambertian",):
            ref = float(np.asarray(first_row_fixed(m, p, th))[0, 0])  # closed form: ρL
            rules = ["gauss_legendre"]
        else:
            closed = sum(float(np.asarray(CLOSED_FORMS[t.name](t, p, th))[0, 0])
                         for t in m.terms if t.name in CLOSED_FORMS)
            ref = closed + float(np.asarray(integrate_fixed(m, p, th, "half_vector", REF_ORDER,
                                                            terms))[0, 0])
            rules = ["gauss_legendre", "half_vector"]
        rows = []
        for rule in rules:
            for order in ORDERS:
                val, run_s, compile_s = timed(lambda: np.asarray(
                    integrate_fixed(m, p, th, rule, order, terms))[0, 0])
                err = abs(closed + float(val) - ref) / abs(ref)
                run_s = run_s / BATCH
                rows.append(dict(rule=rule, order=order, rel_error=err, run_s=run_s,
                                 compile_s=compile_s, nodes=_nodes(rule, order, m)))
                print(f"{label[:40]:40s} {rule:15s} {order:4d} err {err:.2e} "
                      f"run {run_s * 1e3:8.2f} ms compile {compile_s:.2f} s", flush=True)
        gl256 = next(r for r in rows if r["rule"] == "gauss_legendre" and r["order"] == 256)
        gl_check = ref * (1 + gl256["rel_error"])
        best = {}
        for target in (1e-4, 1e-6):
            ok = [r for r in rows if r["rel_error"] <= target]
            best[f"{target:g}"] = (min(ok, key=lambda r: r["run_s"]) if ok else None)
        out["cases"].append(dict(case=label, theta_i_deg=deg, params=p, reference_dhr=ref,
                                 gauss_legendre_256_rel_diff=abs(gl_check - ref) / abs(ref),
                                 rows=rows, cheapest=best))
    from pbrdf_fit._io_util import write_text_atomic

    write_text_atomic(ROOT / "reports/benchmarks/accuracy_vs_time.json", json.dumps(out, indent=1))
    plot(out, ROOT / "reports/accuracy_vs_time.png")
    write_text_atomic(ROOT / "reports/accuracy_vs_time.md", markdown(out))
    print("wrote reports/accuracy_vs_time.{md,png} and reports/benchmarks/accuracy_vs_time.json")


def _nodes(rule, order, m):
    from pbrdf_fit.hemisphere.quadrature import node_count

    return node_count(m, rule, order) if any(t.name == "specular" for t in m.terms) else \
        2 * order * 2 * order


def plot(out, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(out["cases"])
    fig, axes = plt.subplots(2, (n + 1) // 2, figsize=(15, 8), constrained_layout=True)
    for ax, case in zip(axes.ravel(), out["cases"]):
        for rule, style in (("gauss_legendre", "o-"), ("half_vector", "s-")):
            rs = [r for r in case["rows"] if r["rule"] == rule]
            if rs:
                ax.loglog([r["run_s"] for r in rs], [max(r["rel_error"], 1e-16) for r in rs], style,
                          label=rule)
                for r in rs:
                    ax.annotate(str(r["order"]), (r["run_s"], max(r["rel_error"], 1e-16)),
                                fontsize=6)
        for t in (1e-4, 1e-6):
            ax.axhline(t, color="grey", lw=0.6, ls="--")
        ax.set_title(case["case"], fontsize=8)
        ax.set_xlabel("run time per DHR (s, compiled, batch of 8)")
        ax.set_ylabel("relative DHR error")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    from pbrdf_fit._io_util import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)


def markdown(out):
    lines = ["# Accuracy vs time of the DHR integral", "",
             "Generated by `benchmarks/accuracy_vs_time.py` (data: "
             "`reports/benchmarks/accuracy_vs_time.json`, plot: `accuracy_vs_time.png`). "
             f"Reference: half-vector rule at order {out['reference_order']}. Times are medians of "
             "3 runs of the compiled kernel on a batch of 8 DHRs, per DHR, on this 2-core machine; "
             "compile time is listed separately (paid once per model, order and batch bucket).",
             "", "| case | θi | reference DHR | GL-256 vs ref | cheapest ≤ 1e-4 | cheapest ≤ 1e-6 |",
             "|---|---|---|---|---|---|"]
    for c in out["cases"]:
        def fmt(b):
            if b is None:
                return "not reached"
            return (f"{b['rule']} order {b['order']}: {b['run_s'] * 1e3:.3f} ms "
                    f"(err {b['rel_error']:.1e}, compile {b['compile_s']:.1f} s)")
        lines.append(f"| {c['case']} | {c['theta_i_deg']:g}° | {c['reference_dhr']:.8f} | "
                     f"{c['gauss_legendre_256_rel_diff']:.1e} | {fmt(c['cheapest']['0.0001'])} | "
                     f"{fmt(c['cheapest']['1e-06'])} |")
    lines += ["", "## All settings", "", "| case | rule | order | nodes | rel. error | run (ms) | "
              "compile (s) |", "|---|---|---|---|---|---|---|"]
    for c in out["cases"]:
        for r in c["rows"]:
            lines.append(f"| {c['case'][:32]} | {r['rule']} | {r['order']} | {r['nodes']} | "
                         f"{r['rel_error']:.2e} | {r['run_s'] * 1e3:.3f} | {r['compile_s']:.2f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
