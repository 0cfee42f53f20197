"""DIRSIG-style export: golden files, write→read round trip, refusal of failing materials,
line-numbered reader errors, and no partial files after an interrupted export."""

import json
import os
import re

import numpy as np
import pytest

from pbrdf_fit.checks import suitability as suit
from pbrdf_fit.errors import DataError, ExportRefused
from pbrdf_fit.io import material_dirsig as md
from pbrdf_fit.spectral import interpolate

from conftest import ROOT
from material_case import build

GOLDEN = ROOT / "tests" / "golden"
_NUM = re.compile(r"-?\d+\.?\d*(?:[eE][-+]?\d+)?")


def _same_text_and_numbers(a, b, rtol=1e-10):
    """Equal text with numbers compared to rtol (floating point may differ in the last digits)."""
    la, lb = a.splitlines(), b.splitlines()
    assert len(la) == len(lb)
    for x, y in zip(la, lb):
        assert _NUM.sub("#", x) == _NUM.sub("#", y), (x, y)
        np.testing.assert_allclose([float(v) for v in _NUM.findall(x)],
                                   [float(v) for v in _NUM.findall(y)], rtol=rtol, atol=1e-12)


def test_writer_matches_the_golden_files(tmp_path):
    mat, report, spec = build(tmp_path)
    md.export_material(tmp_path, "paint", mat, report, model_spec=spec, version="golden")
    for suffix in (".mat", ".params", ".ems"):
        _same_text_and_numbers((tmp_path / f"paint{suffix}").read_text(),
                               (GOLDEN / f"paint{suffix}").read_text())


def test_write_read_round_trip_rebuilds_the_same_material(tmp_path):
    mat, report, spec = build(tmp_path)
    paths = md.export_material(tmp_path, "paint", mat, report, model_spec=spec,
                               provenance=[tmp_path / "case_dhr.txt"])
    back = md.read_material(paths[".mat"])
    p = back["params"]
    assert p["APPROACH"] == "II" and p["MODEL"] == spec
    np.testing.assert_array_equal(p["reference_wavelengths"], mat.reference_wavelengths)
    for k, v in mat.reference_params.items():
        np.testing.assert_array_equal(p["reference_params"][k], v)
    np.testing.assert_array_equal(p["gain"][:, 1], mat.gain)
    assert back["entry"]["NAME"] == "paint" and back["entry"]["ID"] == "1"
    assert len(back["ems"]["weights"]) == 91 and back["ems"]["weights"][0] == 1.0
    side = back["sidecar"]
    assert side["suitability"]["passed"] and len(side["provenance"][0]["sha256"]) == 64
    e = np.asarray(side["emissivity_table"]["stokes_e"])
    assert e.shape[-1] == 4 and np.all(e[..., 0] > 0)
    # the files reproduce the material: same first row from the re-read parameters
    import pbrdf_fit as pf
    model = pf.model(spec["preset"], specular=False, bulk=tuple(spec["options"]["bulk"]))
    again = interpolate(model, p["reference_wavelengths"], p["reference_params"], "I")
    r1, _ = again.first_row([30.0], p["reference_wavelengths"])
    r0, _ = interpolate(model, mat.reference_wavelengths, mat.reference_params, "I").first_row(
        [30.0], mat.reference_wavelengths)
    np.testing.assert_array_equal(r1, r0)


def test_failing_material_is_refused_unless_forced(tmp_path):
    mat, report, spec = build(tmp_path)
    bad = suit.CheckResult("T2 interpolated DHR", False, 1.07, 88.0, 0.6328, 1e-6, "r0 + |r| ≤ 1")
    failing = suit.SuitabilityReport([bad, *report.results[1:]])
    with pytest.raises(ExportRefused, match=r"fails its suitability tests \(T2 interpolated DHR: worst 1.07"):
        md.export_material(tmp_path, "bad", mat, failing, model_spec=spec)
    assert not list(tmp_path.glob("bad.*"))
    paths = md.export_material(tmp_path, "bad", mat, failing, model_spec=spec, force=True)
    text = paths[".mat"].read_text()
    assert "# FORCED EXPORT: 1 suitability test(s) FAILED" in text and "T2 interpolated DHR: FAIL" in text
    side = json.loads(paths[".json"].read_text())
    assert side["forced"] and side["failures"] == ["T2 interpolated DHR"]


@pytest.mark.parametrize("which, edit, pattern", [
    (".mat", lambda s: s.replace("    ID = 1\n", "    ID 1\n"), r"line 5: expected 'KEY = value'"),
    (".mat", lambda s: s.rstrip("}\n") + "\n", r"section\(s\) not closed"),
    (".params", lambda s: s.replace("0.6328 1.52", "0.6328 1.5x2"), r"line 9: '0.6328 1.5x2 "),
    (".ems", lambda s: s.replace("1.000000\n", "one\n", 1), r"line 2: 'one' is not a row of numbers"),
])
def test_reader_errors_name_the_line(tmp_path, which, edit, pattern):
    mat, report, spec = build(tmp_path)
    paths = md.export_material(tmp_path, "paint", mat, report, model_spec=spec)
    paths[which].write_text(edit(paths[which].read_text()))
    with pytest.raises(DataError, match=pattern):
        md.read_material(paths[".mat"])


def test_interrupted_export_leaves_no_partial_file(tmp_path, monkeypatch):
    mat, report, spec = build(tmp_path)
    real = os.replace
    calls = []

    def dying_replace(src, dst):
        calls.append(dst)
        if str(dst).endswith(".json"):
            raise KeyboardInterrupt  # killed while the third file is being put in place
        return real(src, dst)

    monkeypatch.setattr(os, "replace", dying_replace)
    with pytest.raises(KeyboardInterrupt):
        md.export_material(tmp_path, "paint", mat, report, model_spec=spec)
    names = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(("paint", ".paint")))
    # the entry (.mat, written last) never exists without its files, and no temporary is left
    assert names == ["paint.ems", "paint.params"]
