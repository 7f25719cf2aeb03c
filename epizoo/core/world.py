"""The simulator: true world state plus each robot's own knowledge, advanced by ``step``.

Pure numpy. ``World.step(velocities)`` moves the robots (single integrator,
per-kind max speed times fault factor, Gaussian actuation noise (3.1), UGVs
stopped by obstacles, UAVs flying over), senses, drains task work, then lets
every connected component merge what its members know. Every quantity a
robot *knows* lives in an array whose first axis is the holder: ``known``,
``task_known``, ``kb_*``. The true state (``occupancy``, ``positions``,
``tasks``) is never copied into a robot's rows except by its own sensing or
by a merge with teammates in range.

A world's per-step arrays are row ``e`` of a :class:`~epizoo.core.batch.WorldBatch`
(its own batch of one unless a vector env put it in a bigger one), which holds the
dynamics: one implementation for one world and for E.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from epizoo.config import KINDS, Scenario
from epizoo.core import maps, sensing
from epizoo.core.batch import BOUND, WorldBatch
from epizoo.core.fastnp import clip, unit_steps
from epizoo.core.tasks import Tasks, make_tasks

UGV, UAV = KINDS.index("ugv"), KINDS.index("uav")


@dataclass
class Faults:
    """Fault schedule: robot ``robot[f]`` drops to ``factor[f]`` at ``time[f]`` seconds."""

    robot: np.ndarray
    time: np.ndarray
    factor: np.ndarray


@dataclass
class World:
    """Mutable episode state. Build with :func:`build_world`."""

    scenario: Scenario
    occupancy: np.ndarray  # (H, W) bool, true obstacles
    home: np.ndarray  # (2,) metres
    kinds: np.ndarray  # (N,) int index into KINDS
    max_speed: np.ndarray  # (N,) m/s, nominal
    positions: np.ndarray  # (N, 2) metres
    tasks: Tasks
    faults: Faults
    rng: np.random.Generator  # process noise only
    factor: np.ndarray = field(init=False)  # (N,) current speed factor, 1 = nominal
    known: np.ndarray = field(init=False)  # (N, H, W) int8 own known map
    sensed_by: np.ndarray = field(init=False)  # (N, H, W) bool sensed by robot itself
    covered: np.ndarray = field(init=False)  # (H, W) bool sensed by anyone
    _coverage: float = field(init=False, default=0.0)
    task_known: np.ndarray = field(init=False)  # (N, T) bool
    task_progress_seen: np.ndarray = field(init=False)  # (N, T) last seen progress
    kb_time: np.ndarray = field(init=False)  # (N, N) when holder last learned subject's state
    kb_pos: np.ndarray = field(init=False)  # (N, N, 2) subject position then
    kb_factor: np.ndarray = field(init=False)  # (N, N) subject speed factor then
    sync_time: np.ndarray = field(init=False)  # (N,) last global sync each robot knows of
    links: np.ndarray = field(init=False)  # (N, N) bool direct links
    labels: np.ndarray = field(init=False)  # (N,) component labels
    groups: list[np.ndarray] = field(init=False)  # members of each component of 2 or more
    off_diagonal: np.ndarray = field(init=False)  # (N, N) bool i != j (fixed: read only)
    sees: np.ndarray = field(init=False)  # (N, N) bool robot j within holder's r_s
    distance: np.ndarray = field(init=False)  # (N,) metres travelled
    contacts: np.ndarray = field(init=False)  # (N,) new-link events
    time: float = 0.0
    steps: int = 0
    coverage_time: float = float("nan")
    """Simulated time of the first ``dt`` step at which team coverage reached the
    scenario's ``coverage_target`` (``nan`` until then): exact even inside macro steps."""
    after_sensing: list = field(default_factory=list)
    """Callbacks ``f(world)`` run each step after own sensing, before the merge: the
    epistemic layer writes each robot's own announced plan into its KB row here. A batch
    runs the k-th hooks of its worlds as one ``type(hook).run_all(hooks, worlds)`` where
    that class has one (``epizoo.epistemic.knowledge.OwnRows``)."""
    kb_extra: list[np.ndarray] = field(default_factory=list)
    """More (N, N, ...) knowledge-base columns (e.g. announced plans) that travel with
    ``kb_time`` through merges: the epistemic layer registers them here."""
    ends: np.ndarray | None = None
    """(N, 2) each robot's end depot, metres (default: ``home`` for everyone)."""
    starts: np.ndarray = field(init=False)  # (N, 2) start depots: the initial positions

    def __post_init__(self) -> None:
        n, (H, W), t = len(self.kinds), self.occupancy.shape, self.tasks.n
        self.starts = self.positions.copy()
        if self.ends is None:
            self.ends = np.repeat(np.asarray(self.home, dtype=float)[None], n, axis=0)
        self.factor = np.ones(n)
        self.known = np.full((n, H, W), sensing.UNKNOWN, dtype=np.int8)
        self.sensed_by = np.zeros((n, H, W), dtype=bool)
        self.covered = np.zeros((H, W), dtype=bool)
        self.free_cells = int((~self.occupancy).sum())
        self._occupied = self.occupancy.tolist()  # rows of Python bools (:meth:`_slide`)
        self._kind_onehot = np.eye(len(KINDS), dtype=np.int64)[self.kinds]  # counts_near
        self.task_known = np.zeros((n, t), dtype=bool)
        if self.scenario.tasks.known_a_priori:
            self.task_known[:] = True
        self.task_progress_seen = np.zeros((n, t))
        # Initial positions are known to everyone (L666, L905).
        self.kb_time = np.zeros((n, n))
        self.kb_pos = np.repeat(self.positions[None].copy(), n, axis=0)
        self.kb_factor = np.ones((n, n))
        self.sync_time = np.zeros(n)
        self.links = np.zeros((n, n), dtype=bool)
        self.labels = np.arange(n)
        self.sees = np.zeros((n, n), dtype=bool)
        self.distance = np.zeros(n)
        self.contacts = np.zeros(n, dtype=np.int64)
        self.off_diagonal = ~np.eye(n, dtype=bool)
        WorldBatch([self])  # the arrays above become views of its rows
        self._observe()
        self._communicate()

    def __getstate__(self) -> dict:
        """deepcopy/pickle: the state without its batch (the fields that are views of
        the batch's rows are saved as arrays of their own); restored in a batch of one."""
        state = {k: v for k, v in self.__dict__.items() if k not in ("_batch", "_row")}
        for name in (*BOUND, "known", "sensed_by", "covered"):
            state[name] = np.array(state[name])
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        WorldBatch([self])

    # -- derived quantities -------------------------------------------------
    @property
    def n_robots(self) -> int:
        return len(self.kinds)

    @property
    def cell_size(self) -> float:
        return self.scenario.world.cell_size

    @property
    def sensing_radius(self) -> float:
        return self.scenario.robots.sensing_radius

    @property
    def comm_radius(self) -> float:
        return self.scenario.robots.comm_radius

    @property
    def task_radius(self) -> float:
        return self.scenario.tasks.task_radius

    @property
    def home_radius(self) -> float:
        return self.scenario.world.home_radius

    @property
    def task_pos(self) -> np.ndarray:
        return self.tasks.pos

    @property
    def task_requirement(self) -> np.ndarray:
        return self.tasks.requirement

    @property
    def task_progress(self) -> np.ndarray:
        return self.tasks.progress()

    @property
    def task_done(self) -> np.ndarray:
        return self.tasks.done

    @property
    def faulted(self) -> np.ndarray:
        return self.factor < 1.0

    def in_sight(self, mask: np.ndarray, points: np.ndarray) -> np.ndarray:
        """``mask`` (holder first, ``(N, ...)``) with entries whose point is hidden removed.

        ``points`` is ``(N, ..., 2)`` (broadcast to ``mask``'s shape): entry
        ``[i, ...]`` stays True only if robot i has a clear line of sight to
        ``points[i, ...]``. Without ``line_of_sight`` the mask is returned as is:
        every perception (map, robots, tasks, refutation) uses the same rule.
        """
        if not self.scenario.world.line_of_sight or not mask.any():
            return mask
        pts = np.broadcast_to(points, (*mask.shape, 2))
        idx = np.nonzero(mask)
        out = mask.copy()
        out[idx] = sensing.clear_lines(self.occupancy, self.positions[idx[0]], pts[idx],
                                       self.cell_size)
        return out

    def coverage(self) -> float:
        """Fraction of free cells sensed by at least one robot."""
        return self._coverage

    def at_home(self) -> np.ndarray:
        """(N,) bool: robot within ``home_radius`` of its own end point (``ends``).

        The mission rules (termination, success, reward) live in
        ``epizoo.core.mission``, one object per scenario, not here.
        """
        d2 = ((self.positions - self.ends) ** 2).sum(-1)
        return d2 <= self.home_radius ** 2

    # -- dynamics -------------------------------------------------------------
    def speed_limit(self) -> np.ndarray:
        """(N,) current max speed, m/s: nominal times the fault factor."""
        return self.max_speed * self.factor

    def step(self, velocity: np.ndarray) -> dict[str, np.ndarray]:
        """Advance ``dt`` seconds under commanded velocities (N, 2) m/s.

        Commands faster than a robot's current speed limit are scaled down to
        it (that is the robot's physics, e.g. a fault, not input clipping).
        Returns the step's events: ``newly_done`` tasks, ``new_contacts`` and
        ``cells_gained`` per robot. (The step of this world's batch of one:
        :class:`~epizoo.core.batch.WorldBatch` has the dynamics.)
        """
        return self._solo().step(velocity)[0]

    def _solo(self) -> WorldBatch:
        if self._batch.size != 1:
            raise RuntimeError(f"this world is row {self._row} of a batch of "
                               f"{self._batch.size}; step it through the batch")
        return self._batch

    def _apply_faults(self) -> None:
        if len(self.faults.time) == 0:
            return
        due = self.faults.time <= self.time + 1e-12
        for r, f in zip(self.faults.robot[due], self.faults.factor[due], strict=False):
            self.factor[r] = min(self.factor[r], f)

    def _slide(self, x: float, y: float, dx: float, dy: float) -> tuple[float, float]:
        """``WorldBatch._advance`` of the one segment (x, y) -> +(dx, dy) along one axis,
        in Python floats: the same samples and floating-point operations (a blocked robot's
        two slides cost one small array step each otherwise)."""
        cs = self.cell_size
        H, W = self.occupancy.shape
        n = int(np.ceil(max(abs(dx), abs(dy), 0.0) / (0.25 * cs))) + 1
        last = (x, y)
        for s in unit_steps(n + 1)[1:].tolist():
            px, py = x + dx * s, y + dy * s
            row = min(max(int(py // cs), 0), H - 1)
            col = min(max(int(px // cs), 0), W - 1)
            if self._occupied[row][col]:
                return last
            last = (px, py)
        return last

    # -- knowledge (tests call these after teleporting robots) --------------------
    def _observe(self) -> np.ndarray:
        """Own sensing of this world alone (:meth:`WorldBatch.observe`)."""
        return self._solo().observe()

    def _communicate(self) -> np.ndarray:
        """Links and merges of this world alone (:meth:`WorldBatch.communicate`)."""
        return self._solo().communicate()


def _start_positions(home: np.ndarray, n: int, radius: float, occ: np.ndarray,
                     cell_size: float, kinds: np.ndarray) -> np.ndarray:
    """Robots start on a small ring inside the home area, ``robot_0`` east of home."""
    H, W = occ.shape
    ang = 2 * np.pi * np.arange(n) / n
    ring = 0.5 * radius if n > 1 else 0.0
    pos = home[None] + ring * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    pos = clip(pos, 0.0, np.array([W, H]) * cell_size - 1e-6)
    cells = (pos[:, ::-1] // cell_size).astype(int)
    bad = [i for i in range(n) if kinds[i] == UGV and occ[cells[i, 0], cells[i, 1]]]
    if bad:
        raise ValueError(f"start positions of robots {bad} around home={tuple(home)!r} fall on "
                         "obstacles; allowed: a home with free cells within home_radius / 2")
    return pos


def makespan_estimate(scenario: Scenario, task_pos: np.ndarray, starts: np.ndarray,
                      ends: np.ndarray) -> float:
    """Expected min-max tour time (s) of an open mTSP instance, for the fault clock.

    Beardwood–Halton–Hammersley: a tour through T random points in area A is
    about 0.7124·sqrt(T·A) long; split evenly over N robots (each covering A/N
    with T/N tasks) that is 0.7124·sqrt(T·A)/N, plus the mean start-to-end
    depot distance, at the nominal speed of the slowest kind on the team.
    """
    H, W = scenario.grid_shape()
    area = H * W * scenario.world.cell_size ** 2
    n, t = len(starts), len(task_pos)
    r = scenario.robots
    speed = min([r.ugv_speed, r.uav_speed][KINDS.index(k)] for k in scenario.robot_kinds())
    legs = float(np.hypot(*(ends - starts).T).mean())
    return (0.7124 * np.sqrt(t * area) / n + legs) / speed


def _schedule_faults(scenario: Scenario, rng: np.random.Generator,
                     clock: float | None = None) -> Faults:
    f, n = scenario.faults, scenario.robots.n_robots
    robot = rng.choice(n, size=f.n_faults, replace=False)
    lo, hi = f.fault_window
    time = rng.uniform(lo, hi, size=f.n_faults) * (scenario.world.max_time if clock is None
                                                   else clock)
    factor = rng.choice(np.asarray(f.fault_factors), size=f.n_faults)
    return Faults(robot=robot.astype(np.int64), time=time, factor=factor)


def _random_task_positions(scenario: Scenario, occ: np.ndarray, home: np.ndarray,
                           rng: np.random.Generator) -> list[tuple[float, float]]:
    t, w = scenario.tasks, scenario.world
    cs = w.cell_size
    rows, cols = np.nonzero(~occ)
    cx, cy = (cols + 0.5) * cs, (rows + 0.5) * cs
    # Keep tasks out of the home area so finding them takes exploring.
    far = (cx - home[0]) ** 2 + (cy - home[1]) ** 2 > (w.home_radius + t.task_radius) ** 2
    idx = np.flatnonzero(far)
    if len(idx) < t.n_tasks:
        raise ValueError(f"n_tasks={t.n_tasks} but only {len(idx)} free cells lie outside "
                         "the home area; allowed: fewer tasks or a larger map")
    pick = rng.choice(idx, size=t.n_tasks, replace=False)
    return [(float(cx[k]), float(cy[k])) for k in pick]


def build_world(scenario: Scenario, seed: int | None) -> World:
    """Generate the map, tasks and fault schedule from ``seed`` (same seed, same world)."""
    # Children 0-3 are what they were before depots existed: old episodes replay exactly.
    map_ss, task_ss, fault_ss, noise_ss, depot_ss = np.random.SeedSequence(seed).spawn(5)
    w = scenario.world
    if w.map_seed is not None:  # a fixed instance; faults and noise still follow ``seed``
        map_ss, task_ss, _, _, depot_ss = np.random.SeedSequence(w.map_seed).spawn(5)
    home = np.asarray(w.home, dtype=float)
    if w.layout is not None:
        occ, task_positions = maps.parse_layout(scenario)
        home = maps.layout_home(scenario, home)
        maps.check_layout(scenario, occ, home)
    else:
        occ = maps.random_occupancy(scenario, np.random.default_rng(map_ss))
        task_positions = None
    task_rng = np.random.default_rng(task_ss)
    if task_positions is None:
        task_positions = _random_task_positions(scenario, occ, home, task_rng)
    kinds = np.array([KINDS.index(k) for k in scenario.robot_kinds()], dtype=np.int64)
    speeds = np.array([scenario.robots.ugv_speed, scenario.robots.uav_speed])[kinds]
    if w.depots == "random":
        starts, ends = _random_depots(scenario, occ, kinds, np.random.default_rng(depot_ss))
    else:
        starts = _start_positions(home, len(kinds), w.home_radius, occ, w.cell_size, kinds)
        ends = None
    tasks = make_tasks(scenario, task_positions, task_rng)
    clock = None
    if scenario.faults.fault_clock == "makespan_estimate":
        clock = makespan_estimate(scenario, tasks.pos, starts,
                                  np.repeat(home[None], len(kinds), 0) if ends is None else ends)
    return World(
        scenario=scenario,
        occupancy=occ,
        home=home,
        kinds=kinds,
        max_speed=speeds,
        positions=starts,
        tasks=tasks,
        faults=_schedule_faults(scenario, np.random.default_rng(fault_ss), clock),
        rng=np.random.default_rng(noise_ss),
        ends=ends,
    )


def _random_depots(scenario: Scenario, occ: np.ndarray, kinds: np.ndarray,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) start and (N, 2) end depots, uniform on free cells ``home_radius`` from the edges.

    Drawn as cell centres without replacement, starts first, so depots never coincide.
    """
    w, n = scenario.world, len(kinds)
    cs = w.cell_size
    H, W = occ.shape
    rows, cols = np.nonzero(~occ)
    cx, cy = (cols + 0.5) * cs, (rows + 0.5) * cs
    m = w.home_radius
    inside = (cx >= m) & (cx <= W * cs - m) & (cy >= m) & (cy <= H * cs - m)
    idx = np.flatnonzero(inside)
    if len(idx) < 2 * n:
        raise ValueError(f"depots='random' needs {2 * n} free cells at least home_radius="
                         f"{m} from the edges, found {len(idx)}; allowed: a larger map")
    pick = rng.choice(idx, size=2 * n, replace=False)
    pts = np.column_stack([cx[pick], cy[pick]])
    return pts[:n].copy(), pts[n:].copy()
