"""Fuzzed run files and catalogues (#24 item 7): wrong types, unknown keys and removed keys at
every level, alias bombs, ``!!python`` tags, duplicate and non-string keys, deep nesting, huge
files. Zero tracebacks; ``validate`` accepts exactly what ``run``'s pre-flight accepts; an accepted
file's keyword mappings bind to the functions that receive them. A fixed sample here (fast); every
mutant in benchmarks/config_fuzz.py."""

import collections

import pytest
import yaml

import config_fuzz_cases as fc

N_SAMPLE = 120         # of ~1,100 single mutations of fast_diffuse.yaml (the rest: benchmarks/config_fuzz.py)


def _materialize(folder, raw, out_marker):
    text = yaml.safe_dump(raw, allow_unicode=True).replace(out_marker, str(folder / "out"))
    path = folder / "run.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_mutated_run_files_never_give_a_traceback(tmp_path):
    marker = str(tmp_path / "OUT")
    raw = fc.fast_raw(marker)
    cases = fc.sample(fc.mutants(raw), N_SAMPLE, seed=24)
    counts, bad = collections.Counter(), []
    for i, (mid, m) in enumerate(cases):
        folder = tmp_path / f"m{i}"
        folder.mkdir()
        r = fc.outcome(_materialize(folder, m, marker))
        counts[r["status"]] += 1
        if r["status"] not in ("rejected", "accepted"):
            bad.append((mid, r))
        if r["status"] == "rejected":           # nothing written before a bad-input failure
            assert not (folder / "out").exists(), mid
    assert not bad, bad[:5]
    assert counts["rejected"] > counts["accepted"] > 0, counts


@pytest.mark.parametrize("mid,text", list(fc.hostile(yaml.safe_dump(fc.fast_raw("OUT")), token=100_000)),
                         ids=lambda v: v if len(v) < 40 else None)
def test_hostile_yaml_is_one_line_exit_2(tmp_path, mid, text):
    path = tmp_path / "run.yaml"
    path.write_text(text.replace("OUT", str(tmp_path / "out")), encoding="utf-8")
    r = fc.outcome(path)
    assert r["status"] == "rejected", r
    assert not (tmp_path / "out").exists()


def test_mutated_catalogues_never_give_a_traceback(tmp_path):
    run = tmp_path / "run.yaml"
    run.write_text(yaml.safe_dump(fc.fast_raw(str(tmp_path / "out"))))
    raw = fc.catalogue_raw(tmp_path / "cat", run)
    cases = fc.sample(fc.mutants(raw), 30, seed=7)
    counts, bad = collections.Counter(), []
    for i, (mid, m) in enumerate(cases):
        path = tmp_path / f"cat{i}.yaml"
        path.write_text(yaml.safe_dump(m, allow_unicode=True), encoding="utf-8")
        r = fc.catalogue_outcome(path)
        counts[r["status"]] += 1
        if r["status"] not in ("rejected", "accepted"):
            bad.append((mid, r))
    assert not bad, bad[:5]
    assert counts["rejected"] > 0 and counts["accepted"] > 0, counts
