"""Run configuration: one strict schema for the whole run file, line-numbered errors, resolved
and re-loadable.

A run file (see ``configs/*.yaml`` and ``pbrdf-fit init``)::

    name: white_paint
    output: ../reports/white_paint         # relative paths are relative to this file
    seed: 0
    data:
      goniometer: [../data/white_paint/goniometer_mueller.csv]
      format: null                         # detected; or a name in pf.GONIOMETER_FORMATS
      column_map: null                     # YAML column map for format: columns
      on_invalid: raise                    # or drop (with a warning and the count)
      wavelengths: null                    # a subset of the laser lines (µm)
      dhr: {path: ../data/white_paint/dhr.txt, format: two-column, theta_i_deg: 8,
            specular_included: true}
      held_out: []                         # goniometer files predicted, not fitted (held-out rms)
    model: {preset: priest_germer_shadowed, options: {bulk: [polarized_bulk]}}
    parameters: {n: {prior: uniform, lower: 1.2, upper: 2.5}, ...}
    fit:
      likelihood: {}                       # pbrdf_fit.fit.LikelihoodOptions fields
      optimizer: {n_starts: 4}             # keyword arguments of pbrdf_fit.fit.optimize.find_map
      sampler: {max_steps: 2000}           # ... of pbrdf_fit.fit.sample.sample_posterior; false: MAP only
      n_check_draws: 10
    spectral: {approach: recommend, negative_gain: clamp}
    export: {enabled: true, force: false, material_id: 1}
    report: {enabled: true}                # <output>/report.html
    scenes: []                             # scene specs (pbrdf_fit.scene), rendered into the report
    compare: []                            # candidate models ranked beside model: [{name, model, parameters}]
    index_literature: null                 # T0 of every fitted index: {n: [lo, hi], k: [lo, hi]}

The allowed keys and values are read from the code (:mod:`pbrdf_fit.config.schema`). Unknown keys
are errors naming the nearest valid key and the line; types are checked without coercion (``"12"``
is not 12, ``"no"`` is not false); files must exist; the model and every parameter declaration are
built while reading. :func:`resolve` returns the complete configuration with every default filled
in and paths made absolute — written next to the results, it re-loads to the same run.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from .nodes import Ctx, plain
from .schema import PATHS, run_schema
from .yaml_safe import (MAX_DEPTH, MAX_EXPANDED_NODES, MAX_FILE_BYTES, Lines, parse_yaml, quote,
                        read_yaml)

__all__ = ["load_config", "read_yaml", "parse_yaml", "resolve", "dump_config", "PATHS", "quote",
           "Lines", "MAX_FILE_BYTES", "MAX_EXPANDED_NODES", "MAX_DEPTH"]


def load_config(path) -> dict:
    """Read and validate a run file; returns the resolved configuration (see :func:`resolve`)."""
    return resolve(read_yaml(path), source=Path(path))


def resolve(raw, source="<config>") -> dict:
    """Validate ``raw`` (a mapping) and fill in every default; paths become absolute."""
    base = Path(source).resolve().parent if source != "<config>" else Path.cwd()
    cfg = run_schema().check(raw if raw is not None else {}, "", Ctx(str(source), base), None)
    return plain(cfg)


def dump_config(cfg) -> str:
    return "# resolved pbrdf_fit run configuration (re-load it to repeat the run)\n" + \
        yaml.safe_dump(plain(cfg), sort_keys=False)
