"""Turn benchmark results (JSONL rows from :mod:`eval.runner`) into ``report.md``.

    from eval.report import write_report
    write_report("results/hetero")            # results/hetero/report.md + PNG box plots
    write_report("results", "out", fmt="csv")  # also out/results.csv, one row per episode

Statistics, per (study, policy, cell) where the cell is every swept value
(``n_robots``, ``n_faults`` -- absent means 0 -- and any other key):

- mission time (s) over every episode that did not raise; an unsuccessful
  episode counts at the ``mission_time`` it was stopped at, i.e. the cap it
  reached (``scenario.world.max_time`` when the row has none);
- median, mean, std (ddof=1, 0 for one episode), q1/q3 (numpy's linear
  percentiles), IQR = q3 - q1;
- coverage time: an episode that never reached the coverage target counts at
  its mission time (censored), unless no episode of the group reached it;
- last-task time: the last entry of ``task_times`` when every task was done,
  else the mission time (censored); skipped when the episode had no tasks.

Everything is sorted, and nothing but the rows goes into ``report.md``, so the
same rows give a byte-identical report.
"""

from __future__ import annotations

import csv
import json
import math
from collections import Counter, defaultdict
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from eval.published import PUBLISHED

STUDY_ORDER = ("explore", "coverage", "single_task", "multi_task", "hetero", "mtsp", "signal")
POLICY_ORDER = ("ideal", "del", "heuristic", "rendezvous", "flock", "greedy_frontier", "random")
MAIN_KEYS = ("n_robots", "n_faults")
ORDERING_STUDIES = ("single_task", "multi_task", "coverage", "hetero")
HETERO_MAX_RATIO = 0.6


# -- loading ----------------------------------------------------------------------------------
def _num_key(v: Any) -> tuple:
    if isinstance(v, bool | int | float) and not (isinstance(v, float) and math.isnan(v)):
        return (0, float(v), "")
    return (1, 0.0, json.dumps(v, sort_keys=True))


def _order(name: str, order: tuple[str, ...]) -> tuple:
    return (order.index(name), "") if name in order else (len(order), name)


def cell_key(cell: dict[str, Any]) -> tuple:
    """A sortable key for a cell: team size, faults, then the other keys by name."""
    rest = sorted(k for k in cell if k not in MAIN_KEYS)
    return tuple((k, _num_key(cell.get(k))) for k in (*MAIN_KEYS, *rest))


def _row_key(row: dict[str, Any]) -> tuple:
    return (_order(row["study"], STUDY_ORDER), _order(row["policy"], POLICY_ORDER),
            cell_key(row["cell"]), _num_key(row.get("seed")), _num_key(row.get("repetition")),
            str(row.get("job_id")))


def _normalize(row: dict[str, Any]) -> dict[str, Any]:
    cell = dict(row.get("cell") or {})
    scenario = row.get("scenario") or {}
    cell.setdefault("n_robots", (scenario.get("robots") or {}).get("n_robots"))
    # A study's overrides (not its grid) may set the faults: the episode's scenario has them.
    cell.setdefault("n_faults", (scenario.get("faults") or {}).get("n_faults", 0))
    return {**row, "study": str(row.get("study")), "policy": str(row.get("policy")),
            "cell": cell}


def load_rows(results_dir: str | Path) -> list[dict[str, Any]]:
    """Every row of every ``*.jsonl`` under ``results_dir``; bad lines reported and skipped,
    job ids deduped.

    Files are read in sorted path order; a later row with the same ``job_id``
    replaces an earlier one. Rows come back sorted by (study, policy, cell, seed).
    """
    from eval.runner import read_jsonl

    root = Path(results_dir)
    by_id: dict[Any, dict[str, Any]] = {}
    for i, path in enumerate(sorted(root.rglob("*.jsonl"))):
        # A line that is not UTF-8 / JSON (torn by a killed writer) is reported by number.
        for j, row in read_jsonl(path):
            by_id[row.get("job_id") or ("no-id", i, j)] = _normalize(row)
    return sorted(by_id.values(), key=_row_key)


# -- per-episode values -----------------------------------------------------------------------
def _finite(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _cap(row: dict[str, Any]) -> float | None:
    cap = ((row.get("scenario") or {}).get("world") or {}).get("max_time")
    return float(cap) if _finite(cap) else None


def mission_time(row: dict[str, Any]) -> float | None:
    """Seconds this episode counts for (None for an error row); see the module doc."""
    m = row.get("metrics")
    if row.get("error") or not m:
        return None
    t = m.get("mission_time")
    return float(t) if _finite(t) else _cap(row)


def _censored(t: Any, fallback: float | None) -> float | None:
    return float(t) if _finite(t) else fallback


def last_task_time(row: dict[str, Any]) -> float | None:
    m, t = row.get("metrics") or {}, mission_time(row)
    if t is None or not m.get("tasks_total"):
        return None
    times = [x for x in m.get("task_times") or [] if _finite(x)]
    done = m.get("tasks_done", len(times)) >= m["tasks_total"]
    return float(times[-1]) if done and times else t


# -- statistics -------------------------------------------------------------------------------
def describe(values: Iterable[float]) -> dict[str, float | None]:
    """median, mean, std (ddof=1; 0 for one value), q1, q3, iqr, min, max of ``values``."""
    x = np.asarray(list(values), dtype=float)
    if x.size == 0:
        return dict.fromkeys(("median", "mean", "std", "q1", "q3", "iqr", "min", "max"))
    q1, med, q3 = (float(v) for v in np.percentile(x, [25, 50, 75]))
    std = float(np.std(x, ddof=1)) if x.size > 1 else 0.0
    return {"median": med, "mean": float(np.mean(x)), "std": std, "q1": q1, "q3": q3,
            "iqr": q3 - q1, "min": float(x.min()), "max": float(x.max())}


BELIEF_KEYS = ("belief_error_median", "belief_error_p90", "empathy_error_median",
               "empathy_error_p90")


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def _group(rows: list[dict[str, Any]]) -> dict[tuple, list[dict[str, Any]]]:
    groups: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(r["study"], r["policy"], json.dumps(r["cell"], sort_keys=True))].append(r)
    return groups


def _record(study: str, policy: str, cell: dict, rows: list[dict]) -> dict[str, Any]:
    ok = [r for r in rows if mission_time(r) is not None]
    times = [mission_time(r) for r in ok]
    reached = [r["metrics"].get("coverage_time") for r in ok]
    cov = ([_censored(c, t) for c, t in zip(reached, times, strict=True)]
           if any(_finite(c) for c in reached) else [])
    last = [v for v in (last_task_time(r) for r in ok) if v is not None]
    succ = sum(bool(r["metrics"].get("success")) for r in ok)
    belief = {k: _median([v for v in (r["metrics"].get(k) for r in ok) if _finite(v)])
              for k in BELIEF_KEYS}
    return {"study": study, "policy": policy, "cell": cell,
            "n_robots": cell.get("n_robots"), "n_faults": cell.get("n_faults", 0),
            "episodes": len(rows), "errors": len(rows) - len(ok), "n": len(ok),
            "successes": succ, "success_rate": succ / len(ok) if ok else None,
            **describe(times), "mission_times": times,
            "coverage_times": cov, "coverage_reached": sum(_finite(c) for c in reached),
            "coverage_time_median": _median(cov), "last_task_median": _median(last),
            **belief, "caps": sorted({c for c in map(_cap, rows) if c is not None}),
            "decision_ms_p95s": [r.get("timing", {}).get("decision_ms_p95") for r in ok
                                 if r.get("timing", {}).get("decision_ms_p95") is not None],
            "decision_ms_medians": [r.get("timing", {}).get("decision_ms_median") for r in ok
                                    if r.get("timing", {}).get("decision_ms_median")
                                    is not None]}


def summarize(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One record per (study, policy, cell): counts, success rate, mission-time statistics.

    Keys: study, policy, cell, n_robots, n_faults, episodes, errors, n (episodes
    without error), successes, success_rate, median, mean, std, q1, q3, iqr,
    min, max (mission time, s), mission_times, coverage_times, coverage_reached,
    coverage_time_median, last_task_median, caps, decision_ms_p95s and
    decision_ms_medians (each episode's decision-latency p95 / median, ms), and the median
    over episodes of each episode's belief_error_median / _p90 and empathy_error_median /
    _p90 (m; None when the rows carry none, e.g. older results or nobody was ever
    disconnected).
    """
    rows = [_normalize(r) for r in rows]
    recs = [_record(s, p, json.loads(c), g) for (s, p, c), g in _group(rows).items()]
    return sorted(recs, key=lambda r: (_order(r["study"], STUDY_ORDER),
                                       _order(r["policy"], POLICY_ORDER), cell_key(r["cell"])))


# -- lookups over records ---------------------------------------------------------------------
def _find(recs: list[dict], study: str, policy: str, **cell: Any) -> list[dict]:
    return [r for r in recs if r["study"] == study and r["policy"] == policy
            and all(r["cell"].get(k) == v for k, v in cell.items() if v is not None)]


def pooled(recs: list[dict], study: str, policy: str, metric: str = "mission_time",
           **cell: Any) -> list[float]:
    """Every episode's value of ``metric`` for a policy, pooled over cells matching ``cell``."""
    key = "mission_times" if metric == "mission_time" else "coverage_times"
    return [v for r in _find(recs, study, policy, **cell) for v in r[key]]


def _cells(recs: list[dict], study: str) -> list[dict]:
    seen = {json.dumps(r["cell"], sort_keys=True) for r in recs if r["study"] == study}
    return sorted((json.loads(c) for c in seen), key=cell_key)


def _values(recs: list[dict], study: str, key: str) -> list[Any]:
    vals = {json.dumps(r["cell"].get(key)) for r in recs if r["study"] == study}
    return sorted((json.loads(v) for v in vals), key=_num_key)


def _ratio(a: float | None, b: float | None) -> float | None:
    return a / b if a is not None and b else None


# -- formatting -------------------------------------------------------------------------------
def _f(x: Any, digits: int = 1) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def _cell_label(cell: dict[str, Any]) -> str:
    parts = [f"N={cell.get('n_robots')}", f"faults={cell.get('n_faults', 0)}"]
    parts += [f"{k}={json.dumps(cell[k])}" for k in sorted(cell) if k not in MAIN_KEYS]
    return ", ".join(parts)


def _table(head: list[str], body: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    return out + ["| " + " | ".join(row) + " |" for row in body] + [""]


def _other_keys(recs: list[dict], study: str) -> list[str]:
    return sorted({k for r in recs if r["study"] == study for k in r["cell"]} - set(MAIN_KEYS))


def _study_table(recs: list[dict], study: str) -> list[str]:
    extra = _other_keys(recs, study)
    head = ["method", "N", "faults", *extra, "n", "errors", "success %", "median (s)",
            "mean (s)", "std (s)", "IQR (s)", "q1–q3 (s)", "coverage median (s)",
            "last task median (s)", "belief err med / p90 (m)", "empathy err med / p90 (m)"]
    body = []
    for r in (r for r in recs if r["study"] == study):
        sr = None if r["success_rate"] is None else 100 * r["success_rate"]
        body.append([r["policy"], str(r["n_robots"]), str(r["n_faults"]),
                     *(json.dumps(r["cell"].get(k)) for k in extra), str(r["n"]),
                     str(r["errors"]), _f(sr, 0), _f(r["median"]), _f(r["mean"]), _f(r["std"]),
                     _f(r["iqr"]), f"{_f(r['q1'])}–{_f(r['q3'])}",
                     _f(r["coverage_time_median"]), _f(r["last_task_median"]),
                     f"{_f(r.get('belief_error_median'))} / {_f(r.get('belief_error_p90'))}",
                     f"{_f(r.get('empathy_error_median'))} / {_f(r.get('empathy_error_p90'))}"])
    return _table(head, body)


def _ratio_table(recs: list[dict], study: str) -> list[str]:
    others = [p for p in ("flock", "ideal") if _find(recs, study, p)]
    if not _find(recs, study, "del") or not others:
        return []
    extra = _other_keys(recs, study)
    head = ["N", "faults", *extra, *(f"del/{p}" for p in others)]
    body = []
    for cell in _cells(recs, study):
        med = {p: _median(pooled(recs, study, p, **cell)) for p in ("del", *others)}
        body.append([str(cell["n_robots"]), str(cell.get("n_faults", 0)),
                     *(json.dumps(cell.get(k)) for k in extra),
                     *(_f(_ratio(med["del"], med[p]), 2) for p in others)])
    for faults in _values(recs, study, "n_faults"):
        med = {p: _median(pooled(recs, study, p, n_faults=faults)) for p in ("del", *others)}
        body.append(["all", str(faults), *("all" for _ in extra),
                     *(_f(_ratio(med["del"], med[p]), 2) for p in others)])
    return ["Ratios of median mission time (`all` = pooled over team sizes):", "",
            *_table(head, body)]


# -- the seed's numbers side by side ----------------------------------------------------------
def _what(c: dict[str, Any]) -> str:
    metric = c.get("metric", "mission_time").replace("_", " ")
    if c["stat"] == "mean_diff":
        return f"mean {metric} (s): {c['policy']} − {c['minus']}"
    if c["stat"] == "median_ratio":
        return f"median {metric}: {c['policy']} / {c['over']} (ratio)"
    return f"{c['stat']} {metric} (s) of {c['policy']}"


def _measured(recs: list[dict], study: str, c: dict[str, Any]) -> tuple[str, str]:
    """Our value of the claim's statistic, and the episode count(s) behind it."""
    metric = c.get("metric", "mission_time")
    where = {"n_faults": c.get("faults"), "n_robots": c.get("n_robots")}
    a = pooled(recs, study, c["policy"], metric, **where)
    if c["stat"] in ("mean", "median", "std"):
        return _f(describe(a)[c["stat"]]), str(len(a))
    if c["stat"] == "mean_diff":
        b = pooled(recs, study, c["minus"], metric, **where)
        diff = float(np.mean(a) - np.mean(b)) if a and b else None
        return _f(diff), f"{len(a)}/{len(b)}"
    parts, counts = [], []
    for n in [*_values(recs, study, "n_robots"), None]:
        x = pooled(recs, study, c["policy"], metric, **{**where, "n_robots": n})
        y = pooled(recs, study, c["over"], metric, **{**where, "n_robots": n})
        parts.append(f"{'all' if n is None else f'N={n}'}: "
                     f"{_f(_ratio(_median(x), _median(y)), 2)}")
        counts.append(f"{len(x)}/{len(y)}")
    return "; ".join(parts), "; ".join(counts)


def _published_value(c: dict[str, Any]) -> str:
    v = c["value"]
    return f"{v[0]:.2f}–{v[1]:.2f}" if isinstance(v, tuple | list) else f"{v:g}"


def _published_section(recs: list[dict], study: str) -> list[str]:
    pub = PUBLISHED.get(study)
    if not pub:
        return []
    sizes = ", ".join(str(n) for n in _values(recs, study, "n_robots"))
    out = [f"### Seed ({pub['section']}, L{pub['line']}) vs measured", "",
           f"Measured values pool our team sizes (N = {sizes}) unless the claim names one; "
           "std is the sample std of the pooled episodes.", ""]
    numeric = [c for c in pub["claims"] if "stat" in c]
    if numeric:
        body = []
        for c in numeric:
            ours, n = _measured(recs, study, c)
            body.append([f"L{c['line']}", _what(c), str(c.get("faults", "all")),
                         str(c.get("n_robots", "all")), _published_value(c), ours, n])
        out += _table(["seed line", "statistic", "faults", "N", "published", "measured",
                       "episodes"], body)
    seen: set[tuple] = set()
    out += ["Seed setup and statements (verbatim):", ""]
    for c in [*pub["setup"], *pub["claims"]]:
        text = " ".join(c["claim"].split())
        if (c["line"], text) not in seen:
            seen.add((c["line"], text))
            out.append(f"- L{c['line']}: “{text}”")
    return [*out, ""]


# -- headline checks --------------------------------------------------------------------------
def _header(rows: list[dict], recs: list[dict], results_dir: Path) -> list[str]:
    files = sorted(str(p.relative_to(results_dir)) for p in results_dir.rglob("*.jsonl"))
    out = ["# epizoo benchmark report", "", f"Input: {len(rows)} episodes from "
           f"{', '.join(f'`{f}`' for f in files) or 'no files'} (deduplicated by job id).", ""]
    body = []
    for study in sorted({r["study"] for r in recs}, key=lambda s: _order(s, STUDY_ORDER)):
        mine = [r for r in recs if r["study"] == study]
        caps = sorted({c for r in mine for c in r["caps"]})
        body.append([study, ", ".join(sorted({r["policy"] for r in mine},
                                             key=lambda p: _order(p, POLICY_ORDER))),
                     str(sum(r["episodes"] for r in mine)), str(sum(r["errors"] for r in mine)),
                     str(sum(r["n"] - r["successes"] for r in mine)),
                     ", ".join(f"{c:g}" for c in caps) or "—"])
    out += _table(["study", "methods", "episodes", "errors", "unsuccessful", "cap (s)"], body)
    commits = sorted({str(r.get("git_commit")) for r in rows})
    versions: dict[str, set[str]] = defaultdict(set)
    for r in rows:
        for k, v in (r.get("versions") or {}).items():
            versions[k].add(str(v))
    done = sorted(str(t) for r in rows if (t := (r.get("timing") or {}).get("finished_at")))
    out += [f"- git commits: {', '.join(f'`{c}`' for c in commits) or '—'}",
            "- versions: " + ("; ".join(f"{k} {', '.join(sorted(v))}"
                                        for k, v in sorted(versions.items())) or "—"),
            f"- finished: {done[0]} … {done[-1]}" if done else "- finished: —", "",
            "Mission time counts every episode that did not raise (success % is over those "
            "too); an unsuccessful episode "
            "counts at the time it was stopped (the cap it reached). Coverage and last-task "
            "times of episodes that never got there count at their mission time. std uses "
            "ddof=1; q1/q3 are linear percentiles; IQR = q3 − q1.", ""]
    return out


def _errors_section(rows: list[dict]) -> list[str]:
    errs = Counter()
    for r in rows:
        if r.get("error") or not r.get("metrics"):
            lines = [ln for ln in str(r.get("error") or "metrics missing").splitlines()
                     if ln.strip()]
            errs[(r["study"], r["policy"], lines[-1].strip() if lines else "?")] += 1
    if not errs:
        return []
    body = [[s, p, f"`{m}`", str(n)] for (s, p, m), n in sorted(errs.items())]
    return ["## Errors", "", *_table(["study", "method", "last line of the traceback", "count"],
                                     body)]


SCALARS = (bool, int, float, str, type(None))


def write_csv(rows: list[dict], path: Path) -> Path:
    """One row per episode: ids, params (JSON), seed, every cell key, every scalar metric, error."""
    cell_keys = sorted({k for r in rows for k in r["cell"]})
    metric_keys = sorted({k for r in rows for k, v in (r.get("metrics") or {}).items()
                          if isinstance(v, SCALARS)})
    base = ["job_id", "study", "policy", "params", "seed", "repetition"]
    cells = [k if k not in base else f"cell_{k}" for k in cell_keys]
    metrics = [k if k not in (*base, *cells) else f"metric_{k}" for k in metric_keys]
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow([*base, *cells, *metrics, "error"])
        for r in rows:
            m = r.get("metrics") or {}
            w.writerow([r.get("job_id"), r["study"], r["policy"],
                        json.dumps(r.get("params") or {}, sort_keys=True), r.get("seed"),
                        r.get("repetition"), *(r["cell"].get(k) for k in cell_keys),
                        *(m.get(k) if isinstance(m.get(k), SCALARS) else None
                          for k in metric_keys), r.get("error") or ""])
    return path


# -- the report -------------------------------------------------------------------------------
def _study_section(recs: list[dict], study: str, out_dir: Path) -> list[str]:
    out = [f"## {study}", ""]
    extra = _other_keys(recs, study)
    if extra:
        out += [f"Plots pool over {', '.join(extra)}.", ""]
    out += _study_table(recs, study) + _ratio_table(recs, study)
    metrics = ("mission_time", "coverage_time") if study == "explore" else ("mission_time",)
    for metric in metrics:
        from eval import plots

        png = plots.plot_study(recs, study, out_dir, metric)
        if png is not None:
            out += [f"![{study} {metric.replace('_', ' ')}]({png.name})", ""]
    return out + _published_section(recs, study)


def write_report(results_dir: str | Path, out_dir: str | Path | None = None,
                 fmt: str = "md") -> Path:
    """Write ``report.md`` (+ ``<study>_mission_time.png``; ``results.csv`` when fmt="csv").

    ``out_dir`` defaults to ``results_dir``. Returns the path of ``report.md``.
    """
    if fmt not in ("md", "csv"):
        raise ValueError(f"fmt={fmt!r}; allowed: 'md', 'csv'")
    results_dir = Path(results_dir)
    out = Path(out_dir) if out_dir is not None else results_dir
    out.mkdir(parents=True, exist_ok=True)
    rows = load_rows(results_dir)
    recs = summarize(rows)
    from eval import checks  # imported here: it builds on this module's helpers

    lines = _header(rows, recs, results_dir) + checks._checks_section(recs)
    for study in sorted({r["study"] for r in recs}, key=lambda s: _order(s, STUDY_ORDER)):
        lines += _study_section(recs, study, out)
    lines += _errors_section(rows)
    path = out / "report.md"
    path.write_text("\n".join(lines).rstrip("\n") + "\n", encoding="utf-8")
    if fmt == "csv":
        write_csv(rows, out / "results.csv")
    return path
