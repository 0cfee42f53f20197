"""A catalogue: the materials of one batch, each a run file plus overrides, keyed by content.

A catalogue file (``pbrdf-fit batch CATALOGUE.yaml``; relative paths are relative to it)::

    name: lab_catalogue
    output: ../reports/catalogue        # one folder per material under <output>/materials/
    scheduler: null                     # "tcp://host:8786": use that Dask cluster instead
    workers: null                       # local cluster: worker processes (default: one per core)
    defaults: {report: {enabled: true}} # merged into every material's run file
    materials:
      - white_paint.yaml                # a run file (pbrdf_fit.config)
      - {config: aluminium.yaml, name: al_6061, overrides: {seed: 3}}

``pbrdf-fit batch RUN.yaml RUN.yaml ...`` builds the same from a list of run files.

Each material's **key** is the SHA-256 of its resolved configuration (output folder left out), the
bytes of every input file it names and the pbrdf_fit version, so a material's results live in
``<output>/materials/<name>/<key[:12]>/``: a changed config or a changed data file gets a new folder
and never touches a finished one.
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

from .._io_util import unsafe_name_reason
from ..config import PATHS, read_yaml, resolve
from ..config.nodes import Ctx, Custom, Either, Int, List, Map, Optional, PathNode, Str
from ..config.schema import check_output_folder
from ..errors import ConfigError

__all__ = ["Material", "Catalogue", "load_catalogue", "catalogue_from_configs", "material_key",
           "SCHEMA"]

def _mapping(value, path, ctx, line):
    if not isinstance(value, dict):
        raise ConfigError(f"{ctx.source}{f', line {line}' if line else ''}: {path} must be a "
                          f"mapping (run-file keys), got {type(value).__name__}")
    return value


#: the catalogue file's schema (run files and overrides are checked by :func:`pbrdf_fit.config.resolve`)
_ENTRY = Map({"config": (PathNode(), None),
              "name": (Optional(Str(nonempty=True, validate=unsafe_name_reason)), None),
              "overrides": (Optional(Custom(_mapping, "a mapping")), None)},
             required=frozenset({"config"}), label="catalogue entry")
SCHEMA = Map({"name": (Optional(Str(nonempty=True, validate=unsafe_name_reason)), None),
              "output": (Optional(Str(nonempty=True)), None),
              "scheduler": (Optional(Str(nonempty=True)), None),
              "workers": (Optional(Int(1)), None),
              "defaults": (Optional(Custom(_mapping, "a mapping")), None),
              "materials": (List(Either((str,), PathNode(), _ENTRY), min_len=1), None)},
             required=frozenset({"materials"}), label="catalogue")


def _merge(base: dict, over: dict) -> dict:
    """``base`` with ``over`` merged in (nested mappings merged, everything else replaced)."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def _file_digest(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _input_files(cfg: dict) -> list[str]:
    files = []
    for dotted in sorted(PATHS - {"output"}):
        node = cfg
        for part in dotted.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        files += node if isinstance(node, list) else [node] if node else []
    return files


def material_key(cfg: dict) -> str:
    """SHA-256 over the resolved config (without ``output``), input file bytes and the version."""
    from .._version import __version__

    body = {k: v for k, v in cfg.items() if k != "output"}
    files = {p: _file_digest(p) for p in _input_files(cfg)}
    blob = json.dumps({"config": body, "files": files, "pbrdf_fit": __version__}, sort_keys=True,
                      default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


@dataclass(frozen=True)
class Material:
    """One catalogue entry, resolved: its run configuration and where its results go."""

    name: str
    config: dict              # resolved run configuration; ``output`` is the material's folder
    key: str
    source: str               # the run file it came from

    @property
    def folder(self) -> Path:
        return Path(self.config["output"])


@dataclass
class Catalogue:
    name: str
    output: Path
    materials: list[Material]
    scheduler: str | None = None
    workers: int | None = None
    source: str = "<command line>"
    errors: list[str] = field(default_factory=list)


def _material(root: Path, config_path: Path, name: str | None, overrides: dict, where: str) -> Material:
    raw = read_yaml(config_path)
    if not isinstance(raw, dict):
        raise ConfigError(f"{config_path}: a run file must be a mapping")
    cfg = resolve(_merge(raw, overrides), source=config_path)
    name = name or cfg["name"]
    why = unsafe_name_reason(name)
    if why:
        raise ConfigError(f"{where}: material name {name!r} {why}")
    cfg["name"] = name
    key = material_key(cfg)
    cfg["output"] = check_output_folder(str(root / "materials" / name / key[:12]), "output",
                                        Ctx(where, root), None)
    return Material(name=name, config=cfg, key=key, source=str(config_path))


def _check_unique(materials: list[Material], where: str) -> None:
    seen = {}
    for m in materials:
        if m.name in seen:
            raise ConfigError(f"{where}: material name {m.name!r} appears twice ({seen[m.name]} and "
                              f"{m.source}); give one of them a 'name:'")
        seen[m.name] = m.source


def load_catalogue(path, output=None, scheduler=None, workers=None) -> Catalogue:
    """Read a catalogue file; ``output``, ``scheduler``, ``workers`` override its keys."""
    path = Path(path)
    raw = read_yaml(path, what="catalogue")
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: a catalogue must be a mapping with a 'materials:' list")
    base = path.resolve().parent
    cat = SCHEMA.check(raw, "", Ctx(str(path), base), None)
    defaults = cat["defaults"] or {}
    root = Path(output) if output else base / str(cat["output"] or "catalogue")
    mats = []
    for i, e in enumerate(cat["materials"]):
        where = f"{path}: materials[{i}]"
        e = {"config": e, "name": None, "overrides": None} if isinstance(e, str) else e
        mats.append(_material(root.resolve(), Path(e["config"]), e["name"],
                              _merge(defaults, e["overrides"] or {}), where))
    _check_unique(mats, str(path))
    w = workers if workers is not None else cat["workers"]
    if w is not None and (not isinstance(w, int) or isinstance(w, bool) or w < 1):
        raise ConfigError(f"{path}: workers = {w!r}; expected a positive integer or null")
    return Catalogue(name=str(cat["name"] or path.stem), output=root.resolve(), materials=mats,
                     scheduler=scheduler or cat["scheduler"], workers=w, source=str(path))


def catalogue_from_configs(paths, output, scheduler=None, workers=None, name="batch") -> Catalogue:
    """A catalogue of run files given on the command line (no overrides)."""
    root = Path(output).resolve()
    mats = [_material(root, Path(p), None, {}, str(p)) for p in paths]
    _check_unique(mats, "the command line")
    return Catalogue(name=name, output=root, materials=mats, scheduler=scheduler, workers=workers)
