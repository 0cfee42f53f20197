"""T0–T3 on an exported material (``pbrdf-fit check NAME.mat``).

The material is rebuilt from what a scene simulator reads — the ``.params`` file named by the
``.mat`` entry (model, approach, reference parameters, gains) — not from the JSON sidecar; when
the sidecar is present the two must agree (a hand-edited file is reported, never trusted silently).
T2 and T3 always run; T1 and the sphere agreement need the sphere spectrum (``dhr``); T0 needs a
constituent in the refractive-index database.

Cross-checks, each reported as run or skipped (:func:`check_material_file` with
``cross_checks=True``; ``pbrdf-fit check`` prints them with the verdict):

``checksums``
    the SHA-256 of ``NAME.mat``, ``.params`` and ``.ems`` against the sidecar's ``files`` (an
    edited, truncated or replaced file is a :class:`~pbrdf_fit.errors.DataError` naming it);
``sidecar cross-check``
    approach, reference wavelengths and parameters, θ_lab, the model and the gain curve of the
    ``.params`` against the sidecar;
``emissivity file``
    the ``.ems`` weights and normal emissivity against those the ``.params`` material gives
    (independent of the sidecar, so a deleted sidecar does not hide an edited ``.ems``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..checks.suitability import SuitabilityReport, t0_index_plausibility, t1_reference_dhr
from ..errors import DataError, PbrdfError
from ..io._text import quote
from ..io.material_dirsig import CHECKSUMMED, ems_weights, file_sha256, read_material
from ..io.refractive_index import refractive_index
from ..models import from_spec
from .interpolation import InterpolatedMaterial
from .recommend import check_material

__all__ = ["load_material", "material_from_params", "check_material_file"]


#: the .ems text carries 6 decimals: half a unit in the last place, plus rounding of λ
EMS_ATOL = 2e-6


def load_material(path):
    """(InterpolatedMaterial, read_material dict with ``cross_checks``) of ``NAME.mat``."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{str(path)!r}: material file does not exist")
    got = read_material(path)
    side = got["sidecar"]
    checks = {"checksums": _checksums(path, got, side)}
    material = _from_params(path, got["params"])
    if side is not None:
        _agree(path, material, side, got["params"]["MODEL"])
        checks["sidecar cross-check"] = "ok"
    else:
        checks["sidecar cross-check"] = "skipped (no sidecar)"
    checks["emissivity file"] = _ems_agrees(path, material, got["ems"])
    got["cross_checks"] = checks
    return material, got


def material_from_params(path):
    """The InterpolatedMaterial of a ``.params`` file alone (hand-written, no ``.mat``)."""
    from ..io.material_dirsig import read_params

    path = Path(path)
    return _from_params(path, read_params(path))


def _from_params(path, p):
    try:
        model = from_spec(p["MODEL"])
    except (TypeError, ValueError, PbrdfError) as e:     # TypeError: unknown options of a preset
        raise DataError(f"{str(path)!r}: MODEL = {quote(p['MODEL'])}: {e}") from e
    gain = p["gain"]
    theta = p.get("THETA_LAB_DEG")
    try:
        theta = float(theta) if theta not in (None, "None", "none") else None
    except ValueError as e:
        raise DataError(f"{str(path)!r}: THETA_LAB_DEG = {quote(theta)} in the parameter file is "
                        "not a number or 'none'") from e
    if theta is not None and not 0.0 <= theta < 90.0:
        raise DataError(f"{str(path)!r}: THETA_LAB_DEG = {theta!r} in the parameter file; allowed "
                        "an angle in [0, 90) degrees or 'none'")
    names = set(model.parameter_names)
    given = set(p["reference_params"])
    if given != names:
        raise DataError(f"{str(path)!r}: the reference table has the columns {sorted(given)}, "
                        f"the model {quote(p['MODEL'])} the parameters {sorted(names)}")
    wl = np.asarray(p["reference_wavelengths"], float)
    if np.any(wl <= 0) or np.any(np.diff(wl) <= 0):
        raise DataError(f"{str(path)!r}: the reference wavelengths {wl.tolist()} must be > 0 µm "
                        "and strictly increasing")
    for k in model.parameter_names:
        try:
            model.parameters[k].check(p["reference_params"][k], where=str(path))
        except PbrdfError as e:
            raise DataError(str(e)) from e
    d = {"approach": p.get("APPROACH"), "reference_wavelengths_um": p["reference_wavelengths"],
         "reference_params": p["reference_params"],
         "gain_wavelengths_um": None if gain is None else gain[:, 0],
         "gain": None if gain is None else gain[:, 1],
         "theta_lab_deg": theta,
         "negative_gain_policy": p.get("NEGATIVE_GAIN_POLICY", "clamp")}
    try:
        return InterpolatedMaterial.from_dict(d, model)
    except PbrdfError as e:
        raise DataError(f"{str(path)!r}: {e}") from e


def _checksums(path, got, side):
    """'ok (...)' or 'skipped (why)'; a DataError naming a file that differs from the sidecar."""
    if side is None:
        return "skipped (no sidecar)"
    files = side.get("files")
    if not isinstance(files, dict):
        return "skipped (the sidecar predates checksums)"
    name = path.stem
    actual = {f"{name}.mat": path, f"{name}.params": got["files"]["params"],
              f"{name}.ems": got["files"]["ems"]}
    for suffix in CHECKSUMMED:
        key = f"{name}{suffix}"
        want = (files.get(key) or {}).get("sha256") if isinstance(files.get(key), dict) else None
        if want is None:
            raise DataError(f"{str(path)!r}: the sidecar {path.stem}.json has no checksum of {key}; "
                            "the sidecar was edited or belongs to another material")
        if not actual[key].is_file():
            raise DataError(f"{str(path)!r}: {key} is missing")
        if file_sha256(actual[key]) != want:
            raise DataError(f"{str(path)!r}: {key} was changed after export (its SHA-256 differs "
                            f"from the one in {path.stem}.json); re-export the material or restore "
                            "the file")
    return "ok (" + ", ".join(f"{name}{s}" for s in CHECKSUMMED) + ")"


def _agree(path, material, side, model_spec):
    ref = side.get("interpolation", {})
    if not isinstance(ref, dict):
        ref = {}
    pairs = [("approach", material.approach, ref.get("approach")),
             ("model", _canon(model_spec), _canon(side.get("model"))),
             ("the lab incidence angle", material.theta_lab_deg, ref.get("theta_lab_deg")),
             ("reference wavelengths", material.reference_wavelengths,
              ref.get("reference_wavelengths_um"))]
    ref_params = ref.get("reference_params", {}) if isinstance(ref.get("reference_params"), dict) else {}
    for k, v in material.reference_params.items():
        pairs.append((f"reference parameter {k}", v, ref_params.get(k)))
    pairs.append(("gain", material.gain, ref.get("gain")))
    pairs.append(("gain wavelengths", material.gain_wavelengths, ref.get("gain_wavelengths_um")))
    for what, a, b in pairs:
        if isinstance(a, (str, dict)) or a is None or b is None:
            same = a == b
        elif isinstance(a, float):
            same = isinstance(b, (int, float)) and math.isclose(a, b, rel_tol=1e-12)
        else:
            try:
                same = np.shape(a) == np.shape(b) and np.allclose(np.asarray(a, float),
                                                                  np.asarray(b, float),
                                                                  rtol=1e-12, atol=0)
            except (TypeError, ValueError):
                same = False
        if not same:
            raise DataError(f"{str(path)!r}: the parameter file and the JSON sidecar disagree on "
                            f"{what}; one of them was edited after export")


def _canon(spec):
    import json

    try:
        return json.loads(json.dumps(spec, sort_keys=True))
    except (TypeError, ValueError):
        return repr(spec)


def _ems_agrees(path, material, ems):
    """The .ems against the emissivity the .params material gives (weights and normal curve)."""
    from ..io.material_dirsig import EMS_THETA

    curves = ems["curves"]
    if len(curves) != 1 or curves[0].ndim != 2 or curves[0].shape[0] < 1:
        raise DataError(f"{str(path)!r}: the emissivity file should hold one curve (the normal "
                        f"emissivity), found {len(curves)}")
    wl, e0_file = curves[0][:, 0], curves[0][:, 1]
    e, _ = material.emissivity(EMS_THETA, wl)
    weights, _ = ems_weights(e[..., 0])
    for what, a, b in (("angular weights", ems["weights"], weights),
                       ("normal emissivity", e0_file, e[0, :, 0])):
        bad = np.abs(np.asarray(a) - np.asarray(b)) > EMS_ATOL
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise DataError(f"{str(path)!r}: the emissivity file's {what} differ from the material "
                            f"of the parameter file (entry {i}: {float(a[i]):.6g} in the file, "
                            f"{float(b[i]):.6g} expected); the .ems was edited or belongs to "
                            "another material")
    return "ok"


def check_material_file(path, dhr=None, constituent=None, rtol=1e-6, cross_checks=False):
    """(SuitabilityReport, sphere agreement or None) of an exported material; with
    ``cross_checks`` a third item: ``{cross-check: "ok ..." or "skipped (why)"}``."""
    material, got = load_material(path)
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
    if cross_checks:
        return SuitabilityReport(tests), agreement, got["cross_checks"]
    return SuitabilityReport(tests), agreement
