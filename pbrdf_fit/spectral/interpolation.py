"""Spectral interpolation between reference wavelengths (DESIGN §6, paper Table 1).

Parameters are fitted at reference wavelengths λ1 < … < λm; a sphere measures DHR_lab(λ) densely at
one incidence θ_lab. With t the linear weight of λ between its bracketing references λk ≤ λ ≤ λk+1,
F_s the first-surface (specular) term and F_b the bulk terms at the reference parameters:

* **I**   F(λ) = (1 − t) F(λk) + t F(λk+1)                         (no gain)
* **II**  F(λ) = F̄_s(λ) + g_B(λ) F̄_b(λ),   g_B = (DHR_lab − D̄_s) / D̄_b      (bulk gain)
* **III** F(λ) = g(λ) [F̄_s(λ) + F̄_b(λ)],   g = DHR_lab / (D̄_s + D̄_b)           (total gain)

where F̄ is the (1 − t, t) interpolation of a term and D̄ its DHR at θ_lab (DHR is linear in F, so
D̄ interpolates the same way). When the sphere excludes the specular component the gains match the
bulk part only: g_B = DHR_lab / D̄_b and g = DHR_lab / D̄_b. II and III thus reproduce DHR_lab(θ_lab, λ)
exactly on the spectrum's grid; I reproduces each reference BRDF exactly.

Nothing extrapolates: wavelengths outside [λ1, λm] (or outside the DHR spectrum for II/III) raise a
:class:`~pbrdf_fit.errors.ModelError`. A negative gain is reported; ``negative_gain="clamp"`` sets it
to 0 (as DIRSIG does) and ``"fail"`` raises — the choice is recorded on the result.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ModelError
from ..hemisphere.dhr import hemispherical_reflectance
from ..hemisphere.emissivity import emissivity_from_first_row
from ..models.pbrdf import Model, mueller_brdf
from ..registry import Registry

__all__ = ["APPROACHES", "InterpolatedMaterial", "interpolate", "split_terms", "NEGATIVE_GAIN"]

NEGATIVE_GAIN = ("clamp", "fail")
SURFACE_TERMS = ("specular",)


def split_terms(model: Model):
    """(first-surface sub-model or None, bulk sub-model or None) of ``model``."""
    surf = tuple(t for t in model.terms if t.name in SURFACE_TERMS)
    bulk = tuple(t for t in model.terms if t.name not in SURFACE_TERMS)
    return (Model(f"{model.name}:surface", surf) if surf else None,
            Model(f"{model.name}:bulk", bulk) if bulk else None)


def _subset(model, params):
    return {k: v for k, v in params.items() if k in model.parameter_names}


@dataclass(frozen=True)
class Approach:
    """One spectral-interpolation approach: how interpolated terms combine with a gain, and how
    the gain is solved from the sphere. Subclasses override :meth:`combine` and :meth:`gain`."""

    name: str
    doc: str
    needs_gain = False   # whether the approach solves a gain from a DHR spectrum
    needs_bulk = False   # whether that gain multiplies the bulk term alone

    @property
    def min_references(self) -> int:
        """Fit (reference) wavelengths the approach needs: a gain is solved over a range of
        them, so 2 for a gain approach, 1 otherwise."""
        return 2 if self.needs_gain else 1

    def combine(self, s, b, g):
        """The material from interpolated surface ``s`` and bulk ``b`` values and gain ``g``
        (broadcast against them); ``s`` or ``b`` may be 0 for a model without that part."""
        return s + b

    def gain(self, lab, s, b, specular):
        """The raw gain that makes the material's DHR at θ_lab equal ``lab``; ``s``, ``b`` are
        the interpolated surface and bulk DHR there, ``specular`` whether the sphere includes
        the specular component."""
        return None


@dataclass(frozen=True)
class _BulkGain(Approach):
    needs_gain = True
    needs_bulk = True

    def combine(self, s, b, g):
        return s + g * b

    def gain(self, lab, s, b, specular):
        return ((lab - s) if specular else lab) / b


@dataclass(frozen=True)
class _TotalGain(Approach):
    needs_gain = True

    def combine(self, s, b, g):
        return g * (s + b)

    def gain(self, lab, s, b, specular):
        return lab / ((s + b) if specular else b)


APPROACHES: Registry[Approach] = Registry("spectral interpolation approach")
APPROACHES.register("I", Approach("I", "linear interpolation of the modelled BRDF"))
APPROACHES.register("II", _BulkGain("II", "interpolated first surface + bulk gain matching the sphere DHR"))
APPROACHES.register("III", _TotalGain("III", "interpolated BRDF times one gain matching the sphere DHR"))


@dataclass
class InterpolatedMaterial:
    """A model usable at any λ in [λ1, λm]: reference parameters, approach and gains."""

    approach: str
    model: Model
    reference_wavelengths: np.ndarray
    reference_params: dict
    gain_wavelengths: np.ndarray | None = None
    gain: np.ndarray | None = None
    raw_gain: np.ndarray | None = None
    theta_lab_deg: float | None = None
    specular_included: bool | None = None
    negative_gain_policy: str = "clamp"
    negative_gain: dict = field(default_factory=dict)
    # the reference integrals per (θ grid, rtol): a cache, never serialized or compared
    _row_cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    # ------------------------------------------------------------------ weights
    def weights(self, wavelength):
        """(bracketing reference index k, linear weight t) of each wavelength; raises outside
        [λ1, λm] (no extrapolation)."""
        lam = np.asarray(wavelength, dtype=np.float64)
        ref = self.reference_wavelengths
        if np.any(~np.isfinite(lam)) or np.any(lam < ref[0] - 1e-12) or np.any(lam > ref[-1] + 1e-12):
            bad = lam[(lam < ref[0] - 1e-12) | (lam > ref[-1] + 1e-12) | ~np.isfinite(lam)]
            raise ModelError(f"wavelength {float(np.ravel(bad)[0])!r} µm is outside the reference range "
                             f"[{ref[0]:g}, {ref[-1]:g}] µm; approach {self.approach} does not "
                             "extrapolate")
        if ref.size == 1:
            return np.zeros(lam.shape, int), np.zeros(lam.shape)
        k = np.clip(np.searchsorted(ref, lam, side="right") - 1, 0, ref.size - 2)
        t = (lam - ref[k]) / (ref[k + 1] - ref[k])
        return k, np.clip(t, 0.0, 1.0)

    def gain_at(self, wavelength):
        """The gain at ``wavelength`` (1 for approach I); linear between the spectrum's points."""
        lam = np.asarray(wavelength, dtype=np.float64)
        if self.gain is None:
            return np.ones(lam.shape)
        gw = self.gain_wavelengths
        if np.any(lam < gw[0] - 1e-12) or np.any(lam > gw[-1] + 1e-12):
            raise ModelError(f"wavelength outside the DHR spectrum [{gw[0]:g}, {gw[-1]:g}] µm on "
                             "which the gains are defined; no extrapolation")
        return np.interp(lam, gw, self.gain)

    def interp(self, a, wavelength):
        """(1 − t, t) interpolation of per-reference values ``a`` (m, ...) → (n_λ, ...)."""
        if a is None:
            return 0.0
        k, t = self.weights(wavelength)
        a = np.asarray(a)
        lo, hi = a[k], a[np.minimum(k + 1, self.reference_wavelengths.size - 1)]
        tt = t.reshape(t.shape + (1,) * (a.ndim - 1))
        return (1.0 - tt) * lo + tt * hi

    def _combine(self, surf_k, bulk_k, wavelength):
        """Combine per-reference term values (m, ...) into the material at ``wavelength``."""
        s, b = self.interp(surf_k, wavelength), self.interp(bulk_k, wavelength)
        g = self.gain_at(wavelength)
        gg = g.reshape(g.shape + (1,) * (np.ndim(s if surf_k is not None else b) - g.ndim))
        return APPROACHES[self.approach].combine(s, b, gg)

    # ------------------------------------------------------------------ evaluation
    def first_row(self, theta_deg, wavelengths, rtol=1e-6):
        """r_j (n_θ, n_λ, 4) on a θ × λ grid, from term-wise adaptive integrals at the references.

        The integrals at the references do not depend on λ; they are kept per (θ grid, rtol), so
        a check, a report map and a scene on the same θ grid integrate once.
        """
        parts, err = self._reference_rows(theta_deg, rtol)
        lam = np.asarray(wavelengths, dtype=np.float64)
        r = self._combine(parts[0], parts[1], lam)          # (n_λ, n_θ, 4)
        return np.swapaxes(r, 0, 1), err

    def emissivity(self, theta_deg, wavelengths, rtol=1e-6):
        """Stokes emissivity e (n_θ, n_λ, 4) by Kirchhoff from :meth:`first_row`, and its error."""
        r, err = self.first_row(theta_deg, wavelengths, rtol=rtol)
        return np.asarray(emissivity_from_first_row(r)), err

    def has_rows(self, theta_deg, rtol) -> bool:
        """Whether the reference integrals for this θ grid and ``rtol`` are already kept (as that
        grid or within a larger one)."""
        return self._kept_rows(np.asarray(theta_deg, dtype=np.float64), float(rtol)) is not None

    def _kept_rows(self, th_deg, rtol):
        """(parts, error per angle) of a θ grid at ``rtol`` from the store: the grid itself, or
        the angles picked out of a kept grid holding every one of them (each point climbs its own
        order ladder, so its value does not depend on the batch it was integrated in: the export's
        91 angles are the suitability grid's less 89.5°, integrated once). None when not kept."""
        hit = self._row_cache.get((th_deg.tobytes(), rtol))
        if hit is not None:
            return hit
        for (grid_bytes, kept_rtol), (parts, err) in self._row_cache.items():
            if kept_rtol != rtol:
                continue
            index = {t: i for i, t in enumerate(np.frombuffer(grid_bytes, dtype=np.float64).tolist())}
            pos = [index.get(t) for t in th_deg.ravel().tolist()]
            if None not in pos:
                return [None if a is None else a[:, pos] for a in parts], err[pos]
        return None

    def share_reference_integrals(self, other: "InterpolatedMaterial") -> None:
        """Keep the reference integrals in ``other``'s store: they depend on the model, the
        reference wavelengths and parameters, never on the approach or the gains, so materials
        of one fit under different approaches integrate each (θ grid, rtol) once."""
        same = (self.model == other.model
                and np.array_equal(self.reference_wavelengths, other.reference_wavelengths)
                and self.reference_params.keys() == other.reference_params.keys()
                and all(np.array_equal(self.reference_params[k], other.reference_params[k])
                        for k in self.reference_params))
        if not same:
            raise ModelError("reference integrals are shared only between materials of the same "
                             "model, reference wavelengths and parameters")
        self._row_cache = other._row_cache

    def _reference_rows(self, theta_deg, rtol):
        """(parts (m, n_θ, 4) per term group, the largest error estimate) at the references."""
        th_deg = np.asarray(theta_deg, dtype=np.float64)
        kept = self._kept_rows(th_deg, float(rtol))
        if kept is None:
            kept = self._integrate_rows(th_deg, float(rtol))
        parts, err = kept
        return parts, float(np.max(err, initial=0.0))

    def _integrate_rows(self, th_deg, rtol):
        th = np.radians(th_deg)
        surf, bulk = split_terms(self.model)
        parts, err = [], np.zeros(th_deg.shape)
        for sub in (surf, bulk):
            if sub is None:
                parts.append(None)
                continue
            p = {k: np.asarray(v, float)[:, None] for k, v in _subset(sub, self.reference_params).items()}
            res = hemispherical_reflectance(sub, p, th[None, :], self.reference_wavelengths[:, None],
                                            rtol=rtol)
            parts.append(np.asarray(res.value))          # (m, n_θ, 4)
            err = np.maximum(err, np.max(np.asarray(res.error), axis=(0, 2)))
        cache = self._row_cache
        if len(cache) >= 16:
            cache.pop(next(iter(cache)))
        cache[(th_deg.tobytes(), rtol)] = (parts, err)
        return parts, err

    def mueller(self, theta_i, theta_r, phi, wavelength, part=None):
        """Mueller BRDF (n, 4, 4) of the interpolated material at 1-D arrays of geometry and λ.

        ``part="surface"`` or ``"bulk"`` returns only that part (with its gain): the glint alone.
        """
        if part not in (None, "surface", "bulk"):
            raise ModelError(f"part = {part!r}; allowed None, 'surface', 'bulk'")
        lam = np.atleast_1d(np.asarray(wavelength, dtype=np.float64))
        surf, bulk = self.part_values(
            lambda sub, p, wl: np.asarray(mueller_brdf(sub, p, theta_i, theta_r, phi, wl))
            * np.ones(lam.shape + (1, 1)), part)
        return self.combine_parts(surf, bulk, lam)

    def part_values(self, evaluate, part=None):
        """[surface, bulk]: ``evaluate(part_model, params, λ)`` at each reference wavelength λ
        (scalar parameters there), stacked (m, ...) — what :meth:`combine_parts` takes; None for
        a part the model lacks, or other than ``part`` when given."""
        out = []
        for name, sub in zip(("surface", "bulk"), split_terms(self.model), strict=True):
            if sub is None or (part is not None and part != name):
                out.append(None)
                continue
            p = _subset(sub, self.reference_params)
            out.append(np.stack([np.asarray(evaluate(sub, {k: float(v[j]) for k, v in p.items()},
                                                     float(wl)), dtype=np.float64)
                                 for j, wl in enumerate(self.reference_wavelengths)]))
        return out

    def combine_parts(self, surf, bulk, wavelength):
        """The material at ``wavelength`` (n,) from its parts' values at the reference
        wavelengths, ``surf`` and ``bulk`` (m, n, ...) — any per-geometry quantity linear in the
        BRDF (the Mueller matrix, one of its columns) — or None for a part the model lacks:
        linear in λ between the bracketing reference wavelengths, then the approach's gain."""
        lam = np.asarray(wavelength, dtype=np.float64)
        k, t = self.weights(lam)
        idx = np.arange(lam.size)
        m = self.reference_wavelengths.size

        def column(v, a):   # (n,) against a (n, ...)
            return v.reshape((-1,) + (1,) * (a.ndim - 1))

        def pick(a):
            if a is None:
                return 0.0
            lo, hi = a[k, idx], a[np.minimum(k + 1, m - 1), idx]
            return column(1.0 - t, lo) * lo + column(t, hi) * hi

        s, b = pick(surf), pick(bulk)
        shape = next(a for a in (surf, bulk) if a is not None)[0]
        return APPROACHES[self.approach].combine(s, b, column(self.gain_at(lam), shape))

    @classmethod
    def from_dict(cls, d, model) -> "InterpolatedMaterial":
        """The inverse of :meth:`to_dict` (``model`` is the :class:`Model` it was built with)."""
        try:
            arr = lambda k: None if d.get(k) is None else np.asarray(d[k], dtype=np.float64)  # noqa: E731
            return cls(approach=APPROACHES.get_checked(d["approach"]).name, model=model,
                       reference_wavelengths=arr("reference_wavelengths_um"),
                       reference_params={k: np.asarray(v, dtype=np.float64)
                                         for k, v in d["reference_params"].items()},
                       gain_wavelengths=arr("gain_wavelengths_um"), gain=arr("gain"),
                       theta_lab_deg=d.get("theta_lab_deg"), specular_included=d.get("specular_included"),
                       negative_gain_policy=d.get("negative_gain_policy", "clamp"),
                       negative_gain=dict(d.get("negative_gain") or {}))
        except KeyError as e:
            raise ModelError(f"interpolated material: missing key {e.args[0]!r}") from e

    def to_dict(self) -> dict:
        return {"approach": self.approach, "reference_wavelengths_um": self.reference_wavelengths.tolist(),
                "reference_params": {k: np.asarray(v).tolist() for k, v in self.reference_params.items()},
                "gain_wavelengths_um": None if self.gain_wavelengths is None else self.gain_wavelengths.tolist(),
                "gain": None if self.gain is None else self.gain.tolist(),
                "theta_lab_deg": self.theta_lab_deg, "specular_included": self.specular_included,
                "negative_gain_policy": self.negative_gain_policy, "negative_gain": self.negative_gain}


def interpolate(model, reference_wavelengths, reference_params, approach="II", dhr=None,
                theta_lab_deg=None, negative_gain="clamp", rtol=1e-8) -> InterpolatedMaterial:
    """Build an :class:`InterpolatedMaterial` with one of :data:`APPROACHES`.

    Parameters
    ----------
    reference_wavelengths : (m,) µm, increasing
    reference_params : mapping name -> (m,) fitted values
    dhr : DHRSpectrum
        Needed by II and III: the gains are solved on its wavelength grid inside [λ1, λm].
    theta_lab_deg : float, optional
        Defaults to the spectrum's recorded incidence angle.
    """
    appr = APPROACHES.get_checked(approach)
    if negative_gain not in NEGATIVE_GAIN:
        raise ModelError(f"negative_gain = {negative_gain!r}; allowed: {NEGATIVE_GAIN}")
    ref = np.asarray(reference_wavelengths, dtype=np.float64)
    if ref.ndim != 1 or ref.size == 0 or np.any(np.diff(ref) <= 0):
        raise ModelError(f"reference wavelengths must increase strictly, got {ref.tolist()}")
    params = {k: np.broadcast_to(np.asarray(v, float), ref.shape).copy() for k, v in reference_params.items()}
    mat = InterpolatedMaterial(approach, model, ref, params, negative_gain_policy=negative_gain)
    if not appr.needs_gain:
        return mat
    if dhr is None:
        raise ModelError(f"approach {approach} needs the sphere DHR spectrum (dhr=)")
    theta = dhr.theta_i_deg if theta_lab_deg is None else theta_lab_deg
    if theta is None:
        raise ModelError("the DHR spectrum does not record its incidence angle: pass theta_lab_deg")
    lam = dhr.wavelength_um
    inside = (lam >= ref[0] - 1e-12) & (lam <= ref[-1] + 1e-12)
    grid = np.unique(np.concatenate([lam[inside], ref[(ref >= lam[0]) & (ref <= lam[-1])]]))
    if grid.size < 2 or grid[0] > ref[0] + 1e-12 or grid[-1] < ref[-1] - 1e-12:
        raise ModelError(f"the DHR spectrum [{lam[0]:g}, {lam[-1]:g}] µm does not cover the reference "
                         f"range [{ref[0]:g}, {ref[-1]:g}] µm; gains cannot be solved without extrapolation")
    lab = np.asarray(dhr.at(grid))
    surf, bulk = split_terms(model)
    d = {}
    for name, sub in (("surface", surf), ("bulk", bulk)):
        if sub is None:
            d[name] = np.zeros(ref.size)
            continue
        res = hemispherical_reflectance(sub, _subset(sub, params), np.radians(theta), ref, rtol=rtol)
        d[name] = np.asarray(res.value)[..., 0] * np.ones(ref.size)
    specular = dhr.specular_included is not False
    mat.gain_wavelengths, mat.theta_lab_deg, mat.specular_included = grid, float(theta), specular
    s, b = mat.interp(d["surface"], grid), mat.interp(d["bulk"], grid)
    if appr.needs_bulk and bulk is None:
        raise ModelError(f"approach {approach} needs a bulk term; model {model.name!r} has only "
                         f"{[t.name for t in model.terms]}")
    raw = appr.gain(lab, s, b, specular)
    neg = raw < 0
    mat.negative_gain = {"count": int(neg.sum()), "min": float(raw.min()),
                         "wavelengths_um": grid[neg][:20].tolist()}
    if neg.any() and negative_gain == "fail":
        raise ModelError(f"approach {approach}: the gain is negative at {int(neg.sum())} wavelengths "
                         f"(min {raw.min():.4g} at {grid[np.argmin(raw)]:g} µm): the first surface "
                         "alone exceeds the sphere DHR there")
    mat.raw_gain = raw
    mat.gain = np.where(neg, 0.0, raw)
    return mat
