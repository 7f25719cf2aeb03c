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
from epizoo.epistemic.rollout import claimed_partition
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
        # Rollout model: am I to track my particle in the common-belief rollout now (the
        # team is not all connected and my particle still follows the convention), and
        # should the common-belief particles have met by now (the (3.9) anchor check)?
        roll = epi.rollout(world, i) if epi.belief_model == "rollout" else None
        self.tracking = bool(roll is not None and world.labels.any()
                             and roll.active(i, world.time))
        self.common_should_have_met = bool(roll is not None and roll.met_by(world.time))
        self._claims = None if roll is None else _frozen(roll.claims(world.time))
        # Hypotheses consistent with the fault each teammate last knew of (for del_model).
        self._told_alive = p.hyp[None, :] <= world.kb_factor[i][:, None] + 1e-9

    def frontier(self) -> np.ndarray:
        """(F, 2) frontier points of my own map, metres."""
        return planning.frontier_points(self.known_map, self.cell_size)

    def partition(self, points: np.ndarray | None = None) -> np.ndarray:
        """(F,) owner of each frontier point (``points`` default: my frontier): the
        capability-weighted Voronoi (4.2) of the common-belief particles; under the
        rollout model a point next to cells the rollout says robot k swept is k's."""
        pts = self.frontier() if points is None else np.asarray(points, dtype=float)
        if len(pts) == 0:
            return np.zeros(0, dtype=np.int64)
        if self._claims is not None:  # the rollout's claims (who swept what), then (4.2)
            return claimed_partition(pts, self._claims, self.common_belief, self._weights,
                                     self.cell_size)
        return planning.weighted_voronoi(pts, self.common_belief, self._weights)

    def del_model(self):
        """``FactoredBeliefs`` over robot statuses, in *my* picture of the world.

        Row ``index`` is exact: my alive sets from my particles (an empty set,
        every hypothesis refuted, falls back to "anything is possible"). The
        others' rows are what I believe they hold: each knows its own status
        (the one I believe it has) and, of the others, every hypothesis no
        slower than the fault I last knew it to know of (I cannot see its
        refutations), always including what I believe true. The actual world
        is my believed one, so ``K``/``B`` queries about me answer from my
        particles, and ``B_me B_j`` from my second-order picture of j.
        """
        from epizoo.epistemic.factored import FactoredBeliefs

        me, n, h = self.index, len(self.alive), len(self.hypotheses)
        mine = self.alive.copy()
        mine[~mine.any(axis=1)] = True
        believed = mine.argmax(axis=1)
        believed[me] = self.own_hypothesis
        mine[me] = np.eye(h, dtype=bool)[self.own_hypothesis]
        alive = np.repeat(self._told_alive[None], n, axis=0)
        alive[:, np.arange(n), believed] = True
        alive[me] = mine
        alive[np.arange(n), np.arange(n)] = np.eye(h, dtype=bool)[believed]
        alive2 = np.repeat(alive[None], n, axis=0)  # (a, b, k, H)
        eye = np.eye(h, dtype=bool)
        for a in range(n):
            bel_a = alive[a].argmax(axis=1)
            alive2[a, a] = alive[a]
            alive2[a, :, np.arange(n), :] |= eye[bel_a][:, None, :]
            alive2[a, np.arange(n), np.arange(n)] = eye[bel_a]
        return FactoredBeliefs(believed, alive, alive2)

    def believed_position(self, j: int) -> np.ndarray:
        """Where I believe robot j is: its most likely live particle (nominal if all refuted)."""
        alive = np.flatnonzero(self.alive[j])
        return self.beliefs[j, int(alive[0]) if len(alive) else 0]
