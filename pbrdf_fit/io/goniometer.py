"""Goniometer measurements as one canonical pandas table (angles in the DESIGN §3 convention).

Canonical table (one row per measured geometry and wavelength; also the project's CSV/Parquet schema,
:func:`write_goniometer` / formats ``"canonical-csv"``, ``"canonical-parquet"``):

============== ======= ===================================================================
column         unit    meaning
============== ======= ===================================================================
wavelength_um  µm      vacuum wavelength
theta_i_deg    deg     incidence zenith, [0, 90]
phi_i_deg      deg     azimuth of the direction *toward the source*, sample frame
theta_r_deg    deg     viewing zenith, [0, 90]
phi_r_deg      deg     azimuth of the viewing direction, sample frame
phi_deg        deg     scattering azimuth of the core, φ = φr − φi + 180° wrapped to (−180, 180];
                       φ = 0 is the specular (forward) side (DESIGN §3, SCATMECH)
f00            sr⁻¹    scalar BRDF F00, ≥ 0
f00_sigma      sr⁻¹    its 1σ uncertainty, > 0
m01 … m33      1       normalized Mueller elements F_ij/F00 (0-based indices), any subset, |m| ≤ 1.2
m01_sigma …    1       their 1σ uncertainties, > 0
source_line    —       line (or row) of the source file
source_file    —       source file name
============== ======= ===================================================================

The core angles of a row are θi = theta_i, θr = theta_r, φ = phi (:func:`table_geometry`).
Where the file gives no uncertainty, the column map's assumed values are used and
``table.attrs["uncertainty"]`` says so.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .._io_util import atomic_path
from ..errors import DataError
from ._text import Problems
from ._units import (UNIT_TO_UM, check_radian_azimuths, check_wavelengths, check_zeniths,
                     radian_like, warn_radians)
from .column_map import ELEMENTS, ColumnMap

__all__ = ["CANONICAL", "ELEMENT_TOLERANCE", "assemble", "element_columns", "table_geometry",
           "write_goniometer", "wrap_degrees"]

CANONICAL = ("wavelength_um", "theta_i_deg", "phi_i_deg", "theta_r_deg", "phi_r_deg", "phi_deg",
             "f00", "f00_sigma")
PROVENANCE = ("source_line", "source_file")
ELEMENT_TOLERANCE = 1.2  # |F_ij/F00| ≤ 1 for a physical Mueller matrix; noise may exceed it a little
ANGLE_TOL_DEG = 1e-9


def wrap_degrees(a):
    """Wrap angles in degrees to (−180, 180]."""
    w = np.mod(np.asarray(a, dtype=np.float64) + 180.0, 360.0) - 180.0
    return np.where(w == -180.0, 180.0, w)


def element_columns(table) -> list[str]:
    """The normalized Mueller element columns present in ``table`` (canonical order)."""
    return [e for e in ELEMENTS if e in table.columns]


def table_geometry(table):
    """Core geometry of each row: ``(theta_i, theta_r, phi, wavelength)`` in radians and µm."""
    rad = np.deg2rad
    return (rad(table["theta_i_deg"].to_numpy(np.float64)), rad(table["theta_r_deg"].to_numpy(np.float64)),
            rad(table["phi_deg"].to_numpy(np.float64)), table["wavelength_um"].to_numpy(np.float64))


def _unsign(theta, phi, signed):
    """(θ < 0, φ) → (|θ|, φ + 180°) where signed zeniths are allowed."""
    if not signed:
        return theta, phi
    neg = theta < 0
    return np.abs(theta), np.where(neg, phi + 180.0, phi)


def _directions(cols, cmap: ColumnMap, n):
    """Canonical (θi, φi, θr, φr) in degrees from the file's columns and conventions."""
    scale = np.rad2deg(1.0) if cmap.angle_unit == "rad" else 1.0
    ti = cols["theta_i"] * scale
    tr = cols["theta_r"] * scale
    if "phi_i" in cols:
        pi, pr = cols["phi_i"] * scale, cols["phi_r"] * scale
        if cmap.azimuth == "propagation":
            pi = pi + 180.0
        ti, pi = _unsign(ti, pi, cmap.signed_zenith)
        tr, pr = _unsign(tr, pr, cmap.signed_zenith)
    elif "phi" in cols:
        phi = cols["phi"] * scale + (180.0 if cmap.relative_azimuth == "backward" else 0.0)
        ti, p0 = _unsign(ti, np.full(n, 180.0), cmap.signed_zenith)
        pi = p0
        tr, pr = _unsign(tr, p0 - 180.0 + phi, cmap.signed_zenith)
    else:  # in-plane, signed viewing zenith
        forward = tr >= 0 if cmap.specular_side == "positive" else tr <= 0
        pi = np.full(n, 180.0)
        pr = np.where(forward, 0.0, 180.0)
        tr = np.abs(tr)
        ti, pi = _unsign(ti, pi, cmap.signed_zenith)
    return ti, wrap_degrees(pi), tr, wrap_degrees(pr)


def _check_range(problems, values, name, lo, hi, unit):
    bad = (values < lo) | (values > hi)
    problems.add_mask(bad, name, lambda i: f"{float(values[i])!r} {unit} is outside [{lo:g}, {hi:g}] {unit}")


def _check_units(cols, cmap: ColumnMap, problems: Problems, lam, wavelength_where, fix):
    """File-level unit sanity (:mod:`pbrdf_fit.io._units`): raises under either ``on_invalid``
    policy; rows already invalid (bad number, wrong width) are left to that policy."""
    path = repr(str(problems.path))
    ok = ~problems.bad_rows()
    if "wavelength" in cols:
        name = cmap.columns["wavelength"]
        check_wavelengths(np.where(ok, lam, np.nan), cmap.wavelength_unit,
                          lambda i: f"{path}, {problems.where} {problems.lines[i]}, column {name!r}",
                          fix["wavelength"])
    elif len(lam):
        where = wavelength_where or f"{path}: the column map's constant wavelength"
        check_wavelengths(lam[:1], cmap.wavelength_unit, lambda i: where, fix["wavelength"])
    if cmap.angle_unit == "rad":
        for q in ("theta_i", "theta_r"):
            check_zeniths(cols[q][ok], True, f"{path}, column {cmap.columns[q]!r} ({q})",
                          fix["angle"])
        for q in ("phi_i", "phi_r", "phi"):
            if q in cols:
                check_radian_azimuths(cols[q][ok], f"{path}, column {cmap.columns[q]!r} ({q})",
                                      fix["angle"])


def _warn_radians(cols, cmap: ColumnMap, problems: Problems, keep, fix):
    """Degrees whose every kept value is ≤ π/2 (not all 0): one DataWarning (``radians?``)."""
    if cmap.angle_unit != "deg" or not keep.any():
        return
    suspects = {}
    for q in ("theta_i", "theta_r"):
        top = radian_like(cols[q][keep])
        if top is not None:
            suspects[f"{cmap.columns[q]!r} ({q})"] = (top, int(np.isfinite(cols[q][keep]).sum()))
    warn_radians(repr(str(problems.path)), suspects, fix["angle"], stacklevel=5)


FIX = {"wavelength": "State the wavelength unit that the numbers are in (column map "
                     "wavelength_unit: nm or um; read with format='columns'), or convert the file.",
       "angle": "If so, read it with format='columns' and a column map stating angle_unit: rad "
                "(or: deg); otherwise convert the file."}


def assemble(cols: dict, cmap: ColumnMap, problems: Problems, source: str,
             check_phi: np.ndarray | None = None, extra: dict | None = None,
             wavelength_where: str | None = None, fix: dict | None = None) -> pd.DataFrame:
    """Canonical table from numeric columns (canonical quantity names) of one file.

    Validates every row (angles in range, F00 ≥ 0, sigmas > 0, |m| ≤ 1.2, no duplicate geometry)
    and raises or drops according to ``problems.on_invalid``. ``check_phi`` (canonical files) is a
    stored ``phi_deg`` column to verify against the azimuths.

    Unit sanity (:mod:`pbrdf_fit.io._units`) is file-level and raises under either policy: a
    wavelength outside 0.1–100 µm (``wavelength_where`` locates a constant wavelength, e.g. a
    header line), radian angles above 2π; degrees zeniths that all fit in π/2 warn (``radians?``).
    ``fix`` words what to do next for ``"wavelength"`` and ``"angle"`` (default :data:`FIX`).
    """
    fix = {**FIX, **(fix or {})}
    n = len(problems.lines)
    ti, pi, tr, pr = _directions(cols, cmap, n)
    to_um = UNIT_TO_UM[cmap.wavelength_unit]
    if "wavelength" in cols:
        lam = cols["wavelength"] * to_um
    else:
        lam = np.full(n, float(cmap.wavelength) * to_um)
    _check_units(cols, cmap, problems, lam, wavelength_where, fix)
    phi = wrap_degrees(pr - pi + 180.0)
    out = {"wavelength_um": lam, "theta_i_deg": ti, "phi_i_deg": pi, "theta_r_deg": tr,
           "phi_r_deg": pr, "phi_deg": phi}
    _check_range(problems, ti, "theta_i", 0.0, 90.0, "deg")
    _check_range(problems, tr, "theta_r", 0.0, 90.0, "deg")
    bad = ~(lam > 0) & np.isfinite(lam)
    problems.add_mask(bad, "wavelength", lambda i: f"{float(lam[i])!r} µm is not positive")
    if check_phi is not None:
        d = np.abs(wrap_degrees(check_phi - phi))
        problems.add_mask(d > 1e-6, "phi_deg", lambda i: f"{float(check_phi[i])!r} disagrees with "
                          f"phi_r_deg - phi_i_deg + 180 = {float(phi[i])!r}")
    f00 = cols["f00"]
    problems.add_mask(f00 < 0, "f00", lambda i: f"negative BRDF {float(f00[i])!r} 1/sr (allowed: >= 0)")
    out["f00"] = f00
    out["f00_sigma"] = _sigma(cols, "f00_sigma", cmap.f00_rel_sigma * np.abs(f00), problems)
    for e in ELEMENTS:
        if e not in cols:
            continue
        v = cols[e]
        sig = cols.get(f"{e}_sigma")
        if cmap.mueller == "absolute":
            with np.errstate(divide="ignore", invalid="ignore"):
                v = np.where(f00 > 0, v / f00, np.nan)
                sig = None if sig is None else np.where(f00 > 0, sig / f00, np.nan)
            problems.add_mask(~(f00 > 0) & np.isfinite(f00), e,
                              lambda i: "cannot normalize by F00 = 0")
        problems.add_mask(np.abs(v) > ELEMENT_TOLERANCE, e, lambda i: (
            f"normalized element {float(v[i])!r} is outside [-{ELEMENT_TOLERANCE}, {ELEMENT_TOLERANCE}]"))
        out[e] = v
        out[f"{e}_sigma"] = _sigma({f"{e}_sigma": sig} if sig is not None else {},
                                   f"{e}_sigma", np.full(n, cmap.m_sigma), problems)
    _check_duplicates(out, problems)
    out["source_line"] = np.asarray(problems.lines, dtype=np.int64)
    out["source_file"] = np.full(n, source, dtype=object)
    if extra:
        out.update(extra)
    keep = problems.finish()
    _warn_radians(cols, cmap, problems, keep, fix)
    table = pd.DataFrame(out)
    if not keep.all():
        table = table[keep].reset_index(drop=True)
    table["source_file"] = table["source_file"].astype(object)
    table.attrs["uncertainty"] = _uncertainty_note(cols, cmap)
    table.attrs["dropped_rows"] = int(n - len(table))
    return table


def _sigma(cols, name, default, problems):
    if name not in cols:
        return np.asarray(default, dtype=np.float64)
    s = cols[name]
    problems.add_mask(~(s > 0) & np.isfinite(s), name,
                      lambda i: f"uncertainty {float(s[i])!r} is not positive")
    return s


def _check_duplicates(out, problems):
    """Two rows with the same wavelength and geometry (to 1e-9 deg) are a problem on the later one."""
    key = np.column_stack([np.round(out[c] / ANGLE_TOL_DEG) for c in
                           ("wavelength_um", "theta_i_deg", "phi_i_deg", "theta_r_deg", "phi_r_deg")])
    ok = np.all(np.isfinite(key), axis=1)
    idx = np.flatnonzero(ok)
    if idx.size < 2:
        return
    _, first, inverse = np.unique(key[idx], axis=0, return_index=True, return_inverse=True)
    dup = np.flatnonzero(first[inverse.ravel()] != np.arange(idx.size))
    for j in dup:
        orig = idx[first[inverse.ravel()[j]]]
        problems.add(idx[j], "<geometry>", f"duplicates the geometry of {problems.where} "
                     f"{problems.lines[orig]}")


def _uncertainty_note(cols, cmap):
    notes = []
    if "f00_sigma" not in cols:
        notes.append(f"f00_sigma assumed {cmap.f00_rel_sigma:g} x f00 (no uncertainty column)")
    missing = [e for e in ELEMENTS if e in cols and f"{e}_sigma" not in cols]
    if missing:
        notes.append(f"element sigma assumed {cmap.m_sigma:g} for {', '.join(missing)}")
    return "; ".join(notes) or "from the file"


def canonical_order(table) -> list[str]:
    el = element_columns(table)
    return [*CANONICAL, *[c for e in el for c in (e, f"{e}_sigma")], *PROVENANCE]


def write_goniometer(table: pd.DataFrame, path) -> None:
    """Write a canonical table to ``.csv`` or ``.parquet`` (atomically; floats round-trip exactly)."""
    path = Path(path)
    missing = [c for c in (*CANONICAL, *PROVENANCE) if c not in table.columns]
    if missing:
        raise DataError(f"cannot write {str(path)!r}: table lacks canonical columns {missing}")
    cols = canonical_order(table)
    frame = table[cols]
    if path.suffix == ".parquet":
        with atomic_path(path) as tmp:
            frame.to_parquet(tmp, index=False)
    elif path.suffix == ".csv":
        names = frame["source_file"].astype(str)
        if names.str.contains("[\r\n]").any():
            raise DataError(f"cannot write {str(path)!r}: a source_file name contains a line break")
        # shortest exact float text; source_file is last so it may contain commas (read with maxsplit)
        body = frame.drop(columns="source_file").to_csv(
            index=False, header=False, float_format=lambda x: repr(float(x)), lineterminator="\n")
        lines = [f"{a},{b}" for a, b in zip(body.splitlines(), names)]
        with atomic_path(path) as tmp:
            tmp.write_text("\n".join([CSV_MAGIC, ",".join(cols), *lines]) + "\n", encoding="utf-8")
    else:
        raise DataError(f"cannot write {str(path)!r}: suffix {path.suffix!r} is not allowed; "
                        "use .csv or .parquet")


CSV_MAGIC = "# pbrdf_fit goniometer table, schema 1 (see pbrdf_fit.io.goniometer)"
