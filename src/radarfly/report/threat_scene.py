"""The 3-D view of ``report.html`` with time: radars appearing and moving, a slider and a play button.

:func:`add_threat_frames` adds to the plotly 3-D figure of :func:`radarfly.report.html.scene_figure` (when
the world has a radar that appears after take-off or moves): one coverage sphere per such radar (free
space, its radius R, around the antenna where the radar is at the frame's time; empty before it
appears), its antenna marker, and the vehicle's position, as plotly *frames* every :data:`FRAME_STEP_S` of
the flight, with a time slider and a play button. The static shells of those radars (drawn where they are
at t = 0 and on from take-off) are hidden; the still radars keep theirs.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import plotly.graph_objects as go

    from radarfly.sim import FlightLog
    from radarfly.world import Radar, World

#: Time between two frames of the 3-D view, s (at most :data:`MAX_FRAMES` frames).
FRAME_STEP_S = 1.0
#: Most frames of the 3-D view.
MAX_FRAMES = 150
#: Azimuth x elevation vertices of a moving coverage sphere.
SPHERE_GRID = (24, 12)


def unit_sphere(n_az: int = SPHERE_GRID[0], n_el: int = SPHERE_GRID[1]) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n_el * n_az, 3) of the upper unit hemisphere and the triangles (M, 3) joining them."""
    az = np.linspace(0.0, 2.0 * np.pi, n_az, endpoint=False)
    el = np.linspace(0.0, 0.5 * np.pi, n_el)
    ga, ge = np.meshgrid(az, el)
    pts = np.column_stack(
        [(np.cos(ge) * np.cos(ga)).ravel(), (np.cos(ge) * np.sin(ga)).ravel(), np.sin(ge).ravel()]
    )
    idx = np.arange(n_el * n_az).reshape(n_el, n_az)
    i0, i1 = idx[:-1, :], np.roll(idx, -1, axis=1)[:-1, :]
    i2, i3 = idx[1:, :], np.roll(idx, -1, axis=1)[1:, :]
    tri = np.concatenate(
        [np.stack([i0, i1, i2], -1).reshape(-1, 3), np.stack([i1, i3, i2], -1).reshape(-1, 3)]
    )
    return pts, tri


def frame_times(duration: float) -> np.ndarray:
    """The frames' times over a flight of ``duration`` s."""
    step = max(FRAME_STEP_S, duration / MAX_FRAMES)
    return np.arange(0.0, duration + 1e-9, step)


def threat_state(world: World, radar: Radar, t: float) -> tuple[bool, np.ndarray]:
    """Whether ``radar`` is on at ``t`` and its antenna (3,) there, m."""
    xy = radar.xy_at(t, world.bounds)
    z = float(world.terrain.height(xy[0], xy[1])) + radar.mast
    return bool(radar.on_at(t)), np.array([xy[0], xy[1], z])


def add_threat_frames(fig: go.Figure, world: World, log: FlightLog | None) -> go.Figure:
    """Add the time slider of the module docstring to ``fig`` (returned); unchanged without such radars."""
    import plotly.graph_objects as go

    threats = [r for r in world.radars if r.appears_at > 0.0 or r.is_moving]
    if not threats or log is None or len(log) < 2:
        return fig
    names = {r.name for r in threats}
    for tr in fig.data:  # the static shells and markers of these radars: where they are at t = 0 only
        name = str(tr.name or "")
        if name in names or any(name.startswith(f"{n} coverage") for n in names):
            tr.visible = False
    sphere, tri = unit_sphere()
    times = frame_times(float(log.t[-1]))
    first = len(fig.data)

    def traces_at(t: float) -> list[Any]:
        out = []
        for r in threats:
            on, a = threat_state(world, r, t)
            p = a + r.coverage_radius * sphere if on else np.zeros((0, 3))
            out.append(
                go.Mesh3d(
                    x=p[:, 0],
                    y=p[:, 1],
                    z=p[:, 2],
                    i=tri[:, 0],
                    j=tri[:, 1],
                    k=tri[:, 2],
                    color="crimson",
                    opacity=0.22,
                    name=f"{r.name} coverage at t (free space)",
                    hoverinfo="name",
                    flatshading=True,
                    showlegend=True,
                )
            )
            out.append(
                go.Scatter3d(
                    x=[a[0]],
                    y=[a[1]],
                    z=[a[2]],
                    mode="markers+text",
                    text=[f"{r.name}{'' if on else ' (silent)'}"],
                    marker={"size": 6, "color": "crimson" if on else "grey", "symbol": "diamond"},
                    name=r.name,
                    showlegend=False,
                )
            )
        k = min(int(np.searchsorted(log.t, t)), len(log) - 1)
        v = log.pos[k]
        out.append(
            go.Scatter3d(
                x=[v[0]],
                y=[v[1]],
                z=[v[2]],
                mode="markers",
                name="vehicle at t",
                marker={"size": 6, "color": "royalblue", "line": {"color": "black", "width": 1}},
            )
        )
        return out

    for tr in traces_at(0.0):
        fig.add_trace(tr)
    idx = list(range(first, len(fig.data)))
    fig.frames = [go.Frame(data=traces_at(float(t)), traces=idx, name=f"{t:.1f}") for t in times]
    steps = [
        {
            "args": [[f"{t:.1f}"], {"frame": {"duration": 0, "redraw": True}, "mode": "immediate"}],
            "label": f"{t:.0f}",
            "method": "animate",
        }
        for t in times
    ]
    every = max(1, math.ceil(len(steps) / 30))
    for i, s in enumerate(steps):  # a readable slider: a label every few frames
        if i % every:
            s["label"] = ""
    fig.update_layout(
        sliders=[
            {
                "steps": steps,
                "x": 0.1,
                "len": 0.9,
                "currentvalue": {"prefix": "t = ", "suffix": " s"},
                "pad": {"t": 30},
            }
        ],
        updatemenus=[
            {
                "type": "buttons",
                "showactive": False,
                "direction": "left",
                "x": 0.0,
                "y": 0.0,
                "xanchor": "left",
                "yanchor": "top",
                "pad": {"t": 40},
                "buttons": [
                    {
                        "label": "play",
                        "method": "animate",
                        "args": [None, {"frame": {"duration": 150, "redraw": True}, "fromcurrent": True}],
                    },
                    {
                        "label": "pause",
                        "method": "animate",
                        "args": [[None], {"frame": {"duration": 0, "redraw": False}, "mode": "immediate"}],
                    },
                ],
            }
        ],
    )
    return fig


__all__ = ["FRAME_STEP_S", "MAX_FRAMES", "add_threat_frames", "frame_times", "threat_state", "unit_sphere"]
