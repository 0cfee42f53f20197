"""The audit's outputs: ``audit.json`` (every record, every rejected row), ``audit.csv`` (one row
per material) and ``audit.html`` (the same table, with each failure's emission-DoLP picture),
each written atomically."""

from __future__ import annotations

import base64
import json
import os
import time
from pathlib import Path

import jinja2

from .._io_util import atomic_path, write_text_atomic
from .._json import jsonable
from .._version import __version__
from ..batch.summary import format_cell

__all__ = ["write_audit", "COLUMNS", "TESTS", "STATUSES"]

_ENV = jinja2.Environment(loader=jinja2.PackageLoader("pbrdf_fit.audit", "templates"),
                          autoescape=jinja2.select_autoescape(["html", "j2"]),
                          undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)
_ENV.filters["fmt"] = format_cell

TESTS = ("T0", "T2", "T3")
STATUSES = ("pass", "fail", "bad", "error")
COLUMNS = (["material", "status", "failed"]
           + [f"{t}_{k}" for t in TESTS for k in ("passed", "worst", "theta_deg", "wavelength_um")]
           + ["wavelength_min_um", "wavelength_max_um", "preset", "options", "approach", "image",
              "source", "reason", "seconds"])


def _csv_row(rec, root):
    tests = rec.get("tests") or {}
    spec = rec.get("model") or {}
    wr = rec.get("wavelength_range_um") or [None, None]
    row = {"material": rec["name"], "status": rec["status"], "failed": " ".join(rec.get("failed", [])),
           "wavelength_min_um": wr[0], "wavelength_max_um": wr[1],
           "preset": spec.get("preset", ""), "options": json.dumps(spec.get("options") or {}) if spec else "",
           "approach": rec.get("approach", ""),
           "image": os.path.relpath(rec["image"], root) if rec.get("image") else "",
           "source": rec["source"], "reason": rec.get("reason", ""), "seconds": rec.get("seconds")}
    for t in TESTS:
        x = tests.get(t) or {}
        row.update({f"{t}_passed": x.get("passed"), f"{t}_worst": x.get("worst_value"),
                    f"{t}_theta_deg": x.get("theta_deg"), f"{t}_wavelength_um": x.get("wavelength_um")})
    return row


def _thumb(path):
    try:
        return "data:image/png;base64," + base64.b64encode(Path(path).read_bytes()).decode("ascii")
    except OSError:
        return None


def write_audit(out, name, records, rejected, engine, wall_s) -> dict:
    """Write the three files into ``out``; returns the summary (what ``audit.json`` holds)."""
    import pandas as pd

    out = Path(out)
    counts = {s: sum(r["status"] == s for r in records) for s in STATUSES}
    counts["total"] = len(records)
    rate = len(records) / wall_s * 3600.0 if wall_s > 0 else None
    paths = {k: str(out / f"audit.{k}") for k in ("json", "csv", "html")}
    summary = {"audit": name, "toolkit_version": __version__, "engine": engine,
               "wall_s": wall_s, "materials_per_hour": rate, "counts": counts,
               "written": time.strftime("%Y-%m-%d %H:%M:%S"), "materials": records,
               "rejected": [b.to_dict() for b in rejected], "paths": paths}
    with atomic_path(paths["csv"]) as tmp:
        pd.DataFrame([_csv_row(r, out) for r in records], columns=COLUMNS).to_csv(tmp, index=False)
    rows = []
    for r in records:
        spec = r.get("model") or {}
        rows.append({**r, "tests": r.get("tests") or {}, "failed": r.get("failed") or [],
                     "notes": r.get("notes") or [], "reason": r.get("reason", ""),
                     "wavelength_range_um": r.get("wavelength_range_um"),
                     "model_text": (f"{spec['preset']} {json.dumps(spec.get('options') or {})}"
                                    if spec else ""),
                     "thumb": _thumb(r["image"]) if r.get("image") else None,
                     "image_rel": os.path.relpath(r["image"], out) if r.get("image") else ""})
    html = _ENV.get_template("audit.html.j2").render(
        name=name, rows=rows, rejected=summary["rejected"], counts=counts, engine=engine,
        written=summary["written"], version=__version__, wall_s=wall_s, rate=rate, tests=TESTS)
    write_text_atomic(paths["html"], html)
    write_text_atomic(paths["json"], json.dumps(jsonable(summary), indent=1) + "\n")
    return summary
