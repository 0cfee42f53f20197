"""``configs/ptfe_nist.yaml`` end to end: the recommended physical PTFE material, all four lines.

    .venv/bin/python benchmarks/ptfe_nist_run.py [--config FILE] [--out DIR] [--posterior MOVES [--max-seconds S]]

Runs the shipped run file as a user would (``pbrdf_fit.run.run``: constrained MAP of GGX +
``subsurface_hg`` at 0.351, 0.532, 0.633 and 1.064 µm with the exchange loop, T0 against PTFE's
literature index, T1 against the Spectralon sphere spectrum, the recommended spectral approach,
T2/T3 of the interpolated material, the export and the report) into ``--out`` (default
``reports/runs/ptfe_nist``, not committed), and records what it found: the verdict and headline,
every suitability test, the MAP per line, the held-out score, the exchange rounds and the time of
every step, in ``reports/benchmarks/ptfe_nist_run.json``. ``--posterior MOVES`` adds the
posterior (the run file's profile is MAP-only) with the starter's sampler settings and that move
set (issue #20's target: the four lines converged in ≤ 15 min), and 16 draw checks; that record
goes to ``reports/benchmarks/ptfe_nist_run_posterior.json``. ``--config configs/ptfe_nist_physical.yaml``
runs the variant held to PTFE's index and records to ``ptfe_nist_physical_run[_posterior].json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
OUT = ROOT / "reports" / "benchmarks" / "ptfe_nist_run.json"
CONFIG = ROOT / "configs" / "ptfe_nist.yaml"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(CONFIG),
                    help="the run file (default configs/ptfe_nist.yaml; configs/ptfe_nist_physical.yaml "
                         "records to ptfe_nist_physical_run[_posterior].json)")
    ap.add_argument("--out", default=None, help="output folder (default reports/runs/<config name>)")
    ap.add_argument("--posterior", default=None, metavar="MOVES",
                    help="sample the posterior with this move set (e.g. auto, independence_t)")
    ap.add_argument("--max-seconds", type=float, default=None,
                    help="the sampler's wall-time budget (default the starter's; e.g. what a 15-min "
                         "run leaves after its MAP)")
    ap.add_argument("--nwalkers", type=int, default=None,
                    help="walkers of the posterior sampler (default the sampler's: 32 here)")
    ap.add_argument("--adapt-steps", type=int, default=None,
                    help="the sampler's pilot (default the starter's: 400)")
    args = ap.parse_args(argv)
    import yaml

    import pbrdf_fit as pf
    from pbrdf_fit._io_util import write_text_atomic
    from pbrdf_fit.config import resolve
    from pbrdf_fit.run import run
    from pbrdf_fit.starter import STARTER_SAMPLER

    pf.enable_x64()
    pf.enable_compile_cache()
    config = Path(args.config).resolve()
    out_json = OUT.with_name(f"{config.stem}_run{'_posterior' if args.posterior else ''}.json")
    args.out = args.out or str(ROOT / "reports" / "runs" / config.stem)
    raw = yaml.safe_load(config.read_text())
    raw["output"] = str(Path(args.out).resolve())
    if args.posterior:
        raw["fit"]["sampler"] = {**STARTER_SAMPLER, "moves": args.posterior}
        if args.max_seconds is not None:
            raw["fit"]["sampler"]["max_seconds"] = args.max_seconds
        if args.nwalkers is not None:
            raw["fit"]["sampler"]["nwalkers"] = args.nwalkers
        if args.adapt_steps is not None:
            raw["fit"]["sampler"]["adapt_steps"] = args.adapt_steps
        raw["fit"]["n_check_draws"] = 16
    t0 = time.perf_counter()
    summary = run(resolve(raw, source=config), progress=True)
    wall = time.perf_counter() - t0
    fit = json.loads((Path(args.out) / "map.json").read_text()) if (Path(args.out) / "map.json").is_file() else {}
    doc = {"machine": f"{platform.node()} {platform.machine()}, pbrdf_fit {pf.__version__}",
           "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "config": str(config.relative_to(ROOT)),
           "wall_s": wall, "exit_code": summary["exit_code"], "verdict": summary.get("verdict"),
           "approach": summary["approach"], "wavelengths": summary["wavelengths"],
           "map_params": summary["map_params"], "fit_feasible": summary["fit_feasible"],
           "map_termination": summary["map_termination"],
           "tests": [{k: t.get(k) for k in ("name", "passed", "worst_value", "worst_theta_deg",
                                             "worst_wavelength_um")}
                     for t in summary["suitability"]["tests"]],
           "held_out": [r.get("held_out") for r in (summary.get("comparison") or {}).get("rows", [])],
           "exchange_rounds": len(fit.get("exchange", [])),
           "added_angles_deg": [a for r in fit.get("exchange", []) for a in r.get("added_deg", [])],
           "exported": summary["exported"], "timings": summary["timings"],
           "compilation": summary.get("compilation", {}).get("total"),
           "posterior": summary.get("posterior"), "sampler": raw["fit"].get("sampler")}
    write_text_atomic(out_json, json.dumps(doc, indent=1, default=str) + "\n")
    print(json.dumps({k: doc[k] for k in ("wall_s", "exit_code", "verdict", "approach")}, default=str))


if __name__ == "__main__":
    main()
