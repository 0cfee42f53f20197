"""The ``pbrdf-fit`` command line.

Exit codes: 0 ok, 1 the material failed its tests, 2 bad input (one line on stderr naming the file,
key or parameter), 3 an unexpected error (one line naming a log file with the traceback),
130 interrupted (Ctrl-C; re-run the same command to resume).
"""

from __future__ import annotations

import argparse
import sys
import warnings

from ._version import __version__
from .errors import PbrdfError

__all__ = ["main"]

# Third-party warnings that say nothing about the user's run, silenced for the CLI only (by message
# and category; a library user still sees them): arviz 0.2x announces its 1.0 refactor on import.
_QUIET_WARNINGS = [
    (r"\s*ArviZ is undergoing a major refactor", FutureWarning, r"arviz(\.|$)"),
]


def _plain(text: str) -> str:
    """Docstring text for the terminal: double-backquoted RST literals become plain words."""
    return text.replace("``", "")


def _cmd_demo(args) -> int:
    from .demo import run_demo

    paths = run_demo(args.out)
    print(f"pbrdf-fit demo: wrote {paths['plot']} and {paths['table']}")
    return 0


def _cmd_presets(args) -> int:
    from .models.presets import PRESETS, model

    for name, preset in PRESETS.items():
        m = model(name)
        print(f"{name}: parameters {list(m.parameter_names)}")
        if args.verbose:
            print("   " + preset.doc.strip().replace("\n", "\n   "))
    return 0


def _cmd_run(args) -> int:
    from .run import run

    summary = run(args.config, progress=not args.no_progress, fresh=args.fresh)
    return int(summary["exit_code"])


def _cmd_validate(args) -> int:
    from .run import check_run

    cfg = check_run(args.config).cfg     # the very checks run makes before any work
    print(f"pbrdf-fit validate: {args.config} is valid (run {cfg['name']!r}, output {cfg['output']})")
    return 0


def _cmd_check(args) -> int:
    from .spectral.material_file import check_material_file

    sd = None
    if args.dhr:
        from .io import load_dhr_spectrum

        sd = load_dhr_spectrum(args.dhr, format=args.dhr_format, theta_i_deg=args.theta_lab)
    report, agreement, cross = check_material_file(args.material, dhr=sd,
                                                   constituent=args.constituent, cross_checks=True)
    print(report.summary())
    if agreement:
        print(f"sphere agreement at θ = {agreement['theta_lab_deg']:g}°: χ²/n "
              f"{agreement['chi2_per_point']:.3g}, max |Δ| {agreement['max_abs_diff']:.3g} "
              f"at {agreement['worst_wavelength_um']:g} µm")
    ran = "; ".join(f"{k}: {v}" for k, v in cross.items())
    print(f"pbrdf-fit check: {args.material}: {'PASS' if report.passed else 'FAIL'}"
          + (f" ({ran})" if ran else ""))
    return 0 if report.passed else 1


def _cmd_init(args) -> int:
    from pathlib import Path

    from ._io_util import write_text_atomic
    from .errors import ConfigError
    from .starter import starter_config

    path = Path(args.path)
    if path.exists() and not args.force:
        raise ConfigError(f"{path}: exists; choose another path or pass --force")
    options = {}
    for item in args.option or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"--option {item!r}: expected KEY=VALUE (YAML value)")
        import yaml

        options[key] = yaml.safe_load(value)
    text = starter_config(args.name or path.stem, args.preset, options,
                          goniometer=args.goniometer or ["goniometer.csv"], dhr=args.dhr)
    write_text_atomic(path, text)
    print(f"pbrdf-fit init: wrote {path}; edit the data paths and priors, then "
          f"'pbrdf-fit validate {path}'")
    return 0


def _cmd_report(args) -> int:
    from pathlib import Path

    from .report import ReportInputs, write_report
    from .run import run_folder_lock

    with run_folder_lock(args.run):
        inputs = ReportInputs.from_run_folder(args.run)
        # RUN/report.html, not the run file's output: a copied or moved run folder reports in place
        path, info = write_report(inputs, args.out or Path(args.run) / "report.html")
    print(f"pbrdf-fit report: wrote {path}"
          + (f" (figures not drawn: {', '.join(info['failed'])})" if info["failed"] else ""))
    return 0


def _cmd_export(args) -> int:
    from .run import export_from_folder

    paths = export_from_folder(args.run, out=args.out, force=args.force, formats=args.format)
    print("pbrdf-fit export: wrote " + ", ".join(str(p) for p in paths.values()))
    return 0


def _cmd_render(args) -> int:
    from pathlib import Path

    from .spectral.material_file import load_material
    from .scene import load_scene_spec, render, write_scene

    spec = load_scene_spec(args.scene)
    material, _ = load_material(args.material)
    images = render(material, spec)
    out = Path(args.out) if args.out else Path(args.material).parent / "scenes" / spec.name
    paths = write_scene(images, out)
    print(f"pbrdf-fit render: {spec.name} ({', '.join(spec.effects)}, {spec.polarization}) → {out} "
          f"({len(paths)} files; counts {images.counts})")
    return 0


def _cmd_batch(args) -> int:
    from .batch import catalogue_from_configs, load_catalogue, run_batch
    from .config import read_yaml
    from .errors import ConfigError

    first = read_yaml(args.inputs[0], what="catalogue or run file")
    if isinstance(first, dict) and "materials" in first:
        if len(args.inputs) > 1:
            raise ConfigError(f"{args.inputs[0]} is a catalogue; give it alone, not with other files")
        cat = load_catalogue(args.inputs[0], output=args.out, scheduler=args.scheduler,
                             workers=args.workers)
    else:
        cat = catalogue_from_configs(args.inputs, args.out or "batch", scheduler=args.scheduler,
                                     workers=args.workers)
    summary = run_batch(cat, serial=args.serial, progress=not args.no_progress)
    c = summary["counts"]
    return 0 if c["failed"] == 0 and c["passed"] == len(cat.materials) else 1


def _cmd_plan(args) -> int:
    from .plan import plan_run_folder

    from .errors import ConfigError

    try:
        theta = [float(x) for x in args.theta.split(",")] if args.theta else None
    except ValueError as e:
        raise ConfigError(f"--theta = {args.theta!r}: expected comma-separated angles in degrees") from e
    groups = [g.strip() for g in args.targets.split(",")] if args.targets else None
    rec = plan_run_folder(args.run, instrument=args.instrument, n=args.n, seed=args.seed,
                          groups=groups, theta_deg=theta)
    top = rec["rows"][0] if rec["rows"] else None
    first = (f"; first: θi {top['theta_i_deg']:g}°, θr {top['theta_r_deg']:g}°, φ {top['phi_deg']:g}° "
             f"at {top['wavelength_um']:g} µm (informs {top['informs']})") if top else ""
    print(f"pbrdf-fit plan: {len(rec['rows'])} measurements ranked from {rec['n_candidates']} "
          f"reachable candidates ({rec['posterior_source']}){first}; wrote "
          f"{args.run}/plan/plan.csv, plan.json and {len(rec['figures'])} figure(s); "
          f"'pbrdf-fit report {args.run}' adds the plan to the report")
    return 0


def _cmd_audit(args) -> int:
    from .audit import audit_materials, parse_index_range

    summary = audit_materials(args.paths, out=args.out, constituent=args.constituent,
                              index_literature=parse_index_range(args.index) if args.index else None,
                              scheduler=args.scheduler, workers=args.workers, serial=args.serial,
                              images=not args.no_images, progress=not args.no_progress)
    c = summary["counts"]
    return 0 if c["pass"] == c["total"] else 1


COMMANDS = {"audit": _cmd_audit, "batch": _cmd_batch, "plan": _cmd_plan, "demo": _cmd_demo, "render": _cmd_render, "presets": _cmd_presets, "run": _cmd_run, "validate": _cmd_validate,
            "check": _cmd_check, "init": _cmd_init, "report": _cmd_report, "export": _cmd_export}


def _dask_options(parser, serial_help):
    """--scheduler, --workers, --serial, --no-progress: the options of every verb that runs its
    tasks on the batch engine (pbrdf_fit.batch.engine.run_tasks)."""
    parser.add_argument("--scheduler", default=None, help="address of a running Dask scheduler "
                        "(tcp://host:8786); default: a local cluster")
    parser.add_argument("--workers", type=int, default=None, help="local cluster: worker "
                        "processes (default: one per core)")
    parser.add_argument("--serial", action="store_true", help=serial_help)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="pbrdf-fit", description=_plain(__doc__),
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="evaluate presets and write a plot (the current main job)")
    d.add_argument("--out", default="reports/demo", help="output folder (default reports/demo)")
    r = sub.add_parser("run", help="the main job: load, fit, check, interpolate, export (a YAML run)")
    r.add_argument("config", help="run configuration (YAML; see configs/)")
    r.add_argument("--no-progress", action="store_true", help="no progress bars")
    mode = r.add_mutually_exclusive_group()
    mode.add_argument("--resume", dest="fresh", action="store_false", default=False,
                      help="reuse the MAP and continue the sampler chain saved in the output "
                      "folder by an earlier run of the same problem (the default)")
    mode.add_argument("--fresh", dest="fresh", action="store_true",
                      help="ignore (delete) the saved MAP and chain and start over")
    v = sub.add_parser("validate", help="check a run configuration without running it")
    v.add_argument("config")
    c = sub.add_parser("check", help="suitability tests T0-T3 on an exported material (NAME.mat)")
    c.add_argument("material")
    c.add_argument("--dhr", help="sphere DHR spectrum for T1 and the sphere agreement")
    c.add_argument("--dhr-format", default=None, help="its format (pf.DHR_FORMATS; default detected)")
    c.add_argument("--theta-lab", type=float, default=None, help="its incidence angle (deg)")
    c.add_argument("--constituent", default=None, help="refractive-index page for T0 (e.g. Al)")
    i = sub.add_parser("init", help="write a commented starter run file")
    i.add_argument("path", nargs="?", default="run.yaml")
    i.add_argument("--preset", default="priest_germer_shadowed", help="model preset (pbrdf-fit presets)")
    i.add_argument("--option", action="append", help="model option KEY=VALUE (YAML), repeatable")
    i.add_argument("--goniometer", action="append", help="goniometer file(s)")
    i.add_argument("--dhr", help="sphere DHR spectrum")
    i.add_argument("--name", help="run name (default: the file's stem)")
    i.add_argument("--force", action="store_true", help="overwrite an existing file")
    rp = sub.add_parser("report", help="(re)write the HTML report of a finished run folder")
    rp.add_argument("run")
    rp.add_argument("--out", default=None, help="report path (default RUN/report.html)")
    rn = sub.add_parser("render", help="render a check scene (YAML scene spec) of an exported material")
    rn.add_argument("material", help="NAME.mat")
    rn.add_argument("scene", help="scene spec (YAML; see pbrdf_fit.scene)")
    rn.add_argument("--out", default=None, help="folder (default: next to the material, scenes/NAME)")
    e = sub.add_parser("export", help="(re)export the material files of a finished run folder")
    e.add_argument("run")
    e.add_argument("--out", default=None, help="folder (default: the run folder)")
    e.add_argument("--force", action="store_true", help="export a material that fails its tests "
                   "(recorded as forced in the files)")
    e.add_argument("--format", action="append", choices=["dirsig", "mitsuba"], default=None,
                   help="dirsig (.mat/.params/.ems/.json) or mitsuba (measured_polarized .pbsdf + "
                   ".pbsdf.json); repeat for both (default: the run file's export.formats, else dirsig)")
    b = sub.add_parser("batch", help="fit a catalogue of materials on Dask (local cluster or --scheduler)")
    b.add_argument("inputs", nargs="+", help="a catalogue file (YAML with 'materials:') or run files")
    b.add_argument("--out", default=None, help="output folder (default: the catalogue's 'output', "
                   "or ./batch for run files)")
    _dask_options(b, "run the materials one by one in this process, without Dask")
    a = sub.add_parser("audit", help="T0-T3 on materials this project did not fit: material "
                       "tables (CSV/YAML), .mat or .params files, folders of them")
    a.add_argument("paths", nargs="+", help="material tables (.csv, .yaml: one row per material "
                   "and wavelength; see pbrdf_fit.audit.sources), .mat, .params or folders")
    a.add_argument("--out", default="audit", help="output folder (default ./audit): audit.csv, "
                   "audit.json, audit.html, images/")
    a.add_argument("--constituent", default=None, help="refractive-index page for T0 of the file "
                   "inputs (a table names its own per material)")
    a.add_argument("--index", default=None, help="literature range for T0 of the file inputs, "
                   "e.g. n=1.33:1.38,k=0:0.001")
    a.add_argument("--no-images", action="store_true", help="draw no emission-DoLP pictures")
    _dask_options(a, "audit in this process, without Dask")
    pl = sub.add_parser("plan", help="rank the measurements to make next (geometries at the laser "
                        "lines) for a finished run folder")
    pl.add_argument("run", help="a finished run folder")
    pl.add_argument("--instrument", default=None, help="instrument file (YAML: reachable angles, "
                    "in-plane or not, bistatic gap, laser lines, noise; see pbrdf_fit.plan)")
    pl.add_argument("--n", type=int, default=10, help="how many measurements (default 10)")
    pl.add_argument("--seed", type=int, default=0, help="seed of the draws used (default 0)")
    pl.add_argument("--targets", default=None, help="what to make more certain: a comma-separated "
                    "subset of dhr, bound, emission_dolp, verdict (default all)")
    pl.add_argument("--theta", default=None, help="target angles in degrees, comma-separated "
                    "(default 0,20,40,50,60,65,70,75,80,82.5,85,87.5,89.9)")
    s = sub.add_parser("presets", help="list the named model presets and their parameters")
    s.add_argument("-v", "--verbose", action="store_true", help="print each preset's equations")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from ._jax import enable_compile_cache, enable_x64

    enable_x64()
    enable_compile_cache()
    try:
        with warnings.catch_warnings():
            for message, category, module in _QUIET_WARNINGS:
                warnings.filterwarnings("ignore", message=message, category=category, module=module)
            return COMMANDS[args.command](args)
    except PbrdfError as e:
        text = " ".join(str(e).split())
        if len(text) > 2000:
            text = text[:2000] + "... (cut)"
        print(f"pbrdf-fit {args.command}: error: {text}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        _interrupted(args)
        return 130
    except Exception as e:          # not a bad input: a bug or an environment failure
        return _unexpected(args, e)


def _log_folder(e):
    import tempfile
    from pathlib import Path

    out = getattr(e, "pbrdf_output", None)
    if out is not None and Path(out).is_dir():
        return Path(out)
    return Path(tempfile.mkdtemp(prefix="pbrdf-fit-"))


def _unexpected(args, e) -> int:
    """Exit 3 with one line; the traceback goes to ``pbrdf-fit-error.log`` in the run's output
    folder (a new temporary folder before there is one)."""
    import traceback

    try:
        log = _log_folder(e) / "pbrdf-fit-error.log"
        log.write_text(f"pbrdf-fit {' '.join(sys.argv[1:]) or args.command}\n"
                       + "".join(traceback.format_exception(e)), encoding="utf-8")
        where = f"traceback in {log}"
    except OSError as write_error:
        where = f"the log file could not be written ({write_error})"
    text = " ".join(f"{type(e).__name__}: {e}".split())
    text = text if len(text) <= 200 else text[:200] + "..."
    print(f"pbrdf-fit {args.command}: unexpected error ({text}); {where}. Please report it.",
          file=sys.stderr)
    return 3


def _interrupted(args):
    print(f"pbrdf-fit {args.command}: interrupted; nothing half-written was left. Run the same "
          "command again to resume (the MAP and the saved sampler steps are reused).",
          file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
