"""One material of a batch, as it runs on a worker: skip if finished, else run, mark done last.

The material's folder is keyed by its content hash (see :mod:`.catalogue`), so it only ever holds
this configuration's results. ``batch_done.json`` is written atomically after everything else;
a folder without it is unfinished — a killed worker, a Ctrl-C — and the next attempt resumes in
it (the run reuses ``map.json`` and continues ``chain.h5``). If resuming fails on what an
interrupted write left behind, the attempt clears the folder and runs once from scratch.
A failure never escapes as an exception: it comes back as a record with the reason, and is also
written to ``batch_failed.json`` in the folder (removed when a later attempt succeeds).
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import time
import traceback
from pathlib import Path

from .._io_util import write_text_atomic

__all__ = ["run_material", "DONE", "FAILED", "read_done"]

DONE = "batch_done.json"
FAILED = "batch_failed.json"


def read_done(folder, key):
    """The record of a finished material with this key, or None."""
    p = Path(folder) / DONE
    try:
        rec = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return rec if rec.get("key") == key else None


def _worker_setup(cache_dir):
    from .._jax import enable_compile_cache, enable_x64

    enable_x64()
    enable_compile_cache(cache_dir)


def _record(material, summary, seconds, attempt_info):
    s = summary
    tests = {t["name"].split()[0]: t for t in s["suitability"]["tests"]}
    return {
        "name": material.name, "key": material.key, "folder": str(material.folder),
        "source": material.source, "status": "done", "passed": bool(s["passed"]),
        "exit_code": int(s["exit_code"]), "approach": s["approach"],
        "worst": {k: {"value": t["worst_value"], "passed": t["passed"],
                      "theta_deg": t.get("worst_theta_deg"), "wavelength_um": t.get("worst_wavelength_um")}
                  for k, t in tests.items()},
        "draw_pass_fraction": (s.get("draw_checks") or {}).get("pass_fraction"),
        "map_params": s["map_params"], "exported": s["exported"], "export_error": s["export_error"],
        "report": (s.get("report") or {}).get("path"),
        "timings": {"task_s": seconds, **{k: v for k, v in s["timings"].items()
                                          if isinstance(v, (int, float))}},
        **attempt_info,
    }


def run_material(material, cache_dir=None) -> dict:
    """Run ``material`` (a :class:`~.catalogue.Material`) unless it is finished; never raises."""
    folder = material.folder
    done = read_done(folder, material.key)
    if done is not None:
        return {**done, "status": "cached"}
    _worker_setup(cache_dir)
    from ..run import run

    info = {"host": socket.gethostname(), "pid": os.getpid(), "resumed": folder.is_dir()}
    log = []

    def echo(line):
        log.append(f"{time.strftime('%H:%M:%S')} {line}")

    t = time.perf_counter()
    try:
        try:
            summary = run(material.config, progress=False, echo=echo)
        except Exception as first:
            from ..errors import ConfigError, DataError

            if not info["resumed"] or isinstance(first, (ConfigError, DataError)):
                raise
            echo(f"resuming failed ({type(first).__name__}: {first}); starting this material afresh")
            shutil.rmtree(folder, ignore_errors=True)
            info["restarted_fresh"] = True
            summary = run(material.config, progress=False, echo=echo)
    except Exception as e:  # one material failing must not take the batch down: report it
        rec = {"name": material.name, "key": material.key, "folder": str(folder),
               "source": material.source, "status": "failed", "error": f"{type(e).__name__}: {e}",
               "traceback": traceback.format_exc(limit=8), "timings": {"task_s": time.perf_counter() - t},
               **info}
        folder.mkdir(parents=True, exist_ok=True)
        write_text_atomic(folder / FAILED, json.dumps(rec, indent=1, default=str) + "\n")
        write_text_atomic(folder / "batch.log", "\n".join(log) + "\n")
        return rec
    rec = _record(material, summary, time.perf_counter() - t, info)
    write_text_atomic(folder / "batch.log", "\n".join(log) + "\n")
    (folder / FAILED).unlink(missing_ok=True)
    from .._json import jsonable

    write_text_atomic(folder / DONE, json.dumps(jsonable(rec), indent=1) + "\n")   # last
    return jsonable(rec)
