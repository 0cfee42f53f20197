"""The catalogue summary: ``catalogue.json`` (every record), ``catalogue.csv`` (one row per
material) and ``catalogue.html`` (the same table, linking each material's report). Written
atomically after every batch, from the records of that batch (finished, cached and failed)."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import jinja2

from .._io_util import atomic_path, write_text_atomic
from .._json import jsonable

__all__ = ["write_summary", "summary_rows", "COLUMNS", "format_cell"]

_ENV = jinja2.Environment(loader=jinja2.PackageLoader("pbrdf_fit.batch", "templates"),
                          autoescape=jinja2.select_autoescape(["html", "j2"]),
                          undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)

TESTS = ("T1", "T2", "T3")
COLUMNS = (["material", "status", "verdict", "approach"] + [f"{t}_worst" for t in TESTS]
           + [f"{t}_passed" for t in TESTS]
           + ["draw_pass_fraction", "task_s", "fit_s", "sample_s", "report", "folder", "error"])


def _row(rec, root: Path) -> dict:
    worst = rec.get("worst") or {}
    t = rec.get("timings") or {}
    report = rec.get("report")
    row = {"material": rec["name"], "status": rec["status"],
           "verdict": "" if rec["status"] == "failed" else ("PASS" if rec.get("passed") else "FAIL"),
           "approach": rec.get("approach") or "",
           **{f"{k}_worst": (worst.get(k) or {}).get("value") for k in TESTS},
           **{f"{k}_passed": (worst.get(k) or {}).get("passed") for k in TESTS},
           "draw_pass_fraction": rec.get("draw_pass_fraction"),
           "task_s": t.get("task_s"), "fit_s": t.get("fit_s"), "sample_s": t.get("sample_s"),
           "report": os.path.relpath(report, root) if report else "",
           "folder": os.path.relpath(rec["folder"], root), "error": rec.get("error") or ""}
    return row


def summary_rows(records, root) -> list[dict]:
    return [_row(r, Path(root)) for r in records]


def format_cell(x):
    """A table cell: blank for None, yes/no for booleans, 4 significant digits for floats."""
    if x is None or x == "":
        return ""
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


_ENV.filters["fmt"] = format_cell


def write_summary(catalogue, records, engine) -> dict:
    import pandas as pd

    root = catalogue.output
    rows = summary_rows(records, root)
    counts = {s: sum(r["status"] == s for r in records) for s in ("done", "cached", "failed")}
    counts["passed"] = sum(bool(r.get("passed")) for r in records if r["status"] != "failed")
    paths = {k: str(root / f"catalogue.{k}") for k in ("json", "csv", "html")}
    summary = {"catalogue": catalogue.name, "source": catalogue.source, "engine": engine,
               "counts": counts, "written": time.strftime("%Y-%m-%d %H:%M:%S"),
               "materials": records, "paths": paths}
    with atomic_path(paths["csv"]) as tmp:
        pd.DataFrame(rows, columns=COLUMNS).to_csv(tmp, index=False)
    html = _ENV.get_template("catalogue.html.j2").render(
        name=catalogue.name, rows=rows, columns=COLUMNS, counts=counts, engine=engine,
        written=summary["written"], tests=TESTS)
    write_text_atomic(paths["html"], html)
    write_text_atomic(paths["json"], json.dumps(jsonable(summary), indent=1) + "\n")
    return summary
