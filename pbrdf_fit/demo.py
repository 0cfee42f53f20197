"""The current main job: evaluate named presets and write an in-plane plot and a table.

Grows into the full fit run (load → fit → check → interpolate → render → report → export) as the
later issues land.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ._version import __version__
from ._io_util import atomic_path, write_text_atomic
from .models import mueller_brdf
from .models.presets import model

__all__ = ["DEMO_MATERIALS", "run_demo"]

# (label, preset, options, parameters): a glossy white paint, a rough aluminium, a NEF-style paint
DEMO_MATERIALS = (
    ("glossy white paint (Priest–Germer + TS + Lambertian)", "priest_germer_shadowed", {},
     dict(n=1.5, k=0.0, sigma=0.08, rho_L=0.8)),
    ("rough aluminium (GGX + Smith)", "ggx_smith", {}, dict(n=1.2, k=7.0, alpha=0.25)),
    ("black paint (Beard–Maxwell, polarized)", "beard_maxwell_polarized", {},
     dict(n=1.6, k=0.02, bias=0.05, g=0.12, tau=0.3, omega=0.7, rho_L=0.03, rho_V=0.005)),
)


def run_demo(out="reports/demo", theta_i_deg=(30.0, 60.0)) -> dict:
    """Evaluate the demo presets in the plane of incidence; write ``demo.png`` and ``demo.json``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    theta_r = np.radians(np.linspace(0.0, 89.0, 179))
    fig, axes = plt.subplots(2, len(theta_i_deg), figsize=(5.2 * len(theta_i_deg), 7.2),
                             sharex=True, constrained_layout=True)
    summary = {"version": __version__, "materials": []}
    for label, preset, opts, params in DEMO_MATERIALS:
        m = model(preset, **opts)
        entry = {"label": label, "preset": preset, "params": params, "in_plane": {}}
        for col, ti in enumerate(theta_i_deg):
            # φ = 0 forward side for θr ≥ 0; the backward half is φ = π
            tr = np.concatenate([theta_r[::-1], theta_r])
            ph = np.concatenate([np.full_like(theta_r, math.pi), np.zeros_like(theta_r)])
            F = np.asarray(mueller_brdf(m, params, math.radians(ti), tr, ph, 0.6328))
            x = np.degrees(np.concatenate([-theta_r[::-1], theta_r]))
            axes[0, col].semilogy(x, F[:, 0, 0], label=label)
            axes[1, col].plot(x, F[:, 1, 0] / F[:, 0, 0], label=label)
            entry["in_plane"][f"theta_i={ti:g}"] = {
                "theta_r_signed_deg": x[::20].round(3).tolist(),
                "F00": F[::20, 0, 0].tolist(),
                "m10": (F[::20, 1, 0] / F[::20, 0, 0]).tolist(),
            }
        summary["materials"].append(entry)
    for col, ti in enumerate(theta_i_deg):
        axes[0, col].set_title(f"in-plane, θi = {ti:g}°, λ = 0.6328 µm")
        axes[0, col].set_ylabel("F00 (sr⁻¹)")
        axes[1, col].set_ylabel("F10/F00 (unpolarized in; > 0: s-polarized)")
        axes[1, col].set_xlabel("signed θr (°), + = forward")
        axes[0, col].grid(alpha=0.3)
        axes[1, col].grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    with atomic_path(out / "demo.png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    write_text_atomic(out / "demo.json", json.dumps(summary, indent=1))
    return {"plot": str(out / "demo.png"), "table": str(out / "demo.json")}
