"""A native vector environment: ``n`` :class:`RadarAvoidEnv` s whose plants step in lockstep.

Each sub-environment keeps its mission, cascade, observation, cost and reward (its own
:class:`~radarfly.envs.RadarAvoidEnv`); their quadrotors are the rows of one
:class:`~radarfly.sim.batch.BatchPlant`, which integrates all of them per inner period as arrays with the
single plant's operations (gusts drawn from each row's own stream in the single flight's order). Their
cascades are the rows of one :class:`~radarfly.envs.lockstep.ActionCascade` (the array cascade flying the
held actions), rebuilt from the controllers' state when the rows change; cascades without one array form
step one by one. Episode for episode the result equals ``gymnasium.vector.SyncVectorEnv`` of the same
environments to roundoff (the array forms' operations are the single ones'), with the same (next-step)
autoreset.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from radarfly.envs.env import RadarAvoidEnv
from radarfly.envs.lockstep import ActionCascade
from radarfly.sim.batch import BatchPlant
from radarfly.vehicle import QuadState

#: One step's looks of one sub-environment: slant ranges, counted pairs and Pd, (m, K) each.
Looks = tuple[np.ndarray, np.ndarray, np.ndarray]


class RadarAvoidVectorEnv(gym.vector.VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """``num_envs`` copies of ``RadarAvoidEnv(**kwargs)`` flown in lockstep (module docstring).

    Parameters
    ----------
    num_envs
        The number of sub-environments.
    **kwargs
        The keywords of :class:`RadarAvoidEnv` (the same for every sub-environment).

    Raises
    ------
    ValueError
        At ``reset`` or an autoreset, when the missions' controller periods, plant sub-steps, integrators
        or motor lags differ, or a vehicle has an input delay (use ``SyncVectorEnv`` then).
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, **kwargs: object) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.envs = [RadarAvoidEnv(**kwargs) for _ in range(num_envs)]  # type: ignore[arg-type]
        for env in self.envs[1:]:  # one scenario: one world, so a step's looks are one evaluation
            env.share_mission(self.envs[0])
        self.num_envs = num_envs
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._plant: BatchPlant | None = None
        self._rows: list[int] = []
        self._cascade: ActionCascade | None = None
        self._cascade_rows: list[int] = []
        self.lockstep_cascade = True
        """Step the cascades as one array cascade where they have one (False: one by one)."""

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every sub-environment (``seed + i`` for an int seed, as ``SyncVectorEnv``)."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"need {self.num_envs} seeds, got {len(seeds)}")
        infos: dict[str, Any] = {}
        obs = []
        for i, (env, s) in enumerate(zip(self.envs, seeds, strict=True)):
            o, info = env.reset(seed=s, options=options)
            obs.append(o)
            infos = self._add_info(infos, info, i)
        self._autoreset[:] = False
        self._plant = None
        self._cascade = None  # the controllers were rebuilt by the resets
        return np.stack(obs), infos

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every sub-environment; one that ended at the last step is reset instead (next-step mode)."""
        n = self.num_envs
        obs: list[np.ndarray | None] = [None] * n
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        infos_each: list[dict[str, Any] | None] = [None] * n
        rows = []
        if self._autoreset.any() and self._plant is not None:  # a new episode: a new lockstep plant
            self._plant.gusts.sync()
            self._plant = None
        if self._autoreset.any() and self._cascade is not None:  # and a new array cascade
            self._cascade.write_back()
            self._cascade = None
        for i, env in enumerate(self.envs):
            if self._autoreset[i]:
                obs[i], infos_each[i] = env.reset()
            else:
                env.begin_step(actions[i])
                rows.append(i)
        if rows:
            self._fly(rows)
            shared = self._shared(rows)
            for r, i in enumerate(rows):
                heights, looks = shared[r] if shared is not None else (None, None)
                obs[i], rewards[i], terminated[i], truncated[i], infos_each[i] = self.envs[i].finish_step(
                    heights, looks
                )
        infos: dict[str, Any] = {}
        for i, info in enumerate(infos_each):
            infos = self._add_info(infos, info or {}, i)
        self._autoreset = terminated | truncated
        return np.stack(obs), rewards, terminated, truncated, infos  # type: ignore[arg-type]

    def _fly(self, rows: list[int]) -> None:
        """The inner periods of one step of the sub-environments ``rows``, their plants in lockstep."""
        plant = self._plant_for(rows)
        flying = [self.envs[i] for i in rows]
        cascade = self._cascade_for(rows)
        n_inner = flying[0].n_inner
        w = np.zeros((len(rows), 4))
        with np.errstate(all="ignore"):  # a failed row may go non-finite: it is not commanded again
            for _ in range(n_inner):
                if cascade is not None:
                    w = self._commands(cascade, flying, w)
                else:
                    for r, env in enumerate(flying):
                        if not env.failed:
                            w[r] = env.command()
                plant.advance(w)
                x = plant.x.tolist()
                motors = plant.motors
                m = None if motors is None else motors.tolist()
                for r, env in enumerate(flying):
                    if not env.failed:
                        env.flown(x[r], None if m is None else m[r])

    @staticmethod
    def _commands(cascade: ActionCascade, flying: list[RadarAvoidEnv], last: np.ndarray) -> np.ndarray:
        """The motor speeds (B, 4) of every row's next inner step by the array cascade.

        A failed row is stepped on its last finite measured state and keeps its last command.
        """
        b = len(flying)
        if cascade._k % cascade.outer_divisor == 0:  # a step's first inner period: the held actions
            if cascade.mode == "acceleration":
                cascade.v_cmd = np.array([env.ctrl.v_cmd for env in flying], dtype=float).reshape(b, 3)
            else:
                cascade.attitude_cmd = np.array([env.ctrl.attitude_cmd for env in flying], dtype=float)
        t = np.empty(b)
        x = np.empty((b, 12))
        yaw, rate = np.empty(b), np.empty(b)
        motors: np.ndarray | None = None
        for r, env in enumerate(flying):
            t[r] = env.k * env.dt
            env.inner_inputs.append((float(t[r]), env.meas))
            x[r] = env.meas.as_vector()
            yaw[r], rate[r] = env.inner_reference()
            ms = env.meas.motor_speeds
            if ms is not None:
                if motors is None:
                    motors = np.full((b, 4), np.nan)
                motors[r] = ms
        zero = np.zeros((b, 3))
        out = cascade.step_arrays(t, x, (x[:, 0:3], zero, zero, yaw, rate), motors)  # type: ignore[arg-type]
        if out.errors:
            raise next(iter(out.errors.values()))
        if cascade.outer_ran:
            cascade.report()
            cascade.outer_ran = False
        failed = np.array([bool(env.failed) for env in flying])
        return np.where(failed[:, None], last, out.speeds)

    def _cascade_for(self, rows: list[int]) -> ActionCascade | None:
        """The array cascade of ``rows`` (the current one, or a new one from their controllers), or None."""
        if self._cascade is not None and rows == self._cascade_rows:
            return self._cascade
        if self._cascade is not None:
            self._cascade.write_back()
            self._cascade = None
        ctrls = [self.envs[i].ctrl for i in rows]
        if not self.lockstep_cascade or not ActionCascade.applies(ctrls):
            return None
        self._cascade = ActionCascade(ctrls, self.envs[rows[0]].action_mode)
        self._cascade_rows = list(rows)
        return self._cascade

    def _shared(self, rows: list[int]) -> list[tuple[np.ndarray, Looks | None]] | None:
        """The terrain and the looks of the step's samples of ``rows``, evaluated at once (one world only).

        None when the rows fly different worlds or one failed (each then evaluates its own).
        """
        flying = [self.envs[i] for i in rows]
        world = flying[0].world
        if any(env.world is not world or env.failed for env in flying):
            return None
        samples = [env.step_samples() for env in flying]
        xy = [env.ground_points(pos) for env, (pos, _) in zip(flying, samples, strict=True)]
        allxy = np.concatenate(xy)
        heights = np.split(flying[0].heights_at(allxy), np.cumsum([len(a) for a in xy])[:-1])
        evaluator = flying[0].tracker.step_looks
        if evaluator is None:
            return [(h, None) for h in heights]
        m = [len(pos) for pos, _ in samples]
        p = np.concatenate([pos for pos, _ in samples])
        e = np.concatenate([eul for _, eul in samples])
        t = np.concatenate(
            [
                env.tracker.dt * np.arange(env.tracker.n, env.tracker.n + k)
                for env, k in zip(flying, m, strict=True)
            ]
        )
        g = np.concatenate([h[:k] for h, k in zip(heights, m, strict=True)])
        d, counted, movers = evaluator.ranges(p, t, g)
        pd = evaluator.pd(p, e, d, counted, movers)
        cuts = np.cumsum(m)[:-1]
        parts = zip(np.split(d, cuts), np.split(counted, cuts), np.split(pd, cuts), strict=True)
        return [(h, looks) for h, looks in zip(heights, parts, strict=True)]

    def _plant_for(self, rows: list[int]) -> BatchPlant:
        """The lockstep plant of ``rows``: the current one, or a new one from the rows' states."""
        if self._plant is not None and rows == self._rows:
            return self._plant
        if self._plant is not None:
            self._plant.gusts.sync()  # the gusts' state back into the rows' disturbance models
        envs = [self.envs[i] for i in rows]
        e0 = envs[0]
        for env in envs:
            if _lockstep_key(env) != _lockstep_key(e0):
                raise ValueError("missions must share control period, sub-steps, integrator and motor lag")
            if env.fifo is not None:
                raise ValueError("a vehicle with an input delay: use gymnasium.vector.SyncVectorEnv")
        initial = [
            QuadState.from_vector(np.asarray(env.x), None if env.motors is None else np.asarray(env.motors))
            for env in envs
        ]
        plant = BatchPlant(
            [env.plant_params for env in envs],
            e0.scenario.sim.integrator,
            initial,
            e0.n_sub,
            e0.h,
            [env.disturbance for env in envs],
        )
        self._plant, self._rows = plant, list(rows)
        return plant

    def close_extras(self, **kwargs: object) -> None:
        """Nothing to release (no processes, no files)."""


def _lockstep_key(env: RadarAvoidEnv) -> tuple[float, int, int, float, str, bool]:
    """What the sub-environments of one lockstep plant must share."""
    return (env.dt, env.n_inner, env.n_sub, env.h, env.scenario.sim.integrator, env.motors is None)


__all__ = ["RadarAvoidVectorEnv"]
