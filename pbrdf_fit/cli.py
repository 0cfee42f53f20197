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


COMMANDS = {"demo": _cmd_demo, "presets": _cmd_presets}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="pbrdf-fit", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="evaluate presets and write a plot (the current main job)")
    d.add_argument("--out", default="reports/demo", help="output folder (default reports/demo)")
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
