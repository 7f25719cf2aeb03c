"""The shipped ``smoke`` study runs through the CLI and its report renders with valid PNGs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parents[2]


def _cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-m", "eval", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)


def test_smoke_study_runs_and_reports(tmp_path):
    out = tmp_path / "results"
    run = _cli("run", "smoke", "--out", str(out), "--workers", "2", "--no-progress")
    assert run.returncode == 0, run.stderr
    rows = [json.loads(x) for x in (out / "smoke.jsonl").read_text().splitlines()]
    assert len(rows) == 16 and not any(r["error"] for r in rows)
    assert {r["policy"] for r in rows} == {"del", "flock", "ideal", "greedy_frontier"}
    assert all(r["git_commit"] is None or len(r["git_commit"]) == 40 for r in rows)
    assert all(r["versions"]["epizoo"] for r in rows)

    rep = _cli("report", str(out), "--format", "csv")
    assert rep.returncode == 0, rep.stderr
    text = (out / "report.md").read_text()
    assert "smoke" in text and "| del |" in text.replace("|del|", "| del |")
    pngs = sorted(out.glob("*.png"))
    assert pngs, list(out.iterdir())
    for png in pngs:
        assert f"]({png.name})" in text
        with Image.open(png) as im:
            im.verify()
    csv_rows = (out / "results.csv").read_text().strip().splitlines()
    assert len(csv_rows) == 1 + 16
