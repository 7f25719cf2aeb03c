"""A new user's first commands: ``epizoo-bench list`` anywhere, study-relative model paths,
and a progress line that stays readable in a log."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import yaml

from eval.runner import _Progress
from eval.study import load_study

ROOT = Path(__file__).resolve().parents[2]
# Makes ``import torch`` fail, as on a machine without the train extra.
NO_TORCH = "import sys; sys.modules['torch'] = None; from eval.cli import main; main(['list'])"


def test_list_runs_outside_the_repo_without_torch_or_models(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-c", NO_TORCH], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "learned_vs_scripted" in proc.stdout and "explore" in proc.stdout
    assert "scenario presets:" in proc.stdout


def test_listing_a_study_needs_no_model_file(tmp_path):
    study = tmp_path / "studies" / "mine.yaml"
    study.parent.mkdir()
    study.write_text(yaml.safe_dump({
        "name": "mine", "scenario": "laptop", "seeds": 1,
        "policies": [{"name": "learned", "params": {"checkpoint": "nowhere/final.pt"}}]}))
    s = load_study(study, build_policies=False)  # no torch, no file needed
    assert s.policies[0].params == {"checkpoint": "nowhere/final.pt"}
    assert s.policies[0].policy_params()["checkpoint"] == str(study.parent / "nowhere/final.pt")


def test_relative_model_paths_start_at_the_study_file_not_the_cwd(tmp_path, monkeypatch):
    shipped = load_study("learned_vs_scripted", build_policies=False)
    monkeypatch.chdir(tmp_path)  # anywhere but the repository
    job = next(j for j in shipped.jobs() if j.policy == "learned")
    path = Path(job.policy_params()["checkpoint"])
    assert path.is_absolute() and path.exists()
    assert path.resolve() == (ROOT / "docs/results/laptop/final.pt").resolve()
    # the job id keeps the path as written, so a results file resumes from any checkout
    assert job.params["checkpoint"] == "../../docs/results/laptop/final.pt"


class _Stream(io.StringIO):
    def __init__(self, tty: bool) -> None:
        super().__init__()
        self._tty = tty

    def isatty(self) -> bool:
        return self._tty


def test_progress_writes_plain_lines_when_not_a_terminal():
    log = _Stream(tty=False)
    bar = _Progress(5, 0, enabled=True, stream=log)
    for _ in range(5):
        bar.tick(error=False)
    bar.close()
    text = log.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert lines[0].startswith("[    0/5]") and lines[-1].startswith("[    5/5]")
    assert len(lines) == 2  # throttled: the first and the last within 10 s


def test_progress_redraws_one_line_on_a_terminal():
    term = _Stream(tty=True)
    bar = _Progress(3, 1, enabled=True, stream=term)
    bar.tick(error=True)
    bar.close()
    text = term.getvalue()
    assert text.count("\r") == 2 and text.endswith("\n") and "1 errors" in text
