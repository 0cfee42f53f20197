"""Regenerate the golden material export (tests/golden/paint.*) — run only when the format changes
on purpose, and say so in the commit:  python tests/golden/make_golden.py"""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parents[1]))

import pbrdf_fit as pf  # noqa: E402
from material_case import build  # noqa: E402

from pbrdf_fit.io.material_dirsig import export_material  # noqa: E402

if __name__ == "__main__":
    pf.enable_x64()
    mat, report, spec = build(HERE)
    export_material(HERE, "paint", mat, report, model_spec=spec, version="golden")
    (HERE / "paint.json").unlink()  # the sidecar holds timings-free but long tables: not frozen
    print("wrote", sorted(p.name for p in HERE.glob("paint.*")))
