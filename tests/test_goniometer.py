"""Goniometer loaders: real files (NIST, Scatterworks), conventions, round trips, bad input."""

import warnings

import numpy as np
import pandas as pd
import pytest
import yaml

import pbrdf_fit as pf
from pbrdf_fit.errors import ConfigError, DataError, DataWarning
from pbrdf_fit.io import load_goniometer, table_geometry, write_goniometer
from pbrdf_fit.io.goniometer import wrap_degrees

from conftest import requires_scatmech

NIST = "nist_ptfe_mueller_brdf"


# ----------------------------------------------------------------------------- real data
def test_nist_regular_file_loads(shared_data):
    t = load_goniometer(shared_data / NIST / "PTFE.data.csv")
    assert t.attrs["format"] == "nist-mueller-csv"  # detected by its header signature
    assert len(t) == 7296
    assert sorted(t["wavelength_um"].unique()) == [0.351, 0.532, 0.633, 1.064]
    assert (t.groupby("wavelength_um").size() == 1824).all()
    assert t["theta_i_deg"].between(0, 90).all() and t["theta_r_deg"].between(0, 90).all()
    assert len([c for c in t.columns if c.startswith("m") and not c.endswith("sigma")]) == 15
    assert t["source_line"].iloc[0] == 2 and t["source_line"].iloc[-1] == 7297
    # NIST stores θi < 0 with φi = 0: the source is at azimuth 180° in the core's frame
    assert np.allclose(t["phi_i_deg"], 180.0)


def test_nist_forward_lobe_lands_on_the_specular_side(shared_data):
    """PTFE's forward-scattering lobe (θi ≥ 45°) must be at φ ≈ 0 (DESIGN §3) and θr ≥ θi."""
    t = load_goniometer(shared_data / NIST / "PTFE.data.csv")
    for (lam, ti), g in t.groupby(["wavelength_um", t["theta_i_deg"].round(1)]):
        if ti < 45:
            continue
        peak = g.loc[g["f00"].idxmax()]
        assert abs(peak["phi_deg"]) <= 30.0, (lam, ti, peak["phi_deg"])
        assert peak["theta_r_deg"] >= ti - 5.0
        far = g["theta_r_deg"] > ti - 10
        forward = g[far & (g["phi_deg"].abs() < 90)]["f00"].mean()
        backward = g[far & (g["phi_deg"].abs() > 90)]["f00"].mean()
        assert forward > 1.08 * backward, (lam, ti, forward, backward)


def test_nist_random_file_loads(shared_data):
    t = load_goniometer(shared_data / NIST / "PTFE.data.random.csv")
    assert len(t) == 1760 and set(t["wavelength_um"]) == {0.532}
    assert (t["theta_i_deg"] > 0).all()


@requires_scatmech
@pytest.mark.scatmech
@pytest.mark.parametrize("name, f00_rms, m_rms", [("PTFE.data.csv", 0.012, 0.035),
                                                   ("PTFE.data.random.csv", 0.02, 0.04)])
def test_nist_mapping_reproduces_nists_own_zernike_fit(shared_data, name, f00_rms, m_rms):
    """NIST's 532 nm Zernike fit (pySCATMECH) evaluated at our core angles matches the data
    (README: rms log error 0.009 / 0.015, elements 0.029 / 0.033); a flipped azimuth does not."""
    from pySCATMECH.brdf import BRDF_Model

    t = load_goniometer(shared_data / NIST / name)
    t = t[t["wavelength_um"] == 0.532]
    ti, tr, ph, _ = table_geometry(t)
    model = BRDF_Model("ZernikeExpansion_BRDF_Model",
                       coefficientfile=str(shared_data / NIST / "PTFE.532.coeff.csv"),
                       **{"lambda": 0.532})

    def evaluate(phi):
        return np.array([np.array(model.MuellerBRDF(a, b, c)) for a, b, c in zip(ti, tr, phi)])

    f = evaluate(ph)
    log_rms = np.sqrt(np.mean(np.log(f[:, 0, 0] / t["f00"].to_numpy()) ** 2))
    cols = [f"m{i}{j}" for i in range(4) for j in range(4) if i or j]
    m_model = (f / f[:, :1, :1]).reshape(-1, 16)[:, 1:]
    el_rms = np.sqrt(np.mean((t[cols].to_numpy() - m_model) ** 2))
    assert log_rms < f00_rms and el_rms < m_rms
    flipped = evaluate(ph + np.pi)[:, 0, 0]
    assert np.sqrt(np.mean(np.log(flipped / t["f00"].to_numpy()) ** 2)) > 5 * log_rms


@pytest.mark.parametrize("name", ["chassis_brdf.csv", "solar_array_brdf.csv"])
def test_scatterworks_files_load_with_swapped_names_mapped(shared_data, name):
    t = load_goniometer(shared_data / "scatterworks_532nm" / name)
    assert t.attrs["format"] == "scatterworks-text"
    assert len(t) == 724 and set(t["wavelength_um"]) == {0.532}
    assert sorted(t["theta_i_deg"].unique()) == [5.0, 41.4, 60.0, 75.0]
    for ti, g in t.groupby("theta_i_deg"):
        assert len(g) == 181
        peak = g.loc[g["f00"].idxmax()]
        # the specular peak: same zenith on the far side of the normal (φ = 0 in the core)
        assert abs(peak["theta_r_deg"] - ti) <= 1.0 and peak["phi_deg"] == 0.0
        assert set(np.abs(g["phi_deg"])) <= {0.0, 180.0}


# ----------------------------------------------------------------------------- round trips
def _small_table(tmp_path, elements=("m01", "m10", "m22")):
    lines = ["wl,ti,pi,tr,pr,f"] + [f"{w},{ti},{pi},{tr},{pr},{f}" for w, ti, pi, tr, pr, f in [
        (0.6328, 10, 0, 20, 30, 0.31), (0.6328, 40, 45, 60, -170, 0.2), (1.06, 70, 180, 89.5, 5, 2.5)]]
    p = tmp_path / "small.txt"
    p.write_text("\n".join(lines) + "\n")
    cmap = {"columns": {"wavelength": "wl", "theta_i": "ti", "phi_i": "pi", "theta_r": "tr",
                        "phi_r": "pr", "f00": "f"}, "delimiter": ","}
    t = load_goniometer(p, column_map=cmap)
    for k, e in enumerate(elements):
        t[e] = 0.1 * (k + 1) * np.array([1.0, -0.5, 0.25])
        t[f"{e}_sigma"] = 0.01 + 0.001 * k
    t["source_file"] = ["a,b.csv", "weird name µ.txt", "x"]  # commas and non-ASCII survive
    return t


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_canonical_round_trip_is_lossless(tmp_path, suffix, shared_data):
    for table in (_small_table(tmp_path), load_goniometer(shared_data / NIST / "PTFE.data.csv")):
        path = tmp_path / f"table{suffix}"
        write_goniometer(table, path)
        back = load_goniometer(path)
        assert back.attrs["format"] == ("canonical-csv" if suffix == ".csv" else "canonical-parquet")
        cols = [c for c in back.columns]
        pd.testing.assert_frame_equal(back, table[cols], check_exact=True, check_dtype=False)
        assert list(back.columns) == cols


def test_canonical_csv_checks_the_stored_azimuth(tmp_path):
    path = tmp_path / "t.csv"
    write_goniometer(_small_table(tmp_path), path)
    lines = path.read_text().splitlines()
    fields = lines[3].split(",")
    fields[5] = str(float(fields[5]) + 10)  # phi_deg
    lines[3] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"line 4, column 'phi_deg'"):
        load_goniometer(path)


# ----------------------------------------------------------------------------- conventions
GEOMS = np.array([[20.0, 30.0, 40.0, 120.0], [55.0, -60.0, 10.0, -90.0], [5.0, 170.0, 80.0, 0.0]])


def _expected_phi():
    return wrap_degrees(GEOMS[:, 3] - GEOMS[:, 1] + 180.0)


@pytest.mark.parametrize("variant", ["source_deg", "propagation_rad", "signed", "nm"])
def test_generic_column_map_conventions(tmp_path, variant):
    """The same four geometries written in different conventions load to the same core angles."""
    ti, pi, tr, pr = GEOMS.T.copy()
    extra = {}
    wl = np.full(3, 0.6328)
    if variant == "propagation_rad":
        pi = pi + 180.0
        ti, pi, tr, pr = np.deg2rad([ti, pi, tr, pr])
        extra = {"azimuth": "propagation", "angle_unit": "rad"}
    elif variant == "signed":
        ti, pi = -ti, pi - 180.0  # same directions with negative zenith
        extra = {"signed_zenith": True}
    elif variant == "nm":
        wl = wl * 1e3
        extra = {"wavelength_unit": "nm"}
    body = "\n".join("\t".join(repr(float(x)) for x in row) + "\t0.5" for row in
                     zip(wl, ti, pi, tr, pr))
    p = tmp_path / "g.dat"
    p.write_text("% comment\nLAM ZI AI ZR AR BRDF\n" + body + "\n")
    cmap = {"columns": {"wavelength": "LAM", "theta_i": "ZI", "phi_i": "AI", "theta_r": "ZR",
                        "phi_r": "AR", "f00": "BRDF"}, "comment": "%", **extra}
    mp = tmp_path / "map.yaml"
    mp.write_text(yaml.safe_dump(cmap))
    t = load_goniometer(p, format="columns", column_map=mp)
    np.testing.assert_allclose(t["theta_i_deg"], GEOMS[:, 0], atol=1e-12)
    np.testing.assert_allclose(t["theta_r_deg"], GEOMS[:, 2], atol=1e-12)
    np.testing.assert_allclose(wrap_degrees(t["phi_deg"] - _expected_phi()), 0, atol=1e-9)
    np.testing.assert_allclose(t["wavelength_um"], 0.6328, rtol=1e-15)


@pytest.mark.parametrize("relative, side", [("forward", None), ("backward", None),
                                            (None, "positive"), (None, "negative")])
def test_relative_azimuth_and_in_plane_conventions(tmp_path, relative, side):
    if relative:
        phis = np.array([0.0, 90.0, 180.0, -45.0])
        stored = phis if relative == "forward" else phis - 180.0  # φ' = φ − π
        rows = [f"30 {tr} {s} 1.0" for tr, s in zip([10, 20, 30, 40], stored)]
        cmap = {"columns": {"theta_i": "a", "theta_r": "b", "phi": "c", "f00": "d"},
                "relative_azimuth": relative, "header": "none", "names": ["a", "b", "c", "d"],
                "wavelength": 10.6}
        expect = wrap_degrees(phis)
    else:
        signed = np.array([-40.0, -10.0, 0.0, 30.0])
        rows = [f"30 {s} 1.0" for s in signed]
        cmap = {"columns": {"theta_i": "a", "theta_r": "b", "f00": "d"}, "header": "none",
                "names": ["a", "b", "d"], "wavelength": 3.39, "specular_side": side}
        fwd = signed >= 0 if side == "positive" else signed <= 0
        expect = np.where(fwd, 0.0, 180.0)
    p = tmp_path / "r.txt"
    p.write_text("\n".join(rows) + "\n")
    t = load_goniometer(p, column_map=cmap)
    np.testing.assert_allclose(wrap_degrees(t["phi_deg"] - expect), 0, atol=1e-12)
    assert (t["theta_r_deg"] >= 0).all()


def test_scalar_only_in_plane_and_absolute_elements(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("ti,tr,f,f01,s01\n30,30,2.0,-0.4,0.02\n30,50,1.0,0.3,0.01\n")
    t = load_goniometer(p, column_map={
        "columns": {"theta_i": "ti", "theta_r": "tr", "f00": "f", "m01": "f01", "m01_sigma": "s01"},
        "delimiter": ",", "wavelength": 0.6328, "mueller": "absolute"})
    np.testing.assert_allclose(t["m01"], [-0.2, 0.3])
    np.testing.assert_allclose(t["m01_sigma"], [0.01, 0.01])
    assert "m10" not in t.columns and t.attrs["uncertainty"].startswith("f00_sigma assumed")


# ----------------------------------------------------------------------------- bad input
GOOD = "lambda,thetai,phi,thetar,phir,f_r11\n0.532,-30,0,30,0,0.5\n0.532,-30,0,40,0,0.4\n0.532,-30,0,50,10,0.3\n"


def _write(tmp_path, text, name="bad.csv"):
    p = tmp_path / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return p


@pytest.mark.parametrize("text, pattern", [
    (GOOD.replace("0.4", "0.4x"), r"line 3, column 'f00': '0.4x' is not a finite number"),
    (GOOD.replace("0.4", "NaN"), r"line 3, column 'f00': 'NaN' is not a finite number"),
    (GOOD.replace("0.3\n", "\n"), r"line 4, column 'f00': empty value"),
    (GOOD.replace(",0.3\n", "\n"), r"line 4, column 'f00': missing value \(row has 5 fields\)"),
    (GOOD.replace(",40,", ",95,"), r"line 3, column 'theta_r': 95.0 deg is outside \[0, 90\]"),
    (GOOD.replace("0.4", "-0.4"), r"line 3, column 'f00': negative BRDF"),
    (GOOD + "0.532,-30,0,40,0,0.41\n", r"line 5, column '<geometry>': duplicates the geometry of line 3"),
    (GOOD.replace("0.5\n", "0.5,7\n"), r"line 2, column '<row>': has 7 fields, expected 6"),
    (GOOD.replace("0.532,-30,0,50", "-0.532,-30,0,50"), r"line 4, column 'wavelength'"),
])
def test_row_problems_name_file_line_column(tmp_path, text, pattern):
    p = _write(tmp_path, text)
    with pytest.raises(DataError, match=pattern) as e:
        load_goniometer(p)
    assert "bad.csv" in str(e.value) and "on_invalid='drop'" in str(e.value)


def test_drop_policy_warns_with_the_count(tmp_path):
    p = _write(tmp_path, GOOD.replace("0.4", "nan").replace(",50,", ",-95,"))
    with pytest.warns(DataWarning, match=r"dropped 2 of 3 rows"):
        t = load_goniometer(p, on_invalid="drop")
    assert len(t) == 1 and t.attrs["dropped_rows"] == 2 and t["source_line"].tolist() == [2]


@pytest.mark.parametrize("content, kwargs, pattern", [
    (b"", {}, r"empty \(0 bytes\)"),
    (b"\x89PNG\r\n\x1a\n\x00\x00binary", {}, r"not a text file: NUL byte"),
    (bytes(range(1, 9)) * 10, {"format": "nist-mueller-csv"}, r"not a text file: control character"),
    (GOOD.encode(), {"format": "nist-mueler-csv"}, r"unknown goniometer format 'nist-mueler-csv'.*"
                                                     r"Did you mean 'nist-mueller-csv'"),
    (b"a b c\n1 2 3\n", {}, r"could not identify the format"),
    (b"lambda,thetai,phi,thetar,phir,f_r11\n", {}, r"header found but no data rows"),
    (GOOD.replace("phir", "phi_r").encode(), {"format": "nist-mueller-csv"},
     r"missing column\(s\) \['phir'\]"),
    (GOOD.encode(), {"format": "scatterworks-text"}, r"expected one 'lambda = <value> nm'"),
    (GOOD.encode(), {"format": "columns"}, r"needs column_map"),
    (b"PAR1garbage", {}, r"not a readable Parquet file"),
])
def test_file_level_problems(tmp_path, content, kwargs, pattern):
    with pytest.raises(DataError, match=pattern):
        load_goniometer(_write(tmp_path, content), **kwargs)


def test_missing_file_and_bad_policy(tmp_path):
    with pytest.raises(DataError, match="does not exist"):
        load_goniometer(tmp_path / "nope.csv")
    with pytest.raises(DataError, match="not a valid policy"):
        load_goniometer(_write(tmp_path, GOOD), on_invalid="ignore")


@pytest.mark.parametrize("cmap, pattern", [
    ({"columns": {"theta_i": "a", "theta_r": "b"}}, r"lacks the required quantities \['f00'\]"),
    ({"columns": {"theta_i": "a", "theta_r": "b", "f00": "c", "thetai": "x"}},
     r"unknown quantity 'thetai'.*Did you mean 'theta_i'"),
    ({"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"}, "wavelength": 1.0, "angle_units": "deg"},
     r"unknown key\(s\) \['angle_units'\].*Did you mean 'angle_unit'"),
    ({"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"}}, r"exactly one of a 'wavelength'"),
    ({"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"}, "wavelength": 1, "angle_unit": "grad"},
     r"angle_unit = 'grad' is not allowed"),
    ({"columns": {"theta_i": "a", "theta_r": "b", "f00": "c", "phi_i": "d"}, "wavelength": 1},
     r"come as a pair"),
])
def test_column_map_errors(tmp_path, cmap, pattern):
    with pytest.raises(ConfigError, match=pattern):
        load_goniometer(_write(tmp_path, "a b c\n1 2 3\n"), column_map=cmap)


def test_public_api_is_exported():
    assert pf.load_goniometer is load_goniometer
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert "nist-mueller-csv" in pf.GONIOMETER_FORMATS
