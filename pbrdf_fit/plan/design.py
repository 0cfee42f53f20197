"""Which measurement next: linearized Bayesian design on the quantities a simulator uses.

Method (documented in the README, tested in ``tests/test_plan.py``)
    The posterior over the fit coordinates ``u`` is summarized by its covariance Σ (from the
    draws, or from a Laplace approximation at the MAP when the run has no posterior). The
    *targets* are what a scene simulator uses, at every fit wavelength and on a θ grid to 89.9°:
    DHR(θ) = r₀, the polarized bound r₀ + |r⃗|(θ), the emission DoLP(θ) = √(r₁² + r₂²)/(1 − r₀), and
    the T2/T3 decision quantities (the largest bound over θ, and the largest r₀ + √(r₁² + r₂²),
    which exceeds 1 exactly where e0 ≤ 0 or DoLP > 1). A candidate
    measurement (θi, θr, φ) at a laser line predicts y = (log F00, normalized elements), with noise
    R (the instrument's, else the run's own data uncertainties). Linearizing targets t and data y
    about posterior draws (JAX Jacobians G = ∂t/∂u, H = ∂y/∂u), one measurement updates

        Σ' = Σ − Σ Hᵀ (H Σ Hᵀ + R)⁻¹ H Σ        (the Gaussian conditional, exact for a linear model)

    and the planner scores it by the weighted relative variance it removes,
    Σ_t w_t [Var(t) − Var'(t)] / Var(t). Every target has weight 1, except the decision quantities,
    weighted 1 + 4 p(1 − p)·n_targets/n_decisions where p is the posterior probability that the
    test fails (so an undecided verdict counts as much as all other targets together). Scores are
    averaged over a few linearization draws (the model is not linear). Selection is greedy: after
    each pick Σ is updated, so a point that repeats what an earlier pick already measured scores
    low and a batch of N is not N copies of one point (an exact repeat is never proposed).

The gain reported per row is that pick's share of the initial weighted target variance (0–1);
``informs`` names the target group whose variance it reduces most (relative to that group's).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import ConfigError, FitError
from ..hemisphere.dhr import first_row_fixed

__all__ = ["TARGET_THETA_DEG", "GROUPS", "Plan", "default_noise", "target_function", "prediction_function",
           "greedy_design", "plan_measurements", "interpolation_matrix"]

#: θ grid of the targets (deg): denser towards grazing, where fits are least constrained
TARGET_THETA_DEG = (0.0, 20.0, 40.0, 50.0, 60.0, 65.0, 70.0, 75.0, 80.0, 82.5, 85.0, 87.5, 89.9)
#: target groups, in the order of the target vector at each wavelength
GROUPS = ("dhr", "bound", "emission_dolp", "verdict")
_E0_FLOOR = 0.05     # emission DoLP targets divide by max(e0, this): bounded where e0 → 0
METHOD = ("linearized Bayesian design: posterior covariance updated by the Gaussian conditional of "
          "each candidate's predicted log F00 and normalized elements (JAX Jacobians at "
          "linearization draws); greedy batch by weighted relative variance reduction of DHR(θ), "
          "r0+|r|(θ), emission DoLP(θ) and the T2/T3 decision quantities")
_CHUNK = 1024


def interpolation_matrix(fit_wavelengths, lines) -> np.ndarray:
    """(n_lines, nλ) weights that interpolate per-wavelength parameters linearly in λ between the
    neighbouring fit wavelengths (a line must lie inside their range)."""
    wl = np.asarray(fit_wavelengths, float)
    W = np.zeros((len(lines), wl.size))
    for i, lam in enumerate(lines):
        j = int(np.clip(np.searchsorted(wl, lam), 1, max(wl.size - 1, 1)))
        if wl.size == 1:
            W[i, 0] = 1.0
            continue
        a = (lam - wl[j - 1]) / (wl[j] - wl[j - 1])
        W[i, j - 1], W[i, j] = 1.0 - a, a
    return W


def target_function(model, space, theta_deg=TARGET_THETA_DEG, rule="half_vector", order=16):
    """u → (nλ, 3·nθ + 2) targets: DHR(θ), bound(θ), emission DoLP(θ) on ``theta_deg``, then
    the T2/T3 decision quantities, each failing above 1: the largest bound over θ and the largest
    r0 + √(r1² + r2²) over θ."""
    theta = jnp.deg2rad(jnp.asarray(theta_deg, dtype=jnp.float64))

    def fn(u):
        p = space.params(u)
        r = first_row_fixed(model, {k: v[:, None] for k, v in p.items()}, theta[None, :], rule, order)
        r0 = r[..., 0]
        bound = r0 + jnp.sqrt(jnp.sum(r[..., 1:] ** 2, -1) + 1e-30)
        lin = jnp.sqrt(r[..., 1] ** 2 + r[..., 2] ** 2 + 1e-30)
        d = lin / jnp.maximum(1.0 - r0, _E0_FLOOR)
        # T3 fails where e0 ≤ 0 or DoLP > 1, i.e. where r0 + |r_lin| > 1: a smooth quantity
        # (DoLP itself is undefined at e0 ≤ 0 and explodes near it)
        return jnp.concatenate([r0, bound, d, jnp.max(bound, -1, keepdims=True),
                                jnp.max(r0 + lin, -1, keepdims=True)], -1)
    return fn


def target_labels(wavelengths, theta_deg=TARGET_THETA_DEG) -> list[dict]:
    rows = []
    for lam in wavelengths:
        for g in GROUPS[:3]:
            rows += [{"group": g, "wavelength_um": float(lam), "theta_deg": float(t), "test": None}
                     for t in theta_deg]
        rows += [{"group": "verdict", "wavelength_um": float(lam), "theta_deg": None, "test": "T2"},
                 {"group": "verdict", "wavelength_um": float(lam), "theta_deg": None, "test": "T3"}]
    return rows


def prediction_function(model, space, W, line_index, theta_i, theta_r, phi, elements):
    """u → (C, 1 + ne) predicted data at candidate rows: log F00 and the normalized elements
    ``elements`` ((i, j) pairs), with parameters at each row's laser line (``W`` of
    :func:`interpolation_matrix`, ``line_index`` (C,))."""
    Wj = jnp.asarray(W)[jnp.asarray(line_index)]                     # (C, nλ)
    ti, tr, ph = (jnp.asarray(a) for a in (theta_i, theta_r, phi))

    def fn(u):
        p = {k: Wj @ v for k, v in space.params(u).items()}
        comps = model.components(p, ti, tr, ph)
        f = jnp.broadcast_to(comps[(0, 0)], ti.shape)
        cols = [jnp.log(jnp.maximum(f, 1e-200))]
        cols += [jnp.broadcast_to(comps.get(e, jnp.zeros_like(f)), ti.shape) / jnp.maximum(f, 1e-200)
                 for e in elements]
        return jnp.stack(cols, -1)
    return fn


def default_noise(data, lines, instrument) -> list[dict]:
    """Per laser line: the instrument's noise, else the median relative F00 uncertainty and the
    median element uncertainty of the run's data at the nearest fit wavelength."""
    out = []
    for lam in lines:
        j = int(np.argmin(np.abs(np.asarray(data.wavelengths) - lam)))
        rows = data.rows_at(j)
        rel = float(np.median(data.f00_sigma[rows] / data.f00[rows]))
        mask = data.m_mask[rows]
        el = float(np.median(data.m_sigma[rows][mask])) if mask.any() else 0.01
        out.append({"f00_relative": instrument.noise.get("f00_relative", rel),
                    "elements": instrument.noise.get("elements", el),
                    "from": {k: "instrument" if k in instrument.noise
                             else f"run data at {data.wavelengths[j]:g} µm"
                             for k in ("f00_relative", "elements")}})
    return out


@dataclass
class Plan:
    """The ranked batch and what it is predicted to do (:func:`plan_measurements`)."""

    rows: list                      # one dict per pick, in order
    targets: list                   # per target: label, weight, sd now, predicted sd after
    first_scores: dict              # per laser line: geometry and first-step score of every candidate
    method: str
    posterior_source: str           # "posterior draws" or "Laplace approximation at the MAP"
    p_fail: dict                    # per wavelength: P(T2 fails), P(T3 fails) over the draws
    n_candidates: int
    seconds: float
    extra: dict = field(default_factory=dict)


def greedy_design(Sigma, G, H, noise_sd, weights, n, forbid=None):
    """Greedy batch of ``n`` candidate indices by linearized variance reduction.

    Sigma (P, P) the current covariance; G (K, T, P) target Jacobians and H (K, C, q, P) candidate
    Jacobians at K linearization points; noise_sd (C, q); weights (T,) already divided by the
    initial target variance. Returns (picks, gains (n,), per-pick covariances' target variances
    (n + 1, K, T), first-step scores (C,)). Pure numpy; scores are exact for a linear model."""
    K, C, q, P = H.shape
    Sig = np.broadcast_to(Sigma, (K, P, P)).copy()
    R = noise_sd ** 2
    picks, gains, tvar = [], [], [np.einsum("ktp,kpr,ktr->kt", G, Sig, G)]
    first = None
    banned = np.zeros(C, bool) if forbid is None else np.asarray(forbid, bool).copy()
    for _ in range(n):
        M = np.einsum("kpt,t,ktr->kpr", np.einsum("kpr,ktr->kpt", Sig, G), weights,
                      np.einsum("ktp,kpr->ktr", G, Sig))      # Σ Gᵀ D G Σ
        score = np.zeros(C)
        for a in range(0, C, _CHUNK):
            h = H[:, a:a + _CHUNK]
            hs = np.einsum("kcqp,kpr->kcqr", h, Sig)
            S = np.einsum("kcqr,kcsr->kcqs", hs, h) + np.eye(q) * R[a:a + _CHUNK][None, :, None, :]
            B = np.einsum("kcqp,kpr,kcsr->kcqs", h, M, h)
            score[a:a + _CHUNK] = np.trace(np.linalg.solve(S, B), axis1=-2, axis2=-1).mean(0)
        if first is None:
            first = score.copy()
        score[banned] = -np.inf
        c = int(np.argmax(score))
        if not np.isfinite(score[c]):
            break
        picks.append(c)
        gains.append(float(score[c]))
        banned[c] = True
        h = H[:, c]                                                    # (K, q, P)
        hs = np.einsum("kqp,kpr->kqr", h, Sig)
        S = np.einsum("kqr,ksr->kqs", hs, h) + np.diag(R[c])[None]
        Sig = Sig - np.einsum("kqp,kqs,ksr->kpr", hs, np.linalg.inv(S), hs)
        Sig = 0.5 * (Sig + np.swapaxes(Sig, 1, 2))
        tvar.append(np.einsum("ktp,kpr,ktr->kt", G, Sig, G))
    return picks, np.asarray(gains), np.asarray(tvar), first


def _decision_weights(values, labels):
    """Weights per target: 1, and for the decision quantities 1 + 4p(1−p)·n/n_dec, p = P(fail)."""
    w = np.ones(len(labels))
    dec = [i for i, lab in enumerate(labels) if lab["group"] == "verdict"]
    p = np.mean(values[:, dec] > 1.0, axis=0) if dec else np.zeros(0)
    if dec:
        w[dec] = 1.0 + 4.0 * p * (1.0 - p) * (len(labels) - len(dec)) / len(dec)
    return w, p


def plan_measurements(objective, draws_u, instrument, n=10, *, lines=None, noise=None, seed=0,
                      n_linearize=4, n_target_draws=64, theta_deg=TARGET_THETA_DEG,
                      groups=GROUPS, posterior_source="posterior draws", progress=None) -> Plan:
    """Rank the instrument's reachable measurements for a fitted objective.

    Parameters
    ----------
    objective : Objective
        The run's objective (model, parameter space, data; :func:`pbrdf_fit.fit.prepare`).
    draws_u : array (S, ndim)
        Posterior draws in coordinates (or draws of a Laplace approximation).
    instrument : Instrument
    n : int
        Batch size.
    lines : sequence of float
        Laser lines (µm) inside the fit wavelengths' range (default: the instrument's, else the
        fit wavelengths).
    noise : list of dict
        Per line ``{"f00_relative": σ, "elements": σ}`` (default :func:`default_noise`: the
        instrument's, else the run's data uncertainties).
    theta_deg, groups
        The targets: angles (deg) and which of :data:`GROUPS` count (default all; e.g.
        ``groups=("dhr",), theta_deg=(80, 85)`` plans for grazing DHR alone). The others are
        still reported, with weight 0.
    """
    unknown = sorted(set(groups) - set(GROUPS))
    if unknown or not groups:
        raise ConfigError(f"planner targets {list(groups)!r}: allowed a non-empty subset of {list(GROUPS)}")
    if not theta_deg or not all(0.0 <= float(t) <= 89.9 for t in theta_deg):
        raise ConfigError(f"planner target angles {list(theta_deg)!r}: allowed degrees in [0, 89.9]")
    from .instrument import candidate_geometries

    t0 = time.perf_counter()
    space, model, data = objective.space, objective.model, objective.data
    U = np.asarray(draws_u, float)
    if U.ndim != 2 or U.shape[1] != space.ndim or U.shape[0] < 2:
        raise FitError(f"the planner needs at least 2 draws of the {space.ndim} coordinates; got "
                       f"an array of shape {U.shape}")
    rng = np.random.default_rng(seed)
    lines = list(lines if lines is not None else (instrument.laser_lines_um or data.wavelengths))
    W = interpolation_matrix(data.wavelengths, lines)
    geo = candidate_geometries(instrument)
    nc = geo["theta_i"].size
    line_index = np.repeat(np.arange(len(lines)), nc)
    ti, tr, ph = (np.tile(geo[k], len(lines)) for k in ("theta_i", "theta_r", "phi"))
    elements = data.element_index()
    noise = default_noise(data, lines, instrument) if noise is None else noise
    sd = np.array([[noise[j]["f00_relative"]] + [noise[j]["elements"]] * len(elements)
                   for j in line_index]) if len(lines) else np.zeros((0, 1))

    Sigma = np.cov(U, rowvar=False).reshape(space.ndim, space.ndim)
    Sigma = 0.5 * (Sigma + Sigma.T) + 1e-12 * np.diag(np.maximum(np.diag(Sigma), 1e-300))
    tfn = jax.jit(target_function(model, space, theta_deg, objective.options.rule,
                                  max(objective.options.order, 16)))
    labels = target_labels(data.wavelengths, theta_deg)
    pick_t = rng.choice(len(U), size=min(n_target_draws, len(U)), replace=False)
    values = np.stack([np.asarray(tfn(jnp.asarray(u))).ravel() for u in U[pick_t]])
    lin = U[rng.choice(len(U), size=min(n_linearize, len(U)), replace=False)]
    jt = jax.jit(jax.jacfwd(lambda u: tfn(u).ravel()))
    yfn = prediction_function(model, space, W, line_index, ti, tr, ph, elements)
    jy = jax.jit(jax.jacfwd(yfn))
    G, H = [], []
    for k, u in enumerate(lin):
        G.append(np.asarray(jt(jnp.asarray(u))))
        H.append(np.asarray(jy(jnp.asarray(u))))
        if progress is not None:
            progress(k + 1, len(lin))
    G, H = np.stack(G), np.stack(H)
    if not (np.all(np.isfinite(G)) and np.all(np.isfinite(H))):
        raise FitError("the planner's Jacobians are not finite at a posterior draw; the model "
                       "cannot be linearized there")
    w, p = _decision_weights(values, labels)
    w = w * np.array([lab["group"] in groups for lab in labels])
    var0 = np.einsum("ktp,pr,ktr->t", G, Sigma, G) / len(lin)
    # a target the posterior does not vary (DoLP at normal incidence) carries no weight; the test
    # is per target, relative to its own size (targets differ by orders of magnitude)
    seen = var0 > 1e-14 * (1.0 + values.mean(0) ** 2)
    live = seen & (w > 0)
    D = np.where(live, w / np.where(live, var0, 1.0), 0.0)
    total = float(np.sum(w[live]))
    if total == 0.0:
        raise FitError(f"no planner target ({', '.join(groups)} at {list(theta_deg)}°) varies over "
                       "the posterior: there is nothing a measurement could make more certain")
    picks, gains, tvar, first = greedy_design(Sigma, G, H, sd, D, n)
    rows = []
    group_of = np.array([lab["group"] for lab in labels])
    for r, c in enumerate(picks):
        before, after = tvar[r].mean(0), tvar[r + 1].mean(0)
        share = {}
        for g in GROUPS:
            m = (group_of == g) & seen
            share[g] = float(np.sum((before - after)[m] / var0[m]) / max(np.count_nonzero(m), 1))
        counted = {g: v for g, v in share.items() if g in groups}
        rows.append({"rank": r + 1, "theta_i_deg": float(np.rad2deg(ti[c])),
                     "theta_r_deg": float(np.rad2deg(tr[c])), "phi_deg": float(np.rad2deg(ph[c])),
                     "wavelength_um": float(lines[line_index[c]]), "gain": gains[r] / total,
                     "cumulative_gain": float(np.sum(gains[:r + 1]) / total),
                     "informs": max(counted, key=counted.get),
                     **{f"gain_{g}": v for g, v in share.items()}})
    ratio = np.sqrt(np.clip(tvar[-1].mean(0) / np.where(seen, var0, 1.0), 0.0, 1.0))
    sd_now = values.std(axis=0)
    targets = [{**lab, "weight": float(w[i]), "mean": float(values[:, i].mean()),
                "sd": float(sd_now[i]), "sd_after": float(sd_now[i] * (ratio[i] if seen[i] else 1.0)),
                "linear_sd": float(np.sqrt(var0[i]))} for i, lab in enumerate(labels)]
    pf = {}
    for i, lab in enumerate(labels):
        if lab["group"] == "verdict":
            pf.setdefault(f"{lab['wavelength_um']:g}", {})[lab["test"]] = float(np.mean(values[:, i] > 1.0))
    first_scores = {f"{lam:g}": {"theta_i_deg": np.rad2deg(geo["theta_i"]).tolist(),
                                 "theta_r_deg": np.rad2deg(geo["theta_r"]).tolist(),
                                 "phi_deg": np.rad2deg(geo["phi"]).tolist(),
                                 "gain": (first[j * nc:(j + 1) * nc] / total).tolist()}
                    for j, lam in enumerate(lines)}
    return Plan(rows=rows, targets=targets, first_scores=first_scores, method=METHOD,
                posterior_source=posterior_source, p_fail=pf, n_candidates=int(ti.size),
                seconds=time.perf_counter() - t0,
                extra={"lines_um": [float(x) for x in lines], "noise": noise,
                       "n_draws": int(len(U)), "n_linearize": int(len(lin)),
                       "n_target_draws": int(len(pick_t)), "theta_deg": [float(t) for t in theta_deg],
                       "groups": list(groups)})
