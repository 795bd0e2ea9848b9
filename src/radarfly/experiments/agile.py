"""The agile set: flights that make the cascade's mechanisms act, flown by the three controllers.

A figure-eight at an RMS speed of 9 m/s (:meth:`~radarfly.references.Figure8.for_speed`, 20 m half-width:
6.0-12.7 m/s and up to ~8.3 m/s^2, beyond the 35 deg tilt limit's 6.9 m/s^2), 10 m position steps
(:class:`~radarfly.references.Steps`) and a vertical climb at 95 % of the motors' limit
(:meth:`~radarfly.references.Climb.at_motor_limit`), each at ``motor_tau`` 0 and 40 ms, on the nominal
plant (deterministic; the controllers' model is the plant).

Per flight (:class:`AgileRecord`): the status, the position RMSE and maximum error, the share of steps with
a commanded motor speed on a bound (every controller: the baselines clip after the fact), and for the
cascade, read from its ``Command.info``: the share of steps whose attitude QP had an active constraint
(``qp_active > 0``; the increment bound ``du_max = 2 U_max`` can only be active on a full-range swing, so
these are the motor-set rows) and the share of steps and the peak of ``max_i |s_i| / Phi``, whether the
sliding variable leaves its boundary layer.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from radarfly.experiments.definitions import CONTROLLERS
from radarfly.references import Climb, Figure8, Steps
from radarfly.tuning.objective import saturated_steps
from radarfly.vehicle import VehicleParams

#: The motor time constants of the agile set, s.
AGILE_TAUS = (0.0, 0.04)
#: RMS speed (m/s) and half-width (m) of the agile figure-eight.
AGILE_FIGURE8 = (9.0, 20.0)
#: Size of each position step, m.
AGILE_STEP_M = 10.0
#: Share of the motors' acceleration authority the climb asks for.
AGILE_CLIMB_SHARE = 0.95
#: Simulated seconds of each agile flight in quick mode.
AGILE_QUICK_S = 2.0


def agile_references(params: VehicleParams, quick: bool = False) -> list[tuple[str, Any]]:
    """``(label, reference)`` of the agile set for the airframe ``params``."""
    speed, size = AGILE_FIGURE8
    d = AGILE_STEP_M
    steps = ((d, 0.0, 0.0), (0.0, d, 0.0), (-d, 0.0, 0.0), (0.0, -d, 0.0))
    return [
        ("figure8 9 m/s", Figure8.for_speed(speed, size, duration=AGILE_QUICK_S if quick else 20.0)),
        (
            "steps 10 m",
            Steps(
                steps=steps,
                hold=AGILE_QUICK_S / 2 if quick else 5.0,
                duration=AGILE_QUICK_S if quick else None,
            ),
        ),
        (
            "climb at the motor limit",
            Climb.at_motor_limit(
                params, AGILE_CLIMB_SHARE, speed=12.0, coast_s=1.0, duration=AGILE_QUICK_S if quick else 6.0
            ),
        ),
    ]


class Recording:
    """A controller whose every ``Command.info`` is kept (``infos``), flown as the controller itself."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.name = getattr(inner, "name", type(inner).__name__)
        self.dt = inner.dt
        self.safety_filter = getattr(inner, "safety_filter", None)
        self.infos: list[dict[str, Any]] = []

    @property
    def qp_infeasible_steps(self) -> int:
        """The inner controller's count."""
        return int(getattr(self.inner, "qp_infeasible_steps", 0))

    def reset(self) -> None:
        """Reset the inner controller and the record."""
        self.inner.reset()
        self.infos = []

    def step(self, t: float, state: Any, ref: Any) -> Any:
        """The inner step; its info kept."""
        cmd = self.inner.step(t, state, ref)
        self.infos.append(cmd.info or {})
        return cmd


@dataclass(frozen=True)
class AgileRecord:
    """One agile flight."""

    reference: str
    controller: str
    motor_tau: float
    status: str
    rmse: float
    """Position RMSE, m."""
    max_err: float
    """Largest position error, m."""
    saturation: float
    """Share of steps with a commanded motor speed on a bound."""
    qp_active: float
    """Cascade: share of steps with an active attitude-QP constraint (NaN for the baselines)."""
    outside_layer: float
    """Cascade: share of steps with ``max_i |s_i| > Phi`` (NaN for the baselines)."""
    s_over_phi: float
    """Cascade: peak of ``max_i |s_i| / Phi`` (NaN for the baselines)."""


def fly_agile(
    task: tuple[str, Any, str, dict[str, Any], VehicleParams, float],
) -> AgileRecord:
    """Fly one ``(label, reference, controller, table, params, motor_tau)`` task (picklable: workers)."""
    from radarfly.control import make_controller
    from radarfly.sim import simulate

    label, ref, name, table, params, tau = task
    p = dataclasses.replace(params, motor_tau=tau)
    inner = make_controller(name, p, config=table)
    ctrl = Recording(inner)
    res = simulate(ctrl, ref, params=p, controller_name=name)
    infos = ctrl.infos[: len(res.log)]
    qp = outside = peak = math.nan
    phi = getattr(getattr(inner, "gains", None), "phi", None)
    if infos and "qp_active" in infos[0]:
        qp = float(np.mean([float(i.get("qp_active", 0)) > 0 for i in infos]))
    if infos and phi and "sliding" in infos[0]:
        ratio = np.array([max(abs(float(v)) for v in i["sliding"]) for i in infos]) / float(phi)
        outside, peak = float(np.mean(ratio > 1.0)), float(np.max(ratio))
    sat = saturated_steps(res.log, p)
    # a record of the flight's metrics, field by field (EvalRecord in tuned.py has its own fields)
    return AgileRecord(
        label,
        name,
        tau,
        res.status,
        float(res.metrics["rmse_pos_m"]),
        float(res.metrics["max_err_pos_m"]),
        float(np.mean(sat)) if sat.size else 0.0,
        qp,
        outside,
        peak,
    )


def run_agile(
    *,
    quick: bool = False,
    params: VehicleParams | None = None,
    controllers: tuple[str, ...] = CONTROLLERS,
    gains: str = "tuned",
    jobs: int = 1,
) -> list[AgileRecord]:
    """Fly the agile set by every controller at every :data:`AGILE_TAUS` with the gain preset ``gains``.

    ``gains`` ``"design"`` flies the untuned designs; a controller without a preset of that name flies its
    design (see :func:`radarfly.control.gains.available_gain_presets`).
    """
    from radarfly.control.gains import available_gain_presets
    from radarfly.parallel import process_map

    params = params or VehicleParams()
    have = available_gain_presets().get(gains, [])
    tasks = [
        (label, ref, name, {"gains": gains} if name in have else {}, params, tau)
        for tau in AGILE_TAUS
        for label, ref in agile_references(params, quick)
        for name in controllers
    ]
    return list(process_map(fly_agile, tasks, workers=jobs))


__all__ = [
    "AGILE_CLIMB_SHARE",
    "AGILE_FIGURE8",
    "AGILE_QUICK_S",
    "AGILE_STEP_M",
    "AGILE_TAUS",
    "AgileRecord",
    "Recording",
    "agile_references",
    "fly_agile",
    "run_agile",
]
