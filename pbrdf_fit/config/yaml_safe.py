"""Reading YAML run files safely: size limits, alias-expansion limits, line numbers, duplicate keys.

:func:`read_yaml` refuses a file over :data:`MAX_FILE_BYTES`, a document whose aliases would
expand to more than :data:`MAX_EXPANDED_NODES` nodes (the "billion laughs" bomb is refused while
the file is composed, before anything is built), deeper than :data:`MAX_DEPTH` levels, non-string
or duplicate mapping keys and every non-standard tag (``!!python/...``: PyYAML's safe loader).
Mappings come back as :class:`Lines` dicts that remember the line of each key, so the schema can
name the line of a bad value. Quoted input in messages is cut by :func:`quote`.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from ..errors import ConfigError

__all__ = ["read_yaml", "parse_yaml", "Lines", "quote", "MAX_FILE_BYTES", "MAX_EXPANDED_NODES",
           "MAX_DEPTH", "MAX_QUOTED"]

MAX_FILE_BYTES = 2_000_000      # a run file or catalogue is a few kB; 2 MB is generous
MAX_EXPANDED_NODES = 100_000    # YAML nodes after alias expansion
MAX_DEPTH = 50                  # nesting levels
MAX_QUOTED = 200                # characters of input quoted in an error message


def quote(value, limit=MAX_QUOTED) -> str:
    """``repr(value)`` cut to about ``limit`` characters (a message never echoes a whole file)."""
    text = repr(value)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... (cut; {len(text)} characters)"


class Lines(dict):
    """A mapping that remembers the line of each key (1-based) in :attr:`lines`."""

    lines: dict

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.lines = {}


class _Loader(yaml.SafeLoader):
    pass


def _construct_mapping(loader, node):
    loader.flatten_mapping(node)
    out = Lines()
    for k_node, v_node in node.value:
        line = k_node.start_mark.line + 1
        key = loader.construct_object(k_node, deep=True)
        if not isinstance(key, str):
            raise ConfigError(f"line {line}: mapping key {quote(key)} is a "
                              f"{type(key).__name__}; keys must be plain names (strings)")
        if key in out:
            raise ConfigError(f"line {line}: duplicate key {quote(key)}")
        out[key] = loader.construct_object(v_node, deep=True)
        out.lines[key] = line
    return out


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _check_expansion(root) -> None:
    """Refuse a node graph whose tree (aliases expanded) is too large or too deep, in time linear
    in the number of distinct nodes (sizes are memoized per node, never expanded)."""
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    # iterative post-order walk over distinct nodes
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if key in size and not done:
            continue
        children = []
        if isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        elif isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        if not done:
            size[key] = -1                       # in progress (a recursive alias is refused)
            stack.append((node, True))
            for c in children:
                if size.get(id(c)) == -1:
                    raise ConfigError(f"line {c.start_mark.line + 1}: a recursive YAML alias")
                if id(c) not in size:
                    stack.append((c, False))
            continue
        size[key] = 1 + sum(size[id(c)] for c in children)
        depth[key] = 1 + max((depth[id(c)] for c in children), default=0)
        if size[key] > MAX_EXPANDED_NODES:
            raise ConfigError(f"line {node.start_mark.line + 1}: the YAML aliases here expand to "
                              f"more than {MAX_EXPANDED_NODES:,} nodes (the limit); write the "
                              "values out instead of nesting aliases")
        if depth[key] > MAX_DEPTH:
            raise ConfigError(f"line {node.start_mark.line + 1}: nesting deeper than {MAX_DEPTH} "
                              "levels (the limit)")


def parse_yaml(text: str, source="<string>"):
    """The document in ``text`` (see the module docstring for what is refused)."""
    try:
        loader = _Loader(text)
        try:
            node = loader.get_single_node()
            if node is None:
                return None
            _check_expansion(node)
            return loader.construct_document(node)
        finally:
            loader.dispose()
    except ConfigError as e:
        raise ConfigError(f"{source}, {e}" if str(e).startswith("line ") else f"{source}: {e}") from e
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f", line {mark.line + 1}" if mark else ""
        problem = getattr(e, "problem", None) or str(e)
        raise ConfigError(f"{source}{where}: not valid YAML ({quote(problem)[1:-1]})") from e
    except RecursionError as e:
        raise ConfigError(f"{source}: nesting too deep to read (limit {MAX_DEPTH} levels)") from e


def read_yaml(path, what="run configuration"):
    """The mapping in a YAML file (line-numbered for error messages), not yet validated."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{what} {quote(str(path))} does not exist")
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise ConfigError(f"{path}: {size:,} bytes is over the {MAX_FILE_BYTES:,}-byte limit for "
                          f"a {what}; is this the right file?")
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not UTF-8 text (byte offset {e.start})") from e
    if "\x00" in text:
        raise ConfigError(f"{path}: contains a NUL byte; not a text file")
    return parse_yaml(text, source=path)
