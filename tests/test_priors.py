"""Priors: normalized log densities (against scipy), sampling, declarative round trip, errors."""

import math

import numpy as np
import pytest
from scipy import integrate, stats

from pbrdf_fit.errors import FitError
from pbrdf_fit.fit.priors import (Literature, LogUniform, Normal, TruncatedNormal, Uniform,
                                  prior_from_dict)

PRIORS = [Uniform(0.2, 1.7), LogUniform(0.01, 2.0), Normal(1.5, 0.2), TruncatedNormal(0.1, 0.3, 0.0, 1.0)]
SCIPY = [stats.uniform(0.2, 1.5), stats.loguniform(0.01, 2.0), stats.norm(1.5, 0.2),
         stats.truncnorm((0 - 0.1) / 0.3, (1 - 0.1) / 0.3, loc=0.1, scale=0.3)]


@pytest.mark.parametrize("prior, ref", list(zip(PRIORS, SCIPY)), ids=lambda p: getattr(p, "kind", ""))
def test_logpdf_matches_scipy_and_samples_follow_it(prior, ref, rng):
    x = ref.rvs(size=50, random_state=rng)
    np.testing.assert_allclose(np.asarray(prior.logpdf(x)), ref.logpdf(x), rtol=1e-12, atol=1e-12)
    lo, hi = prior.support
    if math.isfinite(lo):
        assert np.asarray(prior.logpdf(lo - 1e-6)) == -np.inf
    draws = np.asarray(prior.sample(rng, 4000))
    assert stats.kstest(draws, ref.cdf).pvalue > 1e-3
    a, b = (max(lo, ref.ppf(1e-12)), min(hi, ref.ppf(1 - 1e-12)))
    total, _ = integrate.quad(lambda v: math.exp(float(prior.logpdf(v))), a, b, limit=200)
    assert total == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("prior", PRIORS + [Literature("Al", part="k")], ids=lambda p: p.kind)
def test_declarative_round_trip(prior):
    assert prior_from_dict(prior.to_dict()) == prior


def test_literature_prior_resolves_to_the_database_value():
    p = Literature("Al", part="k", rel_sd=0.1).at(0.6328)
    assert isinstance(p, TruncatedNormal) and 7.0 < p.mu < 8.0 and p.sd == pytest.approx(0.1 * p.mu)
    with pytest.raises(FitError, match=r"literature prior on n of 'Al' at 500 µm"):
        Literature("Al").at(500.0)


@pytest.mark.parametrize("spec, pattern", [
    ({"prior": "uniform", "lower": 1.0, "upper": 0.5}, r"lower < upper"),
    ({"prior": "log_uniform", "lower": 0.0, "upper": 1.0}, r"0 < lower < upper"),
    ({"prior": "normal", "mu": 1.0, "sd": -1.0}, r"sd > 0"),
    ({"prior": "truncated_normal", "mu": 10.0, "sd": 0.1, "lower": 0.0, "upper": 1.0},
     r"holds no probability"),
    ({"prior": "log_unifrom", "lower": 0.1, "upper": 1.0}, r"Did you mean 'log_uniform'"),
    ({"prior": "uniform", "lower": 0.0, "upper": 1.0, "scale": 2}, r"unknown argument\(s\) \['scale'\]"),
    ({"lower": 0.0}, r"expected a mapping with a 'prior' key"),
])
def test_bad_prior_declarations(spec, pattern):
    with pytest.raises(FitError, match=pattern):
        prior_from_dict(spec)


def test_log_coordinate_box_edges_stay_inside_the_prior_support():
    """exp(log 10) = 10.000000000000002: without care the upper edge of a log-uniform box lies
    outside the prior and the log prior is −inf exactly where the optimizer may stop."""
    import math

    import jax.numpy as jnp

    import pbrdf_fit as pf
    from pbrdf_fit.fit import ParameterSpace

    assert math.exp(math.log(10.0)) > 10.0        # the rounding this guards against
    m = pf.model("beard_maxwell")
    decl = {p: {"prior": "uniform", "lower": 0.0, "upper": 1.0} for p in m.parameter_names}
    decl.update(n={"prior": "uniform", "lower": 1.1, "upper": 3.0},
                tau={"prior": "log_uniform", "lower": 0.001, "upper": 10.0},
                omega={"prior": "log_uniform", "lower": 0.001, "upper": 10.0},
                g={"prior": "log_uniform", "lower": 1e-4, "upper": 2.0})
    space = ParameterSpace(m, [0.6328], decl)
    lo, hi = space.bounds_u()
    for edge in (lo, hi, (lo + hi) / 2):
        assert np.isfinite(float(space.log_prior(jnp.asarray(edge))))
    x = np.asarray(space.natural(hi))
    assert np.all(x <= np.array([e.upper for e in space.entries]))
    beyond = hi.copy()
    beyond[0] += 1e-9
    assert float(space.log_prior(jnp.asarray(beyond))) == -np.inf    # outside the box: still rejected
