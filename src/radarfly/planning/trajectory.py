"""Time-parameterised cubic-spline trajectories through waypoints (the paper's section 5.1 smoothing).

Geometry
    A C^2 cubic spline ``S(u)`` through the waypoints (``scipy.interpolate.CubicSpline``), ``u`` the
    cumulative chord length (m), with natural ends (``S'' = 0``; :func:`fit_geometry` says why). A cubic
    spline is C^2 at every knot by construction, so there is no velocity or acceleration jump at a waypoint
    (the paper's "instability at junction nodes").

Time law
    ``u(t)`` along the spline (:mod:`radarfly.planning.time_law`): the time-optimal profile under the speed
    and acceleration limits, smoothed, fitted as a C^2 spline and stretched to meet the binding limit.

Checks against the world
    With ``world`` given, the spline (not the polyline) is sampled every <= 1 m of arc and each sample must be
    inside the bounds, at least ``clearance`` above the terrain and not ``world.detected(p, margin)``. Where
    the spline bulges into a zone, the midpoints of the offending waypoint intervals are added as waypoints
    and the spline is refitted, up to ``max_refits`` times.

Anything with ``duration`` and ``sample(t)`` can be flown (:class:`TrajectoryLike`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np
from scipy.interpolate import CubicSpline

from radarfly.errors import PlanningError
from radarfly.interfaces import Reference
from radarfly.planning.time_law import TimeLaw, time_law

if TYPE_CHECKING:
    from radarfly.world import World

#: Spacing of the spline samples checked against the world, m of arc.
CHECK_SPACING = 1.0

#: Simplification tolerance used for planned paths, m: half the planners' smoothing buffer.
PLAN_SIMPLIFY = 0.25


class Trajectory:
    """A C^2 cubic spline through waypoints with a speed- and acceleration-limited time law.

    Build one with :meth:`from_waypoints`; see the module docstring for the method.

    Attributes
    ----------
    waypoints : numpy.ndarray
        (K, 3) knots of the spline, m: the given waypoints plus any inserted by the world check.
    duration : float
        Flight time from the first to the last waypoint, s.
    length : float
        Arc length of the spline, m.
    v_max, a_max : float
        The limits, m/s and m/s^2.
    refits : int
        How many times waypoints were inserted because the spline bulged into a zone.
    """

    def __init__(
        self,
        geometry: CubicSpline,
        law: TimeLaw,
        waypoints: np.ndarray,
        *,
        v_max: float,
        a_max: float,
        yaw: Literal["fixed", "velocity"],
        yaw_fixed: float,
        refits: int = 0,
    ) -> None:
        self._geometry = geometry
        self._d1 = geometry.derivative(1)
        self._d2 = geometry.derivative(2)
        self._law = law
        self._u_dot = law.spline.derivative(1)
        self._u_ddot = law.spline.derivative(2)
        self.waypoints = waypoints
        self.v_max = float(v_max)
        self.a_max = float(a_max)
        self.yaw_mode = yaw
        self.yaw_fixed = float(yaw_fixed)
        self.refits = refits
        self._u_end = float(geometry.x[-1])
        self._yaw_spline = _yaw_spline(geometry, self._d1, self._d2) if yaw == "velocity" else None
        self.length = float(_arc_table(self._d1, self._u_end)[1][-1])

    # ---- construction ---------------------------------------------------------------------------------

    @classmethod
    def from_waypoints(
        cls,
        waypoints: np.ndarray,
        v_max: float,
        a_max: float,
        *,
        yaw: Literal["fixed", "velocity"] = "fixed",
        yaw_fixed: float = 0.0,
        world: World | None = None,
        margin: float = 0.0,
        clearance: float = 0.0,
        simplify: float = 0.0,
        max_refits: int = 12,
        time_spacing: float | Literal["coarse"] | None = None,
    ) -> Trajectory:
        """Fit, re-check against ``world`` (optional) and time-parameterise a spline through ``waypoints``.

        Parameters
        ----------
        waypoints
            (K, 3) positions, m, K >= 2; consecutive duplicates are dropped.
        v_max, a_max
            Speed (m/s) and acceleration (m/s^2) limits along the whole curve.
        yaw
            ``"fixed"``: constant ``yaw_fixed``; ``"velocity"``: along the horizontal direction of travel.
        yaw_fixed
            Yaw of the fixed mode, rad.
        world
            When given, the spline is checked every 1 m against bounds, ``clearance`` and
            ``world.detected(p, margin)`` and refitted where it bulges.
        margin, clearance
            Distance outside every coverage sphere and height above the terrain the spline must keep, m.
        simplify
            Tolerance, m, of a Ramer-Douglas-Peucker pass that drops waypoints the polyline hardly bends at
            before fitting (0: interpolate every waypoint). Densely polished paths hug curved boundaries with
            vertices every few metres; fitting all of them makes the curvature, hence the acceleration
            reference, ripple. Dropped waypoints are the first ones put back where the spline bulges.
        max_refits
            Rounds of waypoint insertion at most.
        time_spacing
            The time law's grid (:func:`~radarfly.planning.time_law.time_law`): None, the plan's fine
            0.25 m grid; ``"coarse"``, the replanner's (:func:`~radarfly.planning.time_law.coarse_spacing`).

        Raises
        ------
        ValueError
            Bad arguments (fewer than two distinct waypoints, non-positive limits, unknown yaw mode).
        PlanningError
            When the spline still violates a constraint after ``max_refits`` refits.
        """
        wp = _clean(waypoints)
        if not (v_max > 0.0 and a_max > 0.0 and np.isfinite(v_max) and np.isfinite(a_max)):
            raise ValueError(f"v_max and a_max must be finite and > 0, got {v_max}, {a_max}")
        if yaw not in ("fixed", "velocity"):
            raise ValueError(f"yaw must be 'fixed' or 'velocity', got {yaw!r}")
        keep = simplify_polyline(wp, simplify) if simplify > 0.0 else np.arange(len(wp))
        geometry = fit_geometry(wp[keep])
        refits = 0
        if world is not None:
            geometry, keep, refits = _refit_until_clear(wp, keep, world, margin, clearance, max_refits)
        wp = geometry(geometry.x)
        law = time_law(geometry, v_max, a_max, time_spacing)
        return cls(geometry, law, wp, v_max=v_max, a_max=a_max, yaw=yaw, yaw_fixed=yaw_fixed, refits=refits)

    # ---- queries --------------------------------------------------------------------------------------

    @property
    def duration(self) -> float:
        """Flight time, s."""
        return self._law.duration

    def sample(self, t: float) -> Reference:
        """Return the reference at time ``t`` (s), clamped to ``[0, duration]``."""
        pos, vel, acc, yaw, rate = self.sample_many(np.array([float(t)]))
        return Reference(pos[0], vel[0], acc[0], float(yaw[0]), float(rate[0]))

    def sample_many(
        self, ts: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Sample many times at once (vectorised :meth:`sample`).

        Returns ``(pos (N, 3) m, vel (N, 3) m/s, acc (N, 3) m/s^2, yaw (N,) rad, yaw_rate (N,) rad/s)`` at
        times ``ts`` (N,), s.
        """
        t = np.clip(np.asarray(ts, dtype=float).reshape(-1), 0.0, self.duration)
        k = self._law.scale
        ti = t / k
        u = np.clip(self._law.spline(ti), 0.0, self._u_end)
        ud = self._u_dot(ti) / k
        udd = self._u_ddot(ti) / (k * k)
        d1, d2 = self._d1(u), self._d2(u)
        pos = self._geometry(u)
        vel = d1 * ud[:, None]
        acc = d2 * (ud * ud)[:, None] + d1 * udd[:, None]
        if self._yaw_spline is None:
            yaw = np.full(len(t), self.yaw_fixed)
            rate = np.zeros(len(t))
        else:
            yaw = self._yaw_spline(u)
            rate = self._yaw_spline.derivative(1)(u) * ud
        return pos, vel, acc, yaw, rate

    def positions(self, spacing: float = CHECK_SPACING) -> np.ndarray:
        """Points of the spline every ``spacing`` m of arc (and its end), (N, 3) m."""
        return _arc_samples(self._geometry, self._d1, spacing)

    def knot_times(self) -> np.ndarray:
        """Return the times at which the trajectory passes its waypoints, (K,) s."""
        spline = self._law.spline
        out = [0.0]
        for u in self._geometry.x[1:-1]:
            roots = spline.solve(float(u), extrapolate=False)
            out.append(float(roots[0]) * self._law.scale)
        out.append(self.duration)
        return np.array(out)

    def knot_time(self, i: int) -> float:
        """The time at which the trajectory passes waypoint ``i``, s (one entry of :meth:`knot_times`).

        By bisection on the monotonic time law (to 1e-12 of the duration) rather than :meth:`knot_times`'
        root finding over the whole law: the replanner needs one knot in a few microseconds.
        """
        x = self._geometry.x
        u = float(x[i])
        if i <= 0 or u <= 0.0:
            return 0.0
        if i >= len(x) - 1:
            return self.duration
        spline, lo, hi = self._law.spline, 0.0, float(self._law.spline.x[-1])
        while hi - lo > 1e-12 * max(hi, 1.0):
            mid = 0.5 * (lo + hi)
            if float(spline(mid)) < u:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi) * self._law.scale

    def __repr__(self) -> str:
        return (
            f"Trajectory({len(self.waypoints)} waypoints, {self.length:.1f} m, {self.duration:.1f} s, "
            f"v_max={self.v_max}, a_max={self.a_max}, yaw={self.yaw_mode!r})"
        )


# ---- geometry ---------------------------------------------------------------------------------------------


def _clean(waypoints: np.ndarray) -> np.ndarray:
    wp = np.asarray(waypoints, dtype=float)
    if wp.ndim != 2 or wp.shape[1] != 3:
        raise ValueError(f"waypoints must have shape (K, 3), got {wp.shape}")
    if not np.all(np.isfinite(wp)):
        raise ValueError("waypoints must be finite")
    keep = np.r_[True, np.linalg.norm(np.diff(wp, axis=0), axis=1) > 1e-9]
    wp = wp[keep]
    if len(wp) < 2:
        raise ValueError("need at least two distinct waypoints")
    return wp


def fit_geometry(waypoints: np.ndarray) -> CubicSpline:
    """Fit the natural cubic spline through ``waypoints`` on the cumulative chord length, m.

    Natural (``S'' = 0``) rather than clamped (``S' = 0``) ends: a clamped end makes ``|S'|`` fall to zero
    over the whole last waypoint interval, a parameter-speed degeneracy that the time law would have to undo;
    zero velocity at the ends is the time law's job (``du/dt = 0`` there).
    """
    u = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))]
    return CubicSpline(u, waypoints, bc_type="natural", axis=0)


def _arc_table(d1: CubicSpline, u_end: float, n_min: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """``(u, s(u))`` on a dense grid: the arc length from the start, by the trapezoid rule."""
    n = max(n_min, int(np.ceil(u_end / 0.2)) + 1)
    u = np.linspace(0.0, u_end, n)
    speed = np.linalg.norm(d1(u), axis=1)
    s = np.r_[0.0, np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(u))]
    return u, s


def _arc_samples(geometry: CubicSpline, d1: CubicSpline, spacing: float) -> np.ndarray:
    u, s = _arc_table(d1, float(geometry.x[-1]))
    targets = np.r_[np.arange(0.0, s[-1], spacing), s[-1]]
    return geometry(np.interp(targets, s, u))


def _violations(points: np.ndarray, world: World, margin: float, clearance: float) -> np.ndarray:
    """Where spline samples break a constraint: bounds, clearance or detection, (N,) bool."""
    b = world.bounds
    outside = np.any((points < b[:, 0] - 1e-9) | (points > b[:, 1] + 1e-9), axis=1)
    low = world.clearance(points) < clearance
    return outside | low | world.detected(points, margin=margin)


def _refit_until_clear(
    wp: np.ndarray, keep: np.ndarray, world: World, margin: float, clearance: float, max_refits: int
) -> tuple[CubicSpline, np.ndarray, int]:
    """Refit with more knots where the spline through ``wp[keep]`` breaks a constraint.

    In an offending knot interval the middle one of the waypoints dropped by the simplification is put back;
    when there is none, the interval's midpoint is added as a new waypoint.
    """
    keep = np.asarray(keep)
    for round_ in range(max_refits + 1):
        geometry = fit_geometry(wp[keep])
        d1 = geometry.derivative(1)
        u, s = _arc_table(d1, float(geometry.x[-1]))
        us = np.interp(np.r_[np.arange(0.0, s[-1], CHECK_SPACING), s[-1]], s, u)
        bad = _violations(geometry(us), world, margin, clearance)
        if not bad.any():
            return geometry, keep, round_
        if round_ == max_refits:
            break
        intervals = np.unique(
            np.clip(np.searchsorted(geometry.x, us[bad], side="right") - 1, 0, len(keep) - 2)
        )
        wp, keep = _add_knots(wp, keep, intervals)
    worst = geometry(us[bad])
    raise PlanningError(
        f"the spline through the waypoints still leaves the safe set after {max_refits} refits "
        f"({int(bad.sum())} samples, e.g. at {np.round(worst[0], 1).tolist()}): check that the waypoints "
        "themselves are valid with this margin and clearance"
    )


def _add_knots(wp: np.ndarray, keep: np.ndarray, intervals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Put back a dropped waypoint, or insert a midpoint, in each knot interval ``keep[i] -> keep[i + 1]``."""
    wp = wp.copy()
    extra: list[int] = []
    for i in intervals.tolist():
        lo, hi = int(keep[i]), int(keep[i + 1])
        if hi - lo > 1:
            extra.append((lo + hi) // 2)
        else:
            wp = np.insert(wp, hi, 0.5 * (wp[lo] + wp[hi]), axis=0)
            keep = np.where(keep >= hi, keep + 1, keep)
            extra = [e + 1 if e >= hi else e for e in extra]
            extra.append(hi)
    return wp, np.union1d(keep, np.array(extra, dtype=np.intp))


def simplify_polyline(points: np.ndarray, tol: float) -> np.ndarray:
    """Return the vertices kept by Ramer-Douglas-Peucker with tolerance ``tol`` (m); ends always kept."""
    p = np.asarray(points, dtype=float)
    keep = np.zeros(len(p), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(p) - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        a, b = p[i], p[j]
        ab = b - a
        t = np.clip((p[i + 1 : j] - a) @ ab / max(float(ab @ ab), 1e-300), 0.0, 1.0)
        d = np.linalg.norm(p[i + 1 : j] - (a + t[:, None] * ab), axis=1)
        k = int(np.argmax(d))
        if d[k] > tol:
            m = i + 1 + k
            keep[m] = True
            stack.extend([(i, m), (m, j)])
    return np.flatnonzero(keep)


# ---- yaw ---------------------------------------------------------------------------------------------------


def _yaw_spline(geometry: CubicSpline, d1: CubicSpline, d2: CubicSpline) -> CubicSpline:
    """Yaw along the horizontal tangent as a C^2 function of ``u`` (held where the tangent is vertical)."""
    u = np.linspace(0.0, float(geometry.x[-1]), max(400, int(geometry.x[-1] / 1.0) + 1))
    t = d1(u)
    # At the clamped ends S' = 0: the direction of travel is that of S''.
    t[0], t[-1] = d2(u[:1])[0], -d2(u[-1:])[0]
    h = np.hypot(t[:, 0], t[:, 1])
    ok = h > 1e-6 * max(float(h.max()), 1e-12)
    if not ok.any():
        return CubicSpline(u[[0, -1]], np.zeros(2))
    yaw = np.full(len(u), np.nan)
    yaw[ok] = np.arctan2(t[ok, 1], t[ok, 0])
    idx = np.where(ok, np.arange(len(u)), 0)
    np.maximum.accumulate(idx, out=idx)
    first = int(np.argmax(ok))
    yaw = yaw[np.maximum(idx, first)]
    yaw[:first] = yaw[first]
    return CubicSpline(u, np.unwrap(yaw))
