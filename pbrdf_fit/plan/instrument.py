"""What a goniometer can measure: the instrument file of ``pbrdf-fit plan`` and its candidate set.

An instrument file is a YAML mapping (every key optional)::

    theta_i_deg: [0, 80]          # allowed incidence zenith range (deg)
    theta_r_deg: [0, 80]          # allowed viewing zenith range (deg)
    out_of_plane: true            # false: in-plane only (φ = 0 forward, 180 backward)
    bistatic_gap_deg: 5           # smallest angle between source and detector (retro-reflection)
    laser_lines_um: [0.532, 0.633]  # default: the run's fit wavelengths
    step_deg: 5                   # candidate spacing in θi and θr
    phi_step_deg: 30              # candidate spacing in φ (out of plane)
    noise:                        # default: the run's own data uncertainties per wavelength
      f00_relative: 0.02          # σ(F00)/F00 of one new measurement
      elements: 0.01              # σ of each normalized Mueller element

A key that is not listed, a range outside [0°, 90°) or with lower > upper, a non-positive step or
noise, a laser line outside the material's wavelength range, or a set of limits that leaves no
reachable geometry is a :class:`~pbrdf_fit.errors.ConfigError` naming the file and the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError

__all__ = ["Instrument", "load_instrument", "candidate_geometries", "bistatic_angle_deg"]

MAX_THETA_DEG = 89.9
MAX_CANDIDATES = 50_000   # per line: the Jacobians (candidates × values × coordinates) stay < 1 GB


@dataclass(frozen=True)
class Instrument:
    """The reachable measurements (see the module docstring); ``source`` names the file."""

    theta_i_deg: tuple = (0.0, 80.0)
    theta_r_deg: tuple = (0.0, 80.0)
    out_of_plane: bool = True
    bistatic_gap_deg: float = 5.0
    laser_lines_um: tuple | None = None
    step_deg: float = 5.0
    phi_step_deg: float = 30.0
    noise: dict = field(default_factory=dict)
    source: str = "the default instrument"

    def describe(self) -> dict:
        return {"theta_i_deg": list(self.theta_i_deg), "theta_r_deg": list(self.theta_r_deg),
                "out_of_plane": self.out_of_plane, "bistatic_gap_deg": self.bistatic_gap_deg,
                "laser_lines_um": None if self.laser_lines_um is None else list(self.laser_lines_um),
                "step_deg": self.step_deg, "phi_step_deg": self.phi_step_deg,
                "noise": dict(self.noise), "source": self.source}


def _where(source, key):
    return f"instrument file {source}: {key}"


def _number(source, key, value, lo=None, hi=None, positive=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise ConfigError(f"{_where(source, key)} = {value!r}; expected a finite number")
    v = float(value)
    if positive and not v > 0:
        raise ConfigError(f"{_where(source, key)} = {value!r}; must be > 0")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ConfigError(f"{_where(source, key)} = {value!r}; allowed: [{lo:g}, {hi:g}]")
    return v


def _range(source, key, value):
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ConfigError(f"{_where(source, key)} = {value!r}; expected [lower, upper] in degrees")
    lo, hi = (_number(source, key, v, 0.0, MAX_THETA_DEG) for v in value)
    if lo > hi:
        raise ConfigError(f"{_where(source, key)} = {list(value)!r}: lower {lo:g} > upper {hi:g}")
    return (lo, hi)


_NOISE_KEYS = ("f00_relative", "elements")


def _instrument_from_mapping(raw, source) -> Instrument:
    if not isinstance(raw, dict):
        raise ConfigError(f"instrument file {source}: expected a mapping of keys, got "
                          f"{type(raw).__name__}")
    known = set(Instrument.__dataclass_fields__) - {"source"}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise ConfigError(f"instrument file {source}: unknown key(s) {unknown}; allowed: "
                          f"{sorted(known)}")
    kw = {"source": source}
    for key in ("theta_i_deg", "theta_r_deg"):
        if key in raw:
            kw[key] = _range(source, key, raw[key])
    if "out_of_plane" in raw:
        if not isinstance(raw["out_of_plane"], bool):
            raise ConfigError(f"{_where(source, 'out_of_plane')} = {raw['out_of_plane']!r}; "
                              "allowed: true or false")
        kw["out_of_plane"] = raw["out_of_plane"]
    if "bistatic_gap_deg" in raw:
        kw["bistatic_gap_deg"] = _number(source, "bistatic_gap_deg", raw["bistatic_gap_deg"], 0.0, 180.0)
    for key, hi in (("step_deg", 45.0), ("phi_step_deg", 180.0)):
        if key in raw:
            kw[key] = _number(source, key, raw[key], 0.1, hi)
    if "laser_lines_um" in raw:
        lines = raw["laser_lines_um"]
        if not isinstance(lines, (list, tuple)) or not lines:
            raise ConfigError(f"{_where(source, 'laser_lines_um')} = {lines!r}; expected a "
                              "non-empty list of wavelengths in µm")
        kw["laser_lines_um"] = tuple(sorted({_number(source, "laser_lines_um", v, positive=True)
                                             for v in lines}))
    if "noise" in raw:
        noise = raw["noise"]
        if not isinstance(noise, dict) or set(noise) - set(_NOISE_KEYS):
            raise ConfigError(f"{_where(source, 'noise')} = {noise!r}; expected a mapping with "
                              f"keys from {list(_NOISE_KEYS)}")
        kw["noise"] = {k: _number(source, f"noise.{k}", v, positive=True) for k, v in noise.items()}
    inst = Instrument(**kw)
    geo = candidate_geometries(inst)
    if geo["theta_i"].size == 0:
        raise ConfigError(f"instrument file {source}: no reachable geometry: theta_i_deg "
                          f"{list(inst.theta_i_deg)}, theta_r_deg {list(inst.theta_r_deg)} and "
                          f"bistatic_gap_deg {inst.bistatic_gap_deg:g} exclude every candidate "
                          f"(step {inst.step_deg:g}°)")
    if geo["theta_i"].size > MAX_CANDIDATES:
        raise ConfigError(f"instrument file {source}: step_deg {inst.step_deg:g} and phi_step_deg "
                          f"{inst.phi_step_deg:g} give {geo['theta_i'].size} candidates per laser "
                          f"line; allowed at most {MAX_CANDIDATES}: use coarser steps")
    return inst


def load_instrument(path=None) -> Instrument:
    """An :class:`Instrument` from a YAML file (``None``: the default instrument)."""
    if path is None:
        return Instrument()
    from ..config import read_yaml

    raw = read_yaml(path, what="instrument file")
    return _instrument_from_mapping({} if raw is None else raw, str(Path(path)))


def bistatic_angle_deg(theta_i, theta_r, phi):
    """Angle (deg) between the source and detector directions (radians in; φ = 0 forward): 0 at
    retro-reflection. cos = cos θi cos θr − sin θi sin θr cos φ (DESIGN §3's cos 2β)."""
    c = np.cos(theta_i) * np.cos(theta_r) - np.sin(theta_i) * np.sin(theta_r) * np.cos(phi)
    return np.rad2deg(np.arccos(np.clip(c, -1.0, 1.0)))


def _axis(lo, hi, step):
    n = int(np.floor((hi - lo) / step + 1e-9))
    v = lo + step * np.arange(n + 1)
    return np.unique(np.concatenate([v, [hi]])) if hi - v[-1] > 1e-9 else v


def candidate_geometries(inst: Instrument) -> dict:
    """Every reachable (θi, θr, φ) of the instrument on its grid, radians: ``theta_i``,
    ``theta_r``, ``phi`` (n,). φ ∈ {0, 180°} in plane; [0°, 180°] out of plane (the
    materials are isotropic: −φ holds the same information). At normal incidence or viewing
    only φ = 0 is kept."""
    ti = _axis(*inst.theta_i_deg, inst.step_deg)
    tr = _axis(*inst.theta_r_deg, inst.step_deg)
    phi = _axis(0.0, 180.0, inst.phi_step_deg) if inst.out_of_plane else np.array([0.0, 180.0])
    T, R, P = np.meshgrid(ti, tr, phi, indexing="ij")
    T, R, P = T.ravel(), R.ravel(), P.ravel()
    keep = ~(((R == 0.0) | (T == 0.0)) & (P > 0.0))   # φ is degenerate at normal incidence/view
    T, R, P = (np.deg2rad(a[keep]) for a in (T, R, P))
    ok = bistatic_angle_deg(T, R, P) >= inst.bistatic_gap_deg
    return {"theta_i": T[ok], "theta_r": R[ok], "phi": P[ok]}
