"""``radarfly/RadarAvoid-v0``: radar-avoidant flight as a Gymnasium environment.

One step is one period of the cascade's position loop (``controller.dt * outer_divisor``, 0.02 s at the
defaults): the agent's action is held for ``outer_divisor`` inner steps of the attitude loop, each with
the plant integrated over its sub-steps, exactly as :func:`radarfly.sim.loop.simulate` flies the cascade
(disturbances, measurement noise, motor lag, input delay included). ``docs/guide/learning.md`` describes
the spaces, the reward, the cost and the ends of an episode.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import gymnasium as gym
import numpy as np

from radarfly.control.cascade import LpvMpcItasmc
from radarfly.envs import observation
from radarfly.envs.ground import ground_of
from radarfly.errors import PlanningError, ScenarioError
from radarfly.interfaces import Reference
from radarfly.sim import batch_kernel
from radarfly.sim.batch import BatchPlant
from radarfly.vehicle import ExternalInput, Quadrotor, QuadState
from radarfly.world.flight_detection import DetectionTracker, combine_step
from radarfly.world.threats import antenna_at

if TYPE_CHECKING:
    from radarfly.scenario import Scenario

#: Vertical scale of the acceleration action, m/s^2 (the horizontal one is g tan(tilt_max)).
ACC_VERTICAL_SCALE = 5.0
#: Roll and pitch rate scale of the attitude action, rad/s.
RATE_RP_SCALE = 3.0
#: Yaw rate scale of the attitude action, rad/s.
RATE_YAW_SCALE = 1.5
#: Time limit without ``time_limit_s``: this many times the straight start-goal time at ``v_max``, + slack.
TIME_LIMIT_FACTOR = 3.0
#: The slack of the default time limit, s.
TIME_LIMIT_SLACK_S = 20.0
#: Random missions: draws of the mission generator tried before giving up (a draw whose plan fails).
MISSION_TRIES = 20
#: Inner steps of the yaw reference sampled at once (one ``sample_many`` call, read step by step).
YAW_BLOCK = 256
ACTIONS = ("acceleration", "attitude")
_ZERO3 = np.zeros(3)
_NO_INPUT = ExternalInput()


@dataclass(frozen=True)
class RewardWeights:
    """The reward: ``progress * (d_before - d_after) - time * dt + goal [at the goal] - failure [crash]``."""

    progress: float = 0.1
    """Per metre of progress towards the goal (distance decrease), 1/m."""
    time: float = 0.1
    """Per second of flight, 1/s."""
    goal: float = 10.0
    """Bonus on reaching the goal."""
    failure: float = 10.0
    """Penalty on terrain contact, leaving the world or losing attitude."""


class SampledReference(Protocol):
    """What :attr:`RadarAvoidEnv.yaw_reference` is read for: its yaw and yaw rate at the inner steps."""

    def sample_many(
        self, ts: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(pos, vel, acc, yaw, yaw_rate)`` at the times ``ts`` (s), element by element."""
        ...


class _Cascade(LpvMpcItasmc):
    """The cascade whose position loop is the agent: its inner loops fly the action.

    ``mode = "acceleration"``: the held desired acceleration ``v`` goes through
    :meth:`LpvMpcItasmc.command_acceleration` (the CBF filter with a world, then the inversion);
    ``"attitude"``: the held collective thrust and roll/pitch references go to the attitude loop directly.
    """

    mode = "acceleration"
    v_cmd: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude_cmd: tuple[float, float, float] = (0.0, 0.0, 0.0)  # U1 (N), phi_ref, theta_ref (rad)

    def _outer(self, t: float, state: QuadState, ref: Reference) -> None:
        if self.mode == "acceleration":
            self.command_acceleration(t, state, self.v_cmd)
        else:
            self._thrust, self._phi_r, self._theta_r = self.attitude_cmd


def _distance(a: np.ndarray, b: np.ndarray) -> float:
    """``|a - b|`` of two points (3,), m."""
    x, y, z = (a - b).tolist()
    return math.sqrt(x * x + y * y + z * z)


def _euler_rates(euler: np.ndarray, pqr: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler angle rates from body rates (the reference attitude's kinematics)."""
    phi, theta = float(euler[0]), float(euler[1])
    p, q, r = (float(v) for v in pqr)
    sp, cp, ct, tt = math.sin(phi), math.cos(phi), math.cos(theta), math.tan(theta)
    return np.array([p + (sp * q + cp * r) * tt, cp * q - sp * r, (sp * q + cp * r) / ct])


class RadarAvoidEnv(gym.Env[np.ndarray, np.ndarray]):
    """Fly a quadrotor to its goal past radars that see it (``radarfly/RadarAvoid-v0``).

    Parameters
    ----------
    scenario
        A scenario file or :class:`~radarfly.scenario.Scenario` (the same mission every episode), or None:
        a random mission per ``reset`` from the campaign's generator
        (:func:`radarfly.campaign.campaign_mission`).
    action
        ``"acceleration"`` (desired acceleration, flown by the cascade's inner loops) or ``"attitude"``
        (collective thrust and body rates, flown by the attitude loop).
    shield
        Pass each acceleration through the CBF safety filter (``action="acceleration"`` only).
    threats
        Random missions: draw pop-ups and movers too (the campaign's ``--threats``).
    campaign_seed
        Random missions: the campaign seed; mission ``i`` is the campaign's flight ``i``. ``reset`` draws
        ``i`` from its seed unless ``options={"mission": i}`` names it.
    spec
        Random missions: a :class:`~radarfly.campaign.CampaignSpec` (None: the campaign's defaults).
    n_radars, grid, grid_spacing
        The observation's radar slots, terrain grid side and spacing (m).
    time_limit_s
        Truncation time, s; None: ``3 x`` the straight start-goal time at ``trajectory.v_max`` + 20 s, at
        most ``sim.max_time_s``.
    reward
        The reward's weights.
    """

    metadata: dict[str, Any] = {"render_modes": []}
    compiled_plant: bool = batch_kernel.AVAILABLE
    """Integrate the plant by the compiled lockstep plant of one row (:class:`~radarfly.sim.batch.
    BatchPlant`, equal to the single plant to roundoff) where numba is installed and the vehicle has no
    input delay; else by :meth:`Quadrotor.step_lists`."""

    def __init__(
        self,
        scenario: str | Path | Any = None,
        action: str = "acceleration",
        shield: bool = False,
        *,
        threats: bool = False,
        campaign_seed: int = 0,
        spec: Any = None,
        n_radars: int = 4,
        grid: int = 5,
        grid_spacing: float = 25.0,
        time_limit_s: float | None = None,
        reward: RewardWeights | None = None,
    ) -> None:
        if action not in ACTIONS:
            raise ValueError(f"action must be one of {ACTIONS}, got {action!r}")
        if shield and action != "acceleration":
            raise ValueError("shield=True needs action='acceleration' (the filter acts on accelerations)")
        if n_radars < 0 or grid < 1 or grid % 2 == 0 or not grid_spacing > 0.0:
            raise ValueError("need n_radars >= 0, an odd grid >= 1 and grid_spacing > 0")
        if time_limit_s is not None and not time_limit_s > 0.0:
            raise ValueError(f"time_limit_s must be > 0, got {time_limit_s!r}")
        self.action_mode = action
        self.shield = bool(shield)
        self.threats = bool(threats)
        self.campaign_seed = int(campaign_seed)
        self.time_limit_s = time_limit_s
        self.weights = reward or RewardWeights()
        self.layout = observation.ObservationLayout(int(n_radars), int(grid), float(grid_spacing))
        self._offsets = self.layout.grid_offsets()
        gx, gy = self._offsets
        self._under = np.column_stack([np.r_[0.0, gx], np.r_[0.0, gy]])  # the estimate, then the grid
        self.campaign_spec: Any = None
        if scenario is None:
            from radarfly.campaign import CampaignSpec

            base = spec if spec is not None else CampaignSpec()
            self.campaign_spec = CampaignSpec(**{**base.__dict__, "threats": self.threats})
            self._fixed = None
        else:
            import radarfly as rf

            scn = scenario if hasattr(scenario, "mission") else rf.load_scenario(scenario)
            self._fixed = (scn, rf.World.from_scenario(scn))
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.layout.size,), np.float32)
        n_act = 3 if action == "acceleration" else 4
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n_act,), np.float32)
        self._obs = np.zeros(self.layout.size, dtype=np.float32)
        self.scenario: Any = None
        self.world: Any = None
        self.mission_index: int | None = None
        self._last: tuple[int, Any, Any] | None = None  # the last random mission drawn (index, scn, world)

    # ---- the mission -----------------------------------------------------------------------------------

    def share_mission(self, other: RadarAvoidEnv) -> None:
        """Fly ``other``'s scenario and world object (a scenario given), so both evaluate one world."""
        if self._fixed is not None and other._fixed is not None:
            self._fixed = other._fixed

    def _draw_mission(self, options: dict[str, Any]) -> tuple[Any, Any, int]:
        """A scenario, its world and the flight's seed for this episode."""
        import radarfly as rf

        if self._fixed is not None:
            scn, world = self._fixed
            return scn, world, int(self.np_random.integers(2**31 - 1))
        from radarfly.campaign import campaign_mission
        from radarfly.scenario import Scenario

        asked = options.get("mission")
        for _ in range(1 if asked is not None else MISSION_TRIES):
            index = int(asked) if asked is not None else int(self.np_random.integers(2**31 - 1))
            if self._last is not None and self._last[0] == index:  # the same mission again: no new draw
                self.mission_index = index
                return self._last[1], self._last[2], int(self._last[1].seed)
            try:
                d, _params = campaign_mission(self.campaign_seed, index, self.campaign_spec)
                scn = Scenario.from_dict(d)
            except (PlanningError, ScenarioError):
                if asked is not None:
                    raise
                continue
            self.mission_index = index
            world = rf.World.from_scenario(scn)
            self._last = (index, scn, world)
            return scn, world, int(scn.seed)  # the campaign flight's stream
        raise PlanningError(f"no valid mission in {MISSION_TRIES} draws of the generator")

    def _setup(self, scn: Scenario, world: Any, flight_seed: int) -> None:
        from radarfly.pipeline import controller_settings
        from radarfly.scenario import vehicle_params
        from radarfly.sim.disturbance import DisturbanceModel

        self.scenario, self.world, self.flight_seed = scn, world, flight_seed
        params = vehicle_params(scn)
        self.params = params
        config = controller_settings(scn, None, world)
        ctrl = _Cascade(params, world if self.shield else None, config)
        ctrl.mode = self.action_mode
        self.ctrl = ctrl
        self.dt = float(ctrl.dt)
        self.n_inner = int(ctrl.outer_divisor)
        self.step_dt = self.dt * self.n_inner
        self.acc_scale = np.array([params.g * ctrl.limits.tan_tilt_max] * 2 + [ACC_VERTICAL_SCALE])
        self._acc_scale: list[float] = self.acc_scale.tolist()
        start, goal = scn.start_goal_absolute()
        self.start, self.goal = start, goal
        self.goal_tolerance = float(scn.mission.goal_tolerance)
        traj = scn.trajectory  # the scenario's yaw reference: its fixed yaw, else the start-goal bearing
        fixed = traj.yaw == "fixed"
        self.yaw0 = float(traj.yaw_fixed) if fixed else math.atan2(goal[1] - start[1], goal[0] - start[0])
        rng = np.random.default_rng(flight_seed)
        self.disturbance = (
            None if scn.disturbance.is_nominal() else DisturbanceModel.from_config(scn.disturbance, rng)
        )
        plant = self.disturbance.plant_params(params) if self.disturbance is not None else params
        self.quad = Quadrotor(plant, scn.sim.integrator)  # type: ignore[arg-type]
        self.n_sub = max(1, int(round(self.dt / float(scn.sim.plant_dt))))
        self.h = self.dt / self.n_sub
        self.plant_params = plant
        self.motors = [plant.hover_speed] * 4 if plant.motor_tau > 0.0 else None
        n_delay = int(round(plant.input_delay / self.h))
        self.fifo = deque([[plant.hover_speed] * 4] * n_delay) if n_delay else None
        b = np.asarray(world.bounds, float)
        self.bounds = b
        self.centre, self.half = b.mean(axis=1), 0.5 * (b[:, 1] - b[:, 0])
        self.length = float(max(b[0, 1] - b[0, 0], b[1, 1] - b[1, 0]))
        straight = float(np.linalg.norm(goal - start)) / float(scn.trajectory.v_max)
        limit = self.time_limit_s
        if limit is None:
            limit = min(TIME_LIMIT_FACTOR * straight + TIME_LIMIT_SLACK_S, float(scn.sim.max_time_s))
        self.max_steps = max(1, int(round(limit / self.step_dt)))
        self.terrain = world.terrain
        probe = np.array([start[:2], goal[:2], self.centre[:2], b[:2, 0], b[:2, 1]])
        self._height = ground_of(scn.terrain, world.terrain, probe)  # the compiled hills, or None
        self.tracker = DetectionTracker(world, self.dt)
        self._antennas = np.array([r.antenna for r in world.radars], dtype=float).reshape(-1, 3)
        self._radii = np.array([r.coverage_radius for r in world.radars], dtype=float)
        self._radar_vel = np.zeros((len(self._radii), 2))
        self._moving = [j for j, r in enumerate(world.radars) if r.is_moving]

    # ---- gymnasium -------------------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: a new mission (random missions) or the scenario's, hovering at its start."""
        super().reset(seed=seed)
        scn, world, flight_seed = self._draw_mission(options or {})
        self._setup(scn, world, flight_seed)
        state = QuadState(pos=self.start.copy(), euler=np.array([0.0, 0.0, self.yaw0]))
        self.x = state.as_vector().tolist()
        self.state = state
        self._plant: BatchPlant | None = None
        self._w_row = np.zeros((1, 4))
        if self.compiled_plant and self.fifo is None:
            start = QuadState(pos=state.pos, euler=state.euler, motor_speeds=None if self.motors is None
                              else np.asarray(self.motors, dtype=float))  # fmt: skip
            self._plant = BatchPlant(
                [self.plant_params], scn.sim.integrator, [start], self.n_sub, self.h, [self.disturbance]
            )
        self.meas = self.disturbance.measure(state) if self.disturbance is not None else state
        self.ctrl.reset()
        self.ctrl.v_cmd = (0.0, 0.0, 0.0)
        self.euler_ref = np.array([0.0, 0.0, self.yaw0])
        self.k = 0  # inner steps flown
        self.failed = ""
        #: A reference whose yaw and yaw rate the inner steps fly instead of the held yaw (acceleration
        #: mode; ``sample(t)`` as a trajectory's): PlannedPolicy's, so the yaw is rf.fly's. None after reset.
        self.yaw_reference: SampledReference | None = None
        self._yaw_block: tuple[SampledReference, int, list[float], list[float]] | None = None
        # (t, measured state) fed to each inner step of the last step (PlannedPolicy's replanner polls)
        self.inner_inputs: list[tuple[float, QuadState]] = []
        self.steps = 0
        self.status = ""
        self.cost_sum = 0.0
        step_pd = self.tracker.extend(self.start[None, :], state.euler[None, :])
        cost = combine_step(step_pd)
        self.cost_sum += cost
        self.distance = _distance(self.goal, self.start)
        info = {"cost": cost, "p_seen": self.tracker.probability, "t": 0.0, "distance_to_goal": self.distance}
        if self.mission_index is not None:
            info["mission"] = self.mission_index
        return self._observe(), info

    def _apply_action(self, action: np.ndarray) -> None:
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if self.action_mode == "acceleration":  # not clipped: the inversion limits tilt and lift
            a0, a1, a2 = a.tolist()
            s0, s1, s2 = self._acc_scale
            self.ctrl.v_cmd = (a0 * s0, a1 * s1, a2 * s2)
            return
        a = np.clip(a, -1.0, 1.0)
        lim = self.ctrl.limits
        u1 = min(max(self.params.hover_thrust * (1.0 + float(a[0])), lim.u1_min), lim.u1_max)
        rates = a[1:] * np.array([RATE_RP_SCALE, RATE_RP_SCALE, RATE_YAW_SCALE])
        e = self.euler_ref + self.step_dt * _euler_rates(self.euler_ref, rates)
        tilt = math.atan(lim.tan_tilt_max)
        e[0] = min(max(e[0], -tilt), tilt)
        e[1] = min(max(e[1], -tilt), tilt)
        self.euler_ref = e
        self.yaw_rate_ref = float(rates[2])
        self.ctrl.attitude_cmd = (u1, float(e[0]), float(e[1]))

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold ``action`` for one position-loop period: ``(obs, reward, terminated, truncated, info)``."""
        self.begin_step(action)
        for _ in range(self.n_inner):
            self.fly(self.command())
            if self.failed:
                break
        return self.finish_step()

    # ---- one step in parts (RadarAvoidVectorEnv flies the plant of many in lockstep between them) -------

    def begin_step(self, action: np.ndarray) -> None:
        """Take ``action`` for the step that follows."""
        if self.status:
            raise RuntimeError("step() after the episode ended: call reset()")
        self._apply_action(action)
        if self.action_mode == "acceleration":
            self._yaw, self._yaw_rate = self.yaw0, 0.0
        else:
            self._yaw, self._yaw_rate = float(self.euler_ref[2]), self.yaw_rate_ref
        self._pos_rows: list[list[float]] = []
        self._eul_rows: list[list[float]] = []
        self.inner_inputs = []
        self.failed = ""

    def command(self) -> list[float]:
        """The cascade's motor speeds (rad/s) for the next inner step, from the measured state."""
        t = self.k * self.dt
        self.inner_inputs.append((t, self.meas))
        yaw, rate = self.inner_reference()
        ref = Reference(self.meas.pos, _ZERO3, _ZERO3, yaw, rate)
        return self.ctrl.step(t, self.meas, ref).motor_speeds.tolist()  # type: ignore[no-any-return]

    def inner_reference(self) -> tuple[float, float]:
        """The yaw (rad) and yaw rate (rad/s) the next inner step flies."""
        if self.yaw_reference is not None and self.action_mode == "acceleration":
            return self._reference_yaw()
        return self._yaw, self._yaw_rate

    def _reference_yaw(self) -> tuple[float, float]:
        """:attr:`yaw_reference`'s yaw and yaw rate at the next inner step (sampled :data:`YAW_BLOCK` ahead).

        The times are ``k dt`` as the step's own, and ``sample_many`` is element by element, so the values
        are those of sampling each time alone.
        """
        ref, k, block = self.yaw_reference, self.k, self._yaw_block
        assert ref is not None
        if block is None or block[0] is not ref or not 0 <= k - block[1] < len(block[2]):
            _, _, _, yaw, rate = ref.sample_many(self.dt * np.arange(k, k + YAW_BLOCK))
            block = self._yaw_block = (ref, k, yaw.tolist(), rate.tolist())
        i = k - block[1]
        return block[2][i], block[3][i]

    def fly(self, w: list[float]) -> None:
        """Hold ``w`` over one inner period on this environment's own plant, then :meth:`flown`."""
        plant = self._plant
        if plant is not None:
            self._w_row[0] = w
            if plant.compiled:  # no numpy warnings in the compiled loop
                plant.advance(self._w_row)
            else:
                with np.errstate(all="ignore"):  # a failure goes non-finite: flown() ends the episode
                    plant.advance(self._w_row)
            m = plant.motors
            self.flown(plant.x[0].tolist(), None if m is None else m[0].tolist())
            return
        quad, h, fifo, x, motors = self.quad, self.h, self.fifo, self.x, self.motors
        ext_fn = self.disturbance.external if self.disturbance is not None else None
        t = self.k * self.dt
        for j in range(self.n_sub):
            ext = ext_fn(t + j * h, h) if ext_fn is not None else _NO_INPUT
            if fifo is None:
                x, motors = quad.step_lists(x, w, h, ext, motors)
            else:
                fifo.append(w)
                x, motors = quad.step_lists(x, fifo.popleft(), h, ext, motors)
        self.flown(x, motors)

    def flown(self, x: list[float], motors: list[float] | None) -> None:
        """Take the plant's state ``x`` (12) and rotor speeds after an inner period (sets :attr:`failed`)."""
        self.x, self.motors = x, motors
        self.k += 1
        total = sum(x)
        if total != total or total in (math.inf, -math.inf):
            self.failed = "non_finite"
            return
        self._pos_rows.append(x[0:3])
        self._eul_rows.append(x[6:9])
        state = QuadState.from_vector(np.asarray(x), None if motors is None else np.asarray(motors))
        self.meas = self.disturbance.measure(state) if self.disturbance is not None else state
        self.state = state

    def step_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The true positions and attitudes (m, 3) flown in this step, one per inner period."""
        m = len(self._pos_rows)
        if not m:
            return np.zeros((0, 3)), np.zeros((0, 3))
        return np.array(self._pos_rows), np.array(self._eul_rows)

    def ground_points(self, samples: np.ndarray) -> np.ndarray:
        """The (x, y) points (n, 2) of the step's terrain evaluation: ``samples``, the estimate, the grid."""
        head = len(samples)
        xy = np.empty((head + len(self._under), 2))
        xy[:head] = samples[:, :2]
        np.add(self._under, self.meas.pos[:2], out=xy[head:])
        return xy

    def finish_step(
        self,
        heights: np.ndarray | None = None,
        looks: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """The step's ``(obs, reward, terminated, truncated, info)`` after its inner periods.

        ``heights``: the terrain at :meth:`ground_points`, ``looks``: the looks of the step's samples
        (``DetectionTracker.extend``), if the caller evaluated them (None: here).
        """
        failed = self.failed
        self.steps += 1
        pos = self.state.pos
        samples, eulers = self.step_samples()
        m = len(samples)
        # one terrain evaluation: under the new samples, under the vehicle's estimate, at the grid points
        if heights is None and self._height is not None:  # the compiled hills at the step's points at once
            heights = self._height.at_step(samples.reshape(-1, 3), self._under, self.meas.pos)
        elif heights is None:
            heights = self.heights_at(self.ground_points(samples))
        cost = combine_step(self.tracker.extend(samples, eulers, heights[:m], looks)) if m else 0.0
        self.cost_sum += cost
        ground = heights[m:]
        d_now = _distance(self.goal, pos)
        w = self.weights
        reward = w.progress * (self.distance - d_now) - w.time * self.step_dt
        self.distance = d_now
        status = failed or self._status(pos, float(heights[m - 1]) if m else -math.inf, d_now)
        terminated = bool(status)
        if status == "goal":
            reward += w.goal
        elif status:
            reward -= w.failure
        truncated = not terminated and self.steps >= self.max_steps
        if truncated:
            status = "time_limit"
        self.status = status
        info: dict[str, Any] = {
            "cost": cost,
            "p_seen": self.tracker.probability,
            "t": self.k * self.dt,
            "distance_to_goal": d_now,
        }
        if self.shield:
            c = self.ctrl
            info["shield"] = {
                "active": bool(c._cbf[0]),
                "slack": float(c._cbf[1]),
                "infeasible": bool(c._cbf[2]),
                "correction": np.subtract(c._v_safe, c._v),
            }
        if status:
            info["status"] = status
            info["reached_goal"] = status == "goal"
        obs = self._observe(ground) if not failed else self._obs.copy()
        return obs, float(reward), terminated, truncated, info

    # ---- helpers ---------------------------------------------------------------------------------------

    def _ground(self, pos: np.ndarray, samples: np.ndarray | None = None) -> np.ndarray:
        """Terrain heights, m: under ``samples`` (m, 3) first, then under ``pos``, then at its grid points."""
        gx, gy = self._offsets
        head = 0 if samples is None else len(samples)
        xy = np.empty((head + 1 + len(gx), 2))
        if head:
            xy[:head] = samples[:, :2]  # type: ignore[index]
        xy[head:, 0] = pos[0]
        xy[head:, 1] = pos[1]
        xy[head + 1 :, 0] += gx
        xy[head + 1 :, 1] += gy
        return self.heights_at(xy)

    def heights_at(self, xy: np.ndarray) -> np.ndarray:
        """The terrain height (n,) at the points ``xy`` (n, 2), m (the compiled hills where they apply)."""
        if self._height is not None:
            return self._height(xy)
        return np.asarray(self.terrain.height(xy[:, 0], xy[:, 1]), dtype=float)

    def _status(self, pos: np.ndarray, ground: float, distance: float) -> str:
        """Why the episode ends after this step ('' if it goes on); ``distance``: to the goal, m."""
        if distance <= self.goal_tolerance:
            return "goal"
        if pos[2] <= ground:
            return "terrain"
        b = self.bounds
        if not (b[0, 0] <= pos[0] <= b[0, 1] and b[1, 0] <= pos[1] <= b[1, 1] and pos[2] <= b[2, 1]):
            return "out_of_bounds"
        phi, theta = self.x[6], self.x[7]
        if math.cos(phi) * math.cos(theta) <= 0.0:
            return "attitude"
        return ""

    def _observe(self, ground: np.ndarray | None = None) -> np.ndarray:
        m = self.meas
        if ground is None:
            ground = self._ground(m.pos)
        tr = self.tracker
        antenna, vel = self._antennas, self._radar_vel
        if self._moving:  # where the moving radars are now, and their ground velocities
            antenna, vel = antenna.copy(), vel.copy()
            t = np.array(self.k * self.dt)
            for j in self._moving:
                radar = self.world.radars[j]
                antenna[j] = antenna_at(self.world, radar, t)
                vel[j] = radar.velocity_at(t, self.bounds[:2])
        if observation.COMPILED:
            observation.fill(
                self._obs, self.layout.n_radars, m.as_vector(), ground, self.goal, self.centre, self.half,
                self.length, tr.distance_now, antenna, vel, self._radii, tr.pd_now, tr.sees_now,
            )  # fmt: skip
            return self._obs.copy()
        slots = None
        if self.layout.n_radars:
            order = np.argsort(tr.distance_now, kind="stable")[: self.layout.n_radars]
            order = order[np.isfinite(tr.distance_now[order])]  # a radar not yet on is absent
            slots = observation.RadarSlots(
                antenna[order], vel[order], self._radii[order], tr.pd_now[order], tr.sees_now[order]
            )
        observation.build(
            self.layout,
            self._obs,
            pos=m.pos,
            vel=m.vel,
            euler=m.euler,
            omega=m.omega,
            ground=ground,
            goal=self.goal,
            centre=self.centre,
            half=self.half,
            length=self.length,
            radars=slots,
        )
        return self._obs.copy()

    # ---- the flown track -------------------------------------------------------------------------------

    def flight_log(self) -> Any:
        """The episode's track as a :class:`~radarfly.sim.flightlog.FlightLog` (``t``, ``pos``, ``euler``).

        The true states at ``0, dt, 2 dt, ...`` (dt the inner period), the samples ``info["p_seen"]``
        counts; :func:`radarfly.world.flight_detection.detection_metrics` of it is the flight metric.
        """
        from radarfly.sim.flightlog import FlightLog

        t, pos, euler = self.tracker.track()
        log = FlightLog.empty(len(t), self.dt)
        log.t[:] = t
        log.pos[:] = pos
        log.euler[:] = euler
        return log


__all__ = ["ACC_VERTICAL_SCALE", "RATE_RP_SCALE", "RATE_YAW_SCALE", "RadarAvoidEnv", "RewardWeights"]
