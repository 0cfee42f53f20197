"""Comparison cases against NIST SCATMECH (through pySCATMECH), shared by the frozen-table generator
(make_scatmech_reference.py) and the tests.

Each case gives the SCATMECH model with its parameters, and the pbrdf_fit model + parameters that
must reproduce it. Parameter conversions (explicit, DESIGN §4):

* SCATMECH ``Gaussian_Slope_Distribution_Function`` parameter ``s`` (RMS surface slope) is the
  Beckmann α (our ``beckmann`` ``alpha = s``; our ``gaussian`` ``sigma = s/√2``).
* SCATMECH ``Smith_Shadow_Function`` parameter ``w`` is the one-axis RMS slope σ = α/√2, and SCATMECH
  multiplies each G1 by 1 − erfc(a)/2 (a = cot θ/α); the test divides that factor out.
* ``Maxwell_Beard_Shadow_Function`` ``Omega``, ``tau`` are radians, like ours.
* ``Lambertian_BRDF_Model`` / ``Diffuse_Subsurface_BRDF_Model`` ``reflectance`` is ρL / ρB.
"""

import math

LAMBDA = 0.532
SQRT2 = math.sqrt(2.0)

FRESNEL_INDICES = [1.5 + 0j, 1.2 + 7j, 3.0 + 0.5j]
TRANSMISSION_INDICES = [1.5, 1.33, 2.4]
FRESNEL_ANGLES_DEG = [0, 1, 5, 10, 20, 30, 40, 45, 50, 56.3, 60, 70, 75, 80, 85, 88, 89, 89.5, 89.9]


def _sdf(s):
    return {None: "Gaussian_Slope_Distribution_Function", "s": s}


def _facet(N, s):
    return dict(
        name=f"facet_N{N}_s{s}",
        scatmech=("Facet_BRDF_Model", dict(substrate=N, sdf=_sdf(s))),
        preset=("beckmann_smith", dict(shadowing="none")),
        params=dict(n=N.real, k=N.imag, alpha=s),
    )


def _ts(N, s):
    return dict(
        name=f"ts_N{N}_s{s}",
        scatmech=("Shadowed_Facet_BRDF_Model",
                  dict(substrate=N, sdf=_sdf(s), shadow={None: "Torrance_Sparrow_Shadow_Function"})),
        preset=("priest_germer", dict(shadowing="torrance_sparrow")),
        params=dict(n=N.real, k=N.imag, sigma=s / SQRT2),
    )


def _mb(N, s, omega, tau):
    return dict(
        name=f"mb_N{N}_s{s}_O{omega}_t{tau}",
        scatmech=("Shadowed_Facet_BRDF_Model",
                  dict(substrate=N, sdf=_sdf(s),
                       shadow={None: "Maxwell_Beard_Shadow_Function", "Omega": omega, "tau": tau})),
        preset=("beckmann_smith", dict(shadowing="maxwell_beard")),
        params=dict(n=N.real, k=N.imag, alpha=s, tau=tau, omega=omega),
    )


def _smith(N, s):
    return dict(
        name=f"smith_N{N}_s{s}",
        scatmech=("Shadowed_Facet_BRDF_Model",
                  dict(substrate=N, sdf=_sdf(s),
                       shadow={None: "Smith_Shadow_Function", "w": s / SQRT2})),
        preset=("beckmann_smith", dict(shadowing="smith_separable")),
        params=dict(n=N.real, k=N.imag, alpha=s),
        smith_extra_factor=True,
    )


def _lambert(rho):
    return dict(
        name=f"lambertian_{rho}",
        scatmech=("Lambertian_BRDF_Model",
                  dict(reflectance={None: "Table_Reflectance", "table": rho})),
        preset=("priest_germer", dict(bulk=("lambertian",))),
        params=dict(rho_L=rho),
        terms=("lambertian",),
    )


def _subsurface(n, rho):
    return dict(
        name=f"subsurface_n{n}_rho{rho}",
        scatmech=("Diffuse_Subsurface_BRDF_Model",
                  dict(substrate=complex(n), reflectance={None: "Table_Reflectance", "table": rho})),
        preset=("priest_germer", dict(bulk=("polarized_bulk",))),
        params=dict(n=n, rho_B=rho),
        terms=("polarized_bulk",),
        ratio_only=True,  # SCATMECH's coarse r_i: compare the ratio (DESIGN §4)
    )


BRDF_CASES = (
    [_facet(N, s) for N in (1.5 + 0j, 1.2 + 7j) for s in (0.05, 0.2, 0.5)]
    + [_ts(N, s) for N in (1.5 + 0j, 1.2 + 7j) for s in (0.1, 0.4)]
    + [_mb(N, 0.2, o, t) for N in (1.5 + 0j, 1.2 + 7j) for o, t in ((0.7, 0.25), (0.3, 0.1))]
    + [_smith(N, 0.3) for N in (1.5 + 0j, 1.2 + 7j)]
    + [_lambert(0.5)]
    + [_subsurface(1.5, 0.8), _subsurface(1.33, 0.5)]
)
CASES_BY_NAME = {c["name"]: c for c in BRDF_CASES}

# SCATMECH's facet Jones matrix divides by sin²(2β) and loses precision near exact backscatter
# (relative error ~1e-3 at 1e-4° from it, 2× at 1e-7°; ours is regular there, tested by continuity).
# Geometries closer than this to backscatter are excluded from the 1e-9 comparison.
BACKSCATTER_EXCLUSION_DEG = 2.0


def geometries(rng, n_random=240, n_inplane=40, max_deg=85.0):
    """Random geometries (θi, θr, φ) in radians, out-of-plane and in-plane, away from backscatter."""
    import numpy as np

    out = []
    while len(out) < n_random + n_inplane:
        ti, tr = np.radians(rng.uniform(0, max_deg, 2))
        if len(out) < n_random:
            ph = rng.uniform(-np.pi, np.pi)
        else:
            ph = 0.0 if rng.uniform() < 0.5 else np.pi
        ki = np.array([np.sin(ti), 0, -np.cos(ti)])
        kr = np.array([np.sin(tr) * np.cos(ph), np.sin(tr) * np.sin(ph), np.cos(tr)])
        if np.degrees(np.arccos(np.clip(-ki @ kr, -1, 1))) < BACKSCATTER_EXCLUSION_DEG:
            continue
        out.append((ti, tr, ph))
    return np.array(out)


def scatmech_brdf(case, geoms):
    """Evaluate a case with a live pySCATMECH: (n, 4, 4)."""
    import numpy as np
    from pySCATMECH.brdf import BRDF_Model

    name, pars = case["scatmech"]
    model = BRDF_Model(name, wavelength=LAMBDA, type=0, **pars)
    return np.array([np.array(model.MuellerBRDF(ti, tr, ph)) for ti, tr, ph in geoms])


def scatmech_fresnel(N, theta, kind):
    import numpy as np
    from pySCATMECH.fresnel import FilmStack, OpticalFunction

    stack, vac, sub = FilmStack(), OpticalFunction(1.0), OpticalFunction(complex(N))
    f = stack.R if kind == "R" else stack.T
    return np.array(f(theta, LAMBDA, vac, sub))
