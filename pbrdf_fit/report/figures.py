"""The report's pictures: each function takes :class:`~pbrdf_fit.report.inputs.ReportInputs` and
returns a matplotlib figure (or ``None`` when the run has nothing to show there).

Figures are registered in :data:`FIGURES` in report order with a section and a caption; the HTML
layer only iterates the registry. Every model value drawn here is computed from the fitted
parameters (MAP) with the package's own public functions, never read back from a plot cache.
"""

from __future__ import annotations

import base64
import io
from dataclasses import dataclass
from typing import Callable

import numpy as np
from matplotlib.figure import Figure as _MplFigure

from ..checks.suitability import DEFAULT_THETA_DEG
from ..hemisphere.emissivity import dolp, emissivity_from_first_row, polarized_bound
from ..params import display_label
from ..registry import Registry

__all__ = ["FIGURES", "Figure", "to_data_uri", "model_at_rows"]

DPI = 80
ELEMENTS = [f"m{i}{j}" for i in range(4) for j in range(4) if (i, j) != (0, 0)]
#: θ of the report's DHR(θ) curves (accuracy of a plot, not of a test: the tests use their own grid)
THETA_CURVE_DEG = np.concatenate([np.linspace(0, 80, 41), np.linspace(81, 89.9, 12)])


@dataclass(frozen=True)
class Figure:
    """One report figure: ``make(inputs)`` returns a matplotlib figure, None (nothing to draw
    for this run), or (figure, a sentence the caption gains: how this drawing was made).

    A figure whose numbers are costly has ``prepare(inputs)``: it computes them without touching
    matplotlib, so the report runs it on a worker thread while the figures before it draw (XLA
    releases the GIL; matplotlib is not thread-safe), and calls ``make(inputs, prepared)``."""

    section: str
    title: str
    caption: str
    make: Callable
    prepare: Callable | None = None


FIGURES = Registry("report figure")


def figure(key, section, title, caption, prepare=None):
    def deco(fn):
        FIGURES.register(key, Figure(section, title, caption, fn, prepare))
        return fn
    return deco


def _subplots(nrows=1, ncols=1, *, figsize=None, **kw):
    """``plt.subplots`` without pyplot: a :class:`matplotlib.figure.Figure` of its own (no global
    backend or figure manager is touched, so a notebook user's backend stays theirs)."""
    fig = _MplFigure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kw)


def to_data_uri(fig) -> str:
    """PNG data URI of a figure, cropped to its tight bounding box (plus matplotlib's
    ``savefig.pad_inches``).

    The figure is drawn once and the rendered pixels are cropped: ``savefig(bbox_inches="tight")``
    draws it twice (a layout pass for the bounding box, then the render), 5.3 of the main job's
    report seconds against 3.0-3.5 this way, with the same pictures (within a pixel of the same
    size; the crop is not shifted by sub-pixel amounts). A figure whose content reaches outside
    its canvas is saved the old way, which grows the canvas to hold it."""
    from matplotlib import rcParams
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    canvas = FigureCanvasAgg(fig)
    fig.set_dpi(DPI)
    canvas.draw()
    box = fig.get_tightbbox(canvas.get_renderer()).padded(rcParams["savefig.pad_inches"])
    w, h = fig.get_size_inches()
    buf = io.BytesIO()
    if box.x0 < 0 or box.y0 < 0 or box.x1 > w or box.y1 > h:
        fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    else:
        img = np.asarray(canvas.buffer_rgba())
        rows = slice(round((h - box.y1) * DPI), round((h - box.y0) * DPI))
        cols = slice(round(box.x0 * DPI), round(box.x1 * DPI))
        Image.fromarray(img[rows, cols]).save(buf, format="png")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


# ---------------------------------------------------------------------------- model at the data
def _rows_at(table, wl):
    return table[np.abs(table["wavelength_um"].to_numpy() - wl) < 1e-9]


def _map_mueller(inputs, ti, tr, phi, wl):
    """The MAP's Mueller BRDF (n, 4, 4) at 1-D angle arrays (radians); ``mueller_brdf`` pads
    them to a few batch sizes, so every figure and wavelength shares a handful of kernels."""
    from ..models import mueller_brdf

    return np.asarray(mueller_brdf(inputs.result.model(), inputs.result.params_at(wl), ti, tr, phi, wl))


def model_at_rows(inputs, rows, wl):
    """Model Mueller BRDF (n, 4, 4) at the geometry of table ``rows`` with the MAP at ``wl``."""
    r = np.radians
    return _map_mueller(inputs, r(rows["theta_i_deg"].to_numpy(float)),
                             r(rows["theta_r_deg"].to_numpy(float)), r(rows["phi_deg"].to_numpy(float)),
                             wl)


def _all_rows(inputs, wl):
    """All data rows at ``wl`` with the model's Mueller matrix in column ``F`` (computed once)."""
    import pandas as pd

    cache = inputs.cache.setdefault("rows", {})
    if wl not in cache:
        parts = [_rows_at(t, wl) for t in inputs.tables]
        parts = [p for p in parts if len(p)]
        rows = pd.concat(parts, ignore_index=True) if parts else None
        cache[wl] = None if rows is None else (rows, model_at_rows(inputs, rows, wl))
    return cache[wl]


def _main_incidences(rows, n=4):
    th, counts = np.unique(np.round(rows["theta_i_deg"].to_numpy(), 3), return_counts=True)
    keep = th[np.argsort(-counts)[:n]]
    return np.sort(keep)


# ---------------------------------------------------------------------------- data vs model
def _per_wavelength(inputs, width):
    """(figure, [(axis, λ, rows, F), ...]): one panel per fit wavelength that has data; panels of
    wavelengths without data are hidden."""
    wls = inputs.result.wavelengths
    fig, axes = _subplots(1, len(wls), figsize=(width * len(wls), 3.4), squeeze=False)
    panels = []
    for ax, wl in zip(axes[0], wls):
        got = _all_rows(inputs, wl)
        if got is None:
            ax.set_visible(False)
        else:
            panels.append((ax, wl, *got))
    return fig, panels


@figure("cuts", "Data and model", "In-plane F00 per wavelength",
        "Measured F00 (points) and the MAP model (lines) in the plane of incidence; negative θr is "
        "the backward half-plane (φ = 180°). Colours are incidence angles.")
def fig_cuts(inputs):
    fig, panels = _per_wavelength(inputs, 4.2)
    for ax, wl, rows, _ in panels:
        phi = np.radians(rows["phi_deg"].to_numpy())
        inplane = np.abs(np.sin(phi)) < np.sin(np.radians(2.0))
        sub = rows[inplane]
        for c, ti in enumerate(_main_incidences(sub if len(sub) else rows)):
            color = f"C{c}"
            s = sub[np.abs(sub["theta_i_deg"] - ti) < 1e-3]
            if len(s):
                signed = np.where(np.cos(np.radians(s["phi_deg"])) > 0, 1, -1) * s["theta_r_deg"]
                ax.plot(signed, s["f00"], ".", ms=3, color=color)
            tr = np.linspace(-89, 89, 357)
            F = _map_mueller(inputs, np.full(tr.size, np.radians(ti)), np.radians(np.abs(tr)),
                             np.where(tr >= 0, 0.0, np.pi), wl)
            ax.plot(tr, F[..., 0, 0], "-", lw=1, color=color, label=f"θi = {ti:g}°")
        ax.set_yscale("log")
        ax.set_xlabel("signed θr (deg)")
        ax.set_ylabel("F00 (sr⁻¹)")
        ax.set_title(f"{wl:g} µm" + ("" if len(sub) else " (no in-plane data: model only)"))
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


@figure("parity", "Data and model", "Data against model, all points",
        "Every measured F00 against the MAP model at the same geometry (log axes); the dashed lines "
        "are ±2σ of the stated measurement uncertainty at its median.")
def fig_parity(inputs):
    fig, panels = _per_wavelength(inputs, 3.6)
    for ax, wl, rows, F in panels:
        F = F[:, 0, 0]
        d = rows["f00"].to_numpy()
        ax.loglog(F, d, ".", ms=2, alpha=0.6)
        lo, hi = max(min(F.min(), d[d > 0].min()), 1e-8), max(F.max(), d.max())
        xs = np.array([lo, hi])
        rel = float(np.median(rows["f00_sigma"] / rows["f00"]))
        ax.plot(xs, xs, "k-", lw=0.8)
        for s in (-2, 2):
            ax.plot(xs, xs * np.exp(s * rel), "k--", lw=0.6)
        rms = float(np.sqrt(np.mean(np.log(np.maximum(d, 1e-300) / F) ** 2))) if np.all(F > 0) else np.nan
        ax.set_title(f"{wl:g} µm: rms log residual {rms:.3g}")
        ax.set_xlabel("model F00")
        ax.set_ylabel("data F00")
    fig.tight_layout()
    return fig


def _proj(rows):
    th, ph = rows["theta_r_deg"].to_numpy(), np.radians(rows["phi_deg"].to_numpy())
    return th * np.cos(ph), th * np.sin(ph)


@figure("residual_maps", "Data and model", "Residual maps",
        "log(F00 data / model) over the viewing hemisphere (θr cos φ, θr sin φ; the specular "
        "direction is at +θi on the horizontal axis), one row per wavelength, one column per "
        "incidence angle.")
def fig_residual_maps(inputs):
    wls = inputs.result.wavelengths
    per = {wl: _all_rows(inputs, wl) for wl in wls}
    ncol = max((len(_main_incidences(r[0])) for r in per.values() if r is not None), default=0)
    if not ncol:
        return None
    fig, axes = _subplots(len(wls), ncol, figsize=(2.7 * ncol + 0.8, 2.5 * len(wls)), squeeze=False)
    lim = 0.0
    panels = []
    for i, wl in enumerate(wls):
        if per[wl] is None:
            continue
        rows, F = per[wl][0], per[wl][1][:, 0, 0]
        res = np.log(np.maximum(rows["f00"].to_numpy(), 1e-300) / np.maximum(F, 1e-300))
        for j, ti in enumerate(_main_incidences(rows)):
            sel = np.abs(rows["theta_i_deg"].to_numpy() - ti) < 1e-3
            panels.append((axes[i, j], rows[sel], res[sel], f"{wl:g} µm, θi = {ti:g}°"))
            lim = max(lim, float(np.percentile(np.abs(res[sel]), 98)))
    lim = lim or 1.0
    sc = None
    for ax, rows, res, title in panels:
        x, y = _proj(rows)
        sc = ax.scatter(x, y, c=res, s=6, cmap="RdBu_r", vmin=-lim, vmax=lim)
        ax.set_aspect("equal")
        ax.set_xlim(-92, 92)
        ax.set_ylim(-92, 92)
        ax.set_title(title, fontsize=8)
        ax.tick_params(labelsize=6)
    for ax in axes.flat:
        if not ax.collections:
            ax.set_visible(False)
    if sc is not None:
        fig.colorbar(sc, ax=axes.ravel().tolist(), shrink=0.8, label="log residual")
    return fig


@figure("mueller_maps", "Data and model", "Mueller element residuals",
        "Normalised Mueller elements m_ij = F_ij/F00: data − model over the viewing hemisphere at the "
        "incidence angle with the most Mueller data; each panel's title gives the rms difference. "
        "Shown only when the data have Mueller elements.")
def fig_mueller_maps(inputs):
    best = None
    for wl in inputs.result.wavelengths:
        got = _all_rows(inputs, wl)
        if got is None or not set(ELEMENTS) <= set(got[0].columns):
            continue
        ok = np.isfinite(got[0][ELEMENTS].to_numpy(float)).all(axis=1)
        if ok.any() and (best is None or ok.sum() > best[1].sum()):
            best = (wl, ok, got)
    if best is None:
        return None
    wl, ok, (rows, F) = best
    rows, F = rows[ok], F[ok]
    ti = _main_incidences(rows, 1)[0]
    sel = np.abs(rows["theta_i_deg"].to_numpy() - ti) < 1e-3
    rows, F = rows[sel], F[sel]
    m = F / F[:, :1, :1]
    x, y = _proj(rows)
    fig, axes = _subplots(4, 4, figsize=(9, 8.6))
    sc = None
    for i in range(4):
        for j in range(4):
            ax = axes[i, j]
            if i == j == 0:
                r = np.log(rows["f00"].to_numpy() / F[:, 0, 0])
                label = "log F00 ratio"
            else:
                r = rows[f"m{i}{j}"].to_numpy() - m[:, i, j]
                label = f"m{i}{j}"
            sc = ax.scatter(x, y, c=r, s=9, cmap="RdBu_r", vmin=-0.2, vmax=0.2)
            ax.set_title(f"{label}: rms {np.sqrt(np.mean(r ** 2)):.3f}", fontsize=7)
            ax.set_aspect("equal")
            ax.set_xlim(-92, 92)
            ax.set_ylim(-92, 92)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle(f"{wl:g} µm, θi = {ti:g}° (colour range ±0.2)", fontsize=9)
    fig.colorbar(sc, ax=axes.ravel().tolist(), shrink=0.6)
    return fig


# ---------------------------------------------------------------------------- posterior
def _posterior_columns(inputs):
    """Every posterior coordinate: label → (chains, draws)."""
    idata = inputs.result.idata
    if idata is None or "posterior" not in idata.groups():
        return {}
    post = idata.posterior
    cols = {}
    for name in post.data_vars:
        v = post[name].values
        if v.ndim == 3:
            for k, wl in enumerate(post["wavelength"].values):
                cols[f"{name}@{float(wl):g}"] = v[:, :, k]
        else:
            cols[name] = v
    return cols


@figure("traces", "Posterior", "Traces",
        "Posterior draws after burn-in and thinning, one line per walker (emcee's walkers are the "
        "chains of the R-hat table), for every coordinate.")
def fig_traces(inputs):
    cols = _posterior_columns(inputs)
    if not cols:
        return None
    fig, axes = _subplots(len(cols), 1, figsize=(7.5, 1.05 * len(cols) + 0.6), squeeze=False,
                          sharex=True)
    for ax, (name, v) in zip(axes[:, 0], cols.items()):
        ax.plot(v.T, lw=0.4, alpha=0.5)
        ax.set_ylabel(display_label(name), fontsize=7, rotation=0, ha="right")
        ax.tick_params(labelsize=6)
    axes[-1, 0].set_xlabel("draw")
    fig.tight_layout()
    return fig


@figure("rank", "Posterior", "Rank plots",
        "arviz rank plots: the draws of all walkers ranked together, a histogram of the ranks per "
        "walker. Uniform bars mean the walkers sample the same distribution; bars that climb or "
        "fall are the signature of an unconverged chain (the R-hat table's numbers, as a picture).")
def fig_rank(inputs):
    import arviz as az

    cols = _posterior_columns(inputs)
    if not cols:
        return None
    n = len(cols)
    ncol = min(4, n)
    nrow = -(-n // ncol)
    fig, axes = _subplots(nrow, ncol, figsize=(2.6 * ncol, 1.9 * nrow + 0.3), squeeze=False)
    flat = axes.ravel()
    for ax in flat[n:]:
        ax.set_visible(False)
    az.plot_rank(inputs.result.idata, kind="vlines", ax=flat[:n])
    for ax, name in zip(flat[:n], cols):
        ax.set_title(display_label(name), fontsize=7)
        ax.tick_params(labelsize=5)
        ax.set_xlabel("")
        ax.set_ylabel("")
    fig.tight_layout()
    return fig


@figure("energy", "Posterior", "HMC energy (E-BFMI)",
        "For an HMC run: the marginal energy distribution (centred) against the distribution of "
        "energy changes between successive draws. When the second is much narrower (E-BFMI below "
        "0.3) the momentum resampling explores the energy levels poorly and the posterior's tails "
        "may be missed. Divergent (rejected non-finite or constraint-breaking) trajectories are "
        "counted in the title. Drawn only for the hmc move set.")
def fig_energy(inputs):
    from ..fit.diagnostics import bfmi

    idata = inputs.result.idata
    if idata is None or "sample_stats" not in idata.groups() or "energy" not in idata.sample_stats:
        return None
    E = np.asarray(idata.sample_stats["energy"].values, float)
    if not np.isfinite(E).any():
        return None
    b = bfmi(E)
    marg = (E - np.nanmean(E, axis=1, keepdims=True))[np.isfinite(E)]
    trans = np.diff(E, axis=1)
    trans = trans[np.isfinite(trans)]
    div = int(np.asarray(idata.sample_stats["diverging"].values).sum())
    fig, ax = _subplots(figsize=(6.0, 3.4))
    bins = np.linspace(min(marg.min(), trans.min()), max(marg.max(), trans.max()), 50)
    ax.hist(marg, bins=bins, alpha=0.5, density=True, label="marginal energy (centred)")
    ax.hist(trans, bins=bins, alpha=0.5, density=True, label="energy transition")
    ax.set_xlabel("energy")
    ax.set_yticks([])
    ax.legend(fontsize=7)
    ax.set_title(f"E-BFMI min {np.nanmin(b):.2f}, median {np.nanmedian(b):.2f} over "
                 f"{np.isfinite(b).sum()} walkers; divergent trajectories: {div}", fontsize=8)
    fig.tight_layout()
    return fig


def _corner(fig, names, flat, mp):
    n = len(names)
    axes = fig.subplots(n, n, squeeze=False)
    for i in range(n):
        for j in range(n):
            ax = axes[i, j]
            ax.tick_params(labelsize=5)
            if j > i:
                ax.set_visible(False)
            elif i == j:
                ax.hist(flat[names[i]], bins=30, color="0.4")
                ax.axvline(mp[names[i]], color="r", lw=0.8)
            else:
                ax.plot(flat[names[j]], flat[names[i]], ".", ms=1, alpha=0.3, color="0.2")
                ax.plot(mp[names[j]], mp[names[i]], "r+", ms=8)
            if i == n - 1:
                ax.set_xlabel(display_label(names[j]), fontsize=6)
            if j == 0 and i > 0:
                ax.set_ylabel(display_label(names[i]), fontsize=6)


#: above this many coordinates the corner plot is drawn per wavelength (shared ones in each)
CORNER_MAX = 8


@figure("pairs", "Posterior", "Corner plot",
        "Marginal histograms and pairwise scatter of every posterior coordinate; the red cross is "
        "the MAP. With more than eight coordinates, one corner per reference wavelength: that "
        "wavelength's parameters plus the shared ones.")
def fig_pairs(inputs):
    cols = _posterior_columns(inputs)
    if len(cols) < 2:
        return None
    flat = {k: v.ravel() for k, v in cols.items()}
    mp = {}
    for name in cols:
        p, _, wl = name.partition("@")
        vals = inputs.result.map_params[p]
        mp[name] = float(vals[inputs.result.wavelengths.index(float(wl))] if wl else vals[0])
    shared = [c for c in cols if "@" not in c]
    per_wl = {}
    for c in cols:
        if "@" in c:
            per_wl.setdefault(c.partition("@")[2], []).append(c)
    groups = [list(cols)] if len(cols) <= CORNER_MAX or not per_wl else \
        [shared + names for names in per_wl.values()]
    size = max(len(g) for g in groups)
    fig = _MplFigure(figsize=(1.5 * size + 0.5, (1.5 * size + 0.7) * len(groups)))
    subs = np.atleast_1d(fig.subfigures(len(groups), 1))
    for sub, names, wl in zip(subs, groups, list(per_wl) if len(groups) > 1 else [None]):
        if len(names) < 2:
            continue
        _corner(sub, names, flat, mp)
        if wl is not None:
            sub.suptitle(f"{wl} µm", fontsize=8)
    return fig


# ---------------------------------------------------------------------------- hemispherical
def dhr_theta_curves(inputs):
    """The numbers of the DHR(θ) figure, without matplotlib: (the MAP's first row (n_λ, n_θ, 4)
    on :data:`THETA_CURVE_DEG`, adaptive at rtol 1e-5; the posterior bands and how they were
    integrated, from :func:`_dhr_bands`)."""
    from ..hemisphere import hemispherical_reflectance

    res, model = inputs.result, inputs.result.model()
    th = THETA_CURVE_DEG
    wl = np.asarray(res.wavelengths, float)[:, None]
    p = {k: np.asarray(v, float)[:, None] for k, v in res.map_params.items()}
    R = np.asarray(hemispherical_reflectance(model, p, np.radians(th)[None, :], wl, rtol=1e-5).value)
    return (R, *_dhr_bands(inputs, model, th, R))


@figure("dhr_theta", "Hemispherical checks", "DHR(θ) at the reference wavelengths (paper Fig. 4)",
        "Directional-hemispherical reflectance r0(θ) of the fitted (not interpolated) model at each "
        "reference wavelength (solid) and the polarized-input bound r0 + |r⃗| (dashed), against the "
        "integrating-sphere value at its incidence angle (point with ±σ). Right: the emission DoLP "
        "(Kirchhoff) at the same wavelengths; where e0 ≤ 0 (DoLP undefined, itself a T3 failure) "
        "it is drawn at the top of the axis. With a posterior, the shaded bands are the 5–95% range "
        "of each curve over posterior draws. Above the grey line is non-physical.",
        prepare=dhr_theta_curves)
def fig_dhr_theta(inputs, curves=None):
    res = inputs.result
    th = THETA_CURVE_DEG
    R, bands, how = dhr_theta_curves(inputs) if curves is None else curves
    fig, (ax, ax2) = _subplots(1, 2, figsize=(11.0, 4))
    d_map = dolp(emissivity_from_first_row(R))                               # (nλ, nθ)
    top = max(1.2, float(np.max(np.where(np.isfinite(d_map), d_map, 0.0))) * 1.05)
    if bands is not None:
        top = max(top, min(2.0, float(np.nanmax(np.where(np.isfinite(bands[..., 2]), bands[..., 2], 0.0)))))
    for c, (wl, r) in enumerate(zip(res.wavelengths, R)):
        if bands is not None:
            b = np.where(np.isfinite(bands[:, c]), bands[:, c], top)       # e0 ≤ 0: at the top
            lo, hi = np.percentile(np.minimum(b, top), [5, 95], axis=0)    # (nθ, 3)
            ax.fill_between(th, lo[:, 0], hi[:, 0], color=f"C{c}", alpha=0.25, lw=0)
            ax.fill_between(th, lo[:, 1], hi[:, 1], color=f"C{c}", alpha=0.12, lw=0)
            ax2.fill_between(th, lo[:, 2], hi[:, 2], color=f"C{c}", alpha=0.25, lw=0)
        ax2.plot(th, np.minimum(np.where(np.isfinite(d_map[c]), d_map[c], top), top), "-",
                 color=f"C{c}", label=f"{wl:g} µm")
        ax.plot(th, r[:, 0], "-", color=f"C{c}", label=f"{wl:g} µm: r0")
        ax.plot(th, polarized_bound(r), "--", color=f"C{c}", lw=0.8)
        sd = inputs.dhr
        if sd is not None and sd.wavelength_um[0] <= wl <= sd.wavelength_um[-1]:
            sig = np.interp(wl, sd.wavelength_um, sd.sigma) if sd.sigma is not None else 0.0
            ax.errorbar([sd.theta_i_deg or 8.0], [float(sd.at(wl))], yerr=[sig], fmt="o",
                        color=f"C{c}", ms=4, capsize=3)
    ax.axhline(1.0, color="0.5", lw=1)
    ax.set_xlabel("incidence θ (deg)")
    ax.set_ylabel("DHR")
    ax.set_xlim(0, 90)
    ax.legend(fontsize=7)
    ax2.axhline(1.0, color="0.5", lw=1)
    ax2.set_xlabel("emission θ (deg)")
    ax2.set_ylabel("emission DoLP")
    ax2.set_xlim(0, 90)
    ax2.set_ylim(0, top * 1.02)
    ax2.legend(fontsize=7)
    fig.tight_layout()
    return fig if how is None else (fig, how)


BAND_MAX_DRAWS = 32
BAND_MAX_POINTS = 8192      # draws × wavelengths × angles: one integration batch bucket


def band_draws(inputs, n_max=BAND_MAX_DRAWS, per_draw=1):
    """Natural parameters of up to ``n_max`` posterior draws spread over all kept draws, as
    {name: (N, n_λ)} (parameters the posterior lacks — fixed ones — at their MAP), or None."""
    cols = _posterior_columns(inputs)
    if not cols:
        return None
    res = inputs.result
    n_l = len(res.wavelengths)
    total = next(iter(cols.values())).size
    n = int(min(n_max, max(1, BAND_MAX_POINTS // max(per_draw, 1)), total))
    pick = np.linspace(0, total - 1, n).round().astype(int)
    out = {}
    for name, v in res.map_params.items():
        base = np.broadcast_to(np.asarray(v, float), (n_l,))
        a = np.repeat(base[None, :], n, axis=0)
        for k, w in enumerate(res.wavelengths):
            col = cols.get(f"{name}@{float(w):g}", cols.get(name))
            if col is not None:
                a[:, k] = np.asarray(col).reshape(-1)[pick]
        out[name] = a
    return out


#: the posterior bands' quadrature orders (fixed order, cheapest first, chosen per angle) and the
#: display accuracy they must reach: 1e-3, a quarter of a pixel of the DHR axis. On the main job
#: (32 draws × 2 λ × 53 θ) order 16 everywhere (1.0e-4 at the MAP, at 89.9°) cost 3.5-5 s; order
#: 8 up to 80° and 16 above cost 2 s; the adaptive integral at rtol 1e-4 had taken 49 s.
BAND_ORDERS = (8, 16, 24, 32)
BAND_TOL = 1e-3
#: an angle's order must meet BAND_TOL / BAND_SAFETY at the MAP: the draws are not the MAP
BAND_SAFETY = 4.0
#: the angles integrated at one order are padded to a multiple of this
BAND_ANGLE_BUCKET = 8


def _dhr_bands(inputs, model, th, r_map):
    """((N, n_λ, n_θ, 3): r0, r0 + |r⃗| and the emission DoLP (+inf where e0 ≤ 0) at posterior
    draws, how they were integrated (a sentence for the caption)), or (None, None) without a
    posterior.

    Each angle gets the lowest order of :data:`BAND_ORDERS` whose first row at the MAP is within
    :data:`BAND_TOL` / :data:`BAND_SAFETY` of ``r_map`` (the MAP's adaptive curve, (n_λ, n_θ, 4))
    there; an angle no order reaches is integrated adaptively (rtol 1e-4). Per angle, because the
    facet integral is hard only near grazing: on the main job order 8 holds to 80° and order 16
    is needed above, so the bands cost 2 s where order 16 everywhere cost 4-5 s. The angles of
    one order are padded to a multiple of :data:`BAND_ANGLE_BUCKET`, so few shapes compile."""
    from ..hemisphere import hemispherical_reflectance
    from ..hemisphere.dhr import first_row_fixed_jit as fixed

    wl = np.asarray(inputs.result.wavelengths, float)
    draws = band_draws(inputs, per_draw=wl.size * th.size)
    if draws is None:
        return None, None
    theta = np.radians(th)
    mp = {k: np.asarray(v, float)[:, None] for k, v in inputs.result.map_params.items()}
    p = {k: v[:, :, None] for k, v in draws.items()}
    n = next(iter(draws.values())).shape[0]
    order_at = np.zeros(th.size, dtype=int)             # 0: adaptive
    err_at = np.zeros(th.size)
    for order in BAND_ORDERS:
        todo = order_at == 0
        if not todo.any():
            break
        err = np.max(np.abs(np.asarray(fixed(model, mp, theta[None, :], "auto", order)) - r_map), axis=(0, 2))
        take = todo & (err <= BAND_TOL / BAND_SAFETY)
        order_at[take], err_at[take] = order, err[take]
    r = np.empty((n, wl.size, th.size, 4))
    for order in np.unique(order_at):
        idx = np.flatnonzero(order_at == order)
        pad = np.concatenate([idx, np.repeat(idx[-1:], (-idx.size) % BAND_ANGLE_BUCKET)])
        at = theta[pad][None, None, :]
        if order:
            r[:, :, idx] = np.asarray(fixed(model, p, at, "auto", int(order)))[:, :, :idx.size]
        else:
            r[:, :, idx] = np.asarray(hemispherical_reflectance(model, p, at, wl[None, :, None],
                                                                rtol=1e-4).value)[:, :, :idx.size]
    used = ", ".join(f"order {o} at {np.count_nonzero(order_at == o)}" for o in np.unique(order_at) if o)
    adaptive = np.count_nonzero(order_at == 0)
    how = (f"The bands ({n} draws) use quadrature {used or 'no fixed order'} of the {th.size} angles"
           + (f" and adaptive integrals (rtol 1e-4) at {adaptive}" if adaptive else "")
           + (f": within {np.max(err_at):.1e} of the adaptive curve at the MAP" if used else "")
           + f" (display tolerance {BAND_TOL:g}).")
    return np.stack([r[..., 0], polarized_bound(r), dolp(emissivity_from_first_row(r))], -1), how


def material_grid(inputs, n_lambda=48):
    """(θ, λ, r (nθ, nλ, 4)) of the interpolated material on the report's map grid."""
    mat = inputs.material
    ref = np.asarray(mat.reference_wavelengths)
    if mat.gain_wavelengths is not None:
        gw = np.asarray(mat.gain_wavelengths)
        lam = gw[(gw >= ref[0]) & (gw <= ref[-1])]
        if lam.size > n_lambda:
            lam = lam[np.linspace(0, lam.size - 1, n_lambda).round().astype(int)]
    else:
        lam = np.linspace(ref[0], ref[-1], n_lambda)
    lam = np.unique(np.concatenate([lam, ref]))
    r, _ = mat.first_row(DEFAULT_THETA_DEG, lam)       # the T2/T3 grid: integrals are shared
    return DEFAULT_THETA_DEG, lam, np.asarray(r)


def _map(ax, fig, th, lam, z, bad, label, vmax=None):
    pc = ax.pcolormesh(lam, th, z, shading="nearest", cmap="viridis", vmin=0,
                       vmax=vmax if vmax is not None else float(np.nanmax(z)))
    fig.colorbar(pc, ax=ax, label=label)
    if bad.any():
        ax.contourf(lam, th, bad.astype(float), levels=[0.5, 1.5], colors="none", hatches=["xxx"])
        ax.contour(lam, th, bad.astype(float), levels=[0.5], colors="r", linewidths=1.2)
    ax.set_xlabel("wavelength (µm)")
    ax.set_ylabel("θ (deg)")


@figure("maps", "Hemispherical checks", "DHR(θ, λ) and emissivity DoLP(θ, λ) after interpolation",
        "The interpolated material on the θ × λ grid of the report; regions that fail T2 "
        "(r0 + |r⃗| > 1 or r0 < 0) or T3 (e0 ≤ 0 or DoLP > 1) are outlined in red and hatched.")
def fig_maps(inputs):
    th, lam, r = material_grid(inputs)
    e = np.asarray(emissivity_from_first_row(r))
    d = dolp(e)
    bad2 = (polarized_bound(r) > 1 + 1e-6) | (r[..., 0] < 0)
    bad3 = ~(d <= 1 + 1e-6)
    fig, axes = _subplots(1, 2, figsize=(10.5, 3.8))
    _map(axes[0], fig, th, lam, r[..., 0], bad2, "DHR r0", vmax=max(1.0, float(r[..., 0].max())))
    axes[0].set_title(f"DHR, approach {inputs.material.approach} (fails: {int(bad2.sum())} cells)")
    _map(axes[1], fig, th, lam, np.where(np.isfinite(d), d, 0.0), bad3, "DoLP(e)")
    axes[1].set_title(f"emission DoLP (fails: {int(bad3.sum())} cells)")
    fig.tight_layout()
    return fig


@figure("sphere", "Spectral interpolation", "Sphere DHR against the interpolated model",
        "Integrating-sphere DHR (grey, ±σ band) and the interpolated material at the sphere's "
        "incidence angle (line); reference wavelengths are marked. Right: the approach's gain g(λ).")
def fig_sphere(inputs):
    sd, mat = inputs.dhr, inputs.material
    if sd is None:
        return None
    ref = np.asarray(mat.reference_wavelengths)
    lam = sd.wavelength_um[(sd.wavelength_um >= ref[0]) & (sd.wavelength_um <= ref[-1])]
    if lam.size > 200:
        lam = lam[np.linspace(0, lam.size - 1, 200).round().astype(int)]
    theta_lab = mat.theta_lab_deg if mat.theta_lab_deg is not None else (sd.theta_i_deg or 8.0)
    r, _ = mat.first_row([theta_lab], lam)
    fig, axes = _subplots(1, 2, figsize=(10.5, 3.4))
    ax = axes[0]
    lab = np.asarray(sd.at(lam))
    sig = np.interp(lam, sd.wavelength_um, sd.sigma) if sd.sigma is not None else np.zeros_like(lam)
    ax.fill_between(lam, lab - sig, lab + sig, color="0.85")
    ax.plot(lam, lab, color="0.4", label="sphere")
    ax.plot(lam, np.asarray(r)[0, :, 0], "C0", label=f"model ({mat.approach}) at {theta_lab:g}°")
    for w in ref:
        ax.axvline(w, color="C3", lw=0.6, ls=":")
    ax.set_xlabel("wavelength (µm)")
    ax.set_ylabel("DHR")
    ax.legend(fontsize=7)
    ax = axes[1]
    if mat.gain is not None:
        ax.plot(mat.gain_wavelengths, mat.gain, "C1", label="gain")
        if mat.raw_gain is not None:
            ax.plot(mat.gain_wavelengths, mat.raw_gain, "C1:", lw=0.8, label="before clamping")
        ax.axhline(0, color="0.5", lw=0.6)
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "approach I: no gain", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("wavelength (µm)")
    ax.set_ylabel("g(λ)")
    fig.tight_layout()
    return fig


#: the Figure-3 panel's sphere: visible wavelengths (colour needs 360–780 nm), 48 px
FIGURE3_WAVELENGTHS_UM = (0.40, 0.45, 0.50, 0.55, 0.60, 0.65, 0.70)
FIGURE3_SIZE = 48


@figure("figure3", "Spectral interpolation", "Approaches I, II and III side by side (paper Fig. 3)",
        "The same sphere under a uniform sky rendered with the material of each spectral approach "
        "(from the same MAP): sRGB colour (top) and band-mean S1 on one symmetric scale (bottom); "
        "the run's approach is starred. Drawn when the fit wavelengths span the visible band used "
        "(0.40–0.70 µm) and there are at least two of them.")
def fig_figure3(inputs):
    from ..scene import figure3_panel, scene_spec_from_dict
    from ..spectral import interpolate

    from ..spectral.interpolation import APPROACHES

    res = inputs.result
    wl = np.asarray(res.wavelengths)
    lam = [x for x in FIGURE3_WAVELENGTHS_UM if wl[0] <= x <= wl[-1]]
    names = [a for a in ("I", "II", "III") if wl.size >= APPROACHES[a].min_references]
    if len(names) < 2 or len(lam) < 3 or inputs.dhr is None:
        return None
    mats = {a: interpolate(res.model(), res.wavelengths, res.map_params, a, dhr=inputs.dhr,
                           negative_gain=inputs.cfg["spectral"]["negative_gain"])
            for a in names}
    spec = scene_spec_from_dict({"name": "figure3", "kind": "sphere", "effects": ["sky"],
                                 "polarization": "stokes", "wavelengths_um": lam,
                                 "size": FIGURE3_SIZE})
    out = figure3_panel(mats, spec)
    unpolarized = out["s1_limit"] < 1e-9
    lim = 1.0 if unpolarized else out["s1_limit"]
    fig, axes = _subplots(2, len(names), figsize=(3.0 * len(names), 6.0), squeeze=False)
    chosen = inputs.summary.get("approach")
    for j, (label, p) in enumerate(out["panels"].items()):
        axes[0, j].imshow(p["srgb"], interpolation="nearest")
        axes[0, j].set_title(f"{label}{' ★' if label == chosen else ''} (clipped "
                             f"{100 * p['clipped_fraction']:.1f}%)", fontsize=9)
        im = axes[1, j].imshow(p["s1"], cmap="RdBu_r", vmin=-lim, vmax=lim, interpolation="nearest")
        for ax in axes[:, j]:
            ax.set_xticks([])
            ax.set_yticks([])
    fig.colorbar(im, ax=list(axes[1]), shrink=0.8,
                 label="S1 (band mean)" + (": 0 everywhere (unpolarized model)" if unpolarized else ""))
    return fig
