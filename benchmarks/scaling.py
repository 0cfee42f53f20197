"""How time grows: with data points, wavelengths, walkers and quadrature order (log–log slopes).

    .venv/bin/python benchmarks/scaling.py [--quick]

Four sweeps on the glossy-paint preset ``priest_germer_shadowed`` with a polarized bulk (the
embedded sample's model), each timing a compiled function (compile excluded, median of repeats):

* data points: one log-posterior + gradient (the optimizer's call) against the number of goniometer
  rows (one wavelength, F00 and three Mueller elements per row);
* wavelengths: the same call against the number of laser lines (fixed rows per line, roughness
  shared, n, k, ρ_B per line), bound constraint off so only the data term grows;
* walkers: one ensemble step of the sampler density (all walkers in one vmapped call) against the
  number of walkers;
* quadrature order: one DHR at θi = 60° against the order of the half-vector rule (nodes ∝ order²).

A straight line is fitted to log t against log x over the upper half of each sweep (where fixed
per-call costs no longer dominate); its slope is the empirical exponent. Writes
``reports/benchmarks/scaling.json`` and ``reports/scaling.png``.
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
OUT = ROOT / "reports" / "benchmarks" / "scaling.json"
PNG = ROOT / "reports" / "scaling.png"
PRESET, OPTIONS = "priest_germer_shadowed", {"bulk": ("polarized_bulk",)}
TRUTH = dict(n=1.5, k=0.001, sigma=0.12, rho_B=0.8)
PRIORS = dict(n={"prior": "uniform", "lower": 1.2, "upper": 2.5},
              k={"prior": "uniform", "lower": 0.0, "upper": 0.5},
              sigma={"prior": "log_uniform", "lower": 0.01, "upper": 1.0, "shared": True},
              rho_B={"prior": "uniform", "lower": 0.0, "upper": 0.99})


def _median_time(fn, repeats):
    fn()
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def _table(model, wavelength, n, rng):
    import pandas as pd

    import pbrdf_fit as pf

    ti = rng.uniform(0, 75, n)
    tr = rng.uniform(0, 80, n)
    ph = rng.uniform(0, 180, n)
    F = np.asarray(pf.mueller_brdf(model, TRUTH, *np.deg2rad([ti, tr, ph]), wavelength))
    f = F[:, 0, 0] * np.exp(rng.normal(0, 0.03, n))
    t = pd.DataFrame({"wavelength_um": wavelength, "theta_i_deg": ti, "phi_i_deg": 180.0,
                      "theta_r_deg": tr, "phi_r_deg": ph, "phi_deg": ph, "f00": f, "f00_sigma": 0.03 * f})
    for e in ("m01", "m10", "m22"):
        t[e] = F[:, int(e[1]), int(e[2])] / F[:, 0, 0] + rng.normal(0, 0.01, n)
        t[f"{e}_sigma"] = 0.01
    t["source_line"] = np.arange(n) + 1
    t["source_file"] = "synthetic"
    return t


def _objective(tables, wavelengths):
    from pbrdf_fit.fit import prepare

    obj = prepare(tables, PRESET, PRIORS, model_options=OPTIONS, wavelengths=wavelengths,
                  likelihood=dict(dhr="none", bound=False))
    lo, hi = (np.asarray(b, float) for b in obj.space.bounds_u())
    return obj, 0.5 * (lo + hi)


def _slope(xs, ts):
    k = max(2, len(xs) // 2)
    s, _ = np.polyfit(np.log(xs[-k:]), np.log(ts[-k:]), 1)
    return float(s)


def sweep_points(sizes, repeats):
    import pbrdf_fit as pf

    model = pf.model(PRESET, **OPTIONS)
    rng = np.random.default_rng(0)
    ts = []
    for n in sizes:
        obj, u = _objective([_table(model, 0.6328, n, rng)], [0.6328])
        ts.append(_median_time(lambda: obj.logpost(u), repeats))
        print(f"points {n}: {ts[-1] * 1e3:.2f} ms", flush=True)
    return ts


def sweep_wavelengths(counts, rows, repeats):
    import pbrdf_fit as pf

    model = pf.model(PRESET, **OPTIONS)
    rng = np.random.default_rng(1)
    ts = []
    for c in counts:
        wl = list(np.round(np.linspace(0.45, 1.55, c), 4)) if c > 1 else [0.6328]
        obj, u = _objective([_table(model, w, rows, rng) for w in wl], wl)
        ts.append(_median_time(lambda: obj.logpost(u), repeats))
        print(f"wavelengths {c}: {ts[-1] * 1e3:.2f} ms", flush=True)
    return ts


def sweep_walkers(counts, rows, repeats):
    import pbrdf_fit as pf

    model = pf.model(PRESET, **OPTIONS)
    obj, u = _objective([_table(model, 0.6328, rows, np.random.default_rng(2))], [0.6328])
    rng = np.random.default_rng(3)
    ts = []
    for w in counts:
        U = u + 1e-3 * rng.normal(size=(w, u.size))
        ts.append(_median_time(lambda: obj.batch_logprob(U), repeats))
        print(f"walkers {w}: {ts[-1] * 1e3:.2f} ms", flush=True)
    return ts


def sweep_order(orders, repeats):
    import jax

    import pbrdf_fit as pf
    from pbrdf_fit.hemisphere.dhr import first_row_fixed

    model = pf.model(PRESET, **OPTIONS)
    ts, nodes = [], []
    for o in orders:
        f = jax.jit(lambda p, o=o: first_row_fixed(model, p, np.radians(60.0), "half_vector", o)[0])
        p = {k: np.float64(v) for k, v in TRUTH.items()}
        ts.append(_median_time(lambda: jax.block_until_ready(f(p)), repeats))
        nodes.append(o * o)
        print(f"order {o}: {ts[-1] * 1e3:.3f} ms", flush=True)
    return ts


def _plot(res, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pbrdf_fit._io_util import atomic_path

    fig, axes = plt.subplots(1, 4, figsize=(16, 3.8))
    for ax, (key, r) in zip(axes, res.items()):
        x, t = np.asarray(r["x"], float), np.asarray(r["seconds"], float)
        ax.loglog(x, t * 1e3, "o-")
        k = max(2, len(x) // 2)
        s, c = np.polyfit(np.log(x[-k:]), np.log(t[-k:]), 1)
        ax.loglog(x[-k:], np.exp(c) * x[-k:] ** s * 1e3, "--", label=f"slope {s:.2f}")
        ax.set_xlabel(r["x_label"])
        ax.set_ylabel("time (ms)")
        ax.set_title(r["what"], fontsize=9)
        ax.legend()
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--png", default=str(PNG))
    args = ap.parse_args()
    import jax

    import pbrdf_fit as pf
    from pbrdf_fit._io_util import write_text_atomic

    pf.enable_x64()
    q = args.quick
    rep = 3 if q else 7
    sizes = [100, 300, 1000] if q else [100, 300, 1000, 3000, 10000, 30000]
    wls = [1, 2, 4] if q else [1, 2, 4, 8, 16]
    walkers = [8, 32, 128] if q else [8, 16, 32, 64, 128, 256, 512]
    orders = [8, 16, 32] if q else [8, 16, 32, 64, 128, 256]
    runs = {
        "points": ("log posterior + gradient", "goniometer rows", sizes, lambda: sweep_points(sizes, rep)),
        "wavelengths": ("log posterior + gradient, 500 rows per λ", "wavelengths", wls,
                        lambda: sweep_wavelengths(wls, 500, rep)),
        "walkers": ("sampler density, one ensemble step, 1,000 rows", "walkers", walkers,
                    lambda: sweep_walkers(walkers, 1000, rep)),
        "order": ("DHR at θi = 60°, half-vector rule", "quadrature order (nodes ∝ order²)", orders,
                  lambda: sweep_order(orders, rep)),
    }
    res = {}
    for key, (what, xl, xs, fn) in runs.items():
        ts = fn()
        res[key] = {"what": what, "x_label": xl, "x": xs, "seconds": ts, "slope": _slope(xs, ts)}
    report = {"benchmark": "scaling", "python": platform.python_version(), "jax": jax.__version__,
              "machine": platform.machine(), "preset": PRESET, "options": OPTIONS, "quick": q,
              "sweeps": res}
    write_text_atomic(Path(args.out), json.dumps(report, indent=1) + "\n")
    _plot(res, Path(args.png))
    print({k: round(v["slope"], 2) for k, v in res.items()}, f"wrote {args.out} and {args.png}")


if __name__ == "__main__":
    main()
