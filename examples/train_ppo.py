"""Train PPO (stable-baselines3) on a small fixed mission of radarfly/RadarAvoid-v0.

The mission: a flat 120 m square, one radar (range 18 m) on the straight line from the start to the goal.
The agent decides every ``--repeat`` environment steps (0.1 s at 5) in the acceleration action, and is
trained on the environment's reward less ``--cost-weight`` x its detection cost (a fixed penalty, the
simplest way to make a reward-maximiser care about the cost signal), with observations and rewards
normalised (``VecNormalize``). Its learning curve (episode return and
summed cost against environment steps) is plotted against the same mission flown by PlannedPolicy (the
paper's cascade along the planned spline, shield on) and the straight-to-goal policy.

    pip install "radarfly[rl]"          # stable-baselines3, torch (a CPU build is enough)
    python examples/train_ppo.py [--decisions 60000] [--out docs/img/train-ppo.png]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import radarfly as rf
import radarfly.envs as envs

MISSION: dict[str, Any] = {
    "name": "ppo-small",
    "seed": 0,
    "world": {"bounds": [[0.0, 120.0], [0.0, 120.0], [0.0, 80.0]]},
    "terrain": {"kind": "flat"},
    "radars": [{"name": "R", "position": [60.0, 60.0], "range": 18.0}],
    "mission": {
        "start": [15.0, 15.0, 12.0],
        "goal": [105.0, 105.0, 12.0],
        "clearance": 8.0,
        "margin": 6.0,
    },
    "planner": {"max_samples": 1500},
}
TIME_LIMIT_S = 40.0


class Decisions(gym.Wrapper):
    """Repeat each action ``repeat`` steps; reward = the env's reward - ``cost_weight`` x its cost.

    Records each finished episode: env steps so far, the env's own return, summed cost, final P(seen), goal.
    """

    def __init__(self, env: gym.Env, repeat: int, cost_weight: float) -> None:
        super().__init__(env)
        self.repeat, self.cost_weight = int(repeat), float(cost_weight)
        self.episodes: list[dict[str, float]] = []
        self.env_steps = 0
        self._ret = self._cost = 0.0

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the environment and the episode's sums."""
        obs, info = self.env.reset(**kwargs)
        self._ret, self._cost = 0.0, float(info["cost"])
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold ``action`` for ``repeat`` steps (or to the episode's end)."""
        total = cost = 0.0
        for _ in range(self.repeat):
            obs, reward, terminated, truncated, info = self.env.step(action)
            self.env_steps += 1
            total += reward
            cost += info["cost"]
            if terminated or truncated:
                break
        self._ret += total
        self._cost += cost
        if terminated or truncated:
            self.episodes.append(
                {
                    "env_steps": self.env_steps,
                    "return": self._ret,
                    "cost": self._cost,
                    "p_seen": float(info["p_seen"]),
                    "goal": float(info.get("status") == "goal"),
                }
            )
        return obs, total - self.cost_weight * cost, terminated, truncated, info


def baseline(policy_name: str) -> dict[str, float]:
    """One episode of a baseline on the mission (shield on for PlannedPolicy)."""
    scn = rf.Scenario.from_dict(MISSION)
    planned = policy_name == "planned"
    env = envs.RadarAvoidEnv(scn, shield=planned, time_limit_s=TIME_LIMIT_S)
    policy = envs.PlannedPolicy(env, max_samples=1500) if planned else envs.StraightPolicy(env)
    st = envs.run_episode(env, policy, seed=0)
    return {"return": st.episode_return, "cost": st.cost, "p_seen": st.p_seen, "goal": float(st.reached_goal)}


def main() -> None:
    """Train, evaluate, plot."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--decisions", type=int, default=60_000, help="training budget: agent decisions (PPO timesteps)"
    )
    ap.add_argument("--repeat", type=int, default=5, help="env steps per decision")
    ap.add_argument("--cost-weight", type=float, default=0.05, help="reward penalty per unit of cost")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="docs/img/train-ppo.png", help="the learning-curve figure")
    args = ap.parse_args()

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    torch.set_num_threads(1)  # a shared machine: one core
    scn = rf.Scenario.from_dict(MISSION)
    env = Decisions(envs.RadarAvoidEnv(scn, time_limit_s=TIME_LIMIT_S), args.repeat, args.cost_weight)

    venv = VecNormalize(DummyVecEnv([lambda: env]), norm_obs=True, norm_reward=True)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=64, gamma=0.99, seed=args.seed, device="cpu")
    t0, c0 = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=args.decisions)  # a work budget: the curve does not depend on the load
    train_s, train_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    venv.training = False  # evaluation: the observation normaliser frozen

    # the trained policy, deterministic, on the same mission
    eval_env = envs.RadarAvoidEnv(scn, time_limit_s=TIME_LIMIT_S)
    obs, info = eval_env.reset(seed=0)
    ret, cost, done = 0.0, float(info["cost"]), False
    while not done:
        action, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
        for _ in range(args.repeat):
            obs, r, term, trunc, info = eval_env.step(action)
            ret += r
            cost += info["cost"]
            done = term or trunc
            if done:
                break
    final = {
        "return": ret,
        "cost": cost,
        "p_seen": float(info["p_seen"]),
        "goal": float(info["status"] == "goal"),
    }
    planned, straight = baseline("planned"), baseline("straight")
    summary = {
        "train_wall_s": train_s,
        "train_cpu_s": train_cpu_s,
        "env_steps": env.env_steps,
        "episodes": len(env.episodes),
        "ppo_final": final,
        "planned": planned,
        "straight": straight,
        "cost_weight": args.cost_weight,
        "repeat": args.repeat,
        "decisions": args.decisions,
    }
    print(json.dumps(summary, indent=1))
    plot(env.episodes, planned, straight, summary, Path(args.out))


def plot(
    episodes: list[dict[str, float]],
    planned: dict[str, float],
    straight: dict[str, float],
    summary: dict[str, Any],
    out: Path,
) -> None:
    """Episode return and summed cost against env steps, with the baselines as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([e["env_steps"] for e in episodes])
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, key, label in (
        (axes[0], "return", "episode return"),
        (axes[1], "cost", "summed cost per episode"),
    ):
        y = np.array([e[key] for e in episodes])
        ax.plot(steps, y, ".", color="0.7", ms=3, label="PPO episodes")
        if len(y) >= 10:
            k = 10
            ax.plot(
                steps[k - 1 :], np.convolve(y, np.ones(k) / k, "valid"), color="C0", label="PPO, mean of 10"
            )
        ax.axhline(planned[key], color="C2", ls="--", label="PlannedPolicy (shield)")
        ax.axhline(straight[key], color="C3", ls=":", label="StraightPolicy")
        ax.set_xlabel("environment steps (0.02 s each)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower right", fontsize=8)
    fig.suptitle(
        f"PPO on a 120 m mission past one radar ({summary['decisions']:,} decisions, "
        f"{summary['env_steps']:,} env steps; cost weight {summary['cost_weight']})",
        fontsize=10,
    )
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    out.with_suffix(".json").write_text(json.dumps({**summary, "curve": episodes}, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
