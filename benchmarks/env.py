"""radarfly/RadarAvoid-v0: steps per second, and the baseline policies over seeded random missions.

Two sections of ``benchmarks/results/env.json``:

* ``env-speed``: env steps per second (one step = one position-loop period; the policy's own time left
  out) on ``scenarios/ridge.toml`` flown by PlannedPolicy, acceleration action without and with the
  shield, and the attitude action hovering; beside them, the same mission flown by ``rf.fly``'s closed
  loop (``pipeline.fly_prepared``, the cascade with and without its CBF filter), counted in position-loop
  periods per second: the rate of the simulation the environment steps, without observation or cost.
* ``env-baselines``: PlannedPolicy (shield on), the straight-to-goal and the random policy on the same
  ``--n`` random missions with threats (campaign seed ``--seed``, missions 0..n-1): mean return, mean
  summed cost, mean final P(seen), goal rate, steps per second; each PlannedPolicy episode's
  ``info["p_seen"]`` against ``detection_metrics`` of the flown track, and against the P(seen) that
  ``radarfly campaign --threats`` (``run_one``) reports for the same mission.

    python benchmarks/env.py [--n 50] [--seed 13] [--sections speed,baselines] [--steps 3000]

A run of one section keeps the other's figures in ``env.json`` as they were.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

import radarfly as rf
import radarfly.envs as envs
from _report import section, table, write_results
from radarfly import pipeline
from radarfly.campaign import CampaignSpec, run_one
from radarfly.world.flight_detection import detection_metrics

ROOT = Path(__file__).resolve().parents[1]
RIDGE = ROOT / "scenarios" / "ridge.toml"
RESULTS = ROOT / "benchmarks" / "results"


def _steps_per_s(env, policy, steps: int, repeats: int) -> float:
    """Median over ``repeats`` of env steps per second over the first ``steps`` steps of an episode."""
    rates = []
    for r in range(repeats):
        obs, info = env.reset(seed=r)
        policy.reset(obs, info)
        wall = 0.0
        n = 0
        for _ in range(steps):
            a = policy(obs, info)
            t0 = time.perf_counter()
            obs, _rew, term, trunc, info = env.step(a)
            wall += time.perf_counter() - t0
            n += 1
            if term or trunc:
                break
        rates.append(n / wall)
    return statistics.median(rates)


class _Hover:
    """Attitude action: the hover thrust, zero body rates."""

    def reset(self, obs, info):
        pass

    def __call__(self, obs, info):
        return np.zeros(4, np.float32)


def speed(steps: int, repeats: int) -> dict:
    scn = rf.load_scenario(RIDGE)
    rows, figures = [], {}
    for shield in (False, True):
        env = envs.RadarAvoidEnv(scn, shield=shield)
        rate = _steps_per_s(env, envs.PlannedPolicy(env), steps, repeats)
        label = "acceleration, shield" if shield else "acceleration, no shield"
        rows.append([label, round(rate), 1500 if shield else 3000])
        figures["steps_per_s_shield" if shield else "steps_per_s"] = rate
    env = envs.RadarAvoidEnv(scn, action="attitude")
    rate = _steps_per_s(env, _Hover(), steps, repeats)
    rows.append(["attitude (hover)", round(rate), ""])
    figures["steps_per_s_attitude"] = rate
    # the closed loop the environment steps, as rf.fly flies it: position-loop periods per second
    prep = pipeline.prepare_mission(scn, 0)
    for cbf in (False, True):
        p = prep.with_config({"cbf": {"enabled": cbf}})
        duration = steps * 0.02
        p = pipeline.PreparedMission(**{**p.__dict__, "duration": duration})
        rates = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            res = pipeline.fly_prepared(p, "lpv-mpc-itasmc")
            rates.append(len(res.log.t) / 2 / (time.perf_counter() - t0))
        rate = statistics.median(rates)
        rows.append([f"rf.fly closed loop, CBF {'on' if cbf else 'off'}", round(rate), ""])
        figures["fly_periods_per_s_cbf" if cbf else "fly_periods_per_s"] = rate
    figures["ratio_env_to_fly"] = figures["steps_per_s"] / figures["fly_periods_per_s"]
    what = (
        f"Env steps per second (median of {repeats} episodes, first {steps} steps, policy time excluded) on "
        "scenarios/ridge.toml, against rf.fly's closed loop on the same mission counted in position-loop "
        "periods (0.02 s) per second: the simulation the environment steps, without its observation and "
        "per-step detection cost."
    )
    return section(
        "env-speed",
        "RadarAvoid-v0: steps per second",
        what,
        tables=[table(["mode", "steps/s", "target"], rows)],
        figures=figures,
    )


def baselines(n: int, seed: int, on_mission=None) -> dict:
    spec = CampaignSpec(threats=True)
    shielded = envs.RadarAvoidEnv(None, shield=True, threats=True, campaign_seed=seed)
    bare = envs.RadarAvoidEnv(None, threats=True, campaign_seed=seed)
    policies = {
        "PlannedPolicy (shield)": (shielded, envs.PlannedPolicy(shielded)),
        "PlannedPolicy (shield, replan)": (shielded, envs.PlannedPolicy(shielded, replan=True)),
        "StraightPolicy": (bare, envs.StraightPolicy(bare)),
        "RandomPolicy": (bare, envs.RandomPolicy(bare, seed=seed)),
    }
    stats: dict[str, list] = {k: [] for k in policies}
    metric_err, campaign_p, campaign_goal = [], [], []
    for i in range(n):
        for name, (env, policy) in policies.items():
            st = envs.run_episode(env, policy, seed=i, options={"mission": i})
            stats[name].append(st)
            if name.startswith("Planned"):
                u = env.unwrapped
                metric = detection_metrics(u.world, u.flight_log())["detection_probability"]
                metric_err.append(abs(metric - st.p_seen))
        t_c = time.perf_counter()
        row = run_one(seed, i, spec=spec)
        t_c = time.perf_counter() - t_c
        campaign_p.append(float(row.get("detection_probability", np.nan)))
        campaign_goal.append(bool(row.get("reached_goal", False)))
        once, again = stats["PlannedPolicy (shield)"][-1], stats["PlannedPolicy (shield, replan)"][-1]
        print(
            f"mission {i}: planned p_seen {once.p_seen:.4f} ({once.status}), with replanning "
            f"{again.p_seen:.4f} ({again.status}), campaign {campaign_p[-1]:.4f} ({row['status']}, "
            f"goal {row.get('reached_goal')}), straight {stats['StraightPolicy'][-1].p_seen:.4f}; "
            f"campaign flight {t_c:.0f} s",
            flush=True,
        )
        if on_mission is not None:
            on_mission(_baselines_section(stats, campaign_p, campaign_goal, metric_err, i + 1, seed))
    return _baselines_section(stats, campaign_p, campaign_goal, metric_err, n, seed)


def _baselines_section(stats, campaign_p, campaign_goal, metric_err, n: int, seed: int) -> dict:
    rows = []
    figures: dict[str, float] = {}
    for name, sts in stats.items():
        steps = sum(s.steps for s in sts)
        wall = sum(s.step_wall_s for s in sts)
        rows.append(
            [
                name,
                round(float(np.mean([s.episode_return for s in sts])), 2),
                round(float(np.mean([s.cost for s in sts])), 1),
                round(float(np.mean([s.p_seen for s in sts])), 4),
                f"{sum(s.reached_goal for s in sts)}/{len(sts)}",
                round(steps / wall),
            ]
        )
    for key, name in (
        ("planned", "PlannedPolicy (shield)"),
        ("planned_replan", "PlannedPolicy (shield, replan)"),
    ):
        planned_p = [s.p_seen for s in stats[name]]
        figures[f"{key}_goal_rate"] = sum(s.reached_goal for s in stats[name]) / n
        figures[f"{key}_mean_p_seen"] = float(np.mean(planned_p))
        figures[f"{key}_missions_above_campaign"] = int(
            sum(p > c + 1e-12 for p, c in zip(planned_p, campaign_p, strict=True))
        )
    figures["campaign_mean_p_seen"] = float(np.nanmean(campaign_p))
    figures["campaign_goal_rate"] = sum(campaign_goal) / n
    figures["n_missions"] = n
    figures["max_abs_p_seen_minus_metric"] = float(max(metric_err))
    rows.append(
        [
            "radarfly campaign --threats (same missions)",
            "",
            "",
            round(figures["campaign_mean_p_seen"], 4),
            f"{sum(campaign_goal)}/{n}",
            "",
        ]
    )
    what = (
        f"{n} random missions with threats (campaign seed {seed}, missions 0..{n - 1}), each flown by the "
        "baselines (PlannedPolicy without and with the online replanner): mean return, mean summed per-step cost, mean final info['p_seen'], goal rate, env "
        "steps per second; the last row is radarfly campaign's own flight of the same missions (replanning "
        "and the CBF filter). Each PlannedPolicy episode's p_seen is checked against detection_metrics of its flown track."
    )
    return section(
        "env-baselines",
        "RadarAvoid-v0: baseline policies on random missions with threats",
        what,
        tables=[table(["policy", "return", "cost", "P(seen)", "goal", "steps/s"], rows)],
        figures=figures,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50, help="random missions of the baselines section")
    ap.add_argument("--seed", type=int, default=13, help="campaign seed of the random missions")
    ap.add_argument("--steps", type=int, default=3000, help="steps per speed episode")
    ap.add_argument("--repeats", type=int, default=3, help="speed episodes per mode")
    ap.add_argument(
        "--sections",
        default="speed,baselines",
        help="comma-separated: speed, baselines (others kept as they are)",
    )
    args = ap.parse_args()
    wanted = set(args.sections.split(","))
    done = {}
    if "speed" in wanted:
        done["env-speed"] = speed(args.steps, args.repeats)
        print(done["env-speed"]["tables"][0]["rows"], flush=True)
    old = RESULTS / "env.json"
    kept = {s["id"]: s for s in json.loads(old.read_text())["sections"]} if old.exists() else {}
    order = ["env-speed", "env-baselines"]

    def write(partial: dict | None = None) -> None:
        merged = kept | done | ({partial["id"]: partial} if partial else {})
        write_results("env", [merged[k] for k in order if k in merged])

    if "baselines" in wanted:  # written after every mission: an interrupted run keeps what it measured
        done["env-baselines"] = baselines(args.n, args.seed, on_mission=write)
    write()


if __name__ == "__main__":
    main()
