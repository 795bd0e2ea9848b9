"""Flight metrics with the binding names of DESIGN.md, computed vectorised from a :class:`FlightLog`.

=========================  ================================================================================
metric                     definition
=========================  ================================================================================
``rmse_pos_m``             sqrt(mean_k |p_k - p_ref,k|^2) over the logged (controller-rate) steps, m
``max_err_pos_m``          max_k |p_k - p_ref,k|, m
``detected_steps``         number of logged steps with ``world.detected(p_k, t_k)`` (0 without a world)
``min_radar_margin_m``     min over steps and over the radars with line of sight of ``|p - antenna| - R``, m
                           (negative = inside a coverage sphere)
``min_terrain_clearance_m``  min_k ``world.clearance(p_k)``, m
``exposure_integral``      sum_k exposure(p_k) dt (rectangle rule, controller rate), s (0 without a world)
``control_effort``         sum_k mean_i (w_i,k / w_hover)^2 dt, s: the integral of the squared motor speeds
                           normalised by the nominal hover speed (1 per second of hover; non-finite
                           commands of a failing controller are skipped)
``cbf_active_fraction``    fraction of logged steps at which the CBF filter changed v (0 without a filter)
``cbf_slack_steps``        steps at which the CBF filter used its slack (safety QP infeasible, softened)
``qp_infeasible_steps``    attitude QP failures (the controller's counter; 0 for the baselines)
``step_time_median_us``    median wall time of ``ctrl.step``, us
``step_time_p99_us``       99th percentile of the same, us
``realtime_factor``        simulated seconds per wall second of the whole loop (plant + controller + log)
``flight_time_s``          simulated time flown (less than planned when the flight failed), s
``reached_goal``           the flight status is ``ok`` and the final position is within the goal tolerance
``detection_probability``  P(seen at least once by any radar) over the flight: ``1 - prod (1 - Pd)`` over
                           every radar's looks (:mod:`radarfly.world.flight_detection`; 0 without a world)
``detection_probability_per_radar``  the same per radar, a list in scenario order
=========================  ================================================================================

Without a world (or when no radar ever has line of sight) the margin metrics have no finite value; they are
reported as :data:`UNBOUNDED_M` (1e6 m, the largest length a scenario accepts) so every metric is a finite,
JSON-serialisable number that aggregates with ``min``/``mean`` across a campaign.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from radarfly.sim.flightlog import FlightLog

#: Value of a margin/clearance metric that is unbounded (no world, or no radar in line of sight), m.
UNBOUNDED_M = 1.0e6

#: The metric names, in report order (binding: DESIGN.md).
METRIC_NAMES = (
    "rmse_pos_m",
    "max_err_pos_m",
    "detected_steps",
    "min_radar_margin_m",
    "min_terrain_clearance_m",
    "exposure_integral",
    "control_effort",
    "cbf_active_fraction",
    "qp_infeasible_steps",
    "step_time_median_us",
    "step_time_p99_us",
    "realtime_factor",
    "flight_time_s",
    "reached_goal",
)

#: Further metrics radarfly reports beyond DESIGN.md's list (the detection probabilities of issue 16 are
#: binding names of DESIGN.md's second round; :mod:`radarfly.world.flight_detection` computes them).
EXTRA_METRIC_NAMES = ("cbf_slack_steps", "detection_probability", "detection_probability_per_radar")


def world_series(world: Any, pos: np.ndarray, t: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Compute the per-step world quantities for positions (n, 3) at times ``t`` (n,) s, vectorised.

    ``detected``, ``exposure``, ``margin`` (min over the radars in line of sight, +inf when none),
    ``clearance``; without a world: neutral values. ``t`` (the log's times) counts only the radars on at
    each step, where they are then (issue 13); None: the radars on at 0 where they stand at 0. A world of
    still radars on from take-off gives the same values whatever ``t``.
    """
    n = len(pos)
    if world is None or n == 0:
        return {
            "detected": np.zeros(n, bool),
            "exposure": np.zeros(n),
            "margin": np.full(n, np.inf),
            "clearance": np.full(n, np.inf),
        }
    # t only for a world whose radars depend on it (a duck-typed world of still radars need not take it)
    at = (pos,) if t is None or not getattr(world, "has_timed_radars", False) else (pos, t)
    detected = np.asarray(world.detected(*at), bool)
    exposure = np.asarray(world.exposure(*at), float)
    margins = np.asarray(world.radar_margin(*at), float)
    visible = np.asarray(world.visible(*at), bool)
    margin = np.where(visible, margins, np.inf).min(axis=-1) if margins.shape[-1] else np.full(n, np.inf)
    clearance = np.asarray(world.clearance(pos), float)
    return {"detected": detected, "exposure": exposure, "margin": margin, "clearance": clearance}


def _finite_or_unbounded(x: float) -> float:
    return float(x) if np.isfinite(x) else UNBOUNDED_M


def compute_metrics(
    log: FlightLog,
    *,
    hover_speed: float,
    wall_time_s: float,
    qp_infeasible_steps: int = 0,
    goal: np.ndarray | None = None,
    goal_tolerance: float = 3.0,
    status: str = "ok",
) -> dict[str, Any]:
    """All the metrics of the table above from a log (whose ``exposure``/``detected``/... are filled).

    Parameters
    ----------
    log
        The flight log (controller-rate samples).
    hover_speed
        Nominal hover motor speed used to normalise the control effort, rad/s.
    wall_time_s
        Wall time of the simulation loop, s.
    qp_infeasible_steps
        The controller's QP failure count.
    goal
        Goal position (m); None: the last reference position.
    goal_tolerance
        Distance to the goal at the end that counts as reached, m.
    status
        The flight status (``"ok"`` or the failure reason).
    """
    n = len(log.t)
    dt = float(log.dt)
    flight_time = float(n * dt)
    if n:
        err = np.linalg.norm(log.pos - log.ref_pos, axis=1)
        rmse = float(np.sqrt(np.mean(err**2)))
        max_err = float(np.max(err))
        # nansum: a failing controller's last (non-finite) command does not make the effort NaN
        effort = float(np.nansum(np.mean((log.motor_speeds / hover_speed) ** 2, axis=1)) * dt)
        steps_us = log.step_time_s * 1e6
        med, p99 = float(np.median(steps_us)), float(np.percentile(steps_us, 99))
        cbf_frac = float(np.mean(log.cbf_active))
        target = log.ref_pos[-1] if goal is None else np.asarray(goal, float)
        reached = bool(status == "ok" and np.linalg.norm(log.pos[-1] - target) <= goal_tolerance)
    else:
        rmse = max_err = effort = med = p99 = cbf_frac = 0.0
        reached = False
    margin = float(np.min(log.radar_margin)) if n else np.inf
    clearance = float(np.min(log.terrain_clearance)) if n else np.inf
    metrics: dict[str, Any] = {
        "rmse_pos_m": rmse,
        "max_err_pos_m": max_err,
        "detected_steps": int(np.count_nonzero(log.detected)),
        "min_radar_margin_m": _finite_or_unbounded(margin),
        "min_terrain_clearance_m": _finite_or_unbounded(clearance),
        "exposure_integral": float(np.sum(log.exposure) * dt),
        "control_effort": effort,
        "cbf_active_fraction": cbf_frac,
        "qp_infeasible_steps": int(qp_infeasible_steps),
        "step_time_median_us": med,
        "step_time_p99_us": p99,
        "realtime_factor": float(flight_time / wall_time_s) if wall_time_s > 0 else 0.0,
        "flight_time_s": flight_time,
        "reached_goal": reached,
        # steps at which the safety filter had to soften a barrier (its QP was infeasible): the guarantee
        # was relaxed there, so a user must see it
        "cbf_slack_steps": int(np.count_nonzero(log.cbf_slack > 0.0)) if n else 0,
    }
    for key in ("rmse_pos_m", "max_err_pos_m"):
        if not np.isfinite(metrics[key]):
            metrics[key] = UNBOUNDED_M  # a NaN state ends the flight; its error is reported as unbounded
    return metrics
