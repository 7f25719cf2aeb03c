"""``make demo``: the DEL planner on the default scenario, a GIF, and a comparison line.

Runs the dissertation's DEL epistemic planner with gossip (``epizoo.policies``,
macro mode) on the ``multi_task`` preset (5 robots), writes ``demo.gif``, then
runs ``flock`` and ``ideal`` (DEL with unlimited communication) on the same
seed and prints one summary line comparing their mission times.

    python -m epizoo.demo --scenario multi_task --seed 0 --out demo.gif
"""

from __future__ import annotations

import argparse
from pathlib import Path

from epizoo.policies import make_env, make_team, run_episode


def _outcome(m: dict) -> str:
    state = "success" if m["success"] else "timeout"
    return f"{state} {m['mission_time']:.1f} s"


def run(scenario: str, seed: int, out: Path, every: int) -> str:
    env = make_env("del", scenario, render_mode="rgb_array")
    frames: list = []
    count = [0]

    def keep_frame(e) -> None:
        count[0] += 1
        if count[0] % every == 0 or not e.agents:
            frames.append(e.render())

    m = run_episode(env, make_team("del", env), seed=seed, on_step=keep_frame)
    from epizoo.render import save_gif

    save_gif(frames, out, fps=12)
    s = env.spec
    line = (f"{s.name} seed={seed} N={s.robots.n_robots}: del {_outcome(m)} simulated "
            f"(coverage {m['coverage']:.1%}, tasks {m['tasks_done']}/{m['tasks_total']}, "
            f"{m['wall_time']:.1f} s wall)")
    for name in ("flock", "ideal"):
        other = make_env(name, scenario)
        r = run_episode(other, make_team(name, other), seed=seed)
        line += f"; {name} {_outcome(r)}"
    return f"{line} -> {out}"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="multi_task", help="preset name (default multi_task)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("demo.gif"))
    p.add_argument("--every", type=int, default=2, help="keep every k-th frame")
    args = p.parse_args(argv)
    print(run(args.scenario, args.seed, args.out, args.every))


if __name__ == "__main__":
    main()
