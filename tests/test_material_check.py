"""``pbrdf-fit check`` cannot be fooled (#24 item 6): the sidecar carries the SHA-256 of the files
written with it, an edited or missing file is reported by name, the verdict says which
cross-checks ran, and a material file may name only files beside it (#24 item 5)."""

import json
import re

import pytest

from pbrdf_fit.cli import main
from pbrdf_fit.io import material_dirsig as md

from material_case import build


@pytest.fixture
def exported(tmp_path):
    mat, report, spec = build(tmp_path)
    return md.export_material(tmp_path, "paint", mat, report, model_spec=spec)


def _edit_line(path, startswith, new):
    lines = path.read_text().splitlines()
    i = next(k for k, s in enumerate(lines) if s.startswith(startswith))
    lines[i] = new(lines[i])
    path.write_text("\n".join(lines) + "\n")


def _set_line(path, i, text):
    lines = path.read_text().splitlines()
    lines[i] = text
    path.write_text("\n".join(lines) + "\n")


def _first_row(path, block):
    lines = path.read_text().splitlines()
    return next(k for k, s in enumerate(lines) if s.strip() == block) + 2


def _shift_first_number(path, block, factor):
    lines = path.read_text().splitlines()
    i = _first_row(path, block)
    parts = lines[i].split()
    parts[0] = repr(float(parts[0]) * factor)
    lines[i] = " ".join(parts)
    path.write_text("\n".join(lines) + "\n")


TAMPER = {
    "reference wavelength": lambda p: _shift_first_number(p[".params"], "REFERENCE_BEGIN", 1.01),
    "THETA_LAB_DEG": lambda p: _edit_line(p[".params"], "THETA_LAB_DEG", lambda s: "THETA_LAB_DEG = 30.0"),
    "MODEL": lambda p: _edit_line(p[".params"], "MODEL", lambda s: s.replace('"lambertian", ', "")),
    "gain wavelengths": lambda p: _shift_first_number(p[".params"], "GAIN_BEGIN", 1.02),
    "ems truncated": lambda p: p[".ems"].write_text(
        "\n".join(p[".ems"].read_text().splitlines()[:len(p[".ems"].read_text().splitlines()) // 2 + 60]) + "\n"),
    "ems weight 7.5": lambda p: _set_line(p[".ems"], 30, "7.500000"),
}


def test_the_sidecar_records_the_checksums_of_the_files_written_with_it(exported):
    side = json.loads(exported[".json"].read_text())
    for suffix in (".mat", ".params", ".ems"):
        assert side["files"][f"paint{suffix}"]["sha256"] == md.file_sha256(exported[suffix])


def test_untouched_export_passes_and_says_what_ran(exported, capsys):
    assert main(["check", str(exported[".mat"])]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert "PASS" in last and "checksums: ok (paint.mat, paint.params, paint.ems)" in last
    assert "sidecar cross-check: ok" in last and "emissivity file: ok" in last


@pytest.mark.parametrize("what", list(TAMPER))
def test_tampered_file_is_reported_by_name(exported, capsys, what):
    TAMPER[what](exported)
    assert main(["check", str(exported[".mat"])]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    which = "paint.ems" if what.startswith("ems") else "paint.params"
    assert f"{which} was changed after export" in err, err


@pytest.mark.parametrize("what", list(TAMPER))
def test_tampered_file_without_sidecar_is_not_a_silent_pass(exported, capsys, what):
    """With the sidecar deleted the checksums cannot run: the verdict says so, and what can still
    be checked (the .ems against the .params material, the .params' own sanity) still is."""
    exported[".json"].unlink()
    TAMPER[what](exported)
    rc = main(["check", str(exported[".mat"])])
    cap = capsys.readouterr()
    if rc == 0:
        last = cap.out.strip().splitlines()[-1]
        assert "checksums: skipped (no sidecar)" in last and "sidecar cross-check: skipped (no sidecar)" in last
    else:
        assert rc in (1, 2) and "Traceback" not in cap.err
    if what.startswith("ems"):
        assert rc == 2 and "emissivity file" in cap.err


def test_deleted_sidecar_is_stated(exported, capsys):
    exported[".json"].unlink()
    assert main(["check", str(exported[".mat"])]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert "sidecar cross-check: skipped (no sidecar)" in last and "checksums: skipped" in last


def test_missing_file_is_named(exported, capsys):
    exported[".ems"].unlink()
    assert main(["check", str(exported[".mat"])]) == 2
    assert "paint.ems" in capsys.readouterr().err


@pytest.mark.parametrize("text", ["[1, 2]", '{"interpolation": ', "\x00\x01binary"])
def test_broken_sidecar_is_an_error_not_a_traceback(exported, capsys, text):
    exported[".json"].write_text(text)
    assert main(["check", str(exported[".mat"])]) == 2
    err = capsys.readouterr().err
    assert "sidecar" in err and "Traceback" not in err


def test_theta_lab_not_a_number(exported, capsys):
    exported[".json"].unlink()
    _edit_line(exported[".params"], "THETA_LAB_DEG", lambda s: "THETA_LAB_DEG = abc")
    assert main(["check", str(exported[".mat"])]) == 2
    assert "THETA_LAB_DEG = 'abc'" in capsys.readouterr().err


@pytest.mark.parametrize("key", ["PARAMETER_FILE", "FILENAME"])
def test_material_entry_may_name_only_files_beside_it(exported, capsys, tmp_path, key):
    secret = tmp_path.parent / "secret.txt"
    secret.write_text("TOP SECRET first line\n")
    text = exported[".mat"].read_text()
    text = re.sub(rf"{key} = \S+", f"{key} = ../{secret.name}", text)
    exported[".mat"].write_text(text)
    assert main(["check", str(exported[".mat"])]) == 2
    err = capsys.readouterr().err
    assert f"{key} = '../secret.txt' must name a file beside the .mat" in err
    assert "TOP SECRET" not in err
