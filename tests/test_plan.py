"""Measurement planning: the design math against the exact Gaussian update, batches that are not
copies of one point, the instrument's reach, and bad instrument files (exit 2 naming the key).
The planner on a finished run folder (and its report section) is in test_report.py, which shares
the fast run."""

import numpy as np
import pytest

import pbrdf_fit as pf
from pbrdf_fit.cli import main
from pbrdf_fit.errors import ConfigError
from pbrdf_fit.plan import Instrument, bistatic_angle_deg, candidate_geometries, greedy_design, load_instrument
from pbrdf_fit.plan.design import interpolation_matrix, prediction_function


def _spd(rng, p):
    a = rng.normal(size=(p, p))
    return a @ a.T + 0.1 * np.eye(p)


def test_greedy_scores_equal_the_exact_gaussian_update(rng):
    """For a linear-Gaussian model the score of every candidate is the weighted variance reduction
    of the targets under the information-form posterior (Σ⁻¹ + Hᵀ R⁻¹ H)⁻¹, and after each pick
    the recorded target variances are those of that posterior."""
    P, T, C, q = 4, 6, 30, 2
    Sigma = _spd(rng, P)
    G = rng.normal(size=(1, T, P))
    H = rng.normal(size=(1, C, q, P))
    sd = rng.uniform(0.1, 1.0, size=(C, q))
    var0 = np.diag(G[0] @ Sigma @ G[0].T)
    D = rng.uniform(0.5, 2.0, T) / var0
    picks, gains, tvar, first = greedy_design(Sigma, G, H, sd, D, 3)

    def posterior(cands):
        info = np.linalg.inv(Sigma) + sum(H[0, c].T @ np.diag(sd[c] ** -2) @ H[0, c] for c in cands)
        return np.linalg.inv(info)

    exact_first = [np.sum(D * (var0 - np.diag(G[0] @ posterior([c]) @ G[0].T))) for c in range(C)]
    np.testing.assert_allclose(first, exact_first, rtol=1e-9)
    assert picks[0] == int(np.argmax(exact_first))
    for r in range(3):
        np.testing.assert_allclose(tvar[r + 1, 0], np.diag(G[0] @ posterior(picks[:r + 1]) @ G[0].T),
                                   rtol=1e-9)
    # the gains add up to the whole batch's exact reduction
    np.testing.assert_allclose(gains.sum(), np.sum(D * (var0 - tvar[-1, 0])), rtol=1e-9)


def test_a_batch_is_not_copies_of_one_point():
    """Candidates a and a' measure the same thing; b slightly less alone. Once a is chosen, a'
    repeats it and b is worth more: the batch is (a, b), not (a, a')."""
    Sigma = np.eye(2)
    G = np.eye(2)[None]                                   # targets: the two coordinates
    a = np.array([[1.0, 0.0]])
    b = np.array([[0.0, 0.9]])
    H = np.stack([a, a, b])[None]                         # (1, C=3, q=1, P=2)
    sd = np.full((3, 1), 0.5)
    picks, gains, _, first = greedy_design(Sigma, G, H, sd, np.ones(2), 2)
    assert first[0] == first[1] > first[2]
    assert picks == [0, 2]
    assert gains[1] == pytest.approx(first[2])           # b's worth is untouched by a


def test_candidates_are_reachable_and_in_plane_means_in_plane():
    inst = Instrument(theta_i_deg=(10.0, 70.0), theta_r_deg=(0.0, 60.0), out_of_plane=False,
                      bistatic_gap_deg=8.0, step_deg=5.0)
    g = candidate_geometries(inst)
    ti, tr, ph = (np.rad2deg(g[k]) for k in ("theta_i", "theta_r", "phi"))
    assert ti.size > 50
    assert ti.min() >= 10.0 - 1e-9 and ti.max() <= 70.0 + 1e-9 and tr.max() <= 60.0 + 1e-9
    assert set(np.round(ph, 9)) <= {0.0, 180.0}
    assert np.all(bistatic_angle_deg(g["theta_i"], g["theta_r"], g["phi"]) >= 8.0)
    # the excluded near-retro geometries exist on the grid: the gap really removed some
    assert not np.any((np.abs(ti - tr) < 1e-9) & (ph == 180.0))
    out = candidate_geometries(Instrument(out_of_plane=True, phi_step_deg=45.0))
    assert len(set(np.round(np.rad2deg(out["phi"]), 6))) == 5


def test_bistatic_angle_is_zero_at_retro_and_twice_theta_at_specular():
    t = np.deg2rad(30.0)
    assert bistatic_angle_deg(t, t, np.pi) == pytest.approx(0.0, abs=1e-6)
    assert bistatic_angle_deg(t, t, 0.0) == pytest.approx(60.0)


def test_prediction_function_matches_the_public_mueller_brdf():
    """The planner's predicted data (log F00 and normalized elements at each candidate's laser
    line) against pf.mueller_brdf at the same parameters; a line between two fit wavelengths gets
    the linearly interpolated parameters."""
    import jax.numpy as jnp

    from pbrdf_fit.fit.parameters import ParameterSpace

    m = pf.model("priest_germer", bulk=("lambertian",))
    wl = [0.5, 0.7]
    space = ParameterSpace(m, wl, {"n": {"prior": "uniform", "lower": 1.2, "upper": 2.0},
                                   "k": {"fixed": 0.01},
                                   "sigma": {"prior": "log_uniform", "lower": 0.05, "upper": 0.5, "shared": True},
                                   "rho_L": {"prior": "uniform", "lower": 0.0, "upper": 0.9}})
    u = space.to_u(np.array([1.4, 1.6, 0.2, 0.3, 0.5]))
    lines = [0.5, 0.6]
    W = interpolation_matrix(wl, lines)
    np.testing.assert_allclose(W, [[1.0, 0.0], [0.5, 0.5]])
    ti, tr, ph = np.deg2rad([20.0, 60.0, 75.0]), np.deg2rad([40.0, 30.0, 75.0]), np.deg2rad([0.0, 120.0, 0.0])
    line = np.array([0, 1, 1])
    y = np.asarray(prediction_function(m, space, W, line, ti, tr, ph, [(0, 1), (2, 2)])(jnp.asarray(u)))
    for c in range(3):
        p = {"n": [1.4, 1.5][line[c]], "k": 0.01, "sigma": 0.2, "rho_L": [0.3, 0.4][line[c]]}
        F = np.asarray(pf.mueller_brdf(m, p, ti[c], tr[c], ph[c], lines[line[c]]))
        np.testing.assert_allclose(y[c], [np.log(F[0, 0]), F[0, 1] / F[0, 0], F[2, 2] / F[0, 0]],
                                   rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("text, key", [
    ("theta_i_deg: [70, 10]\n", "theta_i_deg"),
    ("theta_r_deg: [0, 95]\n", "theta_r_deg"),
    ("bistatic_gap: 3\n", "bistatic_gap"),
    ("noise: {f00_relative: -0.1}\n", "noise.f00_relative"),
    ("laser_lines_um: []\n", "laser_lines_um"),
    ("out_of_plane: maybe\n", "out_of_plane"),
    ("theta_i_deg: [85, 85]\ntheta_r_deg: [85, 85]\nout_of_plane: false\nbistatic_gap_deg: 180\n",
     "no reachable geometry"),
])
def test_bad_instrument_file_exits_2_naming_the_key(tmp_path, capsys, text, key):
    f = tmp_path / "inst.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_instrument(f)
    assert main(["plan", str(tmp_path / "no_run"), "--instrument", str(f)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and key in err and str(f) in err
    assert not (tmp_path / "no_run").exists()


def test_plan_of_a_folder_that_is_not_a_run_exits_2(tmp_path, capsys):
    assert main(["plan", str(tmp_path)]) == 2
    assert "not a finished run folder" in capsys.readouterr().err
    assert main(["plan", str(tmp_path), "--n", "0"]) == 2
    assert "--n" in capsys.readouterr().err


def test_targets_reproduce_design_section_7_paint():
    """The planner's targets on DESIGN §7's glossy paint (n = 1.5, σ = 0.05, ρL = 0.55, G = 1) at
    80°: r0 = 0.913, r0 + |r⃗| = 1.058, emission DoLP 1.66 (DESIGN's numbers, from an independent
    Gauss–Legendre integral), and both decision quantities above 1 (T2 and T3 fail)."""
    import jax.numpy as jnp

    from pbrdf_fit.fit.parameters import ParameterSpace
    from pbrdf_fit.plan.design import target_function

    m = pf.model("priest_germer", bulk=("lambertian",))
    space = ParameterSpace(m, [0.55], {"n": {"fixed": 1.5}, "k": {"fixed": 0.0},
                                       "sigma": {"fixed": 0.05},
                                       "rho_L": {"prior": "uniform", "lower": 0.0, "upper": 1.0}})
    theta = (40.0, 80.0)
    t = np.asarray(target_function(m, space, theta, "half_vector", 64)(jnp.asarray([0.55])))[0]
    dhr, bound, dolp, t2, t3 = t[:2], t[2:4], t[4:6], t[6], t[7]
    assert dhr[1] == pytest.approx(0.913, abs=1.5e-3)
    assert bound[1] == pytest.approx(1.058, abs=1.5e-3)
    assert dolp[1] == pytest.approx(1.66, abs=0.01)
    assert dhr[0] < bound[0] < 1.0 and t2 > 1.0 and t3 > 1.0


@pytest.mark.parametrize("args, key", [(["--targets", "dhr,albedo"], "--targets"),
                                       (["--theta", "80,95"], "--theta"),
                                       (["--theta", "eighty"], "--theta")])
def test_bad_planner_targets_exit_2_naming_the_option(tmp_path, capsys, args, key):
    assert main(["plan", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert key in err and len(err.strip().splitlines()) == 1
