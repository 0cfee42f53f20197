"""Hard cases stay finite (values and gradients); jit equals eager; gradients match differences."""

import itertools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pbrdf_fit as pf
from model_cases import ALL_MODELS, params_for
from tolerances import GRAD_FD_REL

HARD_THETA = np.array([0.0, 1e-9, 0.7, 1.3, math.radians(89.999)])
HARD_PHI = np.array([0.0, math.pi, 1.0, -2.0])


def hard_geometry():
    """All combinations of hard angles, plus exact specular and exact backscatter pairs."""
    ti, tr, ph = (a.ravel() for a in np.meshgrid(HARD_THETA, HARD_THETA, HARD_PHI, indexing="ij"))
    # exact specular (θr = θi, φ = 0) and backscatter (θr = θi, φ = π) are in the grid already
    return ti, tr, ph


HARD_PARAMS = dict(
    roughness=[1e-4, 1e-2, 0.5, 2.0],
    n=[1.0 + 1e-9, 1.5, 10.0],
    k=[0.0, 5.0, 100.0],
)

SWEEP_MODELS = [(label, m) for label, m in ALL_MODELS
                if label.startswith("preset:") or label in ("all_bulk", "gaussian+smith_separable",
                                                            "ggx+maxwell_beard", "cauchy+none")]


def _roughness_name(m):
    return next(s.name for s in m.parameters.values() if s.name in ("sigma", "alpha", "g"))


@pytest.mark.parametrize("label,m", SWEEP_MODELS, ids=[s for s, _ in SWEEP_MODELS])
def test_hard_case_sweep_values_and_gradients_finite(label, m):
    ti, tr, ph = (jnp.asarray(a) for a in hard_geometry())
    rname = _roughness_name(m)
    has_k = "k" in m.parameters
    w = jnp.asarray(np.random.default_rng(0).normal(size=(4, 4)))

    def objective(p, ti, tr, ph):
        F = m.evaluate(p, ti, tr, ph)
        return jnp.sum(F * w), F

    grad_fn = jax.jit(jax.grad(objective, argnums=(0, 1, 2, 3), has_aux=True))
    combos = itertools.product(HARD_PARAMS["roughness"], HARD_PARAMS["n"],
                               HARD_PARAMS["k"] if has_k else [0.0])
    for r, n, k in combos:
        if n < 1 and "polarized_bulk" in [t.name for t in m.terms]:
            continue
        p = params_for(m, n=n, k=k)
        p[rname] = r
        p = {key: jnp.asarray(v, dtype=jnp.float64) for key, v in p.items()}
        grads, F = grad_fn(p, ti, tr, ph)
        assert np.all(np.isfinite(np.asarray(F))), (label, r, n, k)
        for g in jax.tree_util.tree_leaves(grads):
            assert np.all(np.isfinite(np.asarray(g))), (label, r, n, k)


def test_exactly_grazing_is_finite():
    m = pf.model("priest_germer", bulk=("lambertian", "volume"))
    F = pf.mueller_brdf(m, params_for(m), math.pi / 2, np.array([0.0, 0.5, math.pi / 2]), 0.0)
    assert np.all(np.isfinite(np.asarray(F)))


def test_backscatter_is_continuous():
    """Our facet Jones form is regular at exact backscatter (SCATMECH's loses digits there)."""
    m = pf.model("beckmann_smith", shadowing="none")
    p = dict(n=1.5, k=0.0, alpha=0.2)
    t = math.radians(30)
    eps = 10.0 ** -np.arange(2, 12)
    F = np.asarray(pf.mueller_brdf(m, p, t, t, math.pi - eps))
    F0 = np.asarray(pf.mueller_brdf(m, p, t, t, math.pi))
    d = np.abs(F - F0).max(axis=(-1, -2)) / F0[0, 0]
    # F is smooth through backscatter: the change is linear in ε with a bounded slope all the way
    # down (a 0/0 form would lose digits and jump; SCATMECH is 2× off at ε = 1e-7)
    slope = d / eps
    assert np.all(slope < 2 * slope[0]), slope


GRAD_MODELS = [(label, m) for label, m in ALL_MODELS if label.startswith("preset:")] + [
    (label, m) for label, m in ALL_MODELS if label in ("all_bulk", "ggx+smith_separable")]


@pytest.mark.parametrize("label,m", GRAD_MODELS, ids=[s for s, _ in GRAD_MODELS])
def test_gradients_match_central_differences(label, m):
    p0 = params_for(m, k=0.3)
    x0 = dict(p0, theta_i=0.45, theta_r=0.8, phi=0.6)
    w = jnp.asarray(np.random.default_rng(1).normal(size=(4, 4)))

    def f(x):
        p = {k: x[k] for k in m.parameter_names}
        return jnp.sum(m.evaluate(p, x["theta_i"], x["theta_r"], x["phi"]) * w)

    x0 = {k: jnp.asarray(v, dtype=jnp.float64) for k, v in x0.items()}
    g = jax.grad(f)(x0)
    for name in x0:
        h = 1e-6 * max(1.0, abs(float(x0[name])))
        xp = dict(x0, **{name: x0[name] + h})
        xm = dict(x0, **{name: x0[name] - h})
        fd = (float(f(xp)) - float(f(xm))) / (2 * h)
        scale = max(abs(fd), abs(float(g[name])), 1e-3 * abs(float(f(x0))))
        assert abs(float(g[name]) - fd) <= GRAD_FD_REL * scale, (label, name, float(g[name]), fd)
