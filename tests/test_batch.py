"""Batch fitting on Dask (issue #10): a 2-worker local cluster reproduces the serial run, a re-run
skips finished materials and retries failed ones, a failing material does not stop the others,
and a worker killed mid-batch loses nothing."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest
import yaml

from pbrdf_fit.batch import load_catalogue, local_cluster, material_key, run_batch
from pbrdf_fit.batch.task import DONE, FAILED
from pbrdf_fit.cli import main
from pbrdf_fit.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
FAST = ROOT / "configs" / "fast_diffuse.yaml"
CACHE = str(ROOT / ".pytest_cache" / "jax")
QUICK = {"report": {"enabled": False}, "scenes": [],
         "fit": {"sampler": {"max_steps": 60, "check_every": 30, "nwalkers": 12}, "n_check_draws": 1}}


N = 4   # materials per catalogue: enough for both workers to run several tasks, few enough to be quick


def _catalogue(folder: Path, n=N, broken=False, output="out") -> Path:
    mats = [{"config": str(FAST), "name": f"m{i}", "overrides": {"seed": i}} for i in range(1, n + 1)]
    mats[-1]["overrides"]["parameters"] = {"rho_L": {"prior": "uniform", "lower": 0.05, "upper": 0.95}}
    if broken:   # a valid run file that fails at run time: scene 'bogus' lies outside the data
        mats.append({"config": str(FAST), "name": "broken",
                     "overrides": {"scenes": [{"name": "bogus", "wavelengths_um": [12.0], "size": 16}]}})
    path = folder / "catalogue.yaml"
    path.write_text(yaml.safe_dump({"name": "six", "output": output, "defaults": QUICK, "materials": mats}))
    return path


def _quiet(*a):
    pass


@pytest.fixture(scope="module")
def batches(tmp_path_factory):
    """The same catalogue (N materials + 1 broken) run serially and on 2 Dask workers."""
    folder = tmp_path_factory.mktemp("batch")
    path = _catalogue(folder, broken=True)
    serial = run_batch(load_catalogue(path, output=folder / "serial"), serial=True, progress=False,
                       echo=_quiet, cache_dir=CACHE)
    cat = load_catalogue(path, output=folder / "dask", workers=2)
    parallel = run_batch(cat, progress=False, echo=_quiet, cache_dir=CACHE)
    return folder, path, serial, parallel


def _by_name(summary):
    return {r["name"]: r for r in summary["materials"]}


def test_two_workers_reproduce_the_serial_run(batches):
    _, _, serial, parallel = batches
    assert parallel["engine"]["workers"] == 2 and not parallel["engine"]["serial"]
    s, p = _by_name(serial), _by_name(parallel)
    assert set(s) == set(p) == {f"m{i}" for i in range(1, N + 1)} | {"broken"}
    for name in (f"m{i}" for i in range(1, N + 1)):
        assert s[name]["status"] == p[name]["status"] == "done"
        assert s[name]["key"] == p[name]["key"]
        assert s[name]["map_params"] == p[name]["map_params"], name          # same seeds: identical
        assert s[name]["worst"] == p[name]["worst"], name
        assert s[name]["draw_pass_fraction"] == p[name]["draw_pass_fraction"]
    # the seeds differ between materials, so identical results would mean the overrides were lost
    assert s["m1"]["map_params"] != s[f"m{N}"]["map_params"]
    pids = {r["pid"] for r in p.values() if r["status"] == "done"}
    assert len(pids) == 2 and os.getpid() not in pids                       # both workers ran tasks


def test_failing_material_is_reported_and_does_not_stop_the_others(batches):
    folder, _, _, parallel = batches
    rec = _by_name(parallel)["broken"]
    assert rec["status"] == "failed" and "bogus" in rec["error"] and "ConfigError" in rec["error"]
    assert json.loads((Path(rec["folder"]) / FAILED).read_text())["error"] == rec["error"]
    assert not (Path(rec["folder"]) / DONE).exists()
    assert parallel["counts"] == {"done": N, "cached": 0, "failed": 1, "passed": N}
    csv = (folder / "dask" / "catalogue.csv").read_text().splitlines()
    assert len(csv) == N + 2 and csv[0].startswith("material,status,verdict")
    assert any(line.startswith("broken,failed,") and "bogus" in line for line in csv)
    html = (folder / "dask" / "catalogue.html").read_text()
    assert html.count('<tr class="done">') == N and html.count('<tr class="failed">') == 1


def test_rerun_skips_finished_and_retries_failed(batches):
    folder, path, _, parallel = batches
    done_files = {r["name"]: Path(r["folder"]) / DONE for r in parallel["materials"] if r["status"] == "done"}
    before = {k: (p.stat().st_mtime_ns, p.read_bytes()) for k, p in done_files.items()}
    again = run_batch(load_catalogue(path, output=folder / "dask"), serial=True, progress=False,
                      echo=_quiet, cache_dir=CACHE)
    st = {r["name"]: r["status"] for r in again["materials"]}
    assert st == {**{f"m{i}": "cached" for i in range(1, N + 1)}, "broken": "failed"}
    assert _by_name(again)["broken"]["timings"]["task_s"] > 0                # it was retried
    assert {k: (p.stat().st_mtime_ns, p.read_bytes()) for k, p in done_files.items()} == before


def test_key_follows_config_and_data_not_output(tmp_path):
    data = tmp_path / "scalar.csv"
    raw = yaml.safe_load(FAST.read_text())
    data.write_bytes(Path(raw["data"]["goniometer"][0].replace("..", str(ROOT))).read_bytes())
    from pbrdf_fit.config import resolve

    raw["data"]["goniometer"] = [str(data)]
    raw["data"]["dhr"]["path"] = str(ROOT / "data" / "white_paint" / "dhr.txt")
    k0 = material_key(resolve(raw))
    assert material_key(resolve({**raw, "output": str(tmp_path / "elsewhere")})) == k0
    assert material_key(resolve({**raw, "seed": 7})) != k0
    data.write_text(data.read_text().replace("\n", "\n", 1) + "\n")          # same rows, new bytes
    assert material_key(resolve(raw)) != k0


def test_catalogue_errors_name_the_file_and_entry(tmp_path):
    path = _catalogue(tmp_path, n=2)
    raw = yaml.safe_load(path.read_text())
    bad = tmp_path / "bad.yaml"
    cases = [({**raw, "worker": 2}, "unknown catalogue key"),
             ({**raw, "materials": []}, "non-empty list"),
             ({**raw, "workers": 0}, "workers = 0"),
             ({**raw, "materials": raw["materials"] + [raw["materials"][0]]}, "appears twice"),
             ({**raw, "materials": [{"config": "nope.yaml"}]}, "nope.yaml"),
             ({**raw, "materials": [{"path": str(FAST)}]}, "materials[0]")]
    for doc, needle in cases:
        bad.write_text(yaml.safe_dump(doc))
        with pytest.raises(ConfigError, match=None) as e:
            load_catalogue(bad)
        assert needle in str(e.value), (needle, str(e.value))
    bad.write_text(yaml.safe_dump({**raw, "materials": [{"config": str(FAST), "overrides": {"sed": 1}}]}))
    with pytest.raises(ConfigError, match="unknown key 'sed'"):
        load_catalogue(bad)
    assert main(["batch", str(bad), "--serial"]) == 2


def test_killed_worker_task_is_retried_and_nothing_is_lost(tmp_path):
    path = _catalogue(tmp_path, n=2)   # one task per worker: one is killed mid-run, one is not
    cat = load_catalogue(path, output=tmp_path / "out")
    box, killed = {}, {}
    with local_cluster(2) as client:
        pids = client.run(os.getpid)                                         # worker address -> pid

        def batch():
            box["summary"] = run_batch(cat, client=client, progress=False, echo=_quiet, cache_dir=CACHE)

        th = threading.Thread(target=batch)
        th.start()
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not killed:
            started = {m.name for m in cat.materials if (m.folder / "resolved_config.yaml").exists()
                       and not (m.folder / DONE).exists()}
            for worker, keys in client.processing().items():                # tasks assigned to it
                running = {k.split("-")[1] for k in keys} & started          # ... and mid-run
                if running:
                    os.kill(pids[worker], signal.SIGKILL)
                    killed.update(worker=worker, materials=running)
                    break
            time.sleep(0.05)
        th.join(timeout=600)
    assert killed, "no task was seen running"
    summary = box["summary"]
    assert summary["counts"] == {"done": 2, "cached": 0, "failed": 0, "passed": 2}
    for m in cat.materials:
        rec = json.loads((m.folder / DONE).read_text())
        assert rec["key"] == m.key and rec["status"] == "done"
        s = json.loads((m.folder / "summary.json").read_text())
        assert s["map_params"] == rec["map_params"]
        for f in s["exported"].values():
            assert Path(f).stat().st_size > 0
    for r in summary["materials"]:
        if r["name"] in killed["materials"]:       # rerun elsewhere (or on the restarted worker), in its folder
            assert r["pid"] != pids[killed["worker"]] and r["resumed"], r


def test_shipped_sample_catalogue_loads():
    cat = load_catalogue(ROOT / "configs" / "catalogues" / "sample.yaml")
    names = [m.name for m in cat.materials]
    assert names == ["white_paint", "aluminium", "black_lwir_paint", "fast_diffuse", "fast_diffuse_seed2"]
    assert len({m.key for m in cat.materials}) == 5 and cat.scheduler is None
    assert all(m.folder.parent.parent == cat.output / "materials" for m in cat.materials)
