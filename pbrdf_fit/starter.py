"""``pbrdf-fit init``: a commented starter run file for a preset, with physical default priors.

The priors are chosen by parameter name (index, roughness, albedos) and fall back on the model's
declared domain; every line of the file says what it does and what else is allowed. The file is
valid as written (:func:`pbrdf_fit.config.load_config` accepts it) once its data paths exist.
"""

from __future__ import annotations

import math

import yaml

__all__ = ["starter_config", "DEFAULT_PRIORS", "STARTER_SAMPLER"]

#: name -> prior declaration used by ``init`` (the user is expected to narrow them)
DEFAULT_PRIORS = {
    "n": {"prior": "uniform", "lower": 1.2, "upper": 2.5},
    "k": {"prior": "uniform", "lower": 0.0, "upper": 0.5},
    "sigma": {"prior": "log_uniform", "lower": 0.01, "upper": 1.0, "shared": True},
    "alpha": {"prior": "log_uniform", "lower": 0.01, "upper": 1.0, "shared": True},
}
#: the sampler settings ``init`` writes: emcee until converged or a budget ends
STARTER_SAMPLER = {"moves": "auto", "adapt_steps": 400, "max_steps": 4000, "r_hat_below": 1.01,
                   "ess_above": 400, "max_seconds": 1800}


def _prior_for(spec):
    if spec.name in DEFAULT_PRIORS:
        return dict(DEFAULT_PRIORS[spec.name])
    if spec.name.startswith("rho"):
        return {"prior": "uniform", "lower": 0.0, "upper": 0.99}
    lo = spec.lower if math.isfinite(spec.lower) else -10.0
    hi = spec.upper if math.isfinite(spec.upper) else lo + 10.0
    if spec.lower_open or spec.upper_open:
        eps = 1e-6 * (hi - lo)
        lo, hi = lo + eps * spec.lower_open, hi - eps * spec.upper_open
    if lo > 0 and hi / lo > 100:
        return {"prior": "log_uniform", "lower": lo, "upper": hi}
    return {"prior": "uniform", "lower": lo, "upper": hi}


def _flow(d):
    return yaml.safe_dump(d, default_flow_style=True, sort_keys=False, width=200).strip()


def starter_config(name, preset, options=None, goniometer=("goniometer.csv",), dhr=None,
                   output=None) -> str:
    """Text of a commented run file (see the module docstring)."""
    from .models import PRESETS, model

    m = model(preset, **(options or {}))
    doc = PRESETS[preset].doc.strip().splitlines()[0] if PRESETS[preset].doc else ""
    lines = [
        f"# pbrdf-fit run file for {name!r} (written by `pbrdf-fit init`; check with `pbrdf-fit validate`).",
        "# Relative paths are relative to this file. Unknown keys are errors.",
        f"name: {name}",
        f"output: {output or 'runs/' + name}        # results, report.html and the material files",
        "seed: 0                       # one seed drives the optimizer starts and the sampler",
        "data:",
        f"  goniometer: {_flow(list(goniometer))}   # one or more files",
        "  format: null                # detected from the file; or one of `pf.GONIOMETER_FORMATS`",
        "  column_map: null            # a YAML column map when format: columns",
        "  on_invalid: raise           # or drop: bad rows are dropped with one warning and the count",
        "  wavelengths: null           # fit only these laser lines (µm); null = all in the data",
    ]
    if dhr:
        lines += ["  dhr: " + _flow({"path": dhr, "format": "two-column", "theta_i_deg": 8,
                                     "specular_included": True})
                  + "   # sphere spectrum; give its incidence angle"]
    else:
        lines += ["  # dhr: {path: dhr.txt, format: two-column, theta_i_deg: 8, specular_included: true}"]
    lines += [
        "model:",
        f"  preset: {preset}           # {doc}" if doc else f"  preset: {preset}",
        f"  options: {_flow(dict(options or {}))}   # see `pbrdf-fit presets -v`",
        "parameters:                   # one prior per model parameter; shared: one value for all λ",
    ]
    for p, spec in m.parameters.items():
        lines.append(f"  {p}: {_flow(_prior_for(spec))}   # {spec.doc} {spec.domain_text()}")
    lines += [
        "fit:",
        "  likelihood: {}              # f00_residual log|relative, noise gaussian|student_t, dhr data|constraint|none, ...",
        "  optimizer: {n_starts: 4}    # multistart nlopt (SLSQP with JAX gradients)",
        "  # emcee until converged (R-hat < 1.01, bulk ESS >= 400) or a budget ends; moves auto picks",
        "  # independence_t or hmc on the pilot (see pbrdf_fit.fit.moves); false for a MAP-only fit",
        f"  sampler: {_flow(STARTER_SAMPLER)}",
        "  n_check_draws: 10           # posterior draws re-checked with T1-T3",
        "spectral: {approach: recommend, negative_gain: clamp}   # or I, II, III; negative_gain fail",
        "export: {enabled: true, force: false, material_id: 1}",
        "report: {enabled: true}",
        "scenes: []                    # e.g. [{name: mirror, kind: mirror_sphere, effects: [sky]}]",
    ]
    return "\n".join(lines) + "\n"
