"""The plan's CSV files, written by ``radarfly plan`` and by a mission's outputs (:mod:`.mission`).

``waypoints.csv``: the smoothed polyline; ``trajectory.csv``: the time-parameterised spline sampled every
:data:`CSV_PERIOD` s. (Not the autopilot mission files of :mod:`radarfly.export`.)
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from radarfly.planning.trajectory import Trajectory

#: Sample period of ``trajectory.csv``, s.
CSV_PERIOD = 0.1


def write_waypoints_csv(waypoints: np.ndarray, path: Path) -> Path:
    """``s_m,x_m,y_m,z_m`` per waypoint (``s`` the distance along the polyline)."""
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))]
    np.savetxt(
        path,
        np.column_stack([s, waypoints]),
        delimiter=",",
        header="s_m,x_m,y_m,z_m",
        comments="",
        fmt="%.4f",
    )
    return path


def write_trajectory_csv(traj: Trajectory, path: Path, period: float = CSV_PERIOD) -> Path:
    """Write the trajectory every ``period`` s (and at its end): time, position, velocity, accel, yaw."""
    ts = np.r_[np.arange(0.0, traj.duration, period), traj.duration]
    pos, vel, acc, yaw, rate = traj.sample_many(ts)
    header = "t_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,ax_mps2,ay_mps2,az_mps2,yaw_rad,yaw_rate_radps"
    data = np.column_stack([ts, pos, vel, acc, yaw, rate])
    np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.6g")
    return path


__all__ = ["CSV_PERIOD", "write_trajectory_csv", "write_waypoints_csv"]
