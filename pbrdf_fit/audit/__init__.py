"""``pbrdf-fit audit``: the suitability tests on materials this project did not fit.

The paper's use case: community material databases hold pBRDF parameter sets that predict
emission more than 100% polarized, or DHR above 1 at grazing angles. :func:`audit_materials` reads material
tables, exported ``.mat`` files and hand-written ``.params`` files (:mod:`.sources`), runs T0
(where a constituent or a literature range is given), T2 and T3 over θ ∈ [0°, 89.9°] and each
material's wavelength range (:mod:`.check`), one Dask task per material on the batch engine
(:func:`pbrdf_fit.batch.engine.run_tasks`: a local cluster by default, ``scheduler`` for a real
one, ``serial`` for none), and writes ``audit.csv``, ``audit.json`` and ``audit.html`` with the
verdict and worst values (value, θ, λ) of every material and an emission-DoLP sphere image of
every failure (:mod:`.summary`). Bad rows and files are listed with their reasons; they never stop
the audit.

>>> summary = pf.audit_materials(["materials.csv", "exports/"], out="audit")      # doctest: +SKIP
>>> summary["counts"]                                                   # doctest: +SKIP
{'pass': 3, 'fail': 4, 'bad': 2, 'error': 0, 'total': 9}
"""

from __future__ import annotations

import time
from pathlib import Path

from ..errors import ConfigError
from .check import IMAGE_SIZE, audit_item
from .sources import AuditItem, Rejected, read_sources
from .summary import write_audit

__all__ = ["audit_materials", "audit_item", "read_sources", "AuditItem", "Rejected", "parse_index_range"]


def _lost(item, error):
    return {"name": item.name, "source": item.source, "kind": item.kind, "status": "error",
            "reason": f"{type(error).__name__}: {error}"}


def _rejected_records(rejected, items):
    """One ``bad`` record per material (or file) that was rejected while reading."""
    audited = {it.name for it in items}
    groups = {}
    for b in rejected:
        key = b.material or b.source
        if key in audited:
            continue
        groups.setdefault(key, []).append(b)
    return [{"name": key, "source": bs[0].source if len(bs) == 1 else "; ".join(b.source for b in bs),
             "kind": "table" if bs[0].material else "file", "status": "bad",
             "reason": " | ".join(b.reason for b in bs)} for key, bs in groups.items()]


def audit_materials(paths, out="audit", *, name=None, constituent=None, index_literature=None,
          scheduler=None, workers=None, serial=False, client=None, images=True,
          image_size=IMAGE_SIZE, progress=True, cache_dir=None, echo=print) -> dict:
    """Audit the materials in ``paths`` (tables, ``.mat``, ``.params``, folders); returns the
    summary written to ``out/audit.json`` (``counts``, ``materials``, ``rejected``, ``paths``).

    ``constituent`` / ``index_literature`` (``{"n": [lo, hi], "k": [lo, hi]}``) give T0 for the
    file inputs; a table gives its own per material. ``images=False`` draws no pictures."""
    if isinstance(paths, (str, Path)):
        paths = [paths]
    if not paths:
        raise ConfigError("audit: no input given; pass material tables, .mat or .params files, "
                          "or folders of them")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"audit: output {str(out)!r} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    items, rejected = read_sources(paths, constituent=constituent, index_literature=index_literature)
    cache = None if cache_dir is None else str(cache_dir)
    from ..batch.engine import run_tasks

    records, engine = run_tasks(audit_item, items,
                                args=(str(out / "images") if images else None, cache, image_size),
                                lost=_lost, serial=serial, client=client, scheduler=scheduler,
                                workers=workers, progress=progress, desc="audit",
                                status=lambda r: r["status"])
    records += _rejected_records(rejected, items)
    wall = time.perf_counter() - t0
    summary = write_audit(out, name or out.name, records, rejected, engine, wall)
    c = summary["counts"]
    for r in records:
        if r["status"] in ("bad", "error"):
            echo(f"[{r['name']}] {r['status'].upper()}: {r['reason']}")
    echo(f"pbrdf-fit audit: {c['total']} materials: {c['pass']} pass, {c['fail']} fail, "
         f"{c['bad']} bad, {c['error']} errors in {wall:.1f} s; {summary['paths']['html']}")
    return summary


def parse_index_range(text) -> dict:
    """``"n=1.33:1.38,k=0:0.001"`` → ``{"n": [1.33, 1.38], "k": [0.0, 0.001]}`` (the CLI's
    ``--index``); a ConfigError naming the bad part."""
    out = {}
    for part in str(text).split(","):
        key, sep, rng = part.strip().partition("=")
        lo, sep2, hi = rng.partition(":")
        try:
            if not sep or not sep2 or key.strip() not in ("n", "k"):
                raise ValueError
            lo, hi = float(lo), float(hi)
        except ValueError:
            raise ConfigError(f"--index {text!r}: {part.strip()!r} is not n=LOW:HIGH or "
                              "k=LOW:HIGH") from None
        if not lo <= hi:
            raise ConfigError(f"--index {text!r}: {key.strip()} range {lo:g}:{hi:g} has lower > upper")
        out[key.strip()] = [lo, hi]
    if "n" not in out:
        raise ConfigError(f"--index {text!r}: the range of n is required (k is optional)")
    return out
