"""One material of an audit, as it runs on a worker: T0, T2, T3 and, for a failure, its picture.

:func:`audit_item` never raises: a material whose file or values turn out to be bad comes back as
a record with status ``"bad"`` and the reason (a :class:`~pbrdf_fit.errors.PbrdfError`), and an
unexpected error as ``"error"`` with the traceback, so one material cannot stop an audit.

The band. T2 and T3 hold over θ ∈ [0°, 89.9°] (the default grid, 1° steps and 89.5°, 89.9°,
with the worst angle refined between its neighbours) and over the material's whole wavelength
range. For approach I without gains (every table material, most hand-written files) the material
between two references is the linear blend of their first rows r, and that needs no λ grid:
r_0 + |r⃗| is convex along a segment of r (|·| is a norm) and r_0 is linear, so T2's worst lies at
a reference; DoLP = |r_lin| / (1 − r_0) has convex sublevel sets {|r_lin| ≤ c (1 − r_0)}, so it
is quasi-convex and T3's worst lies at a reference too. The checks therefore run at the reference
wavelengths, on the full model with decisions computed to certainty
(:func:`~pbrdf_fit.checks.suitability.run_suitability`); tests/test_audit.py compares that with a
dense λ grid. Approaches II and III (gains on the sphere's λ grid) are checked on that grid
(:func:`~pbrdf_fit.spectral.recommend.check_material`).
"""

from __future__ import annotations

import time
import traceback
from pathlib import Path

import numpy as np

from ..errors import DataError, PbrdfError

__all__ = ["audit_item", "IMAGE_SIZE", "TEMPERATURE_K"]

IMAGE_SIZE = 96          # pixels of the emission-DoLP sphere image of a failure
TEMPERATURE_K = 300.0    # its temperature (DoLP does not depend on it; e0's sign neither)


def _material(item):
    """(InterpolatedMaterial, cross-checks) of an item."""
    from ..models import from_spec
    from ..spectral.interpolation import InterpolatedMaterial

    if item.kind == "mat":
        from ..spectral.material_file import load_material

        material, got = load_material(item.path)
        return material, got["cross_checks"]
    if item.kind == "params":
        from ..spectral.material_file import material_from_params

        return material_from_params(item.path), {"sidecar cross-check": "skipped (a lone .params)"}
    model = from_spec(item.model_spec)
    d = {"approach": "I", "reference_wavelengths_um": item.reference_wavelengths,
         "reference_params": item.reference_params, "theta_lab_deg": None}
    return InterpolatedMaterial.from_dict(d, model), {}


def _suitability(material, item):
    """SuitabilityReport (T0 where asked, T2, T3) and notes."""
    from ..checks.suitability import SuitabilityReport, run_suitability, t0_index_range
    from ..spectral.recommend import check_material

    notes = []
    wl = np.asarray(material.reference_wavelengths, float)
    params = material.reference_params
    t0 = []
    if item.constituent or item.index_literature:
        if "n" not in params:
            notes.append("T0 not run: the model has no refractive index n")
        elif item.constituent:
            from ..checks.suitability import t0_index_plausibility
            from ..io.refractive_index import refractive_index

            N = np.asarray(refractive_index(item.constituent)(wl))
            t0.append(t0_index_plausibility(params["n"], params.get("k", np.zeros_like(wl)), wl,
                                            N.real, N.imag))
        else:
            for p, allowed in item.index_literature.items():
                if p in params:
                    t0.append(t0_index_range(p, params[p], wl, allowed))
    if material.approach == "I" and material.gain is None:
        report = run_suitability(material.model, params, wl, theta_lab_deg=8.0)
        how = "at the reference wavelengths (approach I: the worst lies at one, see pbrdf_fit.audit.check)"
    else:
        report, _ = check_material(material)
        how = f"on the gain grid of approach {material.approach}"
    return SuitabilityReport(t0 + list(report.only("T2", "T3").results)), notes, how


def _image(material, name, wavelength, folder, size):
    from ..scene import render, scene_spec_from_dict
    from ..scene.images import write_png

    spec = scene_spec_from_dict({"name": name, "kind": "sphere", "effects": ["emission"],
                                 "temperature_k": TEMPERATURE_K, "wavelengths_um": [wavelength],
                                 "size": size})
    Path(folder).mkdir(parents=True, exist_ok=True)
    # display accuracy (an 8-bit colour step is 1/255 of DoLP 0…1), redone at the checks'
    # accuracy only where a pixel's DoLP > 1 verdict lies within the table's error
    images = render(material, spec)
    return write_png(images, "emission_dolp.png",
                     Path(folder) / f"{name}_emission_dolp.png")


def _test_row(r):
    return {"name": r.name, "passed": bool(r.passed), "worst_value": r.worst_value,
            "theta_deg": r.worst_theta_deg, "wavelength_um": r.worst_wavelength_um,
            "criterion": r.criterion, "integration_error": r.integration_error}


def audit_item(item, images=None, cache_dir=None, image_size=IMAGE_SIZE) -> dict:
    """Audit one :class:`~.sources.AuditItem`; ``images`` is the folder of failure pictures
    (None: none drawn). Returns the material's record (see the module docstring)."""
    from .._jax import enable_compile_cache, enable_x64

    enable_x64()
    enable_compile_cache(cache_dir)
    t = time.perf_counter()
    rec = {"name": item.name, "source": item.source, "kind": item.kind}
    try:
        material, cross = _material(item)
        report, notes, how = _suitability(material, item)
        ref = np.asarray(material.reference_wavelengths, float)
        rec.update(model=material.model.spec, approach=material.approach,
                   wavelength_range_um=[float(ref[0]), float(ref[-1])],
                   tests={r.code: _test_row(r) for r in report.results},
                   failed=[r.code for r in report.results if not r.passed],
                   status="pass" if report.passed else "fail", checked=how,
                   cross_checks=cross, notes=notes)
        bad = [r for r in report.only("T3", "T2").results if not r.passed]
        if bad and images is not None:
            try:
                rec["image"] = str(_image(material, item.name, bad[0].worst_wavelength_um,
                                          images, image_size))
            except PbrdfError as e:            # the verdict stands without its picture
                rec["notes"].append(f"no image: {e}")
    except (PbrdfError, OSError) as e:
        rec.update(status="bad", reason=" ".join(str(e).split()))
        if isinstance(e, OSError) and not isinstance(e, DataError):
            rec["reason"] = f"{type(e).__name__}: {rec['reason']}"
    except Exception as e:  # noqa: BLE001 - one material must not stop the audit
        rec.update(status="error", reason=f"{type(e).__name__}: {e}",
                   traceback=traceback.format_exc(limit=8))
    rec["seconds"] = time.perf_counter() - t
    from .._json import jsonable

    return jsonable(rec)
