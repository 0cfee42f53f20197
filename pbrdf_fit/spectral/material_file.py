"""T0–T3 on an exported material (``pbrdf-fit check NAME.mat``).

The material is rebuilt from what a scene simulator reads — the ``.params`` file named by the
``.mat`` entry (model, approach, reference parameters, gains) — not from the JSON sidecar; when
the sidecar is present the two must agree (a hand-edited file is reported, never trusted silently).
T2 and T3 always run; T1 and the sphere agreement need the sphere spectrum (``dhr``); T0 needs a
constituent in the refractive-index database.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..checks.suitability import SuitabilityReport, t0_index_plausibility, t1_reference_dhr
from ..errors import DataError
from ..io.material_dirsig import read_material
from ..io.refractive_index import refractive_index
from ..models import from_spec
from .interpolation import InterpolatedMaterial
from .recommend import check_material

__all__ = ["load_material", "check_material_file"]


def load_material(path):
    """(InterpolatedMaterial, read_material dict) of ``NAME.mat``."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{str(path)!r}: material file does not exist")
    got = read_material(path)
    p = got["params"]
    model = from_spec(p["MODEL"])
    gain = p["gain"]
    d = {"approach": p.get("APPROACH"), "reference_wavelengths_um": p["reference_wavelengths"],
         "reference_params": p["reference_params"],
         "gain_wavelengths_um": None if gain is None else gain[:, 0],
         "gain": None if gain is None else gain[:, 1],
         "theta_lab_deg": float(p["THETA_LAB_DEG"]) if p.get("THETA_LAB_DEG") not in (None, "None", "none") else None,
         "negative_gain_policy": p.get("NEGATIVE_GAIN_POLICY", "clamp")}
    material = InterpolatedMaterial.from_dict(d, model)
    side = got["sidecar"]
    if side is not None:
        _agree(path, material, side)
    return material, got


def _agree(path, material, side):
    ref = side.get("interpolation", {})
    pairs = [("approach", material.approach, ref.get("approach"))]
    for k, v in material.reference_params.items():
        pairs.append((f"reference parameter {k}", v, ref.get("reference_params", {}).get(k)))
    pairs.append(("gain", material.gain, ref.get("gain")))
    for what, a, b in pairs:
        same = (a == b) if isinstance(a, str) or a is None or b is None else \
            np.shape(a) == np.shape(b) and np.allclose(a, b, rtol=1e-12, atol=0)
        if not same:
            raise DataError(f"{str(path)!r}: the parameter file and the JSON sidecar disagree on "
                            f"{what}; one of them was edited after export")


def check_material_file(path, dhr=None, constituent=None, rtol=1e-6):
    """(SuitabilityReport, sphere agreement or None) of an exported material."""
    material, _ = load_material(path)
    report, agreement = check_material(material, dhr, rtol=rtol)
    tests = list(report.results)
    wl = material.reference_wavelengths
    params = material.reference_params
    if dhr is not None:
        theta_lab = material.theta_lab_deg if material.theta_lab_deg is not None else dhr.theta_i_deg
        sig = np.interp(wl, dhr.wavelength_um, dhr.sigma) if dhr.sigma is not None else np.full(wl.size, 0.01)
        tests.insert(0, t1_reference_dhr(material.model, params, wl, np.asarray(dhr.at(wl)), sig,
                                         theta_lab_deg=theta_lab, rtol=rtol))
    if constituent is not None:
        if "n" not in params:
            raise DataError(f"{str(path)!r}: T0 needs a refractive index; the model has no 'n'")
        N = np.asarray(refractive_index(constituent)(wl))
        tests.insert(0, t0_index_plausibility(params["n"], params.get("k", np.zeros_like(wl)), wl,
                                              N.real, N.imag))
    return SuitabilityReport(tests), agreement
