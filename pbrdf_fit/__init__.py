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

Every name is imported on first use (PEP 562 ``__getattr__``), so ``import pbrdf_fit`` and
``pbrdf-fit --help`` do not load JAX, pandas or arviz; the first ``pf.model`` (say) imports what an
eager ``__init__`` would have imported, and the names behave as before.
"""

import importlib
import sys
import types

from ._version import __version__

# public name -> the module (relative to this package) that defines it
_LAZY = {
    "enable_x64": "._jax",
    "enable_compile_cache": "._jax",
    "PbrdfError": ".errors",
    "ModelError": ".errors",
    "ConfigError": ".errors",
    "DataError": ".errors",
    "DataWarning": ".errors",
    "FitError": ".errors",
    "ExportRefused": ".errors",
    "FitResult": ".fit",
    "fit": ".fit",
    "emissivity": ".hemisphere",
    "hemispherical_reflectance": ".hemisphere",
    "DHR_FORMATS": ".io",
    "GONIOMETER_FORMATS": ".io",
    "load_dhr_spectrum": ".io",
    "load_goniometer": ".io",
    "refractive_index": ".io",
    "write_goniometer": ".io",
    "export_material": ".io.material_dirsig",
    "read_material": ".io.material_dirsig",
    "run": ".run",
    "audit_materials": ".audit",
    "PRESETS": ".models",
    "Model": ".models",
    "model": ".models",
    "mueller_brdf": ".models",
    "DISTRIBUTIONS": ".physics.facets",
    "SHADOWING": ".physics.shadowing",
}
# subpackages reachable as attributes: ``pf.scene`` (public) and those the former eager
# ``__init__`` bound as a side effect of its imports (``pf.io.material_dirsig`` kept working)
_SUBMODULES = {"scene", "errors", "hemisphere", "io", "models", "physics"}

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
    "audit_materials",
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
    "ExportRefused",
    "__version__",
]


def __getattr__(name):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))


class _Package(types.ModuleType):
    """This package's module type: ``fit`` and ``run`` name both a function and a submodule.

    Importing a submodule makes the import system bind it onto its package
    (``pbrdf_fit.fit = <module pbrdf_fit.fit>``); for these two names that binding is not kept, so
    ``pf.fit`` and ``pf.run`` stay the public functions whatever was imported first (the submodules
    stay in ``sys.modules``; ``from pbrdf_fit.fit.sample import ...`` is unaffected).
    """

    def __setattr__(self, name, value):
        if name in ("fit", "run") and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
