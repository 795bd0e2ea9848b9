"""The page's 3-D view: the report's plotly traces of the world with the planned route and the flown track."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    import plotly.graph_objects as go

    from radarfly.scenario import Scenario
    from radarfly.world import World


def _line(points: ArrayLike, name: str, colour: str, width: int, dash: str = "solid") -> go.Scatter3d:
    import plotly.graph_objects as go

    p = np.asarray(points, dtype=float).reshape(-1, 3)
    return go.Scatter3d(
        x=p[:, 0],
        y=p[:, 1],
        z=p[:, 2],
        mode="lines",
        name=name,
        line={"color": colour, "width": width, "dash": dash},
    )


def scene_json(
    world: World,
    scn: Scenario,
    route: Sequence[Sequence[float]] | None = None,
    track: Sequence[Sequence[float | None] | None] | None = None,
) -> str:
    """Plotly figure JSON: terrain, visible coverage shells (``report.html``'s), route, track, start, goal."""
    import plotly.graph_objects as go

    from radarfly.report.html import endpoint_markers, world_scene, world_traces

    traces = world_traces(world)
    if route is not None and len(route):
        traces.append(_line(route, "planned", "royalblue", 4, "dash"))
    if track is not None and len(track):
        pts = np.asarray([p for p in track if p is not None and None not in p], dtype=float)
        if len(pts):
            traces.append(_line(pts, "flown", "orangered", 6))
    start, goal = scn.start_goal_absolute()
    traces += endpoint_markers(start, goal)
    fig = world_scene(go.Figure(traces), world, height=560)
    return str(fig.to_json())


__all__ = ["scene_json"]
