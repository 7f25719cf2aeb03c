"""Headline checks of the benchmark report: the orderings and ratios the seed states.

Each check returns ``{study, check, passed, detail}``; a failing check is
reported plainly with its numbers (the report never hides one).
"""

from __future__ import annotations

from typing import Any

from eval.report import (
    HETERO_MAX_RATIO,
    ORDERING_STUDIES,
    STUDY_ORDER,
    _cell_label,
    _cells,
    _finite,
    _median,
    _order,
    _values,
    pooled,
)


def _check(study: str, name: str, passed: bool, detail: str) -> dict[str, Any]:
    return {"study": study, "check": name, "passed": bool(passed), "detail": detail}


def _ordering_checks(recs: list[dict], study: str) -> list[dict]:
    out = []
    for cell in (c for c in _cells(recs, study) if _finite(c["n_robots"]) and c["n_robots"] >= 3):
        med = {p: _median(pooled(recs, study, p, **cell)) for p in ("ideal", "del", "flock")}
        if med["del"] is None or (med["ideal"] is None and med["flock"] is None):
            continue
        names = [p for p in ("ideal", "del", "flock") if med[p] is not None]
        ok = ((med["ideal"] is None or med["ideal"] <= med["del"])
              and (med["flock"] is None or med["del"] < med["flock"]))
        rel = " ≤ ".join(names[:2]) if names[0] == "ideal" else names[0]
        rel = (rel + " < flock") if "flock" in names else rel
        nums = ", ".join(f"{p} {med[p]:.1f} s" for p in names)
        out.append(_check(study, f"median mission time {rel} at {_cell_label(cell)}", ok, nums))
    return out


def _hetero_ratio_checks(recs: list[dict], study: str) -> list[dict]:
    out = []
    for faults in (f for f in _values(recs, study, "n_faults") if f in (0, 1, 2)):
        wheres = [{"n_faults": faults}] + [
            {"n_faults": faults, "n_robots": n} for n in _values(recs, study, "n_robots")]
        for where in wheres:
            d = _median(pooled(recs, study, "del", **where))
            fl = _median(pooled(recs, study, "flock", **where))
            if d is None or not fl:
                continue
            size = f"N={where['n_robots']}" if "n_robots" in where else "pooled over N"
            out.append(_check(study, f"del/flock median mission time ≤ {HETERO_MAX_RATIO} at "
                                     f"faults={faults}, {size}", d / fl <= HETERO_MAX_RATIO,
                              f"{d:.1f} / {fl:.1f} = {d / fl:.2f}"))
    return out


def _fault_trend_check(recs: list[dict], study: str) -> list[dict]:
    faults = _values(recs, study, "n_faults")
    med = [(f, _median(pooled(recs, study, "del", n_faults=f))) for f in faults]
    med = [(f, m) for f, m in med if m is not None]
    if len(med) < 2:
        return []
    ok = all(a[1] < b[1] for a, b in zip(med, med[1:], strict=False))
    nums = " → ".join(f"{m:.1f} s at faults={f}" for f, m in med)
    return [_check(study, "del median mission time rises (strictly) with faults, pooled over N",
                   ok, nums)]


def _explore_checks(recs: list[dict], study: str) -> list[dict]:
    out = []
    for cell in _cells(recs, study):
        h = _median(pooled(recs, study, "heuristic", "coverage_time", **cell))
        for other in ("rendezvous", "flock"):
            o = _median(pooled(recs, study, other, "coverage_time", **cell))
            if h is not None and o is not None:
                out.append(_check(study, f"median coverage time heuristic < {other} at "
                                         f"{_cell_label(cell)}", h < o,
                                  f"heuristic {h:.1f} s, {other} {o:.1f} s"))
    return out


def _mtsp_checks(recs: list[dict], study: str) -> list[dict]:
    """Fig. 5.7 (L1517): mcts beats the baseline in every cell, by more with two faults;
    mcts <= mtsp_epistemic; decision latency per policy (the issue's 1 s p95 bar for mcts)."""
    out = []
    for cell in _cells(recs, study):
        m = _median(pooled(recs, study, "mcts", **cell))
        b = _median(pooled(recs, study, "mtsp_backtrack", **cell))
        if m is not None and b is not None:
            out.append(_check(study, f"median mission time mcts < mtsp_backtrack at "
                                     f"{_cell_label(cell)}", m < b,
                              f"mcts {m:.1f} s, mtsp_backtrack {b:.1f} s"))
    margin = {}
    for f in (1, 2):
        m = _median(pooled(recs, study, "mcts", n_faults=f))
        b = _median(pooled(recs, study, "mtsp_backtrack", n_faults=f))
        if m is not None and b:
            margin[f] = (b - m) / b
    if len(margin) == 2:
        out.append(_check(study, "margin (1 − mcts/mtsp_backtrack median mission time) larger "
                                 "with two faults than with one, pooled", margin[2] > margin[1],
                          f"one fault {margin[1]:+.1%}, two faults {margin[2]:+.1%}"))
    m = _median(pooled(recs, study, "mcts"))
    e = _median(pooled(recs, study, "mtsp_epistemic"))
    if m is not None and e is not None:
        out.append(_check(study, "median mission time mcts ≤ mtsp_epistemic, pooled", m <= e,
                          f"mcts {m:.1f} s, mtsp_epistemic {e:.1f} s"))
    for policy in ("mcts", "mtsp_epistemic", "mtsp_backtrack"):
        p95 = [v for r in recs if r["study"] == study and r["policy"] == policy
               for v in r.get("decision_ms_p95s", [])]
        med = [v for r in recs if r["study"] == study and r["policy"] == policy
               for v in r.get("decision_ms_medians", [])]
        if p95:
            worst = max(p95)
            out.append(_check(study, f"{policy} decision latency p95 ≤ 1000 ms in every episode",
                              worst <= 1000.0, f"median of episode medians "
                              f"{_median(med):.2f} ms, of episode p95s {_median(p95):.2f} ms, "
                              f"worst p95 {worst:.1f} ms"))
    return out


def headline_checks(recs: list[dict]) -> list[dict[str, Any]]:
    """DESIGN §8's orderings, evaluated where the data exist: {study, check, passed, detail}."""
    out = []
    for study in sorted({r["study"] for r in recs}, key=lambda s: _order(s, STUDY_ORDER)):
        if study in ORDERING_STUDIES:
            out += _ordering_checks(recs, study)
        if study == "hetero":
            out += _hetero_ratio_checks(recs, study)
        if study in ("hetero", "coverage"):
            out += _fault_trend_check(recs, study)
        if study == "explore":
            out += _explore_checks(recs, study)
        if study == "mtsp":
            out += _mtsp_checks(recs, study)
    return out


def _checks_section(recs: list[dict]) -> list[str]:
    checks = headline_checks(recs)
    fails = sum(not c["passed"] for c in checks)
    out = ["## Headline checks", ""]
    if not checks:
        return [*out, "No headline check has data here (they cover studies single_task, "
                      "multi_task, coverage, hetero at N ≥ 3, and explore).", ""]
    out += [f"{len(checks) - fails} PASS, {fails} FAIL (only checks whose data exist).", ""]
    out += [f"- **{'PASS' if c['passed'] else 'FAIL'}** {c['study']}: {c['check']} — {c['detail']}"
            for c in checks]
    return [*out, ""]


# -- box plots --------------------------------------------------------------------------------
