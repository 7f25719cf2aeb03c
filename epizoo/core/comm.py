"""Disc communication with multi-hop connected components (2.1) and merging.

Inside a component robots share everything they know: maps, known tasks and
the latest state of every robot, the most recent timestamp winning
((4.8)–(4.12) collapse to this for a connected group).
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from epizoo.core.fastnp import any_along, index_range, max_along
from epizoo.core.planning import _Recent


def adjacency(positions: np.ndarray, radius: float) -> np.ndarray:
    """(N, N) bool: i and j are linked when ``‖x_i − x_j‖ ≤ r_c`` (i ≠ j).

    ``r_c = 0`` means no communication at all, even for two robots pinned in
    the same map corner.
    """
    d2 = ((positions[:, None, :] - positions[None, :, :]) ** 2).sum(-1)
    return links_from_d2(d2, radius, ~np.eye(len(positions), dtype=bool))


def links_from_d2(d2: np.ndarray, radius: float, off_diagonal: np.ndarray) -> np.ndarray:
    """:func:`adjacency` from the (N, N) squared distances ``d2`` (computed once a step)
    and ``off_diagonal`` = ``~np.eye(N, dtype=bool)``."""
    if radius <= 0:
        return np.zeros(d2.shape, dtype=bool)
    return (d2 <= radius * radius) & off_diagonal


def components(adj: np.ndarray) -> np.ndarray:
    """(N,) component label of each robot: the lowest index of its component.

    Small teams take a breadth-first search over Python lists (a few microseconds
    at N <= 64, where building any array graph costs more than the search);
    larger teams use scipy's csgraph.
    """
    n = len(adj)
    if not adj.any():
        return np.arange(n)
    if n > 64:
        _, labels = connected_components(csr_matrix(adj), directed=False)
        first = np.full(labels.max() + 1, n)
        np.minimum.at(first, labels, np.arange(n))
        return first[labels]
    rows = adj.tolist()
    out = [-1] * n
    for root in range(n):  # ascending: each component is labelled by its lowest member
        if out[root] >= 0:
            continue
        out[root], todo = root, [root]
        while todo:
            row = rows[todo.pop()]
            for j in range(n):
                if row[j] and out[j] < 0:
                    out[j] = root
                    todo.append(j)
    return np.array(out)


def components_many(adj: np.ndarray) -> np.ndarray:
    """:func:`components` of a stack of ``(..., N, N)`` adjacency matrices at once: the
    reachability closure by repeated boolean squaring (``ceil(log2(N - 1))`` products
    cover every path), each robot labelled by the lowest index it reaches."""
    n = adj.shape[-1]
    reach = adj | np.eye(n, dtype=bool)
    hops = 1
    while hops < n - 1:
        reach = np.matmul(reach, reach)
        hops *= 2
    return reach.argmax(axis=-1)


def groups(labels: np.ndarray) -> list[np.ndarray]:
    """Members of every component with two or more robots, lowest label first."""
    members: dict[int, list[int]] = {}
    for i, lab in enumerate(labels.tolist()):
        members.setdefault(lab, []).append(i)
    return [np.array(members[lab]) for lab in sorted(members) if len(members[lab]) > 1]


def merge_latest(times: np.ndarray, values: list[np.ndarray], members: np.ndarray) -> None:
    """For each subject j, give every member the entry of the member with the
    newest ``times[:, j]``. A subject in the component is its own best source (its
    own row is current, while a teammate that merely sensed it has the position
    but not its plan); other ties go to the lowest-index member (deterministic).

    ``times``: (N, N) float, row = holder, column = subject; each array in
    ``values`` is (N, N, ...) indexed the same way. Updated in place.
    """
    sub = times[members]  # (M, N)
    best = members[sub.argmax(axis=0)]  # (N,) holder with newest info on j
    best[members] = members
    cols = index_range(times.shape[1])
    for arr in (times, *values):
        arr[members] = arr[best, cols][None]


# Link patterns repeat from step to step (a team of N has at most 2^(N(N-1)/2) of them, a
# few dozen in practice): a lookup costs a tenth of the search and the groups' arrays.
_PARTITIONS = _Recent(256)  # (labels, groups) by links' dtype, size and bytes (read-only)
_PAIRS = _Recent(256)  # (same, apart) by labels' dtype, size and bytes (read-only)
_GROUPS = _Recent(256)  # groups by labels' dtype, size and bytes (read-only)


def partition(links: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """``(components(links), groups(labels))`` of an (N, N) bool adjacency, cached: the
    arrays are read-only and shared between callers."""
    return _PARTITIONS.get(_key(links), lambda: _read_only(_partition(links)))


def _partition(links: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    labels = components(links)
    return labels, groups(labels)


def component_pairs(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(same, apart)``: the (N, N) bool pairs of robots in one component (i == j
    included) and in different ones, from one world's (N,) ``labels``; cached like
    :func:`partition` (read-only, shared)."""
    def make() -> tuple[np.ndarray, np.ndarray]:
        same = labels[:, None] == labels[None, :]
        return _read_only((same, ~same))

    return _PAIRS.get(_key(labels), make)


def _key(a: np.ndarray) -> tuple[str, int, bytes]:
    """A cache key of ``a``'s values (bytes alone are ambiguous: int32 labels of four
    robots share their bytes with int64 labels of two)."""
    return a.dtype.str, len(a), a.tobytes()


def _read_only(value: tuple):
    """``value`` (arrays, or lists of arrays) with every array made read-only."""
    for part in value:
        for a in (part if isinstance(part, list) else [part]):
            a.flags.writeable = False
    return value


def merge_world(w, links: np.ndarray) -> None:
    """Label world ``w``'s components from its ``links`` and merge inside each, component
    by component (a few array calls per group)."""
    n = len(links)
    labels, w.groups = partition(links)
    w.labels[...] = labels
    for group in w.groups:
        # The whole team as one component (often, near home): slices, not gathers.
        sel = slice(None) if len(group) == n else group
        w.known[sel] = max_along(w.known[sel], 0)
        w.task_known[sel] = any_along(w.task_known[sel], 0)
        w.task_progress_seen[sel] = max_along(w.task_progress_seen[sel], 0)
        merge_latest(w.kb_time, [w.kb_pos, w.kb_factor, *w.kb_extra], group)
        w.sync_time[group] = max_along(w.sync_time[group], None)


def merge_stacked(batch, rows, members: list, adj: np.ndarray) -> None:
    """:func:`merge_world` of the worlds ``members`` (rows ``rows`` of the
    :class:`~epizoo.core.batch.WorldBatch` ``batch``, links ``adj`` ``(E', N, N)``) at
    once: the same values.

    Each robot takes, for every subject, the entry of the member of its component
    with the newest time (the subject itself when it is a member; ties to the lowest
    index), which is :func:`merge_latest`'s rule with the components as masks;
    a robot alone keeps its own rows. The known maps merge in one gather per group
    size, across worlds (a world whose whole team is one component is a group of N;
    gathering every robot's whole map, grouped or not, would cost more)."""
    labels = components_many(adj)
    batch.labels[rows] = labels
    same = labels[..., :, None] == labels[..., None, :]  # (E', N, N): one component
    e = np.arange(len(members))[:, None, None]
    subject = np.arange(adj.shape[-1])[None, None, :]
    # kb_time is never negative, so -inf (a non-member) never wins an argmax.
    times = np.where(same[..., :, :, None], batch.kb_time[rows][..., None, :, :], -np.inf)
    best = np.where(same, subject, times.argmax(axis=-2))  # (E', holder, subject)
    for name in ("kb_time", "kb_pos", "kb_factor"):
        arr = getattr(batch, name)
        arr[rows] = arr[rows][e, best, subject]
    # The worlds' kb_extra arrays become rows of one stack each, kept from step to step
    # (batch.extra_rows), so the next merge gathers in place instead of stacking again.
    lists = [w.kb_extra for w in members]
    for k in range(len(lists[0])):
        base = stacked_extra(members, k)
        base[...] = base[e, best, subject]
        batch.extra_rows.adopt(extra_key(k), base, lists, k)
    known = batch.task_known[rows]
    batch.task_known[rows] = (same[..., None] & known[..., None, :, :]).any(axis=-2)
    seen = batch.task_progress_seen[rows]
    batch.task_progress_seen[rows] = np.where(same[..., None], seen[..., None, :, :],
                                              -np.inf).max(axis=-2)
    sync = batch.sync_time[rows]
    batch.sync_time[rows] = np.where(same, sync[..., None, :], -np.inf).max(axis=-1)
    # One component holds the whole team of two or more (often, near home): one group.
    whole = ~labels.any(axis=-1) & (labels.shape[-1] > 1)
    # Every group of s robots, over all these worlds, merges its known maps in one gather
    # (groups are disjoint, so the order of the merges does not matter).
    team = [index_range(labels.shape[-1])]
    world_of = range(len(members)) if isinstance(rows, slice) else rows.tolist()
    by_size: dict[int, tuple[list, list]] = {}
    for w, row, linked, one in zip(members, world_of, adj.any(axis=(-2, -1)).tolist(),
                                   whole.tolist(), strict=True):
        # No link: no group; the whole team: one group (groups()'s answers, without the
        # search).
        w.groups = team if one else groups_of(w.labels) if linked else []
        for group in w.groups:
            at_row, at_robot = by_size.setdefault(len(group), ([], []))
            at_row.append(row)
            at_robot.append(group)
    maps = batch.sensor.known
    for at_row, at_robot in by_size.values():
        world, robot = np.array(at_row)[:, None], np.array(at_robot)  # (G, 1), (G, s)
        maps[world, robot] = maps[world, robot].max(axis=1, keepdims=True)


def groups_of(labels: np.ndarray) -> list[np.ndarray]:
    """:func:`groups` of ``labels``, cached like :func:`partition` (read-only, shared)."""
    return _GROUPS.get(_key(labels), lambda: _read_only((groups(labels),))[0])


def stacked_extra(worlds: list, k: int) -> np.ndarray:
    """``worlds``' ``kb_extra[k]`` arrays as one ``(E, ...)`` array: the stack the merges
    keep them in (no copy: writing to it writes the worlds' arrays, as :func:`merge_stacked`
    does on purpose) when they are its rows, else a new stack."""
    return worlds[0]._batch.extra_rows.stack(extra_key(k), [w.kb_extra[k] for w in worlds])


def extra_key(k: int) -> str:
    """The key of ``kb_extra[k]``'s stack in ``WorldBatch.extra_rows``."""
    return f"kb_extra{k}"
