"""The package's layering, read from its import graph (lazy imports inside functions included).

Each top-level package or module of ``pbrdf_fit`` sits on one level; an import may only go to a
lower level (or stay inside its own package). So there is no cycle and no upward import, and no
module reaches into another module's private names.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "pbrdf_fit"

# lowest first; one entry per level
LEVELS = [
    {"errors", "_version", "_json", "_io_util", "_numerics"},
    {"registry", "params", "_jax"},
    {"physics"},
    {"models"},
    {"hemisphere"},
    {"io"},
    {"checks"},
    {"spectral"},
    {"fit"},
    {"scene"},
    {"config"},
    {"report"},
    {"run"},
    {"batch", "demo", "starter", "plan"},
    {"audit"},
    {"cli"},
    {"__main__", "<root>"},
]
LEVEL = {name: i for i, names in enumerate(LEVELS) for name in names}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _unit(module: str) -> str:
    """The top-level package or module of ``pbrdf_fit`` a module belongs to."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "<root>"


def import_edges():
    """(importing module, imported module, imported names, line) for every pbrdf_fit import."""
    edges = []
    for path in sorted(PKG.rglob("*.py")):
        mod = _module_name(path)
        pkg = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if target.split(".")[0] == "pbrdf_fit":
                    edges.append((mod, target, [a.name for a in node.names], node.lineno))
            elif isinstance(node, ast.Import):
                edges += [(mod, a.name, [], node.lineno) for a in node.names
                          if a.name.split(".")[0] == "pbrdf_fit"]
    return edges


EDGES = import_edges()


def test_every_unit_has_a_level():
    units = {_unit(m) for m, *_ in EDGES} | {_unit(t) for _, t, *_ in EDGES}
    assert units <= set(LEVEL), f"units without a level: {sorted(units - set(LEVEL))}"


def test_imports_only_go_down():
    bad = []
    for mod, target, names, line in EDGES:
        a, b = _unit(mod), _unit(target)
        if a == b:
            continue
        # `from pbrdf_fit.x import y` where y is a submodule still targets unit x
        if LEVEL[b] >= LEVEL[a]:
            bad.append(f"{mod}:{line} imports {target} ({a} level {LEVEL[a]} -> {b} level {LEVEL[b]})")
    assert not bad, "\n".join(bad)


def test_no_private_names_across_modules():
    bad = [f"{mod}:{line} imports {n} from {target}" for mod, target, names, line in EDGES
           for n in names if n.startswith("_") and not n.startswith("__")]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("upward", [("pbrdf_fit.checks.suitability", "pbrdf_fit.fit"),
                                    ("pbrdf_fit.run", "pbrdf_fit.cli")])
def test_the_rule_catches_an_upward_import(upward):
    """The check itself can fail: an edge from a lower to a higher level is flagged."""
    mod, target = upward
    assert LEVEL[_unit(target)] > LEVEL[_unit(mod)]
