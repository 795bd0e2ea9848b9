"""Many flights in lockstep (``rf.fly_many``, :mod:`radarfly.sim.batch`, :mod:`radarfly.control.batch`).

The single-flight code is the specification: the batched plant is checked against ``Quadrotor.step`` on
random states and inputs, the array PID and LQR against the single controllers step by step, and
``fly_many`` against ``rf.fly`` flown one by one, with every disturbance on.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import radarfly as rf
from radarfly.control import batch_kernel as control_kernel
from radarfly.control import make_controller
from radarfly.control.batch import BatchLQR, BatchPID, batched_controller, stack_references, stack_states
from radarfly.control.batch_cascade import BatchCascade, batched_cascade
from radarfly.control.mpc import batch_kernel as mpc_kernel
from radarfly.control.mpc.batch import BatchAttitudeMPC
from radarfly.interfaces import Command, Reference
from radarfly.scenario import DisturbanceConfig
from radarfly.sim import batch_kernel
from radarfly.sim.batch import BatchPlant, FlightSpec, simulate_many
from radarfly.sim.batch_inputs import StepInputs
from radarfly.sim.disturbance import DisturbanceModel
from radarfly.sim.loop import _ReferenceFeed
from radarfly.sim.references import Helix
from radarfly.vehicle import ExternalInput, Quadrotor, QuadState, VehicleParams
from tests.disturbances import ALL_ON

ROOT = Path(__file__).resolve().parents[1]
COLUMNS = (
    "t", "pos", "vel", "euler", "omega", "ref_pos", "ref_vel", "ref_yaw", "euler_ref", "thrust", "moments",
    "motor_speeds", "cbf_active", "cbf_slack", "exposure", "detected", "radar_margin", "terrain_clearance",
)  # fmt: skip
WALL = {"wall_time_s", "realtime_factor", "step_time_median_us", "step_time_p99_us", "step_time_max_us"}


def disturbed(scn: rf.Scenario, **extra: Any) -> rf.Scenario:
    return scn.model_copy(update={"disturbance": DisturbanceConfig(**{**ALL_ON, **extra})})


@pytest.fixture(scope="module")
def open_scn() -> rf.Scenario:
    return disturbed(rf.load_scenario(ROOT / "scenarios" / "open.toml"))


def assert_equal_flights(a: rf.FlightResult, b: rf.FlightResult, tol: float = 1e-9) -> None:
    assert a.status == b.status
    assert len(a.log) == len(b.log) > 0
    for c in COLUMNS:
        x, y = getattr(a.log, c).astype(float), getattr(b.log, c).astype(float)
        np.testing.assert_allclose(x, y, rtol=0.0, atol=tol, err_msg=c)
    for k, v in b.metrics.items():
        if k not in WALL and not k.startswith("step_time"):
            assert a.metrics[k] == pytest.approx(v, rel=1e-9, abs=1e-9, nan_ok=True), k


# --- the batched plant ------------------------------------------------------------------------------------


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
@pytest.mark.parametrize("lag", [0.0, 0.03])
def test_the_batched_plant_equals_quadrotor_step(integrator: str, lag: float) -> None:
    rng = np.random.default_rng(5)
    b, h = 7, 0.004
    params = [
        VehicleParams(motor_tau=lag, frame="x" if i % 2 else "+").scaled(1.0 + 0.1 * i, 1.0 - 0.05 * i)
        for i in range(b)
    ]
    states = [
        QuadState(
            pos=rng.normal(0, 5, 3),
            vel=rng.normal(0, 2, 3),
            euler=rng.normal(0, 0.4, 3),
            omega=rng.normal(0, 1, 3),
            motor_speeds=rng.uniform(200, 800, 4) if lag else None,
        )
        for _ in range(b)
    ]
    plant = BatchPlant(params, integrator, states, 1, h)
    ext = ExternalInput()
    for _ in range(5):
        w = rng.uniform(50.0, 1000.0, (b, 4))  # below and above the motor bounds too: the clamp
        plant.sub_step(w, np.zeros((b, 9)))
        for i in range(b):
            states[i] = Quadrotor(params[i], integrator).step(states[i], w[i], h, ext)  # type: ignore[arg-type]
            np.testing.assert_allclose(plant.x[i], states[i].as_vector(), rtol=0.0, atol=1e-12)
            if lag:
                np.testing.assert_allclose(plant.motors[i], states[i].motor_speeds, rtol=0, atol=1e-12)  # type: ignore[index]


def test_the_batched_plant_takes_the_disturbance_as_the_single_one() -> None:
    rng = np.random.default_rng(2)
    p = VehicleParams()
    s = QuadState(pos=np.zeros(3), vel=rng.normal(0, 2, 3), euler=rng.normal(0, 0.3, 3), omega=np.zeros(3))
    ext = ExternalInput(force=(0.3, -0.2, 0.1), wind=(3.0, -1.0, 0.5), drag=(0.2, 0.25, 0.3))
    plant = BatchPlant([p], "rk4", [s], 1, 0.005)
    w = np.full((1, 4), p.hover_speed * 1.01)
    plant.sub_step(w, np.array([[*ext.force, *ext.wind, *ext.drag]]))
    nxt = Quadrotor(p).step(s, w[0], 0.005, ext)
    np.testing.assert_allclose(plant.x[0], nxt.as_vector(), rtol=0.0, atol=1e-12)


# --- the array PID and LQR --------------------------------------------------------------------------------


@pytest.mark.parametrize(("name", "compiled"), [("pid", False), ("pid", True), ("lqr", False), ("lqr", True)])
def test_array_baselines_equal_the_single_controllers_step_by_step(name: str, compiled: bool) -> None:
    if compiled and not control_kernel.AVAILABLE:
        pytest.skip("numba (the 'fast' extra) is not installed")
    rng = np.random.default_rng(11)
    p = VehicleParams(motor_tau=0.02 if compiled else 0.0)  # the compiled LQR with its lag terms
    ctrls = [make_controller(name, p.scaled(1.0 + 0.05 * i)) for i in range(5)]
    singles = [make_controller(name, p.scaled(1.0 + 0.05 * i)) for i in range(5)]
    batch = batched_controller(ctrls)
    assert isinstance(batch, BatchPID if name == "pid" else BatchLQR)
    batch.compiled = compiled
    for k in range(12):
        t = k * ctrls[0].dt
        meas = [
            QuadState(rng.normal(0, 3, 3), rng.normal(0, 2, 3), rng.normal(0, 0.3, 3), rng.normal(0, 1, 3))
            for _ in ctrls
        ]
        refs = [
            Reference(
                rng.normal(0, 3, 3), rng.normal(0, 2, 3), rng.normal(0, 2, 3), rng.normal(), rng.normal()
            )
            for _ in ctrls
        ]
        out = batch.step(t, meas, refs)
        for i, c in enumerate(singles):
            cmd: Command = c.step(t, meas[i], refs[i])
            got = out.command(i)
            assert got.thrust == pytest.approx(cmd.thrust, rel=0.0, abs=1e-12)
            np.testing.assert_allclose(got.moments, cmd.moments, rtol=0.0, atol=1e-12)
            np.testing.assert_allclose(got.motor_speeds, cmd.motor_speeds, rtol=0.0, atol=1e-12)
            np.testing.assert_allclose(got.info.euler_ref, cmd.info.euler_ref, rtol=0.0, atol=1e-12)
            assert type(got.info) is type(cmd.info)  # the same telemetry record as the single controller


def test_a_delay_compensated_baseline_has_no_array_form() -> None:
    p = VehicleParams(input_delay=0.02)
    assert batched_controller([make_controller("pid", p), make_controller("pid", p)]) is None


# --- fly_many against rf.fly one by one -----------------------------------------------------------------


@pytest.mark.parametrize("name", ["pid", "lqr", "lpv-mpc-itasmc"])
def test_fly_many_equals_fly_on_a_disturbed_helix(name: str, open_scn: rf.Scenario) -> None:
    helix = Helix(duration=2.0)
    seeds = [0, 1, 2]
    many = rf.fly_many([open_scn] * 3, name, seeds=seeds, batch=2, trajectory=helix)
    for seed, res in zip(seeds, many, strict=True):
        assert res.ok and res.info["seed"] == seed
        assert_equal_flights(res, rf.fly(open_scn, name, seed, trajectory=helix))
    assert not np.array_equal(many[0].log.pos, many[1].log.pos)  # the seeds differ: different gusts


def test_flights_of_different_lengths_and_a_failing_one_stop_alone(open_scn: rf.Scenario) -> None:
    short = open_scn.model_copy(update={"sim": open_scn.sim.model_copy(update={"max_time_s": 1.0})})
    # noise far beyond what the controller can fly through: it tips over, the others fly on
    wild = disturbed(open_scn, noise_att_std=1.0, noise_rate_std=10.0)
    missions = [open_scn, short, wild, open_scn]
    helix = Helix(duration=2.5)
    many = rf.fly_many(missions, "pid", seeds=[3, 4, 5, 6], trajectory=helix)
    ones = [rf.fly(m, "pid", s, trajectory=helix) for m, s in zip(missions, [3, 4, 5, 6], strict=True)]
    assert [r.ok for r in many] == [True, True, False, True]
    assert len(many[1].log) == 100 < len(many[0].log) == 250
    assert len(many[2].log) < 250
    for a, b in zip(many, ones, strict=True):
        assert_equal_flights(a, b)


class _Raises:
    """A controller that raises at a set time (a minimal Controller: dt, reset, step)."""

    def __init__(self, inner: Any, t_fail: float) -> None:
        self.inner, self.dt, self.t_fail = inner, inner.dt, t_fail

    def reset(self) -> None:
        self.inner.reset()

    def step(self, t: float, state: QuadState, ref: Reference) -> Command:
        if t >= self.t_fail:
            raise RuntimeError("boom")
        return self.inner.step(t, state, ref)  # type: ignore[no-any-return]


def test_a_controller_exception_ends_its_flight_only() -> None:
    p = VehicleParams()
    specs = [
        FlightSpec(_Raises(make_controller("pid", p), t_fail), Helix(duration=1.0), p)
        for t_fail in (0.5, 99.0)
    ]
    a, b = simulate_many(specs)
    assert a.status == "controller error at t = 0.50 s: RuntimeError: boom" and len(a.log) == 50
    assert b.ok and len(b.log) == 100
    assert_equal_flights(b, rf.sim.simulate(make_controller("pid", p), Helix(duration=1.0), params=p))


def test_fly_many_checks_its_arguments(open_scn: rf.Scenario) -> None:
    with pytest.raises(TypeError, match="seeds"):
        rf.fly_many([open_scn, open_scn], "pid", seeds=[0])
    with pytest.raises(TypeError, match="seeds"):
        rf.fly_many([open_scn], "pid")
    with pytest.raises(ValueError, match="batch"):
        rf.fly_many([open_scn], "pid", seeds=[0], batch=0)


@pytest.fixture(scope="module")
def ridge() -> tuple[rf.Scenario, Any, Any]:
    scn = disturbed(rf.load_scenario(ROOT / "scenarios" / "ridge.toml"))
    world = rf.World.from_scenario(scn)
    return scn, world, rf.plan(scn, seed=0, world=world)


@pytest.mark.parametrize("name", ["pid", "lqr", "lpv-mpc-itasmc"])
def test_fly_many_equals_fly_on_a_planned_ridge_mission(name: str, ridge: tuple[Any, Any, Any]) -> None:
    scn, world, plan = ridge
    kw: dict[str, Any] = {"plan": plan, "world": world, "duration": 3.0}
    many = rf.fly_many([scn, scn], name, seeds=[0, 1], **kw)
    for seed, res in zip([0, 1], many, strict=True):
        assert res.info["safety_filter"]  # the CBF filter of each flight is in the loop
        assert_equal_flights(res, rf.fly(scn, name, seed, **kw))


# --- the compiled loops against the numpy arrays -----------------------------------------------------------


@pytest.mark.skipif(not batch_kernel.AVAILABLE, reason="numba (the 'fast' extra) is not installed")
@pytest.mark.parametrize(("lag", "delay"), [(0.0, 0.0), (0.03, 0.015)])
def test_the_compiled_plant_equals_the_array_plant(lag: float, delay: float) -> None:
    rng = np.random.default_rng(8)
    b = 5
    params = [VehicleParams(motor_tau=lag, input_delay=delay, frame="x" if i % 2 else "+") for i in range(b)]
    cfg = DisturbanceConfig(**ALL_ON)
    states = [QuadState(pos=rng.normal(0, 3, 3), euler=rng.normal(0, 0.2, 3)) for _ in range(b)]
    plants = []
    for compiled in (True, False):
        models = [DisturbanceModel.from_config(cfg, np.random.default_rng(i)) for i in range(b)]
        plant = BatchPlant(
            [m.plant_params(p) for m, p in zip(models, params, strict=True)], "rk4", states, 2, 0.005, models
        )
        plant.compiled = compiled
        plants.append(plant)
    for _ in range(30):
        w = rng.uniform(300.0, 900.0, (b, 4))
        for plant in plants:
            plant.advance(w)
    np.testing.assert_allclose(plants[0].x, plants[1].x, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(plants[0].gusts.gust, plants[1].gusts.gust, rtol=0.0, atol=1e-15)
    if lag:
        np.testing.assert_allclose(plants[0].motors, plants[1].motors, rtol=0.0, atol=1e-12)  # type: ignore[arg-type]


@pytest.mark.skipif(not mpc_kernel.AVAILABLE, reason="numba (the 'fast' extra) is not installed")
@pytest.mark.parametrize("tau", [0.0, 0.03])
def test_the_compiled_mpc_step_equals_the_array_step(tau: float) -> None:
    rng = np.random.default_rng(3)
    p = VehicleParams(motor_tau=tau)
    fast, arrays = (
        BatchAttitudeMPC([make_controller("lpv-mpc-itasmc", p).mpc for _ in range(6)]) for _ in "ab"
    )
    arrays.compiled = False
    for _ in range(20):
        e, w = rng.normal(0, 0.3, (6, 3)), rng.normal(0, 1, (6, 3))
        ref = (rng.normal(0, 0.3, 6), rng.normal(0, 0.3, 6), rng.normal(0, 3, 6))
        rate = np.where(rng.random(6) < 0.5, 0.0, rng.normal(0, 1, 6))
        thrust, big_omega = p.hover_thrust * rng.uniform(0.5, 1.5, 6), rng.normal(0, 50, 6)
        np.testing.assert_allclose(
            fast.step(e, w, ref, rate, thrust, big_omega), arrays.step(e, w, ref, rate, thrust, big_omega),
            rtol=0.0, atol=1e-12,
        )  # fmt: skip
    assert fast.qp_rows == arrays.qp_rows > 0  # the same rows had an active constraint (DAQP)


# --- the cascade as arrays ---------------------------------------------------------------------------------


@pytest.mark.parametrize("compiled", [True, False] if control_kernel.AVAILABLE else [False])
def test_the_array_cascade_equals_the_single_cascade_step_by_step(compiled: bool) -> None:
    rng = np.random.default_rng(21)
    p = VehicleParams(motor_tau=0.02)
    ctrls = [make_controller("lpv-mpc-itasmc", p.scaled(1.0 + 0.05 * i)) for i in range(4)]
    singles = [make_controller("lpv-mpc-itasmc", p.scaled(1.0 + 0.05 * i)) for i in range(4)]
    batch = batched_cascade(ctrls)
    assert isinstance(batch, BatchCascade)
    batch.compiled = batch.mpc.compiled = compiled
    for k in range(30):
        t = k * ctrls[0].dt
        meas = [
            QuadState(rng.normal(0, 1, 3), rng.normal(0, 1, 3), rng.normal(0, 0.1, 3), rng.normal(0, 0.5, 3),
                      rng.uniform(300, 700, 4) if k % 3 else None)
            for _ in ctrls
        ]  # fmt: skip
        refs = [
            Reference(
                rng.normal(0, 1, 3), rng.normal(0, 1, 3), rng.normal(0, 1, 3), rng.normal(), 0.3 * (k & 1)
            )
            for _ in ctrls
        ]
        motors = np.array([np.full(4, np.nan) if m.motor_speeds is None else m.motor_speeds for m in meas])
        out = batch.step_arrays(t, stack_states(meas), stack_references(refs), motors)
        for i, c in enumerate(singles):
            cmd = c.step(t, meas[i], refs[i])
            got = out.command(i)
            assert got.thrust == pytest.approx(cmd.thrust, rel=0.0, abs=1e-9)
            np.testing.assert_allclose(got.moments, cmd.moments, rtol=0.0, atol=1e-9)
            np.testing.assert_allclose(got.motor_speeds, cmd.motor_speeds, rtol=0.0, atol=1e-9)
            np.testing.assert_allclose(got.info.euler_ref, cmd.info.euler_ref, rtol=0.0, atol=1e-9)
    assert [c.qp_infeasible_steps for c in ctrls] == [c.qp_infeasible_steps for c in singles]


def with_vehicle(scn: rf.Scenario, **vehicle: Any) -> rf.Scenario:
    return scn.model_copy(update={"vehicle": scn.vehicle.model_copy(update=vehicle)})


@pytest.mark.parametrize(
    ("vehicle", "arrays"),
    [
        ({"motor_tau": 0.03}, True),
        ({"motor_tau": 0.03, "input_delay": 0.02}, True),
        ({"input_delay": 0.02}, True),
    ],
    ids=["motor-lag", "motor-lag-and-delay", "delay"],
)
def test_the_cascade_in_lockstep_equals_fly_with_lag_and_delay(
    vehicle: dict[str, float], arrays: bool, open_scn: rf.Scenario
) -> None:
    scn = with_vehicle(open_scn, **vehicle)
    helix = Helix(duration=2.0)
    flights = [rf.fly(scn, "lpv-mpc-itasmc", s, trajectory=helix) for s in (0, 1)]
    ctrls = [make_controller("lpv-mpc-itasmc", VehicleParams(**vehicle)) for _ in "ab"]
    assert (batched_cascade(ctrls) is not None) is arrays
    many = rf.fly_many([scn, scn], "lpv-mpc-itasmc", seeds=[0, 1], trajectory=helix)
    for a, b in zip(many, flights, strict=True):
        assert a.ok
        assert_equal_flights(a, b)


def test_a_failing_cascade_flight_stops_alone(open_scn: rf.Scenario) -> None:
    wild = disturbed(open_scn, noise_att_std=1.0, noise_rate_std=10.0)
    short = open_scn.model_copy(update={"sim": open_scn.sim.model_copy(update={"max_time_s": 1.0})})
    missions, seeds = [open_scn, wild, short], [3, 4, 5]
    helix = Helix(duration=2.5)
    many = rf.fly_many(missions, "lpv-mpc-itasmc", seeds=seeds, trajectory=helix)
    ones = [rf.fly(m, "lpv-mpc-itasmc", s, trajectory=helix) for m, s in zip(missions, seeds, strict=True)]
    assert [r.ok for r in many] == [True, False, True]
    assert len(many[1].log) < 250 and len(many[2].log) == 100
    for a, b in zip(many, ones, strict=True):
        assert_equal_flights(a, b)


def test_step_inputs_set_a_leaving_flights_stream_back_to_what_it_used() -> None:
    feeds = [_ReferenceFeed(Helix(duration=3.0), 0.01, 300) for _ in range(2)]
    rngs = [np.random.default_rng(1), np.random.default_rng(2)]
    inputs = StepInputs(feeds, rngs, 18)
    for k in range(5):
        z = inputs.step_draws(k)
        assert z.shape == (2, 18)
    first = z[0].copy()
    inputs.keep(np.array([1]))  # flight 0 leaves after 5 steps: its stream is where 5 x 18 draws leave it
    ref = np.random.default_rng(1)
    drawn = ref.standard_normal((5, 18))
    np.testing.assert_array_equal(drawn[4], first)
    assert rngs[0].standard_normal() == ref.standard_normal()
    inputs.close()
    ref2 = np.random.default_rng(2)
    ref2.standard_normal((5, 18))
    assert rngs[1].standard_normal() == ref2.standard_normal()


def test_the_cascade_in_lockstep_equals_simulate_where_mpc_constraints_are_active() -> None:
    from radarfly.experiments.agile import ClimbSidestep

    p = VehicleParams()
    refs = [
        ClimbSidestep.at_motor_limit(p, 0.95, speed=12.0, coast_s=1.0, duration=6.0, side=side)
        for side in (5.0, 8.0)
    ]
    mpcs: list[BatchAttitudeMPC] = []
    specs = [FlightSpec(make_controller("lpv-mpc-itasmc", p), r, p) for r in refs]
    import radarfly.control.mpc.batch as mpc_batch

    init = mpc_batch.BatchAttitudeMPC.__init__

    def spy(self: BatchAttitudeMPC, *a: Any) -> None:
        init(self, *a)
        mpcs.append(self)

    mpc_batch.BatchAttitudeMPC.__init__ = spy  # type: ignore[method-assign]
    try:
        many = simulate_many(specs)
    finally:
        mpc_batch.BatchAttitudeMPC.__init__ = init  # type: ignore[method-assign]
    assert sum(m.qp_rows for m in mpcs) > 0  # rows with an active constraint solved their QP with DAQP
    for res, ref in zip(many, refs, strict=True):
        assert_equal_flights(res, rf.sim.simulate(make_controller("lpv-mpc-itasmc", p), ref, params=p))


@pytest.mark.parametrize("compiled", [True, False] if control_kernel.AVAILABLE else [False])
def test_the_array_inversion_equals_thrust_and_attitude(compiled: bool) -> None:
    from radarfly.control.batch import _Limits, thrust_and_attitude_batch
    from radarfly.control.position import InversionLimits, thrust_and_attitude

    rng = np.random.default_rng(4)
    params = [VehicleParams().scaled(s) for s in rng.uniform(0.8, 1.3, 40)]
    limits = [InversionLimits.from_params(p, 0.6, 0.1 * p.g) for p in params]
    v = rng.normal(0.0, 8.0, (40, 3))  # past the tilt, lift and thrust limits
    yaw = rng.uniform(-4.0, 4.0, 40)
    got = thrust_and_attitude_batch(v, yaw, _Limits(limits), compiled)
    for i, lim in enumerate(limits):
        want = thrust_and_attitude((float(v[i, 0]), float(v[i, 1]), float(v[i, 2])), float(yaw[i]), lim)
        for a, b in zip(got, want, strict=True):
            assert float(a[i]) == pytest.approx(float(b), rel=0.0, abs=1e-12)


def test_the_remembered_riccati_solution_is_scipys() -> None:
    import scipy.linalg

    from radarfly.control.mpc.spec import riccati

    rng = np.random.default_rng(6)
    a, b = np.eye(4) + 0.1 * rng.normal(size=(4, 4)), rng.normal(size=(4, 2))
    q, r = np.eye(4), np.eye(2)
    first, again = riccati(a, b, q, r), riccati(a, b, q, r)
    np.testing.assert_array_equal(first, scipy.linalg.solve_discrete_are(a, b, q, r))
    np.testing.assert_array_equal(first, again)
    again[0, 0] = 1e9  # a copy: the remembered solution is not the caller's to change
    np.testing.assert_array_equal(riccati(a, b, q, r), first)
    assert not np.array_equal(riccati(a, b, 2.0 * q, r), first)
