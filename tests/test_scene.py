"""Check scenes (pbrdf_fit.scene, DESIGN §8): physics of the renders, work done on demand, spec
validation, files.

Speed: every table uses TABLE_NODES ≤ 128 θ nodes and a fixed quadrature ORDER, so each model
compiles its integral once per batch bucket (16 or 128 wide) and direct comparisons at ≤ 128 angles reuse
that compilation.
"""

import json

import numpy as np
import pytest
import yaml

import pbrdf_fit as pf
from pbrdf_fit.hemisphere.emissivity import dolp
from pbrdf_fit.scene import (
    as_scene_material,
    figure3_panel,
    load_scene_spec,
    render,
    scene_spec_from_dict,
    to_srgb,
    virtual_dhr_curve,
    write_scene,
)
from pbrdf_fit.scene.render import ABOVE_ONE_TOL, DECISION, DISPLAY
from pbrdf_fit.scene.effects import EFFECTS, planck_radiance
from pbrdf_fit.scene.geometry import REGIONS, trace
from pbrdf_fit.scene.images import MARK_COLOURS
from pbrdf_fit.scene.png import decode_png
from pbrdf_fit.scene.spec import EFFECT_NAMES
from pbrdf_fit.spectral.interpolation import interpolate

SIZE = 64
ORDER = 32          # fixed quadrature order: both routes of a comparison share the same rule
TABLE_NODES = 121   # h = θ_top/120 ≈ 0.73°: cubic-spline error ~1e-8 on these materials
LAMBERTIAN = pf.model("priest_germer", specular=False, bulk=("lambertian",))
FACET = pf.model("beckmann_smith", shadowing="none")
FACET_SMITH = pf.model("beckmann_smith")
ALUMINIUM = dict(n=1.2, k=7.0, alpha=0.3)
GLOSSY_PAINT = pf.model("priest_germer", bulk=("lambertian",))          # DESIGN §7 example
GLOSSY_PARAMS = dict(n=1.5, k=0.0, sigma=0.05, rho_L=0.55)


def spec(**kw):
    d = {"name": "test", "wavelengths_um": [0.55], "size": SIZE}
    d.update(kw)
    return scene_spec_from_dict({k: v for k, v in d.items() if v is not None})


def rend(material, s, **kw):
    """render() with the test table, and ORDER for numerically integrated (model, params)."""
    kw.setdefault("table_nodes", TABLE_NODES)
    model = material[0] if isinstance(material, tuple) else getattr(material, "model", None)
    if model is not None and model is not LAMBERTIAN:
        kw.setdefault("order", ORDER)
    return render(material, s, **kw)


def image_plane(s):
    """Image-plane coordinates (x right, y up) of the pixel centres, as the camera frames them."""
    sin_c = np.sin(np.radians(s.view_zenith_deg))
    half = 1.05 * (1.0 + sin_c)
    u = (np.arange(s.size) + 0.5) / s.size * 2.0 - 1.0
    return np.meshgrid(u * half, -u * half), sin_c


@pytest.fixture(scope="module")
def shared_or_local_dhr():
    """The sample white paint's sphere DHR spectrum (8°, specular included)."""
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "data" / "white_paint" / "dhr.txt"
    return pf.load_dhr_spectrum(path, format="two-column", theta_i_deg=8.0,
                                specular_included=True)


@pytest.fixture(scope="module")
def facet_none():
    return rend((FACET, ALUMINIUM), spec())


@pytest.fixture(scope="module")
def glossy_emission():
    return rend((GLOSSY_PAINT, GLOSSY_PARAMS),
                spec(effects=["emission"], temperature_k=300.0, wavelengths_um=[10.0]))


# 1 ------------------------------------------------------------------------------------------
def test_lambertian_sphere_on_mirror_is_unpolarized_and_darker_where_it_sees_itself():
    """ρ = 0.7 Lambertian under a uniform sky: DHR ≡ 0.7, so the virtual DHR is 0.7 on every
    sphere pixel (direct and in the mirror) and S0 is 0.7 where the sphere cannot see its image
    (n_z ≥ 0); where it can, the image (radiance < 1) replaces part of the sky and S0 < 0.7
    (values: test_self_image_of_a_lambertian_sphere_matches_a_brute_force_solution). No
    polarization; the ground mirrors the sky (S0 = 1)."""
    im = rend((LAMBERTIAN, {"rho_L": 0.7}), spec())
    sphere = im.sphere_mask
    assert (im.region == REGIONS["sphere"]).sum() > 500
    assert (im.region == REGIONS["mirror_image"]).sum() > 300
    np.testing.assert_allclose(im.virtual_dhr[0][sphere], 0.7, rtol=0, atol=1e-9)
    g = trace(SIZE, 60.0, True)
    s0 = im.s0[0].ravel()[g.index]
    up = g.normal[:, 2] >= 0
    np.testing.assert_allclose(s0[up], 0.7, rtol=0, atol=1e-9)
    assert np.all(s0[~up] <= 0.7 + 1e-12) and s0[~up].min() < 0.5
    assert np.all(s0[g.normal[:, 2] < -0.5] < 0.7 - 1e-3)      # the image is well in sight
    np.testing.assert_allclose(im.s0[0][~sphere], 1.0, rtol=0, atol=1e-12)
    for s in (im.s1, im.s2, im.s3):
        assert np.all(s == 0.0)
    for a in (im.stokes, im.dolp, im.aop, im.virtual_dhr):
        assert a.dtype == np.float64 and np.all(np.isfinite(a))


def test_reflected_sky_is_polarized_tangentially_to_the_limb():
    """Reflection is s-polarized (perpendicular to the plane of n and v, which contains the image
    radius): the AoP is tangential around the sphere's image and around its mirror image. A wrong
    frame rotation or a missing S2 sign flip of the mirror breaks the pattern."""
    s = spec()
    im = rend((FACET_SMITH, dict(n=1.5, k=0.0, alpha=0.3)), s)
    (x, y), sin_c = image_plane(s)
    # where the sphere sees its own image (n_z < 0) that light arrives from the mirror side, not
    # symmetrically about the plane of n and v, and turns the AoP off the tangent (by up to ~8°)
    g = trace(s.size, s.view_zenith_deg, True)
    no_image = np.zeros(s.size * s.size, bool)
    no_image[g.index[g.normal[:, 2] >= 0]] = True
    no_image = no_image.reshape(s.size, s.size)
    for region, yc in (("sphere", sin_c), ("mirror_image", -sin_c)):
        sel = (im.region == REGIONS[region]) & (im.dolp[0] > 1e-3) & no_image
        assert sel.sum() > 100
        radial = np.arctan2(y - yc, x)
        dev = np.angle(np.exp(2j * (im.aop[0] - radial - np.pi / 2))) / 2
        assert np.max(np.abs(dev[sel])) < 1e-9


def test_aop_image_shows_the_tangential_pattern_with_its_scale(tmp_path):
    """aop.png: on the sphere the colour is the cyclic map at the (tangential) AoP of the
    one-wavelength render; unpolarized pixels and everything off the sphere are grey; the scale
    bar runs from −90° (left) to +90° (right), which share a colour (the map is cyclic)."""
    from pbrdf_fit.scene.images import AOP_COLOUR_MAP, SCALE_GAP, dolp_lut

    s = spec()
    im = rend((FACET_SMITH, dict(n=1.5, k=0.0, alpha=0.3)), s)
    png = decode_png(write_scene(im, tmp_path)["aop.png"].read_bytes())
    lut = dolp_lut(AOP_COLOUR_MAP)
    img, bar = png[:SIZE], png[SIZE + SCALE_GAP:]
    sel = im.sphere_mask & (im.dolp[0] > 1e-3)
    want = lut[np.round(np.clip((im.aop[0] + np.pi / 2) / np.pi, 0, 1) * 255).astype(int)]
    np.testing.assert_array_equal(img[sel], want[sel])
    assert np.all(img[~im.sphere_mask] == 128)
    np.testing.assert_array_equal(bar[0, 0], lut[0])
    assert np.abs(lut[0].astype(int) - lut[255].astype(int)).max() <= 8     # cyclic ends


# 2 ------------------------------------------------------------------------------------------
def test_unshadowed_facet_metal_shows_virtual_dhr_above_one_at_the_limb(facet_none):
    im = facet_none
    above = im.above_one[0]
    assert above.sum() > 10
    assert np.all(im.sphere_mask[above])
    assert im.theta_v_deg[above].min() > 60.0                       # near the limb only
    # the mask is judged against the table's own error, per pixel (the spline's is large only
    # at the diverging grazing end): every pixel above 1 + that error is marked, none at or
    # below 1, and those between are the undecided ones
    acc = im.accuracy
    naive = im.sphere_mask & (im.virtual_dhr[0] > 1 + ABOVE_ONE_TOL)
    sure = im.sphere_mask & (im.virtual_dhr[0] > 1 + ABOVE_ONE_TOL + acc["table_error"]
                             + acc["spline_error"])
    assert np.all(above <= naive) and np.all(sure <= above)
    assert naive.sum() - above.sum() <= acc["undecided_pixels"] < 0.1 * naive.sum()
    # the brightest pixel agrees with the direct integral at its view angle: DHR > 1 there
    i = np.unravel_index(np.argmax(np.where(im.sphere_mask, im.virtual_dhr[0], 0)), above.shape)
    direct = pf.hemispherical_reflectance(FACET, ALUMINIUM, np.radians([im.theta_v_deg[i]]), 0.55,
                                          order=ORDER)
    assert float(direct.value[0, 0]) > 1.05
    np.testing.assert_allclose(im.virtual_dhr[0][i], float(direct.value[0, 0]), rtol=1e-6)
    shadowed = rend((FACET_SMITH, ALUMINIUM), spec())
    assert shadowed.above_one.sum() < above.sum()
    assert shadowed.above_one.sum() == 0
    assert shadowed.virtual_dhr[0][shadowed.sphere_mask].max() < 1.0


# 3 ------------------------------------------------------------------------------------------
def test_emission_dolp_image_equals_direct_emissivity():
    """The image looks e(θv) up in the θ table; the direct route integrates at each pixel's θv
    with the same rule and order, so the difference is the cubic-spline error only
    (O(h⁴ f⁗), h ≈ 0.73°: ~1e-8 here; 1e-6 leaves room for steeper materials)."""
    params = dict(n=1.5, k=0.0, alpha=0.3)
    im = rend((FACET_SMITH, params), spec(effects=["emission"], temperature_k=300.0,
                                          wavelengths_um=[10.0]))
    m = im.sphere_mask
    theta = im.theta_v_deg[m]
    pick = np.unique(np.concatenate([np.random.default_rng(3).choice(theta.size, 120, False),
                                     [np.argmax(theta), np.argmin(theta)]]))
    e = pf.emissivity(FACET_SMITH, params, np.radians(theta[pick]), 10.0, order=ORDER)
    expected = dolp(np.asarray(e.value))
    np.testing.assert_allclose(im.emission_dolp[0][m][pick], expected, rtol=0, atol=1e-6)
    # emission only: the rendered image's DoLP is that of e (B cancels; rotations keep |S_lin|)
    np.testing.assert_allclose(im.dolp[0][m][pick], expected, rtol=0, atol=1e-6)
    np.testing.assert_allclose(im.s0[0][m][pick], planck_radiance(10.0, 300.0)
                               * np.asarray(e.value)[:, 0], rtol=1e-6)
    assert not im.dolp_above_one.any() and not im.emission_nonpositive.any()


def test_planck_radiance_matches_colour_science():
    import colour

    lam = np.array([0.5, 4.0, 10.0])
    h, c, k = 6.62607015e-34, 299792458.0, 1.380649e-23                # CODATA 2018 (exact)
    # colour's c1 is the exitance constant 2πhc² (it divides by π); its defaults are rounded
    ref = colour.colorimetry.planck_law(lam * 1e-6, 300.0, c1=2 * np.pi * h * c ** 2,
                                        c2=h * c / k) * 1e-6           # W m⁻² sr⁻¹ µm⁻¹
    np.testing.assert_allclose(planck_radiance(lam, 300.0), ref, rtol=1e-9)
    assert planck_radiance(0.3, 10.0) == 0.0                         # underflow, no overflow


def test_glossy_paint_of_design_7_shows_dolp_above_one(glossy_emission):
    """DESIGN §7: DoLP of e is 1.66 at 80° and e0 < 0 at 85° (r0 crosses 1 near 83°): the maps flag
    both, in that order towards the limb."""
    im = glossy_emission
    above, nonpos = im.dolp_above_one[0], im.emission_nonpositive[0]
    assert above.sum() > 10 and nonpos.sum() > 0
    assert im.theta_v_deg[above].min() > 70.0
    assert im.theta_v_deg[above].max() < im.theta_v_deg[nonpos].min()   # e0 < 0 further out
    assert im.theta_v_deg[nonpos].min() > 80.0
    assert not np.any(above & nonpos)
    e = pf.emissivity(GLOSSY_PAINT, GLOSSY_PARAMS, np.radians([80.0]), 10.0, order=ORDER)
    assert float(dolp(np.asarray(e.value))[0]) == pytest.approx(1.66, abs=0.01)


def test_default_render_is_at_display_accuracy_and_its_error_estimate_holds():
    """Default render(): the θ table to 1e-4 on 65 nodes (DISPLAY), recorded; against the table
    at the suitability tests' accuracy (DECISION) every pixel of the virtual DHR differs by less
    than the recorded error (quadrature + spline estimate). A material whose emission DoLP
    crosses 1 on the sphere (DESIGN §7's paint) has pixels within any error of the threshold:
    it is redone at DECISION accuracy, and its masks are those of the DECISION render."""
    s = spec(effects=["sky", "emission"], temperature_k=300.0, wavelengths_um=[10.0])
    shown = render((FACET_SMITH, ALUMINIUM), s)
    exact = render((FACET_SMITH, ALUMINIUM), s, **DECISION)
    acc = shown.accuracy
    assert (acc["rtol"], acc["table_nodes"]) == (DISPLAY["rtol"], DISPLAY["table_nodes"])
    assert not acc["refined"] and acc["undecided_pixels"] == 0
    assert exact.accuracy["rtol"] == DECISION["rtol"] and not exact.accuracy["refined"]
    m = shown.sphere_mask
    tol = ABOVE_ONE_TOL + acc["table_error"] + acc["spline_error"]
    dv = np.abs(shown.virtual_dhr[0][m] - exact.virtual_dhr[0][m])
    assert 0 < dv.max() <= tol + exact.accuracy["table_error"], (dv.max(), tol)
    assert tol < 1e-3                                  # far below an 8-bit grey level (0.004)
    np.testing.assert_array_equal(shown.dolp_above_one, exact.dolp_above_one)
    paint = render((GLOSSY_PAINT, GLOSSY_PARAMS), s)
    assert paint.accuracy["refined"] and paint.accuracy["undecided_at_display"] > 0
    assert paint.accuracy["rtol"] == DECISION["rtol"]
    again = render((GLOSSY_PAINT, GLOSSY_PARAMS), s, **DECISION)
    np.testing.assert_array_equal(paint.dolp_above_one, again.dolp_above_one)
    np.testing.assert_array_equal(paint.emission_nonpositive, again.emission_nonpositive)
    assert paint.dolp_above_one.sum() > 10


def test_a_verdict_within_the_display_error_is_refined():
    """A white Lambertian sphere (ρ = 1: virtual DHR exactly 1, e0 exactly 0) cannot be decided
    at any accuracy: the render is redone at DECISION accuracy, says so, and marks nothing above
    one; at ρ = 0.9 every pixel is decided at display accuracy."""
    s = spec(effects=["sky", "emission"], temperature_k=300.0, wavelengths_um=[10.0])
    white = render((LAMBERTIAN, {"rho_L": 1.0}), s)
    acc = white.accuracy
    assert acc["refined"] and acc["undecided_at_display"] == white.sphere_mask.sum()
    assert (acc["rtol"], acc["table_nodes"]) == (DECISION["rtol"], DECISION["table_nodes"])
    assert not white.above_one.any() and not white.dolp_above_one.any()
    grey = render((LAMBERTIAN, {"rho_L": 0.9}), s)
    assert not grey.accuracy["refined"] and grey.accuracy["undecided_pixels"] == 0
    assert grey.accuracy["rtol"] == DISPLAY["rtol"]


# 4 ------------------------------------------------------------------------------------------
def test_virtual_dhr_curve_agrees_with_direct_integral(facet_none):
    """Each route tests the other: pixels binned by θv (2° bins) against the integral at each
    bin's mean θv. Tolerance per bin: ½ max|DHR''| (w/2)² (bin averaging, second-order Taylor
    bound; DHR'' by finite differences of the direct curve around the bin, ×1.5) + 1e-7 (spline).
    """
    bin_deg = 2.0
    curve = virtual_dhr_curve(facet_none, bin_deg=bin_deg, max_theta_deg=80.0)
    assert curve.theta_deg.size >= 35 and curve.count.sum() > 1000
    direct = pf.hemispherical_reflectance(FACET, ALUMINIUM, np.radians(curve.theta_deg), 0.55,
                                          order=ORDER)
    fine_deg = np.linspace(0.0, 82.0, 83)
    r_fine = np.asarray(pf.hemispherical_reflectance(FACET, ALUMINIUM, np.radians(fine_deg), 0.55,
                                                     order=ORDER).value)[:, 0]
    d2 = np.abs(np.diff(r_fine, 2)) / np.radians(1.0) ** 2            # at fine_deg[1:-1]
    local = np.array([d2[np.abs(fine_deg[1:-1] - t) <= bin_deg + 1.0].max()
                      for t in curve.theta_deg])
    tol = 0.5 * 1.5 * local * np.radians(bin_deg / 2) ** 2 + 1e-7
    err = np.abs(curve.dhr - np.asarray(direct.value)[:, 0])
    assert np.all(err <= tol), np.max(err / tol)
    assert np.median(tol) < 2e-4                          # the check is sharp, not vacuous


# 5 ------------------------------------------------------------------------------------------
def test_effects_are_computed_on_demand_and_counted():
    s0 = rend((FACET_SMITH, ALUMINIUM), spec(polarization="s0"))
    self_image = s0.self_image["brdf_evaluations"]          # the mirror's self-image (sky only)
    assert self_image == _self_image_evaluations(s0.self_image)
    # the θ table continues past the largest view angle to the largest θh the self-image meets
    rows = s0.table_theta_deg.size
    assert rows > TABLE_NODES and s0.table_theta_deg[TABLE_NODES - 1] == s0.theta_v_deg.max()
    assert s0.counts == {"brdf_evaluations": self_image, "table_integrals": rows,
                         "mueller_products": 0, "stokes_rotations": 0}
    alone = rend((FACET_SMITH, ALUMINIUM), spec(polarization="s0", kind="sphere"))
    assert alone.self_image is None and alone.counts["brdf_evaluations"] == 0
    assert alone.counts["table_integrals"] == TABLE_NODES
    assert s0.s1 is None and s0.dolp is None and s0.stokes.shape == (1, 1, SIZE, SIZE)
    full = rend((FACET_SMITH, ALUMINIUM), spec())
    n_sphere = int(full.sphere_mask.sum())
    n_mirror = int((full.region == REGIONS["mirror_image"]).sum())
    assert full.counts == {"brdf_evaluations": self_image, "table_integrals": rows,
                           "mueller_products": n_mirror, "stokes_rotations": n_sphere}
    np.testing.assert_allclose(s0.s0, full.s0, rtol=0, atol=1e-15)   # S0 needs no polarization
    shared = as_scene_material((FACET_SMITH, ALUMINIUM), [0.55])      # one table, two renders
    first, again = rend(shared, spec()), rend(shared, spec(polarization="s0"))
    assert first.counts["table_integrals"] == rows
    assert again.counts["table_integrals"] == 0
    np.testing.assert_array_equal(first.stokes, full.stokes)
    np.testing.assert_array_equal(again.s0, s0.s0)
    emission = rend((FACET_SMITH, ALUMINIUM), spec(effects=["emission"], temperature_k=500.0,
                                                   polarization="s0"))
    assert emission.counts["brdf_evaluations"] == 0 and emission.self_image is None
    assert emission.counts["table_integrals"] == TABLE_NODES

    lam = (LAMBERTIAN, {"rho_L": 0.6})
    sun = dict(sun_zenith_deg=35.0, sun_azimuth_deg=40.0)
    sun_only = rend(lam, spec(effects=["sun"], polarization="s0", **sun))
    lit = int((sun_only.s0[0][sun_only.sphere_mask] > 0).sum())    # Lambertian: S0 = ρ/π cos θi
    assert 0 < lit < n_sphere
    assert sun_only.counts == {"brdf_evaluations": lit, "table_integrals": 0,
                               "mueller_products": 0, "stokes_rotations": 0}
    assert sun_only.virtual_dhr is None
    sky = rend(lam, spec(polarization="s0"))
    both = rend(lam, spec(effects=["sky", "sun"], polarization="s0", **sun))
    assert both.counts["brdf_evaluations"] - sky.counts["brdf_evaluations"] == lit
    np.testing.assert_allclose(both.s0, sky.s0 + sun_only.s0, rtol=0, atol=1e-14)
    assert sun_only.s0.max() <= 0.6 / np.pi + 1e-15


def _self_image_evaluations(rec):
    """BRDF evaluations the self-image correction should have made per wavelength × n_λ: the
    pixel rule at each sample that sees the image, the field rule at each field node below the
    equator, and the pixel and doubled rules at the accuracy-check samples."""
    from pbrdf_fit.scene import selfimage as si

    npix, nfield = (int(np.prod(r)) for r in (si.CONE_RULES["pixel"], si.CONE_RULES["field"]))
    _, n, _ = si._field_nodes(si.FIELD_GRID, 0.5 * np.pi)
    below = int(np.sum(n[:, 2] < 0))
    check = min(si.CHECK_PIXELS, rec["samples_with_image"])
    per = rec["samples_with_image"] * npix + below * nfield + check * 5 * npix
    return per * len(rec["iterations"])


def test_sun_glint_sits_at_the_specular_direction():
    """A near-mirror metal: the brightest direct pixel has its normal halfway between sun and
    camera (θi = θv = 20° for sun zenith 20° and view zenith 60° at the same azimuth). φ = π
    instead of 0 (the other azimuth convention) would put no glint there."""
    s = spec(effects=["sun"], sun_zenith_deg=20.0, sun_azimuth_deg=0.0)
    im = rend((FACET_SMITH, dict(n=1.2, k=7.0, alpha=0.05)), s)
    direct = np.where(im.region == REGIONS["sphere"], im.s0[0], 0.0)
    i = np.unravel_index(np.argmax(direct), direct.shape)
    assert abs(im.theta_v_deg[i] - 20.0) < 2.0
    (x, _), _ = image_plane(s)
    assert abs(x[i]) < 0.05                                     # in the plane of sun and camera


def test_interpolated_material_and_figure3_panel(shared_or_local_dhr):
    """Adapter path of an InterpolatedMaterial: a Lambertian pair interpolated with I, II and III.
    Under the sky its virtual DHR is angle independent: ρ(λ) interpolated linearly (I) or the lab
    DHR spectrum itself (II, III: the gain matches DHR_lab at θ_lab, and a Lambertian DHR is the
    same at every θ)."""
    refs, rho = [0.4, 0.7], {"rho_L": [0.5, 0.8]}
    mats = {a: interpolate(LAMBERTIAN, refs, rho, approach=a, dhr=shared_or_local_dhr)
            for a in ("I", "II", "III")}
    s = spec(band={"start_um": 0.4, "stop_um": 0.7, "step_um": 0.05}, wavelengths_um=None,
             effects=["sky", "sun"], sun_zenith_deg=30.0, sun_azimuth_deg=0.0, size=32)
    out = figure3_panel(mats, s)
    lam = s.wavelengths
    for a, p in out["panels"].items():
        im = p["images"]
        want = np.interp(lam, refs, rho["rho_L"]) if a == "I" else shared_or_local_dhr.at(lam)
        got = im.virtual_dhr[:, im.sphere_mask]
        np.testing.assert_allclose(got, np.broadcast_to(np.asarray(want)[:, None], got.shape),
                                   rtol=1e-9)
        assert p["srgb"].shape == (32, 32, 3) and 0.0 <= p["clipped_fraction"] <= 1.0
        assert np.all(p["s1"] == 0.0)                       # a Lambertian reflects unpolarized
        assert im.counts["brdf_evaluations"] > 0            # the sun: per-pixel evaluations
    assert not np.allclose(out["panels"]["I"]["srgb"], out["panels"]["II"]["srgb"])


def test_to_srgb_of_white_and_grey():
    lam = np.arange(0.38, 0.781, 0.01)
    white = np.ones((lam.size, 4, 5))
    rgb, clipped = to_srgb(white, lam)
    np.testing.assert_allclose(rgb, 1.0, atol=2e-3)        # D65-lit perfect white → sRGB white
    grey, _ = to_srgb(0.18 * white, lam)
    np.testing.assert_allclose(grey, np.broadcast_to(grey[..., :1], grey.shape), atol=2e-3)
    assert 0.4 < grey[0, 0, 0] < 0.5 and clipped == 0.0      # 18 % grey ≈ sRGB 0.46
    _, clipped = to_srgb(1.5 * white, lam)
    assert clipped == 1.0
    with pytest.raises(pf.ModelError, match="visible"):
        to_srgb(white, lam + 1.0)


# 6 ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("change, key, value", [
    ({"effects": ["sky", "glint"]}, "scene.effects", "'glint'"),
    ({"kind": "cube"}, "scene.kind", "'cube'"),
    ({"polarization": "full"}, "scene.polarization", "'full'"),
    ({"size": 8}, "scene.size", "8"),
    ({"size": 64.0}, "scene.size", "64.0"),
    ({"view_zenith_deg": 95}, "scene.view_zenith_deg", "95"),
    ({"wavelengths_um": [0.6, 0.5]}, "scene.wavelengths_um", "0.6"),
    ({"wavelengths_um": [0.5, -1]}, "scene.wavelengths_um[1]", "-1"),
    ({"temperature_k": 300}, "scene.temperature_k", "300"),
    ({"effects": ["emission"]}, "scene.temperature_k", "emission"),
    ({"effects": ["emission"], "temperature_k": "hot"}, "scene.temperature_k", "'hot'"),
    ({"colour": True}, "scene", "'colour'"),
    ({"wavelengths_um": None, "band": {"start_um": 0.4, "stop_um": 0.7, "step_um": 0.07}},
     "scene.band.step_um", "0.07"),
    ({"wavelengths_um": None, "band": {"start_um": 0.4, "stop_um": 0.7, "stpe_um": 0.1}},
     "scene.band", "'stpe_um'"),
    ({"effects": ["sun"], "sun_zenith_deg": 91, "sun_azimuth_deg": 0}, "scene.sun_zenith_deg",
     "91"),
])
def test_bad_spec_names_key_and_value(change, key, value):
    d = {"name": "bad", "wavelengths_um": [0.55]}
    d.update(change)
    d = {k: v for k, v in d.items() if v is not None}
    with pytest.raises(pf.ConfigError) as exc:
        scene_spec_from_dict(d)
    msg = str(exc.value)
    assert msg.startswith(key) and value in msg, msg
    assert "allowed" in msg or "required" in msg or "missing" in msg, msg


def test_spec_band_defaults_and_yaml_round_trip(tmp_path):
    s = scene_spec_from_dict({"name": "b", "band": {"start_um": 0.4, "stop_um": 0.7,
                                                     "step_um": 0.01}, "effects": ["sun", "sky"],
                              "sun_zenith_deg": 30, "sun_azimuth_deg": 10})
    assert len(s.wavelengths_um) == 31 and s.wavelengths_um[-1] == pytest.approx(0.7)
    assert s.effects == ("sky", "sun") and s.kind == "mirror_sphere" and s.size == 128
    assert s.view_zenith_deg == 60.0 and s.polarization == "stokes"
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(s.to_dict()), encoding="utf-8")
    assert load_scene_spec(path) == s
    path.write_text("name: x\nwavelengths_um: [0.5]\nsize: 3\n", encoding="utf-8")
    with pytest.raises(pf.ConfigError, match=r"scene\.yaml: scene\.size: 3"):
        load_scene_spec(path)
    assert set(EFFECTS) == set(EFFECT_NAMES)


def test_render_rejects_bad_material_and_out_of_range_wavelengths():
    with pytest.raises(pf.ModelError, match="InterpolatedMaterial or a"):
        render("paint", spec())
    with pytest.raises(pf.ModelError, match="shape"):
        render((LAMBERTIAN, {"rho_L": np.array([0.5, 0.6])}), spec())
    material = interpolate(LAMBERTIAN, [0.5, 0.6], {"rho_L": [0.5, 0.6]},
                                                     approach="I")
    with pytest.raises(pf.ModelError, match="outside the reference range"):
        render(material, spec(wavelengths_um=[0.7]))


# 7 ------------------------------------------------------------------------------------------
def test_write_scene_round_trip(facet_none, glossy_emission, tmp_path):
    paths = write_scene(facet_none, tmp_path / "vdhr")
    folder = tmp_path / "vdhr"
    assert sorted(p.name for p in folder.iterdir()) == sorted(paths)   # no temp files left
    assert {"virtual_dhr.png", "srgb.png", "stokes.npy", "above_one.npy", "scene.json"} <= set(paths)
    png = decode_png(paths["virtual_dhr.png"].read_bytes())
    above = facet_none.above_one[0]
    assert png.shape == (SIZE, SIZE, 3)
    assert np.all(png[above] == MARK_COLOURS["above_one"])
    ground = facet_none.region == REGIONS["ground"]
    assert np.all(png[ground] == 128)                                  # DHR 1 = mid-grey
    dark = facet_none.sphere_mask & ~above
    assert np.all(png[dark][:, 0] == np.round(facet_none.virtual_dhr[0][dark] / 2 * 255))
    np.testing.assert_array_equal(np.load(paths["stokes.npy"]), facet_none.stokes)
    np.testing.assert_array_equal(np.load(paths["above_one.npy"]), facet_none.above_one)
    meta = json.loads(paths["scene.json"].read_text())
    assert meta["counts"] == facet_none.counts and meta["summary"]["above_one_pixels"] == above.sum()
    try:
        from PIL import Image
    except ImportError:       # optional cross-check; our own decoder verified the CRCs above
        Image = None
    if Image is not None:
        with Image.open(paths["virtual_dhr.png"]) as pil:
            np.testing.assert_array_equal(np.asarray(pil), png)
    epaths = write_scene(glossy_emission, tmp_path / "emission")
    full = decode_png(epaths["emission_dolp.png"].read_bytes())
    from pbrdf_fit.scene.images import SCALE_GAP, SCALE_ROWS, dolp_lut

    assert full.shape == (SIZE + SCALE_GAP + SCALE_ROWS, SIZE, 3)
    ep, bar = full[:SIZE], full[SIZE + SCALE_GAP:]
    assert np.all(full[SIZE:SIZE + SCALE_GAP] == 255)                  # the gap, then the bar:
    np.testing.assert_array_equal(bar[0, 0], dolp_lut()[0])            # DoLP 0 at the left,
    np.testing.assert_array_equal(bar[-1, -1], dolp_lut()[255])        # DoLP 1 at the right
    assert np.all(ep[glossy_emission.dolp_above_one[0]] == MARK_COLOURS["dolp_above_one"])
    assert np.all(ep[glossy_emission.emission_nonpositive[0]]
                  == MARK_COLOURS["emission_nonpositive"])
    # DoLP through the viridis map on [0, 1]: a low DoLP is a visible colour, not near-black
    lut = dolp_lut()
    plain = glossy_emission.sphere_mask & ~glossy_emission.dolp_above_one[0] \
        & ~glossy_emission.emission_nonpositive[0]
    d = glossy_emission.emission_dolp.max(axis=0)[plain]
    np.testing.assert_array_equal(ep[plain], lut[np.round(np.clip(d, 0, 1) * 255).astype(int)])
    assert lut[round(0.28 * 255)].astype(int).sum() > 200 and lut[0].astype(int).sum() < 200
    assert json.loads(epaths["scene.json"].read_text())["summary"]["dolp_colour_map"] == "viridis on [0, 1]"
    assert "srgb.png" not in epaths                                    # 10 µm has no colour
    assert not any(p.name.startswith(".") for p in (tmp_path / "emission").iterdir())


# 8 ------------------------------------------------------------------------ the mirror self-image
_CENTRE = np.array([0.0, 0.0, 1.0])


def _hit_real_sphere(o, d):
    """Nearest t > 0 of o + t d on the real sphere (inf for a miss): written here, not imported."""
    oc = o - _CENTRE
    b = np.sum(oc * d, -1)
    disc = b * b - (np.sum(oc * oc, -1) - 1.0)
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc > 0) & (t > 1e-9), t, np.inf)


def _trace_via_mirror(x, d):
    """Follow rays from x along d (unit, (N, 3)) as they are: into the real sphere (blocked), down
    to the mirror z = 0, reflected, and on to the real sphere. Returns (blocked, seen, y, leave):
    ``seen`` the rays that end on the sphere after the bounce, y the point reached and ``leave``
    the direction in which its light leaves towards the mirror."""
    blocked = np.isfinite(_hit_real_sphere(np.broadcast_to(x, d.shape), d))
    down = (d[:, 2] < 0) & ~blocked
    tg = np.where(down, -x[2] / np.where(down, d[:, 2], -1.0), 0.0)
    g = x + tg[:, None] * d
    r = d * np.array([1.0, 1.0, -1.0])
    t2 = np.where(down, _hit_real_sphere(g, r), np.inf)
    seen = np.isfinite(t2)
    y = g[seen] + t2[seen, None] * r[seen]
    return blocked, seen, y, -r[seen]


#: the pixel rule's error on cos θi-weighted integrals over the cone (measured against 48 × 96
#: nodes: ≤ 1.3e-4 over γ = 2°…85°; the bare solid angle, whose integrand does not vanish at the
#: horizon cut, converges more slowly, ~1e-2, and is compared with its doubled-rule difference)
CONE_RULE_TOL = 3e-4


def test_self_image_cone_matches_ray_traced_mirror_paths():
    """The cone rule (unfolded onto the image sphere) against rays traced through the mirror:
    from points of the lower half (γ from the contact point 5°…85°, and one above the equator)
    10⁶ uniform hemisphere directions each; the fraction that reaches the sphere after the bounce
    gives its solid angle Ω, its cos θi-weighted mean the projected solid angle, and the mean of
    cos θh and of the seen point's n_z over them test the hit geometry. Tolerance 4σ (sample
    standard errors, < 4e-3) plus the rule's own error (its difference to the doubled rule,
    below CONE_RULE_TOL for the cos θi-weighted integrals); no ray of the hemisphere is blocked
    by the sphere itself."""
    from pbrdf_fit.scene import selfimage as si

    rng = np.random.default_rng(11)
    n_mc = 1_000_000
    for gamma_deg in (5.0, 30.0, 60.0, 85.0, 100.0):
        gm = np.radians(gamma_deg)
        n = np.array([np.sin(gm) * np.cos(0.3), np.sin(gm) * np.sin(0.3), -np.cos(gm)])
        x = _CENTRE + n
        cone = si.image_cone(x[None], n[None], si.CONE_RULES["pixel"])
        fine = si.image_cone(x[None], n[None], tuple(2 * r for r in si.CONE_RULES["pixel"]))
        if gamma_deg > 90.0:
            assert cone.sel.size == 0                 # above the equator: no image in sight
        d = rng.normal(size=(n_mc, 3))
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        d *= np.sign(d @ n)[:, None]                  # uniform on the hemisphere around n
        blocked, seen, y, leave = _trace_via_mirror(x, d)
        assert not blocked.any()
        cos_i = d[seen] @ n
        frac = seen.mean()
        if gamma_deg > 90.0:
            assert frac == 0.0
            continue
        two_pi = 2.0 * np.pi
        n_y = y - _CENTRE
        cos_h = np.sum(n_y * leave, -1)
        pairs = ((np.ones(seen.sum()), cone.weight[0], fine.weight[0]),
                 (cos_i, (cone.weight * cone.cos_i)[0], (fine.weight * fine.cos_i)[0]),
                 (cos_i * cos_h, (cone.weight * cone.cos_i * np.cos(cone.theta_h))[0],
                  (fine.weight * fine.cos_i * np.cos(fine.theta_h))[0]),
                 (cos_i * n_y[:, 2], (cone.weight * cone.cos_i * cone.hit_normal[..., 2])[0],
                  (fine.weight * fine.cos_i * fine.hit_normal[..., 2])[0]))
        assert 0.0 < frac < 1.0
        for j, (f, w, w_fine) in enumerate(pairs):
            full = np.zeros(n_mc)
            full[seen] = f
            mc, se = two_pi * full.mean(), two_pi * full.std() / np.sqrt(n_mc)
            rule_err = abs(w.sum() - w_fine.sum())
            if j:      # the cos θi-weighted integrands, which the correction integrates
                assert rule_err < CONE_RULE_TOL, (gamma_deg, j, rule_err)
            assert se < 4e-3                                      # a few 1e-3: sharp
            assert abs(w.sum() - mc) < 4 * se + rule_err, (gamma_deg, w.sum(), mc, se)


def _lambertian_brute_force(rho, gammas, n_theta=200, n_phi=400):
    """S0 of a Lambertian sphere (albedo ρ) on the mirror as a function of γ (polar angle from the
    contact point), solved independently of pbrdf_fit.scene: L(γ) = ρ [1 − P(γ) + ⟨L(γ_y)⟩], P
    and ⟨·⟩ over a cosine-weighted midpoint grid of n_theta × n_phi directions traced through the
    mirror (:func:`_trace_via_mirror`), L linear in γ between the nodes, iterated to 1e-10."""
    mu = (np.arange(n_theta) + 0.5) / n_theta
    ph = (np.arange(n_phi) + 0.5) / n_phi * 2 * np.pi
    ct, pp = np.meshgrid(np.sqrt(mu), ph, indexing="ij")              # cos θ = sqrt(ξ)
    st = np.sqrt(1 - ct ** 2)
    local = np.stack([st * np.cos(pp), st * np.sin(pp), ct], -1).reshape(-1, 3)
    hits = []
    for gm in gammas:
        n = np.array([np.sin(gm), 0.0, -np.cos(gm)])
        e1 = np.cross(n, [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        d = local[:, :1] * e1 + local[:, 1:2] * e2 + local[:, 2:] * n
        _, _, y, _ = _trace_via_mirror(_CENTRE + n, d)
        hits.append(np.arccos(np.clip(_CENTRE[2] - y[:, 2], -1.0, 1.0)))
    L = np.full(gammas.size, rho)
    for _ in range(2000):
        new = np.array([rho * (1.0 - h.size / local.shape[0]
                               + np.sum(np.interp(h, gammas, L, right=rho)) / local.shape[0])
                        for h in hits])
        change, L = np.max(np.abs(new - L)), new
        if change < 1e-10:
            return L
    raise AssertionError("the brute-force iteration did not converge")


#: the brute force's own error: γ interpolation on 160 nodes (h ≲ 1.2°; h²/8 |L''| ≲ 3e-5 with
#: |L''| ≲ 1.3e-3 /deg² measured) and the midpoint grid's (~ (1/283)^1.5 ≈ 2e-5)
BRUTE_FORCE_TOL = 1e-4


def test_self_image_of_a_lambertian_sphere_matches_a_brute_force_solution():
    """ρ = 0.7: every sphere pixel (S0 render) against :func:`_lambertian_brute_force` within the
    render's own recorded accuracy (field-table estimate + cone rule) + BRUTE_FORCE_TOL. The
    correction is large (down to ≈ 0.38 near the contact point), converged to ITERATION_TOL,
    and its recorded accuracy is sharp (< 1e-3). The Stokes render gives the same S0 and no
    polarization (a Lambertian's F_j0 = 0 for j > 0)."""
    from pbrdf_fit.scene import selfimage as si

    size = 48
    im = rend((LAMBERTIAN, {"rho_L": 0.7}), spec(polarization="s0", size=size))
    rec = im.self_image
    assert rec["included"] and rec["converged"] and rec["remaining_change"][0] <= si.ITERATION_TOL
    g = trace(size, 60.0, True)
    gp = np.arccos(np.clip(-g.normal[:, 2], -1.0, 1.0))
    gammas = 0.5 * np.pi * np.linspace(0.01, 1.0, 160) ** 2
    brute = _lambertian_brute_force(0.7, gammas)
    want = np.where(gp <= 0.5 * np.pi, np.interp(gp, gammas, brute), 0.7)
    got = im.s0[0].ravel()[g.index]
    tol = rec["field_error_estimate"] + rec["cone_quadrature_error"] + BRUTE_FORCE_TOL
    assert rec["field_error_estimate"] < 1e-3
    assert np.max(np.abs(got - want)) <= tol, (np.max(np.abs(got - want)), tol)
    assert 0.7 - want.min() > 0.25 and rec["max_abs"] > 0.25       # far beyond the tolerance
    stokes = rend((LAMBERTIAN, {"rho_L": 0.7}), spec(size=size))
    np.testing.assert_allclose(stokes.s0, im.s0, rtol=0, atol=1e-14)
    assert np.all(stokes.stokes[:, 1:] == 0.0)


def test_scene_json_records_the_self_image(tmp_path):
    """scene.json says whether the self-image is in the render and how accurate it is."""
    im = rend((LAMBERTIAN, {"rho_L": 0.5}), spec(polarization="s0", size=32))
    rec = json.loads(write_scene(im, tmp_path / "a")["scene.json"].read_text())["summary"]["self_image"]
    assert rec["included"] is True and rec["converged"] is True
    assert rec["iterations"] == im.self_image["iterations"] and rec["iterations"][0] > 1
    assert "unpolarized" not in rec["polarization"] and "left out" in rec["polarization"]
    for key in ("cone_quadrature_error", "field_error_estimate", "remaining_change"):
        assert key in rec
    alone = rend((LAMBERTIAN, {"rho_L": 0.5}), spec(polarization="s0", size=32, kind="sphere"))
    rec = json.loads(write_scene(alone, tmp_path / "b")["scene.json"].read_text())["summary"]
    assert rec["self_image"] == {"included": False, "reason": "kind 'sphere' has no mirror"}
