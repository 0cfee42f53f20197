"""Scattering geometry in the SCATMECH convention (DESIGN §3–§4).

Macro normal z. Incident propagation vector k_i = (sin θi, 0, −cos θi); scattered
k_r = (sin θr cos φ, sin θr sin φ, cos θr); φ = 0 is the forward (specular) side.

Beam bases s = unit(z × k), p = k × s, written in closed form from (θ, φ) so that beams along z
(θ = 0) take their limit value instead of 0/0:

* incident:  s_i = (0, 1, 0),          p_i = (cos θi, 0, sin θi)
* scattered: s_r = (−sin φ, cos φ, 0),  p_r = (−cos θr cos φ, −cos θr sin φ, sin θr)

(at θr = 0 the scattered basis is the θr → 0⁺ limit along azimuth φ).

Half-angle geometry: the unnormalised half vector H = k_r − k_i has |H| = 2 cos β, so
cos β = |H|/2 is exact everywhere including exact backscatter (β = 0), and sin β = |k_r + k_i|/2
is accurate near backscatter; cos θh = H_z/|H| and tan²θh = (H_x² + H_y²)/H_z², exactly 0 at the
specular direction.

Clamps (documented where used): cosines of θi, θr enter denominators through
:func:`safe_cos`, floored at ``COS_FLOOR`` = 1e-12 (θ within 1e-12 rad of grazing), so that
θ = π/2 gives large but finite values and gradients.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

__all__ = [
    "COS_FLOOR",
    "Geometry",
    "geometry",
    "safe_cos",
    "beam_bases",
    "facet_rotation_angles",
    "safe_sqrt",
]

COS_FLOOR = 1e-12


def safe_sqrt(x):
    """sqrt(x) for x ≥ 0 whose derivative stays finite at x = 0 (adds 1e-300 under the root)."""
    return jnp.sqrt(jnp.maximum(x, 0.0) + 1e-300)


def safe_cos(c):
    """Cosine floored at ``COS_FLOOR`` for use in denominators (grazing clamp)."""
    return jnp.maximum(c, COS_FLOOR)


class Geometry(NamedTuple):
    """Trigonometry and half-angle quantities of one (θi, θr, φ) configuration (arrays)."""

    ci: object  # cos θi
    si: object  # sin θi
    cr: object  # cos θr
    sr: object  # sin θr
    cp: object  # cos φ
    sp: object  # sin φ
    hx: object  # unnormalised half vector H = k_r − k_i
    hy: object
    hz: object
    cos_beta: object  # cos β = |H| / 2 (β: local incidence angle on the facet)
    sin_beta: object  # sin β = |k_r + k_i| / 2 (accurate near exact backscatter, β → 0)
    cos_th: object  # cos θh = H_z / |H|
    tan2_th: object  # tan² θh


def _trig(theta_i, theta_r, phi):
    return (jnp.cos(theta_i), jnp.sin(theta_i), jnp.cos(theta_r), jnp.sin(theta_r),
            jnp.cos(phi), jnp.sin(phi))


def _trig_once(theta_i, theta_r, phi):
    """The six cosines and sines, computed once per geometry.

    XLA:CPU fuses elementwise producers into every consumer, duplicating them: the Mueller
    elements are built in about eight fused loops, and each would evaluate all six sines and
    cosines again (removing that made the facet presets 1.8–2.1× faster, issue #9). A
    ``lax.cond`` is a boundary that XLA neither fuses across nor simplifies away when its
    predicate is data; both branches are the same function, so the predicate (any θi < 0 among
    the first element) does not affect the result. Under ``vmap`` with batched angles the cond
    becomes a select of two identical values, which XLA folds back to the plain computation.
    """
    pred = jnp.any(jnp.ravel(theta_i)[:1] < 0.0)
    return jax.lax.cond(pred, _trig, _trig, theta_i, theta_r, phi)


def geometry(theta_i, theta_r, phi) -> Geometry:
    """Compute :class:`Geometry` for angles in radians (broadcasting)."""
    ci, si, cr, sr, cp, sp = _trig_once(theta_i, theta_r, phi)
    hx = sr * cp - si
    hy = sr * sp
    hz = cr + ci
    hxy2 = hx * hx + hy * hy
    h2 = hxy2 + hz * hz
    hnorm = jnp.sqrt(jnp.maximum(h2, 4.0 * COS_FLOOR**2))
    cos_beta = jnp.minimum(0.5 * hnorm, 1.0)
    hz_safe = jnp.maximum(hz, COS_FLOOR)
    cos_th = hz_safe / hnorm
    tan2_th = hxy2 / (hz_safe * hz_safe)
    # |k_r + k_i|² = 4 sin²β, from components that vanish together at backscatter (no 1 − cos²)
    gx, gy, gz = sr * cp + si, sr * sp, cr - ci
    sin_beta = 0.5 * safe_sqrt(gx * gx + gy * gy + gz * gz)
    return Geometry(ci, si, cr, sr, cp, sp, hx, hy, hz, cos_beta, sin_beta, cos_th, tan2_th)


def beam_bases(g: Geometry):
    """Return ``(k_i, s_i, p_i, k_r, s_r, p_r)`` as 3-tuples of arrays (DESIGN §3)."""
    zero = jnp.zeros_like(g.ci)
    one = jnp.ones_like(g.ci)
    k_i = (g.si, zero, -g.ci)
    s_i = (zero, one, zero)
    p_i = (g.ci, zero, g.si)
    k_r = (g.sr * g.cp, g.sr * g.sp, g.cr)
    s_r = (-g.sp, g.cp, jnp.zeros_like(g.cp))
    p_r = (-g.cr * g.cp, -g.cr * g.sp, g.sr)
    return k_i, s_i, p_i, k_r, s_r, p_r


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    return (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def facet_rotation_angles(g: Geometry):
    """Facet rotation angles (ηi, ηr) of DESIGN §4.

    The facet s-axis is s_l = unit(h × k_i); ηi = atan2(s_l·p_i, s_l·s_i) and
    ηr = atan2(s_l·p_r, s_l·s_r). Undefined at exact backscatter (h ∥ k_i), where any value is
    returned; the model itself does not use these angles (it uses the non-singular dyadic form in
    :mod:`pbrdf_fit.models.terms`), they are provided for reference implementations and reports.
    """
    k_i, s_i, p_i, _, s_r, p_r = beam_bases(g)
    h = (g.hx, g.hy, g.hz)
    s_l = _cross(h, k_i)
    eta_i = jnp.arctan2(_dot(s_l, p_i), _dot(s_l, s_i))
    eta_r = jnp.arctan2(_dot(s_l, p_r), _dot(s_l, s_r))
    return eta_i, eta_r
