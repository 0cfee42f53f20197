"""The benchmark scripts still fit the package's API (they run for hours, outside the suite, so a
renamed keyword can break them unnoticed: ``benchmarks/fit.py`` passed ``preset=`` to ``fit()`` for
a whole round after the Structure change renamed it ``model``)."""

import importlib.util
import inspect
import py_compile

import pytest

from conftest import ROOT

BENCHMARKS = sorted((ROOT / "benchmarks").glob("*.py"))


@pytest.mark.parametrize("path", BENCHMARKS, ids=lambda p: p.name)
def test_every_benchmark_script_compiles(path, tmp_path):
    py_compile.compile(str(path), cfile=str(tmp_path / "x.pyc"), doraise=True)


def _bench_module(name):
    spec = importlib.util.spec_from_file_location(f"bench_{name}", ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_fit_benchmark_problems_are_valid_fit_and_prepare_calls(shared_data):
    """The problems of ``benchmarks/fit.py`` (also ``fit_moves.py``) bind to ``fit()`` and build
    an objective with ``prepare()`` (no compilation: ``prepare`` only assembles data and priors)."""
    from pbrdf_fit.fit import fit, prepare

    bench = _bench_module("fit")
    problems = {"paint": bench.paint_problem(), "ptfe": bench.ptfe_problem(("lambertian",), bound=True)}
    for name, spec in problems.items():
        inspect.signature(fit).bind(**spec)                     # a TypeError names the keyword
        obj = prepare(**spec)
        assert obj.space.ndim == {"paint": 16, "ptfe": 4}[name], name
