"""radarfly tune (seeded, deterministic), the bootstrap interval against closed forms, the gain presets."""

from __future__ import annotations

import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from radarfly.control import make_controller, validate_controller_config
from radarfly.control.gains import available_gain_presets, gain_preset, resolve_gains
from radarfly.errors import ScenarioError
from radarfly.experiments.stats import bootstrap_ci
from radarfly.tuning.objective import TrainingSet, jitter, saturated_steps
from radarfly.tuning.optimise import gains_toml, tune
from radarfly.vehicle import VehicleParams


def _tiny(seed: int):
    return tune("pid", seed=seed, budget=8, training=TrainingSet.quick(duration=0.6))


def test_tune_is_deterministic_for_a_seed() -> None:
    a, b = _tiny(5), _tiny(5)
    assert a.x == b.x
    assert [h[0] for h in a.history] == [h[0] for h in b.history]
    assert [h[1] for h in a.history] == [h[1] for h in b.history]
    assert gains_toml(a) == gains_toml(b)
    # within the bounds; the untuned design is one candidate, so the best is no worse than it
    for v, (lo, hi) in zip(a.x, a.space.bounds, strict=True):
        assert lo <= v <= hi
    assert a.best.cost <= a.untuned.cost
    assert a.best.cost == min(h[1].cost for h in a.history)
    # the written table is a [controller] table the controller's schema accepts and builds
    table = tomllib.loads(gains_toml(a))["controller"]
    assert table["name"] == "pid"
    # the knobs are written as ratios to the derived design, and the built controller flies ratio x design
    assert table["pid"]["bandwidth_position_scale"] == pytest.approx(a.x[0], rel=1e-5)
    built = make_controller("pid", VehicleParams(), config={k: v for k, v in table.items() if k != "name"})
    design = make_controller("pid", VehicleParams()).bandwidths
    ratios = table["pid"]
    assert built.bandwidths[0] == pytest.approx(ratios["bandwidth_position_scale"] * design[0], rel=1e-12)
    assert built.bandwidths[1] == pytest.approx(ratios["bandwidth_attitude_scale"] * design[1], rel=1e-12)


def test_bootstrap_interval_of_normal_data_matches_the_closed_form() -> None:
    rng = np.random.default_rng(7)
    x = rng.normal(3.0, 2.0, 400)
    ci = bootstrap_ci(x)
    half = 1.959964 * x.std(ddof=1) / math.sqrt(x.size)  # normal-theory 95 % interval of the mean
    assert ci.mean == pytest.approx(x.mean())
    assert ci.lo == pytest.approx(x.mean() - half, abs=0.1 * half)
    assert ci.hi == pytest.approx(x.mean() + half, abs=0.1 * half)
    assert bootstrap_ci(x) == ci  # seeded
    assert bootstrap_ci([1.0, math.nan, 3.0]).n == 2


def test_bootstrap_interval_covers_a_known_mean_about_95_percent() -> None:
    rng = np.random.default_rng(11)
    hits = 0
    trials = 300
    for k in range(trials):
        ci = bootstrap_ci(rng.normal(1.0, 1.0, 40), resamples=800, seed=k)
        hits += ci.lo <= 1.0 <= ci.hi
    # binomial sd at 0.95 over 300 trials: 1.3 %; the percentile bootstrap runs slightly narrow at n = 40
    assert 0.90 <= hits / trials <= 0.985


def test_jitter_and_saturation_against_hand_computed_logs() -> None:
    params = VehicleParams()
    w_h = params.hover_speed

    class Log:
        motor_speeds = np.array([[w_h] * 4, [1.1 * w_h] * 4, [w_h] * 4, [params.omega_max, w_h, w_h, w_h]])

    # step changes: 0.1, -0.1 (all motors), then (omega_max / w_h - 1, 0, 0, 0)
    big = params.omega_max / w_h - 1.0
    expected = math.sqrt((4 * 0.01 + 4 * 0.01 + big**2) / 12.0)
    assert jitter(Log, params) == pytest.approx(expected, rel=1e-12)
    assert saturated_steps(Log, params).tolist() == [False, False, False, True]


def test_gains_key_design_is_the_default_and_an_unknown_preset_is_refused() -> None:
    assert resolve_gains("pid", {"gains": "design", "dt": 0.01}) == {"dt": 0.01}
    assert resolve_gains("pid", {"dt": 0.01}) == {"dt": 0.01}
    with pytest.raises(ScenarioError) as err:
        validate_controller_config("pid", {"gains": "no-such-preset"})
    assert err.value.field == "controller.gains"


@pytest.mark.parametrize("controller", ["lpv-mpc-itasmc", "pid", "lqr"])
def test_tuned_preset_ships_and_explicit_keys_win(controller: str) -> None:
    assert controller in available_gain_presets()["tuned"]
    path = resources.files("radarfly.control.gains").joinpath(f"tuned-{controller}.toml")
    stored = tomllib.loads(path.read_text(encoding="utf-8"))["controller"]
    assert stored["name"] == controller
    table = resolve_gains(controller, {"gains": "tuned"})
    assert table == {k: v for k, v in stored.items() if k != "name"}
    assert gain_preset("tuned", controller) == table
    sub, values = next((k, v) for k, v in table.items() if isinstance(v, dict))
    key = next(iter(values))
    over = resolve_gains(controller, {"gains": "tuned", sub: {key: 1.2345}})
    assert over[sub][key] == 1.2345
    assert {k: v for k, v in over[sub].items() if k != key} == {k: v for k, v in values.items() if k != key}
    make_controller(controller, VehicleParams(), config={"gains": "tuned"})


def test_agile_recording_flies_the_controller_unchanged_and_reads_its_info() -> None:
    from radarfly.experiments.agile import Recording, fly_agile
    from radarfly.sim import simulate
    from radarfly.sim.references import Climb

    params = VehicleParams()
    ref = Climb.at_motor_limit(params, 0.95, speed=12.0, coast_s=0.2, duration=1.0)
    bare = simulate(make_controller("lpv-mpc-itasmc", params), ref, params=params)
    inner = make_controller("lpv-mpc-itasmc", params)
    rec = Recording(inner)
    wrapped = simulate(rec, ref, params=params)
    np.testing.assert_array_equal(bare.log.pos, wrapped.log.pos)
    assert len(rec.infos) == len(wrapped.log)
    # the record's layer statistics are max_i |s_i| / Phi of the logged sliding variables
    ratio = np.array([max(abs(v) for v in i.sliding) for i in rec.infos]) / inner.gains.phi
    out = fly_agile(("climb", ref, "lpv-mpc-itasmc", {}, params, 0.0))
    assert out.rmse == pytest.approx(bare.metrics["rmse_pos_m"], rel=1e-12)
    assert out.s_over_phi == pytest.approx(ratio.max(), rel=1e-12)
    assert out.outside_layer == pytest.approx(np.mean(ratio > 1.0))
    assert out.qp_active == pytest.approx(np.mean([i.qp_active > 0 for i in rec.infos]))
    assert math.isnan(fly_agile(("climb", ref, "pid", {}, params, 0.0)).qp_active)


def _rosen_replay(spread: int, limit: int | None = None):
    import scipy.optimize

    from radarfly.tuning.replay import replay

    def rosen(x: tuple[float, ...]) -> float:
        return float(scipy.optimize.rosen(np.array(x)))

    def solve(objective):
        return scipy.optimize.differential_evolution(
            lambda xv: objective(tuple(float(v) for v in xv)),
            [(-2.0, 2.0)] * 3,
            seed=np.random.default_rng(3),
            maxiter=6,
            popsize=4,
            polish=False,
            tol=0.0,
            updating="immediate",
        )

    asked: list[tuple[float, ...]] = []
    direct = solve(lambda x: asked.append(x) or rosen(x))
    batches: list[int] = []

    def many(xs):
        batches.append(len(xs))
        return [rosen(x) for x in xs]

    order: list[tuple[float, ...]] = []
    got, known = replay(
        solve, many, lambda v: v, 12, on_confirmed=lambda k, v: order.append(k), spread=spread, limit=limit
    )
    assert got.x.tolist() == direct.x.tolist() and got.fun == direct.fun and got.nfev == direct.nfev
    assert order == list(dict.fromkeys(asked))  # confirmed in the order the one-by-one run asked them
    assert set(asked) <= set(known)
    assert all(known[x] == rosen(x) for x in asked)
    # batched: the 12 members of the first population in one call, fewer calls than candidates
    assert batches[0] == 12 and len(batches) < len(set(asked))
    return batches, len(set(asked))


def test_replay_in_batches_returns_the_sequential_optimisers_own_run() -> None:
    alone, distinct = _rosen_replay(0)
    # the all-rejected guess alone flies only asked candidates until a guess proves wrong
    assert sum(alone) >= distinct
    # following the "accepted" outcome of the unknown trials too: the same run in fewer, larger batches
    wide, _ = _rosen_replay(12)
    assert len(wide) < len(alone) and max(wide) > 12
    capped, _ = _rosen_replay(12, limit=16)
    assert max(capped) <= 16 and len(capped) <= len(alone)


def test_tabled_reference_samples_as_the_reference_step_by_step() -> None:
    from radarfly.sim.references import Figure8, Helix, Step
    from radarfly.tuning.objective import Tabled

    ts = 0.01 * np.arange(700)  # past the end of each: the held last point
    params = VehicleParams()
    for ref in (Helix(duration=5.0), Figure8(duration=6.0), Step(step=(0.5, 0.5, 0.25), duration=4.0)):
        tab = Tabled(ref)
        pos, vel, acc, yaw, rate = tab.sample_many(ts)
        for k in (0, 1, 99, 100, 101, 399, 400, 599, 600, 699):
            r = ref.sample(float(ts[k]))
            assert pos[k].tolist() == r.pos.tolist() and vel[k].tolist() == r.vel.tolist()
            assert acc[k].tolist() == r.acc.tolist()
            assert yaw[k] == float(r.yaw) and rate[k] == float(r.yaw_rate)
        assert tab.sample_many(ts)[0] is pos  # computed once per time grid, shared
        with pytest.raises(ValueError):
            pos[0, 0] = 1.0  # read-only: no flight can change another's reference
        assert tab.duration == ref.duration
        start, own = tab.initial_state(params), ref.initial_state(params)
        assert start.pos.tolist() == own.pos.tolist() and start.euler.tolist() == own.euler.tolist()


@pytest.mark.parametrize("controller", ["pid", "lqr", "lpv-mpc-itasmc"])
def test_tune_batched_gives_the_result_flown_one_by_one(controller: str, monkeypatch) -> None:
    import radarfly.tuning.optimise as optimise

    training = TrainingSet.quick(duration=0.6)
    alone = tune(controller, seed=2, budget=24, training=training, batch=None)
    calls: list[int] = []
    lockstep = optimise.evaluate_many

    def counted(name, tables, *args, **kwargs):  # type: ignore[no-untyped-def]
        calls.append(len(tables))
        return lockstep(name, tables, *args, **kwargs)

    monkeypatch.setattr(optimise, "evaluate_many", counted)
    together = tune(controller, seed=2, budget=24, training=training)
    if controller == "lpv-mpc-itasmc":  # one by one: its single flight is the faster one (decision 0085)
        assert calls == []
    else:  # flown in lockstep batches, fewer batches than candidates
        assert calls and len(calls) < together.evaluations and sum(calls) >= together.evaluations
    assert together.x == alone.x and together.evaluations == alone.evaluations
    assert [h[0] for h in together.history] == [h[0] for h in alone.history]
    for (_, a), (_, b) in zip(alone.history, together.history, strict=True):
        assert a.failed == b.failed
        for name in ("cost", "rmse", "tilt_deg", "saturation", "effort", "jitter"):
            assert getattr(b, name) == pytest.approx(getattr(a, name), rel=1e-9, abs=1e-12, nan_ok=True)
    assert together.table == alone.table


def test_seeded_evaluation_in_lockstep_equals_its_flights_one_by_one() -> None:
    from radarfly.experiments.tuned import VARIANTS, _tasks, fly_eval, fly_evals

    params = VehicleParams()
    tables = {(name, "untuned"): VARIANTS["untuned"] for name in ("pid", "lqr", "lpv-mpc-itasmc")}
    tables[("pid", "refused")] = {"pid": {"bandwidth_position_scale": -1.0}}  # the schema refuses it
    tasks = _tasks(tables, 2, 0.6, params)  # 2 seeds x (3 references + the hover) per table
    alone = [fly_eval(t) for t in tasks]
    together = fly_evals(tasks)
    assert len(together) == len(alone) == 32
    for a, b in zip(alone, together, strict=True):
        assert (a.controller, a.variant, a.reference, a.seed, a.status) == (
            b.controller,
            b.variant,
            b.reference,
            b.seed,
            b.status,
        )
        for name in ("rmse", "max_err", "effort", "jitter", "tilt_deg", "saturation", "bandwidth"):
            assert getattr(b, name) == pytest.approx(getattr(a, name), rel=1e-9, abs=1e-12, nan_ok=True)
    assert sum(r.status.startswith("refused") for r in together) == 8
    assert sum(r.status == "ok" for r in together) == 24


def test_refused_tables_cost_the_failed_cost_alone_and_in_lockstep() -> None:
    from radarfly.tuning.objective import FAILED_COST, evaluate, evaluate_many

    params, training = VehicleParams(), TrainingSet.quick(duration=0.3)
    cases = {
        "lqr": [{"lqr": {"bandwidth_position_scale": 3.0, "bandwidth_attitude_scale": 0.5}}, {}],
        "pid": [{"pid": {"bandwidth_position_scale": -1.0}}, {}],
    }
    for name, tables in cases.items():
        alone = [evaluate(name, t, params, training) for t in tables]
        together = evaluate_many(name, tables, params, training)
        refused, flown = together
        assert refused.failed == alone[0].failed and refused.failed.startswith("refused by the settings")
        assert refused.cost == alone[0].cost == FAILED_COST
        # the refused table takes no place in the lockstep: the next one flies as it does alone
        assert flown.failed == "" and flown.cost == pytest.approx(alone[1].cost, rel=1e-9)
