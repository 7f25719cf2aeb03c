"""eval.report on hand-built rows: statistics, tables, ratios, checks, plots, csv, determinism."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from eval.published import PUBLISHED, SEED, claim_source
from eval.report import load_rows, summarize, write_report

CAP = 300.0
# (study, policy, n_robots, n_faults or None) -> mission times (s); None means "no n_faults key"
TIMES = {
    ("hetero", "ideal", 3, 0): [8, 12, 16], ("hetero", "ideal", 3, 1): [10, 14, 18],
    ("hetero", "ideal", 5, 0): [6, 10, 14], ("hetero", "ideal", 5, 1): [9, 12, 15],
    ("hetero", "del", 3, 0): [10, 20, 30, 40], ("hetero", "del", 3, 1): [30, 35, 40],
    ("hetero", "del", 5, 0): [12, 18, 24], ("hetero", "del", 5, 1): [26, 30, 34],
    ("hetero", "flock", 3, 0): [90, 100, 110], ("hetero", "flock", 3, 1): [120, 130, 140],
    ("hetero", "flock", 5, 0): [80, 90, CAP], ("hetero", "flock", 5, 1): [100, 110, 120],
    # multi_task: del loses to flock at N=5 (a check must FAIL there)
    ("multi_task", "ideal", 3, None): [20, 30, 40], ("multi_task", "ideal", 5, None): [15, 20, 25],
    ("multi_task", "del", 3, None): [30, 40, 50], ("multi_task", "del", 5, None): [50, 60, 70],
    ("multi_task", "flock", 3, None): [60, 70, 80], ("multi_task", "flock", 5, None): [40, 45, 50],
    ("explore", "heuristic", 3, None): [100, 100, 100],
    ("explore", "rendezvous", 3, None): [100, 100, 100],
    ("explore", "flock", 3, None): [100, 100, 100],
}
# explore coverage times; None = never reached the target (counts at its mission time, 100)
COVERAGE = {"heuristic": [50, 60, 70], "rendezvous": [70, 80, 90], "flock": [40, 50, None]}


def _row(study, policy, n, faults, seed, t, cov=None, job_id=None):
    cell = {"n_robots": n} if faults is None else {"n_robots": n, "n_faults": faults}
    ok = t < CAP
    return {"job_id": job_id or f"{study}-{policy}-{n}-{faults}-{seed}", "study": study,
            "policy": policy, "params": {}, "seed": seed, "repetition": 0, "cell": cell,
            "scenario": {"name": study, "world": {"max_time": CAP}},
            "metrics": {"success": ok, "mission_time": float(t), "coverage": 0.99,
                        "coverage_time": cov, "task_times": [t / 2] if ok else [],
                        "tasks_done": int(ok), "tasks_total": 1, "distance": 10.0,
                        "contacts": 2.0, "refuted": 0.0, "decisions": 5, "steps": 50},
            "error": None, "versions": {"epizoo": "0.1.0", "numpy": "2.4.6"},
            "git_commit": "abc123",
            "timing": {"wall_time": 0.1, "finished_at": f"2026-01-0{1 + seed % 3}T00:00:00+00:00",
                       "decision_ms_median": 1.0, "decision_ms_p95": 2.0}}


def _rows():
    rows = []
    for (study, policy, n, f), times in TIMES.items():
        for seed, t in enumerate(times):
            cov = COVERAGE[policy][seed] if study == "explore" else None
            rows.append(_row(study, policy, n, f, seed, t, cov))
    err = _row("hetero", "del", 3, 0, 99, 0.0)
    err.update(metrics=None, error="Traceback (most recent call last):\nValueError: boom\n")
    return rows + [err]


@pytest.fixture
def results(tmp_path: Path) -> Path:
    d = tmp_path / "results"
    d.mkdir()
    rows = _rows()
    stale = _row("multi_task", "del", 3, None, 0, 999.0)  # same job id, replaced by b.jsonl
    (d / "a.jsonl").write_text(json.dumps(stale) + "\n\n")
    text = "".join(json.dumps(r) + "\n" for r in rows)
    (d / "b.jsonl").write_text(text + json.dumps(rows[0])[:40])  # torn last line
    return d


def _rec(recs, study, policy, n, f=0):
    (r,) = [r for r in recs if (r["study"], r["policy"], r["n_robots"], r["n_faults"])
            == (study, policy, n, f)]
    return r


def test_load_rows_skips_bad_lines_and_dedupes(results):
    rows = load_rows(results)
    assert len(rows) == sum(map(len, TIMES.values())) + 1
    del3 = [r for r in rows if r["job_id"] == "multi_task-del-3-None-0"]
    assert [r["metrics"]["mission_time"] for r in del3] == [30.0]
    assert all(r["cell"]["n_faults"] == 0 for r in rows if r["study"] == "multi_task")
    keys = [(r["study"], r["policy"]) for r in rows]
    assert keys.index(("hetero", "ideal")) < keys.index(("hetero", "del"))


def test_a_cell_without_n_faults_takes_the_episodes_scenario_faults(tmp_path):
    row = _row("hetero", "del", 4, None, 0, 50.0)  # faults set by the study's overrides
    row["scenario"]["faults"] = {"n_faults": 1}
    (tmp_path / "r.jsonl").write_text(json.dumps(row) + "\n")
    (got,) = load_rows(tmp_path)
    assert got["cell"] == {"n_robots": 4, "n_faults": 1}


def test_summarize_hand_computed(results):
    recs = summarize(load_rows(results))
    r = _rec(recs, "hetero", "del", 3, 0)
    assert (r["episodes"], r["errors"], r["n"]) == (5, 1, 4)
    assert r["median"] == 25 and r["mean"] == 25
    assert (r["q1"], r["q3"], r["iqr"]) == (17.5, 32.5, 15.0)
    assert r["std"] == pytest.approx(math.sqrt(500 / 3))
    assert r["last_task_median"] == 12.5
    flock = _rec(recs, "hetero", "flock", 5, 0)  # the capped episode counts at the cap
    assert flock["success_rate"] == pytest.approx(2 / 3)
    assert flock["median"] == 90 and flock["mean"] == pytest.approx((80 + 90 + CAP) / 3)
    assert flock["last_task_median"] == 45  # [40, 45, 300 censored]
    cov = _rec(recs, "explore", "flock", 3)  # never reached -> censored at mission time 100
    assert cov["coverage_time_median"] == 50 and cov["coverage_reached"] == 2
    assert _rec(recs, "hetero", "ideal", 5, 1)["std"] == pytest.approx(3.0)


def test_report_tables_ratios_checks(results):
    text = write_report(results).read_text()
    assert "## hetero" in text and "## multi_task" in text and "## explore" in text
    assert "| del | 3 | 0 | 4 | 1 | 100 | 25.0 | 25.0 | 12.9 | 15.0 | 17.5–32.5 |" in text
    assert "del/flock" in text and "| 3 | 0 | 0.25 | 2.08 |" in text  # 25/100, 25/12
    assert "| all | 0 | 0.21 | 1.82 |" in text  # pooled: 20/95, 20/11
    fail = ("- **FAIL** multi_task: median mission time ideal ≤ del < flock at N=5, faults=0 — "
            "ideal 20.0 s, del 60.0 s, flock 45.0 s")
    assert fail in text
    assert "- **PASS** multi_task: median mission time ideal ≤ del < flock at N=3" in text
    assert "- **PASS** hetero: del/flock median mission time ≤ 0.6 at faults=0, pooled" in text
    assert "- **PASS** hetero: del median mission time rises (strictly) with faults" in text
    assert "- **PASS** explore: median coverage time heuristic < rendezvous at N=3" in text
    assert ("- **FAIL** explore: median coverage time heuristic < flock at N=3, faults=0 — "
            "heuristic 60.0 s, flock 50.0 s") in text
    assert "ValueError: boom" in text and "`abc123`" in text
    assert "2026-01-01T00:00:00+00:00 … 2026-01-03T00:00:00+00:00" in text


def test_report_published_side_by_side(results):
    text = write_report(results).read_text()
    # Table 4.1 mean of ideal at 0 faults: published 27.968 s, ours mean(8..16, 6..14) = 11
    assert "| L1264 | mean mission time (s) of ideal | 0 | all | 27.968 | 11.0 | 6 |" in text
    assert "| L1229 | mean mission time (s): flock − del | all | all | 35 |" in text
    assert "L845" not in text  # coverage has no rows here
    assert "“Additionally, the proposed method was 35s faster than the flock method.”" in text


def test_plots_and_csv(results, tmp_path):
    from PIL import Image

    out = tmp_path / "out"
    report = write_report(results, out, fmt="csv")
    assert report == out / "report.md"
    names = ["hetero_mission_time.png", "multi_task_mission_time.png",
             "explore_mission_time.png", "explore_coverage_time.png"]
    for name in names:
        assert f"]({name})" in report.read_text()
        with Image.open(out / name) as im:
            im.verify()
    with (out / "results.csv").open(newline="") as f:
        table = list(csv.DictReader(f))
    assert len(table) == len(load_rows(results))
    assert {"n_robots", "n_faults", "mission_time", "success", "error"} <= set(table[0])
    assert sum(bool(r["error"]) for r in table) == 1


def test_deterministic(results, tmp_path):
    a = write_report(results, tmp_path / "a").read_bytes()
    b = write_report(results, tmp_path / "b").read_bytes()
    assert a == b
    with pytest.raises(ValueError, match="fmt"):
        write_report(results, fmt="html")


def _seed_lines() -> list[str] | None:
    here = Path(__file__).resolve()
    for root in (here.parents[2] / "shared", here.parents[3] / "shared"):
        if (root / "seeds" / SEED).exists():
            return (root / "seeds" / SEED).read_text(encoding="utf-8").splitlines()
    return None


def test_published_claims_are_verbatim():
    lines = _seed_lines()
    for study, pub in PUBLISHED.items():
        for c in [*pub["setup"], *pub["claims"]]:
            assert c["claim"].strip() and isinstance(c["line"], int) and c["line"] > 0
            # The seed text sits beside the repo in development (../shared), not on CI.
            if lines is not None:
                assert c["claim"] in claim_source(c, lines), (study, c["line"])
    values = [c["value"] for c in PUBLISHED["hetero"]["claims"] if c.get("policy") == "del"]
    assert values == [40.158, 48.63, 53.097]
