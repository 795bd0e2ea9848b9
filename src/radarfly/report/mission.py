"""The mission end to end, the library behind ``radarfly fly SCENARIO``.

plan (``rf.plan``) -> trajectory (the planner's spline, ``Plan.trajectory``) -> closed loop with the CBF
(:func:`radarfly.pipeline.prepare_mission`, then :func:`~radarfly.pipeline.fly_prepared`, as ``rf.fly``) ->
metrics -> warnings -> outputs::

    import radarfly as rf
    from radarfly.pipeline import prepare_mission
    from radarfly.report.mission import fly_mission, write_outputs
    prep = prepare_mission(rf.load_scenario("scenarios/ridge.toml"), seed=0)
    m = fly_mission(prep, "lpv-mpc-itasmc")
    files = write_outputs(m, "out/ridge")      # log.csv, metrics.json, fig04..fig12, report.html, ...

A planning failure raises :class:`radarfly.PlanningError` (nothing is flown). A flight that fails returns
normally with ``m.result.status`` saying why; its log and metrics are written like any other.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from radarfly.pipeline import PreparedMission, flew_with_cbf, fly_prepared
from radarfly.sim.disturbance import disturbance_text

if TYPE_CHECKING:
    from radarfly.planning import Plan, Trajectory
    from radarfly.scenario import Scenario
    from radarfly.sim.flightlog import FlightResult
    from radarfly.world import World

#: A margin or clearance this much under the mission's is reported (numerical noise is not).
REPORT_TOLERANCE_M = 0.05
#: Output file names.
LOG_NAME = "log"
METRICS_FILE = "metrics.json"
REPORT_FILE = "report.html"
WAYPOINTS_FILE = "waypoints.csv"
TRAJECTORY_FILE = "trajectory.csv"
GEOJSON_FILE = "mission.geojson"


@dataclass
class Mission:
    """A planned and flown mission."""

    scenario: Scenario
    """The :class:`~radarfly.scenario.Scenario` flown."""
    world: World
    """Its :class:`~radarfly.world.World`."""
    plan: Plan
    """The :class:`~radarfly.planning.Plan`."""
    trajectory: Trajectory
    """The time-parameterised spline flown (:class:`~radarfly.planning.Trajectory`)."""
    result: FlightResult
    """The :class:`~radarfly.sim.flightlog.FlightResult`."""
    controller: str
    """Registered controller name."""
    seed: int
    """Seed of the planner and of the flight's disturbances."""
    warnings: list[str] = field(default_factory=list)
    """What a reader must not miss (detection, goal not reached, QP infeasibility, CBF slack, ...)."""
    notes: list[str] = field(default_factory=list)
    """Facts that qualify the numbers (e.g. a baseline flies without the CBF)."""

    @property
    def ok(self) -> bool:
        """The flight ran to its end."""
        return bool(self.result.ok)

    @property
    def label(self) -> str:
        """``<scenario>: <controller>``."""
        return f"{self.scenario.name}: {self.controller}"


def fly_mission(
    prepared: PreparedMission,
    controller: str | None = None,
    *,
    progress: Callable[[float, float], None] | None = None,
) -> Mission:
    """Fly a prepared mission and collect what a reader must not miss (the warnings and notes).

    The flight is :func:`~radarfly.pipeline.fly_prepared`'s, the one behind ``rf.fly``: ``rf.fly(scn,
    controller, seed, **keywords)`` is ``fly_prepared(prepare_mission(scn, seed, **keywords), controller)``,
    and a mission with its outputs is ``fly_mission(prepare_mission(scn, seed, **keywords), controller)``.

    Parameters
    ----------
    prepared
        A planned mission (:func:`~radarfly.pipeline.prepare_mission`; its world, plan, trajectory, seed).
    controller
        Registered name (None: the scenario's ``controller.name``).
    progress
        ``progress(t, duration)`` during the flight.

    Raises
    ------
    ValueError
        If ``prepared`` is a reference flight (nothing planned): a mission's outputs draw its plan.
    """
    if not prepared.is_mission or prepared.world is None:
        raise ValueError("fly_mission needs a planned mission (prepare_mission without a bare trajectory)")
    scn = prepared.scenario
    name = controller or scn.controller.name
    result = fly_prepared(prepared, name, progress=progress)
    trajectory = cast("Trajectory", prepared.trajectory)  # a mission flies its plan's spline
    mission = Mission(scn, prepared.world, prepared.plan, trajectory, result, name, prepared.seed)
    mission.warnings = mission_warnings(scn, result, prepared.plan)
    if not flew_with_cbf(result):
        mission.notes.append(
            f"{name} flew without a CBF safety filter: only the plan kept it out of radar coverage"
        )
    return mission


def mission_warnings(scn: Scenario, result: FlightResult, plan: Plan | None = None) -> list[str]:
    """List the warnings of a flight: failure, detection, goal, QP infeasibility, CBF slack, margins.

    Also a flown P(seen) over ``mission.max_detection_probability`` (``plan``: the planned P(seen)).
    """
    m, log = result.metrics, result.log
    out: list[str] = []
    limit = scn.mission.max_detection_probability
    if limit is not None:
        from radarfly.planning.risk_budget import limit_verdict

        planned = None if plan is None else plan.info.get("p_seen")
        held, line = limit_verdict(float(limit), float(m.get("detection_probability", 0.0)), planned)
        if not held:
            out.append(line)
    if not result.ok:
        out.append(f"flight failed: {result.status}")
    n_det = int(m["detected_steps"])
    if n_det:
        first = float(log.t[np.flatnonzero(log.detected)[0]])
        out.append(f"DETECTED on {n_det} steps ({n_det * log.dt:.2f} s), first at t = {first:.2f} s")
    if result.ok and not m["reached_goal"]:
        _, goal = scn.start_goal_absolute()
        dist = float(np.linalg.norm(log.pos[-1] - goal)) if len(log) else math.inf
        out.append(
            f"did not reach the goal: {dist:.1f} m from it at the end "
            f"(tolerance {scn.mission.goal_tolerance:g} m)"
        )
    if int(m["qp_infeasible_steps"]):
        out.append(f"attitude QP infeasible on {m['qp_infeasible_steps']} steps (clipped fallback used)")
    slack = np.asarray(log.cbf_slack, float)
    n_slack = int(np.count_nonzero(slack > 0.0))
    if n_slack:
        out.append(
            f"CBF slack used on {n_slack} steps (max {float(slack.max()):.3g} m/s^2): the hard barrier "
            "constraints had no solution there"
        )
    margin = float(m["min_radar_margin_m"])
    if not n_det and margin < float(scn.mission.margin) - REPORT_TOLERANCE_M:
        out.append(
            f"came within {margin:.2f} m of a radar's coverage (mission margin {scn.mission.margin:g} m)"
        )
    clearance = float(m["min_terrain_clearance_m"])
    if clearance < float(scn.mission.clearance) - REPORT_TOLERANCE_M:
        out.append(
            f"flew {clearance:.2f} m above the terrain, under the mission clearance "
            f"{scn.mission.clearance:g} m"
        )
    return out


#: The plan's risk facts (``Plan.info`` of a plan under ``mission.max_detection_probability``).
PLAN_RISK_FACTS = ("max_detection_probability", "p_seen", "p_seen_per_radar", "risk_target", "risk_weight")


def plan_facts(plan: Plan, trajectory: Trajectory) -> dict[str, Any]:
    """Describe the plan and its trajectory in a few numbers (JSON-ready)."""
    return {
        "backend": plan.backend,
        "seed": int(plan.seed),
        "planning_time_s": float(plan.planning_time_s),
        "first_solution_time_s": float(plan.first_solution_time_s),
        "length_m": float(plan.length),
        "raw_length_m": float(plan.raw_length),
        "exposure_m": float(plan.exposure),
        "waypoints": len(plan.waypoints),
        "tree_nodes": len(plan.tree),
        "trajectory_length_m": float(trajectory.length),
        "trajectory_duration_s": float(trajectory.duration),
        **{k: plan.info[k] for k in PLAN_RISK_FACTS if k in plan.info},
    }


def metrics_document(mission: Mission) -> dict[str, Any]:
    """Build the content of ``metrics.json``: the DESIGN metrics at the top level, then the context."""
    r = mission.result
    return {
        "scenario": mission.scenario.name,
        "controller": mission.controller,
        "seed": mission.seed,
        "status": r.status,
        **r.metrics,
        "warnings": list(mission.warnings),
        "notes": list(mission.notes),
        "plan": plan_facts(mission.plan, mission.trajectory),
        # the online replanner's log, when the mission had one (threats that appear or move)
        **({"replans": r.info["replans"]} if "replans" in r.info else {}),
    }


def write_outputs(
    mission: Mission,
    out: str | Path,
    *,
    log_format: str = "csv",
    figures: bool = True,
    report: bool = True,
) -> dict[str, Path]:
    """Write the mission's files into ``out`` (created); returns them by name.

    ``log.<format>``, ``metrics.json``, ``waypoints.csv`` and ``trajectory.csv`` (the plan), the figures
    ``fig04_plan.png`` ... ``fig12_safety.png`` (:func:`radarfly.report.mission_figures.mission_figures`)
    and ``report.html`` (needs the ``report`` extra, plotly; skipped with a note when it is missing). With
    ``[geo]``: the log's ``lat_deg``, ``lon_deg``, ``alt_amsl_m`` columns and ``mission.geojson``.
    """
    from radarfly.export.flight import geo_log_columns, write_mission_geojson
    from radarfly.report.plan_files import write_trajectory_csv, write_waypoints_csv

    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    r = mission.result
    files: dict[str, Path] = {}
    if report:
        try:
            import plotly  # noqa: F401
        except ImportError:
            report = False
            mission.notes.append(
                "report.html skipped: install the report extra (pip install radarfly[report])"
            )
    # a geographic scenario ([geo]) also logs lat / lon / alt AMSL and writes mission.geojson
    files["log"] = r.log.save(
        d / f"{LOG_NAME}.{log_format}", extra=geo_log_columns(mission.scenario, r.log.pos)
    )
    if mission.scenario.geo is not None:
        files["geojson"] = write_mission_geojson(mission, d / GEOJSON_FILE)
    files["metrics"] = d / METRICS_FILE
    files["metrics"].write_text(json.dumps(metrics_document(mission), indent=2) + "\n")
    files["waypoints"] = write_waypoints_csv(mission.plan.waypoints, d / WAYPOINTS_FILE)
    files["trajectory"] = write_trajectory_csv(mission.trajectory, d / TRAJECTORY_FILE)
    images: list[Path] = []
    if figures:
        from radarfly.report.mission_figures import mission_figures

        images = mission_figures(
            mission.world,
            mission.scenario,
            mission.plan,
            mission.trajectory,
            r.log,
            d,
            label=mission.controller,
        )
        files.update({p.stem: p for p in images})
    if report and len(r.log):
        files["report"] = write_mission_report(mission, d / REPORT_FILE, images=images)
    return files


def write_mission_report(mission: Mission, path: Path, *, images: list[Path] | None = None) -> Path:
    """``report.html`` of the mission (3-D scene, time series, metrics, plan facts, embedded figures)."""
    from radarfly.report.html import write_report

    scn, r = mission.scenario, mission.result
    start, goal = scn.start_goal_absolute()
    facts: dict[str, Any] = {
        "scenario": scn.name,
        "controller": mission.controller,
        "seed": mission.seed,
        "status": r.status,
    }
    facts.update({f"plan {k}": v for k, v in plan_facts(mission.plan, mission.trajectory).items()})
    facts["mission margin [m]"] = float(scn.mission.margin)
    facts["mission clearance [m]"] = float(scn.mission.clearance)
    facts["disturbance"] = (
        "none (nominal plant)" if scn.disturbance.is_nominal() else disturbance_text(scn.disturbance)
    )
    for i, note in enumerate(mission.notes):
        facts[f"note {i + 1}"] = note
    return write_report(
        path,
        world=mission.world,
        log=r.log,
        metrics=r.metrics,
        planned=mission.trajectory.positions(2.0),
        start=start,
        goal=goal,
        title=f"radarfly: {scn.name}, {mission.controller}",
        subtitle=(
            f"Plan {mission.plan.length:.0f} m ({mission.plan.backend}, seed {mission.plan.seed}), "
            f"trajectory {mission.trajectory.duration:.1f} s, flown {r.metrics['flight_time_s']:.1f} s: "
            f"{r.status}"
        ),
        warnings=list(mission.warnings),
        facts=facts,
        margin=float(scn.mission.margin),
        clearance=float(scn.mission.clearance),
        images=images or [],
    )


__all__ = [
    "Mission",
    "fly_mission",
    "metrics_document",
    "mission_warnings",
    "plan_facts",
    "write_mission_report",
    "write_outputs",
]
