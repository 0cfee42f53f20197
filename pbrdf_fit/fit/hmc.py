"""Hamiltonian Monte Carlo as an emcee move: each walker is an independent HMC chain.

The walkers live in the sampler's coordinates u, inside the prior box (``bounds_u``). The move
whitens them by an affine map u = μ + L·x, LLᵀ the covariance of a pilot (a dense mass matrix),
and runs leapfrog steps in x with unit mass. A drift that meets a face of the box is reflected
off it (the momentum's component along the face normal flips; Neal 2011, "MCMC using
Hamiltonian dynamics" §5.1; Afshar & Domke 2015): the faces are planes in x too, so the crossing
times are exact, and the map stays volume-preserving and reversible. A posterior piled against a
bound (an extinction coefficient at k = 0, with a finite density there) is then explored as if it
were mirrored, where a box-blind proposal keeps landing outside.

The trajectory's force is the gradient of the *smooth* sampler density (prior with its Jacobian
plus likelihood, :meth:`Objective.batch_smooth_logprob`: the physical constraints are an
indicator, with no gradient); the acceptance test uses the exact sampler density at both ends,
constraints included. Any position-only force gives a volume-preserving, reversible leapfrog map,
so the move leaves the sampler density invariant; a trajectory that ends outside a constraint, or
meets a non-finite value or gradient on the way, is rejected. The number of leapfrog steps is drawn
per step (uniform on [L/2, 3L/2]) so that no trajectory length resonates with the posterior.

The step size is chosen deterministically from the pilot (:func:`tune_step`: bisection on log ε
for a mean acceptance probability over trajectories from the pilot's last walkers, with momenta
from a fixed seed), so a resumed chain rebuilds the same move.
"""

from __future__ import annotations

import math

import emcee
import numpy as np
from scipy.linalg import solve_triangular

__all__ = ["HMCMove", "Whitened", "floored_cholesky", "tune_step", "whitening"]


def floored_cholesky(cov, scale=1.0):
    """Cholesky factor of ``scale²·(cov + f·I)``: a sample covariance from a collapsed pilot
    (walkers on a bound) is singular, and a floor f of 1e-10 of its largest variance (1e-300
    absolute) keeps the factor finite."""
    cov = np.atleast_2d(np.asarray(cov, dtype=np.float64))
    f = max(1e-10 * float(np.max(np.diag(cov), initial=0.0)), 1e-300)
    return np.linalg.cholesky(scale**2 * (cov + f * np.eye(len(cov))))


def whitening(samples):
    """(μ, L) of pilot samples (…, d): their mean and the (floored) Cholesky factor of their
    covariance."""
    flat = np.asarray(samples, np.float64).reshape(-1, np.shape(samples)[-1])
    return flat.mean(0), floored_cholesky(np.cov(flat, rowvar=False))


class Whitened:
    """The smooth density in whitened coordinates x (u = μ + L·x) and the box as faces there.

    ``value_and_grad(U) -> (val (n,), grad (n, d))`` is the batched smooth density in u. Face i of
    the box, u_i ≥ lo_i (or u_i ≤ hi_i), is the half-space a·x ≥ b with a = ±L[i] — a plane, so
    a straight leapfrog drift meets it at a time found in closed form.
    """

    def __init__(self, value_and_grad, mu, chol, bounds):
        self.vg, self.mu, self.chol = value_and_grad, np.asarray(mu, float), np.asarray(chol, float)
        lo, hi = (np.asarray(b, np.float64) for b in bounds)
        a, b = [], []
        for i in range(self.mu.size):
            if np.isfinite(lo[i]):
                a.append(self.chol[i])
                b.append(lo[i] - self.mu[i])
            if np.isfinite(hi[i]):
                a.append(-self.chol[i])
                b.append(self.mu[i] - hi[i])
        self.face_a = np.array(a).reshape(-1, self.mu.size)
        self.face_b = np.array(b)
        norm = np.linalg.norm(self.face_a, axis=1, keepdims=True)
        self.face_unit = self.face_a / np.maximum(norm, 1e-300)

    def x_of_u(self, U):
        return solve_triangular(self.chol, (np.asarray(U, np.float64) - self.mu).T, lower=True,
                                check_finite=False).T     # as IndependenceT.log_q

    def u_of_x(self, X):
        return self.mu + X @ self.chol.T

    def __call__(self, X):
        """(log π, ∇ₓ log π, u, ok) at X (n, d); ok False where a value or gradient is not finite
        (the value then −inf and the gradient 0)."""
        u = self.u_of_x(X)
        lp, gx, ok = self.at_u(u)
        return lp, gx, u, ok

    def at_u(self, U):
        """(log π, ∇ₓ log π, ok) at the points U (n, d) of the box coordinates themselves."""
        val, grad = self.vg(U)
        with np.errstate(over="ignore", invalid="ignore"):   # a non-finite gradient: ok False
            gx = grad @ self.chol
        ok = np.isfinite(val) & np.all(np.isfinite(gx), axis=1)
        return np.where(ok, val, -np.inf), np.where(ok[:, None], gx, 0.0), ok

    def drift(self, X, P, eps, max_bounces=100):
        """Move X along P for time ``eps``, reflecting P off each box face it meets (elastic: the
        component along the face normal flips). Returns (X, P, ok); ok False for a walker still
        bouncing after ``max_bounces`` (rejected)."""
        X, P = X.copy(), P.copy()
        left = np.full(len(X), float(eps))
        hit = np.zeros(len(X), bool)
        for _ in range(max_bounces if len(self.face_b) else 0):
            s = X @ self.face_a.T - self.face_b            # ≥ 0 inside, (n, faces)
            v = P @ self.face_a.T
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(v < 0, -np.maximum(s, 0.0) / v, np.inf)
            j = np.argmin(t, axis=1)
            tj = t[np.arange(len(X)), j]
            hit = tj < left
            if not hit.any():
                break
            step = np.where(hit, tj, left)
            X += step[:, None] * P
            left -= step
            nrm = self.face_unit[j]
            # after the flip P points inward through face j, so it is not met again at t = 0
            P = np.where(hit[:, None], P - 2.0 * np.sum(P * nrm, 1, keepdims=True) * nrm, P)
        # a walker that hit a face on the last allowed bounce still has time left: not settled
        return X + left[:, None] * P, P, ~hit


@np.errstate(over="ignore", invalid="ignore")     # a diverging trajectory ends with ok False
def _leapfrog(target, X, P, g, eps, n_steps):
    """``n_steps`` leapfrog steps of size ``eps`` from (X, P) with gradient g at X, reflecting off
    the box; returns the end (X, P, log π, grad, u, ok) — ok False once a value or gradient was
    not finite or a drift did not settle."""
    ok_all = np.ones(len(X), bool)
    P = P + 0.5 * eps * g
    for i in range(n_steps):
        X, P, settled = target.drift(X, P, eps)
        lp, g, u, ok = target(X)
        ok_all &= ok & settled
        P = P + (eps if i < n_steps - 1 else 0.5 * eps) * g
    return X, P, lp, g, u, ok_all


class HMCMove(emcee.moves.Move):
    """HMC for every walker at once (see the module docstring).

    Parameters
    ----------
    target : Whitened
        Smooth density, whitening and box.
    step : float
        Leapfrog step in whitened units (:func:`tune_step`).
    n_leapfrog : int
        Mean number of leapfrog steps per move (drawn uniformly on [L/2, 3L/2] at each step).
    """

    def __init__(self, target, step, n_leapfrog):
        self.target = target
        self.step, self.n_leapfrog = float(step), int(n_leapfrog)
        # (u, ∇ₓ log π at u) after the last move: the next trajectory starts there. The start's
        # x is always recomputed from u and its gradient taken at u itself (not at the end of the
        # trajectory that led there, which differs in the last bits), so a chain resumed from its
        # saved u continues exactly as the uninterrupted one
        self._cache = None
        #: per step of this move: start energy, leapfrog steps, step size and divergences
        #: (:meth:`stats`; the sampler puts them in ``sample_stats``)
        self.record = []

    def stats(self) -> dict:
        """The recorded steps as arrays (steps, walkers): ``energy`` (the Hamiltonian −log π +
        ½|p|² at each trajectory's start, fresh momentum: what E-BFMI is computed from),
        ``n_steps``, ``step_size`` and ``diverging`` (trajectories rejected for a non-finite value
        or gradient, or ending outside a constraint)."""
        if not self.record:
            return {}
        return {k: np.stack([r[k] for r in self.record]) for k in self.record[0]}

    def _start(self, U):
        X = self.target.x_of_u(U)
        c = self._cache
        if c is not None and c[0].shape == U.shape and np.array_equal(c[0], U):
            return X, c[1]
        return X, self.target.at_u(U)[1]

    def propose(self, model, state):
        n, d = state.coords.shape
        X, g = self._start(state.coords)
        lo = max(1, int(math.ceil(0.5 * self.n_leapfrog)))
        hi = max(lo, int(math.floor(1.5 * self.n_leapfrog)))
        n_steps = int(model.random.randint(lo, hi + 1))
        P = model.random.randn(n, d)
        X1, P1, _, g1, u1, ok = _leapfrog(self.target, X, P, g, self.step, n_steps)
        # the acceptance test uses the exact sampler density (constraints included) at both ends
        new_lp, new_blobs = model.compute_log_prob_fn(u1)
        new_lp = np.where(ok, new_lp, -np.inf)
        with np.errstate(over="ignore", invalid="ignore"):     # a diverged trajectory: rejected
            log_ratio = (new_lp - 0.5 * np.sum(P1 * P1, 1)) - (state.log_prob - 0.5 * np.sum(P * P, 1))
        accepted = np.log(model.random.rand(n)) < np.where(np.isnan(log_ratio), -np.inf, log_ratio)
        self.record.append({"energy": -state.log_prob + 0.5 * np.sum(P * P, 1),
                            "n_steps": np.full(n, float(n_steps)), "step_size": np.full(n, self.step),
                            "diverging": ~(ok & np.isfinite(new_lp))})
        state = self.update(state, emcee.State(u1, log_prob=new_lp, blobs=new_blobs), accepted)
        keep = accepted[:, None]  # g1 was taken at u1 = u(X1): the accepted walkers' new u
        self._cache = (state.coords.copy(), np.where(keep, g1, g))
        return state, accepted


def tune_step(target, starts, *, accept=0.75, n_leapfrog=4, seed=12345, lo=1e-3, hi=2.0,
              iterations=10):
    """The leapfrog step (whitened units) whose mean acceptance probability min(1, e^{−ΔH}) over
    ``n_leapfrog``-step trajectories from ``starts`` (u, (n, d)) is ``accept``, by bisection on
    log ε between ``lo`` and ``hi``. Deterministic: the momenta come from ``seed``."""
    X = target.x_of_u(starts)
    lp, g, _, ok0 = target(X)
    P = np.random.RandomState(seed).randn(*X.shape)

    def acceptance(eps):
        # a step far too long diverges (momenta overflow): its trajectories count as rejected
        with np.errstate(over="ignore", invalid="ignore"):
            _, P1, lp1, _, _, ok = _leapfrog(target, X, P, g, eps, n_leapfrog)
            dh = (lp1 - 0.5 * np.sum(P1 * P1, 1)) - (lp - 0.5 * np.sum(P * P, 1))
        a = np.where(ok & ok0 & np.isfinite(dh), np.exp(np.minimum(dh, 0.0)), 0.0)
        return float(np.mean(a[ok0])) if ok0.any() else 0.0

    a, b = math.log(lo), math.log(hi)
    if acceptance(hi) >= accept:
        return hi
    for _ in range(iterations):
        m = 0.5 * (a + b)
        if acceptance(math.exp(m)) >= accept:
            a = m
        else:
            b = m
    return math.exp(a)
