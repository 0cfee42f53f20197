"""Spectral interpolation between reference wavelengths (approaches I, II, III) and its choice."""

from .interpolation import APPROACHES, InterpolatedMaterial, interpolate, split_terms
from .recommend import check_material, recommend

__all__ = ["APPROACHES", "InterpolatedMaterial", "interpolate", "split_terms", "check_material",
           "recommend"]
