"""Hard-case numerical stability sweep (issue #9): values and gradients stay finite everywhere.

Draws many combinations of extreme geometry and parameters — the singular points of DESIGN §3
(normal incidence θi = 0, exact specular and exact retro-reflection where h is the normal or
h ∥ k_i, grazing θ → 90°, θi = θr with φ = π, φ = ±tiny) and the edges of every parameter
domain (σ/α/g ∈ [1e-4, 2] log-uniform, n ∈ [1 + 1e-9, 10], k ∈ {0} ∪ [1e-6, 100], albedos in
{0, 1 − 1e-12} ∪ [0, 1)) — and counts non-finite values of

``mueller``       :func:`pbrdf_fit.mueller_brdf` (the validated public entry point);
``grad``          ∂/∂(params, θi, θr, φ) of a fixed random weighting of ``model.evaluate``;
``first_row``     r_j(θi) by :func:`~pbrdf_fit.hemisphere.dhr.first_row_fixed` and its gradient
                  with respect to the parameters;
``emissivity``    e_j by Kirchhoff and its DoLP (``dolp`` returns +inf by design where e0 ≤ 0,
                  DESIGN §7; those are not escapes, a non-finite e0 is);
``likelihood``    the fit's log posterior and gradient, and its constraints with their Jacobian,
                  at extreme points of the coordinate box (including exactly on the bounds).

Every function takes a seed and returns a plain dict ``{"points", "nonfinite", "offenders",
"seconds", ...}``; ``benchmarks/stability_sweep.py`` runs it at 1e5 points and
``tests/test_stability_sweep.py`` on a few thousand. Needs float64 (``pf.enable_x64()``).
"""

from __future__ import annotations

import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from ..models import model as build_model, mueller_brdf

__all__ = ["SWEEP_MODELS", "sweep_models", "sample_params", "sample_angles", "singular_counts",
           "sweep_mueller", "sweep_grad", "sweep_first_row", "sweep_likelihood", "ROUGHNESS"]

ROUGHNESS = ("sigma", "alpha", "g")
TINY = 1e-12
THETA_MAX = math.radians(89.999)
_N_OFFENDERS = 5

# (label, preset, options): every preset plus the main option combinations
SWEEP_MODELS = tuple(
    [(f"preset:{p}", p, {}) for p in ("priest_germer", "priest_germer_shadowed",
                                      "torrance_sparrow", "beckmann_smith", "ggx_smith",
                                      "beard_maxwell", "beard_maxwell_polarized")]
    + [
        ("pg+all_bulk+rho_s", "priest_germer",
         dict(bulk=("lambertian", "volume", "polarized_bulk"), rho_s="free")),
        ("pg+polarized_bulk_baek", "priest_germer", dict(bulk=("polarized_bulk",),
                                                          bulk_variant="baek")),
        ("gaussian+smith_separable", "priest_germer", dict(shadowing="smith_separable")),
        ("ggx+none", "ggx_smith", dict(shadowing="none")),
        ("ggx+torrance_sparrow", "ggx_smith", dict(shadowing="torrance_sparrow")),
        ("beckmann+smith_separable+lambertian", "beckmann_smith",
         dict(shadowing="smith_separable", bulk=("lambertian",))),
        ("ts_scalar", "torrance_sparrow", dict(polarized=False)),
    ])


def sweep_models(labels=None):
    """[(label, Model)] for ``SWEEP_MODELS`` (or the named subset)."""
    return [(lab, build_model(p, **o)) for lab, p, o in SWEEP_MODELS
            if labels is None or lab in labels]


# ---------------------------------------------------------------------------------- sampling
def _mix(rng, n, bulk, specials, p_special=0.3):
    """``bulk`` (n,) with a fraction ``p_special`` replaced by values drawn from ``specials``."""
    out = np.asarray(bulk, dtype=np.float64).copy()
    pick = rng.random(n) < p_special
    out[pick] = rng.choice(np.asarray(specials, dtype=np.float64), size=int(pick.sum()))
    return out


def _log_uniform(rng, n, lo, hi):
    return np.exp(rng.uniform(math.log(lo), math.log(hi), n))


def sample_params(model, rng, n) -> dict:
    """Extreme parameter draws ``name -> (n,)`` inside every parameter's domain."""
    out = {}
    for name, spec in model.parameters.items():
        if name in ROUGHNESS:
            v = _mix(rng, n, _log_uniform(rng, n, 1e-4, 2.0), [1e-4, 2.0])
        elif name == "n":
            v = _mix(rng, n, rng.uniform(1.0 + 1e-9, 10.0, n), [1.0 + 1e-9, 1.0 + 1e-6, 10.0])
        elif name == "k":
            v = _mix(rng, n, _log_uniform(rng, n, 1e-6, 100.0), [0.0, 0.0, 1e-12, 100.0], 0.4)
        elif name in ("tau", "omega"):
            v = _mix(rng, n, _log_uniform(rng, n, 1e-3, 10.0), [1e-3, 10.0])
        elif name in ("rho_s", "bias"):
            v = _mix(rng, n, rng.uniform(0.0, 2.0, n), [0.0, 1.0, 2.0])
        else:  # albedos ρL, ρV, ρB: [0, 1)
            v = _mix(rng, n, rng.uniform(0.0, 1.0, n), [0.0, 1.0 - 1e-12])
        spec.check(v, where="the stability sweep")  # the sweep must stay inside the domain
        out[name] = v
    return out


def sample_angles(rng, n):
    """(θi, θr, φ) (n,) each, radians, with the singular points of DESIGN §3 over-represented.

    Per sample one of: free (every coordinate mixed with specials), exact specular (θr = θi,
    φ = 0), exact retro-reflection (θr = θi, φ = π), or normal incidence (θi = 0).
    """
    th_special = [0.0, TINY, 1e-6, THETA_MAX, math.pi / 2 - 1e-9, math.pi / 2 - TINY]
    ph_special = [0.0, math.pi, -math.pi, TINY, -TINY, math.pi - TINY, -math.pi + TINY]
    ti = _mix(rng, n, rng.uniform(0.0, THETA_MAX, n), th_special, 0.35)
    tr = _mix(rng, n, rng.uniform(0.0, THETA_MAX, n), th_special, 0.35)
    ph = _mix(rng, n, rng.uniform(-math.pi, math.pi, n), ph_special, 0.35)
    mode = rng.integers(0, 5, n)  # 0, 1: free; 2: specular; 3: retro; 4: normal incidence
    tr = np.where((mode == 2) | (mode == 3), ti, tr)
    ph = np.where(mode == 2, 0.0, np.where(mode == 3, math.pi, ph))
    ti = np.where(mode == 4, 0.0, ti)
    return ti, tr, ph


def singular_counts(ti, tr, ph) -> dict:
    """How many samples sit exactly on each singular point (the sweep's own sanity check)."""
    ti, tr, ph = (np.asarray(a) for a in (ti, tr, ph))
    return {
        "theta_i_zero": int(np.sum(ti == 0.0)),
        "theta_r_zero": int(np.sum(tr == 0.0)),
        "grazing_i": int(np.sum(ti >= THETA_MAX)),
        "grazing_r": int(np.sum(tr >= THETA_MAX)),
        "phi_pi": int(np.sum(np.abs(ph) == math.pi)),
        "phi_zero": int(np.sum(ph == 0.0)),
        "phi_tiny": int(np.sum((ph != 0.0) & (np.abs(ph) <= TINY))),
        "exact_specular": int(np.sum((ti == tr) & (ph == 0.0) & (ti > 0))),
        "exact_retro": int(np.sum((ti == tr) & (np.abs(ph) == math.pi) & (ti > 0))),
        "both_normal": int(np.sum((ti == 0.0) & (tr == 0.0))),
    }


# ---------------------------------------------------------------------------------- helpers
def _bad_rows(*arrays):
    """Boolean (n,) — True where any array has a non-finite entry in that row."""
    bad = None
    for a in arrays:
        a = np.asarray(a)
        b = ~np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1)
        bad = b if bad is None else bad | b
    return bad


def _offenders(bad, inputs: dict, outputs: dict | None = None, k=_N_OFFENDERS):
    rows = []
    for i in np.flatnonzero(bad)[:k]:
        row = {name: float(np.asarray(v)[i]) for name, v in inputs.items()}
        if outputs:
            for name, v in outputs.items():
                vi = np.asarray(v)[i].ravel()
                row[f"nonfinite_{name}"] = np.flatnonzero(~np.isfinite(vi)).tolist()
        rows.append(row)
    return rows


def _batches(n, batch):
    for s in range(0, n, batch):
        yield s, min(s + batch, n)


def _pad(a, size):
    a = np.asarray(a)
    if a.shape[0] == size:
        return a
    return np.concatenate([a, np.broadcast_to(a[-1:], (size - a.shape[0],) + a.shape[1:])])


def _run_batched(fn, inputs: dict, n, batch):
    """Apply jitted ``fn(dict of (b,) arrays) → tuple of (b, …)`` in fixed-size batches (padding
    the last one so nothing recompiles); returns the concatenated numpy outputs."""
    outs = None
    for s, e in _batches(n, batch):
        chunk = {k: jnp.asarray(_pad(v[s:e], batch)) for k, v in inputs.items()}
        res = [np.asarray(r)[: e - s] for r in jax.tree_util.tree_leaves(fn(chunk))]
        outs = [[r] for r in res] if outs is None else [o + [r] for o, r in zip(outs, res)]
    return [np.concatenate(o) for o in outs]


def _result(points, bad, offenders, t0, **extra):
    return {"points": int(points), "nonfinite": int(np.sum(bad)), "offenders": offenders,
            "seconds": round(time.perf_counter() - t0, 3), **extra}


# ---------------------------------------------------------------------------------- sweeps
def sweep_mueller(model, n, seed=0, batch=10_000):
    """(a) ``pf.mueller_brdf`` values at ``n`` extreme samples."""

    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    p = sample_params(model, rng, n)
    ti, tr, ph = sample_angles(rng, n)
    inputs = dict(p, theta_i=ti, theta_r=tr, phi=ph)

    def fn(c):
        q = {k: c[k] for k in model.parameter_names}
        return (mueller_brdf(model, q, c["theta_i"], c["theta_r"], c["phi"]),)

    (F,) = _run_batched(fn, inputs, n, batch)
    bad = _bad_rows(F)
    return _result(n, bad, _offenders(bad, inputs, {"F": F}), t0,
                   singular=singular_counts(ti, tr, ph))


def sweep_grad(model, n, seed=0, batch=10_000):
    """(b) value and ∂/∂(params, angles) of Σ w_ij F_ij (``jax.grad``, ``vmap``, ``jit``) and the
    forward-mode Jacobian of F00 (``jax.jacfwd``) at ``n`` extreme samples."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    p = sample_params(model, rng, n)
    ti, tr, ph = sample_angles(rng, n)
    inputs = dict(p, theta_i=ti, theta_r=tr, phi=ph)
    w = jnp.asarray(np.random.default_rng(seed + 1).normal(size=(4, 4)))

    def scalar(x):
        q = {k: x[k] for k in model.parameter_names}
        return jnp.sum(model.evaluate(q, x["theta_i"], x["theta_r"], x["phi"]) * w)

    def f00(x):
        q = {k: x[k] for k in model.parameter_names}
        return model.evaluate(q, x["theta_i"], x["theta_r"], x["phi"])[0, 0]

    fn = jax.jit(jax.vmap(lambda x: (jax.value_and_grad(scalar)(x), jax.jacfwd(f00)(x))))
    outs = _run_batched(fn, inputs, n, batch)
    bad = _bad_rows(*outs)
    names = sorted(inputs)  # tree_leaves order of a dict: sorted keys
    detail = {}
    # outs: [value, grad leaves (sorted), jacfwd leaves (sorted)]
    for j, name in enumerate(names):
        nb = int(np.sum(~np.isfinite(outs[1 + j])) + np.sum(~np.isfinite(outs[1 + len(names) + j])))
        if nb:
            detail[name] = nb
    return _result(n, bad, _offenders(bad, inputs), t0, nonfinite_by_argument=detail,
                   value_nonfinite=int(np.sum(~np.isfinite(outs[0]))))


def sweep_first_row(model, n, seed=0, batch=1_000, rule="auto", order=8):
    """(c, d) r_j(θi) by ``first_row_fixed`` and ∂(Σ w_j r_j)/∂params; emissivity e_j and DoLP.

    Returns ``{"first_row": …, "emissivity": …}``.
    """
    from ..hemisphere.dhr import first_row_fixed
    from ..hemisphere.emissivity import dolp, emissivity_from_first_row

    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    p = sample_params(model, rng, n)
    ti, _, _ = sample_angles(rng, n)
    inputs = dict(p, theta_i=ti)
    w = jnp.asarray([1.0, 0.7, -0.3, 0.2])

    def one(x):
        q = {k: x[k] for k in model.parameter_names}
        return jnp.sum(first_row_fixed(model, q, x["theta_i"], rule, order) * w)

    def row(x):
        q = {k: x[k] for k in model.parameter_names}
        return first_row_fixed(model, q, x["theta_i"], rule, order)

    fn = jax.jit(jax.vmap(lambda x: (row(x), jax.grad(one)(x))))
    outs = _run_batched(fn, inputs, n, batch)
    r, grads = outs[0], outs[1:]
    bad = _bad_rows(r, *grads)
    res_r = _result(n, bad, _offenders(bad, inputs, {"r": r}), t0, rule=rule, order=order,
                    value_nonfinite=int(np.sum(_bad_rows(r))),
                    r0_plus_pol_gt_1=int(np.sum(r[:, 0] + np.linalg.norm(r[:, 1:], axis=1) > 1)))
    t1 = time.perf_counter()
    e = np.asarray(emissivity_from_first_row(jnp.asarray(r)))
    d = dolp(e)
    e0_ok = np.isfinite(e[:, 0])
    # DoLP = +inf where e0 ≤ 0 is the documented "undefined" marker (DESIGN §7), not an escape
    d_escape = ~np.isfinite(d) & ~(np.isposinf(d) & e0_ok & (e[:, 0] <= 0))
    bad_e = _bad_rows(e) | d_escape
    res_e = _result(n, bad_e, _offenders(bad_e, inputs, {"e": e}), t1,
                    e0_nonpositive=int(np.sum(e0_ok & (e[:, 0] <= 0))),
                    dolp_gt_1=int(np.sum(np.isfinite(d) & (d > 1))))
    return {"first_row": res_r, "emissivity": res_e}


def _synthetic_objective(model, preset, options, rng):
    """An Objective on a small synthetic table, with priors spanning the sweep's ranges."""
    import pandas as pd

    from .data import fit_data
    from .likelihood import LikelihoodOptions, Objective
    from .parameters import ParameterSpace

    truth = {"n": 1.5, "k": 0.01, "sigma": 0.15, "alpha": 0.2, "g": 0.1, "tau": 0.3, "omega": 0.7,
             "rho_s": 1.0, "bias": 0.04, "rho_L": 0.4, "rho_V": 0.02, "rho_B": 0.5}
    truth = {k: truth[k] for k in model.parameter_names}
    geo = np.array([(a, b, c) for a in (0.0, 30.0, 75.0) for b in (0.0, 30.0, 89.0)
                    for c in (0.0, 90.0, 180.0)])
    ti, tr, ph = np.deg2rad(geo.T)
    F = np.asarray(mueller_brdf(model, truth, ti, tr, ph, 0.6328))
    keep = F[:, 0, 0] > 1e-100  # log residuals need F00 > 0 (a bare lobe underflows at 89°)
    geo, F = geo[keep], F[keep]
    f = F[:, 0, 0] * np.exp(rng.normal(0.0, 0.03, len(geo)))
    t = pd.DataFrame({"wavelength_um": 0.6328, "theta_i_deg": geo[:, 0], "phi_i_deg": 180.0,
                      "theta_r_deg": geo[:, 1], "phi_r_deg": geo[:, 2], "phi_deg": geo[:, 2],
                      "f00": f, "f00_sigma": 0.03 * f})
    for e in ("m01", "m22", "m23"):
        t[e] = F[:, int(e[1]), int(e[2])] / F[:, 0, 0] + rng.normal(0, 0.01, len(geo))
        t[f"{e}_sigma"] = 0.01
    t["source_line"] = np.arange(len(t)) + 1
    t["source_file"] = "synthetic"
    priors = {}
    for name in model.parameter_names:
        if name in ROUGHNESS:
            priors[name] = {"prior": "log_uniform", "lower": 1e-4, "upper": 2.0}
        elif name == "n":
            priors[name] = {"prior": "uniform", "lower": 1.0 + 1e-9, "upper": 10.0}
        elif name == "k":
            priors[name] = {"prior": "uniform", "lower": 0.0, "upper": 100.0}
        elif name in ("tau", "omega"):
            priors[name] = {"prior": "log_uniform", "lower": 1e-3, "upper": 10.0}
        elif name in ("rho_s", "bias"):
            priors[name] = {"prior": "uniform", "lower": 0.0, "upper": 2.0}
        else:
            priors[name] = {"prior": "uniform", "lower": 0.0, "upper": 1.0 - 1e-12}
    data = fit_data(t)
    space = ParameterSpace(model, data.wavelengths, priors)
    return Objective(model, space, data, LikelihoodOptions(dhr="none", **(options or {})))


def _extreme_u(space, rng, n):
    """Coordinates in the box, each exactly on its lower/upper bound with probability 0.2 each."""
    lo, hi = space.bounds_u()
    u = rng.uniform(lo, hi, size=(n, len(lo)))
    pick = rng.random(u.shape)
    u = np.where(pick < 0.2, lo, np.where(pick < 0.4, hi, u))
    return u


def sweep_likelihood(model, n, seed=0, batch=2_000, n_constraints=None, options=None):
    """(e) log posterior and its gradient (``vmap`` of the objective's pure ``logpost_fn``), and
    the constraints with their Jacobian at ``n_constraints`` points (default n // 10), at
    extreme coordinates of the fit's box (``space.bounds_u()``, including exactly the bounds)."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    obj = _synthetic_objective(model, model.name, options, rng)
    U = _extreme_u(obj.space, rng, n)
    a = obj.arrays
    fn = jax.jit(jax.vmap(jax.value_and_grad(obj.logpost_fn), in_axes=(0, None)))
    vals, grads = [], []
    for s, e in _batches(n, batch):
        v, g = fn(jnp.asarray(_pad(U[s:e], batch)), a)
        vals.append(np.asarray(v)[: e - s])
        grads.append(np.asarray(g)[: e - s])
    v, g = np.concatenate(vals), np.concatenate(grads)
    bad = _bad_rows(v, g)
    inputs = {lab: U[:, j] for j, lab in enumerate(obj.space.labels)}
    res = _result(n, bad, _offenders(bad, inputs), t0, coordinates=obj.space.labels,
                  value_nonfinite=int(np.sum(~np.isfinite(v))),
                  on_bounds=int(np.sum(np.any((U == obj.space.bounds_u()[0])
                                              | (U == obj.space.bounds_u()[1]), axis=1))))
    nc = n // 10 if n_constraints is None else n_constraints
    if nc == 0:
        return {"likelihood": res}
    t1 = time.perf_counter()
    cb = max(1, min(batch // 10, nc))
    b = obj.bound_slots
    cfn = jax.jit(jax.vmap(lambda u: (obj.constraints_fn(u, a, b),
                                      jax.jacfwd(obj.constraints_fn)(u, a, b))))
    Uc = U[:nc]
    outs = [[], []]
    for s, e in _batches(nc, cb):
        c, j = cfn(jnp.asarray(_pad(Uc[s:e], cb)))
        outs[0].append(np.asarray(c)[: e - s])
        outs[1].append(np.asarray(j)[: e - s])
    c, j = np.concatenate(outs[0]), np.concatenate(outs[1])
    badc = _bad_rows(c, j)
    resc = _result(nc, badc, _offenders(badc, {k: v[:nc] for k, v in inputs.items()}), t1,
                   rule=obj.options.rule, order=obj.options.order)
    return {"likelihood": res, "constraints": resc}
