"""Generate the embedded sample datasets from documented ground truth (see data/README.md).

    python data/make_samples.py          # rewrites data/<material>/{goniometer.csv,dhr.txt,truth.json}

Each material is a pbrdf_fit model whose parameters are tabulated at anchor wavelengths and
interpolated linearly in log λ in between (``truth.json`` holds the anchors, the model and the
noise model). Goniometer tables are written in the canonical schema (pbrdf_fit.io.goniometer);
DHR spectra as three-column text (wavelength µm, DHR, 1σ) with a unit header, 8° incidence,
specular included. The random seed is fixed, so the files are reproducible bit for bit on one
platform (and to ~1e-15 across platforms).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import pbrdf_fit as pf  # noqa: E402
from pbrdf_fit._io_util import write_text_atomic  # noqa: E402
from pbrdf_fit.io import load_goniometer, write_goniometer  # noqa: E402
from pbrdf_fit.io.refractive_index import refractive_index  # noqa: E402

LASER_LINES = (0.325, 0.6328, 1.06, 3.39, 10.6)
SEED = 20261213
F00_REL_NOISE = 0.03       # multiplicative (log-normal) F00 noise, 1σ
F00_FLOOR = 2e-4           # additive detector floor, sr⁻¹, 1σ
M_NOISE = 0.01             # additive noise of the normalized Mueller elements, 1σ
DHR_NOISE = {"vnir": 0.004, "ir": 0.01}   # absolute 1σ of the sphere spectra (≤ 2.5 µm | beyond)
DHR_THETA_DEG = 8.0
DHR_GRID = np.concatenate([np.arange(0.30, 2.50, 0.01), np.arange(2.5, 14.0001, 0.05)])

_AL = refractive_index("main/Al/Rakic")

MATERIALS = {
    "white_paint": dict(
        description="glossy white paint: clear binder over a TiO2 pigment bed (the diffuse part is "
                    "a polarized subsurface term, so energy is conserved at grazing incidence)",
        preset="priest_germer_shadowed", options=dict(bulk=("polarized_bulk",)),
        # λ (µm): n, k, sigma, rho_B — TiO2 absorbs in the UV, the binder in the LWIR
        anchors={0.30: (1.57, 0.020, 0.12, 0.10), 0.325: (1.56, 0.010, 0.12, 0.15),
                 0.40: (1.54, 0.000, 0.12, 0.90), 0.6328: (1.52, 0.000, 0.12, 0.95),
                 1.06: (1.51, 0.000, 0.12, 0.93), 2.5: (1.50, 0.001, 0.12, 0.65),
                 3.39: (1.49, 0.003, 0.12, 0.40), 6.0: (1.45, 0.030, 0.12, 0.10),
                 10.6: (1.40, 0.060, 0.12, 0.03), 14.0: (1.35, 0.100, 0.12, 0.03)},
        names=("n", "k", "sigma", "rho_B"),
        mueller_lines=(0.6328, 1.06, 10.6),
    ),
    "aluminium": dict(
        description="lightly roughened bare aluminium (n, k from refractiveindex.info, Rakic 1995)",
        preset="ggx_smith", options={},
        anchors={lam: (float(_AL.n(lam)), float(_AL.k(lam)), 0.08)
                 for lam in (0.30, 0.325, 0.40, 0.6328, 0.80, 1.06, 2.0, 3.39, 6.0, 10.6, 14.0)},
        names=("n", "k", "alpha"),
        mueller_lines=(0.325, 0.6328, 1.06, 3.39, 10.6),
    ),
    "black_lwir_paint": dict(
        description="flat black paint for LWIR radiometry (carbon-black in a resin)",
        preset="torrance_sparrow", options={},
        anchors={0.30: (1.60, 0.20, 0.35, 0.035), 0.6328: (1.60, 0.18, 0.35, 0.030),
                 1.06: (1.62, 0.16, 0.35, 0.030), 3.39: (1.65, 0.15, 0.35, 0.035),
                 10.6: (1.80, 0.35, 0.35, 0.040), 14.0: (1.85, 0.45, 0.35, 0.040)},
        names=("n", "k", "alpha", "rho_L"),
        mueller_lines=(10.6,),
    ),
}


def significant(x, digits):
    """Round to ``digits`` significant digits, as an instrument would report."""
    x = np.asarray(x, dtype=np.float64)
    mag = np.floor(np.log10(np.where(x == 0, 1.0, np.abs(x))))
    scale = 10.0 ** (digits - 1 - mag)
    return np.round(x * scale) / scale


def truth_at(spec, wavelength):
    """Ground-truth parameters at ``wavelength`` (µm): linear in log λ between anchors."""
    lam = np.array(sorted(spec["anchors"]))
    table = np.array([spec["anchors"][x] for x in lam])
    x = np.log(np.atleast_1d(np.asarray(wavelength, dtype=np.float64)))
    if x.min() < np.log(lam[0]) - 1e-12 or x.max() > np.log(lam[-1]) + 1e-12:
        raise ValueError(f"wavelength outside the anchors {lam[0]}-{lam[-1]} µm")
    return {name: np.interp(x, np.log(lam), table[:, j]) for j, name in enumerate(spec["names"])}


def geometries(glossy: bool):
    """Goniometer geometries (deg): (θi, θr, φ) — a hemisphere grid plus in-plane specular scans."""
    rows = []
    for ti in (10.0, 30.0, 50.0, 70.0):
        rows.append((ti, 0.0, 0.0))
        for tr in np.arange(10.0, 81.0, 10.0):
            for phi in (0.0, 30.0, 90.0, 150.0, 180.0):
                rows.append((ti, tr, phi))
        step = (1.0, 2.0, 3.0, 4.0, 6.0, 8.0) if glossy else (2.5, 5.0)
        for d in step:
            for tr in (ti - d, ti + d):
                if 0.0 < tr <= 85.0 and tr % 10:
                    rows.append((ti, tr, 0.0))
    return np.array(sorted(set(rows)))


def goniometer_table(name, spec, rng):
    model = pf.model(spec["preset"], **spec["options"])
    glossy = name == "aluminium"
    geo = geometries(glossy)
    frames = []
    for lam in LASER_LINES:
        p = truth_at(spec, lam)
        p = {k: float(v[0]) for k, v in p.items()}
        ti, tr, ph = np.deg2rad(geo.T)
        F = np.asarray(pf.mueller_brdf(model, p, ti, tr, ph, lam))
        f00 = F[:, 0, 0]
        noisy = f00 * np.exp(rng.normal(0.0, F00_REL_NOISE, f00.size)) + rng.normal(0, F00_FLOOR, f00.size)
        noisy = significant(np.abs(noisy), 5)  # a measured BRDF is reported ≥ 0
        frame = pd.DataFrame({
            "wavelength_um": lam, "theta_i_deg": geo[:, 0], "phi_i_deg": 180.0,
            "theta_r_deg": geo[:, 1], "phi_r_deg": geo[:, 2], "phi_deg": geo[:, 2], "f00": noisy,
            "f00_sigma": significant(np.sqrt((F00_REL_NOISE * noisy) ** 2 + F00_FLOOR**2), 3)})
        if lam in spec["mueller_lines"]:
            m = F / f00[:, None, None]
            for i in range(4):
                for j in range(4):
                    if i or j:
                        frame[f"m{i}{j}"] = np.round(m[:, i, j] + rng.normal(0.0, M_NOISE, f00.size), 5)
                        frame[f"m{i}{j}_sigma"] = M_NOISE
        frames.append(frame)
    return pd.concat(frames, ignore_index=True)


def dhr_spectrum(spec, rng):
    model = pf.model(spec["preset"], **spec["options"])
    p = truth_at(spec, DHR_GRID)
    r, err = pf.hemispherical_reflectance(model, p, np.deg2rad(DHR_THETA_DEG), DHR_GRID, rtol=1e-7)
    dhr = np.asarray(r)[..., 0]
    sigma = np.where(DHR_GRID <= 2.5, DHR_NOISE["vnir"], DHR_NOISE["ir"])
    return dhr, dhr + rng.normal(0.0, sigma), sigma


def physical_bound(spec):
    """max over laser lines and θ ∈ [0, 89.5°] of r0 + |r⃗| (must be < 1: DHR ≤ 1, DoLP ≤ 1)."""
    model = pf.model(spec["preset"], **spec["options"])
    theta = np.deg2rad(np.array([0.0, 30.0, 50.0, 65.0, 75.0, 82.0, 86.0, 88.0, 89.5]))
    p = {k: v[:, None] for k, v in truth_at(spec, np.array(LASER_LINES)).items()}
    r, _ = pf.hemispherical_reflectance(model, p, theta[None, :], 0.55, rtol=1e-6)
    r = np.asarray(r)
    return float(np.max(r[..., 0] + np.sqrt(np.sum(r[..., 1:] ** 2, axis=-1))))


def write_material(name, spec, rng):
    folder = HERE / name
    table = goniometer_table(name, spec, rng)
    # the canonical schema has no missing values: polarimetric and scalar-only lines go in two files
    pol = table["wavelength_um"].isin(spec["mueller_lines"])
    parts = {"goniometer_mueller.csv": table[pol], "goniometer_scalar.csv": table[~pol].drop(
        columns=[c for c in table.columns if c[:1] == "m" and c[1:3].isdigit()])}
    written = []
    for fname, part in parts.items():
        if len(part) == 0:
            continue
        part = part.reset_index(drop=True).copy()
        part["source_line"] = np.arange(3, len(part) + 3)
        part["source_file"] = fname
        write_goniometer(part, folder / fname)
        back = load_goniometer(folder / fname)  # validate what was written
        assert len(back) == len(part)
        written.append(fname)
    clean, noisy, sigma = dhr_spectrum(spec, rng)
    worst = physical_bound(spec)
    if np.max(clean) >= 1.0 or worst >= 1.0:
        raise SystemExit(f"{name}: ground truth is unphysical (DHR {np.max(clean):.4f}, "
                         f"r0 + |r| = {worst:.4f} at some θ) — fix the anchors")
    lines = ["# pbrdf_fit sample data: directional-hemispherical reflectance, generated by",
             "# data/make_samples.py from the ground truth in truth.json",
             f"# incidence: {DHR_THETA_DEG:g} deg, specular included",
             "# Wavelength [um], DHR [fraction], uncertainty [fraction]"]
    lines += [f"{w:.4f}, {v:.6f}, {s:.4f}" for w, v, s in zip(DHR_GRID, noisy, sigma)]
    write_text_atomic(folder / "dhr.txt", "\n".join(lines) + "\n")
    truth = {"description": spec["description"], "preset": spec["preset"],
             "options": {k: list(v) if isinstance(v, tuple) else v for k, v in spec["options"].items()},
             "parameters": list(spec["names"]),
             "anchors_um": {f"{k:g}": list(v) for k, v in sorted(spec["anchors"].items())},
             "interpolation": "linear in log(wavelength) between anchors",
             "laser_lines_um": list(LASER_LINES), "mueller_lines_um": list(spec["mueller_lines"]),
             "noise": {"f00_relative": F00_REL_NOISE, "f00_floor_per_sr": F00_FLOOR,
                       "mueller_element": M_NOISE, "dhr_vnir": DHR_NOISE["vnir"],
                       "dhr_ir": DHR_NOISE["ir"]},
             "dhr_theta_deg": DHR_THETA_DEG, "dhr_max_true": float(np.max(clean)),
             "polarized_bound_max_true": worst,
             "files": [*written, "dhr.txt"], "seed": SEED}
    write_text_atomic(folder / "truth.json", json.dumps(truth, indent=2) + "\n")
    return truth


README_HEAD = """# Sample data (generated — do not edit by hand)

Synthetic measurements that the project generates itself from documented ground truth with
`python data/make_samples.py` (seeded; the embedded default of the main job). Each folder holds:

- `goniometer_mueller.csv` — laser lines with full normalized Mueller matrices, and
  `goniometer_scalar.csv` — laser lines with F00 only; both in the canonical schema
  (`pbrdf_fit.io.goniometer`, load with `pf.load_goniometer`). Geometry: θi = 10, 30, 50, 70°,
  θr = 0…80° in 10° steps at φ = 0, 30, 90, 150, 180°, plus in-plane scans around the specular
  direction (1–8° steps for the metal, 2.5/5° for the paints).
- `dhr.txt` — integrating-sphere DHR, {theta:g}° incidence, specular included, 0.30–14 µm
  (three columns: µm, fraction, 1σ; load with `pf.load_dhr_spectrum(path, format="two-column")`).
- `truth.json` — the model, anchors, noise model and seed (machine-readable version of this file).

Noise: F00 × exp(N(0, {f00:g})) + N(0, {floor:g} sr⁻¹), reported to 5 significant digits, with
σ = sqrt(({f00:g}·F00)² + {floor:g}²); normalized elements + N(0, {m:g}); DHR + N(0, {dv:g}) up to
2.5 µm and N(0, {di:g}) beyond. Laser lines: {lines} µm. Parameters between anchors are linear in
log λ. Parameter names are those of the model (`pf.model(preset, **options).parameter_names`).
"""


def write_readme(truths):
    text = README_HEAD.format(theta=DHR_THETA_DEG, f00=F00_REL_NOISE, floor=F00_FLOOR, m=M_NOISE,
                              dv=DHR_NOISE["vnir"], di=DHR_NOISE["ir"],
                              lines=", ".join(f"{x:g}" for x in LASER_LINES))
    for name, t in truths.items():
        opts = ", ".join(f"{k}={tuple(v) if isinstance(v, list) else v!r}" for k, v in t["options"].items())
        text += (f"\n## {name}\n\n{t['description']}. Model: `pf.model({t['preset']!r}"
                 f"{', ' + opts if opts else ''})`; full Mueller at {t['mueller_lines_um']} µm; "
                 f"largest true DHR {t['dhr_max_true']:.4f}.\n\n")
        text += "| λ (µm) | " + " | ".join(t["parameters"]) + " |\n"
        text += "|---" * (len(t["parameters"]) + 1) + "|\n"
        for lam, vals in t["anchors_um"].items():
            text += f"| {lam} | " + " | ".join(f"{v:.4g}" for v in vals) + " |\n"
    write_text_atomic(HERE / "README.md", text)


def main():
    pf.enable_x64()
    rng = np.random.default_rng(SEED)
    truths = {}
    for name, spec in MATERIALS.items():
        truths[name] = write_material(name, spec, rng)
        print(f"{name}: {truths[name]['files']}, max true DHR {truths[name]['dhr_max_true']:.4f}")
    write_readme(truths)


if __name__ == "__main__":
    main()
