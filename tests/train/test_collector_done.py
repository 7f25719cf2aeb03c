"""With several collector workers, a training batch's done flags mark exactly its episode
ends (torchrl 0.15's multi-worker ``set_truncated`` left ``done`` stale from the third
batch on; ``train/mappo.py``'s ``repair_done`` rebuilds it from terminated | truncated)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# Run in a fresh interpreter with train/ on sys.path under the module's own name: the
# spawned workers unpickle the env factory and the actor by reference to ``mappo``.
CHECK = """
import os, sys, traceback, warnings
sys.path[:0] = [ROOT, ROOT + "/train"]
warnings.simplefilter("ignore")
import torch
import mappo as m


def check():
    args = m.Args(workers=2, num_envs=2, frames_per_batch=240, hidden=16, layers=1)
    probe = m.env_fn(args)()
    meta = m.policy_meta(probe, args)
    actor, _, _ = m.build_models(meta, args, probe.full_action_spec[m.GROUP, "action"])
    probe.close()
    collector = m.make_collector(args, actor)
    batches = iter(collector)
    ends = 0
    for iteration in range(1, 5):  # the stale flags began at the third batch
        seed = m.iteration_seed(0, iteration)
        torch.manual_seed(seed)
        collector.set_seed(seed)
        data = m.repair_done(next(batches))
        nxt = data["next"]
        info = nxt[m.GROUP, "info"]
        clock = info["mission_time"][..., 0].reshape(-1, data.shape[-1])
        began = clock - info["duration"][..., 0].reshape(clock.shape)  # frame's start time
        done = nxt["done"][..., 0].reshape(clock.shape)
        group_done = nxt[m.GROUP, "done"][..., 0, 0].reshape(clock.shape)
        assert torch.equal(done, group_done), iteration
        restarted = began[:, 1:] < 1e-6  # frame t + 1 is a new episode's first
        assert torch.equal(done[:, :-1], restarted), (iteration, done, clock)
        assert done[:, -1].all(), iteration  # the batch's cut, marked truncated
        ends += int(restarted.sum())
    collector.shutdown()
    assert ends > 0
    print("checked", ends, "episode ends", flush=True)


# os._exit: the interpreter's exit can wait on the collector's workers for minutes.
try:
    check()
except BaseException:
    traceback.print_exc()
    sys.stderr.flush()
    os._exit(1)
os._exit(0)
"""


def test_done_flags_mark_every_episode_end_and_nothing_else_with_two_workers():
    code = f"ROOT = {str(ROOT)!r}\n" + CHECK
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=240, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert run.returncode == 0, run.stdout + run.stderr[-3000:]
    assert "episode ends" in run.stdout
