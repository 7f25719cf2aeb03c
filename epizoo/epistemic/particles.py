"""Belief, empathy, second-order and common-belief particles, and refutation.

For robot i and teammate j, the belief particle ``p_ij,b`` (L728) is where j
would be now had it kept following the plan i last learned, at hypothesis
b's speed: ``kb_pos[i, j]`` plus the displacement along ``kb_plan[i, j]``
from ``kb_arc[i, j]`` by ``f_b · v_j · (t − kb_time[i, j])``. Hypotheses
``B = faults.hypotheses`` are speed factors, most likely first (nominal 1).
The empathy particle ``p_ji,b`` is the same rollout of what j last learned
of i (a contact snapshot); second-order ``p_ij,k`` (4.1) rolls out what i
knows j knew of k at their last contact, at nominal speed.

Refutation (``perceive(¬track)``, (5.11)): when i's sensing disc covers
``p_ij,b`` and j is not seen there, i marks b refuted for j until it next
learns something new of j; a hypothesis faster than a fault i was told of is
refuted too. A faulted robot tracks the empathy particle of its own fault
hypothesis (L730, L1453).

The common belief (L720, L905) is the rollout, at nominal speed, of every
robot from the last global sync record; robots that shared that sync
compute it identically without talking. Its capability-weighted Voronoi
(4.2) partitions a robot's frontier among the team.

Two belief models (env ``belief_model``). ``"plan"``: everything above, from
announced plans (a robot keeps following its plan, then stays). ``"rollout"``
(the macro-mode default): for teammates in another comm component, belief,
empathy and second-order particles are read from the convention rollout of
the sync record (:mod:`epizoo.epistemic.rollout`), hypothesis b at ``f_b·v``;
the common belief is its nominal particles and the partition its claims.
A teammate i learned of *after* the sync (they met, or a robot that met it
told i) is read instead from a contact rollout (env arg
``empathy_tracking="meet"``, the default): the sync's rollout re-anchored at
that knowledge (:meth:`ConventionRollout.reanchored`: j restarts where it was
then, moved along its announced plan, with the macro it ran, and the team
convention goes on from there). The empathy particle likewise: when j
learned of i after the sync, it is the contact rollout j holds of i (the same
object, if j learned nothing newer of i since). Connected teammates are known
exactly in both models.

Refutations are shared within a comm component after the merge (they are
knowledge like any other), so connected robots hold the same alive sets of
every outsider.
"""

from __future__ import annotations

import numpy as np

from epizoo.core import planning
from epizoo.core.batch import RowStacks, stacked
from epizoo.core.comm import component_pairs
from epizoo.core.fastnp import any_along, any_true, index_range, total, zeros_of
from epizoo.core.world import World
from epizoo.epistemic.batched_rollouts import rest_all, roll_all, unread
from epizoo.epistemic.knowledge import Knowledge, SyncRecord
from epizoo.epistemic.plans import NO_PLAN, PlanBook


def rollout(plans: PlanBook, pos: np.ndarray, plan: np.ndarray, arc: np.ndarray,
            age: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Positions (S…, H, 2): anchor ``pos`` (S…, 2) moved along ``plan`` by ``speed · age``.

    ``speed`` is (S…, H) metres per second; ``age`` (S…) seconds.
    """
    if not plans.announced_any or _no_plans(plan):  # nothing announced (primitive mode)
        return pos[..., None, :] + zeros_of((*speed.shape, 2))  # what moving by 0 gives
    return _moved(plans, pos, plan, arc, age, speed)


def _moved(plans: PlanBook, pos: np.ndarray, plan: np.ndarray, arc: np.ndarray,
           age: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """:func:`rollout` where some plan is announced."""
    ds = speed * np.maximum(age, 0.0)[..., None]
    return pos[..., None, :] + plans.displacement(plan, arc, ds)


def _no_plans(plan: np.ndarray) -> bool:
    return plan.size == 0 or plan.max() == NO_PLAN


def rollout_pair(plans: PlanBook, first: tuple[np.ndarray, ...],
                 second: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
    """:func:`rollout` of two (pos, plan, arc, age, speed) sets of the same shapes, with one
    plan lookup for both (the same values: every entry is moved on its own)."""
    if not plans.announced_any or (_no_plans(first[1]) and _no_plans(second[1])):
        # no lookup to share (primitive mode)
        return rollout(plans, *first), rollout(plans, *second)
    both = [np.concatenate([a, b]) for a, b in zip(first, second, strict=True)]
    out = _moved(plans, *both)  # (some plan is announced: checked above)
    return out[:len(first[0])], out[len(first[0]):]


def newer_than_sync(world: World, times: np.ndarray) -> np.ndarray:
    """(N, N) bool: ``times[i, j]`` (knowledge held by robot i) is newer than i's sync."""
    return times > world.sync_time[:, None] + 1e-9


class Particles:
    """Every robot's particles for one world, advanced once per step (O(N²·|B|))."""

    def __init__(self, world: World, knowledge: Knowledge, rollout_of=None,
                 contact_of=None) -> None:
        """``rollout_of(world, i)``, if given, returns the convention rollout of robot i's
        own sync record (:mod:`epizoo.epistemic.rollout`): i's particles of disconnected
        teammates are then read from it (``belief_model="rollout"``), else from announced
        plans. Each observer reads its own record, never another robot's: today every
        robot holds the same one (a global sync reaches all at once), but reading robot
        0's for everyone would leak the moment records could differ.

        ``contact_of(world, i, j, known_at, state)``, if given (with ``rollout_of``),
        returns the contact rollout of what i knows of j as of ``known_at``
        (:meth:`EpistemicState.contact_rollout`): i's particles of a disconnected j it
        learned of after its sync, and its empathy particle when j learned of i after
        it, are read from that instead."""
        s = world.scenario
        self.rollout_of = rollout_of
        self.contact_of = contact_of
        self.hyp = np.asarray(s.faults.hypotheses, dtype=float)  # (H,)
        self.kb = knowledge
        n, h = world.n_robots, len(self.hyp)
        self.refuted = np.zeros((n, n, h), dtype=bool)
        self._last_time = world.kb_time.copy()
        self.n_refuted = np.zeros(n, dtype=np.int64)  # refutation events per observer
        # Nominal speeds and hypotheses are public and fixed for the episode: the (holder,
        # subject, hypothesis) speed tables are built once, not broadcast every step.
        v = world.max_speed
        self._belief_speed = np.ascontiguousarray(
            np.broadcast_to(v[None, :, None] * self.hyp[None, None, :], (n, n, h)))
        self._empathy_speed = np.ascontiguousarray(  # the subject is the holder i
            np.broadcast_to(v[:, None, None] * self.hyp[None, None, :], (n, n, h)))
        self._index = np.arange(n)
        self._own_key: bytes | None = None  # own_hypothesis's cache, by fault factors
        self._factor_key: bytes | None = None  # update's cache of refuted-by-fault bits
        self.update(world)

    # -- per step -------------------------------------------------------------------
    def update(self, world: World) -> np.ndarray:
        """Recompute particles; return (N,) bool: robot i refuted a new hypothesis."""
        roll, apart = self._predict(world)
        inconsistent = self._inconsistent_of(world)
        fresh = world.kb_time != self._last_time
        self._last_time = world.kb_time.copy()
        new = _refute(self.refuted, fresh, inconsistent, self.belief, world.positions,
                      world.sensing_radius ** 2, ~world.sees & world.off_diagonal,
                      world.in_sight, lambda: self._share_refutations(world, inconsistent))
        self._finish(world, roll, apart, new)
        return new

    @staticmethod
    def update_all(parts: list[Particles], worlds: list,
                   rows: RowStacks | None = None) -> list[np.ndarray]:
        """:meth:`update` of every ``parts[k]`` on ``worlds[k]`` (E worlds of one scenario),
        the same results, with the refutation test of all of them as one set of array
        operations on their stacked rows (a vector env's E envs; ``rows`` keeps the
        stacks from step to step)."""
        if len(parts) == 1:
            return [parts[0].update(worlds[0])]
        rows = rows if rows is not None else RowStacks()
        times = stacked(worlds, "kb_time").copy()
        # Every env's plan rollouts in one go; the rest of _predict env by env, writing
        # into its rows of the stacked beliefs.
        if any(p.kb.plans.announced_any for p in parts):
            belief = roll_all(parts, worlds, rows)
        else:  # nothing announced anywhere (primitive mode): no plan to move along
            belief = rest_all(parts, worlds, rows)
        preds = [p._predict(w, rolled=True) for p, w in zip(parts, worlds, strict=True)]
        inconsistent = np.stack([p._inconsistent_of(w)
                                 for p, w in zip(parts, worlds, strict=True)])
        fresh = times != rows.stack("last_time", [p._last_time for p in parts])
        refuted = rows.stack("refuted", [p.refuted for p in parts])
        first = worlds[0]
        labels = stacked(worlds, "labels")

        def sight(mask: np.ndarray, points: np.ndarray) -> np.ndarray:
            if not first.scenario.world.line_of_sight:
                return mask  # World.in_sight's rule without walls
            return np.stack([w.in_sight(m, x) for w, m, x in zip(worlds, mask, points,
                                                                  strict=True)])

        new = _refute(refuted, fresh, inconsistent, belief, stacked(worlds, "positions"),
                      first.sensing_radius ** 2, ~stacked(worlds, "sees") & first.off_diagonal,
                      sight, lambda: _share_stacked(refuted, inconsistent, labels))
        # Rows of the stacks: nothing else holds a particle array between steps.
        rows.adopt("refuted", refuted, parts, "refuted")
        # (into last step's stack while the particles hold its rows: nothing to hand out)
        rows.refill("last_time", parts, times.shape, "_last_time")[...] = times
        for p, w, (roll, apart), row in zip(parts, worlds, preds, new, strict=True):
            p._finish(w, roll, apart, row)
        return list(new)

    def _predict(self, world: World, rolled: bool = False
                 ) -> tuple[np.ndarray | None, np.ndarray]:
        """Belief and empathy particles of this step (before refutation); returns the
        observer rollouts (or None) and the (N, N) disconnected pairs. ``rolled``: the
        plan rollouts and own rows are already in place (``batched_rollouts.roll_all``,
        ``rest_all``)."""
        kb = self.kb
        apart = component_pairs(world.labels)[1]  # (N, N) disconnected pairs
        if not rolled:
            age = world.time - world.kb_time
            t, pos, plan, arc, _ = kb.empathy_source()
            self.empathy_age = world.time - t
            kb_plan = kb.kb_plan
            if self.rollout_of is not None:
                kb_plan, plan = unread(kb_plan, apart), unread(plan, apart)
            self.belief, self.empathy = rollout_pair(
                kb.plans, (world.kb_pos, kb_plan, kb.kb_arc, age, self._belief_speed),
                (pos, plan, arc, self.empathy_age, self._empathy_speed))
            eye = self._index
            self.belief[eye, eye] = world.positions[:, None, :]  # a robot knows where it is
        roll = None
        if self.rollout_of is not None and apart.any():
            roll = self._observer_rollouts(world, apart)  # (N, N, H, 2)
            hi, hj = np.nonzero(apart)
            self.belief[hi, hj] = roll[hi, hj]
            if self.contact_of is not None:
                self._contact_beliefs(world, apart)  # (off the diagonal, as roll's rows)
        return roll, apart

    def _inconsistent_of(self, world: World) -> np.ndarray:
        """(N, N, H): hypotheses faster than the fault robot i was told j has."""
        key = world.kb_factor.tobytes()  # told faults change rarely: recomputed then only
        if key != self._factor_key:
            self._factor_key = key
            self._inconsistent = self.hyp[None, None, :] > world.kb_factor[..., None] + 1e-9
        return self._inconsistent

    def _finish(self, world: World, roll: np.ndarray | None, apart: np.ndarray,
                new: np.ndarray) -> None:
        """After the refutation test: counts, empathy and second-order particles."""
        self.n_refuted += new
        self._empathy(world, roll, apart)
        if self.kb.second_order:
            self._second_order(world, roll, apart)

    def _observer_rollouts(self, world: World, apart: np.ndarray) -> np.ndarray:
        """(N, N, H, 2): row i is the rollout of i's own sync record at every hypothesis
        (rows of robots with no disconnected teammate are left zero: never read).

        One rollout per distinct record, shared by the robots holding it."""
        n = world.n_robots
        out = np.zeros((n, n, len(self.hyp), 2))
        by_record: dict[float, np.ndarray] = {}
        for i in np.flatnonzero(apart.any(axis=1)):
            t = float(world.sync_time[i])
            if t not in by_record:
                by_record[t] = self.rollout_of(world, int(i)).hypotheses(world.time, self.hyp)
            out[i] = by_record[t]
        return out

    def _contact_beliefs(self, world: World, apart: np.ndarray) -> None:
        """Beliefs of teammates learned of after the sync: their contact rollouts."""
        kb = self.kb
        source = (world.kb_time, world.kb_pos, kb.kb_plan, kb.kb_arc, world.kb_factor,
                  kb.kb_macro)
        self._read_contacts(world, apart, source, self.belief, subject_is_holder=False)

    def _contact_empathy(self, world: World, apart: np.ndarray) -> None:
        """Empathy from what j learned of me after the sync: the contact rollout j holds of
        me (the same object, when j learned nothing newer of me since)."""
        source = self.kb.empathy_source(macro=True)
        self._read_contacts(world, apart, source, self.empathy, subject_is_holder=True)

    def _read_contacts(self, world: World, apart: np.ndarray, source: tuple, out: np.ndarray,
                       subject_is_holder: bool) -> None:
        """``out[i, j]`` = the contact rollout's particle of its subject (j, or i itself) for
        every disconnected pair whose ``source`` entry (time, pos, plan, arc, factor, macro;
        indexed [i, j]) is newer than i's sync; read once per rollout."""
        t = source[0]
        read: dict[int, np.ndarray] = {}
        for i, j in zip(*np.nonzero(apart & newer_than_sync(world, t)), strict=True):
            subject = int(i) if subject_is_holder else int(j)
            roll = self.contact_of(world, i, subject, t[i, j],
                                   tuple(col[i, j] for col in source[1:]))
            if id(roll) not in read:
                read[id(roll)] = roll.particle(subject, world.time, self.hyp)
            out[i, j] = read[id(roll)]

    def _share_refutations(self, world: World, inconsistent: np.ndarray) -> None:
        """perceive(¬track) is knowledge like any other: it travels through the merge.

        After the merge every member of a comm component holds the same record of
        every outsider (the latest wins), so a refutation any member made of it holds
        for all; of a member, only what the fault they were told of rules out stays.
        """
        for m in world.groups:  # ascending members: m[0] is the lowest
            union = any_along(self.refuted[m], 0)  # (N, H)
            union[m] = inconsistent[m[0], m]
            self.refuted[m] = union[None]

    def _empathy(self, world: World, roll: np.ndarray | None, apart: np.ndarray) -> None:
        """Empathy particles (rolled out with the beliefs in :meth:`update`), read from the
        convention rollout for disconnected teammates."""
        if roll is not None:
            # What j believes of me, from my own record: j held at least the sync I know of
            # (it took part), and a later one it may hold is something I cannot know.
            hi, hj = np.nonzero(apart)
            self.empathy[hi, hj] = roll[hi, hi]
            if self.contact_of is not None:
                self._contact_empathy(world, apart)

    def _second_order(self, world: World, roll: np.ndarray | None, apart: np.ndarray) -> None:
        kb, n = self.kb, world.n_robots
        speed = np.broadcast_to(world.max_speed[None, None, :, None], (n, n, n, 1))
        self.second = rollout(kb.plans, kb.snap_pos, kb.snap_plan, kb.snap_arc,
                              world.time - kb.snap_time, speed)[..., 0, :]
        if roll is not None:  # what a disconnected j believes of k: my record's nominal rollout
            hi, hj = np.nonzero(apart)
            self.second[hi, hj] = roll[hi, :, 0]
            self.second[hi, hj, hj] = self.belief[hi, hj, 0]
        self.second_age = world.time - kb.snap_time

    # -- derived -----------------------------------------------------------------------
    def own_hypothesis(self, world: World) -> np.ndarray:
        """(N,) index of the hypothesis each robot knows it is in (its own fault)."""
        key = world.factor.tobytes()  # faults are rare: recomputed only when one happens
        if key != self._own_key:
            self._own_key, self._own = key, own_hypotheses(self.hyp, world.factor)
        return self._own.copy()

    def alive(self) -> np.ndarray:
        return ~self.refuted

    def tracked_empathy(self, world: World) -> np.ndarray:
        """(N, N, 2): for robot i, where j believes i is under i's own fault hypothesis."""
        return at_own_hypothesis(self.empathy, self.own_hypothesis(world))


def own_hypotheses(hyp: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """``(..., N)`` index of the hypothesis in ``hyp`` (H,) nearest each robot's own speed
    factor ``factor`` (..., N): the one it knows it is in."""
    return np.argmin(np.abs(hyp - factor[..., None]), axis=-1)


def at_own_hypothesis(empathy: np.ndarray, own: np.ndarray) -> np.ndarray:
    """``(..., N, N, 2)``: ``empathy[..., i, j, own[..., i]]``, holder i's particle at its
    own hypothesis (``empathy`` ``(..., N, N, H, 2)``, ``own`` ``(..., N)``)."""
    if not any_true(own):  # nobody faulted: the nominal hypothesis for every robot
        return empathy[..., 0, :].copy()
    return np.take_along_axis(empathy, own[..., :, None, None, None], axis=-2)[..., 0, :]


def _refute(refuted: np.ndarray, fresh: np.ndarray, inconsistent: np.ndarray,
            belief: np.ndarray, positions: np.ndarray, r2: float, unseen: np.ndarray,
            sight, share) -> np.ndarray:
    """perceive(¬track) on ``refuted`` ([E,] N, N, H) in place; returns ([E,] N) bool: the
    robots that refuted a new hypothesis. Arrays index from the end, so one code serves a
    world and a stack of worlds: ``fresh`` ([E,] N, N) knowledge newer than last step's,
    ``belief`` ([E,] N, N, H, 2), ``positions`` ([E,] N, 2), ``unseen`` ([E,] N, N) the
    teammates each robot does not see, ``sight(mask, points)`` the line-of-sight filter,
    ``share()`` the merge of refutations inside each comm component."""
    np.copyto(refuted, inconsistent, where=fresh[..., None])
    before = total(refuted, (-2, -1))
    d2 = total((belief - positions[..., :, None, None, :]) ** 2, -1)
    covered = sight(d2 <= r2, belief)  # walls hide
    refuted |= covered & (unseen & ~fresh)[..., None]
    refuted |= inconsistent
    share()
    eye = index_range(refuted.shape[-3])
    refuted[..., eye, eye, :] = False
    return total(refuted, (-2, -1)) > before


def _share_stacked(refuted: np.ndarray, inconsistent: np.ndarray, labels: np.ndarray) -> None:
    """:meth:`Particles._share_refutations` of E worlds at once (``(E, N, N, H)``, labels
    ``(E, N)``): each robot takes the union of its component's rows (a boolean product
    with the component masks); of a member, what the fault the component's lowest robot
    was told of rules out. A robot alone keeps its rows (its diagonal is cleared after)."""
    e, n, _, h = refuted.shape
    same = labels[:, :, None] == labels[:, None, :]
    union = np.matmul(same, refuted.reshape(e, n, n * h)).reshape(e, n, n, h)
    lowest = inconsistent[np.arange(e)[:, None], labels]  # [e, i] = row labels[e, i]
    refuted[...] = np.where(same[..., None], lowest, union)


class CommonBelief:
    """The team's shadow rollout from one global sync; shared by every robot holding it.

    With a convention ``rollout`` (``belief_model="rollout"``) the particles are its
    nominal particles; otherwise the announced plans rolled out at nominal speed.
    """

    def __init__(self, record: SyncRecord, plans: PlanBook, world: World,
                 rollout=None) -> None:
        self.record = record
        self.plans = plans
        self.rollout = rollout
        self.speed = world.max_speed.copy()  # public: from the scenario
        v = world.max_speed
        self.weights = v.min() / v  # (4.2) ψ_j: faster robots claim larger cells

    def positions(self, t: float) -> np.ndarray:
        """(N, 2) common-belief particles ``c_j(t)``, nominal speed."""
        if self.rollout is not None:
            return self.rollout.positions(t)
        r = self.record
        age = np.full(len(r.pos), t - r.time)
        return rollout(self.plans, r.pos, r.plan, r.arc, age, self.speed[:, None])[:, 0]

    def partition(self, frontier: np.ndarray, t: float) -> np.ndarray:
        """(F,) robot index owning each frontier point (weighted Voronoi (4.2))."""
        if len(frontier) == 0:
            return np.zeros(0, dtype=np.int64)
        if self.rollout is not None:
            return self.rollout.partition(frontier, t)
        return planning.weighted_voronoi(frontier, self.positions(t), self.weights)
