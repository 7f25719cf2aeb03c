"""Every bad study, CLI argument and results line is reported clearly, all at once, before
anything runs (issue 15, bad input: studies)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eval.cli import output_problems
from eval.runner import completed, run_study
from eval.study import STUDY_KEYS, StudyError, load_study, parse_study

ROOT = Path(__file__).resolve().parents[2]
GOOD = {"name": "t", "scenario": "laptop", "seeds": 1, "policies": ["random"]}


@pytest.mark.parametrize(("patch", "match"), [
    ({"scenario": ["multi_task"]}, r"scenario=\['multi_task'\]; allowed: \["),
    ({"seeds": 1_000_000_000}, r"seeds=1000000000; allowed: a count in \[1, 100000\]"),
    ({"repetitions": 1e9}, r"repetitions=1000000000.0; allowed: an int in \[1, 1000\]"),
    ({"max_time": True}, r"max_time=True; allowed: null or a finite number"),
    ({"policies": [{"name": "learned", "params": {"checkpoint": "no/such.pt"}}]},
     r"policy 'learned': checkpoint 'no/such.pt' does not exist"),
    ({"policies": [{"name": "sb3", "params": {"path": "no/model.zip"}}]},
     r"policy 'sb3': SB3 model 'no/model.zip' does not exist"),
    # a non-first cell that cannot be built: 1 robot for a task needing 2
    ({"grid": {"n_robots": [3, 1]}}, r"cell \{'n_robots': 1\}.*required_robots"),
])
def test_bad_studies_are_study_errors_naming_the_value(patch, match):
    with pytest.raises(StudyError, match=match):
        parse_study({**GOOD, **patch})


def test_every_problem_is_reported_at_once():
    with pytest.raises(StudyError) as info:
        parse_study({**GOOD, "seeds": 0, "repetitions": -1, "max_time": "soon",
                     "colour": 1, "policies": ["random", "nope"]})
    msg = str(info.value)
    assert "5 problems" in msg
    for part in ("seeds=0", "repetitions=-1", "max_time='soon'", "['colour']", "'nope'"):
        assert part in msg, part


def test_unreadable_study_files_are_study_errors(tmp_path):
    binary = tmp_path / "bin.yaml"
    binary.write_bytes(b"name: t\n\xff\xfe\x00binary")
    with pytest.raises(StudyError, match="not a text"):
        load_study(binary)
    folder = tmp_path / "dir.yaml"
    folder.mkdir()
    with pytest.raises(StudyError, match="not a file"):
        load_study(folder)


def test_cli_reports_a_bad_study_workers_and_output_together_writing_nothing(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**GOOD, "seeds": 0}))
    a_file = tmp_path / "taken"
    a_file.write_text("x")
    proc = subprocess.run([sys.executable, "-m", "eval", "run", str(bad), "--out", str(a_file),
                           "--workers", "0"], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    for part in ("seeds=0", "--workers 0; allowed", "is a file; allowed: a directory"):
        assert part in proc.stderr, proc.stderr
    assert a_file.read_text() == "x" and sorted(p.name for p in tmp_path.iterdir()) == [
        "bad.yaml", "taken"]


def test_output_under_a_file_or_unwritable_is_refused(tmp_path, monkeypatch):
    f = tmp_path / "f"
    f.write_text("")
    assert "lies under" in output_problems(f / "sub" / "dir")[0]
    monkeypatch.setattr("os.access", lambda *a: False)
    assert "not writable" in output_problems(tmp_path / "new")[0]
    assert not (tmp_path / "new").exists()


def test_bad_result_lines_are_reported_by_number_and_the_rest_is_kept(tmp_path, capsys):
    s = run_study(parse_study(GOOD), tmp_path, workers=1, progress=False)
    good = s.path.read_bytes()
    job = json.loads(good)["job_id"]
    s.path.write_bytes(b'{"job_id": "x", "metr\xff\n' + b"[1, 2]\n" + b'not json\n'
                       + json.dumps({"job_id": "bare"}).encode() + b"\n" + good)
    rows = completed(s.path)
    err = capsys.readouterr().err
    assert set(rows) == {job}  # the good row is kept; the bare job id does not count
    for line, why in ((1, "not UTF-8"), (2, "not a JSON object"), (3, "not JSON"),
                      (4, "a row without a job id and metrics or error; not counted")):
        assert f"{s.path}:{line}: {why}" in err, err
    again = run_study(parse_study(GOOD), tmp_path, workers=1, progress=False)
    assert (again.ran, again.skipped) == (0, 1)


KEYS = st.sampled_from([*STUDY_KEYS, "sedes"])
JUNK = st.one_of(st.none(), st.booleans(), st.integers(-3, 10**10), st.floats(),
                 st.text(max_size=5), st.sampled_from(["laptop", "random", "del", "smoke"]),
                 st.lists(st.one_of(st.integers(-2, 5), st.text(max_size=3)), max_size=3),
                 st.dictionaries(st.sampled_from(["n_robots", "belief_order", "x"]),
                                 st.one_of(st.integers(-2, 5), st.lists(st.integers(0, 4),
                                                                        max_size=2)),
                                 max_size=2))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(patch=st.dictionaries(KEYS, JUNK, max_size=3))
def test_fuzzed_studies_are_valid_or_one_clear_study_error(patch):
    data = {**GOOD, **patch}
    try:
        study = parse_study(data)
    except StudyError as e:
        msg = str(e)
        assert msg.startswith("<study>: ")
        assert any(w in msg for w in ("allowed", "unknown", "missing", "must be")), msg
        return
    assert study.jobs()  # a valid study expands to jobs
