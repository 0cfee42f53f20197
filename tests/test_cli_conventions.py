"""Packaging and command-line conventions: one version, ``--version``, ``python -m pbrdf_fit``, a cheap
``import pbrdf_fit`` (nothing heavy until a name is used), plain help text, no third-party notices on
the console, the package data and the dependencies declared in pyproject.

The wheel itself (built, installed into a fresh venv, run from outside the repository) is checked by
``.ci/wheel_check``, not here.
"""

import ast
import json
import os
import re
import subprocess
import sys
import tomllib
from importlib import metadata, resources

import pytest

import pbrdf_fit as pf
from pbrdf_fit._version import __version__
from pbrdf_fit.cli import build_parser, main

from conftest import ROOT

PACKAGE = ROOT / "pbrdf_fit"
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
HEAVY = ("jax", "jaxlib", "arviz", "pandas", "scipy", "matplotlib", "xarray", "emcee", "nlopt", "dask")


def _python(*args, env=None, cwd=None):
    """Run this interpreter on this source tree (whatever is installed) and return the result."""
    full = {**os.environ, **(env or {})}
    full["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=full,
                          cwd=cwd or ROOT, timeout=300)


def test_one_version_source():
    assert pf.__version__ == __version__ and re.fullmatch(r"\d+\.\d+\.\d+\S*", __version__)
    project = PYPROJECT["project"]
    assert "version" not in project and "version" in project["dynamic"]
    assert PYPROJECT["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "pbrdf_fit._version.__version__"}
    try:
        installed = metadata.version("pbrdf_fit")
    except metadata.PackageNotFoundError:
        pytest.skip("pbrdf_fit is not installed (no metadata to compare)")
    assert installed == __version__


def test_version_flag(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"pbrdf-fit {__version__}"


def test_python_m_pbrdf_fit():
    r = _python("-m", "pbrdf_fit", "--version")
    assert r.returncode == 0 and r.stdout.strip() == f"pbrdf-fit {__version__}", r.stderr
    r = _python("-m", "pbrdf_fit", "--help")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("usage: pbrdf-fit") and "presets" in r.stdout and "--version" in r.stdout
    assert "`" not in r.stdout and r.stderr == ""


def test_help_is_plain_words():
    parser = build_parser()
    texts = {"pbrdf-fit": parser.format_help()}
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert set(sub.choices) >= {"run", "validate", "check", "report", "batch"}
    texts.update({name: p.format_help() for name, p in sub.choices.items()})
    with_backticks = [name for name, text in texts.items() if "`" in text]
    assert not with_backticks, with_backticks
    assert "Exit codes" in texts["pbrdf-fit"]  # the module docstring is still the description


def test_import_and_help_do_not_load_the_numerics():
    code = ("import sys, json\n"
            "import pbrdf_fit\n"
            "after_import = sorted(m for m in %r if m in sys.modules)\n"
            "from pbrdf_fit.cli import build_parser\n"
            "build_parser().format_help()\n"
            "after_help = sorted(m for m in %r if m in sys.modules)\n"
            "print(json.dumps([after_import, after_help, pbrdf_fit.__version__]))\n") % (HEAVY, HEAVY)
    r = _python("-c", code)
    assert r.returncode == 0, r.stderr
    after_import, after_help, version = json.loads(r.stdout)
    assert after_import == [] and after_help == [] and version == __version__


def test_every_public_name_resolves():
    for name in pf.__all__:
        assert getattr(pf, name) is not None, name
    assert set(pf.__all__) <= set(dir(pf))
    namespace = {}
    exec("from pbrdf_fit import *", namespace)
    assert set(pf.__all__) <= set(namespace)
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        pf.not_a_name  # noqa: B018


def test_fit_and_run_stay_functions_whatever_is_imported_first():
    # pbrdf_fit.fit and pbrdf_fit.run are also submodules; importing them (or anything below them)
    # before touching pf.fit / pf.run must not turn the public names into modules
    code = ("import json, pbrdf_fit as pf\n"
            "import pbrdf_fit.run, pbrdf_fit.fit.sample\n"
            "from pbrdf_fit.fit.sample import ChainFile\n"
            "from pbrdf_fit import fit, run, scene\n"
            "names = {n: type(getattr(pf, n)).__name__ for n in pf.__all__}\n"
            "print(json.dumps([names, fit.__module__, run.__module__, scene.__name__,\n"
            "                  pf.fit is fit, pf.run is run, pf.io.material_dirsig.__name__]))\n")
    r = _python("-c", code)
    assert r.returncode == 0, r.stderr
    names, fit_module, run_module, scene_name, same_fit, same_run, dirsig = json.loads(r.stdout)
    assert names["fit"] == names["run"] == "function" and names["scene"] == "module"
    assert fit_module.startswith("pbrdf_fit.fit") and run_module == "pbrdf_fit.run"
    assert scene_name == "pbrdf_fit.scene" and same_fit and same_run
    assert dirsig == "pbrdf_fit.io.material_dirsig"
    assert names["ModelError"] == "type" and names["PRESETS"] != "module"


def test_templates_are_package_data():
    for package, name in (("pbrdf_fit.report", "report.html.j2"), ("pbrdf_fit.batch", "catalogue.html.j2")):
        assert (resources.files(package) / "templates" / name).is_file(), (package, name)


def test_package_data_declares_every_non_python_file():
    # what setuptools puts into the wheel besides .py files is exactly what package-data names
    declared = PYPROJECT["tool"]["setuptools"]["package-data"]
    missing = []
    for path in sorted(PACKAGE.rglob("*")):
        if not path.is_file() or path.suffix in (".py", ".pyc") or "__pycache__" in path.parts:
            continue
        rel = path.relative_to(ROOT)
        covered = any(
            rel.is_relative_to(package.replace(".", "/"))
            and any(rel.relative_to(package.replace(".", "/")).match(g) for g in globs)
            for package, globs in declared.items())
        if not covered:
            missing.append(str(rel))
    assert not missing, f"non-.py files not in [tool.setuptools.package-data]: {missing}"


# import name -> distribution that provides it, where the two differ
_DISTRIBUTION = {"colour": "colour-science", "yaml": "pyyaml", "distributed": "dask", "jaxlib": "jax",
                 "PIL": "pillow"}


def _third_party_imports():
    found = set()
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                found.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return {m for m in found if m not in sys.stdlib_module_names and m != "pbrdf_fit"}


def _declared():
    names = set()
    for req in PYPROJECT["project"]["dependencies"]:
        names.add(re.split(r"[\[<>=!~; ]", req, maxsplit=1)[0].lower().replace("_", "-"))
    return names


def test_every_third_party_import_is_a_declared_dependency():
    imports = _third_party_imports()
    assert {"numpy", "jax", "arviz", "xarray"} <= imports  # the scan sees the package
    undeclared = sorted(m for m in imports if _DISTRIBUTION.get(m, m).lower().replace("_", "-")
                        not in _declared())
    assert not undeclared, f"imported by pbrdf_fit but not in pyproject dependencies: {undeclared}"
    # engines named by string (xarray/arviz netCDF) are imports too
    engines = set()
    for path in PACKAGE.rglob("*.py"):
        engines.update(re.findall(r"engine=\"(\w+)\"", path.read_text(encoding="utf-8")))
    assert "h5netcdf" in engines and engines <= _declared(), engines


def test_no_third_party_notice_on_the_console(tmp_path):
    # arviz 0.2x prints a once-a-day FutureWarning about its refactor when first imported; with a
    # fresh cache folder it is due, and the CLI must not show it. `report` on an empty folder imports
    # arviz (pbrdf_fit.fit) and then stops with a one-line error.
    cache = tmp_path / "cache"
    r = _python("-m", "pbrdf_fit", "report", str(tmp_path / "empty"), env={"XDG_CACHE_HOME": str(cache)},
                cwd=tmp_path)
    if not (cache / "arviz" / "daily_warning").exists():
        pytest.skip("this arviz does not announce its refactor (nothing to keep off the console)")
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pbrdf-fit report: error: "), r.stderr
    assert "Warning" not in r.stderr and "ArviZ" not in r.stderr + r.stdout
