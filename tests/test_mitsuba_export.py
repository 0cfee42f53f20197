"""Mitsuba 3 export (issue #22): the frame conversion, the tensor file, refusal and atomic writes,
and — where the ``mitsuba`` package imports — Mitsuba's own ``measured_polarized`` evaluation of
the written file against ``pf.mueller_brdf`` at random direction pairs, and Mitsuba's own
``conductor`` as the oracle for the Stokes frames and the circular sign."""

import json
import os

import numpy as np
import pytest

import pbrdf_fit as pf
from pbrdf_fit.checks import suitability as suit
from pbrdf_fit.errors import ExportRefused
from pbrdf_fit.io import material_mitsuba as mm
from pbrdf_fit.spectral import interpolate

# a glossy dielectric paint with V-groove shadowing: polarizing specular lobe + Lambertian
MODEL = pf.model("priest_germer_shadowed")
REF = np.array([0.45, 0.65])
PARAMS = {"n": np.array([1.5, 1.45]), "k": np.array([0.0, 0.0]), "sigma": np.array([0.2, 0.25]),
          "rho_L": np.array([0.3, 0.4])}
GRID = mm.MitsubaGrid(73, 46, 91)          # the default grid: its measured error is what we test
SMALL = mm.MitsubaGrid(13, 9, 11)


def _material():
    return interpolate(MODEL, REF, PARAMS, "I")


def _report(passed=True):
    return suit.SuitabilityReport([suit.CheckResult("T2 interpolated DHR", passed,
                                                    0.93 if passed else 1.07, 85.0, 0.45, 1e-6,
                                                    "r0 + |r| <= 1")])


# ---------------------------------------------------------------------------- conversion
def test_rusinkiewicz_round_trip(rng):
    pd = rng.uniform(-np.pi, np.pi, 500)
    th = rng.uniform(1e-3, np.pi / 2 - 1e-3, 500)
    td = rng.uniform(1e-3, np.pi / 2 - 1e-3, 500)
    i, o, u = mm.rusinkiewicz_directions(pd, th, td)
    np.testing.assert_allclose(np.linalg.norm(i, axis=-1), 1.0, atol=1e-14)
    np.testing.assert_allclose(u, (i - o) / np.linalg.norm(i - o, axis=-1, keepdims=True), atol=1e-12)
    back = mm.rusinkiewicz(i, o)
    np.testing.assert_allclose(back[0], pd, atol=1e-9)
    np.testing.assert_allclose(back[1], th, atol=1e-9)
    np.testing.assert_allclose(back[2], td, atol=1e-9)


def test_scatmech_angles_follow_design_section_3(rng):
    ti, tr = rng.uniform(0.05, 1.5, 200), rng.uniform(0.05, 1.5, 200)
    phi, rot = rng.uniform(-np.pi, np.pi, 200), rng.uniform(-np.pi, np.pi, 200)
    k_i = np.stack([np.sin(ti), 0 * ti, -np.cos(ti)], -1)            # DESIGN §3
    k_r = np.stack([np.sin(tr) * np.cos(phi), np.sin(tr) * np.sin(phi), np.cos(tr)], -1)
    c, s = np.cos(rot)[:, None], np.sin(rot)[:, None]              # any rotation about z

    def turn(v):
        return np.stack([c[:, 0] * v[:, 0] - s[:, 0] * v[:, 1], s[:, 0] * v[:, 0] + c[:, 0] * v[:, 1],
                         v[:, 2]], -1)
    i, o = turn(-k_i), turn(k_r)
    a, b, p, s_i, s_r = mm.scatmech_angles(i, o)
    np.testing.assert_allclose(a, ti, atol=1e-12)
    np.testing.assert_allclose(b, tr, atol=1e-12)
    np.testing.assert_allclose(np.cos(p - phi), 1.0, atol=1e-12)
    z = np.array([0.0, 0.0, 1.0])
    for s_, k in ((s_i, -i), (s_r, o)):                          # s = unit(z × k)
        want = np.cross(z, k)
        np.testing.assert_allclose(s_, want / np.linalg.norm(want, axis=-1, keepdims=True), atol=1e-12)


def test_table_frames_are_s_p_in_the_plane_of_incidence(rng):
    """In the specular plane (φ = 0 and φ = π) Mitsuba's table frames are SCATMECH's (s, p)
    bases (up to the sign of the axis, which a Stokes rotation by π ignores), so the
    conversion is the identity there and only D flips the circular sign."""
    ti, tr = rng.uniform(0.05, 1.5, 100), rng.uniform(0.05, 1.5, 100)
    phi = np.where(rng.uniform(size=100) < 0.5, 0.0, np.pi)
    i = np.stack([-np.sin(ti), 0 * ti, np.cos(ti)], -1)
    o = np.stack([np.sin(tr) * np.cos(phi), np.sin(tr) * np.sin(phi), np.cos(tr)], -1)
    xo, xi = mm.table_frames(i, o)
    F = rng.normal(size=(100, 4, 4))
    np.testing.assert_allclose(mm.to_mitsuba_frames(F, i, o, xo, xi, circular=False), F, atol=1e-12)
    np.testing.assert_allclose(mm.to_mitsuba_frames(F, i, o, xo, xi), mm.D_CIRCULAR @ F @ mm.D_CIRCULAR,
                               atol=1e-12)


def test_frame_conversion_round_trips_and_keeps_invariants(rng):
    i, o = mm.random_pairs(300, rng)
    xo, xi = mm.table_frames(i, o)
    F = np.asarray(pf.mueller_brdf(MODEL, {k: v[0] for k, v in PARAMS.items()},
                                   *mm.scatmech_angles(i, o)[:3], wavelength=0.45))
    T = mm.to_mitsuba_frames(F, i, o, xo, xi)
    np.testing.assert_allclose(mm.from_mitsuba_frames(T, i, o, xo, xi), F, rtol=1e-12, atol=1e-14)
    # a rotation of either Stokes basis keeps F00, the DoLP of the output for unpolarized input
    # and the diattenuation
    for f in (lambda M: M[:, 0, 0], _dolp_unpolarized, _diattenuation):
        np.testing.assert_allclose(f(T), f(F), rtol=1e-10, atol=1e-14)


def _dolp_unpolarized(M):
    return np.hypot(M[..., 1, 0], M[..., 2, 0]) / M[..., 0, 0]


def _diattenuation(M):
    return np.sqrt(np.sum(M[..., 0, 1:] ** 2, -1)) / M[..., 0, 0]


# ---------------------------------------------------------------------------- file
def test_wavelength_nodes():
    np.testing.assert_array_equal(mm.wavelength_nodes([0.45, 0.65]), [450, 500, 550, 600, 650])
    np.testing.assert_array_equal(mm.wavelength_nodes([0.45, 0.6328, 1.06]), [450, 633, 846, 953, 1060])
    nodes = mm.wavelength_nodes([0.4505, 0.5, 0.55, 0.6, 0.65, 0.7, 0.7495])
    assert nodes.dtype == np.uint16 and nodes.size == 5 and nodes[0] == 451 and nodes[-1] == 749
    with pytest.raises(pf.DataError, match="too narrow"):
        mm.wavelength_nodes([0.5, 0.502])


def test_adapted_wavelength_nodes_follow_the_kinks_of_approach_i():
    """Approach I is piecewise linear in λ with kinks at the references: the greedy choice puts
    nodes there, and the λ error of the table vanishes at those geometries."""
    model = pf.model("priest_germer", specular=False, bulk=("lambertian",))
    mat = interpolate(model, np.array([0.45, 0.5, 0.6, 1.0]),
                      {"rho_L": np.array([0.2, 0.7, 0.1, 0.5])}, "I")
    nodes = mm.adapted_wavelength_nodes(mat)
    assert {450, 500, 600, 1000} <= set(nodes.tolist()) and nodes.size == 5
    err = mm.tabulation_error(mat, mm.tabulate(mat, SMALL), n=500)
    assert err["max_relative_f00"] < 1e-6 and err["max_abs_normalized"] == 0.0, err


def test_tensor_file_round_trip_and_layout(tmp_path):
    fields = mm.tabulate(_material(), SMALL)
    assert fields["M"].shape == (13, 9, 11, 5, 4, 4) and fields["M"].dtype == np.float32
    assert fields["phi_d"].shape == (1, 13) and fields["wvls"].dtype == np.uint16
    assert np.all(np.isfinite(fields["M"]))          # no NaN nodes (below-horizon nodes clamped)
    path = mm.write_tensor_file(tmp_path / "x.pbsdf", fields)
    raw = path.read_bytes()
    assert raw[:12] == b"tensor_file\0" and raw[12:14] == b"\x01\x00"
    back = mm.read_tensor_file(path)
    assert set(back) == set(fields)
    for k, v in fields.items():
        np.testing.assert_array_equal(back[k], v)


def test_failing_material_is_refused_unless_forced(tmp_path):
    mat = _material()
    with pytest.raises(ExportRefused, match=r"fails its suitability tests \(T2 interpolated DHR: worst 1.07"):
        mm.export_mitsuba(tmp_path, "bad", mat, _report(False), grid=SMALL, n_check=200)
    assert not list(tmp_path.iterdir())
    paths = mm.export_mitsuba(tmp_path, "bad", mat, _report(False), grid=SMALL, n_check=200, force=True)
    side = json.loads(paths[".pbsdf.json"].read_text())
    assert side["forced"] and side["failures"] == ["T2 interpolated DHR"]
    wl = side["wavelengths_nm"]
    assert len(wl) == 5 and wl[0] == 450 and wl[-1] == 650 and np.all(np.diff(wl) > 0)
    err = side["tabulation_error"]
    assert err["n_points"] == 200 and err["max_relative_f00"] > 0 and err["max_abs_normalized"] > 0


def test_interrupted_export_leaves_no_partial_file(tmp_path, monkeypatch):
    real = os.replace

    def dying_replace(src, dst):
        if str(dst).endswith(".pbsdf"):
            raise KeyboardInterrupt
        return real(src, dst)

    monkeypatch.setattr(os, "replace", dying_replace)
    with pytest.raises(KeyboardInterrupt):
        mm.export_mitsuba(tmp_path, "paint", _material(), _report(), grid=SMALL, n_check=100)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paint.pbsdf.json"]


def test_export_format_names_are_validated_and_the_cli_takes_them():
    from pbrdf_fit.cli import build_parser
    from pbrdf_fit.errors import ConfigError
    from pbrdf_fit.run import export_formats

    assert export_formats(["dirsig", "mitsuba"]) == ("dirsig", "mitsuba")
    assert export_formats("mitsuba") == ("mitsuba",)
    with pytest.raises(ConfigError, match=r"export.formats: .*unknown \['pbrt'\]"):
        export_formats(["dirsig", "pbrt"], where="export.formats")
    with pytest.raises(ConfigError, match="distinct"):
        export_formats(["dirsig", "dirsig"])
    args = build_parser().parse_args(["export", "RUN", "--format", "mitsuba", "--format", "dirsig"])
    assert args.format == ["mitsuba", "dirsig"]
    assert build_parser().parse_args(["export", "RUN"]).format is None


# ---------------------------------------------------------------------------- Mitsuba itself
@pytest.fixture(scope="module")
def mi():
    try:
        import mitsuba
    except ImportError as e:          # pragma: no cover - depends on the optional extra
        pytest.skip(f"mitsuba is not installed (pip install '.[mitsuba]'): {e}")
    try:
        mitsuba.set_variant("scalar_spectral_polarized")     # never an LLVM variant (crashes here)
    except (ImportError, AttributeError) as e:              # pragma: no cover
        pytest.skip(f"mitsuba has no scalar_spectral_polarized variant: {e}")
    return mitsuba


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mitsuba")
    paths = mm.export_mitsuba(folder, "paint", _material(), _report(), grid=GRID, n_check=20000)
    return paths, json.loads(paths[".pbsdf.json"].read_text())


def _mitsuba_eval(mi, bsdf, i, o, lam_nm):
    """Mitsuba's eval (4 wavelengths per call) → (n, 4, 4, 4) [pair, λ, row, col]; light arrives
    along −i (Mitsuba's ``wo``), leaves along o (``si.wi``); eval includes cos θ(wo)."""
    ctx = mi.BSDFContext()
    out = np.empty((len(i), 4, 4, 4))
    for n in range(len(i)):
        si = mi.SurfaceInteraction3f()
        si.p = [0, 0, 0]
        si.sh_frame = mi.Frame3f([0, 0, 1])
        si.wi = mi.Vector3f(*o[n])
        si.wavelengths = [float(x) for x in lam_nm[n]]
        v = bsdf.eval(ctx, si, mi.Vector3f(*i[n]))
        out[n] = [[[v[r, c][k] for c in range(4)] for r in range(4)] for k in range(4)]
    return out


def _stokes_bases(mi, i, o):
    """Mitsuba's implicit Stokes x-axes of the beams along −i and o (``mueller::stokes_basis``)."""
    xo = np.array([list(mi.coordinate_system(mi.Vector3f(*(-v)))[0]) for v in i])
    xi = np.array([list(mi.coordinate_system(mi.Vector3f(*v))[0]) for v in o])
    return xo, xi


def _compare(mi, exported, max_theta_deg, n, seed):
    paths, side = exported
    bsdf = mi.load_dict({"type": "measured_polarized", "filename": str(paths[".pbsdf"])})
    rng = np.random.default_rng(seed)
    i, o = mm.random_pairs(n, rng, np.radians(max_theta_deg))
    lam = rng.uniform(450.0, 650.0, (n, 4))
    got = _mitsuba_eval(mi, bsdf, i, o, lam)                         # (n, 4λ, 4, 4)
    xo, xi = _stokes_bases(mi, i, o)
    ti, tr, ph, _, _ = mm.scatmech_angles(i, o)
    fields = mm.read_tensor_file(paths[".pbsdf"])
    tx_o, tx_i = mm.table_frames(i, o)
    res = {"rel_f00": [], "dolp": [], "diatt": [], "emulation": [], "normalized": []}
    for k in range(4):
        F = _material().mueller(ti, tr, ph, lam[:, k] / 1000.0)    # ours at that λ (SCATMECH frames)
        want = mm.to_mitsuba_frames(F, i, o, xo, xi) * i[:, 2, None, None]   # × cos θ(wo)
        emul = mm.to_mitsuba_frames(mm.from_mitsuba_frames(mm.lookup(fields, i, o, lam[:, k]), i, o,
                                                           tx_o, tx_i), i, o, xo, xi) * i[:, 2, None, None]
        g = got[:, k]
        res["emulation"].append(np.abs(g - emul).max(axis=(1, 2)) / emul[:, 0, 0])
        res["rel_f00"].append(np.abs(g[:, 0, 0] - want[:, 0, 0]) / want[:, 0, 0])
        res["dolp"].append(np.abs(_dolp_unpolarized(g) - _dolp_unpolarized(want)))
        res["diatt"].append(np.abs(_diattenuation(g) - _diattenuation(want)))
        res["normalized"].append(np.abs(g / g[:, :1, :1] - want / want[:, :1, :1]).max(axis=(1, 2)))
    return {k: np.concatenate(v) for k, v in res.items()}, side


def test_mitsuba_evaluates_the_file_as_we_tabulated_it(mi, exported):
    """≥ 500 random pairs inside 80° (× 4 wavelengths): Mitsuba's eval equals our emulation of its
    lookup (float32 storage), F00·cos θo agrees with pf.mueller_brdf within the tabulation error
    recorded in the sidecar for that domain, and the invariants agree to 0.01."""
    res, side = _compare(mi, exported, 80.0, 500, seed=7)
    rec = side["tabulation_error_theta_le_80deg"]
    assert res["emulation"].max() < 2e-5, res["emulation"].max()
    assert res["rel_f00"].max() <= rec["max_relative_f00"], (res["rel_f00"].max(), rec)
    assert res["normalized"].max() <= rec["max_abs_normalized"], (res["normalized"].max(), rec)
    assert res["dolp"].max() < 0.01, res["dolp"].max()
    assert res["diatt"].max() < 0.01, res["diatt"].max()


def test_mitsuba_whole_hemisphere_within_the_recorded_error(mi, exported):
    """The same over the whole hemisphere (to the horizon), against the whole-hemisphere record;
    the invariants to 0.01 are not met to the horizon (see the sidecar): checked on 99% here."""
    res, side = _compare(mi, exported, 90.0, 500, seed=8)
    rec = side["tabulation_error"]
    assert res["emulation"].max() < 2e-5
    assert res["rel_f00"].max() <= rec["max_relative_f00"], (res["rel_f00"].max(), rec)
    assert np.quantile(res["dolp"], 0.99) < 0.01 and np.quantile(res["diatt"], 0.99) < 0.01


def test_mitsuba_conductor_fixes_frames_and_circular_sign(mi, rng):
    """Mitsuba's own smooth conductor at N = 1.2 + 6.9i against our Fresnel matrix converted by
    to_mitsuba_frames into Mitsuba's implicit Stokes bases: equal with the circular flip D
    (m23/m32 opposite to SCATMECH's for a metal), unequal without it."""
    from pbrdf_fit.physics.fresnel import complex_index, reflection_mueller

    bsdf = mi.load_dict({"type": "conductor", "eta": 1.2, "k": 6.9})
    n = 50
    mu = rng.uniform(0.05, 0.99, n)
    a = rng.uniform(-np.pi, np.pi, n)
    o = np.stack([np.sqrt(1 - mu * mu) * np.cos(a), np.sqrt(1 - mu * mu) * np.sin(a), mu], -1)
    i = o * np.array([-1.0, -1.0, 1.0])                          # the mirror direction (light)
    xo, xi = _stokes_bases(mi, i, o)
    M = np.asarray(reflection_mueller(complex_index(1.2, 6.9), mu))
    ctx = mi.BSDFContext()
    got = np.empty((n, 4, 4))
    for m in range(n):
        si = mi.SurfaceInteraction3f()
        si.p = [0, 0, 0]
        si.sh_frame = mi.Frame3f([0, 0, 1])
        si.wi = mi.Vector3f(*o[m])
        si.wavelengths = [550.0] * 4
        bs, w = bsdf.sample(ctx, si, 0.5, mi.Point2f(0.5, 0.5))
        np.testing.assert_allclose(list(bs.wo), i[m], atol=1e-5)
        got[m] = [[w[r, c][0] for c in range(4)] for r in range(4)]
    np.testing.assert_allclose(got, mm.to_mitsuba_frames(M, i, o, xo, xi), atol=2e-5)
    assert np.abs(got - mm.to_mitsuba_frames(M, i, o, xo, xi, circular=False)).max() > 0.1


# ---------------------------------------------------------------------------- scenes in Mitsuba
def _mitsuba_sphere_s0(mi, pbsdf, alpha, img, zenith_deg, lam_nm, spp, seed, pixels=None):
    """S0 samples (n_sphere_px, spp, 4λ) of a unit sphere with the exported material under a
    uniform environment of radiance 1 (a flat spectrum), one orthographic ray per pixel centre
    exactly as pbrdf_fit.scene.geometry.trace casts it, traced by Mitsuba's path integrator (the
    S0 that its ``stokes`` integrator wraps; rotating the Stokes frame leaves S0 unchanged)."""
    from pbrdf_fit.scene.geometry import H_CAMERA, camera_direction

    scene = mi.load_dict({
        "type": "scene", "integrator": {"type": "path", "max_depth": 8},
        "env": {"type": "constant", "radiance": {"type": "uniform", "value": 1.0}},
        "ball": {"type": "sphere", "center": [0, 0, 1], "radius": 1.0,
                 "bsdf": {"type": "measured_polarized", "filename": str(pbsdf),
                          "alpha_sample": alpha}}})
    integ = scene.integrator()
    size = img.region.shape[0]
    c = camera_direction(zenith_deg)
    up = np.cross(c, H_CAMERA)
    u = (np.arange(size) + 0.5) / size * 2 - 1
    x, y = np.meshgrid(u * 1.05, np.sin(np.radians(zenith_deg)) - u * 1.05)   # kind 'sphere'
    o = (x[..., None] * H_CAMERA + y[..., None] * up + 10.0 * c).reshape(-1, 3)
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed)
    px = np.flatnonzero(img.region.ravel() == 2) if pixels is None else pixels
    out = np.empty((px.size, spp, 4))
    for j, p in enumerate(px):
        ray = mi.Ray3f(mi.Point3f(*o[p]), mi.Vector3f(*(-c)), 0.0, [float(v) for v in lam_nm])
        for s in range(spp):
            v = integ.sample(scene, sampler, ray)[0]
            out[j, s] = [v[0, 0][k] for k in range(4)]
    return out


def _our_sphere(material, lam_nm, size, zenith_deg):
    from pbrdf_fit.scene import render, scene_spec_from_dict

    spec = scene_spec_from_dict({"name": "vdhr", "kind": "sphere", "effects": ["sky"],
                                 "polarization": "s0", "wavelengths_um": sorted({v / 1000 for v in lam_nm}),
                                 "size": size, "view_zenith_deg": zenith_deg})
    return render(material, spec)


@pytest.mark.slow
def test_virtual_dhr_sphere_in_mitsuba_matches_ours_within_noise(mi, exported):
    """A unit sphere under a uniform sky (kind 'sphere': convex, so every point sees radiance 1
    over its whole hemisphere in both renderers), 24 px, 4 wavelengths: Mitsuba's S0 against
    pbrdf_fit.scene's virtual DHR pixel by pixel, σ from the samples of two seeds; the two seeds'
    difference checks that σ. Target (issue #22): |z| < 3 on ≥ 99% of sphere pixels."""
    lam = [460.0, 520.0, 580.0, 640.0]
    img = _our_sphere(_material(), lam, 24, 60.0)
    a = _mitsuba_sphere_s0(mi, exported[0][".pbsdf"], 0.3, img, 60.0, lam, 64, seed=1)
    b = _mitsuba_sphere_s0(mi, exported[0][".pbsdf"], 0.3, img, 60.0, lam, 64, seed=2)
    both = np.concatenate([a, b], axis=1)
    mean, se = both.mean(1), both.std(1, ddof=1) / np.sqrt(both.shape[1])
    ours = img.stokes[:, 0].reshape(4, -1).T[img.region.ravel() == 2]
    z = (mean - ours) / se
    two = (a.mean(1) - b.mean(1)) / np.hypot(a.std(1, ddof=1) / 8, b.std(1, ddof=1) / 8)
    assert 0.8 < two.std() < 1.25, two.std()                      # σ is the actual noise
    assert np.mean(np.abs(z) < 3) >= 0.99, (np.mean(np.abs(z) < 3), np.abs(z).max())
    assert abs(z.mean()) < 0.2, z.mean()                          # no overall bias


@pytest.mark.slow
def test_unphysical_control_shows_its_above_one_region_in_both(mi, tmp_path):
    """DESIGN §7's glossy paint (n = 1.5, σ = 0.05, ρL = 0.55, G = 1), forced through the export:
    pbrdf_fit.scene puts its virtual DHR above 1 beyond θv ≈ 84°; Mitsuba's S0, binned by θv,
    is above 1 there by more than 3σ and below 1 by more than 3σ where ours is well below 1."""
    model = pf.model("priest_germer", bulk=("lambertian",))
    mat = interpolate(model, REF, {"n": np.full(2, 1.5), "k": np.zeros(2), "sigma": np.full(2, 0.05),
                                   "rho_L": np.full(2, 0.55)}, "I")
    with pytest.raises(ExportRefused):
        mm.export_mitsuba(tmp_path, "paint7", mat, _report(False), grid=SMALL, n_check=100)
    paths = mm.export_mitsuba(tmp_path, "paint7", mat, _report(False), grid=GRID, n_check=500,
                              force=True)
    img = _our_sphere(mat, [550.0] * 4, 48, 60.0)
    sel = img.region.ravel() == 2
    ours, tv = img.stokes[0, 0].ravel(), img.theta_v_deg.ravel()
    above = img.above_one[0].ravel() & sel
    assert above.sum() >= 10 and tv[above].min() > 80.0          # ours: the grazing ring
    below = sel & (tv < 75.0)
    for k, want_above, spp in ((above, True, 512), (below, False, 16)):
        s = _mitsuba_sphere_s0(mi, paths[".pbsdf"], 0.07, img, 60.0, [550.0] * 4, spp, seed=3,
                               pixels=np.flatnonzero(k))[..., 0]
        m, se = s.mean(), np.sqrt(np.sum(s.var(1, ddof=1) / spp)) / k.sum()
        assert (m - 3 * se > 1.0) if want_above else (m + 3 * se < 1.0), (want_above, m, se)
        assert (ours[k].mean() > 1.0) == want_above
        if want_above:                                   # and the two renderers agree there
            assert abs(m - ours[k].mean()) < 3 * se + 0.02, (m, ours[k].mean(), se)


@pytest.mark.slow
def test_mirror_sphere_in_mitsuba_matches_ours_with_its_self_image(mi, exported):
    """The paper's scene: the sphere on a perfect mirror (Mitsuba: a conductor 'none' plane) under
    the uniform sky, 32 px, 128 spp, direct and mirror-image pixels as pbrdf_fit.scene.geometry
    traces them. A point facing the mirror sees the sphere's own image there (radiance ≈ DHR < 1),
    which Mitsuba's path tracer includes and pbrdf_fit.scene.selfimage now adds to the sky
    effect. Target: |z| < 3 on ≥ 99% of all 404 sphere pixels and, over the 86 pixels facing the
    mirror (n_z < −0.5), an aggregate |z| < 3. Measured (seed 5, on the correction's first
    version; the final one, with its θ table extended and its albedo bound, passes the same
    asserts — its numbers were not re-printed): 99.5% within 3σ (max |z| 3.13,
    mean z −0.08); facing the mirror Mitsuba/ours = 0.997, aggregate z = −0.30 — against the
    sky-only S0 (the virtual DHR image, ours before the correction) 0.840 and z = −20.0."""
    from pbrdf_fit.scene import render, scene_spec_from_dict
    from pbrdf_fit.scene.geometry import H_CAMERA, camera_direction, trace

    size, zen, spp = 32, 60.0, 128
    img = render(_material(), scene_spec_from_dict({
        "name": "m", "kind": "mirror_sphere", "effects": ["sky"], "polarization": "s0",
        "wavelengths_um": [0.55], "size": size, "view_zenith_deg": zen}))
    assert img.self_image["included"] and img.self_image["converged"]
    scene = mi.load_dict({
        "type": "scene", "integrator": {"type": "path", "max_depth": 16},
        "env": {"type": "constant", "radiance": {"type": "uniform", "value": 1.0}},
        "ground": {"type": "rectangle", "to_world": mi.ScalarTransform4f().scale([1000, 1000, 1]),
                   "bsdf": {"type": "conductor", "material": "none"}},
        "ball": {"type": "sphere", "center": [0, 0, 1], "radius": 1.0,
                 "bsdf": {"type": "measured_polarized", "filename": str(exported[0][".pbsdf"]),
                          "alpha_sample": 0.3}}})
    integ = scene.integrator()
    c = camera_direction(zen)
    up = np.cross(c, H_CAMERA)
    half = 1.05 * (1 + np.sin(np.radians(zen)))                 # trace(): mirror framing
    u = (np.arange(size) + 0.5) / size * 2 - 1
    x, y = np.meshgrid(u * half, -u * half)
    o = (x[..., None] * H_CAMERA + y[..., None] * up + 10.0 * c).reshape(-1, 3)
    g = trace(size, zen, True)
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(5)
    out = np.empty((g.index.size, spp))
    for j, p in enumerate(g.index):
        ray = mi.Ray3f(mi.Point3f(*o[p]), mi.Vector3f(*(-c)), 0.0, [550.0] * 4)
        for s in range(spp):
            out[j, s] = integ.sample(scene, sampler, ray)[0][0, 0][0]
    mean, se = out.mean(1), out.std(1, ddof=1) / np.sqrt(spp)
    ours = img.stokes[0, 0].ravel()[g.index]
    before = img.virtual_dhr[0].ravel()[g.index]                # the sky-only S0 (no image)
    z = (mean - ours) / se
    facing = g.normal[:, 2] < -0.5

    def aggregate(model):
        return ((mean[facing].mean() - model[facing].mean())
                / (np.sqrt(np.sum(se[facing] ** 2)) / facing.sum()))

    assert np.mean(np.abs(z) < 3) >= 0.99, (np.mean(np.abs(z) < 3), np.abs(z).max())
    assert abs(aggregate(ours)) < 3.0, (aggregate(ours), facing.sum())
    assert aggregate(before) < -5.0                 # the check can tell the two apart
