"""radarfly/RadarAvoid-v0: steps per second, and the baseline policies over seeded random missions.

Two sections of ``benchmarks/results/env.json``:

* ``env-speed``: env steps per second (one step = one position-loop period; the policy's own time left
  out) on ``scenarios/ridge.toml`` flown by PlannedPolicy, acceleration action without and with the
  shield, and the attitude action hovering; beside them, the same mission flown by ``rf.fly``'s closed
  loop (``pipeline.fly_prepared``, the cascade with and without its CBF filter), counted in position-loop
  periods per second: the rate of the simulation the environment steps, without observation or cost.
* ``env-vector``: ``--envs`` sub-environments on ``scenarios/ridge.toml`` under the same seeded random
  actions, the native lockstep ``RadarAvoidVectorEnv`` against ``gymnasium.vector.SyncVectorEnv``:
  sub-environment steps per second of each and their ratio.
* ``env-baselines``: PlannedPolicy (shield on, the online replanner as in ``rf.fly``), the
  straight-to-goal and the random policy on the same ``--n`` random missions with threats (campaign seed
  ``--seed``, missions 0..n-1): mean return, mean summed cost, mean final P(seen), goal rate, steps per
  second; each PlannedPolicy episode's ``info["p_seen"]`` against ``detection_metrics`` of the flown
  track, its track against the campaign flight's log (the same cascade, ``run_one``'s
  ``prepare_mission`` + ``fly_prepared``), and its P(seen) against the campaign's.

    python benchmarks/env.py [--n 50] [--seed 13] [--sections speed,vector,baselines] [--steps 3000]

A run of one section keeps the other's figures in ``env.json`` as they were.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time
from pathlib import Path

import numpy as np

import radarfly as rf
import radarfly.envs as envs
from _report import section, table, write_results
from radarfly import pipeline
from radarfly.campaign import CampaignSpec
from radarfly.world.flight_detection import detection_metrics, flight_detection

ROOT = Path(__file__).resolve().parents[1]
RIDGE = ROOT / "scenarios" / "ridge.toml"
RESULTS = ROOT / "benchmarks" / "results"


def _steps_per_s(env, policy, steps: int, repeats: int) -> tuple[float, float]:
    """Medians over ``repeats`` of env steps per second over an episode's first ``steps``: wall, CPU time.

    The CPU-time rate is the process's own time (``time.process_time``), the one less sensitive to other
    load on a shared machine.
    """
    rates, cpu_rates = [], []
    for r in range(repeats):
        obs, info = env.reset(seed=r)
        policy.reset(obs, info)
        wall = cpu = 0.0
        n = 0
        for _ in range(steps):
            a = policy(obs, info)
            c0, t0 = time.process_time(), time.perf_counter()
            obs, _rew, term, trunc, info = env.step(a)
            wall += time.perf_counter() - t0
            cpu += time.process_time() - c0
            n += 1
            if term or trunc:
                break
        rates.append(n / wall)
        cpu_rates.append(n / cpu)
    return statistics.median(rates), statistics.median(cpu_rates)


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
        rate, cpu_rate = _steps_per_s(env, envs.PlannedPolicy(env), steps, repeats)
        label = "acceleration, shield" if shield else "acceleration, no shield"
        rows.append([label, round(rate), round(cpu_rate), 1500 if shield else 3000])
        figures["steps_per_s_shield" if shield else "steps_per_s"] = rate
        figures["cpu_steps_per_s_shield" if shield else "cpu_steps_per_s"] = cpu_rate
    env = envs.RadarAvoidEnv(scn, action="attitude")
    rate, cpu_rate = _steps_per_s(env, _Hover(), steps, repeats)
    rows.append(["attitude (hover)", round(rate), round(cpu_rate), ""])
    figures["steps_per_s_attitude"] = rate
    figures["cpu_steps_per_s_attitude"] = cpu_rate
    # the closed loop the environment steps, as rf.fly flies it: position-loop periods per second
    prep = pipeline.prepare_mission(scn, 0)
    for cbf in (False, True):
        p = prep.with_config({"cbf": {"enabled": cbf}})
        duration = steps * 0.02
        p = pipeline.PreparedMission(**{**p.__dict__, "duration": duration})
        rates, cpu_rates = [], []
        for _ in range(repeats):
            c0, t0 = time.process_time(), time.perf_counter()
            res = pipeline.fly_prepared(p, "lpv-mpc-itasmc")
            rates.append(len(res.log.t) / 2 / (time.perf_counter() - t0))
            cpu_rates.append(len(res.log.t) / 2 / (time.process_time() - c0))
        rate, cpu_rate = statistics.median(rates), statistics.median(cpu_rates)
        rows.append([f"rf.fly closed loop, CBF {'on' if cbf else 'off'}", round(rate), round(cpu_rate), ""])
        figures["fly_periods_per_s_cbf" if cbf else "fly_periods_per_s"] = rate
    figures["ratio_env_to_fly"] = figures["steps_per_s"] / figures["fly_periods_per_s"]
    what = (
        f"Env steps per second (median of {repeats} episodes, first {steps} steps, policy time excluded; "
        "wall clock and the process's CPU time) on "
        "scenarios/ridge.toml, against rf.fly's closed loop on the same mission counted in position-loop "
        "periods (0.02 s) per second: the simulation the environment steps, without its observation and "
        "per-step detection cost."
    )
    return section(
        "env-speed",
        "RadarAvoid-v0: steps per second",
        what,
        tables=[table(["mode", "steps/s", "steps/s (CPU time)", "target"], rows)],
        figures=figures,
    )


def vector(num_envs: int, steps: int, repeats: int) -> dict:
    """Sub-environment steps per second: RadarAvoidVectorEnv (lockstep plants) against SyncVectorEnv."""
    import gymnasium as gym

    scn = rf.load_scenario(RIDGE)
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (steps, num_envs, 3)).astype(np.float32)
    makers = {
        "SyncVectorEnv": lambda: gym.vector.SyncVectorEnv(
            [lambda: envs.RadarAvoidEnv(scn) for _ in range(num_envs)]
        ),
        "RadarAvoidVectorEnv, cascades one by one": lambda: _native(num_envs, scn, False),
        "RadarAvoidVectorEnv": lambda: _native(num_envs, scn, True),
    }
    rates: dict[str, list[float]] = {k: [] for k in makers}
    for r in range(repeats):
        for name, make in makers.items():
            venv = make()
            venv.reset(seed=r)
            t0 = time.perf_counter()
            for a in actions:
                venv.step(a)
            rates[name].append(steps * num_envs / (time.perf_counter() - t0))
            venv.close()
    sync, single, native = (statistics.median(rates[k]) for k in makers)
    rows = [[name, round(statistics.median(rates[name])), round(statistics.median(rates[name]) / sync, 2)]
            for name in makers]  # fmt: skip
    what = (
        f"{num_envs} sub-environments on scenarios/ridge.toml, {steps} steps of the same seeded random "
        f"actions (autoresets included), median of {repeats}: sub-environment steps per second of the native "
        "lockstep vector env (one BatchPlant and one array cascade, ActionCascade; and with its cascades "
        "stepped one by one) against SyncVectorEnv of RadarAvoidEnv."
    )
    figures = {"sync_steps_per_s": sync, "native_steps_per_s": native, "native_over_sync": native / sync}
    figures["native_one_by_one_steps_per_s"] = single
    figures["num_envs"] = num_envs
    return section(
        "env-vector",
        "RadarAvoid-v0: native lockstep vector env against SyncVectorEnv",
        what,
        tables=[table(["vector env", "steps/s", "ratio"], rows)],
        figures=figures,
    )


def _native(num_envs: int, scn, lockstep_cascade: bool):
    venv = envs.RadarAvoidVectorEnv(num_envs, scenario=scn)
    venv.lockstep_cascade = lockstep_cascade
    return venv


def _campaign_flight(seed: int, index: int, spec: CampaignSpec):
    """The campaign's flight of mission ``index`` (``run_one``'s calls, keeping the log)."""
    from radarfly.campaign import campaign_mission
    from radarfly.scenario import Scenario

    d, _ = campaign_mission(seed, index, spec)
    scn = Scenario.from_dict(d)
    prep = pipeline.prepare_mission(scn, scn.seed, replan=None if spec.replan else False)
    return pipeline.fly_prepared(prep, "lpv-mpc-itasmc")


def baselines(n: int, seed: int, on_mission=None, start: int = 0, planned_only: bool = False) -> dict:
    spec = CampaignSpec(threats=True)
    shielded = envs.RadarAvoidEnv(None, shield=True, threats=True, campaign_seed=seed)
    bare = envs.RadarAvoidEnv(None, threats=True, campaign_seed=seed)
    policies = {"PlannedPolicy (shield)": (shielded, envs.PlannedPolicy(shielded))}
    if not planned_only:
        policies["StraightPolicy"] = (bare, envs.StraightPolicy(bare))
        policies["RandomPolicy"] = (bare, envs.RandomPolicy(bare, seed=seed))
    records = RESULTS / f"env-baselines-{seed}-{start}.jsonl"
    stats: dict[str, list] = {k: [] for k in policies}
    checks: dict[str, list] = {"metric_err": [], "track_err": [], "prefix_err": []}
    campaign_p, campaign_goal = [], []
    t_start = time.perf_counter()
    for i in range(start, n):
        for name, (env, policy) in policies.items():
            st = envs.run_episode(env, policy, seed=i, options={"mission": i})
            stats[name].append(st)
            if name.startswith("Planned"):
                u = env.unwrapped
                log = u.flight_log()
                metric = detection_metrics(u.world, log)["detection_probability"]
                checks["metric_err"].append(abs(metric - st.p_seen))
        res = _campaign_flight(seed, i, spec)
        campaign_p.append(float(res.metrics["detection_probability"]))
        campaign_goal.append(bool(res.metrics["reached_goal"]))
        # the env's flight against the campaign's: the same track up to the env's end (the goal)
        k = min(len(log.t), len(res.log.t))
        checks["track_err"].append(float(np.max(np.abs(res.log.pos[:k] - log.pos[:k]))))
        lg = res.log
        prefix = flight_detection(u.world, lg.t[:k], lg.pos[:k], lg.euler[:k], lg.dt).probabilities[0]
        checks["prefix_err"].append(abs(prefix - stats["PlannedPolicy (shield)"][-1].p_seen))
        planned = stats["PlannedPolicy (shield)"][-1]
        with records.open("a") as fh:  # one line per mission: the runs of a split benchmark merge from these
            row = {"mission": i, "campaign_p_seen": campaign_p[-1], "campaign_goal": campaign_goal[-1]}
            row.update({k: v[-1] for k, v in checks.items()})
            row.update({name: dataclasses.asdict(sts[-1]) for name, sts in stats.items()})
            fh.write(json.dumps(row) + "\n")
        print(
            f"mission {i}: planned p_seen {planned.p_seen:.4f} ({planned.status}), campaign "
            f"{campaign_p[-1]:.4f} ({res.status}, goal {campaign_goal[-1]}), track diff "
            f"{checks['track_err'][-1]:.1e} m; "
            f"{time.perf_counter() - t_start:.0f} s so far",
            flush=True,
        )
        if on_mission is not None:
            on_mission(_baselines_section(stats, campaign_p, campaign_goal, checks, i + 1 - start, seed))
    return _baselines_section(stats, campaign_p, campaign_goal, checks, n - start, seed)


def _baselines_section(stats, campaign_p, campaign_goal, checks, n: int, seed: int) -> dict:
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
    planned_p = [s.p_seen for s in stats["PlannedPolicy (shield)"]]
    figures["planned_goal_rate"] = sum(s.reached_goal for s in stats["PlannedPolicy (shield)"]) / n
    figures["planned_mean_p_seen"] = float(np.mean(planned_p))
    figures["planned_missions_above_campaign"] = int(
        sum(p > c + 1e-9 for p, c in zip(planned_p, campaign_p, strict=True))
    )
    figures["campaign_mean_p_seen"] = float(np.mean(campaign_p))
    figures["campaign_goal_rate"] = sum(campaign_goal) / n
    figures["n_missions"] = n
    figures["max_abs_p_seen_minus_metric"] = float(max(checks["metric_err"]))
    figures["max_track_diff_m"] = float(max(checks["track_err"]))
    figures["max_abs_p_seen_minus_campaign_prefix"] = float(max(checks["prefix_err"]))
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
        "baselines: mean return, mean summed per-step cost, mean final info['p_seen'], goal rate, env steps "
        "per second; the last row is radarfly campaign's own flight of the same missions (the cascade with its "
        "CBF filter and online replanner, flown on after the goal to the reference's end). Each PlannedPolicy "
        "episode's p_seen is checked against detection_metrics of its track, and its track against the "
        "campaign flight's log up to the env's end."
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
    ap.add_argument("--envs", type=int, default=8, help="sub-environments of the vector section")
    ap.add_argument("--start", type=int, default=0, help="first mission of the baselines section")
    ap.add_argument("--planned-only", action="store_true", help="baselines: PlannedPolicy and the campaign")
    ap.add_argument(
        "--sections",
        default="speed,vector,baselines",
        help="comma-separated: speed, vector, baselines (others kept as they are)",
    )
    args = ap.parse_args()
    wanted = set(args.sections.split(","))
    done = {}
    if "speed" in wanted:
        done["env-speed"] = speed(args.steps, args.repeats)
        print(done["env-speed"]["tables"][0]["rows"], flush=True)
    old = RESULTS / "env.json"
    kept = {s["id"]: s for s in json.loads(old.read_text())["sections"]} if old.exists() else {}
    if "vector" in wanted:
        done["env-vector"] = vector(args.envs, min(args.steps, 500), args.repeats)
        print(done["env-vector"]["tables"][0]["rows"], flush=True)
    order = ["env-speed", "env-vector", "env-baselines"]

    def write(partial: dict | None = None) -> None:
        merged = kept | done | ({partial["id"]: partial} if partial else {})
        write_results("env", [merged[k] for k in order if k in merged])

    if "baselines" in wanted:  # written after every mission: an interrupted run keeps what it measured
        done["env-baselines"] = baselines(args.n, args.seed, write, args.start, args.planned_only)
    write()


if __name__ == "__main__":
    main()
