"""One adapter for the two kinds of material a scene can render, so the renderer has one code path.

* an :class:`~pbrdf_fit.spectral.interpolation.InterpolatedMaterial` (any λ in its range);
* a ``(model, params)`` pair: ``params`` values are scalars (the same parameters at every
  wavelength of the scene, i.e. a spectrally flat material) or arrays of shape ``(n_λ,)`` giving
  the parameters at each of the scene's wavelengths.

The adapter exposes only the two things a scene ever needs — the first-row table r_j(θ) and the
first column F_j0 of the Mueller BRDF at given geometries, for several of the scene's wavelengths
at once — and counts its work in the renderer's ``counts`` dict where it is done
(``brdf_evaluations``: one per geometry and scene wavelength). An interpolated material evaluates
its reference wavelengths once for all the wavelengths of a call (the interpolation is linear in
the BRDF), a spectrally flat ``(model, params)`` material once for all of them. An adapter keeps
the tables it has built (per θ grid, λ grid and accuracy): pass the same adapter
(``as_scene_material(...)``) to several renders of one geometry — S0 and Stokes, with and without
sun — and the table is integrated once (later renders count no ``table_integrals``).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import ModelError
from ..hemisphere.dhr import hemispherical_reflectance
from ..models.pbrdf import Model, validate_params
from ..spectral.interpolation import InterpolatedMaterial, split_terms

__all__ = ["SceneMaterial", "as_scene_material"]


@partial(jax.jit, static_argnums=(0, 5))
def _first_column(model, params, theta_i, theta_r, phi, s0_only):
    """F_j0 (n, 4), or F00 (n, 1) for ``s0_only``: under jit only the returned elements are
    computed (XLA drops the unused Mueller elements)."""
    comps = model.components(params, theta_i, theta_r, phi)
    shape = jnp.shape(theta_i)
    rows = (0,) if s0_only else (0, 1, 2, 3)
    return jnp.stack([jnp.broadcast_to(comps.get((j, 0), jnp.zeros(shape)), shape)
                      for j in rows], -1)


class SceneMaterial:
    """Adapter: ``first_row`` tables and ``first_column`` evaluations of a material.

    Build it with :func:`as_scene_material`.
    """

    def __init__(self, label: str):
        self.label = label
        self._tables: dict = {}

    def check_wavelengths(self, wavelengths) -> None:
        """Raise ModelError if this adapter cannot serve ``wavelengths`` (µm)."""

    def cached_first_row(self, theta, wavelengths, counts, rtol=1e-6, order=None):
        """:meth:`first_row`, reusing a table built before for the same grids and accuracy."""
        theta = np.asarray(theta, dtype=np.float64)
        lam = np.asarray(wavelengths, dtype=np.float64)
        key = (theta.tobytes(), lam.tobytes(), float(rtol), order)
        if key not in self._tables:
            if len(self._tables) >= 8:
                self._tables.pop(next(iter(self._tables)))
            self._tables[key] = self.first_row(theta, lam, counts, rtol=rtol, order=order)
        r, err = self._tables[key]
        return r.copy(), err

    def first_row(self, theta, wavelengths, counts, rtol=1e-6, order=None):
        """r_j (n_θ, n_λ, 4) at θ (radians) and λ (µm) and the largest error estimate."""
        raise NotImplementedError

    def first_columns(self, theta_i, theta_r, phi, ks, wavelengths, s0_only, counts):
        """F_j0 (n_λ, n, 4) — or F00 (n_λ, n, 1) for ``s0_only`` — at 1-D geometry arrays (n,)
        and the scene wavelengths ``wavelengths`` (n_λ,), whose indices in the scene are ``ks``."""
        raise NotImplementedError


class _ModelMaterial(SceneMaterial):
    def __init__(self, model: Model, params, wavelengths):
        super().__init__(model.name)
        p = validate_params(model, params)
        n = len(wavelengths)
        out = {}
        for name, v in p.items():
            a = np.asarray(v, dtype=np.float64)
            if a.ndim == 0 or a.shape == (n,):
                out[name] = a
            else:
                raise ModelError(f"parameter {name!r} has shape {a.shape}; allowed a scalar (the "
                                 f"same value at every wavelength) or shape ({n},), one value per "
                                 f"scene wavelength {list(wavelengths)}")
        self.model, self.params, self.n_lambda = model, out, n
        self.flat = all(a.ndim == 0 for a in out.values())

    def check_wavelengths(self, wavelengths) -> None:
        if not self.flat and len(wavelengths) != self.n_lambda:
            raise ModelError(f"this material holds parameters for {self.n_lambda} wavelengths; the "
                             f"scene has {len(wavelengths)}")

    def first_row(self, theta, wavelengths, counts, rtol=1e-6, order=None):
        theta = np.asarray(theta, dtype=np.float64)
        lam = np.asarray(wavelengths, dtype=np.float64)
        if self.flat:   # the model depends on λ only through its parameters: one table serves all
            res = hemispherical_reflectance(self.model, self.params, theta, float(lam[0]),
                                            rtol=rtol, order=order)
            r = np.broadcast_to(np.asarray(res.value)[:, None, :], (theta.size, lam.size, 4))
            counts["table_integrals"] += theta.size
        else:
            p = {k: (v[:, None] if v.ndim else v) for k, v in self.params.items()}
            res = hemispherical_reflectance(self.model, p, theta[None, :], lam[:, None],
                                            rtol=rtol, order=order)
            r = np.swapaxes(np.asarray(res.value), 0, 1)
            counts["table_integrals"] += theta.size * lam.size
        return np.array(r, dtype=np.float64), float(np.max(np.asarray(res.error)))

    def first_columns(self, theta_i, theta_r, phi, ks, wavelengths, s0_only, counts):
        angles = tuple(jnp.asarray(a) for a in (theta_i, theta_r, phi))
        nl = len(ks)

        def at(k):
            p = {name: jnp.asarray(v if v.ndim == 0 else v[k]) for name, v in self.params.items()}
            return np.asarray(_first_column(self.model, p, *angles, bool(s0_only)), dtype=np.float64)

        counts["brdf_evaluations"] += int(np.size(theta_i)) * nl
        if self.flat:       # the same parameters at every wavelength: one evaluation serves all
            return np.broadcast_to(at(0), (nl,) + np.shape(theta_i) + (1 if s0_only else 4,))
        return np.stack([at(k) for k in ks])


class _InterpolatedMaterial(SceneMaterial):
    def __init__(self, material: InterpolatedMaterial, wavelengths):
        super().__init__(f"{material.model.name} (approach {material.approach})")
        self.material = material
        self.check_wavelengths(wavelengths)

    def check_wavelengths(self, wavelengths) -> None:
        self.material.weights(np.asarray(wavelengths, dtype=np.float64))  # raises outside range

    def first_row(self, theta, wavelengths, counts, rtol=1e-6, order=None):
        if order is not None:
            raise ModelError(f"order = {order!r}: an InterpolatedMaterial integrates its tables "
                             "adaptively; pass rtol instead (order=None)")
        theta_deg = np.degrees(np.asarray(theta, dtype=np.float64))
        # InterpolatedMaterial keeps its reference integrals per (θ grid, rtol): a repeat costs
        # nothing and is not counted
        cached = self.material.has_rows(theta_deg, rtol)
        r, err = self.material.first_row(theta_deg, wavelengths, rtol=rtol)
        if not cached:
            n_sub = sum(s is not None for s in split_terms(self.material.model))
            counts["table_integrals"] += (theta_deg.size * n_sub
                                          * self.material.reference_wavelengths.size)
        return np.asarray(r, dtype=np.float64), float(err)

    def first_columns(self, theta_i, theta_r, phi, ks, wavelengths, s0_only, counts):
        mat, n = self.material, int(np.size(theta_i))
        angles = tuple(jnp.asarray(a) for a in (theta_i, theta_r, phi))
        # each part's first column at each reference wavelength, once for all ``wavelengths``
        surf, bulk = mat.part_values(lambda sub, p, wl: _first_column(
            sub, {k: jnp.asarray(v) for k, v in p.items()}, *angles, bool(s0_only)))
        counts["brdf_evaluations"] += n * len(wavelengths)
        return np.stack([mat.combine_parts(surf, bulk, np.full(n, float(lam))) for lam in wavelengths])


def as_scene_material(material, wavelengths) -> SceneMaterial:
    """Wrap an ``InterpolatedMaterial`` or a ``(model, params)`` pair for the scene wavelengths.

    Raises
    ------
    ModelError
        Anything else; parameters of the wrong shape; wavelengths outside an interpolated
        material's range (no extrapolation).
    """
    if isinstance(material, SceneMaterial):
        material.check_wavelengths(list(wavelengths))
        return material
    if isinstance(material, InterpolatedMaterial):
        return _InterpolatedMaterial(material, wavelengths)
    if (isinstance(material, tuple) and len(material) == 2 and isinstance(material[0], Model)):
        return _ModelMaterial(material[0], material[1], list(wavelengths))
    raise ModelError(f"material must be an InterpolatedMaterial or a (model, params) pair with a "
                     f"pbrdf_fit Model, got {type(material).__name__}")
