"""Spectral S0 images → sRGB, and the paper's Figure 3 panel (S0 colour and S1 per approach).

Colour is integrated with the CIE 1931 2° colour-matching functions and an illuminant resampled
(linearly) onto the scene's wavelengths as an (n_λ, 3) matrix — one matrix product for the whole
image instead of a ``colour.sd_to_XYZ`` call per pixel:

    XYZ = Σ_λ S0(λ) x̄ȳz̄(λ) I(λ) Δλ / Σ_λ ȳ(λ) I(λ) Δλ,

Δλ the trapezoid weights of the scene grid. S0 is relative to the sky's radiance 1 at every λ, so
this is the colour of the scene lit by the illuminant (a perfect white Lambertian sphere gives
Y = 1, the illuminant's white). ``colour.XYZ_to_sRGB`` (adapting from the illuminant's white to
D65) gives linear sRGB, which is clipped to [0, 1] — the fraction of clipped pixels is reported —
and then encoded. Wavelengths outside [360, 780] nm (the CMF ∩ illuminant tables) contribute
nothing; a scene with none inside raises.
"""

from __future__ import annotations

import numpy as np

from ..errors import ModelError

__all__ = ["cmf_matrix", "to_srgb", "figure3_panel", "CLIP_TOL"]

_OBSERVER = "CIE 1931 2 Degree Standard Observer"
#: linear sRGB within this of [0, 1] is not counted as clipped (a perfect white comes out at
#: 1 + 3e-5 from the tabulated CMFs and illuminant)
CLIP_TOL = 1e-3
_DOMAIN_NM = (360.0, 780.0)


def _weights(lam):
    if lam.size == 1:
        return np.ones(1)
    w = np.empty_like(lam)
    w[1:-1] = 0.5 * (lam[2:] - lam[:-2])
    w[0], w[-1] = 0.5 * (lam[1] - lam[0]), 0.5 * (lam[-1] - lam[-2])
    return w


def cmf_matrix(wavelengths_um, illuminant: str = "D65"):
    """(n_λ, 3) weights M such that XYZ = S0 @ M, normalised so S0 ≡ 1 gives Y = 1; and the
    illuminant's white point xy."""
    import colour

    if illuminant not in colour.SDS_ILLUMINANTS:
        raise ModelError(f"illuminant = {illuminant!r}; allowed {sorted(colour.SDS_ILLUMINANTS)}")
    lam = np.asarray(wavelengths_um, dtype=np.float64) * 1000.0
    inside = (lam >= _DOMAIN_NM[0]) & (lam <= _DOMAIN_NM[1])
    if not inside.any():
        raise ModelError(f"no scene wavelength lies in [{_DOMAIN_NM[0]:g}, {_DOMAIN_NM[1]:g}] nm; "
                         "colour needs visible wavelengths")
    cmfs = colour.MSDS_CMFS[_OBSERVER]
    ill = colour.SDS_ILLUMINANTS[illuminant]
    cmf = np.stack([np.interp(lam, cmfs.wavelengths, cmfs.values[:, j]) for j in range(3)], -1)
    i = np.interp(lam, ill.wavelengths, ill.values)
    m = cmf * (i * _weights(lam) * inside)[:, None]
    m /= m[:, 1].sum()
    white = m.sum(axis=0)
    return m, white[:2] / white.sum()


def to_srgb(images, wavelengths_um=None, illuminant: str = "D65", wavelength_axis: int = 0):
    """Display sRGB ``(H, W, 3)`` in [0, 1] and the fraction of pixels clipped.

    Parameters
    ----------
    images : SceneImages or array (n_λ, H, W)
        A render (its S0 is used) or spectral S0 images with ``wavelengths_um``.
    illuminant : str
        A name in ``colour.SDS_ILLUMINANTS``.

    Returns
    -------
    rgb : (H, W, 3) float64
    clipped_fraction : float
        Pixels with any linear channel outside [0, 1] (by more than :data:`CLIP_TOL`) before
        clipping.
    """
    import colour

    if hasattr(images, "stokes"):
        s0, lam = images.s0, images.wavelengths_um
    else:
        if wavelengths_um is None:
            raise ModelError("to_srgb needs wavelengths_um with a plain S0 array")
        s0, lam = np.moveaxis(np.asarray(images, dtype=np.float64), wavelength_axis, 0), \
            np.asarray(wavelengths_um, dtype=np.float64)
    if s0.shape[0] != np.size(lam):
        raise ModelError(f"S0 has {s0.shape[0]} wavelengths but {np.size(lam)} were given")
    m, white = cmf_matrix(lam, illuminant)
    xyz = np.tensordot(s0, m, axes=(0, 0))                       # (H, W, 3)
    linear = colour.XYZ_to_sRGB(xyz, illuminant=white, apply_cctf_encoding=False)
    clipped = np.any((linear < -CLIP_TOL) | (linear > 1.0 + CLIP_TOL), axis=-1)
    rgb = colour.models.eotf_inverse_sRGB(np.clip(linear, 0.0, 1.0))
    return np.clip(np.asarray(rgb, dtype=np.float64), 0.0, 1.0), float(clipped.mean())


def figure3_panel(materials_by_approach, spec, illuminant: str = "D65", **render_kw):
    """Render the same sphere with each spectral-interpolation approach (paper Figure 3).

    Parameters
    ----------
    materials_by_approach : mapping
        Approach label ("I", "II", "III", …) → material (as for :func:`~.render.render`).
    spec : SceneSpec
        A ``stokes`` scene with visible wavelengths (S1 needs Stokes; colour needs λ in 360–780 nm).
    **render_kw
        Passed to :func:`~.render.render` (``table_nodes``, ``rtol``, ``order``).

    Returns
    -------
    dict
        ``panels``: label → {``images``, ``srgb``, ``clipped_fraction``, ``s1``: band-mean S1
        (H, W)}; ``s1_limit``: the largest |S1| over all panels (a shared symmetric scale).
    """
    from .render import render

    if not spec.stokes:
        raise ModelError(f"scene {spec.name!r} has polarization 's0'; the Figure 3 panel shows S1 "
                         "and needs polarization 'stokes'")
    if not materials_by_approach:
        raise ModelError("materials_by_approach is empty; give e.g. {'I': m1, 'II': m2, 'III': m3}")
    panels = {}
    for label, mat in materials_by_approach.items():
        img = render(mat, spec, **render_kw)
        rgb, frac = to_srgb(img, illuminant=illuminant)
        panels[label] = {"images": img, "srgb": rgb, "clipped_fraction": frac,
                         "s1": img.s1.mean(axis=0)}
    limit = max(float(np.max(np.abs(p["s1"]))) for p in panels.values())
    return {"panels": panels, "s1_limit": limit}
