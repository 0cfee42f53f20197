"""A small interpolated material with closed-form terms only (fast) for export tests."""

import numpy as np

import pbrdf_fit as pf
from pbrdf_fit.spectral import check_material, interpolate

SPEC = {"preset": "priest_germer", "options": {"specular": False, "bulk": ["lambertian", "polarized_bulk"]}}
REF = np.array([0.45, 0.6328, 1.06])
PARAMS = {"n": np.array([1.55, 1.52, 1.5]), "rho_L": np.array([0.2, 0.3, 0.25]),
          "rho_B": np.array([0.5, 0.55, 0.5])}


def spectrum(folder):
    lam = np.linspace(0.45, 1.06, 31)
    p = folder / "case_dhr.txt"
    p.write_text("# Wavelength [um], DHR [fraction], uncertainty\n" +
                 "".join(f"{w:.4f}, {0.55 + 0.1 * np.sin(4 * w):.6f}, 0.003\n" for w in lam))
    return pf.load_dhr_spectrum(p, format="two-column", theta_i_deg=8.0, specular_included=True)


def build(folder, approach="II"):
    model = pf.model(SPEC["preset"], specular=False, bulk=tuple(SPEC["options"]["bulk"]))
    sd = spectrum(folder)
    mat = interpolate(model, REF, PARAMS, approach, dhr=sd)
    report, _ = check_material(mat, sd, theta_deg=np.arange(0, 90, 5.0))
    return mat, report, SPEC
