"""Schema nodes: each checks one value at a key path and names the file, the line, the key path,
the bad value and what is allowed when it is wrong (one :class:`~pbrdf_fit.errors.ConfigError`).

A node's :meth:`Node.check` returns the value to keep (paths made absolute, defaults filled in).
Nothing is coerced: a string is never a number or a boolean, a boolean never a number.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ConfigError
from .yaml_safe import quote

__all__ = ["Ctx", "Node", "Int", "Float", "Str", "Bool", "Optional", "List", "Map", "PathNode",
           "Custom", "Either", "fail", "where", "node_for_default", "node_for_annotation", "plain"]


@dataclass
class Ctx:
    """Where the values come from: the file (for messages) and the folder relative paths use."""

    source: str
    base: Path


def where(ctx, line) -> str:
    return f"{ctx.source}, line {line}" if line else str(ctx.source)


def fail(ctx, line, path, msg):
    raise ConfigError(f"{where(ctx, line)}: {path}{' ' if msg.startswith('=') else ': '}{msg}")


def _type_names(types) -> str:
    return " or ".join("null" if t is type(None) else t.__name__ for t in types)


class Node:
    """Base: ``check(value, path, ctx, line) -> value``; ``describe()`` says what is allowed."""

    def check(self, value, path, ctx, line):
        raise NotImplementedError

    def describe(self) -> str:
        return type(self).__name__.lower()


def _type_error(ctx, line, path, value, expected):
    fail(ctx, line, path, f"= {quote(value)} has type {type(value).__name__}; expected {expected}")


@dataclass
class Int(Node):
    lower: int | None = None
    upper: int | None = None

    def check(self, value, path, ctx, line):
        if isinstance(value, bool) or not isinstance(value, int):
            _type_error(ctx, line, path, value, "int")
        if (self.lower is not None and value < self.lower) or \
                (self.upper is not None and value > self.upper):
            fail(ctx, line, path, f"= {quote(value)} is out of range; allowed {self.describe()}")
        return value

    def describe(self):
        if self.lower is not None and self.upper is not None:
            return f"an integer in [{self.lower}, {self.upper}]"
        if self.lower is not None:
            return f"an integer >= {self.lower}"
        return "an integer"


@dataclass
class Float(Node):
    """A real number (an int is accepted); finite unless ``allow_inf``."""

    lower: float = -math.inf
    upper: float = math.inf
    lower_open: bool = False
    upper_open: bool = False
    allow_inf: bool = False

    def check(self, value, path, ctx, line):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            _type_error(ctx, line, path, value, "a number")
        v = float(value)
        bad = math.isnan(v) or (not self.allow_inf and math.isinf(v))
        bad = bad or (v <= self.lower if self.lower_open else v < self.lower)
        bad = bad or (v >= self.upper if self.upper_open else v > self.upper)
        if bad:
            fail(ctx, line, path, f"= {quote(value)} is out of range; allowed {self.describe()}")
        return value

    def describe(self):
        if self.lower == -math.inf and self.upper == math.inf:
            return "a real number" if self.allow_inf else "a finite real number"
        lo = "(" if self.lower_open or self.lower == -math.inf else "["
        hi = ")" if self.upper_open or self.upper == math.inf else "]"
        return f"a number in {lo}{self.lower:g}, {self.upper:g}{hi}"


@dataclass
class Str(Node):
    """A string; ``choices`` (a callable returning the names, e.g. a registry) restricts it."""

    choices: object = None
    nonempty: bool = False
    validate: object = None          # callable(str) -> reason or None
    what: str = ""                   # "preset": the message says "unknown preset 'x'"

    def check(self, value, path, ctx, line):
        if not isinstance(value, str):
            _type_error(ctx, line, path, value, "a string")
        if self.nonempty and not value.strip():
            fail(ctx, line, path, f"= {quote(value)} is empty; allowed a non-empty string")
        if self.choices is not None:
            allowed = list(self.choices() if callable(self.choices) else self.choices)
            if value not in allowed:
                close = difflib.get_close_matches(value, allowed, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                bad = f": unknown {self.what} {quote(value)}" if self.what else " is not allowed"
                fail(ctx, line, path, f"= {quote(value)}{bad}{hint} (allowed: "
                                      f"{', '.join(map(str, allowed))})")
        if self.validate is not None:
            why = self.validate(value)
            if why:
                fail(ctx, line, path, f"= {quote(value)} {why}")
        return value

    def describe(self):
        return "a string"


class Bool(Node):
    def check(self, value, path, ctx, line):
        if not isinstance(value, bool):
            _type_error(ctx, line, path, value, "true or false")
        return value

    def describe(self):
        return "true or false"


@dataclass
class Optional(Node):
    node: Node

    def check(self, value, path, ctx, line):
        return None if value is None else self.node.check(value, path, ctx, line)

    def describe(self):
        return f"null or {self.node.describe()}"


@dataclass
class Either(Node):
    """``first`` if the value has one of ``first_types``, else ``second``."""

    first_types: tuple
    first: Node
    second: Node

    def check(self, value, path, ctx, line):
        node = self.first if isinstance(value, self.first_types) else self.second
        return node.check(value, path, ctx, line)


@dataclass
class List(Node):
    item: Node
    min_len: int = 0
    unique: bool = False

    def check(self, value, path, ctx, line):
        if not isinstance(value, list):
            _type_error(ctx, line, path, value, f"a list of {self.item.describe()}")
        if len(value) < self.min_len == 1:
            fail(ctx, line, path, f"= {quote(value)} is empty; allowed a non-empty list of "
                                  f"{self.item.describe()}")
        if len(value) < self.min_len:
            fail(ctx, line, path, f"= {quote(value)} has {len(value)} entries; allowed a list of "
                                  f"at least {self.min_len}")
        out = [self.item.check(v, f"{path}[{i}]", ctx, _line_of(v, line)) for i, v in enumerate(value)]
        if self.unique:
            seen = {}
            for i, v in enumerate(out):
                k = repr(v)
                if k in seen:
                    fail(ctx, line, path, f"entry [{i}] {quote(v)} repeats entry [{seen[k]}]; "
                                          "list each once")
                seen[k] = i
        return out

    def describe(self):
        return f"a list of {self.item.describe()}"


def _line_of(value, default):
    return default


@dataclass
class Map(Node):
    """A mapping with known keys: ``fields`` maps key -> (node, default); ``required`` keys have no
    default. Unknown keys are errors naming the nearest valid key."""

    fields: dict
    required: frozenset = frozenset()
    after: object = None            # callable(out, raw, path, ctx) for checks across keys
    fill: bool = True               # False: keep only the keys given (a function's own defaults)
    label: str = ""                 # "catalogue": "unknown catalogue key 'x'"

    def check(self, value, path, ctx, line):
        prefix = f"{path}." if path else ""
        if not isinstance(value, dict):
            fail(ctx, line, path or "the file", f"= {quote(value)} is a {type(value).__name__}; "
                                                "expected a mapping")
        lines = getattr(value, "lines", {})
        for key in value:
            if key not in self.fields:
                close = difflib.get_close_matches(str(key), list(self.fields), n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise ConfigError(f"{where(ctx, lines.get(key) or line)}: unknown "
                                  f"{self.label + ' ' if self.label else ''}key "
                                  f"{quote(prefix + str(key))}{hint} (valid: "
                                  f"{', '.join(self.fields)})")
        out = {}
        for key, (node, default) in self.fields.items():
            if key in value:
                out[key] = node.check(value[key], prefix + key, ctx, lines.get(key, line))
            elif key in self.required:
                raise ConfigError(f"{where(ctx, line)}: required key {prefix + key!r} is missing")
            elif not self.fill:
                continue
            elif isinstance(node, Map) and default is not None:
                out[key] = node.check(dict(default), prefix + key, ctx, line)
            else:
                out[key] = plain(default)
        if self.after is not None:
            self.after(out, value, path, ctx)
        return out

    def describe(self):
        return f"a mapping with keys {', '.join(self.fields)}"


def plain(v):
    """A deep copy made of dicts and lists only (tuples become lists): what YAML writes back."""
    if isinstance(v, dict):
        return {k: plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    return v


@dataclass
class PathNode(Node):
    """A path, relative to the run file's folder; ``kind`` "file" must be an existing file."""

    kind: str = "file"

    def check(self, value, path, ctx, line):
        if not isinstance(value, str):
            _type_error(ctx, line, path, value, "a path (string)")
        if not value.strip() or "\x00" in value:
            fail(ctx, line, path, f"= {quote(value)} is not a usable path")
        p = Path(value)
        p = p if p.is_absolute() else (ctx.base / p)
        try:
            p = p.resolve()
            is_file, is_dir = p.is_file(), p.is_dir()
        except (OSError, RuntimeError) as e:
            fail(ctx, line, path, f"= {quote(value)} is not a usable path "
                                  f"({quote(getattr(e, 'strerror', None) or str(e))[1:-1]})")
        if self.kind == "file" and not is_file:
            what = "is a folder, not a file" if is_dir else "does not exist"
            fail(ctx, line, path, f"file {quote(str(p))} {what}")
        return str(p)

    def describe(self):
        return "a path"


@dataclass
class Custom(Node):
    """A node whose check is a function ``(value, path, ctx, line) -> value``."""

    fn: object
    text: str = "a value"
    extra: dict = field(default_factory=dict)

    def check(self, value, path, ctx, line):
        return self.fn(value, path, ctx, line)

    def describe(self):
        return self.text


def node_for_default(value):
    """A node from a default value's type (a float default accepts an int)."""
    if isinstance(value, bool):
        return Bool()
    if isinstance(value, int):
        return Int(0)
    if isinstance(value, float):
        return Float()
    if isinstance(value, str):
        return Str()
    return None


def node_for_annotation(annotation, default):
    text = str(annotation).replace("typing.", "")
    if text == "bool":
        return Bool()
    if text == "int":
        return Int()
    if text == "float":
        return Float()
    if text == "str":
        return Str()
    if text.startswith("tuple"):
        inner = Str() if "str" in text else Float()
        return List(inner)
    return node_for_default(default)
