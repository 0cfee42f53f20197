"""Strict test configuration: float64 on, seeds fixed, warnings are errors (pyproject)."""

import os
from pathlib import Path

import numpy as np
import pytest

import pbrdf_fit as pf

pf.enable_x64()
# identical computations built by different tests compile once per machine (JAX persistent cache);
# every compilation is kept (not only those over 0.5 s, the CLI's default): the suite builds the
# same small kernels in many tests and in both xdist workers (measured: 9% less on two files alone)
pf.enable_compile_cache(os.environ.get("PBRDF_FIT_CACHE") or Path(__file__).resolve().parents[1]
                        / ".pytest_cache" / "jax",
                        min_compile_seconds=float(os.environ.get("PBRDF_TEST_MIN_COMPILE", "0")))

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
REFERENCE = Path(__file__).resolve().parent / "reference"


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


@pytest.fixture(scope="session")
def shared_data():
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared measured data not found at {SHARED_DATA} (a user checkout)")
    return SHARED_DATA


FAST_RUN = ROOT / "configs" / "fast_diffuse.yaml"


@pytest.fixture(scope="session")
def fast_run(tmp_path_factory):
    """(output folder, summary.json) of one run of configs/fast_diffuse.yaml, shared by the run,
    report and plan tests, which only read it (the run itself is what test_run checks). Under
    pytest-xdist the workers share one run: the first to need it computes it under a file lock in
    the session's common temporary folder, the others wait and read it."""
    import fcntl
    import json

    import yaml

    from pbrdf_fit.config import resolve
    from pbrdf_fit.run import run

    base = tmp_path_factory.getbasetemp()
    root = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    out = root / "fast_run_shared" / "a"
    with open(root / "fast_run_shared.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (out / "summary.json").is_file():
            raw = yaml.safe_load(FAST_RUN.read_text())
            raw["output"] = str(out)
            run(resolve(raw, source=FAST_RUN), progress=False, echo=lambda *a: None)
    return out, json.loads((out / "summary.json").read_text(encoding="utf-8"))


def have_scatmech() -> bool:
    try:
        import pySCATMECH.brdf  # noqa: F401
    except Exception:
        return False
    return True


requires_scatmech = pytest.mark.skipif(
    not have_scatmech() and os.environ.get("PBRDF_REQUIRE_SCATMECH") != "1",
    reason="pySCATMECH is not installed; the frozen tables in tests/reference/ cover this check",
)


# The slowest files first (measured on 2 cores): pytest-xdist's ``--dist loadfile`` hands out whole
# files in collection order, so starting the long ones early keeps both workers busy to the end
# instead of leaving one idle while the other finishes a long file started last.
# (test_report comes well after test_run: both read the one shared fast run, and the second to
# need it waits for the first to finish computing it)
SLOW_FILES_FIRST = ("test_batch.py", "test_fit.py", "test_mitsuba_export.py", "test_run.py",
                    "test_compare.py", "test_exchange.py", "test_subsurface.py",
                    "test_model_properties.py", "test_report.py", "test_audit.py",
                    "test_stability_sweep.py",
                    "test_spectral.py", "test_hemisphere.py")


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(SLOW_FILES_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))    # stable: file order kept
