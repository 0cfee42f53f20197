"""Regenerate the frozen SCATMECH reference tables in this folder.

Run from the repository root with pySCATMECH installed (``make setup-test``):

    .venv/bin/python tests/reference/make_scatmech_reference.py

Writes ``scatmech_fresnel.csv`` and ``scatmech_brdf.csv.gz``: every Mueller element at full
double precision (repr), the geometry in radians, and the case name (see scatmech_cases.py).
Source: NIST SCATMECH through pySCATMECH (version recorded in scatmech_version.txt).
"""

import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import scatmech_cases as sc  # noqa: E402

ELEMS = [f"m{i}{j}" for i in range(4) for j in range(4)]
SEED = 20261213


def main():
    rows = []
    for kind, indices in (("R", sc.FRESNEL_INDICES), ("T", sc.TRANSMISSION_INDICES)):
        for N in indices:
            for deg in sc.FRESNEL_ANGLES_DEG:
                th = np.radians(deg)
                M = sc.scatmech_fresnel(N, th, kind)
                rows.append(dict(kind=kind, n=complex(N).real, k=complex(N).imag, theta=th,
                                 **dict(zip(ELEMS, M.ravel()))))
    pd.DataFrame(rows).to_csv(HERE / "scatmech_fresnel.csv", index=False, float_format="%.17g")

    rng = np.random.default_rng(SEED)
    frames = []
    for case in sc.BRDF_CASES:
        g = sc.geometries(rng)
        M = sc.scatmech_brdf(case, g).reshape(len(g), 16)
        df = pd.DataFrame(M, columns=ELEMS)
        df.insert(0, "phi", g[:, 2])
        df.insert(0, "theta_r", g[:, 1])
        df.insert(0, "theta_i", g[:, 0])
        df.insert(0, "case", case["name"])
        frames.append(df)
    pd.concat(frames).to_csv(HERE / "scatmech_brdf.csv.gz", index=False, float_format="%.17g")
    (HERE / "scatmech_version.txt").write_text(f"pySCATMECH {version('pySCATMECH')}\n")
    print(f"wrote {len(rows)} Fresnel rows and {sum(len(f) for f in frames)} BRDF rows")


if __name__ == "__main__":
    main()
