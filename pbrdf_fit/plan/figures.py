"""The planner's picture: expected gain over the reachable hemisphere, per laser line."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["gain_figure"]


def gain_figure(scores, picks, wavelength) -> Figure:
    """Left: viewing hemisphere (radius θr, angle φ; mirrored to −φ, the material is isotropic),
    each direction coloured by the best first-pick gain over θi. Right: best gain per θi. The
    batch's picks at this line are numbered."""
    ti, tr, ph = (np.asarray(scores[k], float) for k in ("theta_i_deg", "theta_r_deg", "phi_deg"))
    g = np.asarray(scores["gain"], float)
    fig = Figure(figsize=(9.0, 4.2))
    ax = fig.add_subplot(1, 2, 1, projection="polar")
    keys = np.round(np.column_stack([tr, ph]), 6)
    uniq, inv = np.unique(keys, axis=0, return_inverse=True)
    best = np.full(len(uniq), -np.inf)
    np.maximum.at(best, inv.ravel(), g)
    phi = np.deg2rad(np.concatenate([uniq[:, 1], -uniq[:, 1]]))
    sc = ax.scatter(phi, np.concatenate([uniq[:, 0], uniq[:, 0]]), c=np.concatenate([best, best]),
                    cmap="viridis", s=28, vmin=0.0)
    for r in picks:
        for s in (1, -1) if 0 < r["phi_deg"] < 180 else (1,):
            ax.annotate(str(r["rank"]), (s * np.deg2rad(r["phi_deg"]), r["theta_r_deg"]),
                        color="red", fontsize=9, ha="center", va="center", weight="bold")
    ax.set_rmax(90.0)
    ax.set_rticks([30.0, 60.0, 90.0])
    ax.set_rlabel_position(112.5)
    ax.set_title(f"{wavelength} µm: best first-pick gain per viewing direction\n"
                 "(radius θr, angle φ; φ = 0 forward)", fontsize=9)
    fig.colorbar(sc, ax=ax, shrink=0.8, label="gain (share of target variance)")
    ax2 = fig.add_subplot(1, 2, 2)
    ut = np.unique(ti)
    ax2.plot(ut, [g[ti == t].max() for t in ut], "o-", ms=3)
    for r in picks:
        ax2.axvline(r["theta_i_deg"], color="red", lw=0.8, alpha=0.6)
    ax2.set_xlabel("θi (deg)")
    ax2.set_ylabel("best first-pick gain over θr, φ")
    ax2.set_title("incidence angle (red: the batch's picks)", fontsize=9)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    return fig
