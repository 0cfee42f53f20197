"""Forward-scattering subsurface term: a Henyey–Greenstein half-space behind a smooth interface.

The medium is semi-infinite and homogeneous, with its own real bulk index ``n_b`` (separate from
the facets' n, k), single-scattering albedo ``omega_b`` and HG asymmetry ``g_hg``. Light refracts
in through a flat interface (Fresnel transmission M_T(θi), Snell direction), scatters, and
refracts out (M_T(θr)). Primed cosines are the refracted ones, μ' = sqrt(1 − sin²θ/n_b²); lengths
are in mean free paths, so the extinction coefficient drops out of a semi-infinite medium.

    F = K(μi', μr', Θ) / n_b² · t(θr) t(θi)ᵀ,     t(θ) = ((Ts + Tp)/2, (Ts − Tp)/2, 0, 0)

(t is the first column of M_T; the scattering Mueller matrix is taken as p(Θ) diag(1, 0, 0, 0),
i.e. the volume depolarizes, so F = M_T(θr) diag(1,0,0,0) M_T(θi) K/n_b²; its emitted light is
p-polarized like SCATMECH's ``Diffuse_Subsurface_BRDF_Model``.) 1/n_b² is the radiance factor of
the exit refraction. The internal kernel K (sr⁻¹, a BRDF inside the medium) has three parts:

* single scattering (exact for this medium: the first-order reflection of a semi-infinite
  medium, Chandrasekhar, Radiative Transfer, 1960, behind a Fresnel interface as in Hanrahan &
  Krueger, SIGGRAPH 1993, here with the exit radiance factor 1/n_b² written out):
  K_ss = ω p(cos Θ) / (4π (μi' + μr')),  cos Θ = sin θi sin θr cos φ / n_b² − μi' μr',
  p the HG phase function normalized to ∫ p dΩ/4π = 1;
* multiple scattering, an energy-consistent separable approximation (documented choice):
  K_ms = M(μi') M(μr') / (π M̄),  M(μ) = max(A*(μ) − ω a(μ), 0),  M̄ = 2 ∫₀¹ M(μ) μ dμ,
  where a(μ) = ∫ p/(4π) μ''/(μ + μ'') dΩ'' (upper hemisphere) is the single-scattering albedo per
  unit ω, and A*(μ) = 1 − sqrt(1 − ω*) H*(μ) the exact plane albedo of the isotropic medium that
  the similarity relation (van de Hulst) assigns to (ω, g): ω* = ω (1 − g)/(1 − ω g); H* is
  Chandrasekhar's H-function for isotropic scattering at ω* (solved numerically, not Hapke's
  closed-form approximation). ∫ K_ms μ'' dΩ'' = M(μ), so the interface-free plane albedo is
  ω a + M = max(A*, ω a) ≤ 1 (= 1 at ω = 1);
* light reflected back in at the interface after the first pass (diffuse-loop approximation):
  K_fb = q(μi') q(μr') η / (π q_T),  q(μ) = A(μ) − e(μ) ≥ 0,  A = ω a + M,
  e(μ) = ω E(μ) + M(μ) m_T/(π M̄) the first-pass escaping fraction (E: as a but weighted by the
  transmittance out T'(μ'') over the escape cone μ'' > μc = sqrt(1 − 1/n_b²)), q the first-pass
  internally reflected fraction; m_T, α_T, q_T = 2π ∫_{μc}^1 (M, A, q) T' μ dμ, Ā = 2 ∫₀¹ A μ dμ
  and η = (α_T/π)/(1 − Ā + α_T/π) the escaping fraction of a diffuse loop (each pass: the
  medium returns Ā, α_T/π leaves). The q(μi') q(μr') form is the reciprocal one: light that left
  after an internal reflection would, reversed, be internally reflected on its first pass.
  ∫ K_fb T' μ'' dΩ'' = q(μi') η, so r_0 + |r⃗| = max(Ts, Tp)(θi) (e + q η)(μi') ≤ A(μi') ≤ 1:
  energy conservation holds in closed form for ω ≤ 1 (equality A = 1, η = 1 at ω = 1), up to
  the model's own quadrature of a and E (``ALBEDO_ORDER``): measured r_0 + |r⃗| ≤ 1 + 1e-9 for
  n_b ≥ 1.05, but up to 1 + 1.3e-5 at n_b = 1, θi → 90° (μ' → 0; a known limitation).

K is symmetric in (i, r) (cos Θ is invariant under i ↔ r, φ → −φ) and t(θr) t(θi)ᵀ is invariant
under Q(·)ᵀQ, so F is exactly reciprocal; F is a non-negative multiple of M_T D M_T, hence
realizable. Measured against the Monte Carlo of ``tests/subsurface_mc.py`` (table in
``tests/reference/subsurface_mc.csv``): K_ss agrees to MC error (|z| < 1, ~0.1 %); K_ms + K_fb
per direction within 3.7 % for g = 0 (n_b = 1: exact theory, DHR to 1e-4), but off by up to
+23 % (g = 0.7, ω = 0.9), −19…+53 % (g = −0.5) and −71…+115 % (g = −0.9, where the low orders of
a strong backscatterer keep a retro lobe that the separable form lacks); total DHR within 3.3 %
(g = 0) and 15.4 % (anisotropic, g = 0.7 worst). The similarity relation is the weak point for
moderate ω and |g|.

a(μ) is computed by :func:`escape_integral` in a scale variable of the HG peak (nodes graded
geometrically from the peak, so |g| → 1 costs nothing) with panels cut where the escape arc
opens and closes; H* by a damped fixed-point iteration on Gauss–Legendre nodes. All orders are
fixed (static shapes, jittable, differentiable).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np

from ..params import ParamSpec
from ..physics.geometry import COS_FLOOR, Geometry
from .terms import Term

__all__ = ["SubsurfaceHG", "hg_phase", "escape_integral", "h_function", "transmittances",
           "internal_kernel_parts", "albedos", "plane_albedos", "first_pass", "loop_escape",
           "ALBEDO_ORDER"]

_PI = math.pi
# nodes per panel axis for a(μ), E(μ) inside the model; measured errors (tests): a ≤ 4e-9 for
# μ ≥ 0.3 (n_b ≥ 1.05), ≤ 3.1e-7 for μ ≥ 0.1, ~5e-6 as μ → 0 (n_b = 1 at grazing); E ≤ 6e-7
ALBEDO_ORDER = 20
_H_NODES = 48  # Gauss–Legendre nodes on [0, 1] for H* and for M̄, Ā
_H_ITER = 48  # damped iterations; converged to < 1e-13 for every ω* ∈ [0, 1] (tests)


@lru_cache(maxsize=None)
def _gl01(n: int):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def hg_phase(g, cos_t):
    """Henyey–Greenstein phase function, ∫ p dΩ/(4π) = 1."""
    return (1.0 - g * g) / (1.0 + g * g - 2.0 * g * cos_t) ** 1.5


def sqrt0(x):
    """sqrt(max(x, 0)) with derivative 0 where x ≤ 1e-280 (double-where, STYLE 17).

    Used for the square roots that reach 0 inside the model: 1 − ω* at ω = 1, the cone cosine
    μc at n_b = 1, μ' at grazing with n_b = 1, sin Θ at Θ = 0, π and the cone edge. There the
    one-sided derivative of the root is infinite; 0 is returned instead (a subgradient choice),
    so gradients stay finite and meaningful (no 1e150 spikes from a floored root)."""
    pos = x > 1e-280
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, x, 1.0)), 0.0)


def _small(g):
    """(|g| < 1e-12, g with those entries replaced by 0.5): double-where guard for the g → 0
    limits (0.5 keeps atanh finite in the unused branch, so its derivative is not NaN)."""
    tiny = jnp.abs(g) < 1e-12
    return tiny, jnp.where(tiny, 0.5, g)


def _hg_map(g, v):
    """cos Θ and the weight (p/2) |d cos Θ/dv| for the scale variable v ∈ [0, 1].

    s = sqrt(1 + g² − 2g cos Θ) runs geometrically, s = (1 − g)^{1−v} (1 + g)^v (v = 0: cos Θ = 1,
    v = 1: cos Θ = −1), so the HG peak (width 1 − |g|) and its tail get the same resolution for
    every g. 1 + cos Θ = (1 + g + s)(1 + g)(−expm1(−2(1 − v) atanh g))/(2g), weight
    (1 − g²) atanh(g)/(g s) (its g → 0 limits: cos Θ = 1 − 2v, weight 1).
    """
    tiny, gs = _small(g)
    at = jnp.arctanh(gs)
    s = jnp.exp((1.0 - v) * jnp.log1p(-g) + v * jnp.log1p(g))
    e = jnp.where(tiny, 2.0 * (1.0 - v), -jnp.expm1(-2.0 * (1.0 - v) * at) / gs)
    ct = jnp.clip((1.0 + g + s) * (1.0 + g) * e / 2.0 - 1.0, -1.0, 1.0)
    weight = (1.0 - g * g) * jnp.where(tiny, 1.0, at / gs) / s
    return ct, weight


def _hg_v(g, ct):
    """Inverse of :func:`_hg_map`: v = ln(s/(1 − g))/(2 atanh g) (g → 0: (1 − ct)/2)."""
    tiny, gs = _small(g)
    s = jnp.sqrt(1.0 + g * g - 2.0 * g * ct)
    num = jnp.log1p(2.0 * g * (1.0 - ct) / ((s + 1.0 - g) * (1.0 - g)))
    return jnp.clip(jnp.where(tiny, 0.5 * (1.0 - ct), num / (2.0 * jnp.arctanh(gs))), 0.0, 1.0)


def ratio0(num, den):
    """num/den, and 0 (value and derivative) where den ≤ 1e-200: M̄ → 0 (ω = 0) and q_T → 0
    (n_b = 1, no internal reflection), where the numerators vanish faster (double-where)."""
    pos = den > 1e-200
    return jnp.where(pos, num / jnp.where(pos, den, 1.0), 0.0)


def transmittances(n, c_out, c_in):
    """((Ts + Tp)/2, (Ts − Tp)/2) of a real-index interface from the two cosines (regular at 0).

    Ts = 4 n c0 c1/(c0 + n c1)², Tp = 4 n c0 c1/(n c0 + c1)²: the power transmittances of
    :func:`~pbrdf_fit.physics.fresnel.transmission_mueller` with c0 outside, c1 inside; both 0
    where either denominator is ≤ 1e-200 (both cosines ~0: grazing at n = 1). One guard for both
    (double-where): written as two ``ratio0`` it made the escape integral E three times slower
    (NIST PTFE's 16-walker E at 96 cosines: 27–32 ms against 8–10 ms; values agree to 4e-16).
    """
    d_s = (c_out + n * c_in) ** 2
    d_p = (n * c_out + c_in) ** 2
    ok = (d_s > 1e-200) & (d_p > 1e-200)
    h = 2.0 * n * c_out * c_in
    r_s, r_p = 1.0 / jnp.where(ok, d_s, 1.0), 1.0 / jnp.where(ok, d_p, 1.0)
    return jnp.where(ok, h * (r_s + r_p), 0.0), jnp.where(ok, h * (r_s - r_p), 0.0)


def _safe_arccos(c):
    inside = jnp.abs(c) < 1.0
    return jnp.where(inside, jnp.arccos(jnp.where(inside, c, 0.0)), jnp.where(c >= 1.0, 0.0, _PI))


def escape_integral(mu0, g, order, n=None):
    """∫ p/(4π) w(μ) μ/(μ + μ0) dΩ over internal upward directions μ > μc.

    The photon travels down with direction cosine −μ0 and scatters once (HG, asymmetry g). With
    ``n`` None: w = 1, μc = 0 (a(μ0), the single-scattering albedo per unit ω). With index
    ``n``: w = unpolarized Fresnel transmittance out, μc = sqrt(1 − 1/n²) (the escape cone);
    ω t0(θi) times this is the first-row r_0 of K_ss / n² · t tᵀ. In cos Θ and ψ (azimuth about
    the incident direction) the upward z-component is μ = −μ0 ct + s0 st cos ψ; the escape
    arc |ψ| < ψc opens at Θ1 = π − θc − θ0 and becomes the full circle at Θ2 = π − θc + θ0
    (θ0 ≤ θc always inside). Panels in the scale variable v of :func:`_hg_map`: [Θ2, π] full
    circle (v − v2 ∝ x²); [Θ1, Θ2] partial arc (smoothstep in v for the square-root edges). In ψ,
    ψ = ψc(1 − (1 − x)⁴) (ψc = π on the full circle), which grades nodes into the arc edge where
    μ/(μ + μ0) has a layer of width μ0 and w a √ edge. ``order`` nodes per axis and panel; mu0 and g broadcast.
    """
    x, w = _gl01(order)
    X, W = jnp.asarray(x)[:, None], jnp.asarray(w)[:, None]
    mu0 = jnp.asarray(mu0)[..., None, None]
    g = jnp.asarray(g)[..., None, None]
    s0 = sqrt0(1.0 - mu0 * mu0)
    if n is None:
        mu_c, s_c = 0.0, 1.0
    else:
        nn = jnp.asarray(n)[..., None, None]
        mu_c = sqrt0(1.0 - 1.0 / (nn * nn))
        s_c = 1.0 / nn
    ct1 = s_c * s0 - mu_c * mu0  # cos Θ1 = −cos(θc + θ0)
    ct2 = -(mu_c * mu0 + s_c * s0)  # cos Θ2 = −cos(θc − θ0)
    v1, v2 = _hg_v(g, ct1), _hg_v(g, ct2)  # v1 ≤ v2

    def weight(mu):
        # μ/(μ + μ0) is 0/0 where μ = μ0 = 0 (grazing incidence at n = 1: μ0 = 0, μc = 0, and
        # the full circle collapses onto μ = 0 with zero weight); 0 there, not NaN
        w_mu = ratio0(mu, mu + mu0)
        if n is None:
            return w_mu
        c_out = sqrt0(jnp.maximum(1.0 - nn * nn * (1.0 - mu * mu), 0.0))
        return transmittances(nn, c_out, jnp.maximum(mu, 0.0))[0] * w_mu

    # v nodes of both panels in one array (one graph): [v2, 1] full circle (v − v2 ∝ x²: the
    # weight's √ edge where the circle touches the cone), [v1, v2] partial arc (smoothstep for the
    # square-root edges at both ends)
    S = X * X * (3.0 - 2.0 * X)
    dS = 6.0 * X * (1.0 - X) * W
    v = jnp.concatenate([v2 + (1.0 - v2) * X * X, v1 + (v2 - v1) * S], -2)
    dv = jnp.concatenate([(1.0 - v2) * 2.0 * X * W, (v2 - v1) * dS], -2)
    ct, wv = _hg_map(g, v)
    st = sqrt0(1.0 - ct * ct)
    A, B = -mu0 * ct, s0 * st
    # ψ = ψc t: on the full circle ψc = π and cos ψ is a constant table; the arc's edge ψc and
    # cos ψ are computed on the arc's rows only (an arccos and a cos at every node of both panels
    # cost most of NIST PTFE's log posterior: with the separate call for a in albedos(), its
    # value + gradient at 0.532 µm went from 84 to 10 ms)
    t = 1.0 - (1.0 - x) ** 4
    dt = jnp.asarray(4.0 * (1.0 - x) ** 3 * w)
    Aa, Ba = A[..., order:, :], B[..., order:, :]
    big = Ba > 1e-300
    c = jnp.where(big, (mu_c - Aa) / jnp.where(big, Ba, 1.0), jnp.where(Aa > mu_c, -1.0, 1.0))
    psi_arc = _safe_arccos(jnp.clip(c, -1.0, 1.0))
    psi_c = jnp.concatenate([jnp.full(jnp.shape(psi_arc), _PI), psi_arc], -2)
    full_shape = jnp.shape(psi_arc)[:-1] + (order,)
    cos_psi = jnp.concatenate([jnp.broadcast_to(jnp.asarray(np.cos(_PI * t)), full_shape),
                               jnp.cos(psi_arc * jnp.asarray(t))], -2)
    mu = jnp.maximum(A + B * cos_psi, mu_c)
    return jnp.sum(weight(mu) * dt * psi_c / _PI * (wv * dv), axis=(-2, -1))


def h_function(omega, mu):
    """Chandrasekhar's H(μ) for isotropic scattering at albedo ω ∈ [0, 1] (ω broadcasts with μ).

    Fixed point of 1/H(μ) = sqrt(1 − ω) + (ω/2) ∫₀¹ μ' H(μ')/(μ + μ') dμ' on ``_H_NODES``
    Gauss–Legendre nodes, damped by a geometric mean (H ← sqrt(H · G(H))), which converges at
    ω = 1 too (the plain iteration oscillates there); then the Nyström extension to ``mu``.
    """
    x, w = _gl01(_H_NODES)
    X, W = jnp.asarray(x), jnp.asarray(w)
    om = jnp.asarray(omega)
    root = sqrt0(1.0 - om)
    kern = W * X / (X[:, None] + X)  # (node, node')

    def step(_, h):
        G = 1.0 / (root[..., None] + 0.5 * om[..., None] * (h @ kern.T))
        return jnp.sqrt(h * G)

    H = jax.lax.fori_loop(0, _H_ITER, step, jnp.ones(jnp.shape(om) + (_H_NODES,)))
    mu = jnp.asarray(mu)
    return 1.0 / (root + 0.5 * om * jnp.sum(W * X * H / (mu[..., None] + X), axis=-1))


def albedos(n, omega, g, mu, order):
    """(a, E, M, A) at internal cosines μ (everything broadcasting): a and E (the escape integral
    without and with the interface), M and A as in the module docstring (one H* evaluation).
    a is E at n = 1, but its own call skips the transmittance at every node (measured on NIST
    PTFE's log posterior + gradient: 7–10 ms, against 26–28 ms with a and E stacked in one call
    at n = 1 and n_b)."""
    shape = jnp.broadcast_shapes(*(jnp.shape(v) for v in (n, omega, g, mu)))
    a, M, A = plane_albedos(omega, g, mu, order)
    E = escape_integral(jnp.broadcast_to(mu, shape), jnp.broadcast_to(g, shape), order,
                        n=jnp.broadcast_to(n, shape))
    return a, E, M, A


def plane_albedos(omega, g, mu, order):
    """(a, M, A) of :func:`albedos` (no interface: no E) at internal cosines μ.

    H* is solved once per (ω, g), at their own shape, and extended to every μ (broadcast to the
    cosines first, the fixed point ran once per cosine: 16 walkers at NIST PTFE's 46 data
    angles, 8.7 ms against 0.44 ms)."""
    shape = jnp.broadcast_shapes(*(jnp.shape(v) for v in (omega, g, mu)))
    a = escape_integral(jnp.broadcast_to(mu, shape), jnp.broadcast_to(g, shape), order)
    om_s = omega * (1.0 - g) / (1.0 - omega * g)
    A_star = 1.0 - sqrt0(1.0 - om_s) * h_function(om_s, mu)
    M = jnp.maximum(A_star - omega * a, 0.0)
    return a, M, omega * a + M


def _cone_nodes(n, order):
    """Internal cosines μ = μc + (1 − μc) x² on the escape cone and the weights of
    2π ∫_{μc}^1 · T'(μ) μ dμ (T' has a √ edge at μc); n carries a trailing node axis."""
    x, w = _gl01(order)
    X, W = jnp.asarray(x), jnp.asarray(w)
    mu_c = sqrt0(1.0 - 1.0 / (n * n))
    mu = mu_c + (1.0 - mu_c) * X * X
    c_out = sqrt0(jnp.maximum(1.0 - n * n * (1.0 - mu * mu), 0.0))
    T = transmittances(n, c_out, mu)[0]
    return mu, 2.0 * _PI * T * mu * (1.0 - mu_c) * 2.0 * X * W


def _fraction(m, Mbar):
    return ratio0(m, _PI * Mbar)


def internal_kernel_parts(n, omega, g, order=ALBEDO_ORDER, n_cone=None):
    """Parameter-only constants (M̄, m_T, Ā, α_T, q_T) of the module docstring, ``_H_NODES`` nodes
    each (part of the model's definition). With ``n_cone``, also (m_T, q_T) at ``n_cone`` cone
    nodes, q from the model's m_T (used by the hemispherical rule). The extra cone nodes are a
    separate call on top of the model's own: inside one jitted density (likelihood + bound) the
    model's part is then the same computation twice, which XLA computes once (checked: the cost
    analysis of NIST PTFE's density is the same with the constants computed once and passed)."""
    x, w = _gl01(_H_NODES)
    n_, om, gg = (jnp.asarray(v)[..., None] for v in (n, omega, g))
    mu_t, w_t = _cone_nodes(n_, _H_NODES)
    # a, M, A on both node sets; E (the costly integrand: a transmittance per node) on the cone
    # only, where q_T needs it (stacked on both, its unused half cost 60% of this function:
    # 16 PTFE walkers 22-41 ms -> 15 ms, the gradient 0.22 -> 0.11 s, values bit for bit)
    nodes = jnp.concatenate([jnp.broadcast_to(jnp.asarray(x), jnp.shape(mu_t)), mu_t], -1)
    a, M, A = plane_albedos(om, gg, nodes, order)
    E = escape_integral(mu_t, jnp.broadcast_to(gg, jnp.shape(mu_t)), order,
                        n=jnp.broadcast_to(n_, jnp.shape(mu_t)))
    k = _H_NODES
    mu = jnp.asarray(x)
    Mbar = 2.0 * jnp.sum(M[..., :k] * mu * w, axis=-1)
    Abar = 2.0 * jnp.sum(A[..., :k] * mu * w, axis=-1)
    m_T = jnp.sum(M[..., k:] * w_t, axis=-1)
    a_T = jnp.sum(A[..., k:] * w_t, axis=-1)
    frac = _fraction(m_T, Mbar)[..., None]
    q_T = jnp.sum(jnp.maximum(A[..., k:] - (om * E + M[..., k:] * frac), 0.0) * w_t, axis=-1)
    out = (Mbar, m_T, Abar, a_T, q_T)
    if n_cone is not None:
        mu_o, w_o = _cone_nodes(n_, n_cone)
        a2, E2, M2, A2 = albedos(n_, om, gg, mu_o, order)
        q2 = jnp.maximum(A2 - (om * E2 + M2 * frac), 0.0)
        out += (jnp.sum(M2 * w_o, axis=-1), jnp.sum(q2 * w_o, axis=-1))
    return out


def first_pass(n, omega, g, mu, order, Mbar, m_T):
    """(M, q) at internal cosines μ: q = max(A − e, 0) = max(ω (a − E) + M (1 − m_T/(π M̄)), 0),
    the first pass's internally reflected fraction (A − e ≥ 0 exactly; the max absorbs round-off)."""
    a, E, M, A = albedos(n, omega, g, mu, order)
    return M, jnp.maximum(omega * (a - E) + M * (1.0 - _fraction(m_T, Mbar)), 0.0)


def loop_escape(Abar, a_T):
    """η = (α_T/π)/(1 − Ā + α_T/π): escaping fraction of the diffuse internal-reflection loop."""
    return a_T / _PI / (1.0 - Abar + a_T / _PI)


@dataclass(frozen=True)
class SubsurfaceHG(Term):
    """Subsurface single + multiple scattering of an HG half-space with its own index (module doc).

    Parameters: ``n_b`` bulk (real) index ≥ 1, ``omega_b`` single-scattering albedo in [0, 1],
    ``g_hg`` HG asymmetry in (−1, 1) (> 0 forward). All dimensionless. Requires a lossless
    interface; it does not share the facet term's n, k.
    """

    order: int = ALBEDO_ORDER
    name: str = "subsurface_hg"
    parameter_heavy = True

    @property
    def params(self):
        return (
            ParamSpec("n_b", "1", 1.0, math.inf, doc="bulk (volume) refractive index, real, ≥ 1"),
            ParamSpec("omega_b", "1", 0.0, 1.0, doc="single-scattering albedo of the bulk"),
            ParamSpec("g_hg", "1", -1.0, 1.0, lower_open=True, upper_open=True,
                      doc="Henyey–Greenstein asymmetry ⟨cos Θ⟩ of the bulk (> 0 forward)"),
        )

    def angle_part(self, p: dict, theta):
        """(M, q) of one direction θ (radians): the costly per-direction factor of the kernel
        (escape integrals at the internal cosine). A fit whose data repeat few distinct angles
        computes it once per distinct angle and passes it to :meth:`components` as ``parts``."""
        n, om, gg = p["n_b"], p["omega_b"], p["g_hg"]
        s = jnp.sin(theta)
        mu = sqrt0(1.0 - s * s / (n * n))
        Mbar, m_T, _, _, _ = internal_kernel_parts(n, om, gg, self.order)
        return first_pass(n, om, gg, mu, self.order, Mbar, m_T)

    def kernel_parts(self, g: Geometry, p: dict, parts=None):
        """(K_ss, K_ms, K_fb) of the module docstring (internal kernels, sr⁻¹) and the cosines
        (c_i, μi', c_r, μr'). ``parts``: ((M, q) at θi, (M, q) at θr) from :meth:`angle_part`,
        computed elsewhere (the same values; saves the escape integrals per row)."""
        n, om, gg = p["n_b"], p["omega_b"], p["g_hg"]
        n2 = n * n
        ci, cr = jnp.maximum(g.ci, 0.0), jnp.maximum(g.cr, 0.0)
        mi = sqrt0(1.0 - g.si * g.si / n2)
        mr = sqrt0(1.0 - g.sr * g.sr / n2)
        cos_t = g.si * g.sr * g.cp / n2 - mi * mr
        k_ss = om * hg_phase(gg, cos_t) / (4.0 * _PI * jnp.maximum(mi + mr, COS_FLOOR))
        Mbar, m_T, Abar, a_T, q_T = internal_kernel_parts(n, om, gg, self.order)
        if parts is None:
            M2, q2 = first_pass(n, om, gg, jnp.stack(jnp.broadcast_arrays(mi, mr)), self.order,
                                Mbar, m_T)
        else:
            (Mi, qi), (Mr, qr) = parts
            M2, q2 = (Mi, Mr), (qi, qr)
        k_ms = ratio0(M2[0] * M2[1], _PI * Mbar)
        k_fb = ratio0(q2[0] * q2[1], q_T) * loop_escape(Abar, a_T)
        return (k_ss, k_ms, k_fb), (ci, mi, cr, mr)

    def transmitted(self, K, cosines, n):
        """Sparse Mueller elements of K/n² · t(θr) t(θi)ᵀ."""
        ci, mi, cr, mr = cosines
        ti0, ti1 = transmittances(n, ci, mi)
        tr0, tr1 = transmittances(n, cr, mr)
        K = K / (n * n)
        return {(0, 0): K * tr0 * ti0, (0, 1): K * tr0 * ti1,
                (1, 0): K * tr1 * ti0, (1, 1): K * tr1 * ti1}

    def components(self, g: Geometry, p: dict, parts=None) -> dict:
        (k_ss, k_ms, k_fb), cosines = self.kernel_parts(g, p, parts)
        return self.transmitted(k_ss + k_ms + k_fb, cosines, p["n_b"])
