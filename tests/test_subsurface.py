"""The subsurface HG term (issue #19, item 2) against independent references.

* a plain-numpy Monte Carlo of the same half-space (tests/subsurface_mc.py): a frozen table
  (tests/reference/subsurface_mc.csv, from tests/reference/make_subsurface_mc.py) and a small
  live run with direction binning;
* SCATMECH's Diffuse_Subsurface_BRDF_Model where the two overlap (the M_T D M_T polarization
  structure): frozen table, and live when pySCATMECH is installed;
* closed-form limits (Chandrasekhar's isotropic half-space), energy bound, reciprocity, g → ±1,
  grazing and gradients.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest

import pbrdf_fit as pf
from pbrdf_fit.hemisphere import first_row_fixed
from pbrdf_fit.hemisphere.subsurface_rule import term_rule_jit
from pbrdf_fit.models import subsurface as ss
from pbrdf_fit.physics import fresnel
from pbrdf_fit.physics.geometry import geometry
from conftest import REFERENCE, requires_scatmech
import subsurface_mc as mc

Q = np.diag([1.0, 1.0, -1.0, 1.0])
BULK = pf.model("ggx_smith", bulk=("subsurface_hg",), specular=False)
TERM = BULK.term("subsurface_hg")
# Measured agreement of the approximate multiple-scattering part (K_ms + K_fb) with the Monte
# Carlo table (the similarity relation and the separable shape are approximations; single
# scattering is exact and tested to MC error). Max |model/MC − 1| over the table, per outgoing
# direction and for the total DHR: isotropic (g = 0) 0.037 and 0.032; anisotropic 1.15 (g = −0.9:
# the second orders of a strong backscatterer keep a retro lobe the separable form lacks) and
# 0.154 (g = 0.7, ω = 0.9). These bounds are those measurements rounded up: a regression record of
# the approximation, not a physics tolerance.
MS_BRDF_REL_ISOTROPIC = 0.04
MS_BRDF_REL_ANISOTROPIC = 1.2
DHR_REL_ISOTROPIC = 0.035
DHR_REL_ANISOTROPIC = 0.16
N_SIGMA = 4.5


@jax.jit
def _parts(p, ti, tr, ph):
    (k_ss, k_ms, k_fb), cos = TERM.kernel_parts(geometry(ti, tr, ph), p)
    f = {k: TERM.transmitted(v, cos, p["n_b"])[(0, 0)] for k, v in
         (("ss", k_ss), ("ms", k_ms + k_fb))}
    return f["ss"], f["ms"]


def parts(p, ti, tr, ph):
    p = {k: jnp.asarray(np.broadcast_to(v, np.shape(ti)), dtype=float) for k, v in p.items()}
    a, b = _parts(p, jnp.asarray(ti), jnp.asarray(tr), jnp.asarray(ph))
    return np.asarray(a), np.asarray(b)


@pytest.fixture(scope="module")
def mc_table():
    return pd.read_csv(REFERENCE / "subsurface_mc.csv", comment="#")


def _params(rows):
    return dict(n_b=rows.n_b.to_numpy(), omega_b=rows.omega_b.to_numpy(),
                g_hg=rows.g_hg.to_numpy())


def test_single_scattering_against_monte_carlo(mc_table):
    b = mc_table[mc_table.kind == "brdf"]
    f_ss, _ = parts(_params(b), *np.radians([b.theta_i_deg, b.theta_r_deg, b.phi_deg]))
    z = (f_ss - b["first"].to_numpy()) / b["first_se"].to_numpy()
    assert np.all(np.abs(z) < N_SIGMA), z
    rel = np.abs(f_ss / b["first"].to_numpy() - 1)
    assert rel.max() < 0.01, rel.max()  # MC error ~0.2 %: the 1 % says the comparison has teeth


def test_single_scattering_dhr_against_monte_carlo(mc_table):
    d = mc_table[mc_table.kind == "dhr"]
    p = _params(d)
    ti = np.radians(d.theta_i_deg.to_numpy())
    mi = np.sqrt(1 - np.sin(ti) ** 2 / p["n_b"] ** 2)
    t0 = np.asarray(ss.transmittances(p["n_b"], np.cos(ti), mi)[0])
    escape = jax.jit(ss.escape_integral, static_argnums=2)
    r_ss = t0 * p["omega_b"] * np.asarray(escape(mi, p["g_hg"], 64, n=p["n_b"]))
    z = (r_ss - d["first"].to_numpy()) / d["first_se"].to_numpy()
    assert np.all(np.abs(z) < N_SIGMA), z


def test_multiple_scattering_against_monte_carlo(mc_table):
    """The approximate part (K_ms + K_fb) against the MC's higher orders, and the total DHR."""
    b = mc_table[mc_table.kind == "brdf"]
    _, f_ms = parts(_params(b), *np.radians([b.theta_i_deg, b.theta_r_deg, b.phi_deg]))
    rel = f_ms / b["higher"].to_numpy() - 1
    iso = (b.g_hg == 0).to_numpy()
    assert np.abs(rel[iso]).max() < MS_BRDF_REL_ISOTROPIC, rel[iso]
    assert np.abs(rel[~iso]).max() < MS_BRDF_REL_ANISOTROPIC, rel[~iso]
    d = mc_table[mc_table.kind == "dhr"]
    r = np.asarray(term_rule_jit(TERM, {k: jnp.asarray(v) for k, v in _params(d).items()},
                                 jnp.radians(jnp.asarray(d.theta_i_deg.to_numpy())), 64)[0])
    lo = d["first"] + d["higher"]  # weight still inside after max_events may yet escape
    hi = lo + d["remaining"]
    dev = np.maximum(r[:, 0] - hi, lo - r[:, 0]) / lo
    assert np.all(dev[(d.g_hg == 0).to_numpy()] < DHR_REL_ISOTROPIC), dev
    assert np.all(dev < DHR_REL_ANISOTROPIC), dev
    # no interface, isotropic: the multiple-scattering part is exact theory (Chandrasekhar)
    exact = ((d.n_b == 1.0) & (d.g_hg == 0)).to_numpy()
    assert np.all(dev[exact] < 5 * (d["first_se"] + d["higher_se"]).to_numpy()[exact] / lo[exact])


def test_live_monte_carlo_direction_bins():
    """Photons that really escape (no next-event formula), binned in (cos θr, |φ|): the
    first-order bins against the model's single-scattering F00 averaged over each bin."""
    n, om, g, ti = 1.3, 0.8, -0.3, math.radians(40.0)
    mu_e, ph_e = np.linspace(0.1, 1.0, 4), np.linspace(0.0, np.pi, 4)
    r = mc.run(n, om, g, ti, [], n_photons=400_000, seed=7, max_events=2,
               mu_edges=mu_e, phi_edges=ph_e)
    x, w = np.polynomial.legendre.leggauss(6)
    mu = (0.5 * (mu_e[1:, None] - mu_e[:-1, None]) * x + 0.5 * (mu_e[1:, None] + mu_e[:-1, None]))
    wm = 0.5 * (mu_e[1:, None] - mu_e[:-1, None]) * w
    ph = (0.5 * (ph_e[1:, None] - ph_e[:-1, None]) * x + 0.5 * (ph_e[1:, None] + ph_e[:-1, None]))
    wp = 0.5 * (ph_e[1:, None] - ph_e[:-1, None]) * w
    TR = np.arccos(mu)[:, None, :, None]
    PH = ph[None, :, None, :]
    f_ss, _ = parts(dict(n_b=n, omega_b=om, g_hg=g), np.full(np.broadcast_shapes(TR.shape,
                                                                                  PH.shape), ti),
                    *np.broadcast_arrays(TR, PH))
    W = (mu * wm)[:, None, :, None] * wp[None, :, None, :]
    proj = (0.5 * np.diff(mu_e ** 2))[:, None] * np.diff(ph_e)[None, :]
    model = np.sum(f_ss * W, axis=(2, 3)) / proj
    got, se = r["binned"][0], r["binned_se"][0]
    z = (model - got) / se
    assert np.all(np.abs(z) < N_SIGMA), z
    assert np.all(se < 0.05 * got)  # resolved bins


def test_isotropic_no_interface_is_chandrasekhar():
    """n_b = 1, g = 0: single + multiple scattering is the exact isotropic half-space, so
    DHR = 1 − sqrt(1 − ω) H(cos θi) (H from an independent numpy iteration here)."""
    x, w = np.polynomial.legendre.leggauss(96)
    X, W = 0.5 * (x + 1), 0.5 * w
    th = np.radians([0.0, 30.0, 60.0, 80.0])
    for om in (0.3, 0.9, 0.99):
        H = np.ones_like(X)
        for _ in range(2000):  # plain (undamped) Chandrasekhar iteration, converges for ω < 1
            H = 1 + 0.5 * om * X * H * np.sum(W * H / (X[:, None] + X), axis=1)
        mu = np.cos(th)
        Hm = 1 / (1 - 0.5 * om * mu * np.sum(W * H / (mu[:, None] + X), axis=1))
        r, err = pf.hemispherical_reflectance(BULK, dict(n_b=1.0, omega_b=om, g_hg=0.0), th,
                                              rtol=1e-9)
        np.testing.assert_allclose(np.asarray(r)[:, 0], 1 - np.sqrt(1 - om) * Hm, atol=2e-7)
    assert abs(float(ss.h_function(1.0, 1.0)) - 2.90781) < 1e-5  # Chandrasekhar's table


GRID_N = [1.0, 1.05, 1.35, 2.5]
GRID_OM = [0.0, 0.5, 0.9, 1.0]
GRID_G = [-0.999, -0.5, 0.0, 0.5, 0.999]
GRID_TH = np.radians([0.0, 30.0, 60.0, 85.0, 89.0, 89.999])


@pytest.fixture(scope="module")
def energy_grid():
    P = np.array([(n, o, g, t) for n in GRID_N for o in GRID_OM for g in GRID_G
                  for t in GRID_TH])
    p = {k: jnp.asarray(P[:, i]) for i, k in enumerate(("n_b", "omega_b", "g_hg"))}
    r = np.asarray(jax.jit(lambda p, t: first_row_fixed(BULK, p, t))(p, jnp.asarray(P[:, 3])))
    return P, r


def test_energy_bound(energy_grid):
    """r_0 + |r⃗| ≤ 1 for ω ≤ 1 (DESIGN §5) on a grid incl. ω = 1, g = ±0.999, 89.999°."""
    P, r = energy_grid
    bound = r[:, 0] + np.linalg.norm(r[:, 1:], axis=1)
    assert np.all(np.isfinite(r))
    assert np.all(r[:, 0] >= 0)
    strict = P[:, 0] >= 1.05  # the escape cone keeps μ' ≥ 0.3: a(μ) converged to 1e-9
    assert bound[strict].max() <= 1.0 + 1e-9, bound[strict].max()
    # n_b = 1 at grazing: μ' → 0, where a(μ) at ALBEDO_ORDER is off by up to ~5e-6 (test
    # below), so the model itself exceeds 1 by that much there (a known limitation, reported)
    assert bound.max() <= 1.0 + 2e-5, bound.max()


def test_all_transmitted_light_leaves_at_unit_albedo(energy_grid):
    """ω = 1: nothing is absorbed, so r_0 = (Ts + Tp)/2 at θi (all transmitted power returns)."""
    P, r = energy_grid
    sel = (P[:, 1] == 1.0) & (P[:, 0] >= 1.05)
    n, t = P[sel, 0], P[sel, 3]
    mi = np.sqrt(1 - np.sin(t) ** 2 / n ** 2)
    t0 = np.asarray(ss.transmittances(n, np.cos(t), mi)[0])
    np.testing.assert_allclose(r[sel, 0], t0, atol=1e-6)


def test_albedo_quadrature_converged():
    # jitted (order static): op by op, each of the four calls compiled every operation anew
    escape = jax.jit(ss.escape_integral, static_argnums=2)
    mu = jnp.asarray([0.1, 0.3, 0.6, 1.0, 1e-4])[:, None]
    g = jnp.asarray(GRID_G)[None, :]
    ref = escape(mu, g, 160)
    err = np.abs(np.asarray(escape(mu, g, ss.ALBEDO_ORDER) - ref))
    assert err[0].max() < 3.2e-7 and err[1:4].max() < 5e-9, err  # ALBEDO_ORDER's comment
    low = err[4]
    assert low.max() < 1e-5, low.max()  # the grazing, n_b = 1 limitation above


def test_first_row_rule_matches_brute_force():
    """The dedicated rule against a plain product Gauss–Legendre integral of the term's F00, F01
    (moderate g, where a brute force converges)."""
    p = dict(n_b=1.4, omega_b=0.85, g_hg=0.4)
    th = np.radians([0.0, 50.0, 80.0])
    x, w = np.polynomial.legendre.leggauss(64)
    mu, wm = 0.5 * (x + 1), 0.5 * w
    ph, wp = np.pi * 0.5 * (x + 1), np.pi * 0.5 * w * 2  # φ ∈ [0, π], doubled (even in φ)
    TI = th[:, None, None]
    TR = np.arccos(mu)[None, :, None]
    PH = ph[None, None, :]
    comps = jax.jit(lambda p, a, b, c: BULK.components(p, a, b, c))(
        {k: jnp.asarray(v) for k, v in p.items()}, *map(jnp.asarray, (TI, TR, PH)))
    W = (mu * wm)[None, :, None] * wp[None, None, :]
    brute = [np.sum(np.asarray(comps[(0, j)]) * W, axis=(1, 2)) for j in (0, 1)]
    r, err = pf.hemispherical_reflectance(BULK, p, th, rtol=1e-8)
    np.testing.assert_allclose(np.asarray(r)[:, 0], brute[0], rtol=2e-6)
    np.testing.assert_allclose(np.asarray(r)[:, 1], brute[1], rtol=2e-6, atol=1e-12)
    assert np.all(np.asarray(r)[:, 2:] == 0) and np.all(np.asarray(err) < 1e-7)


@pytest.mark.parametrize("g_hg", [-0.999, 0.999])
@pytest.mark.parametrize("n_b", [1.0, 2.5])
def test_reciprocity_and_finiteness_at_extremes(g_hg, n_b):
    m = pf.model("ggx_smith", bulk=("subsurface_hg",))
    p = dict(n=1.5, k=0.0, alpha=0.3, n_b=n_b, omega_b=1.0, g_hg=g_hg)
    a = np.radians([0.0, 0.0, 45.0, 89.999, 89.999, 30.0, 89.999])
    b = np.radians([0.0, 60.0, 45.0, 89.999, 10.0, 89.999, 0.0])
    ph = np.array([0.0, 1.0, np.pi, 0.0, 2.0, -0.5, np.pi])
    F = np.asarray(pf.mueller_brdf(m, p, a, b, ph))
    Fs = np.asarray(pf.mueller_brdf(m, p, b, a, -ph))
    assert np.all(np.isfinite(F))
    scale = np.abs(F).max(axis=(-1, -2), keepdims=True)
    assert np.all(np.abs(Fs - Q @ np.swapaxes(F, -1, -2) @ Q) <= 1e-10 * scale)


def test_gradients_finite_everywhere_and_match_differences():
    # 90° exactly with n_b = 1: μ' = μ0 = 0 (test_finite_at_exact_grazing_with_no_index_contrast)
    th = jnp.radians(jnp.array([0.0, 60.0, 89.999, 90.0]))
    tr = jnp.radians(jnp.array([0.0, 30.0, 89.999, 90.0]))
    ph = jnp.array([0.0, 2.0, np.pi, 0.0])

    def f(q):
        F = BULK.components(q, th, tr, ph)[(0, 0)]
        return jnp.sum(F) + jnp.sum(first_row_fixed(BULK, q, th)[..., :2])

    f_and_grad = jax.jit(jax.value_and_grad(f))    # one compiled program for both
    for n_b, om, g in [(1.0, 1.0, 0.999), (1.0, 0.0, -0.999), (2.5, 1.0, -0.999),
                       (1.35, 0.9, 0.0), (1.35, 0.5, 0.6)]:
        q = dict(n_b=jnp.asarray(n_b), omega_b=jnp.asarray(om), g_hg=jnp.asarray(g))
        val, gr = f_and_grad(q)
        assert np.isfinite(float(val)) and all(np.isfinite(float(v)) for v in gr.values()), (n_b, om, g, gr)
    q = dict(n_b=jnp.asarray(1.35), omega_b=jnp.asarray(0.7), g_hg=jnp.asarray(0.6))
    gr = f_and_grad(q)[1]
    for k in q:
        h = 1e-6
        fd = (float(f_and_grad({**q, k: q[k] + h})[0])
              - float(f_and_grad({**q, k: q[k] - h})[0])) / (2 * h)
        assert abs(float(gr[k]) - fd) < 1e-5 * max(1.0, abs(fd)), (k, float(gr[k]), fd)



def test_finite_at_exact_grazing_with_no_index_contrast():
    """n_b = 1 (allowed: ≥ 1) at θ = 90° exactly: μ' = μ0 = 0 and the escape cone is the whole
    hemisphere, where μ/(μ + μ0) was 0/0 at the collapsed full-circle nodes and the public
    mueller_brdf was NaN. Now finite, with the limit that holds there: no light enters or leaves
    at grazing (t(90°) = 0), so F with either direction grazing is 0 (gradients and the first
    row at exactly 90°: test_gradients_finite_everywhere_and_match_differences)."""
    half = np.pi / 2
    F = np.asarray(pf.mueller_brdf(BULK, dict(n_b=1.0, omega_b=0.9, g_hg=0.3), np.array([half, 1.0, half]),
                                   np.array([0.3, half, half]), np.zeros(3)))
    assert np.all(np.isfinite(F))
    np.testing.assert_array_equal(F[:, 0, 0], 0.0)

def test_transmittances_match_fresnel_module():
    n, c0 = 1.37, np.cos(np.radians([0.0, 40.0, 89.0]))
    c1 = np.sqrt(1 - (1 - c0 ** 2) / n ** 2)
    MT = np.asarray(fresnel.transmission_mueller(jnp.asarray(n + 0j), jnp.asarray(c0)))
    t0, t1 = ss.transmittances(n, c0, c1)
    np.testing.assert_allclose(np.asarray(t0), MT[:, 0, 0], atol=1e-14)
    np.testing.assert_allclose(np.asarray(t1), MT[:, 1, 0], atol=1e-14)



def test_transmittances_at_zero_cosines_are_zero_with_finite_gradient():
    """Both cosines 0 (grazing at n = 1) is 0/0 in Ts and Tp: 0, with a finite gradient; away
    from it the one-guard form equals the textbook Ts = 4n c0 c1/(c0 + n c1)², Tp likewise."""
    t0, t1 = ss.transmittances(1.0, 0.0, 0.0)
    assert float(t0) == 0.0 and float(t1) == 0.0
    grad = jax.grad(lambda c: ss.transmittances(1.0, c, c)[0])(0.0)
    assert np.isfinite(float(grad))
    rng = np.random.default_rng(3)
    n, c0, c1 = 1.0 + 2.0 * rng.random(50), rng.random(50), rng.random(50)
    ts, tp = 4 * n * c0 * c1 / (c0 + n * c1) ** 2, 4 * n * c0 * c1 / (n * c0 + c1) ** 2
    t0, t1 = ss.transmittances(n, c0, c1)
    np.testing.assert_allclose(np.asarray(t0), (ts + tp) / 2, rtol=1e-14)
    np.testing.assert_allclose(np.asarray(t1), (ts - tp) / 2, rtol=1e-12, atol=1e-16)

def _normalized(F):
    return F[:, [0, 1, 1], [1, 0, 1]] / F[:, :1, 0]


def test_polarization_structure_matches_scatmech_subsurface_table():
    """Where the models overlap: both are (scalar) × M_T(θr) diag(1,0,0,0) M_T(θi), so the
    normalized elements m01, m10, m11 agree with SCATMECH's Diffuse_Subsurface (frozen table)."""
    t = pd.read_csv(REFERENCE / "scatmech_brdf.csv.gz")
    for case, n in (("subsurface_n1.5_rho0.8", 1.5), ("subsurface_n1.33_rho0.5", 1.33)):
        rows = t[t.case == case]
        F = np.asarray(pf.mueller_brdf(BULK, dict(n_b=n, omega_b=0.9, g_hg=0.5),
                                       rows.theta_i, rows.theta_r, rows.phi))
        ref = rows[["m01", "m10", "m11"]].to_numpy() / rows[["m00"]].to_numpy()
        np.testing.assert_allclose(_normalized(F), ref, atol=1e-9)
        others = [(i, j) for i in range(4) for j in range(4) if i > 1 or j > 1]
        assert all(np.all(F[:, i, j] == 0) for i, j in others)


@requires_scatmech
def test_polarization_structure_matches_scatmech_live(rng):
    import sys

    sys.path.insert(0, str(REFERENCE))
    import scatmech_cases as sc

    case = next(c for c in sc.BRDF_CASES if c["name"] == "subsurface_n1.5_rho0.8")
    g = sc.geometries(rng, n_random=60, n_inplane=10, max_deg=89.0)
    ref = sc.scatmech_brdf(case, g)
    F = np.asarray(pf.mueller_brdf(BULK, dict(n_b=1.5, omega_b=0.9, g_hg=0.5), *g.T))
    np.testing.assert_allclose(_normalized(F), _normalized(ref), atol=1e-9)


def test_fit_computes_escape_integrals_once_per_distinct_angle():
    """The likelihood evaluates the term's per-direction factor at the data's distinct angles and
    gathers it per row: the prediction equals the plain model evaluation at every row."""
    from fit_cases import synthetic_table
    from pbrdf_fit.fit import prepare

    m = pf.model("ggx_smith", bulk=("subsurface_hg",))
    truth = dict(n=1.35, k=0.0, alpha=0.3, n_b=1.4, omega_b=0.97, g_hg=0.5)
    geo = np.array([(ti, tr, ph) for ti in (10.0, 40.0, 70.0) for tr in (0.0, 20.0, 40.0, 60.0, 80.0)
                    for ph in (0.0, 90.0, 180.0)])
    table = synthetic_table(m, truth, 0.532, np.random.default_rng(1), geo=geo, rel=0.01)
    priors = {k: {"prior": "uniform", "lower": lo, "upper": hi} for k, (lo, hi) in
              dict(n=(1.0001, 2.5), k=(0.0, 0.5), alpha=(0.01, 2.0), n_b=(1.0001, 2.5),
                   omega_b=(0.0, 1.0), g_hg=(-0.95, 0.95)).items()}
    obj = prepare(table, m, priors, likelihood={"dhr": "none", "bound": False})
    assert obj.arrays["theta_unique"].size == 7        # {10, 40, 70} ∪ {0, 20, 40, 60, 80} degrees
    u = obj.space.to_u([truth[e.param] for e in obj.space.entries])
    f, _ = jax.jit(obj._predict)(u, obj.arrays)
    ti, tr, ph = np.radians(geo.T)
    ref = np.asarray(pf.mueller_brdf(m, truth, ti, tr, ph, 0.532))[:, 0, 0]
    np.testing.assert_allclose(np.asarray(f), ref, rtol=1e-12)


def test_hemispherical_rule_computes_constants_once_per_parameter_set():
    """A flat batch (several materials, many angles each: what the adaptive integral builds)
    gives the rule each distinct parameter set once and each point its set's index; the result
    equals the rule on the per-point parameters."""
    from pbrdf_fit.hemisphere.dhr import _distinct_sets

    sets = [(1.35, 0.99, 0.5), (1.1, 0.6, -0.3), (2.0, 1.0, 0.9)]
    th = np.radians(np.tile(np.linspace(0.0, 89.9, 7), len(sets)))
    p = {k: jnp.asarray(np.repeat([s[j] for s in sets], 7)) for j, k in
         enumerate(("n_b", "omega_b", "g_hg"))}
    direct = np.asarray(term_rule_jit(TERM, p, jnp.asarray(th), 16)[0])
    distinct, index = _distinct_sets(TERM, p, th)
    assert distinct["n_b"].shape == (16,)            # three sets, padded to the smallest bucket
    assert sorted(np.unique(np.asarray(index)).tolist()) == [0, 1, 2]
    via = np.asarray(term_rule_jit(TERM, distinct, jnp.asarray(th), 16, index)[0])
    np.testing.assert_allclose(via, direct, rtol=1e-13, atol=1e-15)
    assert _distinct_sets(TERM, {k: jnp.asarray(v) for k, v in zip(("n_b", "omega_b", "g_hg"),
                                                                    sets[0])}, th)[1] is None
