"""The run file's model and parameter declarations, built while reading.

``model: {preset, options}`` is checked against :data:`~pbrdf_fit.models.PRESETS` (option types
from :class:`~pbrdf_fit.models.presets.Preset`) and built; ``parameters`` must cover the model's
parameters, each ``{fixed: value}`` or ``{prior: kind, ...}`` with a kind of
:data:`~pbrdf_fit.fit.priors.PRIORS` and that prior's dataclass fields, built with
:func:`~pbrdf_fit.fit.parameters.parameter_from_dict`. An explicit ``lower``/``upper`` outside the
model's physical domain is an error (it used to be clipped silently). The top-level model and
every ``compare`` candidate go through the same :func:`model_and_parameters`.
"""

from __future__ import annotations

import dataclasses
import difflib

from .._io_util import MAX_NAME
from ..errors import ConfigError, PbrdfError
from .nodes import Bool, Custom, Float, List, Map, Str, fail, node_for_annotation, where
from .yaml_safe import quote

__all__ = ["build_model", "build_parameters", "model_and_parameters", "line_of"]


def line_of(mapping, key):
    """The line of ``key`` in a line-numbered mapping (None when unknown)."""
    return getattr(mapping, "lines", {}).get(key)


def _registries() -> dict:
    """Option -> the registry its names come from (checked even where the preset would not use
    the option, e.g. a distribution with ``specular: false``: a typo is never ignored)."""
    from ..models.terms import BULK_TERMS, BULK_VARIANTS
    from ..physics.facets import DISTRIBUTIONS
    from ..physics.shadowing import SHADOWING

    return {"distribution": DISTRIBUTIONS, "shadowing": SHADOWING, "bulk": BULK_TERMS,
            "bulk_variant": BULK_VARIANTS}


def _preset_option_nodes(preset_name) -> dict:
    from ..models import PRESETS

    preset = PRESETS[preset_name]
    regs = _registries()
    nodes = {}
    for f in dataclasses.fields(preset):
        if f.name in ("name", "doc"):
            continue
        node = node_for_annotation(f.type, getattr(preset, f.name))
        reg = regs.get(f.name)
        if reg is not None:
            choice = Str(lambda reg=reg: list(reg), what=reg.kind)
            node = List(choice) if isinstance(node, List) else choice
        nodes[f.name] = node
    return nodes


def build_model(spec, path, ctx, line):
    """The :class:`~pbrdf_fit.models.Model` of ``{preset, options}`` (a ConfigError naming the key)."""
    from ..models import PRESETS, model

    spec = Map({"preset": (Str(lambda: list(PRESETS), what="preset"), None), "options": (Custom(_plain_map), {})},
               required=frozenset({"preset"})).check(spec, path, ctx, line)
    nodes = _preset_option_nodes(spec["preset"])
    opt_lines = getattr(spec["options"], "lines", {})
    for k, v in spec["options"].items():
        where_k = f"{path}.options.{k}"
        for s in (v if isinstance(v, list) else [v]):
            if isinstance(s, str) and len(s) > MAX_NAME:
                fail(ctx, opt_lines.get(k, line), where_k, f"= {quote(s)} is {len(s)} characters "
                                                          f"long; option values are names of at "
                                                          f"most {MAX_NAME}")
        if k in nodes and nodes[k] is not None:
            nodes[k].check(v, where_k, ctx, opt_lines.get(k, line))
    try:
        m = model(spec["preset"], **spec["options"])
    except PbrdfError as e:
        raise ConfigError(f"{where(ctx, line)}: {path}: {e}") from e
    except TypeError as e:       # an option value of the wrong shape deep in a term
        raise ConfigError(f"{where(ctx, line)}: {path}.options: {quote(str(e))[1:-1]}") from e
    return spec, m


def _plain_map(value, path, ctx, line):
    if not isinstance(value, dict):
        fail(ctx, line, path, f"= {quote(value)} is a {type(value).__name__}; expected a mapping")
    return value


def _declaration_node(kind_cls):
    fields = {"prior": (Str(), None), "shared": (Bool(), False)}
    for f in dataclasses.fields(kind_cls):
        node = node_for_annotation(f.type, None)
        if isinstance(node, Float):
            node = Float(allow_inf=True)
        default = f.default if f.default is not dataclasses.MISSING else None
        fields[f.name] = (node, default)
    return fields


def build_parameters(decls, model, path, ctx, line):
    """``{name: FitParameter}`` for every model parameter (checked against the model's domain)."""
    from ..fit.parameters import parameter_from_dict
    from ..fit.priors import PRIORS

    decls = _plain_map(decls, path, ctx, line)
    lines = getattr(decls, "lines", {})
    names = list(model.parameter_names)
    missing = [p for p in names if p not in decls]
    unknown = [p for p in decls if p not in names]
    if missing or unknown:
        hint = ""
        for u in unknown:
            close = difflib.get_close_matches(str(u), missing or names, n=1)
            hint += f"; {u!r}: did you mean {close[0]!r}?" if close else ""
        raise ConfigError(f"{where(ctx, line)}: {path}: model {model.name!r} has parameters "
                          f"{names}; missing {missing}, unknown {[str(u) for u in unknown]}{hint}")
    out, plain = {}, {}
    for name in names:
        spec, ln, p = decls[name], lines.get(name, line), f"{path}.{name}"
        if not isinstance(spec, dict):
            fail(ctx, ln, p, f"= {quote(spec)} is a {type(spec).__name__}; expected a mapping "
                             "{fixed: value} or {prior: kind, ...}")
        if "fixed" in spec:
            fields = {"fixed": (Float(), None), "shared": (Bool(), False)}
        else:
            if "prior" not in spec:
                fail(ctx, ln, p, f"= {quote(spec)} has neither 'fixed' nor 'prior'; allowed "
                                 f"{{fixed: value}} or {{prior: kind, ...}} with kind one of "
                                 f"{', '.join(PRIORS)}")
            Str(lambda: list(PRIORS), what="prior kind").check(spec["prior"], f"{p}.prior", ctx,
                                            line_of(spec, "prior") or ln)
            fields = _declaration_node(PRIORS[spec["prior"]])
        checked = Map(fields).check(spec, p, ctx, ln)
        given = {k: v for k, v in checked.items() if k in spec}
        try:
            fp = parameter_from_dict(name, given)
        except PbrdfError as e:
            raise ConfigError(f"{where(ctx, ln)}: {p}: {e}") from e
        _in_domain(model.parameters[name], given, p, ctx, spec, ln)
        out[name], plain[name] = fp, given
    return plain, out


def _in_domain(ps, given, path, ctx, spec, line):
    """Explicit prior bounds outside the model's domain are errors (no silent clipping)."""
    lo, hi = given.get("lower"), given.get("upper")
    if lo is not None and lo < ps.lower:
        fail(ctx, line_of(spec, "lower") or line, f"{path}.lower",
             f"= {lo!r} is below the physical domain {ps.domain_text()} of {ps.name!r}; allowed "
             f">= {ps.lower:g} (it would be clipped silently)")
    if hi is not None and hi > ps.upper:
        fail(ctx, line_of(spec, "upper") or line, f"{path}.upper",
             f"= {hi!r} is above the physical domain {ps.domain_text()} of {ps.name!r}; allowed "
             f"<= {ps.upper:g} (it would be clipped silently)")


def model_and_parameters(out, raw, path, ctx):
    """``model`` and ``parameters`` together (the declarations must cover the model)."""
    prefix = f"{path}." if path else ""
    spec, m = build_model(raw.get("model"), prefix + "model", ctx, line_of(raw, "model"))
    out["model"] = {"preset": spec["preset"], "options": dict(spec["options"])}
    out["parameters"], _ = build_parameters(raw.get("parameters"), m, prefix + "parameters", ctx,
                                            line_of(raw, "parameters"))
