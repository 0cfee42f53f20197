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
``s0.png``             band-mean S0 scaled by its largest value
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

__all__ = ["write_bytes_atomic", "write_npy_atomic", "write_scene", "MARK_COLOURS"]

MARK_COLOURS = {"above_one": (255, 0, 255), "dolp_above_one": (255, 0, 0),
                "emission_nonpositive": (255, 255, 255)}
#: the colour map of the DoLP images (on a fixed [0, 1] scale, comparable between materials)
DOLP_COLOUR_MAP = "viridis"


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


def dolp_lut():
    """(256, 3) uint8: the DoLP colour map, entry k for DoLP = k/255."""
    from matplotlib import colormaps

    return np.round(colormaps[DOLP_COLOUR_MAP](np.linspace(0.0, 1.0, 256))[:, :3] * 255).astype(np.uint8)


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
    if images.emission_dolp is not None:
        out["emission_dolp.png"] = _marked_colour(
            images.emission_dolp.max(axis=0),
            {"dolp_above_one": images.dolp_above_one.any(axis=0),
             "emission_nonpositive": images.emission_nonpositive.any(axis=0)})
    if images.dolp is not None:
        out["dolp.png"] = _marked_colour(images.dolp.max(axis=0),
                                       {"dolp_above_one": (images.dolp > 1.0 + 1e-9).any(axis=0)})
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
               "dolp_colour_map": f"{DOLP_COLOUR_MAP} on [0, 1]"}
    if images.virtual_dhr is not None:
        summary["virtual_dhr_max_on_sphere"] = float(images.virtual_dhr[:, sphere].max(initial=0))
        summary["above_one_pixels"] = int(images.above_one.any(axis=0).sum())
    if images.emission_dolp is not None:
        summary["dolp_above_one_pixels"] = int(images.dolp_above_one.any(axis=0).sum())
        summary["emission_nonpositive_pixels"] = int(images.emission_nonpositive.any(axis=0).sum())
    spec = images.spec
    caption = (f"{spec.name}: {spec.kind}, effects {list(spec.effects)}, {spec.polarization}, "
               f"view zenith {spec.view_zenith_deg:g}°, material {images.material}")
    meta = {"spec": spec.to_dict(), "material": images.material, "counts": images.counts,
            "table_error": images.table_error, "timings": images.timings, "summary": summary,
            "files": sorted(paths) + ["scene.json"], "caption": caption,
            # the layout the HTML report reads (pbrdf_fit.report.inputs): kind → PNG path
            "png": {Path(n).stem: str(p.resolve()) for n, p in paths.items() if n.endswith(".png")},
            "meta": {**summary, **images.counts}}
    write_text_atomic(folder / "scene.json", json.dumps(jsonable(meta), indent=2) + "\n")
    paths["scene.json"] = folder / "scene.json"
    return paths
