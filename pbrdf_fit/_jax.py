"""JAX configuration helpers. Nothing here runs at import time."""

__all__ = ["enable_x64", "enable_compile_cache"]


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


def enable_compile_cache(path=None, min_compile_seconds=0.5) -> str:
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
