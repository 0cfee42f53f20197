"""``pbrdf-fit plan RUN``: the planner on a finished run folder, written to ``RUN/plan/``.

The run is rebuilt from its folder (``resolved_config.yaml``, the data it names, ``fit.nc``). The
posterior is its draws; a MAP-only run uses a Laplace approximation at the MAP instead (the
inverse Hessian of the MAP's log posterior in the fit coordinates, eigenvalues floored so that no
direction is wider than its prior box) and says so in ``plan.json``, the CLI line and the report.
Outputs, each written atomically: ``plan.csv`` (the ranked batch), ``plan.json`` (method,
instrument, noise, targets now and predicted after, P(T2/T3 fails), every row) and
``gain_<λ>um.png`` per laser line (expected gain over the reachable hemisphere).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .._io_util import atomic_path, write_text_atomic
from .._json import jsonable
from ..errors import ConfigError
from .design import GROUPS, default_noise, plan_measurements
from .instrument import Instrument, load_instrument

__all__ = ["plan_run_folder", "posterior_draws_u", "laplace_draws", "PLAN_DIR",
           "CSV_COLUMNS"]

PLAN_DIR = "plan"
CSV_COLUMNS = ("rank", "wavelength_um", "theta_i_deg", "theta_r_deg", "phi_deg", "gain",
               "cumulative_gain", "informs", "gain_dhr", "gain_bound", "gain_emission_dolp",
               "gain_verdict")
LAPLACE_DRAWS = 400


def posterior_draws_u(result, space) -> np.ndarray | None:
    """Every kept posterior draw of a :class:`~pbrdf_fit.fit.FitResult` as coordinates (S, ndim),
    or None when the fit has no posterior."""
    idata = result.idata
    if idata is None or "posterior" not in idata.groups():
        return None
    post = idata.posterior
    cols = []
    for e in space.entries:
        v = np.asarray(post[e.param].values)
        v = v[..., e.wl_index] if v.ndim == 3 else v
        cols.append(v.reshape(-1))
    return space.to_u(np.column_stack(cols))


def laplace_draws(objective, u_map, n=LAPLACE_DRAWS, seed=0) -> np.ndarray:
    """Draws of the Laplace approximation at ``u_map`` (see the module docstring), inside the box."""
    import jax
    import jax.numpy as jnp

    space = objective.space

    def logdensity(u):          # the MAP's own objective: its gradient vanishes at u_map
        return objective.logpost_fn(u, objective.arrays)

    Hm = -np.asarray(jax.hessian(logdensity)(jnp.asarray(u_map, dtype=jnp.float64)))
    Hm = 0.5 * (Hm + Hm.T)
    lo, hi = space.bounds_u()
    width = np.where(np.isfinite(hi - lo), hi - lo, 10.0)
    if not np.all(np.isfinite(Hm)):
        raise ConfigError("the planner's Laplace approximation failed: the Hessian of the log "
                          "density at the MAP is not finite; run with a sampler to plan from draws")
    vals, vecs = np.linalg.eigh(Hm)
    floor = 1.0 / np.max(width) ** 2
    cov = (vecs / np.maximum(vals, floor)) @ vecs.T
    rng = np.random.default_rng(seed)
    draws = rng.multivariate_normal(np.asarray(u_map, float), cov, size=n, method="eigh")
    return np.clip(draws, lo, hi)


def _check_lines(lines, wavelengths, source):
    lo, hi = float(np.min(wavelengths)), float(np.max(wavelengths))
    bad = [x for x in lines if x < lo - 1e-9 or x > hi + 1e-9]
    if bad:
        raise ConfigError(f"instrument file {source}: laser_lines_um {bad} lie outside the "
                          f"material's wavelength range [{lo:g}, {hi:g}] µm (the fit wavelengths); "
                          "the planner does not extrapolate the model")


def plan_run_folder(folder, instrument=None, n=10, seed=0, groups=None, theta_deg=None,
                    progress=False, echo=print) -> dict:
    """Plan the next ``n`` measurements of a finished run; returns ``plan.json``'s content.
    ``groups`` and ``theta_deg`` choose the targets (:func:`~pbrdf_fit.plan.design.plan_measurements`;
    default all groups on :data:`~pbrdf_fit.plan.design.TARGET_THETA_DEG`)."""
    from ..config import load_config
    from ..fit import FitResult, prepare
    from ..io.run_data import load_run_data
    from ..run import preflight, run_folder_lock

    folder = Path(folder)
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 1000:
        raise ConfigError(f"--n = {n!r}: the batch size must be an integer in [1, 1000]")
    if groups is not None and (not groups or set(groups) - set(GROUPS)):
        raise ConfigError(f"--targets = {','.join(groups)!r}: allowed a comma-separated subset of "
                          f"{', '.join(GROUPS)}")
    if theta_deg is not None and (not theta_deg or not all(0.0 <= t <= 89.9 for t in theta_deg)):
        raise ConfigError(f"--theta = {theta_deg!r}: allowed angles in degrees within [0, 89.9]")
    inst = instrument if isinstance(instrument, Instrument) else load_instrument(instrument)
    need = [folder / x for x in ("resolved_config.yaml", "fit.nc")]
    missing = [str(p) for p in need if not p.exists()]
    if missing:
        raise ConfigError(f"{folder}: not a finished run folder; missing {missing}")
    with run_folder_lock(folder):
        cfg = load_config(need[0])
        res = FitResult.load(need[1])
        rp = preflight(cfg)
        tables, sd = load_run_data(cfg["data"])
        obj = prepare(tables, rp.model, rp.parameters, wavelengths=cfg["data"]["wavelengths"],
                      dhr=sd, dhr_theta_deg=cfg["data"]["dhr"].get("theta_i_deg"),
                      likelihood=cfg["fit"]["likelihood"])
        lines = list(inst.laser_lines_um or obj.data.wavelengths)
        _check_lines(lines, obj.data.wavelengths, inst.source)
        U = posterior_draws_u(res, obj.space)
        source = "posterior draws"
        if U is None:
            U = laplace_draws(obj, np.asarray(res.map["u"], float), seed=seed)
            source = "Laplace approximation at the MAP (the run has no posterior)"
            echo(f"pbrdf-fit plan: {folder} has no posterior draws; planning from a {source.split(' (')[0]}")
        noise = default_noise(obj.data, lines, inst)
        kw = {k: tuple(v) for k, v in (("groups", groups), ("theta_deg", theta_deg)) if v}
        p = plan_measurements(obj, U, inst, n, lines=lines, noise=noise, seed=seed,
                              posterior_source=source, **kw)
        out = folder / PLAN_DIR
        record = jsonable({"method": p.method, "posterior_source": p.posterior_source,
                           "instrument": inst.describe(), "noise": noise, "n": n, "seed": seed,
                           "n_candidates": p.n_candidates, "p_fail": p.p_fail, "rows": p.rows,
                           "targets": p.targets, "seconds": p.seconds, **p.extra})
        figures = _write(out, p)
        record["figures"] = figures
        write_text_atomic(out / "plan.json", json.dumps(record, indent=1) + "\n")
    return record


def _write(out, plan) -> list:
    out.mkdir(parents=True, exist_ok=True)
    lines = [",".join(CSV_COLUMNS)]
    for r in plan.rows:
        lines.append(",".join(str(r[c]) if isinstance(r[c], str) else f"{r[c]:.6g}" for c in CSV_COLUMNS))
    write_text_atomic(out / "plan.csv", "\n".join(lines) + "\n")
    from .figures import gain_figure

    names = []
    for lam, scores in plan.first_scores.items():
        fig = gain_figure(scores, [r for r in plan.rows if f"{r['wavelength_um']:g}" == lam], lam)
        name = f"gain_{lam}um.png"
        with atomic_path(out / name) as tmp:
            fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight")
        names.append(name)
    return names
