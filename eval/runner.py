"""Run a study's episodes in parallel and append one JSONL row per finished episode.

Results survive: each row is written, flushed and fsynced by the parent as
soon as its episode finishes; re-running the same command skips every job
whose row is already there (errors included: an episode is deterministic);
an interrupted run (Ctrl-C, a killed parent or worker) loses at most the
episodes in flight, and a torn last line is cut off before appending. A
failing episode is recorded with its traceback and the sweep goes on.

Backends: ``process`` (default; ``workers`` worker processes, all cores by
default; ``workers=1`` runs in the calling process) and ``ray`` (the same
jobs as Ray tasks; ``ray.init(address=...)``, local when no address is
given; Ray is the optional extra ``dist``, imported only here and only then).
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

from eval.study import Job, Study

BACKENDS = ("process", "ray")
TIMING_KEY = "timing"
PACKAGES = ("epizoo", "numpy", "scipy", "scikit-image", "gymnasium", "pettingzoo")


@dataclass
class RunSummary:
    path: Path
    total: int
    skipped: int
    ran: int
    errors: int


# -- one episode (runs in a worker) ------------------------------------------------------
def run_job(job: Job) -> dict[str, Any]:
    """Play one job; return its row (``metrics`` or ``error``, never raises)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import numpy as np

    from epizoo.config import from_dict
    from epizoo.envs.gossip import GossipEnv
    from epizoo.policies import make_team, policy_class, run_episode

    t0 = time.perf_counter()
    metrics, error, timing = None, None, {}
    try:
        spec = from_dict(job.scenario)
        env = GossipEnv(spec, action_mode=policy_class(job.policy).action_mode, **job.env)
        m = run_episode(env, make_team(job.policy, env, **job.params), seed=job.episode_seed,
                        max_time=job.max_time)
        lat = np.asarray(m.pop("decision_latency")) * 1e3
        view = np.asarray(m.pop("view_latency")) * 1e3
        m.pop("wall_time")
        for k in ("belief_error", "empathy_error"):  # scalars per episode; samples stay out
            m.pop(f"{k}_samples", None)
            stats = m.pop(k, None) or {}
            m[f"{k}_median"], m[f"{k}_p90"] = stats.get("median"), stats.get("p90")
        both = lat + view if len(lat) else lat
        timing = {"decision_ms_median": _stat(np.median, both),
                  "decision_ms_p95": _stat(lambda a: np.percentile(a, 95), both)}
        metrics = _json_safe(m)
    except Exception:  # recorded, and the sweep goes on
        error = traceback.format_exc()
    timing.update(wall_time=time.perf_counter() - t0, worker=os.getpid(),
                  finished_at=datetime.now(timezone.utc).isoformat(timespec="seconds"))
    return {"job_id": job.job_id, "study": job.study, "policy": job.label,
            "policy_name": job.policy, "params": job.params, "seed": job.seed,
            "repetition": job.repetition, "episode_seed": job.episode_seed, "cell": job.cell,
            "scenario": job.scenario, "env": job.env, "metrics": metrics, "error": error,
            TIMING_KEY: timing}


def _stat(f: Callable, a) -> float | None:
    return float(f(a)) if len(a) else None


def _json_safe(x: Any) -> Any:
    """NaN/inf become null (strict JSON); numpy scalars become Python numbers."""
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if hasattr(x, "item"):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


# -- provenance -----------------------------------------------------------------------------
def provenance() -> dict[str, Any]:
    """Package versions and the git commit of the epizoo checkout (None when not in git)."""
    versions = {"python": platform.python_version()}
    for p in PACKAGES:
        try:
            versions[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            versions[p] = None
    root = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                                text=True, timeout=10).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        commit = None
    return {"versions": versions, "git_commit": commit}


# -- the results file -------------------------------------------------------------------------
def completed(path: Path) -> dict[str, dict]:
    """Rows already in ``path`` by job id; a torn last line (killed mid-write) is cut off."""
    if not path.exists():
        return {}
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)
        data = data[:data.rfind(b"\n") + 1]
    rows = {}
    for line in data.decode().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict) and "job_id" in row:
            rows[row["job_id"]] = row
    return rows


class _Writer:
    def __init__(self, path: Path, extra: dict[str, Any]) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.f = open(path, "a", encoding="utf-8")  # noqa: SIM115 - closed in close()
        self.extra = extra

    def write(self, row: dict[str, Any]) -> None:
        self.f.write(json.dumps({**row, **self.extra}, sort_keys=True) + "\n")
        self.f.flush()
        os.fsync(self.f.fileno())

    def close(self) -> None:
        self.f.close()


# -- running ----------------------------------------------------------------------------------
def run_study(study: Study, out_dir: str | Path, workers: int | None = None,
              backend: str = "process", ray_address: str | None = None,
              progress: bool = True) -> RunSummary:
    """Run every job of ``study`` not already in ``out_dir/<name>.jsonl``; see the module doc."""
    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r}; allowed: {BACKENDS}")
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers={workers!r}; allowed: an int >= 1")
    path = Path(out_dir) / f"{study.name}.jsonl"
    jobs = study.jobs()
    done = completed(path)
    pending = [j for j in jobs if j.job_id not in done]
    writer = _Writer(path, provenance())
    bar = _Progress(len(jobs), len(jobs) - len(pending), enabled=progress)
    errors = 0
    try:
        if backend == "ray":
            rows = _run_ray(pending, workers, ray_address)
        elif workers == 1:
            rows = (run_job(j) for j in pending)
        else:
            rows = _run_processes(pending, workers)
        for row in rows:
            writer.write(row)
            errors += row["error"] is not None
            bar.tick(row["error"] is not None)
    finally:
        writer.close()
        bar.close()
    return RunSummary(path, len(jobs), len(jobs) - len(pending), len(pending), errors)


def _watch_parent(parent: int) -> None:
    """Worker initializer: exit when the parent dies (SIGKILL leaves no one to collect rows)."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _run_processes(jobs: list[Job], workers: int) -> Iterator[dict[str, Any]]:
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_watch_parent,
                               initargs=(os.getpid(),))
    try:
        futures = {pool.submit(run_job, j) for j in jobs}
        while futures:
            finished, futures = wait(futures, return_when=FIRST_COMPLETED)
            for f in sorted(finished, key=id):
                yield f.result()
    finally:
        # Ctrl-C or a broken pool: drop what is queued, stop what is running.
        for p in list(getattr(pool, "_processes", {}).values()):
            p.terminate()
        pool.shutdown(wait=False, cancel_futures=True)


def _run_ray(jobs: list[Job], workers: int, address: str | None) -> Iterator[dict[str, Any]]:
    try:
        import ray
    except ImportError as e:
        raise RuntimeError('--backend ray needs Ray: pip install "epizoo[dist]"') from e
    started = not ray.is_initialized()
    if started:
        kwargs = {"address": address} if address else {"num_cpus": workers}
        ray.init(include_dashboard=False, log_to_driver=False, **kwargs)
    remote = ray.remote(num_cpus=1)(run_job)
    try:
        refs = [remote.remote(j) for j in jobs]
        while refs:
            ready, refs = ray.wait(refs, num_returns=1)
            for r in ready:
                yield ray.get(r)
    finally:
        if started:
            ray.shutdown()


class _Progress:
    """One stderr line: done/total, episodes/s, ETA (no dependency; off when not wanted)."""

    def __init__(self, total: int, already: int, enabled: bool) -> None:
        self.total, self.done, self.errors = total, already, 0
        self.start, self.ran = time.perf_counter(), 0
        self.enabled = enabled
        self._draw()

    def tick(self, error: bool) -> None:
        self.done, self.ran, self.errors = self.done + 1, self.ran + 1, self.errors + error
        self._draw()

    def _draw(self) -> None:
        if not self.enabled:
            return
        dt = time.perf_counter() - self.start
        rate = self.ran / dt if dt > 0 and self.ran else 0.0
        eta = (self.total - self.done) / rate if rate else float("nan")
        eta_s = f"{eta:5.0f} s" if math.isfinite(eta) else "    ? s"
        err = f", {self.errors} errors" if self.errors else ""
        sys.stderr.write(f"\r[{self.done:>5}/{self.total}] {rate:5.2f} ep/s  ETA {eta_s}{err}")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


def strip_timing(rows: Iterable[dict]) -> dict[str, dict]:
    """Rows by job id without their timing fields (for comparing runs)."""
    return {r["job_id"]: {k: v for k, v in r.items() if k != TIMING_KEY} for r in rows}
