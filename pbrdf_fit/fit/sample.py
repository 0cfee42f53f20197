"""Posterior sampling with emcee, started around the MAP, resumable from an HDF5 backend.

The ensemble evaluates all walkers in one jitted, vmapped call (``vectorize=True``). The density is
the prior in the fit's coordinates (with the log-Jacobian) times the likelihood, ``-inf`` where the
physical constraints fail (a prior boundary, evaluated at the cheaper ``sampler_order``). NaN values
are mapped to ``-inf`` and counted (:attr:`SampleResult.nan_count`).

Moves are named in :data:`~pbrdf_fit.fit.moves.MOVES`; an adaptive set (``independence_t``,
``hmc``, ``auto``: one of the two, picked on the pilot) learns its proposal during an
``adapt_steps`` pilot, which is burn-in: it is excluded from τ and always discarded.

Stopping rule: every ``check_every`` steps the integrated autocorrelation time τ of each coordinate is
estimated (``emcee.autocorr``, after the pilot); sampling stops when the chain after the pilot is
longer than ``tau_factor``·max τ and every τ changed by less than ``tau_rtol`` since the last check
(and, with ``r_hat_below``, every R-hat over the walkers is below it), or at ``max_steps``. With
``ess_above`` the rule is the convergence rule itself instead (the main job's default: R-hat below
1.01 and bulk ESS at least 400 on the draws the run's verdict judges: after the pilot and 2·τ,
thinned by τ/2). On the main job the τ rule's 2% stability test had kept sampling to 1,900
steps, at a bulk ESS of 6,051; R-hat over 32 walkers is the slower criterion (1.012 at 1,000
steps, 1.008 at 1,200, with τ ≈ 6).

With ``backend_path`` the chain is written to HDF5 as it grows (:class:`BufferedChainFile`: every
second and when sampling ends); calling again with the same file resumes from the last saved step
(nothing saved is lost, the chain continues from its last state).
"""

from __future__ import annotations

import contextlib
import errno
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import emcee
import numpy as np

from ..errors import FitError, ModelError
from .moves import MOVES, laplace_ball

__all__ = ["SampleResult", "sample_posterior", "initial_ball", "ChainFile", "BufferedChainFile",
           "MOVES", "autocorr_time", "burn_thin"]

#: How long a save waits for another process (a report, a progress monitor) to release the chain file.
LOCK_WAIT_S = 60.0


class ChainFile(emcee.backends.HDFBackend):
    """emcee's HDF5 backend, tolerant of a reader briefly holding the file.

    HDF5 locks the file while a reader has it open; emcee's backend reopens the file for every step
    and would die with ``BlockingIOError`` the moment anything else (a monitor, a report being built
    from the partial chain) is reading it. This subclass retries the open for up to
    :data:`LOCK_WAIT_S` seconds before giving up with an error that names the file.
    """

    def open(self, mode="r"):
        deadline = time.monotonic() + LOCK_WAIT_S
        delay = 0.01
        while True:
            try:
                return super().open(mode)
            except OSError as exc:
                locked = isinstance(exc, BlockingIOError) or exc.errno == errno.EAGAIN \
                    or "unable to lock file" in str(exc)
                if not locked:
                    raise
                if time.monotonic() > deadline:
                    raise FitError(f"{self.filename}: the chain file stayed locked by another "
                                   f"process for {LOCK_WAIT_S:.0f} s") from exc
                time.sleep(delay)
                delay = min(2 * delay, 0.5)


class BufferedChainFile(emcee.backends.Backend):
    """The chain in memory, written to a :class:`ChainFile` at most every ``flush_seconds``.

    emcee's HDF5 backend opens the file for every saved step and every read of its iteration
    count (two opens per step: ~25 ms a step on this project's 2-core machine, ~25 s of the main
    job's sampling). Here the sampler reads and writes memory, and the steps taken since the last
    write go to the file in one open (:meth:`flush`) when ``flush_seconds`` have passed and when
    sampling ends, however it ends (an error, Ctrl-C). A killed
    process loses at most the last ``flush_seconds`` of steps; a resumed chain reads the file
    into memory (:meth:`load`) and continues from its last written step. The file's layout is
    emcee's own, so ``ChainFile`` and ``emcee.backends.HDFBackend`` read it.
    """

    def __init__(self, filename, name="mcmc", flush_seconds=1.0):
        super().__init__()
        self.file = ChainFile(str(filename), name=name)
        self.flush_seconds = float(flush_seconds)
        self._written, self._last_flush = 0, time.monotonic()

    def reset(self, nwalkers, ndim):
        super().reset(nwalkers, ndim)
        self.file.reset(nwalkers, ndim)
        self._written = 0

    def load(self) -> int:
        """Read the file's chain into memory; its number of steps."""
        f = self.file
        super().reset(*(int(v) for v in f.shape))
        self.iteration = self._written = int(f.iteration)
        self.chain, self.log_prob = f.get_chain(), f.get_log_prob()
        self.accepted = np.asarray(f.accepted, dtype=np.float64)
        self.random_state = f.random_state
        return self.iteration

    def grow(self, ngrow, blobs):
        if blobs is not None:
            raise FitError("the chain file does not store blobs")
        super().grow(ngrow, blobs)

    def save_step(self, state, accepted):
        super().save_step(state, accepted)
        if time.monotonic() - self._last_flush >= self.flush_seconds:
            self.flush()

    def flush(self):
        """Write the steps taken since the last write (one open of the file)."""
        self._last_flush = time.monotonic()
        n0, n1 = self._written, self.iteration
        if n1 <= n0:
            return
        with self.file.open("a") as f:
            g = f[self.file.name]
            for key in ("chain", "log_prob"):
                g[key].resize(n1, axis=0)
                g[key][n0:n1] = getattr(self, key)[n0:n1]
            g["accepted"][:] = self.accepted
            for i, v in enumerate(self.random_state or ()):
                g.attrs[f"random_state_{i}"] = v
            g.attrs["iteration"] = n1
        self._written = n1


@dataclass
class SampleResult:
    """Chain in the fit's coordinates, with its log density and convergence record."""

    chain: np.ndarray          # (steps, walkers, ndim)
    log_prob: np.ndarray       # (steps, walkers)
    acceptance: np.ndarray     # (walkers,)
    tau: np.ndarray            # (ndim,) last estimate (nan if not yet estimable)
    converged: bool
    steps: int
    resumed_from: int
    seconds: float
    nan_count: int
    backend_path: str | None
    moves: str = "stretch"
    adapt_steps: int = 0       # pilot of an adaptive move set (burn-in)
    stopped_by: str = "max_steps"   # "rule" (converged), "max_steps" or "max_seconds"
    #: per-step statistics of an HMC move (``energy``, ``n_steps``, ``step_size``, ``diverging``:
    #: (steps, walkers), NaN/False for steps without one: the pilot, or steps saved by an earlier
    #: call that this one resumed); empty for other move sets
    move_stats: dict = field(default_factory=dict)
    #: moves ``auto``: per phase it decided (this call's), the step, the move set picked and why
    #: (:class:`~pbrdf_fit.fit.moves.PilotAuto`); the last is the chain's after the pilot
    move_choice: list = field(default_factory=list)

    def burn_thin(self):
        return burn_thin(self.tau, self.steps, self.adapt_steps)


def burn_thin(tau, steps, adapt_steps):
    """(burn-in, thinning) of a chain of ``steps`` with pilot ``adapt_steps``: burn-in the pilot
    plus 2·max τ (at most half the chain after the pilot); thinning τ/2 (from the last τ
    estimate; robust defaults if none). The kept draws are those the run's convergence verdict
    judges (:func:`~pbrdf_fit.fit.diagnostics.convergence`)."""
    tau = np.asarray(tau, dtype=np.float64)
    tau = tau[np.isfinite(tau)]
    after = steps - adapt_steps
    if after <= 1:                      # stopped during the pilot: judge it like a plain chain
        after, pilot = steps, 0
    else:
        pilot = adapt_steps
    t = float(np.max(tau)) if tau.size else after / 50.0
    return pilot + min(int(2 * t), after // 2), max(1, int(0.5 * t))


@contextlib.contextmanager
def _deferred_interrupt():
    """Ctrl-C during sampling stops after the step in progress is saved (raised from the loop as
    ``KeyboardInterrupt``, never from inside the density); a second Ctrl-C stops at once."""
    flag = {"stop": False}
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum, frame):
        if flag["stop"]:
            signal.signal(signal.SIGINT, previous)
            raise KeyboardInterrupt
        flag["stop"] = True

    signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


def default_nwalkers(ndim: int) -> int:
    """The ensemble size when ``nwalkers`` is not given: 32, or 2·ndim + 2 when larger."""
    return max(32, 2 * int(ndim) + 2)


def initial_ball(objective, u_center, nwalkers, rng, scale=1e-3, max_tries=200):
    """``nwalkers`` feasible points (finite sampler density) in a small ball around ``u_center``.

    The ball is scaled per coordinate by the box width (or 1 when unbounded) and shrinks when too
    few proposals are feasible — the MAP of a constrained fit often sits on a constraint.
    """
    lo, hi = objective.space.bounds_u()
    width = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    pts = np.empty((0, u_center.size))
    s = scale
    for _ in range(max_tries):
        prop = u_center + s * width * rng.normal(size=(4 * nwalkers, u_center.size))
        prop = np.clip(prop, lo, hi)
        val, _ = objective.batch_logprob(prop)
        pts = np.vstack([pts, prop[np.isfinite(val)]])
        if len(pts) >= nwalkers:
            return pts[:nwalkers]
        s *= 0.5
    raise FitError(f"could not place {nwalkers} walkers at a finite posterior density around the "
                   f"MAP (found {len(pts)}); the MAP may be infeasible for the sampler's cheaper "
                   "constraint (raise sampler_order or margin)")


def sample_posterior(objective, u_map, *, nwalkers=None, max_steps=5000, check_every=100,
                     tau_factor=50.0, tau_rtol=0.02, r_hat_below=None, backend_path=None,
                     resume=True, seed=0, progress=True, init_scale=1e-3, moves="stretch",
                     adapt_steps=500, max_seconds=None, ess_above=None) -> SampleResult:
    """Sample the posterior of ``objective`` with emcee (see the module docstring); ``moves`` is a
    name in :data:`~pbrdf_fit.fit.moves.MOVES`, ``adapt_steps`` the pilot of an adaptive one;
    ``r_hat_below`` (e.g. 1.01) adds a rank-normalized split R-hat over the walkers, on the second
    half of the chain after the pilot, below it for every coordinate to the stopping rule;
    ``ess_above`` (e.g. 400) replaces the τ rule by the convergence rule itself: stop once, on
    the draws :func:`burn_thin` keeps (those the run's verdict judges), every coordinate's R-hat
    is below ``r_hat_below`` (1.01 when None) and its bulk ESS at least ``ess_above``;
    ``max_seconds`` (wall time of this call) ends sampling after the step in progress, like
    ``max_steps`` (:attr:`SampleResult.stopped_by` says which ended it).

    A move set with ``laplace_start`` (``independence_t``) starts its walkers from the Laplace
    approximation at ``u_map`` (:func:`~pbrdf_fit.fit.moves.laplace_ball`; the small ball
    ``init_scale`` where there is none); on a :class:`~pbrdf_fit.fit.blocks.BlockDensity` a
    ``blockwise`` move set moves and accepts each block on its own and needs 2 walkers per
    coordinate of the largest block, not of the whole problem."""
    ndim = objective.space.ndim
    try:
        schedule = MOVES[moves]
    except ModelError as e:
        raise FitError(f"sampler.moves: {e}") from e
    # a move set that works per block (fit.blocks) needs 2 walkers per coordinate of a block
    move_ndim = getattr(objective, "block_ndim", ndim) if schedule.blockwise else ndim
    nwalkers = int(nwalkers or default_nwalkers(move_ndim))
    if nwalkers < 2 * move_ndim:
        raise FitError(f"emcee needs at least 2·ndim = {2 * move_ndim} walkers, got {nwalkers}")
    rng = np.random.default_rng(seed)
    nan_count = [0]

    def log_prob(U):
        val, nan = objective.batch_logprob(U)
        nan_count[0] += int(np.count_nonzero(nan))
        return val

    adapt = int(adapt_steps) if schedule.adaptive else 0
    if schedule.adaptive and not 0 < adapt < max_steps:
        raise FitError(f"sampler.adapt_steps = {adapt_steps!r}: moves {moves!r} needs a pilot of "
                       f"at least 1 step and fewer than max_steps = {max_steps}")
    backend, start_state, done = emcee.backends.Backend(), None, 0
    if backend_path is not None:
        path = Path(backend_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        backend = BufferedChainFile(path, name="mcmc")
        if path.exists() and resume and _iterations(backend.file) > 0:
            if backend.file.shape != (nwalkers, ndim):
                raise FitError(f"{path}: saved chain has (walkers, ndim) = {backend.file.shape}, "
                               f"this fit needs {(nwalkers, ndim)}; use a new file or resume=False")
            done = backend.load()
        else:
            backend.reset(nwalkers, ndim)
    else:
        backend.reset(nwalkers, ndim)
    if done == 0:
        if schedule.laplace_start:
            start_state = laplace_ball(objective, np.asarray(u_map, float), nwalkers,
                                       np.random.RandomState(int(rng.integers(2**31))))
        if start_state is None:
            start_state = initial_ball(objective, np.asarray(u_map, float), nwalkers, rng,
                                       init_scale)
    t0 = time.perf_counter()
    deadline = None if max_seconds is None else t0 + float(max_seconds)
    converged, tau, stopped_by = False, np.full(ndim, np.nan), "max_steps"
    # phases end at each adaptation round and at max_steps; every phase's moves are rebuilt from
    # the saved chain before it, so a resumed chain gets the same ones
    edges = list(schedule.rounds(adapt)) + [max_steps]
    recorded = []                      # (first step, HMC move) per phase
    choices = []                       # moves "auto": what each phase from adapt/2 on runs
    with _deferred_interrupt() as interrupt, _flushed(backend):
        for k, until in enumerate(edges):
            if backend.iteration >= until:
                continue
            pilot = None if k == 0 else backend.get_chain()[:edges[k - 1]]
            serving, choice = schedule.resolve(pilot, objective, adapt)
            if choice is not None:
                choices.append(choice)
            move = serving.moves(pilot, objective)
            sampler = emcee.EnsembleSampler(nwalkers, ndim, log_prob, vectorize=True,
                                            backend=backend, moves=move)
            if start_state is not None:  # a fresh chain; a resumed one carries its random state
                sampler.random_state = np.random.RandomState(int(rng.integers(2**31))).get_state()
            state = start_state if start_state is not None else backend.get_last_sample()
            if hasattr(move, "stats"):
                recorded.append((backend.iteration, move))
            converged, tau, out_of_time = _run_chain(
                sampler, state, until - backend.iteration, progress, check_every, tau_factor,
                tau_rtol, ndim, interrupt, adapt, stop_early=until == max_steps,
                r_hat_below=r_hat_below, deadline=deadline, ess_above=ess_above,
                per_block=move_ndim < ndim)
            start_state = None
            if out_of_time:
                stopped_by = "max_seconds"
                break
    if converged:
        stopped_by = "rule"
    chain = backend.get_chain()
    move_stats = _move_stats(recorded, chain.shape[:2])
    if chain.shape[0] - adapt >= 2 * check_every and not np.all(np.isfinite(tau)):
        tau = autocorr_time(backend, adapt)
    return SampleResult(chain=chain, log_prob=backend.get_log_prob(),
                        acceptance=np.asarray(backend.accepted / max(backend.iteration, 1)),
                        tau=np.asarray(tau), converged=converged, steps=int(chain.shape[0]),
                        resumed_from=done, seconds=time.perf_counter() - t0,
                        nan_count=nan_count[0],
                        backend_path=None if backend_path is None else str(backend_path),
                        moves=moves, adapt_steps=adapt, stopped_by=stopped_by,
                        move_stats=move_stats, move_choice=choices)


@contextlib.contextmanager
def _flushed(backend):
    """Write a :class:`BufferedChainFile`'s last steps however sampling ends."""
    try:
        yield
    finally:
        if isinstance(backend, BufferedChainFile):
            backend.flush()


def _move_stats(recorded, shape) -> dict:
    """The HMC moves' per-step statistics laid out on the whole chain (steps, walkers)."""
    out = {}
    for first, move in recorded:
        st = move.stats()
        for k, v in st.items():
            if k not in out:
                out[k] = np.zeros(shape, bool) if v.dtype == bool else np.full(shape, np.nan)
            n = min(len(v), shape[0] - first)
            out[k][first:first + n] = v[:n]
    return out


def _run_chain(sampler, start_state, remaining, progress, check_every, tau_factor, tau_rtol, ndim,
               interrupt, discard=0, stop_early=True, r_hat_below=None, deadline=None,
               ess_above=None, per_block=False):
    """(stopping rule met, last τ, time budget ran out) of one phase of the chain."""
    tau_old = np.full(ndim, np.inf)
    tau = np.full(ndim, np.nan)
    # per block, the walkers need to span each block, not the joint space: emcee's check that
    # they are linearly independent in it (more walkers than coordinates) does not apply
    for _ in sampler.sample(start_state, iterations=remaining, progress=progress,
                            progress_kwargs={"desc": "emcee", "leave": False},
                            skip_initial_state_check=per_block):
        if interrupt["stop"]:          # this step is saved; stop here
            raise KeyboardInterrupt
        if deadline is not None and time.perf_counter() > deadline:
            return False, tau, True
        it = sampler.iteration
        if not stop_early or it % check_every or it - discard < check_every:
            continue
        tau = autocorr_time(sampler, discard)
        if ess_above is not None:      # the convergence rule itself, on the draws it judges
            r_hat, ess = _kept_diagnostics(sampler, tau, discard)
            if r_hat < (1.01 if r_hat_below is None else r_hat_below) and ess >= ess_above:
                return True, tau, False
            continue
        if np.all(np.isfinite(tau)) and np.all(tau * tau_factor < it - discard) \
                and np.all(np.abs(tau_old - tau) < tau_rtol * tau) \
                and (r_hat_below is None or _max_r_hat(sampler, discard) < r_hat_below):
            return True, tau, False
        tau_old = tau
    return False, tau, False


def _walkers_as_chains(steps):
    """An arviz dataset of a chain slice (steps, walkers, ndim), the walkers as chains (without
    arviz's layout guess, which warned at every check of a many-walker chain)."""
    import arviz as az

    from .diagnostics import walkers_as_chains_layout

    with walkers_as_chains_layout():
        return az.convert_to_dataset(np.transpose(steps, (1, 0, 2)))


def _max_r_hat(sampler, discard):
    """Largest rank-normalized split R-hat (arviz) over the walkers of the second half of the
    chain after ``discard`` steps."""
    import arviz as az

    chain = sampler.get_chain()
    kept = chain[discard + (chain.shape[0] - discard) // 2:]
    return float(np.max(az.rhat(_walkers_as_chains(kept))["x"].values))


def autocorr_time(source, discard) -> np.ndarray:
    """emcee's integrated autocorrelation time per coordinate of ``source`` (a sampler or a
    backend) after ``discard`` steps, without its RuntimeWarning: a coordinate that one walker
    kept constant over the window (a walker that never moved there) has a zero-variance series
    whose normalized autocorrelation is 0/0; its τ is NaN (no estimate), which the stopping rules
    read as not converged and :func:`burn_thin` leaves out."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.asarray(source.get_autocorr_time(discard=discard, tol=0), dtype=np.float64)


def _kept_diagnostics(sampler, tau, adapt_steps):
    """(largest R-hat, smallest bulk ESS) over the coordinates, the walkers as chains, on the
    draws :func:`burn_thin` keeps: what the run's convergence verdict will judge."""
    import arviz as az

    chain = sampler.get_chain()
    burn, thin = burn_thin(tau, chain.shape[0], adapt_steps)
    ds = _walkers_as_chains(chain[burn::thin])
    return (float(np.max(az.rhat(ds)["x"].values)),
            float(np.min(az.ess(ds, method="bulk")["x"].values)))


def _iterations(backend) -> int:
    try:
        return int(backend.iteration)
    except (KeyError, OSError, ValueError):  # a file without the group (e.g. from a crash at creation)
        return 0
