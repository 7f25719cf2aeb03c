"""``epizoo-bench`` (also ``python -m eval``): run studies, write reports, list what exists.

    epizoo-bench list
    epizoo-bench run STUDY.yaml [--out DIR] [--workers N] [--backend process|ray]
                                [--ray-address ADDR] [--no-progress]
    epizoo-bench report RESULTS_DIR [--out DIR] [--format md|csv]

``run`` takes a study file or the name of a shipped one (``smoke``,
``multi_task``, ...); results go to ``DIR/<study>.jsonl`` (default
``results/<study>``) and the same command resumes an interrupted run. The
study is validated completely before any episode runs.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from eval.study import STUDIES_DIR, StudyError, load_study, shipped_names


def output_problems(out: Path) -> list[str]:
    """Why results cannot be written under ``out`` (nothing is created to find out)."""
    probe = out
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        what = "is" if probe == out else f"lies under {str(probe)!r}, which is"
        return [f"--out {str(out)!r} {what} a file; allowed: a directory (new or existing)"]
    if not os.access(probe, os.W_OK | os.X_OK):
        return [f"--out {str(out)!r}: {str(probe)!r} is not writable; allowed: a directory "
                "you can write"]
    return []


def _run(args: argparse.Namespace) -> int:
    from eval.runner import ResultsLocked, run_study

    problems, study = [], None
    try:
        study = load_study(args.study)
    except StudyError as e:
        problems.append(str(e))
    if args.workers < 1:
        problems.append(f"--workers {args.workers}; allowed: an int >= 1")
    out = Path(args.out) if args.out else Path("results") / (study.name if study else "")
    if args.out or study:
        problems += output_problems(out)
    if problems:  # all of them at once, before anything is written
        for msg in problems:
            print(f"epizoo-bench: {msg}", file=sys.stderr)
        return 2
    n_jobs = len(study.jobs())
    print(f"study {study.name}: {n_jobs} episodes -> {out / (study.name + '.jsonl')}",
          file=sys.stderr)
    try:
        s = run_study(study, out, workers=args.workers, backend=args.backend,
                      ray_address=args.ray_address, progress=not args.no_progress)
    except ResultsLocked as e:
        print(f"epizoo-bench: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ninterrupted: finished episodes are kept; run the same command to resume",
              file=sys.stderr)
        return 130
    print(f"{s.ran} episodes run, {s.skipped} already done, {s.errors} errors -> {s.path}",
          file=sys.stderr)
    return 0


def _report(args: argparse.Namespace) -> int:
    from eval.report import write_report

    results = Path(args.results)
    if not results.is_dir():
        print(f"epizoo-bench: results directory {str(results)!r} does not exist", file=sys.stderr)
        return 2
    path = write_report(results, Path(args.out) if args.out else None, fmt=args.format)
    print(path)
    return 0


def _list(args: argparse.Namespace) -> int:
    from epizoo.config import PRESETS
    from epizoo.policies import names, policy_class

    print(f"studies ({STUDIES_DIR}):")
    for name in shipped_names():
        # Listing builds no policy: no torch, no model file, any current directory.
        s = load_study(STUDIES_DIR / f"{name}.yaml", build_policies=False)
        pols = ", ".join(p.display for p in s.policies)
        print(f"  {name:<20} {len(s.jobs()):>5} episodes  [{pols}]  {s.description}")
        missing = [v for p in s.policies for k, v in p.policy_params().items()
                   if k in policy_class(p.name).path_params and v and not Path(v).exists()]
        if missing:
            print(f"  {'':<20} repository checkout only: needs {', '.join(missing)}")
    print("policies:")
    for name in names():
        cls = policy_class(name)
        doc = (cls.__doc__ or "").strip().splitlines()[0]
        print(f"  {name:<16} {cls.action_mode:<9} {doc}")
    print(f"scenario presets: {', '.join(sorted(PRESETS))}")
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="epizoo-bench", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run (or resume) a study")
    r.add_argument("study", help="study YAML file, or the name of a shipped study")
    r.add_argument("--out", help="results directory (default results/<study name>)")
    r.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="worker processes (default: all cores); 1 runs in this process")
    r.add_argument("--backend", choices=("process", "ray"), default="process")
    r.add_argument("--ray-address", default=None,
                   help="Ray cluster address for --backend ray (default: start Ray locally)")
    r.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    r.set_defaults(func=_run)
    rep = sub.add_parser("report", help="write report.md (and PNG box plots) for results")
    rep.add_argument("results", help="directory holding the study's *.jsonl files")
    rep.add_argument("--out", help="where to write the report (default: RESULTS)")
    rep.add_argument("--format", choices=("md", "csv"), default="md",
                     help="csv also writes results.csv, one row per episode")
    rep.set_defaults(func=_report)
    ls = sub.add_parser("list", help="shipped studies, registered policies, presets")
    ls.set_defaults(func=_list)
    return p


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    sys.exit(args.func(args))
