"""Composition of terms into the 4×4 Mueller BRDF and the validated public entry point.

F = F_spec + F_L + F_V + F_B (each optional). :class:`Model` is a frozen, hashable description
(static under ``jax.jit``); :meth:`Model.evaluate` is the pure jittable kernel and
:func:`mueller_brdf` the public, validated entry point (DESIGN §11).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from .._jax import aligned_empty, padded_flat, require_x64, to_device
from ..errors import ModelError
from ..params import ParamSpec, check_value
from ..physics.geometry import geometry
from ..physics.mueller import stack_mueller
from .terms import Term

__all__ = ["Model", "mueller_brdf", "validate_params", "validate_angles"]


def _merge(a: ParamSpec, b: ParamSpec) -> ParamSpec:
    """Two terms sharing a parameter: the allowed domain is the intersection."""
    if a.unit != b.unit:
        raise ModelError(f"parameter {a.name!r} declared with units {a.unit!r} and {b.unit!r}")
    lo, lo_open = max((a.lower, a.lower_open), (b.lower, b.lower_open))
    hi, hi_open = min((a.upper, not a.upper_open), (b.upper, not b.upper_open))
    return ParamSpec(a.name, a.unit, lo, hi, lo_open, not hi_open, a.doc or b.doc)


@dataclass(frozen=True)
class Model:
    """A generalized pBRDF: a named, ordered tuple of terms.

    Attributes
    ----------
    name : str
        Preset name (or a user label).
    terms : tuple of Term
    doc : str
        Human-readable description (equations, sources) of this configuration.
    spec : dict or None
        The recipe that rebuilds it, ``{"preset": name, "options": {...}}``
        (:func:`pbrdf_fit.models.from_spec`); None for a hand-assembled model. Excluded from
        equality and hashing, like ``doc``.
    """

    name: str
    terms: tuple[Term, ...]
    doc: str = field(default="", compare=False)
    spec: dict | None = field(default=None, compare=False)

    def __post_init__(self):
        if not self.terms:
            raise ModelError("a model needs at least one term")
        names = [t.name for t in self.terms]
        if len(set(names)) != len(names):
            raise ModelError(f"model {self.name!r} has repeated terms: {names}")

    @property
    def parameters(self) -> dict[str, ParamSpec]:
        """Merged parameter declarations of all terms, in first-seen order."""
        out: dict[str, ParamSpec] = {}
        for t in self.terms:
            for s in t.params:
                out[s.name] = _merge(out[s.name], s) if s.name in out else s
        return out

    @property
    def parameter_heavy(self) -> bool:
        """Whether a term costs much per parameter value (:attr:`Term.parameter_heavy`)."""
        return any(getattr(t, "parameter_heavy", False) for t in self.terms)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(self.parameters)

    def term(self, name: str) -> Term:
        for t in self.terms:
            if t.name == name:
                return t
        raise ModelError(f"model {self.name!r} has no term {name!r}; it has "
                         f"{[t.name for t in self.terms]}")

    # -- pure kernels (no validation; jittable, differentiable) ---------------------------------
    def components(self, params, theta_i, theta_r, phi, terms: tuple[str, ...] | None = None,
                   parts: dict | None = None):
        """Sparse Mueller elements {(i, j): array} summed over ``terms`` (default: all).

        ``parts``: {term name: (part at θi, part at θr)} of terms with an ``angle_part`` method,
        computed by the caller (once per distinct angle of a data set); the same values the term
        would compute itself."""
        g = geometry(theta_i, theta_r, phi)
        total: dict = {}
        for t in self.terms:
            if terms is not None and t.name not in terms:
                continue
            given = (parts or {}).get(t.name)
            comps = t.components(g, params) if given is None else t.components(g, params, given)
            for key, val in comps.items():
                total[key] = total[key] + val if key in total else val
        return total

    def evaluate(self, params, theta_i, theta_r, phi, wavelength=None):
        """Mueller BRDF (..., 4, 4) in sr⁻¹; broadcasting over angles, wavelength and params."""
        comps = self.components(params, theta_i, theta_r, phi)
        shapes = [jnp.shape(theta_i), jnp.shape(theta_r), jnp.shape(phi)]
        shapes += [jnp.shape(v) for v in params.values()]
        if wavelength is not None:
            shapes.append(jnp.shape(wavelength))
        shape = jnp.broadcast_shapes(*shapes)
        return stack_mueller(comps, shape)

    def __repr__(self) -> str:
        return f"Model({self.name!r}, terms={[t.name for t in self.terms]}, " \
               f"parameters={list(self.parameters)})"


@partial(jax.jit, static_argnums=0)
def _evaluate_jit(model: Model, params, theta_i, theta_r, phi, wavelength):
    return model.evaluate(params, theta_i, theta_r, phi, wavelength)


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def validate_params(model: Model, params) -> dict:
    """Check names and domains of ``params`` (Python boundary; tracers are passed through)."""
    if not hasattr(params, "keys"):
        raise ModelError(f"params must be a mapping of parameter names to values, got "
                         f"{type(params).__name__}")
    specs = model.parameters
    missing = [k for k in specs if k not in params]
    extra = [k for k in params if k not in specs]
    if missing or extra:
        parts = []
        if missing:
            parts.append(f"missing {missing}")
        if extra:
            parts.append(f"unexpected {extra}")
        raise ModelError(f"parameters of model {model.name!r}: {'; '.join(parts)}. "
                         f"It takes exactly {list(specs)}.")
    out = {}
    for name, spec in specs.items():
        v = params[name]
        if _is_concrete(v):
            try:
                arr = np.asarray(v, dtype=np.float64)
            except (TypeError, ValueError) as e:
                raise ModelError(f"parameter {name!r} = {v!r} is not a real number or array") from e
            spec.check(arr, where=f"model {model.name!r}")
            out[name] = to_device(arr)
        else:
            out[name] = v
    return out


def validate_angles(**angles):
    """θ in [0, π/2] (radians), φ finite; returns float64 arrays (tracers passed through)."""
    out = []
    for name, v in angles.items():
        if not _is_concrete(v):
            out.append(v)
            continue
        try:
            arr = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise ModelError(f"angle {name!r} = {v!r} is not a real number or array") from e
        if name.startswith("theta"):
            check_value(name, arr, 0.0, math.pi / 2, unit="rad", kind="angle")
        elif name == "wavelength":
            check_value(name, arr, 0.0, math.inf, lower_open=True, unit="µm", kind="wavelength")
        else:
            check_value(name, arr, -math.inf, math.inf, unit="rad", kind="angle")
        out.append(to_device(arr))
    return out


def mueller_brdf(model: Model, params, theta_i, theta_r, phi, wavelength=0.55):
    """Mueller BRDF F(θi → θr, φ) of ``model``, shape ``(..., 4, 4)``, in sr⁻¹.

    Parameters
    ----------
    model : Model
        From :func:`pbrdf_fit.model`.
    params : mapping
        Exactly the model's parameter names (``model.parameter_names``); values are scalars or
        arrays broadcasting against the angles (the parameters *at* ``wavelength``).
    theta_i, theta_r : array_like
        Incidence and scattering zenith angles in radians, in [0, π/2].
    phi : array_like
        Scattering azimuth in radians, φ = 0 forward (specular) side (DESIGN §3).
    wavelength : array_like
        Wavelength in µm (> 0); it broadcasts into the output shape.

    Raises
    ------
    ModelError
        Unknown/missing parameters, values outside their domains, angles outside [0, π/2].
    """
    require_x64()
    if not isinstance(model, Model):
        raise ModelError(f"model must be a pbrdf_fit Model (from pf.model(...)), got "
                         f"{type(model).__name__}")
    p = validate_params(model, params)
    ti, tr, ph, wl = validate_angles(theta_i=theta_i, theta_r=theta_r, phi=phi,
                                     wavelength=wavelength)
    arrays = (ti, tr, ph, wl, *p.values())
    if not all(_is_concrete(a) for a in arrays):       # inside the caller's trace: inlined
        return _evaluate_jit(model, p, ti, tr, ph, wl)
    shape = np.broadcast_shapes(*(np.shape(a) for a in arrays))
    size = math.prod(shape)
    if size == 0:
        return _evaluate_jit(model, p, ti, tr, ph, wl)
    if size > PUBLIC_MAX_PADDED:
        return _chunked_evaluate(model, p, ti, tr, ph, wl, shape)
    bucket = public_bucket(size)

    def flat(a):
        return padded_flat(a, shape, bucket)

    def kept(a):   # scalar parameters and wavelength stay scalars (one compiled kernel for all)
        return a if np.ndim(a) == 0 else flat(a)

    F = _evaluate_jit(model, {k: kept(v) for k, v in p.items()}, flat(ti), flat(tr), flat(ph),
                      kept(wl))
    return to_device(np.asarray(F)[:size].reshape(shape + (4, 4)))


#: :func:`mueller_brdf` pads a batch of at most this many geometries to :func:`public_bucket`
#: points; a larger one runs in chunks of this many (the last padded): one compiled kernel for
#: every large batch, bounded memory, and intermediates that stay in cache — on one core, 1e6
#: geometries in one call took 0.33 µs each, in chunks of 65,536 0.14 µs
PUBLIC_MAX_PADDED = 1 << 16


def _chunked_evaluate(model, p, ti, tr, ph, wl, shape):
    """:func:`mueller_brdf` of a batch larger than :data:`PUBLIC_MAX_PADDED`, chunk by chunk on
    the host (scalar parameters and wavelength stay scalars; the last chunk is padded by
    repeating its last point, which stays in every domain)."""
    size, c = math.prod(shape), PUBLIC_MAX_PADDED
    total = -(-size // c) * c

    def flat(a):
        return a if np.ndim(a) == 0 else np.reshape(np.broadcast_to(np.asarray(a), shape), (size,))

    def piece(v, cut):
        if np.ndim(v) == 0:
            return v
        part = v[cut]
        if part.size < c:
            part = np.concatenate([part, np.broadcast_to(part[-1:], (c - part.size,))])
        return to_device(part)

    geo, wl_h = [flat(a) for a in (ti, tr, ph)], flat(wl)
    p_h = {k: flat(v) for k, v in p.items()}
    out = aligned_empty((total, 4, 4))          # handed to JAX at the end without a copy
    for a in range(0, size, c):
        cut = slice(a, min(a + c, size))
        out[a:a + c] = np.asarray(_evaluate_jit(model, {k: piece(v, cut) for k, v in p_h.items()},
                                                *(piece(x, cut) for x in geo), piece(wl_h, cut)))
    return to_device(out[:size].reshape(shape + (4, 4)))


def public_bucket(size: int) -> int:
    """The batch size that :func:`mueller_brdf` pads ``size`` geometries to: 256 or the next
    power of two (at most 2× the work of a call that costs milliseconds), so that calls of
    different sizes share a few compiled kernels."""
    return max(256, 1 << max(int(size) - 1, 0).bit_length())
