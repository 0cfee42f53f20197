"""What a check scene asks for: :class:`SceneSpec`, validated from a mapping or a YAML file.

A scene declares its geometry (``kind``), the effects it needs and whether polarization is wanted;
the renderer (:mod:`pbrdf_fit.scene.render`) computes exactly those (DESIGN §8). Keys::

    name: virtual_dhr_white_paint     # str, required
    kind: mirror_sphere               # or sphere (default mirror_sphere), see KINDS
    effects: [sky]                    # subset of EFFECTS: sky, emission, sun (default [sky])
    polarization: stokes              # stokes (S0..S3) or s0 (default stokes)
    wavelengths_um: [0.55]            # strictly increasing µm, or instead:
    band: {start_um: 0.40, stop_um: 0.70, step_um: 0.01}
    size: 128                         # image pixels (square), int in [16, 4096]
    view_zenith_deg: 60               # camera zenith, [0, 90) (default 60: the mirror is visible)
    temperature_k: 300                # required with (and only with) effect emission
    sun_zenith_deg: 30                # required with (and only with) effect sun, [0, 90)
    sun_azimuth_deg: 0                # required with effect sun; 0 = the camera's azimuth

Every error is a :class:`~pbrdf_fit.errors.ConfigError` naming the key path, the bad value and
what is allowed, e.g. ``scene.effects: unknown effect 'glint'; allowed ['emission', 'sky', 'sun']``.
Nothing is fixed silently: unknown keys, options given for an effect that is not requested, and
a band whose step does not divide it are all errors.
"""

from __future__ import annotations

import difflib
import itertools
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import yaml

from .._io_util import unsafe_name_reason
from ..errors import ConfigError
from ..io._text import quote
from ..registry import Registry

__all__ = ["SceneSpec", "Kind", "KINDS", "EFFECT_NAMES", "POLARIZATIONS", "scene_spec_from_dict",
           "load_scene_spec"]


@dataclass(frozen=True)
class Kind:
    """A scene geometry: whether the unit sphere rests on a perfect mirror ground plane."""

    name: str
    mirror: bool
    doc: str


KINDS: Registry[Kind] = Registry("scene kind")
KINDS.register("mirror_sphere", Kind(
    "mirror_sphere", True,
    "unit sphere resting on a perfect mirror ground plane (z = 0) under a uniform unpolarized sky "
    "of radiance 1 (paper Fig. 5: every point sees a uniform hemisphere)"))
KINDS.register("sphere", Kind(
    "sphere", False,
    "unit sphere alone; camera rays that miss it see the sky (radiance 1 with effect 'sky', "
    "black otherwise)"))

#: effect names a scene may request (their implementations: :data:`pbrdf_fit.scene.effects.EFFECTS`)
EFFECT_NAMES = ("emission", "sky", "sun")
POLARIZATIONS = ("s0", "stokes")
MIN_SIZE, MAX_SIZE = 16, 4096

_KEYS = ("name", "kind", "effects", "polarization", "wavelengths_um", "band", "size",
         "view_zenith_deg", "temperature_k", "sun_zenith_deg", "sun_azimuth_deg")
_BAND_KEYS = ("start_um", "stop_um", "step_um")


@dataclass(frozen=True)
class SceneSpec:
    """A validated check scene (build it with :func:`scene_spec_from_dict`).

    Attributes
    ----------
    name : str
    kind : str
        A name in :data:`KINDS`.
    effects : tuple of str
        Sorted subset of :data:`EFFECT_NAMES`.
    polarization : str
        ``"stokes"`` (S0..S3) or ``"s0"`` (radiance only: no Stokes rotation, no Mueller algebra).
    wavelengths_um : tuple of float
        Strictly increasing, µm.
    size : int
        Image width = height in pixels.
    view_zenith_deg : float
        Camera zenith angle (orthographic camera at azimuth 0), degrees in [0, 90).
    temperature_k : float or None
        Sphere temperature (K) for effect ``emission``.
    sun_zenith_deg, sun_azimuth_deg : float or None
        Direction *towards* the sun for effect ``sun`` (azimuth 0 = the camera's azimuth).
    """

    name: str
    wavelengths_um: tuple[float, ...]
    kind: str = "mirror_sphere"
    effects: tuple[str, ...] = ("sky",)
    polarization: str = "stokes"
    size: int = 128
    view_zenith_deg: float = 60.0
    temperature_k: float | None = None
    sun_zenith_deg: float | None = None
    sun_azimuth_deg: float | None = None

    @property
    def wavelengths(self) -> np.ndarray:
        """Wavelengths as a float64 array (µm)."""
        return np.asarray(self.wavelengths_um, dtype=np.float64)

    @property
    def stokes(self) -> bool:
        """True when the full Stokes vector is rendered."""
        return self.polarization == "stokes"

    def to_dict(self) -> dict:
        """Plain mapping that :func:`scene_spec_from_dict` turns back into this spec."""
        d = asdict(self)
        d["effects"] = list(self.effects)
        d["wavelengths_um"] = list(self.wavelengths_um)
        return {k: v for k, v in d.items() if v is not None}


def _fail(where, key, msg):
    raise ConfigError(f"{where}.{key}: {msg}")


def _number(where, key, value, lower=-math.inf, upper=math.inf, upper_open=False,
            lower_open=False, unit=""):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        _fail(where, key, f"{quote(value)} is not a number; allowed a real number"
                          f"{' in ' + unit if unit else ''}")
    v = float(value)
    lo_bad = v <= lower if lower_open else v < lower
    hi_bad = v >= upper if upper_open else v > upper
    if not math.isfinite(v) or lo_bad or hi_bad:
        lo = "(" if lower_open else "["
        hi = ")" if upper_open else "]"
        _fail(where, key, f"{quote(value)} is outside the allowed range {lo}{lower:g}, {upper:g}{hi}"
                          f"{' ' + unit if unit else ''}")
    return v


def _choice(where, key, value, allowed, what):
    if not isinstance(value, str) or value not in allowed:
        _fail(where, key, f"unknown {what} {quote(value)}; allowed {sorted(allowed)}")
    return value


def _wavelengths(where, d):
    has_list, has_band = "wavelengths_um" in d, "band" in d
    if has_list == has_band:
        raise ConfigError(f"{where}: give exactly one of 'wavelengths_um' (a list, µm) or 'band' "
                          f"({{start_um, stop_um, step_um}}); got "
                          f"{'both' if has_list else 'neither'}")
    if has_list:
        raw = d["wavelengths_um"]
        if not isinstance(raw, (list, tuple)) or not raw:
            _fail(where, "wavelengths_um", f"{quote(raw)} is not a non-empty list; allowed a list of "
                                           "wavelengths in µm, e.g. [0.55]")
        lam = [_number(where, f"wavelengths_um[{i}]", v, 0.0, lower_open=True, unit="µm")
               for i, v in enumerate(raw)]
    else:
        band = d["band"]
        bw = f"{where}.band"
        if not isinstance(band, dict):
            _fail(where, "band", f"{quote(band)} is not a mapping; allowed {{start_um, stop_um, step_um}}")
        _unknown(bw, band, _BAND_KEYS)
        missing = [k for k in _BAND_KEYS if k not in band]
        if missing:
            raise ConfigError(f"{bw}: missing {missing}; a band needs {list(_BAND_KEYS)}")
        start = _number(bw, "start_um", band["start_um"], 0.0, lower_open=True, unit="µm")
        stop = _number(bw, "stop_um", band["stop_um"], start, lower_open=True, unit="µm")
        step = _number(bw, "step_um", band["step_um"], 0.0, lower_open=True, unit="µm")
        n = (stop - start) / step
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            _fail(bw, "step_um", f"{band['step_um']!r} does not divide [{start:g}, {stop:g}] µm "
                                 f"into whole steps ({n:.6g}); allowed a step that does")
        lam = list(start + step * np.arange(round(n) + 1))
    if any(b <= a for a, b in itertools.pairwise(lam)):
        _fail(where, "wavelengths_um", f"{quote(lam)} is not strictly increasing; allowed strictly "
                                       "increasing wavelengths")
    return tuple(float(v) for v in lam)


def _unknown(where, d, allowed):
    for key in d:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), list(allowed), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(f"{where}: unknown key {quote(key)}{hint}; allowed {list(allowed)}")


def scene_spec_from_dict(d, where: str = "scene") -> SceneSpec:
    """Validate a mapping (as read from YAML) and return a :class:`SceneSpec`.

    Parameters
    ----------
    d : mapping
        Keys as in the module docstring.
    where : str
        Key path prefix used in error messages (``"scene"``; a run file would pass
        ``"scenes[0]"``).

    Raises
    ------
    ConfigError
        Naming the key path, the bad value and what is allowed.
    """
    if not isinstance(d, dict):
        raise ConfigError(f"{where}: {quote(d)} is not a mapping; a scene is a mapping with keys "
                          f"{list(_KEYS)}")
    _unknown(where, d, _KEYS)
    if "name" not in d:
        raise ConfigError(f"{where}: required key 'name' is missing")
    name = d["name"]
    if not isinstance(name, str) or not name.strip():
        _fail(where, "name", f"{quote(name)} is not a non-empty string")
    why = unsafe_name_reason(name)
    if why:      # the name becomes the folder scenes/NAME: nothing may land outside the output
        _fail(where, "name", f"{quote(name)} {why}")
    kind = _choice(where, "kind", d.get("kind", "mirror_sphere"), list(KINDS), "scene kind")
    raw_effects = d.get("effects", ["sky"])
    if not isinstance(raw_effects, (list, tuple)) or not raw_effects:
        _fail(where, "effects", f"{quote(raw_effects)} is not a non-empty list; allowed a subset of "
                                f"{list(EFFECT_NAMES)}")
    effects = []
    for e in raw_effects:
        _choice(where, "effects", e, EFFECT_NAMES, "effect")
        if e in effects:
            _fail(where, "effects", f"effect {e!r} is listed twice")
        effects.append(e)
    pol = _choice(where, "polarization", d.get("polarization", "stokes"), POLARIZATIONS,
                  "polarization")
    size = d.get("size", 128)
    if isinstance(size, bool) or not isinstance(size, int) or not MIN_SIZE <= size <= MAX_SIZE:
        _fail(where, "size", f"{quote(size)} is not allowed; allowed an integer in "
                             f"[{MIN_SIZE}, {MAX_SIZE}] (pixels)")
    view = _number(where, "view_zenith_deg", d.get("view_zenith_deg", 60.0), 0.0, 90.0,
                   upper_open=True, unit="degrees")
    extra = {}
    for key, effect, lo, hi, hi_open in (("temperature_k", "emission", 0.0, math.inf, False),
                                         ("sun_zenith_deg", "sun", 0.0, 90.0, True),
                                         ("sun_azimuth_deg", "sun", -360.0, 360.0, False)):
        if effect in effects:
            if key not in d:
                raise ConfigError(f"{where}.{key}: required with effect {effect!r} but missing")
            extra[key] = _number(where, key, d[key], lo, hi, upper_open=hi_open,
                                 lower_open=(key == "temperature_k"))
        elif key in d:
            _fail(where, key, f"{quote(d[key])} given but effect {effect!r} is not in effects "
                              f"{effects}; allowed only with {effect!r}: add it to effects or "
                              "remove the key")
    return SceneSpec(name=name, wavelengths_um=_wavelengths(where, d), kind=kind,
                     effects=tuple(sorted(effects)), polarization=pol, size=size,
                     view_zenith_deg=view, **extra)


def load_scene_spec(path) -> SceneSpec:
    """Read a standalone scene YAML file (its top level is the scene mapping).

    Raises
    ------
    ConfigError
        Missing file, invalid YAML, or any :func:`scene_spec_from_dict` error (prefixed with the
        file name).
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"scene file {str(path)!r} does not exist")
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML ({e})") from e
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not UTF-8 text") from e
    try:
        return scene_spec_from_dict(raw, where="scene")
    except ConfigError as e:
        raise ConfigError(f"{path}: {e}") from e
