"""Smoke test for bench/throughput.py: ``--quick`` runs and prints its tables; no timing checks."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEADER = ("| N | env-steps/s b=0 | env-steps/s b=1 | env-steps/s b=2 | agent-steps/s b=0 | "
          "agent-steps/s b=1 | agent-steps/s b=2 | MPE2 agent-steps/s | ratio b=0 | "
          "ratio b=1 |")
SCALE_HEADER = ("| N | steps/s b=0 | steps/s b=1 | steps/s b=2 | cost b=1 (us/step) | "
                "cost b=2 (us/step) |")
NUM = r"-?[0-9]+\.[0-9]+"


def test_throughput_quick_prints_tables():
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "throughput.py"), "--quick"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout

    # main table: belief orders 0 and 1 filled in at N=5 (order 2 is skipped with --quick)
    assert HEADER in out, out
    row = re.search(rf"^\| 5 \| ({NUM}) \| ({NUM}) \|  \| ({NUM}) \| ({NUM}) \|", out,
                    flags=re.MULTILINE)
    assert row is not None, out
    assert all(float(g) > 0 for g in row.groups()), row.group(0)

    # scaling table: every quick N with steps/s for orders 0, 1, 2 and two cost cells
    assert SCALE_HEADER in out, out
    for n in (2, 4, 8):
        line = re.search(rf"^\| {n} \| ({NUM}) \| ({NUM}) \| ({NUM}) \| ({NUM})[^|]* \| "
                         rf"({NUM})[^|]* \|$", out, flags=re.MULTILINE)
        assert line is not None, (n, out)
        assert all(float(g) > 0 for g in line.groups()[:3]), line.group(0)

    # fitted-exponent lines (value or n/a: noise may leave too few positive differences)
    for k, target in ((1, 2), (2, 3)):
        fit = re.search(rf"^- belief_order={k}: fitted exponent p = ({NUM}|n/a)\b.*"
                        rf"target order {k}: p <~ {target}", out, flags=re.MULTILINE)
        assert fit is not None, (k, out)

    assert re.search(r"^- N=8: belief_order=1 env-steps/s >= 0\.5 x belief_order=0: "
                     rf"(PASS|FAIL) \(ratio {NUM}", out, flags=re.MULTILINE), out


def test_planners_quick_prints_latency_table():
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "planners.py"), "--quick"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    for preset, n in (("multi_task", 2), ("multi_task", 5), ("hetero", 4)):
        row = re.search(rf"^\| {preset} \| {n} \| ([0-9]+) \| ({NUM}) \| ({NUM}) \|", out,
                        flags=re.MULTILINE)
        assert row is not None, (preset, n, out)
        assert int(row.group(1)) > 0 and float(row.group(3)) >= float(row.group(2)) > 0
    assert re.search(r"^GA per allocation \(hetero N=4\): [0-9]+ calls", out, flags=re.MULTILINE)
    assert re.search(r"^- N=5: p95 decision latency .* (PASS|FAIL)", out, flags=re.MULTILINE)


def test_single_env_prints_rates_and_targets():
    """bench/single_env.py runs a tiny race and prints every row and every target line
    (a verdict or "not measured" where mpe2 is missing); no timing checks."""
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "single_env.py"),
                           "--rounds", "1", "--steps", "5"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    for name, n in (("epizoo primitive", 3), ("epizoo primitive", 5),
                    ("epizoo waypoint \\(held 20\\)", 5)):
        row = re.search(rf"^\| {name} \| {n} \| ({NUM}) \| ({NUM}) \|", out, flags=re.MULTILINE)
        assert row is not None, (name, out)
        assert float(row.group(2)) == pytest.approx(float(row.group(1)) * n, rel=1e-3)
    for target in ("primitive N=3 / MPE2", "primitive N=5 / MPE2", "waypoint / primitive N=5"):
        assert re.search(rf"^\| {target} \| .*\| (PASS|FAIL|not measured) \|", out,
                         flags=re.MULTILINE), (target, out)


def test_del_params_prints_a_paired_row_per_variant():
    """bench/del_params.py on one tiny cell: a row per variant, the first at ratio 1."""
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "del_params.py"),
                           "--cells", "laptop/3", "--seeds", "0-1", "--variants", "{}",
                           '{"believed_margin": null}'],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = re.findall(rf"^\| laptop/3 \| `(.*)` \| ({NUM}) \| ({NUM}) \| (\d+) / (\d+) \| "
                      r"(\d+)/2 \|", proc.stdout, flags=re.MULTILINE)
    assert [r[0] for r in rows] == ["{}", '{"believed_margin": null}'], proc.stdout
    assert float(rows[0][2]) == 1.0 and rows[0][3:5] == ("0", "0")


def test_del_params_refuses_a_variant_that_is_not_an_object():
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "del_params.py"),
                           "--cells", "laptop/3", "--seeds", "0", "--variants", "[1]"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "not JSON objects" in proc.stderr, proc.stderr


@pytest.mark.parametrize("policies", [["del"], ["del", "greedy_frontier"]])
def test_del_vs_greedy_rows_have_the_header_columns(policies):
    """bench/del_vs_greedy.py prints the comparison columns only when both were run."""
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "del_vs_greedy.py"),
                           "--cells", "laptop/3", "--seeds", "0", "--policies", *policies],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("|")]
    head, rule, row = lines
    assert row.startswith("| laptop/3 | ")
    assert head.count("|") == rule.count("|") == row.count("|"), proc.stdout
    assert ("del/greedy" in head) == ("greedy_frontier" in policies)
