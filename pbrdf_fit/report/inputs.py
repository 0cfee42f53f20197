"""What a report is made from: the run's configuration, data, fit, interpolated material and verdict.

:class:`ReportInputs` is filled in memory by :func:`pbrdf_fit.run` (nothing is recomputed), or
re-built from a finished run folder with :meth:`ReportInputs.from_run_folder` (the data are re-read
from the paths in ``resolved_config.yaml``, the fit from ``fit.nc``, the material is re-interpolated
with the approach the run chose).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ConfigError

__all__ = ["ReportInputs"]


@dataclass
class ReportInputs:
    """Everything the report shows (see the module docstring)."""

    cfg: dict
    tables: list
    dhr: object | None
    result: object                    # pbrdf_fit.fit.FitResult
    material: object                  # pbrdf_fit.spectral.InterpolatedMaterial
    summary: dict                     # the run's summary.json content
    scenes: dict = field(default_factory=dict)   # scene name -> {"png": {kind: path}, "meta": {...}}
    cache: dict = field(default_factory=dict, repr=False)   # model values shared by the figures
    plan: dict | None = None          # RUN/plan/plan.json of ``pbrdf-fit plan``, with its figures

    @property
    def name(self) -> str:
        return self.cfg["name"]

    @classmethod
    def from_run_folder(cls, folder) -> "ReportInputs":
        """Re-build the inputs of a finished run from its folder."""
        from ..config import load_config
        from ..fit import FitResult
        from ..io.run_data import load_run_data
        from ..spectral import interpolate

        folder = Path(folder)
        need = [folder / n for n in ("resolved_config.yaml", "fit.nc", "summary.json")]
        missing = [str(p) for p in need if not p.exists()]
        if missing:
            raise ConfigError(f"{folder}: not a finished run folder; missing {missing}")
        cfg = load_config(need[0])
        tables, sd = load_run_data(cfg["data"])
        res = FitResult.load(need[1])
        summary = json.loads(need[2].read_text(encoding="utf-8"))
        material = interpolate(res.model(), res.wavelengths, res.map_params, summary["approach"],
                               dhr=sd, negative_gain=cfg["spectral"]["negative_gain"])
        scenes = {}
        for meta in sorted(folder.glob("scenes/*/scene.json")):
            info = json.loads(meta.read_text(encoding="utf-8"))
            scenes[meta.parent.name] = info
        return cls(cfg=cfg, tables=tables, dhr=sd, result=res, material=material, summary=summary,
                   scenes=scenes, plan=_plan(folder))


#: the plan's targets the report lists: DHR and the bound at these angles, and the decisions
PLAN_REPORT_THETA = (80.0, 85.0, 89.9)


def _plan(folder):
    """The folder's measurement plan for the report (None without one), with its figures as data
    URIs and the targets worth a table row."""
    import base64

    path = folder / "plan" / "plan.json"
    if not path.is_file():
        return None
    plan = json.loads(path.read_text(encoding="utf-8"))
    plan["images"] = [{"name": n, "uri": "data:image/png;base64,"
                       + base64.b64encode((path.parent / n).read_bytes()).decode("ascii")}
                      for n in plan.get("figures", []) if (path.parent / n).is_file()]
    plan["key_targets"] = [t for t in plan["targets"] if t["group"] == "verdict"
                           or (t["group"] in ("dhr", "bound") and t["theta_deg"] in PLAN_REPORT_THETA)]
    return plan
