"""``AgentView``: one robot's knowledge and beliefs, read-only, for scripted policies.

Built by ``env.agent_view(agent)`` as a snapshot (copies, write-protected):
it holds only robot i's rows of the knowledge arrays, its own particles and
the common belief it holds — nothing of the true state except the robot's
own position, kind and fault, which a robot knows. A policy that keeps a
view keeps that moment; ask for a new one each step.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from epizoo.core import planning
from epizoo.core.world import World
from epizoo.envs.actions import reachable_on
from epizoo.epistemic.factored import FactoredBeliefs, Facts
from epizoo.epistemic.logic import EpistemicModel
from epizoo.epistemic.queries import common_particles, found, present
from epizoo.epistemic.rollout import claimed_partition
from epizoo.epistemic.state import EpistemicState


def _frozen(a: np.ndarray) -> np.ndarray:
    return _read_only(np.array(a, copy=True))


def _read_only(a: np.ndarray) -> np.ndarray:
    """``a`` itself (a new array nobody else holds), write-protected."""
    a.flags.writeable = False
    return a


def proved_coverage(known: np.ndarray, also_sensed: int = 0) -> float:
    """A lower bound on the team's coverage from known map ``known`` alone: the true free
    cells are at most its free cells plus every unknown one, and every cell it knows
    someone sensed. ``also_sensed`` unknown cells counted as sensed too (what
    :attr:`AgentView.believed_coverage` believes of teammates)."""
    free = int((known == 0).sum())
    return (free + also_sensed) / max(free + int((known == -1).sum()), 1)


def believed_coverage_of(known: np.ndarray, swept: np.ndarray | None, me: int) -> float:
    """Robot ``me``'s belief of the team's coverage (:attr:`AgentView.believed_coverage`)
    from its map ``known`` and the rollout's ``swept`` map (``None``: no rollout model,
    what the map alone proves): the unknown cells a teammate's particle swept count as
    sensed."""
    if swept is None:
        return proved_coverage(known)
    others = (swept >= 0) & (swept != me)
    return proved_coverage(known, int((others & (known == -1)).sum()))


def _static_arrays(world: World, epi: EpistemicState) -> dict:
    """Read-only copies of what no step changes (home, depots, hypotheses, task positions
    and requirements), made once per episode and shared by every view of it."""
    static = epi.view_static
    if static is None:
        static = epi.view_static = {
            "home": _frozen(world.home), "starts": _frozen(world.starts),
            "depots": _frozen(world.ends), "hypotheses": _frozen(epi.particles.hyp),
            "task_pos": [_frozen(p) for p in world.tasks.pos],
            "task_requirement": [_frozen(r) for r in world.tasks.requirement]}
    return static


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
        static = _static_arrays(world, epi)
        self.home = static["home"]
        # Every robot's start and end depot: part of the mission, known a priori (L1340).
        self.starts, self.depots = static["starts"], static["depots"]
        self.cell_size = float(world.cell_size)
        self.known_map = _frozen(world.known[i])
        self._prior = world.scenario.world.prior
        self.kb_time = _frozen(world.kb_time[i])
        self.kb_pos = _frozen(world.kb_pos[i])
        self.kb_factor = _frozen(world.kb_factor[i])
        self.kb_plans = tuple(None if pid < 0 else epi.plans.frozen_points(pid)
                              for pid in kb.kb_plan[i].tolist())
        self.linked = _frozen((world.labels == world.labels[i]) & (np.arange(world.n_robots) != i))
        self.last_sync = float(world.sync_time[i])
        self.hypotheses = static["hypotheses"]
        self.beliefs = _frozen(p.belief[i])  # (N, H, 2)
        self.alive = _read_only(~p.refuted[i])  # (N, H)
        self.empathy = _frozen(p.empathy[i])  # (N, H, 2): where j believes i is
        self.own_hypothesis = int(p.own_hypothesis(world)[i])
        self.second_order = _frozen(p.second[i]) if kb.second_order else None  # (N, N, 2)
        self.tasks = tuple(
            KnownTask(int(slots[i, k]), static["task_pos"][k], static["task_requirement"][k],
                      float(world.task_progress_seen[i, k]), _frozen(kb.told[i, :, k]))
            for k in np.argsort(slots[i]) if slots[i, k] >= 0)
        self.sensing_radius = float(world.sensing_radius)
        common = epi.common_belief(world, i)
        consensus = epi.anchor(world, i)
        self.anchor = consensus.at(world.time)  # (3.9): the hypothesis the team anchors on
        self._anchor_model = consensus.model
        # (H, N, 2) every hypothesis' common-belief particles; the anchored one is C_i.
        self._common, self._hyp = common, p.hyp  # common_particles: computed when first read
        self._weights = common.weights
        # Rollout model: am I to track my particle in the common-belief rollout now (the
        # team is not all connected and my particle still follows the convention), and
        # should the common-belief particles have met by now (the (3.9) anchor check)?
        roll = epi.rollout(world, i) if epi.belief_model == "rollout" else None
        self.tracking = bool(roll is not None and world.labels.any()
                             and roll.active(i, world.time))
        self.common_should_have_met = bool(roll is not None and roll.met_by(world.time))
        self._claims = None if roll is None else _frozen(roll.claims(world.time))
        self._swept = None if roll is None else _frozen(roll.swept_at(world.time))
        # Hypotheses consistent with the fault each teammate last knew of (for del_model).
        self._told_alive = p.hyp[None, :] <= world.kb_factor[i][:, None] + 1e-9

    # Derived on first read, from what the view captured (its own copies, the common
    # belief object of its moment and the time): the same values an eager build gives,
    # without the cost for the many policies that never read them.
    @cached_property
    def _reachable(self) -> np.ndarray | None:
        reach = reachable_on(self.known_map, self.position, self.kind, self._prior,
                             self.cell_size)
        return None if reach is None else _frozen(reach)

    @cached_property
    def common_particles(self) -> np.ndarray:
        """(H, N, 2) every hypothesis' common-belief particles; the anchored one is C_i."""
        return _frozen(common_particles(self._common, self._hyp, self.time))

    @cached_property
    def common_belief(self) -> np.ndarray:
        """(N, 2) my common belief C_i: the particles of the anchored hypothesis."""
        return self.common_particles[self.anchor]

    def frontier(self) -> np.ndarray:
        """(F, 2) frontier points of my own map that I can reach from here, metres.

        A free pocket my lidar saw behind a wall is no goal: no path leads there
        (issue 15). UAVs fly over obstacles, so every frontier is reachable for them.
        """
        return planning.frontier_points(self.known_map, self.cell_size, self._reachable)

    @cached_property
    def believed_coverage(self) -> float:
        """My belief of the team's coverage: of the cells I believe free (known free, or
        unknown under either prior: nobody has sensed them), the share sensed by someone
        as far as I know (my own map) or believe (under the rollout model, the cells the
        common-belief rollout says a teammate's particle sensed since the sync, which my
        map does not show yet). Without the rollout model, what my map alone proves."""
        return believed_coverage_of(self.known_map, self._swept, self.index)

    def partition(self, points: np.ndarray | None = None,
                  hypothesis: int | None = None) -> np.ndarray:
        """(F,) owner of each frontier point: the capability-weighted Voronoi (4.2) of the
        common-belief particles (``points`` default: my frontier; ``hypothesis`` default:
        the anchor, i.e. :attr:`common_belief`); under the rollout model a point next to
        cells the rollout says robot k swept is k's, whichever hypothesis gives the sites."""
        pts = self.frontier() if points is None else np.asarray(points, dtype=float)
        if len(pts) == 0:
            return np.zeros(0, dtype=np.int64)
        sites = self.common_belief if hypothesis is None else self.common_particles[hypothesis]
        # m10 merge (rollout + delq): the rollout's claims (who swept what) first, then (4.2)
        # of the chosen hypothesis' particles (delq's per-hypothesis partition).
        if self._claims is not None:
            return claimed_partition(pts, self._claims, sites, self._weights, self.cell_size)
        return planning.weighted_voronoi(pts, sites, self._weights)

    def del_model(self, found_within: float | None = None) -> FactoredBeliefs:
        """My DEL model (:class:`FactoredBeliefs`): statuses and tasks, in *my* picture.

        Statuses (hypotheses, then :func:`~epizoo.epistemic.queries.lost`): my row is
        exact, my alive sets from my particles; ``lost`` (tracking none of them) is
        possible for me only once my sensing refuted every hypothesis of a robot. The
        others' rows are what I believe they hold: each knows its own status (the one I
        believe it has) and, of the others, every hypothesis no slower than the fault I last
        knew it to know of (I cannot see its refutations), always including what I believe
        true. The actual world is my believed one, so ``K``/``B`` queries about me answer
        from my particles, and ``B_me B_j`` from my second-order picture of j.

        Facts, for every task I know (my slots): ``present`` (I know it; j knows it when it
        is linked with me or I believe it was told, :attr:`KnownTask.believed_known_by`)
        and ``found(j)``: I believe j found it first when it lies in j's cell of the
        (anchored) common-belief Voronoi and j's most likely live particle is within
        ``found_within`` (default twice the sensing radius) of it — close enough to have
        sensed it covering its cell (L983). j knows whether it did; for a linked j the
        merged knowledge shows it did not claim the task, so I know it too.
        """
        near = 2.0 * self.sensing_radius if found_within is None else float(found_within)
        n = len(self.alive)
        linked = self.linked.copy()
        linked[self.index] = True
        pos = np.array([t.pos for t in self.tasks]).reshape(-1, 2)
        believed = np.array([self.believed_position(j) for j in range(n)])
        found = found_first(self.index, pos, self.partition(pos), linked, believed, near)
        knows = np.array([linked | t.believed_known_by for t in self.tasks]).reshape(-1, n).T
        return beliefs_model(self.index, self.alive, self.own_hypothesis, self._told_alive,
                             [t.slot for t in self.tasks], knows, found, linked)

    def anchor_model(self) -> EpistemicModel:
        """The (3.9) anchor model of my common belief (``queries.common_anchor`` reads it)."""
        return self._anchor_model

    def believed_position(self, j: int) -> np.ndarray:
        """Where I believe robot j is: its most likely live particle (nominal if all refuted)."""
        alive = np.flatnonzero(self.alive[j])
        return self.beliefs[j, int(alive[0]) if len(alive) else 0]


def found_first(me: int, task_pos: np.ndarray, owner: np.ndarray, linked: np.ndarray,
                believed: np.ndarray, near: float) -> np.ndarray:
    """(N, T) bool: I believe robot j found task t first (L983; see ``del_model``)."""
    n = len(linked)
    if len(task_pos) == 0:
        return np.zeros((n, 0), dtype=bool)
    d = np.hypot(*(believed[:, None, :] - task_pos[None, :, :]).transpose(2, 0, 1))  # (N, T)
    mine = np.asarray(owner)[None, :] == np.arange(n)[:, None]
    out = mine & (d <= near) & ~np.asarray(linked, dtype=bool)[:, None]
    out[me] = False
    return out


def beliefs_model(me: int, alive: np.ndarray, own_hypothesis: int, told_alive: np.ndarray,
                  slots: list[int], knows: np.ndarray, found_by: np.ndarray,
                  linked: np.ndarray) -> FactoredBeliefs:
    """Robot ``me``'s :class:`FactoredBeliefs` from its particle and task arrays.

    ``alive`` (N, H) my unrefuted hypotheses, ``told_alive`` (N, H) hypotheses consistent
    with the fault each robot last knew of, ``knows`` (N, T) I believe j knows task t,
    ``found_by`` (N, T) I believe j found it first, ``linked`` (N,) my component (with me);
    ``slots`` name the tasks. The construction is the one ``AgentView.del_model`` documents.
    """
    n, h = alive.shape[0], alive.shape[1] + 1  # + the "lost" status
    r, eye = np.arange(n), np.eye(h, dtype=bool)
    mine = np.zeros((n, h), dtype=bool)
    mine[:, :-1] = alive
    mine[:, -1] = ~alive.any(axis=1)  # every hypothesis refuted: it follows none of them
    mine[me] = eye[own_hypothesis]
    believed = mine.argmax(axis=1)
    told = np.zeros((n, h), dtype=bool)
    told[:, :-1] = told_alive
    sets = np.repeat(told[None], n, axis=0)
    sets[:, r, believed] = True
    sets[me] = mine
    sets[r, r] = eye[believed]
    sets2 = np.repeat(sets[None], n, axis=0)  # (a, b, k, H): my belief of a's picture of b
    for a in range(n):
        bel_a = sets[a].argmax(axis=1)
        sets2[a, a] = sets[a]
        sets2[a, :, r, :] |= eye[bel_a][:, None, :]
        sets2[a, r, r] = eye[bel_a]
    return FactoredBeliefs(believed, sets, sets2, _task_facts(me, slots, knows, found_by, linked))


def _task_facts(me: int, slots: list[int], knows: np.ndarray, found_by: np.ndarray,
                linked: np.ndarray) -> Facts:
    """present(t) and found(j, t) for every task; see ``AgentView.del_model``."""
    n, t = len(linked), len(slots)
    others = [j for j in range(n) if j != me]
    names = [present(s).name for s in slots] + [found(j, s).name for j in others for s in slots]
    both, true = np.array([True, True]), np.array([False, True])
    f = len(names)
    value = np.ones(f, dtype=bool)
    possible = np.zeros((n, f, 2), dtype=bool)
    believed = np.ones((n, f), dtype=bool)
    knows = np.asarray(knows, dtype=bool).reshape(n, t)
    possible[:, :t] = np.where(knows[..., None], true, both)  # present: known, or open
    believed[:, :t] = knows  # one not told believes there is nothing there
    for m, j in enumerate(others):
        cols = slice(t + m * t, t + (m + 1) * t)
        fj = np.asarray(found_by[j], dtype=bool)
        value[cols] = believed[:, cols] = fj
        mine = np.where(linked[j], np.eye(2, dtype=bool)[fj.astype(int)].T, both[:, None]).T
        possible[:, cols] = mine  # what I hold; the others (as far as I know) alike
        possible[j, cols] = np.eye(2, dtype=bool)[fj.astype(int)]  # j knows what it did
    possible2 = np.repeat(possible[None], n, axis=0)
    possible2 |= np.eye(2, dtype=bool)[believed.astype(int)][:, None]  # condition 5
    r = np.arange(n)
    possible2[r, r] = possible
    believed2 = np.repeat(believed[None], n, axis=0)
    return Facts(tuple(names), value, possible, believed, possible2, believed2)
