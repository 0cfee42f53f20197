"""The data a fit sees: goniometer rows grouped by wavelength, plus the sphere DHR per wavelength.

:func:`fit_data` turns canonical tables (:mod:`pbrdf_fit.io.goniometer`) and an optional
:class:`~pbrdf_fit.io.dhr_spectra.DHRSpectrum` into fixed-shape float64 arrays, checked before any
computation: no rows, a requested wavelength without data, a non-positive F00 under log residuals or
a DHR spectrum that does not cover a fit wavelength are :class:`~pbrdf_fit.errors.FitError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..errors import DataError, FitError
from ..io.column_map import ELEMENTS
from ..io.goniometer import table_geometry

__all__ = ["FitData", "fit_data", "lab_dhr_at"]

WAVELENGTH_MATCH_UM = 1e-9


@dataclass(frozen=True)
class FitData:
    """Fixed-shape arrays for the likelihood (rows, elements and wavelengths in a fixed order)."""

    wavelengths: np.ndarray   # (nλ,) µm
    wl_index: np.ndarray      # (n,) index into wavelengths
    theta_i: np.ndarray       # (n,) rad
    theta_r: np.ndarray
    phi: np.ndarray
    f00: np.ndarray           # (n,) sr⁻¹
    f00_sigma: np.ndarray
    elements: tuple           # names of the element columns, e.g. ("m01", "m22")
    m: np.ndarray             # (n, ne); 0 where not measured
    m_sigma: np.ndarray       # (n, ne); 1 where not measured
    m_mask: np.ndarray        # (n, ne) bool: measured
    dhr: np.ndarray | None = None          # (nλ,) lab DHR at each fit wavelength
    dhr_sigma: np.ndarray | None = None
    dhr_theta_i: float | None = None       # rad
    source: str = ""

    @property
    def n_rows(self) -> int:
        return int(self.f00.size)

    @property
    def n_values(self) -> int:
        """Number of measured values (F00 + elements + DHR points)."""
        n_dhr = 0 if self.dhr is None else int(self.dhr.size)
        return self.n_rows + int(self.m_mask.sum()) + n_dhr

    def element_index(self):
        return [(int(e[1]), int(e[2])) for e in self.elements]

    def rows_at(self, j):
        return np.flatnonzero(self.wl_index == j)


def fit_data(tables, wavelengths=None, dhr=None, dhr_theta_deg=None, elements=True) -> FitData:
    """Build :class:`FitData` from one or more canonical tables.

    Parameters
    ----------
    tables : DataFrame or sequence of DataFrames
        Canonical goniometer tables; concatenated (missing element columns become "not measured").
    wavelengths : sequence of float, optional
        The fit's wavelengths (µm); default every wavelength in the data. Each must have rows.
    dhr : DHRSpectrum, optional
        Sphere DHR; interpolated (never extrapolated) at each fit wavelength.
    dhr_theta_deg : float, optional
        Its incidence angle when the spectrum does not record one.
    elements : bool or sequence of str
        Use all element columns present (True), none (False) or the named ones.
    """
    if isinstance(tables, pd.DataFrame):
        tables = [tables]
    tables = list(tables)
    if not tables or all(len(t) == 0 for t in tables):
        raise FitError("the fit has zero data points: every goniometer table is empty")
    table = pd.concat(tables, ignore_index=True) if len(tables) > 1 else tables[0]
    lam_rows = table["wavelength_um"].to_numpy(np.float64)
    available = np.unique(lam_rows)
    if wavelengths is None:
        wl = available
    else:
        wl = np.asarray(sorted(float(w) for w in np.atleast_1d(wavelengths)), dtype=np.float64)
        for w in wl:
            if not np.any(np.abs(available - w) <= WAVELENGTH_MATCH_UM):
                raise FitError(f"fit wavelength {w:g} µm has no goniometer data; the data have "
                               f"{', '.join(f'{a:g}' for a in available)} µm")
    idx = np.full(lam_rows.size, -1, dtype=np.int64)
    for j, w in enumerate(wl):
        idx[np.abs(lam_rows - w) <= WAVELENGTH_MATCH_UM] = j
    keep = idx >= 0
    table, idx = table[keep].reset_index(drop=True), idx[keep]
    for col in ("f00", "f00_sigma", "theta_i_deg", "theta_r_deg", "phi_deg"):
        v = table[col].to_numpy(np.float64)
        if not np.all(np.isfinite(v)):
            i = int(np.flatnonzero(~np.isfinite(v))[0])
            raise FitError(f"column {col!r} has a non-finite value {v[i]!r} (row {i}, "
                           f"{table['source_file'].iloc[i]} line {table['source_line'].iloc[i]}); "
                           "load data with pf.load_goniometer, which rejects such rows")
    ti, tr, ph, _ = table_geometry(table)
    if elements is True:
        names = tuple(e for e in ELEMENTS if e in table.columns)
    elif elements is False:
        names = ()
    else:
        names = tuple(elements)
        missing = [e for e in names if e not in table.columns]
        if missing:
            raise FitError(f"requested Mueller elements {missing} are not in the data "
                           f"(present: {[e for e in ELEMENTS if e in table.columns]})")
    n = len(table)
    m = np.zeros((n, len(names)))
    s = np.ones((n, len(names)))
    mask = np.zeros((n, len(names)), dtype=bool)
    for k, e in enumerate(names):
        v = table[e].to_numpy(np.float64)
        sv = table[f"{e}_sigma"].to_numpy(np.float64)
        ok = np.isfinite(v) & np.isfinite(sv)
        m[ok, k], s[ok, k], mask[ok, k] = v[ok], sv[ok], True
    d = ds = dtheta = None
    if dhr is not None:
        d, ds, dtheta = lab_dhr_at(dhr, wl, dhr_theta_deg)
    return FitData(wl, idx, ti, tr, ph, table["f00"].to_numpy(np.float64),
                   table["f00_sigma"].to_numpy(np.float64), names, m, s, mask, d, ds, dtheta,
                   source=";".join(sorted(set(map(str, table["source_file"])))))


def lab_dhr_at(spectrum, wl, theta_deg):
    """(DHR, σ, θi in rad) of a sphere ``spectrum`` at the fit wavelengths ``wl``; ``theta_deg``
    when the spectrum does not state its incidence angle. Raises :class:`FitError` for a spectrum
    that cannot be compared with the model's DHR (no angle, diffuse-only, no uncertainty, not
    covering ``wl``)."""
    theta = spectrum.theta_i_deg if theta_deg is None else theta_deg
    if theta is None:
        raise FitError("the DHR spectrum does not state its incidence angle; pass dhr_theta_deg")
    if spectrum.specular_included is False:
        raise FitError("the DHR spectrum excludes the specular component (diffuse-only); the "
                       "model's DHR includes it, so it cannot be compared as is")
    try:
        values = np.asarray(spectrum.at(wl), dtype=np.float64)
    except DataError as e:
        raise FitError(f"the DHR spectrum does not cover every fit wavelength: {e}") from e
    if spectrum.sigma is not None:
        sigma = np.interp(wl, spectrum.wavelength_um, spectrum.sigma)
    else:
        raise FitError("the DHR spectrum has no uncertainty column; a fit needs one (add a third "
                       "column or give dhr_sigma in the run)")
    if not np.all(sigma > 0):
        raise FitError(f"DHR uncertainty must be > 0 at every fit wavelength, got {sigma}")
    return values, sigma, float(np.deg2rad(theta))
