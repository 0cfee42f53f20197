"""Run a catalogue on Dask distributed: a local cluster sized to the machine, or an existing one.

Each material is one Dask task (:func:`.task.run_material`). Dask's scheduler does the rest: a
worker that dies (killed, out of memory) has its task rescheduled on another worker, up to
``distributed.scheduler.allowed-failures`` times (default 3); a material that raises comes back as
a failure record and the others go on. ``serial=True`` runs the same tasks in this process, in
order, without Dask — the reference the parallel run must reproduce.

What is shared between tasks: on one worker process, JAX's in-memory compilation cache (a second
material with the same model, parameter layout and data shapes does not re-trace or re-compile);
across all workers and later batches on one machine (or on a shared filesystem), the persistent
JAX compilation cache (:func:`pbrdf_fit.enable_compile_cache`: ``$PBRDF_FIT_CACHE`` or
``~/.cache/pbrdf_fit/jax`` on each worker's machine, or ``cache_dir``).
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
import uuid

from .catalogue import Catalogue
from .summary import write_summary
from .task import run_material

__all__ = ["run_batch", "local_cluster"]


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def local_cluster(workers=None):
    """A Dask ``LocalCluster`` of worker processes (one per core by default), one thread each:
    the model evaluation is already vectorized, and XLA threads inside each worker."""
    from distributed import Client, LocalCluster

    n = int(workers or _cores())
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


@contextlib.contextmanager
def _client(catalogue: Catalogue, client=None):
    if client is not None:
        yield client
    elif catalogue.scheduler:
        from distributed import Client

        with Client(catalogue.scheduler) as c:
            yield c
    else:
        with local_cluster(catalogue.workers) as c:
            yield c


def _lost(material, error) -> dict:
    return {"name": material.name, "key": material.key, "folder": str(material.folder),
            "source": material.source, "status": "failed",
            "error": f"{type(error).__name__}: {error}", "timings": {}}


def run_batch(catalogue: Catalogue, *, serial=False, client=None, progress=True, echo=print,
              cache_dir=None) -> dict:
    """Run every material of ``catalogue``; returns the batch summary (also written to
    ``<output>/catalogue.{json,csv,html}``). Finished materials are skipped, unfinished or failed
    ones (re)run. ``client`` reuses a connected ``distributed.Client``."""
    from tqdm import tqdm

    out = catalogue.output
    out.mkdir(parents=True, exist_ok=True)
    cache = None if cache_dir is None else str(cache_dir)
    mats = catalogue.materials
    t0 = time.perf_counter()
    records = {}
    bar = tqdm(total=len(mats), desc=f"batch {catalogue.name}", unit="material", disable=not progress)
    engine = {"serial": True, "workers": 1} if serial else {}
    try:
        if serial:
            for m in mats:
                records[m.name] = run_material(m, cache)
                bar.update()
        else:
            from distributed import as_completed

            with _client(catalogue, client) as c:
                engine = {"serial": False, "scheduler": c.scheduler.address,
                          "workers": len(c.nthreads())}
                tag = uuid.uuid4().hex[:8]
                futures = {c.submit(run_material, m, cache, key=f"pbrdf-{m.name}-{m.key[:12]}-{tag}"): m
                           for m in mats}
                for fut in as_completed(futures):
                    m = futures[fut]
                    try:
                        records[m.name] = fut.result()
                    except Exception as e:  # e.g. KilledWorker: the task killed every worker it met
                        records[m.name] = _lost(m, e)
                    bar.set_postfix_str(f"{m.name}: {records[m.name]['status']}")
                    bar.update()
                    fut.release()
    finally:
        bar.close()
    ordered = [records[m.name] for m in mats if m.name in records]
    wall = time.perf_counter() - t0
    summary = write_summary(catalogue, ordered, {**engine, "wall_s": wall, "compile_cache": cache})
    for r in ordered:
        if r["status"] == "failed":
            echo(f"[{r['name']}] FAILED: {r['error']}")
    echo(f"batch {catalogue.name}: {summary['counts']} in {wall:.1f} s; {summary['paths']['html']}")
    return summary
