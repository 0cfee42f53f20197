"""The output folder of a run (#24 items 1 and 5): one lock per folder, leftovers of interrupted
writes removed, ``--fresh``/``--resume``, and unexpected errors exit 3 pointing to a log file.

The fit itself is replaced by a stub (these tests are about what happens around it)."""

import os
import subprocess
import sys

import pytest
import yaml

import importlib

from pbrdf_fit._io_util import LOCK_NAME, is_partial_file
from pbrdf_fit.cli import build_parser, main

from test_config_schema import fast_raw

run_module = importlib.import_module("pbrdf_fit.run")   # pbrdf_fit.run is also the function


@pytest.fixture
def cfg(tmp_path):
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump(fast_raw(tmp_path / "out")))
    return path


@pytest.fixture
def stub_steps(monkeypatch):
    """Replace the work of a run by a record of the folder state it starts with."""
    seen = {}

    def steps(cfg, plan, tables, sd, out, timer, progress, echo):
        seen["files"] = sorted(p.relative_to(out).as_posix() for p in out.rglob("*"))
        seen["lock"] = (out / LOCK_NAME).read_text().strip()
        return {"exit_code": 0}

    monkeypatch.setattr(run_module, "_steps", steps)
    return seen


def _dead_pid():
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_a_second_run_into_a_locked_folder_exits_2_naming_the_holder(cfg, tmp_path, capsys, stub_steps):
    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / LOCK_NAME).write_text(f"{holder.pid}\n")
        assert main(["run", str(cfg), "--no-progress"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and f"pid {holder.pid}" in err and "in use" in err
        assert "files" not in stub_steps                          # nothing ran
        assert sorted(os.listdir(out)) == [LOCK_NAME]             # nothing written
    finally:
        holder.kill()
        holder.wait()


def test_a_stale_lock_is_taken_over_and_released(cfg, tmp_path, stub_steps):
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).write_text(f"{_dead_pid()}\n")
    assert main(["run", str(cfg), "--no-progress"]) == 0
    assert stub_steps["lock"] == str(os.getpid())
    assert not (out / LOCK_NAME).exists()                          # released at the end


def test_partial_files_of_an_interrupted_write_are_removed(cfg, tmp_path, stub_steps):
    out = tmp_path / "out"
    (out / "scenes" / "mirror").mkdir(parents=True)
    partial = [out / ".fit.nc.k2j4_9xq.nc", out / ".summary.json.abcdefgh.json",
               out / "scenes" / "mirror" / ".virtual_dhr.png.0a1b2c3d.png"]
    kept = [out / ".keep", out / ".fit.nc.short.nc", out / "notes.txt"]
    for p in partial + kept:
        p.write_text("x")
    assert all(is_partial_file(p) for p in partial) and not any(is_partial_file(p) for p in kept)
    assert main(["run", str(cfg), "--no-progress"]) == 0
    assert not any(p.exists() for p in partial) and all(p.exists() for p in kept)
    assert ".fit.nc.k2j4_9xq.nc" not in stub_steps["files"]


@pytest.mark.parametrize("flags, kept", [([], True), (["--resume"], True), (["--fresh"], False)])
def test_fresh_ignores_the_saved_map_and_chain(cfg, tmp_path, stub_steps, flags, kept):
    out = tmp_path / "out"
    out.mkdir()
    for name in ("map.json", "chain.h5"):
        (out / name).write_text("saved")
    assert main(["run", str(cfg), "--no-progress", *flags]) == 0
    assert (out / "map.json").exists() is kept and (out / "chain.h5").exists() is kept


def test_help_states_that_resume_is_the_default():
    sub = build_parser()._subparsers._group_actions[0].choices["run"]
    text = " ".join(sub.format_help().split())
    assert "--resume" in text and "(the default)" in text and "--fresh" in text
    with pytest.raises(SystemExit):
        main(["run", "x.yaml", "--fresh", "--resume"])           # one or the other


def test_unexpected_error_inside_a_run_exits_3_with_a_log_in_the_output_folder(cfg, tmp_path, capsys,
                                                                              monkeypatch):
    def broken(*a):
        raise TypeError("an internal bug")

    monkeypatch.setattr(run_module, "_steps", broken)
    assert main(["run", str(cfg), "--no-progress"]) == 3
    err = capsys.readouterr().err.strip()
    log = tmp_path / "out" / "pbrdf-fit-error.log"
    assert len(err.splitlines()) == 1 and "TypeError: an internal bug" in err and str(log) in err
    assert "Traceback (most recent call last)" in log.read_text() and "an internal bug" in log.read_text()
    assert not (tmp_path / "out" / LOCK_NAME).exists()


def test_unexpected_error_before_there_is_a_folder_logs_to_a_temporary_one(cfg, tmp_path, capsys,
                                                                          monkeypatch):
    def broken(config):
        raise KeyError("early")

    monkeypatch.setattr(run_module, "check_run", broken)
    assert main(["run", str(cfg)]) == 3
    err = capsys.readouterr().err.strip()
    path = err.split("traceback in ")[1].split(". Please")[0]
    from pathlib import Path
    log = Path(path)
    assert "pbrdf-fit-" in path and "KeyError" in log.read_text()
    log.unlink()
    log.parent.rmdir()
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("verb", ["export", "report"])
def test_export_and_report_refuse_a_folder_in_use(verb, tmp_path, capsys):
    """The verbs that read and rewrite a finished run folder take its lock too: while a run holds
    it they exit 2 naming the holder, before reading anything."""
    out = tmp_path / "run"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / LOCK_NAME).write_text(f"{holder.pid}\n")
        assert main([verb, str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and f"pid {holder.pid}" in err and "in use" in err, err
        assert sorted(os.listdir(out)) == [LOCK_NAME]
    finally:
        holder.kill()
        holder.wait()
