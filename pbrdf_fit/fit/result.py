"""One result type for MAP-only and sampled fits, saved to netCDF and re-loadable.

A :class:`FitResult` holds everything needed to reproduce and judge a fit: the model (preset and
options), the parameter declarations, the MAP with its termination and constraint values, the
integral settings used inside the loop and their measured error at the MAP, the sampler record,
R-hat / ESS / MCSE, posterior-predictive coverage, the suitability tests on the MAP and on posterior
draws (pass fraction), and timings (compile separately from run). :meth:`FitResult.save` writes an
arviz netCDF file (h5netcdf) whose ``constant_data`` group carries the record as JSON;
:meth:`FitResult.load` reads it back.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path

import arviz as az
import numpy as np
import xarray as xr

from .._io_util import atomic_path
from .._json import jsonable as _jsonable
from ..checks.suitability import SuitabilityReport
from ..errors import FitError
from ..models import from_spec

__all__ = ["FitResult"]

_KEY = "pbrdf_fit_result"


@dataclass
class FitResult:
    """The outcome of :func:`pbrdf_fit.fit.fit` (see the module docstring).

    Attributes
    ----------
    model_spec : dict
        ``{"preset": name, "options": {...}}``: the model's :attr:`~pbrdf_fit.Model.spec`;
        :meth:`model` rebuilds it.
    parameters : list of dict
        The fit's coordinates as declared (:meth:`ParameterSpace.describe`): one entry per
        coordinate with ``param``, ``wavelength_um`` (None when shared), ``prior``,
        ``coordinate`` and box bounds.
    wavelengths : list of float
        The fit (reference) wavelengths, µm, increasing.
    map : dict
        The MAP (:meth:`MapResult.to_dict`): coordinates ``u`` and natural values ``natural``,
        ``logpost``, ``termination``, ``feasible``, ``max_violation``, every start, ``seconds``.
    map_params : dict
        Parameter name → list of MAP values, one per fit wavelength.
    likelihood : dict
        The :class:`LikelihoodOptions` used.
    integrals : dict
        ``inner``: the fixed-order rule, orders, margin and θ grid of the constraints inside the
        loop; ``at_map``: their measured error against the adaptive integral at the MAP
        (:attr:`MarginCalibration.record`), or None without the bound.
    data_summary : dict
        ``rows``, ``values``, ``elements``, ``source`` files and the lab ``dhr`` per wavelength
        (in the likelihood); ``t1``: the lab DHR T1 was judged against (``lab_dhr``, also with
        ``likelihood.dhr: none``), whether it is in the likelihood and, when T1 could not be
        computed from the given spectrum, the ``note`` saying why.
    sampling : dict or None
        The sampler record (steps, walkers, converged, tau, acceptance, moves, resume, NaN count,
        burn-in/thinning, backend path); None for a MAP-only fit.
    convergence : dict or None
        Per coordinate label: ``r_hat``, ``ess_bulk``, ``ess_tail``, ``mcse_mean``, ``mean``,
        ``sd`` (:func:`~pbrdf_fit.fit.diagnostics.convergence`, over every kept draw).
    ppc : dict or None
        Posterior-predictive coverage per data group.
    suitability : SuitabilityReport or None
        T0–T3 on the MAP parameters (T1 with the lab DHR when the fit has one).
    draw_checks : dict or None
        The same tests on posterior draws: ``n``, ``pass_fraction`` and ``per_test`` fractions.
    timings : dict
        Seconds per step (``prepare_s``, ``compile_s``, ``map_s``, ``suitability_map_s``,
        ``sampler_bound_s`` (the Laplace step of :mod:`~pbrdf_fit.fit.sampler_bound`), ``sample_s``,
        ``suitability_draws_s``).
    idata : arviz.InferenceData or None
        Posterior, log likelihood, posterior predictive, observed data and sample stats.
    """

    model_spec: dict
    parameters: list
    wavelengths: list
    map: dict
    map_params: dict
    likelihood: dict
    integrals: dict
    data_summary: dict
    sampling: dict | None = None
    convergence: dict | None = None
    ppc: dict | None = None
    suitability: SuitabilityReport | None = None
    draw_checks: dict | None = None
    timings: dict = field(default_factory=dict)
    idata: az.InferenceData | None = None

    # ------------------------------------------------------------------ convenience
    def model(self):
        """The fitted :class:`~pbrdf_fit.Model`, rebuilt from :attr:`model_spec`."""
        return from_spec(self.model_spec)

    def params_at(self, wavelength):
        """MAP parameters at one fit wavelength (µm) as a plain dict of floats."""
        wl = np.asarray(self.wavelengths)
        j = int(np.argmin(np.abs(wl - wavelength)))
        if abs(wl[j] - wavelength) > 1e-9:
            raise FitError(f"{wavelength:g} µm is not a fit wavelength; fit wavelengths: "
                           f"{', '.join(f'{w:g}' for w in wl)}")
        return {k: float(v[j]) for k, v in self.map_params.items()}

    @property
    def feasible(self) -> bool:
        return bool(self.map["feasible"])

    def summary(self) -> str:
        lines = [f"pbrdf_fit result: {self.model_spec['preset']} {self.model_spec['options']}",
                 f"  wavelengths (µm): {', '.join(f'{w:g}' for w in self.wavelengths)}",
                 f"  MAP: log posterior {self.map['logpost']:.6g}, termination {self.map['termination']}, "
                 f"feasible {self.map['feasible']} (max constraint {self.map['max_violation']:.3g})"]
        for k, v in self.map_params.items():
            lines.append(f"    {k:8s} " + "  ".join(f"{x:.5g}" for x in v))
        if self.convergence:
            worst = max(self.convergence.values(), key=lambda c: c["r_hat"])
            ess = min(c["ess_bulk"] for c in self.convergence.values())
            lines.append(f"  posterior: {self.sampling['steps']} steps, max R-hat {worst['r_hat']:.4f}, "
                         f"min ESS {ess:.0f}, converged {self.sampling['converged']}")
        if self.suitability is not None:
            lines.append(f"  suitability on the MAP: {'PASS' if self.suitability.passed else 'FAIL'}")
            d = self.draw_checks
            if d:
                lines.append(f"  suitability on {d['n']} posterior draws: pass fraction {d['pass_fraction']:.2f}")
        t1 = (self.data_summary or {}).get("t1") or {}
        if t1.get("note"):
            lines.append(f"  {t1['note']}")
        elif t1.get("lab_dhr") is not None and not t1.get("in_likelihood"):
            lines.append("  T1 against the sphere spectrum (not in the likelihood: dhr = none)")
        return "\n".join(lines)

    # ------------------------------------------------------------------ persistence
    def record(self) -> dict:
        """Everything but ``idata`` as JSON-ready values (the suitability as
        ``{"map": report, "draws": pass fractions}``, the on-disk form)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)
               if f.name not in ("idata", "suitability", "draw_checks")}
        out["suitability"] = {**({"map": self.suitability.to_dict()} if self.suitability else {}),
                              **({"draws": self.draw_checks} if self.draw_checks else {})}
        return _jsonable(out)

    @classmethod
    def from_record(cls, record, idata=None) -> FitResult:
        """The inverse of :meth:`record`."""
        record = dict(record)
        suit = record.pop("suitability", None) or {}
        return cls(**record, idata=idata,
                   suitability=SuitabilityReport.from_dict(suit["map"]) if "map" in suit else None,
                   draw_checks=suit.get("draws"))

    def save(self, path) -> Path:
        """Write an arviz netCDF file (atomically); the record rides in ``constant_data``."""
        path = Path(path)
        # a variable keeps the group from being dropped as empty; the record is in its attrs
        meta = xr.Dataset({"record_schema": 1}, attrs={_KEY: json.dumps(self.record())})
        idata = self.idata.copy() if self.idata is not None else az.InferenceData()
        if "constant_data" in idata.groups():
            idata.constant_data.attrs[_KEY] = meta.attrs[_KEY]
        else:
            idata.add_groups({"constant_data": meta})
        # uncompressed: arviz's default zlib took 2.2 s of the main job's 56 MB and saved 22%
        # (72 MB written in 0.4-0.55 s); the pointwise log-likelihood's doubles hardly compress
        with atomic_path(path, suffix=".nc") as tmp:
            idata.to_netcdf(str(tmp), engine="h5netcdf", compress=False)
        return path

    @classmethod
    def load(cls, path) -> FitResult:
        path = Path(path)
        if not path.is_file():
            raise FitError(f"fit result {str(path)!r} does not exist")
        try:
            idata = az.from_netcdf(str(path), engine="h5netcdf")
            record = json.loads(idata.constant_data.attrs[_KEY])
        except (OSError, KeyError, ValueError, AttributeError) as e:
            raise FitError(f"{str(path)!r} is not a pbrdf_fit result file: {e}") from e
        groups = [g for g in idata.groups() if g != "constant_data"]
        kept = az.InferenceData(**{g: getattr(idata, g) for g in groups}) if groups else None
        return cls.from_record(record, kept)


