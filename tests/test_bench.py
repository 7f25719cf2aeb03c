"""Smoke test for bench/throughput.py: ``--quick`` runs and prints its table; no timing checks."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEADER = "| N | epizoo env-steps/s | epizoo agent-steps/s | MPE2 agent-steps/s | ratio |"


def test_throughput_quick_prints_table():
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "throughput.py"), "--quick"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert HEADER in out, out
    row = re.search(r"^\| 5 \| ([0-9.]+) \| ([0-9.]+) \|", out, flags=re.MULTILINE)
    assert row is not None, out
    assert float(row.group(1)) > 0 and float(row.group(2)) > 0, row.group(0)
