"""Directional-hemispherical reflectance (DHR) spectra from text files.

:func:`load_dhr_spectrum` reads ``wavelength, value[, uncertainty]`` into a :class:`DHRSpectrum`
whose :attr:`~DHRSpectrum.sd` is a :class:`colour.SpectralDistribution` (domain in nm, colour's
convention; values as a fraction). Formats are in :data:`DHR_FORMATS`: ``"two-column"`` (comma or
whitespace, ``#`` comments, units from a header such as ``# Wavelength [nm], Reflectance [%]``) and
``"ecostress"`` (ECOSTRESS / ASTER spectral library: ``Key: value`` header, blank line, rows).
Units are never guessed: they come from the file or the arguments, which must agree, and numbers
that contradict the declared unit are an error:

* a wavelength outside 0.1–100 µm in the declared unit (:mod:`pbrdf_fit.io._units`; the message
  says which unit it looks like: nm, µm, m or cm⁻¹); a header stating wavenumbers (cm⁻¹) is refused
  (convert: λ/µm = 10⁴ / ν̃/cm⁻¹);
* values declared a fraction whose maximum is above 1.5 (they look like percent).

A stated unit is honoured, never rescaled against the file: values of 0.4–1.0 under a
``[fraction]`` header are a DHR of 0.4–1.0, even if the author meant 0.4–1.0 % (a dark material):
nothing in the numbers contradicts a fraction. The one ambiguous case is the reverse: values whose
maximum is at most 1.5 declared *only by the header* as percent (a dark material, or a fraction
under a copied ``[%]`` header) are refused until ``value_unit='percent'`` confirms them; stated as
an argument, percent is read as percent (a maximum of 1.33 % is a DHR of 0.0133).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import DataError
from ..registry import Registry
from ._text import (MAX_LISTED, MAX_QUOTED, Problems, Rows, check_path, check_policy,
                    check_widths, numeric_columns, quote, read_text, split_rows)
from ._units import UNIT_TO_UM, check_wavelengths

__all__ = ["DHRSpectrum", "load_dhr_spectrum", "DHR_FORMATS", "WAVELENGTH_UNITS", "VALUE_UNITS"]

WAVELENGTH_UNITS = ("nm", "um")  # "µm" is accepted as a spelling of "um"
VALUE_UNITS = ("fraction", "percent")
OVER_ONE_TOLERANCE = 0.05  # DHR in (1, 1.05] is kept and counted (metadata["n_above_one"])
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?$")  # ASCII digits only
_WL_UNIT = [("nm", re.compile(r"\bnm\b|\bnanomet(?:er|re)s?\b", re.I)),
            ("um", re.compile(r"(?<![a-z])[uµμ]m\b|\bmicro(?:met(?:er|re)s?|ns?)\b", re.I)),
            ("cm-1", re.compile(r"\bcm\s*(?:-|\^-|⁻|\*\*-)\s*[1¹]|1\s*/\s*cm\b|\bwave\s*numbers?\b",
                                re.I))]
_VAL_UNIT = [("percent", re.compile(r"[\[(]\s*%\s*[\])]|\bpercent\b", re.I)),
             ("fraction", re.compile(r"\bfraction\b", re.I))]


@dataclass(frozen=True)
class DHRSpectrum:
    """A measured DHR spectrum, wavelength increasing.

    Attributes
    ----------
    sd, uncertainty : colour.SpectralDistribution
        DHR and its standard uncertainty (``None`` if the file has none), as fractions (the DHR may
        exceed 1 by up to 0.05), on a domain of wavelengths in nm.
    theta_i_deg, specular_included : float or None, bool or None
        Incidence zenith angle (degrees) and whether specular reflection is included; ``None``:
        not stated.
    source, format : str
        The file's path and the format it was read as.
    metadata : dict
        Header entries, ``reversed`` (the file was descending), the file's units, row counts
        (``n_rows_file``, ``n_rows``, ``n_dropped``), ``n_above_one`` and ``max_value``.
    """

    sd: object
    uncertainty: object | None
    theta_i_deg: float | None
    specular_included: bool | None
    source: str
    format: str
    metadata: dict = field(default_factory=dict)

    @property
    def wavelength_um(self) -> np.ndarray:
        """Wavelengths in µm, increasing."""
        return np.asarray(self.sd.wavelengths, dtype=np.float64) / 1000.0

    @property
    def values(self) -> np.ndarray:
        """DHR (fraction)."""
        return np.array(self.sd.values, dtype=np.float64)

    @property
    def sigma(self) -> np.ndarray | None:
        """Standard uncertainty of the DHR (fraction), or ``None``."""
        return None if self.uncertainty is None else np.array(self.uncertainty.values, np.float64)

    def __len__(self) -> int:
        return len(self.sd.wavelengths)

    def at(self, wavelength_um):
        """DHR (fraction) linearly interpolated at ``wavelength_um`` (µm); a wavelength outside
        the measured range (or not finite) raises :class:`DataError`: nothing is extrapolated."""
        x = np.asarray(wavelength_um, dtype=np.float64)
        wl = self.wavelength_um
        lo, hi = wl[0], wl[-1]
        eps = 1e-9 * max(abs(hi), 1.0)
        bad = ~np.isfinite(x) | (x < lo - eps) | (x > hi + eps)
        if bad.any():
            shown = ", ".join(f"{v:g}" for v in x[bad].ravel()[:MAX_LISTED])
            raise DataError(
                f"DHR spectrum {self.source!r}: wavelength(s) {shown} µm outside the measured "
                f"range [{lo:g}, {hi:g}] µm ({int(bad.sum())} of {x.size}); extrapolation is "
                f"refused. "
                f"Ask only for wavelengths in that range, or use a spectrum that covers them.")
        y = np.interp(np.clip(x, lo, hi), wl, self.values)
        return float(y) if y.ndim == 0 else y

    def to_frame(self) -> pd.DataFrame:
        """Columns ``wavelength_um``, ``dhr``, ``dhr_sigma`` (NaN when there is no uncertainty)."""
        sigma = self.sigma
        return pd.DataFrame({"wavelength_um": self.wavelength_um, "dhr": self.values,
                             "dhr_sigma": np.full(len(self), np.nan) if sigma is None else sigma})


@dataclass
class _Parsed:
    """What a format parser hands to the shared checks (units etc. as stated in the file)."""

    rows: Rows
    name: str
    metadata: dict
    wavelength_unit: str | None = None
    value_unit: str | None = None
    theta_i_deg: float | None = None
    specular_included: bool | None = None
    declared: dict = field(default_factory=dict)  # ECOSTRESS counts: key -> (token, line)


@dataclass(frozen=True)
class _Format:
    detect: object  # lines -> None if the signature matches, else why not
    parse: object  # (text, path) -> _Parsed
    description: str


DHR_FORMATS: Registry[_Format] = Registry("DHR spectrum format", error=DataError)


def _unit_in(text, table):
    found = {unit for unit, rx in table if rx.search(text)}
    return found.pop() if len(found) == 1 else ("ambiguous" if found else None)


def _data_lines(lines):
    return [(i, s) for i, s in enumerate((ln.strip() for ln in lines), 1) if s and s[0] != "#"]


def _detect_two_column(lines):
    data = _data_lines(lines)
    if not data:
        return "no data lines"
    delim = "," if "," in data[0][1] else None
    for i, s in data:
        tokens = s.split(delim)
        if len(tokens) not in (2, 3) or not all(_NUMBER.match(t.strip()) for t in tokens):
            return f"line {i} is not 2 or 3 numbers: {quote(s[:60])}"
    return None


def _parse_two_column(text, path):
    data = _data_lines(text.split("\n"))
    if not data:
        raise DataError(f"{str(path)!r}: no data rows (only comments or blank lines); expected "
                        f"'wavelength value [uncertainty]' rows")
    delim = "," if "," in data[0][1] else None
    rows = split_rows(text, path, delimiter=delim)
    header = [(n, c) for n, c in rows.comments if n < data[0][0]]
    out = _Parsed(rows, Path(path).stem,
                  {"header": [c for _, c in header], "delimiter": delim or "whitespace"})
    for attr, table, words in (("wavelength_unit", _WL_UNIT,
                                ("wavelength", "lambda", "λ", "wavenumber", "wave number")),
                               ("value_unit", _VAL_UNIT, ("wavelength", "reflect", "dhr"))):
        stated = {}
        for n, c in header:
            if any(w in c.lower() for w in words) and _unit_in(c, table):
                stated.setdefault(_unit_in(c, table), n)
        if len(stated) > 1 or "ambiguous" in stated:
            raise DataError(f"{str(path)!r}, lines {sorted(stated.values())[:MAX_LISTED]}: the header "
                            f"states "
                            f"conflicting units ({attr}); fix the header, or delete it and pass "
                            f"{attr}=")
        if stated:
            setattr(out, attr, next(iter(stated)))
    if out.wavelength_unit == "cm-1":
        _refuse_wavenumbers(path, min(n for n, c in header if _unit_in(c, _WL_UNIT) == "cm-1"))
    return out


def _refuse_wavenumbers(path, line):
    raise DataError(f"{str(path)!r}, line {line}: the header states wavenumbers (cm⁻¹); DHR spectra "
                    f"are read on a wavelength axis (nm or µm) only. Convert the first column "
                    f"(λ in µm = 10⁴ / wavenumber in cm⁻¹) and state [nm] or [um] in the header.")


def _detect_ecostress(lines):
    keys = {ln.split(":", 1)[0].strip().lower() for ln in lines[:40] if ":" in ln}
    return None if {"name", "x units"} <= keys else "no 'Name:' and 'X Units:' header lines"


def _parse_ecostress(text, path):
    lines = text.split("\n")  # as split_rows: "\n" only
    header, where, last, n_header = {}, {}, None, len(lines)
    for i, line in enumerate(lines):
        tokens = line.split()
        if not tokens or all(_NUMBER.match(t) for t in tokens):  # blank line or first data row
            n_header = i
            break
        key, sep, value = line.partition(":")
        if sep and key.strip() and not line[0].isspace():
            last = key.strip()
            header[last], where[last.lower()] = value.strip(), i + 1
        elif last is not None:  # continuation of a multi-line value (Description)
            header[last] += " " + line.strip()
        else:
            raise DataError(f"{str(path)!r}, line {i + 1}: expected an ECOSTRESS 'Key: value' "
                            f"header line, found {quote(line.strip()[:60])}")
    get = {k.lower(): (v, where[k.lower()]) for k, v in header.items()}.get
    rows = split_rows("\n" * n_header + "\n".join(lines[n_header:]), path)  # keeps line numbers
    out = _Parsed(rows, get("name", ("",))[0] or Path(path).stem, {"header": header})
    for key, attr, table in (("x units", "wavelength_unit", _WL_UNIT),
                             ("y units", "value_unit", _VAL_UNIT)):
        value, line = get(key, (None, None))
        if value is not None:
            unit = _unit_in(value, table)
            if unit == "cm-1":
                _refuse_wavenumbers(path, line)
            if unit in (None, "ambiguous"):
                raise DataError(f"{str(path)!r}, line {line}: {key.title()} {quote(value)} names no "
                                f"unit known here (X: nanometers, micrometers; Y: percent, "
                                f"fraction); fix the header")
            setattr(out, attr, unit)
    y_units, line = get("y units", ("reflectance", None))
    if "reflectance" not in y_units.lower():
        raise DataError(f"{str(path)!r}, line {line}: Y Units {quote(y_units)} is not a reflectance")
    measurement, line = get("measurement", (None, None))
    if measurement:
        m = measurement.lower()
        if "bidirectional" in m or "hemispherical" not in m:
            raise DataError(f"{str(path)!r}, line {line}: Measurement {quote(measurement)} is not a "
                            f"directional-hemispherical reflectance")
        # "Directional (10 Degree) ...": if degrees are mentioned, the one parenthesis before them
        # holds the incidence angle, a number in [0, 90)
        before = m[:m.index("deg")] if "deg" in m else None
        angle = re.fullmatch(r"[^()]*\(([^()]*)", before) if before is not None else None
        token = angle.group(1).strip() if angle else (before or "")[-12:].strip()
        if before is not None and not (angle and _NUMBER.match(token) and 0 <= float(token) < 90):
            raise DataError(f"{str(path)!r}, line {line}: Measurement {quote(measurement)}: the "
                            f"incidence angle {quote(token)} is not a number of degrees in "
                            f"[0, 90); fix the header, e.g. 'Directional (10 Degree) Hemispherical'")
        out.theta_i_deg = float(token) if before is not None else None
        out.specular_included = "diffuse" not in m
    out.declared = {k: get(k) for k in ("number of x values", "first x value", "last x value")
                    if get(k)}
    return out


DHR_FORMATS.register("two-column", _Format(_detect_two_column, _parse_two_column,
                                           "wavelength value [uncertainty] rows, ',' or blanks"))
DHR_FORMATS.register("ecostress", _Format(_detect_ecostress, _parse_ecostress,
                                          "ECOSTRESS / ASTER spectral library text"))


def _check_arguments(format, wavelength_unit, value_unit, theta_i_deg, specular_included):
    if format is not None:  # the registry quotes an unknown name: at most ~200 characters of it
        DHR_FORMATS.get_checked(format if len(format) <= MAX_QUOTED else format[:MAX_QUOTED] + "...")
    units = []
    for name, value, allowed in (("wavelength_unit", wavelength_unit, WAVELENGTH_UNITS),
                                 ("value_unit", value_unit, VALUE_UNITS)):
        if value is not None and not isinstance(value, str):
            raise TypeError(f"load_dhr_spectrum: {name} = {quote(value)} ({type(value).__name__}) "
                            f"is not a unit name; allowed: {allowed}, or None to take it from the "
                            f"file")
        value = "um" if value in ("µm", "μm") else value
        if value is not None and value not in allowed:
            raise DataError(f"{name} = {quote(value)} is not valid; allowed: {allowed}, or None to take "
                            f"it from the file")
        units.append(value)
    if theta_i_deg is not None and (isinstance(theta_i_deg, bool) or not isinstance(
            theta_i_deg, (int, float, np.number)) or not 0.0 <= float(theta_i_deg) < 90.0):
        raise DataError(f"theta_i_deg = {quote(theta_i_deg)} is not valid; allowed: degrees in [0, 90), "
                        f"or None")
    if not (specular_included is None or isinstance(specular_included, (bool, np.bool_))):
        raise DataError(f"specular_included = {quote(specular_included)} is not valid; allowed: True, "
                        f"False or None")
    return units


def _detect(path, lines):
    why = {}
    for name in ("ecostress", "two-column"):  # most specific signature first
        why[name] = DHR_FORMATS.get_checked(name).detect(lines)
        if why[name] is None:
            return name
    reasons = "; ".join(f"{k}: {v}" for k, v in why.items())
    raise DataError(f"{str(path)!r}: the format could not be detected ({reasons}). Valid formats: "
                    f"{', '.join(map(repr, DHR_FORMATS))}; pass format= (format='two-column' "
                    f"lists every bad row, or drops them with on_invalid='drop').")


def _merge(path, what, arg, stated, hint=None):
    """The argument and the file must agree; with ``hint``, one of them must state the value."""
    if arg is not None and stated is not None and arg != stated:
        raise DataError(f"{str(path)!r}: {what}={arg!r} was passed but the file states {stated!r}; "
                        f"drop the argument or fix the file")
    value = stated if arg is None else arg
    if value is None and hint:
        raise DataError(f"{str(path)!r}: the {what} is stated neither in the file nor as an "
                        f"argument, and it is not guessed; pass {what}={hint}")
    return value


def _check_declared(path, parsed, wl):
    """ECOSTRESS: the header's count and first/last wavelength must match the rows read."""
    rows = parsed.rows
    for key, (token, line) in parsed.declared.items():
        if key == "number of x values":
            if not re.fullmatch(r"[0-9]+", token) or int(token) != len(rows.cells):
                raise DataError(f"{str(path)!r}, line {line}: Number of X Values is {quote(token)} but "
                                f"{len(rows.cells)} data rows were read; rows are missing or extra")
            continue
        i = 0 if key == "first x value" else -1
        half = 0.5 * 10.0 ** -len(token.partition(".")[2]) if _NUMBER.match(token) else None
        if half is None or (np.isfinite(wl[i]) and abs(float(token) - wl[i]) > half * 1.001):
            raise DataError(f"{str(path)!r}, line {line}: {key.title()} is {quote(token)} but the "
                            f"{'first' if i == 0 else 'last'} data row (line {rows.lines[i]}) has "
                            f"{quote(rows.cells[i][0])}; rows are missing or out of place")


def _check_wavelength_unit(path, rows, wl, unit, from_argument):
    """Every wavelength in 0.1–100 µm in the declared unit (:func:`~pbrdf_fit.io._units.check_wavelengths`)."""
    fix = (f"Pass wavelength_unit={'um' if unit == 'nm' else 'nm'!r} if that is the unit, or "
           f"convert the file." if from_argument else
           "Fix the header (or delete its unit and pass wavelength_unit=), or convert the file.")
    check_wavelengths(wl * UNIT_TO_UM[unit], unit,
                      lambda i: f"{str(path)!r}, line {rows.lines[i]}, column 'wavelength'", fix)


def _check_value_unit(path, rows, x, unit, from_argument, limit=1.5):
    """Fraction with a maximum above ``limit``: an error (looks like percent). Percent with a maximum
    at most ``limit`` stated only by the file: an error until ``value_unit='percent'`` confirms."""
    finite = np.flatnonzero(np.isfinite(x))
    if finite.size == 0:
        return
    i = finite[np.argmax(x[finite])]
    where = f"{str(path)!r}, line {rows.lines[i]}, column 'value'"
    if unit == "fraction" and x[i] > limit:
        fix = ("Pass value_unit='percent' if that is the unit" if from_argument else
               "Fix the header (or delete its unit and pass value_unit='percent')")
        raise DataError(f"{where}: declared fraction but the largest value is {x[i]:g}: this "
                        f"looks like percent. {fix}.")
    if unit == "percent" and x[i] <= limit and not from_argument:
        raise DataError(f"{where}: declared percent (by the file) but the largest value is "
                        f"{x[i]:g}: this looks like a fraction. If it really is percent (a "
                        f"DHR of at most {x[i] / 100:g}), pass value_unit='percent' to confirm; "
                        f"if it is a fraction, fix the file's unit.")


def load_dhr_spectrum(path, format=None, *, wavelength_unit=None, value_unit=None,
                      theta_i_deg=None, specular_included=None, on_invalid="raise") -> DHRSpectrum:
    """Read a directional-hemispherical reflectance spectrum from a text file.

    Parameters
    ----------
    path : str or Path
        The file.
    format : str or None
        A name in :data:`DHR_FORMATS`; ``None`` detects it by signature (an error if none matches).
    wavelength_unit, value_unit : {"nm", "um"}, {"fraction", "percent"} or None
        Units of the file's wavelengths and of its values and uncertainties: needed when the file
        does not state them; must agree with it when it does. ``value_unit="percent"`` also
        confirms a percent spectrum whose maximum is at most 1.5 % (a dark material), which the
        file's header alone does not.
    theta_i_deg, specular_included : float in [0, 90), bool or None
        Incidence zenith angle (degrees) and whether specular reflection is included; must agree
        with the file where it states them.
    on_invalid : {"raise", "drop"}
        Invalid rows (unparsable, NaN, wrong field count, wavelength <= 0, DHR < 0 or > 1.05,
        negative uncertainty) raise one :class:`DataError` listing them, or are dropped with one
        :class:`~pbrdf_fit.errors.DataWarning` giving the count.

    Returns
    -------
    DHRSpectrum
        Wavelength increasing (a descending file is reversed: ``metadata["reversed"]``).

    Raises
    ------
    TypeError
        ``path`` is not a str or os.PathLike; ``format`` or a unit is not a str.
    DataError
        For bad arguments or a bad file (naming file, line and column), for unsorted or duplicated
        wavelengths, and for units missing, contradicting the arguments or contradicted by the data
        (module docstring: a wavelength outside 0.1–100 µm, a fraction above 1.5, a percent
        maximum ≤ 1.5 stated only by the file; these are raised under either ``on_invalid``).
    """
    path = check_path(path, "load_dhr_spectrum")
    check_policy(on_invalid)
    if format is not None and not isinstance(format, str):
        raise TypeError(f"load_dhr_spectrum: format = {quote(format)} ({type(format).__name__}) is "
                        f"not a format name; pass one of {list(DHR_FORMATS)} or None")
    wavelength_unit, value_unit = _check_arguments(format, wavelength_unit, value_unit,
                                                   theta_i_deg, specular_included)
    text = read_text(path, what="DHR spectrum file")
    fmt = format or _detect(path, text.split("\n"))
    parsed = DHR_FORMATS.get_checked(fmt).parse(text, path)
    rows = parsed.rows
    if not rows.cells:
        raise DataError(f"{str(path)!r}: no data rows found (format {fmt!r})")
    widths = [len(c) for c in rows.cells]
    ncol = 2 if fmt != "two-column" else max(  # the usual width; rows that differ are problems
        set(widths), key=lambda w: (widths.count(w), w in (2, 3), w))
    if ncol not in (2, 3):
        raise DataError(f"{str(path)!r}, line {rows.lines[widths.index(ncol)]}: most rows have "
                        f"{ncol} fields; {fmt!r} expects 2 or 3 (wavelength, value[, uncertainty])")
    problems = Problems(rows.path, np.array(rows.lines), on_invalid)
    check_widths(rows, ncol, problems)
    names = ["wavelength", "value", "uncertainty"][:ncol]
    cols = numeric_columns(rows, {n: j for j, n in enumerate(names)}, problems)
    wl, val, unc = cols["wavelength"], cols["value"], cols.get("uncertainty")
    _check_declared(path, parsed, wl)

    wu = _merge(path, "wavelength_unit", wavelength_unit, parsed.wavelength_unit, "'nm' or 'um'")
    vu = _merge(path, "value_unit", value_unit, parsed.value_unit, "'fraction' or 'percent'")
    theta = _merge(path, "theta_i_deg", None if theta_i_deg is None else float(theta_i_deg),
                   parsed.theta_i_deg)
    spec = _merge(path, "specular_included", None if specular_included is None
                  else bool(specular_included), parsed.specular_included)
    ok = ~problems.bad_rows()  # rows already invalid (bad number, wrong width) go by the policy
    _check_wavelength_unit(path, rows, np.where(ok, wl, np.nan), wu, wavelength_unit is not None)
    _check_value_unit(path, rows, np.where(ok, val, np.nan), vu, value_unit is not None)

    wl_nm = wl * (1000.0 if wu == "um" else 1.0)
    scale = 0.01 if vu == "percent" else 1.0
    val, unc = val * scale, None if unc is None else unc * scale
    top = 1.0 + OVER_ONE_TOLERANCE
    problems.add_mask(wl_nm <= 0, "wavelength", lambda i: f"wavelength {wl[i]:g} {wu} is not > 0")
    problems.add_mask(val < 0, "value", lambda i: f"DHR {val[i]:g} (fraction) is negative")
    problems.add_mask(val > top, "value", lambda i: f"DHR {val[i]:g} (fraction) is above {top:g}")
    if unc is not None:
        problems.add_mask(unc < 0, "uncertainty", lambda i: f"uncertainty {unc[i]:g} is negative")
    keep = problems.finish()
    lines, wl_nm, val = np.asarray(rows.lines)[keep], wl_nm[keep], val[keep]
    unc = None if unc is None else unc[keep]
    if len(wl_nm) < 2:
        raise DataError(f"{str(path)!r}: {len(wl_nm)} valid data row(s); a spectrum needs at "
                        f"least 2")

    step = np.diff(wl_nm)
    descending = bool(np.count_nonzero(step < 0) > np.count_nonzero(step > 0))
    bad = np.flatnonzero(step >= 0 if descending else step <= 0)
    if bad.size:
        listed = "; ".join(f"line {lines[k + 1]} ({wl_nm[k + 1] / 1000:g} µm) after line "
                           f"{lines[k]} ({wl_nm[k] / 1000:g} µm)"
                           + (" (duplicate)" if step[k] == 0 else "")
                           for k in bad[:MAX_LISTED])
        raise DataError(f"{str(path)!r}: wavelengths are not strictly "
                        f"{'decreasing' if descending else 'increasing'} at {bad.size} place(s): "
                        f"{listed}{'; ...' if bad.size > MAX_LISTED else ''}. Sort the rows "
                        f"and remove duplicated wavelengths.")
    if descending:
        wl_nm, val = wl_nm[::-1], val[::-1]
        unc = None if unc is None else unc[::-1]

    import colour  # deferred: colour is slow to import

    # linear like at(); indexing outside the domain gives NaN, not colour's constant extrapolation
    opts = {"interpolator": colour.LinearInterpolator,
            "extrapolator_kwargs": {"method": "Constant", "left": np.nan, "right": np.nan}}
    sd = colour.SpectralDistribution(data=val, domain=wl_nm, name=parsed.name, **opts)
    usd = None if unc is None else colour.SpectralDistribution(
        data=unc, domain=wl_nm, name=f"{parsed.name} (uncertainty)", **opts)
    meta = dict(parsed.metadata, reversed=descending, file_wavelength_unit=wu, file_value_unit=vu,
                n_rows_file=len(rows.cells), n_rows=len(wl_nm), n_dropped=int((~keep).sum()),
                n_above_one=int(np.count_nonzero(val > 1)), max_value=float(val.max()))
    return DHRSpectrum(sd, usd, theta, spec, str(path), fmt, meta)
