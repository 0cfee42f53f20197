"""Unit sanity checks shared by every loader: wavelengths in a plausible range, zeniths in degrees.

Units are never guessed or silently rescaled: a loader reads each number in the unit that the file,
the format or the arguments state, then these checks refuse numbers that the stated unit cannot
hold and say which unit they look like.

* :func:`check_wavelengths`: every wavelength must lie in :data:`WAVELENGTH_RANGE_UM`
  (0.1–100 µm, vacuum UV to far IR). A value outside is a :class:`~pbrdf_fit.errors.DataError`
  naming the file, line and column, the value, and each common unit (nm, µm, m, cm⁻¹ wavenumber)
  that would put it in range: 632.8 "µm" → "looks like nm (632.8 nm = 0.6328 µm)".
  Not detectable by range: wavenumbers (cm⁻¹) read as nm land at 10/λ µm, inside the range for
  every true λ inside it (15,803 cm⁻¹, λ = 0.6328 µm, read as nm is 15.8 µm); only a header that
  says cm⁻¹ catches those.
* :func:`radian_like` / :func:`warn_radians`: a zenith column read in degrees whose every value
  satisfies |θ| ≤ π/2 (and not all 0) gets one :class:`~pbrdf_fit.errors.DataWarning`
  (``all θ ≤ 1.57°: radians?``): it may be genuine near-normal data, so it is not an error.
  :func:`check_zeniths` / :func:`check_radian_azimuths`: a column stated in radians with a value
  |θ| > 2π cannot be radians at all: a DataError (``looks like degrees``).
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import DataError, DataWarning
from ._text import MAX_LISTED

__all__ = ["WAVELENGTH_RANGE_UM", "UNIT_TO_UM", "wavelength_suggestions", "check_wavelengths",
           "check_zeniths", "check_radian_azimuths", "radian_like", "warn_radians"]

WAVELENGTH_RANGE_UM = (0.1, 100.0)
UNIT_TO_UM = {"um": 1.0, "nm": 1e-3}  # the wavelength units the loaders read
_LABEL = {"um": "µm", "nm": "nm", "m": "m", "cm-1": "cm⁻¹ wavenumbers"}
_SYMBOL = {"um": "µm", "nm": "nm", "m": "m", "cm-1": "cm⁻¹"}
# each candidate: raw number -> µm
_CANDIDATES = {"nm": lambda x: x * 1e-3, "um": lambda x: x, "m": lambda x: x * 1e6,
               "cm-1": lambda x: 1e4 / x}


def _plausible(um) -> bool:
    lo, hi = WAVELENGTH_RANGE_UM
    return bool(np.isfinite(um) and lo <= um <= hi)


def wavelength_suggestions(raw: float, stated: str) -> list[tuple[str, float]]:
    """Units other than ``stated`` under which the number ``raw`` is a plausible wavelength:
    ``[(unit, value in µm), ...]`` in the order nm, µm, m, cm⁻¹."""
    out = []
    if not (np.isfinite(raw) and raw > 0):
        return out
    for unit, to_um in _CANDIDATES.items():
        if unit != stated and _plausible(to_um(raw)):
            out.append((unit, float(to_um(raw))))
    return out


def _looks_like(raw: float, stated: str) -> str:
    hits = wavelength_suggestions(raw, stated)
    if not hits:
        return "no common unit (nm, µm, m, cm⁻¹) puts it in that range"
    return "this looks like " + " or ".join(
        f"{_LABEL[u]} ({raw:g} {_SYMBOL[u]}" + ("" if u == "um" else f" = {um:.6g} µm")
        + ")" for u, um in hits)


def check_wavelengths(values_um, stated: str, where, fix: str, count_what="rows") -> None:
    """Raise a DataError if a finite, positive wavelength lies outside 0.1–100 µm.

    ``values_um``: wavelengths converted with the stated unit; ``stated``: that unit ("um" or "nm");
    ``where(i)``: location text of value ``i`` (file, line, column); ``fix``: what to do next.
    Non-positive and non-finite values are left to the row checks.
    """
    lam = np.asarray(values_um, dtype=np.float64).ravel()
    lo, hi = WAVELENGTH_RANGE_UM
    bad = np.flatnonzero(np.isfinite(lam) & (lam > 0) & ((lam < lo) | (lam > hi)))
    if bad.size == 0:
        return
    i = int(bad[np.argmax(lam[bad])])  # the largest of the bad values
    raw = float(lam[i] / UNIT_TO_UM[stated])
    unit = _LABEL[stated]
    also = ""
    if bad.size > 1:
        distinct = [float(x) for x in np.unique(lam[bad] / UNIT_TO_UM[stated]) if x != raw]
        others = "; also " + ", ".join(f"{x:g}" for x in distinct[:MAX_LISTED]) + (
            ", ..." if len(distinct) > MAX_LISTED else "") if distinct else ""
        also = f" ({bad.size} of {lam.size} {count_what} are outside{others})"
    converted = f"{raw:g} {unit}" if stated == "um" else f"{raw:g} {unit} = {lam[i]:.6g} µm"
    raise DataError(f"{where(i)}: declared {unit} but the wavelength {converted} is outside the "
                    f"plausible range [{lo:g}, {hi:g}] µm{also}: {_looks_like(raw, stated)}. {fix}")


def check_zeniths(values, stated_rad: bool, where: str, fix: str) -> None:
    """A zenith column stated in radians cannot exceed 2π in magnitude (else: degrees; DataError).

    ``values``: the column as read from the file (its own unit); ``where``: file and column text.
    """
    v = np.abs(np.asarray(values, dtype=np.float64))
    v = v[np.isfinite(v)]
    if stated_rad and v.size and float(v.max()) > 2 * np.pi + 1e-9:
        raise DataError(f"{where}: declared radians but a zenith angle is {float(v.max()):g} rad "
                        f"(more than 2π): this looks like degrees. {fix}")


def radian_like(values) -> float | None:
    """The largest |θ| of a degrees column if every finite value is ≤ π/2 and not all are 0
    (the column looks like radians), else ``None``."""
    v = np.abs(np.asarray(values, dtype=np.float64))
    v = v[np.isfinite(v)]
    if v.size == 0:
        return None
    top = float(v.max())
    return top if 0.0 < top <= np.pi / 2 else None


def warn_radians(path: str, columns: dict, fix: str, stacklevel: int) -> None:
    """One DataWarning for the degrees zenith columns ``{label: (largest, count)}`` that look
    like radians (see :func:`radian_like`)."""
    if not columns:
        return
    what = ", ".join(f"column {label} ({n} values, largest {top:g}°)"
                     for label, (top, n) in columns.items())
    warnings.warn(f"{path}: all θ ≤ 1.57°: radians? Every zenith value of {what} is at most π/2 "
                  f"although the angles are read in degrees. {fix}", DataWarning,
                  stacklevel=stacklevel + 1)


def check_radian_azimuths(values, where: str, fix: str) -> None:
    """An azimuth column stated in radians cannot exceed 2π in magnitude (else: degrees)."""
    v = np.abs(np.asarray(values, dtype=np.float64))
    v = v[np.isfinite(v)]
    if v.size and float(v.max()) > 2 * np.pi + 1e-9:
        raise DataError(f"{where}: declared radians but an azimuth is {float(v.max()):g} rad (more "
                        f"than 2π): this looks like degrees. {fix}")
