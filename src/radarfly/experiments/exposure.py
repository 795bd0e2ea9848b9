"""The exposure field flown: plans at several exposure weights and on risk.

Ridge and jacksboro, each planned with its own budget and seed at ``planner.exposure_weight`` in
:data:`WEIGHTS` (0: the shortest undetected path; > 0: ``cost = "exposure"``) and on risk
(``cost = "risk"``, :data:`RISK_WEIGHT` m per nat, radars at ``scan_period`` :data:`SCAN_PERIOD_S`: the
variant of ``benchmarks/risk.py``), every plan flown once by the cascade through its CBF filter, nominal
plant, seed 0 (:func:`radarfly.pipeline.prepare_mission` / ``fly_prepared``).

Per plan (:class:`ExposureRecord`): the plan's length and exposure integral
(``ValidityChecker.path_exposure``, 1 m samples, m), and the flight's outcome: detected steps, the flown
exposure integral (s), and the mission detection probability twice: with the scenario's own continuous
look (one correlated look, the largest Pd met: the flight's ``detection_probability``) and with every
radar looking once per :data:`SCAN_PERIOD_S` (the risk variant's radars, the same log: ``detection_metrics``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from radarfly.scenario import Scenario
    from radarfly.world import World

#: The exposure weights flown (m of length per exposure-metre).
WEIGHTS = (0.0, 0.25, 1.0, 4.0)
#: Quick mode: ridge only, these weights, flights cut to this many seconds.
QUICK_WEIGHTS = (0.0, 1.0)
QUICK_FLIGHT_S = 8.0
#: The risk plans' weight, m per nat, and the look period of their radars, s (benchmarks/risk.py).
RISK_WEIGHT = 1.0e4
SCAN_PERIOD_S = 10.0
#: The layouts: (label, scenario file).
LAYOUTS = (("ridge", "ridge.toml"), ("jacksboro", "jacksboro.toml"))
#: The controller that flies every plan.
CONTROLLER = "lpv-mpc-itasmc"


@dataclass
class ExposureRecord:
    """One plan of the experiment and its flight."""

    layout: str
    cost: str
    """``"length"``, ``"exposure"`` or ``"risk"``."""
    weight: float
    """``planner.exposure_weight`` (m per exposure-m, or m per nat for risk)."""
    length_m: float
    plan_exposure_m: float
    """Exposure integral along the plan's waypoints (1 m samples), m."""
    status: str
    reached_goal: bool
    detected_steps: int
    exposure_integral_s: float
    """The flight's exposure integral, s."""
    flight_time_s: float
    detection_probability: float
    """P(seen at least once), the scenario's radars (a continuous look: one per control step)."""
    detection_probability_scan: float
    """The same flight with every radar looking once per :data:`SCAN_PERIOD_S`."""


def scanning(scn: Scenario) -> Scenario:
    """``scn`` with every radar at ``scan_period = SCAN_PERIOD_S``."""
    radars = [{**r.model_dump(), "scan_period": SCAN_PERIOD_S} for r in scn.radars]
    return scn.with_updates(radars=radars)


def fly_weight(
    layout: str,
    scn: Scenario,
    world: World,
    scan_world: World,
    planner: dict[str, Any],
    duration: float | None,
) -> ExposureRecord:
    """Plan ``scn`` with the ``planner`` overrides, fly the plan, measure it."""
    from radarfly.pipeline import fly_prepared, prepare_mission
    from radarfly.planning.validity import ValidityChecker
    from radarfly.world.flight_detection import detection_metrics

    s = scn.with_updates(planner=planner)
    plan_world = scan_world if s.planner.cost == "risk" else world
    prep = prepare_mission(s, world=plan_world, duration=duration)
    prep = dataclasses.replace(prep, world=world)  # flown (filter, metrics) in the scenario's own world
    result = fly_prepared(prep, CONTROLLER)
    m = result.metrics
    checker = ValidityChecker(world, clearance=s.mission.clearance, margin=s.mission.margin)
    scan = detection_metrics(scan_world, result.log)["detection_probability"]
    return ExposureRecord(
        layout,
        s.planner.cost,
        float(s.planner.exposure_weight),
        float(prep.plan.length),
        checker.path_exposure(prep.plan.waypoints),
        str(result.status),
        bool(m["reached_goal"]),
        int(m["detected_steps"]),
        float(m["exposure_integral"]),
        float(m["flight_time_s"]),
        float(m["detection_probability"]),
        float(scan),
    )


def run_exposure(scenario_dir: str | Path = "scenarios", quick: bool = False) -> list[ExposureRecord]:
    """Plan and fly every layout at every weight of :data:`WEIGHTS` and on risk (quick: ridge, 2 weights)."""
    import radarfly as rf
    from radarfly.world import World

    out = []
    layouts = LAYOUTS[:1] if quick else LAYOUTS
    weights = QUICK_WEIGHTS if quick else WEIGHTS
    duration = QUICK_FLIGHT_S if quick else None
    for name, file in layouts:
        scn = rf.load_scenario(Path(scenario_dir) / file)
        world = World.from_scenario(scn)
        scan_world = World.from_scenario(scanning(scn))
        for each in (world, scan_world):  # the tables before the plans: their set-up counts in the budget
            each.prepare_tables(extra=float(scn.mission.margin) + 5.0)
        for w in weights:
            out.append(fly_weight(name, scn, world, scan_world, {"exposure_weight": w}, duration))
        if not quick:
            risk = {"cost": "risk", "exposure_weight": RISK_WEIGHT}
            out.append(fly_weight(name, scanning(scn), world, scan_world, risk, duration))
    return out


__all__ = [
    "CONTROLLER",
    "LAYOUTS",
    "QUICK_WEIGHTS",
    "RISK_WEIGHT",
    "SCAN_PERIOD_S",
    "WEIGHTS",
    "ExposureRecord",
    "fly_weight",
    "run_exposure",
    "scanning",
]
