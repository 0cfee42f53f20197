"""emcee proposal moves of the posterior sampler, by name (:data:`MOVES`).

``stretch``
    emcee's affine-invariant stretch move (its default). Its autocorrelation time grows with the
    dimension: τ ≈ 60–120 steps for the 16 coordinates of the 5-λ paint.
``de_snooker``
    A mixture of differential-evolution moves, which emcee's documentation recommends for
    correlated or multi-modal posteriors.
``independence_t``
    A mixture of an *independence* Metropolis–Hastings proposal — a multivariate Student-t with the
    mean and (inflated) covariance of earlier samples — and the stretch move. The proposal does not
    depend on the current walker, so an accepted move is an independent draw and τ falls to a few
    steps when the posterior is roughly elliptical; the stretch share keeps the chain moving
    locally where the t fits poorly (a posterior piled against a prior bound). The t is learnt
    during a pilot of ``adapt_steps`` steps in rounds (:meth:`PilotIndependenceT.rounds`): stretch
    alone up to adapt/4, then the mixture, its t refitted at adapt/4 and adapt/2 from the round
    before; at ``adapt_steps`` it is fitted a last time (from the pilot's second half) and then
    fixed, so the chain after the pilot is an ordinary Markov chain with the posterior as its
    stationary distribution. The pilot is burn-in and is always discarded. On resume every
    proposal is rebuilt from the saved chain, so it is the same one.

    Three things make it work where the posterior leans on a boundary: the walkers start from the
    Laplace approximation at the MAP, importance-resampled (:func:`laplace_ball`), so the pilot
    samples the posterior's width from its first step instead of growing to it from a point; the
    t proposes a coordinate on a prior bound in log distance to it and the slack of a
    constraint active at the MAP in log (:class:`Walls`); and on a posterior that separates by
    wavelength (:class:`~pbrdf_fit.fit.blocks.BlockDensity`) every block has its own t, its own
    stretch factor and its own acceptance test (:mod:`pbrdf_fit.fit.blocks`).

    Measured (``benchmarks/fit_moves.py``): on the constrained PTFE fit (4 coordinates piled in a
    prior corner) τ ≈ 30 against 57–111 for stretch, and R-hat < 1.01 with ESS ≥ 400 after 7,100
    steps (stretch: R-hat 1.061 after 5,000); on the 5-λ paint (16 coordinates, skewed k marginals
    at k = 0) no gain over stretch.
``hmc``
    Hamiltonian Monte Carlo on every walker (:mod:`pbrdf_fit.fit.hmc`): JAX gradients of the smooth
    density, a dense mass matrix from the chain so far, reflection off the prior box, the
    constraints in the acceptance test. Same pilot rounds as ``independence_t`` (stretch to
    adapt/4, then HMC rebuilt at adapt/2 and adapt: mass matrix from the second half of the chain
    so far, step size tuned deterministically on its last state). Each step costs about
    ``length/ε`` gradient evaluations per walker (a stretch step costs one density evaluation),
    and buys nearly independent draws where the posterior is close to elliptical.

    Measured on the 5-λ paint (``benchmarks/fit_moves.py``, 34 walkers, pilot 400): 1.96 s per
    step against 0.46 for stretch, τ = 1.3–3.6 steps on every coordinate (stretch and
    independence_t: 74–146); judged on the second half, R-hat 1.040 / 1.024 / 1.016 / 1.012 at
    500 / 600 / 700 / 800 steps with bulk ESS 1,066–3,857 (independence_t after 2,500 steps:
    R-hat 1.385, ESS 74). The R-hat that remains is the pilot's transient (the ensemble reaches
    the posterior's width only at ~300 steps), not slow mixing.
``auto``
    ``hmc``'s pilot, then from half of it on whichever of ``independence_t`` and ``hmc`` suits
    the posterior: the independence-t where its importance weights on the pilot have an
    effective-sample-size fraction of at least :data:`AUTO_MIN_ESS`, else HMC
    (:class:`PilotAuto`). Where HMC is kept, the chain is ``hmc``'s bit for bit.
"""

from __future__ import annotations

import math

import emcee
import numpy as np
from scipy.linalg import solve_triangular

from ..registry import Registry
from .blocks import BlockDensity, BlockIndependence, BlockStretch, walls_of
from .hmc import HMCMove, Whitened, floored_cholesky, tune_step, whitening

__all__ = ["MOVES", "FixedMoves", "PilotIndependenceT", "IndependenceT", "Walls", "laplace_t",
           "laplace_ball", "PilotHMC", "PilotAuto",
           "AUTO_MIN_ESS", "AUTO_PROPOSALS", "AUTO_HMC_MOVED", "weight_ess_fraction"]


class IndependenceT:
    """Proposal function of :class:`emcee.moves.MHMove`: x' drawn independently of the current x
    from a multivariate Student-t (ν = ``df``, covariance ``scale²·cov``) in coordinates y where
    each coordinate in ``edges`` is ``log(x − lo)`` (lower bound) or ``−log(hi − x)`` (upper),
    and each coordinate of ``walls`` (:class:`Walls`) is the log slack of a linearized constraint;
    returns x' and ln q(x) − ln q(x') (with the Jacobian of that map).

    The log map serves the coordinates whose samples pile against a prior bound (an extinction
    coefficient at 0): their marginals are skewed, a t in x puts much of its mass outside the box,
    and in log distance to the bound they are closer to symmetric. On the 5-λ paint posterior (four
    k coordinates within 3 σ of 0) the estimated independence acceptance rises from 0.27 to 0.37
    and every proposal lands inside the box (55% did without the map).

    A wall does the same for a posterior piled against a constraint that is not a coordinate
    bound, such as the physical bound r₀ + |r⃗| ≤ 1 active at the MAP: the wall's slack
    s = −(g₀ + ∇g·(x − x₀)) replaces the coordinate most aligned with ∇g, so the t sees the
    distance to the wall in log. On NIST PTFE at 0.532 µm (the bound active at 70°–75°, the
    posterior 3e-5 thick along ∇g), a t from the Laplace approximation at the MAP has an
    importance-weight ESS fraction of 0.42 with the wall and 0.009 without (half its draws beyond
    the bound). A current point on the wall's far side (s ≤ 0: feasible where the true constraint
    curves away from its linearization) has q = 0, so the t never moves it there; the stretch
    share does.
    """

    def __init__(self, mean, cov, df=10.0, scale=1.2, edges=None, walls=None):
        self.mean = np.asarray(mean, dtype=np.float64)
        self.chol = floored_cholesky(cov, scale)
        self.df = float(df)
        self.d = self.mean.size
        #: index -> (bound, +1 for a lower / −1 for an upper bound): y = s·log(s·(x − bound))
        self.edges = {} if edges is None else dict(edges)
        #: the linearized constraints whose log slack replaces a coordinate (or None)
        self.walls = walls

    def to_y(self, x):
        """(y, log|dy/dx|) of points x (n, d); y is NaN where a wall's slack is ≤ 0."""
        y, logjac = _to_y(x, self.edges)
        if self.walls is not None:
            s = self.walls.slack(x)
            with np.errstate(invalid="ignore", divide="ignore"):
                ls = np.where(s > 0, np.log(np.where(s > 0, s, 1.0)), np.nan)
            y[:, self.walls.index] = ls
            logjac += self.walls.log_det - ls.sum(1)
        return y, logjac

    def to_x(self, y):
        x = _to_x(y, self.edges)
        if self.walls is not None:
            x = self.walls.solve(x, np.exp(np.asarray(y, dtype=np.float64)[:, self.walls.index]))
        return x

    def log_q(self, x):
        y, logjac = self.to_y(x)
        # check_finite off: its check cost 0.4 ms a call on this 7×7 solve (1,084 calls on the
        # main job); y is finite, and a non-finite one would come out NaN either way
        bad = ~np.all(np.isfinite(y), axis=1)
        y[bad] = self.mean
        z = solve_triangular(self.chol, (y - self.mean).T, lower=True, check_finite=False)
        lq = -0.5 * (self.df + self.d) * np.log1p(np.sum(z * z, axis=0) / self.df) + logjac
        return np.where(bad, -np.inf, lq)

    def draw(self, n, random):
        """``n`` proposals (n, d)."""
        z = random.randn(n, self.d)
        w = random.chisquare(self.df, size=n)
        return self.to_x(self.mean + (z @ self.chol.T) * np.sqrt(self.df / w)[:, None])

    def __call__(self, coords, random):
        new = self.draw(coords.shape[0], random)
        return new, self.log_q(coords) - self.log_q(new)

    @classmethod
    def from_samples(cls, samples, bounds=None, near=3.0, walls=None, **kw):
        """Fitted to samples (…, ndim); coordinates whose sample mean is within ``near`` standard
        deviations of a finite bound of ``bounds = (lo, hi)`` are proposed in log distance to it,
        and so are the slacks of the constraint rows of ``walls = (x₀, g₀, ∇g)`` (rows, ndim)
        whose samples come as near (:meth:`Walls.pick`)."""
        flat = np.array(samples, dtype=np.float64).reshape(-1, np.shape(samples)[-1])
        mu, sd = flat.mean(0), flat.std(0)
        edges = {}
        for i, (lo, hi) in enumerate(zip(*bounds) if bounds is not None else ()):
            d_lo = (mu[i] - lo) / sd[i] if np.isfinite(lo) and sd[i] > 0 else np.inf
            d_hi = (hi - mu[i]) / sd[i] if np.isfinite(hi) and sd[i] > 0 else np.inf
            if min(d_lo, d_hi) < near:
                edges[i] = (lo, 1.0) if d_lo <= d_hi else (hi, -1.0)
        # a walker exactly on the bound (the initial ball is clipped to the box) would be a
        # log(0) outlier: the fit keeps samples at least 1e-6 σ from the bound
        for i, (b, sgn) in edges.items():
            flat[:, i] = b + sgn * np.maximum(sgn * (flat[:, i] - b), 1e-6 * sd[i])
        picked = None if walls is None else Walls.pick(flat, *walls, sd=sd, near=near,
                                                       taken=set(edges), bounds=bounds)
        y, _ = _to_y(flat, edges)
        if picked is not None:
            # a sample past a linearized wall (feasible where the constraint curves away from its
            # tangent: 7% of a PTFE pilot's) has no log slack and is outside the t's support; a
            # floor there made log-slack outliers that tripled the t's width (IS ESS 0.23 vs 0.51)
            s = picked.slack(flat)
            inside = np.all(s > 0, axis=1)
            if np.count_nonzero(inside) > 2 * flat.shape[1]:
                y = y[inside]
                y[:, picked.index] = np.log(s[inside])
            else:
                picked = None
        return cls(y.mean(0), np.atleast_2d(np.cov(y, rowvar=False)), edges=edges, walls=picked,
                   **kw)


def wall_scale(bounds, sd):
    """Per coordinate, the scale by which a wall's gradient is weighed when it picks the
    coordinate it replaces (:meth:`Walls.pick`, :func:`laplace_t`): the prior box's width, or
    the samples' spread ``sd`` where the box is unbounded.

    Not the posterior spread alone: the coordinate the constraint holds tightest (ω_b against the
    bound on NIST PTFE, sd 3e-6, ∂g/∂ω_b = 130) has the smallest spread because it is held, and
    the wall's curvature along it (∂²g/∂ω_b² = 7e5) is what a linearized slack must not leave to
    a free coordinate: with the wall on ω_b a Laplace t there has an importance-weight ESS
    fraction of 0.42, on n_b (picked by ∂g·sd) 0.14, on k 0.02."""
    lo, hi = (np.asarray(b, dtype=np.float64) for b in bounds)
    width = hi - lo
    return np.where(np.isfinite(width), width, np.asarray(sd, dtype=np.float64))


def laplace_t(density, u, rel_step=1e-6, active_tol=1e-6, **kw):
    """An :class:`IndependenceT` from the Laplace approximation of ``density`` (its smooth log
    density's gradient and Hessian by central differences, one evaluation of 2·ndim points) at
    its constrained maximum ``u`` (the MAP), or None where that Hessian is not negative definite.

    A constraint row of ``density.walls()`` active at ``u`` (g₀ ≥ −``active_tol``) with the
    gradient pushing into it (Lagrange multiplier μ = ∂ᵢlog π / ∂ᵢg > 0) becomes a wall: its
    slack s, to first order exponential with rate μ, is proposed as log s (the log of an
    exponential: mean log(1/μ) − γ, variance π²/6); a coordinate on its box bound likewise, with
    the gradient left after the walls as its rate; the other coordinates get the Hessian
    restricted to the wall's tangent plane, inverted. What the pilot learns from its samples
    replaces this at its first round; until then it is the pilot's independence proposal, and its
    draws (importance-resampled: :func:`laplace_ball`) are the walkers' start, so the pilot does
    not spend itself growing from a point to the posterior's width."""
    u = np.asarray(u, dtype=np.float64)
    d = u.size
    lo, hi = (np.asarray(b, dtype=np.float64) for b in density.space.bounds_u())
    at_lo = np.isfinite(lo) & (u <= lo + 1e-9 * np.maximum(np.abs(np.where(np.isfinite(lo), lo, 0)), 1))
    at_hi = np.isfinite(hi) & (u >= hi - 1e-9 * np.maximum(np.abs(np.where(np.isfinite(hi), hi, 0)), 1))
    h = rel_step * np.maximum(np.abs(u), 1.0)
    pts = [u]
    for i in range(d):
        e = np.zeros(d)
        e[i] = h[i]
        pts += [u if at_hi[i] else u + e, u if at_lo[i] else u - e]
    # a density's smooth_logprob_points (the MAP's kernel, already loaded) where it has one
    _, G = getattr(density, "smooth_logprob_points", density.batch_smooth_logprob)(np.array(pts))
    grad = G[0]
    hess = np.array([(G[1 + 2 * i] - G[2 + 2 * i]) / (pts[1 + 2 * i][i] - pts[2 + 2 * i][i])
                     for i in range(d)])
    hess = 0.5 * (hess + hess.T)
    walls = walls_of(density)
    rows, index, mult = [], [], []
    if walls is not None:
        x0, g0, jac = walls
        g_at = g0 + (u - x0) @ jac.T
        used = at_lo | at_hi
        for r in np.argsort(-g_at):
            if g_at[r] < -active_tol or not np.any(jac[r]):
                continue
            reach = np.abs(jac[r]) * wall_scale((lo, hi), 1.0 / np.sqrt(np.maximum(-np.diag(hess),
                                                                                 1e-300)))
            reach[used | np.any(jac[rows] != 0, axis=0) if rows else used] = 0.0
            if not reach.max() > 0:
                continue
            j = int(np.argmax(reach))
            mu = grad[j] / jac[r, j]
            if not mu > 0:
                continue
            rows.append(r)
            index.append(j)
            mult.append(mu)
            used[j] = True
        if rows:
            walls = Walls(index, u, g_at[rows], jac[rows])
        else:
            walls = None
    # δx of the free coordinates F maps to δx_J = −A⁻¹ ∇g_F δx_F on the walls (slacks fixed)
    J = [] if walls is None else list(walls.index)
    free = [i for i in range(d) if i not in J]
    P = np.zeros((d, len(free)))
    P[free, np.arange(len(free))] = 1.0
    if J:
        P[J] = -np.linalg.solve(walls.jac[:, J], walls.jac[:, free])
        grad_t = grad - walls.jac.T @ np.asarray(mult)      # what the walls leave
    else:
        grad_t = grad
    h_t = P.T @ hess @ P
    mean, cov = u.astype(np.float64).copy(), np.zeros((d, d))
    edges = {}
    pinned = [c for c, i in enumerate(free) if at_lo[i] or at_hi[i]]
    inner = [c for c in range(len(free)) if c not in pinned]
    if inner:
        try:
            cov_in = np.linalg.inv(-h_t[np.ix_(inner, inner)])
            np.linalg.cholesky(cov_in)
        except np.linalg.LinAlgError:
            return None
        ii = np.array(free)[inner]
        cov[np.ix_(ii, ii)] = cov_in
    log_var, euler = math.pi ** 2 / 6.0, 0.5772156649015329
    for c in pinned:
        i = free[c]
        sgn = 1.0 if at_lo[i] else -1.0
        rate = -sgn * grad_t[i]             # the gradient into the bound, along the walls
        if not rate > 0:
            rate = 1.0 / max(hi[i] - lo[i], 1e-12) if np.isfinite(hi[i] - lo[i]) else 1.0
        edges[i] = (lo[i] if at_lo[i] else hi[i], sgn)
        mean[i] = sgn * (-math.log(rate) - euler)
        cov[i, i] = log_var
    for k, j in enumerate(J):
        mean[j] = -math.log(mult[k]) - euler
        cov[j, j] = log_var
    return IndependenceT(mean, cov, edges=edges, walls=walls, **kw)


def laplace_ball(density, u, nwalkers, random, oversample=8):
    """``nwalkers`` start points drawn from :func:`laplace_t` and importance-resampled (weights
    π/q, without replacement) from ``oversample``·nwalkers draws; None when the Laplace t does
    not exist or fewer than ``nwalkers`` draws have a finite density. On a
    :class:`~pbrdf_fit.fit.blocks.BlockDensity` each block is drawn and resampled on its own."""
    if isinstance(density, BlockDensity):
        u = np.asarray(u, dtype=np.float64)
        out = np.empty((nwalkers, u.size))
        for idx, block in zip(density.index, density.blocks):
            part = laplace_ball(block, u[idx], nwalkers, random, oversample)
            if part is None:
                return None
            out[:, idx] = part
        return out
    if not hasattr(density, "batch_smooth_logprob"):
        return None
    q = laplace_t(density, u)
    if q is None:
        return None
    X = q.draw(oversample * nwalkers, random)
    ok = np.all(np.isfinite(X), axis=1)
    X = X[ok]
    lw = np.asarray(density.batch_logprob(X)[0], dtype=np.float64) - q.log_q(X)
    good = np.isfinite(lw)
    if np.count_nonzero(good) < nwalkers:
        return None
    X, lw = X[good], lw[good]
    w = np.exp(lw - lw.max())
    if np.count_nonzero(w) < nwalkers:      # weights too uneven to resample: the best draws
        return X[np.argsort(-lw, kind="stable")[:nwalkers]]
    pick = random.choice(len(X), size=nwalkers, replace=False, p=w / w.sum())
    return X[pick]


class Walls:
    """Linearized constraints g(x) ≈ g₀ + ∇g·(x − x₀) ≤ 0 whose log slack s = −g replaces one
    coordinate each (``index``): the map from x is triangular (the other coordinates first), so
    it inverts by one small linear solve and its log-Jacobian is log|det ∇g[:, index]| − Σ log s.
    """

    def __init__(self, index, x0, g0, jac):
        self.index = np.asarray(index, dtype=np.int64)
        self.x0 = np.asarray(x0, dtype=np.float64)
        self.g0 = np.asarray(g0, dtype=np.float64)
        self.jac = np.atleast_2d(np.asarray(jac, dtype=np.float64))
        square = self.jac[:, self.index]
        self.log_det = float(np.linalg.slogdet(square)[1])
        self._square = square

    def slack(self, x):
        """s (n, walls) at points x (n, d)."""
        return -(self.g0 + (np.atleast_2d(x) - self.x0) @ self.jac.T)

    def solve(self, x, s):
        """x with its wall coordinates set so that the slacks are ``s`` (n, walls)."""
        x = np.array(x, dtype=np.float64, ndmin=2)
        x[:, self.index] = self.x0[self.index]
        rhs = -s - self.g0 - (x - self.x0) @ self.jac.T       # what the wall coordinates must add
        x[:, self.index] += np.linalg.solve(self._square, rhs.T).T
        return x

    @classmethod
    def pick(cls, flat, x0, g0, jac, sd, near=3.0, taken=(), bounds=None):
        """The walls for samples ``flat`` (n, d) among constraint rows (g₀, ∇g) linearized at
        ``x0``: rows whose slack has a sample mean within ``near`` of its standard deviation from
        0, nearest first, each replacing the free coordinate (not in ``taken``: those with a
        bound's log map) along which it moves most, |∂g/∂xᵢ| times :func:`wall_scale`; a row
        sharing a coordinate with a wall already picked (another angle at the same wavelength) is
        left out. None when no row qualifies."""
        g0, jac = np.asarray(g0, dtype=np.float64), np.atleast_2d(np.asarray(jac, dtype=np.float64))
        if not g0.size:
            return None
        s = -(g0 + (flat - x0) @ jac.T)
        with np.errstate(invalid="ignore", divide="ignore"):
            closeness = s.mean(0) / s.std(0)
        rows, index, used = [], [], set(taken)
        support_used = np.zeros(jac.shape[1], bool)
        for r in np.argsort(closeness):
            if not (np.isfinite(closeness[r]) and closeness[r] < near):
                continue
            support = jac[r] != 0
            if np.any(support & support_used):
                continue
            reach = np.abs(jac[r]) * (sd if bounds is None else wall_scale(bounds, sd))
            reach[list(used)] = 0.0
            if not reach.max() > 0:
                continue
            j = int(np.argmax(reach))
            rows.append(r)
            index.append(j)
            used.add(j)
            support_used |= support
        if not rows:
            return None
        return cls(index, x0, g0[rows], jac[rows])


def _to_y(x, edges):
    """(y, log|dy/dx|) of points x (n, d) under the log maps ``edges`` (see IndependenceT)."""
    y = np.array(x, dtype=np.float64, ndmin=2)
    logjac = np.zeros(len(y))
    for i, (b, sgn) in edges.items():
        gap = np.maximum(sgn * (y[:, i] - b), 1e-300)
        y[:, i] = sgn * np.log(gap)
        logjac -= np.log(gap)
    return y, logjac


def _to_x(y, edges):
    x = np.array(y, dtype=np.float64, ndmin=2)
    for i, (b, sgn) in edges.items():
        x[:, i] = b + sgn * np.exp(sgn * x[:, i])
    return x


class _Schedule:
    """What every move set answers: whether it learns from a pilot, its rounds, its moves, and
    which schedule serves a phase (:meth:`resolve`: itself, except for ``auto``)."""

    adaptive = False
    #: its moves work per block on a :class:`~pbrdf_fit.fit.blocks.BlockDensity`
    blockwise = False
    #: its walkers start from :func:`laplace_ball` (else from a small ball at the MAP)
    laplace_start = False

    @staticmethod
    def rounds(adapt_steps):
        return []

    def resolve(self, pilot, objective, adapt_steps):
        """(the schedule whose :meth:`moves` serve the phase after ``pilot``, its record or
        None)."""
        return self, None


class FixedMoves(_Schedule):
    """A move set used for the whole chain."""

    def __init__(self, make):
        self._make = make

    def moves(self, pilot=None, objective=None):
        return self._make()


class _PilotRounds(_Schedule):
    """A move set learnt in a pilot of ``adapt_steps`` steps: stretch up to adapt/4, then the
    set's own moves, rebuilt from the chain so far at adapt/4, adapt/2 and adapt (the pilot's
    end, after which they are fixed)."""

    adaptive = True

    @staticmethod
    def rounds(adapt_steps):
        """Steps at which the moves are rebuilt; the last one ends the pilot."""
        a = int(adapt_steps)
        return sorted({max(1, a // 4), max(1, a // 2), a})


class PilotIndependenceT(_PilotRounds):
    """Stretch first; then ``weight`` independence-t (fitted to the second half of the chain so
    far) and ``1 − weight`` stretch, refitted at each round (see the module docstring)."""

    blockwise = True
    #: the walkers start from the Laplace t, importance-resampled (:func:`laplace_ball`)
    laplace_start = True

    def __init__(self, weight=0.7, df=10.0, scale=1.2):
        self.weight, self.df, self.scale = weight, df, scale

    def moves(self, pilot=None, objective=None):
        """Moves for the chain after ``pilot`` (steps, walkers, ndim), or for its start, of the
        sampler of ``objective`` (its box is ``objective.space.bounds_u()``)."""
        per_block = isinstance(objective, BlockDensity)
        if pilot is None:
            return BlockStretch(objective) if per_block else emcee.moves.StretchMove()
        half = pilot[pilot.shape[0] // 2:]
        if per_block:     # one t per block, each block accepted on its own (fit.blocks)
            lo, hi = objective.space.bounds_u()
            proposals = [IndependenceT.from_samples(half[..., idx], (lo[idx], hi[idx]), df=self.df,
                                                    scale=self.scale, walls=walls_of(block))
                         for idx, block in zip(objective.index, objective.blocks)]
            return [(BlockIndependence(objective, proposals), self.weight),
                    (BlockStretch(objective), 1.0 - self.weight)]
        proposal = IndependenceT.from_samples(half, objective.space.bounds_u(), df=self.df,
                                              scale=self.scale, walls=walls_of(objective))
        return [(emcee.moves.MHMove(proposal), self.weight),
                (emcee.moves.StretchMove(), 1.0 - self.weight)]


class PilotHMC(_PilotRounds):
    """Stretch first; then HMC (:mod:`pbrdf_fit.fit.hmc`) whitened by the covariance of the second
    half of the chain so far, its step tuned on the chain's last state, rebuilt at each round.

    A trajectory is ``length`` whitened units long on average (π/2 is a quarter period of a unit
    Gaussian), at most ``max_leapfrog`` steps. The default 4 was measured on the 5-λ paint: the
    (n, k, ρ) of the wavelengths whose k sits at 0 form a curved ridge, and a whitening from a
    200-step HMC chain with ``length = 4`` (11 leapfrog steps) gave τ ≤ 3.5 steps on every
    coordinate, where ``length = 1.8`` from a shorter pilot left τ ≈ 20–26 on those nine.
    """

    def __init__(self, accept=0.75, length=4.0, max_leapfrog=40):
        self.accept, self.length, self.max_leapfrog = accept, length, max_leapfrog

    def moves(self, pilot=None, objective=None):
        if pilot is None:
            return emcee.moves.StretchMove()
        mu, chol = whitening(pilot[pilot.shape[0] // 2:])
        target = Whitened(objective.batch_smooth_logprob, mu, chol, objective.space.bounds_u())
        step = tune_step(target, pilot[-1], accept=self.accept)
        return HMCMove(target, step, min(self.max_leapfrog, math.ceil(self.length / step)))


class PilotAuto(_PilotRounds):
    """``independence_t`` or ``hmc``, whichever suits the posterior, judged on the pilot.

    Up to adapt/2 the pilot is ``hmc``'s (stretch to adapt/4, then HMC whitened by it): the
    samples the decision is judged on are then posterior-like even where an independence proposal
    would stick. From adapt/2 on, at each round, the independence-t of
    :class:`PilotIndependenceT` is fitted to the second half of the chain so far and its
    importance weights w = π/q are taken at :data:`AUTO_PROPOSALS` fresh proposals (a fixed seed:
    a resumed chain decides alike). Their effective-sample-size fraction (Σw)² / (n Σw²) is near 1
    where the t covers the posterior and near 0 where it misses part of it (a curved ridge, a
    coordinate piled on a bound): an independence proposal then sticks (τ ~ 100 steps) where HMC
    follows the gradient (τ ~ 2, at ~10 gradient evaluations a step). At or above
    :data:`AUTO_MIN_ESS` the phase runs ``independence_t``'s moves (one density evaluation a
    step), below it ``hmc``'s; the decision of the last round (the pilot's end) is the chain's.
    Where HMC is kept, the chain is ``hmc``'s bit for bit; where the independence-t is picked,
    adapt/4 steps of HMC were its price. HMC is kept only where its own pilot phase
    [adapt/4, adapt/2) moved at least :data:`AUTO_HMC_MOVED` of the walkers: a pilot it could
    not move is no sample to judge the t on, and HMC there is the worse choice.

    Measured (the default seed and 256 proposals): the 5-λ paint 0.006 and 0.063 at steps 200
    and 400 of the HMC pilot of a 400-step ``hmc`` run, which then converged at 950 steps (R-hat
    1.009; an independence-t pilot there gave 0.010 / 0.077, and independence_t R-hat 1.45 after
    2,000 steps); the main job 0.42 and 0.38 at steps 100 and 200 of its 200-step pilot:
    independence-t, converged at 850 steps, 30 s of sampling where its explicit
    ``independence_t`` takes 16 s (800 steps): the 50 HMC pilot steps are the price of a
    decision that holds where the t fails. On exact samples the fraction is 0.69–0.73 for the
    tests' correlated Gaussian and 0.04–0.07 for their curved ridge.
    """

    def __init__(self, min_ess=None, n=None):
        self.min_ess = AUTO_MIN_ESS if min_ess is None else float(min_ess)
        self.n = AUTO_PROPOSALS if n is None else int(n)

    def moves(self, pilot=None, objective=None):
        return MOVES["hmc"].moves(pilot, objective)

    def resolve(self, pilot, objective, adapt_steps):
        rounds = self.rounds(adapt_steps)
        if pilot is None or len(rounds) < 2 or pilot.shape[0] < rounds[1]:
            return self, None
        # HMC's own pilot phase, [adapt/4, adapt/2): the share of walkers it moved
        window = pilot[rounds[0]:rounds[1]]
        moved = float(np.mean(np.any(window[1:] != window[:-1], axis=(0, 2)))) if len(window) > 1 else 0.0
        ess = weight_ess_fraction(objective, pilot[pilot.shape[0] // 2:], self.n)
        name = "independence_t" if ess >= self.min_ess or moved < AUTO_HMC_MOVED else "hmc"
        return MOVES[name], {"step": int(pilot.shape[0]), "moves": name,
                             "weight_ess_fraction": ess, "min_ess": self.min_ess,
                             "hmc_pilot_moved": moved, "proposals": self.n}


#: ``auto``: the independence-t's importance-weight ESS fraction on the pilot at or above which
#: it is kept (below: hmc); see :class:`PilotAuto`
AUTO_MIN_ESS = 0.2
#: ``auto``: proposals whose weights judge the independence-t (as many density evaluations)
AUTO_PROPOSALS = 256
#: ``auto``: HMC is kept only if its pilot phase moved at least this share of the walkers (on the
#: constrained NIST PTFE fit at 0.532 µm it moved none: every trajectory left the physical bound
#: or the prior corner the posterior sits in, and the stuck pilot's weights said "hmc")
AUTO_HMC_MOVED = 0.5


def weight_ess_fraction(objective, samples, n=AUTO_PROPOSALS, seed=20261217) -> float:
    """(Σw)² / (n Σw²) of the importance weights w = π/q of ``n`` proposals of the independence-t
    that :class:`PilotIndependenceT` fits to ``samples`` (…, ndim), π the sampler density
    ``objective.batch_logprob`` (a proposal at zero density has w = 0); 0 when none has w > 0."""
    sched = MOVES["independence_t"]
    q = IndependenceT.from_samples(samples, objective.space.bounds_u(), df=sched.df,
                                   scale=sched.scale, walls=walls_of(objective))
    y = q.draw(n, np.random.RandomState(seed))
    lw = np.asarray(objective.batch_logprob(y)[0], dtype=np.float64) - q.log_q(y)
    lw = lw[np.isfinite(lw)]
    if not lw.size:
        return 0.0
    w = np.exp(lw - lw.max())
    return float(w.sum() ** 2 / (n * np.sum(w * w)))


#: Move sets by name (``sampler: {moves: ...}``); see the module docstring.
MOVES = Registry("emcee move")
MOVES.register("stretch", FixedMoves(lambda: emcee.moves.StretchMove()))
MOVES.register("de_snooker", FixedMoves(
    lambda: [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]))
MOVES.register("independence_t", PilotIndependenceT())
MOVES.register("hmc", PilotHMC())
MOVES.register("auto", PilotAuto())
