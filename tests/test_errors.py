"""Bad input raises ModelError naming the parameter, the value and what is allowed."""

import math

import numpy as np
import pytest

import pbrdf_fit as pf
from model_cases import params_for

M = pf.model("priest_germer_shadowed")
P = params_for(M)


def call(params=None, ti=0.3, tr=0.4, ph=0.0, wl=0.55, model=M):
    return pf.mueller_brdf(model, P if params is None else params, ti, tr, ph, wl)


@pytest.mark.parametrize("name,value,allowed", [
    ("sigma", -0.1, "(0, inf]"),
    ("sigma", 0.0, "(0, inf]"),
    ("k", -1e-3, "[0, inf]"),
    ("n", 0.0, "(0, inf]"),
    ("n", -1.5, "(0, inf]"),
    ("rho_L", -0.2, "[0, inf]"),
    ("n", float("nan"), "(0, inf]"),
])
def test_parameter_domain(name, value, allowed):
    with pytest.raises(pf.ModelError) as e:
        call(dict(P, **{name: value}))
    msg = str(e.value)
    assert repr(name) in msg and allowed in msg and repr(float(value)) in msg


def test_parameter_domain_array_reports_count():
    with pytest.raises(pf.ModelError, match=r"'sigma' .* \(1 of 3 values\)"):
        call(dict(P, sigma=np.array([0.1, -0.2, 0.3])))


@pytest.mark.parametrize("kw,name", [
    (dict(ti=-0.1), "theta_i"), (dict(tr=math.pi / 2 + 1e-6), "theta_r"),
    (dict(ti=np.array([0.1, 2.0])), "theta_i"), (dict(ph=np.inf), "phi"), (dict(wl=0.0), "wavelength"),
])
def test_angles_outside_domain(kw, name):
    with pytest.raises(pf.ModelError, match=repr(name)):
        call(**kw)


def test_missing_and_extra_parameters():
    p = dict(P)
    del p["sigma"]
    p["alpha"] = 0.2
    with pytest.raises(pf.ModelError) as e:
        call(p)
    msg = str(e.value)
    assert "missing ['sigma']" in msg and "unexpected ['alpha']" in msg
    assert "['n', 'k', 'sigma', 'rho_L']" in msg


def test_unknown_preset_lists_valid_names():
    with pytest.raises(pf.ModelError) as e:
        pf.model("priest_germr")
    msg = str(e.value)
    assert "'priest_germer'" in msg and "Did you mean 'priest_germer'" in msg


@pytest.mark.parametrize("opts,fragment", [
    (dict(shadowing="smith"), "unknown shadowing function 'smith'"),
    (dict(distribution="Gaussian"), "unknown facet distribution 'Gaussian'"),
    (dict(bulk=("lambert",)), "unknown bulk term 'lambert'"),
    (dict(bulk="lambertian"), "must be a tuple"),
    (dict(rho_s="yes"), "'rho_s'"),
    (dict(colour="red"), "unknown option(s) ['colour']"),
    (dict(distribution="cauchy", shadowing="smith_correlated"), "closed-form Smith"),
    (dict(bulk=("polarized_bulk",), bulk_variant="mitsuba"), "unknown polarized bulk variant"),
    # checked where the facet term is off too: a typo must not wait until specular is turned on
    (dict(specular=False, bulk=("lambertian",), distribution="gausian"), "Did you mean 'gaussian'"),
    (dict(specular=False, bulk=("lambertian",), shadowing="smith"), "unknown shadowing function"),
])
def test_unknown_options(opts, fragment):
    with pytest.raises(pf.ModelError) as e:
        pf.model("priest_germer", **opts)
    assert fragment in str(e.value)


def test_polarized_bulk_requires_n_at_least_one():
    m = pf.model("priest_germer", bulk=("polarized_bulk",))
    with pytest.raises(pf.ModelError, match=r"'n' .* \[1, inf\]"):
        pf.mueller_brdf(m, params_for(m, n=0.8), 0.2, 0.3, 0.0)


def test_non_mapping_params_and_non_model():
    with pytest.raises(pf.ModelError, match="mapping"):
        call([1.5, 0.0, 0.2, 0.3])
    with pytest.raises(pf.ModelError, match="Model"):
        pf.mueller_brdf("priest_germer", P, 0.1, 0.2, 0.0)


def test_float32_mode_is_refused():
    import jax

    jax.config.update("jax_enable_x64", False)
    try:
        with pytest.raises(pf.ModelError, match="enable_x64"):
            call()
    finally:
        pf.enable_x64()
