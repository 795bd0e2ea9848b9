"""The CBF safety filter on its own: barrier calculus, QP twin, fast path, lookahead, infeasibility, config.

The closed-loop checks here use the double integrator p'' = v (the model the filter is designed on); the
full cascade on the nonlinear plant is in ``tests/test_cbf_cascade.py``.
"""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np
import pytest

from radarfly.control.cbf import SafetyFilter
from radarfly.control.cbf.barriers import (
    NO_SHADOW_Z,
    AccelerationLimits,
    GridSurface,
    shadow_surface,
    smooth_max,
    terrain_surface,
)
from radarfly.control.cbf.config import CBFConfig, acceleration_limits
from radarfly.control.cbf.qp import FilterQP
from radarfly.errors import ScenarioError
from radarfly.vehicle import VehicleParams
from radarfly.world import Radar, Terrain, World

PARAMS = VehicleParams()
BOUNDS = [[0.0, 1000.0], [0.0, 1000.0], [0.0, 200.0]]
HILLS = [(300.0, 600.0, 120.0, 120.0), (650.0, 350.0, 100.0, 100.0), (700.0, 750.0, 80.0, 90.0)]
RIDGE_RADARS = [
    Radar("R1", 250.0, 250.0, 220.0),
    Radar("R2", 500.0, 550.0, 250.0),
    Radar("R3", 800.0, 200.0, 200.0),
    Radar("R4", 450.0, 850.0, 180.0),
    Radar("R5", 850.0, 650.0, 200.0),
]
MISSION = {"margin": 10.0, "clearance": 10.0}


@pytest.fixture(scope="module")
def ridge_world() -> World:
    return World(Terrain.hills(HILLS), RIDGE_RADARS, BOUNDS)


@pytest.fixture(scope="module")
def ridge_filter(ridge_world: World) -> SafetyFilter:
    return SafetyFilter.from_config(ridge_world, PARAMS, MISSION)


def flat_world(radars: list[Radar], bounds: list[list[float]] | None = None) -> World:
    return World(Terrain.flat(0.0), radars, bounds or [[-2000.0, 2000.0], [-2000.0, 2000.0], [0.0, 400.0]])


def fly_double_integrator(
    filt: SafetyFilter | None,
    start: np.ndarray,
    velocity: np.ndarray,
    duration: float,
    *,
    dt: float = 0.01,
    disturbance: np.ndarray | None = None,
) -> np.ndarray:
    """Track the line start + velocity t with a PD law on p'' = v (+ d), filtered; return positions (n, 3)."""
    p, v = start.astype(float).copy(), velocity.astype(float).copy()
    d = np.zeros(3) if disturbance is None else disturbance
    out = np.empty((int(duration / dt), 3))
    for k in range(len(out)):
        t = k * dt
        v_nom = 1.0 * (start + velocity * t - p) + 2.0 * (velocity - v)
        a = v_nom if filt is None else filt.filter(t, p, v, v_nom)[0]
        v = v + (a + d) * dt
        p = p + v * dt
        out[k] = p
    return out


# ---- barrier calculus: h'' = G . a + c, checked against the world's own functions ---------------------


def second_derivative(
    fn, p: np.ndarray, v: np.ndarray, a: np.ndarray, dt: float = 1e-3
) -> tuple[float, float]:
    """(h', h'') of t -> fn(p + v t + a t^2 / 2) at t = 0 by central differences."""
    h = [float(fn(p + v * t + 0.5 * a * t * t)) for t in (-dt, 0.0, dt)]
    return (h[2] - h[0]) / (2 * dt), (h[2] - 2 * h[1] + h[0]) / (dt * dt)


def test_sphere_barrier_terms_match_the_world_distance(ridge_world: World):
    filt = SafetyFilter.from_config(ridge_world, PARAMS, {**MISSION, "terrain_masking": False})
    rng = np.random.default_rng(0)
    radar = ridge_world.radars[2]
    for _ in range(20):
        p = radar.antenna + rng.normal(size=3) * 150.0
        v, a = rng.normal(size=3) * 6.0, rng.normal(size=3) * 3.0
        h, gx, gy, gz, hd, c = filt.barrier_terms(p, v)["R3"]
        exact = lambda q: np.linalg.norm(q - radar.antenna) - radar.coverage_radius - 10.0  # noqa: E731
        assert h == pytest.approx(exact(p), abs=1e-9)
        hd_fd, hdd_fd = second_derivative(exact, p, v, a)
        assert hd == pytest.approx(hd_fd, abs=1e-5)
        assert gx * a[0] + gy * a[1] + gz * a[2] + c == pytest.approx(hdd_fd, abs=1e-3)


def test_terrain_barrier_terms_match_the_terrain(ridge_world: World, ridge_filter: SafetyFilter):
    rng = np.random.default_rng(1)
    err = ridge_filter.terrain_model.error
    assert 0.0 < err < 0.05  # hills sampled every 2 m
    for _ in range(30):
        x, y = rng.uniform(50.0, 950.0, 2)
        p = np.array([x, y, float(ridge_world.terrain.height(x, y)) + 30.0])
        v, a = rng.normal(size=3) * 6.0, rng.normal(size=3) * 2.0
        h, gx, gy, gz, hd, c = ridge_filter.barrier_terms(p, v)["terrain"]
        exact = lambda q: q[2] - ridge_world.terrain.height(q[0], q[1]) - 10.0 - err  # noqa: E731
        assert h == pytest.approx(exact(p), abs=err + 1e-9)
        hd_fd, hdd_fd = second_derivative(exact, p, v, a, dt=0.05)
        assert hd == pytest.approx(hd_fd, abs=0.02 * np.linalg.norm(v) + 1e-6)
        # the curvature comes from a gradient field interpolated over 2 m cells: close, not exact
        assert gx * a[0] + gy * a[1] + gz * a[2] + c == pytest.approx(hdd_fd, abs=0.05 + 0.01 * v @ v)


def test_qp_rows_are_the_ecbf_rows_of_the_barrier_terms(ridge_world: World, ridge_filter: SafetyFilter):
    """The filter's unrolled hot path builds exactly the rows of :meth:`barrier_terms` (a twin check)."""
    rng = np.random.default_rng(14)
    k1, k2 = ridge_filter.k1, ridge_filter.k2
    compared = 0
    for _ in range(300):
        x, y = rng.uniform(20, 980, 2)
        p = np.array([x, y, float(ridge_world.terrain.height(x, y)) + rng.uniform(12, 120)])
        v = rng.normal(size=3) * 6.0
        grad, lb, (n_radar, _n_terrain) = ridge_filter.constraint_rows(p, v)
        expected = []
        for name in ridge_filter._names:
            h, gx, gy, gz, hd, c = ridge_filter.barrier_terms(p, v)[name]
            norm = math.sqrt(gx * gx + gy * gy + gz * gz)
            expected.append((gx, gy, gz, -(k1 + k2) * hd - k1 * k2 * h - c + ridge_filter.robust * norm))
        for row in np.column_stack([grad, lb])[:n_radar]:
            assert min(np.max(np.abs(row - np.array(e))) for e in expected) < 1e-9
            compared += 1
    assert compared > 50


def test_wall_barrier_terms(ridge_filter: SafetyFilter):
    terms = ridge_filter.barrier_terms(np.array([10.0, 500.0, 190.0]), np.array([-3.0, 0.0, 2.0]))
    assert terms["x_min"] == (10.0, 1.0, 0.0, 0.0, -3.0, 0.0)
    assert terms["z_max"][0] == pytest.approx(10.0)
    assert terms["z_max"][4] == pytest.approx(-2.0)


def test_smooth_max_is_conservative_and_its_derivatives_are_right():
    rng = np.random.default_rng(2)
    k = 0.7
    for _ in range(200):
        a = tuple(rng.normal(size=6) * [5, 1, 1, 1, 3, 2])
        b = tuple(rng.normal(size=6) * [5, 1, 1, 1, 3, 2])
        h = smooth_max(a, b, k)
        top = max(a[0], b[0])
        assert top - math.log(2.0) / k - 1e-12 <= h[0] <= top + 1e-12
        wa = 1.0 / (1.0 + math.exp(-k * (a[0] - b[0])))
        assert h[1:4] == pytest.approx(tuple(wa * np.array(a[1:4]) + (1 - wa) * np.array(b[1:4])), abs=1e-12)
    # along paths h_a(t) = a0 + a1 t + a2 t^2 / 2 (h_b likewise):
    # d^2/dt^2 LSE = w_a a2 + w_b b2 + k w_a w_b (a1 - b1)^2
    ha, hb = (1.0, -2.0, 0.5), (0.5, 1.0, -1.0)

    def lse(t: float) -> float:
        at = (ha[0] + ha[1] * t + 0.5 * ha[2] * t * t, 0, 0, 0, 0, 0)
        bt = (hb[0] + hb[1] * t + 0.5 * hb[2] * t * t, 0, 0, 0, 0, 0)
        return smooth_max(at, bt, k)[0]

    dt = 1e-4
    fd = (lse(dt) - 2 * lse(0.0) + lse(-dt)) / dt**2
    term = smooth_max((ha[0], 0, 0, 0, ha[1], ha[2]), (hb[0], 0, 0, 0, hb[1], hb[2]), k)
    assert term[5] == pytest.approx(fd, rel=1e-4)


# ---- surfaces ---------------------------------------------------------------------------------------


def test_grid_terrain_is_reproduced_exactly():
    rng = np.random.default_rng(3)
    terrain = Terrain.from_grid(rng.uniform(0.0, 50.0, (40, 60)), 10.0, origin=(-5.0, 7.0))
    surface = terrain_surface(terrain, np.array(BOUNDS))
    assert surface.error == 0.0
    for x, y in rng.uniform(0.0, 380.0, (100, 2)):
        assert surface.evaluate(x, y, 0.0, 0.0)[0] == pytest.approx(float(terrain.height(x, y)), abs=1e-9)


def test_shadow_surface_follows_the_horizon_table(ridge_world: World):
    radar = ridge_world.radars[1]
    surface = shadow_surface(radar, ridge_world.terrain, ridge_world.bounds, 300.0)
    assert isinstance(surface, GridSurface)
    assert surface.error < 0.5
    rng = np.random.default_rng(4)
    pts = radar.antenna[:2] + rng.uniform(-290.0, 290.0, (300, 2))
    pts = pts[np.hypot(*(pts - radar.antenna[:2]).T) > 15.0]
    exact = radar.horizon.mask_height(pts[:, 0], pts[:, 1])
    approx = np.array([surface.evaluate(x, y, 0.0, 0.0)[0] for x, y in pts])
    assert np.max(np.abs(approx - exact)) <= surface.error + 1e-9
    # outside the grid and at the antenna's foot: no shadow (the safe side)
    assert surface.evaluate(radar.x + 400.0, radar.y, 0.0, 0.0)[0] == NO_SHADOW_Z
    assert surface.evaluate(radar.x + 1.0, radar.y, 0.0, 0.0)[0] == NO_SHADOW_Z


def test_upper_bound_never_undercuts_the_surface(ridge_world: World):
    radar = ridge_world.radars[1]
    surface = shadow_surface(radar, ridge_world.terrain, ridge_world.bounds, 300.0)
    rng = np.random.default_rng(11)
    for x, y in radar.antenna[:2] + rng.uniform(-320.0, 320.0, (2000, 2)):
        assert surface.upper_bound(x, y) >= surface.evaluate(x, y, 0.0, 0.0)[0]


def test_shadow_shortcut_equals_the_full_smooth_max(ridge_world: World, ridge_filter: SafetyFilter):
    from radarfly.control.cbf.barriers import shadow_term, sphere_term

    rng = np.random.default_rng(12)
    k = ridge_filter.config.smooth_max_sharpness
    for radar in ridge_filter._radar_data:
        if radar[2] is None:
            continue
        for _ in range(200):
            p = np.array(radar[0]) + rng.uniform(-350.0, 350.0, 3) * [1, 1, 0.3]
            p[2] = max(p[2], float(ridge_world.terrain.height(p[0], p[1])) + 15.0)
            v = rng.normal(size=3) * 5.0
            state = (*p.tolist(), *v.tolist())
            full = smooth_max(sphere_term(radar[0], radar[1], *state), shadow_term(radar[2], 5.0, *state), k)
            np.testing.assert_allclose(ridge_filter._radar_term(radar, *state), full, rtol=0, atol=1e-9)


def test_flat_ground_has_no_shadow():
    world = flat_world([Radar("R", 0.0, 0.0, 200.0)])
    assert shadow_surface(world.radars[0], world.terrain, world.bounds, 300.0, floor=5.0) is None
    assert SafetyFilter.from_config(world, PARAMS, MISSION).shadows == [None]


# ---- the limit polytope -----------------------------------------------------------------------------


def test_limit_polytope_is_inside_the_tilt_and_thrust_limits():
    cfg = {"tilt_max_deg": 30.0, "thrust_max_fraction": 0.8}
    filt = SafetyFilter.from_config(flat_world([]), PARAMS, cfg)
    lim: AccelerationLimits = filt.limits
    u1_max = PARAMS.input_bounds()[1][0]
    rng = np.random.default_rng(5)
    inside = 0
    for v in rng.uniform(-25.0, 25.0, (20000, 3)):
        if lim.contains(v):
            inside += 1
            lift = np.array([v[0], v[1], v[2] + PARAMS.g])
            assert math.degrees(math.atan2(math.hypot(v[0], v[1]), lift[2])) <= 30.0 + 1e-9
            assert PARAMS.mass * np.linalg.norm(lift) <= 0.8 * u1_max + 1e-9
        clipped = lim.clip(v)
        assert lim.contains(clipped, tol=1e-9)
    assert inside > 500


# ---- the QP -------------------------------------------------------------------------------------------


def cvxpy_solution(filt: SafetyFilter, p: np.ndarray, v: np.ndarray, v_nom: np.ndarray) -> np.ndarray:
    """The filter's QP written independently: min |v - v_target|^2 s.t. the rows and the limit polytope."""
    grad, lb, _ = filt.constraint_rows(p, v)
    lim = filt.limits
    target = v_nom if lim.contains(v_nom) else lim.clip(v_nom)
    x = cp.Variable(3)
    cons = [grad @ x >= lb, lim.rows @ x <= lim.rhs, x[2] >= lim.v3_min, x[2] <= lim.v3_max]
    cp.Problem(cp.Minimize(cp.sum_squares(x - target)), cons).solve(solver=cp.CLARABEL)
    return np.asarray(x.value)


def test_qp_solution_matches_cvxpy(ridge_world: World, ridge_filter: SafetyFilter):
    rng = np.random.default_rng(6)
    checked = 0
    while checked < 40:
        radar = ridge_world.radars[rng.integers(5)]
        direction = rng.normal(size=3)
        direction[2] = abs(direction[2])
        distance = radar.coverage_radius + rng.uniform(12, 30)
        p = radar.antenna + direction / np.linalg.norm(direction) * distance
        if not (0 < p[0] < 1000 and 0 < p[1] < 1000 and ridge_world.clearance(p) > 25 and p[2] < 180):
            continue
        v = -(p - radar.antenna) / np.linalg.norm(p - radar.antenna) * rng.uniform(2, 10)
        v_nom = rng.normal(size=3) * 4.0
        out, info = ridge_filter.filter(0.0, p, v, v_nom)
        if not info["active"] or info["infeasible"]:
            continue
        np.testing.assert_allclose(out, cvxpy_solution(ridge_filter, p, v, v_nom), atol=1e-5)
        checked += 1


def test_dropped_wall_rows_could_not_have_bound():
    world = flat_world([Radar("R", 0.0, 0.0, 50.0)], bounds=[[-300.0, 300.0], [-300.0, 300.0], [0.0, 200.0]])
    filt = SafetyFilter.from_config(world, PARAMS, {**MISSION, "accel_error_bound": 0.5})
    lim = filt.limits
    rng = np.random.default_rng(13)
    checked = 0
    for _ in range(60):
        p = np.array([*rng.uniform(-300.0, 300.0, 2), rng.uniform(15.0, 200.0)])
        p[rng.integers(2)] = rng.choice([-1.0, 1.0]) * rng.uniform(240.0, 300.0)  # near a wall
        v, v_nom = rng.normal(size=3) * 6.0, rng.normal(size=3) * 6.0
        out, info = filt.filter(0.0, p, v, v_nom)
        grad, lb, _ = filt.constraint_rows(p, v)
        walls, wall_lb = [], []
        for axis in range(3):  # all six wall rows, written independently: h'' + 2 h' + h >= 0.5
            lo, hi = world.bounds[axis]
            for sign, h in ((1.0, p[axis] - lo), (-1.0, hi - p[axis])):
                walls.append(np.eye(3)[axis] * sign)
                wall_lb.append(-2.0 * sign * v[axis] - h + 0.5)
        target = v_nom if lim.contains(v_nom) else lim.clip(v_nom)
        x = cp.Variable(3)
        cons = [np.array(walls) @ x >= np.array(wall_lb), lim.rows @ x <= lim.rhs]
        cons += [x[2] >= lim.v3_min, x[2] <= lim.v3_max]
        if len(lb):
            cons.append(grad @ x >= lb)
        problem = cp.Problem(cp.Minimize(cp.sum_squares(x - target)), cons)
        problem.solve(solver=cp.CLARABEL)
        assert (problem.status == cp.OPTIMAL) != info["infeasible"]
        if info["infeasible"]:
            continue
        checked += 1
        if info["active"]:
            np.testing.assert_allclose(out, x.value, atol=1e-5)
        else:
            assert np.all(np.array(walls) @ out >= np.array(wall_lb) - 1e-9)
    assert checked > 40


def test_output_satisfies_every_row_and_the_limits(ridge_world: World, ridge_filter: SafetyFilter):
    rng = np.random.default_rng(7)
    for _ in range(300):
        x, y = rng.uniform(20, 980, 2)
        p = np.array([x, y, float(ridge_world.terrain.height(x, y)) + rng.uniform(12, 100)])
        v, v_nom = rng.normal(size=3) * 5.0, rng.normal(size=3) * 6.0
        out, info = ridge_filter.filter(0.0, p, v, v_nom)
        grad, lb, _ = ridge_filter.constraint_rows(p, v)
        if not info["infeasible"]:
            assert np.all(grad @ out >= lb - 1e-6)
        if info["active"]:
            assert ridge_filter.limits.contains(out, tol=1e-6)


# ---- the exact fast path ------------------------------------------------------------------------------


def test_no_radar_near_returns_v_nom_bitwise():
    world = flat_world([Radar("R", 0.0, 0.0, 200.0)])
    filt = SafetyFilter.from_config(world, PARAMS, MISSION)
    rng = np.random.default_rng(8)
    for _ in range(500):
        p = np.array([rng.uniform(600, 1500), rng.uniform(-1500, 1500), rng.uniform(60, 300)])
        v = rng.normal(size=3) * 3.0
        v_nom = rng.normal(size=3) * 8.0  # inside or outside the limits: nothing can bind, so untouched
        out, info = filt.filter(0.0, p, v, v_nom)
        assert out is v_nom and out.tobytes() == v_nom.tobytes()
        assert not info["active"] and info["n_radars"] == 0


def test_satisfied_rows_leave_v_nom_bitwise():
    world = flat_world([Radar("R", 0.0, 0.0, 200.0)])
    filt = SafetyFilter.from_config(world, PARAMS, MISSION)
    p = world.radars[0].antenna + np.array([0.0, 222.0, 40.0])  # 15.6 m outside the keep-out sphere
    v = np.array([0.0, -1.0, 0.0])  # closing slowly
    v_nom = np.array([0.3, 0.5, -0.2])
    out, info = filt.filter(0.0, p, v, v_nom)
    assert info["n_radars"] == 1 and not info["active"]  # the radar row is in, and satisfied
    assert out is v_nom


def test_lookahead_drops_only_rows_that_cannot_bind():
    rng = np.random.default_rng(9)
    radars = [Radar(f"R{i}", *rng.uniform(-1500, 1500, 2), rng.uniform(40, 150)) for i in range(100)]
    world = flat_world(radars)
    auto = SafetyFilter.from_config(world, PARAMS, MISSION)
    everything = SafetyFilter.from_config(world, PARAMS, {**MISSION, "lookahead": 1.0e5})
    differing = 0
    for k in range(400):
        p = np.array([*rng.uniform(-1500, 1500, 2), rng.uniform(20, 150)])
        v, v_nom = rng.normal(size=3) * 6.0, rng.normal(size=3) * 6.0
        # half the states with a disturbance estimate (rows shifted by G . d_hat, the look-ahead grown by it)
        d_hat = tuple(rng.normal(size=3) * 2.0) if k % 2 else (0.0, 0.0, 0.0)
        for filt in (auto, everything):
            filt._d, filt._d_norm = d_hat, float(np.linalg.norm(d_hat))
        a, ia = auto._filter(v_nom, *p.tolist(), *v.tolist())
        b, ib = everything._filter(v_nom, *p.tolist(), *v.tolist())
        np.testing.assert_allclose(a, b, atol=1e-9)
        assert ia["n_radars"] == ib["n_radars"]
        reach = auto.lookahead(float(np.linalg.norm(v)), auto._d_norm)
        differing += len(auto._candidates(*p.tolist(), reach)) < len(radars)
    assert differing == 400  # the look-ahead kept most radars out of every step


def test_candidate_cache_never_misses_a_near_radar():
    rng = np.random.default_rng(10)
    radars = [Radar(f"R{i}", *rng.uniform(-800, 800, 2), rng.uniform(40, 120)) for i in range(60)]
    filt = SafetyFilter.from_config(flat_world(radars), PARAMS, {**MISSION, "refresh_distance": 30.0})
    p, v = np.array([-900.0, -900.0, 60.0]), np.array([9.0, 8.0, 0.0])
    antennas = np.array([r.antenna for r in filt.world.radars])
    radii = np.array([r.coverage_radius for r in radars]) + 10.0
    for _ in range(2000):
        p = p + v * 0.1
        reach = filt.lookahead(float(np.linalg.norm(v)))
        cached = {a for a, _rho, _s in filt._candidates(*p.tolist(), reach)}
        near = np.flatnonzero(np.linalg.norm(antennas - p, axis=1) - radii < reach)
        assert all(tuple(antennas[i]) in cached for i in near)


# ---- closed loop on the double integrator ---------------------------------------------------------------


def test_double_integrator_through_a_sphere_stays_out_and_would_enter_without():
    world = flat_world([Radar("R", 0.0, 0.0, 200.0)])
    filt = SafetyFilter.from_config(world, PARAMS, {**MISSION, "accel_error_bound": 0.0})
    start, velocity = np.array([-300.0, 20.0, 50.0]), np.array([8.0, 0.0, 0.0])
    antenna = world.radars[0].antenna
    flown = fly_double_integrator(filt, start, velocity, 60.0)
    free = fly_double_integrator(None, start, velocity, 60.0)
    keep_out = np.linalg.norm(flown - antenna, axis=1) - 210.0
    assert keep_out.min() >= -0.05  # the exponential CBF on its own model: invariant up to the 10 ms sampling
    assert not world.detected(flown).any()
    assert world.detected(free).any()


def test_robust_term_absorbs_a_bounded_push_towards_the_radar():
    world = flat_world([Radar("R", 0.0, 0.0, 200.0)])
    start, velocity = np.array([-300.0, 0.0, 50.0]), np.array([6.0, 0.0, 0.0])
    push = np.array([1.0, 0.0, 0.0])  # an unmodelled 1 m/s^2 towards the radar
    antenna = world.radars[0].antenna
    no_obs = {**MISSION, "disturbance_observer": False}
    plain = SafetyFilter.from_config(world, PARAMS, {**no_obs, "accel_error_bound": 0.0})
    robust = SafetyFilter.from_config(world, PARAMS, {**no_obs, "accel_error_bound": 1.0})
    observed = SafetyFilter.from_config(world, PARAMS, {**MISSION, "accel_error_bound": 0.0})
    h_plain = fly_double_integrator(plain, start, velocity, 80.0, disturbance=push) - antenna
    h_robust = fly_double_integrator(robust, start, velocity, 80.0, disturbance=push) - antenna
    h_observed = fly_double_integrator(observed, start, velocity, 80.0, disturbance=push) - antenna
    assert np.linalg.norm(h_plain, axis=1).min() - 210.0 < -0.5  # eaten into the margin: k1 k2 h = -1 at rest
    assert np.linalg.norm(h_robust, axis=1).min() - 210.0 >= -0.05
    # the observer estimates the push (long before the sphere is reached): no robust term needed for it
    assert np.linalg.norm(h_observed, axis=1).min() - 210.0 >= -0.05
    np.testing.assert_allclose(observed.disturbance_estimate, push, atol=1e-6)


def test_observer_estimates_a_constant_disturbance_and_ignores_isolated_calls():
    world = flat_world([Radar("far", 1900.0, 1900.0, 20.0)])
    filt = SafetyFilter.from_config(world, PARAMS, MISSION)
    d = np.array([0.4, -0.3, -1.6])
    fly_double_integrator(filt, np.array([0.0, 0.0, 100.0]), np.array([3.0, 1.0, 0.0]), 3.0, disturbance=d)
    # first-order low pass, tau = 1 s: after 3 s the error is e^-3 of d, to the Euler step's discretisation
    np.testing.assert_allclose(filt.disturbance_estimate, d * (1.0 - (1.0 / 1.01) ** 299), rtol=1e-9)
    fly_double_integrator(filt, np.array([0.0, 0.0, 100.0]), np.array([3.0, 1.0, 0.0]), 10.0, disturbance=d)
    np.testing.assert_allclose(filt.disturbance_estimate, d, atol=1e-4)
    before = filt.disturbance_estimate
    filt.filter(0.0, np.zeros(3) + 50.0, np.array([100.0, 0.0, 0.0]), np.zeros(3))  # time went back: held
    assert filt.disturbance_estimate == before
    filt.reset()
    assert filt.disturbance_estimate == (0.0, 0.0, 0.0)
    big = SafetyFilter.from_config(world, PARAMS, {**MISSION, "observer_bound": 1.0})
    fly_double_integrator(big, np.array([0.0, 0.0, 100.0]), np.array([3.0, 1.0, 0.0]), 10.0, disturbance=d)
    assert np.linalg.norm(big.disturbance_estimate) == pytest.approx(1.0)  # clipped to the bound


# ---- infeasibility and bad input: never crash -----------------------------------------------------------


def test_conflicting_rows_are_softened_radar_first_and_counted():
    world = flat_world([Radar("R", 0.0, 0.0, 200.0)])
    filt = SafetyFilter.from_config(world, PARAMS, MISSION)
    antenna = world.radars[0].antenna
    # 1 m outside the keep-out sphere, diving at it at 25 m/s and falling at 20 m/s 15 m above the ground
    p = antenna + np.array([211.0, 0.0, 0.0])
    p[2] = 15.0
    out, info = filt.filter(0.0, p, np.array([-25.0, 0.0, -20.0]), np.zeros(3))
    assert info["infeasible"] and info["active"]
    assert info["slack_radar"] > 0.0 and info["slack_terrain"] > 0.0
    assert info["slack_terrain"] < info["slack_radar"]  # the terrain softens last
    assert filt.limits.contains(out, tol=1e-6)
    assert filt.stats["slack_steps"] == 1
    assert filt.stats["max_radar_slack"] == pytest.approx(info["slack_radar"])


def test_non_finite_input_gives_a_clipped_command():
    filt = SafetyFilter.from_config(flat_world([Radar("R", 0.0, 0.0, 200.0)]), PARAMS, MISSION)
    out, info = filt.filter(0.0, np.array([np.nan, 0.0, 50.0]), np.zeros(3), np.array([1.0, 0.0, 0.0]))
    assert info["infeasible"] and np.all(np.isfinite(out)) and filt.limits.contains(out)
    out, info = filt.filter(0.0, np.zeros(3) + 500.0, np.zeros(3), np.array([np.inf, 0.0, 0.0]))
    assert np.all(np.isfinite(out)) and filt.stats["infeasible_steps"] == 2


# ---- configuration --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("key", "value", "field"),
    [
        ("rate_hz", 1.0, "controller.cbf.rate_hz"),
        ("rate", -1.0, "controller.cbf.rate"),
        ("rate", "fast", "controller.cbf.rate"),
        ("k1", 0.0, "controller.cbf.k1"),
        ("accel_error_bound", math.nan, "controller.cbf.accel_error_bound"),
        ("terrain_masking", 1, "controller.cbf.terrain_masking"),
        ("lookahead", "far", "controller.cbf.lookahead"),
        ("tilt_facets", 8.5, "controller.cbf.tilt_facets"),
        ("margin", True, "controller.cbf.margin"),
    ],
)
def test_bad_config_names_the_key(key: str, value: object, field: str):
    with pytest.raises(ScenarioError) as err:
        CBFConfig.from_dict({key: value})
    assert err.value.field == field


def test_impossible_thrust_limits_are_a_scenario_error():
    with pytest.raises(ScenarioError) as err:
        SafetyFilter.from_config(flat_world([]), PARAMS, {"thrust_max_fraction": 0.2})
    assert err.value.field == "controller.cbf.thrust_max_fraction"


def test_gains_from_rate_or_explicit():
    assert CBFConfig.from_dict({"rate": 2.0}).gains == (2.0, 2.0)
    assert CBFConfig.from_dict({"rate": 2.0, "k1": 1.0, "k2": 3.0}).gains == (1.0, 3.0)


def test_disabled_filter_passes_everything_through():
    filt = SafetyFilter.from_config(flat_world([Radar("R", 0.0, 0.0, 200.0)]), PARAMS, {"enabled": False})
    v_nom = np.array([100.0, 0.0, 0.0])
    assert filt.filter(0.0, np.array([0.0, 0.0, 50.0]), np.zeros(3), v_nom)[0] is v_nom


def test_slack_qp_matches_cvxpy():
    """FilterQP's relaxation against the same problem written independently (one slack per row group)."""
    limits = acceleration_limits(PARAMS, CBFConfig())
    weights = (100.0, 1000.0, 10.0)  # radar, terrain, bounds/speed (moderate: a well-conditioned check)
    qp = FilterQP(limits, weights)
    rng = np.random.default_rng(3)
    for _ in range(10):
        # x >= 30 (radar: beyond the tilt limit), z >= 1 (terrain), x <= -5 (a wall): they conflict
        rows = [1.0, 0.0, 0.0, 30.0, 0.0, 0.0, 1.0, 1.0, -1.0, rng.uniform(-0.3, 0.3), 0.0, 5.0]
        target = rng.normal(size=3)
        v, flag, slacks = qp.solve(target, rows, (1, 1))
        assert v is not None and slacks is not None and flag > 0
        g = np.array(rows).reshape(-1, 4)
        x, s = cp.Variable(3), cp.Variable(3, nonneg=True)
        cons = [
            g[0, :3] @ x + s[0] >= g[0, 3],
            g[1, :3] @ x + s[1] >= g[1, 3],
            g[2, :3] @ x + s[2] >= g[2, 3],
            limits.rows @ x <= limits.rhs,
            x[2] >= limits.v3_min,
            x[2] <= limits.v3_max,
        ]
        cost = cp.sum_squares(x - target) + sum(w * cp.square(s[i]) for i, w in enumerate(weights))
        best = cp.Problem(cp.Minimize(cost), cons).solve(solver=cp.CLARABEL)
        np.testing.assert_allclose(v, x.value, atol=1e-5)
        # the slacks to the interior-point solver's accuracy (its objective is ~1e4 here), the cost exactly
        np.testing.assert_allclose(slacks, s.value, atol=1e-3)
        ours = float(
            np.sum((v - target) ** 2) + sum(w * sl * sl for w, sl in zip(weights, slacks, strict=True))
        )
        assert ours == pytest.approx(best, rel=1e-7)
    # a feasible problem is solved without slacks, to the clipped-target projection
    v, flag, slacks = qp.solve(np.array([0.0, 0.0, 0.0]), [1.0, 0.0, 0.0, 1.0], (1, 0))
    assert slacks is None and v is not None
    np.testing.assert_allclose(v, [1.0, 0.0, 0.0], atol=1e-9)


def test_config_validates_when_built_directly():
    with pytest.raises(ScenarioError) as err:
        CBFConfig(rate=-1.0)
    assert err.value.field == "controller.cbf.rate"
    with pytest.raises(ScenarioError) as err:
        CBFConfig(margin="10 m")  # type: ignore[arg-type]
    assert err.value.field == "controller.cbf.margin"
    cfg = CBFConfig(margin=5, tilt_facets=12)
    assert type(cfg.margin) is float and cfg.margin == 5.0 and cfg.tilt_facets == 12
    assert CBFConfig(k1=None).gains == (1.0, 1.0)  # None: derived from rate
    assert CBFConfig.from_dict({"margin": 5}) == cfg.__class__(margin=5.0)
