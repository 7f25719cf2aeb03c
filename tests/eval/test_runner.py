"""Results survive interruption, resume exactly, and do not depend on how they were run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from eval.runner import completed, run_study, strip_timing
from eval.study import parse_study

ROOT = Path(__file__).resolve().parents[2]
SMALL = {"name": "small", "scenario": "multi_task", "grid": {"n_robots": [2]}, "seeds": 2,
         "policies": ["del", "greedy_frontier"]}
# Long enough to interrupt mid-way: 12 episodes of about a second each.
RESUME = {"name": "resume", "scenario": "multi_task", "grid": {"n_robots": [3]}, "seeds": 6,
          "policies": ["del", "greedy_frontier"]}


def _rows(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_one_worker_two_workers_and_ray_give_identical_rows(tmp_path):
    study = parse_study(SMALL)
    one = run_study(study, tmp_path / "one", workers=1, progress=False)
    two = run_study(study, tmp_path / "two", workers=2, progress=False)
    ray = run_study(study, tmp_path / "ray", workers=2, backend="ray", progress=False)
    assert one.ran == two.ran == ray.ran == 4 and one.errors == 0
    a, b, c = (strip_timing(_rows(s.path)) for s in (one, two, ray))
    assert a == b == c
    assert all(r["metrics"]["steps"] > 0 for r in a.values())


def _default_sigint() -> None:
    # A suite started in the background of a non-interactive shell (`make test &`)
    # inherits SIGINT ignored, and Python then never raises KeyboardInterrupt: give the
    # child the disposition a user's terminal gives it.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _run_cli(study_file: Path, out: Path) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, "-m", "eval", "run", str(study_file), "--out",
                             str(out), "--workers", "2", "--no-progress"], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_sigint)


def _wait_rows(path: Path, n: int, proc: subprocess.Popen, timeout: float = 120) -> None:
    t0 = time.time()
    while time.time() - t0 < timeout:
        if path.exists() and len(path.read_text().splitlines()) >= n:
            return
        if proc.poll() is not None:
            pytest.fail(f"run ended early: {proc.stderr.read()}")
        time.sleep(0.05)
    pytest.fail(f"no {n} rows after {timeout} s")


def test_interrupted_runs_resume_to_the_uninterrupted_result(tmp_path):
    study_file = tmp_path / "resume.yaml"
    study_file.write_text(yaml.safe_dump(RESUME))
    out = tmp_path / "out"
    path = out / "resume.jsonl"
    total = len(parse_study(RESUME).jobs())

    p = _run_cli(study_file, out)  # 1. Ctrl-C mid-way
    _wait_rows(path, 2, p)
    p.send_signal(signal.SIGINT)
    assert p.wait(60) == 130, p.stderr.read()
    after_int = len(_rows(path))
    assert 2 <= after_int < total

    p = _run_cli(study_file, out)  # 2. SIGKILL of the parent mid-way
    _wait_rows(path, after_int + 2, p)
    p.kill()
    p.wait(60)
    time.sleep(1.5)  # orphaned workers notice and exit
    after_kill = len(completed(path))
    assert after_int + 2 <= after_kill < total

    p = _run_cli(study_file, out)  # 3. finish
    assert p.wait(300) == 0, p.stderr.read()
    rows = _rows(path)
    ids = [r["job_id"] for r in rows]
    assert len(ids) == len(set(ids)) == total  # each episode exactly once

    clean = run_study(parse_study(RESUME), tmp_path / "clean", workers=1, progress=False)
    assert strip_timing(rows) == strip_timing(_rows(clean.path))


def test_a_torn_last_line_is_cut_before_resuming(tmp_path):
    study = parse_study({**SMALL, "policies": ["greedy_frontier"], "seeds": 1})
    s = run_study(study, tmp_path, workers=1, progress=False)
    good = s.path.read_text()
    s.path.write_text(good + '{"job_id": "torn", "metr')
    assert set(completed(s.path)) == {json.loads(good)["job_id"]}
    assert s.path.read_text() == good
    again = run_study(study, tmp_path, workers=1, progress=False)
    assert again.ran == 0 and again.skipped == 1


def test_a_failing_episode_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch):
    from epizoo.policies.baselines import GreedyFrontier

    original = GreedyFrontier.act

    def act(self, obs, view):
        if self.index == 1 and view.time > 5.0:
            raise RuntimeError("boom on purpose")
        return original(self, obs, view)

    monkeypatch.setattr(GreedyFrontier, "act", act)
    study = parse_study({**SMALL, "policies": ["greedy_frontier", "del"]})
    s = run_study(study, tmp_path, workers=1, progress=False)
    rows = _rows(s.path)
    assert s.errors == 2 and len(rows) == 4
    failed = [r for r in rows if r["error"]]
    assert {r["policy"] for r in failed} == {"greedy_frontier"}
    assert all("boom on purpose" in r["error"] and r["metrics"] is None for r in failed)
    assert all(r["metrics"]["success"] in (True, False) for r in rows if not r["error"])


def test_an_edited_study_does_not_resume_from_stale_rows(tmp_path):
    base = {"name": "edit", "scenario": "laptop", "seeds": 1, "policies": ["greedy_frontier"],
            "max_time": 20}
    first = run_study(parse_study(base), tmp_path, workers=1, progress=False)
    assert first.ran == 1
    again = run_study(parse_study(base), tmp_path, workers=1, progress=False)
    assert (again.ran, again.skipped) == (0, 1)
    edits = [{"scenario": "multi_task"}, {"overrides": {"n_obstacles": [0, 0]}},
             {"env": {"macro_max_time": 5.0}}, {"max_time": 10}]
    for edit in edits:
        s = run_study(parse_study({**base, **edit}), tmp_path, workers=1, progress=False)
        assert (s.ran, s.skipped) == (1, 0), edit
    rows = _rows(first.path)
    assert len(rows) == 1 + len(edits)
    assert rows[2]["scenario"]["world"]["n_obstacles"] == [0, 0]


def test_a_second_run_on_the_same_results_is_refused_naming_the_holder(tmp_path):
    study_file = tmp_path / "resume.yaml"
    study_file.write_text(yaml.safe_dump(RESUME))
    out = tmp_path / "out"
    first = _run_cli(study_file, out)
    try:
        _wait_rows(out / "resume.jsonl", 1, first)
        second = subprocess.run([sys.executable, "-m", "eval", "run", str(study_file), "--out",
                                 str(out), "--workers", "1", "--no-progress"], cwd=ROOT,
                                capture_output=True, text=True, timeout=120)
        assert second.returncode == 2, second.stderr
        assert f"being written by pid {first.pid}" in second.stderr
    finally:
        first.send_signal(signal.SIGINT)
        first.wait(60)
    rows = _rows(out / "resume.jsonl")
    assert len({r["job_id"] for r in rows}) == len(rows)  # nobody ran a job twice
    again = run_study(parse_study(RESUME), out, workers=1, progress=False)  # lock released
    assert again.skipped == len(rows)


def test_workers_run_a_learned_policy_after_the_parent_used_torch(tmp_path):
    """Validating a study builds its policies in the parent (torch, for `learned`), with
    the default thread count. Forked workers then hung on the parent's OpenMP locks
    (0 % CPU, no row ever written); spawned ones run."""
    pytest.importorskip("torch")
    study = {"name": "learned_workers", "scenario": "laptop", "seeds": [10000, 10001],
             "policies": [{"name": "learned", "params": {
                 "checkpoint": str(ROOT / "docs/results/laptop_bc/bc.pt")}}, "del"]}
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(study))
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}
    subprocess.run([sys.executable, "-m", "eval", "run", str(path), "--out", str(tmp_path),
                    "--workers", "2", "--no-progress"], cwd=ROOT, env=env, check=True,
                   timeout=240, capture_output=True)
    rows = _rows(tmp_path / "learned_workers.jsonl")
    assert len(rows) == 4 and not any(r["error"] for r in rows)
