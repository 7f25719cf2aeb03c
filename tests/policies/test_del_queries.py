"""The ``del`` planner decides its epistemic questions by querying its DEL model.

Each test hand-builds one robot's view (three ``multi_task`` robots, me = robot 0, the
others out of touch), changes one input of the DEL model so that the model's answer to
one query flips, and checks that the planner's decision flips with it: whether j must be
told (B_i ¬K_j present), the L981 exclusion (⋀_b K_i ¬track(j, b)), the L983 "assumed
taken" rule (B_i found(j, τ)) and the (3.9) anchor (CB anchor(b)).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from epizoo import policies
from epizoo.core import planning
from epizoo.envs.macros import EXPLORE, FIXED, HOME, MEET
from epizoo.epistemic import queries
from epizoo.epistemic.logic import Not
from epizoo.epistemic.updates import product_update, public_announcement
from epizoo.epistemic.view import KnownTask, beliefs_model, found_first

N, ME = 3, 0
SPEC = policies.make_env("del", "multi_task", n_robots=N).spec
HYP = np.asarray(SPEC.faults.hypotheses, dtype=float)
GOSSIP = len(FIXED)  # GOSSIP(j) = GOSSIP + j
TASK = len(FIXED) + N  # TASK(slot) = TASK + slot


@dataclass
class HandView:
    """The parts of an ``AgentView`` the del planner reads, set by hand."""

    tasks: list[KnownTask]
    believed: np.ndarray  # (N, 2) each robot's most likely particle (mine: my position)
    alive: np.ndarray = field(default_factory=lambda: np.ones((N, len(HYP)), dtype=bool))
    sites: np.ndarray | None = None  # (H, N, 2) common-belief particles per hypothesis
    frontier_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    found_by: np.ndarray | None = None  # overrides the geometric L983 input when given
    anchor_refuted: int = 0  # how many anchors the team has announced refuted (3.9)
    index: int = ME
    time: float = 100.0
    depots: np.ndarray | None = None  # (N, 2) end depots (default: all at my position)
    known_map: np.ndarray = field(default_factory=lambda: np.full((20, 20), -1, np.int8))
    believed_coverage: float = 0.0

    def __post_init__(self) -> None:
        self.linked = np.zeros(N, dtype=bool)  # nobody is in my component
        self.kb_pos = self.believed.copy()
        self.kb_factor = np.ones(N)
        self.kb_plans = (None,) * N  # no announced plans: no teammate is heading for a task
        self.position = self.believed[ME]
        self.speed_factor = 1.0
        if self.depots is None:
            self.depots = np.repeat(self.position[None], N, axis=0)  # I am at my depot
        self.hypotheses = HYP
        self.own_hypothesis = 0
        self.sensing_radius = SPEC.robots.sensing_radius
        if self.sites is None:
            self.sites = np.repeat(self.believed[None], len(HYP), axis=0)

    def believed_position(self, j: int) -> np.ndarray:
        return self.believed[j]

    def frontier(self) -> np.ndarray:
        return self.frontier_points

    def partition(self, points=None, hypothesis=None) -> np.ndarray:
        pts = self.frontier_points if points is None else np.asarray(points, dtype=float)
        b = self.anchor_refuted if hypothesis is None else hypothesis
        return planning.weighted_voronoi(pts, self.sites[b], np.ones(N))

    def del_model(self):
        linked = self.linked.copy()
        linked[ME] = True
        pos = np.array([t.pos for t in self.tasks]).reshape(-1, 2)
        found = self.found_by if self.found_by is not None else found_first(
            ME, pos, self.partition(pos), linked, self.believed, 2 * self.sensing_radius)
        knows = np.array([linked | t.believed_known_by for t in self.tasks]).reshape(-1, N).T
        told_alive = HYP[None, :] <= self.kb_factor[:, None] + 1e-9
        return beliefs_model(ME, self.alive, 0, told_alive, [t.slot for t in self.tasks],
                             knows, found, linked)

    def anchor_model(self):
        m = queries.anchor_model(N, len(HYP))
        for b in range(self.anchor_refuted):
            m = product_update(m, public_announcement(Not(queries.anchor_atom(b)), N))
        return m


def _task(known_by, slot: int = 0, pos=(30.0, 10.0), need=(2, 0)) -> KnownTask:
    return KnownTask(slot, np.array(pos), np.array(need), 0.0, np.array(known_by, dtype=bool))


def _decide(view: HandView, **params) -> int:
    planner = policies.make("del", f"robot_{ME}", SPEC, **params)
    planner.reset(0)
    mask = np.ones(len(FIXED) + N + SPEC.tasks.max_tasks, dtype=np.int8)
    mask[0] = 0  # I must choose (CONTINUE is not valid)
    return planner.act({"action_mask": mask}, view)


BELIEVED = np.array([[10.0, 10.0], [33.0, 10.0], [80.0, 80.0]])
# Common-belief sites putting the task in my cell, so nobody "found it first".
MY_CELL = np.repeat(np.array([[28.0, 10.0], [60.0, 60.0], [80.0, 80.0]])[None], len(HYP), 0)


def test_must_tell_flips_gossip():
    untold = HandView([_task([True, False, False])], BELIEVED, sites=MY_CELL)
    told = HandView([_task([True, True, False])], BELIEVED, sites=MY_CELL)
    assert queries.must_tell(untold.del_model(), ME, 1, 0)
    assert not queries.must_tell(told.del_model(), ME, 1, 0)
    assert _decide(untold) == GOSSIP + 1  # robot 1 shares the task with me and must hear of it
    assert _decide(told) == TASK + 0  # it knows: I just go


def test_l981_exclusion_flips_the_allocation():
    refuted = np.ones((N, len(HYP)), dtype=bool)
    refuted[1] = False  # every hypothesis of robot 1 refuted by my sensing
    tracked = HandView([_task([True, True, False])], BELIEVED, sites=MY_CELL)
    lost = HandView([_task([True, True, False])], BELIEVED, alive=refuted, sites=MY_CELL)
    assert not queries.excluded(tracked.del_model(), ME, 1, len(HYP))
    assert queries.excluded(lost.del_model(), ME, 1, len(HYP))
    assert _decide(tracked) == TASK + 0  # robot 1 (told) does it with me
    assert _decide(lost) == GOSSIP + 2  # robot 1 is out: robot 2 takes its place, untold


def test_l983_assumed_taken_flips_whether_i_go():
    nobody = np.zeros((N, 1), dtype=bool)
    by_one = nobody.copy()
    by_one[1, 0] = True
    near_me = np.array([[12.0, 12.0]])  # some frontier of my own to explore otherwise
    solo = _task([True, True, False], need=(1, 0))  # one UGV: robot 1 can do it alone
    nearer = np.array([[27.0, 10.0], [40.0, 10.0], [80.0, 80.0]])  # I am the nearest
    free = HandView([solo], nearer, sites=MY_CELL, found_by=nobody, frontier_points=near_me)
    taken = HandView([solo], nearer, sites=MY_CELL, found_by=by_one, frontier_points=near_me)
    assert queries.assumed_taken_by(free.del_model(), ME, 0, len(HYP)) is None
    assert queries.assumed_taken_by(taken.del_model(), ME, 0, len(HYP)) == 1
    assert _decide(free) == TASK + 0
    assert _decide(taken) == EXPLORE  # assumed taken by robot 1: I keep covering my cell
    # The geometric input agrees: the task in robot 1's cell, its particle near it.
    geometric = HandView([_task([True, True, False])], BELIEVED)
    assert queries.assumed_taken_by(geometric.del_model(), ME, 0, len(HYP)) == 1


def test_a_task_its_finder_cannot_do_alone_stays_in_my_allocation():
    # Robot 1 found a two-robot task first; it needs a helper, and I am the nearest, so
    # with the default assume_taken="solo" I go; "any" (L983 read literally) leaves it
    # to robot 1, which then waits there for a helper nobody sends.
    by_one = np.zeros((N, 1), dtype=bool)
    by_one[1, 0] = True
    view = HandView([_task([True, True, False])], BELIEVED, sites=MY_CELL, found_by=by_one,
                    frontier_points=np.array([[12.0, 12.0]]))
    assert queries.assumed_taken_by(view.del_model(), ME, 0, len(HYP)) == 1
    assert _decide(view) == TASK + 0
    assert _decide(view, assume_taken="any") == EXPLORE


def test_assume_taken_names_the_bad_value():
    with pytest.raises(ValueError, match="assume_taken='all'.*solo"):
        policies.make("del", "robot_0", SPEC, assume_taken="all")


def test_anchor_switch_flips_my_voronoi_cell():
    sites = np.stack([BELIEVED, np.array([[10.0, 10.0], [15.0, 45.0], [80.0, 80.0]])]
                     + [BELIEVED] * (len(HYP) - 2))
    frontier = np.array([[15.0, 40.0]])  # mine under anchor 0, robot 1's under anchor 1
    nominal = HandView([], BELIEVED, sites=sites, frontier_points=frontier)
    switched = HandView([], BELIEVED, sites=sites, frontier_points=frontier, anchor_refuted=1)
    assert queries.common_anchor(nominal.anchor_model(), len(HYP)) == 0
    assert queries.common_anchor(switched.anchor_model(), len(HYP)) == 1
    assert _decide(nominal) == EXPLORE  # my cell has frontier
    assert _decide(switched) == MEET  # it is robot 1's now: I head for the meeting place


def test_a_teammate_whose_known_plan_leads_to_a_task_keeps_it():
    # The task needs two robots; robots 0 (me) and 1 are nearest. Robot 2, far away and
    # out of touch, was last known heading for it (its announced plan ends there): that
    # is shared knowledge, so robot 2 keeps it, and robot 1 joins it instead of me.
    near_me = np.array([[12.0, 12.0]])
    free = HandView([_task([True, True, True])], BELIEVED, sites=MY_CELL,
                    frontier_points=near_me)
    heading = HandView([_task([True, True, True])], BELIEVED, sites=MY_CELL,
                       frontier_points=near_me)
    heading.kb_plans = (None, None, np.array([[80.0, 80.0], [30.0, 10.0]]))
    assert _decide(free) == TASK + 0
    assert _decide(heading) == EXPLORE


def test_a_covered_robot_leaves_a_task_to_the_teammate_heading_for_it_alone():
    # My map has no frontier left and one task is still open to my knowledge. Robot 2,
    # out of touch, was last known heading for it and can do it alone: I go home rather
    # than drive over to see. If every belief of robot 2 is refuted (L981), or the task
    # needs a second robot, I go and see.
    plan = (None, None, np.array([[80.0, 80.0], [30.0, 10.0]]))
    refuted = np.ones((N, len(HYP)), dtype=bool)
    refuted[2] = False

    def view(need=(1, 0), alive=None):
        v = HandView([_task([True, True, True], need=need)], BELIEVED, sites=MY_CELL,
                     **({} if alive is None else {"alive": alive}))
        v.kb_plans = plan
        return v

    assert _decide(view()) == HOME
    assert queries.excluded(view(alive=refuted).del_model(), ME, 2, len(HYP))
    assert _decide(view(alive=refuted)) == TASK + 0
    assert _decide(view(need=(2, 0))) == TASK + 0


def test_a_robot_heads_home_when_the_time_left_is_what_its_drive_home_needs():
    # A task for me to do, 50 m from my depot (the drive bound: twice the straight line at
    # my speed, plus ten steps): 45 s more than that left, I go to the task; 5 s less, home.
    depots = np.repeat(np.array([[10.0, 60.0]]), N, axis=0)
    v = SPEC.robots.ugv_speed
    need = 2.0 * 50.0 / v + 10 * SPEC.world.dt
    early = HandView([_task([True, True, False])], BELIEVED, sites=MY_CELL, depots=depots,
                     time=SPEC.world.max_time - need - 45.0)
    late = HandView([_task([True, True, False])], BELIEVED, sites=MY_CELL, depots=depots,
                    time=SPEC.world.max_time - need + 5.0)
    assert _decide(early) == TASK + 0
    assert _decide(late) == HOME


def test_a_robot_goes_home_when_it_believes_the_coverage_target_reached():
    # Every task of the mission known and done, frontier left in my cell; my map alone
    # proves little (half of it unknown). Whether I go home is whether I believe the
    # coverage reached, which is what my view's believed_coverage says.
    done = [KnownTask(k, np.array([30.0, 10.0 + k]), np.array([1, 0]), 1.0,
                      np.ones(N, dtype=bool)) for k in range(SPEC.task_count())]
    known = np.zeros((20, 20), np.int8)
    known[10:] = -1
    target = SPEC.world.coverage_target
    near_me = np.array([[12.0, 12.0]])
    believe = HandView(done, BELIEVED, sites=MY_CELL, frontier_points=near_me,
                       known_map=known, believed_coverage=target)
    doubt = HandView(done, BELIEVED, sites=MY_CELL, frontier_points=near_me,
                     known_map=known, believed_coverage=target - 0.01)
    assert _decide(believe) == HOME
    assert _decide(doubt) == EXPLORE
    proof_only = policies.make("del", f"robot_{ME}", SPEC, believed_margin=None)
    proof_only.reset(0)
    mask = np.ones(len(FIXED) + N + SPEC.tasks.max_tasks, dtype=np.int8)
    mask[0] = 0
    assert proof_only.act({"action_mask": mask}, believe) == EXPLORE


def test_a_robot_leaves_a_task_nobody_comes_to_until_its_next_contact():
    # A task needing two robots, at my feet; my teammates are out of touch. I wait there
    # for task_patience seconds, then get on with exploring; a contact lifts that.
    here = BELIEVED[ME] + np.array([0.5, 0.0])
    near_me = np.array([[12.0, 12.0]])
    planner = policies.make("del", f"robot_{ME}", SPEC, task_patience=120.0)
    planner.reset(0)
    mask = np.ones(len(FIXED) + N + SPEC.tasks.max_tasks, dtype=np.int8)
    mask[0] = 0

    def view(time: float, linked: bool = False) -> HandView:
        v = HandView([_task([True, True, True], pos=tuple(here))], BELIEVED, sites=MY_CELL,
                     frontier_points=near_me, time=time)
        v.linked[1] = linked
        return v

    assert planner.act({"action_mask": mask}, view(100.0)) == TASK + 0
    assert planner.act({"action_mask": mask}, view(200.0)) == TASK + 0  # 100 s: still waiting
    assert planner.act({"action_mask": mask}, view(221.0)) == EXPLORE  # 121 s: stalled
    assert planner.act({"action_mask": mask}, view(260.0)) == EXPLORE
    # A contact: we decide together again, and the task is mine again.
    assert planner.act({"action_mask": mask}, view(270.0, linked=True)) == TASK + 0
    never = policies.make("del", f"robot_{ME}", SPEC, task_patience=None)
    never.reset(0)
    for t in (100.0, 400.0):
        assert never.act({"action_mask": mask}, view(t)) == TASK + 0
    with pytest.raises(ValueError, match="task_patience=0"):
        policies.make("del", f"robot_{ME}", SPEC, task_patience=0)
