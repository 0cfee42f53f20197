"""The main job from a YAML run file: end to end, reproducible from the resolved config, strict
configuration errors (exit code 2, nothing written)."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from pbrdf_fit.cli import main
from pbrdf_fit.config import load_config
from pbrdf_fit.errors import ConfigError
from pbrdf_fit.run import run

from conftest import ROOT

FAST = ROOT / "configs" / "fast_diffuse.yaml"


def _raw(**changes):
    raw = yaml.safe_load(FAST.read_text())
    raw.update(changes)
    return raw


def test_run_end_to_end_and_again_from_the_resolved_config(tmp_path, fast_run):
    out, s1 = fast_run
    for name in ("resolved_config.yaml", "fit.nc", "summary.json", "fast_diffuse.mat", "map.json",
                 "fast_diffuse.params", "fast_diffuse.ems", "fast_diffuse.json", "chain.h5",
                 "report.html"):
        assert (out / name).is_file(), name
    assert not list(out.glob("*.tmp*")) and not list(out.glob(".*"))
    assert s1["exit_code"] == 0 and s1["passed"] and s1["approach"] in ("I", "II", "III")
    v = s1["versions"]                           # what decided the numbers
    assert v["pbrdf_fit"] and v["python"] and v["jax"] and v["numpy"] and "arviz" in v
    comp = s1["compilation"]                     # every JAX compilation counted, per step
    assert {"load", "fit", "spectral"} <= set(comp["steps"])
    assert comp["total"]["compiles"] >= sum(st["compiles"] for st in comp["steps"].values()) >= 0
    again = load_config(out / "resolved_config.yaml")
    again["output"] = str(tmp_path / "b")
    s2 = run(again, progress=False, echo=lambda *a: None)
    np.testing.assert_array_equal(s2["map_params"]["rho_L"], s1["map_params"]["rho_L"])
    j1 = json.loads((out / "fast_diffuse.json").read_text())
    j2 = json.loads((tmp_path / "b" / "fast_diffuse.json").read_text())
    assert j1["interpolation"] == j2["interpolation"]
    assert "restored" not in s2.get("map_termination", "")  # a new folder: nothing to restore


def test_compile_stats_count_each_new_compilation():
    import jax
    import jax.numpy as jnp

    from pbrdf_fit._jax import compile_stats

    x = jnp.arange(7.0).block_until_ready()      # (creating the input compiles too)
    before = compile_stats()
    jax.jit(lambda x: x * 3.0 + 1.0)(x).block_until_ready()
    mid = compile_stats()
    assert mid["compiles"] == before["compiles"] + 1 and mid["compile_s"] > before["compile_s"]
    jax.jit(lambda x: x * 3.0 + 1.0)  # defined, never called: nothing compiles
    assert compile_stats()["compiles"] == mid["compiles"]


def test_export_and_check_verbs_on_a_finished_run(tmp_path, fast_run, capsys):
    import shutil

    out = tmp_path / "run"            # a copy: the verbs lock the folder, which other tests share
    shutil.copytree(fast_run[0], out)
    assert main(["export", str(out), "--out", str(tmp_path / "x")]) == 0
    for suffix in (".mat", ".params", ".ems", ".json"):
        a, b = (out / f"fast_diffuse{suffix}").read_text(), (tmp_path / "x" / f"fast_diffuse{suffix}").read_text()
        assert a == b, suffix
    scene = tmp_path / "scene.yaml"
    scene.write_text("name: s0_sky\nkind: mirror_sphere\neffects: [sky]\npolarization: s0\n"
                     "wavelengths_um: [0.6328, 1.06]\nsize: 32\n")
    assert main(["render", str(out / "fast_diffuse.mat"), str(scene), "--out", str(tmp_path / "r")]) == 0
    meta = json.loads((tmp_path / "r" / "scene.json").read_text())
    assert meta["counts"]["mueller_products"] == 0 and (tmp_path / "r" / "virtual_dhr.png").is_file()
    capsys.readouterr()
    assert main(["check", str(out / "fast_diffuse.mat")]) == 0
    text = capsys.readouterr().out
    assert "T2 interpolated DHR: PASS" in text and "T3 emission polarization: PASS" in text
    # a hand-edited parameter file no longer matches its sidecar: reported, never trusted
    params = (tmp_path / "x" / "fast_diffuse.params").read_text().splitlines()
    i = next(k for k, line in enumerate(params) if line.strip() == "REFERENCE_BEGIN") + 2
    wl, value = params[i].split()[:2]
    params[i] = f"{wl} {float(value) * 1.2!r}"
    (tmp_path / "x" / "fast_diffuse.params").write_text("\n".join(params) + "\n")
    assert main(["check", str(tmp_path / "x" / "fast_diffuse.mat")]) == 2
    err = capsys.readouterr().err
    # caught by the sidecar's checksum, naming the file
    assert "fast_diffuse.params was changed after export" in err and len(err.strip().splitlines()) == 1


def test_init_writes_a_valid_commented_starter(tmp_path, capsys):
    path = tmp_path / "starter.yaml"
    gonio = str(ROOT / "data" / "white_paint" / "goniometer_mueller.csv")
    dhr = str(ROOT / "data" / "white_paint" / "dhr.txt")
    assert main(["init", str(path), "--preset", "priest_germer_shadowed", "--option",
                 "bulk=[polarized_bulk]", "--goniometer", gonio, "--dhr", dhr]) == 0
    said = capsys.readouterr().out
    assert f"'pbrdf-fit validate {path}'" in said and "`" not in said    # plain words, no RST
    cfg = load_config(path)
    assert set(cfg["parameters"]) == {"n", "k", "sigma", "rho_B"}
    assert cfg["model"]["options"] == {"bulk": ["polarized_bulk"]}
    assert cfg["fit"]["sampler"]["moves"] == "auto" and cfg["fit"]["sampler"]["ess_above"] == 400
    assert path.read_text().count("#") > 20
    assert main(["init", str(path)]) == 2           # never overwrites without --force
    assert "exists" in capsys.readouterr().err


@pytest.mark.parametrize("edit, pattern", [
    (lambda t: t.replace("seed: 1", "seeds: 1"), r"line 7: unknown key 'seeds'; did you mean 'seed'"),
    (lambda t: t.replace("seed: 1", "seed: one"), r"line 7: seed = 'one' has type str; expected int"),
    (lambda t: t.replace("goniometer_scalar.csv", "nope.csv"), r"line 9: data.goniometer\[0\]: file .* does not exist"),
    (lambda t: t.replace("  sampler: {max", "  samplr: {max"), r"unknown key 'fit.samplr'; did you mean 'sampler'"),
    (lambda t: t.replace("preset: priest_germer", "preset: priest_germr"), r"unknown preset 'priest_germr'"),
    (lambda t: t.replace("  dhr: {path", "  xdhr: {path").replace("xdhr", "#dhr"), r"needs data.dhr.path"),
    (lambda t: t.replace("rho_L: {prior", "rho_X: {prior"), r"missing \['rho_L'\], unknown \['rho_X'\]"),
    (lambda t: t.replace("effects: [sky]", "effects: [skies]"), r"scenes\[0\]\.effects: unknown effect 'skies'"),
    (lambda t: t.replace("wavelengths_um: [0.6328]", "wavelengths_um: [12.0]"),
     r"scenes\[0\] \(mirror\): wavelengths \[12.0\] µm lie outside the fit's reference range"),
])
def test_bad_configs_exit_2_with_one_line_and_write_nothing(tmp_path, capsys, edit, pattern):
    text = edit(FAST.read_text()).replace("../", str(ROOT) + "/").replace(
        "output: " + str(ROOT) + "/reports/runs/fast_diffuse", f"output: {tmp_path / 'out'}")
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(text)
    assert main(["run", str(cfg), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and re.search(pattern, err), err
    assert not (tmp_path / "out").exists()


def test_validate_command(capsys):
    assert main(["validate", str(FAST)]) == 0
    assert "is valid" in capsys.readouterr().out
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(ROOT / "configs" / "missing.yaml")


def _absolute(raw):
    """``raw`` with its data paths made absolute (so it can be written anywhere)."""
    data = raw["data"]
    return {**raw, "data": {**data, "goniometer": [str((FAST.parent / g).resolve()) for g in data["goniometer"]],
                            "dhr": {**data["dhr"], "path": str((FAST.parent / data["dhr"]["path"]).resolve())}}}


def test_a_single_fit_wavelength_runs_with_approach_I_and_says_why(tmp_path, capsys):
    """One laser line: II and III (gains over a range) are not defined, so `recommend` takes I and
    says why; asking for II explicitly is a configuration error (exit 2), caught by `validate`."""
    raw = _absolute(_raw(output=str(tmp_path / "out")))
    raw["data"]["wavelengths"] = [0.325]
    raw["fit"]["sampler"] = False
    raw["scenes"], raw["report"] = [], {"enabled": False}
    summary = run(raw, progress=False, echo=lambda *a: None)
    assert summary["exit_code"] == 0 and summary["approach"] == "I"
    assert any("II, III: not defined for 1 fit wavelength" in r for r in summary["recommendation"]["reasons"])
    assert summary["sphere_agreement"]["n"] == 1
    assert (tmp_path / "out" / "fast_diffuse.mat").is_file()
    raw["spectral"] = {"approach": "II"}
    raw["output"] = str(tmp_path / "out2")
    cfg = tmp_path / "two.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    capsys.readouterr()
    assert main(["validate", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "spectral.approach = 'II' needs at least 2 fit wavelengths" in err and "0.325" in err, err
    assert not (tmp_path / "out2").exists()


def test_held_out_data_alone_score_the_runs_model(tmp_path):
    """``data.held_out`` without ``compare:`` candidates is not silently unused: the run's own
    model is scored on it (compare.json, summary.json), here every 7th row of the white paint's
    scalar file predicted by a fit of its scalar file (a file at other wavelengths, its Mueller file, is
    refused before anything is written). The rms is recomputed independently from the MAP."""
    raw = _absolute(_raw(output=str(tmp_path / "out")))
    scalar, mueller = raw["data"]["goniometer"]
    raw["data"]["goniometer"], raw["data"]["held_out"] = [scalar], [mueller]
    raw["fit"]["sampler"], raw["fit"]["n_check_draws"] = False, 0
    with pytest.raises(ConfigError, match=r"data\.held_out\[0\] = .*goniometer_mueller\.csv.*: "
                       r"wavelength\(s\) 0\.6328, 1\.06, 10\.6 µm are not fitted; allowed: the "
                       r"fit wavelengths 0\.325, 3\.39 µm"):
        run(raw, progress=False, echo=lambda *a: None)
    assert not (tmp_path / "out").exists()                            # nothing written
    lines = Path(scalar).read_text().splitlines(keepends=True)        # a subset, same lines
    part = tmp_path / "held.csv"
    part.write_text("".join(lines[:2] + lines[2::7]))
    raw["data"]["held_out"] = [str(part)]
    raw["scenes"], raw["report"], raw["export"] = [], {"enabled": False}, {"enabled": False}
    summary = run(raw, progress=False, echo=lambda *a: None)
    rows = json.loads((tmp_path / "out" / "compare.json").read_text())["rows"]
    assert [r["name"] for r in rows] == [r["name"] for r in summary["comparison"]["rows"]] == ["fast_diffuse"]
    (held,) = rows[0]["held_out"]
    import pbrdf_fit as pf

    table = pf.load_goniometer(part)
    wl = np.asarray(summary["wavelengths"])
    rho = np.ravel(summary["map_params"]["rho_L"])[
        np.argmin(np.abs(wl[None] - table["wavelength_um"].to_numpy()[:, None]), axis=1)]
    want = np.sqrt(np.mean((np.log(rho / np.pi) - np.log(table["f00"].to_numpy())) ** 2))
    assert held["n"] == len(table)
    assert held["rms_log_f00"] == pytest.approx(want, rel=1e-9)


def test_interrupted_run_leaves_no_material_and_resumes(tmp_path):
    """Ctrl-C during sampling: exit 130, no material file; the same command again reuses the MAP
    and continues the chain from its last saved step."""
    import signal
    import subprocess
    import sys
    import time

    from pbrdf_fit.fit.sample import ChainFile

    raw = _raw(output=str(tmp_path / "out"))
    raw["fit"]["sampler"] = {"max_steps": 100000, "check_every": 100000, "nwalkers": 12}
    raw["report"] = {"enabled": False}          # not what this test is about
    raw = _absolute(raw)
    cfg = tmp_path / "long.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    chain = tmp_path / "out" / "chain.h5"
    proc = subprocess.Popen([sys.executable, "-m", "pbrdf_fit.cli", "run", str(cfg), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline, saved = time.time() + 240, 0
        while time.time() < deadline and proc.poll() is None and saved < 30:
            time.sleep(0.5)
            if chain.exists():
                try:
                    saved = ChainFile(str(chain), name="mcmc", read_only=True).iteration
                except (OSError, KeyError):
                    pass
        if saved < 30:
            _, err = proc.communicate(timeout=120)
            raise AssertionError(f"the run did not reach the sampler (rc={proc.returncode}): "
                                 f"{err[-800:]}")
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
        if proc.stdout is not None and not proc.stdout.closed:   # the pipes, whatever happened
            proc.communicate()
    assert proc.returncode == 130, err[-1500:]
    assert "interrupted" in err and "Traceback" not in err
    out = tmp_path / "out"
    assert (out / "map.json").is_file() and (out / "resolved_config.yaml").is_file()
    assert not list(out.glob("*.mat")) and not list(out.glob("*.params")) and not (out / "summary.json").exists()
    n_saved = int(ChainFile(str(chain), name="mcmc", read_only=True).iteration)
    raw["fit"]["sampler"]["max_steps"] = n_saved + 40
    cfg.write_text(yaml.safe_dump(raw))
    summary = run(cfg, progress=False, echo=lambda *a: None)
    assert summary["sampler_resumed_from"] == n_saved
    assert "restored from map.json" in summary["map_termination"]
    assert summary["exit_code"] == 0 and (out / "fast_diffuse.mat").is_file()


@pytest.mark.parametrize("path", sorted((ROOT / "configs").glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_config_validates_and_passes_preflight(path, request):
    """The ready runs (sample data and the NIST PTFE + Spectralon real data) are valid as shipped:
    everything `pbrdf-fit validate` checks (schema, declarations and the data files themselves)."""
    from pbrdf_fit.run import check_run

    if "shared/data" in path.read_text():
        request.getfixturevalue("shared_data")      # skips in a checkout without ../shared

    inputs = check_run(path)
    assert inputs.cfg["name"] == path.stem


def test_compile_stats_of_one_thread_leave_out_the_others():
    import threading

    import jax
    import jax.numpy as jnp

    from pbrdf_fit._jax import compile_stats

    x = jnp.arange(5.0).block_until_ready()
    here, total = compile_stats(this_thread=True), compile_stats()
    worker = threading.Thread(target=lambda: jax.jit(lambda x: x * 7.0 - 2.0)(x).block_until_ready())
    worker.start()
    worker.join()
    assert compile_stats(this_thread=True)["compiles"] == here["compiles"]
    assert compile_stats()["compiles"] == total["compiles"] + 1


def _after_map(monkeypatch, tmp_path, spectral_wait=None):
    """An AfterMap over stand-in spectral and scene steps that record their thread and echo."""
    import threading
    from types import SimpleNamespace

    import importlib

    import jax
    import jax.numpy as jnp

    run_module = importlib.import_module("pbrdf_fit.run")    # pbrdf_fit.run is also the function
    calls, x = [], jnp.ones(3).block_until_ready()

    def spectral(cfg, res, sd, echo):
        calls.append(("spectral", threading.current_thread().name))
        if spectral_wait is not None:
            spectral_wait()
        jax.jit(lambda x: x * 11.0 + res)(x).block_until_ready()    # one compilation
        echo("spectral message")
        return SimpleNamespace(material="material")

    def scenes(specs, material, out, echo, progress=False, stop=None):
        calls.append(("scenes", threading.current_thread().name))
        echo(f"scene message {material}")
        return {"s": {}}

    monkeypatch.setattr(run_module, "_spectral_step", spectral)
    monkeypatch.setattr(run_module, "_render_scenes", scenes)
    timer = run_module.StepTimer()
    plan = SimpleNamespace(scenes=["one"])
    return run_module.AfterMap({}, plan, None, tmp_path, timer), timer, calls


def test_spectral_and_scenes_run_on_a_worker_and_echo_after_the_fit(monkeypatch, tmp_path):
    """The steps that need only the MAP run on a worker thread from ``on_map``; their messages
    wait for the fit's (the order of a sequential run), their timings follow the fit's, and
    their compilations are their own step's, not the fit's that ran meanwhile."""
    import threading

    after, timer, calls = _after_map(monkeypatch, tmp_path)
    lines = []
    with timer("fit"):
        after.start(0.5)
        after._future.result()                          # the worker is done before the fit
    assert lines == []
    spectral, scenes = after.result(0.5, lines.append, False)
    assert lines == ["spectral message", "scene message material"]
    assert [c[0] for c in calls] == ["spectral", "scenes"]
    assert all(c[1].startswith("pbrdf-after-map") for c in calls)
    assert threading.current_thread().name not in {c[1] for c in calls}
    assert spectral.material == "material" and scenes == {"s": {}}
    assert after.overlapped == ["spectral", "scenes"]
    timer.seconds["later_s"] = 0.0
    assert list(timer.seconds) == ["fit_s", "spectral_s", "scenes_s", "later_s"]
    assert timer.compilation["spectral"]["compiles"] == 1
    assert timer.compilation["fit"]["compiles"] == 0


def test_never_started_after_map_runs_in_order_here(monkeypatch, tmp_path):
    import threading

    after, timer, calls = _after_map(monkeypatch, tmp_path)
    lines = []
    after.result(0.25, lines.append, False)
    assert lines == ["spectral message", "scene message material"] and after.overlapped == []
    assert {c[1] for c in calls} == {threading.current_thread().name}


def _held_after_map(monkeypatch, tmp_path):
    """:func:`_after_map` whose spectral step signals ``started`` and waits for ``release``."""
    import threading

    started, release = threading.Event(), threading.Event()

    def wait():
        started.set()
        assert release.wait(30)

    return (*_after_map(monkeypatch, tmp_path, spectral_wait=wait), started, release)


def test_a_failed_fit_stops_the_worker_before_its_scenes(monkeypatch, tmp_path):
    """``cancel`` (the fit raised or was interrupted) lets the running step finish, skips the
    scenes and returns only when the worker is done."""
    import threading

    after, timer, calls, started, release = _held_after_map(monkeypatch, tmp_path)
    after.start(0.75)
    assert started.wait(30)
    threading.Timer(0.2, release.set).start()
    after.cancel()
    assert after._future.done() and [c[0] for c in calls] == ["spectral"]
    assert "scenes_s" not in timer.seconds


def test_an_interrupt_while_waiting_for_the_worker_stops_its_scenes(monkeypatch, tmp_path):
    """Ctrl-C while the run waits for the worker (the fit done): the stop flag is set, so no
    further scene renders, and the interrupt propagates once the worker has ended."""
    import threading

    after, timer, calls, started, release = _held_after_map(monkeypatch, tmp_path)
    after.start(0.5)
    assert started.wait(30)
    real = after._future

    class Interrupted:
        def result(self):
            threading.Timer(0.2, release.set).start()
            raise KeyboardInterrupt

    after._future = Interrupted()
    with pytest.raises(KeyboardInterrupt):
        after.result(0.5, lambda *a: None, False)
    assert real.done() and [c[0] for c in calls] == ["spectral"]
