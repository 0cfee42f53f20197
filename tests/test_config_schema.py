"""One schema for the whole run file (#24 items 1 and 5): every bad run file of the issue exits 2
from both ``validate`` and ``run`` with one line, before anything is written; the schema's keys
come from the code; the reserved model-comparison keys are validated and passed through."""

import inspect
import os
import re
from pathlib import Path

import pytest
import yaml

from pbrdf_fit.cli import main
from pbrdf_fit.config import load_config
from pbrdf_fit.config.schema import SET_BY_THE_RUN, likelihood_keys, optimizer_keys, sampler_keys
from pbrdf_fit.errors import ConfigError

from config_fuzz_cases import fast_raw  # fast_diffuse.yaml, absolute paths, output in out
from conftest import ROOT

FAST = ROOT / "configs" / "fast_diffuse.yaml"
GONIO = str(ROOT / "data" / "white_paint" / "goniometer_scalar.csv")




def _set(raw, dotted, value):
    node, parts = raw, dotted.split(".")
    for p in parts[:-1]:
        node = node[int(p)] if isinstance(node, list) else node.setdefault(p, {})
    node[parts[-1]] = value
    return raw


def _column_map(tmp_path, signed):
    p = tmp_path / "cmap.yaml"
    p.write_text("delimiter: ','\ncolumns: {theta_i: ti, phi_i: pi, theta_r: tr, phi_r: pr, "
                 f"f00: brdf, wavelength: wl}}\nsigned_zenith: {signed}\n")
    return str(p)


# (id, edit of the raw mapping (tmp_path -> raw -> raw) or YAML text, pattern of the one line)
CASES = [
    ("sampler max_step", lambda t, r: _set(r, "fit.sampler.max_step", 300), r"unknown key 'fit\.sampler\.max_step'; did you mean 'max_steps'"),
    ("prior unifrom", lambda t, r: _set(r, "parameters.rho_L.prior", "unifrom"), r"unknown prior kind 'unifrom'; did you mean 'uniform'"),
    ("likelihood dhr nope", lambda t, r: _set(r, "fit.likelihood.dhr", "nope"), r"fit\.likelihood\.dhr = 'nope' is not allowed"),
    ("bulk lambertain", lambda t, r: _set(r, "model.options.bulk", ["lambertain"]), r"unknown bulk term 'lambertain'"),
    ("parameter key shard", lambda t, r: _set(r, "parameters.rho_L.shard", True), r"unknown key 'parameters\.rho_L\.shard'; did you mean 'shared'"),
    ("n_walkers '12'", lambda t, r: _set(r, "fit.sampler.n_walkers", "12"), r"unknown key 'fit\.sampler\.n_walkers'; did you mean 'nwalkers'"),
    ("nwalkers '12'", lambda t, r: _set(r, "fit.sampler.nwalkers", "12"), r"fit\.sampler\.nwalkers = '12' has type str; expected int"),
    ("scene polarisation", lambda t, r: _set(r, "scenes.0.polarisation", "s0"), r"unknown key 'polarisation'; did you mean 'polarization'"),
    ("optimizer n_start", lambda t, r: _set(r, "fit.optimizer", {"n_start": 2}), r"unknown key 'fit\.optimizer\.n_start'; did you mean 'n_starts'"),
    ("uniform 2 > 1", lambda t, r: _set(r, "parameters.rho_L", {"prior": "uniform", "lower": 2, "upper": 1}), r"parameters\.rho_L: uniform prior: needs finite lower < upper"),
    ("preset priest_germr", lambda t, r: _set(r, "model.preset", "priest_germr"), r"unknown preset 'priest_germr'"),
    ("shared 'no'", lambda t, r: _set(r, "parameters.rho_L.shared", "no"), r"parameters\.rho_L\.shared = 'no' has type str; expected true or false"),
    ("lower true", lambda t, r: _set(r, "parameters.rho_L.lower", True), r"parameters\.rho_L\.lower = True has type bool; expected a number"),
    ("bound 'no'", lambda t, r: _set(r, "fit.likelihood.bound", "no"), r"fit\.likelihood\.bound = 'no' has type str; expected true or false"),
    ("signed_zenith 'false'", lambda t, r: _set(r, "data.column_map", _column_map(t, "'false'")), r"signed_zenith = 'false' must be true or"),
    ("rho_L lower -0.5", lambda t, r: _set(r, "parameters.rho_L.lower", -0.5), r"parameters\.rho_L\.lower = -0\.5 is below the physical domain \[0, inf\]"),
    ("n_starts -1", lambda t, r: _set(r, "fit.optimizer", {"n_starts": -1}), r"fit\.optimizer\.n_starts = -1 is out of range; allowed an integer in \[1, 10000\]"),
    ("nwalkers 1e9", lambda t, r: _set(r, "fit.sampler.nwalkers", 10**9), r"fit\.sampler\.nwalkers = 1000000000 is out of range; allowed an integer in \[2, 100000\]"),
    ("max_steps 1e12", lambda t, r: _set(r, "fit.sampler.max_steps", 10**12), r"fit\.sampler\.max_steps = 1000000000000 is out of range; allowed an integer in \[1, 10000000\]"),
    ("check_every 0", lambda t, r: _set(r, "fit.sampler.check_every", 0), r"fit\.sampler\.check_every = 0 is out of range"),
    ("material_id -1", lambda t, r: _set(r, "export.material_id", -1), r"export\.material_id = -1 is out of range"),
    ("output ''", lambda t, r: _set(r, "output", ""), r"output = '' is not a usable folder path"),
    ("goniometer twice", lambda t, r: _set(r, "data.goniometer", [GONIO, GONIO]), r"data\.goniometer: entry \[1\] .* repeats entry \[0\]"),
    ("seed -1", lambda t, r: _set(r, "seed", -1), r"seed = -1 is out of range"),
    ("max_steps -5", lambda t, r: _set(r, "fit.sampler.max_steps", -5), r"fit\.sampler\.max_steps = -5 is out of range"),
    ("max_steps '1e9'", lambda t, r: _set(r, "fit.sampler.max_steps", "1e9"), r"max_steps = '1e9' has type str; expected int"),
    ("n_check_draws -1", lambda t, r: _set(r, "fit.n_check_draws", -1), r"fit\.n_check_draws = -1 is out of range"),
    ("n_starts '4'", lambda t, r: _set(r, "fit.optimizer", {"n_starts": "4"}), r"n_starts = '4' has type str; expected int"),
    ("goniometer []", lambda t, r: _set(r, "data.goniometer", []), r"data\.goniometer = \[\] is empty"),
    ("wavelengths [abc]", lambda t, r: _set(r, "data.wavelengths", ["abc"]), r"data\.wavelengths\[0\] = 'abc' has type str; expected a number"),
    ("lower [0, 1]", lambda t, r: _set(r, "parameters.rho_L.lower", [0, 1]), r"parameters\.rho_L\.lower = \[0, 1\] has type list; expected a number"),
    ("10,000-character name", lambda t, r: _set(r, "name", "n" * 10000), r"name = 'n{100,}\.\.\. \(cut; 10002 characters\) is 10000 characters long; allowed at most 100"),
    ("output an existing file", lambda t, r: _set(r, "output", GONIO), r"exists and is not a folder"),
    ("output /dev/null", lambda t, r: _set(r, "output", "/dev/null"), r"exists and is not a folder"),
    ("output with NUL", lambda t, r: _set(r, "output", "a\x00b"), r"is not a usable folder path"),
    ("scene ../../../../tmp/evil", lambda t, r: _set(r, "scenes.0.name", "../../../../tmp/evil"), r"scenes\[0\]\.name: '\.\./\.\./\.\./\.\./tmp/evil' contains '/'"),
    ("nwalkers below 2 ndim", lambda t, r: _set(r, "fit.sampler.nwalkers", 3), r"emcee needs at least 2·ndim = \d+ walkers"),
    ("compare: unknown preset", lambda t, r: _set(r, "compare", [{"name": "a", "model": {"preset": "nope"}, "parameters": {}}]), r"compare\[0\]\.model\.preset = 'nope': unknown preset"),
    ("compare: parameters not covering the model", lambda t, r: _set(r, "compare", [{"name": "a", "model": {"preset": "priest_germer"}, "parameters": {}}]), r"compare\[0\]\.parameters: model 'priest_germer' has parameters"),
    ("index_literature lower > upper", lambda t, r: _set(r, "index_literature", {"n": [1.6, 1.4]}), r"index_literature\.n = \[1\.6, 1\.4\]: lower 1\.6 > upper 1\.4"),
    ("held_out missing file", lambda t, r: _set(r, "data.held_out", ["nope.csv"]), r"data\.held_out\[0\]: file .*nope\.csv' does not exist"),
    ("adaptive moves without a pilot", lambda t, r: _set(r, "fit.sampler.moves", "independence_t"), r"fit\.sampler\.adapt_steps = 500: moves .independence_t. needs a pilot"),
    ("algorithm typo", lambda t, r: _set(r, "fit.optimizer", {"algorithm": "LD_SLSQ"}), r"unknown nlopt local algorithm 'LD_SLSQ'; did you mean 'LD_SLSQP'"),
    ("theta_grid_deg out of range", lambda t, r: _set(r, "fit.likelihood.theta_grid_deg", [0, 95]), r"theta_grid_deg\[1\] = 95 is out of range"),
    ("t1_reference false but fitted", lambda t, r: _set(r, "fit.likelihood.dhr", "data"), r"data\.dhr\.t1_reference = false says the sphere spectrum is not this sample's DHR, but fit\.likelihood\.dhr = 'data' fits it"),
    ("t1_reference 'no'", lambda t, r: _set(r, "data.dhr.t1_reference", "no"), r"data\.dhr\.t1_reference = 'no' has type str; expected true or false"),
    ("likelihood check in the dataclass", lambda t, r: _set(r, "fit.likelihood.theta_grid_deg", ["a"]), r"theta_grid_deg\[0\] = 'a' has type str"),
]

# YAML texts that no mapping can express (text -> pattern)
TEXT_CASES = [
    ("non-string key", lambda text: text + "? [a, b]\n: 1\n", r"line \d+: mapping key \['a', 'b'\] is a list"),
    ("duplicate key", lambda text: text + "seed: 2\n", r"line \d+: duplicate key 'seed'"),
    ("python tag", lambda text: text + "x: !!python/object/apply:os.system ['true']\n", r"not valid YAML"),
    ("deep nesting", lambda text: text + "deep: " + "[" * 80 + "]" * 80 + "\n", r"nesting deeper than 50 levels"),
    ("alias bomb in fit.optimizer", lambda text: text.replace("fit:\n", "fit:\n  optimizer:\n    a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"    {chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}]\n"
        for i in range(8)), 1), r"aliases here expand to more than 100,000 nodes \(the limit\)"),
    ("huge file", lambda text: text + "# " + "x" * 2_100_000 + "\n", r"bytes is over the 2,000,000-byte limit"),
    ("1 MB junk token", lambda text: text.replace("name: fast_diffuse", "name: " + "j" * 1_000_000), r"\(cut; 1000002 characters\)"),
]


def _write(tmp_path, raw=None, text=None):
    cfg = tmp_path / "bad.yaml"
    if text is None:
        text = yaml.safe_dump(raw, sort_keys=False, allow_unicode=True)
    cfg.write_text(text, encoding="utf-8")
    return cfg


def _exit_2_everywhere(cfg, out, capsys, pattern):
    for verb in ("validate", "run"):
        before = sorted(os.listdir(out)) if out.is_dir() else None
        assert main([verb, str(cfg), "--no-progress"] if verb == "run" else [verb, str(cfg)]) == 2, verb
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err[:500]
        assert re.search(pattern, err), (verb, err[:800])
        assert len(err) < 3000, len(err)
        after = sorted(os.listdir(out)) if out.is_dir() else None
        assert after == before, (verb, before, after)         # nothing written


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_run_file_exits_2_from_validate_and_run_writing_nothing(tmp_path, capsys, case):
    _, edit, pattern = case
    out = tmp_path / "out"
    cfg = _write(tmp_path, edit(tmp_path, fast_raw(out)))
    _exit_2_everywhere(cfg, out, capsys, pattern)
    assert not out.exists()


@pytest.mark.parametrize("case", TEXT_CASES, ids=[c[0] for c in TEXT_CASES])
def test_bad_yaml_text_exits_2_fast(tmp_path, capsys, case):
    _, edit, pattern = case
    out = tmp_path / "out"
    cfg = _write(tmp_path, text=edit(yaml.safe_dump(fast_raw(out), sort_keys=False)))
    _exit_2_everywhere(cfg, out, capsys, pattern)
    assert not out.exists()


def test_read_only_output_folder(tmp_path, capsys, monkeypatch):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    if os.geteuid() == 0:        # root may write anyway: make the permission check see read-only
        import pbrdf_fit.config.schema as schema

        real = os.access
        monkeypatch.setattr(schema.os, "access",
                            lambda p, mode: False if str(p) == str(ro) else real(p, mode))
    try:
        cfg = _write(tmp_path, fast_raw(ro / "out"))
        _exit_2_everywhere(cfg, ro, capsys, r"is not a writable folder")
    finally:
        ro.chmod(0o700)


def test_a_valid_edit_still_validates(tmp_path, capsys):
    raw = fast_raw(tmp_path / "out")
    raw["fit"]["sampler"] = {"max_steps": 200, "nwalkers": 16, "moves": "de_snooker", "adapt_steps": 50}
    raw["fit"]["optimizer"] = {"n_starts": 2, "algorithm": "LD_MMA"}
    raw["compare"] = [{"name": "shadowed", "model": {"preset": "priest_germer_shadowed"},
                       "parameters": {"n": {"prior": "uniform", "lower": 1.2, "upper": 2},
                                      "k": {"fixed": 0}, "sigma": {"prior": "log_uniform",
                                                                   "lower": 0.01, "upper": 1,
                                                                   "shared": True},
                                      "rho_L": {"prior": "uniform", "lower": 0, "upper": 1}}}]
    raw["index_literature"] = {"n": [1.4, 1.6]}
    # held-out rows at the fitted lines (a file at other wavelengths is refused: test_run)
    lines = Path(raw["data"]["goniometer"][0]).read_text().splitlines(keepends=True)
    (tmp_path / "held.csv").write_text("".join(lines[:2] + lines[2::9]))
    raw["data"]["held_out"] = [str(tmp_path / "held.csv")]
    cfg = _write(tmp_path, raw)
    assert main(["validate", str(cfg)]) == 0, capsys.readouterr().err
    got = load_config(cfg)
    assert got["compare"][0]["model"] == {"preset": "priest_germer_shadowed", "options": {}}
    assert got["index_literature"] == {"n": [1.4, 1.6], "k": None}
    assert got["data"]["held_out"] == raw["data"]["held_out"]
    assert got["fit"]["sampler"] == raw["fit"]["sampler"]       # only what was given
    assert not (tmp_path / "out").exists()
    # the resolved configuration re-loads to itself
    again = tmp_path / "again.yaml"
    from pbrdf_fit.config import dump_config
    again.write_text(dump_config(got))
    assert load_config(again) == got


def test_walker_floor_is_per_wavelength_block_for_a_blockwise_move_set(tmp_path, capsys):
    """With nothing shared, ``independence_t`` moves each wavelength block on its own
    (``fit.blocks``) and needs 2 walkers per coordinate of a block, as the sampler itself checks;
    the same count with a joint move set (stretch) is still refused, naming the joint floor."""
    raw = fast_raw(tmp_path / "out")                    # rho_L alone, at every data wavelength
    raw["fit"]["sampler"] = {"max_steps": 200, "nwalkers": 2, "moves": "independence_t",
                             "adapt_steps": 50}
    cfg = _write(tmp_path, raw)
    assert main(["validate", str(cfg)]) == 0, capsys.readouterr().err
    raw["fit"]["sampler"]["moves"] = "stretch"
    cfg = _write(tmp_path, raw)
    assert main(["validate", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert re.search(r"nwalkers = 2: emcee needs at least 2·ndim = \d+ walkers for this fit "
                     r"\(\d+ free coordinates over \d+ wavelength", err), err


def test_defaults_of_the_reserved_keys():
    cfg = load_config(FAST)
    assert cfg["compare"] == [] and cfg["data"]["held_out"] == [] and cfg["index_literature"] is None


def test_schema_keys_come_from_the_signatures_and_the_dataclass():
    from pbrdf_fit.fit import LikelihoodOptions
    from pbrdf_fit.fit.optimize import find_map
    from pbrdf_fit.fit.sample import sample_posterior

    for fn, keys in ((sample_posterior, sampler_keys()), (find_map, optimizer_keys())):
        sig = inspect.signature(fn).parameters
        settable = {n for n, p in sig.items() if p.kind is p.KEYWORD_ONLY} - set(SET_BY_THE_RUN[fn.__name__])
        # every keyword a user may set is in the schema (none silently left out for want of a type)
        assert set(keys) == settable, (fn.__name__, settable ^ set(keys))
        for name, (_, default) in keys.items():
            assert default == sig[name].default
    assert set(likelihood_keys()) == set(LikelihoodOptions.__dataclass_fields__)


def test_error_names_file_line_and_nearest_key(tmp_path):
    text = FAST.read_text().replace("../", str(ROOT) + "/").replace(
        "sampler: {max_steps: 300", "sampler: {max_step: 300")
    cfg = tmp_path / "x.yaml"
    cfg.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_config(cfg)
    line = next(i for i, s in enumerate(text.splitlines(), 1) if "max_step:" in s)
    assert str(e.value).startswith(f"{cfg}, line {line}: unknown key 'fit.sampler.max_step'; "
                                   "did you mean 'max_steps'?")
