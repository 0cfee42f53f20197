"""``fit``: data → pre-flight checks → MAP (nlopt) → posterior (emcee) → diagnostics → suitability.

Everything that can be wrong with the inputs (no data, a wavelength without data, a parameter
without prior, a prior excluding the start, a NaN likelihood, infeasible constraints) raises a
:class:`~pbrdf_fit.errors.FitError` before the optimizer or the sampler starts.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .._io_util import write_text_atomic
from .._json import jsonable as _jsonable
from ..checks.suitability import run_suitability
from ..errors import FitError, ModelError
from ..models import Model
from ..models import model as build_model
from .data import fit_data, lab_dhr_at
from .diagnostics import bfmi, convergence, kept_draws, posterior_predictive_check, to_inference_data
from .exchange import exchange_map
from .likelihood import LikelihoodOptions, Objective
from .mode import mode_check
from .moves import MOVES
from .optimize import CONSTRAINT_TOL, MapResult, find_map, start_coordinates
from .parameters import ParameterSpace
from .result import FitResult
from .sample import default_nwalkers
from .sampler_bound import sample_within_reach, sampler_density
from .separable import is_separable, joint_index

__all__ = ["fit", "prepare", "suitability_of", "t1_reference_conflict"]


def _options(cls, value, what):
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if not isinstance(value, dict):
        raise FitError(f"{what} must be a mapping, got {type(value).__name__}")
    known = set(cls.__dataclass_fields__)
    unknown = sorted(set(value) - known)
    if unknown:
        raise FitError(f"{what}: unknown option(s) {unknown}; valid: {sorted(known)}")
    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in value.items()}
    return cls(**kw)


def _as_model(model, model_options) -> Model:
    """A :class:`Model` (which must carry its :attr:`~Model.spec`) or a preset name + options."""
    if isinstance(model, Model):
        if model_options:
            raise FitError("model_options are for a preset name; a Model carries its own options")
        if model.spec is None:
            raise FitError(f"model {model.name!r} has no spec (it was assembled by hand); build it "
                           "with pbrdf_fit.model(preset, **options) so the fit can be saved")
        return model
    return build_model(model, **dict(model_options or {}))


def prepare(tables, model, parameters, *, model_options=None, wavelengths=None, dhr=None,
            dhr_theta_deg=None, likelihood=None, elements=True) -> Objective:
    """Build (and pre-flight check) the :class:`Objective` of a fit without running it;
    ``model`` is a :class:`~pbrdf_fit.Model` or a preset name with ``model_options``."""
    model = _as_model(model, model_options)
    lik = _options(LikelihoodOptions, likelihood, "likelihood")
    data = fit_data(tables, wavelengths, dhr=dhr if lik.dhr != "none" else None,
                    dhr_theta_deg=dhr_theta_deg, elements=elements and lik.use_elements)
    space = ParameterSpace(model, data.wavelengths, parameters)
    return Objective(model, space, data, lik)


def suitability_of(objective, params, rtol=1e-6, lab=None):
    """T0–T3 on per-wavelength params; T1 against ``lab`` = (DHR, σ, θi in rad) at the fit's
    wavelengths, by default the fit's own DHR data (none when the likelihood ignores the sphere:
    :func:`lab_dhr` then gives it)."""
    data = objective.data
    if lab is None and data.dhr is not None:
        lab = (data.dhr, data.dhr_sigma, data.dhr_theta_i)
    kw = {}
    if lab is not None:
        kw = dict(dhr_lab=lab[0], dhr_lab_sigma=lab[1], theta_lab_deg=float(np.rad2deg(lab[2])))
    return run_suitability(objective.model, params, data.wavelengths, rtol=rtol, **kw)


def t1_reference_conflict(fitted, t1_key="t1_reference=False", dhr_key="likelihood.dhr"):
    """The one text of the refusal of a sphere that is not T1's reference but is fitted (by
    ``fit()`` and by the run-file schema, which name the keys their own way)."""
    return (f"{t1_key} says the sphere spectrum is not this sample's DHR, but {dhr_key} = "
            f"{fitted!r} fits it; set {dhr_key} to 'none'")


def lab_dhr(objective, dhr=None, dhr_theta_deg=None, t1_reference=True):
    """(the lab DHR for T1 as (DHR, σ, θi in rad) or None, why T1 is not computed or None).

    The fit's own DHR data when its likelihood uses the sphere; otherwise the spectrum ``dhr`` at
    the fit's wavelengths (``likelihood.dhr: none`` leaves the sphere out of the fit, not out of
    the checks). A spectrum T1 cannot use (no uncertainty column, not covering a fit wavelength,
    diffuse-only, no incidence angle) skips T1 with the reason instead of failing the fit, and so
    does ``t1_reference=False``: a sphere of another sample (or one given for the spectral gains
    only) is nobody's reference DHR."""
    d = objective.data
    if not t1_reference:
        if d.dhr is not None:
            raise FitError(t1_reference_conflict(objective.options.dhr))
        if dhr is None:
            return None, None
        return None, ("T1 not computed: the sphere spectrum is not T1's reference (t1_reference "
                      "false: it gives the spectral gains only)")
    if d.dhr is not None:
        return (d.dhr, d.dhr_sigma, d.dhr_theta_i), None
    if dhr is None:
        return None, None
    try:
        return lab_dhr_at(dhr, d.wavelengths, dhr_theta_deg), None
    except FitError as e:
        return None, f"T1 not computed: {e}"


def fit(tables, model, parameters, *, model_options=None, wavelengths=None, dhr=None,
        dhr_theta_deg=None, t1_reference=True, likelihood=None, elements=True, optimizer=None,
        sampler=None, n_check_draws=20, seed=0, progress=True, backend_path=None,
        map_checkpoint=None, on_map=None) -> FitResult:
    """Fit a pBRDF model to goniometer tables (and a sphere DHR spectrum).

    Parameters
    ----------
    tables : DataFrame or list of DataFrames
        Canonical goniometer tables (:func:`pbrdf_fit.load_goniometer`).
    model, model_options
        A :class:`~pbrdf_fit.Model` (from :func:`pbrdf_fit.model`), or a preset name and its
        options.
    parameters : mapping
        One declaration per model parameter (:mod:`pbrdf_fit.fit.parameters`).
    dhr, dhr_theta_deg : DHRSpectrum, float, optional
        The sphere spectrum (:func:`pbrdf_fit.load_dhr_spectrum`) and its incidence angle when the file
        does not state it; fitted as ``likelihood`` says, and T1's reference either way.
    t1_reference : bool
        ``False``: ``dhr`` is not this sample's DHR (another sample, or given for the spectral
        gains only), so T1 is not computed and ``data_summary["t1"]["note"]`` says why; it then
        cannot be fitted either (``likelihood.dhr`` must be ``"none"``).
    likelihood : mapping or LikelihoodOptions
        Residuals, noise, DHR usage, constraint grid and integral accuracy.
    optimizer : mapping
        Keyword arguments of :func:`~pbrdf_fit.fit.optimize.find_map` (``n_starts``, ...).
    sampler : mapping or False
        Keyword arguments of :func:`~pbrdf_fit.fit.sample.sample_posterior`; ``False`` for a
        MAP-only fit.
    n_check_draws : int
        Posterior draws on which the suitability tests run (the pass fraction is recorded).
    backend_path : path, optional
        HDF5 file of the sampler; an interrupted fit resumes from its last saved step.
    map_checkpoint : path, optional
        JSON file of the MAP. When it exists and was written for the same problem (model,
        parameters, data, likelihood, optimizer settings and seed — compared by a SHA-256 key), the
        optimizer is skipped; otherwise the MAP is found and the file written (atomically).
    on_map : callable, optional
        Called with the :class:`FitResult` as it stands after the MAP and its suitability tests,
        before any sampling (``map_params``, ``wavelengths`` and ``model()`` are final then), to
        start work that needs only the MAP; not called when the sampler refuses an infeasible
        MAP.
    """
    timings = {}
    t = time.perf_counter()
    obj = prepare(tables, model, parameters, model_options=model_options, wavelengths=wavelengths,
                  dhr=dhr, dhr_theta_deg=dhr_theta_deg, likelihood=likelihood, elements=elements)
    lab, t1_note = lab_dhr(obj, dhr, dhr_theta_deg, t1_reference)
    timings["prepare_s"] = time.perf_counter() - t
    space = obj.space
    opt_kw = dict(optimizer or {})
    u0 = start_coordinates(space, opt_kw.get("start"))
    timings["compile_s"] = obj.warm_up(u0)
    t = time.perf_counter()
    obj, mp, exchange = _checkpointed_map(obj, map_checkpoint, seed, opt_kw, progress)
    timings["map_s"] = time.perf_counter() - t          # with the exchange rounds
    map_params = space.params_numpy(mp.u)
    t = time.perf_counter()
    calib = obj.calibrate_margin(mp.u) if obj.options.bound else None
    timings["margin_s"] = time.perf_counter() - t
    integrals = {"inner": {"rule": obj.options.rule, "order": obj.options.order,
                           "sampler_order": obj.options.sampler_order, "margin": obj.options.margin,
                           "theta_grid_deg": list(obj.options.theta_grid_deg),
                           "dhr_rule": obj.options.dhr_rule, "dhr_order": obj.options.dhr_order},
                 "at_map": None if calib is None else calib.record}
    t = time.perf_counter()
    report = suitability_of(obj, map_params, lab=lab)
    timings["suitability_map_s"] = time.perf_counter() - t
    result = FitResult(
        model_spec=obj.model.spec, parameters=space.describe(), wavelengths=obj.data.wavelengths.tolist(),
        map={**mp.to_dict(), "natural": np.asarray(space.natural(mp.u)).tolist(),
             "exchange": exchange},
        map_params={k: v.tolist() for k, v in map_params.items()},
        likelihood=_jsonable(asdict(obj.options)), integrals=integrals,
        data_summary={"rows": obj.data.n_rows, "values": obj.data.n_values,
                      "elements": list(obj.data.elements), "source": obj.data.source,
                      "dhr": None if obj.data.dhr is None else obj.data.dhr.tolist(),
                      "t1": {"lab_dhr": None if lab is None else np.asarray(lab[0]).tolist(),
                             "in_likelihood": obj.data.dhr is not None, "note": t1_note}},
        suitability=report, timings=timings)
    if sampler is not False and not mp.feasible:
        raise FitError(f"the MAP violates a constraint by {mp.max_violation:.3g} "
                       f"(termination: {mp.termination}); the posterior is not sampled from an "
                       "infeasible point. Loosen the priors or check the data.")
    if on_map is not None:
        on_map(result)
    if sampler is False:
        return result
    t = time.perf_counter()
    offset = None if calib is None else calib.sampler_offset
    blocks = _blockwise(obj, sampler)
    nwalkers = (sampler or {}).get("nwalkers") or default_nwalkers(
        max(len(joint_index(obj, j)) for j in range(len(obj.data.wavelengths))) if blocks
        else space.ndim)
    density, record = sampler_density(obj, mp.u, offset, obj.options.sampler_angles, nwalkers,
                                      blocks=blocks)
    timings["sampler_bound_s"] = time.perf_counter() - t
    t = time.perf_counter()
    density.batch_logprob(np.asarray(mp.u)[None, :])     # compiles the sampler's density
    timings["compile_s"]["sampler"] = time.perf_counter() - t
    smp, integrals["sampler_bound"] = sample_within_reach(
        obj, mp.u, density, record, offset, seed=seed, progress=progress,
        backend_path=backend_path, **dict(sampler or {}))
    timings["sample_s"] = smp.seconds + integrals["sampler_bound"].get("resampled", {}).get(
        "first_seconds", 0.0)
    t = time.perf_counter()
    idata = to_inference_data(obj, smp, seed=seed)
    result.idata = idata
    result.sampling = {"steps": smp.steps, "walkers": int(smp.chain.shape[1]), "converged": smp.converged,
                       "tau": smp.tau.tolist(), "acceptance_mean": float(np.mean(smp.acceptance)),
                       "resumed_from": smp.resumed_from, "nan_count": smp.nan_count,
                       "burn_thin": list(smp.burn_thin()), "backend_path": smp.backend_path,
                       "moves": smp.moves, "move_choice": smp.move_choice,
                       "adapt_steps": smp.adapt_steps,
                       "stopped_by": smp.stopped_by}
    if smp.move_stats:                                  # HMC: E-BFMI and divergences, kept draws
        ss = idata.sample_stats
        b = bfmi(ss["energy"].values)
        result.sampling["hmc"] = {"bfmi": b.tolist(), "bfmi_min": float(np.nanmin(b)) if np.isfinite(b).any() else None,
                                  "divergences": int(ss["diverging"].values.sum()),
                                  "step_size": (float(np.nanmedian(ss["step_size"].values))
                                                if np.isfinite(ss["step_size"].values).any() else None)}
    result.convergence = convergence(idata)             # every kept draw (fit.nc holds them)
    result.map["mode_check"] = mode_check(obj, mp.u, smp.chain, smp.log_prob,
                                          constraint_tol=opt_kw.get("constraint_tol", CONSTRAINT_TOL))
    result.ppc = posterior_predictive_check(idata)
    timings["diagnostics_s"] = time.perf_counter() - t
    if n_check_draws:
        t = time.perf_counter()
        result.draw_checks = _draw_checks(obj, smp, n_check_draws, seed, progress, lab)
        timings["suitability_draws_s"] = time.perf_counter() - t
    return result


def _blockwise(obj, sampler) -> bool:
    """Whether the posterior is sampled per wavelength block (:mod:`~pbrdf_fit.fit.blocks`): it
    separates by wavelength and the move set works per block (``independence_t``)."""
    try:
        schedule = MOVES[(sampler or {}).get("moves", "stretch")]
    except ModelError:
        return False                                    # sample_posterior names the error
    return schedule.blockwise and is_separable(obj)


def _problem_key(obj, seed, opt_kw) -> str:
    d = obj.data
    h = hashlib.sha256()
    h.update(json.dumps(_jsonable({"model": obj.model.spec, "space": obj.space.describe(),
                                   "options": asdict(obj.options), "seed": seed,
                                   "optimizer": opt_kw}), sort_keys=True).encode())
    for name in ("wavelengths", "wl_index", "theta_i", "theta_r", "phi", "f00", "f00_sigma", "m",
                 "m_sigma", "m_mask", "dhr", "dhr_sigma", "dhr_theta_i"):
        a = getattr(d, name)
        if a is not None:
            h.update(name.encode() + np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes())
    return h.hexdigest()


def _checkpointed_map(obj, path, seed, opt_kw, progress=False):
    """(objective with the final constraint angles, MAP, exchange rounds).

    The MAP is found (then, with ``continuum``, refined by the exchange loop of
    :mod:`~pbrdf_fit.fit.exchange`) or restored from ``path`` when that was written for the same
    problem; the restored angle set rebuilds the same objective."""
    opt_kw = dict(opt_kw)
    opt_kw.setdefault("progress", progress)
    key = _problem_key(obj, seed, {k: v for k, v in opt_kw.items() if k != "progress"})
    if path is not None and Path(path).is_file():
        try:
            saved = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            saved = None
        if saved and saved.get("key") == key:
            mp = MapResult.from_dict(saved["map"])
            mp.termination = f"{mp.termination} (restored from {Path(path).name})"
            grid = saved.get("theta_grid_deg")
            if grid is not None and tuple(grid) != tuple(obj.options.theta_grid_deg):
                obj = obj.with_theta_grid(grid)
            return obj, mp, saved.get("exchange", [])
    mp = find_map(obj, seed=seed, **opt_kw)
    rounds = []
    if obj.options.bound and obj.options.continuum:
        obj, mp, rounds = exchange_map(obj, mp, seed=seed, optimizer=opt_kw, progress=progress)
    if path is not None:
        write_text_atomic(Path(path), json.dumps(_jsonable(
            {"key": key, "map": mp.to_dict(), "theta_grid_deg": list(obj.options.theta_grid_deg),
             "exchange": rounds})) + "\n")
    return obj, mp, rounds


def _draw_checks(obj, smp, n, seed, progress=False, lab=None):
    from tqdm import tqdm

    flat = kept_draws(smp)[0].reshape(-1, obj.space.ndim)
    rng = np.random.default_rng(seed + 1)
    pick = flat[rng.choice(len(flat), size=min(n, len(flat)), replace=False)]
    passed, per_test = [], {}
    for u in tqdm(pick, desc="checks on posterior draws", leave=False, disable=not progress):
        rep = suitability_of(obj, obj.space.params_numpy(u), lab=lab)
        passed.append(rep.passed)
        for r in rep.results:
            per_test.setdefault(r.name, []).append(bool(r.passed))
    return {"n": len(pick), "pass_fraction": float(np.mean(passed)),
            "per_test": {k: float(np.mean(v)) for k, v in per_test.items()}}
