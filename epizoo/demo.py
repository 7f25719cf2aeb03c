"""``make demo``: run a team on the default scenario, write a GIF and a one-line summary.

The team is a small nearest-frontier walker in waypoint mode that reads
nothing but each robot's own observation: go to the nearest known unfinished
task, else to the nearest frontier of its own map, else home. It is a demo,
not a planner; the dissertation's planners live in ``epizoo.policies``.

    python -m epizoo.demo --scenario multi_task --seed 0 --out demo.gif
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from epizoo.core.planning import frontier_points
from epizoo.envs.gossip import parallel_env


class FrontierWalker:
    """One robot's demo policy: task, else nearest frontier, else home (own observation only)."""

    def __init__(self, extent: np.ndarray, home: np.ndarray, cell_size: float) -> None:
        self.extent, self.home, self.cell_size = extent, home, cell_size
        self.target: np.ndarray | None = None
        self.age = 0

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        pos = obs["self"][:2] * self.extent
        self.age += 1
        reached = self.target is not None and np.hypot(*(self.target - pos)) < self.cell_size
        if self.target is None or reached or self.age >= 10:
            self.target, self.age = self._choose(obs, pos), 0
        return np.clip(self.target, 0.0, self.extent - 1e-3).astype(np.float32)

    def _choose(self, obs: dict[str, np.ndarray], pos: np.ndarray) -> np.ndarray:
        tasks = obs["tasks"]
        open_tasks = tasks[(tasks[:, 5] > 0) & (tasks[:, 6] == 0)]
        if len(open_tasks):
            spots = pos + open_tasks[:, :2] * self.extent
            return spots[np.argmin(np.hypot(*(spots - pos).T))]
        frontier = frontier_points(obs["map"].astype(np.int8), self.cell_size)
        if len(frontier):
            return frontier[np.argmin(np.hypot(*(frontier - pos).T))]
        return self.home


def run(scenario: str, seed: int, out: Path, every: int) -> str:
    env = parallel_env(scenario, action_mode="waypoint", render_mode="rgb_array")
    obs, _ = env.reset(seed=seed)
    s = env.spec
    H, W = s.grid_shape()
    extent = np.array([W, H]) * s.world.cell_size
    team = {a: FrontierWalker(extent, env.world.home.copy(), s.world.cell_size)
            for a in env.agents}
    frames, info, steps, t0 = [env.render()], {}, 0, time.perf_counter()
    while env.agents:
        obs, _, _, _, infos = env.step({a: team[a].act(obs[a]) for a in env.agents})
        info, steps = infos["robot_0"], steps + 1
        if steps % every == 0 or not env.agents:
            frames.append(env.render())
    from epizoo.render import save_gif

    save_gif(frames, out, fps=12)
    wall = time.perf_counter() - t0
    return (f"{s.name} seed={seed} N={s.robots.n_robots}: "
            f"{'success' if info['success'] else 'timeout'} at {info['mission_time']:.1f} s "
            f"simulated, coverage {info['coverage']:.1%}, tasks {info['tasks_done']:.0f}/"
            f"{info['tasks_total']:.0f}, {steps} steps in {wall:.1f} s wall -> {out}")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="multi_task", help="preset name (default multi_task)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("demo.gif"))
    p.add_argument("--every", type=int, default=4, help="keep every k-th frame")
    args = p.parse_args(argv)
    print(run(args.scenario, args.seed, args.out, args.every))


if __name__ == "__main__":
    main()
