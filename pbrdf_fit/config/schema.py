"""The run file's schema, built from the code it configures (never a second hand-written list).

* ``fit.sampler`` — the keyword arguments of :func:`~pbrdf_fit.fit.sample.sample_posterior`,
  ``fit.optimizer`` — those of :func:`~pbrdf_fit.fit.optimize.find_map` (both read with
  :func:`inspect.signature`, less the ones the run sets itself: :data:`SET_BY_THE_RUN`);
* ``fit.likelihood`` — the fields of :class:`~pbrdf_fit.fit.LikelihoodOptions` (their types from
  the dataclass), built while reading so its own checks speak here;
* ``parameters`` (:mod:`.declarations`) — one declaration per model parameter: ``fixed`` or a prior kind of
  :data:`~pbrdf_fit.fit.priors.PRIORS` with that prior's dataclass fields; bounds may not leave the
  model's physical domain (they used to be clipped silently);
* ``model`` — a preset of :data:`~pbrdf_fit.models.PRESETS` and its options (typed from
  :class:`~pbrdf_fit.models.presets.Preset`), built while reading;
* ``scenes`` — :func:`~pbrdf_fit.scene.scene_spec_from_dict`;
* reserved for model comparison (validated, passed through, not used by ``run`` yet): ``compare``,
  ``data.held_out``, ``index_literature``.

:data:`CONSTRAINTS` holds the ranges that a signature cannot say (``max_steps >= 1``); a keyword
without a constraint and without a typed default is not settable from a run file, and
``tests/test_config_schema.py`` fails until it gets one.
"""

from __future__ import annotations

import dataclasses
import inspect
import os
from functools import cache
from pathlib import Path

from ..errors import ConfigError, PbrdfError
from .._io_util import unsafe_name_reason
from .declarations import build_model, build_parameters, line_of, model_and_parameters
from .nodes import (Bool, Custom, Either, Float, Int, List, Map, Optional, PathNode, Str, fail,
                    node_for_annotation, node_for_default, where)
from .yaml_safe import quote

__all__ = ["run_schema", "check_output_folder", "writable_folder_problem", "sampler_keys", "optimizer_keys", "SET_BY_THE_RUN", "CONSTRAINTS",
           "PATHS", "build_model", "build_parameters"]

#: keyword arguments the run passes itself (seed, progress bars, the chain file, --fresh)
SET_BY_THE_RUN = {"sample_posterior": ("objective", "u_map", "seed", "progress", "backend_path",
                                       "resume"),
                  "find_map": ("objective", "seed", "progress")}
#: path-valued keys (relative to the run file) — catalogues hash the files they name
PATHS = {"output", "data.goniometer", "data.column_map", "data.dhr.path", "data.held_out"}



def _export_formats():
    from ..io import EXPORT_FORMATS

    return EXPORT_FORMATS

def _moves():
    from ..fit.moves import MOVES
    return list(MOVES)


def _nlopt_local():
    import nlopt
    return [n for n in dir(nlopt) if n[:3] in ("LD_", "LN_") and isinstance(getattr(nlopt, n), int)]


def _rules():
    from ..hemisphere import RULES
    return list(RULES)


def _lik(name):
    from ..fit import likelihood
    return getattr(likelihood, name)


def _sampler_angles():
    from ..fit.sampler_bound import SAMPLER_ANGLES
    return SAMPLER_ANGLES


#: the largest counts a run file may ask for: beyond them a typo (an extra zero or three) would
#: exhaust memory or run for days instead of failing
MAX_WALKERS, MAX_STEPS, MAX_STARTS, MAX_EVALS, MAX_ORDER = 100_000, 10_000_000, 10_000, 10**8, 1024

#: ranges a signature cannot say, by function and keyword
CONSTRAINTS = {
    "sample_posterior": {
        "nwalkers": Optional(Int(2, MAX_WALKERS)), "max_steps": Int(1, MAX_STEPS),
        "check_every": Int(1, MAX_STEPS),
        "tau_factor": Float(0, lower_open=True), "tau_rtol": Float(0, lower_open=True),
        "r_hat_below": Optional(Float(1.0, lower_open=True)),
        "init_scale": Float(0, lower_open=True), "moves": Str(_moves, what="emcee move"),
        "adapt_steps": Int(0, MAX_STEPS), "max_seconds": Optional(Float(0, 1e7, lower_open=True)),
        "ess_above": Optional(Float(0, lower_open=True)),
    },
    "find_map": {
        "start": Optional(List(Float(), min_len=1)), "n_starts": Int(1, MAX_STARTS),
        "n_screen": Int(0, MAX_EVALS),
        "algorithm": Str(_nlopt_local, what="nlopt local algorithm"), "xtol_rel": Float(0, lower_open=True),
        "ftol_rel": Float(0), "maxeval": Int(1, MAX_EVALS), "constraint_tol": Float(0, lower_open=True),
        "unconstrained_first": Bool(), "stall_nats": Float(0, lower_open=True),
        "stall_window": Int(1, MAX_EVALS),
    },
    "LikelihoodOptions": {
        "f00_residual": Str(lambda: _lik("F00_RESIDUALS")), "noise": Str(lambda: _lik("NOISE")),
        "dhr": Str(lambda: _lik("DHR_MODES")), "nu": Float(0, lower_open=True),
        "dhr_k_sigma": Float(0, lower_open=True),
        "theta_grid_deg": List(Float(0.0, 90.0), min_len=1), "rule": Str(_rules),
        "dhr_rule": Str(_rules), "order": Int(1, MAX_ORDER), "sampler_order": Int(1, MAX_ORDER),
        "dhr_order": Int(1, MAX_ORDER), "margin": Float(0), "max_exchange_rounds": Int(0, 100),
        "tempering": Float(0.0, 1.0), "sampler_angles": Str(_sampler_angles),
        "sampler_sigmas": Float(0, lower_open=True), "sampler_dhr_tol": Float(0.0),
    },
}


def _keyword_schema(fn, name) -> dict:
    sig = inspect.signature(fn)
    fields = {}
    for p in sig.parameters.values():
        if p.name in SET_BY_THE_RUN[name] or p.kind is not p.KEYWORD_ONLY:
            continue
        node = CONSTRAINTS[name].get(p.name) or node_for_default(p.default)
        if node is not None:
            fields[p.name] = (node, p.default)
    return fields


@cache
def sampler_keys() -> dict:
    from ..fit.sample import sample_posterior
    return _keyword_schema(sample_posterior, "sample_posterior")


@cache
def optimizer_keys() -> dict:
    from ..fit.optimize import find_map
    return _keyword_schema(find_map, "find_map")


@cache
def likelihood_keys() -> dict:
    from ..fit import LikelihoodOptions

    out = {}
    for f in dataclasses.fields(LikelihoodOptions):
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        node = CONSTRAINTS["LikelihoodOptions"].get(f.name) or node_for_annotation(f.type, default)
        out[f.name] = (node, list(default) if isinstance(default, tuple) else default)
    return out


def _build_likelihood(out, raw, path, ctx):
    from ..fit import LikelihoodOptions

    given = {k: tuple(v) if isinstance(v, list) else v for k, v in out.items()}
    try:
        LikelihoodOptions(**given)
    except PbrdfError as e:
        raise ConfigError(f"{where(ctx, line_of(raw, next(iter(raw), None)))}: {path}: {e}") from e


def _sampler_after(out, raw, path, ctx):
    from ..fit.moves import MOVES

    keys = sampler_keys()
    got = {k: out.get(k, keys[k][1]) for k in ("moves", "adapt_steps", "max_steps")}
    if MOVES[got["moves"]].adaptive and not 0 < got["adapt_steps"] < got["max_steps"]:
        fail(ctx, line_of(raw, "adapt_steps") or line_of(raw, "moves"), f"{path}.adapt_steps",
             f"= {got['adapt_steps']!r}: moves {got['moves']!r} needs a pilot of at least 1 step "
             f"and fewer than max_steps = {got['max_steps']}")


def _as_given(value, path, ctx, line):
    return value            # checked with the parameters by model_and_parameters


# ---------------------------------------------------------------------------- names, output, scenes
def _safe_name(value):
    return unsafe_name_reason(value)


def check_output_folder(value, path, ctx, line):
    """An output folder path: absolute, usable, not a file (whether it is writable is checked by
    the run's pre-flight, :func:`writable_folder_problem`: a finished run folder on read-only
    media still re-loads)."""
    return _output(value, path, ctx, line)


def writable_folder_problem(folder) -> str | None:
    """Why ``folder`` (existing or to be created) cannot be written, or None."""
    p = Path(folder)
    parent = p
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        return f"{str(parent)!r} is not a writable folder"
    return None


def _output(value, path, ctx, line):
    if not isinstance(value, str):
        fail(ctx, line, path, f"= {quote(value)} has type {type(value).__name__}; expected a path")
    if not value.strip() or "\x00" in value:
        fail(ctx, line, path, f"= {quote(value)} is not a usable folder path; give a folder name, "
                              "e.g. output: runs/NAME")
    p = Path(value)
    p = p if p.is_absolute() else ctx.base / p
    try:
        p = p.resolve()
        if any(len(part.encode()) > 255 for part in p.parts):
            raise OSError(36, "a folder name is longer than 255 bytes")
        exists_not_dir = p.exists() and not p.is_dir()
    except (OSError, RuntimeError) as e:
        fail(ctx, line, path, f"= {quote(value)} is not a usable folder path "
                              f"({quote(getattr(e, 'strerror', None) or str(e))[1:-1]})")
    if exists_not_dir:
        fail(ctx, line, path, f"= {quote(str(p))} exists and is not a folder; allowed a folder "
                              "(new or existing)")
    return str(p)


def _scenes(value, path, ctx, line):
    from ..scene import scene_spec_from_dict

    if not isinstance(value, list):
        fail(ctx, line, path, f"= {quote(value)} has type {type(value).__name__}; expected a list "
                              "of scene mappings")
    names = {}
    for i, d in enumerate(value):
        ln = line
        try:
            spec = scene_spec_from_dict(d, where=f"{path}[{i}]")
        except ConfigError as e:
            raise ConfigError(f"{where(ctx, ln)}: {e}") from e
        if spec.name in names:
            fail(ctx, ln, path, f"names must be unique; {quote(spec.name)} is used by "
                                f"{path}[{names[spec.name]}] and {path}[{i}]")
        names[spec.name] = i
    return value


def _range(value, path, ctx, line):
    if not isinstance(value, list) or len(value) != 2:
        fail(ctx, line, path, f"= {quote(value)}; expected [lower, upper] (two numbers)")
    lo, hi = (Float().check(v, f"{path}[{i}]", ctx, line) for i, v in enumerate(value))
    if lo > hi:
        fail(ctx, line, path, f"= {quote(value)}: lower {lo!r} > upper {hi!r}; allowed lower <= upper")
    return list(value)


def _candidates(value, path, ctx, line):
    if not isinstance(value, list):
        fail(ctx, line, path, f"= {quote(value)} has type {type(value).__name__}; expected a list "
                              "of candidates {name, model, parameters}")
    node = Map({"name": (Str(nonempty=True, validate=_safe_name), None),
                "model": (Custom(_as_given), None), "parameters": (Custom(_as_given), None)},
               required=frozenset({"name", "model", "parameters"}), after=model_and_parameters)
    out, seen = [], set()
    for i, c in enumerate(value):
        got = node.check(c, f"{path}[{i}]", ctx, line)
        if got["name"] in seen:
            fail(ctx, line, f"{path}[{i}].name", f"= {quote(got['name'])} repeats a candidate name")
        seen.add(got["name"])
        out.append(got)
    return out


def _column_map(value, path, ctx, line):
    from ..io.column_map import load_column_map

    p = PathNode().check(value, path, ctx, line)
    try:
        load_column_map(p)
    except PbrdfError as e:
        raise ConfigError(f"{where(ctx, line)}: {path}: {e}") from e
    return p


# ---------------------------------------------------------------------------- the whole file
def _top_after(out, raw, path, ctx):
    if "output" not in raw:                       # the default, relative to the run file too
        out["output"] = _output(out["output"], "output", ctx, None)
    model_and_parameters(out, raw, path, ctx)
    if out["fit"]["sampler"] is True:
        out["fit"]["sampler"] = {}
    sp = out["spectral"]
    if sp["approach"] in ("II", "III", "recommend") and not out["data"]["dhr"].get("path"):
        raise ConfigError(f"{where(ctx, line_of(raw, 'spectral'))}: spectral.approach = "
                          f"{sp['approach']!r} needs data.dhr.path (a sphere spectrum); use "
                          "approach: I without one")
    from ..fit import LikelihoodOptions
    from ..fit.api import t1_reference_conflict

    fitted = out["fit"]["likelihood"].get("dhr", LikelihoodOptions.dhr)
    if not out["data"]["dhr"]["t1_reference"] and fitted != "none":
        raise ConfigError(f"{where(ctx, line_of(raw, 'data'))}: "
                          + t1_reference_conflict(fitted, "data.dhr.t1_reference = false",
                                                  "fit.likelihood.dhr"))
    held = set(out["data"]["held_out"])
    both = [g for g in out["data"]["goniometer"] if g in held]
    if both:
        raise ConfigError(f"{where(ctx, line_of(raw, 'data'))}: data.held_out: {quote(both[0])} is "
                          "also in data.goniometer; held-out data must not be fitted")


def _goniometer(value, path, ctx, line):
    if isinstance(value, str):
        value = [value]
    return List(PathNode(), min_len=1, unique=True).check(value, path, ctx, line)


@cache
def run_schema() -> Map:
    from ..io import ON_INVALID
    from ..io.run_data import DHR_LOADER_KEYS
    from ..spectral.interpolation import APPROACHES, NEGATIVE_GAIN

    # the sphere-spectrum loader's keywords (io.run_data passes exactly these to it), each optional
    loader = {"format": Str(), "wavelength_unit": Str(), "value_unit": Str(),
              "theta_i_deg": Float(0.0, 90.0, upper_open=True), "specular_included": Bool()}
    dhr = Map({"path": (Optional(PathNode()), None),
               **{k: (Optional(loader[k]), None) for k in DHR_LOADER_KEYS},
               "t1_reference": (Bool(), True)})
    data = Map({
        "goniometer": (Custom(_goniometer, "a list of goniometer files"), None),
        "format": (Optional(Str()), None),
        "column_map": (Optional(Custom(_column_map, "a column-map YAML file")), None),
        "on_invalid": (Str(ON_INVALID), "raise"),
        "wavelengths": (Optional(List(Float(0.0, lower_open=True), min_len=1, unique=True)), None),
        "dhr": (dhr, {}),
        "held_out": (List(PathNode(), unique=True), []),
    }, required=frozenset({"goniometer"}))
    # the keyword mappings keep only what the run file gives: the functions' defaults apply
    sampler = Map(sampler_keys(), after=_sampler_after, fill=False)
    fit = Map({
        "likelihood": (Map(likelihood_keys(), after=_build_likelihood, fill=False), {}),
        "optimizer": (Map(optimizer_keys(), fill=False), {}),
        "sampler": (Either((bool,), Bool(), sampler), {}),
        "n_check_draws": (Int(0), 10),
    })
    literature = Map({"n": (Custom(_range, "[lower, upper]"), None),
                      "k": (Optional(Custom(_range, "[lower, upper]")), None)},
                     required=frozenset({"n"}))
    return Map({
        "name": (Str(nonempty=True, validate=_safe_name), None),
        "output": (Custom(_output, "a folder"), "output"),
        "seed": (Int(0, 2**63 - 1), 0),
        "data": (data, None),
        "model": (Custom(_as_given), None),
        "parameters": (Custom(_as_given), None),
        "fit": (fit, {}),
        "spectral": (Map({"approach": (Str(lambda: ["recommend", *APPROACHES]), "recommend"),
                          "negative_gain": (Str(NEGATIVE_GAIN), "clamp")}), {}),
        "export": (Map({"enabled": (Bool(), True), "force": (Bool(), False),
                        "material_id": (Int(0), 1),
                        "formats": (List(Str(_export_formats), min_len=1, unique=True),
                                    ["dirsig"])}), {}),
        "report": (Map({"enabled": (Bool(), True)}), {}),
        "scenes": (Custom(_scenes, "a list of scenes"), []),
        "compare": (Custom(_candidates, "a list of candidates"), []),
        "index_literature": (Optional(literature), None),
    }, required=frozenset({"name", "data", "model", "parameters"}), after=_top_after)

