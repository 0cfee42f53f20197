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
"""

from __future__ import annotations

import math

import emcee
import numpy as np
from scipy.linalg import solve_triangular

from ..registry import Registry
from .hmc import HMCMove, Whitened, floored_cholesky, tune_step, whitening

__all__ = ["MOVES", "FixedMoves", "PilotIndependenceT", "IndependenceT", "PilotHMC"]


class IndependenceT:
    """Proposal function of :class:`emcee.moves.MHMove`: x' drawn independently of the current x
    from a multivariate Student-t (ν = ``df``, covariance ``scale²·cov``) in coordinates y where
    each coordinate in ``edges`` is ``log(x − lo)`` (lower bound) or ``−log(hi − x)`` (upper);
    returns x' and ln q(x) − ln q(x') (with the Jacobian of that map).

    The log map serves the coordinates whose samples pile against a prior bound (an extinction
    coefficient at 0): their marginals are skewed, a t in x puts much of its mass outside the box,
    and in log distance to the bound they are closer to symmetric. On the 5-λ paint posterior (four
    k coordinates within 3 σ of 0) the estimated independence acceptance rises from 0.27 to 0.37
    and every proposal lands inside the box (55% did without the map).
    """

    def __init__(self, mean, cov, df=10.0, scale=1.2, edges=None):
        self.mean = np.asarray(mean, dtype=np.float64)
        self.chol = floored_cholesky(cov, scale)
        self.df = float(df)
        self.d = self.mean.size
        #: index -> (bound, +1 for a lower / −1 for an upper bound): y = s·log(s·(x − bound))
        self.edges = {} if edges is None else dict(edges)

    def log_q(self, x):
        y, logjac = _to_y(x, self.edges)
        z = solve_triangular(self.chol, (y - self.mean).T, lower=True)
        return -0.5 * (self.df + self.d) * np.log1p(np.sum(z * z, axis=0) / self.df) + logjac

    def __call__(self, coords, random):
        n = coords.shape[0]
        z = random.randn(n, self.d)
        w = random.chisquare(self.df, size=n)
        new = _to_x(self.mean + (z @ self.chol.T) * np.sqrt(self.df / w)[:, None], self.edges)
        return new, self.log_q(coords) - self.log_q(new)

    @classmethod
    def from_samples(cls, samples, bounds=None, near=3.0, **kw):
        """Fitted to samples (…, ndim); coordinates whose sample mean is within ``near`` standard
        deviations of a finite bound of ``bounds = (lo, hi)`` are proposed in log distance to it."""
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
        y, _ = _to_y(flat, edges)
        return cls(y.mean(0), np.atleast_2d(np.cov(y, rowvar=False)), edges=edges, **kw)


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


class FixedMoves:
    """A move set used for the whole chain."""

    adaptive = False

    def __init__(self, make):
        self._make = make

    @staticmethod
    def rounds(adapt_steps):
        return []

    def moves(self, pilot=None, objective=None):
        return self._make()


class _PilotRounds:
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

    def __init__(self, weight=0.7, df=10.0, scale=1.2):
        self.weight, self.df, self.scale = weight, df, scale

    def moves(self, pilot=None, objective=None):
        """Moves for the chain after ``pilot`` (steps, walkers, ndim), or for its start, of the
        sampler of ``objective`` (its box is ``objective.space.bounds_u()``)."""
        if pilot is None:
            return emcee.moves.StretchMove()
        half = pilot[pilot.shape[0] // 2:]
        proposal = IndependenceT.from_samples(half, objective.space.bounds_u(), df=self.df,
                                              scale=self.scale)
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


#: Move sets by name (``sampler: {moves: ...}``); see the module docstring.
MOVES = Registry("emcee move")
MOVES.register("stretch", FixedMoves(lambda: emcee.moves.StretchMove()))
MOVES.register("de_snooker", FixedMoves(
    lambda: [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]))
MOVES.register("independence_t", PilotIndependenceT())
MOVES.register("hmc", PilotHMC())
