"""Goniometer file formats (a registry) and :func:`load_goniometer`.

=================== ==================================================================== ==========
format              file                                                                 signature
=================== ==================================================================== ==========
canonical-csv       the project's schema (:mod:`pbrdf_fit.io.goniometer`) as CSV         first line
canonical-parquet   the same as Parquet                                                  ``PAR1``
nist-mueller-csv    NIST full Mueller BRDF CSV (Germer 2017): ``lambda,thetai,phi,...``  header
                    θi < 0 means the source at φi + 180° (signed zenith)
scatterworks-text   Scatterworks whitespace text with ``#`` header; its *phi* columns    header
                    are the zeniths and *theta* the azimuths (mapped explicitly), signed
                    viewing zenith, wavelength from the ``lambda = 532 nm`` header line
columns             any delimited text, described by a column map (YAML or mapping,      never
                    :mod:`pbrdf_fit.io.column_map`)                                      detected
=================== ==================================================================== ==========

``format=None`` detects the format by these signatures (a UTF-8 byte-order mark is ignored); when
none or several match, a :class:`~pbrdf_fit.errors.DataError` says so — the loader never guesses.

Every format gets the same unit sanity (:mod:`pbrdf_fit.io._units`, in
:func:`~pbrdf_fit.io.goniometer.assemble`): a wavelength outside 0.1–100 µm in the unit the format,
header or column map states is a DataError naming the file, line and column and the unit the
number looks like (nm, µm, m, cm⁻¹); zeniths read in degrees that all fit in π/2 give a DataWarning
(``radians?``); angles declared radians above 2π are a DataError (``looks like degrees``).
"""

from __future__ import annotations

import codecs
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import DataError
from ..registry import Registry
from ._text import (MAX_QUOTED, Problems, check_path, check_policy, check_widths, numeric_columns,
                    quote, read_text, split_rows)
from .column_map import ELEMENTS, ColumnMap, load_column_map
from .goniometer import CANONICAL, CSV_MAGIC, PROVENANCE, assemble

__all__ = ["GONIOMETER_FORMATS", "GoniometerFormat", "detect_format", "load_goniometer"]

SNIFF_BYTES = 65536


@dataclass(frozen=True)
class GoniometerFormat:
    """A named file format: ``sniff(head_bytes) -> bool`` and ``read(path, on_invalid, cmap)``."""

    name: str
    doc: str
    sniff: Callable[[bytes], bool] | None
    read: Callable


GONIOMETER_FORMATS: Registry[GoniometerFormat] = Registry("goniometer format", error=DataError)


def _register(name, doc, sniff):
    def deco(read):
        GONIOMETER_FORMATS.register(name, GoniometerFormat(name, doc, sniff, read))
        return read
    return deco


def _parse(path, cmap: ColumnMap, on_invalid, text=None, maxsplit=-1, extra=(), header_at=None):
    """Tokenize ``path`` with ``cmap`` → (numeric columns, Problems, header names, extra string columns).

    ``header_at``: ``(line, names)`` of a header found by the format itself (overrides ``cmap.header``).
    """
    text = read_text(path, "goniometer file") if text is None else text
    rows = split_rows(text, path, cmap.delimiter, cmap.comment, maxsplit)
    if header_at is not None:
        header_line, names = header_at
    elif cmap.header == "line":
        if not rows.cells:
            raise DataError(f"{str(path)!r}: no header line and no data rows")
        names, header_line = rows.cells[0], rows.lines[0]
        del rows.cells[0], rows.lines[0]
    elif cmap.header == "comment":
        # the names are on the last comment line before the first data row (comments may follow)
        before = [c for c in rows.comments if not rows.lines or c[0] < rows.lines[0]]
        if not before:
            raise DataError(f"{str(path)!r}: expected the column names on a {quote(cmap.comment)} line "
                            f"before the first data row")
        header_line, head = before[-1]
        names = head.split() if cmap.delimiter is None else [t.strip() for t in head.split(cmap.delimiter)]
    else:
        names, header_line = list(cmap.names), 0
    if len(set(names)) != len(names):
        dup = sorted({x for x in names if names.count(x) > 1})
        raise DataError(f"{str(path)!r}, line {header_line}: duplicate column name(s) {quote(dup)}")
    wanted = [*cmap.columns.values(), *extra]
    missing = [c for c in wanted if c not in names]
    if missing:
        raise DataError(f"{str(path)!r}, line {header_line}: missing column(s) {quote(missing)}; "
                        f"the file has {quote(names)}")
    if not rows.cells:
        raise DataError(f"{str(path)!r}: header found but no data rows")
    problems = Problems(Path(path), np.asarray(rows.lines), check_policy(on_invalid))
    check_widths(rows, len(names), problems)
    cols = numeric_columns(rows, {q: names.index(f) for q, f in cmap.columns.items()}, problems)
    strings = {c: [r[names.index(c)] if names.index(c) < len(r) else "" for r in rows.cells]
               for c in extra}
    return cols, problems, names, strings


def _finish(table, fmt, path, names=(), used=()):
    table.attrs["format"] = fmt
    table.attrs["source"] = str(path)
    table.attrs["unmapped_columns"] = [c for c in names if c not in set(used)]
    return table


# --------------------------------------------------------------------------- canonical
def _canonical_map(names, where):
    unknown = [c for c in names if c not in _CANONICAL_ALL]
    if unknown:
        raise DataError(f"{where}: unknown column(s) {quote(unknown)} for the canonical schema; "
                        f"allowed: {_ALLOWED_TEXT}")
    missing = [c for c in (*CANONICAL, *PROVENANCE) if c not in names]
    if missing:
        raise DataError(f"{where}: missing canonical column(s) {missing}")
    cols = {"wavelength": "wavelength_um", "theta_i": "theta_i_deg", "phi_i": "phi_i_deg",
            "theta_r": "theta_r_deg", "phi_r": "phi_r_deg", "f00": "f00", "f00_sigma": "f00_sigma"}
    for e in ELEMENTS:
        if e in names:
            cols[e] = e
            if f"{e}_sigma" not in names:
                raise DataError(f"{where}: element column {e!r} has no {e + '_sigma'!r} column")
            cols[f"{e}_sigma"] = f"{e}_sigma"
    return ColumnMap(columns=cols, delimiter=",")


_CANONICAL_FIX = {"wavelength": "The canonical schema stores wavelength_um in µm: convert the column "
                                "(or write the table with pbrdf_fit.write_goniometer from a "
                                "correctly loaded table).",
                  "angle": "The canonical schema stores degrees (theta_i_deg, theta_r_deg): if these "
                           "are radians, convert them."}
_CANONICAL_ALL = {*CANONICAL, *PROVENANCE, *ELEMENTS, *(f"{e}_sigma" for e in ELEMENTS)}
_ALLOWED_TEXT = f"{', '.join(CANONICAL)}, m01..m33, m01_sigma..m33_sigma, {', '.join(PROVENANCE)}"


def _provenance(strings, problems):
    lines = pd.to_numeric(pd.Series(strings["source_line"], dtype=object), errors="coerce")
    bad = ~np.isfinite(lines.to_numpy(np.float64, na_value=np.nan))
    for i in np.flatnonzero(bad):
        problems.add(i, "source_line", f"{quote(strings['source_line'][i])} is not a line number")
    return {"source_line": np.nan_to_num(lines.to_numpy(np.float64, na_value=0)).astype(np.int64),
            "source_file": np.asarray(strings["source_file"], dtype=object)}


@_register("canonical-csv", "the project's canonical table as CSV",
           lambda head: head.startswith(CSV_MAGIC.encode()))
def _read_canonical_csv(path, on_invalid, cmap=None):
    text = read_text(path, "goniometer file")
    first = text.split("\n", 2)
    if len(first) < 2:
        raise DataError(f"{str(path)!r}: canonical CSV without a header line")
    names = [t.strip() for t in first[1].split(",")]
    cmap = _canonical_map(names, f"{str(path)!r}, line 2")
    if names[-1] != "source_file":
        raise DataError(f"{str(path)!r}, line 2: 'source_file' must be the last column (got "
                        f"{quote(names[-1])})")
    cols, problems, names, strings = _parse(path, cmap, on_invalid, text=text,
                                           maxsplit=len(names) - 1, extra=("phi_deg", *PROVENANCE))
    phi = pd.to_numeric(pd.Series(strings["phi_deg"], dtype=object), errors="coerce")
    table = assemble(cols, cmap, problems, str(path), check_phi=phi.to_numpy(np.float64, na_value=np.nan),
                     extra=_provenance(strings, problems), fix=_CANONICAL_FIX)
    return _finish(table, "canonical-csv", path, names, names)


@_register("canonical-parquet", "the project's canonical table as Parquet",
           lambda head: head.startswith(b"PAR1"))
def _read_canonical_parquet(path, on_invalid, cmap=None):
    try:
        frame = pd.read_parquet(path)
    except Exception as e:  # pyarrow raises several unrelated types for a corrupt file
        raise DataError(f"{str(path)!r} is not a readable Parquet file: {e}") from e
    names = list(frame.columns)
    cmap = _canonical_map(names, repr(str(path)))
    problems = Problems(Path(path), np.arange(1, len(frame) + 1), check_policy(on_invalid), where="row")
    if len(frame) == 0:
        raise DataError(f"{str(path)!r}: no data rows")
    cols = {}
    for q, c in cmap.columns.items():
        v = pd.to_numeric(frame[c], errors="coerce").to_numpy(np.float64, na_value=np.nan)
        problems.add_mask(~np.isfinite(v), q,
                          lambda i, c=c: f"{quote(frame[c].iloc[i])} is not a finite number")
        cols[q] = v
    strings = {c: frame[c].astype(str).tolist() for c in PROVENANCE}
    phi = pd.to_numeric(frame["phi_deg"], errors="coerce").to_numpy(np.float64, na_value=np.nan)
    table = assemble(cols, cmap, problems, str(path), check_phi=phi, extra=_provenance(strings, problems),
                     fix=_CANONICAL_FIX)
    return _finish(table, "canonical-parquet", path, names, names)


# --------------------------------------------------------------------------- NIST
_NIST_HEAD = ("lambda", "thetai", "phi", "thetar", "phir", "f_r11")
_NIST_FIX = {"wavelength": "The NIST format stores 'lambda' in µm: convert the column, or read the "
                           "file with format='columns' and a column map stating wavelength_unit.",
             "angle": "The NIST format stores degrees: if these are radians, read the file with "
                      "format='columns' and a column map stating angle_unit: rad."}


def _nist_sniff(head: bytes) -> bool:
    line = head.split(b"\n", 1)[0].decode("utf-8", "replace").strip().lstrip("\ufeff")
    names = [t.strip() for t in line.split(",")]
    return len(names) >= 6 and tuple(n if n != "phii" else "phi" for n in names[:6]) == _NIST_HEAD


@_register("nist-mueller-csv", "NIST full Mueller-matrix BRDF CSV (Germer 2017)", _nist_sniff)
def _read_nist(path, on_invalid, cmap=None):
    text = read_text(path, "goniometer file")
    names = [t.strip() for t in text.split("\n", 1)[0].split(",")]
    phi_i = "phii" if "phii" in names else "phi"
    cols = {"wavelength": "lambda", "theta_i": "thetai", "phi_i": phi_i, "theta_r": "thetar",
            "phi_r": "phir", "f00": "f_r11"}
    for e in ELEMENTS:
        name = f"f_r{int(e[1]) + 1}{int(e[2]) + 1}/f_r11"
        if name in names:
            cols[e] = name
    # NIST stores θi < 0 with φi = 0 for a source at azimuth 180° (data README): signed zenith
    cmap = ColumnMap(columns=cols, delimiter=",", signed_zenith=True, azimuth="source")
    parsed, problems, names, _ = _parse(path, cmap, on_invalid, text=text)
    table = assemble(parsed, cmap, problems, Path(path).name, fix=_NIST_FIX)
    return _finish(table, "nist-mueller-csv", path, names, cols.values())


# --------------------------------------------------------------------------- Scatterworks
_SW_NAMES = ["phi_i", "theta_i", "phi_o", "theta_o", "brdf"]
_SW_LAMBDA = re.compile(r"\blambda\s*=", re.IGNORECASE)
_SW_UNITS = {"nm": "nm", "um": "um", "µm": "um", "μm": "um"}
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_SW_FIX = {"wavelength": "Fix the header's 'lambda = <value> nm' line (units: nm, um), or read the "
                         "file with format='columns' and a constant wavelength.",
           "angle": "If so, read it with format='columns' and a column map stating angle_unit: rad."}


def _sw_sniff(head: bytes) -> bool:
    text = head.decode("utf-8", "replace")
    return any(line.lstrip("#").split() == _SW_NAMES for line in text.splitlines()
               if line.startswith("#"))


def _sw_value_unit(tail):
    """``("532", "nm")`` from the text after ``lambda =`` (``"532 nm."``, ``"532nm"``, ...); the
    value is validated by the caller."""
    tokens = [t.rstrip(".,;:") or t for t in tail.split()[:2]]  # "nm." ends a sentence
    first = tokens[0] if tokens else ""
    glued = re.fullmatch(r"(.*?)(nm|um|µm|μm)", first, re.IGNORECASE)  # "532nm"
    if glued:
        second = tokens[1] if len(tokens) > 1 else ""
        # "532nm um" states two units: keep both, so that the unit check refuses them
        unit = f"{glued.group(2)} {second}" if second.lower() in _SW_UNITS else glued.group(2)
        return glued.group(1), unit
    return first, tokens[1] if len(tokens) > 1 else ""


def _sw_wavelength(path, header):
    """(value, unit, where) from the one ``lambda = <value> <unit>`` header line."""
    found = [(n, c) for n, c in header if _SW_LAMBDA.search(c)]
    if len(found) != 1:
        lines = f" (lines {[n for n, _ in found][:8]})" if found else ""
        raise DataError(f"{str(path)!r}: expected one 'lambda = <value> nm' header line, found "
                        f"{len(found)}{lines}; read it with format='columns' and a constant "
                        f"wavelength")
    n, line = found[0]
    value, unit = _sw_value_unit(line[_SW_LAMBDA.search(line).end():])
    where = f"{str(path)!r}, line {n}: header {quote(line.strip())}"
    if not _NUMBER.fullmatch(value):
        raise DataError(f"{where}: {quote(value)} is not a number; expected 'lambda = <value> "
                        f"<unit>' such as 'lambda = 532 nm'. Fix the header line.")
    if not (np.isfinite(float(value)) and float(value) > 0):
        raise DataError(f"{where}: wavelength {quote(value)} is not a positive finite number. Fix "
                        f"the header line.")
    if unit.lower() not in _SW_UNITS and unit not in _SW_UNITS:
        raise DataError(f"{where}: wavelength unit {quote(unit)} is not allowed; valid: nm, um "
                        f"(or µm). Fix the header line.")
    return float(value), _SW_UNITS.get(unit, _SW_UNITS.get(unit.lower())), where


@_register("scatterworks-text", "Scatterworks goniometer text (phi = zenith, theta = azimuth)",
           _sw_sniff)
def _read_scatterworks(path, on_invalid, cmap=None):
    text = read_text(path, "goniometer file")
    header = [(n, line) for n, line in enumerate(text.split("\n"), start=1)
              if line.lstrip().startswith("#")]
    value, unit, where = _sw_wavelength(path, header)
    names_at = [n for n, line in header if line.strip().lstrip("#").split() == _SW_NAMES]
    if not names_at:
        raise DataError(f"{str(path)!r}: no '# {' '.join(_SW_NAMES)}' column header line; read it "
                        f"with format='columns' and a column map")
    # the header calls the zeniths phi and the azimuths theta: map them explicitly
    cmap = ColumnMap(columns={"theta_i": "phi_i", "phi_i": "theta_i", "theta_r": "phi_o",
                              "phi_r": "theta_o", "f00": "brdf"},
                     header="comment", wavelength=value, wavelength_unit=unit,
                     signed_zenith=True, azimuth="source")
    parsed, problems, names, _ = _parse(path, cmap, on_invalid, text=text,
                                        header_at=(names_at[0], list(_SW_NAMES)))
    table = assemble(parsed, cmap, problems, Path(path).name, wavelength_where=where, fix=_SW_FIX)
    return _finish(table, "scatterworks-text", path, names, cmap.columns.values())


# --------------------------------------------------------------------------- generic
_COLUMNS_FIX = {"wavelength": "Set the column map's wavelength_unit (nm or um) to the unit the numbers "
                              "are in, or convert the file.",
                "angle": "If so, set the column map's angle_unit to rad (or deg)."}


@_register("columns", "any delimited text described by a column map", None)
def _read_columns(path, on_invalid, cmap=None):
    if cmap is None:
        raise DataError(f"{str(path)!r}: format='columns' needs column_map= (a mapping or a YAML "
                        "file; see pbrdf_fit.io.column_map)")
    parsed, problems, names, _ = _parse(path, cmap, on_invalid)
    table = assemble(parsed, cmap, problems, Path(path).name, fix=_COLUMNS_FIX)
    return _finish(table, "columns", path, names, cmap.columns.values())


def _capped(name: str) -> str:
    """A format name as the registry's "unknown format" message may quote it (at most ~200 chars)."""
    return name if len(name) <= MAX_QUOTED else name[:MAX_QUOTED] + "..."


def detect_format(path) -> str:
    """Name of the one format whose signature matches ``path``; a DataError if none or several do."""
    path = check_path(path, "detect_format")
    try:
        if not path.is_file():
            raise DataError(f"goniometer file {str(path)!r} "
                            + ("is a folder, not a file" if path.is_dir() else "does not exist"))
        with open(path, "rb") as fh:
            head = fh.read(SNIFF_BYTES)
    except OSError as e:
        raise DataError(f"goniometer file {str(path)!r} could not be read: {e.strerror or e}") from e
    if not head:
        raise DataError(f"goniometer file {str(path)!r} is empty (0 bytes)")
    head = head.removeprefix(codecs.BOM_UTF8)  # a UTF-8 byte-order mark is not part of a signature
    hits = [f.name for f in GONIOMETER_FORMATS.values() if f.sniff is not None and f.sniff(head)]
    if len(hits) == 1:
        return hits[0]
    names = ", ".join(repr(f.name) for f in GONIOMETER_FORMATS.values())
    if not hits:
        read_text(path, "goniometer file")  # a binary or undecodable file says so first
        raise DataError(f"could not identify the format of {str(path)!r}: no format signature "
                        f"matched; pass format= (one of {names}), or format='columns' with a "
                        "column_map")
    raise DataError(f"{str(path)!r} matches several formats {hits}; pass format= explicitly")


def load_goniometer(path, format=None, *, column_map=None, on_invalid="raise") -> pd.DataFrame:
    """Load goniometer measurements as the canonical table (:mod:`pbrdf_fit.io.goniometer`).

    Parameters
    ----------
    path : str or Path
    format : str, optional
        A name in :data:`GONIOMETER_FORMATS`; ``None`` detects it by signature (``"columns"`` when
        ``column_map`` is given).
    column_map : mapping, YAML path or ColumnMap, optional
        Only with ``format="columns"``.
    on_invalid : {"raise", "drop"}
        Row-level problems (bad numbers, NaN, angles out of range, negative BRDF, duplicate
        geometries, ...) raise one :class:`DataError` listing them (default), or drop those rows
        with one :class:`~pbrdf_fit.errors.DataWarning` giving the count and lines. Unit problems
        (a wavelength outside 0.1–100 µm, radians above 2π) are file-level: a DataError under
        either policy.

    Returns
    -------
    pandas.DataFrame
        ``attrs`` holds ``format``, ``source``, ``uncertainty``, ``dropped_rows``, ``unmapped_columns``.

    Raises
    ------
    TypeError
        ``path`` is not a str or os.PathLike, or ``format`` is not a str.
    DataError, ConfigError
        A bad file (naming file, line and column) or a bad column map.
    """
    path = check_path(path, "load_goniometer")
    check_policy(on_invalid)
    if format is not None and not isinstance(format, str):
        raise TypeError(f"load_goniometer: format = {quote(format)} ({type(format).__name__}) is "
                        f"not a format name; pass one of {list(GONIOMETER_FORMATS)} or None")
    if format is None:
        format = "columns" if column_map is not None else detect_format(path)
    fmt = GONIOMETER_FORMATS.get_checked(_capped(format))
    if column_map is not None and fmt.name != "columns":
        raise DataError(f"column_map is only used with format='columns' (got format={fmt.name!r})")
    cmap = load_column_map(column_map) if column_map is not None else None
    return fmt.read(path, on_invalid, cmap)
