"""The fast per-step MPC path equals the readable spec (eqs. (18)-(20) in plain numpy) on recorded flights.

A short seeded cascade flight (a turning helix, started tilted and flown through gusts and sensor noise so
that the trim target and the motor-speed constraints both take part) records what the cascade hands its MPC
at every step. Each step's QP is then rebuilt twice, by :meth:`AttitudeMPC.build_qp` (the fast path's
buffers) and by :func:`radarfly.control.mpc.spec.condensed_qp` (every matrix built explicitly, the
discretisation by scipy's expm), and the two are compared entry by entry to 1e-12 of each matrix's scale,
together with their solutions and the moments the flight actually applied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import daqp
import numpy as np
import pytest

from radarfly.control import make_controller
from radarfly.control.mpc import AttitudeMPC, MPCConfig, QPData, spec
from radarfly.scenario import DisturbanceConfig
from radarfly.sim import simulate
from radarfly.sim.disturbance import DisturbanceModel
from radarfly.sim.references import Helix
from radarfly.vehicle import QuadState, VehicleParams

P = VehicleParams()
TOL = 1e-12


@dataclass(frozen=True)
class Recorded:
    """What the cascade passed to its MPC at one step, and what the MPC answered."""

    state: QuadState
    euler_ref: tuple[float, float, float]
    yaw_rate: float
    thrust: float
    big_omega: float
    u_prev: np.ndarray
    moments: np.ndarray
    active: int
    acting: np.ndarray | None = None


#: The lagged airframe of the motor-lag flights (the acting moments as states of the model).
LAGGED = replace(P, motor_tau=0.04)


def record_flight(
    seed: int, config: dict[str, Any] | None = None, duration: float = 1.5, params: VehicleParams = P
) -> list[Recorded]:
    """Fly the cascade on a helix (gusts, noise, a tilted start) and record every call of its MPC."""
    ctrl = make_controller("lpv-mpc-itasmc", params, config=config)
    mpc = ctrl.mpc  # type: ignore[attr-defined]
    inner = mpc.step
    seq: list[Recorded] = []

    def recording_step(state: QuadState, euler_ref: Any, **kw: Any) -> Any:
        u_prev, acting = mpc.previous_moments, mpc.acting_moments
        moments, info = inner(state, euler_ref, **kw)
        snapshot = QuadState(pos=state.pos, vel=state.vel, euler=state.euler.copy(), omega=state.omega.copy())
        seq.append(
            Recorded(
                snapshot,
                tuple(float(v) for v in euler_ref),  # type: ignore[arg-type]
                float(kw["yaw_rate"]),
                float(kw["thrust"]),
                float(kw["big_omega"]),
                u_prev,
                moments.copy(),
                int(info["active"]),
                acting,
            )
        )
        return moments, info

    mpc.step = recording_step
    helix = Helix(duration=duration, radius=4.0, speed=4.0)
    start = helix.initial_state(params)
    start = QuadState(pos=start.pos, vel=start.vel, euler=start.euler + [0.9, -0.6, 0.0], omega=start.omega)
    dist = DisturbanceConfig(
        gust_std=1.5, gust_tau=0.5, drag=(0.3, 0.3, 0.3), noise_att_std=0.003, noise_rate_std=0.02
    )
    rng = np.random.default_rng(seed)
    simulate(
        ctrl, helix, params=params, initial_state=start, disturbance=DisturbanceModel.from_config(dist, rng)
    )
    return seq


def ramp_rows(rec: Recorded, dt: float, horizon: int) -> np.ndarray:
    """The cascade's reference as (N, 3) rows: roll, pitch held, yaw ``yaw + k dt yaw_rate`` (k = 1..N)."""
    roll, pitch, yaw = rec.euler_ref
    return np.array([(roll, pitch, yaw + k * dt * rec.yaw_rate) for k in range(1, horizon + 1)])


def rates_ref(rec: Recorded) -> np.ndarray | None:
    """The ramp's terminal Euler rates (0, 0, yaw_rate) rad/s; None for a held yaw."""
    return None if rec.yaw_rate == 0.0 else np.array([0.0, 0.0, rec.yaw_rate])


def spec_qp(rec: Recorded, cfg: MPCConfig, weights: Any = None, params: VehicleParams = P) -> QPData:
    """The spec's QP of a recorded step; the yaw references moved next to the measured yaw by this test."""
    rows = ramp_rows(rec, cfg.dt, cfg.steps(params))
    psi = float(rec.state.euler[2])
    rows[:, 2] = psi + (np.mod(rows[:, 2] - psi + math.pi, 2.0 * math.pi) - math.pi)
    return spec.condensed_qp(
        rec.state,
        rows,
        rates_ref(rec),
        rec.u_prev,
        rec.thrust,
        rec.big_omega,
        params,
        cfg,
        weights,
        rec.acting,
    )


def fast_qp(rec: Recorded, mpc: AttitudeMPC) -> QPData:
    """The fast path's QP of a recorded step (its previous input set to the recorded one)."""
    mpc.reset(rec.u_prev, rec.acting)
    rows = ramp_rows(rec, mpc.dt, mpc.horizon)
    return mpc.build_qp(rec.state, rows, rec.thrust, rec.big_omega, rates_ref(rec))


def assert_close(fast: np.ndarray, ref: np.ndarray, name: str) -> None:
    """Equal to TOL of the reference's scale (entries that should be 0 are 0 to that scale as well)."""
    scale = max(float(np.max(np.abs(ref))), 1e-300)
    np.testing.assert_allclose(fast, ref, rtol=TOL, atol=TOL * scale, err_msg=name)


#: The flights, the number of their steps on which a constraint must bind (0: none required), the airframe.
FLIGHTS: dict[str, tuple[dict[str, Any] | None, int, VehicleParams]] = {
    "default": (None, 5, P),  # motor-speed set active in the tilted start
    "zero-target-du": ({"mpc": {"terminal_target": "zero", "du_max": [0.08, 0.08, 0.02]}}, 20, P),
    "paper": (
        {"preset": "paper"},
        0,
        P,
    ),  # forward Euler, small angles, box, raw weights, S = 20 I, Ts = 0.1 s
    # the motor lag in the model (12-state A~): ZOH at 10 ms (dt/tau = 0.25, the backward gamma recursion)
    # and the paper's forward Euler at 0.1 s (dt/tau = 2.5)
    "lag-40ms": (None, 5, LAGGED),
    "lag-40ms-paper": ({"preset": "paper"}, 0, LAGGED),
}


@pytest.fixture(scope="module", params=sorted(FLIGHTS))
def flight(request: pytest.FixtureRequest) -> tuple[MPCConfig, list[Recorded], VehicleParams]:
    config, binding, params = FLIGHTS[request.param]
    seq = record_flight(seed=5, config=config, params=params)
    cfg = make_controller("lpv-mpc-itasmc", params, config=config).mpc.config  # type: ignore[attr-defined]
    # the flight is what it should be: whole (no early end), turning (the trim target is used), and with
    # constraints binding on some steps of the tilted start where asked
    assert len(seq) == round(1.5 / cfg.dt)
    assert all(r.yaw_rate != 0.0 for r in seq)
    assert sum(r.active > 0 for r in seq) >= binding
    if params.motor_tau > 0.0:  # the acting moments estimated, not the command
        assert max(float(np.max(np.abs(r.acting - r.u_prev))) for r in seq) > 1e-3  # type: ignore[operator]
    return cfg, seq, params


def test_fast_qp_and_its_solution_equal_the_spec_on_the_recorded_flight(
    flight: tuple[MPCConfig, list[Recorded], VehicleParams],
) -> None:
    """Every matrix of the QP (20), then the solutions: the spec's DAQP solution (cold start) against the
    fast QP's and against the moments the flight applied (warm-started from the previous active set)."""
    cfg, seq, params = flight
    mpc = AttitudeMPC(params, cfg)
    assert mpc.n_aug == (12 if params.motor_tau > 0.0 else 9)
    level = spec.augmented_model(np.zeros(3), np.zeros(3), 0.0, params, cfg)
    weights = spec.cost_weights(cfg, params, level)  # the spec's own (expm) A~ for the Riccati terminal cost
    for k, rec in enumerate(seq):
        fast, ref = fast_qp(rec, mpc), spec_qp(rec, cfg, weights, params)
        for name in (
            "H",
            "f",
            "A",
            "bounds_upper",
            "bounds_lower",
            "a_aug",
            "x0",
            "y_ref",
            "terminal_offset",
        ):
            assert_close(getattr(fast, name), getattr(ref, name), f"step {k}: {name}")
        assert_close(fast.moment_rows, ref.moment_rows, f"step {k}: moment_rows")
        assert_close(fast.moment_lower, ref.moment_lower, f"step {k}: moment_lower")
        assert_close(fast.moment_upper, ref.moment_upper, f"step {k}: moment_upper")
        assert fast.thrust_used == pytest.approx(ref.thrust_used, rel=TOL)
        assert fast.big_omega == ref.big_omega
        du_spec, du_fast = spec.solve(ref), spec.solve(fast)
        scale = max(float(np.max(np.abs(du_spec))), 1e-3 * float(np.max(P.input_bounds()[1][1:])))
        np.testing.assert_allclose(du_fast, du_spec, rtol=0.0, atol=TOL * scale, err_msg=f"step {k}")
        np.testing.assert_allclose(
            rec.moments, rec.u_prev + du_spec[:3], rtol=0.0, atol=TOL * scale, err_msg=f"step {k}"
        )


def test_the_cost_has_one_definition() -> None:
    """The fast path's weights are spec.cost_weights' (Riccati terminal from its own A~ at sigma = 0)."""
    for cfg in (MPCConfig(), MPCConfig.preset("paper"), MPCConfig(s=(5.0, 6.0, 7.0), r=(2.0, 3.0, 4.0))):
        mpc = AttitudeMPC(P, cfg)
        q, terminal, r = spec.cost_weights(cfg, P, mpc.augmented_model(np.zeros(3), np.zeros(3), 0.0))
        np.testing.assert_array_equal(mpc.stage_weight, q)
        np.testing.assert_array_equal(mpc.terminal_weight, terminal)
        np.testing.assert_array_equal(mpc.du_weight, r)
        # and the spec's own A~ (scipy expm) gives the same terminal weight to round-off
        level = spec.augmented_model(np.zeros(3), np.zeros(3), 0.0, P, cfg)
        assert_close(spec.cost_weights(cfg, P, level)[1], terminal, "terminal weight")


def test_a_non_diagonal_stage_weight_reaches_the_fast_path(monkeypatch: pytest.MonkeyPatch) -> None:
    """Changing the cost in the spec alone changes the fast path too, and they still agree."""
    original = spec.cost_weights

    def coupled(cfg: MPCConfig, params: VehicleParams, a_level: np.ndarray) -> Any:
        q, terminal, r = original(cfg, params, a_level)
        q = q + np.array([[0.0, 3.0, 0.0], [3.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # roll-pitch coupling
        return q, terminal, r

    import radarfly.control.mpc.fast as fast

    monkeypatch.setattr(spec, "cost_weights", coupled)
    monkeypatch.setattr(fast, "cost_weights", coupled)
    cfg = replace(MPCConfig(), s=(20.0, 20.0, 20.0))
    rec = Recorded(
        QuadState(euler=[0.2, -0.1, 0.3], omega=[0.5, -0.3, 0.2]),
        (0.1, 0.05, 0.4),
        0.7,
        P.hover_thrust,
        30.0,
        np.array([0.01, -0.02, 0.003]),
        np.zeros(3),
        0,
    )
    fast, ref = fast_qp(rec, AttitudeMPC(P, cfg)), spec_qp(rec, cfg)
    assert_close(fast.H, ref.H, "H")
    assert_close(fast.f, ref.f, "f")
    monkeypatch.undo()
    uncoupled = fast_qp(rec, AttitudeMPC(P, cfg))
    assert np.max(np.abs(uncoupled.H - fast.H)) > 1e-2  # the coupling moved H: 0.12 on the roll-pitch terms


def test_the_unconstrained_shortcut_is_daqps_solution_and_defers_when_a_row_binds(
    flight: tuple[MPCConfig, list[Recorded], VehicleParams],
) -> None:
    """The per-step shortcut (AttitudeMPC._unconstrained): where the unconstrained minimiser of the step's QP
    satisfies every row, its first move is DAQP's (cold start) to 1e-12 and DAQP's multipliers are all zero;
    where DAQP keeps a row active, it defers to DAQP (None). On the recorded steps and on random variations
    of them (previous moments, thrust and references drawn wide, so that every case occurs), against an
    independent check of -H^-1 f on every row in numpy."""
    cfg, seq, params = flight
    mpc = AttitudeMPC(params, cfg)
    rng = np.random.default_rng(3)
    bound = params.input_bounds()[1][1:]
    cases = []
    for rec in seq[:: max(1, len(seq) // 20)]:
        # up to 3x beyond the bounds: the first step must pull back, which the du bounds may not allow
        wide = rng.choice([-1.0, 1.0], 3) * rng.uniform(0.9, 3.0, 3) * bound
        far = tuple(float(v) for v in np.asarray(rec.euler_ref) + rng.uniform(-1.2, 1.2, 3))
        thrust = rec.thrust * float(rng.uniform(0.3, 1.7))
        cases += [rec, replace(rec, u_prev=wide, thrust=thrust), replace(rec, euler_ref=far)]
    taken = deferred = binding = 0
    for rec in cases:
        mpc.reset(rec.u_prev, rec.acting)
        rows = ramp_rows(rec, mpc.dt, mpc.horizon)
        data = mpc.fast._assemble(rec.state, rows, rec.thrust, rec.big_omega, rates_ref(rec))
        qp = mpc.fast._qp_data(data)
        shortcut = mpc._unconstrained(data[2], data[3])
        sense = np.zeros(qp.bounds_upper.shape[0], dtype=np.int32)
        x, _, status, info = daqp.solve(qp.H, qp.f, qp.A, qp.bounds_upper, qp.bounds_lower, sense)
        if status != 1:  # infeasible (a wide draw): no point satisfies every row, the shortcut's neither
            assert status == -1 and shortcut is None
            deferred += 1
            continue
        x_unc = -np.linalg.solve(qp.H, qp.f)
        values = np.concatenate([x_unc, qp.A @ x_unc])
        scale = max(float(np.max(np.abs(values))), 1e-3)
        slack = min(float(np.min(qp.bounds_upper - values)), float(np.min(values - qp.bounds_lower)))
        if np.any(info["lam"] != 0.0):  # a row binds at DAQP's optimum: the shortcut must not answer
            assert shortcut is None
            binding += 1
        if shortcut is None:
            assert slack < 1e-12 * scale  # a row violated (or met to round-off)
            deferred += 1
        else:
            assert slack >= -1e-12 * scale
            step_scale = max(float(np.max(np.abs(x[:3]))), 1e-3 * float(np.max(bound)))
            np.testing.assert_allclose(shortcut, x[:3], rtol=0.0, atol=TOL * step_scale)
            taken += 1
    assert taken >= 3 and deferred >= 3 and binding >= 1, (taken, deferred, binding)


def test_a_binding_step_goes_to_daqp_and_a_free_one_does_not() -> None:
    """A saturating roll step from rest binds the motor rows: DAQP is called (iterations >= 1, active rows)
    and the move is the spec's; a small step binds nothing: no DAQP call (0 iterations, 0 active), same
    move as the spec's DAQP solution."""
    for lagged in (False, True):
        params = LAGGED if lagged else P
        for roll_deg, binds in ((80.0, True), (0.5, False)):
            mpc = AttitudeMPC(params)
            ref = (math.radians(roll_deg), 0.0, 0.0)
            rec = Recorded(QuadState(), ref, 0.0, params.hover_thrust, 0.0, np.zeros(3), np.zeros(3), 0)
            expected = spec.solve(spec_qp(rec, mpc.config, params=params))[:3]
            moments, info = mpc.step(QuadState(), ref, thrust=params.hover_thrust, big_omega=0.0)
            assert info["qp_status"] == 1 and not info["fallback"]
            assert (info["iterations"] >= 1 and info["active"] >= 1) if binds else info["iterations"] == 0
            assert info["active"] == 0 or binds
            scale = max(float(np.max(np.abs(expected))), 1e-6)
            np.testing.assert_allclose(moments, expected, rtol=0.0, atol=TOL * scale)
