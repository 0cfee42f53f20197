"""Stokes-vector work of the renderer, with counters incremented where the work happens.

Only full-Stokes renders call these: an ``s0`` render never rotates a Stokes vector nor multiplies
a Mueller matrix (S0 is invariant under frame rotations and the mirror's M00 = 1, M01 = 0).
"""

from __future__ import annotations

import numpy as np

__all__ = ["MIRROR", "new_counts", "rotate", "apply_mueller", "dolp_aop"]

#: perfect mirror (conductor: rs = −1, rp = 1) in its own s/p frames (DESIGN §4)
MIRROR = np.diag([1.0, 1.0, -1.0, -1.0])


def new_counts() -> dict:
    """Fresh work counters (see :class:`pbrdf_fit.scene.render.SceneImages`)."""
    return {"brdf_evaluations": 0, "table_integrals": 0, "mueller_products": 0,
            "stokes_rotations": 0}


def rotate(stokes, eta, counts):
    """Rotate Stokes vectors ``(..., 4, n)`` by frame angles ``eta`` (n,) (see
    :func:`pbrdf_fit.scene.geometry.rotation_angle`); counts one rotation per vector."""
    c2, s2 = np.cos(2.0 * eta), np.sin(2.0 * eta)
    out = stokes.copy()
    out[..., 1, :] = c2 * stokes[..., 1, :] - s2 * stokes[..., 2, :]
    out[..., 2, :] = s2 * stokes[..., 1, :] + c2 * stokes[..., 2, :]
    counts["stokes_rotations"] += int(np.prod(stokes.shape[:-2], dtype=int) * stokes.shape[-1])
    return out


def apply_mueller(matrix, stokes, counts):
    """``matrix`` (4, 4) times each Stokes vector of ``(..., 4, n)``; counts one 4×4 product per
    vector."""
    counts["mueller_products"] += int(np.prod(stokes.shape[:-2], dtype=int) * stokes.shape[-1])
    return np.einsum("ij,...jn->...in", matrix, stokes)


def dolp_aop(stokes):
    """DoLP and AoP (radians, (−π/2, π/2]) of ``(..., 4, ...)`` Stokes images where S0 > 0.

    Returns ``(dolp, aop, defined)``; both are 0 where S0 ≤ 0 (``defined`` False), never NaN.
    """
    s0, s1, s2 = stokes[..., 0, :, :], stokes[..., 1, :, :], stokes[..., 2, :, :]
    defined = s0 > 0
    lin = np.hypot(s1, s2)
    dolp = np.where(defined, lin / np.where(defined, s0, 1.0), 0.0)
    aop = np.where(defined, 0.5 * np.arctan2(s2, s1), 0.0)
    return dolp, aop, defined
