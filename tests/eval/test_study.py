"""Study files are validated completely before any episode runs, naming the bad key."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from eval.study import StudyError, load_study, parse_study, shipped_names

ROOT = Path(__file__).resolve().parents[2]
GOOD = {"name": "t", "scenario": "multi_task", "grid": {"n_robots": [2, 3]}, "seeds": 2,
        "policies": ["del", {"name": "flock", "params": {"spread": 0.4}}]}


def test_a_good_study_expands_to_its_jobs():
    s = parse_study(GOOD)
    jobs = s.jobs()
    assert len(jobs) == 2 * 2 * 2
    assert len({j.job_id for j in jobs}) == len(jobs)
    assert {j.cell["n_robots"] for j in jobs} == {2, 3}
    assert all(j.scenario["robots"]["n_robots"] == j.cell["n_robots"] for j in jobs)
    # ids are stable: the same study gives the same ids
    assert [j.job_id for j in parse_study(GOOD).jobs()] == [j.job_id for j in jobs]


def test_ideal_jobs_carry_its_override_in_the_resolved_scenario():
    jobs = parse_study({**GOOD, "policies": ["ideal"]}).jobs()
    assert all(j.scenario["robots"]["comm_radius"] == "inf" or
               j.scenario["robots"]["comm_radius"] == float("inf") for j in jobs)


def test_cells_cross_the_grid_and_lists_become_tuples():
    s = parse_study({**GOOD, "grid": {"n_faults": [0, 1]},
                     "cells": [{"n_robots": 2, "required_robots": [1, 2]}, {"n_robots": 5}]})
    assert s.cells == [{"n_faults": 0, "n_robots": 2, "required_robots": (1, 2)},
                       {"n_faults": 1, "n_robots": 2, "required_robots": (1, 2)},
                       {"n_faults": 0, "n_robots": 5}, {"n_faults": 1, "n_robots": 5}]


@pytest.mark.parametrize(("patch", "match"), [
    ({"sedes": 3}, r"unknown key\(s\) \['sedes'\]; allowed: \['name'"),
    ({"policies": ["del", "nope"]}, r"unknown policy 'nope'; allowed: \[.*'del'"),
    ({"policies": [{"name": "del", "params": {"patienc": 1}}]},
     r"unknown key\(s\) \['patienc'\]; allowed: \['patience'"),
    ({"policies": [{"name": "del", "params": {"patience": -1}}]}, r"patience=-1"),
    ({"grid": {"n_robot": [2]}}, r"n_robot"),
    ({"grid": {"n_robots": [2], "n_faults": [3]}}, r"n_faults=3"),
    ({"scenario": "nowhere"}, r"scenario='nowhere'; allowed: \["),
    ({"seeds": 0}, r"seeds=0; allowed"),
    ({"env": {"belief_order": 0}}, r"belief_order"),
    ({"env": {"colour": 1}}, r"unknown key\(s\) \['colour'\]"),
    ({"policies": ["del", "del"]}, r"repeat a label"),
])
def test_bad_studies_are_rejected_naming_the_bad_key(patch, match):
    with pytest.raises(StudyError, match=match):
        parse_study({**GOOD, **patch})


def test_cli_rejects_a_bad_study_before_running_anything(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**GOOD, "policies": ["del", "nope"]}))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "eval", "run", str(bad), "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "unknown policy 'nope'" in proc.stderr
    assert not out.exists()


def test_every_shipped_study_is_valid():
    assert {"smoke", "explore", "coverage", "single_task", "multi_task", "hetero"} <= set(
        shipped_names())
    for name in shipped_names():
        study = load_study(name)
        assert study.jobs()
