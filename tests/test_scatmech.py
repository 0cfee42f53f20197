"""Agreement with NIST SCATMECH (issue #2 acceptance).

Every comparison runs twice: against the frozen tables in tests/reference/ (always) and against a
live pySCATMECH on fresh random geometries (when it is installed).
"""

import sys

import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest
from jax.scipy.special import erfc

import pbrdf_fit as pf
from pbrdf_fit.models.terms import internal_hemispherical_reflectance
from pbrdf_fit.physics import fresnel
from conftest import REFERENCE, requires_scatmech
from tolerances import BRDF_F00_REL, BRDF_NORM_ABS, FRESNEL_ABS, SUBSURFACE_RATIO_SPREAD

sys.path.insert(0, str(REFERENCE))
import scatmech_cases as sc  # noqa: E402

ELEMS = [f"m{i}{j}" for i in range(4) for j in range(4)]


@pytest.fixture(scope="module")
def fresnel_table():
    return pd.read_csv(REFERENCE / "scatmech_fresnel.csv")


@pytest.fixture(scope="module")
def brdf_table():
    return pd.read_csv(REFERENCE / "scatmech_brdf.csv.gz")


def ours_fresnel(kind, n, k, theta):
    N = jnp.asarray(n + 1j * k)
    f = fresnel.reflection_mueller if kind == "R" else fresnel.transmission_mueller
    return np.asarray(f(N, jnp.cos(jnp.asarray(theta))))


def test_fresnel_frozen(fresnel_table):
    for (kind, n, k), grp in fresnel_table.groupby(["kind", "n", "k"]):
        ref = grp[ELEMS].to_numpy().reshape(-1, 4, 4)
        got = ours_fresnel(kind, n, k, grp["theta"].to_numpy())
        err = np.abs(got - ref).max()
        assert err < FRESNEL_ABS, (kind, n, k, err)


@requires_scatmech
@pytest.mark.parametrize("kind,N", [("R", N) for N in sc.FRESNEL_INDICES]
                         + [("T", N) for N in sc.TRANSMISSION_INDICES])
def test_fresnel_live(kind, N, rng):
    theta = np.concatenate([rng.uniform(0, np.radians(89.9), 30), [0.0, np.radians(89.9)]])
    ref = np.array([sc.scatmech_fresnel(N, t, kind) for t in theta])
    got = ours_fresnel(kind, complex(N).real, complex(N).imag, theta)
    assert np.abs(got - ref).max() < FRESNEL_ABS


def ours_brdf(case, ti, tr, ph):
    preset, opts = case["preset"]
    m = pf.model(preset, **opts)
    p = {k: case["params"].get(k, 0.0) for k in m.parameter_names}
    # terms not under test get zero weight (Lambertian / subsurface cases)
    if "terms" in case:
        comps = m.components({k: jnp.asarray(v) for k, v in p.items()}, jnp.asarray(ti),
                             jnp.asarray(tr), jnp.asarray(ph), terms=case["terms"])
        from pbrdf_fit.physics.mueller import stack_mueller

        F = np.asarray(stack_mueller(comps, np.shape(ti)))
    else:
        F = np.asarray(pf.mueller_brdf(m, p, ti, tr, ph))
    if case.get("smith_extra_factor"):
        alpha = case["params"]["alpha"]
        extra = 1.0
        for t in (ti, tr):
            a = np.cos(t) / np.maximum(np.sin(t), 1e-300) / alpha
            extra = extra * (1.0 - 0.5 * np.asarray(erfc(jnp.asarray(a))))
        F = F * extra[:, None, None]
    return F


# Far outside a narrow lobe both sides underflow (exp(−tan²θh/α²) < 1e-300): there only
# "both negligible" is meaningful. Relative comparisons use geometries with F00 above this.
UNDERFLOW = 1e-250


def compare(case, ref, F):
    live = ref[:, 0, 0] > UNDERFLOW
    assert np.all(np.abs(F[~live]) < UNDERFLOW), case["name"]
    assert live.sum() >= 150, live.sum()
    ref, F = ref[live], F[live]
    if case.get("ratio_only"):
        ratio = F[:, 0, 0] / ref[:, 0, 0]
        assert np.ptp(ratio) < SUBSURFACE_RATIO_SPREAD, np.ptp(ratio)
        # normalized elements agree exactly (the r_i factor is common to all of them)
        assert np.abs(F / F[:, :1, :1] - ref / ref[:, :1, :1]).max() < BRDF_NORM_ABS
        return ratio.mean()
    rel = np.abs(F[:, 0, 0] / ref[:, 0, 0] - 1).max()
    assert rel < BRDF_F00_REL, (case["name"], rel)
    norm_err = np.abs(F / F[:, :1, :1] - ref / ref[:, :1, :1]).max()
    assert norm_err < BRDF_NORM_ABS, (case["name"], norm_err)
    return None


@pytest.mark.parametrize("case", sc.BRDF_CASES, ids=[c["name"] for c in sc.BRDF_CASES])
def test_brdf_frozen(case, brdf_table):
    grp = brdf_table[brdf_table["case"] == case["name"]]
    assert len(grp) >= 200
    assert (grp["phi"].abs() % np.pi > 1e-3).sum() >= 200  # out-of-plane geometries present
    ref = grp[ELEMS].to_numpy().reshape(-1, 4, 4)
    F = ours_brdf(case, *(grp[c].to_numpy() for c in ("theta_i", "theta_r", "phi")))
    compare(case, ref, F)


@requires_scatmech
@pytest.mark.parametrize("case", sc.BRDF_CASES, ids=[c["name"] for c in sc.BRDF_CASES])
def test_brdf_live(case, rng):
    g = sc.geometries(rng, n_random=200, n_inplane=20, max_deg=89.0)
    ref = sc.scatmech_brdf(case, g)
    compare(case, ref, ours_brdf(case, g[:, 0], g[:, 1], g[:, 2]))


def _scatmech_r_i(n):
    """SCATMECH's own r_i: 0.2° rectangle rule over internal angles (diffuse.cpp, setup())."""
    th = np.arange(0, np.pi / 2 + 1e-12, np.radians(0.2))
    ti = np.arcsin(np.minimum(np.sin(th) * n, 1.0) + 0j)
    c0 = np.cos(th)
    c1 = np.sqrt(1 - (n * np.sin(th)) ** 2 + 0j)
    # internal incidence from index n onto vacuum
    rs = (n * c0 - c1) / (n * c0 + c1)
    rp = (c0 - n * c1) / (c0 + n * c1)
    del ti
    R = 0.5 * (abs(rs) ** 2 + abs(rp) ** 2)
    w = np.sin(2 * th)
    return np.sum(R * w) / np.sum(w)


@pytest.mark.parametrize("case", [c for c in sc.BRDF_CASES if c.get("ratio_only")],
                         ids=lambda c: c["name"])
def test_subsurface_constant_explained_by_r_i(case, brdf_table):
    """The constant ratio ours/SCATMECH equals (1 − ρ r_i,SCATMECH)/(1 − ρ r_i,exact)."""
    grp = brdf_table[brdf_table["case"] == case["name"]]
    ref = grp[ELEMS].to_numpy().reshape(-1, 4, 4)
    F = ours_brdf(case, *(grp[c].to_numpy() for c in ("theta_i", "theta_r", "phi")))
    ratio = compare(case, ref, F)
    n, rho = case["params"]["n"], case["params"]["rho_B"]
    r_exact = float(internal_hemispherical_reflectance(n))
    expected = (1 - rho * _scatmech_r_i(n)) / (1 - rho * r_exact)
    assert abs(ratio - expected) < 1e-12, (ratio, expected)


def _r_i_adaptive(n):
    """r_i by adaptive quadrature over internal angles, split at the critical angle."""
    from scipy.integrate import quad

    def R_int(t):
        c0, s = np.cos(t), n * np.sin(t)
        if s >= 1:
            return 1.0
        c1 = np.sqrt(1 - s * s)
        rs, rp = (n * c0 - c1) / (n * c0 + c1), (c0 - n * c1) / (c0 + n * c1)
        return 0.5 * (rs * rs + rp * rp)

    tc = np.arcsin(1 / n)
    inside = quad(lambda t: R_int(t) * np.sin(2 * t), 0, tc, epsabs=1e-15, limit=200)[0]
    return inside + np.cos(tc) ** 2  # total internal reflection beyond θc


def test_internal_reflectance_exact_value():
    """r_i against an independent adaptive integral over internal angles.

    DESIGN §4 quotes r_i(1.5) = 0.596337; the converged value is 0.5963457597 (both routes here
    agree to 1e-15), so SCATMECH's 0.2° rule (0.5963531) sits 1.13e-5 (relative, ρB = 0.8) above
    exact, not 2.54e-5. Reported in the issue note.
    """
    for n in (1.2, 1.5, 2.4):
        assert abs(float(internal_hemispherical_reflectance(n)) - _r_i_adaptive(n)) < 1e-13
    assert abs(float(internal_hemispherical_reflectance(1.5)) - 0.5963457597077) < 1e-12
    x, w = np.polynomial.legendre.leggauss(400)
    th = np.pi / 4 * (x + 1)
    for n in (1.01, 1.33, 1.5, 2.4, 4.0):
        c = np.cos(th)
        nc1 = np.sqrt(n * n - np.sin(th) ** 2 + 0j)
        R = 0.5 * (abs((c - nc1) / (c + nc1)) ** 2 + abs((n * n * c - nc1) / (n * n * c + nc1)) ** 2)
        r_e = np.sum(np.pi / 4 * w * R * np.sin(2 * th))
        assert abs(float(internal_hemispherical_reflectance(n)) - (1 - (1 - r_e) / n**2)) < 1e-13
    # n → 1: R_ext is non-zero only within ~sqrt(n² − 1) of grazing, which 48 nodes do not
    # resolve; the absolute error is then ~1e-9 (r_i itself → 0), irrelevant to 1 − ρ r_i.
    r_1 = float(internal_hemispherical_reflectance(1.0 + 1e-9))
    assert 0.0 <= r_1 < 5e-9
