"""Hypothesis-generated corrupt goniometer files (a DataError or every row accounted for, never a
crash) and unit mix-ups over every loader format (refused or warned about, never accepted silently)."""

import itertools
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import loader_cases as lc
from pbrdf_fit.errors import DataError, DataWarning
from pbrdf_fit.io import load_dhr_spectrum, load_goniometer

HEADER = "lambda,thetai,phi,thetar,phir,f_r11,f_r12/f_r11,f_r33/f_r11"
VALID = [HEADER] + [f"0.6328,{-ti},0,{tr},{pr},{0.1 + 0.01 * k},0.0{k},-0.5"
                    for k, (ti, tr, pr) in enumerate([(10, 20, 0), (10, 30, 45), (30, 30, 180),
                                                      (30, 60, -90), (50, 5, 10), (70, 80, 0)])]
GARBAGE = st.sampled_from(["abc", "nan", "NaN", "inf", "-inf", "", "1e999", "0x10", "1,2", "--1",
                           "-5", "95", "-95", "1e-400", " ", "\t", "1.5.2", "١٢", "None", "'1'"])


@st.composite
def corrupt_file(draw):
    lines = list(VALID)
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["token", "delete_field", "add_field", "duplicate", "swap",
                                     "truncate", "bytes", "drop_header", "blank", "comment"]))
        row = draw(st.integers(0, len(lines) - 1))
        fields = lines[row].split(",")
        if kind == "token":
            fields[draw(st.integers(0, len(fields) - 1))] = draw(GARBAGE)
            lines[row] = ",".join(fields)
        elif kind == "delete_field" and len(fields) > 1:
            del fields[draw(st.integers(0, len(fields) - 1))]
            lines[row] = ",".join(fields)
        elif kind == "add_field":
            lines[row] = lines[row] + ",1"
        elif kind == "duplicate":
            lines.insert(row, lines[row])
        elif kind == "swap" and row > 1:
            lines[row], lines[1] = lines[1], lines[row]
        elif kind == "drop_header":
            lines = lines[1:] or lines
        elif kind == "blank":
            lines.insert(row + 1, "")
        elif kind == "comment":
            lines.insert(row + 1, "# a comment")
    data = ("\n".join(lines) + "\n").encode()
    if draw(st.booleans()):
        kind = draw(st.sampled_from(["truncate", "bytes", "none"]))
        if kind == "truncate":
            data = data[: draw(st.integers(0, len(data)))]
        elif kind == "bytes":
            at = draw(st.integers(0, len(data)))
            data = data[:at] + draw(st.binary(min_size=1, max_size=8)) + data[at:]
    return data


def _data_lines(raw: bytes) -> int:
    # decoded as the loaders decode (pbrdf_fit.io._text: UTF-8, else cp1252): a lone 0xA0 byte
    # is cp1252's no-break space, a blank line to the loader, not a data line (U+FFFD) to count
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("cp1252", errors="replace")
    lines = [s.strip() for s in text.split("\n")]
    lines = [s for s in lines if s and not s.startswith("#")]
    return len(lines) - 1  # header


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(raw=corrupt_file(), policy=st.sampled_from(["raise", "drop"]))
def test_corrupt_files_raise_data_error_or_keep_every_row(tmp_path, raw, policy):
    path = tmp_path / "fuzz.csv"
    path.write_bytes(raw)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            table = load_goniometer(path, format="nist-mueller-csv", on_invalid=policy)
        except DataError as e:
            event("DataError")
            assert str(path) in str(e) or "fuzz.csv" in str(e)
            return
    event(f"loaded ({policy}, {'some dropped' if table.attrs['dropped_rows'] else 'all kept'})")
    dropped = [w for w in caught if issubclass(w.category, DataWarning)]
    others = [w for w in caught if not issubclass(w.category, DataWarning)]
    assert not others, [str(w.message) for w in others]
    n = _data_lines(raw)
    assert len(table) + table.attrs["dropped_rows"] == n
    assert (table.attrs["dropped_rows"] > 0) == bool(dropped)
    if policy == "raise":
        assert table.attrs["dropped_rows"] == 0
    numeric = table.drop(columns=["source_file"]).to_numpy(np.float64)
    assert np.isfinite(numeric).all()
    assert table["theta_i_deg"].between(0, 90).all() and (table["f00"] >= 0).all()
    assert not table.duplicated(["wavelength_um", "theta_i_deg", "phi_i_deg", "theta_r_deg",
                                 "phi_r_deg"]).any()


# --------------------------------------------------------------------------- unit mix-ups
# Every loader format (goniometer: NIST, Scatterworks, canonical CSV / Parquet, column maps in µm,
# nm, radians or with a constant wavelength; DHR: two-column, ECOSTRESS) with one generated unit
# mix-up (tests/loader_cases.py): wavelengths in nm / µm / m / cm⁻¹ against the declared unit,
# radian zeniths read as degrees (and the reverse), header units that contradict the values,
# malformed header numbers, API misuse. Each must end in an error (or, for radian-looking
# zeniths, a DataWarning) whose message names the file and the unit the numbers look like: no
# other exception, no silent acceptance. The faithful file ("none") must load to the truth with
# no warning. benchmarks/loader_fuzz.py runs the same cases over many more seeds.
GRID = [(f, m) for f, m in itertools.product(lc.FORMATS, lc.MIXUPS) if lc.applicable(f, m)]


def _first_case(fmt, mixup, folder, seeds=range(40)):
    """The first seed whose drawn units admit the mix-up (e.g. wl_as_nm needs a µm declaration)."""
    for seed in seeds:
        case = lc.build(fmt, mixup, seed, folder / str(seed))
        if case is not None:
            return case
    raise AssertionError(f"no seed in {seeds} builds a {mixup} case for {fmt}")


@pytest.mark.parametrize("fmt, mixup", GRID)
def test_every_format_and_mixup_is_refused_or_loads_faithfully(tmp_path, fmt, mixup):
    case = _first_case(fmt, mixup, tmp_path)
    outcome, detail = lc.run_case(case)
    assert outcome == "ok", (fmt, mixup, outcome, detail)


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(GRID), seed=st.integers(0, 2**31 - 1))
def test_generated_unit_mixups_never_crash_and_never_slip_through(tmp_path_factory, kind, seed):
    fmt, mixup = kind
    case = lc.build(fmt, mixup, seed, tmp_path_factory.mktemp("mix"))
    if case is None:  # the drawn declaration does not admit this mix-up (e.g. nm read as nm)
        event("not applicable")
        return
    outcome, detail = lc.run_case(case)
    event(f"{mixup}: {outcome}")
    assert outcome == "ok", (fmt, mixup, seed, outcome, detail)


# --------------------------------------------------------------------------- header numbers
TOKEN = st.text(alphabet="0123456789.eE+-x ,٣()µnm", max_size=8)
SW_FILE = ("# generated\n# and is at a wavelength lambda = {token} nm\n"
           "# phi_i     theta_i     phi_o     theta_o     brdf\n"
           "30.0 -180.0 -40.0 0.0 0.01\n30.0 -180.0 30.0 0.0 0.5\n")
ECO_FILE = "\n".join([
    "Name: generated", "Measurement: Directional ({angle} Degree) Hemispherical Reflectance",
    "X Units: Wavelength (micrometers)", "Y Units: Reflectance (percent)",
    "First X Value: {first}", "Last X Value: 0.5", "Number of X Values: {count}", "",
    "0.4 40.0", "0.5 50.0", ""])


def _is_number(token):
    import re

    return re.fullmatch(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", token) is not None


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(token=TOKEN)
def test_scatterworks_lambda_token_is_a_number_or_a_data_error_naming_the_line(tmp_path, token):
    path = tmp_path / "sw.txt"
    path.write_text(SW_FILE.format(token=token), encoding="utf-8")
    try:
        t = load_goniometer(path)
    except DataError as e:
        assert "sw.txt', line 2: header" in str(e), str(e)
        return
    # accepted: an ASCII number (a unit glued on or a sentence's full stop aside) in 0.1–100 µm
    value = token.split()[0].rstrip(".,;:") or token.split()[0]
    value = value[:-2] if value[-2:].lower() in ("nm", "um", "µm") else value  # "532nm"
    assert _is_number(value), token
    lam = t["wavelength_um"].iloc[0]
    assert 0.1 <= lam <= 100 and lam == pytest.approx(float(value) / 1e3, rel=1e-15)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(field=st.sampled_from(["angle", "first", "count"]), token=TOKEN)
def test_ecostress_header_numbers_are_numbers_or_a_data_error_naming_the_line(tmp_path, field, token):
    values = {"angle": "10", "first": "0.4", "count": "2", field: token}
    path = tmp_path / "eco.txt"
    path.write_text(ECO_FILE.format(**values), encoding="utf-8")
    line = {"angle": 2, "first": 5, "count": 7}[field]
    try:
        s = load_dhr_spectrum(path)
    except DataError as e:
        assert "eco.txt" in str(e) and f"line {line}" in str(e), str(e)
        return
    assert s.wavelength_um.tolist() == [0.4, 0.5]  # accepted only when the header agrees
    if field == "angle":
        assert _is_number(token.strip()) and s.theta_i_deg == float(token)
