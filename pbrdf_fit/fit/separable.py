"""A MAP that separates by wavelength: one small problem per wavelength instead of one joint one.

When no free parameter is shared across wavelengths, every term of the log posterior (the prior
per coordinate, the goniometer rows, the sphere DHR) and every constraint (the bound per
(λ, θ), the DHR rows) involves the coordinates of one wavelength only, so the joint maximum is the
union of the per-wavelength maxima. Solving them apart is exact and much cheaper: each local
solve works in ndim/nλ dimensions on 1/nλ of the data, and its multistart screen draws per
wavelength. (On NIST PTFE's four lines with GGX + ``subsurface_hg`` the joint problem took 10–23
minutes per start, each single line 7–10 minutes for all four starts.)

:func:`wavelength_objective` builds (once per joint objective, then reused with its current angle
set) the one-wavelength :class:`~pbrdf_fit.fit.likelihood.Objective`; :func:`separable_map`
solves them and assembles the joint :class:`~pbrdf_fit.fit.optimize.MapResult` on the joint
objective (its log posterior, constraints and feasibility evaluated there, never summed by hand).
"""

from __future__ import annotations

import time

import numpy as np

from .data import FitData

__all__ = ["is_separable", "wavelength_objective", "joint_index", "separable_map"]


def is_separable(obj) -> bool:
    """More than one wavelength and no free coordinate shared across them."""
    return len(obj.data.wavelengths) > 1 and all(e.wl_index is not None for e in obj.space.entries)


def _rows(data: FitData, j) -> FitData:
    r = data.rows_at(j)

    def pick(a):
        return None if a is None else np.asarray(a)[j:j + 1]

    return FitData(data.wavelengths[j:j + 1], np.zeros(r.size, dtype=np.int64), data.theta_i[r],
                   data.theta_r[r], data.phi[r], data.f00[r], data.f00_sigma[r], data.elements,
                   data.m[r], data.m_sigma[r], data.m_mask[r], pick(data.dhr), pick(data.dhr_sigma),
                   data.dhr_theta_i, data.source)


def wavelength_objective(obj, j):
    """The one-wavelength problem ``j`` of ``obj`` at ``obj``'s current bound angles (built and
    compiled once per joint objective and data; an angle change reuses it)."""
    from .likelihood import Objective
    from .parameters import ParameterSpace

    cache = obj.__dict__.setdefault("_per_wavelength", {})
    sub = cache.get(j)
    if sub is None:
        data = _rows(obj.data, j)
        sub = Objective(obj.model, ParameterSpace(obj.model, data.wavelengths, obj.space.declarations),
                        data, obj.options)
        cache[j] = sub
    if tuple(sub.options.theta_grid_deg) != tuple(obj.options.theta_grid_deg):
        sub = sub.with_theta_grid(obj.options.theta_grid_deg)
        cache[j] = sub
    return sub


def joint_index(obj, j):
    """Joint coordinate index of each coordinate of wavelength ``j``'s problem (same order)."""
    where = {(e.param, e.wl_index): i for i, e in enumerate(obj.space.entries)}
    return np.array([where[(e.param, j)] for e in wavelength_objective(obj, j).space.entries])


def separable_map(obj, u_start, find, **kw):
    """The joint MAP of ``obj`` from one :func:`~pbrdf_fit.fit.optimize.find_map` per wavelength
    (``find``, with ``kw``), each started from its part of ``u_start`` (coordinates); the result
    is evaluated on ``obj``."""
    from tqdm import tqdm

    from .optimize import MapResult

    t0 = time.perf_counter()
    u = np.array(u_start, dtype=np.float64)
    parts = []
    progress = kw.pop("progress", False)
    for j in tqdm(range(len(obj.data.wavelengths)), desc="MAP per wavelength", leave=False,
                  disable=not progress):
        sub, idx = wavelength_objective(obj, j), joint_index(obj, j)
        mp = find(sub, start=np.asarray(sub.space.natural(u[idx])), separable=False, **kw)
        u[idx] = mp.u
        parts.append(mp)
    val, _ = obj.logpost(u)
    g = obj.constraint_values(u)
    wl = obj.data.wavelengths
    tol = kw.get("constraint_tol", 1e-9)
    viol = float(np.max(g, initial=-np.inf))
    return MapResult(
        u=u, labels=list(obj.space.labels), logpost=float(val), loglik=obj.loglik(u), constraints=g,
        max_violation=viol, feasible=bool(viol <= tol and all(p.feasible for p in parts)),
        termination="; ".join(f"{w:g} µm: {p.termination}" for w, p in zip(wl, parts)),
        algorithm="per wavelength: " + "; ".join(sorted({p.algorithm for p in parts})),
        n_evaluations=int(sum(p.n_evaluations for p in parts)), seconds=time.perf_counter() - t0,
        starts=[{**s, "wavelength_um": float(w)} for w, p in zip(wl, parts) for s in p.starts])
