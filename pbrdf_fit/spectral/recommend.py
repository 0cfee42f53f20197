"""Suitability of an interpolated material and the choice among approaches I, II, III.

:func:`check_material` runs T2 (0 ≤ DHR, r0 + |r⃗| ≤ 1) and T3 (e0 > 0, DoLP ≤ 1) on a θ × λ grid of
the *interpolated* material, plus its agreement with the sphere spectrum at θ_lab (a χ² per point
with the sphere's σ). :func:`recommend` does that for every approach and picks one by a stated rule:
first the approaches that pass T2 and T3 without negative gains, then the best sphere agreement
(χ²/n); approaches within χ²/n ≤ 1 of each other count as equal and the simpler one wins
(I, then II, then III). The reasons — which tests the others fail, by how much, where — come back
with the choice.
"""

from __future__ import annotations

import numpy as np

from ..checks.suitability import (DEFAULT_THETA_DEG, SuitabilityReport, dolp_of_rows, refine_worst,
                                  t2_score, t2_scores, t3_score)
from ..errors import ModelError
from .interpolation import APPROACHES, interpolate

__all__ = ["check_material", "recommend"]

_TABLE_INTEGRATION = {"rule": "adaptive (per term, at the references)", "order": 0, "converged": True}


def check_material(material, dhr=None, theta_deg=None, wavelengths=None, tol=1e-6, rtol=1e-6,
                   refine=True):
    """(SuitabilityReport with T2, T3; sphere agreement dict) of an interpolated material.

    With ``refine`` the worst grid angle of T2 and of T3 is refined between its neighbours (41
    points at its wavelength), so the verdict is not limited to the grid spacing."""
    theta_deg = DEFAULT_THETA_DEG if theta_deg is None else np.asarray(theta_deg, float)
    ref = material.reference_wavelengths
    if wavelengths is None:
        wavelengths = material.gain_wavelengths if material.gain_wavelengths is not None else \
            np.linspace(ref[0], ref[-1], 64)
    wl = np.asarray(wavelengths, dtype=np.float64)
    r, err = material.first_row(theta_deg, wl, rtol=rtol)
    refined = {"T2": None, "T3": None}
    if refine and theta_deg.size > 1:
        for code, score in (("T2", t2_scores), ("T3", dolp_of_rows)):
            s = score(r)
            s = np.where(np.isfinite(s), s, np.inf)
            it, il = np.unravel_index(int(np.argmax(s)), s.shape)
            if np.isfinite(s[it, il]):
                refined[code] = refine_worst(theta_deg, it, lambda local, il=il, score=score: score(
                    material.first_row(local, wl[il:il + 1], rtol=rtol)[0])[:, 0])
    t2 = t2_score(r, np.full(r.shape, err), theta_deg, wl, tol, refined["T2"],
                  integration=_TABLE_INTEGRATION)
    t3 = t3_score(r, np.full(r.shape, err), theta_deg, wl, tol, refined["T3"],
                  integration=_TABLE_INTEGRATION)
    agreement = None
    if dhr is not None:
        theta_lab = material.theta_lab_deg if material.theta_lab_deg is not None else dhr.theta_i_deg
        if theta_lab is None:
            raise ModelError("sphere agreement needs the spectrum's incidence angle")
        lam = dhr.wavelength_um
        lam = lam[(lam >= ref[0]) & (lam <= ref[-1])]
        if lam.size == 0:
            # one reference wavelength (or a range between two sphere samples): compare at the
            # references themselves, where the sphere is interpolated linearly
            lam = ref[(ref >= dhr.wavelength_um[0]) & (ref <= dhr.wavelength_um[-1])]
        if lam.size == 0:
            raise ModelError(f"the sphere spectrum [{dhr.wavelength_um[0]:g}, "
                             f"{dhr.wavelength_um[-1]:g}] µm does not reach the material's "
                             f"wavelengths {ref.tolist()} µm; no sphere agreement can be computed")
        rl, _ = material.first_row([theta_lab], lam, rtol=rtol)
        model = rl[0, :, 0]
        lab = np.asarray(dhr.at(lam))
        sig = np.interp(lam, dhr.wavelength_um, dhr.sigma) if dhr.sigma is not None else np.full(lam.size, 0.01)
        z = (model - lab) / sig
        i = int(np.argmax(np.abs(z)))
        agreement = {"chi2_per_point": float(np.mean(z**2)), "max_abs_z": float(np.abs(z[i])),
                     "worst_wavelength_um": float(lam[i]), "max_abs_diff": float(np.max(np.abs(model - lab))),
                     "n": int(lam.size), "theta_lab_deg": float(theta_lab)}
    return SuitabilityReport([t2, t3]), agreement


def recommend(model, reference_wavelengths, reference_params, dhr, theta_lab_deg=None,
              theta_deg=None, approaches=("I", "II", "III"), negative_gain="clamp",
              rtol=1e-6) -> dict:
    """Evaluate each approach and recommend one (see the module docstring for the rule).

    With a single reference wavelength only approach I is defined (II and III solve gains over a
    range of wavelengths), so it is the only candidate and the reasons say so.
    """
    rows = {}
    n_ref = np.size(reference_wavelengths)
    for name in approaches:
        APPROACHES.get_checked(name)
    undefined = [a for a in approaches if n_ref < APPROACHES[a].min_references]
    approaches = tuple(a for a in approaches if a not in undefined)
    first = None
    for name in approaches:
        mat = interpolate(model, reference_wavelengths, reference_params, name, dhr=dhr,
                          theta_lab_deg=theta_lab_deg or dhr.theta_i_deg, negative_gain=negative_gain)
        if first is None:
            first = mat
        else:                   # the approaches share the reference integrals of their checks
            mat.share_reference_integrals(first)
        if mat.theta_lab_deg is None:
            mat.theta_lab_deg = theta_lab_deg or dhr.theta_i_deg
        report, agree = check_material(mat, dhr, theta_deg, rtol=rtol)
        neg = mat.negative_gain.get("count", 0)
        fails = [f"{t.name.split()[0]} worst {t.worst_value:.4g} at θ = {t.worst_theta_deg:.2f}°, "
                 f"λ = {t.worst_wavelength_um:g} µm" for t in report.results if not t.passed]
        if neg:
            fails.append(f"negative gain at {neg} wavelengths (min {mat.negative_gain['min']:.3g})")
        rows[name] = {"material": mat, "report": report, "agreement": agree, "failures": fails,
                      "ok": not fails}
    order = {n: i for i, n in enumerate(("I", "II", "III"))}
    ok = [n for n in approaches if rows[n]["ok"]]
    pool = ok or list(approaches)
    best_chi = min(rows[n]["agreement"]["chi2_per_point"] for n in pool)
    tied = [n for n in pool if rows[n]["agreement"]["chi2_per_point"] <= best_chi + 1.0]
    choice = min(tied, key=lambda n: order[n])
    reasons = []
    for n in approaches:
        a = rows[n]["agreement"]
        state = "passes T2/T3" if rows[n]["ok"] else "fails: " + "; ".join(rows[n]["failures"])
        reasons.append(f"{n}: {state}; sphere χ²/n = {a['chi2_per_point']:.3g} "
                       f"(max |Δ| {a['max_abs_diff']:.3g} at {a['worst_wavelength_um']:g} µm)")
    if undefined:
        reasons.append(f"{', '.join(undefined)}: not defined for {n_ref} fit wavelength(s) "
                       f"({', '.join(f'{float(w):g}' for w in np.ravel(reference_wavelengths))} µm); "
                       "their gains are solved over a wavelength range")
    why = (f"{choice} is recommended: " + ("it passes T2 and T3" if rows[choice]["ok"] else
           "no approach passes T2 and T3; it fails least badly") +
           " and agrees with the sphere best (χ²/n within 1 of the best, simplest first).")
    return {"choice": choice, "why": why, "reasons": reasons, "approaches": rows}
