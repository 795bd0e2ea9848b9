"""The polish keeps the budget at scale (issue 15): the screened edge check gives the checker's answers, an
edge not decided by the deadline counts as invalid, the polish returns at its deadline, and a plan returns
within 1.1x its budget plus the polish's share on a 10 km world of 50 radars (the code before took 4.6-6.3 s
of a 0.5 s budget there: its shortcut checked every jump of a 200-node path in one call; after, 0.45 s)."""

from __future__ import annotations

import time

import numpy as np
import pytest

import radarfly as rf
from radarfly.errors import PlanningError
from radarfly.planning import edge_screen, radar_pairs
from radarfly.planning.backends import polish_reserve
from radarfly.planning.lattice import LazyLattice
from radarfly.planning.problem import make_problem
from radarfly.planning.rrt_star import chain_points
from radarfly.planning.shortcut import polish
from radarfly.planning.validity import sample_segments
from radarfly.scenario import Scenario

SIDE = 10_000.0


def _world_table(n_radars: int = 50, seed: int = 4) -> dict:
    """A 10 km hilly world, radars of 150-450 m away from the corner-to-corner mission's ends."""
    rng = np.random.default_rng(seed)
    hills = [
        {"x": x, "y": y, "height": h, "sigma": s}
        for x, y, h, s in zip(
            rng.uniform(0, SIDE, 8),
            rng.uniform(0, SIDE, 8),
            rng.uniform(40, 150, 8),
            rng.uniform(400, 1000, 8),
            strict=True,
        )
    ]
    ends = np.array([[300.0, 300.0], [SIDE - 300.0, SIDE - 300.0]])
    radars = []
    while len(radars) < n_radars:
        p, r = rng.uniform(0, SIDE, 2), float(rng.uniform(150.0, 450.0))
        if np.min(np.linalg.norm(ends - p, axis=1)) > r + 100.0:
            radars.append({"name": f"R{len(radars)}", "position": [float(p[0]), float(p[1])], "range": r})
    return {
        "name": "polish-budget",
        "world": {"bounds": [[0.0, SIDE], [0.0, SIDE], [0.0, 300.0]]},
        "terrain": {"kind": "hills", "hills": hills},
        "radars": radars,
        "mission": {"start": [300.0, 300.0, 20.0], "goal": [SIDE - 300.0, SIDE - 300.0, 20.0]},
        "planner": {"time_budget_s": 3.0, "max_iterations": 10_000_000},
    }


@pytest.fixture(scope="module")
def case() -> tuple[Scenario, rf.World, np.ndarray]:
    """The world (tables built: the plans below find them in memory) and a long valid chain through it."""
    scn = Scenario.from_dict(_world_table())
    world = rf.World.from_scenario(scn)
    problem = make_problem(scn, 0, None, world)
    # The warm start's lattice path, with nodes every 60 m as the search lays them: a 13 km chain.
    lattice = LazyLattice(problem.checker).search(problem.start, problem.goal)
    path = lattice.shortest(time.perf_counter() + 30.0)
    assert path is not None
    chain = np.vstack(
        [path[:1], *(chain_points(a, b, 60.0) for a, b in zip(path[:-1], path[1:], strict=True))]
    )
    assert problem.checker.path_valid(chain)
    return scn, world, chain


def _random_edges(rng: np.random.Generator, n: int, longest: float) -> tuple[np.ndarray, np.ndarray]:
    a = np.column_stack([rng.uniform(0, SIDE, n), rng.uniform(0, SIDE, n), rng.uniform(160, 290, n)])
    d = rng.normal(size=(n, 3)) * [1.0, 1.0, 0.02]
    d *= (rng.uniform(0.0, longest, n) / np.linalg.norm(d, axis=1))[:, None]
    return a, np.clip(a + d, [1.0, 1.0, 1.0], [SIDE - 1.0, SIDE - 1.0, 299.0])


@pytest.mark.parametrize("resolution", [2.0, 1.7])
@pytest.mark.parametrize("stride", edge_screen.SCREEN_STRIDES)
def test_the_screen_points_are_the_edges_own_samples(resolution: float, stride: int) -> None:
    a, b = _random_edges(np.random.default_rng(1), 60, 3000.0)
    b[:3] = a[:3] + [[0.0, 0.0, 0.0], [resolution * stride, 0.0, 0.0], [1e-3, 0.0, 0.0]]  # degenerate ends
    pts, owner = edge_screen.screen_points(a, b, resolution, stride)
    full = sample_segments(a, b, resolution)
    start = np.r_[0, np.cumsum(full.counts)[:-1]]  # each edge's samples are steps 1..counts
    steps = np.concatenate([np.r_[np.arange(stride, c, stride), c] for c in full.counts])
    assert np.array_equal(
        owner, np.repeat(np.arange(len(a)), [len(np.arange(stride, c, stride)) + 1 for c in full.counts])
    )
    assert np.array_equal(pts, full.points[start[owner] + steps - 1])  # bit for bit


def test_the_screened_check_is_the_checkers_answer(case: tuple[Scenario, rf.World, np.ndarray]) -> None:
    scn, world, _ = case
    checker = make_problem(scn, 0, None, world).checker
    rng = np.random.default_rng(2)
    a, b = _random_edges(rng, 150, 3000.0)
    a2, b2 = _random_edges(rng, 150, 60.0)  # short ones, below the screens
    a, b = np.vstack([a, a2]), np.vstack([b, b2])
    for check_start in (False, True):
        want = checker.edges_valid(a, b, check_start=check_start)
        got = edge_screen.edges_valid(checker, a, b, check_start=check_start)
        assert np.array_equal(got, want)
    long = np.linalg.norm(b - a, axis=1) > 2 * 256 * checker.resolution
    assert want[long].any() and not want[long].all()  # both answers occur on the screened edges


def test_the_radars_preselected_by_blocks_give_the_full_answers(
    case: tuple[Scenario, rf.World, np.ndarray], monkeypatch: pytest.MonkeyPatch
) -> None:
    scn, world, _ = case
    checker = make_problem(scn, 0, None, world).checker
    rng = np.random.default_rng(5)
    a, b = _random_edges(rng, 40, 3000.0)
    pts = sample_segments(a, b, 2.0, include_start=True).points  # samples in order along edges
    spread = np.column_stack(
        [rng.uniform(0, SIDE, 3000), rng.uniform(0, SIDE, 3000), rng.uniform(0, 300, 3000)]
    )
    # Points on the coverage spheres (reach - 1e-9 .. + 1e-9 m) in blocks: the boundary bit for bit.
    k = rng.integers(0, len(world.radars), 2000)
    u = rng.normal(size=(2000, 3))
    u[:, 2] = np.abs(u[:, 2])
    u /= np.linalg.norm(u, axis=1)[:, None]
    rim = checker.antennas[k] + u * (checker.reach[k] + rng.uniform(-1e-9, 1e-9, 2000))[:, None]
    rim = rim[np.argsort(k, kind="stable")]
    calls = []
    real = radar_pairs.radar_pairs
    monkeypatch.setattr(
        "radarfly.planning.validity.radar_pairs", lambda *args: calls.append(real(*args)) or calls[-1]
    )
    for q in (pts, spread, rim):
        fast, fast_exposure = checker.invalid(q), checker.exposure(q)
        monkeypatch.setattr(radar_pairs, "MIN_RADARS", 10**9)  # the full (samples x radars) computation
        full, full_exposure = checker.invalid(q), checker.exposure(q)
        monkeypatch.setattr(radar_pairs, "MIN_RADARS", 8)
        assert np.array_equal(fast, full)
        assert fast.any() and not fast.all()
        assert np.array_equal(fast_exposure, full_exposure)  # the exposure kernel too (radar_groups)
        assert (fast_exposure > 0).any()
    assert any(c is not None for c in calls) and any(c is None for c in calls)  # both paths were taken


def test_an_edge_not_decided_by_the_deadline_counts_as_invalid(
    case: tuple[Scenario, rf.World, np.ndarray], monkeypatch: pytest.MonkeyPatch
) -> None:
    scn, world, _ = case
    checker = make_problem(scn, 0, None, world).checker
    a, b = _random_edges(np.random.default_rng(3), 400, 3000.0)
    want = checker.edges_valid(a, b)
    assert not edge_screen.edges_valid(checker, a, b, deadline=time.perf_counter() - 1.0).any()
    # A clock that passes the deadline after a few reads: a prefix of the groups is decided, exactly.
    monkeypatch.setattr(edge_screen, "PIECE_PAIRS", 500 * len(checker.radars))
    monkeypatch.setattr(edge_screen, "PIECE_MIN_SAMPLES", 500)
    reads = iter(range(10**6))
    monkeypatch.setattr(edge_screen, "_passed", lambda deadline: next(reads) >= 12)
    got = edge_screen.edges_valid(checker, a, b, deadline=0.0)
    assert not (got & ~want).any()  # never valid where the checker says invalid
    assert got.any() and (got != want).any()  # some decided, some left undecided
    k = int(np.flatnonzero(got != want)[0])
    assert np.array_equal(got[:k], want[:k])  # decided in their order


def test_the_polish_returns_at_its_deadline(case: tuple[Scenario, rf.World, np.ndarray]) -> None:
    scn, world, raw = case
    problem = make_problem(scn, 0, None, world)
    assert len(raw) > 100  # a long chain of nodes: a full polish takes seconds here
    t = time.perf_counter()
    out = polish(raw, problem.checker, problem.cost, deadline=t + 0.05)
    took = time.perf_counter() - t
    # One checker call (<= PIECE_PAIRS pairs, ~0.07 s) past the deadline at most, and the cleanup's share.
    assert took <= 0.05 + 0.25, took
    assert problem.checker.path_valid(out)
    assert problem.cost.path(out) <= problem.cost.path(raw) + 1e-9
    assert np.array_equal(out[0], raw[0]) and np.array_equal(out[-1], raw[-1])


def test_a_plan_returns_within_its_budget_and_the_polish_share(
    case: tuple[Scenario, rf.World, np.ndarray],
) -> None:
    scn, world, _ = case
    budget = 1.0  # 0.5 s passes on a quiet machine; at load 11 on 2 cores the search then found no path
    bound = 1.1 * budget + polish_reserve(budget)
    found = 0
    for seed in (1, 2, 3):
        t = time.perf_counter()
        try:
            result = rf.plan(scn, seed=seed, time_budget_s=budget, world=world)
        except PlanningError:  # on a machine loaded enough the search may find none in 0.5 s: same bound
            assert time.perf_counter() - t <= bound
            continue
        found += 1
        assert result.planning_time_s <= bound, (seed, result.planning_time_s, result.info)
        # the sampling stops at the reserve; an injection pending then is polished within the budget's end
        # (it is the final polish: a search stopped by the clock after K samples is the K-sample work plan)
        assert result.info["search_end_s"] <= 1.1 * budget
        assert world_valid(world, scn, result.waypoints)
    assert found >= 1


def world_valid(world: rf.World, scn: Scenario, waypoints: np.ndarray) -> bool:
    """The path is undetected and clear of the terrain by the world's own queries at 1 m."""
    pts = sample_segments(waypoints[:-1], waypoints[1:], 1.0, include_start=True).points
    clear = pts[:, 2] - world.terrain.height(pts[:, 0], pts[:, 1]) >= scn.mission.clearance
    return bool(clear.all() and not world.detected(pts, margin=scn.mission.margin).any())
