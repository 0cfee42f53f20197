"""Spectral interpolation I, II, III (DESIGN §6): exactness, gains, the paper's Figure 3 statement,
and a material built so that approach III breaks DHR ≤ 1."""

import numpy as np
import pytest

import pbrdf_fit as pf
from pbrdf_fit.errors import ModelError
from pbrdf_fit.spectral import check_material, interpolate, recommend

REF = np.array([0.45, 0.6328, 1.06])
MODEL = pf.model("priest_germer", bulk=("lambertian",))
PARAMS = dict(n=np.array([1.55, 1.52, 1.50]), k=np.array([0.0, 0.0, 0.001]),
              sigma=np.array([0.1, 0.1, 0.1]), rho_L=np.array([0.3, 0.5, 0.4]))


def _spectrum(tmp_path, fn, theta=8.0, lam=np.linspace(0.45, 1.06, 62), sigma=0.002, name="dhr.txt"):
    lines = ["# Wavelength [um], DHR [fraction], uncertainty"]
    lines += [f"{w:.6f}, {fn(w):.10f}, {sigma}" for w in lam]
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return pf.load_dhr_spectrum(p, format="two-column", theta_i_deg=theta, specular_included=True)


def test_approach_I_reproduces_each_reference_brdf_exactly():
    mat = interpolate(MODEL, REF, PARAMS, "I")
    ti, tr, ph = np.radians([10, 30, 60]), np.radians([20, 45, 70]), np.radians([0, 90, 180])
    for j, lam in enumerate(REF):
        F = mat.mueller(ti, tr, ph, np.full(3, lam))
        ref = np.asarray(pf.mueller_brdf(MODEL, {k: v[j] for k, v in PARAMS.items()}, ti, tr, ph, lam))
        np.testing.assert_allclose(F, ref, rtol=1e-14, atol=1e-16)
    with pytest.raises(ModelError, match=r"outside the reference range \[0.45, 1.06\]"):
        mat.mueller(ti, tr, ph, np.full(3, 1.2))


@pytest.mark.parametrize("approach", ["II", "III"])
def test_gains_reproduce_the_sphere_dhr_on_the_whole_grid(tmp_path, approach):
    sd = _spectrum(tmp_path, lambda w: 0.45 + 0.2 * np.sin(5 * w))
    mat = interpolate(MODEL, REF, PARAMS, approach, dhr=sd)
    r, _ = mat.first_row([8.0], mat.gain_wavelengths, rtol=1e-9)
    np.testing.assert_allclose(r[0, :, 0], sd.at(mat.gain_wavelengths), atol=1e-6, rtol=0)
    assert mat.negative_gain["count"] == 0


def test_glint_is_flat_for_I_and_II_and_follows_the_spectrum_for_III(tmp_path):
    """Identical reference parameters + a coloured DHR spectrum (paper Figure 3)."""
    same = {k: np.full(3, v[1]) for k, v in PARAMS.items()}
    colour = lambda w: 0.35 + 0.3 * (w - 0.45)  # noqa: E731  (rising "red" spectrum)
    sd = _spectrum(tmp_path, colour)
    lam = np.linspace(0.46, 1.05, 30)
    ti = tr = np.full(lam.size, np.radians(30.0))
    ph = np.zeros(lam.size)
    glint = {a: interpolate(MODEL, REF, same, a, dhr=sd if a != "I" else None)
             .mueller(ti, tr, ph, lam, part="surface")[:, 0, 0] for a in ("I", "II", "III")}
    for a in ("I", "II"):
        assert np.ptp(glint[a]) / glint[a].mean() < 1e-12, a
    ratio = glint["III"] / glint["I"]
    assert np.corrcoef(ratio, colour(lam))[0, 1] > 0.999 and np.ptp(ratio) / ratio.mean() > 0.3


def test_approach_III_breaks_dhr_at_grazing_and_the_recommendation_avoids_it(tmp_path):
    """A glossy dark material: the specular term dominates at grazing (its r0 + |r| is 0.877 at
    89.9°); a sphere DHR 1.4x the model's makes III's single gain (1.4) push the bound to ~1.3 near
    grazing, while II's bulk gain (~1.8 on ρL = 0.05) keeps it at ~0.97."""
    model = pf.model("priest_germer_shadowed")
    p = dict(n=np.full(3, 1.6), k=np.full(3, 0.0), sigma=np.full(3, 0.05), rho_L=np.full(3, 0.05))
    from pbrdf_fit.hemisphere import hemispherical_reflectance
    d8 = float(np.asarray(hemispherical_reflectance(model, {k: v[0] for k, v in p.items()},
                                                     np.radians(8.0), 0.6).value)[0])
    sd = _spectrum(tmp_path, lambda w: 1.4 * d8)
    theta = np.concatenate([np.arange(0, 85, 5.0), [85, 87, 88, 89, 89.5, 89.9]])
    rec = recommend(model, REF, p, sd, theta_deg=theta, rtol=1e-4)
    iii = rec["approaches"]["III"]["report"]
    assert not iii["T2"].passed and iii["T2"].worst_value > 1.0 and iii["T2"].worst_theta_deg > 60
    assert rec["approaches"]["II"]["ok"] and rec["choice"] != "III"
    assert "III: fails: T2" in " ".join(rec["reasons"])
    report, agree = check_material(rec["approaches"]["II"]["material"], sd, theta, rtol=1e-4)
    assert report.passed and agree["max_abs_diff"] < 1e-5


def test_negative_gain_policy(tmp_path):
    sd = _spectrum(tmp_path, lambda w: 0.01)  # below the first surface alone
    mat = interpolate(MODEL, REF, PARAMS, "II", dhr=sd, negative_gain="clamp")
    assert mat.negative_gain["count"] > 0 and np.all(mat.gain >= 0)
    with pytest.raises(ModelError, match=r"gain is negative at \d+ wavelengths"):
        interpolate(MODEL, REF, PARAMS, "II", dhr=sd, negative_gain="fail")
    with pytest.raises(ModelError, match=r"unknown spectral interpolation approach 'IV'"):
        interpolate(MODEL, REF, PARAMS, "IV", dhr=sd)
    short = _spectrum(tmp_path, lambda w: 0.5, lam=np.linspace(0.5, 1.0, 10), name="short.txt")
    with pytest.raises(ModelError, match=r"does not cover the reference range"):
        interpolate(MODEL, REF, PARAMS, "III", dhr=short)


def test_approaches_of_one_fit_share_their_reference_integrals(tmp_path, monkeypatch):
    """The reference integrals depend on the model and its reference parameters, not on the
    approach: materials sharing them integrate a θ grid once and give the rows of a material
    that integrates alone; materials of other parameters cannot share."""
    import pbrdf_fit.spectral.interpolation as interp

    sd = _spectrum(tmp_path, lambda w: 0.45 + 0.2 * np.sin(5 * w))
    th, lam = [0.0, 40.0, 80.0], np.array([0.5, 0.8])
    alone = {a: interpolate(MODEL, REF, PARAMS, a, dhr=sd).first_row(th, lam)[0] for a in ("II", "III")}
    calls = []
    real = interp.hemispherical_reflectance
    monkeypatch.setattr(interp, "hemispherical_reflectance",
                        lambda *a, **k: calls.append(1) or real(*a, **k))
    first, second = (interpolate(MODEL, REF, PARAMS, a, dhr=sd) for a in ("II", "III"))
    second.share_reference_integrals(first)
    n_built = len(calls)                        # the gains' own integrals at θ_lab
    np.testing.assert_array_equal(first.first_row(th, lam)[0], alone["II"])
    assert len(calls) == n_built + 2            # surface and bulk, once
    np.testing.assert_array_equal(second.first_row(th, lam)[0], alone["III"])
    assert len(calls) == n_built + 2            # shared: nothing integrated again
    other = interpolate(MODEL, REF, {**PARAMS, "rho_L": PARAMS["rho_L"] + 0.1}, "II", dhr=sd)
    with pytest.raises(ModelError, match="shared only between materials of the same model"):
        other.share_reference_integrals(first)


def test_a_grid_within_a_kept_grid_is_served_from_it(tmp_path, monkeypatch):
    """Angles that a kept θ grid (same rtol) holds are picked out of it, not integrated again
    (the export's emissivity angles lie within the suitability grid): the same rows and error
    estimates as a material integrating them alone; a grid with an angle not kept, or another
    rtol, is integrated."""
    import pbrdf_fit.spectral.interpolation as interp

    sd = _spectrum(tmp_path, lambda w: 0.45 + 0.2 * np.sin(5 * w))
    big, sub, lam = [0.0, 20.0, 40.0, 80.0, 89.9], [89.9, 20.0, 40.0], np.array([0.5, 0.8])
    alone = interpolate(MODEL, REF, PARAMS, "II", dhr=sd).first_row(sub, lam)
    calls = []
    real = interp.hemispherical_reflectance
    monkeypatch.setattr(interp, "hemispherical_reflectance",
                        lambda *a, **k: calls.append(1) or real(*a, **k))
    mat = interpolate(MODEL, REF, PARAMS, "II", dhr=sd)
    mat.first_row(big, lam)
    n = len(calls)
    assert mat.has_rows(sub, 1e-6) and not mat.has_rows(sub + [60.0], 1e-6)
    r, err = mat.first_row(sub, lam)
    assert len(calls) == n                          # served from the kept grid
    np.testing.assert_allclose(r, alone[0], rtol=1e-13, atol=0)   # each point climbed its own ladder
    assert err == pytest.approx(alone[1], rel=1e-6)
    mat.first_row(sub + [60.0], lam)
    mat.first_row(sub, lam, rtol=1e-7)
    assert len(calls) == n + 4                      # surface and bulk, twice
