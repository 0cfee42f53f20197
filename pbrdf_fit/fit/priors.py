"""Prior distributions, declared in plain data (YAML-ready) and evaluated in JAX.

Every prior has a ``support`` (lower, upper), a ``logpdf`` that is a pure JAX function (``-inf``
outside the support), a ``sample(rng, size)`` and a ``to_dict()`` that :func:`prior_from_dict`
reads back. YAML form::

    n: {prior: normal, mu: 1.5, sd: 0.1}                    # truncated to the model's domain n > 0
    sigma: {prior: log_uniform, lower: 0.01, upper: 1.0}
    rho_L: {prior: uniform, lower: 0.0, upper: 1.0}
    k: {prior: truncated_normal, mu: 0.0, sd: 0.05, lower: 0.0, upper: 1.0}
    n: {prior: literature, material: "TiO2", rel_sd: 0.05}  # centred on refractiveindex.info

``literature`` priors resolve, per wavelength, to a truncated normal centred on the database value
of the named constituent (:func:`pbrdf_fit.io.refractive_index`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import jax.numpy as jnp
import numpy as np
from jax.scipy.special import ndtr
from scipy import stats

from ..errors import FitError
from ..registry import Registry

__all__ = ["Prior", "Uniform", "LogUniform", "Normal", "TruncatedNormal", "Literature", "PRIORS",
           "prior_from_dict"]

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


class Prior:
    """Base class: subclasses are frozen dataclasses with a ``kind`` class attribute."""

    kind = ""
    coordinate = "linear"  # the optimizer / sampler coordinate: "linear" or "log"

    @property
    def support(self) -> tuple[float, float]:
        """(lower, upper); priors without bounds override this."""
        return (self.lower, self.upper)

    def logpdf(self, x):
        raise NotImplementedError

    def sample(self, rng, size):
        raise NotImplementedError

    def to_dict(self) -> dict:
        return {"prior": self.kind, **asdict(self)}

    def _inside(self, x):
        lo, hi = self.support
        return (x >= lo) & (x <= hi)

    def describe(self) -> str:
        args = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v!r}"
                         for k, v in asdict(self).items())
        return f"{self.kind}({args})"


def _check(kind, cond, text):
    if not cond:
        raise FitError(f"{kind} prior: {text}")


@dataclass(frozen=True)
class Uniform(Prior):
    lower: float
    upper: float
    kind = "uniform"

    def __post_init__(self):
        _check(self.kind, np.isfinite([self.lower, self.upper]).all() and self.upper > self.lower,
               f"needs finite lower < upper (got lower={self.lower!r}, upper={self.upper!r})")

    def logpdf(self, x):
        return jnp.where(self._inside(x), -math.log(self.upper - self.lower), -jnp.inf)

    def sample(self, rng, size):
        return rng.uniform(self.lower, self.upper, size)


@dataclass(frozen=True)
class LogUniform(Prior):
    lower: float
    upper: float
    kind = "log_uniform"
    coordinate = "log"

    def __post_init__(self):
        _check(self.kind, np.isfinite([self.lower, self.upper]).all() and 0 < self.lower < self.upper,
               f"needs 0 < lower < upper (got lower={self.lower!r}, upper={self.upper!r})")

    def logpdf(self, x):
        safe = jnp.where(self._inside(x), x, 1.0)
        return jnp.where(self._inside(x), -jnp.log(safe) - math.log(math.log(self.upper / self.lower)),
                         -jnp.inf)

    def sample(self, rng, size):
        return np.exp(rng.uniform(math.log(self.lower), math.log(self.upper), size))


@dataclass(frozen=True)
class Normal(Prior):
    mu: float
    sd: float
    kind = "normal"

    def __post_init__(self):
        _check(self.kind, math.isfinite(self.mu) and self.sd > 0 and math.isfinite(self.sd),
               f"needs a finite mu and sd > 0 (got mu={self.mu!r}, sd={self.sd!r})")

    @property
    def support(self):
        return (-math.inf, math.inf)

    def logpdf(self, x):
        z = (x - self.mu) / self.sd
        return -0.5 * z * z - math.log(self.sd) - _LOG_SQRT_2PI

    def sample(self, rng, size):
        return rng.normal(self.mu, self.sd, size)


@dataclass(frozen=True)
class TruncatedNormal(Prior):
    mu: float
    sd: float
    lower: float
    upper: float
    kind = "truncated_normal"

    def __post_init__(self):
        _check(self.kind, math.isfinite(self.mu) and 0 < self.sd < math.inf,
               f"needs a finite mu and sd > 0 (got mu={self.mu!r}, sd={self.sd!r})")
        _check(self.kind, self.upper > self.lower,
               f"needs lower < upper (got lower={self.lower!r}, upper={self.upper!r})")
        mass = float(stats.norm.cdf((self.upper - self.mu) / self.sd)
                     - stats.norm.cdf((self.lower - self.mu) / self.sd))
        _check(self.kind, mass > 1e-12, f"[{self.lower:g}, {self.upper:g}] holds no probability "
               f"of N({self.mu:g}, {self.sd:g}) (mass {mass:.2e})")

    def _log_mass(self):
        a = ndtr((self.lower - self.mu) / self.sd) if math.isfinite(self.lower) else 0.0
        b = ndtr((self.upper - self.mu) / self.sd) if math.isfinite(self.upper) else 1.0
        return jnp.log(b - a)

    def logpdf(self, x):
        z = (x - self.mu) / self.sd
        val = -0.5 * z * z - math.log(self.sd) - _LOG_SQRT_2PI - self._log_mass()
        return jnp.where(self._inside(x), val, -jnp.inf)

    def sample(self, rng, size):
        a, b = (self.lower - self.mu) / self.sd, (self.upper - self.mu) / self.sd
        return stats.truncnorm.rvs(a, b, loc=self.mu, scale=self.sd, size=size, random_state=rng)


@dataclass(frozen=True)
class Literature(Prior):
    """A truncated normal centred on the database n or k of ``material`` at each wavelength.

    ``sd = max(rel_sd · value, abs_sd)``; truncated to [lower, upper]. Resolve it with
    :meth:`at` (one wavelength) before use.
    """

    material: str
    part: str = "n"
    rel_sd: float = 0.05
    abs_sd: float = 0.01
    lower: float = 0.0
    upper: float = math.inf
    kind = "literature"

    def __post_init__(self):
        _check(self.kind, self.part in ("n", "k"), f"part = {self.part!r}; allowed 'n' or 'k'")
        _check(self.kind, self.rel_sd >= 0 and self.abs_sd > 0,
               f"needs rel_sd >= 0 and abs_sd > 0 (got {self.rel_sd!r}, {self.abs_sd!r})")

    def at(self, wavelength_um: float) -> TruncatedNormal:
        from ..errors import DataError
        from ..io.refractive_index import refractive_index

        try:
            index = refractive_index(self.material)
            value = float(getattr(index, self.part)(wavelength_um))
        except DataError as e:
            raise FitError(f"literature prior on {self.part} of {self.material!r} at "
                           f"{wavelength_um:g} µm: {e}") from e
        sd = max(self.rel_sd * abs(value), self.abs_sd)
        return TruncatedNormal(value, sd, self.lower, self.upper)

    def logpdf(self, x):
        raise FitError("a literature prior must be resolved per wavelength with .at(λ) first")

    sample = logpdf


PRIORS: Registry[type] = Registry("prior", error=FitError)
for _cls in (Uniform, LogUniform, Normal, TruncatedNormal, Literature):
    PRIORS.register(_cls.kind, _cls)


def prior_from_dict(spec, where="prior") -> Prior:
    """A prior from its declarative form ``{"prior": kind, **arguments}`` (strict keys)."""
    if isinstance(spec, Prior):
        return spec
    if not isinstance(spec, dict) or "prior" not in spec:
        raise FitError(f"{where}: expected a mapping with a 'prior' key, got {spec!r}")
    cls = PRIORS.get_checked(spec["prior"], what=f"prior kind at {where}")
    kwargs = {k: v for k, v in spec.items() if k != "prior"}
    names = set(cls.__dataclass_fields__)
    unknown = sorted(set(kwargs) - names)
    if unknown:
        raise FitError(f"{where}: unknown argument(s) {unknown} for a {spec['prior']} prior; "
                       f"allowed: {sorted(names)}")
    try:
        return cls(**{k: (float(v) if isinstance(v, int) and not isinstance(v, bool) else v)
                      for k, v in kwargs.items()})
    except TypeError as e:
        raise FitError(f"{where}: {e}") from e
