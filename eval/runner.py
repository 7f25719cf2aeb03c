"""Run a study's episodes in parallel and append one JSONL row per finished episode.

Results survive: each row is written, flushed and fsynced by the parent as
soon as its episode finishes; re-running the same command skips every job
whose row is already there (errors included: an episode is deterministic);
an interrupted run (Ctrl-C, a killed parent or worker) loses at most the
episodes in flight, and a torn last line is cut off before appending. A
failing episode is recorded with its traceback and the sweep goes on. A run
holds an exclusive lock on ``<name>.jsonl.lock`` (``flock``, released by the
kernel even on SIGKILL); a second run on the same results file is refused
with :class:`ResultsLocked`, naming the process that holds it.

Backends: ``process`` (default; ``workers`` worker processes, all cores by
default; ``workers=1`` runs in the calling process) and ``ray`` (the same
jobs as Ray tasks; ``ray.init(address=...)``, local when no address is
given; Ray is the optional extra ``dist``, imported only here and only then).
``process`` workers are *spawned*: each imports epizoo afresh, so a policy that a
calling script registers at run time is unknown to them (register it in an
importable module), and a script calling :func:`run_study` with ``workers > 1``
needs the ``if __name__ == "__main__":`` guard.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import multiprocessing
import os
import platform
import socket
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


class ResultsLocked(RuntimeError):
    """Another run is writing the same results file; the message names its holder."""


@contextlib.contextmanager
def results_lock(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``path.lock`` for the block, or raise :class:`ResultsLocked`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = path.with_name(path.name + ".lock")
    f = open(lock, "a+", encoding="utf-8")  # noqa: SIM115 - closed below
    try:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            holder = f.read().strip() or "another process"
            raise ResultsLocked(f"{path} is being written by {holder}; wait for that run to "
                                "end (or stop it), or give another --out") from None
        f.seek(0)
        f.truncate()
        f.write(f"pid {os.getpid()} on {socket.gethostname()} since "
                f"{datetime.now(timezone.utc).isoformat(timespec='seconds')}\n")
        f.flush()
        yield
    finally:
        f.close()  # closing the descriptor releases the lock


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

    from epizoo.policies import make_team, policy_class, run_episode
    from epizoo.registration import env_api

    t0 = time.perf_counter()
    metrics, error, timing = None, None, {}
    try:
        api = env_api(job.env_id)
        spec = api.from_dict(job.scenario)
        env = api.env_class(spec, action_mode=policy_class(job.policy).action_mode, **job.env)
        team = make_team(job.policy, env, **job.policy_params())
        m = run_episode(env, team, seed=job.episode_seed, max_time=job.max_time)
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
def _to_stderr(msg: str) -> None:
    print(f"epizoo-bench: {msg}", file=sys.stderr)


def read_jsonl(path: Path, warn: Callable[[str], None] = _to_stderr
               ) -> Iterator[tuple[int, dict[str, Any]]]:
    """``(line number, row)`` for every JSON-object line of ``path``.

    A line that is not UTF-8, not JSON or not an object is reported through
    ``warn`` with its line number and skipped; the rest of the file is kept.
    """
    for n, raw in enumerate(path.read_bytes().splitlines(), start=1):
        if not raw.strip():
            continue
        try:
            row = json.loads(raw.decode("utf-8"))
        except UnicodeDecodeError as e:
            why = f"not UTF-8 (byte {e.start})"
        except json.JSONDecodeError as e:
            why = f"not JSON ({e.msg}, column {e.colno})"
        else:
            if isinstance(row, dict):
                yield n, row
                continue
            why = f"not a JSON object ({type(row).__name__})"
        warn(f"{path}:{n}: {why}; line skipped")


def is_finished(row: dict[str, Any]) -> bool:
    """A row that records an episode: a job id and its metrics or its error."""
    return (isinstance(row.get("job_id"), str) and
            (isinstance(row.get("metrics"), dict) or isinstance(row.get("error"), str)))


def completed(path: Path, warn: Callable[[str], None] = _to_stderr) -> dict[str, dict]:
    """Finished rows already in ``path`` by job id; a torn last line (killed mid-write) is cut.

    Malformed lines and rows without metrics or error are reported (``warn``,
    with the line number), not counted as done, and left in the file.
    """
    if not path.exists():
        return {}
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)
    rows = {}
    for n, row in read_jsonl(path, warn):
        if is_finished(row):
            rows[row["job_id"]] = row
        else:
            warn(f"{path}:{n}: a row without a job id and metrics or error; not counted as "
                 "done (its job runs again)")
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
    """Run every job of ``study`` not already in ``out_dir/<name>.jsonl``; see the module doc.

    Raises :class:`ResultsLocked` when another run holds that file.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r}; allowed: {BACKENDS}")
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers={workers!r}; allowed: an int >= 1")
    path = Path(out_dir) / f"{study.name}.jsonl"
    with results_lock(path):
        return _run_locked(study, path, workers, backend, ray_address, progress)


def _run_locked(study: Study, path: Path, workers: int, backend: str, ray_address: str | None,
                progress: bool) -> RunSummary:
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
    # Spawned, not forked: the parent has built the study's policies (torch, for a learned
    # one), and a child forked from a process whose OpenMP pool ran waits forever on its
    # locks (seen: a `learned` study hung at 0 % CPU). Each worker imports epizoo once.
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_watch_parent,
                               initargs=(os.getpid(),),
                               mp_context=multiprocessing.get_context("spawn"))
    finished_all = False
    try:
        futures = {pool.submit(run_job, j) for j in jobs}
        while futures:
            finished, futures = wait(futures, return_when=FIRST_COMPLETED)
            for f in sorted(finished, key=id):
                yield f.result()
        finished_all = True
    finally:
        if finished_all:
            # Joined here: a pool left to the interpreter's exit raced it and printed
            # "OSError: Bad file descriptor" after a study with a learned policy.
            pool.shutdown(wait=True)
        else:
            # Ctrl-C, a broken pool or a consumer that stopped: drop what is queued, stop
            # what is running.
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
    """Progress on stderr: done/total, episodes/s, ETA (no dependency; off when not wanted).

    On a terminal one line is redrawn in place (``\\r``); otherwise (a log file, CI,
    a pipe) plain lines are written, at most one per ``PLAIN_EVERY_S`` seconds plus
    the first and the last, so logs stay readable and short.
    """

    PLAIN_EVERY_S = 10.0

    def __init__(self, total: int, already: int, enabled: bool, stream: Any = None) -> None:
        self.total, self.done, self.errors = total, already, 0
        self.start, self.ran = time.perf_counter(), 0
        self.enabled = enabled
        self.stream = sys.stderr if stream is None else stream
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty())
        self._last_plain = -math.inf
        self._draw()

    def tick(self, error: bool) -> None:
        self.done, self.ran, self.errors = self.done + 1, self.ran + 1, self.errors + error
        self._draw()

    def _line(self) -> str:
        dt = time.perf_counter() - self.start
        rate = self.ran / dt if dt > 0 and self.ran else 0.0
        eta = (self.total - self.done) / rate if rate else float("nan")
        eta_s = f"{eta:5.0f} s" if math.isfinite(eta) else "    ? s"
        err = f", {self.errors} errors" if self.errors else ""
        return f"[{self.done:>5}/{self.total}] {rate:5.2f} ep/s  ETA {eta_s}{err}"

    def _draw(self) -> None:
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r" + self._line())
        else:
            now = time.perf_counter()
            if now - self._last_plain < self.PLAIN_EVERY_S and self.done < self.total:
                return
            self._last_plain = now
            self.stream.write(self._line() + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")


def strip_timing(rows: Iterable[dict]) -> dict[str, dict]:
    """Rows by job id without their timing fields (for comparing runs)."""
    return {r["job_id"]: {k: v for k, v in r.items() if k != TIMING_KEY} for r in rows}
