"""Generated unit mix-ups for every loader format, shared by tests/test_loader_fuzz.py (a few hundred
cases) and benchmarks/loader_fuzz.py (the full grid, many seeds).

A case writes one file from known truth (wavelengths in µm, angles in degrees, DHR as a fraction),
either faithfully (``"none"``: it must load, equal to the truth, with no warning) or with one mix-up:

=============== =========================================================== =====================
mix-up          what the file holds                                         expected
=============== =========================================================== =====================
wl_as_nm/um/m/  wavelengths written in another unit than the declared one   DataError naming the
wl_as_cm1       (declared by the format, a header, a column map or an       file and the unit the
                argument). Not generated: cm⁻¹ read as nm (undetectable by  numbers look like
                range, see pbrdf_fit.io._units)
zenith_rad      every angle written in radians, read as degrees             DataWarning
                (columns-rad: degrees written, read as radians)             "radians?" (or a
                                                                            DataError); DataError
header_unit     DHR values in percent under a fraction header and the       DataError
                reverse; a header stating wavenumbers (cm⁻¹)
header_number   malformed numbers in header lines (Scatterworks lambda,     DataError naming the
                ECOSTRESS counts / first value / angle, a column map's      line (ConfigError for
                constant wavelength)                                        the column map)
api             misuse of the loader's arguments                            TypeError, DataError
                                                                            or ConfigError with a
                                                                            message
=============== =========================================================== =====================

:func:`run_case` classifies the outcome: ``ok``; ``traceback`` (any other exception, a TypeError
on a file, or a foreign warning); ``unclear`` (the expected kind of error, but its message does not
name the file / the unit the numbers look like / the bad argument, or is longer than
:data:`MAX_MESSAGE` characters); ``silent`` (a mix-up loaded without an error or a DataWarning);
``wrong`` (a faithful file refused, warned about, or loaded with values other than the truth).
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import pbrdf_fit as pf
from pbrdf_fit.errors import ConfigError, DataError, DataWarning

FORMATS = ("nist-mueller-csv", "scatterworks-text", "canonical-csv", "canonical-parquet",
           "columns-um", "columns-nm", "columns-const", "columns-rad", "dhr-two-column",
           "dhr-ecostress")
MIXUPS = ("none", "wl_as_nm", "wl_as_um", "wl_as_m", "wl_as_cm1", "zenith_rad", "header_unit",
          "header_number", "api")
LINES_UM = (0.351, 0.532, 0.6328, 1.064, 3.39, 10.6)
TO_UM = {"nm": 1e-3, "um": 1.0, "m": 1e6}
LOOKS = {"nm": "nm", "um": "µm", "m": "m", "cm1": "cm⁻¹"}
OUTCOMES = ("ok", "traceback", "unclear", "silent", "wrong")
MAX_MESSAGE = 1500  # a message may name a path and list a few values, but never echo a file
BAD_NUMBERS = ("1.2.3", ".", "5..3", "", "1e", "--5", "+-1", "5.3.", "0x20", "1e5e3", "e5", "..")


@dataclass
class Case:
    fmt: str
    mixup: str
    path: Path | None
    call: object  # () -> table or DHRSpectrum
    expect: str  # "load" | "error" | "warn_or_error" | "api"
    names: tuple = ()  # texts the error message must contain (file name, unit it looks like, ...)
    truth_um: np.ndarray | None = None
    truth_values: np.ndarray | None = None
    truth_theta_r: np.ndarray | None = None
    detail: dict = field(default_factory=dict)


# formats whose wavelength unit is fixed (the others draw nm or um per case)
FIXED_UNIT = {"nist-mueller-csv": "um", "canonical-csv": "um", "canonical-parquet": "um",
              "columns-um": "um", "columns-rad": "um", "columns-nm": "nm"}


def applicable(fmt: str, mixup: str) -> bool:
    """Whether ``mixup`` can occur for ``fmt`` (for a drawn unit, :func:`build` may still say no)."""
    if mixup.startswith("wl_as_") and fmt in FIXED_UNIT:
        return _mixup_unit(mixup, FIXED_UNIT[fmt], None) is not None
    dhr = fmt.startswith("dhr-")
    if mixup == "zenith_rad":
        return not dhr
    if mixup == "header_unit":
        return dhr
    if mixup == "header_number":
        return fmt in ("scatterworks-text", "dhr-ecostress", "columns-const")
    return True


def _declared(fmt, rng):
    """The wavelength unit the loader will read the numbers in."""
    if fmt in ("scatterworks-text", "columns-const", "dhr-two-column", "dhr-ecostress"):
        return str(rng.choice(["nm", "um"]))
    return FIXED_UNIT[fmt]


def _written(lam_um, unit):
    """Wavelengths (µm) as numbers in ``unit`` (nm, um, m, cm1)."""
    return 1e4 / lam_um if unit == "cm1" else lam_um / TO_UM[unit]


def _mixup_unit(mixup, declared, rng):
    """The unit the numbers are written in (the declared one unless the mix-up is a wavelength one);
    ``None`` when the mix-up cannot apply (same unit; cm⁻¹ under nm is undetectable by design)."""
    if not mixup.startswith("wl_as_"):
        return declared
    unit = mixup.removeprefix("wl_as_")
    if unit == declared or (unit == "cm1" and declared == "nm"):
        return None
    return unit


def _num(x):
    return repr(float(x))


# ----------------------------------------------------------------------------- goniometer truth
def _geometry(rng):
    lams = rng.choice(LINES_UM, size=int(rng.integers(1, 3)), replace=False)
    tis = rng.choice([5.0, 10.0, 30.0, 41.4, 50.0, 70.0], size=int(rng.integers(1, 3)), replace=False)
    rows = []
    for lam, ti in itertools.product(lams, tis):
        trs = rng.choice(np.arange(0.0, 86.0, 5.0), size=int(rng.integers(2, 6)), replace=False)
        if trs.max() < 10:
            trs[0] = 40.0
        for tr in trs:
            pr = float(rng.choice([0.0, 30.0, 90.0, 150.0, -120.0, 180.0]))
            rows.append((lam, ti, 180.0, tr, pr))
    g = np.array(rows, dtype=np.float64)
    f00 = np.round(rng.uniform(0.01, 2.0, len(g)), 5)
    return g, f00


def _canonical_table(g, f00, lam_written, angles_written):
    import pandas as pd

    lam_w, (ti, pi, tr, pr) = lam_written, angles_written
    phi = (np.mod(pr - pi + 180.0 + 180.0, 360.0) - 180.0)
    phi = np.where(phi == -180.0, 180.0, phi)
    return pd.DataFrame({"wavelength_um": lam_w, "theta_i_deg": ti, "phi_i_deg": pi,
                         "theta_r_deg": tr, "phi_r_deg": pr, "phi_deg": phi, "f00": f00,
                         "f00_sigma": 0.03 * f00 + 1e-4, "source_line": np.arange(2, len(g) + 2),
                         "source_file": ["case.csv"] * len(g)})


def _goniometer_case(fmt, mixup, rng, folder):
    g, f00 = _geometry(rng)
    lam, ti, pi, tr, pr = g.T
    declared = _declared(fmt, rng)
    unit = _mixup_unit(mixup, declared, rng)
    if unit is None:
        return None
    radians = mixup == "zenith_rad"
    # numbers in radians: a faithful columns-rad file, or the zenith_rad mix-up of the others
    in_radians = radians != (fmt == "columns-rad")
    conv = np.deg2rad if in_radians else np.asarray
    file_named = True
    names = []
    expect = "load" if mixup == "none" else "error"
    if unit != declared:
        names.append(LOOKS[unit])
    if radians:
        expect = "error" if fmt == "columns-rad" else "warn_or_error"
        names.append("degrees" if fmt == "columns-rad" else "radians?")
    lam_w = _written(lam, unit)
    path = folder / f"case_{fmt}.{'parquet' if fmt == 'canonical-parquet' else 'txt'}"
    kw = {}
    if fmt == "nist-mueller-csv":
        # NIST convention: θi < 0 with φi = 0 for a source at azimuth 180°
        body = [",".join(_num(x) for x in (lw, -conv(a), 0.0, conv(b), conv(c), f))
                for lw, a, b, c, f in zip(lam_w, ti, tr, pr, f00)]
        path.write_text("lambda,thetai,phi,thetar,phir,f_r11\n" + "\n".join(body) + "\n")
    elif fmt == "scatterworks-text":
        # one wavelength per file; the zeniths are called phi, the azimuths theta
        keep = lam == lam[0]
        g, f00, lam, ti, pi, tr, pr, lam_w = (x[keep] for x in (g, f00, lam, ti, pi, tr, pr, lam_w))
        value = lam_w[0]
        header = ["# Scatterworks-style test file", f"# and is at a wavelength lambda = "
                  f"{value:.6g} {'nm' if declared == 'nm' else rng.choice(['um', 'µm'])}", "#",
                  "# phi_i     theta_i     phi_o     theta_o     brdf"]
        if mixup == "header_number":
            bad = str(rng.choice(BAD_NUMBERS))
            header[1] = f"# and is at a wavelength lambda = {bad} nm"
            expect, names = "error", ["line 2"]
        if rng.random() < 0.5:  # a comment after the column header is allowed
            header.append("# measured by a test")
        # signed viewing zenith: θr < 0 on the far side (φr + 180)
        body = [f"{conv(a):.6f} {conv(180.0):.6f} {conv(b):.6f} {conv(c):.6f} {f:.5e}"
                for a, b, c, f in zip(ti, tr, pr, f00)]
        path.write_text("\n".join(header + body) + "\n")
        lam_w = np.full(len(lam), float(f"{value:.6g}"))
        if unit == declared:
            lam = lam_w * TO_UM[declared]
    elif fmt.startswith("canonical"):
        t = _canonical_table(g, f00, lam_w, tuple(conv(a) for a in (ti, pi, tr, pr)))
        if fmt == "canonical-csv":
            pf.write_goniometer(t, path.with_suffix(".csv"))
            path = path.with_suffix(".csv")
        else:
            pf.write_goniometer(t, path)
    else:  # columns-*
        cmap = {"columns": {"theta_i": "ZI", "phi_i": "AI", "theta_r": "ZR", "phi_r": "AR",
                            "f00": "BRDF"}, "wavelength_unit": declared}
        if fmt == "columns-rad":
            cmap["angle_unit"] = "rad"
        if fmt == "columns-const":
            keep = lam == lam[0]
            g, f00, lam, ti, pi, tr, pr, lam_w = (x[keep] for x in (g, f00, lam, ti, pi, tr, pr,
                                                                    lam_w))
            cmap["wavelength"] = float(lam_w[0])
            if mixup == "header_number":  # YAML "wavelength: 1.2.3" is a string
                cmap["wavelength"] = str(rng.choice(BAD_NUMBERS))
                expect, names, file_named = "error", ["column map: wavelength"], False
            cols = ["ZI", "AI", "ZR", "AR", "BRDF"]
            rows = zip(*(conv(x) for x in (ti, pi, tr, pr)), f00)
        else:
            cmap["columns"]["wavelength"] = "LAM"
            cols = ["LAM", "ZI", "AI", "ZR", "AR", "BRDF"]
            rows = zip(lam_w, *(conv(x) for x in (ti, pi, tr, pr)), f00)
        path.write_text(" ".join(cols) + "\n" + "\n".join(" ".join(_num(v) for v in r)
                                                          for r in rows) + "\n")
        kw["column_map"] = cmap
    fmt_arg = "columns" if fmt.startswith("columns") else (None if rng.random() < 0.5 else fmt)
    return Case(fmt, mixup, path, lambda: pf.load_goniometer(path, fmt_arg, **kw), expect,
                (path.name, *names) if file_named else tuple(names), truth_um=lam,
                truth_theta_r=tr, detail={"declared": declared, "written": unit})


# ----------------------------------------------------------------------------- DHR
_UNIT_WORDS = {"nm": ("nm", "Nanometers"), "um": ("um", "Micrometers")}


def _dhr_case(fmt, mixup, rng, folder):
    n = int(rng.integers(5, 30))
    lam = np.round(np.sort(rng.uniform(0.3, 2.5, n)), 4)
    lam = np.unique(lam)
    dark = rng.random() < 0.25
    val = np.round(rng.uniform(0.004, 0.014, lam.size) if dark else rng.uniform(0.02, 0.98, lam.size), 5)
    declared = _declared(fmt, rng)
    unit = _mixup_unit(mixup, declared, rng)
    if unit is None:
        return None
    vunit = str(rng.choice(["fraction", "percent"]))
    by_header = rng.random() < 0.6
    names, expect = [], ("load" if mixup == "none" else "error")
    written_val = val * (100.0 if vunit == "percent" else 1.0)
    wu_header = declared
    if unit != declared:
        names.append(LOOKS[unit])
    if mixup == "header_unit":
        kind = str(rng.choice(["percent_as_fraction", "fraction_as_percent", "wavenumber"]))
        by_header = True
        if kind == "percent_as_fraction":  # percent numbers under a fraction header
            vunit, written_val = "fraction", np.maximum(val, 0.02) * 100.0
            names.append("percent")
        elif kind == "fraction_as_percent":  # fraction numbers under a percent header
            vunit, written_val = "percent", val
            names.append("a fraction")
        else:
            wu_header = "cm1"
            names.append("wavenumbers")
        if fmt == "dhr-ecostress" and kind == "wavenumber":
            names[-1] = "wavenumbers"
    # percent with a maximum ≤ 1.5 stated only by a header is refused until value_unit confirms
    if mixup != "header_unit" and vunit == "percent" and written_val.max() <= 1.5:
        by_header = False
    lam_w = _written(lam, unit)
    kw = {}
    if fmt == "dhr-two-column":
        wl_word = {"nm": "[nm]", "um": "[um]", "cm1": "[cm-1]"}[wu_header]
        first = "Wavenumber" if wu_header == "cm1" else "Wavelength"
        val_word = {"fraction": "[fraction]", "percent": "[%]"}[vunit]
        if by_header:
            head = f"# {first} {wl_word}, Reflectance {val_word}\n"
        else:
            head = "# a sphere measurement\n" if rng.random() < 0.5 else ""
            kw = {"wavelength_unit": declared, "value_unit": vunit}
        body = "".join(f"{_num(w)}, {_num(v)}\n" for w, v in zip(lam_w, written_val))
        text = head + body
    else:
        order = slice(None, None, -1) if rng.random() < 0.5 else slice(None)
        wl_tokens = [f"{w:.6g}" for w in lam_w[order]]
        val_tokens = [f"{v:.6g}" for v in written_val[order]]
        x_units = "Wavenumber (cm-1)" if wu_header == "cm1" else \
            f"Wavelength ({_UNIT_WORDS[declared][1].lower()})"
        first_x, last_x, count = wl_tokens[0], wl_tokens[-1], str(len(wl_tokens))
        angle = "10"
        if mixup == "header_number":
            bad = str(rng.choice(BAD_NUMBERS))
            which = str(rng.choice(["first", "count", "angle"]))
            first_x, count, angle = {"first": (bad, count, angle), "count": (first_x, bad, angle),
                                     "angle": (first_x, count, bad)}[which]
            names = [f"line {({'first': 8, 'count': 10, 'angle': 3})[which]}"]
        text = "\n".join([
            "Name: generated test spectrum", "Type: manmade",
            f"Measurement: Directional ({angle} Degree) Hemispherical Reflectance",
            "First Column: X", "Second Column: Y", f"X Units: {x_units}",
            f"Y Units: Reflectance ({vunit})", f"First X Value: {first_x}",
            f"Last X Value: {last_x}", f"Number of X Values: {count}", ""]
            + [f"{w}\t{v}" for w, v in zip(wl_tokens, val_tokens)]) + "\n"
        lam = np.array(wl_tokens, dtype=np.float64) * TO_UM.get(unit, 1.0)  # truth, file order
        written_val = np.array(val_tokens, dtype=np.float64)
        if vunit == "percent" and written_val.max() <= 1.5 and mixup != "header_unit":
            kw = {"value_unit": "percent"}  # the header states it; a dark percent is confirmed
    path = folder / "case_dhr.txt"
    path.write_text(text, encoding="utf-8")
    fmt_arg = None if rng.random() < 0.5 else fmt.removeprefix("dhr-")
    truth_val = written_val / (100.0 if vunit == "percent" else 1.0)
    return Case(fmt, mixup, path, lambda: pf.load_dhr_spectrum(path, fmt_arg, **kw), expect,
                (path.name, *names), truth_um=lam, truth_values=truth_val,
                detail={"declared": declared, "written": unit, "value_unit": vunit,
                        "by_header": by_header})


# ----------------------------------------------------------------------------- API misuse
def _api_case(fmt, rng, folder):
    dhr = fmt.startswith("dhr-")
    good = folder / "api.txt"
    good.write_text("# Wavelength [nm], Reflectance [fraction]\n400 0.5\n500 0.6\n" if dhr else
                    "lambda,thetai,phi,thetar,phir,f_r11\n0.532,-30,0,30,0,0.5\n")
    bad_paths = [5, None, 3.5, b"api.txt", [str(good)], {"path": 1}, object()]
    choice = int(rng.integers(0, 4))
    if choice == 0:
        bad = bad_paths[int(rng.integers(len(bad_paths)))]
        load = pf.load_dhr_spectrum if dhr else pf.load_goniometer
        return Case(fmt, "api", None, lambda: load(bad), "api", (type(bad).__name__,))
    if choice == 1:
        bad = [5, 1.0, ["two-column"], b"x"][int(rng.integers(4))]
        load = pf.load_dhr_spectrum if dhr else pf.load_goniometer
        return Case(fmt, "api", good, lambda: load(good, bad), "api", ("format",))
    if dhr:
        key = str(rng.choice(["wavelength_unit", "value_unit", "theta_i_deg", "specular_included",
                              "on_invalid"]))
        bad = {"wavelength_unit": [5, "mm", ["nm"], "n" * 500], "value_unit": [1.0, "%", "x" * 500],
               "theta_i_deg": ["8", float("nan"), 95, True], "specular_included": ["yes", 1],
               "on_invalid": [None, 5, ["raise"], "drop" * 100]}[key]
        value = bad[int(rng.integers(len(bad)))]  # long bad values: the message must cap them
        return Case(fmt, "api", good, lambda: pf.load_dhr_spectrum(good, **{key: value}), "api",
                    (key,))
    maps = [{"columns": None}, {"columns": {"theta_i": 1, "theta_r": 2, "f00": 3}, "wavelength": 1},
            {"columns": {1: "a", "theta_r": "b", "f00": "c"}, "wavelength": 1},
            {"columns": ["theta_i", "theta_r"]}, 5, {"columns": {"theta_i": "a", "theta_r": "b",
             "f00": "c"}, "wavelength": 1, "signed_zenith": "yes"}, {"columns": {"theta_i": "a",
             "theta_r": "b", "f00": "c"}, "wavelength": 1, "comment": 5},
            {"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"}, "wavelength": 1,
             "header": "none", "names": "abc"},
            {"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"}, "wavelength": True},
            {"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"}, "wavelength": "x" * 400},
            {"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"}, "wavelength": 1,
             "delimiter": 5}, {"columns": {"theta_i": "a", "theta_r": "b", "f00": "c"},
                               "wavelength": 1, 7: 1}]
    cmap = maps[int(rng.integers(len(maps)))]
    return Case(fmt, "api", good, lambda: pf.load_goniometer(good, column_map=cmap), "api",
                ("column",))


def build(fmt: str, mixup: str, seed: int, folder: Path) -> Case | None:
    """One case (``None`` where the mix-up does not apply to the format or to the drawn units)."""
    if not applicable(fmt, mixup):
        return None
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    if mixup == "api":
        return _api_case(fmt, rng, folder)
    if fmt.startswith("dhr-"):
        return _dhr_case(fmt, mixup, rng, folder)
    return _goniometer_case(fmt, mixup, rng, folder)


def run_case(case: Case) -> tuple[str, str]:
    """``(outcome, detail)``: outcome in :data:`OUTCOMES` (see the module docstring)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            out = case.call()
        except (DataError, ConfigError, TypeError) as e:
            msg = str(e)
            if type(e) is TypeError and case.expect != "api":
                return "traceback", f"TypeError on a file: {msg[:300]}"
            if not msg or len(msg) > MAX_MESSAGE:
                return "unclear", f"message of {len(msg)} characters: {msg[:300]}"
            if case.expect == "load":
                return "wrong", f"a faithful file was refused: {msg[:400]}"
            missing = [n for n in case.names if n not in msg]
            if missing:
                return "unclear", f"message lacks {missing}: {msg[:400]}"
            return "ok", type(e).__name__
        except Exception as e:  # noqa: BLE001 — any other exception is the bug being counted
            return "traceback", f"{type(e).__name__}: {str(e)[:300]}"
    warned = [str(w.message) for w in caught if issubclass(w.category, DataWarning)]
    others = [str(w.message) for w in caught if not issubclass(w.category, DataWarning)]
    if others:
        return "traceback", f"foreign warning: {others[0][:300]}"
    if case.expect == "warn_or_error":
        if any("radians?" in w and case.path.name in w for w in warned):
            return "ok", "DataWarning"
        return "silent", f"loaded without a radians? warning ({warned[:1]})"
    if case.expect in ("error", "api"):
        return "silent", f"loaded (warnings: {warned[:1]})"
    if warned:
        return "wrong", f"a faithful file warned: {warned[0][:300]}"
    lam = out["wavelength_um"].to_numpy() if hasattr(out, "columns") else out.wavelength_um
    truth = np.sort(case.truth_um) if not hasattr(out, "columns") else case.truth_um
    if lam.shape != truth.shape or not np.allclose(lam, truth, rtol=1e-9, atol=0):
        return "wrong", f"wavelengths {lam[:4]} != truth {truth[:4]}"
    if case.truth_theta_r is not None and not np.allclose(out["theta_r_deg"], case.truth_theta_r,
                                                          rtol=1e-9, atol=1e-9):
        return "wrong", f"theta_r {out['theta_r_deg'].to_numpy()[:4]} != {case.truth_theta_r[:4]}"
    if case.truth_values is not None:
        order = np.argsort(case.truth_um)
        if not np.allclose(out.values, case.truth_values[order], rtol=1e-9, atol=1e-12):
            return "wrong", f"values {out.values[:4]} != truth {case.truth_values[order][:4]}"
    return "ok", "loaded"
