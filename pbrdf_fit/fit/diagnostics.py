"""arviz InferenceData and convergence / posterior-predictive diagnostics of a sampled fit.

Groups: ``posterior`` (natural values; per-wavelength parameters carry a ``wavelength`` dimension),
``log_likelihood`` (pointwise, per observation), ``posterior_predictive`` (model + the documented
noise, per observation), ``observed_data``, ``sample_stats`` (log density). Walkers are the chains
(emcee's walkers are not independent, so R-hat is an approximate check; ESS and MCSE come from
arviz on the thinned chain).
"""

from __future__ import annotations

import contextlib
import warnings

import arviz as az
import numpy as np

__all__ = ["bfmi", "to_inference_data", "posterior_draws", "convergence", "posterior_predictive_check",
           "kept_draws", "walkers_as_chains_layout"]


@contextlib.contextmanager
def walkers_as_chains_layout():
    """Silence arviz's "more chains than draws" guess inside the block: our arrays are laid out
    explicitly (the walkers as chains), and a thinned chain of many walkers has fewer draws per
    walker than walkers (NIST PTFE: 32 walkers at 16–25 kept draws each)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="More chains", category=UserWarning)
        yield


def _posterior_dict(space, X):
    """Natural values X (chains, draws, ndim) → {parameter: (chains, draws[, nλ])}."""
    out, dims = {}, {}
    for p in space.model.parameter_names:
        idx = [i for i, e in enumerate(space.entries) if e.param == p]
        if not idx:
            continue
        if space.entries[idx[0]].wl_index is None:
            out[p] = X[..., idx[0]]
        else:
            out[p] = X[..., idx]
            dims[p] = ["wavelength"]
    return out, dims


def to_inference_data(objective, sample, max_draws=1000, seed=0) -> az.InferenceData:
    """Build the InferenceData of a :class:`~pbrdf_fit.fit.sample.SampleResult`.

    ``posterior`` and ``sample_stats`` hold every kept draw (after burn-in and thinning: the draws
    :func:`convergence` judges, so ``az.rhat``/``az.ess`` on them reproduce the report), and
    ``warmup_posterior``/``warmup_sample_stats`` the burn-in (the pilot of an adaptive move set
    included), thinned alike. ``sample_stats``: ``lp`` (log density) and ``accepted`` (the walker
    moved at that step: for these Metropolis-type moves a rejected proposal leaves it in place);
    with HMC also ``energy`` (for ``az.bfmi`` / ``az.plot_energy``), ``n_steps``, ``step_size``
    and ``diverging`` (NaN / False on steps without an HMC trajectory, e.g. resumed ones).
    ``log_likelihood``, ``posterior_predictive`` and ``observed_data`` are per observation, so
    they hold a documented selection of at most ``max_draws`` draws: every ``step``-th kept draw,
    their ``draw`` coordinate naming which (attribute ``selection``). The root attributes name the
    inference library (emcee), its version and the move set.
    """
    import emcee

    from .._version import __version__

    space, data = objective.space, objective.data
    burn, thin = sample.burn_thin()
    chain = np.swapaxes(sample.chain, 0, 1)                    # (chains, steps, ndim)
    logp = np.swapaxes(sample.log_prob, 0, 1)
    moved = np.concatenate([np.zeros_like(logp[:, :1], dtype=bool),
                            np.any(chain[:, 1:] != chain[:, :-1], axis=-1)], axis=1)
    keep, warm = slice(burn, None, thin), slice(0, burn, thin)
    U, lp, acc = chain[:, keep], logp[:, keep], moved[:, keep]
    nc, nd = U.shape[:2]
    natural = lambda V: np.asarray(space.natural(V.reshape(-1, V.shape[-1]))).reshape(V.shape)  # noqa: E731
    posterior, dims = _posterior_dict(space, natural(U))
    step = max(1, int(np.ceil(nc * nd / max_draws)))
    sel = np.arange(0, nd, step)
    flat = U[:, sel].reshape(nc * sel.size, -1)
    pw, (f, m) = objective.pointwise_predict_batch(flat)
    loglik = {"f00": pw["f00"].reshape(nc, sel.size, -1)}
    obs_dims = {"f00": ["obs"]}
    observed = {"f00": data.f00}
    rng = np.random.default_rng(seed)
    rel = data.f00_sigma / data.f00 if objective.options.f00_residual == "log" else None
    if rel is not None:
        f_rep = f * np.exp(rng.normal(size=f.shape) * rel)
    else:
        f_rep = f + rng.normal(size=f.shape) * data.f00_sigma
    predictive = {"f00": f_rep.reshape(nc, sel.size, -1)}
    if "elements" in pw and data.elements:
        loglik["elements"] = pw["elements"].reshape(nc, sel.size, *data.m.shape)
        m_rep = m + rng.normal(size=m.shape) * data.m_sigma
        predictive["elements"] = m_rep.reshape(nc, sel.size, *data.m.shape)
        observed["elements"] = np.where(data.m_mask, data.m, np.nan)
        obs_dims["elements"] = ["obs", "element"]
    if "dhr" in pw:
        loglik["dhr"] = pw["dhr"].reshape(nc, sel.size, -1)
        observed["dhr"] = data.dhr
        obs_dims["dhr"] = ["wavelength"]
    coords = {"wavelength": data.wavelengths, "obs": np.arange(data.n_rows),
              "element": list(data.elements)}
    attrs = {"inference_library": "emcee", "inference_library_version": emcee.__version__,
             "creation_library": "pbrdf_fit", "creation_library_version": __version__,
             "moves": sample.moves, "burn_in": int(burn), "thin": int(thin)}
    with walkers_as_chains_layout():
        # an HMC move's statistics (energy, n_steps, step_size, diverging), walkers as chains
        hmc = {k: np.swapaxes(v, 0, 1) for k, v in getattr(sample, "move_stats", {}).items()}
        idata = az.from_dict(posterior=posterior,
                             sample_stats={"lp": lp, "accepted": acc,
                                           **{k: v[:, keep] for k, v in hmc.items()}},
                             coords=coords, dims=dims)
        for group in ("posterior", "sample_stats"):
            getattr(idata, group).attrs.update(attrs)
        if burn > 0:
            wpost, _ = _posterior_dict(space, natural(chain[:, warm]))
            idata.add_groups(warmup_posterior=az.from_dict(posterior=wpost, coords=coords,
                                                           dims=dims).posterior,
                             warmup_sample_stats=az.from_dict(
                                 sample_stats={"lp": logp[:, warm], "accepted": moved[:, warm],
                                               **{k: v[:, warm] for k, v in hmc.items()}}
                             ).sample_stats)
        per_obs = az.from_dict(log_likelihood=loglik, posterior_predictive=predictive,
                               observed_data=observed, coords={**coords, "draw": sel},
                               dims=obs_dims)
    selection = f"every {step}th kept draw ({sel.size} of {nd} per chain)"
    for group in ("log_likelihood", "posterior_predictive"):
        ds = getattr(per_obs, group)
        ds.attrs.update(attrs, selection=selection)
        idata.add_groups({group: ds})
    idata.add_groups(observed_data=per_obs.observed_data)
    return idata


def bfmi(energy) -> np.ndarray:
    """E-BFMI per chain of an energy array (chains, draws): Σ(E_n − E_{n−1})² / Σ(E_n − Ē)² over
    the finite values (Betancourt 2016; below 0.3 the momenta explore the energy levels poorly).
    NaN for a chain with fewer than 3 finite energies."""
    out = []
    for e in np.atleast_2d(np.asarray(energy, float)):
        e = e[np.isfinite(e)]
        v = np.sum((e - e.mean()) ** 2) if e.size >= 3 else 0.0
        out.append(np.sum(np.diff(e) ** 2) / v if v > 0 else np.nan)
    return np.asarray(out)


def kept_draws(sample):
    """Chain and log density after burn-in and thinning, (draws, walkers, …)."""
    burn, thin = sample.burn_thin()
    return sample.chain[burn::thin], sample.log_prob[burn::thin]


def posterior_draws(objective, sample) -> az.InferenceData:
    """Every kept draw of a :class:`~pbrdf_fit.fit.sample.SampleResult` (after burn-in and
    thinning, not capped like :func:`to_inference_data`'s), as a posterior-only InferenceData:
    what :func:`convergence` should judge."""
    space = objective.space
    U = np.swapaxes(kept_draws(sample)[0], 0, 1)                    # (chains, draws, ndim)
    X = np.asarray(space.natural(U.reshape(-1, U.shape[-1]))).reshape(U.shape)
    posterior, dims = _posterior_dict(space, X)
    with walkers_as_chains_layout():
        return az.from_dict(posterior=posterior, coords={"wavelength": objective.data.wavelengths},
                            dims=dims)


def convergence(idata) -> dict:
    """R-hat, bulk/tail ESS and MCSE of the mean per posterior variable (and wavelength); judge
    all kept draws (:func:`posterior_draws`), not a capped subset."""
    out = {}
    rhat, ess_b, ess_t, mcse = (az.rhat(idata), az.ess(idata, method="bulk"),
                                az.ess(idata, method="tail"), az.mcse(idata))
    for name in idata.posterior.data_vars:
        vals = [np.atleast_1d(np.asarray(x[name])) for x in (rhat, ess_b, ess_t, mcse)]
        wl = idata.posterior[name].coords.get("wavelength")
        for k in range(vals[0].size):
            label = name if wl is None else f"{name}@{float(wl[k]):g}"
            out[label] = {"r_hat": float(vals[0][k]), "ess_bulk": float(vals[1][k]),
                          "ess_tail": float(vals[2][k]), "mcse_mean": float(vals[3][k])}
    return out


def _nanquantile0(a, qs):
    """``np.nanquantile(a, qs, axis=0)`` (linear method) in one sort: numpy's own loops over every
    column in Python (3.6 s for 14,400 columns of 120 draws; this takes milliseconds). Columns with
    no finite value give NaN."""
    s = np.sort(a, axis=0)                       # NaN sorts last
    n = np.sum(~np.isnan(a), axis=0)
    out = []
    for q in qs:
        pos = q * np.maximum(n - 1, 0)
        lo = np.floor(pos).astype(int)
        hi = np.minimum(lo + 1, np.maximum(n - 1, 0))
        v_lo = np.take_along_axis(s, lo[None], axis=0)[0]
        v_hi = np.take_along_axis(s, hi[None], axis=0)[0]
        out.append(np.where(n > 0, v_lo + (pos - lo) * (v_hi - v_lo), np.nan))
    return out


def posterior_predictive_check(idata, level=0.9) -> dict:
    """Fraction of observations inside the central ``level`` predictive interval (≈ level if the
    model and its noise are adequate), per observed group; and the χ²-type Bayesian p-value."""
    out = {}
    lo_q, hi_q = 0.5 - level / 2, 0.5 + level / 2
    for name in idata.posterior_predictive.data_vars:
        pred = np.asarray(idata.posterior_predictive[name])
        obs = np.asarray(idata.observed_data[name])
        flat = pred.reshape(-1, *obs.shape)
        lo, hi = _nanquantile0(flat, [lo_q, hi_q])
        ok = np.isfinite(obs)
        inside = (obs >= lo) & (obs <= hi)
        mean = flat.mean(0)
        sd = flat.std(0) + 1e-300
        chi_obs = np.nansum(np.where(ok, ((obs - mean) / sd) ** 2, 0.0))
        chi_rep = np.nansum(np.where(ok, ((flat - mean) / sd) ** 2, 0.0), axis=tuple(range(1, flat.ndim)))
        out[name] = {"coverage": float(inside[ok].mean()), "level": level,
                     "p_value": float(np.mean(chi_rep >= chi_obs)), "n": int(ok.sum())}
    return out
