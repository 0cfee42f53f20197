"""Physics properties of every registered model configuration (DESIGN §4–§5, STYLE 10)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pbrdf_fit as pf
from pbrdf_fit.physics import fresnel
from pbrdf_fit.physics.mueller import coherency_eigenvalues
from model_cases import ALL_MODELS, IDS, METAL, params_for
from tolerances import JIT_EAGER_REL, REALIZABILITY, RECIPROCITY_REL

Q = np.diag([1.0, 1.0, -1.0, 1.0])


def random_geometry(rng, n=300, max_deg=88.0):
    ti = rng.uniform(0, np.radians(max_deg), n)
    tr = rng.uniform(0, np.radians(max_deg), n)
    ph = rng.uniform(-np.pi, np.pi, n)
    return ti, tr, ph


@pytest.mark.parametrize("label,m", ALL_MODELS, ids=IDS)
@pytest.mark.parametrize("metal", [False, True], ids=["dielectric", "metal"])
def test_helmholtz_reciprocity(label, m, metal, rng):
    p = params_for(m, METAL) if metal and m.parameters["n"].lower < 1 else params_for(m)
    ti, tr, ph = random_geometry(rng)
    F = np.asarray(pf.mueller_brdf(m, p, ti, tr, ph))
    Fswap = np.asarray(pf.mueller_brdf(m, p, tr, ti, -ph))
    expected = Q @ np.swapaxes(F, -1, -2) @ Q
    scale = np.abs(F).max(axis=(-1, -2), keepdims=True)
    assert np.all(np.abs(Fswap - expected) <= RECIPROCITY_REL * scale + 1e-300)


@pytest.mark.parametrize("label,m", ALL_MODELS, ids=IDS)
def test_mueller_realizable(label, m, rng):
    p = params_for(m, METAL) if "n" in m.parameters and m.parameters["n"].lower < 1 else params_for(m)
    ti, tr, ph = random_geometry(rng, 200)
    F = np.asarray(pf.mueller_brdf(m, p, ti, tr, ph))
    ev = coherency_eigenvalues(F)
    assert np.all(ev >= -REALIZABILITY * F[..., 0, 0][..., None])


@pytest.mark.parametrize("label,m", ALL_MODELS, ids=IDS)
def test_jit_equals_eager(label, m, rng):
    p = {k: jnp.asarray(v) for k, v in params_for(m).items()}
    ti, tr, ph = (jnp.asarray(a) for a in random_geometry(rng, 50))
    eager = np.asarray(m.evaluate(p, ti, tr, ph))
    jitted = np.asarray(jax.jit(m.evaluate)(p, ti, tr, ph))
    scale = np.abs(eager).max(axis=(-1, -2), keepdims=True)
    assert np.all(np.abs(jitted - eager) <= JIT_EAGER_REL * scale)


@pytest.mark.parametrize("label,m", ALL_MODELS, ids=IDS)
def test_batch_shapes_broadcast(label, m):
    ti = jnp.linspace(0, 1.2, 3)[:, None, None]
    tr = jnp.linspace(0, 1.2, 4)[None, :, None]
    ph = jnp.linspace(0, 3, 5)
    p = params_for(m)
    first = next(iter(p))
    p[first] = jnp.full((2, 1, 1, 1), p[first])  # a parameter batch as a new leading axis
    F = pf.mueller_brdf(m, p, ti, tr, ph, wavelength=0.6)
    assert F.shape == (2, 3, 4, 5, 4, 4)
    F1 = pf.mueller_brdf(m, {k: (v[1, 0, 0, 0] if k == first else v) for k, v in p.items()},
                         ti[2, 0, 0], tr[0, 3, 0], ph[4])
    F1 = np.asarray(F1)
    assert np.abs(np.asarray(F[1, 2, 3, 4]) - F1).max() <= JIT_EAGER_REL * np.abs(F1).max()


def test_public_calls_of_different_sizes_share_one_compiled_kernel():
    """pf.mueller_brdf pads up to 256 geometries to 256: after the first call, calls of other
    sizes and shapes (a scalar, 60 points as a 3×4×5 grid, 200) compile nothing, and their values
    are those of the unpadded jitted model."""
    from pbrdf_fit._jax import compile_stats

    m = pf.model("ggx_smith")
    p = params_for(m)
    pf.mueller_brdf(m, p, 0.1, 0.2, 0.3)
    rng = np.random.default_rng(7)
    reference = jax.jit(m.evaluate)
    for shape in [(), (3, 4, 5), (200,)]:
        ti, tr, ph = rng.uniform(0, 1.5, (3,) + shape)
        before = compile_stats()["compiles"]
        F = np.asarray(pf.mueller_brdf(m, p, ti, tr, ph))
        assert compile_stats()["compiles"] == before, shape
        assert F.shape == shape + (4, 4)
        ref = np.asarray(reference({k: jnp.asarray(v) for k, v in p.items()}, ti, tr, ph))
        assert np.all(np.abs(F - ref) <= JIT_EAGER_REL * np.abs(ref).max(axis=(-1, -2), keepdims=True))
    assert pf.mueller_brdf(m, p, np.zeros(0), np.zeros(0), np.zeros(0)).shape == (0, 4, 4)


def test_a_large_public_batch_runs_in_chunks_of_one_kernel_with_the_same_values():
    """Above PUBLIC_MAX_PADDED geometries pf.mueller_brdf evaluates chunk by chunk (the last
    padded): the values of one jitted call on the whole batch, broadcast parameters and
    wavelengths included, and a second size compiles nothing."""
    from pbrdf_fit._jax import compile_stats
    from pbrdf_fit.models.pbrdf import PUBLIC_MAX_PADDED

    m = pf.model("priest_germer", bulk=("lambertian",))
    p = params_for(m)
    rng = np.random.default_rng(11)
    n = 2 * PUBLIC_MAX_PADDED + 123
    ti, tr, ph = rng.uniform(0, 1.5, (3, n))
    p_arr = dict(p, n=rng.uniform(1.3, 1.7, (n,)))       # one parameter varying with geometry
    wl = rng.uniform(0.4, 1.0, (n,))
    F = np.asarray(pf.mueller_brdf(m, p_arr, ti, tr, ph, wavelength=wl))
    ref = np.asarray(jax.jit(m.evaluate)({k: jnp.asarray(v) for k, v in p_arr.items()}, ti, tr, ph, wl))
    assert F.shape == (n, 4, 4)
    assert np.all(np.abs(F - ref) <= JIT_EAGER_REL * np.abs(ref).max(axis=(-1, -2), keepdims=True))
    grid = rng.uniform(0, 1.5, (3, 300, 400))                  # another size and shape
    p_grid, wl_grid = dict(p, n=rng.uniform(1.3, 1.7, (300, 1))), rng.uniform(0.4, 1.0, (400,))
    before = compile_stats()["compiles"]
    G = np.asarray(pf.mueller_brdf(m, p_grid, *grid, wavelength=wl_grid))
    assert G.shape == (300, 400, 4, 4) and compile_stats()["compiles"] == before
    ref = np.asarray(jax.jit(m.evaluate)({k: jnp.asarray(v) for k, v in p_grid.items()}, *grid, wl_grid))
    assert np.all(np.abs(G - ref) <= JIT_EAGER_REL * np.abs(ref).max(axis=(-1, -2), keepdims=True))


def _lobe_integral(m, p, theta_i, scale, n_nodes=96, width=9.0):
    """∫ F cos θr dΩr over the specular lobe, in facet-slope space (numpy/JAX, no package quadrature).

    dΩr = 4 cos β dΩh and dΩh = cos³θh dsx dsy for a facet of slope (sx, sy).
    """
    x, w = np.polynomial.legendre.leggauss(n_nodes)
    s = width * scale * x
    ws = width * scale * w
    sx, sy = np.meshgrid(s, s, indexing="ij")
    W = np.outer(ws, ws)
    h = np.stack([-sx, -sy, np.ones_like(sx)], -1)
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    ki = np.array([np.sin(theta_i), 0.0, -np.cos(theta_i)])
    cb = -(h @ ki)
    kr = ki[None, None, :] + 2 * cb[..., None] * h
    tr = np.arccos(np.clip(kr[..., 2], -1, 1))
    ph = np.arctan2(kr[..., 1], kr[..., 0])
    F = np.asarray(pf.mueller_brdf(m, p, theta_i, tr, ph))
    jac = (kr[..., 2] * 4 * cb * h[..., 2] ** 3 * W)[..., None, None]
    return np.sum(F * jac, axis=(0, 1))


@pytest.mark.parametrize("N", [1.5 + 0j, 1.2 + 7j])
@pytest.mark.parametrize("theta_deg", [5.0, 30.0, 60.0, 75.0])
def test_smooth_surface_limit(N, theta_deg):
    """As σ → 0 the integrated specular lobe tends to the Fresnel matrix M_R(θi), error O(σ²).

    Not at θi = 0: there the lobe surrounds θr = 0, where the scattered s/p basis turns with φ,
    so the basis-dependent elements average out over the lobe (a property of the basis, DESIGN §3).
    """
    m = pf.model("priest_germer")
    ti = math.radians(theta_deg)
    MR = np.asarray(fresnel.reflection_mueller(jnp.asarray(N), jnp.cos(ti)))
    errs = []
    for sigma in (1e-3, 1e-4):
        lobe = _lobe_integral(m, dict(n=N.real, k=N.imag, sigma=sigma), ti, sigma)
        errs.append(np.abs(lobe - MR).max())
    # measured at σ = 1e-4: 4e-7 (dielectric, 5°) … 1e-5 (metal, 5°); the constant grows as
    # 1/sin²θi because the scattered basis turns across the lobe (see above)
    assert errs[1] < 2e-5, errs
    assert 90 < errs[0] / errs[1] < 110, errs  # converges exactly as σ²
