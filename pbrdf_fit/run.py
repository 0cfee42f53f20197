"""The main job: load → fit → check → interpolate spectrally → export, from one run file.

``pf.run(path)`` and ``pbrdf-fit run PATH`` do the same. Everything lands in the run's output
folder: ``resolved_config.yaml`` (written first; re-running from it repeats the run), ``map.json``
(the MAP, reused when the same problem is run again), ``chain.h5`` (the sampler's resumable
backend), ``fit.nc`` (the :class:`~pbrdf_fit.fit.FitResult`), ``scenes/`` (check renders),
``report.html`` (the self-contained diagnostic report), ``summary.json`` (verdict, suitability
table, timings) and the material files of :func:`pbrdf_fit.export_material`. The exit code is 0
when the material passes its tests and is exported, 1 when it fails them (nothing exported unless
``export.force``), 2 for bad input.

An interrupted run (Ctrl-C) leaves no half-written file (every file is written atomically and the
material's ``.mat`` last); running the same configuration again reuses the MAP and continues the
sampler from its last saved step.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from ._io_util import write_text_atomic
from .checks.suitability import SuitabilityReport, TestResult
from .config import dump_config, load_config, resolve
from .errors import ModelError

__all__ = ["run"]


def _load_data(cfg):
    from .io import load_dhr_spectrum, load_goniometer

    d = cfg["data"]
    tables = [load_goniometer(p, format=d["format"], column_map=d["column_map"],
                              on_invalid=d["on_invalid"]) for p in d["goniometer"]]
    sd = None
    if d["dhr"].get("path"):
        kw = {k: v for k, v in d["dhr"].items() if k != "path" and v is not None}
        sd = load_dhr_spectrum(d["dhr"]["path"], on_invalid=d["on_invalid"], **kw)
    return tables, sd


def _preflight(cfg):
    """Model and parameter declarations are checked before anything is written."""
    from .errors import ConfigError
    from .fit.parameters import parameter_from_dict
    from .models import model as build

    m = cfg["model"]
    model = build(m["preset"], **{k: tuple(v) if isinstance(v, list) else v
                                  for k, v in m["options"].items()})
    names = set(model.parameter_names)
    missing, unknown = sorted(names - set(cfg["parameters"])), sorted(set(cfg["parameters"]) - names)
    if missing or unknown:
        raise ConfigError(f"parameters: model {m['preset']!r} has parameters {sorted(names)}; "
                          f"missing {missing}, unknown {unknown}")
    for k, v in cfg["parameters"].items():
        parameter_from_dict(k, v)
    return _scene_specs(cfg)


def _scene_specs(cfg):
    from .scene import scene_spec_from_dict

    specs = [scene_spec_from_dict(d, where=f"scenes[{i}]") for i, d in enumerate(cfg["scenes"])]
    names = [s.name for s in specs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        from .errors import ConfigError

        raise ConfigError(f"scenes: names must be unique; repeated {dup}")
    return specs


def _check_scene_range(specs, tables, wavelengths):
    """Scenes render the interpolated material, which does not extrapolate: their wavelengths
    must lie in the fit's range (checked before the fit, so a typo costs nothing)."""
    import numpy as np

    from .errors import ConfigError

    lines = np.asarray(wavelengths if wavelengths else
                       np.unique(np.concatenate([t["wavelength_um"].to_numpy() for t in tables])), float)
    lo, hi = float(lines.min()), float(lines.max())
    for i, spec in enumerate(specs):
        bad = [w for w in spec.wavelengths_um if not lo - 1e-9 <= w <= hi + 1e-9]
        if bad:
            raise ConfigError(f"scenes[{i}] ({spec.name}): wavelengths {bad} µm lie outside the fit's "
                              f"reference range [{lo:g}, {hi:g}] µm; the material does not extrapolate")


def _render_scenes(specs, material, out, echo, progress=False):
    from tqdm import tqdm

    from .scene import render, write_scene

    scenes = {}
    for spec in tqdm(specs, desc="scenes", leave=False, disable=not progress or not specs):
        t = time.perf_counter()
        images = render(material, spec)
        paths = write_scene(images, out / "scenes" / spec.name)
        scenes[spec.name] = json.loads(paths["scene.json"].read_text(encoding="utf-8"))
        echo(f"[scene {spec.name}] {', '.join(spec.effects)} ({spec.polarization}) rendered in "
             f"{time.perf_counter() - t:.1f} s → {out / 'scenes' / spec.name}")
    return scenes


def _export(cfg, out, material, report, res, sd, force):
    from .io.material_dirsig import export_material

    return export_material(out, cfg["name"], material, report, model_spec=res.model_spec,
                           material_id=cfg["export"]["material_id"], force=force,
                           posterior=res.convergence,
                           provenance=[*cfg["data"]["goniometer"],
                                       *([cfg["data"]["dhr"]["path"]] if sd is not None else [])],
                           draws=res.suitability.get("draws"))


def export_from_folder(folder, out=None, force=False) -> dict:
    """Export the material of a finished run folder again (e.g. ``force`` after a failed test, or
    into another folder); the tests recorded by the run decide, nothing is re-fitted."""
    from .report import ReportInputs

    inputs = ReportInputs.from_run_folder(folder)
    tests = SuitabilityReport([TestResult(**t) for t in inputs.summary["suitability"]["tests"]])
    return _export(inputs.cfg, Path(out) if out else Path(folder), inputs.material, tests,
                   inputs.result, inputs.dhr, force)


def _table(summary) -> str:
    """The end-of-run table: parameters at each reference λ, time per step, files written."""
    wl = summary.get("wavelengths") or []
    rows = [("parameter", *[f"{w:g} µm" for w in wl])]
    for k, v in summary["map_params"].items():
        rows.append((k, *[f"{x:.5g}" for x in v]))
    width = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, width)) for r in rows]
    t = summary["timings"]
    steps = [(k[:-2], v) for k, v in t.items() if k.endswith("_s") and isinstance(v, (int, float))]
    lines.append("time (s): " + ", ".join(f"{k} {v:.1f}" for k, v in steps))
    files = list((summary.get("exported") or {}).values())
    if summary.get("report"):
        files.append(summary["report"]["path"])
    if files:
        lines.append("written: " + ", ".join(files))
    return "\n".join(lines)


def run(config, progress=True, echo=print) -> dict:
    """Run the main job described by ``config`` (a path or a mapping); returns the summary."""
    from .fit import fit
    from .spectral import check_material, interpolate, recommend

    cfg = load_config(config) if isinstance(config, (str, Path)) else resolve(config)
    specs = _preflight(cfg)
    t0 = time.perf_counter()
    steps = {}
    tables, sd = _load_data(cfg)          # bad data or scene wavelengths: nothing is written
    steps["load_s"] = time.perf_counter() - t0
    _check_scene_range(specs, tables, cfg["data"]["wavelengths"])
    out = Path(cfg["output"])
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "resolved_config.yaml", dump_config(cfg))
    echo(f"[{cfg['name']}] loaded {sum(len(t) for t in tables)} goniometer rows"
         + (f" and a {len(sd.wavelength_um)}-point DHR spectrum" if sd is not None else ""))
    m, f = cfg["model"], cfg["fit"]
    sampler = False if f["sampler"] is False else dict(f["sampler"])
    res = fit(tables, m["preset"], cfg["parameters"], model_options=m["options"],
              wavelengths=cfg["data"]["wavelengths"], dhr=sd,
              dhr_theta_deg=cfg["data"]["dhr"].get("theta_i_deg"), likelihood=f["likelihood"],
              optimizer=f["optimizer"], sampler=sampler, n_check_draws=f["n_check_draws"],
              seed=cfg["seed"], progress=progress, map_checkpoint=out / "map.json",
              backend_path=None if sampler is False else out / "chain.h5")
    res.save(out / "fit.nc")
    steps["fit_s"] = time.perf_counter() - t0 - steps["load_s"]
    echo(res.summary())
    model = res.model()
    ref_wl, ref_p = res.wavelengths, res.map_params
    t1 = time.perf_counter()
    sp = cfg["spectral"]
    if sp["approach"] == "recommend":
        rec = recommend(model, ref_wl, ref_p, sd, negative_gain=sp["negative_gain"])
        approach = rec["choice"]
        material = rec["approaches"][approach]["material"]
        mat_report = rec["approaches"][approach]["report"]
        agreement = rec["approaches"][approach]["agreement"]
        echo(rec["why"])
        for line in rec["reasons"]:
            echo("  " + line)
    else:
        approach = sp["approach"]
        material = interpolate(model, ref_wl, ref_p, approach, dhr=sd, negative_gain=sp["negative_gain"])
        mat_report, agreement = check_material(material, sd)
        rec = None
    steps["spectral_s"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    scenes = _render_scenes(specs, material, out, echo, progress)
    if specs:
        steps["scenes_s"] = time.perf_counter() - t1
    fit_tests = [TestResult(**t) for t in res.suitability["map"]["tests"] if t["name"].startswith(("T0", "T1"))]
    report = SuitabilityReport(fit_tests + list(mat_report.results))
    exported, export_error = None, None
    if cfg["export"]["enabled"]:
        try:
            exported = {k: str(v) for k, v in _export(cfg, out, material, report, res, sd,
                                                       cfg["export"]["force"]).items()}
        except ModelError as e:
            export_error = str(e)
    summary = {
        "name": cfg["name"], "passed": report.passed, "approach": approach,
        "recommendation": None if rec is None else {"choice": rec["choice"], "why": rec["why"],
                                                    "reasons": rec["reasons"]},
        "suitability": report.to_dict(), "sphere_agreement": agreement,
        "wavelengths": list(res.wavelengths),
        "fit_feasible": res.feasible, "map_termination": res.map["termination"],
        "scenes": {k: v.get("summary") for k, v in scenes.items()},
        "sampler_resumed_from": (res.sampling or {}).get("resumed_from"),
        "draw_checks": res.suitability.get("draws"), "map_params": res.map_params, "exported": exported,
        "export_error": export_error, "timings": {**steps, **res.timings,
                                                  "total_s": time.perf_counter() - t0},
        "exit_code": 0 if report.passed and (exported or not cfg["export"]["enabled"]) else 1,
    }
    if cfg["report"]["enabled"]:
        from .report import FIGURES, ReportInputs, write_report

        t2 = time.perf_counter()
        inputs = ReportInputs(cfg=cfg, tables=tables, dhr=sd, result=res, material=material,
                              summary=summary, scenes=scenes)
        from tqdm import tqdm

        with tqdm(total=len(FIGURES), desc="report figures", leave=False, disable=not progress) as bar:
            path, info = write_report(inputs, out / "report.html", progress=lambda key: bar.update())
        summary["report"] = {"path": str(path), "failed_figures": info["failed"],
                             "figure_s": info["seconds"]}
        summary["timings"]["report_s"] = time.perf_counter() - t2
        summary["timings"]["total_s"] = time.perf_counter() - t0
        echo(f"[{cfg['name']}] report: {path}")
    from ._json import jsonable as _jsonable

    write_text_atomic(out / "summary.json", json.dumps(_jsonable(summary), indent=1) + "\n")
    echo(report.summary())
    echo(_table(summary))
    echo(f"[{cfg['name']}] {'PASS' if report.passed else 'FAIL'}; results in {out}"
         + ("" if exported else f" (not exported: {export_error})" if export_error else ""))
    return summary
