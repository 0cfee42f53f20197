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
from ..errors import FitError

__all__ = ["FitResult"]

_KEY = "pbrdf_fit_result"


@dataclass
class FitResult:
    """The outcome of :func:`pbrdf_fit.fit.fit` (see the module docstring)."""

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
    suitability: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    idata: az.InferenceData | None = None

    # ------------------------------------------------------------------ convenience
    def model(self):
        from ..models import model as build

        opts = {k: tuple(v) if isinstance(v, list) else v for k, v in self.model_spec["options"].items()}
        return build(self.model_spec["preset"], **opts)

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
        if self.suitability:
            m = self.suitability.get("map", {})
            lines.append(f"  suitability on the MAP: {'PASS' if m.get('passed') else 'FAIL'}")
            d = self.suitability.get("draws")
            if d:
                lines.append(f"  suitability on {d['n']} posterior draws: pass fraction {d['pass_fraction']:.2f}")
        return "\n".join(lines)

    # ------------------------------------------------------------------ persistence
    def record(self) -> dict:
        return _jsonable({f.name: getattr(self, f.name) for f in fields(self) if f.name != "idata"})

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
        with atomic_path(path, suffix=".nc") as tmp:
            idata.to_netcdf(str(tmp), engine="h5netcdf")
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
        return cls(**record, idata=kept)


