"""The converge study's report (Ch. 6.4): success tables, Fig. 6.6/6.8-style plots, headline checks.

    python -m eval.converge_report docs/results        # -> docs/results/converge.md + PNGs

Reads ``converge*.jsonl`` rows (from ``eval/studies/converge.yaml`` and the
optional ``converge_learned.yaml``). Per (experiment, cell, policy): episodes,
errors, success rate, and the time to convergence (simulated seconds until a
valid configuration was occupied) over the successful episodes — median and
IQR. Headline checks, printed as they come out, pass or fail:

1. ``aif_higher``'s success rate is strictly higher than ``aif_first``'s in
   every cell;
2. ``aif_higher``'s success rate drops by at most 10 points from the smallest
   to the largest cell of each experiment (the seed's "no significant
   decrease", L1793/L1811).
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

POLICIES = ("aif_higher", "aif_first", "nearest_goal", "learned_converge")
EXPERIMENTS = {"rendezvous": "Experiment 1 (Fig. 6.6): everyone at one goal",
               "distinct": "Experiment 2 (Fig. 6.8): every robot at its own goal"}
MAX_DROP = 10.0


def load(results_dir: Path) -> list[dict[str, Any]]:
    rows: dict[str, dict] = {}
    for path in sorted(results_dir.glob("converge*.jsonl")):
        for line in path.read_text().splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            rows[row["job_id"]] = row
    return list(rows.values())


def summarize(rows: list[dict]) -> dict[tuple, dict[str, Any]]:
    """(mission, n_robots, n_goals, policy) -> n, errors, success %, convergence times."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        c = r["cell"]
        groups[(c["mission"], c["n_robots"], c["n_goals"], r["policy"])].append(r)
    out = {}
    for key, rs in groups.items():
        ok = [r for r in rs if r["error"] is None]
        wins = [r for r in ok if r["metrics"]["success"]]
        times = [r["metrics"]["convergence_time"] for r in wins]
        out[key] = {"n": len(ok), "errors": len(rs) - len(ok),
                    "success": 100.0 * len(wins) / len(ok) if ok else float("nan"),
                    "times": times,
                    "median": float(np.median(times)) if times else float("nan"),
                    "q1": float(np.percentile(times, 25)) if times else float("nan"),
                    "q3": float(np.percentile(times, 75)) if times else float("nan")}
    return out


def _cells(summary: dict, mission: str) -> list[tuple[int, int]]:
    return sorted({(k[1], k[2]) for k in summary if k[0] == mission})


def _policies(summary: dict) -> list[str]:
    present = {k[3] for k in summary}
    return [p for p in POLICIES if p in present] + sorted(present - set(POLICIES))


def checks(summary: dict) -> list[dict[str, Any]]:
    out = []
    for mission in EXPERIMENTS:
        cells = _cells(summary, mission)
        for n, g in cells:
            hi, fo = summary.get((mission, n, g, "aif_higher")), summary.get(
                (mission, n, g, "aif_first"))
            if hi and fo:
                out.append({"check": f"{mission} N={n} goals={g}: aif_higher success > aif_first",
                            "passed": hi["success"] > fo["success"],
                            "detail": f"{hi['success']:.0f} % vs {fo['success']:.0f} %"})
        if len(cells) >= 2 and all((mission, *c, "aif_higher") in summary
                                   for c in (cells[0], cells[-1])):
            small = summary[(mission, *cells[0], "aif_higher")]["success"]
            large = summary[(mission, *cells[-1], "aif_higher")]["success"]
            out.append({"check": f"{mission}: aif_higher success drops <= {MAX_DROP:.0f} points "
                                 f"from N={cells[0][0]}, goals={cells[0][1]} to "
                                 f"N={cells[-1][0]}, goals={cells[-1][1]}",
                        "passed": small - large <= MAX_DROP,
                        "detail": f"{small:.0f} % -> {large:.0f} % "
                                  f"({small - large:+.0f} points drop)"})
    return out


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot(summary: dict, mission: str, path: Path) -> Path | None:
    """Success rate (bars) and time to convergence (median, IQR) per cell and policy."""
    cells = _cells(summary, mission)
    policies = [p for p in _policies(summary)
                if any((mission, *c, p) in summary for c in cells)]
    if not cells or not policies:
        return None
    plt = _pyplot()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(max(6.0, 0.9 * len(cells) + 2), 6.5),
                                   sharex=True)
    width = 0.8 / len(policies)
    x = np.arange(len(cells))
    colors = plt.get_cmap("tab10").colors
    for k, p in enumerate(policies):
        s = [summary.get((mission, *c, p)) for c in cells]
        succ = [v["success"] if v else np.nan for v in s]
        med = np.array([v["median"] if v else np.nan for v in s])
        lo = med - np.array([v["q1"] if v else np.nan for v in s])
        hi = np.array([v["q3"] if v else np.nan for v in s]) - med
        xs = x + (k - (len(policies) - 1) / 2) * width
        ax1.bar(xs, succ, width, label=p, color=colors[k % 10])
        ax2.errorbar(xs, med, yerr=[lo, hi], fmt="o", color=colors[k % 10], capsize=3)
    labels = ([f"N={n}\n|G|={g}" for n, g in cells] if mission == "rendezvous"
              else [f"N=|G|={n}" for n, _ in cells])
    ax2.set_xticks(x, labels)
    ax1.set_ylabel("success rate (%)")
    ax1.set_ylim(0, 105)
    ax2.set_ylabel("time to convergence (s)\nmedian, IQR; successes")
    ax1.legend(loc="lower left", fontsize=8)
    ax1.set_title(EXPERIMENTS[mission])
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _provenance(rows: list[dict]) -> str:
    commits = sorted({str(r.get("git_commit")) for r in rows})
    seeds = sorted({r["seed"] for r in rows})
    walls = [r["timing"]["wall_time"] for r in rows if r.get("timing")]
    return (f"{len(rows)} episodes, episode seeds {seeds[0]}–{seeds[-1]} ({len(seeds)} per cell "
            f"and policy; the policies were developed on seeds 0–19), code at commit(s) "
            f"{', '.join(c[:10] for c in commits)}; {sum(walls) / 60:.1f} CPU-minutes of "
            f"episodes (1 worker on a shared 2-core machine).")


def write(results_dir: str | Path, out_dir: str | Path | None = None) -> Path:
    """Write ``converge.md`` and ``converge_<experiment>.png``; return the report path."""
    results_dir = Path(results_dir)
    out = Path(out_dir) if out_dir else results_dir
    rows = load(results_dir)
    if not rows:
        raise ValueError(f"no converge*.jsonl rows under {results_dir}")
    summary = summarize(rows)
    policies = _policies(summary)
    lines = ["# converge study (Ch. 6.4)", "", _provenance(rows), "",
             "Success: a valid goal configuration occupied (every robot within 1.5 m of its "
             "goal) within 100 iterations. Time to convergence over successful episodes only.",
             "Policies and every choice the seed leaves open: `epizoo/policies/active_inference.py`"
             ", `epizoo/epistemic/intent.py`, `epizoo/epistemic/tracks.py`. `learned_converge` "
             "(when present) was trained for one cell only; see `converge_learned/README.md`.",
             ""]
    for mission, title in EXPERIMENTS.items():
        cells = _cells(summary, mission)
        if not cells:
            continue
        lines += [f"## {title}", ""]
        head = ["N", "goals"] + [f"{p} success %" for p in policies] + \
            [f"{p} median s (IQR)" for p in policies]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for n, g in cells:
            s = [summary.get((mission, n, g, p)) for p in policies]
            succ = [f"{v['success']:.0f} ({v['n']})" if v else "–" for v in s]
            tim = [f"{v['median']:.0f} ({v['q1']:.0f}–{v['q3']:.0f})" if v and v["times"]
                   else "–" for v in s]
            lines.append("| " + " | ".join([str(n), str(g), *succ, *tim]) + " |")
        png = plot(summary, mission, out / f"converge_{mission}.png")
        if png:
            lines += ["", f"![{mission}]({png.name})", ""]
        errors = sum(summary[k]["errors"] for k in summary if k[0] == mission)
        lines += [f"Errors (episodes that raised): {errors}. Success % cells show "
                  "(episodes).", ""]
    lines += ["## Headline checks", "", "| check | result | numbers |", "|---|---|---|"]
    results = checks(summary)
    for c in results:
        lines.append(f"| {c['check']} | {'PASS' if c['passed'] else 'FAIL'} | {c['detail']} |")
    passed = sum(c["passed"] for c in results)
    lines += ["", f"{passed} of {len(results)} checks pass.", ""]
    path = out / "converge.md"
    path.write_text("\n".join(lines))
    return path


if __name__ == "__main__":
    target = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/results")
    report = write(target, sys.argv[2] if len(sys.argv) > 2 else None)
    print(report.read_text())
