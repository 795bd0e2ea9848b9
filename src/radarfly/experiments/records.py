"""The experiment's data: one record per flight, the planned layouts, and the run that holds them."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from radarfly.experiments.definitions import NEAR_M, Layout

if TYPE_CHECKING:
    from radarfly.experiments.agile import AgileRecord
    from radarfly.experiments.exposure import ExposureRecord
    from radarfly.experiments.threats import ThreatRecord
    from radarfly.planning import Plan, Trajectory
    from radarfly.scenario import Scenario
    from radarfly.sim import FlightLog
    from radarfly.world import World


@dataclass
class FlightRecord:
    """One flight of the experiment (its log kept for seed 0, for the figures)."""

    layout: str
    condition: str
    """``nominal``, ``disturbed`` or a :data:`~radarfly.experiments.SENSITIVITY` key."""
    seed: int
    controller: str
    cbf: bool
    """Flown through the CBF safety filter."""
    status: str
    metrics: dict[str, Any]
    in_masked_coverage_s: float
    """Time spent inside some radar's coverage sphere while its line of sight was masked by terrain, s."""
    log: FlightLog | None = None
    rmse_axes: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Position RMSE per axis (x, y, z), m."""
    cbf_near: dict[str, float] = field(default_factory=dict)
    """Of the steps the CBF was active, the share within :data:`NEAR_M` of the ceiling, a radar's coverage
    (beyond the mission margin) and the terrain (above the mission clearance); empty when never active."""


@dataclass
class LayoutRun:
    """A layout's scenario, world, plan and trajectory."""

    layout: Layout
    scenario: Scenario
    world: World
    plan: Plan
    trajectory: Trajectory


@dataclass
class PaperRun:
    """Everything :func:`radarfly.report.results_md.write_results` needs."""

    layouts: list[LayoutRun]
    records: list[FlightRecord]
    sensitivity: list[FlightRecord]
    quick: bool
    seeds: int
    duration_s: float | None
    wall_s: float = 0.0
    started: str = ""
    jobs: int = 1
    machine: str = ""
    commit: str = ""
    """The commit the run flew, described when it started (before it wrote any figure into the checkout)."""
    tuned: Any = None
    """The tuned/untuned evaluation (:class:`radarfly.experiments.tuned.TunedRun`), or None: not flown."""
    agile: list[AgileRecord] | None = None
    """The agile set (a list of :class:`radarfly.experiments.agile.AgileRecord`), or None: not flown."""
    threats: list[ThreatRecord] | None = None
    """The threat experiment (a list of :class:`radarfly.experiments.threats.ThreatRecord`), or None."""
    exposure: list[ExposureRecord] | None = None
    """The exposure field flown (a list of :class:`radarfly.experiments.exposure.ExposureRecord`), or None."""

    def select(
        self,
        *,
        layout: str | None = None,
        condition: str | None = None,
        controller: str | None = None,
        cbf: bool | None = None,
        seed: int | None = None,
    ) -> list[FlightRecord]:
        """Return the records matching every given field."""
        out = []
        for r in self.records:
            if (
                (layout is None or r.layout == layout)
                and (condition is None or r.condition == condition)
                and (controller is None or r.controller == controller)
                and (cbf is None or r.cbf == cbf)
                and (seed is None or r.seed == seed)
            ):
                out.append(r)
        return out


def cbf_near(world: World, scn: Scenario, log: FlightLog) -> dict[str, float]:
    """:attr:`FlightRecord.cbf_near` of a flight log."""
    active = np.asarray(log.cbf_active, bool)
    n = int(active.sum())
    if n == 0:
        return {}
    pos = log.pos[active]
    ceiling = pos[:, 2] > float(world.bounds[2, 1]) - NEAR_M
    margin = np.asarray(log.radar_margin[active], float)
    radar = np.isfinite(margin) & (margin < float(scn.mission.margin) + NEAR_M)
    terrain = np.asarray(log.terrain_clearance[active], float) < float(scn.mission.clearance) + NEAR_M
    return {"ceiling": float(ceiling.mean()), "radar": float(radar.mean()), "terrain": float(terrain.mean())}


def rmse_axes(log: FlightLog) -> tuple[float, float, float]:
    """Position RMSE of a flight log per axis (x, y, z), m."""
    if len(log) == 0:
        return (0.0, 0.0, 0.0)
    r = np.sqrt(np.mean((log.pos - log.ref_pos) ** 2, axis=0))
    return (float(r[0]), float(r[1]), float(r[2]))


def masked_coverage_time(world: World, log: FlightLog) -> float:
    """:attr:`FlightRecord.in_masked_coverage_s` of a flight log."""
    if len(log) == 0 or not world.radars:
        return 0.0
    # each step at its own time: radars that appear or move are where they are then (a world whose radars
    # all stand still from t = 0 ignores t)
    inside = np.asarray(world.radar_margin(log.pos, log.t), float) < 0.0
    seen = np.asarray(world.visible(log.pos, log.t), bool)
    return float(np.count_nonzero((inside & ~seen).any(axis=-1)) * log.dt)


__all__ = ["FlightRecord", "LayoutRun", "PaperRun", "cbf_near", "masked_coverage_time", "rmse_axes"]
