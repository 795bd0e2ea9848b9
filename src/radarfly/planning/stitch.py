"""Stitching a replanned trajectory onto the one being flown, C^2 at the junction (issue 13).

At the junction time ``t_j`` the flown reference ``old`` hands over to the new plan's trajectory ``new``
(sampled at ``tau = offset + t - t_j``: ``offset`` is the time at which ``new`` passes the junction
point). Over the blend window ``[t_j, t_j + T]`` the reference is

    r(t) = o(t) + sigma(s) (n(t) - o(t)),   s = (t - t_j) / T,   sigma(s) = 10 s^3 - 15 s^4 + 6 s^5,

with ``o`` and ``n`` the two references. ``sigma`` and its first two derivatives vanish at ``s = 0`` and
``sigma = 1``, ``sigma' = sigma'' = 0`` at ``s = 1``, so position, velocity and acceleration (and yaw and
yaw rate) are continuous at both ends of the window whatever the two references are, as long as each is
C^2 (``tests/test_replan.py`` checks the junction to 1e-9 and that the blended derivatives are the
derivatives of the blended position). After the window it is ``new`` alone. The replanner builds ``new``
to pass the junction point close to the flown velocity (a run-up behind it, :mod:`radarfly.planning.
replan`), so the blend corrects a small mismatch only.

A stitched trajectory can itself be the ``old`` of the next junction: :attr:`junctions` lists them all.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from radarfly.interfaces import Reference

#: Length of the blend window, s (long enough that the correction of a speed mismatch of 1 m/s asks for
#: less than 1 m/s^2).
BLEND_S = 2.0

Samples = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def smoothstep5(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``sigma(s) = 10 s^3 - 15 s^4 + 6 s^5`` on ``s`` clipped to [0, 1], and its first two derivatives."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    s2 = s * s
    sigma = s2 * s * (10.0 - 15.0 * s + 6.0 * s2)
    d1 = 30.0 * s2 * (1.0 - s) ** 2
    d2 = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)
    return sigma, d1, d2


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


class StitchedTrajectory:
    """``old`` until ``t_join``, a C^2 blend into ``new`` over ``blend_s``, then ``new`` (module doc).

    Parameters
    ----------
    old
        The reference flown so far (``duration``, ``sample_many``).
    new
        The new plan's trajectory.
    t_join
        The junction time, s (on the flight's clock).
    offset
        The time of ``new`` that corresponds to ``t_join``, s.
    blend_s
        The blend window, s.
    """

    def __init__(self, old: Any, new: Any, t_join: float, offset: float = 0.0, blend_s: float = BLEND_S):
        if not blend_s > 0.0:
            raise ValueError(f"blend_s must be > 0, got {blend_s}")
        self.old = old
        self.new = new
        self.t_join = float(t_join)
        self.offset = float(offset)
        self.blend_s = float(blend_s)
        self.duration = self.t_join + max(float(new.duration) - self.offset, self.blend_s)
        self.junctions: list[float] = [*getattr(old, "junctions", []), self.t_join]
        self.waypoints = new.waypoints
        self.v_max = getattr(new, "v_max", None)
        self.a_max = getattr(new, "a_max", None)

    def sample(self, t: float) -> Reference:
        """The reference at ``t`` (s), clamped to ``[0, duration]``."""
        pos, vel, acc, yaw, rate = self.sample_many(np.array([float(t)]))
        return Reference(pos[0], vel[0], acc[0], float(yaw[0]), float(rate[0]))

    def _new(self, t: np.ndarray) -> Samples:
        return self.new.sample_many(self.offset + (t - self.t_join))  # type: ignore[no-any-return]

    def blended(self, t: np.ndarray) -> Samples:
        """The blend formula of the module docstring at times ``t`` >= ``t_join`` (unclipped), s."""
        t = np.asarray(t, dtype=float).reshape(-1)
        op, ov, oa, oy, orate = self.old.sample_many(t)
        n_p, n_v, n_a, n_y, n_rate = self._new(t)
        sig, d1, d2 = smoothstep5((t - self.t_join) / self.blend_s)
        d1 = d1 / self.blend_s
        d2 = d2 / (self.blend_s * self.blend_s)
        dp, dv, da = n_p - op, n_v - ov, n_a - oa
        s, s1, s2 = sig[:, None], d1[:, None], d2[:, None]
        pos = op + s * dp
        vel = ov + s * dv + s1 * dp
        acc = oa + s * da + 2.0 * s1 * dv + s2 * dp
        dy = _wrap(n_y - oy)
        yaw = oy + sig * dy
        rate = orate + sig * (n_rate - orate) + d1 * dy
        return pos, vel, acc, yaw, rate

    def sample_many(self, ts: np.ndarray) -> Samples:
        """Sample many times at once: ``(pos, vel, acc, yaw, yaw_rate)`` as :meth:`Trajectory.sample_many`."""
        t = np.clip(np.asarray(ts, dtype=float).reshape(-1), 0.0, self.duration)
        n = len(t)
        pos, vel, acc = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        yaw, rate = np.empty(n), np.empty(n)
        before = t < self.t_join
        window = ~before & (t < self.t_join + self.blend_s)
        after = ~before & ~window
        for sel, fn in ((before, self.old.sample_many), (window, self.blended), (after, self._new)):
            if sel.any():
                p, v, a, y, r = fn(t[sel])
                pos[sel], vel[sel], acc[sel], yaw[sel], rate[sel] = p, v, a, y, r
        return pos, vel, acc, yaw, rate

    def positions(self, spacing: float = 1.0) -> np.ndarray:
        """Points of the whole stitched reference about every ``spacing`` m, (N, 3) m."""
        v = float(self.v_max or 1.0)
        n = max(2, int(np.ceil(self.duration * v / max(spacing, 1e-3))) + 1)
        return self.sample_many(np.linspace(0.0, self.duration, n))[0]

    def __repr__(self) -> str:
        return f"StitchedTrajectory({len(self.junctions)} junctions, {self.duration:.1f} s)"


__all__ = ["BLEND_S", "StitchedTrajectory", "smoothstep5"]
