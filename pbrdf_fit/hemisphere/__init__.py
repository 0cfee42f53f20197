"""Hemispherical integrals of the Mueller BRDF: first row r_j, DHR, Stokes emissivity, DoLP."""

from .dhr import Integral, first_row_fixed, hemispherical_reflectance
from .emissivity import dolp, emissivity, emissivity_from_first_row, polarized_bound
from .quadrature import RULES

__all__ = ["Integral", "hemispherical_reflectance", "first_row_fixed", "emissivity",
           "emissivity_from_first_row", "dolp", "polarized_bound", "RULES"]
