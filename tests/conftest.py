"""Strict test configuration: float64 on, seeds fixed, warnings are errors (pyproject)."""

import os
from pathlib import Path

import numpy as np
import pytest

import pbrdf_fit as pf

pf.enable_x64()
# identical computations built by different tests compile once per machine (JAX persistent cache)
pf.enable_compile_cache(os.environ.get("PBRDF_FIT_CACHE") or Path(__file__).resolve().parents[1]
                        / ".pytest_cache" / "jax")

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
    """(output folder, summary) of one run of configs/fast_diffuse.yaml, shared by the run and
    report tests (the run itself is what test_run checks)."""
    import yaml

    from pbrdf_fit.config import resolve
    from pbrdf_fit.run import run

    out = tmp_path_factory.mktemp("fast_run") / "a"
    raw = yaml.safe_load(FAST_RUN.read_text())
    raw["output"] = str(out)
    summary = run(resolve(raw, source=FAST_RUN), progress=False, echo=lambda *a: None)
    return out, summary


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
