"""Path post-processing that keeps every constraint: shortcutting and the taut-string polish.

Both take a valid polyline and return a valid polyline of no greater cost (edge cost of
:class:`~radarfly.planning.validity.EdgeCost`); the start and goal never move.

* :func:`shortcut` drops vertices: an exact shortest path over the "shortcut graph" whose edges are the
  valid straight jumps ``i -> i + 2^m`` along the path (a DAG, solved by dynamic programming), then passes
  that remove single vertices while the bridging edge is valid and no costlier.
* :func:`taut_string` pulls the string tight in its homotopy class: the segments are subdivided (down to
  ``min_segment``) so the string can wrap curved boundaries (coverage spheres, shadow edges, hillsides),
  then every interior vertex is moved towards the chord of its neighbours, red-black (odd vertices, then
  even, so neighbours are fixed), by the largest step of ``1, 1/2, ..., 1/64`` whose two edges stay valid
  (and, with an exposure weight, lower the local cost). Vertices that become redundant are removed. The
  result approximates the locally shortest valid path: its vertices touch the constraint boundaries and the
  chords between them stay outside by at most the sagitta of the subdivision.

:func:`polish` chains the two; it is what the RRT* applies to its solutions and what turns the grid
backend's voxel path into the reference length REF.
"""

from __future__ import annotations

import time

import numpy as np

from radarfly.planning.edge_screen import edges_valid
from radarfly.planning.validity import EdgeCost, ValidityChecker

#: Relaxation step fractions tried for each vertex, largest first.
_STEPS = np.array([1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125, 0.015625])
#: Seconds the taut string may spend after its deadline removing the vertices its subdivision left (its
#: checks are cut into pieces, :func:`~radarfly.planning.edge_screen.piece_samples`: one piece more at most).
CLEANUP_S = 0.02


def _deadline_passed(deadline: float | None) -> bool:
    return deadline is not None and time.perf_counter() >= deadline


# shortcut and taut share the numpy-doc parameters of a polyline pass (path, checker, cost, deadline)
def shortcut(
    path: np.ndarray, checker: ValidityChecker, cost: EdgeCost, deadline: float | None = None
) -> np.ndarray:
    """Drop vertices of a valid polyline where a straight jump is valid and no costlier.

    Parameters
    ----------
    path
        (K, 3) valid polyline, m.
    checker, cost
        Constraints and edge cost.
    deadline
        ``time.perf_counter()`` value after which it returns what it has.

    Returns
    -------
    numpy.ndarray
        (K', 3) valid polyline, K' <= K, cost not greater.
    """
    p = np.asarray(path, dtype=float)
    p = _jump_dp(p, checker, cost, deadline)
    return remove_vertices(p, checker, cost, deadline)


def _jump_dp(
    p: np.ndarray, checker: ValidityChecker, cost: EdgeCost, deadline: float | None = None
) -> np.ndarray:
    """Cheapest subsequence using the path's own edges and the valid jumps ``i -> i + 2^m``, ``i -> K-1``.

    The jumps are checked shortest first (:func:`~radarfly.planning.edge_screen.edges_valid`: screened,
    with the deadline); those not decided by ``deadline`` count as invalid (the path's own edges stay).
    """
    k = len(p)
    if k <= 2:
        return p
    pairs = {(i, i + 1) for i in range(k - 1)}
    for i in range(k - 2):
        step = 2
        while i + step < k:
            pairs.add((i, i + step))
            step *= 2
        pairs.add((i, k - 1))
    ij = np.array(sorted(pairs), dtype=np.intp)
    jump = ij[:, 1] - ij[:, 0] > 1
    ok = np.ones(len(ij), dtype=bool)
    jumps = np.flatnonzero(jump)
    a, b = p[ij[jumps, 0]], p[ij[jumps, 1]]
    by_length = np.argsort(np.einsum("ij,ij->i", b - a, b - a), kind="stable")
    ok[jumps[by_length]] = edges_valid(checker, a[by_length], b[by_length], deadline=deadline)
    ij = ij[ok]
    c = cost(p[ij[:, 0]], p[ij[:, 1]])
    best = np.full(k, np.inf)
    best[0] = 0.0
    prev = np.full(k, -1, dtype=np.intp)
    # Edges sorted by (i, j): every edge into j is relaxed after best[i] is final, as i < j.
    for (i, j), cij in zip(ij.tolist(), c.tolist(), strict=True):
        if best[i] + cij < best[j]:
            best[j] = best[i] + cij
            prev[j] = i
    order = [k - 1]
    while order[-1] != 0:
        order.append(int(prev[order[-1]]))
    return p[order[::-1]]


def remove_vertices(
    path: np.ndarray, checker: ValidityChecker, cost: EdgeCost, deadline: float | None = None
) -> np.ndarray:
    """Remove single vertices whose bridging edge is valid and no costlier, until none can go.

    Odd and even positions alternate so that removed vertices are never neighbours within one pass.
    """
    p = np.asarray(path, dtype=float)
    changed = True
    while changed and len(p) > 2 and not _deadline_passed(deadline):
        changed = False
        for parity in (1, 2):
            idx = np.arange(parity, len(p) - 1, 2)
            if idx.size == 0:
                continue
            a, m, b = p[idx - 1], p[idx], p[idx + 1]
            ok = edges_valid(checker, a, b, deadline=deadline)
            if cost.weight > 0.0 and ok.any():
                sel = np.flatnonzero(ok)
                direct = cost(a[sel], b[sel])
                via = cost(a[sel], m[sel]) + cost(m[sel], b[sel])
                ok[sel] = direct <= via
            if ok.any():
                p = np.delete(p, idx[ok], axis=0)
                changed = True
    return p


def subdivide(
    path: np.ndarray, checker: ValidityChecker, max_segment: float, deadline: float | None = None
) -> np.ndarray:
    """Split segments longer than ``max_segment`` into equal parts (kept only if all parts are valid).

    Parts not checked by ``deadline`` count as invalid (their segment stays whole).
    """
    p = np.asarray(path, dtype=float)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    parts = np.maximum(np.ceil(seg / max_segment - 1e-9).astype(np.intp), 1)
    if np.all(parts == 1):
        return p
    pieces_a, pieces_b, owner = [], [], []
    for k in np.flatnonzero(parts > 1).tolist():
        t = np.linspace(0.0, 1.0, parts[k] + 1)[:, None]
        q = p[k] + t * (p[k + 1] - p[k])
        pieces_a.append(q[:-1])
        pieces_b.append(q[1:])
        owner.extend([k] * int(parts[k]))
    ok_parts = edges_valid(checker, np.vstack(pieces_a), np.vstack(pieces_b), deadline=deadline)
    owner_arr = np.array(owner)
    bad_segments = set(owner_arr[~ok_parts].tolist())
    out = [p[0]]
    for i in range(len(p) - 1):
        if parts[i] > 1 and i not in bad_segments:
            t = np.linspace(0.0, 1.0, parts[i] + 1)[1:, None]
            out.extend(p[i] + t * (p[i + 1] - p[i]))
        else:
            out.append(p[i + 1])
    return np.array(out)


def _relax_sweep(
    p: np.ndarray, checker: ValidityChecker, cost: EdgeCost, active: np.ndarray, deadline: float | None = None
) -> np.ndarray:
    """One red-black sweep of vertex moves towards the neighbours' chord; returns which vertices moved.

    Each vertex takes the largest step of :data:`_STEPS` whose two edges are valid (and, with an exposure
    weight, lower its local cost). The full step is tried first, the six others only for the vertices it
    did not suit: the same step as trying all seven at once, for a fraction of the checks.
    A vertex whose edges are not decided by ``deadline`` stays where it is.
    """
    moved = np.zeros(len(p), dtype=bool)
    for parity in (1, 2):
        idx = np.arange(parity, len(p) - 1, 2)
        idx = idx[active[idx]]
        if idx.size == 0:
            continue
        a, v, b = p[idx - 1], p[idx], p[idx + 1]
        ab = b - a
        denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
        t = np.clip(np.einsum("ij,ij->i", v - a, ab) / denom, 0.0, 1.0)
        # Any point of the chord is locally shortest; half-way between the projection and the midpoint
        # moves the vertex little and keeps the spacing even (the string does not bunch up).
        target = a + (0.5 * (t + 0.5))[:, None] * ab
        delta = target - v
        far = np.linalg.norm(delta, axis=1) > 1e-6
        idx, a, v, b, delta = idx[far], a[far], v[far], b[far], delta[far]
        if idx.size == 0:
            continue
        old = cost(a, v) + cost(v, b) if cost.weight > 0.0 else None
        todo = np.arange(len(idx))
        for steps in (_STEPS[:1], _STEPS[1:]):  # the full step for all, the others where it failed
            if todo.size == 0 or _deadline_passed(deadline):
                break
            ns = len(steps)
            cand = (v[todo][:, None, :] + steps[None, :, None] * delta[todo][:, None, :]).reshape(-1, 3)
            ra, rb = np.repeat(a[todo], ns, axis=0), np.repeat(b[todo], ns, axis=0)
            both = edges_valid(checker, np.vstack([ra, cand]), np.vstack([cand, rb]), deadline=deadline)
            ok = both[: len(cand)] & both[len(cand) :]
            if old is not None:
                sel = np.flatnonzero(ok)
                ok[sel] = cost(ra[sel], cand[sel]) + cost(cand[sel], rb[sel]) < np.repeat(old[todo], ns)[sel]
            ok = ok.reshape(-1, ns)
            rows = np.flatnonzero(ok.any(axis=1))
            p[idx[todo[rows]]] = cand.reshape(-1, ns, 3)[rows, np.argmax(ok[rows], axis=1)]
            moved[idx[todo[rows]]] = True
            todo = np.delete(todo, rows)
    return moved


def taut_string(
    path: np.ndarray,
    checker: ValidityChecker,
    cost: EdgeCost,
    *,
    min_segment: float = 5.0,
    deadline: float | None = None,
    tol: float = 1e-5,
    max_sweeps: int = 60,
    cleanup_s: float = CLEANUP_S,
) -> np.ndarray:
    """Pull a valid polyline tight within its homotopy class (see the module docstring).

    Parameters
    ----------
    path
        (K, 3) valid polyline, m.
    checker, cost
        Constraints and edge cost.
    min_segment
        Finest subdivision, m: the wrap around a curved boundary of radius rho is then longer than the
        arc by about ``(min_segment / rho)^2 / 12`` of its length.
    deadline
        ``time.perf_counter()`` value after which it returns what it has.
    tol
        Relative cost decrease per sweep below which a subdivision level is finished.
    max_sweeps
        Sweeps per subdivision level at most.
    cleanup_s
        Seconds past ``deadline`` spent removing the vertices the subdivision left.

    Returns
    -------
    numpy.ndarray
        Valid polyline of no greater cost.
    """
    p = np.array(path, dtype=float)
    length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    level = max(min_segment, min(80.0, length / 8.0))
    while True:
        p = subdivide(p, checker, level, deadline)
        prev_cost = cost.path(p)
        active = np.ones(len(p), dtype=bool)
        for _ in range(max_sweeps):
            if _deadline_passed(deadline):
                # Past the deadline: drop the redundant subdivision vertices for at most CLEANUP_S more.
                return remove_vertices(p, checker, cost, time.perf_counter() + cleanup_s)
            moved = _relax_sweep(p, checker, cost, active, deadline)
            # A vertex is worth another try if it or a neighbour moved.
            active = moved.copy()
            active[1:] |= moved[:-1]
            active[:-1] |= moved[1:]
            now = cost.path(p)
            if not active.any() or prev_cost - now < tol * prev_cost:
                break
            prev_cost = now
        p = remove_vertices(p, checker, cost, deadline)
        if level <= min_segment:
            return p
        level = max(min_segment, level / 2.0)


def polish(
    path: np.ndarray,
    checker: ValidityChecker,
    cost: EdgeCost,
    *,
    min_segment: float = 5.0,
    deadline: float | None = None,
    max_sweeps: int = 60,
    cleanup_s: float = CLEANUP_S,
    descend_sweeps: int = 40,
) -> np.ndarray:
    """:func:`shortcut`, :func:`taut_string` and, with an exposure weight, :func:`descend`.

    The result is valid and no costlier than ``path``. Without ``deadline`` it is a fixed amount of work
    (``max_sweeps`` relaxation sweeps per subdivision level, ``descend_sweeps`` descent sweeps at most; 0:
    no descent): the same path in, the same path out.
    """
    p = shortcut(path, checker, cost, deadline)
    if _deadline_passed(deadline):
        return p
    p = taut_string(
        p,
        checker,
        cost,
        min_segment=min_segment,
        deadline=deadline,
        max_sweeps=max_sweeps,
        cleanup_s=cleanup_s,
    )
    if cost.weight > 0.0 and descend_sweeps > 0 and not _deadline_passed(deadline):
        p = descend(p, checker, cost, deadline=deadline, max_sweeps=descend_sweeps)
    return p


#: Trial steps of :func:`descend` along the descent direction, m.
_DESCENT_STEPS = np.array([16.0, 8.0, 4.0, 2.0, 1.0, 0.5])


def descend(
    path: np.ndarray,
    checker: ValidityChecker,
    cost: EdgeCost,
    *,
    deadline: float | None = None,
    max_sweeps: int = 40,
    tol: float = 1e-5,
) -> np.ndarray:
    """Lower the cost by moving vertices down its local gradient (for an exposure weight > 0).

    The taut string only ever pulls vertices towards their neighbours' chord, which shortens the path but
    cannot move it away from a radar to cut exposure. Here, red-black again, the local cost of each interior
    vertex (its two edges) is differentiated by forward differences (1 m steps), and the vertex moves along
    the negative gradient by the largest of 16, 8, ... 0.5 m that keeps both edges valid and lowers the
    local cost. Sweeps repeat until the cost falls by less than ``tol`` (relative). The segments are
    subdivided to at most 20 m first so the path can bend where it pays.
    """
    p = subdivide(np.array(path, dtype=float), checker, 20.0, deadline)
    prev = cost.path(p)
    for _ in range(max_sweeps):
        if _deadline_passed(deadline):
            break
        for parity in (1, 2):
            _descent_step(p, np.arange(parity, len(p) - 1, 2), checker, cost, deadline)
        now = cost.path(p)
        if prev - now < tol * prev:
            break
        prev = now
    return remove_vertices(p, checker, cost, deadline)


def _descent_step(
    p: np.ndarray, idx: np.ndarray, checker: ValidityChecker, cost: EdgeCost, deadline: float | None = None
) -> None:
    """Move the vertices ``idx`` (no two adjacent) one step down their local cost, in place.

    A vertex whose edges are not decided by ``deadline`` stays where it is.
    """
    if idx.size == 0:
        return
    a, v, b = p[idx - 1], p[idx], p[idx + 1]
    base = cost(a, v) + cost(v, b)
    probes = (v[:, None, :] + np.eye(3)[None, :, :]).reshape(-1, 3)
    aa, bb = np.repeat(a, 3, axis=0), np.repeat(b, 3, axis=0)
    grad = (cost(aa, probes) + cost(probes, bb)).reshape(-1, 3) - base[:, None]
    norm = np.linalg.norm(grad, axis=1)
    move = norm > 1e-9
    idx, a, v, b, base = idx[move], a[move], v[move], b[move], base[move]
    if idx.size == 0:
        return
    direction = -grad[move] / norm[move, None]
    ns = len(_DESCENT_STEPS)
    cand = (v[:, None, :] + _DESCENT_STEPS[None, :, None] * direction[:, None, :]).reshape(-1, 3)
    aa, bb = np.repeat(a, ns, axis=0), np.repeat(b, ns, axis=0)
    ok = edges_valid(checker, np.vstack([aa, cand]), np.vstack([cand, bb]), deadline=deadline)
    ok = (ok[: len(cand)] & ok[len(cand) :]).reshape(-1, ns)
    new = np.full(ok.shape, np.inf)
    rows, cols = np.nonzero(ok)
    flat = rows * ns + cols
    new[rows, cols] = cost(aa[flat], cand[flat]) + cost(cand[flat], bb[flat])
    better = new < base[:, None] - 1e-9
    has = better.any(axis=1)
    first = np.argmax(better, axis=1)
    sel = np.flatnonzero(has)
    p[idx[sel]] = cand.reshape(-1, ns, 3)[sel, first[sel]]
