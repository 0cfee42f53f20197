"""Write a render to a folder: PNGs for people, ``.npy`` arrays and ``scene.json`` for programs.

Every file is written atomically (a temporary file in the same folder, then ``os.replace``; see
:mod:`pbrdf_fit._io_util`). PNGs (own zlib encoder, :mod:`.png`):

``virtual_dhr.png``    grey = DHR/2 (DHR 1 — the ground — is mid-grey, darker below, brighter
                       above; paper Fig. 6), pixels above 1 at any wavelength in magenta; the
                       worst case (max) over the scene's wavelengths
``emission_dolp.png``  emission DoLP (max over λ) in the viridis colour map on [0, 1] (a DoLP of
                       0.2 is a clear blue, not near-black as on a grey ramp), DoLP > 1 in red,
                       e0 ≤ 0 in white
``dolp.png``           DoLP of the rendered Stokes image (max over λ), viridis on [0, 1], DoLP > 1
                       in red
``aop.png``            angle of polarization of the band-mean Stokes image, the cyclic
                       ``twilight`` map on [−90°, 90°] (−90° and 90° the same colour); grey
                       where the light is unpolarized (DoLP < 1e-6) or off the object
``s0.png``             band-mean S0 scaled by its largest value

The DoLP and AoP images end in a scale bar: a white gap of 2 rows, then 6 rows of the colour map
from its lower end (left: DoLP 0, AoP −90°) to its upper end (right: DoLP 1, AoP 90°).
``srgb.png``           display sRGB when the scene has visible wavelengths (:func:`.colour.to_srgb`)
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from .._io_util import atomic_path, write_text_atomic
from .._json import jsonable
from ..errors import ModelError
from .png import encode_png, to_uint8

__all__ = ["write_bytes_atomic", "write_npy_atomic", "write_scene", "MARK_COLOURS", "with_scale_bar",
           "dolp_lut", "DOLP_COLOUR_MAP", "AOP_COLOUR_MAP"]

MARK_COLOURS = {"above_one": (255, 0, 255), "dolp_above_one": (255, 0, 0),
                "emission_nonpositive": (255, 255, 255)}
#: the colour map of the DoLP images (on a fixed [0, 1] scale, comparable between materials)
DOLP_COLOUR_MAP = "viridis"
#: the cyclic colour map of the AoP image, on [−90°, 90°]
AOP_COLOUR_MAP = "twilight"
#: rows of the scale bar under a colour-mapped image, and of the white gap above it
SCALE_ROWS, SCALE_GAP = 6, 2


def write_bytes_atomic(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_npy_atomic(path, array) -> None:
    """``np.save`` ``array`` to ``path`` atomically (no pickles)."""
    buf = io.BytesIO()
    np.save(buf, np.asarray(array), allow_pickle=False)
    write_bytes_atomic(path, buf.getvalue())


def _marked_grey(values, marks):
    """uint8 RGB of grey ``values`` in [0, 1] with boolean ``marks`` {name: mask} coloured."""
    g = to_uint8(values)
    rgb = np.repeat(g[..., None], 3, axis=-1)
    for name, mask in marks.items():
        if mask is not None:
            rgb[mask] = MARK_COLOURS[name]
    return rgb


def dolp_lut(name=DOLP_COLOUR_MAP):
    """(256, 3) uint8: a colour map (default the DoLP one), entry k for the value k/255."""
    from matplotlib import colormaps

    return np.round(colormaps[name](np.linspace(0.0, 1.0, 256))[:, :3] * 255).astype(np.uint8)


def with_scale_bar(rgb, lut):
    """``rgb`` (H, W, 3) with the scale bar of ``lut`` below it (see the module docstring)."""
    w = rgb.shape[1]
    grad = lut[np.round(np.linspace(0, 255, w)).astype(int)]
    return np.concatenate([rgb, np.full((SCALE_GAP, w, 3), 255, np.uint8),
                           np.repeat(grad[None], SCALE_ROWS, axis=0)], axis=0)


def _aop_rgb(images):
    """The AoP PNG's pixels (before its scale bar), or None for an s0 render."""
    st = np.asarray(images.stokes)
    if st.shape[1] < 3:
        return None
    s0, s1, s2 = (st[:, i].mean(axis=0) for i in range(3))
    lin = np.hypot(s1, s2)
    ok = images.sphere_mask & (lin > 1e-6 * np.maximum(s0, 1e-300))
    aop = 0.5 * np.arctan2(s2, s1)                                     # (−π/2, π/2]
    rgb = dolp_lut(AOP_COLOUR_MAP)[to_uint8((aop + 0.5 * np.pi) / np.pi)]
    rgb[~ok] = 128
    return rgb


def _marked_colour(values, marks):
    """uint8 RGB of ``values`` in [0, 1] through :func:`dolp_lut`, ``marks`` coloured."""
    rgb = dolp_lut()[to_uint8(values)]
    for name, mask in marks.items():
        if mask is not None:
            rgb[mask] = MARK_COLOURS[name]
    return rgb


def _pngs(images):
    out = {}
    if images.virtual_dhr is not None:
        out["virtual_dhr.png"] = _marked_grey(images.virtual_dhr.max(axis=0) / 2.0,
                                              {"above_one": images.above_one.any(axis=0)})
    lut = dolp_lut()
    if images.emission_dolp is not None:
        out["emission_dolp.png"] = with_scale_bar(_marked_colour(
            images.emission_dolp.max(axis=0),
            {"dolp_above_one": images.dolp_above_one.any(axis=0),
             "emission_nonpositive": images.emission_nonpositive.any(axis=0)}), lut)
    if images.dolp is not None:
        out["dolp.png"] = with_scale_bar(_marked_colour(
            images.dolp.max(axis=0), {"dolp_above_one": (images.dolp > 1.0 + 1e-9).any(axis=0)}), lut)
        aop = _aop_rgb(images)
        if aop is not None:
            out["aop.png"] = with_scale_bar(aop, dolp_lut(AOP_COLOUR_MAP))
    s0 = images.s0.mean(axis=0)
    top = float(s0.max())
    out["s0.png"] = to_uint8(s0 / top if top > 0 else s0)
    lam_nm = images.wavelengths_um * 1000.0
    if np.any((lam_nm >= 360.0) & (lam_nm <= 780.0)):
        from .colour import to_srgb

        rgb, frac = to_srgb(images)
        out["srgb.png"] = to_uint8(rgb)
        out["_clipped_fraction"] = frac
    return out


def write_png(images, name, path):
    """Write one of the PNGs :func:`write_scene` writes (e.g. ``"emission_dolp.png"``) to
    ``path``, atomically, and nothing else."""
    pngs = _pngs(images)
    if name not in pngs or name.startswith("_"):
        raise ModelError(f"no image {name!r} for this scene; it has "
                         f"{sorted(k for k in pngs if not k.startswith('_'))}")
    write_bytes_atomic(Path(path), encode_png(pngs[name]))
    return Path(path)


def _self_image_summary(images):
    """What scene.json says about the sphere's image in the mirror (:mod:`.selfimage`)."""
    rec = getattr(images, "self_image", None)
    if rec is None:
        from .spec import KINDS

        why = ("effect 'sky' not requested" if KINDS[images.spec.kind].mirror
               else f"kind {images.spec.kind!r} has no mirror")
        return {"included": False, "reason": why}
    keys = ("included", "polarization", "cone_rule_pixel", "cone_rule_field", "field_grid",
            "iteration_tol", "iterations", "remaining_change", "converged", "samples_with_image",
            "scaled_pixels", "scaled_field_nodes",
            "first_order_max", "max_abs", "cone_quadrature_error", "field_error",
            "field_error_estimate", "brdf_evaluations", "seconds")
    return {k: rec[k] for k in keys}


def write_scene(images, folder) -> dict:
    """Write PNGs, ``.npy`` arrays and ``scene.json`` of ``images`` into ``folder``.

    Returns
    -------
    dict
        File name (e.g. ``"virtual_dhr.png"``, ``"stokes.npy"``) → :class:`pathlib.Path`.
    """
    if not hasattr(images, "stokes") or not hasattr(images, "region"):
        raise ModelError(f"write_scene needs SceneImages from render(), got {type(images).__name__}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    pngs = _pngs(images)
    clipped = pngs.pop("_clipped_fraction", None)
    for name, pixels in pngs.items():
        write_bytes_atomic(folder / name, encode_png(pixels))
        paths[name] = folder / name
    arrays = {"stokes": images.stokes, "region": images.region, "theta_v_deg": images.theta_v_deg,
              "wavelengths_um": images.wavelengths_um}
    for name in ("dolp", "aop", "virtual_dhr", "above_one", "emission_dolp", "dolp_above_one",
                 "emission_nonpositive"):
        if getattr(images, name) is not None:
            arrays[name] = getattr(images, name)
    for name, a in arrays.items():
        write_npy_atomic(folder / f"{name}.npy", a)
        paths[f"{name}.npy"] = folder / f"{name}.npy"
    sphere = images.sphere_mask
    summary = {"sphere_pixels": int(sphere.sum()), "srgb_clipped_fraction": clipped,
               "dolp_colour_map": f"{DOLP_COLOUR_MAP} on [0, 1]",
               "aop_colour_map": f"{AOP_COLOUR_MAP} on [-90, 90] deg",
               "scale_bar_rows": SCALE_GAP + SCALE_ROWS}
    if images.virtual_dhr is not None:
        summary["virtual_dhr_max_on_sphere"] = float(images.virtual_dhr[:, sphere].max(initial=0))
        summary["above_one_pixels"] = int(images.above_one.any(axis=0).sum())
    if images.emission_dolp is not None:
        summary["dolp_above_one_pixels"] = int(images.dolp_above_one.any(axis=0).sum())
        summary["emission_nonpositive_pixels"] = int(images.emission_nonpositive.any(axis=0).sum())
    summary["self_image"] = _self_image_summary(images)
    spec = images.spec
    caption = (f"{spec.name}: {spec.kind}, effects {list(spec.effects)}, {spec.polarization}, "
               f"view zenith {spec.view_zenith_deg:g}°, material {images.material}")
    meta = {"spec": spec.to_dict(), "material": images.material, "counts": images.counts,
            "table_error": images.table_error, "accuracy": images.accuracy, "timings": images.timings,
            "summary": summary,
            "files": sorted(paths) + ["scene.json"], "caption": caption,
            # the layout the HTML report reads (pbrdf_fit.report.inputs): kind → PNG path
            "png": {Path(n).stem: str(p.resolve()) for n, p in paths.items() if n.endswith(".png")},
            "meta": {**summary, **images.counts}}
    write_text_atomic(folder / "scene.json", json.dumps(jsonable(meta), indent=2) + "\n")
    paths["scene.json"] = folder / "scene.json"
    return paths
