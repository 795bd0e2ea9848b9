"""Compensation of a transport delay: the state predicted over ``vehicle.input_delay`` (Smith-predictor-like).

A command issued at t reaches the motors at t + D (the simulator holds it in a FIFO, :mod:`radarfly.sim`).
What the controller decides at t therefore acts on the state at t + D, which the commands still in flight
(issued in [t - D, t)) determine. :class:`DelayPredictor` integrates the controller's own (nominal) plant
model over D from the measured state with those commands, and the controller then acts on the predicted
state. With the motor lag, the motor speeds at t are those the measured state carries (the simulator's, as a
speed-controller telemetry would give them), else the first command in flight; the model's lag then carries
them to t + D. See section 11 of ``docs/control.md``.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from radarfly.interfaces import Reference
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
    measured, not derived: on the disturbed helix the cascade's position loop at 3.0 rad/s loses its
    margin at tau = 40 ms (a 50-degree attitude limit cycle), 2.8 rad/s flies (1.85 cm), and at 80 ms
    2.5 rad/s oscillates, 2.1 rad/s flies; ``omega_eff / 3.3`` is 2.85 and 2.06 rad/s there
    (docs/control.md, section 11). The rule binds from tau ~ 25 ms on the reference airframe.
    """
    lag = float(params.motor_tau) + float(params.input_delay)
    if lag <= 0.0:
        return omega_pos
    return min(omega_pos, 1.0 / (LAG_SEPARATION * (1.0 / omega_att + lag)))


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


__all__ = ["LAG_SEPARATION", "DelayPredictor", "lag_position_bandwidth"]
