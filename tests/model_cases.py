"""Model configurations covering every registered preset, distribution, shadowing and term."""

import pbrdf_fit as pf
from pbrdf_fit.physics.facets import DISTRIBUTIONS
from pbrdf_fit.physics.shadowing import SHADOWING

DEFAULTS = dict(n=1.5, k=0.0, sigma=0.2, alpha=0.25, g=0.15, tau=0.3, omega=0.7, rho_s=0.9,
                bias=0.04, rho_L=0.3, rho_V=0.05, rho_B=0.6,
                n_b=1.35, omega_b=0.9, g_hg=0.6)
METAL = dict(DEFAULTS, n=1.2, k=7.0)


def params_for(model, base=DEFAULTS, **over):
    p = dict(base, **over)
    return {k: p[k] for k in model.parameter_names}


def all_models():
    """(label, model) pairs: every preset, every distribution × shadowing pair, every term."""
    out = [(f"preset:{name}", pf.model(name)) for name in pf.PRESETS]
    for d, dist in DISTRIBUTIONS.items():
        for s, sh in SHADOWING.items():
            if sh.needs_smith and dist.smith_lambda is None:
                continue
            out.append((f"{d}+{s}", pf.model("priest_germer", distribution=d, shadowing=s)))
    out.append(("all_bulk", pf.model("priest_germer", rho_s="free",
                                     bulk=("lambertian", "volume", "polarized_bulk"))))
    out.append(("bulk_baek", pf.model("priest_germer", bulk=("polarized_bulk",),
                                      bulk_variant="baek")))
    out.append(("scalar_facet", pf.model("torrance_sparrow", polarized=False)))
    out.append(("subsurface_hg", pf.model("ggx_smith", bulk=("lambertian", "subsurface_hg"))))
    return out


ALL_MODELS = all_models()
IDS = [label for label, _ in ALL_MODELS]
