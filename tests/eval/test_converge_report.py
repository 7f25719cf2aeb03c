"""eval.converge_report: tables and headline checks from converge rows (synthetic, hand-counted)."""

import json

from eval.converge_report import checks, summarize, write


def _row(i, policy, mission, n, g, success, t=20.0):
    return {"job_id": f"{policy}-{mission}-{n}-{g}-{i}", "policy": policy, "seed": 1000 + i,
            "cell": {"mission": mission, "n_robots": n, "n_goals": g}, "error": None,
            "metrics": {"success": success, "convergence_time": t if success else None},
            "timing": {"wall_time": 0.1}, "git_commit": "abc"}


def _rows():
    rows = []
    for i in range(10):  # higher: 9/10 at the small cell, 7/10 at the large; first: 8/10, 7/10
        rows.append(_row(i, "aif_higher", "rendezvous", 2, 3, i < 9, 10.0 + i))
        rows.append(_row(i, "aif_first", "rendezvous", 2, 3, i < 8))
        rows.append(_row(i, "aif_higher", "rendezvous", 5, 5, i < 7))
        rows.append(_row(i, "aif_first", "rendezvous", 5, 5, i < 7))
    return rows


def test_checks_report_passes_and_failures_with_their_numbers():
    s = summarize(_rows())
    assert s[("rendezvous", 2, 3, "aif_higher")]["success"] == 90.0
    assert s[("rendezvous", 2, 3, "aif_higher")]["median"] == 14.0  # median of 10..18
    out = {c["check"]: c for c in checks(s)}
    assert out["rendezvous N=2 goals=3: aif_higher success > aif_first"]["passed"]
    tie = out["rendezvous N=5 goals=5: aif_higher success > aif_first"]
    assert not tie["passed"] and tie["detail"] == "70 % vs 70 %"
    drop = out["rendezvous: aif_higher success drops <= 10 points from N=2, goals=3 to "
               "N=5, goals=5"]
    assert drop["passed"] is False and "(+20 points drop)" in drop["detail"]


def test_write_makes_the_report_and_plot(tmp_path):
    (tmp_path / "converge.jsonl").write_text("\n".join(json.dumps(r) for r in _rows()))
    path = write(tmp_path)
    text = path.read_text()
    assert "| 2 | 3 | 90 (10) | 80 (10) |" in text and "1 of 3 checks pass." in text
    assert (tmp_path / "converge_rendezvous.png").stat().st_size > 0


def test_a_study_names_its_env_and_policies_must_play_it():
    import pytest

    from eval.study import StudyError, parse_study

    good = {"name": "c", "env_id": "epizoo/converge-v0", "scenario": "distinct",
            "cells": [{"n_robots": 2, "n_goals": 2}], "seeds": [1000],
            "policies": ["aif_higher", "nearest_goal"]}
    jobs = parse_study(good).jobs()
    assert len(jobs) == 2 and {j.env_id for j in jobs} == {"epizoo/converge-v0"}
    assert jobs[0].scenario["goals"]["mission"] == "distinct"
    with pytest.raises(StudyError, match="'del' plays 'epizoo/gossip-v0'"):
        parse_study({**good, "policies": ["del"]})
    with pytest.raises(StudyError, match="env_id='epizoo/nope-v0'"):
        parse_study({**good, "env_id": "epizoo/nope-v0"})
    with pytest.raises(StudyError, match="scenario='multi_task'"):
        parse_study({**good, "scenario": "multi_task"})
    with pytest.raises(StudyError, match="n_goals=2 < n_robots=3"):
        parse_study({**good, "cells": [{"n_robots": 3, "n_goals": 2}]})
