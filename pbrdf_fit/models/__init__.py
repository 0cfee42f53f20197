"""Model terms, their composition and named presets."""

from .pbrdf import Model, mueller_brdf
from .presets import PRESETS, from_spec, model

__all__ = ["Model", "mueller_brdf", "PRESETS", "model", "from_spec"]
