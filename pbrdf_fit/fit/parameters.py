"""The fit's parameter space: one declaration per model parameter drives bounds, sampler and report.

A :class:`FitParameter` says how one model parameter enters a fit: fixed to a value, or free with a
prior, either ``shared`` by all wavelengths (e.g. roughness) or free per wavelength (n, k, ρ's).
:class:`ParameterSpace` lays the free values out in one vector ``u`` of *coordinates*: the natural
value for most priors, its logarithm for log-uniform ones (a scale parameter spanning decades). The
same declaration gives

* the optimizer's box (the prior support intersected with the model's domain, in coordinates),
* the sampler's density (prior + log-Jacobian of the coordinate),
* the names and units of the report (``"n@0.6328"``, ``"sigma"``).

YAML form (``parameters:`` of a run)::

    sigma: {prior: log_uniform, lower: 0.01, upper: 1.0, shared: true}
    n:     {prior: literature, material: "TiO2", rel_sd: 0.05}
    k:     {fixed: 0.0}
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax.numpy as jnp
import numpy as np

from ..errors import FitError
from .priors import Literature, Prior, prior_from_dict

__all__ = ["FitParameter", "ParameterSpace", "Entry", "parameter_from_dict"]


@dataclass(frozen=True)
class FitParameter:
    """How one model parameter enters the fit."""

    name: str
    prior: Prior | None = None
    shared: bool = False
    fixed: float | None = None

    def __post_init__(self):
        if (self.prior is None) == (self.fixed is None):
            raise FitError(f"parameter {self.name!r}: give exactly one of a prior (free) or a "
                           f"fixed value (got prior={self.prior!r}, fixed={self.fixed!r})")
        if self.fixed is not None and not math.isfinite(self.fixed):
            raise FitError(f"parameter {self.name!r}: fixed value {self.fixed!r} is not finite")
        if self.shared and isinstance(self.prior, Literature):
            raise FitError(f"parameter {self.name!r}: a literature prior varies with wavelength and "
                           "cannot be shared; use shared: false")


def parameter_from_dict(name, spec) -> FitParameter:
    """From ``{fixed: v}`` or ``{prior: kind, ..., shared: bool}``."""
    if isinstance(spec, FitParameter):
        return spec
    if not isinstance(spec, dict):
        raise FitError(f"parameter {name!r}: expected a mapping, got {spec!r}")
    spec = dict(spec)
    shared = bool(spec.pop("shared", False))
    if "fixed" in spec:
        extra = sorted(set(spec) - {"fixed"})
        if extra:
            raise FitError(f"parameter {name!r}: a fixed parameter takes no {extra}")
        try:
            value = float(spec["fixed"])
        except (TypeError, ValueError) as e:
            raise FitError(f"parameter {name!r}: fixed = {spec['fixed']!r} is not a number") from e
        return FitParameter(name, fixed=value, shared=shared)
    return FitParameter(name, prior_from_dict(spec, where=f"parameter {name!r}"), shared=shared)


@dataclass(frozen=True)
class Entry:
    """One free coordinate: parameter, wavelength index (None = shared), resolved prior, box."""

    param: str
    wl_index: int | None
    prior: Prior
    coordinate: str
    lower: float  # natural-space bounds: prior support ∩ model domain
    upper: float
    label: str

    def bounds_u(self):
        if self.coordinate == "log":
            return math.log(self.lower), math.log(self.upper)
        return self.lower, self.upper


class ParameterSpace:
    """Free coordinates ``u`` ↔ per-wavelength model parameters.

    Parameters
    ----------
    model : Model
    wavelengths : sequence of float
        The fit's wavelengths (µm), in the order of the per-wavelength values.
    declarations : mapping name -> FitParameter or its dict form
        Must cover every model parameter exactly.
    """

    def __init__(self, model, wavelengths, declarations):
        self.model = model
        self.wavelengths = np.asarray(wavelengths, dtype=np.float64)
        if self.wavelengths.ndim != 1 or self.wavelengths.size == 0:
            raise FitError(f"the fit needs at least one wavelength, got {wavelengths!r}")
        decl = {k: parameter_from_dict(k, v) for k, v in dict(declarations).items()}
        names = model.parameter_names
        missing = [p for p in names if p not in decl]
        unknown = [p for p in decl if p not in names]
        if missing:
            raise FitError(f"model {model.name!r} parameter(s) {missing} have no prior and no fixed "
                           f"value; declare each of {list(names)}")
        if unknown:
            raise FitError(f"parameter(s) {unknown} are not parameters of model {model.name!r} "
                           f"(its parameters: {list(names)})")
        self.declarations = {p: decl[p] for p in names}
        entries, fixed_values, index = [], [], {}
        nl = self.wavelengths.size
        for p in names:
            d = self.declarations[p]
            spec = model.parameters[p]
            if d.fixed is not None:
                try:
                    spec.check(d.fixed, where="the fit declaration")
                except (TypeError, ValueError) as e:  # ModelError is a ValueError
                    raise FitError(str(e)) from e
                index[p] = ("fixed", len(fixed_values))
                fixed_values.append(d.fixed)
                continue
            slots = [None] if d.shared else list(range(nl))
            first = len(entries)
            for j in slots:
                prior = d.prior.at(float(self.wavelengths[j])) if isinstance(d.prior, Literature) \
                    else d.prior
                lo, hi = _box(p, prior, spec)
                label = p if j is None else f"{p}@{self.wavelengths[j]:g}"
                entries.append(Entry(p, j, prior, prior.coordinate, lo, hi, label))
            index[p] = ("shared" if d.shared else "free", first)
        self.entries = tuple(entries)
        self._fixed = np.asarray(fixed_values, dtype=np.float64)
        self._index = index
        if not self.entries:
            raise FitError("every parameter is fixed: there is nothing to fit")
        self._is_log = np.array([e.coordinate == "log" for e in self.entries])
        self._lower = np.array([e.lower for e in self.entries], dtype=np.float64)
        self._upper = np.array([e.upper for e in self.entries], dtype=np.float64)
        # gather map: parameter -> (nλ,) indices into concat(x, fixed)
        n = len(self.entries)
        self._gather = {}
        for p, (kind, i) in index.items():
            if kind == "fixed":
                self._gather[p] = np.full(nl, n + i)
            elif kind == "shared":
                self._gather[p] = np.full(nl, i)
            else:
                self._gather[p] = np.arange(i, i + nl)

    # ------------------------------------------------------------------ layout
    @property
    def ndim(self) -> int:
        return len(self.entries)

    @property
    def labels(self) -> list[str]:
        return [e.label for e in self.entries]

    def bounds_u(self):
        b = np.array([e.bounds_u() for e in self.entries], dtype=np.float64)
        return b[:, 0], b[:, 1]

    # ------------------------------------------------------------------ maps
    def natural(self, u):
        """Natural values of the free coordinates (JAX-traceable)."""
        u = jnp.asarray(u)
        x = jnp.exp(jnp.where(self._is_log, u, 0.0))
        # exp(log(upper)) can round above upper (exp(log 10) = 10.000000000000002), which put the
        # box edge outside the prior support (log prior −inf exactly on the optimizer's bound;
        # found by the stability sweep). Points outside the box are rejected in u-space by
        # log_prior, so pulling x back inside the natural box only undoes that rounding.
        x = jnp.where(x > self._upper, self._upper, jnp.where(x < self._lower, self._lower, x))
        return jnp.where(self._is_log, x, u)

    def to_u(self, x):
        x = np.asarray(x, dtype=np.float64)
        return np.where(self._is_log, np.log(np.where(self._is_log, x, 1.0)), x)

    def params(self, u) -> dict:
        """Model parameters ``name -> (nλ,)`` for coordinates ``u`` (JAX-traceable)."""
        xc = jnp.concatenate([self.natural(u), jnp.asarray(self._fixed)])
        return {p: xc[g] for p, g in self._gather.items()}

    def params_numpy(self, u) -> dict:
        return {p: np.asarray(v) for p, v in self.params(np.asarray(u, dtype=np.float64)).items()}

    def log_prior(self, u, jacobian: bool = True):
        """Σ log prior of the natural values (+ log|dx/du| for the sampler's density)."""
        x = self.natural(u)
        lo, hi = self.bounds_u()
        u = jnp.asarray(u)
        inside = jnp.all((u >= lo) & (u <= hi))
        total = 0.0
        for i, e in enumerate(self.entries):
            total = total + e.prior.logpdf(x[i])
        if jacobian:
            total = total + jnp.sum(jnp.where(self._is_log, u, 0.0))
        return jnp.where(inside, total, -jnp.inf)

    # ------------------------------------------------------------------ sampling
    def sample_prior(self, rng, size) -> np.ndarray:
        """Draws from the (box-truncated) prior, as coordinates ``(size, ndim)``."""
        cols = []
        for e in self.entries:
            draws = np.empty(0)
            for _ in range(1000):
                d = np.asarray(e.prior.sample(rng, 4 * size), dtype=np.float64)
                draws = np.concatenate([draws, d[(d >= e.lower) & (d <= e.upper)]])
                if draws.size >= size:
                    break
            else:
                raise FitError(f"{e.label}: the prior {e.prior.describe()} puts (almost) no mass "
                               f"inside the model domain [{e.lower:g}, {e.upper:g}]")
            cols.append(draws[:size])
        return self.to_u(np.column_stack(cols))

    def describe(self) -> list[dict]:
        return [{"label": e.label, "parameter": e.param, "unit": self.model.parameters[e.param].unit,
                 "prior": e.prior.describe(), "coordinate": e.coordinate,
                 "bounds": [e.lower, e.upper],
                 "wavelength_um": None if e.wl_index is None else float(self.wavelengths[e.wl_index])}
                for e in self.entries]


def _box(name, prior, spec):
    """Prior support ∩ model domain; the optimizer needs it finite only where it samples starts."""
    plo, phi = prior.support
    lo, hi = max(plo, spec.lower), min(phi, spec.upper)
    if spec.lower_open and lo == spec.lower:
        lo = spec.lower + max(1e-12, 1e-9 * abs(spec.lower))
    if spec.upper_open and hi == spec.upper:
        hi = spec.upper - max(1e-12, 1e-9 * abs(spec.upper))
    if not hi > lo:
        raise FitError(f"parameter {name!r}: the prior {prior.describe()} has support "
                       f"[{plo:g}, {phi:g}], which does not overlap the model's domain "
                       f"{spec.domain_text()}")
    if prior.coordinate == "log" and lo <= 0:
        raise FitError(f"parameter {name!r}: a log-coordinate prior needs a positive lower bound "
                       f"(got {lo:g})")
    return float(lo), float(hi)
