"""Mutated run files and catalogues for the config fuzz suite (tests/test_config_fuzz.py) and its
big version (benchmarks/config_fuzz.py).

A mutant is ``(id, text)``: YAML text made from ``configs/fast_diffuse.yaml`` (absolute paths)
or from a one-material catalogue by one mutation: a wrong-typed value at a leaf, an unknown key in
a mapping, a removed key, or a hostile document (alias bomb, ``!!python`` tag, duplicate key,
non-string key, deep nesting, a huge file). :func:`outcome` runs one through ``pbrdf-fit
validate`` and through ``pbrdf-fit run`` with the work after the pre-flight replaced by a stub, and
classifies it.
"""

from __future__ import annotations

import copy
import importlib
import inspect
import io
import random
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
FAST = ROOT / "configs" / "fast_diffuse.yaml"

WRONG = ["x", "", "no", "12", "1e9", True, False, -1, 0, 1.5, -0.5, float("nan"), float("inf"),
         10**20, None, [], [1], ["abc"], {}, {"a": 1}, "../../../../tmp/evil", "n" * 300]


def fast_raw(out):
    raw = yaml.safe_load(FAST.read_text())
    raw["data"]["goniometer"] = [str((FAST.parent / g).resolve()) for g in raw["data"]["goniometer"]]
    raw["data"]["dhr"]["path"] = str((FAST.parent / raw["data"]["dhr"]["path"]).resolve())
    raw["output"] = str(out)
    return raw


def catalogue_raw(out, config):
    return {"name": "fuzz", "output": str(out), "workers": 1, "defaults": {"report": {"enabled": False}},
            "materials": [str(config), {"config": str(config), "name": "second",
                                        "overrides": {"seed": 3}}]}


def paths(tree, prefix=()):
    """Every (path, is_mapping) in a nested dict/list tree, the root first."""
    out = [(prefix, isinstance(tree, dict))]
    items = tree.items() if isinstance(tree, dict) else enumerate(tree) if isinstance(tree, list) else ()
    for k, v in items:
        out += paths(v, prefix + (k,))
    return out


def _get(tree, path):
    for p in path:
        tree = tree[p]
    return tree


def mutants(raw):
    """Every single mutation of ``raw`` (id, mutated mapping)."""
    for path, is_map in paths(raw):
        label = ".".join(map(str, path)) or "<root>"
        if is_map:
            m = copy.deepcopy(raw)
            _get(m, path)["zz_unknown"] = 1
            yield f"unknown key in {label}", m
        if not path:
            continue
        parent = path[:-1]
        if isinstance(_get(raw, parent), dict):
            m = copy.deepcopy(raw)
            del _get(m, parent)[path[-1]]
            yield f"remove {label}", m
        for value in WRONG:
            m = copy.deepcopy(raw)
            _get(m, parent)[path[-1]] = copy.deepcopy(value)
            yield f"{label} = {value!r:.40}", m


def _bomb(levels, width=9):
    lines = ["a0: &a0 [" + ", ".join(["lol"] * width) + "]"]
    for i in range(1, levels + 1):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return "\n".join("    " + s for s in lines) + "\n"


def hostile(text, token=1_000_000):
    """YAML documents no mapping can express (id, text); ``token``: length of the junk token."""
    yield "alias bomb 9^7 in fit.optimizer", text.replace("fit:\n", "fit:\n  optimizer:\n" + _bomb(7), 1)
    yield "alias bomb 9^9 in fit.optimizer", text.replace("fit:\n", "fit:\n  optimizer:\n" + _bomb(9), 1)
    yield "recursive alias", text + "loop: &l [*l]\n"
    yield "python tag", text + "x: !!python/object/apply:os.system ['true']\n"
    yield "python name tag", "name: !!python/name:os.system\n" + text
    yield "duplicate top key", text + "seed: 9\n"
    yield "duplicate nested key", text.replace("fit:\n", "fit:\n  n_check_draws: 1\n  n_check_draws: 2\n", 1)
    yield "non-string key", text + "? [a, b]\n: 1\n"
    yield "integer key", text + "1: 2\n"
    yield "deep nesting", text + "deep: " + "[" * 200 + "]" * 200 + "\n"
    yield "huge file", text + "# " + "x" * 2_100_000 + "\n"
    yield f"{token:,}-character token", text.replace("name: ", "name: " + "j" * token, 1)
    yield "not a mapping", "- a\n- b\n"
    yield "empty", ""
    yield "binary", "\x00\x01\x02"
    yield "tabs", "name:\t\tx\n"
    yield "unclosed flow", "name: [a\n"
    yield "bad indentation", text.replace("\n  ", "\n ", 3)


def _main(argv):
    from pbrdf_fit.cli import main

    err, out = io.StringIO(), io.StringIO()
    with redirect_stderr(err), redirect_stdout(out):
        rc = main(argv)
    return rc, err.getvalue()


class _Stop(Exception):
    pass


def _accepted_kwargs_bind(cfg):
    """For an accepted run file: the keyword mappings bind to the functions that receive them."""
    from pbrdf_fit.fit import LikelihoodOptions
    from pbrdf_fit.fit.optimize import find_map
    from pbrdf_fit.fit.sample import sample_posterior

    fit = cfg["fit"]
    inspect.signature(find_map).bind(None, **fit["optimizer"])
    if fit["sampler"] is not False:
        inspect.signature(sample_posterior).bind(None, None, **fit["sampler"])
    LikelihoodOptions(**{k: tuple(v) if isinstance(v, list) else v for k, v in fit["likelihood"].items()})


def outcome(path, monkeypatch=None) -> dict:
    """Run a mutant through ``validate`` and through ``run`` (work stubbed after the pre-flight).

    ``status``: "rejected" (both exit 2 with one line), "accepted" (both exit 0, and the keyword
    mappings bind), "traceback" (a Python traceback or exit code 3 anywhere), "disagree"
    (validate and run differ), "unclear" (an error message that is not one line)."""
    run_module = importlib.import_module("pbrdf_fit.run")
    seen = {}

    def stub(cfg, plan, tables, sd, out, timer, progress, echo):
        seen["cfg"] = cfg
        return {"exit_code": 0}

    real = run_module._steps
    run_module._steps = stub
    try:
        rc_v, err_v = _main(["validate", str(path)])
        rc_r, err_r = _main(["run", str(path), "--no-progress"])
    finally:
        run_module._steps = real
    res = {"validate": rc_v, "run": rc_r, "error": (err_v or err_r).strip()[:300]}
    if "Traceback" in err_v + err_r or 3 in (rc_v, rc_r):
        return {**res, "status": "traceback"}
    if rc_v != rc_r:
        return {**res, "status": "disagree"}
    if rc_v == 2:
        ok = all(len(e.strip().splitlines()) == 1 and len(e) < 3000 for e in (err_v, err_r))
        return {**res, "status": "rejected" if ok else "unclear"}
    if rc_v == 0:
        _accepted_kwargs_bind(seen["cfg"])
        return {**res, "status": "accepted"}
    return {**res, "status": "unclear"}


def catalogue_outcome(path) -> dict:
    """A mutated catalogue: its load is a one-line ConfigError or a catalogue whose every material
    passes the run pre-flight (``check_run``); anything else is a traceback."""
    from pbrdf_fit.batch import load_catalogue
    from pbrdf_fit.errors import PbrdfError
    from pbrdf_fit.run import check_run

    try:
        cat = load_catalogue(path)
    except PbrdfError as e:
        return {"status": "rejected", "error": str(e)[:300]}
    except Exception as e:  # noqa: BLE001 - what the fuzz suite is looking for
        return {"status": "traceback", "error": f"{type(e).__name__}: {e}"[:300]}
    for m in cat.materials:
        try:
            check_run(m.config)
        except PbrdfError as e:
            return {"status": "disagree", "error": f"{m.name}: {e}"[:300]}
    return {"status": "accepted", "error": ""}


def sample(items, n, seed=0):
    items = list(items)
    if n is None or n >= len(items):
        return items
    return random.Random(seed).sample(items, n)
