"""DIRSIG-style material files: writer, reader and the JSON sidecar (DESIGN §10).

An export of material ``NAME`` into a folder writes, each atomically (temporary file, then rename):

``NAME.mat``
    A ``MATERIAL_ENTRY { … }`` tag+value entry (opening braces on their section's line, closing
    braces on their own line) naming the reflectance property and its parameter file and the
    emissivity property and its ``.ems`` file. Comment lines (``#``) carry the verdict of T1–T3 and,
    for a forced export, every failure.
``NAME.params``
    The reference wavelengths with the fitted parameters (one row per λk, columns named in the
    header), the spectral-interpolation approach (I/II/III = DIRSIG method 0/1/2) and the gain
    curve g(λ) of II/III. The model is named by its pbrdf_fit preset and options, so the file
    reproduces the material exactly (:func:`read_material` + :func:`pbrdf_fit.spectral.interpolate`).
``NAME.ems``
    The DIRSIG "new" emissivity format: a curve count, 91 spectrally constant angular weights
    (0…90°), then ``CURVE_BEGIN`` blocks of ``µm value`` pairs. Curve 0 is the normal emissivity
    e0(0°, λ); the weights are the spectral mean of e0(θ, λ)/e0(0°, λ) (the separable
    approximation's worst error is recorded in the sidecar).
``NAME.json``
    Everything: parameters (with posterior summaries when given), approach and gains, suitability
    results with worst cases, posterior-draw pass fractions, the polarized emissivity table
    e(θ, λ) (all four Stokes components), data provenance with SHA-256 checksums, toolkit version,
    and (``files``) the SHA-256 of the ``.mat``, ``.params`` and ``.ems`` texts written with it,
    so that ``pbrdf-fit check`` reports a file edited after export by name.

The ``.mat`` entry may name only files beside it (``PARAMETER_FILE = NAME.params``): a name with a
folder in it (``../../etc/passwd``) is refused before anything is opened.

The exact keyword set of DIRSIG's polarized models is not public here: the entry uses the names
that are known (``PriestGermer`` with ``PARAMETER_FILE``), and everything else is in the sidecar.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from .._io_util import unsafe_name_reason, write_text_atomic
from .._json import jsonable
from .._version import __version__
from ..errors import DataError, ExportRefused
from ._text import quote

__all__ = ["export_material", "read_material", "read_params", "read_ems", "METHOD_OF_APPROACH",
           "mat_text", "params_text", "ems_text", "ems_weights", "text_sha256", "file_sha256",
           "CHECKSUMMED", "EMS_THETA", "refuse_unless_forced", "check_name"]

#: the files whose SHA-256 the sidecar records (``files``), by suffix
CHECKSUMMED = (".mat", ".params", ".ems")

METHOD_OF_APPROACH = {"I": 0, "II": 1, "III": 2}
#: the ``KEY = value`` lines a ``.params`` file may hold (anything else is an error, not ignored)
PARAMS_KEYS = ("MODEL", "APPROACH", "THETA_LAB_DEG", "NEGATIVE_GAIN_POLICY")
EMS_ANGLES = np.arange(91.0)
EMS_THETA = np.concatenate([EMS_ANGLES[:90], [89.9]])    # 90° itself is grazing: 89.9°
_EMS_THETA = EMS_THETA
_TABLE_THETA = np.array([0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 75.0, 80.0, 85.0, 88.0, 89.5])


def _sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_name(name):
    """A material name must be a plain file name (it becomes ``NAME.mat`` and the others)."""
    why = unsafe_name_reason(name)
    if why:
        raise DataError(f"material name {quote(name)} {why}")


def text_sha256(text: str) -> str:
    """SHA-256 of ``text`` as written (UTF-8)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def file_sha256(path) -> str:
    """SHA-256 of a file's bytes."""
    return _sha256(path)


def export_material(folder, name, material, report, *, model_spec, material_id=1,
                    force=False, posterior=None, provenance=(), draws=None, wavelengths=None,
                    version=None, verdict=None):
    """Write ``NAME.mat``, ``NAME.params``, ``NAME.ems`` and ``NAME.json`` into ``folder``.

    Parameters
    ----------
    material : InterpolatedMaterial
        Gives its reference parameters, gains and its Stokes emissivity table
        (``material.emissivity(theta_deg, wavelengths)``).
    report : SuitabilityReport
        T1–T3 (and T0) results of the material; a failure refuses the export
        (:class:`~pbrdf_fit.errors.ExportRefused`) unless ``force``.
    model_spec : dict
        ``{"preset": ..., "options": {...}}`` — how to rebuild the model (:attr:`Model.spec`).
    posterior : dict, optional
        Posterior summaries (e.g. from the fit: R-hat, ESS, mean, sd) for the sidecar.
    provenance : sequence of paths
        Input files; their SHA-256 checksums go into the sidecar.
    draws : dict, optional
        Suitability pass fractions over posterior draws.
    verdict : dict, optional
        The run's verdict (``state``, ``headline``, ``posterior`` convergence: see
        :mod:`pbrdf_fit.fit.verdict`), recorded so that a material exported from an unconverged
        posterior says so.
    wavelengths : array, optional
        Grid of the emissivity tables (default: the gain grid or 64 points over the references).
    """
    check_name(name)
    folder = Path(folder)
    failures = refuse_unless_forced(name, report, force)
    version = version or __version__
    ref = material.reference_wavelengths
    wl = np.asarray(wavelengths if wavelengths is not None else
                    (material.gain_wavelengths if material.gain_wavelengths is not None
                     else np.linspace(ref[0], ref[-1], 64)), dtype=np.float64)
    e, err = material.emissivity(_EMS_THETA, wl)                  # (91, nλ, 4)
    weights, separable_err = ems_weights(e[..., 0])
    sidecar = {
        "name": name, "id": int(material_id), "toolkit_version": version,
        "model": model_spec, "interpolation": material.to_dict(),
        "suitability": report.to_dict(), "forced": bool(failures), "failures": [f.name for f in failures],
        "posterior": posterior, "posterior_draw_checks": draws, "verdict": verdict,
        "emissivity_table": {"theta_deg": _TABLE_THETA.tolist(), "wavelength_um": wl.tolist(),
                             "stokes_e": e[np.searchsorted(_EMS_THETA, _TABLE_THETA)].tolist(),
                             "integration_error": err},
        "ems_separable_max_error": separable_err,
        "provenance": [{"path": str(p), "sha256": _sha256(p)} for p in provenance],
    }
    texts = {".params": params_text(name, material, model_spec),
             ".ems": ems_text(weights, wl, e[0, :, 0]),
             ".mat": mat_text(name, material, report, material_id, version)}
    sidecar["files"] = {f"{name}{k}": {"sha256": text_sha256(texts[k])} for k in CHECKSUMMED}
    texts = {".params": texts[".params"], ".ems": texts[".ems"],
             ".json": json.dumps(jsonable(sidecar), indent=1) + "\n", ".mat": texts[".mat"]}
    paths = {}
    for suffix, text in texts.items():                            # the .mat entry last
        paths[suffix] = folder / f"{name}{suffix}"
        write_text_atomic(paths[suffix], text)
    return paths


def refuse_unless_forced(name, report, force):
    """The failed results of ``report``; raises :class:`ExportRefused` if any and not ``force``
    (every export format refuses the same way)."""
    failures = [r for r in report.results if not r.passed]
    if failures and not force:
        lines = "; ".join(f"{r.name}: worst {r.worst_value:.4g} at θ = {r.worst_theta_deg}, "
                          f"λ = {r.worst_wavelength_um}" for r in failures)
        raise ExportRefused(f"material {name!r} fails its suitability tests ({lines}); export "
                            "refused. Fix the fit, choose another interpolation approach, or pass "
                            "force=True to export it with the failures recorded in the files")
    return failures


def ems_weights(e0):
    """The 91 spectrally constant angular weights of e0 (91, nλ) — the spectral mean of
    e0(θ, λ)/e0(0°, λ) — and the separable approximation's worst absolute error."""
    weights = np.mean(e0 / np.where(e0[:1] > 0, e0[:1], 1.0), axis=1)
    return weights, float(np.max(np.abs(weights[:, None] * e0[:1] - e0)))


def mat_text(name, material, report, material_id, version) -> str:
    """The ``MATERIAL_ENTRY`` text, with the verdict of every test in its comment header."""
    failures = [r for r in report.results if not r.passed]
    verdict = [f"# {r.name}: {'PASS' if r.passed else 'FAIL'} (worst {r.worst_value:.6g} at "
               f"theta = {r.worst_theta_deg}, lambda = {r.worst_wavelength_um})" for r in report.results]
    if failures:
        verdict.insert(0, f"# FORCED EXPORT: {len(failures)} suitability test(s) FAILED")
    head = [f"# pbrdf_fit {version} material export: {name}", *verdict]
    return "\n".join(head + [
        "MATERIAL_ENTRY {", f"    ID = {int(material_id)}", f"    NAME = {name}",
        "    SURFACE_PROPERTIES {",
        "        EMISSIVITY_PROP_NAME = ClassicEmissivity", "        EMISSIVITY_PROP {",
        f"            FILENAME = {name}.ems", "        }",
        "        REFLECTANCE_PROP_NAME = PriestGermer", "        REFLECTANCE_PROP {",
        f"            PARAMETER_FILE = {name}.params",
        f"            SPECTRAL_INTERPOLATION_METHOD = {METHOD_OF_APPROACH[material.approach]}",
        "        }", "    }", "}"]) + "\n"


def params_text(name, material, model_spec) -> str:
    """The ``.params`` text: model, approach, reference table and gains."""
    pnames = list(material.reference_params)
    lines = [f"# pbrdf_fit parameter file, schema 1: {name}",
             f"MODEL = {json.dumps(model_spec, sort_keys=True)}",
             f"APPROACH = {material.approach}",
             f"THETA_LAB_DEG = {material.theta_lab_deg if material.theta_lab_deg is not None else 'none'}",
             f"NEGATIVE_GAIN_POLICY = {material.negative_gain_policy}",
             "REFERENCE_BEGIN", "# wavelength_um " + " ".join(pnames)]
    lines += [" ".join(repr(float(x)) for x in [lam, *(material.reference_params[p][j] for p in pnames)])
              for j, lam in enumerate(material.reference_wavelengths)]
    lines.append("REFERENCE_END")
    if material.gain is not None:
        lines += ["GAIN_BEGIN", "# wavelength_um gain"]
        lines += [f"{float(w)!r} {float(g)!r}" for w, g in zip(material.gain_wavelengths, material.gain)]
        lines.append("GAIN_END")
    return "\n".join(lines) + "\n"


def ems_text(weights, wavelengths, e0_normal) -> str:
    """The new-format ``.ems`` text: one curve (the normal emissivity) and 91 angular weights."""
    lines = [str(1)] + [f"{w:.6f}" for w in weights] + ["CURVE_BEGIN"]
    lines += [f"{w:.6f} {v:.6f}" for w, v in zip(wavelengths, e0_normal)]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- reading
def _lines(path, what):
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{what} {str(path)!r} does not exist")
    try:
        return path.read_text(encoding="utf-8").split("\n")
    except UnicodeDecodeError as e:
        raise DataError(f"{what} {str(path)!r} is not UTF-8 text (byte offset {e.start})") from e


def _parse_entry(path):
    """Nested ``KEY { … }`` / ``KEY = value`` structure of a .mat file, with line-numbered errors."""
    root, stack = {}, []
    node = root
    for i, raw in enumerate(_lines(path, "material file"), start=1):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        if s.endswith("{"):
            key = s[:-1].strip()
            if not key or "=" in key:
                raise DataError(f"{str(path)!r}, line {i}: malformed section opening {quote(s)}")
            child = {}
            node[key] = child
            stack.append(node)
            node = child
        elif s == "}":
            if not stack:
                raise DataError(f"{str(path)!r}, line {i}: '}}' without an open section")
            node = stack.pop()
        elif "=" in s:
            key, _, value = s.partition("=")
            if not key.strip():
                raise DataError(f"{str(path)!r}, line {i}: missing key before '=' in {quote(s)}")
            node[key.strip()] = value.strip()
        else:
            raise DataError(f"{str(path)!r}, line {i}: expected 'KEY = value', 'KEY {{' or '}}', "
                            f"got {quote(s)}")
    if stack:
        raise DataError(f"{str(path)!r}: {len(stack)} section(s) not closed at end of file")
    if "MATERIAL_ENTRY" not in root:
        raise DataError(f"{str(path)!r}: no MATERIAL_ENTRY section")
    return root["MATERIAL_ENTRY"]


def _floats(path, i, s, n=None):
    try:
        vals = [float(x) for x in s.split()]
    except ValueError as e:
        raise DataError(f"{str(path)!r}, line {i}: {quote(s)} is not a row of numbers") from e
    if n is not None and len(vals) != n:
        raise DataError(f"{str(path)!r}, line {i}: expected {n} values, got {len(vals)}")
    if not all(np.isfinite(vals)):
        raise DataError(f"{str(path)!r}, line {i}: non-finite value in {quote(s)}")
    return vals


def read_params(path) -> dict:
    """Read a ``.params`` file: model spec, approach, reference table, gains."""
    out, block, cols, rows, gains = {}, None, None, [], []
    for i, raw in enumerate(_lines(path, "parameter file"), start=1):
        s = raw.strip()
        if not s:
            continue
        if s.startswith("#"):
            if block == "REFERENCE" and s.startswith("# wavelength_um"):
                cols = s[1:].split()
                if len(set(cols)) != len(cols):
                    raise DataError(f"{str(path)!r}, line {i}: the column header repeats a name "
                                    f"({quote(s)})")
            continue
        if s in ("REFERENCE_BEGIN", "GAIN_BEGIN"):
            block = s.split("_")[0]
        elif s in ("REFERENCE_END", "GAIN_END"):
            block = None
        elif block == "REFERENCE":
            if cols is None:
                raise DataError(f"{str(path)!r}, line {i}: reference row before the column header")
            rows.append(_floats(path, i, s, len(cols)))
        elif block == "GAIN":
            gains.append(_floats(path, i, s, 2))
        elif "=" in s:
            k, _, v = s.partition("=")
            if k.strip() not in PARAMS_KEYS:
                raise DataError(f"{str(path)!r}, line {i}: unknown key {quote(k.strip())}; "
                                f"allowed {list(PARAMS_KEYS)}")
            if k.strip() in out:
                raise DataError(f"{str(path)!r}, line {i}: {k.strip()} is given twice")
            out[k.strip()] = v.strip()
        else:
            raise DataError(f"{str(path)!r}, line {i}: unexpected line {quote(s)}")
    if block is not None:
        raise DataError(f"{str(path)!r}: the {block}_BEGIN block is not closed ({block}_END missing)")
    if not rows:
        raise DataError(f"{str(path)!r}: no REFERENCE rows")
    try:
        out["MODEL"] = json.loads(out["MODEL"])
    except (KeyError, json.JSONDecodeError) as e:
        raise DataError(f"{str(path)!r}: missing or malformed MODEL line ({e})") from e
    table = np.asarray(rows)
    out["reference_wavelengths"] = table[:, 0]
    out["reference_params"] = {c: table[:, j + 1] for j, c in enumerate(cols[1:])}
    out["gain"] = np.asarray(gains) if gains else None
    return out


def read_ems(path) -> dict:
    """Read a new-format ``.ems`` file: curve count, 91 weights, CURVE_BEGIN blocks."""
    lines = [(i, s.strip()) for i, s in enumerate(_lines(path, "emissivity file"), start=1) if s.strip()]
    if not lines:
        raise DataError(f"{str(path)!r} is empty")
    i0, s0 = lines[0]
    try:
        count = int(s0)
    except ValueError as e:
        raise DataError(f"{str(path)!r}, line {i0}: curve count {s0!r} is not an integer") from e
    if len(lines) < 92:
        raise DataError(f"{str(path)!r}: expected 91 angular weight lines after the curve count, "
                        f"found {len(lines) - 1} lines in all")
    weights = [_floats(path, i, s, 1)[0] for i, s in lines[1:92]]
    curves, cur = [], None
    for i, s in lines[92:]:
        if s == "CURVE_BEGIN":
            cur = []
            curves.append(cur)
        elif cur is None:
            raise DataError(f"{str(path)!r}, line {i}: data before the first CURVE_BEGIN")
        else:
            cur.append(_floats(path, i, s, 2))
    if len(curves) != count:
        raise DataError(f"{str(path)!r}: the header announces {count} curve(s), the file has {len(curves)}")
    return {"weights": np.asarray(weights), "curves": [np.asarray(c) for c in curves]}


def read_material(path) -> dict:
    """Read ``NAME.mat`` and the files it names (and the sidecar next to it)."""
    path = Path(path)
    entry = _parse_entry(path)
    try:
        props = entry["SURFACE_PROPERTIES"]
        pfile = props["REFLECTANCE_PROP"]["PARAMETER_FILE"]
        efile = props["EMISSIVITY_PROP"]["FILENAME"]
    except (KeyError, TypeError) as e:
        raise DataError(f"{str(path)!r}: MATERIAL_ENTRY lacks {e.args[0]}") from e
    for key, value in (("PARAMETER_FILE", pfile), ("FILENAME", efile)):
        if not isinstance(value, str) or Path(value).name != value or value in ("", ".", "..") \
                or "\\" in value or "\x00" in value:
            raise DataError(f"{str(path)!r}: {key} = {quote(value)} must name a file beside the "
                            ".mat (a plain file name, no folders); refused without opening it")
    out = {"entry": entry, "params": read_params(path.parent / pfile), "ems": read_ems(path.parent / efile),
           "files": {"params": path.parent / pfile, "ems": path.parent / efile}}
    side = path.with_suffix(".json")
    out["sidecar"] = _read_sidecar(side) if side.is_file() else None
    return out


def _read_sidecar(side):
    try:
        data = json.loads(side.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DataError(f"{str(side)!r}: the JSON sidecar is not valid JSON ({quote(str(e))}); "
                        "re-export the material or delete the sidecar") from e
    if not isinstance(data, dict):
        raise DataError(f"{str(side)!r}: the JSON sidecar holds a {type(data).__name__}, not the "
                        "mapping an export writes")
    return data
