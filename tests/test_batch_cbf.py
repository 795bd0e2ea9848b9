"""The batched CBF safety filter equals each vehicle's own SafetyFilter, output for output, to 1e-9.

Each vehicle flies a double integrator ``p'' = v_safe + d`` (d a constant push) under its own single
:class:`SafetyFilter`; the recorded states and nominal commands are replayed through one
:class:`BatchSafetyFilter` over all vehicles, which must give the same filtered commands and telemetry at
every step. The world has several radars on hills (terrain shadows), a pop-up and a mover; vehicles are
aimed into the radars, the terrain and a wall, so that at the same step some vehicles solve a QP and others
pass through; vehicles leave the batch at their own step through ``keep``.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from radarfly.control.cbf import SafetyFilter
from radarfly.control.cbf.bank import SurfaceBank
from radarfly.control.cbf.barriers import GridSurface, sphere_term
from radarfly.control.cbf.batch import BatchFilterOutput, BatchSafetyFilter
from radarfly.control.cbf.batch_kernel import AVAILABLE
from radarfly.control.cbf.qp import FilterQP
from radarfly.vehicle import VehicleParams
from radarfly.world import Radar, Terrain, World

PARAMS = VehicleParams()
BOUNDS = [[0.0, 1000.0], [0.0, 1000.0], [0.0, 200.0]]
HILLS = [(300.0, 600.0, 120.0, 120.0), (650.0, 350.0, 100.0, 100.0), (700.0, 750.0, 80.0, 90.0)]
RADARS = [
    Radar("R1", 250.0, 250.0, 220.0),
    Radar("R2", 500.0, 550.0, 250.0),
    Radar("R3", 800.0, 200.0, 200.0),
    Radar("P", 880.0, 520.0, 60.0, appears_at=1.0),  # a pop-up
    Radar("M", 150.0, 800.0, 100.0, velocity=(4.0, -1.0)),  # a mover
]
MISSION = {"margin": 10.0, "clearance": 10.0}
DT = 0.05
STEPS = 120
#: Both paths of the batch: its numpy arrays and its compiled kernel (numba, the ``fast`` extra).
PATHS = pytest.mark.parametrize(
    "compiled", [False, pytest.param(True, marks=pytest.mark.skipif(not AVAILABLE, reason="numba absent"))]
)


@pytest.fixture(scope="module")
def ridge() -> World:
    return World(Terrain.hills(HILLS), RADARS, BOUNDS)


@pytest.fixture(scope="module")
def plain() -> World:
    radars = [Radar("F1", 300.0, 300.0, 150.0), Radar("F2", 700.0, 650.0, 120.0)]
    return World(Terrain.flat(5.0), radars, BOUNDS)


def twin(f: SafetyFilter) -> SafetyFilter:
    """A filter of the same world and settings with its own state (surfaces shared by identity)."""
    g = copy.copy(f)
    g.qp = FilterQP(f.limits, f.qp.slack_weights)
    g.reset()
    return g


@dataclass
class Vehicle:
    """A double integrator aimed at ``goal`` with a constant push ``d``, flown ``steps`` steps."""

    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    steps: int = STEPS
    d: tuple[float, float, float] = (0.0, 0.0, 0.0)
    record: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)
    outputs: list[tuple[np.ndarray, dict]] = field(default_factory=list)


def nominal(p: np.ndarray, v: np.ndarray, goal: np.ndarray) -> np.ndarray:
    a = 1.2 * (goal - p) - 2.0 * v
    n = float(np.linalg.norm(a))
    return a if n <= 6.0 else a * (6.0 / n)


def fly(filt: SafetyFilter | None, veh: Vehicle, fail_from: int | None = None) -> None:
    """Fly ``veh`` under ``filt`` (its own single filter), recording (t, p, v, v_nom) and the outputs."""
    p, v = np.array(veh.start, float), np.zeros(3)
    goal, d = np.array(veh.goal, float), np.array(veh.d, float)
    for k in range(veh.steps):
        t = k * DT
        vn = nominal(p, v, goal)
        veh.record.append((t, p.copy(), v.copy(), vn.copy()))
        if filt is None:
            out, info = vn, {}
        else:
            try:
                out, info = filt.filter(t, p.copy(), v.copy(), vn.copy())
            except RuntimeError:
                return  # the flight stops at this step
        veh.outputs.append((np.array(out, float), dict(info)))
        a = out + d
        p, v = p + v * DT + 0.5 * a * DT * DT, v + a * DT


def fleet(
    ridge: World, plain: World
) -> tuple[list[Vehicle], list[SafetyFilter | None], list[SafetyFilter | None]]:
    """The vehicles, their reference filters and the (independent) filters the batch gets."""
    base = SafetyFilter.from_config(ridge, PARAMS, MISSION)
    rebuilt = SafetyFilter.from_config(ridge, PARAMS, MISSION)  # equal surfaces, other objects
    no_obs = SafetyFilter.from_config(
        ridge, PARAMS, {**MISSION, "disturbance_observer": False, "margin": 5.0}
    )
    still = SafetyFilter.from_config(ridge, PARAMS, {**MISSION, "time_varying": False, "tilt_facets": 6})
    flat = SafetyFilter.from_config(plain, PARAMS, {**MISSION, "accel_error_bound": 1.0})
    z = ridge.terrain.height
    vehicles = [
        Vehicle((800.0, 560.0, 60.0 + z(800, 560)), (500.0, 550.0, 80.0), d=(0.3, -0.2, 0.1)),  # into R2
        Vehicle((420.0, 380.0, 40.0 + z(420, 380)), (250.0, 250.0, 40.0), steps=80),  # into R1, low
        Vehicle((520.0, 150.0, 50.0), (800.0, 200.0, 50.0), steps=100, d=(-0.4, 0.0, 0.0)),  # into R3
        Vehicle((275.0, 780.0, 30.0 + z(275, 780)), (275.0, 780.0, 30.0 + z(275, 780))),  # the mover comes
        Vehicle((830.0, 520.0, 30.0), (830.0, 520.0, 30.0), steps=90),  # the pop-up switches on round it
        Vehicle((960.0, 900.0, 60.0), (1100.0, 900.0, 60.0), steps=70),  # into the east wall
        Vehicle((980.0, 980.0, 100.0), (960.0, 960.0, 110.0)),  # far from everything
        Vehicle((480.0, 300.0, 60.0), (300.0, 300.0, 60.0), steps=110),  # plain world, into F1
        Vehicle((100.0, 100.0, 50.0), (120.0, 100.0, 50.0), steps=60),  # no filter
        Vehicle((500.0, 240.0, 60.0), (500.0, 550.0, 60.0), steps=100, d=(0.0, 0.5, 0.0)),  # R2, no observer
        Vehicle((655.0, 480.0, 25.0 + z(655, 480)), (650.0, 350.0, 5.0), steps=100),  # down onto a hill
        Vehicle((100.0, 620.0, 40.0 + z(100, 620)), (150.0, 800.0, 40.0), steps=95),  # into M, no dh/dt
        Vehicle((480.0, 320.0, 60.0), (300.0, 300.0, 60.0), steps=50),  # plain world, filter disabled
    ]
    off = SafetyFilter.from_config(plain, PARAMS, {**MISSION, "enabled": False})
    refs: list[SafetyFilter | None] = [
        base,
        twin(base),
        twin(base),
        twin(base),
        twin(base),
        twin(base),
        twin(base),
        flat,
        None,
        no_obs,
        twin(base),
        still,
        off,
    ]
    batch: list[SafetyFilter | None] = [
        rebuilt,
        twin(rebuilt),
        twin(base),
        twin(base),
        twin(rebuilt),
        twin(base),
        twin(base),
        twin(flat),
        None,
        twin(no_obs),
        twin(base),
        twin(still),
        twin(off),
    ]
    return vehicles, refs, batch


def assert_row_equal(out: BatchFilterOutput, j: int, ref: tuple[np.ndarray, dict], where: str) -> None:
    v, info = ref
    np.testing.assert_allclose(out.v[j], v, rtol=0.0, atol=1e-9, err_msg=where)
    got = out.info(j)
    if not info:  # no filter: v_nom through
        assert not got["active"] and got["fast_path"], where
        return
    assert set(got) == set(info), where
    for key, want in info.items():
        have = got[key]
        if isinstance(want, bool) or key in ("n_rows", "n_radars", "exitflag"):
            assert have == want, f"{where}: {key} {have} != {want}"
        elif math.isinf(want):
            assert have == want, f"{where}: {key}"
        elif math.isnan(want):
            assert math.isnan(have), f"{where}: {key}"
        else:
            assert have == pytest.approx(want, abs=1e-9), f"{where}: {key}"


def replay(vehicles: list[Vehicle], batch: list[SafetyFilter | None], compiled: bool) -> dict[str, int]:
    """Replay the recorded flights through one batch; drop each vehicle after its last step."""
    bf = BatchSafetyFilter(batch, compiled=compiled)
    assert bf.compiled == compiled
    rows = list(range(len(vehicles)))  # batch row -> vehicle
    seen = {"mixed_steps": 0, "solved": 0, "passed": 0}
    for k in range(STEPS):
        alive = [j for j, i in enumerate(rows) if k < len(vehicles[i].outputs)]
        if len(alive) < len(rows):
            dropped = [rows[j] for j in range(len(rows)) if j not in alive]
            bf.keep(alive)
            rows = [rows[j] for j in alive]
            for i in dropped:  # the state written back equals the reference filter's
                check_written_back(vehicles[i], batch[i])
        if not rows:
            break
        rec = [vehicles[i].record[k] for i in rows]
        t = rec[0][0]
        out = bf.filter(
            t, np.array([r[1] for r in rec]), np.array([r[2] for r in rec]), np.array([r[3] for r in rec])
        )
        assert not out.errors
        for j, i in enumerate(rows):
            assert_row_equal(out, j, vehicles[i].outputs[k], f"step {k} vehicle {i}")
        qp = out.active & (out.exitflag > 0)
        seen["solved"] += int(qp.sum())
        seen["passed"] += int((~out.active).sum())
        seen["mixed_steps"] += int(qp.any() and (~out.active).any())
    seen["closed_form"] = bf.closed_form_solves
    bf.sync()  # the vehicles still flying: their state written back too
    for i in rows:
        check_written_back(vehicles[i], batch[i])
    return seen


REFERENCE_STATE: dict[int, tuple[dict[str, float], tuple[float, float, float]]] = {}


def check_written_back(veh: Vehicle, filt: SafetyFilter | None) -> None:
    if filt is None:
        return
    want_stats, want_d = REFERENCE_STATE[id(veh)]
    assert filt.stats == pytest.approx(want_stats, abs=1e-9)
    np.testing.assert_allclose(filt.disturbance_estimate, want_d, rtol=0.0, atol=1e-9)


@PATHS
def test_batch_equals_each_single_filter_on_replayed_flights(ridge: World, plain: World, compiled: bool):
    vehicles, refs, batch = fleet(ridge, plain)
    for veh, ref in zip(vehicles, refs, strict=True):
        fly(ref, veh)
        if ref is not None:
            REFERENCE_STATE[id(veh)] = (ref.stats, ref.disturbance_estimate)
    seen = replay(vehicles, batch, compiled)
    # the test is not void: QPs solved while other vehicles passed through at the same step
    assert seen["solved"] > 50 and seen["passed"] > 200 and seen["mixed_steps"] > 30, seen
    # QPs of one or two rows are solved in closed form, the others by DAQP: both happen
    assert 0 < seen["closed_form"] < seen["solved"], seen
    by = {i: sum(bool(info.get("active")) for _v, info in veh.outputs) for i, veh in enumerate(vehicles)}
    assert by[6] == 0 and by[8] == 0 and by[12] == 0  # far away / no filter / disabled
    for i in (0, 1, 3, 4, 5, 7, 9, 10, 11):  # radars, the mover, the pop-up, the wall, the terrain
        assert by[i] > 0, (i, by)
    # the pop-up: inactive before it appears, active right after
    pop = [bool(info["active"]) for _v, info in vehicles[4].outputs]
    assert not any(pop[: int(1.0 / DT)]) and any(pop[int(1.0 / DT) : int(1.0 / DT) + 5])


@PATHS
def test_shadows_are_credited_in_the_replayed_flights(ridge: World, compiled: bool):
    """A vehicle flies inside a radar's sphere in its shadow: the smooth maximum, not the sphere, binds."""
    filt = SafetyFilter.from_config(ridge, PARAMS, MISSION)
    veh = Vehicle((655.0, 480.0, 25.0 + ridge.terrain.height(655, 480)), (650.0, 350.0, 5.0), steps=100)
    fly(filt, veh)
    credited = 0
    names = filt._names
    for t, p, v, _vn in veh.record:
        terms = filt.barrier_terms(p, v, t)
        for name, (antenna, rho, surface) in zip(names, filt._radar_data, strict=True):
            if surface is not None and terms[name][0] > sphere_term(antenna, rho, *p, *v)[0] + 1.0:
                credited += 1
    assert credited > 10
    bf = BatchSafetyFilter([twin(filt)], compiled=compiled)
    for k, (t, p, v, vn) in enumerate(veh.record):
        assert_row_equal(bf.filter(t, p[None], v[None], vn[None]), 0, veh.outputs[k], f"step {k}")


@PATHS
def test_a_vehicle_whose_qp_fails_stops_alone_with_its_error(ridge: World, plain: World, compiled: bool):
    vehicles, refs, batch = fleet(ridge, plain)
    vehicles, refs, batch = vehicles[:4], refs[:4], batch[:4]
    ref1, mine1 = refs[1], batch[1]
    assert ref1 is not None and mine1 is not None

    def crash(target: np.ndarray, rows: list[float], groups: tuple[int, int]) -> object:
        if len(rows) > 8:  # a QP of three rows or more (one or two may be solved in closed form)
            raise RuntimeError("the solver crashed")
        return FilterQP.solve(ref1.qp, target, rows, groups)

    # vehicle 1's solver fails from its first QP of three rows on, in its single and its batched filter
    ref1.qp.solve, mine1.qp.solve = crash, crash  # type: ignore[method-assign]
    for veh, ref in zip(vehicles, refs, strict=True):
        fly(ref, veh)
    stop = len(vehicles[1].outputs)
    assert 0 < stop < vehicles[1].steps
    bf = BatchSafetyFilter(batch, compiled=compiled)
    rows = [0, 1, 2, 3]
    for k in range(min(len(vehicles[i].outputs) for i in (0, 2, 3))):
        rec = [vehicles[i].record[k] for i in rows]
        out = bf.filter(rec[0][0], *(np.array([r[n] for r in rec]) for n in range(1, 4)))
        for j, i in enumerate(rows):
            if i == 1 and k == stop:
                assert list(out.errors) == [j] and str(out.errors[j]) == "the solver crashed"
                np.testing.assert_array_equal(out.v[j], vehicles[1].record[k][3])  # v_nom, untouched
            else:
                assert j not in out.errors
                assert_row_equal(out, j, vehicles[i].outputs[k], f"step {k} vehicle {i}")
        if k == stop:  # the failed vehicle leaves; the others fly on
            bf.keep([0, 2, 3])
            rows = [0, 2, 3]
    assert rows == [0, 2, 3] and len(bf) == 3


@PATHS
def test_solver_failure_falls_back_as_the_single_filter(ridge: World, plain: World, compiled: bool):
    vehicles, refs, batch = fleet(ridge, plain)
    vehicles, refs, batch = vehicles[:3], refs[:3], batch[:3]

    real = refs[1]
    assert real is not None

    def failed(target: np.ndarray, rows: list[float], groups: tuple[int, int]) -> object:
        if len(rows) > 8:  # both DAQP solves fail on QPs of three rows or more
            return None, -3, None
        return FilterQP.solve(real.qp, target, rows, groups)

    for f in (refs[1], batch[1]):
        assert f is not None
        f.qp.solve = failed  # type: ignore[method-assign]
    for veh, ref in zip(vehicles, refs, strict=True):
        fly(ref, veh)
    assert any(info.get("exitflag") == -3 and info["infeasible"] for _v, info in vehicles[1].outputs)
    for veh, ref in zip(vehicles, refs, strict=True):
        if ref is not None:
            REFERENCE_STATE[id(veh)] = (ref.stats, ref.disturbance_estimate)
    replay(vehicles, batch, compiled)


@PATHS
def test_non_finite_input_gives_the_single_filters_fallback(ridge: World, compiled: bool):
    base = SafetyFilter.from_config(ridge, PARAMS, MISSION)
    refs, mine = [twin(base) for _ in range(3)], [twin(base) for _ in range(3)]
    bf = BatchSafetyFilter(mine, compiled=compiled)
    rng = np.random.default_rng(3)
    for k in range(6):
        pos = np.column_stack([rng.uniform(200, 800, 3), rng.uniform(200, 800, 3), rng.uniform(60, 120, 3)])
        vel, vn = rng.normal(size=(3, 3)) * 3.0, rng.normal(size=(3, 3)) * 20.0
        if k in (2, 3):
            vel[1, 0] = math.nan
            vn[2, 1] = math.inf
        out = bf.filter(k * DT, pos, vel, vn)
        for i in range(3):
            assert_row_equal(out, i, refs[i].filter(k * DT, pos[i], vel[i], vn[i]), f"step {k} vehicle {i}")
    bf.sync()
    for f, g in zip(refs, mine, strict=True):
        assert g.stats == f.stats and g.disturbance_estimate == pytest.approx(
            f.disturbance_estimate, abs=1e-12
        )


@PATHS
def test_synced_filters_continue_exactly_as_the_single_filter(ridge: World, compiled: bool):
    """After ``sync`` a vehicle's own filter picks up where the batch left it (observer, counters)."""
    base = SafetyFilter.from_config(ridge, PARAMS, MISSION)
    ref, mine = twin(base), twin(base)
    veh = Vehicle(
        (800.0, 560.0, 60.0 + ridge.terrain.height(800, 560)), (500.0, 550.0, 80.0), d=(1.0, 0.5, 0.2)
    )
    fly(ref, veh)
    bf = BatchSafetyFilter([mine], compiled=compiled)
    half = STEPS // 2
    for k in range(half):
        t, p, v, vn = veh.record[k]
        bf.filter(t, p[None], v[None], vn[None])
    bf.sync()
    for k in range(half, STEPS):
        t, p, v, vn = veh.record[k]
        got = mine.filter(t, p, v, vn)
        np.testing.assert_allclose(got[0], veh.outputs[k][0], rtol=0.0, atol=1e-9)
    assert mine.stats == pytest.approx(ref.stats, abs=1e-9)
    assert np.linalg.norm(ref.disturbance_estimate) > 0.5  # the observer did estimate the push


def test_surface_bank_equals_the_grid_surfaces(ridge: World):
    filt = SafetyFilter.from_config(ridge, PARAMS, MISSION)
    surfaces: list[GridSurface] = [s for s in filt.shadows if s is not None]
    surfaces.append(filt.terrain_model)  # type: ignore[arg-type]
    assert len(surfaces) >= 3
    bank = SurfaceBank()
    index = [bank.add(s) for s in surfaces]
    assert bank.add(copy.deepcopy(surfaces[0])) == index[0]  # equal content: stored once
    rng = np.random.default_rng(5)
    for s, k in zip(surfaces, index, strict=True):
        xmin, xmax, ymin, ymax = s.extent
        # inside, outside the grid and round the hole at the antenna
        x = np.concatenate(
            [rng.uniform(xmin - 50, xmax + 50, 400), s.hole[0] + rng.normal(size=50) * 10 if s.hole else []]
        )
        y = np.concatenate(
            [rng.uniform(ymin - 50, ymax + 50, 400), s.hole[1] + rng.normal(size=50) * 10 if s.hole else []]
        )
        vx, vy = rng.normal(size=len(x)) * 5, rng.normal(size=len(x)) * 5
        got = bank.evaluate(np.full(len(x), k), x, y, vx, vy)
        want = np.array([s.evaluate(*q) for q in zip(x, y, vx, vy, strict=True)])
        np.testing.assert_allclose(np.column_stack(got), want, rtol=0.0, atol=1e-12)
        ub = bank.upper_bound(np.full(len(x), k), x, y)
        np.testing.assert_allclose(
            ub, [s.upper_bound(a, b) for a, b in zip(x, y, strict=True)], rtol=0, atol=0
        )


@pytest.mark.skipif(not AVAILABLE, reason="numba absent")
def test_closed_form_equals_daqp_on_random_qps_of_one_and_two_rows(ridge: World):
    """The closed form (kernel and numpy) against DAQP (the single filter's QP) on seeded QPs."""
    from radarfly.control.cbf.batch_kernel import _closed_form

    filt = SafetyFilter.from_config(ridge, PARAMS, MISSION)
    bf = BatchSafetyFilter([filt], compiled=True)
    rng = np.random.default_rng(17)
    sets: dict[str, int] = {"one": 0, "first": 0, "second": 0, "both": 0}
    declined = 0
    for _ in range(3000):
        n = int(rng.integers(1, 3))
        g = rng.normal(size=(n, 3))
        target = rng.normal(size=3) * 3.0
        lb = g @ target + rng.uniform(-1.0, 3.0, n)  # rows that the target violates, mostly
        rows = np.zeros((1, 4, 4))
        keep = np.zeros((1, 4), dtype=bool)
        cols = rng.choice(4, n, replace=False)
        cols.sort()
        rows[0, cols, :3], rows[0, cols, 3], keep[0, cols] = g, lb, True
        v_closed = np.zeros((1, 3))
        took = _closed_form(bf.k_sc, bf.facets, rows, keep, v_closed, 0, *target.tolist())
        # the numpy path takes the same QPs and the same points
        in_limits = np.array([filt._in_limits(*target.tolist())])
        assert bf._closed_form(rows, keep, target[None], np.ones(1, dtype=bool), in_limits)[0] == took
        if not took:
            declined += 1
            continue
        np.testing.assert_allclose(bf._v_closed[0], v_closed[0], rtol=0.0, atol=1e-12)
        flat = rows[0][keep[0]].ravel().tolist()
        target_in = target if filt._in_limits(*target.tolist()) else filt.limits.clip(target)
        v, flag, slacks = filt.qp.solve(target_in, flat, (n, 0))
        assert v is not None and flag == 1 and slacks is None
        np.testing.assert_allclose(v_closed[0], v, rtol=0.0, atol=1e-9)
        active = np.abs(rows[0][keep[0], :3] @ v - rows[0][keep[0], 3]) < 1e-9
        key = "one" if n == 1 else ("both" if active.all() else ("first" if active[0] else "second"))
        sets[key] += 1
    assert min(sets.values()) > 50, sets  # every active set was met and agreed
    assert declined > 50  # and points outside the limits went to DAQP
