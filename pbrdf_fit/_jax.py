"""JAX configuration helpers. Nothing here runs at import time."""

__all__ = ["enable_x64"]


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
