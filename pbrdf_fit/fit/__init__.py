"""Bayesian fitting: parameter declarations, priors, likelihood, nlopt MAP, emcee posterior."""

from .api import fit, prepare, suitability_of
from .data import FitData, fit_data
from .diagnostics import convergence, posterior_draws, posterior_predictive_check, to_inference_data
from .likelihood import LikelihoodOptions, Objective
from .moves import MOVES
from .optimize import MapResult, find_map
from .parameters import FitParameter, ParameterSpace
from .priors import PRIORS, Literature, LogUniform, Normal, TruncatedNormal, Uniform, prior_from_dict
from .result import FitResult
from .sample import SampleResult, sample_posterior

__all__ = ["fit", "prepare", "suitability_of", "FitData", "fit_data", "convergence",
           "posterior_draws", "posterior_predictive_check", "MOVES", "to_inference_data", "LikelihoodOptions", "Objective",
           "MapResult", "find_map", "FitParameter", "ParameterSpace", "PRIORS", "Literature",
           "LogUniform", "Normal", "TruncatedNormal", "Uniform", "prior_from_dict", "FitResult",
           "SampleResult", "sample_posterior"]
