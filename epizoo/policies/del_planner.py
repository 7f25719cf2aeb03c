"""``del``: the DEL epistemic planner with gossip of Ch. 3–4, in ``macro`` mode.

Macro mode keeps it simplest: the env's macros already are the robot
statuses of the seed (exploring, gossiping, completing a goal, going home,
L915), each driven from the robot's own knowledge. The planner decides which
one to run whenever the robot's macro ends (a goal reached, or an event: new
task, a task learned done, new contact, own fault, refuted belief).

At each decision robot i, from its own ``view`` only:

1. **Tasks.** Known unfinished tasks, in a team-wide order (by position, so
   robots that share knowledge number them alike). A task inside the
   common-belief Voronoi cell (4.2) of a disconnected, unrefuted teammate j,
   whose most likely particle is within twice the sensing radius of it, is
   assumed taken by j, who should have found it first (L983); contact
   verifies it, since the shared knowledge then shows it still open. Only a
   task j can do alone is left to it (``assume_taken="solo"``, the default):
   one that needs more robots waits for helpers, so it stays in my allocation
   with j's particle beside it (``"any"``, L983 read literally, dropped those
   too, and in a team of two left the helper nobody else could be at home).
2. **Allocation.** Robots whose every belief is refuted are excluded (L981).
   Positions are the shared knowledge base for my component and my most
   likely live belief particle for the others (bids on their behalf, (4.15)).
   Within a component the knowledge base is merged, so these bids on behalf
   of others come from the best-informed member's data. A disconnected robot
   keeps the task its last known plan leads to (what it was doing, or was
   told, when last heard of: shared knowledge, so every member of my
   component reads the same): SSI appends to it and Alg. 2 leaves it first. A homogeneous
   team bundles with SSI (Alg. 1) and reorders by makespan (Alg. 2); a
   heterogeneous one runs the GA of (4.17)–(4.19) warm-started
   from that solution and by Alg. 4. The gossip auction (Alg. 3) assigns who
   tells each assigned robot that does not know its task yet (my component
   knows; a disconnected robot knows what I believe it was told), with the
   cascade; the time until a robot is told delays its start.
3. **My sequence** is my gossip bundle, then my task bundle: the first valid
   ``GOSSIP(j)`` / ``TASK(k)`` of it is my action.
4. **Otherwise:** ``EXPLORE`` (tracking, below, while disconnected); else while my
   own Voronoi cell of the common belief has frontier (Voronoi coverage on the
   common belief, (4.2)–(4.5)); when it
   has none, go to the common meeting place (4.16) (``MEET``) and wait for
   the others; after ``patience`` seconds there with frontier still left,
   help explore anywhere (a teammate may be slowed by a fault). When my map
   has no frontier: a task I know of that still looks unfinished is visited
   (it may be done, or waiting for one more robot), unless a disconnected,
   unexcluded teammate whose last known plan leads to it can do it alone (it
   is doing it, or has done it); else ``HOME``.
1b. **Stalled tasks.** A task I have stood at for ``task_patience`` seconds (default
   120; ``None``: wait for ever), unfinished and out of touch with everyone, is left
   out of steps 1–3 until my next contact: the teammates it needs decided otherwise
   while we were apart, so I get on with my other work (and come back to it in step 4
   when nothing else is left); at the contact we decide together again.
5. **Time limit.** Before all of that: when the time left is about what my drive
   home needs (twice the straight line at my speed, plus ten steps), ``HOME``.
6. **Nothing left.** Also before steps 1–4, in the ``explore`` mission: when every
   task of the mission is known and done and my own map alone proves the coverage
   target reached, ``HOME`` (exploring on would only delay the end). The proof is a
   lower bound: every cell of my map was sensed by someone, so the team's coverage
   is at least my known free cells over those plus every unknown cell. (The env
   ends a running macro when its robot learns a task is done, so robots mid-EXPLORE
   get to apply this as soon as the last task finishes.) Under the rollout model the
   coverage may also be *believed* reached (``believed_margin``, default 0: at the
   target; ``None``: proof only): my map plus the cells the common-belief rollout says
   my disconnected teammates' particles sensed (``AgentView.believed_coverage``). A
   wrong belief costs a trip, not the mission: at home (or at any contact) the merged
   maps show the frontier left and I decide again.

The epistemic questions above are formulas model-checked on my DEL model
(``view.del_model()``, :mod:`epizoo.epistemic.queries`), not array reads:
"j must be told the task" is B_i ¬K_j present(τ); "j is excluded" is
⋀_b K_i ¬track(j, b) (L981); "assumed taken" is B_i found(j, τ) for a j not
excluded (L983); and the common belief my Voronoi cells come from is the
hypothesis b with CB anchor(b) in the (3.9) anchor model
(``view.anchor_model()``), which switches to the next hypothesis when the
common-belief particles should have met and the team did not.

Every choice is a deterministic function of my knowledge and of what I
decided while linked with others (the GA is seeded from shared data), so
robots that are connected and decide together compute the same allocation.

**Empathy tracking** (L740–L745, L1453; env ``belief_model="rollout"``, the
macro-mode default): while the team is not all connected, step 4 is
``EXPLORE``, which then tracks my own particle in the common-belief rollout of
the team convention from the last sync (the very simulation the others use
to predict me, at my own fault hypothesis); I deviate only for a task (steps
1–3) and return to tracking afterwards. Once my rollout particle is home, or
under ``belief_model="plan"``, step 4 is the frontier rule above.
``ideal`` is this planner with ``comm_radius = inf``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from epizoo.config import KINDS
from epizoo.envs.macros import CONTINUE, EXPLORE, HOME, MEET, MacroIds
from epizoo.epistemic import queries
from epizoo.epistemic.view import proved_coverage
from epizoo.policies import allocation as alloc
from epizoo.policies.base import Policy, register

HOME_DETOUR = 2.0  # the drive home, at most this times the straight line (_must_head_home)


@register
class DELPlanner(Policy):
    """The Ch. 3–4 DEL planner with gossip (see the module docstring)."""

    name = "del"
    action_mode = "macro"

    @classmethod
    def parameters(cls) -> dict[str, Any]:
        return {"patience": 60.0, "ga_population": 16, "ga_generations": 12,
                "believed_margin": 0.0, "task_patience": 120.0, "assume_taken": "solo"}

    def __init__(self, agent: str, spec: Any, **params: Any) -> None:
        super().__init__(agent, spec, **params)
        patience, pop, gens = (self.params[k] for k in ("patience", "ga_population",
                                                         "ga_generations"))
        margin = self.params["believed_margin"]
        if margin is not None and not (isinstance(margin, int | float) and 0 <= margin <= 1):
            raise ValueError(f"believed_margin={margin!r}; allowed: None or a coverage "
                             "fraction in [0, 1]")
        if not patience >= 0:
            raise ValueError(f"patience={patience!r}; allowed: seconds >= 0")
        if pop < 2 or gens < 0:
            raise ValueError(f"ga_population={pop!r}, ga_generations={gens!r}; "
                             "allowed: population >= 2, generations >= 0")
        self.patience = float(patience)
        self.believed_margin = None if margin is None else float(margin)
        wait = self.params["task_patience"]
        if wait is not None and not (isinstance(wait, int | float) and wait > 0):
            raise ValueError(f"task_patience={wait!r}; allowed: None or seconds > 0")
        self.task_patience = None if wait is None else float(wait)
        taken = self.params["assume_taken"]
        if taken not in ASSUME_TAKEN:
            raise ValueError(f"assume_taken={taken!r}; allowed: {ASSUME_TAKEN}")
        self.assume_taken = taken
        self.ga = (int(pop), int(gens))
        r = spec.robots
        self.n = r.n_robots
        self.kinds = np.array([KINDS.index(k) for k in spec.robot_kinds()])
        self.nominal = np.where(self.kinds == KINDS.index("uav"), r.uav_speed, r.ugv_speed)
        self.hetero = len(set(self.kinds.tolist())) > 1
        self.hyp = np.asarray(spec.faults.hypotheses, dtype=float)
        self.n_tasks = spec.task_count()
        self.ids = MacroIds.for_scenario(spec)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.idle_since: float | None = None  # when my Voronoi cell ran out of frontier
        # Tasks I have waited at for teammates (key -> since when), and those I gave up
        # waiting at until my next contact (step 1b of the module docstring).
        self.waiting_since: dict[tuple[float, float], float] = {}
        self.stalled: set[tuple[float, float]] = set()
        # The bundles (task positions per robot) of my last allocation, None before any.
        self.last_allocation: list[list[tuple[float, float]]] | None = None

    # -- acting ------------------------------------------------------------------------
    def act(self, obs: dict[str, np.ndarray], view: Any) -> int:
        mask = obs["action_mask"]
        if mask.sum() == 1 and mask[CONTINUE]:
            return CONTINUE  # mid-macro: nothing to decide
        if view is None:
            raise ValueError("the del planner needs the robot's AgentView to decide")
        self._note_waiting(view)
        if mask[HOME] and (self._must_head_home(view) or self._nothing_left(view)):
            return HOME
        for a in self.sequence(view):
            if mask[a]:
                return a
        return self._default(view, mask)

    def _note_waiting(self, view: Any) -> None:
        """Step 1b: a task I have stood at for ``task_patience`` seconds, unfinished, is stalled
        (the teammates it needs are not coming: they decided otherwise while out of touch),
        and I leave it to my other work until my next contact, where we decide together
        again. Only what I sense: my position, the time, my contacts."""
        if self.task_patience is None:
            return
        radius = self.spec.tasks.task_radius
        here = {_key(t) for t in view.tasks if t.progress < 1.0
                and float(np.hypot(*(t.pos - view.position))) <= radius}
        self.waiting_since = {k: self.waiting_since.get(k, view.time) for k in here}
        if view.linked.any():  # in touch: whoever is with me re-plans with me
            self.stalled.clear()
            return
        self.stalled |= {k for k, since in self.waiting_since.items()
                         if view.time - since >= self.task_patience}

    def _nothing_left(self, view: Any) -> bool:
        """Every task is known and done, and my own map proves the coverage target reached
        or (``believed_margin`` set) I believe it reached (module docstring, step 6).
        Only my own knowledge and beliefs: what I sensed, was told, or my rollout says."""
        w = self.spec.world
        if w.mission != "explore":
            return False
        if len(view.tasks) < self.n_tasks or any(t.progress < 1.0 for t in view.tasks):
            return False
        if not w.coverage_required:
            return True
        if self.believed_margin is not None and view.believed_coverage >= min(
                w.coverage_target + self.believed_margin, 1.0) - 1e-12:
            return True  # I believe it reached (step 6); contact corrects a wrong belief
        return proved_coverage(view.known_map) >= w.coverage_target - 1e-12

    def _must_head_home(self, view: Any) -> bool:
        """Whether the time left is about what my drive home needs: a robot away from home
        at the time limit fails the mission for everyone, so it heads home while it still
        can (a slowed robot still exploring its own map's frontier, which its teammates
        had covered, did). The drive is bounded by twice the straight line (detours round
        obstacles) at my current speed, plus ten steps."""
        v = self.nominal[self.index] * view.speed_factor
        if v <= 0:
            return False
        d = float(np.hypot(*(np.asarray(view.depots[self.index]) - view.position)))
        need = HOME_DETOUR * d / v + 10 * self.spec.world.dt
        return d > 0 and self.spec.world.max_time - view.time <= need

    def _default(self, view: Any, mask: np.ndarray) -> int:
        if getattr(view, "tracking", False) and mask[EXPLORE]:
            # Disconnected: follow my place in the common-belief rollout, which is what
            # the others predict of me (empathy tracking, L740-L745, L1453).
            self.idle_since = None
            return EXPLORE
        frontier = view.frontier()
        anchor = queries.common_anchor(view.anchor_model(), len(self.hyp))  # (3.9)
        cells = view.partition(frontier, hypothesis=anchor)
        mine = len(frontier) and bool((cells == self.index).any())
        if mine and mask[EXPLORE]:
            self.idle_since = None
            return EXPLORE
        if len(frontier) and mask[EXPLORE]:
            if self.idle_since is None:
                self.idle_since = view.time
            everyone = bool(view.linked.sum() == self.n - 1)
            if everyone or view.time - self.idle_since >= self.patience:
                return EXPLORE  # the rest is someone else's cell: help once it lingers
            return MEET
        # Covered, yet a task I know of looks unfinished and no plan gives it to me: go and
        # see (it may be done, or its robots may be waiting for one more), unless a
        # teammate out of touch is doing it alone (it was heading there when last heard of).
        tasks = [t for t in view.tasks if t.progress < 1.0 and mask[self._task_macro(t)]]
        if tasks:
            left = self._left_to_teammates(view, tasks)
            tasks = [t for t, k in zip(tasks, left, strict=True) if not k]
        if tasks:
            near = min(tasks, key=lambda t: (float(np.hypot(*(t.pos - view.position))), t.slot))
            return self._task_macro(near)
        return HOME

    def _left_to_teammates(self, view: Any, tasks: list[Any]) -> list[bool]:
        """Per task: a disconnected teammate, not excluded (L981), whose last known plan
        leads to it and who can do it alone, is doing it (or has done it): no need to go
        and see. Contact verifies it, as for the L983 rule."""
        out = [False] * len(tasks)
        pos = np.array([t.pos for t in tasks])
        model, h = None, len(self.hyp)
        for j in np.flatnonzero(~view.linked):
            if j == self.index:
                continue
            k = self._heading_for(view, int(j), pos)
            if k is None or out[k] or not self._can_do_alone(tasks[k], int(j)):
                continue
            model = view.del_model() if model is None else model
            out[k] = not queries.excluded(model, self.index, int(j), h)
        return out

    def _task_macro(self, task: Any) -> int:
        return self.ids.task(task.slot)

    # -- planning ------------------------------------------------------------------------
    def sequence(self, view: Any) -> list[int]:
        """My macro sequence: gossip bundle, then task bundle (empty when no task is mine)."""
        if all(t.progress >= 1.0 for t in view.tasks):
            return []
        model = view.del_model()
        tasks = self._open_tasks(view, model)
        if not tasks:
            return []
        me, n, h = self.index, self.n, len(self.hyp)
        alive = np.array([not queries.excluded(model, me, j, h) for j in range(n)])  # L981
        linked = view.linked.copy()
        linked[me] = True
        pos = np.array([view.kb_pos[j] if linked[j] else view.believed_position(j)
                        for j in range(n)])
        speed = self.nominal * np.array([view.kb_factor[j] if linked[j] else
                                         self._believed_factor(view, j) for j in range(n)])
        speed = np.maximum(speed, 1e-3)
        task_pos = np.array([t.pos for t in tasks])
        knows = np.array([[not queries.must_tell(model, me, j, t.slot) for t in tasks]
                          for j in range(n)])  # (N, T): not B_me ¬K_j present(t)
        informed = np.flatnonzero(linked)
        # Estimated wait until someone in my component could tell robot j (Alg. 3 cost).
        reach = np.hypot(*(pos[None, :, :] - pos[informed][:, None, :]).transpose(2, 0, 1))
        tell = (reach / speed[informed][:, None]).min(axis=0)
        ready = np.where(knows.all(axis=1), 0.0, tell)
        problem = alloc.Problem.euclidean(
            pos, task_pos, speed, self.kinds, np.array([t.requirement for t in tasks]),
            work=np.full(len(tasks), self._work()), ready=ready)
        keys = [_key(t) for t in tasks]
        told = {}  # disconnected robots keep the task their known plan leads to
        for j in np.flatnonzero(~linked & alive):
            k = self._heading_for(view, int(j), task_pos)
            if k is not None:
                told[int(j)] = [k]
        bundles = self._allocate(problem, alive, view, told)
        self.last_allocation = [[keys[t] for t in b] for b in bundles]  # (tests, diagnostics)
        required = [j for j in range(n) if bundles[j] and not knows[j, bundles[j]].all()]
        if not self.spec.robots.comm_radius > 0:
            required = []  # nobody can ever be told (r_c = 0): gossip would wait forever
        gossip = alloc.gossip_auction(informed.tolist(), required, pos, speed) if required else {}
        out = [self.ids.gossip(g) for g in gossip.get(me, [])]
        out += [self._task_macro(tasks[t]) for t in bundles[me]]
        return out

    def _allocate(self, problem: Any, alive: np.ndarray, view: Any,
                  told: dict[int, list[int]]) -> list[list[int]]:
        """SSI + makespan (+ GA for mixed teams); ``told`` bundles are kept as they are."""
        start = [list(told.get(j, [])) for j in range(self.n)]
        bundles, _ = alloc.ssi_bundle(problem, eligible=alive, bundles=start)
        bundles = alloc.minimize_makespan(problem, bundles, frozen=told)
        if not self.hetero:
            return bundles
        # Seeded from shared knowledge so robots deciding together agree.
        step = int(round(view.time / self.spec.world.dt))
        rng = np.random.default_rng([step, problem.n_tasks, 0x0E1])
        pop, gens = self.ga
        res = alloc.ga_allocate(problem, rng, population=pop, generations=gens,
                                warm_start=bundles)
        out = [list(b) for b in res.bundles]
        # The GA may not hand work to refuted robots nor rewrite what was already told.
        kept = all(out[j][:len(b)] == b for j, b in told.items())
        clean = all(alive[j] or not out[j] for j in range(self.n))
        return out if kept and clean else bundles

    def _open_tasks(self, view: Any, model: Any) -> list[Any]:
        """Unfinished tasks in team order, less those assumed taken (L983, a DEL query)."""
        tasks = sorted((t for t in view.tasks if t.progress < 1.0 and _key(t) not in self.stalled),
                       key=_key)
        h = len(self.hyp)
        return [t for t in tasks if not self._taken(t, queries.assumed_taken_by(
            model, self.index, t.slot, h))]

    def _taken(self, task: Any, j: int | None) -> bool:
        """Whether robot j (believed to have found ``task`` first) will do it without me:
        with ``assume_taken="solo"`` only if j alone meets its requirement; a task that
        needs more robots waits for helpers, and I may be one (in a team of two I am the
        only one), so it stays in my allocation with j's believed position beside it."""
        if j is None:
            return False
        return self.assume_taken == "any" or self._can_do_alone(task, j)

    def _can_do_alone(self, task: Any, j: int) -> bool:
        """Whether robot j alone meets ``task``'s requirement (one robot, of j's kind)."""
        need = np.asarray(task.requirement)
        return int(need.sum()) <= 1 and int(need[self.kinds[j]]) == int(need.sum())

    def _heading_for(self, view: Any, j: int, task_pos: np.ndarray) -> int | None:
        """The task (index into ``task_pos``) robot j's last known plan leads to, if any.

        That plan is knowledge like any other: merged within a comm component (the
        latest record of j wins), so every member reads the same answer. It is the task
        j was doing, or had decided to do, when last heard of; j keeps it (what it was
        told, or chose with the teammates it was linked with).
        """
        plan = view.kb_plans[j]
        if plan is None or len(task_pos) == 0:
            return None
        gap = np.hypot(*(task_pos - plan[-1]).T)
        k = int(np.argmin(gap))
        return k if gap[k] <= self.spec.tasks.task_radius else None

    def _believed_factor(self, view: Any, j: int) -> float:
        live = np.flatnonzero(view.alive[j])
        return float(self.hyp[live[0]]) if len(live) else float(self.hyp[0])

    def _work(self) -> float:
        t = self.spec.tasks
        return t.work if t.progress == "simultaneous" else t.work / 2


ASSUME_TAKEN = ("solo", "any")  # which found-first tasks step 1 leaves to their finder


def _key(task: Any) -> tuple[float, float]:
    """A task's team-wide identity: its position (slots are per-robot discovery order)."""
    return float(task.pos[0]), float(task.pos[1])


@register
class IdealPlanner(DELPlanner):
    """``ideal``: the same planner in a world with unlimited communication (r_c = inf)."""

    name = "ideal"
    scenario_overrides = {"comm_radius": math.inf}
