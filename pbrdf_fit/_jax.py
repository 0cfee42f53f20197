"""JAX configuration helpers. Nothing here runs at import time."""

__all__ = ["enable_x64", "enable_compile_cache", "compile_stats"]


def enable_x64() -> None:
    """Switch JAX to float64 / complex128 (call once at an entry point: CLI, tests, notebooks).

    pbrdf_fit never changes global JAX state on import; every public function that evaluates the
    model checks that x64 is on and raises :class:`~pbrdf_fit.errors.ModelError` otherwise.
    """
    import jax

    jax.config.update("jax_enable_x64", True)


def require_x64() -> None:
    import jax

    from .errors import ModelError

    if not jax.config.jax_enable_x64:
        raise ModelError(
            "JAX is running in float32; pbrdf_fit needs float64. Call pbrdf_fit.enable_x64() "
            "once before evaluating models (the CLI and the test suite do this for you)."
        )


def to_device(a):
    """A host (numpy) array as a JAX array, by ``jax.device_put``: ``jnp.asarray`` of a numpy
    array compiles (JAX 0.10) an identity kernel for every new shape, 20–70 ms each."""
    import jax
    import numpy as np

    return jax.device_put(np.asarray(a))


def aligned_empty(shape, align=64):
    """An uninitialized float64 array whose data start on an ``align``-byte boundary: XLA's CPU
    client then takes it in ``jax.device_put`` without a copy (128 MB: 0.1 ms instead of 85)."""
    import numpy as np

    n = int(np.prod(shape))
    buf = np.empty(n + align // 8, np.float64)
    off = (-buf.ctypes.data % align) // 8
    return buf[off:off + n].reshape(shape)


def padded_flat(a, shape, bucket):
    """``a`` broadcast to ``shape``, flattened and padded to ``bucket`` points by repeating its
    last point (which stays in every domain), on the device: host-side, so that batches of any
    size reach a kernel compiled for the bucket without an eager op per shape."""
    import numpy as np

    size = int(np.prod(shape))
    a = np.reshape(np.broadcast_to(np.asarray(a), shape), (size,))
    return to_device(np.concatenate([a, np.broadcast_to(a[-1:], (bucket - size,))]))


def enable_compile_cache(path=None, min_compile_seconds=0.0) -> str:
    """Turn on JAX's persistent compilation cache (opt-in; CLI and tests call it).

    Identical computations — the same model, parameter layout and data shapes — then compile once
    per machine instead of once per process or per fit. ``path`` defaults to
    ``$PBRDF_FIT_CACHE`` or ``~/.cache/pbrdf_fit/jax``. Returns the directory used.
    """
    import os
    from pathlib import Path

    import jax

    path = Path(path or os.environ.get("PBRDF_FIT_CACHE") or Path.home() / ".cache" / "pbrdf_fit" / "jax")
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", float(min_compile_seconds))
    return str(path)


# running totals of JAX compilation, per thread (jax.monitoring calls its listeners in the thread
# that compiles), fed by listeners registered on first use
_STATS: dict[int, dict] = {}
_LISTENING = []


def _stats_here() -> dict:
    import threading

    return _STATS.setdefault(threading.get_ident(),
                             {"compiles": 0, "compile_s": 0.0, "cache_hits": 0, "trace_s": 0.0})


def _on_duration(event, seconds, **_):
    if event == "/jax/core/compile/backend_compile_duration":
        s = _stats_here()
        s["compiles"] += 1
        s["compile_s"] += float(seconds)
    elif event in ("/jax/core/compile/jaxpr_trace_duration",
                   "/jax/core/compile/jaxpr_to_mlir_module_duration"):
        _stats_here()["trace_s"] += float(seconds)


def _on_event(event, **_):
    if event == "/jax/compilation_cache/cache_hits":
        _stats_here()["cache_hits"] += 1


def compile_stats(this_thread=False) -> dict:
    """Totals since the first call: XLA compilations (``compiles``, ``compile_s``), kernels
    loaded from the persistent cache instead (``cache_hits``) and tracing/lowering time
    (``trace_s``), of the whole process or (``this_thread``) of the calling thread only. The
    first call registers the :mod:`jax.monitoring` listeners; differences of two calls count what
    happened between them."""
    if not _LISTENING:
        import jax.monitoring

        jax.monitoring.register_event_duration_secs_listener(_on_duration)
        jax.monitoring.register_event_listener(_on_event)
        _LISTENING.append(True)
    if this_thread:
        return dict(_stats_here())
    out = {"compiles": 0, "compile_s": 0.0, "cache_hits": 0, "trace_s": 0.0}
    for s in list(_STATS.values()):
        for k in out:
            out[k] += s[k]
    return out
