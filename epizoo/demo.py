"""``make demo``: the DEL planner on the default scenario, a belief GIF, and a comparison line.

Runs the dissertation's DEL epistemic planner with gossip (``epizoo.policies``,
macro mode) on the ``multi_task`` preset (5 robots) and writes ``demo.gif``:
one frame per decision step (macro mode) or per simulated second (waypoint
and primitive modes), north up, with what robot ``--beliefs-of`` believes
(belief particles alive/refuted, empathy particles, and unless
``--no-partition`` the common belief and its frontier partition; see
:mod:`epizoo.render_beliefs`), a legend, the policy name and the mission
clock. Each frame shows for its share of simulated time at 10x real time.
Then it runs ``flock`` and ``ideal`` (DEL with unlimited communication) on
the same seed and prints one summary line comparing mission times.

    python -m epizoo.demo --scenario multi_task --seed 0 --out demo.gif
    python -m epizoo.demo --beliefs-of all --no-partition --policy heuristic
"""

from __future__ import annotations

import argparse
from pathlib import Path

from epizoo.policies import make_env, make_team, policy_class, run_episode

SPEEDUP = 10.0  # GIF seconds per simulated second: 1 / SPEEDUP
FRAME_MS = (60, 1500)  # shortest and longest frame, ms


def _outcome(m: dict) -> str:
    state = "success" if m["success"] else "timeout"
    return f"{state} {m['mission_time']:.1f} s"


def record(scenario: str, seed: int, policy: str = "del", focus: int | None = 0,
           partition: bool = True) -> tuple[list, list[int], dict]:
    """Play ``policy`` on ``scenario``; return (frames, per-frame durations in ms, metrics).

    A frame is kept after every decision step in macro mode, else once per
    simulated second (and always the first and the last)."""
    from epizoo.render_beliefs import belief_frame

    env = make_env(policy, scenario)
    per_decision = policy_class(policy).action_mode == "macro"
    frames, times = [], []

    def keep(e) -> None:
        t = float(e.world.time)
        if per_decision or not times or t >= times[-1] + 1.0 - 1e-9 or not e.agents:
            frames.append(belief_frame(e, policy, focus=focus, partition=partition))
            times.append(t)

    def first(agent, obs, view, act) -> None:  # the initial state, before any step
        if not frames:
            keep(env)

    m = run_episode(env, make_team(policy, env), seed=seed, on_step=keep, recorder=first)
    steps = [b - a for a, b in zip(times, times[1:], strict=False)] + [1.0]
    durations = [int(min(max(1000.0 * s / SPEEDUP, FRAME_MS[0]), FRAME_MS[1])) for s in steps]
    return frames, durations, m


def run(scenario: str, seed: int, out: Path, policy: str = "del", focus: int | None = 0,
        partition: bool = True) -> str:
    """Write the GIF to ``out``; return the comparison line."""
    from PIL import Image

    frames, durations, m = record(scenario, seed, policy, focus, partition)
    images = [Image.fromarray(f) for f in frames]
    images[0].save(out, save_all=True, append_images=images[1:], duration=durations, loop=0)
    spec = make_env(policy, scenario).spec
    line = (f"{spec.name} seed={seed} N={spec.robots.n_robots}: {policy} {_outcome(m)} "
            f"simulated (coverage {m['coverage']:.1%}, tasks {m['tasks_done']}/"
            f"{m['tasks_total']}, {m['wall_time']:.1f} s wall, {len(frames)} frames)")
    for name in ("flock", "ideal"):
        if name == policy:
            continue
        other = make_env(name, scenario)
        r = run_episode(other, make_team(name, other), seed=seed)
        line += f"; {name} {_outcome(r)}"
    return f"{line} -> {out}"


def _focus(value: str) -> int | None:
    if value == "all":
        return None
    try:
        return int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--beliefs-of {value!r}; allowed: a robot index "
                                         "or 'all'") from None


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="multi_task", help="preset name (default multi_task)")
    p.add_argument("--policy", default="del", help="registered policy (default del)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("demo.gif"))
    p.add_argument("--beliefs-of", type=_focus, default=0, dest="focus",
                   help="whose beliefs to draw: a robot index (default 0) or 'all'")
    p.add_argument("--no-partition", action="store_true",
                   help="do not draw the common belief and its frontier partition")
    args = p.parse_args(argv)
    print(run(args.scenario, args.seed, args.out, args.policy, args.focus,
              not args.no_partition))


if __name__ == "__main__":
    main()
