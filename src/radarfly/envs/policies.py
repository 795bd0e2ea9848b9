"""Baseline policies of ``radarfly/RadarAvoid-v0`` and an episode runner.

A policy is called as ``policy.reset(obs, info)`` after each ``env.reset`` and ``policy(obs, info) ->
action`` every step. :class:`PlannedPolicy` (the paper's cascade along the planned spline) and
:class:`StraightPolicy` read the environment they fly (``env.unwrapped``): they are baselines with the
model's knowledge, not learners. :class:`RandomPolicy` draws uniform actions.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np


class Policy(Protocol):
    """What :func:`run_episode` calls."""

    def reset(self, obs: np.ndarray, info: dict[str, Any]) -> None:
        """Start an episode (after ``env.reset``)."""

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The action for this step."""


def _unwrapped(env: Any) -> Any:
    u = getattr(env, "unwrapped", env)
    if u.action_mode != "acceleration":
        raise ValueError("this baseline flies accelerations: make the environment with action='acceleration'")
    return u


class PlannedPolicy:
    """The paper's cascade along the planned spline: plan once at ``reset``, then the position law.

    At ``reset`` the mission is planned as ``rf.fly`` plans it (the radars known at take-off,
    :func:`radarfly.pipeline.prepare_mission` without the online replanner) on a work budget: the scenario's
    ``[planner] max_samples``, or ``max_samples`` when it sets none (a random mission keeps the campaign's
    budget, so its plan is the campaign flight's). Each step the cascade's position law (FL + IT-ASMC, the
    controller's own gains and anti-windup, frozen while the environment's shield holds the vehicle)
    gives the desired acceleration towards the spline's reference at the step's time, scaled to the action.

    With ``replan=True`` it also polls the pipeline's online replanner
    (:class:`radarfly.planning.replan.Replanner`, as ``rf.fly`` does in a world with radars that appear or
    move) at each step and follows the new reference it returns, as the campaign's flight does.

    Parameters
    ----------
    env
        The environment (``action="acceleration"``), wrapped or not.
    max_samples
        The planner's work budget for a scenario that sets no ``[planner] max_samples``.
    replan
        Poll the online replanner (a world with radars that appear or move only).
    """

    def __init__(self, env: Any, max_samples: int = 3000, replan: bool = True) -> None:
        self.env = env
        self.max_samples = int(max_samples)
        self.replan = bool(replan)
        self.trajectory: Any = None
        self.plan: Any = None
        self.replanner: Any = None

    def reset(self, obs: np.ndarray, info: dict[str, Any]) -> None:
        """Plan the episode's mission."""
        from radarfly import pipeline
        from radarfly.control.cascade import LpvMpcItasmc

        u = _unwrapped(self.env)
        scn = u.scenario
        if u.mission_index is None and scn.planner.max_samples is None:  # a work budget, not the clock
            planner = scn.planner.model_copy(update={"max_samples": self.max_samples})
            scn = scn.model_copy(update={"planner": planner})
        prep = pipeline.prepare_mission(scn, int(scn.seed), world=u.world, replan=False)
        self.plan, self.trajectory = prep.plan, prep.trajectory
        u.yaw_reference = self.trajectory  # the inner steps fly the reference's yaw, as in rf.fly
        self.ctrl = LpvMpcItasmc(u.params, None, prep.controller_config)
        self.ctrl.reset()
        self.replanner = None
        self._t_polled = -math.inf
        if self.replan and u.world.has_timed_radars:
            from radarfly.planning.replan import Replanner, ReplanSettings

            self.replanner = Replanner(
                scn,
                u.world,
                prep.plan.waypoints,
                prep.trajectory,
                ReplanSettings(),
                seed=int(scn.seed),
                extra_time=float(scn.sim.extra_time_s),
                max_time=float(scn.sim.max_time_s),
            )

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The cascade's desired acceleration at this step, as a normalised action (float64)."""
        u = _unwrapped(self.env)
        t = u.k * u.dt
        rp = self.replanner
        if rp is not None:  # polled at the inner steps flown since the last call and now, as rf.fly polls
            for t_i, meas in [*u.inner_inputs, (t, u.meas)]:
                if t_i > self._t_polled and t_i >= rp.next_check:
                    new = rp.poll(t_i, meas)
                    if new is not None:
                        self.trajectory = u.yaw_reference = new
            self._t_polled = t
        self.ctrl._freeze = u.ctrl._freeze  # the flown inversion's and shield's anti-windup flags
        v = self.ctrl.position_command(u.meas, self.trajectory.sample(t))
        return np.asarray(v) / u.acc_scale  # not clipped: the inversion limits it, as in rf.fly


class StraightPolicy:
    """Straight to the goal at ``speed`` (m/s; None: ``trajectory.v_max``), climbing when low.

    A velocity loop ``a = gain (v_des - v)``; ``v_des`` points at the goal (at most half the distance per
    second) and gains a climb of ``gain_z (floor - height above terrain)`` below ``floor``: twice the
    mission's clearance, but not above the goal's height above ground, nor below the clearance.
    """

    def __init__(self, env: Any, speed: float | None = None, gain: float = 1.5, gain_z: float = 0.5) -> None:
        self.env, self.speed, self.gain, self.gain_z = env, speed, float(gain), float(gain_z)

    def reset(self, obs: np.ndarray, info: dict[str, Any]) -> None:
        """Nothing to prepare."""

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The velocity loop's acceleration, normalised."""
        u = _unwrapped(self.env)
        scn = u.scenario
        speed = float(scn.trajectory.v_max) if self.speed is None else self.speed
        pos, vel = u.meas.pos, u.meas.vel
        d = u.goal - pos
        dist = float(np.linalg.norm(d))
        v_des = d / max(dist, 1e-9) * min(speed, 0.5 * dist)
        agl = float(pos[2] - u.terrain.height(pos[0], pos[1]))
        clearance = float(scn.mission.clearance)
        floor = max(clearance, min(2.0 * clearance, float(scn.mission.goal[2])))  # not above the goal's AGL
        if agl < floor:
            v_des[2] = max(v_des[2], self.gain_z * (floor - agl))
        a = self.gain * (v_des - vel)
        return np.clip(a / u.acc_scale, -1.0, 1.0).astype(np.float32)


class RandomPolicy:
    """Uniform actions in the action space, from its own seeded generator."""

    def __init__(self, env: Any, seed: int = 0) -> None:
        self.space = env.action_space
        self.rng = np.random.default_rng(seed)

    def reset(self, obs: np.ndarray, info: dict[str, Any]) -> None:
        """Nothing to prepare."""

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """A uniform draw."""
        lo, hi = self.space.low, self.space.high
        return self.rng.uniform(lo, hi).astype(np.float32)


@dataclass(frozen=True)
class EpisodeStats:
    """One episode of a policy."""

    episode_return: float
    """Sum of the rewards."""
    cost: float
    """Sum of ``info["cost"]`` (the reset's looks included)."""
    p_seen: float
    """``info["p_seen"]`` at the end."""
    reached_goal: bool
    """Ended at the goal."""
    status: str
    """How it ended: goal, terrain, out_of_bounds, attitude, non_finite, time_limit."""
    steps: int
    """Steps taken."""
    step_wall_s: float
    """Wall time of the steps alone (the policy's calls excluded), s."""
    reset_wall_s: float
    """Wall time of ``env.reset`` and ``policy.reset``, s."""


def run_episode(
    env: Any, policy: Any, seed: int | None = None, options: dict[str, Any] | None = None
) -> EpisodeStats:
    """Fly one episode of ``policy`` in ``env`` from ``env.reset(seed=seed, options=options)``."""
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed, options=options)
    policy.reset(obs, info)
    reset_wall = time.perf_counter() - t0
    total, cost, steps, step_wall = 0.0, float(info["cost"]), 0, 0.0
    perf = time.perf_counter
    while True:
        action = policy(obs, info)
        t1 = perf()
        obs, reward, terminated, truncated, info = env.step(action)
        step_wall += perf() - t1
        total += reward
        cost += info["cost"]
        steps += 1
        if terminated or truncated:
            break
    status = str(info.get("status", ""))
    return EpisodeStats(
        total, cost, float(info["p_seen"]), status == "goal", status, steps, step_wall, reset_wall
    )


__all__ = ["EpisodeStats", "PlannedPolicy", "Policy", "RandomPolicy", "StraightPolicy", "run_episode"]
