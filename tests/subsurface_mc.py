"""Independent Monte Carlo of a semi-infinite Henyey–Greenstein half-space behind a smooth interface.

Plain numpy, no pbrdf_fit code: the reference for :mod:`pbrdf_fit.models.subsurface`.
The medium has extinction coefficient 1 (lengths in mean free paths), single-scattering albedo
ω, HG asymmetry g and real index n under a flat interface to air. Photons (unpolarized) enter
with weight T(θi) along the Snell-refracted direction, fly exponential free paths, scatter with
HG (weight × ω, absorption weighting), and at the interface escape with the unpolarized Fresnel
transmittance or reflect specularly (a random choice; total internal reflection beyond the
critical angle). Tallies, per incident irradiance 1:

* ``nee``: BRDF F00 at requested outgoing directions by next-event estimation: every scattering
  event at depth z with propagation direction u contributes
  w ω p(u·k_r')/(4π) · exp(−z/μr') · T(θr)/(n² μr'), split into first-order (the event is the
  photon's first scattering) and higher orders;
* ``escaped``: escaped weight (DHR), split the same way, and binned in (cos θr, |φ|) for
  direction-binned BRDF estimates;
* ``remaining``: weight still inside when ``max_events`` is reached (a bias bound for DHR).
"""

from __future__ import annotations

import numpy as np

__all__ = ["fresnel_t", "hg", "run"]


def fresnel_t(n, cos_out):
    """Unpolarized power transmittance of air → index n at external incidence cosine cos_out."""
    c0 = np.asarray(cos_out, dtype=float)
    s2 = 1.0 - c0 * c0
    c1 = np.sqrt(np.maximum(1.0 - s2 / (n * n), 0.0))
    rs = (c0 - n * c1) / (c0 + n * c1)
    rp = (n * c0 - c1) / (n * c0 + c1)
    return 1.0 - 0.5 * (rs * rs + rp * rp)


def hg(g, cos_t):
    """Henyey–Greenstein phase function normalized to ∫ p dΩ/(4π) = 1."""
    return (1.0 - g * g) / (1.0 + g * g - 2.0 * g * cos_t) ** 1.5


def _sample_hg(rng, g, size):
    u = rng.random(size)
    if abs(g) < 1e-6:
        return 2.0 * u - 1.0
    t = (1.0 - g * g) / (1.0 - g + 2.0 * g * u)
    return np.clip((1.0 + g * g - t * t) / (2.0 * g), -1.0, 1.0)


def _turn(ux, uy, uz, ct, rng):
    """Rotate unit vectors u by polar angle arccos(ct) and a uniform azimuth."""
    st = np.sqrt(np.maximum(1.0 - ct * ct, 0.0))
    ph = 2.0 * np.pi * rng.random(ux.shape)
    cp, sp = np.cos(ph), np.sin(ph)
    # orthonormal frame (a, b) ⊥ u without branching on |uz| → 1
    ax, ay, az = np.where(np.abs(uz) < 0.9, -uy, uz), np.where(np.abs(uz) < 0.9, ux, 0.0), \
        np.where(np.abs(uz) < 0.9, 0.0, -ux)
    an = np.sqrt(ax * ax + ay * ay + az * az)
    ax, ay, az = ax / an, ay / an, az / an
    bx, by, bz = uy * az - uz * ay, uz * ax - ux * az, ux * ay - uy * ax
    return (ct * ux + st * (cp * ax + sp * bx), ct * uy + st * (cp * ay + sp * by),
            ct * uz + st * (cp * az + sp * bz))


def run(n, omega, g, theta_i, directions=(), n_photons=200_000, seed=1, max_events=400,
        mu_edges=None, phi_edges=None):
    """Run the Monte Carlo. ``directions``: (θr, φ) pairs in radians for the NEE tallies.

    Returns a dict of tallies (see module docstring); each tally comes with its standard error
    (``*_se``) from the per-photon scores.
    """
    rng = np.random.default_rng(seed)
    N = int(n_photons)
    st_i = np.sin(theta_i) / n
    mu_i = np.sqrt(1.0 - st_i * st_i)
    ux, uy, uz = np.full(N, st_i), np.zeros(N), np.full(N, -mu_i)
    z = np.zeros(N)  # depth below the interface, ≥ 0
    w = np.full(N, fresnel_t(n, np.cos(theta_i)))
    order = np.zeros(N, dtype=int)
    alive = np.ones(N, dtype=bool)
    d = np.asarray(directions, dtype=float).reshape(-1, 2)
    st_r = np.sin(d[:, 0]) / n
    kx, ky, kz = st_r * np.cos(d[:, 1]), st_r * np.sin(d[:, 1]), np.sqrt(1.0 - st_r ** 2)
    t_r = fresnel_t(n, np.cos(d[:, 0]))
    nee = np.zeros((2, N, len(d)))  # [first order, higher orders] per photon
    esc = np.zeros((2, N))
    mu_edges = np.linspace(0, 1, 11) if mu_edges is None else np.asarray(mu_edges)
    phi_edges = np.linspace(0, np.pi, 7) if phi_edges is None else np.asarray(phi_edges)
    bins = np.zeros((2, len(mu_edges) - 1, len(phi_edges) - 1))
    bins_sq = np.zeros_like(bins)
    for _ in range(max_events):
        idx = np.nonzero(alive)[0]
        if idx.size == 0:
            break
        s = -np.log(rng.random(idx.size))
        znew = z[idx] - uz[idx] * s
        up = znew < 0.0
        # -- photons reaching the interface from below
        hit = idx[up]
        if hit.size:
            mu_int = uz[hit]
            s_ext2 = n * n * (1.0 - mu_int * mu_int)
            c_ext = np.sqrt(np.maximum(1.0 - s_ext2, 0.0))
            T = np.where(s_ext2 < 1.0, fresnel_t(n, c_ext), 0.0)
            out = rng.random(hit.size) < T
            gone = hit[out]
            k = (order[gone] > 1).astype(int)
            np.add.at(esc, (k, gone), w[gone])
            ce = c_ext[out]
            pe = np.abs(np.arctan2(uy[gone], ux[gone]))
            im = np.clip(np.searchsorted(mu_edges, ce) - 1, 0, len(mu_edges) - 2)
            ip = np.clip(np.searchsorted(phi_edges, pe) - 1, 0, len(phi_edges) - 2)
            np.add.at(bins, (k, im, ip), w[gone])
            np.add.at(bins_sq, (k, im, ip), w[gone] ** 2)
            alive[gone] = False
            back = hit[~out]
            z[back] = 0.0
            uz[back] = -uz[back]
        # -- photons scattering inside
        sc = idx[~up]
        z[sc] = znew[~up]
        if d.size:
            cos_t = ux[sc, None] * kx + uy[sc, None] * ky + uz[sc, None] * kz
            contrib = (w[sc, None] * omega * hg(g, cos_t) / (4 * np.pi)
                       * np.exp(-z[sc, None] / kz) * t_r / (n * n * kz))
            first = order[sc] == 0
            nee[0, sc[first]] += contrib[first]
            nee[1, sc[~first]] += contrib[~first]
        w[sc] *= omega
        order[sc] += 1
        ux[sc], uy[sc], uz[sc] = _turn(ux[sc], uy[sc], uz[sc], _sample_hg(rng, g, sc.size), rng)
    proj = 0.5 * np.diff(mu_edges ** 2)[:, None] * (2 * np.diff(phi_edges))[None, :]

    def mean_se(a):
        return a.mean(axis=1), a.std(axis=1, ddof=1) / np.sqrt(N)

    nee_m, nee_se = mean_se(nee)
    esc_m, esc_se = mean_se(esc)
    return dict(
        nee=nee_m, nee_se=nee_se, escaped=esc_m, escaped_se=esc_se,
        remaining=float(w[alive].sum() / N),
        binned=bins / (N * proj), binned_se=np.sqrt(bins_sq) / (N * proj),
        mu_edges=mu_edges, phi_edges=phi_edges,
    )
