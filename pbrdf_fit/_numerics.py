"""Guarded arithmetic: the one place where a floor under a denominator is written.

After jax-md's ``util.safe_mask``: a ``jnp.where`` that guards a singular value must guard the
*operand* too, or the unused branch still produces NaN gradients (``where`` differentiates both
branches). Every guarded division in the fit goes through these helpers; each call site names the
floor it uses and why.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = ["safe_mask", "safe_denominator", "F00_FLOOR"]

#: F00 below this is treated as zero when it divides (normalized elements m_ij = F_ij/F00).
#: Not 0: d(F_ij/f)/df = −F_ij/f² and f² underflows to 0 for f < ~1e-154 (a narrow lobe far
#: from its peak), which gave inf · 0 = NaN gradients (stability sweep, issue #9).
F00_FLOOR = 1e-150


def safe_mask(mask, fn, operand, placeholder=0.0):
    """``fn(operand)`` where ``mask``, ``placeholder`` elsewhere; ``fn`` never sees a masked-out
    value, so neither the value nor the gradient of the other branch can be NaN."""
    masked = jnp.where(mask, operand, 1.0)
    return jnp.where(mask, fn(masked), placeholder)


def safe_denominator(x, floor=F00_FLOOR):
    """``x`` where ``x > floor``, 1 elsewhere: a divisor that is never 0 nor sub-floor."""
    return jnp.where(x > floor, x, 1.0)
