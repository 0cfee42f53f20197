"""The sampler's boundary at the angles the posterior can reach (issue #20: a cheaper density).

The optimizer enforces the bound r_0 + |r⃗| ≤ 1 at every angle of the final constraint set (the
defaults plus what the exchange loop added). Most of those angles are far from their limit at the
MAP: on NIST PTFE at 0.532 µm the bound is 0.14–0.98 at 0°, 40°, 84°, 88° and 89.9°, and 0.999 at
70°. A posterior draw can reach an angle's limit only if the bound moves by its distance to the
limit, so the sampler evaluates the bound only where that distance is within ``sigmas`` standard
deviations of the bound under the Laplace approximation of the posterior at the MAP:

    σ_g(λ, θ)² = J Σ Jᵀ,   Σ = (−∇² log p)⁻¹,   J = ∂g/∂u at the MAP,

(the Hessian by central differences of the compiled gradient, 2·ndim evaluations; coordinates
pinned on a prior bound are truncated there, see :func:`laplace_bound_sigma`). An angle is
kept when, at some wavelength, g > −``sigmas`` · σ_g; where no angle is, the sampler's density
has no bound at all (the main job: every angle 65–680 σ from its limit; the nearest one, kept
until now, was 85% of the density's cost). When the Hessian is not negative definite (a flat or
multimodal posterior) every angle is kept. A truncated posterior (parameters on a prior bound) is
narrower than its Laplace approximation, so σ_g errs on the safe side.

The approximation is then checked on the chain itself (:func:`bound_on_draws`): the optimizer's
bound (order ``order``, every angle of the final set, with its margin) at up to
:data:`DRAWS_CHECKED` of the kept draws; if any breaks it, the posterior is sampled again with
every angle (``FitResult.integrals["sampler_bound"]``: ``draws``, ``resampled``). Whatever the
sampler's boundary, the accurate T2/T3 on posterior draws remain the verdict
(``FitResult.draw_checks``).

The sampler's DHR term gets the same treatment (:func:`sampler_dhr_order`): the sphere's DHR
enters the likelihood through a fixed-order quadrature (``dhr_order`` 32: 4,096 nodes per
wavelength on the main job's V-groove facets), whose error at the MAP is 3e-9 there against a lab
σ of 4e-3. The sampler uses the lowest order of :data:`DHR_ORDERS` whose error at the MAP,
against the adaptive integral, is within ``sampler_dhr_tol`` DHR σ at every wavelength (order 8:
5e-8, 256 nodes), so a walker's log density moves by less than ~``sampler_dhr_tol`` nats.
"""

from __future__ import annotations

import numpy as np

from .blocks import BlockDensity

__all__ = ["SAMPLER_ANGLES", "DHR_ORDERS", "DRAWS_CHECKED", "RESAMPLE_MIN_BUDGET", "laplace_bound_sigma",
           "sampler_dhr_order", "sampler_density", "bound_on_draws", "sample_within_reach"]

#: ``likelihood.sampler_angles``: which bound angles the sampler evaluates
SAMPLER_ANGLES = ("active", "all")
#: the DHR term's candidate orders for the sampler, cheapest first (below ``dhr_order`` only)
DHR_ORDERS = (8, 12, 16, 24)
#: how many kept draws (evenly spaced over the kept chain) :func:`bound_on_draws` checks
DRAWS_CHECKED = 128
#: a second chain (every angle) gets what is left of ``max_seconds``, at least this fraction of it
RESAMPLE_MIN_BUDGET = 0.1


def laplace_bound_sigma(obj, u, rel_step=1e-5):
    """(g, σ_g) per bound row of ``obj`` at ``u`` (σ_g None when the interior Hessian of the log
    posterior is not negative definite there).

    Coordinates strictly inside their box get the Laplace covariance (−H_II)⁻¹. A coordinate on
    its box bound (a MAP pinned by its prior) is truncated there: its spread is 1/|∂ log p/∂u|
    when the gradient pushes into the bound, 1/sqrt(−H_ii) when it is curved, and the whole box
    width when neither (flat or rising away from the bound: no local information)."""
    u = np.asarray(u, dtype=np.float64)
    nb, d = obj.n_bound, u.size
    box = np.array([e.bounds_u() for e in obj.space.entries], dtype=np.float64)
    width = box[:, 1] - box[:, 0]
    tol = 1e-9 * np.maximum(np.abs(box), 1.0)
    at_lo, at_hi = u <= box[:, 0] + tol[:, 0], u >= box[:, 1] - tol[:, 1]
    pinned = at_lo | at_hi
    # central differences of the compiled gradient and constraint values (forward passes only: the
    # constraint Jacobian's own compilation cost ~100 s on the main job); one-sided into the box
    # for a coordinate on its bound (outside it the prior's gradient is not the one inside)
    g = obj.constraint_values(u)[:nb]
    grad = obj.logpost(u)[1]
    hess, jac = np.empty((d, d)), np.empty((nb, d))
    for i in range(d):
        h = rel_step * max(abs(u[i]), 1.0)
        e = np.zeros(d)
        e[i] = h
        up, down = (u + e, u) if at_lo[i] else (u, u - e) if at_hi[i] else (u + e, u - e)
        (g_up, c_up), (g_dn, c_dn) = ((grad, g) if v is u else   # the MAP's values: computed once
                                      (obj.logpost(v)[1], obj.constraint_values(v)[:nb]) for v in (up, down))
        span = up[i] - down[i]
        hess[i] = (g_up - g_dn) / span
        jac[:, i] = (c_up - c_dn) / span
    hess = 0.5 * (hess + hess.T)
    inside = ~pinned
    var = np.zeros(nb)
    if inside.any():
        try:
            chol = np.linalg.cholesky(-hess[np.ix_(inside, inside)])
        except np.linalg.LinAlgError:
            return g, None
        w = np.linalg.solve(chol, jac[:, inside].T)      # J Σ Jᵀ = ‖L⁻¹ Jᵀ‖² per row
        var += np.sum(w * w, axis=0)
    for i in np.flatnonzero(pinned):
        push = -grad[i] if at_lo[i] else grad[i]         # > 0: the posterior leans on the bound
        curv = -hess[i, i]
        scale = min(1.0 / push if push > 0 else np.inf, 1.0 / np.sqrt(curv) if curv > 0 else np.inf)
        scale = min(scale, width[i]) if np.isfinite(width[i]) else scale
        if not np.isfinite(scale):
            return g, None
        var += (jac[:, i] * scale) ** 2
    return g, np.sqrt(var)


def sampler_dhr_order(obj, u) -> tuple[int, dict | None]:
    """(the DHR order of the sampler's density, its record) at the MAP ``u`` of ``obj``: the
    lowest of :data:`DHR_ORDERS` whose error against the adaptive DHR (rtol 1e-9) is at most
    ``sampler_dhr_tol`` · σ_DHR at every wavelength; ``dhr_order`` when none is, when the tolerance
    is 0 or when the likelihood has no DHR term."""
    from ..hemisphere.dhr import first_row_fixed_jit as fixed
    from ..hemisphere.dhr import hemispherical_reflectance

    opt, d = obj.options, obj.data
    if opt.dhr == "none" or d.dhr is None or not opt.sampler_dhr_tol > 0:
        return opt.dhr_order, None
    p = obj.space.params_numpy(np.asarray(u, dtype=np.float64))
    exact = np.asarray(hemispherical_reflectance(obj.model, p, d.dhr_theta_i, rtol=1e-9).value)[..., 0]
    sigma = np.asarray(d.dhr_sigma, dtype=np.float64)
    record = {"tol_sigma": float(opt.sampler_dhr_tol), "order": opt.dhr_order, "errors_sigma": {}}
    for order in (o for o in DHR_ORDERS if o < opt.dhr_order):
        value = np.asarray(fixed(obj.model, p, d.dhr_theta_i, opt.dhr_rule, order))[..., 0]
        err = float(np.max(np.abs(value - exact) / sigma))
        record["errors_sigma"][order] = err
        if err <= opt.sampler_dhr_tol:
            record["order"] = order
            return order, record
    return opt.dhr_order, record


def sampler_density(obj, u, offset=None, mode="active", nwalkers=None, blocks=False):
    """(the sampler's density, its record) for the MAP ``u`` of ``obj``; ``offset`` is the
    sampler-order bound's error per bound row of ``obj`` (:meth:`Objective.calibrate_margin`),
    ``mode`` one of :data:`SAMPLER_ANGLES`; the reach is the option ``sampler_sigmas``. The DHR
    term is at :func:`sampler_dhr_order` (``record["dhr"]``); the density is evaluated in chunks
    that fit ``nwalkers``. Its ``walls()`` are ``obj``'s constraint rows and Jacobian at ``u``,
    for an independence proposal of a posterior piled against a constraint
    (:class:`~pbrdf_fit.fit.moves.Walls`).

    ``blocks`` and a problem that separates by wavelength
    (:func:`~pbrdf_fit.fit.separable.is_separable`): a
    :class:`~pbrdf_fit.fit.blocks.BlockDensity` of the one-wavelength problems' densities at the
    angles and DHR order this rule picks for the whole problem: the density is the joint one's, factor by factor, and :func:`bound_on_draws`
    checks it as it checks the joint one."""
    from .separable import is_separable

    if blocks and is_separable(obj):
        return _block_density(obj, u, offset, mode, nwalkers)
    sub, offset, record = _reached_angles(obj, u, offset, mode)
    order, record["dhr"] = sampler_dhr_order(obj, u)
    if order != sub.options.dhr_order:
        sub = sub.with_dhr_order(order)
    linearize = _linearized(obj, u) if sub.n_constraints else None
    # the Laplace start's curvature from obj, as the walls: its kernels are the MAP's, loaded
    return sub.sampler_density(offset, nwalkers, linearize, obj.smooth_logprob_points), record


def _linearized(obj, u):
    """A function of no argument giving ``obj``'s constraints linearized at ``u``: (u, g, ∇g), a
    sampler density's ``walls()`` (computed on demand)."""
    u = np.asarray(u, dtype=np.float64)
    return lambda: (u, *obj.constraints(u))


def _block_density(obj, u, offset, mode, nwalkers):
    """The :class:`~pbrdf_fit.fit.blocks.BlockDensity` of ``obj``'s one-wavelength problems, each
    with the bound at the angles the joint rule keeps (those within reach at some wavelength), its
    DHR order and its walls."""
    from .separable import joint_index, wavelength_objective

    u = np.asarray(u, dtype=np.float64)
    nl = len(obj.data.wavelengths)
    sub, offset, record = _reached_angles(obj, u, offset, mode)
    bound = bool(sub.options.bound and sub.n_bound)
    if offset is not None:
        offset = np.asarray(offset, dtype=np.float64).reshape(nl, -1)
    order, record["dhr"] = sampler_dhr_order(obj, u)     # the joint rule: every wavelength's
    index, parts = [], []
    for j in range(nl):
        full, idx = wavelength_objective(obj, j), joint_index(obj, j)
        part = full if sub is obj else (full.with_theta_grid(record["theta_deg"], bucket=1)
                                        if bound else full.without_bound())
        if order != part.options.dhr_order:
            part = part.with_dhr_order(order)
        index.append(idx)
        parts.append(part.sampler_density(None if offset is None or not bound else offset[j],
                                          nwalkers,
                                          _linearized(full, u[idx]) if part.n_constraints else None))
    record["blocks"] = nl
    return BlockDensity(obj.space, index, parts), record


def _reached_angles(obj, u, offset, mode):
    """(objective with the bound at the angles the sampler keeps, their offsets, record)."""
    grid = np.asarray(obj.options.theta_grid_deg, dtype=np.float64)
    record = {"mode": mode, "theta_deg": grid.tolist(), "dropped_deg": []}
    if mode == "all" or not obj.options.bound or not obj.n_bound:
        return obj, offset, record
    sigmas = float(obj.options.sampler_sigmas)
    nl, m = len(obj.data.wavelengths), obj.bound_slots["theta"].size
    g, sigma = laplace_bound_sigma(obj, u)
    if sigma is None:
        record.update(mode="all", reason="the log posterior's Hessian at the MAP is not negative "
                      "definite (or a pinned coordinate has no scale): every angle is kept")
        return obj, offset, record
    g, sigma = g.reshape(nl, m)[:, :grid.size], sigma.reshape(nl, m)[:, :grid.size]
    distance = -g / np.maximum(sigma, 1e-300)            # σ units to the limit (≤ 0: on it)
    keep = np.any(distance < sigmas, axis=0)
    kept = grid[keep]
    record.update(theta_deg=kept.tolist(), dropped_deg=grid[~keep].tolist(), sigmas=sigmas,
                  min_distance_sigmas_dropped=(float(np.min(distance[:, ~keep]))
                                               if np.any(~keep) else None))
    if keep.all():
        return obj, offset, record
    if not keep.any():
        return obj.without_bound(), np.zeros(0), record
    if offset is not None:
        offset = np.asarray(offset, float).reshape(nl, m)[:, :grid.size][:, keep].ravel()
    return obj.with_theta_grid(kept, bucket=1), offset, record


def bound_on_draws(obj, draws, n_max=DRAWS_CHECKED, left_out_deg=None) -> dict:
    """The optimizer's bound rows of ``obj`` (every angle, order ``order``, with the margin:
    ``g ≤ 0`` holds at the MAP) at up to ``n_max`` of ``draws`` (…, ndim), evenly spaced: how a
    sampler that left angles out can be checked on what it drew. Returns ``draws_checked``,
    ``max_g`` (the largest g), ``violations`` (draws with some g > 0) and where the worst one is.

    With ``left_out_deg`` (the angles the sampler did not evaluate), ``violations`` counts only
    those angles: a draw over the optimizer's bound at an angle the sampler did evaluate is the
    sampler-order bound's calibration residual away from the MAP (1.3e-7, inside the 1e-3
    margin, at 68° on NIST PTFE's four lines), which sampling again with every angle cannot
    change; ``max_g_evaluated`` records it."""
    flat = np.asarray(draws, dtype=np.float64).reshape(-1, obj.space.ndim)
    pick = flat[np.unique(np.linspace(0, len(flat) - 1, min(n_max, len(flat))).astype(int))]
    g = np.array([obj.constraint_values(u)[:obj.n_bound] for u in pick]).reshape(len(pick), -1)
    m = obj.bound_slots["theta"].size
    theta = np.round(np.degrees(np.asarray(obj.bound_slots["theta"])), 9)
    cols = np.ones(g.shape[1], bool) if left_out_deg is None else \
        np.isin(theta[np.arange(g.shape[1]) % m], np.round(np.asarray(left_out_deg, float), 9))
    worst = np.max(g[:, cols], axis=1) if g.size and cols.any() else np.full(len(pick), -np.inf)
    out = {"draws_checked": int(len(pick)),
           "max_g": float(np.max(g)) if g.size else None,
           "violations": int(np.count_nonzero(worst > 0.0))}
    if left_out_deg is not None and g.size:
        out["max_g_evaluated"] = float(np.max(g[:, ~cols])) if (~cols).any() else None
    if g.size:                                  # where the worst draw is: (λ, θ slot) of the row
        sub = np.where(cols[None, :], g, -np.inf) if cols.any() else g
        row = int(np.unravel_index(np.argmax(sub), g.shape)[1])
        out.update(worst_wavelength_um=float(obj.data.wavelengths[row // m]),
                   worst_theta_deg=float(theta[row % m]))
    return out


def sample_within_reach(obj, u, density, record, offset, **sample_kw):
    """(the posterior sample, its ``record``) of ``density`` (from :func:`sampler_density` for
    the MAP ``u`` of ``obj``), checked on the chain when angles were left out
    (:func:`bound_on_draws`, ``record["draws"]``): if a kept draw breaks the bound, the posterior
    is sampled again with every angle (``record["resampled"]``: why, the first record and its
    sampling seconds); ``sample_kw`` go to :func:`~pbrdf_fit.fit.sample.sample_posterior`. Both
    chains share one ``max_seconds``: the second gets what the first left, at least
    :data:`RESAMPLE_MIN_BUDGET` of it (so a run takes at most 1.1 × ``max_seconds`` sampling)."""
    from .diagnostics import kept_draws
    from .sample import default_nwalkers, sample_posterior

    smp = sample_posterior(density, u, **sample_kw)
    if not record["dropped_deg"]:
        return smp, record
    record["draws"] = draws = bound_on_draws(obj, kept_draws(smp)[0],
                                             left_out_deg=record["dropped_deg"])
    if not draws["violations"]:
        return smp, record
    nwalkers = sample_kw.get("nwalkers") or default_nwalkers(
        getattr(density, "block_ndim", obj.space.ndim))
    density, new = sampler_density(obj, u, offset, "all", nwalkers,
                                   blocks=isinstance(density, BlockDensity))
    kw = {**sample_kw, "resume": False}
    if sample_kw.get("max_seconds") is not None:   # one budget for both chains (at least 10% left)
        budget = float(sample_kw["max_seconds"])
        kw["max_seconds"] = max(budget - smp.seconds, RESAMPLE_MIN_BUDGET * budget)
    where = (f" (worst at θ = {draws['worst_theta_deg']:.4g}°, "
             f"λ = {draws['worst_wavelength_um']:.4g} µm)" if "worst_theta_deg" in draws else "")
    new["resampled"] = {"reason": f"{draws['violations']} of {draws['draws_checked']} checked "
                                  f"draws broke the bound at an angle the sampler had left out{where}",
                        "first": record, "first_seconds": smp.seconds,
                        "max_seconds": kw.get("max_seconds")}
    return sample_posterior(density, u, **kw), new
