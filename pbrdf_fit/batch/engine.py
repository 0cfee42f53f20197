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

__all__ = ["run_batch", "run_tasks", "local_cluster"]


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
    # no dashboard; the scheduler's HTTP server (health routes) on a free port, not 8787, so two
    # local clusters at once (two batches or audits, two test workers) never collide
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": ":0"},
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


@contextlib.contextmanager
def _client(scheduler=None, workers=None, client=None):
    if client is not None:
        yield client
    elif scheduler:
        from distributed import Client

        with Client(scheduler) as c:
            yield c
    else:
        with local_cluster(workers) as c:
            yield c


def _lost(material, error) -> dict:
    return {"name": material.name, "key": material.key, "folder": str(material.folder),
            "source": material.source, "status": "failed",
            "error": f"{type(error).__name__}: {error}", "timings": {}}


def run_tasks(fn, items, *, args=(), name=lambda item: item.name, lost=None, serial=False,
              client=None, scheduler=None, workers=None, progress=True, desc="tasks",
              status=lambda rec: rec.get("status", "")):
    """``fn(item, *args)`` for every item, as Dask tasks (or in this process, in order, with
    ``serial``); returns ``(records in the order of items, engine description)``.

    ``fn`` must not raise for a bad item (it returns a record saying why); a task that still
    comes back as an exception — e.g. ``KilledWorker``, the task killed every worker it met — is
    recorded by ``lost(item, error)``. ``client`` reuses a connected ``distributed.Client``;
    otherwise ``scheduler`` (an address) or a local cluster of ``workers`` processes.
    The progress bar shows each finished item's ``name`` and ``status``."""
    from tqdm import tqdm

    records = {}
    bar = tqdm(total=len(items), desc=desc, unit="item", disable=not progress)
    engine = {"serial": True, "workers": 1} if serial else {}
    try:
        if serial:
            for i, item in enumerate(items):
                records[i] = fn(item, *args)
                bar.update()
        else:
            from distributed import as_completed

            with _client(scheduler, workers, client) as c:
                engine = {"serial": False, "scheduler": c.scheduler.address,
                          "workers": len(c.nthreads())}
                tag = uuid.uuid4().hex[:8]
                futures = {c.submit(fn, item, *args, key=f"pbrdf-{name(item)}-{i}-{tag}"): i
                           for i, item in enumerate(items)}
                for fut in as_completed(futures):
                    i = futures[fut]
                    try:
                        records[i] = fut.result()
                    except Exception as e:  # e.g. KilledWorker
                        records[i] = lost(items[i], e)
                    bar.set_postfix_str(f"{name(items[i])}: {status(records[i])}")
                    bar.update()
                    fut.release()
    finally:
        bar.close()
    return [records[i] for i in range(len(items)) if i in records], engine


def run_batch(catalogue: Catalogue, *, serial=False, client=None, progress=True, echo=print,
              cache_dir=None) -> dict:
    """Run every material of ``catalogue``; returns the batch summary (also written to
    ``<output>/catalogue.{json,csv,html}``). Finished materials are skipped, unfinished or failed
    ones (re)run. ``client`` reuses a connected ``distributed.Client``."""
    out = catalogue.output
    out.mkdir(parents=True, exist_ok=True)
    cache = None if cache_dir is None else str(cache_dir)
    t0 = time.perf_counter()
    ordered, engine = run_tasks(run_material, catalogue.materials, args=(cache,), lost=_lost,
                                serial=serial, client=client, scheduler=catalogue.scheduler,
                                workers=catalogue.workers, progress=progress,
                                desc=f"batch {catalogue.name}")
    wall = time.perf_counter() - t0
    summary = write_summary(catalogue, ordered, {**engine, "wall_s": wall, "compile_cache": cache})
    for r in ordered:
        if r["status"] == "failed":
            echo(f"[{r['name']}] FAILED: {r['error']}")
    echo(f"batch {catalogue.name}: {summary['counts']} in {wall:.1f} s; {summary['paths']['html']}")
    return summary
