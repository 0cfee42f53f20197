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


# ----------------------------------------------------------------------------- unit sanity
@pytest.mark.parametrize("value, looks", [
    ("632.8", r"this looks like nm \(632\.8 nm = 0\.6328 µm\)"),
    ("6.328e-07", r"this looks like m \(6\.328e-07 m = 0\.6328 µm\)"),
    ("15803", r"cm⁻¹ wavenumbers \(15803 cm⁻¹ = 0\.632791 µm\)"),
])
@pytest.mark.parametrize("policy", ["raise", "drop"])
def test_wavelength_in_another_unit_is_refused_with_the_likely_unit(tmp_path, value, looks, policy):
    """One row in nm, m or cm⁻¹ among µm rows: a file-level DataError under either policy."""
    p = _write(tmp_path, GOOD.replace("0.532,-30,0,40", f"{value},-30,0,40"))
    with pytest.raises(DataError, match=rf"bad\.csv', line 3, column 'lambda': declared µm but the "
                                        rf"wavelength {value} µm is outside the plausible range "
                                        rf"\[0\.1, 100\] µm: .*{looks}"):
        load_goniometer(p, on_invalid=policy)


def test_every_out_of_range_wavelength_is_counted(tmp_path):
    p = _write(tmp_path, GOOD.replace("0.532", "532"))
    with pytest.raises(DataError, match=r"line 2, column 'lambda'.*\(3 of 3 rows are outside\)"):
        load_goniometer(p)


def test_column_map_wavelength_unit_is_checked(tmp_path):
    p = _write(tmp_path, "wl ti tr f\n0.6328 10 20 0.5\n1.06 10 30 0.4\n", "m.txt")
    cmap = {"columns": {"wavelength": "wl", "theta_i": "ti", "theta_r": "tr", "f00": "f"},
            "wavelength_unit": "nm"}
    with pytest.raises(DataError, match=r"m\.txt', line 3, column 'wl': declared nm but the "
                                        r"wavelength 1\.06 nm = 0\.00106 µm is outside the plausible "
                                        r"range \[0\.1, 100\] µm \(2 of 2 rows are outside; also "
                                        r"0\.6328\): this looks like µm \(1\.06 µm\)\. Set the column "
                                        r"map's wavelength_unit"):
        load_goniometer(p, column_map=cmap)
    const = {"columns": {"theta_i": "ti", "theta_r": "tr", "f00": "f"}, "wavelength": 632.8}
    with pytest.raises(DataError, match=r"m\.txt': the column map's constant wavelength: declared "
                                        r"µm but the wavelength 632\.8 µm .*looks like nm"):
        load_goniometer(p, column_map=const)


SW = """# Scatterworks-style file
# and is at a wavelength lambda = 532 nm
#
# phi_i     theta_i     phi_o     theta_o     brdf
30.00     -180.00     -40.00     0.00     1.0e-02
30.00     -180.00     10.00     0.00     2.0e-02
30.00     -180.00     30.00     0.00     5.0e-01
"""


def test_scatterworks_header_wavelength_in_the_wrong_unit_is_refused(tmp_path):
    p = _write(tmp_path, SW.replace("532 nm", "0.532 nm"), "sw.txt")
    with pytest.raises(DataError, match=r"sw\.txt', line 2: header '# and is at a wavelength "
                                        r"lambda = 0\.532 nm': declared nm but the wavelength "
                                        r"0\.532 nm = 0\.000532 µm is outside .* looks like µm"):
        load_goniometer(p)
    assert load_goniometer(_write(tmp_path, SW.replace("532 nm", "0.532 µm"), "um.txt"))[
        "wavelength_um"].tolist() == [0.532] * 3


@pytest.mark.parametrize("bad", ["1.2.3", ".", "5..3", "", "1e", "--5", "0x20"])
def test_malformed_scatterworks_header_number_names_the_line(tmp_path, bad):
    p = _write(tmp_path, SW.replace("532 nm", f"{bad} nm"), "sw.txt")
    with pytest.raises(DataError, match=r"sw\.txt', line 2: header .*(is not a number|unit .* is "
                                        r"not allowed)"):
        load_goniometer(p)


def test_scatterworks_unit_and_count_problems(tmp_path):
    with pytest.raises(DataError, match=r"line 2: .*wavelength unit 'mm' is not allowed"):
        load_goniometer(_write(tmp_path, SW.replace("532 nm", "532 mm"), "sw.txt"))
    with pytest.raises(DataError, match=r"line 2: .*wavelength '0' is not a positive finite number"):
        load_goniometer(_write(tmp_path, SW.replace("532 nm", "0 nm"), "sw.txt"))
    with pytest.raises(DataError, match=r"expected one 'lambda = <value> nm' header line, found 2 "
                                        r"\(lines \[2, 3\]\)"):
        load_goniometer(_write(tmp_path, SW.replace("#\n", "# lambda = 633 nm\n", 1), "sw.txt"))


def test_scatterworks_comment_after_the_column_header_is_allowed(tmp_path):
    plain = load_goniometer(_write(tmp_path, SW, "a.txt"))
    commented = SW.replace("brdf\n", "brdf\n# measured 2023-01-18, sample 4\n")
    commented += "# end of data\n"
    t = load_goniometer(_write(tmp_path, commented, "b.txt"))
    assert t.attrs["format"] == "scatterworks-text"
    cols = ["wavelength_um", "theta_i_deg", "phi_i_deg", "theta_r_deg", "phi_r_deg", "f00"]
    pd.testing.assert_frame_equal(t[cols], plain[cols])
    assert t["source_line"].tolist() == [6, 7, 8]  # the lines an editor shows


@pytest.mark.parametrize("kind", ["canonical", "scatterworks", "nist"])
def test_utf8_byte_order_mark_is_not_part_of_the_signature(tmp_path, kind):
    if kind == "canonical":
        plain = tmp_path / "t.csv"
        write_goniometer(_small_table(tmp_path), plain)
        raw = plain.read_bytes()
    else:
        raw = (SW if kind == "scatterworks" else GOOD).encode()
        plain = _write(tmp_path, raw, "plain.txt")
    bom = _write(tmp_path, b"\xef\xbb\xbf" + raw, "bom.csv")
    a, b = load_goniometer(plain), load_goniometer(bom)
    assert b.attrs["format"] == a.attrs["format"]
    pd.testing.assert_frame_equal(b.drop(columns="source_file"), a.drop(columns="source_file"))


RAD = "lambda,thetai,phi,thetar,phir,f_r11\n0.532,-0.5236,0,0.5236,0,0.5\n0.532,-0.5236,0,0.6981,0,0.4\n"


def test_zeniths_that_look_like_radians_warn(tmp_path):
    with pytest.warns(DataWarning, match=r"rad\.csv': all θ ≤ 1\.57°: radians\? Every zenith value "
                                         r"of column 'thetai' \(theta_i\) \(2 values, largest "
                                         r"0\.5236°\), column 'thetar' \(theta_r\) .*angle_unit: rad"):
        t = load_goniometer(_write(tmp_path, RAD, "rad.csv"))
    assert t["theta_r_deg"].tolist() == [0.5236, 0.6981]  # read as stated: degrees


def test_normal_incidence_does_not_look_like_radians(tmp_path):
    """θi = 0 everywhere is the same in both units: no warning (warnings are errors here)."""
    text = GOOD.replace("-30", "0")
    t = load_goniometer(_write(tmp_path, text))
    assert (t["theta_i_deg"] == 0).all()


def test_column_map_radians_that_are_degrees_are_refused(tmp_path):
    p = _write(tmp_path, "ti tr f\n10 20 0.5\n10 40 0.4\n", "r.txt")
    cmap = {"columns": {"theta_i": "ti", "theta_r": "tr", "f00": "f"}, "wavelength": 0.6328,
            "angle_unit": "rad"}
    with pytest.raises(DataError, match=r"r\.txt', column 'ti' \(theta_i\): declared radians but a "
                                        r"zenith angle is 10 rad .*looks like degrees"):
        load_goniometer(p, column_map=cmap)


# ----------------------------------------------------------------------------- API misuse
@pytest.mark.parametrize("path", [5, None, 3.5, b"bad.csv", ["bad.csv"]])
def test_path_that_is_not_a_path_is_a_type_error(path):
    with pytest.raises(TypeError, match=rf"load_goniometer: path = .* \({type(path).__name__}\) is "
                                        r"not a file path; pass a str or os.PathLike"):
        load_goniometer(path)
    with pytest.raises(TypeError, match=r"detect_format: path = .* is not a file path"):
        pf.io.detect_format(path)


def test_format_that_is_not_a_name_is_a_type_error(tmp_path):
    with pytest.raises(TypeError, match=r"format = 5 \(int\) is not a format name; pass one of "
                                        r"\['canonical-csv'"):
        load_goniometer(_write(tmp_path, GOOD), 5)


@pytest.mark.parametrize("cmap, pattern", [
    ({"columns": None, "wavelength": 1}, r"columns = None must be a mapping of quantity -> file column"),
    ({"columns": ["theta_i", "theta_r", "f00"], "wavelength": 1}, r"columns = \['theta_i'.* must be a mapping"),
    ({"columns": {"theta_i": 1, "theta_r": 2, "f00": 3}, "wavelength": 1},
     r"columns\.theta_i = 1 must be a file column name .*quote a numeric name in YAML"),
    ({"columns": {1: "a", "theta_r": "b", "f00": "c"}, "wavelength": 1}, r"unknown quantity 1;"),
    ({"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"}, "wavelength": 1, 7: 1},
     r"unknown key\(s\) \[7\]"),
    ({"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"}, "wavelength": 1, "comment": 5},
     r"comment = 5 must be a non-blank string"),
    ({"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"}, "wavelength": 1, "delimiter": 5},
     r"delimiter = 5 is not allowed"),
    ({"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"}, "wavelength": 1, "header": "none",
      "names": "abc"}, r"names = 'abc' must be a list of column names"),
    ({"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"}, "wavelength": True},
     r"wavelength = True must be a positive number"),
    ({"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"}, "wavelength": "1.2.3"},
     r"wavelength = '1\.2\.3' must be a positive number"),
    ({"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"}, "wavelength": 1,
      "signed_zenith": "yes"}, r"signed_zenith = 'yes' must be true or false"),
    ({"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"}, "wavelength": 1, "angle_unit": ["deg"]},
     r"angle_unit = \['deg'\] is not allowed"),
])
def test_malformed_column_maps_are_config_errors(tmp_path, cmap, pattern):
    with pytest.raises(ConfigError, match=pattern):
        load_goniometer(_write(tmp_path, "a b c\n1 2 3\n"), column_map=cmap)


def test_yaml_column_map_with_null_columns(tmp_path):
    mp = tmp_path / "map.yaml"
    mp.write_text("columns: null\nwavelength: 0.6328\n")
    with pytest.raises(ConfigError, match=r"columns = None must be a mapping"):
        load_goniometer(_write(tmp_path, "a b c\n1 2 3\n"), column_map=mp)


def test_quoted_input_is_capped(tmp_path):
    long = "x" * 5000
    with pytest.raises(DataError) as e:
        load_goniometer(_write(tmp_path, GOOD.replace("0.4\n", f"{long}\n")))
    msg = str(e.value)
    assert "line 3, column 'f00'" in msg and "(cut; 5002 characters)" in msg and len(msg) < 600
    with pytest.raises(DataError) as e:
        load_goniometer(_write(tmp_path, GOOD.replace("phir", "p" * 3000), "wide.csv"),
                        "nist-mueller-csv")
    assert "missing column(s) ['phir']" in str(e.value) and len(str(e.value)) < 600
    with pytest.raises(DataError, match=r"unknown goniometer format 'nnnn") as e:
        load_goniometer(_write(tmp_path, GOOD), "n" * 5000)
    assert len(str(e.value)) < 600


def test_column_map_comment_header_is_the_last_comment_before_the_data(tmp_path):
    p = _write(tmp_path, "# lab export\n# ti tr f\n10 20 0.5\n# a remark between rows\n10 30 0.4\n"
                         "# end\n", "c.txt")
    t = load_goniometer(p, column_map={"columns": {"theta_i": "ti", "theta_r": "tr", "f00": "f"},
                                       "header": "comment", "wavelength": 0.6328})
    assert t["theta_r_deg"].tolist() == [20.0, 30.0] and t["source_line"].tolist() == [3, 5]
