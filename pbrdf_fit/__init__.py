"""pbrdf_fit — fit, check and export physically valid polarimetric BRDF / emission models.

Public API (DESIGN §11)::

    import pbrdf_fit as pf
    pf.enable_x64()
    m = pf.model("priest_germer", shadowing="torrance_sparrow", bulk=("lambertian",))
    F = pf.mueller_brdf(m, params, theta_i, theta_r, phi, wavelength)   # (..., 4, 4), sr⁻¹
    r, err = pf.hemispherical_reflectance(m, params, theta_i, wavelength, rtol=1e-6)
    e, err = pf.emissivity(m, params, theta, wavelength, rtol=1e-6)
"""

from ._jax import enable_x64
from .errors import ConfigError, DataError, FitError, ModelError, PbrdfError
from .hemisphere import emissivity, hemispherical_reflectance
from .models import PRESETS, Model, model, mueller_brdf
from .physics.facets import DISTRIBUTIONS
from .physics.shadowing import SHADOWING

__version__ = "0.1.0"

__all__ = [
    "enable_x64",
    "model",
    "mueller_brdf",
    "hemispherical_reflectance",
    "emissivity",
    "Model",
    "PRESETS",
    "DISTRIBUTIONS",
    "SHADOWING",
    "PbrdfError",
    "ModelError",
    "ConfigError",
    "DataError",
    "FitError",
    "__version__",
]
