"""``pbrdf-fit audit``: third-party material tables and files through T0, T2, T3.

The sample table's outcomes are known independently of the audit code: Lambertian spheres have the
closed form DHR = ρL with r⃗ = 0 (so e0 = 1 − ρL), DESIGN §7's glossy paint fails T2/T3 (worked
example), and ``data/audit_sample/expected.json`` records which tests each material fails.
"""

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import pbrdf_fit as pf
from pbrdf_fit.audit import audit_materials, parse_index_range, read_sources
from pbrdf_fit.cli import main
from pbrdf_fit.errors import ConfigError
from pbrdf_fit.hemisphere.emissivity import dolp, emissivity_from_first_row, polarized_bound

SAMPLE = Path(__file__).resolve().parents[1] / "data" / "audit_sample"
EXPECTED = json.loads((SAMPLE / "expected.json").read_text())


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    out = tmp_path_factory.mktemp("audit") / "sample"
    summary = audit_materials([SAMPLE / "materials.csv", SAMPLE / "handwritten_paint.params"],
                              out=out, serial=True, progress=False, echo=lambda *_: None)
    return out, summary, {r["name"]: r for r in summary["materials"]}


def test_sample_outcomes_are_the_known_ones(sample):
    _, summary, recs = sample
    assert set(recs) == set(EXPECTED)
    for name, want in EXPECTED.items():
        r = recs[name]
        assert r["status"] == want["status"], (name, r)
        if want["status"] in ("pass", "fail"):
            assert r["failed"] == want["failed"], (name, r["failed"])
            assert set(r["tests"]) == set(want["tests"]), name
        else:
            assert want["reason_has"] in r["reason"], (name, r["reason"])
    c = summary["counts"]
    assert (c["pass"], c["fail"], c["bad"], c["error"]) == (
        *(sum(w["status"] == s for w in EXPECTED.values()) for s in ("pass", "fail", "bad")), 0)


def test_closed_forms_and_the_design_example(sample):
    _, _, recs = sample
    half, hot = recs["lambertian_half"]["tests"], recs["lambertian_hot"]["tests"]
    assert half["T2"]["worst_value"] == pytest.approx(0.5, abs=1e-12)
    assert hot["T2"]["worst_value"] == pytest.approx(1.02, abs=1e-12)        # DHR = ρL > 1
    assert hot["T3"]["worst_value"] == pytest.approx(-0.02, abs=1e-12)       # e0 = 1 − ρL < 0
    assert "e0" in hot["T3"]["criterion"]
    # DESIGN §7: DHR alone looks fine up to 80°, the emission does not: at 89.9° e0 < 0
    d7 = recs["glossy_paint_design7"]["tests"]
    assert d7["T3"]["worst_value"] < 0 and d7["T3"]["theta_deg"] > 85.0
    # the satin paint: DHR < 1 at every angle, yet more than 100% polarized emission
    satin = recs["satin_paint_dolp"]["tests"]
    assert satin["T3"]["worst_value"] > 1.0 and satin["T3"]["theta_deg"] > 80.0
    # the hand-written .params (no .mat, no sidecar) is DESIGN §7's paint again
    assert recs["handwritten_paint"]["kind"] == "params"
    assert recs["handwritten_paint"]["failed"] == ["T2", "T3"]


def test_outputs_list_every_material_and_picture_every_failure(sample):
    out, summary, recs = sample
    rows = list(csv.DictReader((out / "audit.csv").read_text().splitlines()))
    assert [r["material"] for r in rows] == [r["name"] for r in summary["materials"]]
    html = (out / "audit.html").read_text()
    for name, r in recs.items():
        assert name in html
        if r["status"] == "fail" and {"T2", "T3"} & set(r["failed"]):
            png = Path(r["image"])
            assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
            assert f'href="images/{name}_emission_dolp.png"' in html
        else:
            assert not r.get("image")
    assert html.count("data:image/png;base64,") == sum(bool(r.get("image")) for r in recs.values())
    # the rejected rows are listed with their reasons, by line
    listed = [b for b in summary["rejected"] if b["material"] == "bad_wavelength"]
    assert [b["source"].rsplit(", ", 1)[1] for b in listed] == ["line 20", "line 19"]
    assert "'five' is not a number" in listed[0]["reason"]
    assert "its row(s) at line 20 are invalid" in listed[1]["reason"]
    assert "Rows and files not audited" in html
    j = json.loads((out / "audit.json").read_text())
    assert j["counts"] == summary["counts"] and j["materials_per_hour"] > 0


def test_approach_one_worst_lies_at_a_reference():
    """Between two references an approach-I material is r = (1 − t) a + t b: the bound
    r0 + |r⃗| is convex in t and the DoLP quasi-convex, so neither exceeds its larger end value
    (pbrdf_fit.audit.check relies on it to check at the references only)."""
    rng = np.random.default_rng(3)
    a = np.column_stack([rng.uniform(0, 1, 2000), rng.normal(0, 0.2, (2000, 3))])
    b = np.column_stack([rng.uniform(0, 1, 2000), rng.normal(0, 0.2, (2000, 3))])
    t = np.linspace(0, 1, 101)[:, None, None]
    r = (1 - t) * a + t * b
    bound = polarized_bound(r)
    assert np.all(bound <= np.maximum(polarized_bound(a), polarized_bound(b)) + 1e-12)
    ok = (a[:, 0] < 1) & (b[:, 0] < 1)                         # e0 > 0 at both ends
    d = dolp(np.asarray(emissivity_from_first_row(r)))[:, ok]
    ends = np.maximum(dolp(np.asarray(emissivity_from_first_row(a))),
                      dolp(np.asarray(emissivity_from_first_row(b))))[ok]
    assert np.all(d <= ends * (1 + 1e-12) + 1e-12)
    # and on a real material: the dense λ grid of check_material finds nothing worse
    from pbrdf_fit.spectral import check_material
    from pbrdf_fit.spectral.interpolation import InterpolatedMaterial

    m = pf.model("ggx_smith", bulk=("lambertian",))
    params = {"n": np.array([1.5, 1.6]), "k": np.array([0.0, 0.01]), "alpha": np.array([0.15, 0.3]),
              "rho_L": np.array([0.6, 0.3])}
    mat = InterpolatedMaterial.from_dict({"approach": "I", "reference_wavelengths_um": [0.5, 0.9],
                                          "reference_params": params}, m)
    theta = np.arange(0.0, 90.0, 3.0)
    dense, _ = check_material(mat, theta_deg=theta, wavelengths=np.linspace(0.5, 0.9, 41))
    refs, _ = check_material(mat, theta_deg=theta, wavelengths=[0.5, 0.9])
    for code in ("T2", "T3"):
        assert dense[code].worst_value <= refs[code].worst_value + 1e-12
        assert dense[code].worst_wavelength_um in (0.5, 0.9)


BROKEN_CSV = """material,wavelength_um,preset,options,n,k,alpha,rho_L,n_lit_min
ok_metal,0.6,ggx_smith,,1.2,7.0,0.2,,
extra_param,0.6,ggx_smith,,1.5,0.0,0.2,0.5,
two_models,0.5,ggx_smith,,1.5,0.0,0.2,,
two_models,0.7,beckmann_smith,,1.5,0.0,0.2,,
twice,0.5,ggx_smith,,1.5,0.0,0.2,,
twice,0.5,ggx_smith,,1.5,0.0,0.3,,
half_range,0.5,ggx_smith,,1.5,0.0,0.2,,1.3
../escape,0.5,ggx_smith,,1.5,0.0,0.2,,
bad_options,0.5,ggx_smith,{bulk: [glitter]},1.5,0.0,0.2,,
short_row,0.5,ggx_smith
nan_value,0.5,ggx_smith,,nan,0.0,0.2,,
"""


def test_bad_rows_and_files_are_listed_and_never_stop_the_audit(tmp_path):
    (tmp_path / "t.csv").write_text(BROKEN_CSV)
    (tmp_path / "broken.yaml").write_text("rows: [unclosed\n")
    (tmp_path / "rows.yaml").write_text(
        "- {material: y_ok, wavelength_um: 0.6, preset: ggx_smith, n: 1.3, k: 8.0, alpha: 0.3}\n"
        "- {material: y_neg, wavelength_um: -1, preset: ggx_smith, n: 1.3, k: 8.0, alpha: 0.3}\n"
        "- [not, a, mapping]\n")
    shutil.copy(SAMPLE / "handwritten_paint.params", tmp_path / "unknown_key.params")
    with (tmp_path / "unknown_key.params").open("a") as f:
        f.write("COLOUR = blue\n")
    text = (SAMPLE / "handwritten_paint.params").read_text()
    (tmp_path / "truncated.params").write_text(text[:text.index("REFERENCE_END")])
    (tmp_path / "notes.txt").write_text("hello")
    items, rejected = read_sources([tmp_path / "t.csv", tmp_path / "broken.yaml",
                                    tmp_path / "rows.yaml", tmp_path / "unknown_key.params",
                                    tmp_path / "truncated.params", tmp_path / "notes.txt",
                                    tmp_path / "missing.csv"])
    reasons = {}
    for b in rejected:
        key = b.material or Path(b.source).name
        reasons[key] = (reasons[key] + " | " if key in reasons else "") + b.reason
    assert [it.name for it in items if it.kind == "table"] == ["ok_metal", "y_ok"]
    assert "rho_L = 0.5 given, but preset 'ggx_smith'" in reasons["extra_param"]
    assert "disagree on preset" in reasons["two_models"]
    assert "0.5 µm is given twice" in reasons["twice"]
    assert "go together" in reasons["half_range"]
    assert "../escape" in " ".join(b.reason for b in rejected)
    assert "glitter" in reasons["bad_options"]
    assert "has 3 cells, the header 9" in " ".join(b.reason for b in rejected)
    assert "nan" in reasons["nan_value"] and "not finite" in reasons["nan_value"]
    assert "wavelength_um = -1.0; allowed > 0" in reasons["y_neg"]
    assert "not a mapping" in " ".join(b.reason for b in rejected)
    assert "not valid YAML" in reasons["broken.yaml"]
    assert "unknown kind of input '.txt'" in reasons["notes.txt"]
    assert "no such file" in reasons["missing.csv"]
    # the .params problems surface when they are audited, as bad records with the reason
    summary = audit_materials([tmp_path / "unknown_key.params", tmp_path / "truncated.params",
                               tmp_path / "t.csv"], out=tmp_path / "out", serial=True,
                              images=False, progress=False, echo=lambda *_: None)
    recs = {r["name"]: r for r in summary["materials"]}
    assert recs["ok_metal"]["status"] == "pass"
    assert "unknown key 'COLOUR'" in recs["unknown_key"]["reason"]
    assert "REFERENCE_BEGIN block is not closed" in recs["truncated"]["reason"]
    assert recs["extra_param"]["status"] == "bad"
    assert summary["counts"]["error"] == 0


def test_exported_material_in_a_folder_and_dask_agrees_with_serial(tmp_path):
    """An export of this project (.mat with sidecar) found in a folder beside a lone .params;
    the Dask engine (local cluster) gives the records the serial run gives."""
    from material_case import build

    mat, report, spec = build(tmp_path)
    pf.export_material(tmp_path / "lib", "case", mat, report, model_spec=spec)
    shutil.copy(SAMPLE / "handwritten_paint.params", tmp_path / "lib" / "paint.params")
    items, rejected = read_sources([tmp_path / "lib"])
    assert sorted((it.name, it.kind) for it in items) == [("case", "mat"), ("paint", "params")]
    assert not rejected
    kw = dict(images=False, progress=False, echo=lambda *_: None)
    serial = audit_materials([tmp_path / "lib"], out=tmp_path / "s", serial=True, **kw)
    dask = audit_materials([tmp_path / "lib"], out=tmp_path / "d", workers=2, **kw)
    assert dask["engine"]["serial"] is False and dask["engine"]["workers"] == 2
    s = {r["name"]: r for r in serial["materials"]}
    d = {r["name"]: r for r in dask["materials"]}
    for name in s:
        assert d[name]["status"] == s[name]["status"]
        assert d[name]["tests"] == s[name]["tests"]
    assert s["case"]["cross_checks"]["checksums"].startswith("ok")
    assert s["case"]["status"] == ("pass" if report.passed else "fail")
    # an edited export is refused by name, not audited
    p = tmp_path / "lib" / "case.params"
    p.write_text(p.read_text().replace("APPROACH = II", "APPROACH = III"))
    edited = audit_materials([tmp_path / "lib" / "case.mat"], out=tmp_path / "e", serial=True, **kw)
    assert edited["materials"][0]["status"] == "bad"
    assert "case.params was changed after export" in edited["materials"][0]["reason"]


def test_cli_exit_codes_and_index_ranges(tmp_path, capsys):
    (tmp_path / "good.csv").write_text("material,wavelength_um,preset,options,rho_L\n"
                                       "matte,0.5,priest_germer,\"{specular: false, bulk: [lambertian]}\",0.4\n")
    assert main(["audit", str(tmp_path / "good.csv"), "--out", str(tmp_path / "a"), "--serial",
                 "--no-progress"]) == 0
    assert "1 pass, 0 fail" in capsys.readouterr().out
    assert main(["audit", str(SAMPLE / "handwritten_paint.params"), "--out", str(tmp_path / "b"),
                 "--serial", "--no-progress", "--no-images", "--index", "n=1.45:1.55"]) == 1
    b = json.loads((tmp_path / "b" / "audit.json").read_text())["materials"][0]
    assert b["tests"]["T0"]["passed"] and b["failed"] == ["T2", "T3"]
    assert main(["audit", str(tmp_path / "good.csv"), "--index", "n=1.5"]) == 2
    assert "--index 'n=1.5'" in capsys.readouterr().err
    assert parse_index_range("n=1.33:1.38,k=0:0.001") == {"n": [1.33, 1.38], "k": [0.0, 0.001]}
    for bad in ("k=0:1", "n=2:1", "x=1:2"):
        with pytest.raises(ConfigError):
            parse_index_range(bad)
