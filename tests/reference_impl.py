"""Independent numpy reference of the specular term in the DESIGN §4 rotation form.

F_spec = D G R(−ηr) M_R(β; N) R(ηi) / (4 cos θi cos θr), with explicit vectors, s_l = unit(h × k_i)
and the Fresnel formula with c1 = sqrt(1 − sin²β/N²). Written without any pbrdf_fit code so that
the package's dyadic closed form is checked against a second derivation.
"""

import numpy as np


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def fresnel_mr(N, c0):
    c1 = np.sqrt(1 - (1 - c0**2) / N**2 + 0j)
    rs = (c0 - N * c1) / (c0 + N * c1)
    rp = (N * c0 - c1) / (N * c0 + c1)
    Rs, Rp, X = abs(rs) ** 2, abs(rp) ** 2, rp * np.conj(rs)
    M = np.zeros(np.shape(c0) + (4, 4))
    M[..., 0, 0] = M[..., 1, 1] = (Rs + Rp) / 2
    M[..., 0, 1] = M[..., 1, 0] = (Rs - Rp) / 2
    M[..., 2, 2] = M[..., 3, 3] = X.real
    M[..., 2, 3] = -X.imag
    M[..., 3, 2] = X.imag
    return M


def rot(eta):
    c, s = np.cos(2 * eta), np.sin(2 * eta)
    R = np.zeros(np.shape(eta) + (4, 4))
    R[..., 0, 0] = R[..., 3, 3] = 1
    R[..., 1, 1] = R[..., 2, 2] = c
    R[..., 1, 2] = s
    R[..., 2, 1] = -s
    return R


def specular_rotation_form(N, ti, tr, ph, D, G=1.0):
    """D: callable of tan²θh. Returns (..., 4, 4)."""
    ti, tr, ph = np.broadcast_arrays(*map(np.asarray, (ti, tr, ph)))
    ki = np.stack([np.sin(ti), 0 * ti, -np.cos(ti)], -1)
    kr = np.stack([np.sin(tr) * np.cos(ph), np.sin(tr) * np.sin(ph), np.cos(tr)], -1)
    z = np.array([0, 0, 1.0])
    si = unit(np.cross(z, ki))
    pi_ = np.cross(ki, si)
    sr = unit(np.cross(z, kr))
    pr = np.cross(kr, sr)
    h = unit(kr - ki)
    cb = -np.sum(h * ki, -1)
    sl = unit(np.cross(h, ki))
    eta_i = np.arctan2(np.sum(sl * pi_, -1), np.sum(sl * si, -1))
    eta_r = np.arctan2(np.sum(sl * pr, -1), np.sum(sl * sr, -1))
    t2 = (h[..., 0] ** 2 + h[..., 1] ** 2) / h[..., 2] ** 2
    M = rot(-eta_r) @ fresnel_mr(N, cb) @ rot(eta_i)
    scale = D(t2) * G / (4 * np.cos(ti) * np.cos(tr))
    return scale[..., None, None] * M


def brute_force_first_row(model, params, theta_i, s, n):
    """r_0, r_1 by a product Gauss–Legendre rule in (μ = cos θr, φ) with breakpoints around the
    specular lobe (width ~6 s in θ; in φ, 16 s max(cos θi, 2s)/sin θi and four times that) — the
    scheme of reference/make_scatmech_dhr.py with the azimuthal width made grazing-aware, applied
    to pbrdf_fit values. Independent of the package's
    half-vector rule. Returns (r0, r1)."""
    import pbrdf_fit as pf

    ti = float(theta_i)
    lo, hi = max(ti - 6 * s, 0.0), min(ti + 6 * s, np.pi / 2)
    mu_edges = sorted({0.0, np.cos(hi), np.cos(lo), 1.0})
    mus, wmus = [], []
    for a, b in zip(mu_edges[:-1], mu_edges[1:]):
        if b > a:
            x, w = np.polynomial.legendre.leggauss(n)
            mus.append(0.5 * (b - a) * x + 0.5 * (a + b))
            wmus.append(0.5 * (b - a) * w)
    mu, wmu = np.concatenate(mus), np.concatenate(wmus)
    # azimuthal lobe width ≈ 2 cos β · s / sin θr (cos β = cos θi at specular; narrow at grazing)
    d = np.pi if ti < 1e-9 else min(np.pi, 16 * s * max(np.cos(ti), 2 * s) / np.sin(ti))
    edges = sorted({0.0, np.pi, *(x for x in (d, 4 * d) if x < np.pi)})
    phs, wphs = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        x, w = np.polynomial.legendre.leggauss(2 * n)
        phs.append(0.5 * (b - a) * x + 0.5 * (a + b))
        wphs.append(0.5 * (b - a) * w)
    ph, wph = np.concatenate(phs), 2 * np.concatenate(wphs)
    tr = np.arccos(mu)
    F = np.asarray(pf.mueller_brdf(model, params, ti, tr[:, None], ph[None, :]))
    W = (mu * wmu)[:, None] * wph[None, :]
    return np.sum(F[..., 0, 0] * W), np.sum(F[..., 0, 1] * W)
