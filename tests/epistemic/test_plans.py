"""PlanBook's batched lookups give, bit for bit, what one np.interp / project call per
plan gives (the per-step path moves every particle in one pass)."""

import numpy as np

from epizoo.epistemic.plans import NO_PLAN, PlanBook, displacement_across, project_across


def _random_book(rng: np.random.Generator) -> tuple[PlanBook, list[int]]:
    book, pids = PlanBook(), []
    for _ in range(int(rng.integers(1, 30))):
        n = int(rng.integers(1, 40 if rng.random() < 0.1 else 12))
        pts = rng.uniform(0, 50, (n, 2))
        if n > 2 and rng.random() < 0.3:
            pts[1] = pts[0]  # a zero-length segment
        if rng.random() < 0.2:
            pts = np.round(pts)
        if rng.random() < 0.1:  # points on the map's edges, some given as -0.0
            pts[rng.random(pts.shape) < 0.3] = rng.choice([0.0, -0.0])
        pids.append(book.add(pts))
        if rng.random() < 0.2:  # pruned plans free their table rows for reuse
            keep = set(rng.choice(pids, len(pids) // 2).tolist())
            book.prune(keep)
            pids = [p for p in pids if p in keep]
    return book, pids


def _project_reference(book: PlanBook, pid: int, xy: np.ndarray) -> float:
    """Plan pid's arc closest to xy, in numpy: every segment's closest point, the first
    nearest (np.argmin), its arc."""
    pts, cum = book.points(pid), book._cum[pid]
    if len(pts) == 1:
        return 0.0
    a, d = pts[:-1], pts[1:] - pts[:-1]
    L2 = np.maximum((d ** 2).sum(1), 1e-12)
    t = np.clip(((xy - a) * d).sum(1) / L2, 0.0, 1.0)
    dist = np.hypot(*(a + d * t[:, None] - xy).T)
    k = int(np.argmin(dist))
    return float(cum[k] + t[k] * np.sqrt(L2[k]))


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal bit for bit (np.array_equal takes -0.0 for 0.0)."""
    return a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


def _interp_reference(book: PlanBook, plan, arc0, ds) -> np.ndarray:
    """book.displacement's answer, one np.interp per entry."""
    want = np.zeros((*ds.shape, 2))
    for idx in np.ndindex(plan.shape):
        p = plan[idx]
        if p == NO_PLAN or len(book.points(p)) == 1:
            continue
        arcs = np.concatenate([[arc0[idx]], arc0[idx] + ds[idx]])
        pts, cum = book.points(p), book._cum[p]
        at = np.stack([np.interp(arcs, cum, pts[:, 0]), np.interp(arcs, cum, pts[:, 1])], 1)
        want[idx] = at[1:] - at[:1]
    return want


def test_displacement_after_the_book_changed_reads_the_new_plans():
    """The book keeps its search keys between lookups; adding plans (which may reuse a
    pruned plan's row or widen the tables) must not leave a lookup on the old keys."""
    rng = np.random.default_rng(7)
    book, pids = PlanBook(), []
    for step in range(300):
        n = int(rng.integers(2, 30 if rng.random() < 0.1 else 8))
        pids.append(book.add(rng.uniform(0, 50, (n, 2))))
        if step % 4 == 3:
            keep = set(rng.choice(pids, max(1, len(pids) // 2)).tolist())
            book.prune(keep)
            pids = [p for p in pids if p in keep]
        plan = rng.choice(pids, (3, 3))
        arc0 = rng.uniform(0, 40, (3, 3))
        ds = rng.uniform(0, 20, (3, 3, 2))
        assert _same_bits(book.displacement(plan, arc0, ds),
                          _interp_reference(book, plan, arc0, ds)), step


def test_displacement_equals_one_interp_per_entry():
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(400):
        book, pids = _random_book(rng)
        if not pids:
            continue
        shape, h = (5, 5), 3
        plan = rng.choice(pids + [NO_PLAN], shape)
        arc0 = rng.uniform(0, 60, shape)
        arc0[rng.random(shape) < 0.1] = -rng.uniform(0, 5)  # below a plan's start
        ds = rng.uniform(0, 20, (*shape, h))
        ds[rng.random(ds.shape) < 0.2] = 0.0
        for idx in list(np.ndindex(shape))[:5]:  # starts and ends exactly on knots
            if plan[idx] != NO_PLAN:
                cum = book._cum[plan[idx]]
                arc0[idx] = cum[rng.integers(len(cum))]
                ds[idx][0] = cum[-1] - arc0[idx]
        assert _same_bits(book.displacement(plan, arc0, ds),
                          _interp_reference(book, plan, arc0, ds))
        checked += 1
    assert checked > 300


def test_project_many_equals_project_one_by_one():
    rng = np.random.default_rng(3)
    for _ in range(1000):
        book, pids = _random_book(rng)
        if not pids:
            continue
        chosen = [int(rng.choice(pids)) for _ in range(int(rng.integers(1, 6)))]
        xy = rng.uniform(-2, 52, (len(chosen), 2))
        if rng.random() < 0.3:
            xy = np.round(xy)  # ties between segments
        elif rng.random() < 0.4:  # beside a plan's corner: two segments' ends nearly tie
            corners = [book.points(p)[rng.integers(len(book.points(p)))] for p in chosen]
            xy = np.array(corners) + rng.normal(0, 1e-3, (len(chosen), 2))
        for _ in range(2):  # the second call reuses the stacked segments
            want = [_project_reference(book, p, q) for p, q in zip(chosen, xy, strict=True)]
            assert book.project_many(chosen, xy) == want
            assert [book.project(p, q) for p, q in zip(chosen, xy, strict=True)] == want


def test_project_across_books_equals_each_book_alone():
    rng = np.random.default_rng(4)
    for _ in range(300):
        books, pids, xy = [], [], []
        for _ in range(int(rng.integers(1, 6))):
            book, ids = _random_book(rng)
            # more points than _FEW_POINTS in some book: the array form, over every book
            many = rng.random() < 0.3
            count = int(rng.integers(17, 30) if many else rng.integers(0, 4))
            chosen = [int(rng.choice(ids)) for _ in range(count)] if ids else []
            books.append(book)
            pids.append(chosen)
            xy.append(rng.uniform(-2, 52, (len(chosen), 2)))
        expected = [[_project_reference(b, p, q) for p, q in zip(ps, qs, strict=True)]
                    for b, ps, qs in zip(books, pids, xy, strict=True)]
        assert project_across(books, pids, xy) == expected


def test_displacement_across_books_equals_each_book_alone():
    rng = np.random.default_rng(6)
    for _ in range(200):
        books, plans = [], []
        shape, h = (4, 3), 3
        for _ in range(int(rng.integers(1, 6))):
            book, pids = _random_book(rng)
            books.append(book)
            plans.append(rng.choice(pids + [NO_PLAN], shape) if pids and rng.random() < 0.9
                         else np.full(shape, NO_PLAN))  # a book none of whose plans is read
        plan = np.stack(plans)
        arc0 = rng.uniform(0, 60, plan.shape)
        ds = rng.uniform(0, 20, (*plan.shape, h))
        ds[rng.random(ds.shape) < 0.2] = 0.0
        want = np.stack([b.displacement(p, a, d)
                         for b, p, a, d in zip(books, plan, arc0, ds, strict=True)])
        assert np.array_equal(displacement_across(books, plan, arc0, ds), want)
