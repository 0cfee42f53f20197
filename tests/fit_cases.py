"""Synthetic goniometer tables from a known truth (for inject-recover tests of the fit)."""

import numpy as np
import pandas as pd

import pbrdf_fit as pf


def geometry(n_ti=3, n_tr=6, phis=(0.0, 45.0, 135.0, 180.0)):
    rows = [(ti, tr, ph) for ti in np.linspace(15, 65, n_ti) for tr in np.linspace(5, 75, n_tr)
            for ph in phis]
    return np.array(rows)


def synthetic_table(model, params, wavelength, rng, geo=None, rel=0.03, m_sigma=0.01, elements=()):
    """A canonical table: F00 with log-normal noise `rel`, chosen elements with additive noise."""
    geo = geometry() if geo is None else geo
    ti, tr, ph = np.deg2rad(geo.T)
    F = np.asarray(pf.mueller_brdf(model, params, ti, tr, ph, wavelength))
    f = F[:, 0, 0]
    t = pd.DataFrame({"wavelength_um": wavelength, "theta_i_deg": geo[:, 0], "phi_i_deg": 180.0,
                      "theta_r_deg": geo[:, 1], "phi_r_deg": geo[:, 2], "phi_deg": geo[:, 2],
                      "f00": f * np.exp(rng.normal(0, rel, f.size)), "f00_sigma": 0.0})
    t["f00_sigma"] = rel * t["f00"]
    for e in elements:
        i, j = int(e[1]), int(e[2])
        t[e] = F[:, i, j] / f + rng.normal(0, m_sigma, f.size)
        t[f"{e}_sigma"] = m_sigma
    t["source_line"] = np.arange(len(t)) + 1
    t["source_file"] = "synthetic"
    return t


# a glossy GGX coat over a white Lambertian base: r0 + |r⃗| rises from ~0.83 at normal incidence
# to its limit at grazing, where the constraint is active at the MAP; the small angles are far
GLOSSY = ("ggx_smith", dict(bulk=("lambertian",)))
GLOSSY_TRUTH = dict(n=1.5, k=0.05, alpha=0.3, rho_L=0.8)
GLOSSY_PRIORS = dict(n={"prior": "uniform", "lower": 1.2, "upper": 2.2},
                     k={"prior": "uniform", "lower": 0.0, "upper": 0.3},
                     alpha={"prior": "log_uniform", "lower": 0.02, "upper": 1.0},
                     rho_L={"prior": "uniform", "lower": 0.0, "upper": 1.0})


def glossy_fit(priors=GLOSSY_PRIORS, **options):
    """(objective, MAP u) of the glossy coat at 0.6328 µm with three Mueller elements, the bound
    on, ``options`` (LikelihoodOptions keys) over order 8 / sampler order 4 and no DHR."""
    from pbrdf_fit.fit import LikelihoodOptions, Objective, ParameterSpace, fit_data
    from pbrdf_fit.fit.optimize import find_map

    model = pf.model(GLOSSY[0], **GLOSSY[1])
    table = synthetic_table(model, GLOSSY_TRUTH, 0.6328, np.random.default_rng(5), rel=0.02,
                            elements=("m01", "m22", "m23"))
    data = fit_data(table)
    obj = Objective(model, ParameterSpace(model, data.wavelengths, priors), data,
                    LikelihoodOptions(**{"dhr": "none", "order": 8, "sampler_order": 4, **options}))
    mp = find_map(obj, n_starts=1, seed=0)
    assert mp.feasible
    return obj, np.asarray(mp.u)


# DESIGN §7's glossy paint: the fit tests' reference case
PAINT = ("priest_germer", dict(bulk=("lambertian",)))
PAINT_TRUTH = dict(n=1.52, k=0.01, sigma=0.15, rho_L=0.6)
PAINT_PRIORS = dict(n={"prior": "uniform", "lower": 1.2, "upper": 2.2},
                    k={"prior": "uniform", "lower": 0.0, "upper": 0.3},
                    sigma={"prior": "log_uniform", "lower": 0.02, "upper": 1.0, "shared": True},
                    rho_L={"prior": "uniform", "lower": 0.0, "upper": 1.0})


def two_wavelength_paint(options, dhr=(0.55, 0.7), priors=PAINT_PRIORS):
    """The synthetic paint at two wavelengths (roughness shared under PAINT_PRIORS), with a lab
    DHR at each: an :class:`~pbrdf_fit.fit.Objective` with ``options`` (LikelihoodOptions keys)."""
    from pbrdf_fit.fit import LikelihoodOptions, Objective, ParameterSpace, fit_data

    rng = np.random.default_rng(11)
    model = pf.model(PAINT[0], **PAINT[1])
    table = pd.concat([synthetic_table(model, PAINT_TRUTH, wl, rng) for wl in (0.5, 0.6328)])
    data = fit_data(table)
    data = type(data)(**{**data.__dict__, "dhr": np.asarray(dhr), "dhr_sigma": np.array([0.02, 0.02]),
                         "dhr_theta_i": float(np.deg2rad(8.0))})
    space = ParameterSpace(model, data.wavelengths, priors)
    return Objective(model, space, data, LikelihoodOptions(**options))
