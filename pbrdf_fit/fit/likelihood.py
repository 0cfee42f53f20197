"""Likelihood, physical constraints and the jitted objective of a fit (DESIGN §9).

Residuals
    F00 spans decades: ``f00_residual="log"`` uses r = (log F − log d)/(σ/d) (relative error in
    log space), ``"relative"`` uses r = (F − d)/σ. Normalized elements m_ij = F_ij/F00 use additive
    σ. The sphere DHR at each fit wavelength is a data term (``dhr="data"``), a two-sided constraint
    |DHR − lab| ≤ k σ (``dhr="constraint"``) or ignored (``"none"``). Noise is Gaussian or
    Student-t (``noise="student_t"``, ``nu``) for outliers. Log-likelihoods are normalized densities
    (σ and 2π terms kept), so they can be compared across models.

Constraints (g(u) ≤ 0)
    The polarized-input bound r0 + |r⃗| ≤ 1 on a θ grid at every fit wavelength — hence DHR ≤ 1 and
    emissivity DoLP ≤ 1 — evaluated with a cheap fixed-order quadrature (``rule``, ``order``) plus a
    safety ``margin`` that covers that quadrature's error (measured against the adaptive integral at
    the MAP, :meth:`Objective.calibrate_margin`). The sampler's prior boundary uses a cheaper order
    still (``sampler_order``), whose error (up to ~7e-3) exceeds the margin; it is corrected by its
    own error at the MAP (a control variate: the error varies little across a posterior), so the
    boundary is as conservative as the optimizer's: :meth:`Objective.calibrate_margin` returns that
    error and :meth:`Objective.sampler_density` binds it into the density the sampler uses (the
    objective itself never changes). Results are verified accurately afterwards.

Every function is a pure JAX function of the coordinates ``u`` and a pytree of data arrays
(:meth:`Objective.logpost_fn`, :meth:`Objective.constraints_fn`, with :attr:`Objective.arrays`), jitted
once per model, parameter layout and data shape: new data of the same shape never recompile
(:meth:`Objective.with_data`).
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import gammaln

from .._numerics import safe_denominator
from ..errors import FitError
from ..hemisphere.dhr import first_row_fixed, first_row_fixed_jit, hemispherical_reflectance
from ..hemisphere.emissivity import polarized_bound
from .data import FitData
from .sampler_bound import SAMPLER_ANGLES

__all__ = ["LikelihoodOptions", "Objective", "MarginCalibration", "SamplerDensity", "data_arrays",
           "bound_slots", "BOUND_SLOT_BUCKET", "SAMPLER_CHUNK", "sampler_chunk"]

_LOG_2PI = math.log(2.0 * math.pi)
NOISE = ("gaussian", "student_t")
F00_RESIDUALS = ("log", "relative")
DHR_MODES = ("data", "constraint", "none")


@dataclass(frozen=True)
class LikelihoodOptions:
    """How data and physics enter the objective (see the module docstring)."""

    f00_residual: str = "log"
    noise: str = "gaussian"
    nu: float = 4.0
    use_elements: bool = True
    dhr: str = "data"
    dhr_k_sigma: float = 2.0
    bound: bool = True
    # the bound's starting angles (to T2's last angle); the exchange loop adds where it breaks
    theta_grid_deg: tuple = (0.0, 40.0, 60.0, 70.0, 75.0, 84.0, 88.0, 89.9)
    rule: str = "half_vector"  # accurate to the horizon; product Gauss-Legendre is not (measured)
    order: int = 16            # bound error ~1e-4 on glossy paint / metal (max of 4 cases)
    sampler_order: int = 8     # cheaper prior boundary for emcee: error up to ~7e-3 (measured),
                               # corrected by its error at the MAP (calibrate_margin)
    margin: float = 1e-3
    sampler_angles: str = "active"  # the sampler's bound: angles the posterior reaches, or "all"
    sampler_sigmas: float = 8.0     # an angle is reached within this many Laplace σ of its limit
    continuum: bool = True     # enforce the bound on the continuum: exchange loop (fit/exchange.py)
    max_exchange_rounds: int = 6
    tempering: float = 1.0     # likelihood exponent β (0: the prior alone, e.g. to test a sampler)
    dhr_rule: str = "gauss_legendre"  # the sphere's near-normal incidence: GL is exact enough
    dhr_order: int = 32
    # the sampler's DHR term: the lowest order whose error at the MAP is within this many DHR σ
    # (0 keeps dhr_order); fit/sampler_bound.py:sampler_dhr_order
    sampler_dhr_tol: float = 0.01

    def __post_init__(self):
        for name, value, allowed in (("f00_residual", self.f00_residual, F00_RESIDUALS),
                                     ("noise", self.noise, NOISE), ("dhr", self.dhr, DHR_MODES)):
            if value not in allowed:
                raise FitError(f"likelihood option {name} = {value!r} is not allowed; valid: {allowed}")
        if not self.nu > 0:
            raise FitError(f"likelihood option nu = {self.nu!r} must be > 0")
        if not (self.dhr_k_sigma > 0):
            raise FitError(f"likelihood option dhr_k_sigma = {self.dhr_k_sigma!r} must be > 0")
        if not all(0.0 <= t <= 90.0 for t in self.theta_grid_deg) or not self.theta_grid_deg:
            raise FitError(f"theta_grid_deg = {self.theta_grid_deg!r} must be angles in [0, 90]")
        if not (0.0 <= self.tempering <= 1.0):
            raise FitError(f"tempering = {self.tempering!r} must be in [0, 1]")
        if not (self.margin >= 0):
            raise FitError(f"margin = {self.margin!r} must be >= 0")
        if not (self.sampler_dhr_tol >= 0):
            raise FitError(f"likelihood option sampler_dhr_tol = {self.sampler_dhr_tol!r} must be "
                           ">= 0 (in units of the DHR σ; 0 keeps dhr_order)")
        if self.sampler_angles not in SAMPLER_ANGLES:
            raise FitError(f"likelihood option sampler_angles = {self.sampler_angles!r} is not "
                           f"allowed; valid: {SAMPLER_ANGLES}")
        if isinstance(self.sampler_sigmas, bool) or not isinstance(self.sampler_sigmas, (int, float)) \
                or not self.sampler_sigmas > 0 or not math.isfinite(self.sampler_sigmas):
            raise FitError(f"likelihood option sampler_sigmas = {self.sampler_sigmas!r} must be a "
                           "finite number > 0")
        if not isinstance(self.continuum, bool):
            raise FitError(f"likelihood option continuum = {self.continuum!r}; allowed: true or false")
        if isinstance(self.max_exchange_rounds, bool) or not isinstance(self.max_exchange_rounds, int) \
                or self.max_exchange_rounds < 0:
            raise FitError(f"likelihood option max_exchange_rounds = {self.max_exchange_rounds!r} "
                           "must be an integer >= 0")


def _logdensity(r, log_sigma, opts):
    """Log density of standardized residuals r with scale exp(log_sigma)."""
    if opts.noise == "gaussian":
        return -0.5 * r * r - log_sigma - 0.5 * _LOG_2PI
    nu = opts.nu
    c = gammaln(0.5 * (nu + 1)) - gammaln(0.5 * nu) - 0.5 * math.log(nu * math.pi)
    return c - 0.5 * (nu + 1) * jnp.log1p(r * r / nu) - log_sigma


#: bound angles are padded to a multiple of this many slots (a padding slot is inactive)
BOUND_SLOT_BUCKET = 4


def sampler_chunk(nwalkers: int) -> int:
    """Rows of one compiled sampler-density call for an ensemble of ``nwalkers``: half of it (a
    stretch half-ensemble; a whole one is two calls), rounded up to a multiple of 8, so that 32
    walkers give 16, 16 give 8 and 34 give 24 (not 17 rows padded to 32)."""
    half = (int(nwalkers) + 1) // 2
    return max(8, -(-half // 8) * 8)


#: rows of one compiled sampler-density call when no walker count is given (32 walkers' chunk)
SAMPLER_CHUNK = sampler_chunk(32)
#: rows of one compiled call of the smooth density's gradient (HMC's force)
GRADIENT_CHUNK = 8


def _in_chunks(fn, U, args, chunk, fixed=False):
    """``fn(U[i:i + chunk], *args)`` over the rows of ``U``, its outputs (any pytree of arrays)
    concatenated along the first axis. The last chunk is padded (with its last row) to the
    chunk's shape, so that ``fn`` compiles once (a second shape cost 5 s on the main job); a
    batch smaller than ``chunk`` runs at its own size unless ``fixed`` (then every call has
    ``chunk`` rows: one kernel whatever the batch)."""
    U = np.atleast_2d(np.asarray(U, dtype=np.float64))
    n = len(U)
    c = int(chunk) if fixed else int(min(chunk, n))
    Up = np.concatenate([U, np.repeat(U[-1:], (-n) % c, axis=0)]) if n % c else U
    parts = [jax.tree_util.tree_map(np.asarray, fn(jnp.asarray(Up[i:i + c]), *args))
             for i in range(0, len(Up), c)]
    return jax.tree_util.tree_map(lambda *a: np.concatenate(a)[:n], *parts)


def bound_slots(theta_grid_deg, bucket=BOUND_SLOT_BUCKET) -> dict:
    """The bound's angles as data: ``{"theta": (m,) radians, "active": (m,) 1/0}``, ``m`` the
    number of angles rounded up to a multiple of ``bucket`` (padding repeats the last angle and
    is inactive)."""
    t = np.asarray(theta_grid_deg, dtype=np.float64)
    m = -(-t.size // bucket) * bucket
    theta = np.concatenate([t, np.full(m - t.size, t[-1])])
    return {"theta": jnp.asarray(np.deg2rad(theta)),
            "active": jnp.asarray((np.arange(m) < t.size).astype(np.float64))}


def _grouped_geometry(data: FitData) -> dict:
    """The rows laid out per wavelength, (n_λ, R) with R the most rows of any wavelength (padding
    repeats that wavelength's first row), and ``row_pos``: each row's flat index into it. For
    models whose terms cost much per parameter value (:attr:`Model.parameter_heavy`): they are
    then evaluated with one parameter set per wavelength, not one per row."""
    wl = np.asarray(data.wl_index)
    nl = len(data.wavelengths)
    counts = np.bincount(wl, minlength=nl)
    R = max(int(counts.max()), 1)
    pos = np.zeros(wl.size, dtype=np.int64)
    out = {k: np.zeros((nl, R)) for k in ("g_theta_i", "g_theta_r", "g_phi")}
    for j in range(nl):
        rows = np.flatnonzero(wl == j)
        pos[rows] = j * R + np.arange(rows.size)
        for k, src in (("g_theta_i", data.theta_i), ("g_theta_r", data.theta_r), ("g_phi", data.phi)):
            v = np.asarray(src, float)[rows]
            out[k][j] = np.concatenate([v, np.full(R - rows.size, v[0] if rows.size else 0.0)])
    # the distinct angles of the data (θi and θr together) and each slot's index into them: terms
    # with an ``angle_part`` compute it once per distinct angle and wavelength, not per row
    theta_u, inv = np.unique(np.concatenate([out["g_theta_i"].ravel(), out["g_theta_r"].ravel()]),
                             return_inverse=True)
    n = out["g_theta_i"].size
    return {**{k: jnp.asarray(v) for k, v in out.items()}, "row_pos": jnp.asarray(pos),
            "theta_unique": jnp.asarray(theta_u),
            "g_ui": jnp.asarray(inv[:n].reshape(nl, R)), "g_ur": jnp.asarray(inv[n:].reshape(nl, R))}


def data_arrays(data: FitData) -> dict:
    """The JAX pytree of data arrays that every pure function of an :class:`Objective` takes."""
    a = {k: jnp.asarray(getattr(data, k)) for k in
         ("theta_i", "theta_r", "phi", "wl_index", "f00", "f00_sigma", "m", "m_sigma")}
    a["m_mask"] = jnp.asarray(data.m_mask, dtype=jnp.float64)
    a.update(_grouped_geometry(data))
    if data.dhr is not None:
        a["dhr"], a["dhr_sigma"] = jnp.asarray(data.dhr), jnp.asarray(data.dhr_sigma)
        a["dhr_theta_i"] = jnp.asarray(data.dhr_theta_i)
    return a


@dataclass
class Objective:
    """The jitted log-likelihood, log-posterior, constraints and their gradients of one fit."""

    model: object
    space: object
    data: FitData
    options: LikelihoodOptions = field(default_factory=LikelihoodOptions)
    compile_seconds: dict = field(default_factory=dict)

    def __post_init__(self):
        o = self.options
        if o.f00_residual == "log" and not np.all(self.data.f00 > 0):
            bad = np.flatnonzero(~(self.data.f00 > 0))[:5]
            raise FitError(f"log residuals need F00 > 0, but {np.count_nonzero(~(self.data.f00 > 0))} "
                           f"row(s) have F00 <= 0 (rows {bad.tolist()}); use f00_residual='relative'")
        if o.dhr != "none" and self.data.dhr is None:
            raise FitError(f"likelihood dhr={o.dhr!r} needs a DHR spectrum; give one or set dhr: none")
        if not np.all(self.data.f00_sigma > 0):
            raise FitError("every F00 uncertainty must be > 0")
        self._elements = self.data.element_index() if o.use_elements else []
        self.arrays = data_arrays(self.data)
        self.bound_slots = bound_slots(o.theta_grid_deg)
        self.n_bound = len(self.data.wavelengths) * self.bound_slots["theta"].size if o.bound else 0
        self._build()

    # ------------------------------------------------------------------ pure functions
    def _pointwise(self, u, a):
        p = self.space.params(u)
        return self._pointwise_of(p, self._components(p, a), a)

    def _pointwise_of(self, p, comps, a):
        o = self.options
        f = comps[(0, 0)]
        d, s = a["f00"], a["f00_sigma"]
        if o.f00_residual == "log":
            rel = s / d
            # floor 1e-200 (was 1e-300; stability sweep, issue #9): the reverse-mode cotangent
            # r/(rel·f) reached ~1e305 at f ~ 1e-300 and overflowed to inf when multiplied by
            # ∂f/∂σ of a narrow lobe; below the floor the log residual is flat (zero gradient)
            r = (jnp.log(jnp.maximum(f, 1e-200)) - jnp.log(d)) / rel
            out = {"f00": _logdensity(r, jnp.log(rel), o)}
        else:
            out = {"f00": _logdensity((f - d) / s, jnp.log(s), o)}
        if self._elements:
            fsafe = safe_denominator(f)  # F00_FLOOR, not 0: see pbrdf_fit._numerics
            mm = jnp.stack([comps.get(ij, jnp.zeros_like(f)) / fsafe for ij in self._elements], -1)
            r = (mm - a["m"]) / a["m_sigma"]
            out["elements"] = _logdensity(r, jnp.log(a["m_sigma"]), o) * a["m_mask"]
        if o.dhr == "data":
            r0 = self._dhr_model(p, a)
            out["dhr"] = _logdensity((r0 - a["dhr"]) / a["dhr_sigma"], jnp.log(a["dhr_sigma"]), o)
        return out

    def _components(self, p, a):
        """Model Mueller components at every data row, from per-wavelength parameters ``p``."""
        if not getattr(self.model, "parameter_heavy", False):
            prow = {k: v[a["wl_index"]] for k, v in p.items()}
            return self.model.components(prow, a["theta_i"], a["theta_r"], a["phi"])
        pw = {k: jnp.asarray(v)[:, None] for k, v in p.items()}
        parts = {}
        for t in self.model.terms:
            if hasattr(t, "angle_part"):      # per (wavelength, distinct angle), then gathered
                table = t.angle_part(pw, a["theta_unique"][None, :])
                parts[t.name] = tuple(
                    tuple(jnp.take_along_axis(jnp.broadcast_to(v, (a[idx].shape[0], v.shape[-1])),
                                              a[idx], axis=1) for v in table)
                    for idx in ("g_ui", "g_ur"))
        comps = self.model.components(pw, a["g_theta_i"], a["g_theta_r"], a["g_phi"], parts=parts)
        shape = a["g_theta_i"].shape
        return {key: jnp.broadcast_to(v, shape).reshape(-1)[a["row_pos"]] for key, v in comps.items()}

    def _dhr_model(self, p, a):
        return first_row_fixed(self.model, p, a["dhr_theta_i"], self.options.dhr_rule,
                               self.options.dhr_order)[..., 0]

    def _predict(self, u, a):
        """Model F00 (n,) and normalized elements (n, ne) at the data geometries."""
        return self._predict_of(self._components(self.space.params(u), a))

    def _pointwise_and_predict(self, u, a):
        """(:meth:`_pointwise`, :meth:`_predict`) from one evaluation of the model."""
        p = self.space.params(u)
        comps = self._components(p, a)
        return self._pointwise_of(p, comps, a), self._predict_of(comps)

    def _predict_of(self, comps):
        f = comps[(0, 0)]
        fsafe = safe_denominator(f)
        ij = self.data.element_index()
        m = (jnp.stack([comps.get(e, jnp.zeros_like(f)) / fsafe for e in ij], -1) if ij
             else jnp.zeros(f.shape + (0,)))
        return f, m

    def _loglik(self, u, a):
        total = sum(jnp.sum(v) for v in self._pointwise(u, a).values())
        return total if self.options.tempering == 1.0 else self.options.tempering * total

    def constraints_fn(self, u, a, b, order=None, bound_offset=0.0):
        """Pure constraint values g(u) ≤ 0: the bound rows per (λ, θ slot) first (a padding slot,
        ``b["active"] == 0``, is the constant −1), then the DHR rows. ``b`` is
        :attr:`bound_slots`."""
        o = self.options
        p = self.space.params(u)
        g = []
        if o.bound:
            pb = {k: v[:, None] for k, v in p.items()}
            r = first_row_fixed(self.model, pb, b["theta"][None, :], o.rule, order or o.order)
            val = polarized_bound(r, smooth=1e-30) - 1.0 + o.margin
            val = val - (jnp.reshape(bound_offset, val.shape) if jnp.ndim(bound_offset) else bound_offset)
            g.append(jnp.where(b["active"][None, :] > 0, val, -1.0).ravel())
        if o.dhr == "constraint":
            r0 = self._dhr_model(p, a)
            tol = o.dhr_k_sigma * a["dhr_sigma"]
            g.append(r0 - a["dhr"] - tol)
            g.append(a["dhr"] - r0 - tol)
        return jnp.concatenate(g) if g else jnp.zeros(0)

    def _constraint_rows(self):
        """Wavelength index of each row of :meth:`constraints_fn` (same order)."""
        nl, o = len(self.data.wavelengths), self.options
        rows = []
        if o.bound:
            rows.append(np.repeat(np.arange(nl), self.bound_slots["theta"].size))
        if o.dhr == "constraint":
            rows += [np.arange(nl), np.arange(nl)]
        return np.concatenate(rows) if rows else np.zeros(0, dtype=int)

    def _jacobian_colouring(self):
        """Column colouring of the constraint Jacobian (Curtis–Powell–Reid).

        A row at wavelength λ depends only on the coordinates of λ and on shared coordinates, so
        the coordinates of one parameter at different wavelengths never meet in a row: one tangent
        per parameter recovers all of them (4 forward passes instead of 16 for the 5-λ paint).
        Returns the seed matrix (colours, ndim), each coordinate's colour, and the (rows, ndim)
        mask of structurally non-zero entries.
        """
        keys, colour = {}, []
        for i, e in enumerate(self.space.entries):
            key = e.param if e.wl_index is not None else ("shared", i)
            colour.append(keys.setdefault(key, len(keys)))
        colour = np.asarray(colour)
        seeds = np.zeros((len(keys), self.space.ndim))
        seeds[colour, np.arange(self.space.ndim)] = 1.0
        wl = np.array([-1 if e.wl_index is None else e.wl_index for e in self.space.entries])
        rows = self._constraint_rows()
        mask = (wl[None, :] < 0) | (wl[None, :] == rows[:, None])
        return seeds, colour, mask.astype(np.float64)

    def _constraints_and_jacobian(self, u, a, b):
        """g(u) and its Jacobian (rows, ndim) from one forward pass per colour."""
        g, lin = jax.linearize(lambda v: self.constraints_fn(v, a, b), u)
        tangents = jax.vmap(lin)(jnp.asarray(self._seeds))          # (colours, rows)
        return g, tangents[self._colour].T * jnp.asarray(self._jac_mask)

    def logpost_fn(self, u, a):
        """Pure natural-space log posterior (no Jacobian): the MAP objective."""
        return self.space.log_prior(u, jacobian=False) + self._loglik(u, a)

    def _sampler_logprob(self, u, a, b, bound_offset):
        """Sampler density in coordinates (Jacobian included); -inf outside the constraints
        (the bound at ``sampler_order``, less ``bound_offset``, its error at the MAP)."""
        lp = self.space.log_prior(u, jacobian=True)
        ok = jnp.isfinite(lp)
        usafe = jnp.where(ok, u, jnp.asarray(self._u_safe))
        val = lp + self._loglik(usafe, a)
        if self.n_constraints:
            g = self.constraints_fn(usafe, a, b, self.options.sampler_order, bound_offset)
            val = jnp.where(jnp.all(g <= 0.0), val, -jnp.inf)
        val = jnp.where(ok, val, -jnp.inf)
        return jnp.where(jnp.isnan(val), -jnp.inf, val), jnp.isnan(val)

    def _build(self):
        self._u_safe = np.asarray(self.space.to_u([0.5 * (e.lower + e.upper) if np.isfinite(e.upper - e.lower)
                                                   else max(e.lower, 0.0) + 1.0
                                                   for e in self.space.entries]))
        self._log_coordinate = np.array([e.coordinate == "log" for e in self.space.entries], float)
        self.j_loglik = jax.jit(self._loglik)
        self.j_log_prior = jax.jit(lambda u: self.space.log_prior(u, jacobian=False))
        self.j_logpost = jax.jit(jax.value_and_grad(self.logpost_fn))
        self.j_batch_logpost = jax.jit(jax.vmap(jax.value_and_grad(self.logpost_fn), in_axes=(0, None)))
        self.j_pointwise = jax.jit(self._pointwise)
        self._build_constraints()
        self.j_predict_batch = jax.jit(jax.vmap(self._predict, in_axes=(0, None)))
        self.j_pointwise_predict_batch = jax.jit(jax.vmap(self._pointwise_and_predict,
                                                          in_axes=(0, None)))

    def _build_constraints(self):
        """The jitted functions whose shapes depend on the number of bound slots."""
        nc = int(np.prod(jax.eval_shape(self.constraints_fn, jnp.asarray(self._u_safe),
                                        self.arrays, self.bound_slots).shape))
        self.n_constraints = nc
        self.j_constraints = jax.jit(self.constraints_fn)
        self._seeds, self._colour, self._jac_mask = self._jacobian_colouring()
        assert self._jac_mask.shape[0] == nc, "constraint rows out of step with constraints_fn"
        self.j_constraints_jac = jax.jit(self._constraints_and_jacobian)
        self.j_batch = jax.jit(jax.vmap(self._sampler_logprob, in_axes=(0, None, None, None)))

    # ------------------------------------------------------------------ numpy API
    def with_theta_grid(self, theta_grid_deg, bucket=BOUND_SLOT_BUCKET) -> Objective:
        """The same problem with the bound enforced at ``theta_grid_deg`` (sorted, deduplicated).

        The angles are data (:attr:`bound_slots`, padded to a multiple of ``bucket``): within
        one bucket nothing recompiles; only a grid that needs more slots rebuilds the constraint
        functions (never the log posterior). ``bucket=1`` pads nothing (a set fixed once, like
        the sampler's: padding slots are computed, then masked)."""
        grid = tuple(float(t) for t in sorted(set(np.round(np.asarray(theta_grid_deg, float), 6))))
        new = copy.copy(self)
        new.options = replace(self.options, theta_grid_deg=grid)
        new.bound_slots = bound_slots(grid, bucket)
        new.n_bound = len(self.data.wavelengths) * new.bound_slots["theta"].size if new.options.bound else 0
        new.compile_seconds = dict(self.compile_seconds)
        if new.bound_slots["theta"].size != self.bound_slots["theta"].size:
            new._build_constraints()
        return new

    def without_bound(self) -> Objective:
        """The same problem with no bound rows (a sampler density whose posterior reaches no
        angle's limit); the constraint functions are rebuilt, the log posterior is kept."""
        new = copy.copy(self)
        new.options = replace(self.options, bound=False)
        new.n_bound = 0
        new.compile_seconds = dict(self.compile_seconds)
        new._build_constraints()
        return new

    def with_dhr_order(self, order: int) -> Objective:
        """The same problem with the DHR term at quadrature order ``order`` (its functions are
        rebuilt, so they compile again on first use)."""
        new = copy.copy(self)
        new.options = replace(self.options, dhr_order=int(order))
        new.compile_seconds = dict(self.compile_seconds)
        new.__dict__.pop("_per_wavelength", None)
        new._build()
        return new

    def with_data(self, data: FitData) -> Objective:
        """The same compiled functions on new data of the same shape (no recompilation)."""
        shapes = lambda a: {k: np.shape(v) for k, v in a.items()}  # noqa: E731
        arrays = data_arrays(data)
        if shapes(arrays) != shapes(self.arrays) or data.elements != self.data.elements:
            raise FitError("with_data needs data of the same shape and elements; build a new "
                           "Objective for differently shaped data")
        new = copy.copy(self)
        new.data, new.arrays = data, arrays
        new.__dict__.pop("_per_wavelength", None)      # the per-wavelength problems hold the old data
        return new

    def logpost(self, u):
        v, g = self.j_logpost(jnp.asarray(u, dtype=jnp.float64), self.arrays)
        return float(v), np.asarray(g)

    def batch_smooth_logprob(self, U):
        """The sampler density without its constraint indicator, and its gradient, at each row
        of ``U`` (n, ndim): what :class:`~pbrdf_fit.fit.hmc.HMCMove` integrates. It is the MAP
        objective plus the log-coordinates' Jacobian Σ u (constant gradient 1), vmapped over
        :data:`GRADIENT_CHUNK` rows per call (the last chunk padded, so one kernel serves every
        batch). On the 5-λ paint, 34 points: 0.57 ms per point in chunks of 4 or 8, 1.0 ms in a
        loop of single points, 1.36 ms in chunks of 17 (one vmapped call of 34 was slower still)."""
        U = np.atleast_2d(np.asarray(U, dtype=np.float64))
        val, grad = _in_chunks(self.j_batch_logpost, U, (self.arrays,), GRADIENT_CHUNK, fixed=True)
        return val + U @ self._log_coordinate, grad + self._log_coordinate

    def smooth_logprob_points(self, U):
        """:meth:`batch_smooth_logprob` at a few rows by the MAP's own value-and-gradient kernel
        (:meth:`logpost`), one call per row: on the objective the optimizer used, nothing new to
        trace or load (the Laplace start's 2·ndim + 1 points; on the main job the sampler
        objective's vmapped kernel cost 1.1-1.6 s to trace and load, 0.05 s to run)."""
        U = np.atleast_2d(np.asarray(U, dtype=np.float64))
        vg = [self.logpost(u) for u in U]
        val, grad = np.array([v for v, _ in vg]), np.array([g for _, g in vg]).reshape(U.shape)
        return val + U @ self._log_coordinate, grad + self._log_coordinate

    def loglik(self, u) -> float:
        """The (tempered) log-likelihood at ``u``: the MAP objective less the log prior, from
        kernels the MAP has compiled (a kernel of its own compiled for 4 s on the main job, to be
        called once); inside the prior's support only, else from its own kernel."""
        u = jnp.asarray(u, dtype=jnp.float64)
        lp = float(self.j_log_prior(u))
        if np.isfinite(lp):
            return float(self.j_logpost(u, self.arrays)[0]) - lp
        return float(self.j_loglik(u, self.arrays))

    def constraints(self, u):
        """Constraint values g(u) (≤ 0 is feasible) and their Jacobian (rows, ndim)."""
        if not self.n_constraints:
            return np.zeros(0), np.zeros((0, self.space.ndim))
        g, jac = self.j_constraints_jac(jnp.asarray(u, dtype=jnp.float64), self.arrays,
                                        self.bound_slots)
        return np.asarray(g), np.asarray(jac)

    def constraint_values(self, u) -> np.ndarray:
        """g(u) alone (no Jacobian): for feasibility checks."""
        if not self.n_constraints:
            return np.zeros(0)
        return np.asarray(self.j_constraints(jnp.asarray(u, dtype=jnp.float64), self.arrays,
                                             self.bound_slots))

    def batch_logprob(self, U, bound_offset=None, chunk=SAMPLER_CHUNK):
        """Sampler density at each row of ``U`` (n, ndim) and whether it was NaN (then -inf).

        Evaluated in chunks of ``chunk`` rows (the last padded), so that the walkers' initial
        ball, a whole ensemble and a stretch half-ensemble all run one compiled kernel (each
        walker count had compiled its own: 15-20 s each on the main job); the sampler's density
        sets it from the walker count (:func:`sampler_chunk`).

        ``bound_offset`` (one value per bound row) is subtracted from the ``sampler_order``
        bound: its error at the MAP from :meth:`calibrate_margin` (zero when not given)."""
        off = np.zeros(self.n_bound) if bound_offset is None else np.asarray(bound_offset, float)
        if off.shape != (self.n_bound,):
            raise FitError(f"bound_offset has shape {off.shape}; the bound has {self.n_bound} rows")
        # one compiled shape, whatever the batch
        return _in_chunks(self.j_batch, U, (self.arrays, self.bound_slots, jnp.asarray(off)), chunk,
                          fixed=True)

    def sampler_density(self, bound_offset=None, nwalkers=None, linearize=None,
                        smooth_points=None) -> SamplerDensity:
        """The density the sampler uses, with the bound correction ``bound_offset`` bound in,
        evaluated in chunks that fit an ensemble of ``nwalkers`` (:func:`sampler_chunk`);
        ``linearize()`` gives its :meth:`SamplerDensity.walls`, ``smooth_points`` its
        :meth:`SamplerDensity.smooth_logprob_points`."""
        return SamplerDensity(self, None if bound_offset is None else np.asarray(bound_offset, float),
                              SAMPLER_CHUNK if nwalkers is None else sampler_chunk(nwalkers),
                              linearize, smooth_points)

    def predict_batch(self, U, chunk=64):
        """(F00 (k, n), elements (k, n, ne)) for coordinates ``U`` (k, ndim), in chunks."""
        return _in_chunks(self.j_predict_batch, U, (self.arrays,), chunk)

    def pointwise_predict_batch(self, U, chunk=64):
        """(pointwise log-likelihood {part: (k, ...)}, :meth:`predict_batch`) of ``U`` from one
        model evaluation per row (what the posterior's InferenceData needs)."""
        return _in_chunks(self.j_pointwise_predict_batch, U, (self.arrays,), chunk)

    def pointwise(self, u) -> dict:
        return {k: np.asarray(v) for k, v in
                self.j_pointwise(jnp.asarray(u, dtype=jnp.float64), self.arrays).items()}

    def warm_up(self, u) -> dict:
        """Compile the functions every MAP needs once at ``u``; returns and records the
        compile+first-call times. The constraint Jacobian is compiled on first use: a MAP whose
        constraints are inactive never needs it. The MAP needs no sampler density (its screen
        uses :meth:`screen_logpost`), and the sampler's is usually that of a smaller problem
        (:func:`~pbrdf_fit.fit.sampler_bound.sampler_density`), so it compiles where it is used."""
        for name, fn in (("logpost", lambda: self.logpost(u)),
                         ("constraints", lambda: self.constraint_values(u))):
            t = time.perf_counter()
            fn()
            self.compile_seconds[name] = time.perf_counter() - t
        return self.compile_seconds

    def screen_logpost(self, U) -> np.ndarray:
        """The MAP objective at each row of ``U``, −inf where a constraint is violated: what the
        optimizer's screen ranks its starts by, from the two functions the MAP has compiled."""
        out = np.full(len(U), -np.inf)
        for i, u in enumerate(np.asarray(U, dtype=np.float64)):
            v = float(self.j_logpost(jnp.asarray(u), self.arrays)[0])
            if np.isfinite(v) and np.all(self.constraint_values(u) <= 0.0):
                out[i] = v
        return out

    def calibrate_margin(self, u, rtol=1e-7) -> MarginCalibration:
        """Errors of the inner fixed-order bounds against the adaptive integral at ``u`` (the MAP).

        Returns a :class:`MarginCalibration`: ``record`` (``{"max_abs_error", "margin", "rule",
        "order", "sampler_order", "sampler_max_abs_error"}``, for the result record; an error
        above the margin means the optimizer's constraint was not conservative there — the
        accurate T2/T3 on the result are the verdict either way) and ``sampler_offset``, the
        ``sampler_order`` bound's error at ``u`` per (wavelength, θ), which the sampler's boundary
        subtracts (:meth:`sampler_density`). The objective itself is not changed.
        """
        o = self.options
        p = self.space.params_numpy(u)
        pb = {k: v[:, None] for k, v in p.items()}
        grid = np.asarray(self.bound_slots["theta"])[None, :]
        active = np.asarray(self.bound_slots["active"])[None, :] > 0
        ref, _ = hemispherical_reflectance(self.model, pb, grid, 0.55, rtol=rtol)
        b_ref = polarized_bound(np.asarray(ref))
        err = {}
        for order in (o.order, o.sampler_order):
            inner = np.asarray(first_row_fixed_jit(self.model, pb, jnp.asarray(grid), o.rule, order))
            err[order] = np.where(active, polarized_bound(inner) - b_ref, 0.0)
        record = {"max_abs_error": float(np.max(np.abs(err[o.order]))), "margin": o.margin,
                  "rule": o.rule, "order": o.order, "sampler_order": o.sampler_order,
                  "sampler_max_abs_error": float(np.max(np.abs(err[o.sampler_order])))}
        return MarginCalibration(record, err[o.sampler_order].ravel())


class MarginCalibration(NamedTuple):
    """What :meth:`Objective.calibrate_margin` measured at the MAP.

    record : dict
        ``max_abs_error`` (the optimizer's order-``order`` bound against the adaptive integral),
        ``margin``, ``rule``, ``order``, ``sampler_order`` and ``sampler_max_abs_error``.
    sampler_offset : ndarray (n_λ · n_θ,)
        The ``sampler_order`` bound's signed error per (wavelength, θ) row, which the sampler's
        boundary subtracts.
    """

    record: dict
    sampler_offset: np.ndarray


@dataclass(frozen=True)
class SamplerDensity:
    """The sampler's density of one :class:`Objective` with its bound correction bound in.

    Everything the sampler and its moves read: ``space``, :meth:`batch_logprob` and
    :meth:`batch_smooth_logprob`. A value, not a mutation of the objective: two densities of one
    objective (say, before and after calibration) can coexist.
    """

    objective: Objective
    bound_offset: np.ndarray | None = None
    chunk: int = SAMPLER_CHUNK
    #: a function of no argument giving :meth:`walls` (None: no walls)
    linearize: object = None
    #: U → (value, gradient) of the MAP objective's smooth density at a few points, by the
    #: kernel its optimizer loaded (:meth:`Objective.smooth_logprob_points`); None: this
    #: density's own :meth:`batch_smooth_logprob`
    smooth_points: object = None

    @property
    def space(self):
        return self.objective.space

    def batch_logprob(self, U):
        return self.objective.batch_logprob(U, self.bound_offset, self.chunk)

    def batch_smooth_logprob(self, U):
        return self.objective.batch_smooth_logprob(U)

    def smooth_logprob_points(self, U):
        """The smooth density and its gradient at a few rows (the Laplace start's): by
        ``smooth_points`` when given, else :meth:`batch_smooth_logprob`."""
        return (self.smooth_points or self.batch_smooth_logprob)(U)

    def walls(self):
        """(x₀, g₀ (rows,), ∇g (rows, ndim)): the constraints linearized at x₀ (the MAP), whose
        slacks an independence proposal may take as coordinates
        (:class:`~pbrdf_fit.fit.moves.Walls`); None when there are none. Computed on demand:
        the constraint Jacobian may not be compiled yet, and only that proposal needs it."""
        return None if self.linearize is None else self.linearize()
