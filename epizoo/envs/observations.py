"""Per-agent observation encoding and the true global state, from a ``World``.

Everything in an agent's observation is read from that robot's own rows of
the world's knowledge arrays (``known[i]``, ``task_known[i]``, ``kb_*[i]``)
plus its own true position, kind and fault (a robot knows itself). The true
state of others enters only through ``state()``, which is for centralized
critics and must never be fed to a decentralized policy.

Coordinates are relative to the robot and divided by the map's width/height,
so ``dx, dy`` lie in [-1, 1].
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces

from epizoo.config import KINDS
from epizoo.core.fastnp import any_true, clip, total
from epizoo.core.tasks import progress_of
from epizoo.core.world import World
from epizoo.envs.belief_obs import belief_blocks
from epizoo.envs.frame import Frame
from epizoo.envs.macros import FAMILIES, MacroIds
from epizoo.epistemic.state import EpistemicState

if TYPE_CHECKING:
    from epizoo.core.batch import WorldBatch

SELF_FIELDS = ("x", "y", "is_ugv", "is_uav", "speed_factor", "time", "since_sync", "at_home")
TEAM_FIELDS = ("dx", "dy", "age", "speed_factor", "linked")
TASK_FIELDS = ("dx", "dy", "need_ugv", "need_uav", "progress", "known", "done")
ROBOT_STATE_FIELDS = ("x", "y", "is_ugv", "is_uav", "speed_factor", "at_home")
TASK_STATE_FIELDS = ("x", "y", "need_ugv", "need_uav", "progress", "done", "exists")
# Scenario ``observe_intent``: per teammate, the end of its known plan relative to me, whether
# one is known, and the family of the macro it ran (one-hot; all zero: none known).
INTENT_FIELDS = ("dx", "dy", "has_plan", *(f.lower() for f in FAMILIES[1:]))

_ONE_HOT_KIND = np.eye(len(KINDS))  # row k: the one-hot code of robot kind k
_ONE_HOT_KIND.flags.writeable = False
# Bounds per key; shapes come from a sample observation (STYLE.md).
# The teammate axes of each (N, ...) block (after the observer axis 0), padded to max_robots.
_TEAM_AXES = {"team": (1,), "links": (1,), "beliefs": (1,), "empathy": (1,),
              "beliefs2": (1, 2), "intent": (1,)}
_BOUNDS: dict[str, tuple[float, float]] = {
    "self": (0.0, 1.0), "map": (-1.0, 1.0), "team": (-1.0, 1.0),
    "tasks": (-1.0, 1.0), "links": (0.0, 1.0), "beliefs": (-1.0, 1.0),
    "empathy": (-1.0, 1.0), "beliefs2": (-1.0, 1.0), "action_mask": (0, 1),
    "present": (0.0, 1.0), "intent": (-1.0, 1.0),
}


def task_slots(world: World, slots: np.ndarray) -> None:
    """Give newly known tasks the next free slot of each robot, in discovery order.

    ``slots``: (N, T) int, -1 = not known. Slot numbers are the robot's own
    (tasks it learned of in one step get slots in task order), so the slot
    layout reveals nothing the robot was not told.
    """
    new = world.task_known & (slots < 0)
    if not any_true(new):
        return
    for i, k in zip(*new.nonzero(), strict=False):
        slots[i, k] = int(total(slots[i] >= 0, 0))


class ObservationEncoder:
    """Builds each agent's Dict observation and the global state vector."""

    def __init__(self, world: World, level: str = "belief") -> None:
        s = world.scenario
        self.level = level
        self.n = world.n_robots
        self.slots = s.team_slots()  # rows per teammate axis (max_robots, if set)
        self.padded = s.robots.max_robots is not None
        self.max_tasks = s.tasks.max_tasks
        H, W = world.occupancy.shape
        self.extent = np.array([W, H], dtype=float) * world.cell_size  # metres (x, y)
        self.map_view = s.world.map_view
        self.crop = s.world.crop_cells
        self.max_time = s.world.max_time
        self.cell_size = world.cell_size
        self.off_diagonal = ~np.eye(self.n, dtype=bool)
        self.intent = s.world.observe_intent
        self.macro_ids = MacroIds.for_scenario(s)

    # -- spaces -----------------------------------------------------------------
    def observation_space(self, sample: dict[str, np.ndarray]) -> spaces.Dict:
        return spaces.Dict({
            key: spaces.Box(*_BOUNDS[key], shape=value.shape, dtype=value.dtype)
            for key, value in sample.items()
        })

    @staticmethod
    def state_space(sample: np.ndarray) -> spaces.Box:
        return spaces.Box(0.0, 1.0, shape=sample.shape, dtype=np.float32)

    # -- per agent ----------------------------------------------------------------
    def split(self, blocks: dict[str, np.ndarray]) -> list[dict[str, np.ndarray]]:
        """Robot ``i``'s observation is row ``i`` of every block."""
        return [{k: v[i] for k, v in blocks.items()} for i in range(self.n)]

    def observe_blocks(self, world: World, slots: np.ndarray, epi: EpistemicState,
                       mask: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Every agent's observation as ``(N, *shape)`` blocks, in a few array ops.

        Row ``i`` of each block reads only robot ``i``'s own knowledge rows
        (except ``observation_level="oracle"``, an ablation).
        """
        return self.observe_frame(Frame.of_world(world, slots, epi), mask)

    def observe_frame(self, f: Frame, mask: np.ndarray | None = None
                      ) -> dict[str, np.ndarray]:
        """:meth:`observe_blocks` from a :class:`~epizoo.envs.frame.Frame`: ``(N, …)``
        blocks for one env, ``(E, N, …)`` for E (the same values row by row: every block
        is built indexing from the end)."""
        links = self._links(f)
        blocks = {
            "self": self._self(f), "map": self._maps(f),
            "team": self._team(f, links),
            "tasks": self._tasks(f, told=f.epistemic),
            "links": links,
        }
        if f.epistemic:
            blocks.update(belief_blocks(f, self.level, self.extent, self.max_time))
            if self.intent:
                blocks["intent"] = self._intent(f)
        if self.level == "oracle":
            pos = f.positions
            blocks["team"][..., :2] = clip(
                (pos[..., None, :, :] - pos[..., :, None, :]) / self.extent, -1, 1)
            blocks["team"][..., 2] = 0.0
        if self.padded:
            blocks = self._pad(blocks, len(f.lead))
        if mask is not None:
            blocks["action_mask"] = mask
        return blocks

    def _pad(self, blocks: dict[str, np.ndarray], lead: int) -> dict[str, np.ndarray]:
        """Teammate axes padded with zero rows to ``max_robots``, and the ``present`` key
        (``lead``: how many axes come before the observer's)."""
        extra = self.slots - self.n
        out = {}
        for key, value in blocks.items():
            axes = tuple(a + lead for a in _TEAM_AXES.get(key, ()))
            if key == "tasks" and value.shape[-1] > len(TASK_FIELDS):
                axes = (value.ndim - 1,)  # the told-bits, one column per teammate
            if axes and extra:  # zeros, then the block in its corner (np.pad: ~4x slower)
                shape = list(value.shape)
                for a in axes:
                    shape[a] += extra
                grown = np.zeros(shape, dtype=value.dtype)
                grown[tuple(slice(0, k) for k in value.shape)] = value
                value = grown
            out[key] = value
        shape = (*next(iter(blocks.values())).shape[:lead], self.n, self.slots)
        present = np.zeros(shape, dtype=np.float32)
        present[..., :self.n] = 1.0
        out["present"] = present
        return out

    def _self(self, f: Frame) -> np.ndarray:
        # Columns written into one buffer (np.column_stack is slow Python on small rows);
        # clipping into float32 rounds as clip-then-astype does.
        k = _ONE_HOT_KIND.shape[1]
        v = np.empty((*f.lead, self.n, 6 + k))
        np.divide(f.positions, self.extent, out=v[..., :2])
        v[..., 2:2 + k] = _ONE_HOT_KIND[f.kinds]
        v[..., 2 + k] = f.factor
        time = f.time[..., None]
        v[..., 3 + k] = time / self.max_time
        np.divide(time - f.sync_time, self.max_time, out=v[..., 4 + k])
        v[..., 5 + k] = f.at_home
        return clip(v, 0.0, 1.0, out=np.empty(v.shape, dtype=np.float32))

    def _maps(self, f: Frame) -> np.ndarray:
        if self.map_view == "full":
            return f.known.astype(np.float32)
        h, c = self.crop // 2, self.crop
        known = f.known.reshape(-1, *f.known.shape[-2:])  # every robot's map, in order
        padded = np.pad(known, ((0, 0), (h, h), (h, h)), constant_values=1)
        cells = (f.positions.reshape(-1, 2)[:, ::-1] // self.cell_size).astype(int)
        crops = np.stack([padded[i, r:r + c, q:q + c] for i, (r, q) in enumerate(cells)])
        return crops.reshape(*f.known.shape[:-2], c, c).astype(np.float32)

    def _team(self, f: Frame, links: np.ndarray) -> np.ndarray:
        out = np.empty((*f.lead, self.n, self.n, 5))
        np.divide(f.kb_pos - f.positions[..., :, None, :], self.extent,
                  out=out[..., :2])  # (N, N, 2) relative positions
        np.divide(f.time[..., None, None] - f.kb_time, self.max_time, out=out[..., 2])  # age
        out[..., 3] = f.kb_factor
        out[..., 4] = links
        return clip(out, -1.0, 1.0, out=np.empty(out.shape, dtype=np.float32))

    def _tasks(self, f: Frame, told: bool = False) -> np.ndarray:
        """(…, N, max_tasks, len(TASK_FIELDS) [+ N]): the task fields of each robot's
        slots; with ``told``, N more columns, the told-bits: robot i believes robot j
        knows the task in i's slot (from i's own ``told`` rows)."""
        fields = len(TASK_FIELDS)
        out = np.zeros((*f.lead, self.n, self.max_tasks, fields + (self.n if told else 0)),
                       dtype=np.float32)
        known = (f.slots >= 0).nonzero()  # ([env,] holder, task)
        env, holder, task = known[:-2], known[-2], known[-1]
        if len(holder) == 0:
            return out
        rows = f.slots[known]
        seen = f.task_progress_seen[known]
        block = np.empty((len(holder), len(TASK_FIELDS)))
        np.divide(f.task_pos[(*env, task)] - f.positions[(*env, holder)], self.extent,
                  out=block[:, :2])
        np.divide(f.task_requirement[(*env, task)], self.slots, out=block[:, 2:4])
        block[:, 4] = seen
        block[:, 5] = 1.0
        block[:, 6] = seen >= 1.0
        out[(*env, holder, rows, slice(0, fields))] = block
        if told:
            told_of = f.told[(*env, holder, slice(None), task)]  # (K, N) of i's rows
            out[(*env, holder, rows, slice(fields, None))] = told_of
        return out

    def _intent(self, f: Frame) -> np.ndarray:
        """(…, N, N, len(INTENT_FIELDS)): row i from robot i's knowledge rows only."""
        parts = [kb.intent() for kb in f.knowledge]
        goal, has, macro = (parts[0] if not f.lead
                            else (np.stack(a) for a in zip(*parts, strict=True)))
        out = np.zeros((*f.lead, self.n, self.n, len(INTENT_FIELDS)))
        np.divide(goal - f.positions[..., :, None, :], self.extent, out=out[..., :2])
        out[..., :2] *= has[..., None]
        out[..., 2] = has
        family = self.macro_ids.families(macro)  # 0: none known (CONTINUE never runs)
        out[..., 3:] = np.eye(len(FAMILIES))[family][..., 1:]
        return clip(out, -1.0, 1.0, out=np.empty(out.shape, dtype=np.float32))

    def _links(self, f: Frame) -> np.ndarray:
        linked = (f.labels[..., :, None] == f.labels[..., None, :]) & self.off_diagonal
        return linked.astype(np.float32)

    # -- centralized state ------------------------------------------------------
    def state(self, world: World) -> np.ndarray:
        """True global state (for centralized critics only), flat float32 in [0, 1]; with
        ``max_robots`` the robot rows past ``n_robots`` are zero."""
        kinds = _ONE_HOT_KIND[world.kinds]
        robots = np.column_stack([world.positions / self.extent, kinds, world.factor,
                                  world.at_home()])
        if self.slots > self.n:
            robots = np.vstack([robots, np.zeros((self.slots - self.n, robots.shape[1]))])
        tasks = np.zeros((self.max_tasks, len(TASK_STATE_FIELDS)))
        t = world.tasks
        if t.n:
            tasks[:t.n] = np.column_stack([t.pos / self.extent, t.requirement / self.slots,
                                           t.progress(), t.done, np.ones(t.n)])
        clock = [world.time / self.max_time, world.coverage()]
        flat = np.concatenate([robots.ravel(), tasks.ravel(), clock,
                               world.covered.ravel().astype(float)])
        return clip(flat, 0.0, 1.0).astype(np.float32)

    def state_of_batch(self, batch: WorldBatch) -> np.ndarray:
        """``(E, S)``: :meth:`state` of each of ``batch``'s worlds in row order, built from
        its stacked arrays at once (the same operations element by element, so the same
        values: a vector env's critic states)."""
        worlds = batch.worlds
        e, n = batch.positions.shape[:2]
        robots = np.zeros((e, self.slots, 2 + _ONE_HOT_KIND.shape[1] + 2))
        np.divide(batch.positions, self.extent, out=robots[:, :n, :2])
        robots[:, :n, 2:-2] = _ONE_HOT_KIND[batch.kinds]
        robots[:, :n, -2] = batch.factor
        robots[:, :n, -1] = batch.at_home()  # World.at_home of every world
        tasks = np.zeros((e, self.max_tasks, len(TASK_STATE_FIELDS)))
        t = batch.task_pos.shape[1]
        if t:
            np.divide(batch.task_pos, self.extent, out=tasks[:, :t, :2])
            k = 2 + len(KINDS)
            np.divide(batch.task_requirement, self.slots, out=tasks[:, :t, 2:k])
            tasks[:, :t, k] = progress_of(batch.task_remaining, batch.task_work, batch.task_done)
            tasks[:, :t, k + 1] = batch.task_done
            tasks[:, :t, k + 2] = 1.0
        clock = np.array([[w.time / self.max_time, w.coverage()] for w in worlds])
        flat = np.concatenate([robots.reshape(e, -1), tasks.reshape(e, -1), clock,
                               batch.sensor.covered.reshape(e, -1).astype(float)], axis=1)
        return clip(flat, 0.0, 1.0).astype(np.float32)
