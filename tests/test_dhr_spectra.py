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


# --- unit sanity --------------------------------------------------------------------------------

@pytest.mark.parametrize("text, line, match", [
    ("# Wavelength [um], Reflectance\n0.5 0.9\n632.8 0.9\n", 3,
     r"declared µm but the wavelength 632\.8 µm is outside the plausible range \[0\.1, 100\] µm: "
     r"this looks like nm \(632\.8 nm = 0\.6328 µm\)"),
    ("# Wavelength [um], Reflectance\n5e-07 0.9\n6.328e-07 0.9\n", 3,
     r"\(2 of 2 rows are outside; also 5e-07\): this looks like m \(6\.328e-07 m = 0\.6328 µm\)"),
    ("# Wavelength [um], Reflectance\n15803 0.9\n20000 0.9\n", 3,
     r"cm⁻¹ wavenumbers \(20000 cm⁻¹ = 0\.5 µm\)"),
    ("# Wavelength [nm], Reflectance\n532 0.9\n0.6328 0.9\n", 3,
     r"declared nm but the wavelength 0\.6328 nm = 0\.0006328 µm .*looks like µm \(0\.6328 µm\). "
     r"Fix the header"),
])
def test_wavelength_in_another_unit_names_the_likely_unit(tmp_path, text, line, match):
    raises_at(write(tmp_path, text), line, match, **FRACTION)


def test_wavelength_argument_in_the_wrong_unit_says_which_to_pass(tmp_path):
    path = write(tmp_path, "400 0.9\n500 0.92\n")
    raises_at(path, 2, r"declared µm but the wavelength 500 µm .*looks like nm .*Pass "
                       r"wavelength_unit='nm'", wavelength_unit="um", **FRACTION)


@pytest.mark.parametrize("header", ["# Wavenumber [cm-1], Reflectance",
                                    "# Wavelength (cm^-1), DHR", "# wave number [1/cm], R"])
def test_wavenumber_header_is_refused(tmp_path, header):
    path = write(tmp_path, f"{header}\n4000 0.9\n5000 0.92\n")
    raises_at(path, 1, r"the header states wavenumbers \(cm⁻¹\).*10⁴ / wavenumber", **FRACTION)


def test_ecostress_wavenumber_x_units_are_refused(tmp_path):
    text = ECOSTRESS.read_text().replace("X Units: Wavelength (micrometers)",
                                         "X Units: Wavenumber (cm-1)")
    raises_at(write(tmp_path, text, "eco.txt"), 16, r"wavenumbers")


def test_dark_percent_loads_when_the_unit_is_stated_as_an_argument(tmp_path):
    """1.33 % at most: read as percent when value_unit='percent' says so (header or not)."""
    rows = "400 0.40\n500 0.91\n600 1.33\n"
    for text in (rows, "# Wavelength [nm], Reflectance [%]\n" + rows):
        s = load_dhr_spectrum(write(tmp_path, text), wavelength_unit="nm", value_unit="percent")
        assert s.values == pytest.approx([0.004, 0.0091, 0.0133], rel=1e-12)
        assert s.metadata["file_value_unit"] == "percent"
        assert s.metadata["max_value"] == pytest.approx(0.0133, rel=1e-12)
    # stated only by the header, a maximum of 1.33 is as likely a fraction under a copied [%]
    raises_at(write(tmp_path, "# Wavelength [nm], Reflectance [%]\n" + rows), 4,
              r"declared percent \(by the file\) but the largest value is 1\.33: this looks like a "
              r"fraction\. If it really is percent .* pass value_unit='percent' to confirm")


def test_stated_fraction_is_honoured_never_rescaled(tmp_path):
    """0.4–1.0 under [fraction] is a DHR of 0.4–1.0 (even if someone meant percent): a fraction
    in that range is plausible, so the stated unit stands (module docstring)."""
    path = write(tmp_path, "# Wavelength [nm], Reflectance [fraction]\n400 0.4\n500 0.7\n600 1.0\n")
    s = load_dhr_spectrum(path)
    assert s.values == pytest.approx([0.4, 0.7, 1.0]) and s.metadata["file_value_unit"] == "fraction"
    raises_at(path, None, "value_unit='percent' was passed but the file states 'fraction'",
              value_unit="percent")


@pytest.mark.parametrize("old, new, line, match", [
    ("(10 Degree)", "(1.2.3 Degree)", 13, r"incidence angle '1\.2\.3' is not a number of degrees"),
    ("(10 Degree)", "(. Degree)", 13, r"incidence angle '\.' is not a number"),
    ("(10 Degree)", "(95 Degree)", 13, r"incidence angle '95' is not a number of degrees in \[0, 90\)"),
    ("First X Value: 2.5000", "First X Value: 2.5.0", 18, r"First X Value is '2\.5\.0'"),
    ("First X Value: 2.5000", "First X Value: 5..3", 18, r"First X Value is '5\.\.3'"),
    ("Number of X Values: 40", "Number of X Values: 4.0", 20, r"Number of X Values is '4\.0'"),
    ("Number of X Values: 40", "Number of X Values: ²", 20, r"Number of X Values is '²'"),
])
def test_ecostress_malformed_header_numbers_name_the_line(tmp_path, old, new, line, match):
    text = ECOSTRESS.read_text()
    assert old in text
    raises_at(write(tmp_path, text.replace(old, new), "eco.txt"), line, match)


@pytest.mark.parametrize("path", [5, None, 3.5, b"spec.txt", ["spec.txt"]])
def test_path_that_is_not_a_path_is_a_type_error(path):
    with pytest.raises(TypeError, match=rf"load_dhr_spectrum: path = .* \({type(path).__name__}\) "
                                        r"is not a file path; pass a str or os.PathLike"):
        load_dhr_spectrum(path)


@pytest.mark.parametrize("kw, match", [
    ({"format": 5}, r"format = 5 \(int\) is not a format name; pass one of \['two-column', 'ecostress'\]"),
    ({"wavelength_unit": 5}, r"wavelength_unit = 5 \(int\) is not a unit name"),
    ({"value_unit": ["percent"]}, r"value_unit = \['percent'\] \(list\) is not a unit name"),
    ({"on_invalid": ["raise"]}, r"on_invalid = \['raise'\] is not a valid policy"),
])
def test_arguments_of_the_wrong_type_say_so(tmp_path, kw, match):
    with pytest.raises((TypeError, DataError), match=match):
        load_dhr_spectrum(write(tmp_path, GOOD), **kw)


def test_long_bad_values_are_quoted_capped(tmp_path):
    with pytest.raises(DataError) as e:
        load_dhr_spectrum(write(tmp_path, GOOD), value_unit="p" * 5000)
    assert "(cut; 5002 characters)" in str(e.value) and len(str(e.value)) < 400
    with pytest.raises(DataError, match=r"unknown DHR spectrum format 'tttt") as e:
        load_dhr_spectrum(write(tmp_path, GOOD), "t" * 5000)
    assert len(str(e.value)) < 400
    msg = raises_at(write(tmp_path, GOOD.replace("500 0.92", "500 " + "9" * 3000 + "x")), 3,
                    r"is not a finite number", format="two-column", **FRACTION)
    assert len(msg) < 700
