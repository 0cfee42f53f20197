"""Hemispherical reflectance r_j(θi) with an error estimate, at a requested tolerance (DESIGN §5).

``hemispherical_reflectance`` sums closed forms for the bulk terms (exact), evaluates terms with
a dedicated fixed-order rule (:data:`~.subsurface_rule.TERM_RULES`: the subsurface HG term) on
their own order ladder (error: the difference of two orders), and integrates the specular term
numerically, climbing a rule's order ladder until the difference between two
successive orders is below ``rtol · r_0 + atol`` everywhere in the batch. The returned error is
that difference (a conservative estimate for these spectrally convergent rules) and the achieved
rule and order are attached to the result.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from .._jax import padded_flat, require_x64, to_device
from ..errors import ModelError
from ..models.pbrdf import Model, validate_angles, validate_params
from .closed_forms import CLOSED_FORMS
from .subsurface_rule import FIXED_ORDER, SUBSURFACE_ORDERS, TERM_RULES, term_rule_jit
from .quadrature import RULES, integrate_fixed, integrate_tiled

__all__ = ["Integral", "hemispherical_reflectance", "numeric_terms", "first_row_fixed",
           "first_row_fixed_jit"]


class Integral(tuple):
    """``(value, error)`` — unpacks as a pair — with ``rule``, ``order`` and ``seconds`` attached."""

    def __new__(cls, value, error, rule=None, order=None, seconds=None):
        self = super().__new__(cls, (value, error))
        self.rule, self.order, self.seconds = rule, order, seconds
        return self

    @property
    def value(self):
        return self[0]

    @property
    def error(self):
        return self[1]

    def __repr__(self):
        return f"Integral(rule={self.rule!r}, order={self.order}, max_error={float(np.max(self[1])):.3g})"


def numeric_terms(model: Model) -> tuple[str, ...]:
    return tuple(t.name for t in model.terms if t.name not in CLOSED_FORMS
                 and t.name not in TERM_RULES)


def _closed_form_terms(model, params, theta_i):
    """The closed-form terms' first row (0.0 when the model has none)."""
    out = 0.0
    for t in model.terms:
        if t.name in CLOSED_FORMS:
            out = out + CLOSED_FORMS[t.name](t, params, theta_i)
    return out


#: :func:`_closed_form_terms` compiled once per (model, batch bucket), for the adaptive driver
#: (never traced): evaluated op by op it compiled ~100 small kernels (Fresnel, transmittances) per
#: model and bucket, ~10 s of a cold main job
_closed_forms_jit = jax.jit(_closed_form_terms, static_argnums=0)


def _closed(model, params, theta_i, term_order=FIXED_ORDER):
    """Closed forms plus the dedicated term rules at ``term_order``."""
    out = _closed_form_terms(model, params, theta_i)
    for t in model.terms:
        if t.name in TERM_RULES:
            out = out + TERM_RULES[t.name](t, params, theta_i, term_order)
    return out


def _term_rules_adaptive(model, params, theta_i, rtol, atol):
    """(value, error, ok) of the dedicated term rules: climb their ladder until ``order`` and
    ``order // 2`` agree to rtol · |r_0| + atol (error: that difference); (0, 0, True) when the
    model has none."""
    terms = [t for t in model.terms if t.name in TERM_RULES]
    if not terms:
        return 0.0, 0.0, True

    sets = [_distinct_sets(t, params, theta_i) for t in terms]
    for order in SUBSURFACE_ORDERS:
        cur, err = 0.0, 0.0
        for t, (p_t, index) in zip(terms, sets):
            v, e = term_rule_jit(t, p_t, theta_i, order, index)
            cur, err = cur + v, err + e
        ok = bool(jnp.all(err <= rtol * jnp.abs(cur[..., :1]) + atol))
        if ok:
            break
    return cur, err, ok


def _distinct_sets(term, params, theta_i):
    """(the term's distinct parameter sets, each point's set) of a flat batch: a batch of one
    material at many angles holds one set, which the term rule's parameter-only constants need
    once (``index`` None when every parameter is a scalar). The sets are padded (last one
    repeated) to a :func:`bucket_size`, so the compiled shapes stay few."""
    names = [s.name for s in term.params]
    if all(jnp.ndim(params[k]) == 0 for k in names):
        return params, None
    shape = jnp.shape(theta_i)
    cols = np.stack([np.broadcast_to(np.asarray(params[k], dtype=np.float64), shape).ravel()
                     for k in names], -1)
    uniq, index = np.unique(cols, axis=0, return_inverse=True)
    uniq = np.concatenate([uniq, np.repeat(uniq[-1:], bucket_size(len(uniq)) - len(uniq), 0)])
    sets = {**params, **{k: to_device(uniq[:, j]) for j, k in enumerate(names)}}
    return sets, to_device(np.reshape(index, shape))


def first_row_fixed(model, params, theta_i, rule="half_vector", order=64):
    """r_j (..., 4) at one fixed rule and order: closed forms + quadrature (pure, jittable)."""
    r = _closed(model, params, theta_i)
    terms = numeric_terms(model)
    if terms:
        r = r + integrate_fixed(model, params, theta_i, _rule_for(rule, terms), order, terms)
    return jnp.broadcast_to(r, jnp.broadcast_shapes(jnp.shape(r), (4,)))


#: :func:`first_row_fixed` compiled (model, rule and order static): for callers outside a traced
#: function, one cached kernel per (model, rule, order, shape)
first_row_fixed_jit = jax.jit(first_row_fixed, static_argnums=(0, 3, 4))


def _rule_for(rule, terms):
    if rule == "auto":
        rule = "half_vector" if terms == ("specular",) else "gauss_legendre"
    r = RULES.get_checked(rule)
    if r.terms is not None and not set(terms) <= set(r.terms):
        raise ModelError(f"quadrature rule {rule!r} handles only the terms {list(r.terms)}; this "
                         f"model needs {list(terms)} integrated numerically. Use 'gauss_legendre' "
                         f"or 'auto'.")
    return rule


def hemispherical_reflectance(model: Model, params, theta_i, wavelength=0.55, rtol=1e-6,
                              atol=1e-12, rule="auto", order=None, max_order=None,
                              settle=None) -> Integral:
    """First row r_j(θi) = ∫ F_0j cos θr dΩr, shape ``(..., 4)``; DHR = r_0.

    Parameters
    ----------
    model, params, wavelength
        As for :func:`pbrdf_fit.mueller_brdf`; params broadcast against ``theta_i``.
    theta_i : array_like
        Incidence angles (radians, [0, π/2]).
    rtol, atol : float
        Requested accuracy: the estimated error of every element is ≤ rtol · r_0 + atol.
    rule : str
        ``"auto"`` (half-vector rule for the specular term), or a name in
        :data:`~pbrdf_fit.hemisphere.quadrature.RULES`.
    order : int, optional
        Fix the order instead of climbing the ladder (the error is then the difference to
        order // 2).
    max_order : int, optional
        Highest order to try (default: the rule's ladder top). If the tolerance is not met there,
        the result carries the achieved error and ``converged = False``.
    settle : callable, optional
        ``settle(r, err) → bool (m,)`` on flat rows ``(m, 4)`` and their errors: points it
        declares decided stop climbing the ladder before they meet ``rtol`` (a decision computed
        to certainty, e.g. T2/T3 whose verdict cannot flip). Each point climbs on its own either
        way: a point that meets its tolerance keeps its value and leaves the batch.

    Returns
    -------
    Integral
        ``(r, err)`` with ``.rule``, ``.order``, ``.seconds`` and ``.converged``.
    """
    require_x64()
    if not isinstance(model, Model):
        raise ModelError(f"model must be a pbrdf_fit Model, got {type(model).__name__}")
    if not (rtol > 0 or atol > 0):
        raise ModelError(f"rtol = {rtol!r}, atol = {atol!r}: at least one must be > 0")
    p = validate_params(model, params)
    (ti, wl) = validate_angles(theta_i=theta_i, wavelength=wavelength)
    shape = jnp.broadcast_shapes(jnp.shape(ti), jnp.shape(wl), *(jnp.shape(v) for v in p.values()))
    t0 = time.perf_counter()
    flat_ti, flat_p, size = _bucket(ti, p, shape)
    value, error, rule_name, hi, ok = _adaptive(model, flat_p, flat_ti, rtol, atol, rule, order,
                                                max_order, settle, size)

    def unflat(a):     # host-side (numpy): an eager jnp op compiles a kernel per shape (to_device)
        return to_device(np.reshape(np.asarray(a)[:size], shape + (4,)))

    res = Integral(unflat(value), unflat(error), rule_name, hi, time.perf_counter() - t0)
    res.converged = ok
    return res


MIN_BUCKET = 16   # the smallest batch: a lab angle, a few points still climbing the ladder
BUCKET_STEP = 8   # batch sizes 16, 128, 1024, …: few compilations, at most 8× padding


def bucket_size(size: int) -> int:
    """The batch size that ``size`` points are padded to: MIN_BUCKET · BUCKET_STEPᵏ ≥ size."""
    b = MIN_BUCKET
    while b < size:
        b *= BUCKET_STEP
    return b


def _bucket(ti, p, shape):
    """Flatten the batch and pad it to a :func:`bucket_size` so that repeated calls with
    different batch sizes reuse compiled kernels (DESIGN §9: static shapes): single lab angles
    share one compilation, 41-point local refinements and 92-angle grids another. Scalar
    parameters stay scalars; padding repeats the last element."""
    size = int(np.prod(shape)) if shape else 1
    bucket = bucket_size(size)

    def flat(a):
        return padded_flat(a, shape, bucket)

    flat_p = {k: (v if jnp.ndim(v) == 0 else flat(v)) for k, v in p.items()}
    return flat(ti), flat_p, size


def _adaptive(model, p, ti, rtol, atol, rule, order, max_order, settle=None, size=None):
    """The adaptive integral of a flat batch ``ti`` whose first ``size`` points are real (the
    rest padding, never integrated by the numeric rules)."""
    size = int(ti.shape[0]) if size is None else int(size)
    exact = _closed_forms_jit(model, p, ti) if any(t.name in CLOSED_FORMS for t in model.terms) \
        else 0.0
    semi, semi_err, semi_ok = _term_rules_adaptive(model, p, ti, rtol, atol)
    closed = jnp.broadcast_to(exact + semi, jnp.shape(ti) + (4,))
    semi_err = jnp.broadcast_to(semi_err, jnp.shape(closed))
    terms = numeric_terms(model)
    if not terms:
        return closed, semi_err, "closed_form", 0, semi_ok
    rule_name = _rule_for(rule, terms)
    ladder = RULES[rule_name].orders
    if order is not None:
        if int(order) < 2:
            raise ModelError(f"order = {order!r}; allowed: an integer ≥ 2")
        lo, hi = max(int(order) // 2, 1), int(order)
        cur = _tiled(model, p, ti, rule_name, hi, terms, size)
        err = jnp.abs(cur - _tiled(model, p, ti, rule_name, lo, terms, size))
        ok = bool(jnp.all(err <= rtol * jnp.abs(cur[..., :1] + closed[..., :1]) + atol))
        return closed + cur, err + semi_err, rule_name, hi, ok and semi_ok
    top = max_order or ladder[-1]
    seq = [o for o in ladder if o <= top]
    if len(seq) < 2:
        raise ModelError(f"max_order = {max_order!r} leaves fewer than two orders of the "
                         f"ladder {list(ladder)}")
    value, error, hi, active = _ladder(model, p, ti, closed, semi_err, rtol, atol, rule_name,
                                       terms, seq, settle, size)
    return closed + value, error + semi_err, rule_name, hi, active.size == 0 and semi_ok


def _tiled(model, p, ti, rule_name, order, terms, size):
    """:func:`integrate_tiled` of the first ``size`` points of a padded batch, zeros after them."""
    n = int(ti.shape[0])
    out = integrate_tiled(model, p, ti, rule_name, order, terms, size)[:n]
    return out if out.shape[0] == n else jnp.concatenate([out, jnp.zeros((n - out.shape[0], 4))])


def _ladder(model, p, ti, closed, semi_err, rtol, atol, rule_name, terms, seq, settle, size=None):
    """Climb ``seq`` point by point: after each order, the points whose error meets
    rtol · |r_0| + atol (or that ``settle`` declares decided) keep their value and leave the
    batch; the rest go on to the next order, re-bucketed (so the kernels compiled for the first
    bucket serve them). Returns (value, error, highest order used, indices still unconverged)."""
    n = int(ti.shape[0])
    value, error = np.zeros((n, 4)), np.zeros((n, 4))
    active = np.arange(n if size is None else size)       # the padding of the batch is not integrated
    closed_np, semi_np = np.asarray(closed), np.asarray(semi_err)
    prev, used = None, seq[0]
    for lo, hi in zip(seq[:-1], seq[1:]):
        sub_ti, sub_p, m = _gather(ti, p, active, n)
        if prev is None:
            prev = np.asarray(integrate_tiled(model, sub_p, sub_ti, rule_name, lo, terms, m))[:m]
        cur = np.asarray(integrate_tiled(model, sub_p, sub_ti, rule_name, hi, terms, m))[:m]
        err = np.abs(cur - prev)
        total = cur + closed_np[active]
        done = np.all(err <= rtol * np.abs(total[:, :1]) + atol, axis=-1)
        if settle is not None:
            done |= np.asarray(settle(total, err + semi_np[active]), bool)
        value[active], error[active], used = cur, err, hi
        active, prev = active[~done], cur[~done]
        if active.size == 0:
            break
    return to_device(value), to_device(error), used, active


def _gather(ti, p, idx, n):
    """The batch restricted to ``idx``, padded (last element repeated) to a :func:`bucket_size`;
    returns (θi, params, number of real points)."""
    m = int(idx.size)
    if m == n:
        return ti, p, m
    bucket = bucket_size(m)
    take = np.concatenate([idx, np.full(bucket - m, idx[-1])])
    return (to_device(np.asarray(ti)[take]),        # host-side gathers (no kernel per shape)
            {k: (v if jnp.ndim(v) == 0 else to_device(np.asarray(v)[take])) for k, v in p.items()}, m)
