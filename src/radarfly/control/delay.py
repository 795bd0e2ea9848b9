"""Compensation of a transport delay: the state predicted over ``vehicle.input_delay`` (Smith-predictor-like).

A command issued at t reaches the motors at t + D (the simulator holds it in a FIFO, :mod:`radarfly.sim`).
What the controller decides at t therefore acts on the state at t + D, which the commands still in flight
(issued in [t - D, t)) determine. :class:`DelayPredictor` integrates the controller's own (nominal) plant
model over D from the measured state with those commands, and the controller then acts on the predicted
state. With the motor lag, the motor speeds at t are those the measured state carries (the simulator's, as a
speed-controller telemetry would give them), else the first command in flight; the model's lag then carries
them to t + D. See section 12 of ``docs/control.md``.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np

from radarfly.control.config import TIMESCALE_SEPARATION, Bandwidths
from radarfly.interfaces import Command, Controller, Reference
from radarfly.vehicle import Quadrotor, QuadState, VehicleParams

#: The predictor's integration step at most, s (RK4, as the plant's default).
PREDICTION_STEP = 0.005


#: With motor lag or delay the position bandwidth is at most the attitude loop's effective bandwidth / this.
LAG_SEPARATION = 3.3


def lag_position_bandwidth(omega_pos: float, omega_att: float, params: VehicleParams) -> float:
    """The position bandwidth (rad/s) derated for the actuator lag and delay (unchanged without either).

    The attitude loop of bandwidth ``omega_att`` behind a motor lag tau and a delay D responds with the
    time constant ``1/omega_att + tau + D`` at best (its effective bandwidth ``omega_eff`` the inverse);
    the position loop then keeps ``omega_pos <= omega_eff / LAG_SEPARATION``. The separation 3.3 is
    measured: on the disturbed helix the cascade's position loop at 3.0 rad/s loses its margin at
    tau = 40 ms (a 50-degree attitude limit cycle), 2.8 rad/s flies (1.85 cm), and at 80 ms 2.5 rad/s
    oscillates, 2.1 rad/s flies; ``omega_eff / 3.3`` is 2.85 and 2.06 rad/s there. A phase-margin model
    accounts for it: a critically damped PD position loop behind one first-order lag ``1/omega_eff`` keeps
    ``76.3 - atan(2.058 / f)`` degrees at separation f, 44.4 at 3.3 (45 at 3.38), and the measured boundary
    is 43-44 degrees (docs/control.md, section 12). The rule binds from tau ~ 25 ms on the reference
    airframe.
    """
    lag = float(params.motor_tau) + float(params.input_delay)
    if lag <= 0.0:
        return omega_pos
    return min(omega_pos, 1.0 / (LAG_SEPARATION * (1.0 / omega_att + lag)))


#: The phase the motor lag and delay may take at a baseline's attitude crossover (30 deg).
LAG_PHASE = math.radians(30.0)


def lag_bandwidths(bw: Bandwidths, params: VehicleParams) -> Bandwidths:
    """The PID/LQR design bandwidths for a lagged, delayed actuator (``bw`` itself without either).

    The loop-shaping rule of a lag in the loop: at the attitude crossover the lag costs ``atan(omega tau)``
    of phase margin (and the delay ``omega D``); the attitude and yaw bandwidths are derated so that the two
    together take at most :data:`LAG_PHASE`, then the position bandwidth follows the attitude's as
    :func:`lag_position_bandwidth` (the cascade's rule, time-scale separation 5 kept).
    """
    tau, delay = float(params.motor_tau), float(params.input_delay)
    if tau <= 0.0 and delay <= 0.0:
        return bw

    def derate(omega: float) -> float:
        # atan(w tau) + w D is increasing in w: bisect for the largest w within LAG_PHASE
        if math.atan(omega * tau) + omega * delay <= LAG_PHASE:
            return omega
        lo, hi = 0.0, omega
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if math.atan(mid * tau) + mid * delay <= LAG_PHASE else (lo, mid)
        return lo

    att, yaw = derate(bw.attitude), derate(bw.yaw)
    pos = lag_position_bandwidth(min(bw.position, att / TIMESCALE_SEPARATION), att, params)
    return Bandwidths(attitude=att, yaw=yaw, position=pos)


class DelayCompensated:
    """A controller acting on the state predicted over ``vehicle.input_delay`` (the baselines' wrapper).

    ``step`` predicts the state at t + D (:class:`DelayPredictor`), takes the reference at t + D, calls the
    inner controller and records its motor speeds as in flight; every other attribute is the inner one's.
    """

    def __init__(self, inner: Controller, params: VehicleParams) -> None:
        self.inner = inner
        self.predictor = DelayPredictor(params, inner.dt)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def reset(self) -> None:
        """Reset the inner controller and forget the commands in flight."""
        self.inner.reset()
        self.predictor.reset()

    def step(self, t: float, state: QuadState, ref: Reference) -> Command:
        """The inner step on the predicted state and the reference at t + D."""
        pred = self.predictor
        cmd: Command = self.inner.step(t, pred.predict(state), pred.reference_ahead(ref))
        pred.record(np.asarray(cmd.motor_speeds, dtype=float).tolist())
        return cmd


class DelayPredictor:
    """The state at t + D predicted from the state at t and the motor speeds commanded in [t - D, t).

    Parameters
    ----------
    params
        The controller's vehicle model; ``params.input_delay`` is D (s).
    dt
        The controller's period, s (one command per period, held).
    """

    def __init__(self, params: VehicleParams, dt: float) -> None:
        self.delay = float(params.input_delay)
        self.dt = float(dt)
        self.on = self.delay > 0.0
        self._quad = Quadrotor(params)
        self._hover = [params.hover_speed] * 4
        self._in_flight = max(1, math.ceil(self.delay / self.dt - 1e-9)) if self.on else 0
        n = max(1, math.ceil(self.delay / PREDICTION_STEP - 1e-9))
        self._h = self.delay / n
        # sub-step i (start t + i h, centre t + (i + 1/2) h) gets the command issued at t - j dt
        self._which = [
            min(self._in_flight, max(1, math.ceil((self.delay - (i + 0.5) * self._h) / self.dt)))
            for i in range(n)
        ]
        self.reset()

    def reset(self) -> None:
        """Forget the commands in flight (a hover's before the start)."""
        self._commands: deque[list[float]] = deque(
            [self._hover] * self._in_flight, maxlen=self._in_flight or 1
        )

    def record(self, motor_speeds: list[float]) -> None:
        """The motor speeds commanded this period (rad/s)."""
        self._commands.appendleft(list(motor_speeds))

    def reference_ahead(self, ref: Reference) -> Reference:
        """The reference at t + D to second order (``pos + D vel + D^2/2 acc``, ``yaw + D yaw_rate``).

        The predicted state is compared with it (with the reference at t the error would be off by D vel).
        """
        d = self.delay
        pos = ref.pos + d * ref.vel + (0.5 * d * d) * ref.acc
        return Reference(pos, ref.vel + d * ref.acc, ref.acc, ref.yaw + d * ref.yaw_rate, ref.yaw_rate)

    def predict(self, state: QuadState) -> QuadState:
        """The state at t + D (``state`` itself without delay)."""
        if not self.on:
            return state
        x = state.as_vector().tolist()
        cmds = self._commands
        motors = None
        if self._quad.params.motor_tau > 0.0:
            ms = state.motor_speeds
            motors = list(cmds[-1]) if ms is None else ms.tolist()
        for j in self._which:
            x, motors = self._quad.step_lists(x, cmds[j - 1], self._h, motors=motors)
        return QuadState.from_vector(np.asarray(x), None if motors is None else np.asarray(motors))


__all__ = [
    "LAG_PHASE",
    "LAG_SEPARATION",
    "DelayCompensated",
    "DelayPredictor",
    "lag_bandwidths",
    "lag_position_bandwidth",
]
