"""Stitching a replanned trajectory onto the one being flown, C^2 at the junction.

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

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from radarfly.errors import PlanningError
from radarfly.interfaces import ManySamples, Reference, SampledTrajectoryLike, Samples
from radarfly.planning.trajectory import PLAN_SIMPLIFY, Trajectory, simplify_polyline
from radarfly.planning.validity import densify

if TYPE_CHECKING:
    from radarfly.scenario import Scenario
    from radarfly.world import World

class PlannedReference(SampledTrajectoryLike, Protocol):
    """A reference a replan splices onto or into: a planned spline, or a splice or shift of one."""

    @property
    def waypoints(self) -> np.ndarray:
        """The plan's knots (K, 3), m."""
        ...

    @property
    def v_max(self) -> float | None:
        """The time law's speed limit, m/s (None: not known)."""
        ...

    @property
    def a_max(self) -> float | None:
        """The time law's acceleration limit, m/s^2 (None: not known)."""
        ...


@runtime_checkable
class Spliced(Protocol):
    """A reference the replanner has spliced: the times of its junctions."""

    junctions: list[float]
    """Junction times, s, oldest first."""


def junctions_of(ref: object) -> list[float]:
    """The junction times of ``ref`` (none for a reference the replanner has not spliced)."""
    return list(ref.junctions) if isinstance(ref, Spliced) else []


#: Length of the blend window, s (long enough that the correction of a speed mismatch of 1 m/s asks for
#: less than 1 m/s^2).
BLEND_S = 2.0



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

    def __init__(
        self,
        old: ManySamples,
        new: PlannedReference,
        t_join: float,
        offset: float = 0.0,
        blend_s: float = BLEND_S,
    ):
        if not blend_s > 0.0:
            raise ValueError(f"blend_s must be > 0, got {blend_s}")
        self.old = old
        self.new = new
        self.t_join = float(t_join)
        self.offset = float(offset)
        self.blend_s = float(blend_s)
        self.duration = self.t_join + max(float(new.duration) - self.offset, self.blend_s)
        self.junctions: list[float] = [*junctions_of(old), self.t_join]
        self.waypoints = new.waypoints
        self.v_max = new.v_max
        self.a_max = new.a_max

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


class ShiftedReference:
    """A reference delayed by ``shift`` s: ``sample(t) = ref.sample(t - shift)``.

    The replanner rejoins the flown reference after a local detour with it (the detour takes longer, so
    the rest of the old reference is flown ``shift`` s later).
    """

    def __init__(self, ref: PlannedReference, shift: float) -> None:
        self.ref = ref
        self.shift = float(shift)
        self.duration = float(ref.duration) + self.shift
        self.waypoints = ref.waypoints
        self.v_max = ref.v_max
        self.a_max = ref.a_max

    def sample_many(self, ts: np.ndarray) -> Samples:
        """The delayed reference's samples (as :meth:`StitchedTrajectory.sample_many`)."""
        return self.ref.sample_many(np.asarray(ts, dtype=float) - self.shift)

    def sample(self, t: float) -> Reference:
        """The delayed reference at ``t``, s."""
        return self.ref.sample(float(t) - self.shift)


def _leaves_safe_set(traj: Trajectory, t_from: float, world: World | None, scn: Scenario) -> bool:
    """Whether the spline leaves the safe set after ``t_from`` (sampled every 0.1 s).

    The bounds, the clearance, or a still radar's coverage + margin of ``world``.
    """
    if world is None:
        return False
    ts = np.arange(t_from, traj.duration + 0.1, 0.1)
    p = traj.sample_many(ts)[0]
    b = world.bounds
    out = np.any((p < b[:, 0] - 1e-6) | (p > b[:, 1] + 1e-6), axis=1)
    out |= world.clearance(p) < float(scn.mission.clearance)
    return bool(out.any() or world.detected(p, margin=float(scn.mission.margin)).any())


def trajectory_from(
    scn: Scenario, path: np.ndarray, vel: np.ndarray, world: World | None = None, keep_from: int | None = None
) -> tuple[Trajectory, float, str]:
    """The new spline through ``path`` with a run-up behind its start along ``vel``; (it, start's time, note).

    The run-up (``|vel|^2 / a_max`` long, at least 2 m) is geometry only: the flight joins the spline at
    ``path[0]``, whose time on it is returned. The spline is checked against ``world`` (the still radars
    known, the bounds, the clearance) and refitted with more knots where it bulges out
    (:meth:`Trajectory.from_waypoints` with the world); if that fails it starts at rest at ``path[0]``
    without a run-up (the note says so). ``keep_from``: the vertices from this index on are kept as they are
    (not simplified: a densified run-out pins the spline to its line).
    """
    cfg = scn.trajectory
    path = np.asarray(path, dtype=float)
    if keep_from is None:
        path = path[simplify_polyline(path, PLAN_SIMPLIFY)]
    else:
        head = path[: keep_from + 1]
        path = np.vstack([head[simplify_polyline(head, PLAN_SIMPLIFY)], path[keep_from + 1 :]])
    speed = float(np.linalg.norm(vel))
    kw = {"yaw": cfg.yaw, "yaw_fixed": cfg.yaw_fixed}
    attempts: list[np.ndarray] = []
    if speed > 0.3:
        run = float(np.clip(speed * speed / float(cfg.a_max), 2.0, 200.0))
        attempts.append(np.vstack([path[0] - vel / speed * run, path]))
    attempts.append(path)
    first: tuple[Trajectory, float] | None = None
    for wp in attempts:
        try:  # checked and refitted where it bulges (the run-up is checked too: it must not bulge out)
            traj = Trajectory.from_waypoints(
                wp,
                cfg.v_max,
                cfg.a_max,
                **kw,  # type: ignore[arg-type]
                world=world,
                margin=scn.mission.margin,
                clearance=scn.mission.clearance,
                time_spacing="coarse",
            )
        except PlanningError:
            continue
        knot = int(np.argmin(np.linalg.norm(traj.waypoints - path[0], axis=1)))
        offset = traj.knot_time(knot)
        if first is None:
            first = (traj, offset)
        if not _leaves_safe_set(traj, offset, world, scn):
            return traj, offset, ("" if len(wp) > len(path) else "started at rest (no run-up)")
    if first is None:
        traj = Trajectory.from_waypoints(
            path,
            cfg.v_max,
            cfg.a_max,
            **kw,  # type: ignore[arg-type]
            time_spacing="coarse",
        )
        return traj, 0.0, "the spline leaves the safe set"
    return first[0], first[1], "the spline leaves the safe set"


#: Knot spacing of a rejoin's run-out, m.
RUNOUT_KNOT_M = 15.0
#: The new spline and the flown reference must meet within this at the rejoin point (m, m/s), else the
#: whole remaining path is splined (a blend between references apart would ask for a large acceleration).
REJOIN_TOLERANCE_M, REJOIN_TOLERANCE_MPS = 1.0, 1.5
#: Where the flown reference misses the rejoin point (it cuts a corner of the old plan there), the rejoin
#: moves on along the old plan, in steps of ``REJOIN_STEP_M``, at most ``REJOIN_SEARCH_M`` (m of path).
REJOIN_STEP_M, REJOIN_SEARCH_M = 5.0, 150.0


def _rejoin_point(
    old: SampledTrajectoryLike, path: np.ndarray, rejoin: int, t_j: float
) -> tuple[np.ndarray, int]:
    """``(path, rejoin)`` with the rejoin moved on along the old plan to where ``old`` passes close.

    The first point of ``path[rejoin:]`` (every :data:`REJOIN_STEP_M`, up to :data:`REJOIN_SEARCH_M` on)
    that the flown reference passes within half of :data:`REJOIN_TOLERANCE_M` (on its 0.05 s grid), else
    the closest of them; inserted in the path (on the old leg) when it is not a vertex. The given point
    when ``old`` passes it that close.
    """
    tail = np.asarray(path[rejoin:], dtype=float)
    ts = np.arange(t_j, float(old.duration) + 0.05, 0.05)
    ref = old.sample_many(ts)[0]
    d0 = ref - tail[0]
    if np.min(np.einsum("ij,ij->i", d0, d0)) <= (0.5 * REJOIN_TOLERANCE_M) ** 2:
        return path, rejoin
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(tail, axis=0), axis=1))]
    along = np.arange(0.0, min(REJOIN_SEARCH_M, s[-1]) + 1e-9, REJOIN_STEP_M)
    cand = np.column_stack([np.interp(along, s, tail[:, i]) for i in range(3)])
    # |ref - q|^2 for every candidate and sample: |ref|^2 - 2 ref.q + |q|^2 (one matrix product)
    d2 = (
        np.einsum("ij,ij->i", ref, ref)[None, :]
        - 2.0 * cand @ ref.T
        + np.einsum("ij,ij->i", cand, cand)[:, None]
    )
    d = np.sqrt(np.maximum(d2.min(axis=1), 0.0))
    close = np.flatnonzero(d <= 0.5 * REJOIN_TOLERANCE_M)
    k = int(close[0]) if close.size else int(np.argmin(d))
    if k == 0:
        return path, rejoin
    m = int(np.searchsorted(s, along[k] - 1e-9))  # the tail's vertex at or after the point
    if s[m] - along[k] <= 1e-9:
        return path, rejoin + m
    head = np.vstack([path[: rejoin + m], cand[k][None, :]])
    return np.vstack([head, path[rejoin + m :]]), rejoin + m


def time_near(ref: SampledTrajectoryLike, point: np.ndarray, t_lo: float, t_hi: float) -> float:
    """The time in ``[t_lo, t_hi]`` at which ``ref`` passes closest to ``point`` (0.05 s grid, refined), s."""
    ts = np.arange(t_lo, t_hi + 0.05, 0.05)
    d = np.linalg.norm(ref.sample_many(ts)[0] - point, axis=1)
    k = int(np.argmin(d))
    fine = np.linspace(ts[max(k - 1, 0)], ts[min(k + 1, len(ts) - 1)], 41)
    return float(fine[int(np.argmin(np.linalg.norm(ref.sample_many(fine)[0] - point, axis=1)))])


def rejoin_reference(
    scn: Scenario,
    old: PlannedReference,
    path: np.ndarray,
    rejoin: int,
    vel: np.ndarray,
    t_j: float,
    world: World,
    blend_s: float = BLEND_S,
) -> tuple[StitchedTrajectory, str] | None:
    """A local detour: the new spline from the junction to ``path[rejoin]``, then ``old`` delayed (or None).

    ``path[rejoin:]`` is the old plan (the splice kept it), so the old reference passes ``path[rejoin]``;
    the new spline runs through ``path[:rejoin + 1]`` and on along the old plan for a run-out (twice the
    braking distance plus the blend, so it is still at speed through the second blend), and the flight
    rejoins ``old``, delayed by the detour's extra time, with a second C^2 blend at the time the new spline
    passes ``path[rejoin]``. The new spline's time law then covers the detour, not the whole remaining
    path. Where the flown reference cuts a corner of the old plan at ``path[rejoin]``, the rejoin moves on
    along the old plan to a point it passes (:func:`_rejoin_point`). None when the rest is too short for
    it, the references do not meet or the junctions would overlap (the caller then splines the whole path).
    """
    cfg = scn.trajectory
    v, a = float(cfg.v_max), float(cfg.a_max)
    runout = 2.0 * v * v / a + v * blend_s
    path, rejoin = _rejoin_point(old, np.asarray(path, dtype=float), rejoin, t_j)
    tail = np.asarray(path[rejoin:], dtype=float)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(tail, axis=0), axis=1))]
    if len(tail) < 2 or s[-1] < runout + 2.0 * v * blend_s:
        return None
    rejoin_pt = np.asarray(path[rejoin], dtype=float)
    t_old = time_near(old, rejoin_pt, t_j, float(old.duration))
    a_old = old.sample(t_old)
    if np.linalg.norm(a_old.pos - rejoin_pt) > REJOIN_TOLERANCE_M:
        return None  # the flown reference does not pass the rejoin point (checked before any spline)
    m = int(np.searchsorted(s, runout))
    cut = tail[m - 1] + (tail[m] - tail[m - 1]) * (runout - s[m - 1]) / max(s[m] - s[m - 1], 1e-9)
    # the run-out densified (every RUNOUT_KNOT_M): the spline is pinned to the old line from the rejoin on
    run = densify(np.vstack([tail[:m], cut[None, :]]), RUNOUT_KNOT_M)
    geometry = np.vstack([path[:rejoin], run])
    traj, offset, note = trajectory_from(scn, geometry, vel, world, keep_from=rejoin)
    tau = time_near(traj, rejoin_pt, offset, traj.duration)
    t_r = t_j + (tau - offset)
    if t_r < t_j + blend_s or t_r + blend_s > t_j + (traj.duration - offset):
        return None
    a_new = traj.sample(tau)
    if (
        np.linalg.norm(a_new.pos - a_old.pos) > REJOIN_TOLERANCE_M
        or np.linalg.norm(a_new.vel - a_old.vel) > REJOIN_TOLERANCE_MPS
    ):
        return None  # the two references do not meet there: no blend between them
    first = StitchedTrajectory(old, traj, t_j, offset, blend_s)
    shifted = ShiftedReference(old, t_r - t_old)
    out = StitchedTrajectory(first, shifted, t_r, offset=t_r, blend_s=blend_s)
    return out, "; ".join(x for x in (note, f"rejoined the flown reference at {t_r:.1f} s") if x)


__all__ = [
    "BLEND_S",
    "ShiftedReference",
    "StitchedTrajectory",
    "rejoin_reference",
    "smoothstep5",
    "time_near",
    "trajectory_from",
]
