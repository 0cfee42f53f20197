"""Model comparison: candidate models fitted to the same data, ranked by PSIS-LOO and held-out data.

Each candidate is a model (a :class:`~pbrdf_fit.Model` or preset + options) with its own parameter
declarations, fitted with the same data, likelihood, optimizer and sampler settings. For each one:

``elpd_loo ± se``
    Pareto-smoothed importance-sampling leave-one-out (``arviz.loo``) over the posterior draws. One
    observation is one goniometer row: its F00 term plus its normalized Mueller elements (the lab
    DHR, a per-wavelength term, is left out so every candidate is scored on the same points).
    ``pareto_k_bad`` counts rows with k̂ > 0.7, where the estimate is unreliable (arviz's rule).
``held_out``
    With held-out tables (for example NIST's random-geometry set): the rms of log F00 (model − data)
    and the rms of the normalized elements, at the MAP, per held-out file. A held-out wavelength
    that was not fitted is a :class:`~pbrdf_fit.errors.FitError`.
``pinned``
    Parameters whose MAP sits within 0.1% of the box width from a prior bound: "the data push sigma
    against its upper bound: the model may be misspecified".
``T0``
    Every fitted index (``n``, ``k``, and a bulk ``n_b`` where the model has one) against a literature
    range (:func:`~pbrdf_fit.checks.suitability.t0_index_range`), when one is given.

:func:`compare` ranks by ``arviz.compare`` (elpd, then the held-out rms when elpd ties within its
standard error is left to the reader: both are reported).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import arviz as az
import numpy as np

from ..checks.suitability import t0_index_range
from ..errors import FitError
from ..io.goniometer import table_geometry
from ..models import Model, mueller_brdf
from ..models import model as build_model

__all__ = ["Candidate", "compare", "assess", "held_out_residuals", "pinned_parameters",
           "observation_loglik", "INDEX_PARAMETERS"]

#: parameters that are refractive indices (T0 checks them against the literature range)
INDEX_PARAMETERS = {"n": "n", "k": "k", "n_b": "n"}
_PIN_FRACTION = 1e-3
_PARETO_K_BAD = 0.7


@dataclass(frozen=True)
class Candidate:
    """One model to compare: a name, the model and its parameter declarations."""

    name: str
    model: Model
    parameters: dict

    @classmethod
    def from_dict(cls, d, where="compare") -> Candidate:
        try:
            m = d["model"]
            return cls(str(d.get("name") or m["preset"]),
                       build_model(m["preset"], **dict(m.get("options") or {})), dict(d["parameters"]))
        except KeyError as e:
            raise FitError(f"{where}: a candidate needs 'model' (preset, options) and 'parameters'; "
                           f"missing {e.args[0]!r}") from e


def observation_loglik(idata) -> az.InferenceData:
    """An InferenceData whose ``log_likelihood`` has one variable, ``row``: per goniometer row the
    F00 term plus the row's normalized-element terms (the unit :func:`compare` leaves out)."""
    ll = idata.log_likelihood
    total = ll["f00"]
    if "elements" in ll:
        total = total + ll["elements"].sum("element")
    post = idata.posterior.sel(draw=ll.draw)        # the draws the log likelihood was kept for
    return az.InferenceData(posterior=post, log_likelihood=total.to_dataset(name="row"))


def held_out_residuals(result, tables) -> list[dict]:
    """Rms of log F00 and of the normalized elements of ``result``'s MAP against each table."""
    model = result.model()
    wl = np.asarray(result.wavelengths)
    out = []
    for t in tables if isinstance(tables, (list, tuple)) else [tables]:
        ti, tr, ph, lam = table_geometry(t)
        src = str(t["source_file"].iloc[0]) if "source_file" in t and len(t) else "<table>"
        missing = sorted({float(x) for x in lam if np.min(np.abs(wl - x)) > 1e-9})
        if missing:
            raise FitError(f"held-out data {src!r}: wavelength(s) {missing} µm were not fitted "
                           f"(fit wavelengths: {wl.tolist()}); a held-out set must use fitted lines")
        j = np.argmin(np.abs(wl[None, :] - lam[:, None]), axis=1)
        params = {k: np.asarray(v, float)[j] for k, v in result.map_params.items()}
        F = np.asarray(mueller_brdf(model, params, ti, tr, ph, lam))
        f = F[:, 0, 0]
        d = t["f00"].to_numpy(np.float64)
        ok = (f > 0) & (d > 0)
        row = {"source": src, "n": int(len(t)), "rms_log_f00": float(np.sqrt(np.mean(
            (np.log(f[ok]) - np.log(d[ok])) ** 2))) if ok.any() else float("nan")}
        elems = [c for c in t.columns if len(c) == 3 and c[0] == "m" and c[1:].isdigit()]
        if elems:
            res = np.concatenate([F[:, int(c[1]), int(c[2])] / f - t[c].to_numpy(np.float64)
                                  for c in elems])
            res = res[np.isfinite(res)]
            row["rms_elements"] = float(np.sqrt(np.mean(res ** 2))) if res.size else float("nan")
        out.append(row)
    return out


def pinned_parameters(result) -> list[dict]:
    """MAP coordinates within 0.1% of the box width from a bound (the optimizer's box)."""
    out = []
    for entry, x in zip(result.parameters, result.map["natural"]):
        lo, hi = entry["bounds"]
        if not (np.isfinite(lo) and np.isfinite(hi)):
            continue
        if entry["coordinate"] == "log":
            lo_c, hi_c, x_c = np.log(lo), np.log(hi), np.log(max(x, 1e-300))
        else:
            lo_c, hi_c, x_c = lo, hi, x
        tol = _PIN_FRACTION * (hi_c - lo_c)
        side = "lower" if x_c - lo_c <= tol else "upper" if hi_c - x_c <= tol else None
        if side:
            out.append({"label": entry["label"], "bound": side, "value": float(x),
                        "message": f"the data push {entry['label']} against its {side} bound "
                                   f"({lo if side == 'lower' else hi:g}): the model may be "
                                   "misspecified, or the prior too narrow"})
    return out


def _loo(idata):
    """(elpd, se, p_loo, n_bad_k, warnings) of the per-row log likelihood."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        loo = az.loo(observation_loglik(idata), pointwise=True)
    k = np.asarray(loo.pareto_k)
    return (float(loo.elpd_loo), float(loo.se), float(loo.p_loo), int(np.sum(k > _PARETO_K_BAD)),
            sorted({str(w.message).split("\n")[0] for w in caught}))


def assess(name, result, *, held_out=None, index_literature=None) -> dict:
    """The comparison row of one fitted candidate (see the module docstring)."""
    row = {"name": name, "model": result.model_spec, "n_coordinates": len(result.parameters),
           "map_logpost": result.map["logpost"], "feasible": result.feasible,
           "suitability_passed": None if result.suitability is None else result.suitability.passed,
           "pinned": pinned_parameters(result)}
    if result.idata is not None and "log_likelihood" in result.idata.groups():
        elpd, se, p, bad, notes = _loo(result.idata)
        row.update(elpd_loo=elpd, se=se, p_loo=p, pareto_k_bad=bad, loo_warnings=notes)
    if held_out:
        row["held_out"] = held_out_residuals(result, held_out)
    if index_literature:
        wl = np.asarray(result.wavelengths)
        checks = []
        for p, kind in INDEX_PARAMETERS.items():
            if p in result.map_params and kind in index_literature:
                checks.append(t0_index_range(p, result.map_params[p], wl, index_literature[kind]))
        row["T0"] = [c.to_dict() for c in checks]
        row["T0_passed"] = all(c.passed for c in checks)
    return row


def compare(tables, candidates, *, held_out=None, index_literature=None, fit_options=None,
            progress=False, fitted=None) -> dict:
    """Fit every candidate (:class:`Candidate` or its dict form) and rank them.

    ``fit_options`` are keyword arguments of :func:`pbrdf_fit.fit.fit` shared by every candidate
    (data options, likelihood, optimizer, sampler, seed); a sampler is needed for PSIS-LOO.
    ``fitted`` maps names to already fitted results (e.g. the run's own model), ranked with the
    others without fitting them again. Returns ``{"rows": [...], "ranking": [...]}``: one row per
    model (:func:`assess`) and, when every model has a posterior, ``arviz.compare``'s order with
    elpd differences and their standard errors.
    """
    from .api import fit

    cands = [c if isinstance(c, Candidate) else Candidate.from_dict(c, f"compare[{i}]")
             for i, c in enumerate(candidates)]
    fitted = dict(fitted or {})
    names = [*fitted, *(c.name for c in cands)]
    if len(set(names)) != len(names):
        raise FitError(f"compare: model names must be unique, got {names}")
    rows, idatas = [], {}
    for name, res in fitted.items():
        rows.append(assess(name, res, held_out=held_out, index_literature=index_literature))
        if res.idata is not None:
            idatas[name] = observation_loglik(res.idata)
    for c in cands:
        res = fit(tables, c.model, c.parameters, progress=progress, **dict(fit_options or {}))
        rows.append(assess(c.name, res, held_out=held_out, index_literature=index_literature))
        if res.idata is not None:
            idatas[c.name] = observation_loglik(res.idata)
    ranking = []
    if len(idatas) == len(names) and len(names) > 1:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # per-model Pareto-k warnings are in each row
            table = az.compare(idatas, ic="loo")
        for name, r in table.iterrows():
            ranking.append({"name": name, "rank": int(r["rank"]), "elpd_loo": float(r["elpd_loo"]),
                            "elpd_diff": float(r["elpd_diff"]), "dse": float(r["dse"]),
                            "weight": float(r["weight"])})
    return {"rows": rows, "ranking": ranking}
