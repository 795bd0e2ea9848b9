"""The observation of :class:`~radarfly.envs.RadarAvoidEnv`: its layout, scales and construction.

One flat ``float32`` vector (a ``Box``), in this order (``docs/guide/learning.md`` has the table):

* the vehicle (14): position in the world box scaled to [-1, 1], velocity / :data:`VEL_SCALE`, roll and pitch
  (rad), sin and cos of yaw, body rates / :data:`RATE_SCALE`, height above the terrain / :data:`HEIGHT_SCALE`;
* the goal (4): the vector to the goal / L and its length / L, L the world's horizontal size;
* the ``k`` nearest radars that are on (9 each, nearest first): the vector to the antenna / L (3), the
  ground velocity / :data:`VEL_SCALE` (2), the coverage radius / L, Pd of one look now, line of sight (0/1),
  on (1); an empty slot (fewer than ``k`` radars on) is all zeros. A radar not yet on (``appears_at``) is
  absent: the vehicle does not know it exists;
* the terrain (``g * g``): heights on a ``g x g`` grid of spacing ``s`` centred under the vehicle (world
  axes, row by row from south-west), relative to the vehicle's altitude, / :data:`HEIGHT_SCALE`.

:func:`build` is the specification; :func:`fill` (what the environment calls each step) also picks the
nearest radars and runs as one compiled loop where numba is installed (``runtime/jit.py``), with the same
operations in the same order (tested equal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from radarfly.runtime.jit import AVAILABLE, jit

#: Velocity scale of the observation, m/s.
VEL_SCALE = 10.0
#: Body-rate scale of the observation, rad/s.
RATE_SCALE = 5.0
#: Height scale of the observation (height above terrain, terrain grid), m.
HEIGHT_SCALE = 100.0
#: Features of the vehicle, of the goal and of one radar slot.
N_VEHICLE, N_GOAL, N_RADAR = 14, 4, 9


@dataclass(frozen=True)
class ObservationLayout:
    """Where each part of the observation vector lies."""

    n_radars: int = 4
    """Radar slots ``k``."""
    grid: int = 5
    """Terrain grid side ``g`` (odd: the centre is under the vehicle)."""
    spacing: float = 25.0
    """Terrain grid spacing, m."""

    @property
    def size(self) -> int:
        """Length of the observation vector."""
        return N_VEHICLE + N_GOAL + N_RADAR * self.n_radars + self.grid * self.grid

    @property
    def radar_slice(self) -> slice:
        """The radar slots, ``k * 9`` entries."""
        a = N_VEHICLE + N_GOAL
        return slice(a, a + N_RADAR * self.n_radars)

    @property
    def terrain_slice(self) -> slice:
        """The terrain grid, ``g * g`` entries."""
        a = self.radar_slice.stop
        return slice(a, a + self.grid * self.grid)

    def grid_offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """(x, y) offsets of the grid points from the vehicle, m, row by row from south-west."""
        half = (self.grid - 1) / 2.0
        ax = (np.arange(self.grid) - half) * self.spacing
        gx, gy = np.meshgrid(ax, ax)
        return gx.ravel(), gy.ravel()


def build(
    layout: ObservationLayout,
    out: np.ndarray,
    *,
    pos: np.ndarray,
    vel: np.ndarray,
    euler: np.ndarray,
    omega: np.ndarray,
    ground: np.ndarray,
    goal: np.ndarray,
    centre: np.ndarray,
    half: np.ndarray,
    length: float,
    radars: RadarSlots | None = None,
) -> np.ndarray:
    """Fill ``out`` (float32, ``layout.size``) and return it.

    ``ground`` holds the terrain height under the vehicle first, then at the grid points; ``radars`` the
    slots to fill, nearest first (at most ``layout.n_radars``; None: none).
    """
    out[:] = 0.0
    out[0:3] = (pos - centre) / half
    out[3:6] = vel / VEL_SCALE
    out[6] = euler[0]
    out[7] = euler[1]
    out[8] = math.sin(float(euler[2]))
    out[9] = math.cos(float(euler[2]))
    out[10:13] = omega / RATE_SCALE
    out[13] = (pos[2] - ground[0]) / HEIGHT_SCALE
    to_goal = goal - pos
    out[14:17] = to_goal / length
    out[17] = float(np.linalg.norm(to_goal)) / length
    if radars is not None and len(radars.radius):
        n = min(len(radars.radius), layout.n_radars)
        a = layout.radar_slice.start
        block = out[a : a + N_RADAR * n].reshape(n, N_RADAR)
        block[:, 0:3] = (radars.antenna[:n] - pos) / length
        block[:, 3:5] = radars.velocity[:n] / VEL_SCALE
        block[:, 5] = radars.radius[:n] / length
        block[:, 6] = radars.pd[:n]
        block[:, 7] = radars.sees[:n]
        block[:, 8] = 1.0
    out[layout.terrain_slice] = (ground[1:] - pos[2]) / HEIGHT_SCALE
    return out


def _fill(
    out: np.ndarray, n_radars: int, state: np.ndarray, ground: np.ndarray, goal: np.ndarray,
    centre: np.ndarray, half: np.ndarray, length: float, distance: np.ndarray, antenna: np.ndarray,
    velocity: np.ndarray, radius: np.ndarray, pd: np.ndarray, sees: np.ndarray,
) -> None:  # fmt: skip
    """:func:`build` from the state vector ``state`` (12: pos, vel, euler, body rates), radars chosen here.

    The slots are the ``n_radars`` radars nearest by ``distance`` among those with a finite one (a stable
    order: the lower index first on a tie), as ``np.argsort(distance, kind="stable")`` then the finite
    ones; ``antenna`` (K, 3), ``velocity`` (K, 2), ``radius``, ``pd``, ``sees`` (K,) of every radar.
    """
    for i in range(out.shape[0]):
        out[i] = 0.0
    px, py, pz = state[0], state[1], state[2]
    for i in range(3):
        out[i] = (state[i] - centre[i]) / half[i]
        out[3 + i] = state[3 + i] / VEL_SCALE
        out[10 + i] = state[9 + i] / RATE_SCALE
    out[6] = state[6]
    out[7] = state[7]
    out[8] = math.sin(state[8])
    out[9] = math.cos(state[8])
    out[13] = (pz - ground[0]) / HEIGHT_SCALE
    gx, gy, gz = goal[0] - px, goal[1] - py, goal[2] - pz
    out[14] = gx / length
    out[15] = gy / length
    out[16] = gz / length
    out[17] = math.sqrt(gx * gx + gy * gy + gz * gz) / length
    k = distance.shape[0]
    used = np.zeros(k, dtype=np.bool_)
    a = N_VEHICLE + N_GOAL
    for slot in range(n_radars):
        best = -1
        for j in range(k):
            if not used[j] and distance[j] < math.inf and (best < 0 or distance[j] < distance[best]):
                best = j
        if best < 0:
            break
        used[best] = True
        b = a + N_RADAR * slot
        out[b] = (antenna[best, 0] - px) / length
        out[b + 1] = (antenna[best, 1] - py) / length
        out[b + 2] = (antenna[best, 2] - pz) / length
        out[b + 3] = velocity[best, 0] / VEL_SCALE
        out[b + 4] = velocity[best, 1] / VEL_SCALE
        out[b + 5] = radius[best] / length
        out[b + 6] = pd[best]
        out[b + 7] = 1.0 if sees[best] else 0.0
        out[b + 8] = 1.0
    t0 = a + N_RADAR * n_radars
    for i in range(ground.shape[0] - 1):
        out[t0 + i] = (ground[1 + i] - pz) / HEIGHT_SCALE


fill = jit(_fill)
#: Whether :func:`fill` runs compiled.
COMPILED = AVAILABLE


@dataclass(frozen=True)
class RadarSlots:
    """The radar slots to fill, nearest first: one row per radar."""

    antenna: np.ndarray
    """Antenna positions (n, 3), m."""
    velocity: np.ndarray
    """Ground velocities (n, 2), m/s."""
    radius: np.ndarray
    """Coverage radii (n,), m."""
    pd: np.ndarray
    """Pd of one look now (n,)."""
    sees: np.ndarray
    """Line of sight within reach (n,), bool."""


__all__ = ["HEIGHT_SCALE", "RATE_SCALE", "VEL_SCALE", "ObservationLayout", "RadarSlots", "build", "fill"]
