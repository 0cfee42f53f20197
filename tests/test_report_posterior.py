"""Posterior figures of the report on a 16-coordinate posterior (the 5-λ paint's size): every
coordinate is drawn, the corner plot is grouped per wavelength, and no global pyplot state is used."""

import subprocess
import sys
from types import SimpleNamespace

import arviz as az
import numpy as np

from pbrdf_fit.report.figures import CORNER_MAX, fig_energy, fig_pairs, fig_rank, fig_traces

WL = [0.325, 0.6328, 1.06, 3.39, 10.6]


def _inputs():
    rng = np.random.default_rng(0)
    post = {p: rng.normal(size=(8, 60, len(WL))) + 1.5 for p in ("n", "k", "rho_B")}
    post["sigma"] = rng.lognormal(-2, 0.1, size=(8, 60))
    idata = az.from_dict(posterior=post, coords={"wavelength": WL},
                         dims={p: ["wavelength"] for p in ("n", "k", "rho_B")})
    res = SimpleNamespace(idata=idata, wavelengths=WL,
                          map_params={p: [1.5] * len(WL) for p in ("n", "k", "rho_B")} | {"sigma": [0.13]})
    return SimpleNamespace(result=res)


def _visible(fig):
    axes = [ax for ax in fig.get_axes() if ax.get_visible()]
    return axes, {ax.get_xlabel() for ax in axes} | {ax.get_ylabel() for ax in axes}


def test_every_coordinate_is_in_the_traces_and_rank_plots():
    inputs = _inputs()
    traces, labels = _visible(fig_traces(inputs))
    assert len(traces) == 16 and "σ" in labels and "ρ_B (10.6 µm)" in labels
    rank, _ = _visible(fig_rank(inputs))
    assert len(rank) == 16
    titles = {ax.get_title() for ax in rank}
    assert "n (0.325 µm)" in titles and "σ" in titles


def test_corner_covers_every_coordinate_grouped_per_wavelength():
    assert 16 > CORNER_MAX
    axes, labels = _visible(fig_pairs(_inputs()))
    # five corners of 4 coordinates (σ shared + n, k, ρ_B at that λ): 10 panels each
    assert len(axes) == 5 * 10
    for wl in WL:
        for p in ("n", "k", "ρ_B"):
            assert f"{p} ({wl:g} µm)" in labels
    assert "σ" in labels


def test_importing_the_report_figures_leaves_the_backend_alone():
    code = ("import matplotlib; matplotlib.use('svg'); import pbrdf_fit.report.figures, sys; "
            "print(matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["svg", "False"]


def test_dhr_band_draws_come_from_the_posterior_and_give_the_closed_form():
    """The DHR(θ) band uses real posterior draws (per wavelength, shared ones broadcast, fixed
    ones at the MAP); for a Lambertian surface r0 = ρL at every θ, so the band is the draws'."""
    import pbrdf_fit as pf
    from pbrdf_fit.report.figures import THETA_CURVE_DEG, _dhr_bands, band_draws

    inputs = _inputs()
    d = band_draws(inputs)
    post = inputs.result.idata.posterior
    flat = post["n"].values.reshape(-1, len(WL))
    pick = np.linspace(0, flat.shape[0] - 1, d["n"].shape[0]).round().astype(int)
    np.testing.assert_array_equal(d["n"], flat[pick])
    np.testing.assert_array_equal(d["sigma"][:, 3], post["sigma"].values.reshape(-1)[pick])

    rng = np.random.default_rng(1)
    rho = rng.uniform(0.5, 0.9, size=(4, 50))
    idata = az.from_dict(posterior={"rho_L": rho})
    m = pf.model("priest_germer", specular=False, bulk=("lambertian",))
    res = SimpleNamespace(idata=idata, wavelengths=[0.6], map_params={"rho_L": [0.7]}, model=lambda: m)
    r_map = np.zeros((1, THETA_CURVE_DEG.size, 4))
    r_map[..., 0] = 0.7
    bands, how = _dhr_bands(SimpleNamespace(result=res), m, THETA_CURVE_DEG, r_map)
    from pbrdf_fit.report.figures import BAND_ORDERS

    nt = THETA_CURVE_DEG.size            # a closed form: every angle at the lowest order
    assert how.startswith(f"The bands ({bands.shape[0]} draws) use quadrature order {BAND_ORDERS[0]} "
                          f"at {nt} of the {nt} angles")
    n = bands.shape[0]
    want = rho.reshape(-1)[np.linspace(0, rho.size - 1, n).round().astype(int)]
    np.testing.assert_allclose(bands[:, 0, :, 0], np.repeat(want[:, None], THETA_CURVE_DEG.size, 1),
                               rtol=1e-12)
    np.testing.assert_allclose(bands[..., 1], bands[..., 0], rtol=1e-12)   # unpolarized: bound = r0
    np.testing.assert_array_equal(bands[..., 2], 0.0)                      # and emission DoLP = 0


def test_dhr_bands_are_drawn_to_display_accuracy_against_the_adaptive_integral():
    """The bands use a fixed quadrature order chosen per angle at the MAP; on posterior draws of a
    rough dielectric (up to θ = 89.9°, where the facet integral is hardest) they stay within
    BAND_TOL of the adaptive integral at rtol 1e-8, and more than one order is used (low ones
    away from grazing)."""
    import pbrdf_fit as pf
    from pbrdf_fit.hemisphere import hemispherical_reflectance
    from pbrdf_fit.report.figures import BAND_TOL, THETA_CURVE_DEG, _dhr_bands

    rng = np.random.default_rng(2)
    draws = {"n": rng.uniform(1.45, 1.6, (2, 2)), "k": rng.uniform(0.0, 0.02, (2, 2)),
             "sigma": rng.uniform(0.1, 0.2, (2, 2)), "rho_L": rng.uniform(0.5, 0.7, (2, 2))}
    m = pf.model("priest_germer", bulk=("lambertian",))
    mp = {"n": [1.52], "k": [0.01], "sigma": [0.15], "rho_L": [0.6]}
    res = SimpleNamespace(idata=az.from_dict(posterior=draws), wavelengths=[0.6], map_params=mp,
                          model=lambda: m)
    th = np.radians(THETA_CURVE_DEG)
    r_map = np.asarray(hemispherical_reflectance(m, {k: np.asarray(v)[:, None] for k, v in mp.items()},
                                                 th[None, :], rtol=1e-8).value)
    bands, how = _dhr_bands(SimpleNamespace(result=res), m, THETA_CURVE_DEG, r_map)
    assert "quadrature order" in how or "adaptive integrals" in how
    assert how.count("order ") >= 2, how
    flat = {k: v.reshape(-1)[:, None, None] for k, v in draws.items()}
    exact = np.asarray(hemispherical_reflectance(m, flat, th[None, None, :], rtol=1e-8).value)
    assert bands.shape == (4, 1, th.size, 3)
    assert np.max(np.abs(bands[..., 0] - exact[..., 0])) <= BAND_TOL


def test_energy_plot_and_bfmi_for_hmc_only():
    """E-BFMI against closed forms: iid energies give 2 (E(ΔE)² = 2 Var E), a slowly drifting
    energy (a random walk of tiny steps) far below 0.3; the plot is drawn only when the run
    recorded energies, and its title reports them."""
    from pbrdf_fit.fit.diagnostics import bfmi

    rng = np.random.default_rng(3)
    iid = rng.normal(size=(4, 20000))
    np.testing.assert_allclose(bfmi(iid), 2.0, rtol=0.05)
    walk = np.cumsum(rng.normal(scale=0.01, size=(4, 2000)), axis=1)
    assert np.all(bfmi(walk) < 0.05)
    inputs = _inputs()
    assert fig_energy(inputs) is None                      # no HMC: nothing drawn
    energy = rng.normal(size=(8, 60))
    energy[:, :5] = np.nan                                 # steps without a trajectory
    inputs.result.idata.add_groups(sample_stats={"energy": energy, "diverging": np.zeros((8, 60), bool)})
    fig = fig_energy(inputs)
    title = fig.get_axes()[0].get_title()
    assert "E-BFMI min" in title and "divergent trajectories: 0" in title
