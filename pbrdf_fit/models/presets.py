"""Named presets: documented choices of facet distribution, shadowing, gain and bulk terms.

``pf.model(name, **options)`` builds a :class:`~pbrdf_fit.model.pbrdf.Model`. Options (all
presets accept the same, each has the preset's documented default):

``distribution``  facet distribution name (``gaussian``, ``beckmann``, ``ggx``, ``cauchy``)
``shadowing``     shadowing name (``none``, ``torrance_sparrow``, ``smith_separable``,
                  ``smith_correlated``, ``maxwell_beard``)
``bulk``          tuple of bulk terms (``lambertian``, ``volume``, ``polarized_bulk``,
                  ``subsurface_hg``)
``rho_s``         ``"fixed"`` (ρs = 1, physical) or ``"free"`` (adds parameter ``rho_s``)
``polarized``     full Mueller matrix (True) or scalar F00 only (False)
``bulk_variant``  ``"scatmech"`` or ``"baek"`` for ``polarized_bulk``
``specular``      include the first-surface term (default True; False for a pure bulk model)

Unknown presets or options raise :class:`~pbrdf_fit.errors.ModelError` listing the valid ones.
Parameter names: ``n``, ``k`` (complex index N = n + ik); the roughness named by the distribution
(``sigma`` for gaussian, ``alpha`` for beckmann/ggx, ``g`` for cauchy); ``tau``, ``omega`` (rad)
for Maxwell–Beard shadowing; ``rho_s`` or ``bias``; ``rho_L``, ``rho_V``, ``rho_B``;
``n_b``, ``omega_b``, ``g_hg`` (subsurface HG term).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from ..errors import ModelError
from ..registry import Registry
from .pbrdf import Model
from ..physics.facets import DISTRIBUTIONS
from ..physics.shadowing import SHADOWING
from .terms import BULK_TERMS, BULK_VARIANTS, PolarizedBulk, Specular

__all__ = ["Preset", "PRESETS", "model", "from_spec"]


@dataclass(frozen=True)
class Preset:
    """Defaults of a named model configuration and its documentation."""

    name: str
    doc: str
    distribution: str = "gaussian"
    shadowing: str = "none"
    bulk: tuple[str, ...] = ()
    rho_s: str = "fixed"
    polarized: bool = True
    bulk_variant: str = "scatmech"
    specular: bool = True
    # Beard–Maxwell form: gain called "bias", Fresnel normalised by R(0)
    beard_maxwell: bool = field(default=False)

    def build(self, **options) -> Model:
        allowed = ("distribution", "shadowing", "bulk", "rho_s", "polarized", "bulk_variant",
                   "specular")
        unknown = [k for k in options if k not in allowed]
        if unknown:
            raise ModelError(f"unknown option(s) {unknown} for preset {self.name!r}; valid options "
                             f"are {list(allowed)}")
        cfg = replace(self, **options)
        if isinstance(cfg.bulk, str):
            raise ModelError(f"option 'bulk' must be a tuple of term names, got the string "
                             f"{cfg.bulk!r}; write bulk=({cfg.bulk!r},)")
        if cfg.rho_s not in ("fixed", "free"):
            raise ModelError(f"option 'rho_s' = {cfg.rho_s!r}; allowed: 'fixed' (ρs = 1) or 'free'")
        for flag in ("polarized", "specular"):
            if not isinstance(getattr(cfg, flag), bool):
                raise ModelError(f"option {flag!r} = {getattr(cfg, flag)!r}; allowed: True or False")
        # checked even where the facet term is off (specular=False), so a typo never slips by
        DISTRIBUTIONS.get_checked(cfg.distribution)
        SHADOWING.get_checked(cfg.shadowing)
        BULK_VARIANTS.get_checked(cfg.bulk_variant)
        if not cfg.specular and not cfg.bulk:
            raise ModelError("specular=False needs at least one bulk term, e.g. bulk=('lambertian',)")
        if cfg.beard_maxwell:
            gain = "bias"
        else:
            gain = "rho_s" if cfg.rho_s == "free" else None
        terms = []
        if cfg.specular:
            terms.append(Specular(cfg.distribution, cfg.shadowing, gain, cfg.beard_maxwell,
                                  cfg.polarized))
        for b in cfg.bulk:
            cls = BULK_TERMS.get_checked(b)
            if cls is PolarizedBulk:
                terms.append(PolarizedBulk(cfg.bulk_variant))
            else:
                terms.append(cls())
        doc = (f"{self.doc}\nConfiguration: distribution={cfg.distribution}, shadowing="
               f"{cfg.shadowing}, gain={gain or 'fixed 1'}, bulk={list(cfg.bulk)}, "
               f"polarized={cfg.polarized}")
        return Model(self.name, tuple(terms), doc, spec={"preset": self.name, "options": dict(options)})


PRESETS: Registry[Preset] = Registry("preset")

PRESETS.register("priest_germer", Preset(
    "priest_germer",
    """Priest–Germer polarized microfacet model (Priest & Germer, Proc. SPIE 4100, 2000).
    F = D_gauss(θh; σ) M(β; N) / (4 cos θi cos θr), G = 1, ρs = 1.
    Parameters: n, k (N = n + ik), sigma (one-axis RMS facet slope).""",
))
PRESETS.register("priest_germer_shadowed", Preset(
    "priest_germer_shadowed",
    """Priest–Germer with V-groove shadowing and a Lambertian term, as used by Hyde et al.
    (Opt. Eng. 48, 2009): F = D_gauss(θh; σ) G_TS M(β; N) / (4 cos θi cos θr) + (ρL/π) diag(1,0,0,0).
    Parameters: n, k, sigma, rho_L.""",
    shadowing="torrance_sparrow", bulk=("lambertian",),
))
PRESETS.register("torrance_sparrow", Preset(
    "torrance_sparrow",
    """Torrance–Sparrow (J. Opt. Soc. Am. 57, 1967) in the Cook–Torrance (1981) form: Beckmann
    facet distribution, V-groove shadowing, polarized Fresnel, plus a Lambertian term.
    Parameters: n, k, alpha (Beckmann width = √2 σ), rho_L.""",
    distribution="beckmann", shadowing="torrance_sparrow", bulk=("lambertian",),
))
PRESETS.register("beckmann_smith", Preset(
    "beckmann_smith",
    """Beckmann facet distribution with height-correlated Smith shadowing (Walter et al. 2007,
    Heitz 2014), polarized Fresnel. Parameters: n, k, alpha.""",
    distribution="beckmann", shadowing="smith_correlated",
))
PRESETS.register("ggx_smith", Preset(
    "ggx_smith",
    """GGX / Trowbridge–Reitz facet distribution with height-correlated Smith shadowing (Walter
    et al. 2007, Heitz 2014), polarized Fresnel. Parameters: n, k, alpha.""",
    distribution="ggx", shadowing="smith_correlated",
))
_BM_DOC = """Modified Beard–Maxwell model as used by NEF / DIRSIG "Shell target" files:
    f = [R(β)/R(0)] ρ_fs(θh) cos²θh/(cos θi cos θr) · SO + ρD/π + 2ρV/(cos θi + cos θr).
    Choice made here for the (non-public) lobe ρ_fs: ρ_fs(θh) = BIAS · D_cauchy(θh; g)/(4 cos²θh),
    with D_cauchy the bivariate Cauchy facet distribution, so that the first-surface term is
    BIAS · [R(β)/R(0)] · D_cauchy · SO / (4 cos θi cos θr); BIAS = R(0) makes it the physical
    facet model (ρs = 1). SO is the Maxwell–Beard shadowing/obscuration with τ, Ω in radians.
    Parameter mapping to the NEF set: N→n, K→k, BIAS→bias, SIGMA→g, TAU→tau (deg→rad),
    OMEGA→omega (deg→rad), RHO_D→rho_L (the Lambertian albedo: F_L = ρD/π), RHO_V→rho_V.
    NEF's DHR field is a derived quantity (the hemispherical integral at the lab angle), not a
    model input: the exporter computes it."""
PRESETS.register("beard_maxwell", Preset(
    "beard_maxwell", _BM_DOC + "\n    Scalar form: only F00 is non-zero (R(β) = (Rs + Rp)/2).",
    distribution="cauchy", shadowing="maxwell_beard", bulk=("lambertian", "volume"),
    polarized=False, beard_maxwell=True,
))
PRESETS.register("beard_maxwell_polarized", Preset(
    "beard_maxwell_polarized",
    _BM_DOC + "\n    Polarized form: R(β) replaced by the Fresnel Mueller matrix M_R(β), rotated into the "
              "beam bases.",
    distribution="cauchy", shadowing="maxwell_beard", bulk=("lambertian", "volume"),
    polarized=True, beard_maxwell=True,
))


def model(name: str, **options) -> Model:
    """Build a model from a named preset (see :data:`PRESETS`) and options (module docstring).

    Examples
    --------
    >>> m = model("priest_germer", shadowing="torrance_sparrow", bulk=("lambertian",))
    >>> m.parameter_names
    ('n', 'k', 'sigma', 'rho_L')

    Lists among the option values (as YAML and JSON give them) are read as tuples.
    """
    options = {k: tuple(v) if isinstance(v, list) else v for k, v in options.items()}
    return PRESETS.get_checked(name).build(**options)


def from_spec(spec) -> Model:
    """The model described by ``spec = {"preset": ..., "options": {...}}`` (:attr:`Model.spec`)."""
    try:
        preset, options = spec["preset"], spec.get("options") or {}
    except (TypeError, KeyError) as e:
        raise ModelError(f"model spec {spec!r} needs a 'preset' and optional 'options'") from e
    if not isinstance(options, dict):
        raise ModelError(f"model spec options must be a mapping, got {type(options).__name__}")
    return model(preset, **options)
