"""Regenerate scatmech_dhr.csv: converged brute-force hemispherical integrals of pySCATMECH values.

    .venv/bin/python tests/reference/make_scatmech_dhr.py

For each SCATMECH model (Facet_BRDF_Model; Shadowed_Facet_BRDF_Model with Torrance–Sparrow
shadowing), index N ∈ {1.5, 1.2 + 7i}, slope s ∈ {0.05, 0.2, 0.5} (s = Beckmann α) and
θi ∈ {0, 30, 60, 75, 85}°, r_j = ∫ F_0j cos θr dΩr is computed from pySCATMECH's own Mueller
matrices (one call per node) by a product Gauss–Legendre rule in μ = cos θr and φ, with the
intervals split around the specular direction (μ ∈ [0, μ−], [μ−, μ+], [μ+, 1] with
μ± = cos(θi ∓ 6s) clipped, φ ∈ [0, Δ], [Δ, π] with Δ = min(π, 8s/ sin θi); symmetric in φ).
The rule is evaluated at orders n and 2n (n = 24, 48, …); the table records the 2n value and
|difference| as its error estimate. Smooth integrands reach 1e-9 relative. The Torrance–Sparrow
min() has a kink inside the domain that fixed breakpoints do not follow: for that model the μ
integral is adaptive (scipy quad) inside the Gauss–Legendre φ rule (``integrate_kinked``) and a
row is accepted at ≤ 2e-7 relative (the comparison is at 1e-6).
"""

import sys
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import scatmech_cases as sc  # noqa: E402

ANGLES = [0.0, 30.0, 60.0, 75.0, 85.0]
SLOPES = [0.05, 0.2, 0.5]
INDICES = [1.5 + 0j, 1.2 + 7j]
MODELS = {
    "facet": ("Facet_BRDF_Model", {}),
    "facet_ts": ("Shadowed_Facet_BRDF_Model", {"shadow": {None: "Torrance_Sparrow_Shadow_Function"}}),
}


MAX_ORDER = 384
ACCEPT = 2e-7


def gl(a, b, n):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (b - a) * x + 0.5 * (a + b), 0.5 * (b - a) * w


def rule(ti, s, n):
    lo, hi = max(ti - 6 * s, 0.0), min(ti + 6 * s, np.pi / 2)
    mu_edges = sorted({0.0, np.cos(hi), np.cos(lo), 1.0})
    mus, wmu = zip(*(gl(a, b, n) for a, b in zip(mu_edges[:-1], mu_edges[1:]) if b > a))
    mu, wmu = np.concatenate(mus), np.concatenate(wmu)
    d = np.pi if ti < 1e-9 else min(np.pi, 8 * s / np.sin(ti))
    edges = [0.0, d, np.pi] if d < np.pi else [0.0, np.pi]
    phs, wph = zip(*(gl(a, b, 2 * n) for a, b in zip(edges[:-1], edges[1:])))
    ph, wph = np.concatenate(phs), 2 * np.concatenate(wph)  # φ and −φ (F_00, F_01 even)
    return mu, wmu, ph, wph


def integrate_kinked(model, ti, s, n):
    """Outer Gauss–Legendre in φ (grazing-aware breakpoints), inner adaptive quad in μ.

    For the Torrance–Sparrow min(): its kink crosses every φ = const line once or twice, which the
    adaptive inner rule resolves; the inner integral is then C¹ in φ."""
    from scipy.integrate import quad

    d = np.pi if ti < 1e-9 else min(np.pi, 16 * s * max(np.cos(ti), 2 * s) / np.sin(ti))
    edges = sorted({0.0, np.pi, *(x for x in (d, 4 * d) if x < np.pi)})
    lo, hi = max(ti - 6 * s, 0.0), min(ti + 6 * s, np.pi / 2)
    pts = sorted({np.cos(hi), np.cos(lo), np.cos(ti)} - {0.0, 1.0})
    total = np.zeros(2)
    for a, b in zip(edges[:-1], edges[1:]):
        x, w = gl(a, b, 2 * n)
        for p, wp in zip(x, w):
            for j in (0, 1):
                def f(mu, p=p, j=j):
                    return mu * np.array(model.MuellerBRDF(ti, np.arccos(mu), p))[0, j]

                total[j] += 2 * wp * quad(f, 0.0, 1.0, points=pts, epsabs=1e-13, epsrel=1e-11,
                                          limit=400)[0]
    return total


def integrate(model, ti, s, n):
    mu, wmu, ph, wph = rule(ti, s, n)
    tr = np.arccos(mu)
    total = np.zeros(2)
    for m_, w_m, t_r in zip(mu, wmu, tr):
        row = np.array([np.array(model.MuellerBRDF(ti, t_r, p))[0, :2] for p in ph])
        total += w_m * m_ * (wph @ row)
    return total


def main():
    from pySCATMECH.brdf import BRDF_Model

    rows = []
    for label, (name, extra) in MODELS.items():
        for N in INDICES:
            for s in SLOPES:
                model = BRDF_Model(name, wavelength=sc.LAMBDA, type=0, substrate=N,
                                   sdf={None: "Gaussian_Slope_Distribution_Function", "s": s},
                                   **extra)
                fn = integrate_kinked if label == "facet_ts" else integrate
                for deg in ANGLES:
                    ti = np.radians(deg)
                    n = 8 if label == "facet_ts" else 24
                    a = fn(model, ti, s, n)
                    while True:
                        b = fn(model, ti, s, 2 * n)
                        err = np.abs(b - a)
                        if err[0] <= 1e-9 * abs(b[0]) or n >= MAX_ORDER:
                            break
                        n, a = 2 * n, b
                    assert err[0] <= ACCEPT * abs(b[0]), (label, N, s, deg, err)
                    rows.append(dict(model=label, n=N.real, k=N.imag, s=s, theta_i_deg=deg,
                                     r0=b[0], r1=b[1], order=2 * n, err_r0=err[0], err_r1=err[1]))
                    print(rows[-1], flush=True)
    pd.DataFrame(rows).to_csv(HERE / "scatmech_dhr.csv", index=False, float_format="%.17g")


if __name__ == "__main__":
    main()
