"""DHR spectrum reader: real Spectralon files, ECOSTRESS, hand-written bad files, fuzzing."""

import re
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from pbrdf_fit.errors import DataError, DataWarning
from pbrdf_fit.io.dhr_spectra import DHR_FORMATS, DHRSpectrum, load_dhr_spectrum

DATA = Path(__file__).resolve().parent / "data"
ECOSTRESS = DATA / "ecostress_white_paint.txt"
NUM4 = "Spectralon_Num4.txt"
PANEL4 = "Spectralon-panel-4-diffuse-reflectance_2023Jan18.txt"


def write(tmp_path, text, name="spec.txt"):
    path = tmp_path / name
    path.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return path


def raises_at(path, line, match=None, **kw):
    """Loading ``path`` raises a DataError naming the file and ``line``."""
    with pytest.raises(DataError) as info:
        load_dhr_spectrum(path, **kw)
    msg = str(info.value)
    assert path.name in msg, msg
    if line is not None:
        assert re.search(rf"\bline {line}\b", msg), msg
    if match is not None:
        assert re.search(match, msg), msg
    return msg


GOOD = "# Wavelength [nm], Reflectance\n400 0.90\n500 0.92\n600 0.93\n700 0.94\n"
FRACTION = {"value_unit": "fraction"}


# --- real files ---------------------------------------------------------------------------------

def test_spectralon_num4(shared_data):
    s = load_dhr_spectrum(shared_data / "spectralon_dhr" / NUM4, wavelength_unit="nm",
                          value_unit="fraction", theta_i_deg=8, specular_included=True)
    assert isinstance(s, DHRSpectrum) and s.format == "two-column"
    assert len(s) == 2151 and s.metadata["n_rows_file"] == 2151
    assert s.wavelength_um[0] == pytest.approx(0.35) and s.wavelength_um[-1] == pytest.approx(2.5)
    assert np.all(np.diff(s.wavelength_um) > 0) and not s.metadata["reversed"]
    assert 0.93 <= s.values.min() and s.values.max() <= 0.995
    assert s.sigma is not None and s.sigma.shape == (2151,) and np.all(s.sigma > 0)
    assert s.sd.wavelengths[0] == 350.0 and s.theta_i_deg == 8.0 and s.specular_included is True


def test_spectralon_num4_needs_units(shared_data):
    path = shared_data / "spectralon_dhr" / NUM4
    with pytest.raises(DataError, match="wavelength_unit='nm' or 'um'"):
        load_dhr_spectrum(path, value_unit="fraction")
    with pytest.raises(DataError, match="value_unit='fraction' or 'percent'"):
        load_dhr_spectrum(path, wavelength_unit="nm")


def test_spectralon_panel4_csv(shared_data):
    s = load_dhr_spectrum(shared_data / "spectralon_dhr" / PANEL4, value_unit="fraction")
    assert len(s) == 2151 and s.metadata["delimiter"] == ","
    assert s.metadata["header"] == ["Wavelength [nm], Diffuse Reflectance"]
    assert s.wavelength_um[[0, -1]] == pytest.approx([0.35, 2.5])
    assert 0.92 <= s.values.min() and s.values.max() <= 0.99 and s.sigma is None
    assert s.theta_i_deg is None and s.specular_included is None
    frame = s.to_frame()
    assert list(frame.columns) == ["wavelength_um", "dhr", "dhr_sigma"] and len(frame) == 2151
    assert frame["dhr_sigma"].isna().all()
    with pytest.raises(DataError, match="states 'nm'"):  # header says nm
        load_dhr_spectrum(shared_data / "spectralon_dhr" / PANEL4, wavelength_unit="um",
                          value_unit="fraction")


# --- ECOSTRESS ----------------------------------------------------------------------------------

def test_ecostress_file():
    s = load_dhr_spectrum(ECOSTRESS)
    assert s.format == "ecostress" and len(s) == 40 and s.metadata["reversed"]
    assert s.theta_i_deg == 10.0 and s.specular_included is True
    assert s.sd.name.startswith("White acrylic paint")
    assert s.wavelength_um[[0, -1]] == pytest.approx([0.4, 2.5])
    assert np.all(np.diff(s.wavelength_um) > 0)
    raw = np.loadtxt(ECOSTRESS, skiprows=22)
    assert s.values == pytest.approx(raw[::-1, 1] / 100)
    assert s.metadata["header"]["Measurement"].startswith("Directional (10 Degree)")
    assert "40 rows" in s.metadata["header"]["Description"]  # continuation line kept
    assert load_dhr_spectrum(ECOSTRESS, format="ecostress", theta_i_deg=10).theta_i_deg == 10


@pytest.mark.parametrize("old, new, line, match", [
    ("Number of X Values: 40", "Number of X Values: 41", 20, "41.*40 data rows"),
    ("First X Value: 2.5000", "First X Value: 2.6000", 18, "First X Value"),
    ("Last X Value: 0.4000", "Last X Value: 0.3500", 19, "Last X Value"),
    ("Reflectance (percent)", "Reflectance (furlongs)", 17, "names no unit"),
    ("(10 Degree) Hemispherical", "(10 Degree) Diffuse Hemispherical", None, None),
])
def test_ecostress_header_checks(tmp_path, old, new, line, match):
    text = ECOSTRESS.read_text()
    assert old in text
    path = write(tmp_path, text.replace(old, new), "eco.txt")
    if match is None:
        assert load_dhr_spectrum(path).specular_included is False
        return
    raises_at(path, line, match)


def test_ecostress_lost_row_is_caught(tmp_path):
    lines = ECOSTRESS.read_text().splitlines()
    del lines[30]
    raises_at(write(tmp_path, "\n".join(lines), "eco.txt"), 20, "39 data rows")


def test_ecostress_disagreeing_arguments():
    with pytest.raises(DataError, match="theta_i_deg=8.0 was passed but the file states 10.0"):
        load_dhr_spectrum(ECOSTRESS, theta_i_deg=8)
    with pytest.raises(DataError, match="value_unit='fraction'"):
        load_dhr_spectrum(ECOSTRESS, value_unit="fraction")


# --- hand-written bad files ---------------------------------------------------------------------

@pytest.mark.parametrize("text, line, match", [
    (GOOD.replace("500 0.92", "500 0.9.2"), 3, r"'0\.9\.2' is not a finite number"),
    (GOOD.replace("600 0.93", "600 NaN"), 4, "'NaN' is not a finite number"),
    (GOOD.replace("500 0.92", "500 -0.02"), 3, "negative"),
    (GOOD.replace("500 0.92", "500 1.2"), 3, "above 1.05"),
    (GOOD.replace("600 0.93", "600"), 4, "has 1 fields, expected 2"),
    (GOOD.replace("600 0.93", "-600 0.93"), 4, "not > 0"),
    (GOOD.replace("500 0.92\n600 0.93", "600 0.93\n500 0.92"), 4, "not strictly increasing"),
    (GOOD.replace("600 0.93", "500 0.93"), 4, "duplicate"),
    (GOOD.replace("0.9", "9"), 5, "declared fraction.*looks like percent"),
    ("# Wavelength [um], Reflectance\n400 0.90\n500 0.92\n", 3, "declared µm.*looks like nm"),
    ("# Wavelength [nm], Reflectance\n0.4 0.90\n0.5 0.92\n", 3, "declared nm.*looks like µm"),
    ("# Wavelength [nm]\n400 0.9 0.01\n500 0.9 -0.01\n600 0.9 0.01\n", 3, "uncertainty"),
])
def test_bad_rows(tmp_path, text, line, match):
    raises_at(write(tmp_path, text), line, match, format="two-column", **FRACTION)


def test_percent_that_looks_like_a_fraction(tmp_path):
    path = write(tmp_path, "# Wavelength [nm], Reflectance [%]\n400 0.90\n500 0.92\n")
    raises_at(path, 3, "declared percent.*looks like a fraction")
    raises_at(path, None, "value_unit='fraction' was passed but the file states 'percent'",
              **FRACTION)


def test_bad_rows_are_dropped_with_a_warning(tmp_path):
    path = write(tmp_path, GOOD.replace("600 0.93", "600 NaN").replace("500 0.92", "500 x"))
    with pytest.warns(DataWarning, match="dropped 2 of 4 rows"):
        s = load_dhr_spectrum(path, "two-column", on_invalid="drop", **FRACTION)
    assert s.wavelength_um == pytest.approx([0.4, 0.7]) and s.metadata["n_dropped"] == 2


@pytest.mark.parametrize("content, match", [
    (b"", "empty"),
    (b"# Wavelength [nm]\n# nothing else\n", "no data rows"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "not a text file"),
    (b"400 0.9\n500 0.9\x01\x02\n", "not a text file"),
])
def test_unreadable_files(tmp_path, content, match):
    path = write(tmp_path, content)
    raises_at(path, None, match, format="two-column", **FRACTION)
    if content:
        raises_at(path, None, match if b"#" not in content else "format could not be detected")


def test_arguments_are_checked(tmp_path):
    path = write(tmp_path, GOOD)
    with pytest.raises(DataError, match=r"unknown DHR spectrum format 'two_column'.*"
                                        r"Did you mean 'two-column'\?"):
        load_dhr_spectrum(path, format="two_column")
    for kw, match in [({"wavelength_unit": "mm"}, "wavelength_unit = 'mm'"),
                      ({"value_unit": "%"}, "value_unit = '%'"),
                      ({"theta_i_deg": 95}, "theta_i_deg = 95"),
                      ({"specular_included": "yes"}, "specular_included = 'yes'"),
                      ({"on_invalid": "ignore"}, "on_invalid = 'ignore'")]:
        with pytest.raises(DataError, match=match):
            load_dhr_spectrum(path, **kw)
    with pytest.raises(DataError, match="does not exist"):
        load_dhr_spectrum(tmp_path / "missing.txt")
    assert list(DHR_FORMATS) == ["two-column", "ecostress"]


def test_missing_units(tmp_path):
    path = write(tmp_path, "400 0.9\n500 0.92\n")
    raises_at(path, None, "wavelength_unit='nm' or 'um'", **FRACTION)
    raises_at(path, None, "value_unit='fraction' or 'percent'", wavelength_unit="nm")
    s = load_dhr_spectrum(path, wavelength_unit="nm", value_unit="fraction")
    assert len(s) == 2


def test_undetectable_format(tmp_path):
    path = write(tmp_path, "# Wavelength [nm]\n400 0.9 0.01 7\n500 0.92 0.01 7\n")
    msg = raises_at(path, 2, "format could not be detected")
    assert "'two-column'" in msg and "'ecostress'" in msg and "format=" in msg
    raises_at(path, 2, "4 fields", format="two-column", **FRACTION)


def test_header_units_and_descending_csv(tmp_path):
    text = "# Wavelength (µm), Reflectance (%)\n0.7, 94, 1\n0.6, 93, 1\n0.5, 101.5, 1\n"
    s = load_dhr_spectrum(write(tmp_path, text))
    assert s.metadata["reversed"] and s.metadata["n_above_one"] == 1
    assert s.wavelength_um == pytest.approx([0.5, 0.6, 0.7])
    assert s.values == pytest.approx([1.015, 0.93, 0.94]) and s.sigma == pytest.approx([0.01] * 3)
    assert s.uncertainty.wavelengths == pytest.approx([500, 600, 700])


# --- interpolation ------------------------------------------------------------------------------

def test_at_interpolates_and_refuses_extrapolation(tmp_path):
    s = load_dhr_spectrum(write(tmp_path, GOOD), **FRACTION)
    assert s.at(0.45) == pytest.approx(0.91) and isinstance(s.at(0.45), float)
    assert s.at([0.4, 0.65, 0.7]) == pytest.approx([0.90, 0.935, 0.94])
    assert np.isnan(s.sd[300.0]) and s.sd[450.0] == pytest.approx(0.91)  # no colour extrapolation
    for bad in (0.399, 0.7001, [0.5, 2.0], np.nan):
        with pytest.raises(DataError, match=r"outside the measured range \[0\.4, 0\.7\] µm"):
            s.at(bad)


# --- fuzzing: corrupted two-column files --------------------------------------------------------

GARBAGE = st.sampled_from(["abc", "1.2.3", "--", "0x1F", "1e", "nan", "NaN", "inf", "-inf", "",
                           "1e400", "12,5", "0,9", "1e5", "-3", "0", "°", "µm", "#", "9 9"])


@st.composite
def corrupted_files(draw):
    n = draw(st.integers(2, 25))
    wl = 350.0 + np.cumsum(draw(st.lists(st.integers(1, 50), min_size=n, max_size=n)))
    val = draw(st.lists(st.floats(0.05, 0.99), min_size=n, max_size=n))
    three = draw(st.booleans())
    sep = draw(st.sampled_from([" ", "\t", ",", ", "]))
    lines = [sep.join([f"{w:g}", f"{v:.5f}"] + (["0.005"] if three else []))
             for w, v in zip(wl, val)]
    if draw(st.booleans()):
        lines.insert(0, "# Wavelength [nm], Reflectance")
    for _ in range(draw(st.integers(0, 3))):
        op = draw(st.sampled_from(["garbage", "delete", "nan", "swap", "dup", "binary",
                                   "truncate"]))
        i = draw(st.integers(0, len(lines) - 1))
        j = draw(st.integers(0, len(lines) - 1))
        tokens = re.split(r"(\s*,\s*|\s+)", lines[i])  # keeps the separators at odd indices
        k = 2 * draw(st.integers(0, len(tokens) // 2))
        if op == "garbage":
            tokens[k] = draw(GARBAGE)
            lines[i] = "".join(tokens)
        elif op == "delete":
            lines[i] = "".join(tokens[:max(k - 1, 0)] + tokens[k + 1:])
        elif op == "nan":
            tokens[k] = draw(st.sampled_from(["nan", "NaN", "NAN", "inf"]))
            lines[i] = "".join(tokens)
        elif op == "swap":
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "dup":
            lines.insert(j, lines[i])
    raw = ("\n".join(lines) + "\n").encode()
    if draw(st.booleans()):
        raw += draw(st.binary(min_size=1, max_size=16))
    if draw(st.booleans()):
        raw = raw[:draw(st.integers(0, len(raw)))]
    return raw


def data_lines(raw: bytes) -> int:
    """Non-blank, non-comment lines ("\\n"-separated), decoded as the reader decodes (UTF-8, else
    cp1252)."""
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("cp1252")
    return sum(1 for s in (ln.strip() for ln in text.split("\n")) if s and not s.startswith("#"))


FUZZ = settings(max_examples=300, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


@FUZZ
@given(raw=corrupted_files(), fmt=st.sampled_from([None, "two-column"]))
def test_fuzz_raise_or_every_row(tmp_path, raw, fmt):
    path = write(tmp_path, raw, "fuzz.txt")
    try:
        s = load_dhr_spectrum(path, fmt, wavelength_unit="nm", value_unit="fraction")
    except DataError as e:
        assert "fuzz.txt" in str(e) or "not valid" in str(e)
        return
    assert len(s) == data_lines(raw) == s.metadata["n_rows_file"]
    assert np.all(np.diff(s.wavelength_um) > 0) and np.all(np.isfinite(s.values))


@FUZZ
@given(raw=corrupted_files())
@example(raw=b"abc 0.5\n352 0.5\n353 0.5\n354 0.5\n!\x0b!")  # \v breaks lines for splitlines()
def test_fuzz_drop_accounts_for_every_row(tmp_path, raw):
    path = write(tmp_path, raw, "fuzz.txt")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            s = load_dhr_spectrum(path, "two-column", wavelength_unit="nm", value_unit="fraction",
                                  on_invalid="drop")
        except DataError:
            s = None
    assert all(issubclass(w.category, DataWarning) for w in caught), [str(w) for w in caught]
    dropped = [re.search(r"dropped (\d+) of (\d+) rows", str(w.message)) for w in caught]
    assert len(dropped) <= 1 and all(dropped)
    if s is None:
        return
    n_dropped = int(dropped[0].group(1)) if dropped else 0
    assert len(s) + n_dropped == data_lines(raw)
    assert s.metadata["n_dropped"] == n_dropped
    assert isinstance(s.to_frame(), pd.DataFrame)
