"""Run configuration: a strict YAML schema with line-numbered errors, resolved and re-loadable.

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
    model: {preset: priest_germer_shadowed, options: {bulk: [polarized_bulk]}}
    parameters: {n: {prior: uniform, lower: 1.2, upper: 2.5}, ...}
    fit:
      likelihood: {}                       # pbrdf_fit.fit.LikelihoodOptions keys
      optimizer: {n_starts: 4}
      sampler: {max_steps: 2000}           # or false: MAP only
      n_check_draws: 10
    spectral: {approach: recommend, negative_gain: clamp}
    export: {enabled: true, force: false, material_id: 1, formats: [dirsig]}   # or [dirsig, mitsuba]
    report: {enabled: true}                # <output>/report.html
    scenes: []                             # scene specs (pbrdf_fit.scene), rendered into the report

Unknown keys are errors naming the nearest valid key and the line; types are checked; files must
exist. :func:`resolve` returns the complete configuration with every default filled in and paths
made absolute — written next to the results, it re-loads to the same run.
"""

from __future__ import annotations

import difflib
from pathlib import Path

import yaml

from .errors import ConfigError

__all__ = ["load_config", "read_yaml", "resolve", "dump_config", "SCHEMA"]

_ANY = object()

# key -> (type(s) or nested schema dict, default). A nested dict is a sub-schema; _ANY skips checks.
SCHEMA = {
    "name": (str, None),
    "output": (str, "output"),
    "seed": (int, 0),
    "data": ({
        "goniometer": ((list, str), None),
        "format": ((str, type(None)), None),
        "column_map": ((str, type(None)), None),
        "on_invalid": (str, "raise"),
        "wavelengths": ((list, type(None)), None),
        "dhr": ({
            "path": (str, None),
            "format": ((str, type(None)), None),
            "theta_i_deg": ((int, float, type(None)), None),
            "specular_included": ((bool, type(None)), None),
            "wavelength_unit": ((str, type(None)), None),
            "value_unit": ((str, type(None)), None),
        }, {}),
    }, None),
    "model": ({"preset": (str, None), "options": (dict, {})}, None),
    "parameters": (dict, None),
    "fit": ({
        "likelihood": (dict, {}),
        "optimizer": (dict, {}),
        "sampler": ((dict, bool), {}),
        "n_check_draws": (int, 10),
    }, {}),
    "spectral": ({"approach": (str, "recommend"), "negative_gain": (str, "clamp")}, {}),
    "export": ({"enabled": (bool, True), "force": (bool, False), "material_id": (int, 1),
                "formats": (list, ["dirsig"])}, {}),
    "report": ({"enabled": (bool, True)}, {}),
    "scenes": (list, []),
}
REQUIRED = {"name", "data", "model", "parameters", "data.goniometer", "model.preset"}
PATHS = {"output", "data.goniometer", "data.column_map", "data.dhr.path"}


class _Lines(dict):
    """A mapping that remembers the line of each key (1-based)."""

    lines: dict


class _Loader(yaml.SafeLoader):
    pass


def _construct_mapping(loader, node):
    loader.flatten_mapping(node)
    out = _Lines()
    out.lines = {}
    for k_node, v_node in node.value:
        key = loader.construct_object(k_node, deep=True)
        if key in out:
            raise ConfigError(f"line {k_node.start_mark.line + 1}: duplicate key {key!r}")
        out[key] = loader.construct_object(v_node, deep=True)
        out.lines[key] = k_node.start_mark.line + 1
    return out


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _where(path, mapping, key):
    line = getattr(mapping, "lines", {}).get(key)
    return f"{path}, line {line}" if line else str(path)


def _check(mapping, schema, prefix, source, base):
    if not isinstance(mapping, dict):
        raise ConfigError(f"{source}: {prefix or 'the file'} must be a mapping, got {type(mapping).__name__}")
    out = {}
    for key in mapping:
        if key not in schema:
            close = difflib.get_close_matches(str(key), list(schema), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(f"{_where(source, mapping, key)}: unknown key "
                              f"{prefix + str(key)!r}{hint} (valid: {', '.join(schema)})")
    for key, (typ, default) in schema.items():
        full = prefix + key
        if key not in mapping:
            if full in REQUIRED:
                raise ConfigError(f"{source}: required key {full!r} is missing")
            value = default
            if isinstance(typ, dict):
                value = _check(dict(default or {}), typ, full + ".", source, base) if default is not None else None
            out[key] = value
            continue
        value = mapping[key]
        if isinstance(typ, dict):
            out[key] = _check(value, typ, full + ".", source, base)
            continue
        types = typ if isinstance(typ, tuple) else (typ,)
        if typ is not _ANY and not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
            names = " or ".join("null" if t is type(None) else t.__name__ for t in types)
            raise ConfigError(f"{_where(source, mapping, key)}: {full} = {value!r} has type "
                              f"{type(value).__name__}; expected {names}")
        if full in PATHS and value is not None:
            value = _path(value, full, mapping, key, source, base)
        out[key] = value
    return out


def _path(value, full, mapping, key, source, base):
    vals = value if isinstance(value, list) else [value]
    res = []
    for v in vals:
        if not isinstance(v, str):
            raise ConfigError(f"{_where(source, mapping, key)}: {full} entries must be paths, got {v!r}")
        p = (base / v).resolve() if not Path(v).is_absolute() else Path(v)
        if full != "output" and not p.exists():
            raise ConfigError(f"{_where(source, mapping, key)}: {full}: file {str(p)!r} does not exist")
        res.append(str(p))
    return res if isinstance(value, list) or full == "data.goniometer" else res[0]


def load_config(path) -> dict:
    """Read and validate a run file; returns the resolved configuration (see :func:`resolve`)."""
    return resolve(read_yaml(path), source=Path(path))


def read_yaml(path, what="run configuration"):
    """The mapping in a YAML file (line-numbered for error messages), not yet validated."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{what} {str(path)!r} does not exist")
    try:
        raw = yaml.load(path.read_text(encoding="utf-8"), Loader=_Loader)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f", line {mark.line + 1}" if mark else ""
        raise ConfigError(f"{path}{where}: not valid YAML ({getattr(e, 'problem', e)})") from e
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not UTF-8 text") from e
    return raw


def resolve(raw, source="<config>") -> dict:
    """Validate ``raw`` (a mapping) and fill in every default; paths become absolute."""
    base = Path(source).resolve().parent if source != "<config>" else Path.cwd()
    cfg = _check(raw if raw is not None else {}, SCHEMA, "", source, base)
    from .io import ON_INVALID
    from .spectral.interpolation import APPROACHES, NEGATIVE_GAIN

    for section, key, allowed in (("spectral", "approach", ("recommend", *APPROACHES)),
                                  ("spectral", "negative_gain", NEGATIVE_GAIN),
                                  ("data", "on_invalid", ON_INVALID)):
        if cfg[section][key] not in allowed:
            where = _where(source, (raw or {}).get(section, {}), key)
            raise ConfigError(f"{where}: {section}.{key} = {cfg[section][key]!r}; allowed: "
                              f"{', '.join(allowed)}")
    if cfg["fit"]["sampler"] is True:
        cfg["fit"]["sampler"] = {}
    if cfg["spectral"]["approach"] in ("II", "III", "recommend") and not cfg["data"]["dhr"].get("path"):
        raise ConfigError(f"{source}: spectral.approach = {cfg['spectral']['approach']!r} needs "
                          "data.dhr.path (a sphere spectrum); use approach: I without one")
    return _plain(cfg)


def _plain(obj):
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


def dump_config(cfg) -> str:
    return "# resolved pbrdf_fit run configuration (re-load it to repeat the run)\n" + \
        yaml.safe_dump(_plain(cfg), sort_keys=False)
