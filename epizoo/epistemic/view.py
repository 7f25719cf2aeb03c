"""``AgentView``: one robot's knowledge and beliefs, read-only, for scripted policies.

Built by ``env.agent_view(agent)`` as a snapshot (copies, write-protected):
it holds only robot i's rows of the knowledge arrays, its own particles and
the common belief it holds — nothing of the true state except the robot's
own position, kind and fault, which a robot knows. A policy that keeps a
view keeps that moment; ask for a new one each step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from epizoo.core import planning
from epizoo.core.world import World
from epizoo.epistemic.state import EpistemicState


def _frozen(a: np.ndarray) -> np.ndarray:
    out = np.array(a, copy=True)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class KnownTask:
    """A task robot i knows of, in its own slot numbering."""

    slot: int
    pos: np.ndarray  # (2,) metres
    requirement: np.ndarray  # (len(KINDS),) robots needed per kind
    progress: float  # last progress it saw or was told, [0, 1]
    believed_known_by: np.ndarray  # (N,) bool: i believes robot j knows this task


class AgentView:
    """What robot ``index`` knows and believes at one instant; see the module docstring."""

    def __init__(self, world: World, epi: EpistemicState, index: int,
                 slots: np.ndarray) -> None:
        i, p, kb = index, epi.particles, epi.knowledge
        self.index = i
        self.time = float(world.time)
        self.position = _frozen(world.positions[i])
        self.kind = int(world.kinds[i])
        self.speed_factor = float(world.factor[i])
        self.home = _frozen(world.home)
        self.cell_size = float(world.cell_size)
        self.known_map = _frozen(world.known[i])
        self.kb_time = _frozen(world.kb_time[i])
        self.kb_pos = _frozen(world.kb_pos[i])
        self.kb_factor = _frozen(world.kb_factor[i])
        self.kb_plans = tuple(None if pid < 0 else _frozen(epi.plans.points(int(pid)))
                              for pid in kb.kb_plan[i])
        self.linked = _frozen((world.labels == world.labels[i]) & (np.arange(world.n_robots) != i))
        self.last_sync = float(world.sync_time[i])
        self.hypotheses = _frozen(p.hyp)
        self.beliefs = _frozen(p.belief[i])  # (N, H, 2)
        self.alive = _frozen(p.alive()[i])  # (N, H)
        self.empathy = _frozen(p.empathy[i])  # (N, H, 2): where j believes i is
        self.own_hypothesis = int(p.own_hypothesis(world)[i])
        self.second_order = _frozen(p.second[i]) if kb.second_order else None  # (N, N, 2)
        self.tasks = tuple(
            KnownTask(int(slots[i, k]), _frozen(world.tasks.pos[k]),
                      _frozen(world.tasks.requirement[k]),
                      float(world.task_progress_seen[i, k]), _frozen(kb.told[i, :, k]))
            for k in np.argsort(slots[i]) if slots[i, k] >= 0)
        common = epi.common_belief(world, i)
        self.common_belief = _frozen(common.positions(world.time))  # (N, 2)
        self._weights = common.weights
        self._own_alive = np.eye(len(p.hyp), dtype=bool)[self.own_hypothesis]

    def frontier(self) -> np.ndarray:
        """(F, 2) frontier points of my own map, metres."""
        return planning.frontier_points(self.known_map, self.cell_size)

    def partition(self, points: np.ndarray | None = None) -> np.ndarray:
        """(F,) owner of each frontier point: the capability-weighted Voronoi (4.2) of the
        common-belief particles (``points`` default: my frontier)."""
        pts = self.frontier() if points is None else np.asarray(points, dtype=float)
        if len(pts) == 0:
            return np.zeros(0, dtype=np.int64)
        return planning.weighted_voronoi(pts, self.common_belief, self._weights)

    def believed_position(self, j: int) -> np.ndarray:
        """Where I believe robot j is: its most likely live particle (nominal if all refuted)."""
        alive = np.flatnonzero(self.alive[j])
        return self.beliefs[j, int(alive[0]) if len(alive) else 0]
