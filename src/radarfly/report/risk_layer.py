"""Where a flight's risk is taken: the radars' looks on the map and P(seen) per radar over time.

The looks are the flight metric's (:func:`radarfly.world.flight_detection.flight_detection`): a scanning
radar's looks at ``0, T, 2T, ...``, each drawn where the vehicle was, coloured by its Pd; a continuous
look (one correlated look, P = its largest Pd) drawn once, at the step of that largest Pd.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from radarfly.world.flight_detection import FlightDetection, FlownTrack, flight_detection

if TYPE_CHECKING:
    import plotly.graph_objects as go

    from radarfly.world import World

#: Looks less likely than this are not drawn.
MIN_DRAWN_PD = 1e-4


def flight_looks(world: World | None, log: FlownTrack) -> FlightDetection | None:
    """The looks of every radar along a logged flight (None without a world or a log)."""
    if world is None or len(log.t) == 0 or not world.radars:
        return None
    return flight_detection(world, log.t, log.pos, log.euler, float(log.dt))


def drawn_looks(det: FlightDetection) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Per radar: ``(name, logged sample of each drawn look, its Pd)``.

    A scanning radar's looks above :data:`MIN_DRAWN_PD`; a continuous look at its largest Pd.
    """
    out = []
    for j, (name, idx, pd) in enumerate(zip(det.names, det.look_index, det.pd, strict=True)):
        idx, pd = np.asarray(idx), np.asarray(pd, dtype=float)
        if det.continuous and det.continuous[j] and len(pd):
            k = int(np.argmax(pd))
            idx, pd = idx[k : k + 1], pd[k : k + 1]
        keep = pd > MIN_DRAWN_PD
        out.append((name, idx[keep], pd[keep]))
    return out


def looks_trace(det: FlightDetection, log: FlownTrack) -> go.Scatter3d | None:
    """A 3-D marker layer of the looks that took the risk (colour and size: Pd); None when there is none."""
    import plotly.graph_objects as go

    looks = drawn_looks(det)
    idx = np.concatenate([i for _, i, _ in looks]) if looks else np.zeros(0, dtype=np.intp)
    if idx.size == 0:
        return None
    pd = np.concatenate([p for _, _, p in looks])
    text = [
        f"{name}: look at t = {log.t[i]:.1f} s, Pd {p:.3g}"
        for name, ii, pp in looks
        for i, p in zip(ii, pp, strict=True)
    ]
    pos = np.asarray(log.pos)[idx]
    return go.Scatter3d(
        x=pos[:, 0],
        y=pos[:, 1],
        z=pos[:, 2],
        mode="markers",
        name="radar looks (colour: Pd)",
        text=text,
        hoverinfo="text",
        marker={
            "size": 4.0 + 10.0 * np.sqrt(pd),
            "color": pd,
            "colorscale": "Reds",
            "cmin": 0.0,
            "cmax": float(max(pd.max(), 1e-3)),
            "line": {"color": "black", "width": 0.5},
        },
    )


def per_radar_traces(det: FlightDetection, t: np.ndarray, sl: slice) -> list[Any]:
    """P(seen) of each radar by each logged step (dotted lines of the series figure)."""
    import plotly.graph_objects as go

    _total, per = det.over_time()
    return [
        go.Scatter(x=t, y=per[sl, j], name=f"P(seen) by {name}", line={"dash": "dot", "width": 1})
        for j, name in enumerate(det.names)
    ]


__all__ = ["MIN_DRAWN_PD", "drawn_looks", "flight_looks", "looks_trace", "per_radar_traces"]
