"""The ``pbrdf-fit`` command line. Exit codes: 0 ok, 1 material failed its tests, 2 bad input."""

from __future__ import annotations

import argparse
import sys

from .errors import PbrdfError

__all__ = ["main"]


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

    summary = run(args.config, progress=not args.no_progress)
    return int(summary["exit_code"])


def _cmd_validate(args) -> int:
    from .config import load_config

    cfg = load_config(args.config)
    print(f"pbrdf-fit validate: {args.config} is valid (run {cfg['name']!r}, output {cfg['output']})")
    return 0


COMMANDS = {"demo": _cmd_demo, "presets": _cmd_presets, "run": _cmd_run, "validate": _cmd_validate}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="pbrdf-fit", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="evaluate presets and write a plot (the current main job)")
    d.add_argument("--out", default="reports/demo", help="output folder (default reports/demo)")
    r = sub.add_parser("run", help="the main job: load, fit, check, interpolate, export (a YAML run)")
    r.add_argument("config", help="run configuration (YAML; see configs/)")
    r.add_argument("--no-progress", action="store_true", help="no progress bars")
    v = sub.add_parser("validate", help="check a run configuration without running it")
    v.add_argument("config")
    s = sub.add_parser("presets", help="list the named model presets and their parameters")
    s.add_argument("-v", "--verbose", action="store_true", help="print each preset's equations")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from ._jax import enable_compile_cache, enable_x64

    enable_x64()
    enable_compile_cache()
    try:
        return COMMANDS[args.command](args)
    except PbrdfError as e:
        print(f"pbrdf-fit {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
