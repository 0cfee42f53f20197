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
"""

from __future__ import annotations

import emcee
import numpy as np
from scipy.linalg import solve_triangular

from ..registry import Registry

__all__ = ["MOVES", "FixedMoves", "PilotIndependenceT", "IndependenceT"]


class IndependenceT:
    """Proposal function of :class:`emcee.moves.MHMove`: x' ~ t_ν(mean, scale²·cov), independent
    of the current x; returns x' and ln q(x) − ln q(x')."""

    def __init__(self, mean, cov, df=10.0, scale=1.2):
        self.mean = np.asarray(mean, dtype=np.float64)
        cov = np.asarray(cov, dtype=np.float64)
        d = self.mean.size
        # a collapsed pilot (walkers on a bound) leaves cov singular: a floor of 1e-10 of its
        # largest variance (1e-300 absolute) keeps the Cholesky factor finite
        floor = max(1e-10 * float(np.max(np.diag(cov), initial=0.0)), 1e-300)
        self.chol = np.linalg.cholesky(scale**2 * (cov + floor * np.eye(d)))
        self.df = float(df)
        self.d = d

    def log_q(self, x):
        z = solve_triangular(self.chol, (np.atleast_2d(x) - self.mean).T, lower=True)
        return -0.5 * (self.df + self.d) * np.log1p(np.sum(z * z, axis=0) / self.df)

    def __call__(self, coords, random):
        n = coords.shape[0]
        z = random.randn(n, self.d)
        w = random.chisquare(self.df, size=n)
        new = self.mean + (z @ self.chol.T) * np.sqrt(self.df / w)[:, None]
        return new, self.log_q(coords) - self.log_q(new)

    @classmethod
    def from_samples(cls, samples, **kw):
        """From samples (…, ndim): their mean and covariance."""
        flat = np.asarray(samples, dtype=np.float64).reshape(-1, np.shape(samples)[-1])
        return cls(flat.mean(0), np.atleast_2d(np.cov(flat, rowvar=False)), **kw)


class FixedMoves:
    """A move set used for the whole chain."""

    adaptive = False

    def __init__(self, make):
        self._make = make

    @staticmethod
    def rounds(adapt_steps):
        return []

    def moves(self, pilot=None):
        return self._make()


class PilotIndependenceT:
    """Stretch first; then ``weight`` independence-t (fitted to the second half of the chain so
    far) and ``1 − weight`` stretch, refitted at each round (see the module docstring)."""

    adaptive = True

    def __init__(self, weight=0.7, df=10.0, scale=1.2):
        self.weight, self.df, self.scale = weight, df, scale

    @staticmethod
    def rounds(adapt_steps):
        """Steps at which the moves are rebuilt; the last one ends the pilot."""
        a = int(adapt_steps)
        return sorted({max(1, a // 4), max(1, a // 2), a})

    def moves(self, pilot=None):
        """Moves for the chain after ``pilot`` (steps, walkers, ndim), or for its start."""
        if pilot is None:
            return emcee.moves.StretchMove()
        half = pilot[pilot.shape[0] // 2:]
        proposal = IndependenceT.from_samples(half, df=self.df, scale=self.scale)
        return [(emcee.moves.MHMove(proposal), self.weight),
                (emcee.moves.StretchMove(), 1.0 - self.weight)]


#: Move sets by name (``sampler: {moves: ...}``); see the module docstring.
MOVES = Registry("emcee move")
MOVES.register("stretch", FixedMoves(lambda: emcee.moves.StretchMove()))
MOVES.register("de_snooker", FixedMoves(
    lambda: [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]))
MOVES.register("independence_t", PilotIndependenceT())
