"""Threats that appear and move, flown four ways: where the replanner and the filter each decide.

Each layout (:func:`threat_layouts`) is a mission whose straight plan a threat crosses after take-off: a
pop-up across the route on flat ground (at t = 4 s, far ahead), the same pop-up close ahead (at t = 19 s,
when the vehicle is ~25 m from its coverage), a radar that switches on and drives across the route at
4 m/s, and a pop-up among ridge's five radars. Each is planned once (against the radars known at take-off) and
flown by the scenario's controller four ways (:data:`VARIANTS`):

* **replanning + filter** - the online replanner (:mod:`radarfly.planning.replan`) and the CBF filter;
* **replanning only** - the replanner, the filter off;
* **filter only** - the plan flown as it is, the filter on (it learns of the threat when it appears);
* **neither** - the plan as it is, no filter.

Each flight's detected steps are counted with each step's time (``world.detected(points, t)``: the radars on
at that time, where they are then). The claim to test: both are needed - the replanner finds the way round
(the filter alone can only hold the vehicle at the coverage's edge: it stalls short of the goal, or is
pushed through where it cannot brake), and the filter holds the vehicle out during the replanner's latency
and where the new spline strays.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from pathlib import Path

    from radarfly.scenario import Scenario

#: The four ways each layout is flown: (label, replanner on, filter on).
VARIANTS: tuple[tuple[str, bool, bool], ...] = (
    ("replanning + filter", True, True),
    ("replanning only", True, False),
    ("filter only", False, True),
    ("neither", False, False),
)

#: When each layout's threat appears, s.
APPEARS_AT_S = 4.0
#: When the pop-up close ahead appears, s: the vehicle is then ~25 m from its coverage (+ margin 10 m) at
#: 10 m/s, too close for the new spline alone (its blend starts on the old straight line).
CLOSE_APPEARS_AT_S = 19.0


@dataclass
class ThreatRecord:
    """One flight of the threat experiment."""

    layout: str
    variant: str
    replan: bool
    cbf: bool
    status: str
    reached_goal: bool
    detected_steps: int
    """Steps detected by a radar on at that step's time, at its position then."""
    min_margin_m: float
    """Smallest distance outside the coverage of any radar on at the time, m (negative: inside)."""
    flight_time_s: float
    cbf_active_fraction: float
    replans: list[dict[str, Any]] = field(default_factory=list)
    """The replanner's log (``FlightResult.info["replans"]``)."""
    appearances: list[tuple[str, float]] = field(default_factory=list)
    """(radar, appears_at) of the radars that appear after take-off."""
    detected_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Times of the detected steps, s."""


def flat_threat_scenario(
    name: str,
    bounds: list[list[float]],
    radars: list[dict[str, Any]],
    start: list,
    goal: list,
    *,
    max_samples: int = 600,
    **extra: object,
) -> Scenario:
    """A threat layout on flat ground: 10 m clearance and margin, 10 m/s cruise; ``extra``: more tables."""
    from radarfly.scenario import Scenario

    return Scenario.from_dict(
        {
            "name": name,
            "seed": 0,
            "world": {"bounds": bounds},
            "terrain": {"kind": "flat", "elevation": 0.0},
            "radars": radars,
            "mission": {"start": start, "goal": goal, "clearance": 10.0, "margin": 10.0},
            "trajectory": {"v_max": 10.0, "a_max": 3.0},
            "planner": {"max_samples": max_samples},  # a work budget: the same plan on any machine
            **extra,
        }
    )


def threat_layouts(scenario_dir: str | Path = "scenarios", quick: bool = False) -> list[tuple[str, Scenario]]:
    """``(name, scenario)`` of the layouts (module docstring); quick: the pop-up close ahead only."""
    from pathlib import Path

    from radarfly.scenario import Scenario, load_scenario

    t = APPEARS_AT_S

    def popup(name: str, appears_at: float) -> Scenario:
        radar = {"name": "P", "position": [250.0, 150.0], "range": 60.0, "appears_at": appears_at}
        bounds: list[list[float]] = [[0.0, 500.0], [0.0, 300.0], [0.0, 100.0]]
        return flat_threat_scenario(name, bounds, [radar], [30, 150, 20], [470, 150, 20])

    close = ("pop-up close ahead", popup("threat-popup-close", CLOSE_APPEARS_AT_S))
    if quick:
        return [close]
    mover = {"name": "M", "position": [250.0, 100.0], "range": 60.0, "velocity": [0.0, 4.0], "appears_at": t}
    out = [
        ("pop-up across the route", popup("threat-popup", t)),
        close,
        (
            "radar driving across at 4 m/s",
            flat_threat_scenario(
                "threat-mover", [[0, 500], [0, 400], [0, 100]], [mover], [30, 200, 20], [470, 200, 20]
            ),
        ),
    ]
    ridge = Path(scenario_dir) / "ridge.toml"
    if ridge.exists():
        data = load_scenario(ridge).model_dump(exclude_none=True)
        data["name"] = "threat-ridge"
        data["radars"].append({"name": "P", "position": [780.0, 885.0], "range": 120.0, "appears_at": t})
        data["mission"]["start"] = [600.0, 810.0, 140.0]
        data["trajectory"] = {"v_max": 10.0, "a_max": 3.0}
        out.append(("pop-up among ridge's five radars", Scenario.from_dict(data)))
    return out


def fly_threat_layout(
    name: str, scn: Scenario, variants: tuple[tuple[str, bool, bool], ...] = VARIANTS
) -> list[ThreatRecord]:
    """Plan ``scn`` once and fly it each way of ``variants``; one :class:`ThreatRecord` per flight."""
    from radarfly.pipeline import fly_prepared, prepare_mission

    prep = prepare_mission(scn, 0)
    world = prep.world
    assert world is not None  # a mission always has its world
    appearances = [(r.name, float(r.appears_at)) for r in world.radars if r.appears_at > 0.0]
    out = []
    for label, replan, cbf in variants:
        p = prep.with_replan(replan)
        if not cbf:
            p = p.with_config({"cbf": {"enabled": False}})
        res = fly_prepared(p)
        lg = res.log
        det = np.asarray(world.detected(lg.pos, lg.t), dtype=bool)
        margin = np.asarray(world.radar_margin(lg.pos, lg.t))
        on = np.stack([r.on_at(lg.t) for r in world.radars], axis=-1)
        mins = np.where(on, margin, np.inf)
        out.append(
            ThreatRecord(
                layout=name,
                variant=label,
                replan=replan,
                cbf=cbf,
                status=res.status,
                reached_goal=bool(res.metrics["reached_goal"]),
                detected_steps=int(det.sum()),
                min_margin_m=float(mins.min()) if mins.size else float("inf"),
                flight_time_s=float(res.metrics["flight_time_s"]),
                cbf_active_fraction=float(res.metrics["cbf_active_fraction"]),
                replans=list(res.info.get("replans", [])),
                appearances=appearances,
                detected_times=lg.t[det].copy(),
            )
        )
    return out


def run_threats(scenario_dir: str | Path = "scenarios", quick: bool = False) -> list[ThreatRecord]:
    """Fly every layout of :func:`threat_layouts` the four ways of :data:`VARIANTS`."""
    return [rec for name, scn in threat_layouts(scenario_dir, quick) for rec in fly_threat_layout(name, scn)]


#: The criterion of the claim, as results.md states it.
CRITERION = (
    "both needed = only replanning + filter is undetected (0 detected steps) and reaches the goal: each of "
    "the other three ways is detected or falls short of the goal"
)


def _outcome(r: ThreatRecord) -> str:
    if r.detected_steps:
        return f"detected ({r.detected_steps} steps)"
    return "undetected, at the goal" if r.reached_goal else "undetected, short of the goal"


def claim_outcomes(records: list[ThreatRecord]) -> dict[str, tuple[bool, str]]:
    """Per layout: (both needed?, why), by :data:`CRITERION`.

    The reason names each way's outcome that decides: the combination's own failure, or the other ways
    that also succeed (what that makes unnecessary), or, when both are needed, what each alone does.
    """
    out: dict[str, tuple[bool, str]] = {}
    for lay in dict.fromkeys(r.layout for r in records):
        by = {r.variant: r for r in records if r.layout == lay}
        full = by.get(VARIANTS[0][0])
        if full is None:
            out[lay] = (False, "replanning + filter was not flown")
            continue
        if full.detected_steps or not full.reached_goal:
            out[lay] = (False, f"replanning + filter is {_outcome(full)}")
            continue
        also = [v for v, _, _ in VARIANTS[1:] if v in by and not by[v].detected_steps and by[v].reached_goal]
        if also:
            out[lay] = (False, f"{' and '.join(also)} also undetected at the goal")
            continue
        alone = "; ".join(f"{v}: {_outcome(by[v])}" for v, _, _ in VARIANTS[1:] if v in by)
        out[lay] = (True, f"replanning + filter undetected at the goal; {alone}")
    return out


def both_needed(records: list[ThreatRecord]) -> dict[str, bool]:
    """Per layout: whether only replanning + filter is undetected *and* at the goal (:data:`CRITERION`)."""
    return {lay: ok for lay, (ok, _) in claim_outcomes(records).items()}


__all__ = [
    "APPEARS_AT_S",
    "CLOSE_APPEARS_AT_S",
    "CRITERION",
    "VARIANTS",
    "ThreatRecord",
    "both_needed",
    "claim_outcomes",
    "fly_threat_layout",
    "run_threats",
    "threat_layouts",
]
