"""The embedded sample datasets load and agree with their documented ground truth (data/README.md)."""

import json
from pathlib import Path

import numpy as np
import pytest

import pbrdf_fit as pf
from pbrdf_fit.io import element_columns, table_geometry

DATA = Path(__file__).resolve().parents[1] / "data"
MATERIALS = ["white_paint", "aluminium", "black_lwir_paint"]


def _truth(name):
    return json.loads((DATA / name / "truth.json").read_text())


def _params_at(truth, lam):
    anchors = sorted((float(k), v) for k, v in truth["anchors_um"].items())
    x = np.log([a for a, _ in anchors])
    table = np.array([v for _, v in anchors])
    return {p: float(np.interp(np.log(lam), x, table[:, j])) for j, p in enumerate(truth["parameters"])}


@pytest.mark.parametrize("name", MATERIALS)
def test_goniometer_samples_match_their_ground_truth(name):
    truth = _truth(name)
    model = pf.model(truth["preset"], **{k: tuple(v) if isinstance(v, list) else v
                                         for k, v in truth["options"].items()})
    lines = set()
    for fname in (f for f in truth["files"] if f.startswith("goniometer")):
        table = pf.load_goniometer(DATA / name / fname)
        assert table.attrs["format"] == "canonical-csv" and table.attrs["dropped_rows"] == 0
        lines |= set(table["wavelength_um"])
        polarimetric = set(table["wavelength_um"]) <= set(truth["mueller_lines_um"])
        assert bool(element_columns(table)) == polarimetric
        for lam, g in table.groupby("wavelength_um"):
            ti, tr, ph, _ = table_geometry(g)
            F = np.asarray(pf.mueller_brdf(model, _params_at(truth, lam), ti, tr, ph, lam))
            z = (g["f00"].to_numpy() - F[:, 0, 0]) / g["f00_sigma"].to_numpy()
            # the documented noise model: reduced chi-square of F00 near 1, no 6-sigma outlier
            assert 0.6 < np.mean(z**2) < 1.6 and np.abs(z).max() < 6, (name, lam, np.mean(z**2))
            for e in element_columns(g):
                i, j = int(e[1]), int(e[2])
                r = (g[e].to_numpy() - F[:, i, j] / F[:, 0, 0]) / g[f"{e}_sigma"].to_numpy()
                assert np.mean(r**2) < 1.6 and np.abs(r).max() < 6, (name, lam, e)
    assert sorted(lines) == truth["laser_lines_um"]


@pytest.mark.parametrize("name", MATERIALS)
def test_dhr_samples_are_physical_and_match_their_ground_truth(name):
    truth = _truth(name)
    sd = pf.load_dhr_spectrum(DATA / name / "dhr.txt", format="two-column",
                              theta_i_deg=truth["dhr_theta_deg"], specular_included=True)
    assert sd.wavelength_um[0] == pytest.approx(0.30) and sd.wavelength_um[-1] == pytest.approx(14.0)
    model = pf.model(truth["preset"], **{k: tuple(v) if isinstance(v, list) else v
                                         for k, v in truth["options"].items()})
    lam = sd.wavelength_um[::25]
    p = {k: np.array([_params_at(truth, x)[k] for x in lam]) for k in truth["parameters"]}
    r, _ = pf.hemispherical_reflectance(model, p, np.deg2rad(truth["dhr_theta_deg"]), lam, rtol=1e-6)
    z = (sd.at(lam) - np.asarray(r)[:, 0]) / sd.sigma[::25]
    assert np.abs(z).max() < 5 and 0.4 < np.mean(z**2) < 2.0
    assert np.asarray(r)[:, 0].max() < 1.0
