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
from .hmc import HMCMove, Whitened, floored_cholesky, tune_step, whitening

__all__ = ["MOVES", "FixedMoves", "PilotIndependenceT", "IndependenceT", "PilotHMC", "PilotAuto",
           "AUTO_MIN_ESS", "AUTO_PROPOSALS", "AUTO_HMC_MOVED", "weight_ess_fraction"]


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
        # check_finite off: its check cost 0.4 ms a call on this 7×7 solve (1,084 calls on the
        # main job); y is finite, and a non-finite one would come out NaN either way
        z = solve_triangular(self.chol, (y - self.mean).T, lower=True, check_finite=False)
        return -0.5 * (self.df + self.d) * np.log1p(np.sum(z * z, axis=0) / self.df) + logjac

    def draw(self, n, random):
        """``n`` proposals (n, d)."""
        z = random.randn(n, self.d)
        w = random.chisquare(self.df, size=n)
        return _to_x(self.mean + (z @ self.chol.T) * np.sqrt(self.df / w)[:, None], self.edges)

    def __call__(self, coords, random):
        new = self.draw(coords.shape[0], random)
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


class _Schedule:
    """What every move set answers: whether it learns from a pilot, its rounds, its moves, and
    which schedule serves a phase (:meth:`resolve`: itself, except for ``auto``)."""

    adaptive = False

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
                                   scale=sched.scale)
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
