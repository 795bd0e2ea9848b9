"""The threat picture of a take-off plan, for ``radarfly plan`` and ``radarfly export``.

Decision (docs/planner.md, "Plans and exports with threats that appear and move"): a mission analyst's
plan is the plan the vehicle takes off with, the one ``radarfly fly`` flies
(:func:`radarfly.pipeline.mission_plan`): against the radars on at take-off, the moving ones at their
predicted positions (time-indexed validity). A pop-up is, by the scenario's definition of ``appears_at``,
unknown before it switches on, so the plan does not avoid it; the analyst is told instead, one line per
timed radar (:func:`picture_lines`): when it appears, and whether the planned trajectory, flown on its time
law, meets its coverage + margin once it is on (then the vehicle's replanner and filter have to act). The
other reading, "avoid every radar the intelligence lists, from take-off", is the ``--all-threats`` flag:
:func:`static_picture` turns every radar on at 0 where it stands at 0.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from radarfly.interfaces import ManySamples, TrajectoryLike

if TYPE_CHECKING:
    from radarfly.scenario import Scenario
    from radarfly.world import World

#: Spacing of the trajectory's samples in :func:`picture_lines`, s.
SAMPLE_S = 0.1


def static_picture(scn: Scenario) -> Scenario:
    """``scn`` with every radar on from take-off and standing where it is at t = 0 (``--all-threats``)."""
    radars = [r.model_copy(update={"appears_at": 0.0, "velocity": (0.0, 0.0)}) for r in scn.radars]
    out = scn.model_copy(update={"radars": radars})
    out.source = scn.source
    return out


def first_conflict(world: World, index: int, traj: TrajectoryLike, margin: float) -> tuple[float, float]:
    """When the timed trajectory first meets radar ``index``'s coverage + ``margin`` while it is on.

    Returns (that time, s, or nan; the smallest distance outside its coverage while it is on, m, or inf
    when it is never on during the planned flight).
    """
    ts = np.arange(0.0, float(traj.duration) + SAMPLE_S, SAMPLE_S)
    if isinstance(traj, ManySamples):
        pts = traj.sample_many(ts)[0]
    else:
        pts = np.array([traj.sample(float(t)).pos for t in ts], dtype=float)
    m = np.asarray(world.radar_margin(pts, ts), dtype=float)[:, index]  # +inf while it is off
    on = np.isfinite(m)
    if not on.any():
        return float("nan"), float("inf")
    hit = np.flatnonzero(on & (m <= margin))
    return (float(ts[hit[0]]) if hit.size else float("nan")), float(m[on].min())


def picture_lines(world: World, traj: TrajectoryLike, margin: float) -> list[str]:
    """One line per radar that appears after take-off or moves: what the take-off plan knows of it."""
    lines = []
    for i, r in enumerate(world.radars):
        popup, moving = float(r.appears_at) > 0.0, r.is_moving
        if not (popup or moving):
            continue
        t_hit, closest = first_conflict(world, i, traj, margin)
        what = []
        if popup:
            what.append(f"appears at {r.appears_at:g} s, unknown to this plan")
        if moving:
            vx, vy = (float(v) for v in r.velocity)
            known = "planned against its predicted track" if not popup else "its track too"
            what.append(f"moves at ({vx:g}, {vy:g}) m/s, {known}")
        if not np.isfinite(closest):
            verdict = "off for the whole planned flight"
        elif np.isnan(t_hit):
            verdict = f"the planned trajectory keeps {closest:.1f} m outside its coverage"
        else:
            depth = (
                f"{-closest:.1f} m inside its coverage" if closest < 0.0 else f"{closest:.1f} m outside it"
            )
            verdict = (
                f"the planned trajectory enters its coverage + margin at t = {t_hit:.1f} s "
                f"(down to {depth}): radarfly fly replans there"
            )
        lines.append(f"{r.name}: {'; '.join(what)}; {verdict}")
    return lines


__all__ = ["SAMPLE_S", "first_conflict", "picture_lines", "static_picture"]
