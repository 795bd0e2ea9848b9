"""The agile set: flights that make the cascade's mechanisms act, flown by the three controllers.

A figure-eight at an RMS speed of 9 m/s (:meth:`~radarfly.sim.references.Figure8.for_speed`, 20 m half-width:
6.0-12.7 m/s and up to ~8.3 m/s^2, beyond the 35 deg tilt limit's 6.9 m/s^2), 10 m position steps each
with a quarter turn of the heading (:class:`TurningSteps`), a vertical climb at 95 % of the motors' limit
(:meth:`~radarfly.sim.references.Climb.at_motor_limit`) and the same climb with a 5 m sidestep at its start
(:class:`ClimbSidestep`), each at ``motor_tau`` 0 and 40 ms, on the nominal plant (deterministic; the
controllers' model is the plant).

Why these and not plain steps and a plain climb: measured on the reference airframe (cascade, tuned gains),
the attitude QP's motor rows were active on 0 % of the steps of the figure-eight, of plain 10 m steps and of
the vertical climb. The attitude design asks at most half the moment for a tilt-sized error (peak |U2|, |U3|
34-45 % of the bound there), and a vertical climb on the nominal plant needs no moment at all, so nothing
reaches the motors' limits but the collective. A heading change is what the weakest axis (yaw) cannot follow
within its bound, and a sideways move at full collective is what the motor set, which leaves the moments
only the reserve above the clamped thrust, cannot give freely. The shares of steps with a binding row are
measured by each run and reported in its results.md section (:func:`agile_lines`), not fixed here: they
move with the position loop (the low-lift rule of 62c8664 took the sidestep climb's from about 30 % to a
few %; docs/control.md, section 11).

Per flight (:class:`AgileRecord`): the status, the position RMSE and maximum error, the share of steps with
a commanded motor speed on a bound (every controller: the baselines clip after the fact), and for the
cascade, read from its ``Command.info``: the share of steps whose attitude QP had an active constraint
(``qp_active > 0``: DAQP's nonzero multipliers; the increment bound ``du_max = 2 U_max`` can only be active
on a full-range swing, so these are the motor-set rows) and the share of steps and the peak of
``max_i |s_i| / Phi``, whether the sliding variable leaves its boundary layer.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from radarfly.experiments.definitions import CONTROLLERS
from radarfly.interfaces import Reference
from radarfly.sim.references import Climb, Figure8, Steps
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
#: Heading change of each agile step, rad (a quarter turn), and the climb's sidestep, m.
AGILE_STEP_TURN = math.pi / 2
AGILE_SIDESTEP_M = 5.0


@dataclass
class TurningSteps(Steps):
    """:class:`~radarfly.sim.references.Steps` whose every jump also turns the yaw reference by ``turn``."""

    turn: float = AGILE_STEP_TURN
    """Heading change at each jump, rad."""

    def sample(self, t: float) -> Reference:
        """The position of :class:`Steps` at ``t`` s, the yaw ``yaw + j turn`` after the j-th jump."""
        j = min(max(int(math.floor(float(t) / self.hold)), 0), len(self.steps))
        return Reference.hover(self._points[j].copy(), self.yaw + j * self.turn)


@dataclass
class ClimbSidestep(Climb):
    """:class:`~radarfly.sim.references.Climb` with a sidestep: the position reference jumps ``side`` m in x.

    The jump is at the climb's start; the velocity and acceleration references are those of the climb.
    """

    side: float = field(default=AGILE_SIDESTEP_M)
    """Sideways jump, m, at ``t_start``."""

    def sample(self, t: float) -> Reference:
        """The climb's reference at ``t`` s, moved by ``side`` along x from ``t_start`` on."""
        ref = super().sample(t)
        if float(t) < self.t_start:
            return ref
        pos = ref.pos.copy()
        pos[0] += self.side
        return dataclasses.replace(ref, pos=pos)


def agile_references(params: VehicleParams, quick: bool = False) -> list[tuple[str, Any]]:
    """``(label, reference)`` of the agile set for the airframe ``params``."""
    speed, size = AGILE_FIGURE8
    d = AGILE_STEP_M
    steps = ((d, 0.0, 0.0), (0.0, d, 0.0), (-d, 0.0, 0.0), (0.0, -d, 0.0))
    quick_s = AGILE_QUICK_S if quick else None

    def climb(cls: type[Climb]) -> Climb:
        return cls.at_motor_limit(params, AGILE_CLIMB_SHARE, speed=12.0, coast_s=1.0, duration=quick_s or 6.0)

    return [
        ("figure8 9 m/s", Figure8.for_speed(speed, size, duration=quick_s or 20.0)),
        (
            "steps 10 m, quarter turns",
            TurningSteps(steps=steps, hold=AGILE_QUICK_S / 2 if quick else 5.0, duration=quick_s),
        ),
        ("climb at the motor limit", climb(Climb)),
        (f"climb at the motor limit, {AGILE_SIDESTEP_M:g} m sidestep", climb(ClimbSidestep)),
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
    design (see :func:`radarfly.control.gains.available_gain_presets`). The ``tuned`` presets are ratios to
    each controller's derived design, so at 40 ms they fly derated like the design (docs/control.md, 11).
    """
    from radarfly.control.gains import available_gain_presets
    from radarfly.runtime.parallel import process_map

    params = params or VehicleParams()
    have = available_gain_presets().get(gains, [])
    tasks = [
        (label, ref, name, {"gains": gains} if name in have else {}, params, tau)
        for tau in AGILE_TAUS
        for label, ref in agile_references(params, quick)
        for name in controllers
    ]
    return list(process_map(fly_agile, tasks, workers=jobs))


def _pct(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{100.0 * x:.1f} %"


def agile_lines(records: list[AgileRecord]) -> list[str]:
    """The agile set's section of results.md: what it flies, the table, what it shows (motor lag too)."""
    if not records:
        return []
    out = [
        "## Agile set",
        "",
        "A figure-eight at 9 m/s RMS (6-12.7 m/s); 10 m position steps, each with a quarter turn of the "
        "heading; a vertical climb at 95 % of the motors' limit; the same climb with a "
        f"{AGILE_SIDESTEP_M:g} m sidestep at its start. On the nominal plant at `motor_tau` 0 and 40 ms, "
        "each controller with its tuned gains. Saturation: share of steps with a commanded motor speed on "
        "a bound (the baselines clip after the fact; the cascade's moments stay in the motor set of its "
        "attitude QP, so a speed on a bound there is an active row). Cascade only: share of steps whose "
        "attitude QP had an active constraint, and the share of steps and the peak of max |s_i| / Phi (the "
        "sliding variable outside its boundary layer). Plain 10 m steps and the vertical climb bind no "
        "row of the QP (0 % measured: the attitude design asks at most half the moment for a tilt-sized "
        "error, and a vertical climb needs no moment); the heading turns and the sidestep at full "
        "collective are what make them bind.",
        "",
        "| reference | motor_tau [ms] | controller | status | RMSE [m] | max error [m] | saturation | "
        "QP constraint active | outside the layer | peak abs(s)/Phi |",
        "|---|---:|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in records:
        peak = "-" if not math.isfinite(r.s_over_phi) else f"{r.s_over_phi:.3g}"
        out.append(
            f"| {r.reference} | {1000 * r.motor_tau:g} | {r.controller} | {r.status} | {r.rmse:.3g} | "
            f"{r.max_err:.3g} | {_pct(r.saturation)} | {_pct(r.qp_active)} | {_pct(r.outside_layer)} | "
            f"{peak} |"
        )
    out += ["", *(f"- {line}" for line in agile_findings(records)), ""]
    return out


def agile_findings(records: list[AgileRecord]) -> list[str]:
    """One sentence per reference: who flew at each lag, who tracked best, the cascade's mechanisms."""
    out = []
    for label in dict.fromkeys(r.reference for r in records):
        parts = []
        for tau in sorted({r.motor_tau for r in records if r.reference == label}):
            rows = [r for r in records if r.reference == label and r.motor_tau == tau]
            flew = [r for r in rows if r.status == "ok"]
            lost = [r.controller for r in rows if r.status != "ok"]
            text = f"at {1000 * tau:g} ms "
            if flew:
                best = min(flew, key=lambda r: r.rmse)
                text += f"{best.controller} tracks best ({best.rmse:.3g} m RMSE)"
            else:
                text += "no controller flies it"
            if lost:
                text += f", {' and '.join(lost)} lost attitude or the flight"
            casc = next((r for r in rows if math.isfinite(r.qp_active)), None)
            if casc is not None:
                text += (
                    f"; the cascade's QP rows bind on {_pct(casc.qp_active)} of its steps, its sliding "
                    f"variable is outside the layer on {_pct(casc.outside_layer)}"
                )
            parts.append(text)
        out.append(f"{label}: " + "; ".join(parts) + ".")
    return out


__all__ = [
    "AGILE_CLIMB_SHARE",
    "AGILE_FIGURE8",
    "AGILE_QUICK_S",
    "AGILE_SIDESTEP_M",
    "AGILE_STEP_M",
    "AGILE_STEP_TURN",
    "AGILE_TAUS",
    "AgileRecord",
    "ClimbSidestep",
    "Recording",
    "TurningSteps",
    "agile_findings",
    "agile_lines",
    "agile_references",
    "fly_agile",
    "run_agile",
]
