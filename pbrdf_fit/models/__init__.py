"""Model terms, their composition and named presets."""

from .pbrdf import Model, mueller_brdf
from .presets import PRESETS, model

__all__ = ["Model", "mueller_brdf", "PRESETS", "model"]
