"""pbrdf_fit — fit, check and export physically valid polarimetric BRDF / emission models.

Public API (DESIGN §11)::

    import pbrdf_fit as pf
    pf.enable_x64()
    m = pf.model("priest_germer", shadowing="torrance_sparrow", bulk=("lambertian",))
    F = pf.mueller_brdf(m, params, theta_i, theta_r, phi, wavelength)   # (..., 4, 4), sr⁻¹
    r, err = pf.hemispherical_reflectance(m, params, theta_i, wavelength, rtol=1e-6)
    e, err = pf.emissivity(m, params, theta, wavelength, rtol=1e-6)
    table = pf.load_goniometer(path)            # canonical pandas table (format detected or named)
    sd = pf.load_dhr_spectrum(path, format="two-column")   # DHRSpectrum (colour SD + metadata)
    N = pf.refractive_index("Al")(wavelength)   # n + ik from the offline refractiveindex.info data
    images = pf.scene.render((m, params), pf.scene.scene_spec_from_dict({...}))   # check scenes
"""

from ._jax import enable_compile_cache, enable_x64
from .errors import ConfigError, DataError, DataWarning, FitError, ModelError, PbrdfError
from .fit import FitResult, fit
from .hemisphere import emissivity, hemispherical_reflectance
from .io import (DHR_FORMATS, GONIOMETER_FORMATS, load_dhr_spectrum, load_goniometer,
                 refractive_index, write_goniometer)
from .io.material_dirsig import export_material, read_material
from .run import run
from .models import PRESETS, Model, model, mueller_brdf
from .physics.facets import DISTRIBUTIONS
from .physics.shadowing import SHADOWING
from . import scene

__version__ = "0.1.0"

__all__ = [
    "enable_x64",
    "enable_compile_cache",
    "model",
    "mueller_brdf",
    "hemispherical_reflectance",
    "emissivity",
    "load_goniometer",
    "fit",
    "run",
    "export_material",
    "read_material",
    "FitResult",
    "write_goniometer",
    "GONIOMETER_FORMATS",
    "load_dhr_spectrum",
    "DHR_FORMATS",
    "refractive_index",
    "Model",
    "PRESETS",
    "DISTRIBUTIONS",
    "SHADOWING",
    "scene",
    "PbrdfError",
    "ModelError",
    "ConfigError",
    "DataError",
    "DataWarning",
    "FitError",
    "__version__",
]
