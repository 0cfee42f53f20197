"""Sampling a posterior that factorizes by wavelength: one density per block, moves per block.

When no free coordinate is shared across wavelengths (:func:`~pbrdf_fit.fit.separable.is_separable`),
the sampler's density is a product over wavelengths, π(u) = Πⱼ πⱼ(uⱼ): the prior is one factor
per coordinate, every goniometer row and sphere value belongs to one wavelength, and so does
every constraint row. :class:`BlockDensity` evaluates it as that product, each factor the
one-wavelength problem's own sampler density (its bound offsets, DHR order and walls), and
remembers each point's factors so that a move can accept or reject every block on its own.

For an independence proposal this is the difference between converging and not: a joint
proposal is accepted only when every block's part is, so its acceptance is the product of the
blocks' (on NIST PTFE's four lines, 0.4 per block is 0.03 jointly). :class:`BlockIndependence`
draws every block from its own t and accepts block by block; :class:`BlockStretch` is emcee's
stretch move with a stretch factor and an acceptance test per block. Each updates block j by a
πⱼ-invariant kernel, so their product leaves π invariant: the chain is exact, and it mixes as the
slowest block alone, at the cost per step of one joint density evaluation.
"""

from __future__ import annotations

from collections import OrderedDict

import emcee
import numpy as np

__all__ = ["BlockDensity", "BlockIndependence", "BlockStretch", "CACHE_ROWS", "walls_of"]

#: points whose per-block factors :class:`BlockDensity` remembers (the last evaluated)
CACHE_ROWS = 65536


def walls_of(density):
    """A density's linearized constraints (its ``walls()``: x₀, g₀, ∇g), or None without them."""
    walls = getattr(density, "walls", None)
    return None if walls is None else walls()


class BlockDensity:
    """The sampler density Πⱼ πⱼ(u[index[j]]) of per-block densities (each with ``space``,
    ``batch_logprob``, ``batch_smooth_logprob`` and ``walls``) in the joint ``space``.

    :meth:`batch_logprob` sums the blocks' log densities in a fixed order (so a total assembled
    by a move from remembered factors is the same number) and records them per point:
    :meth:`factors` returns them without evaluating again."""

    def __init__(self, space, index, blocks):
        self.space = space
        self.index = [np.asarray(i, dtype=np.int64) for i in index]
        self.blocks = list(blocks)
        self.block_ndim = max(len(i) for i in self.index)
        self._cache = OrderedDict()

    def _evaluate(self, U):
        U = np.atleast_2d(np.asarray(U, dtype=np.float64))
        parts, nan = [], np.zeros(len(U), bool)
        for idx, d in zip(self.index, self.blocks):
            v, bad = d.batch_logprob(U[:, idx])
            parts.append(np.asarray(v, dtype=np.float64))
            nan |= np.asarray(bad, bool)
        F = np.column_stack(parts)
        self.remember(U, F)
        return F, nan

    def remember(self, U, F):
        """Record the factors F (n, blocks) of the points U (n, ndim): a move that accepts some
        blocks of a proposal and not others knows the mixed point's factors without evaluating."""
        for row, f in zip(np.asarray(U, dtype=np.float64), F):
            key = row.tobytes()
            self._cache[key] = np.array(f, dtype=np.float64)
            self._cache.move_to_end(key)
        while len(self._cache) > CACHE_ROWS:
            self._cache.popitem(last=False)

    @staticmethod
    def total(F):
        """The joint log density of per-block factors F (n, blocks)."""
        return np.sum(F, axis=1)

    def batch_logprob(self, U):
        F, nan = self._evaluate(U)
        return self.total(F), nan

    def factors(self, U):
        """Per-block log densities (n, blocks) at the rows of ``U``, remembered or evaluated."""
        U = np.atleast_2d(np.asarray(U, dtype=np.float64))
        out = np.empty((len(U), len(self.blocks)))
        miss = []
        for i, row in enumerate(U):
            f = self._cache.get(row.tobytes())
            if f is None:
                miss.append(i)
            else:
                out[i] = f
        if miss:
            out[miss] = self._evaluate(U[miss])[0]
        return out

    def batch_smooth_logprob(self, U):
        return self._smooth(U, "batch_smooth_logprob")

    def smooth_logprob_points(self, U):
        return self._smooth(U, "smooth_logprob_points")

    def _smooth(self, U, method):
        U = np.atleast_2d(np.asarray(U, dtype=np.float64))
        val, grad = np.zeros(len(U)), np.zeros(U.shape)
        for idx, d in zip(self.index, self.blocks):
            v, g = getattr(d, method)(U[:, idx])
            val = val + v
            grad[:, idx] = g
        return val, grad

    def walls(self):
        """The blocks' walls in joint coordinates: (x₀, g₀, ∇g) with ∇g zero off each block."""
        parts = [(idx, walls_of(d)) for idx, d in zip(self.index, self.blocks)]
        parts = [(idx, w) for idx, w in parts if w is not None]
        if not parts:
            return None
        x0 = np.zeros(self.space.ndim)
        g0, jac = [], []
        for idx, (xb, gb, jb) in parts:
            x0[idx] = xb
            full = np.zeros((len(gb), self.space.ndim))
            full[:, idx] = jb
            g0.append(gb)
            jac.append(full)
        return x0, np.concatenate(g0), np.vstack(jac)


class _BlockMove(emcee.moves.Move):
    """A move whose proposal changes every block and whose acceptance test is per block, from
    the :class:`BlockDensity` factors of the current and the proposed points."""

    def __init__(self, density):
        self.density = density

    def _accept(self, model, x, lp_x, q, factors):
        """(coordinates, log densities, moved) of walkers at ``x`` (their log density ``lp_x``)
        after the per-block test of the proposals ``q`` with log proposal ratios ``factors``
        (n, blocks)."""
        d = self.density
        model.compute_log_prob_fn(q)                    # the joint call: evaluates and records
        new, old = d.factors(q), d.factors(x)
        with np.errstate(invalid="ignore"):
            diff = new - old + factors                  # NaN (−inf − −inf) is a rejection
        acc = np.log(model.random.rand(*diff.shape)) < diff
        out = x.copy()
        for b, idx in enumerate(d.index):
            out[np.ix_(acc[:, b], idx)] = q[np.ix_(acc[:, b], idx)]
        moved = acc.any(axis=1)
        mixed = np.where(acc, new, old)
        d.remember(out[moved], mixed[moved])
        lp = np.where(moved, d.total(mixed), lp_x)
        return out, lp, moved


class BlockIndependence(_BlockMove):
    """Every block drawn from its own independence proposal (``proposals[j]``, with ``draw`` and
    ``log_q`` in the block's coordinates: :class:`~pbrdf_fit.fit.moves.IndependenceT`), each
    accepted on its own."""

    def __init__(self, density, proposals):
        super().__init__(density)
        self.proposals = list(proposals)

    def propose(self, model, state):
        x = state.coords
        q = x.copy()
        factors = np.empty((len(x), len(self.proposals)))
        for b, (idx, prop) in enumerate(zip(self.density.index, self.proposals)):
            new = prop.draw(len(x), model.random)
            bad = ~np.all(np.isfinite(new), axis=1)     # a t draw far out in a log coordinate
            new[bad] = x[np.ix_(bad, idx)]
            with np.errstate(invalid="ignore"):
                factors[:, b] = np.where(bad, -np.inf, prop.log_q(x[:, idx]) - prop.log_q(new))
            q[:, idx] = new
        coords, lp, moved = self._accept(model, x, state.log_prob, q, factors)
        return emcee.State(coords, log_prob=lp, random_state=state.random_state), moved


class BlockStretch(_BlockMove):
    """emcee's stretch move (Goodman & Weare; ``a`` = 2) with its own stretch factor z and its
    own acceptance test per block: each half of the ensemble moves along lines to walkers of the
    other half, block j by zⱼ with the factor (dⱼ − 1) log zⱼ."""

    def __init__(self, density, a=2.0):
        super().__init__(density)
        self.a = float(a)

    def propose(self, model, state):
        d = self.density
        n = len(state.coords)
        if n < 2 * d.block_ndim:
            raise RuntimeError(f"a block stretch move needs at least 2·{d.block_ndim} walkers, "
                               f"got {n}")
        coords, lp = state.coords.copy(), np.array(state.log_prob, dtype=np.float64)
        moved = np.zeros(n, bool)
        inds = np.arange(n) % 2
        model.random.shuffle(inds)
        for split in (0, 1):
            s1 = inds == split
            x, others = coords[s1], coords[~s1]
            m = len(x)
            z = ((self.a - 1.0) * model.random.rand(m, len(d.index)) + 1.0) ** 2 / self.a
            pick = model.random.randint(len(others), size=(m, len(d.index)))
            q = x.copy()
            factors = np.empty((m, len(d.index)))
            for b, idx in enumerate(d.index):
                c = others[pick[:, b]][:, idx]
                q[:, idx] = c - (c - x[:, idx]) * z[:, b:b + 1]
                factors[:, b] = (len(idx) - 1.0) * np.log(z[:, b])
            new, lp_new, mv = self._accept(model, x, lp[s1], q, factors)
            coords[s1], lp[s1] = new, lp_new
            moved[s1] = mv
        return emcee.State(coords, log_prob=lp, random_state=state.random_state), moved
