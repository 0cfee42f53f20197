"""What ``pbrdf-fit audit`` reads: material tables, exported materials and hand-written parameter files.

Every input becomes :class:`AuditItem` s (one per material) or :class:`Rejected` entries (a row
or file that cannot be audited, with the reason). Nothing raises for bad content: a stranger's
table with one broken row still gets every other material audited, and the broken row is listed.

**Material table** (``.csv``, or ``.yaml``/``.yml`` holding a list of rows or ``{rows: [...]}``):
one row per material and wavelength. Columns:

``material`` (required)
    The material's name (a plain file name: it names its image files).
``wavelength_um`` (required)
    > 0; the material is audited over [min, max] of its rows (linear interpolation of its
    modelled BRDF between them: approach I).
``preset`` (required), ``options`` (optional)
    ``pf.model(preset, **options)``; ``options`` is a YAML/JSON mapping, e.g.
    ``{bulk: [lambertian]}``. The same in every row of a material.
``constituent`` (optional)
    A refractive-index database page (``Al``, ``SiO2``, ``main/Al/Rakic``): T0 compares the rows'
    ``n`` and ``k`` with it.
``n_lit_min``, ``n_lit_max``, ``k_lit_min``, ``k_lit_max`` (optional)
    A literature range for T0 instead (for indices the database lacks, e.g. PTFE).
every other column
    A model parameter (``n``, ``k``, ``sigma``, ``alpha``, ``rho_L`` …); empty where the row's
    model does not have it. A value given for a parameter the model lacks is an error, not
    ignored.

**Files**: ``NAME.mat`` (an export of this project, or any ``MATERIAL_ENTRY`` in its syntax with
the ``.params`` and ``.ems`` it names; checked against its sidecar when there is one) and
``NAME.params`` alone (hand-written, no ``.mat``, no sidecar). A folder stands for the ``.mat``
files in it (recursively) and the ``.params`` files no ``.mat`` beside them names. T0 for files
comes from the audit's ``constituent`` / ``index_literature`` arguments.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .._io_util import unsafe_name_reason
from ..errors import PbrdfError
from ..io._text import quote

__all__ = ["AuditItem", "Rejected", "read_sources", "TABLE_COLUMNS", "TABLE_SUFFIXES",
           "LITERATURE_COLUMNS"]

TABLE_SUFFIXES = (".csv", ".yaml", ".yml")
LITERATURE_COLUMNS = ("n_lit_min", "n_lit_max", "k_lit_min", "k_lit_max")
#: the table columns that are not model parameters
TABLE_COLUMNS = ("material", "wavelength_um", "preset", "options", "constituent", *LITERATURE_COLUMNS)
_PER_MATERIAL = ("preset", "options", "constituent", *LITERATURE_COLUMNS)


@dataclass
class AuditItem:
    """One material to audit: either a table material (model spec, reference parameters) or a
    file (``path``: a ``.mat`` loaded with its cross-checks, or a lone ``.params``)."""

    name: str
    source: str
    kind: str                                   # "table", "mat" or "params"
    path: str | None = None
    model_spec: dict | None = None
    reference_wavelengths: list = field(default_factory=list)
    reference_params: dict = field(default_factory=dict)
    constituent: str | None = None
    index_literature: dict | None = None        # {"n": [lo, hi], "k": [lo, hi]}


@dataclass
class Rejected:
    """A row, material or file that cannot be audited, and why."""

    source: str
    reason: str
    material: str | None = None

    def to_dict(self) -> dict:
        return {"source": self.source, "material": self.material, "reason": self.reason}


def read_sources(paths, *, constituent=None, index_literature=None):
    """(items, rejected) of every path: tables, ``.mat``, ``.params`` and folders of them."""
    items, rejected = [], []
    for raw in paths:
        path = Path(raw)
        if path.is_dir():
            found = _folder_files(path)
            if not found:
                rejected.append(Rejected(str(path), "folder holds no .mat or .params file"))
            for f in found:
                items.append(_file_item(f, constituent, index_literature))
        elif not path.is_file():
            rejected.append(Rejected(str(path), "no such file or folder"))
        elif path.suffix.lower() in TABLE_SUFFIXES:
            got, bad = _read_table(path)
            items += got
            rejected += bad
        elif path.suffix.lower() in (".mat", ".params"):
            items.append(_file_item(path, constituent, index_literature))
        else:
            rejected.append(Rejected(str(path), f"unknown kind of input {path.suffix!r}; allowed "
                                     f"a table ({', '.join(TABLE_SUFFIXES)}), a .mat, a .params "
                                     "or a folder of them"))
    _unique_names(items)
    return items, rejected


def _file_item(path, constituent, literature):
    return AuditItem(name=path.stem, source=str(path), kind=path.suffix.lower()[1:], path=str(path),
                     constituent=constituent, index_literature=literature)


def _folder_files(folder):
    mats = sorted(folder.rglob("*.mat"))
    named = set()
    for m in mats:
        named |= {m.with_suffix(".params").resolve()}
        named |= _named_params(m)
    lone = [p for p in sorted(folder.rglob("*.params")) if p.resolve() not in named]
    return mats + lone


def _named_params(mat):
    """The ``.params`` a ``.mat`` names (best effort: a broken .mat is reported when audited)."""
    try:
        for line in mat.read_text(encoding="utf-8", errors="replace").splitlines():
            key, sep, value = line.partition("=")
            if sep and key.strip() == "PARAMETER_FILE":
                return {(mat.parent / value.strip()).resolve()}
    except OSError:
        pass
    return set()


def _unique_names(items):
    """Two materials of one name would share their image files: the later ones are renamed
    ``name~2`` … and the rename is not silent (their source says so)."""
    seen = {}
    for it in items:
        if it.name in seen:
            seen[it.name] += 1
            it.name = f"{it.name}~{seen[it.name]}"
            it.source += " (renamed: the name was already taken)"
        else:
            seen[it.name] = 1


# ------------------------------------------------------------------------------------ tables
def _rows(path):
    """[(where, {column: text or value})] of a table, or raise TableError."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise _TableError(f"cannot be read as UTF-8 text ({e})") from e
    if path.suffix.lower() == ".csv":
        lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
        if not lines:
            raise _TableError("is empty (no header line)")
        reader = csv.reader(io.StringIO("\n".join(lines)))
        header = [h.strip() for h in next(reader)]
        _check_header(header)
        # line numbers: count only the lines kept, then map back to the file's numbering
        numbers = [i for i, ln in enumerate(text.splitlines(), start=1)
                   if ln.strip() and not ln.lstrip().startswith("#")]
        out = []
        for j, cells in enumerate(reader, start=1):
            where = f"line {numbers[j]}"
            if len(cells) != len(header):
                out.append((where, _TableError(f"has {len(cells)} cells, the header {len(header)}")))
                continue
            out.append((where, {h: c.strip() for h, c in zip(header, cells)}))
        return out
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise _TableError(f"is not valid YAML ({' '.join(str(e).split())})") from e
    if isinstance(data, dict) and set(data) == {"rows"}:
        data = data["rows"]
    if not isinstance(data, list):
        raise _TableError("must hold a list of rows (mappings), or {rows: [...]}")
    out = []
    for j, row in enumerate(data, start=1):
        if not isinstance(row, dict):
            out.append((f"row {j}", _TableError(f"is a {type(row).__name__}, not a mapping")))
            continue
        out.append((f"row {j}", {str(k): v for k, v in row.items()}))
    return out


class _TableError(Exception):
    pass


def _check_header(header):
    missing = [c for c in ("material", "wavelength_um", "preset") if c not in header]
    if missing:
        raise _TableError(f"has no column {', '.join(repr(c) for c in missing)} (header "
                          f"{quote(header)}); required: material, wavelength_um, preset")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise _TableError(f"repeats the column(s) {dup}")


def _empty(v):
    return v is None or (isinstance(v, str) and not v.strip())


def _number(column, v):
    if isinstance(v, bool):
        raise _TableError(f"{column} = {v!r} is not a number")
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise _TableError(f"{column} = {quote(v)} is not a number") from None
    if not math.isfinite(x):
        raise _TableError(f"{column} = {quote(v)} is not finite")
    return x


def _options(v):
    if _empty(v):
        return {}
    if isinstance(v, str):
        try:
            v = yaml.safe_load(v)
        except yaml.YAMLError as e:
            raise _TableError(f"options = {quote(v)} is not a YAML mapping ({' '.join(str(e).split())})") from None
    if not isinstance(v, dict):
        raise _TableError(f"options = {quote(v)} is not a mapping (e.g. {{bulk: [lambertian]}})")
    return v


def _parse_row(row):
    """{material, wavelength_um, per-material keys, params} of one row, or raise _TableError."""
    name = row.get("material")
    name = name.strip() if isinstance(name, str) else name
    why = unsafe_name_reason(name) if not _empty(name) else "is empty"
    if why:
        raise _TableError(f"material = {quote(name)} {why}")
    if _empty(row.get("preset")) or not isinstance(row["preset"], str):
        raise _TableError(f"material {name!r}: preset = {quote(row.get('preset'))}; a preset name "
                          "is required (pbrdf-fit presets)")
    wl = _number("wavelength_um", row.get("wavelength_um"))
    if wl <= 0:
        raise _TableError(f"wavelength_um = {wl!r}; allowed > 0 µm")
    out = {"material": name, "wavelength_um": wl, "preset": row["preset"].strip(),
           "options": _options(row.get("options")),
           "constituent": None if _empty(row.get("constituent")) else str(row["constituent"]).strip()}
    for c in LITERATURE_COLUMNS:
        out[c] = None if _empty(row.get(c)) else _number(c, row[c])
    out["params"] = {k: _number(k, v) for k, v in row.items()
                     if k not in TABLE_COLUMNS and not _empty(v)}
    return out


def _read_table(path):
    try:
        rows = _rows(path)
    except _TableError as e:
        return [], [Rejected(str(path), f"table {e}")]
    materials, rejected, broken = {}, [], {}
    for where, row in rows:
        src = f"{path}, {where}"
        try:
            if isinstance(row, _TableError):
                raise row
            r = _parse_row(row)
        except _TableError as e:
            name = row.get("material") if isinstance(row, dict) else None
            name = name.strip() if isinstance(name, str) and name.strip() else None
            rejected.append(Rejected(src, str(e), name))
            if name:
                broken.setdefault(name, []).append(where)
            continue
        materials.setdefault(r["material"], []).append((where, r))
    items = []
    for name, rows_ in materials.items():
        if name in broken:
            rejected.append(Rejected(f"{path}, {', '.join(w for w, _ in rows_)}",
                                     f"not audited: its row(s) at {', '.join(broken[name])} are "
                                     "invalid (see above); auditing the rest of it would hide them",
                                     name))
            continue
        try:
            items.append(_table_item(path, name, rows_))
        except _TableError as e:
            rejected.append(Rejected(f"{path}, {', '.join(w for w, _ in rows_)}", str(e), name))
    for name in broken:
        if name not in materials:
            rejected.append(Rejected(str(path), "not audited: every row of it is invalid (see above)",
                                     name))
    return items, rejected


def _table_item(path, name, rows):
    first_where, first = rows[0]
    for where, r in rows[1:]:
        for key in _PER_MATERIAL:
            if r[key] != first[key]:
                raise _TableError(f"its rows disagree on {key}: {quote(first[key])} ({first_where}) "
                                  f"against {quote(r[key])} ({where}); one material has one model")
    rows = sorted(rows, key=lambda wr: wr[1]["wavelength_um"])
    wls = [r["wavelength_um"] for _, r in rows]
    for (w1, a), (w2, b) in zip(rows, rows[1:]):
        if a["wavelength_um"] == b["wavelength_um"]:
            raise _TableError(f"wavelength {a['wavelength_um']:g} µm is given twice ({w1}, {w2})")
    spec = {"preset": first["preset"], "options": first["options"]}
    model = _model(spec)
    names = tuple(model.parameter_names)
    params = {k: [] for k in names}
    for where, r in rows:
        extra = sorted(set(r["params"]) - set(names))
        if extra:
            given = ", ".join(f"{k} = {r['params'][k]:g}" for k in extra)
            raise _TableError(f"{where}: {given} "
                              f"given, but preset {spec['preset']!r} with these options has only "
                              f"the parameters {list(names)}")
        missing = [k for k in names if k not in r["params"]]
        if missing:
            raise _TableError(f"{where}: parameter(s) {missing} of preset {spec['preset']!r} are "
                              "empty; every row needs every parameter of its model")
        for k in names:
            try:
                model.parameters[k].check(r["params"][k], where=f"material {name!r} at {where}")
            except PbrdfError as e:
                raise _TableError(str(e)) from None
            params[k].append(r["params"][k])
    return AuditItem(name=name, source=f"{path}, {', '.join(w for w, _ in rows)}", kind="table",
                     model_spec=spec, reference_wavelengths=wls, reference_params=params,
                     constituent=first["constituent"], index_literature=_literature(first))


def _model(spec):
    from ..models import from_spec

    try:
        return from_spec(spec)
    except (PbrdfError, TypeError, ValueError) as e:
        raise _TableError(f"model {quote(spec)}: {' '.join(str(e).split())}") from None


def _literature(r):
    out = {}
    for p in ("n", "k"):
        lo, hi = r[f"{p}_lit_min"], r[f"{p}_lit_max"]
        if (lo is None) != (hi is None):
            raise _TableError(f"{p}_lit_min and {p}_lit_max go together; one of them is empty")
        if lo is not None:
            if hi < lo:
                raise _TableError(f"{p}_lit_min = {lo:g} > {p}_lit_max = {hi:g}")
            out[p] = [lo, hi]
    if out and "n" not in out:
        raise _TableError("a literature range needs n_lit_min and n_lit_max (k is optional)")
    if out and r["constituent"]:
        raise _TableError("give either a constituent or a literature range for T0, not both")
    return out or None
