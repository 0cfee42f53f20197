"""One self-contained HTML report per run: inline CSS, images as data URIs, no script, no request.

The page carries a Content-Security-Policy that forbids every fetch except ``data:`` images, so a
report opened from an archive years later shows exactly what was written. Rendering uses a Jinja2
environment with auto-escaping (file names, config values and error messages are text, never HTML).
"""

from __future__ import annotations

import base64
import datetime as _dt
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import jinja2
import numpy as np

from .._io_util import write_text_atomic
from .._version import __version__
from ..config import dump_config
from .figures import FIGURES, to_data_uri

__all__ = ["write_report", "render_report"]

_ENV = jinja2.Environment(loader=jinja2.PackageLoader("pbrdf_fit.report", "templates"),
                          autoescape=jinja2.select_autoescape(["html", "j2"]),
                          undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)


def _fmt(x, digits=4):
    if x is None:
        return "—"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not np.isfinite(v):
        return str(v)
    return f"{v:.{digits}g}"


_ENV.filters["fmt"] = _fmt


def _parameter_rows(res):
    post = res.idata.posterior if res.idata is not None and "posterior" in res.idata.groups() else None
    rows = []
    for p in res.parameters:
        name, wl = p["parameter"], p.get("wavelength_um")
        vals = res.map_params[name]
        j = 0 if wl is None else res.wavelengths.index(wl)
        row = {"label": p["label"], "unit": p["unit"], "prior": p["prior"], "map": vals[j],
               "mean": None, "sd": None, "q05": None, "q95": None}
        if post is not None and name in post:
            v = post[name].values
            v = v[..., j] if v.ndim == 3 else v
            row.update(mean=float(v.mean()), sd=float(v.std()), q05=float(np.quantile(v, 0.05)),
                       q95=float(np.quantile(v, 0.95)))
        rows.append(row)
    return rows


def _timing_rows(summary):
    rows = []
    t = dict(summary.get("timings", {}))
    comp = t.pop("compile_s", None)
    if isinstance(comp, dict):
        for k, v in comp.items():
            rows.append((f"compile: {k}", v))
    for k, v in t.items():
        if isinstance(v, (int, float)):
            rows.append((k.replace("_s", ""), v))
    return rows


def _scene_images(scenes):
    out = []
    for name, info in scenes.items():
        imgs = []
        for kind, path in info.get("png", {}).items():
            p = Path(path)
            if p.exists():
                imgs.append({"kind": kind, "uri": "data:image/png;base64,"
                             + base64.b64encode(p.read_bytes()).decode("ascii")})
        out.append({"name": name, "caption": info.get("caption", ""), "images": imgs,
                    "meta": {k: v for k, v in info.get("meta", {}).items()}})
    return out


def _figures(inputs, progress):
    """(sections, seconds per figure, failed): every figure of :data:`FIGURES` drawn in order.
    The ``prepare`` of those that have one runs first, on a worker thread, while the figures
    before them draw; a figure's seconds count its wait for them."""
    with ThreadPoolExecutor(1, thread_name_prefix="pbrdf-report") as pool:
        prepared = {key: pool.submit(fig.prepare, inputs) for key, fig in FIGURES.items()
                    if fig.prepare is not None}
        return _draw(inputs, prepared, progress)


def _draw(inputs, prepared, progress):
    sections, seconds, failed = {}, {}, {}
    for key, fig in FIGURES.items():
        t0 = time.perf_counter()
        caption = fig.caption
        try:
            f = fig.make(inputs, prepared[key].result()) if key in prepared else fig.make(inputs)
            if isinstance(f, tuple):            # (figure, what this drawing adds to the caption)
                f, extra = f
                caption = f"{caption} {extra}"
        except Exception as exc:  # one broken picture must not cost the whole report
            failed[key] = f"{type(exc).__name__}: {exc}"
            f = None
        seconds[key] = time.perf_counter() - t0
        if f is not None:
            sections.setdefault(fig.section, []).append(
                {"key": key, "title": fig.title, "caption": caption, "uri": to_data_uri(f)})
        if progress is not None:
            progress(key)
    return sections, seconds, failed


def render_report(inputs, progress=None) -> tuple[str, dict]:
    """(HTML text, info) of the report for ``inputs`` (a ReportInputs).

    ``info`` has ``seconds`` (per figure) and ``failed`` (figure key → error message); a figure that
    cannot be drawn is named at the top of the report instead of costing the whole report.
    """
    res, summary = inputs.result, inputs.summary
    sections, seconds, failed = _figures(inputs, progress)
    suit = summary["suitability"]
    html = _ENV.get_template("report.html.j2").render(
        name=inputs.name, passed=summary["passed"], exit_code=summary.get("exit_code"),
        state=summary.get("verdict", "pass" if summary["passed"] else "fail"),
        headline=summary.get("headline", "PASS" if summary["passed"] else "FAIL"),
        created=_dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        version=__version__,
        model=res.model_spec, wavelengths=res.wavelengths, map=res.map,
        parameters=_parameter_rows(res), tests=suit["tests"],
        draws=res.draw_checks,
        recommendation=summary.get("recommendation"), approach=summary.get("approach"),
        agreement=summary.get("sphere_agreement"),
        convergence=res.convergence or {}, sampling=res.sampling,
        ppc=res.ppc, likelihood=res.likelihood, integrals=res.integrals,
        timings=_timing_rows(summary), sections=sections, failed=failed,
        scenes=_scene_images(inputs.scenes), exported=summary.get("exported"),
        export_error=summary.get("export_error"), config_text=dump_config(inputs.cfg),
        data_summary=res.data_summary, plan=inputs.plan)
    return html, {"seconds": seconds, "failed": failed}


def write_report(inputs, path=None, progress=None) -> tuple[Path, dict]:
    """Write the report of ``inputs`` to ``path`` (default ``<output>/report.html``) atomically;
    returns (path, info) as :func:`render_report`."""
    path = Path(path) if path is not None else Path(inputs.cfg["output"]) / "report.html"
    html, info = render_report(inputs, progress=progress)
    write_text_atomic(path, html)
    return path, info
