"""The Gymnasium environment radarfly/RadarAvoid-v0 (radarfly.envs)."""

from __future__ import annotations

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import radarfly as rf  # noqa: E402
import radarfly.envs as envs  # noqa: E402
from radarfly.envs.observation import N_GOAL, N_RADAR, N_VEHICLE  # noqa: E402
from radarfly.world.flight_detection import detection_metrics, flight_detection  # noqa: E402

RCS = 0.02  # an isotropic vehicle: the cross-section every aspect presents, m^2
PFA = 1e-6


def _scenario(
    *, popup: bool = False, disturbance: bool = False, start=(200.0, 200.0), scanning: bool = True
) -> rf.Scenario:
    """A flat 600 m world, start within 110 m of a continuous and a scanning Swerling-1 radar (+ a pop-up)."""
    radars = [
        {"name": "C", "position": [265.0, 265.0], "range": 80.0, "swerling": 1, "rcs_reference": RCS},
        {
            "name": "S",
            "position": [300.0, 170.0],
            "range": 90.0,
            "swerling": 1,
            "rcs_reference": RCS,
            "scan_period": 0.13,
        },
    ]
    if not scanning:
        del radars[1]["scan_period"]
    if popup:
        radars.append(
            {
                "name": "P",
                "position": [240.0, 180.0],
                "range": 60.0,
                "swerling": 1,
                "rcs_reference": RCS,
                "appears_at": 0.7,
            }
        )
    d = {
        "name": "env-test",
        "seed": 3,
        "world": {"bounds": [[0.0, 600.0], [0.0, 600.0], [0.0, 200.0]]},
        "terrain": {"kind": "flat"},
        "radars": radars,
        "mission": {"start": [*start, 20.0], "goal": [500.0, 500.0, 20.0], "clearance": 10.0, "margin": 10.0},
        "vehicle": {"rcs": {"front": RCS, "side": RCS, "top": RCS, "bottom": RCS}},
        "planner": {"max_samples": 400},
    }
    if disturbance:
        d["disturbance"] = {
            "gust_std": 0.5,
            "noise_pos_std": 0.01,
            "wind": [1.0, 0.5, 0.0],
            "drag": [0.2] * 3,
        }
    return rf.Scenario.from_dict(d)


def _pd_swerling1(r: np.ndarray, radius: float, pd_at_range: float = 0.9) -> np.ndarray:
    """One look of Swerling 1 (closed form): Pd = pfa^(1 / (1 + SNR)), SNR = SNR_R (R / r)^4."""
    snr_ref = math.log(PFA) / math.log(pd_at_range) - 1.0
    snr = snr_ref * (radius / r) ** 4
    return PFA ** (1.0 / (1.0 + snr))


def _fly(env, actions, seed=0):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    for a in actions:
        step = env.step(a)
        out.append(step)
        if step[2] or step[3]:
            break
    return out


def test_check_env_passes_for_both_action_modes():
    from gymnasium.utils.env_checker import check_env

    scn = _scenario(popup=True)
    for action in ("acceleration", "attitude"):
        env = envs.RadarAvoidEnv(scn, action=action)
        check_env(env, skip_render_check=True)
        assert env.action_space.shape == ((3,) if action == "acceleration" else (4,))
        assert env.observation_space.shape == (N_VEHICLE + N_GOAL + 4 * N_RADAR + 25,)
    env = envs.RadarAvoidEnv(scn, shield=True)
    check_env(env, skip_render_check=True)


def test_make_by_binding_id():
    env = gym.make(envs.ENV_ID, scenario=_scenario(), action="attitude", shield=False)
    assert isinstance(env.unwrapped, envs.RadarAvoidEnv)
    assert env.unwrapped.action_mode == "attitude"
    with pytest.raises(ValueError, match="shield"):
        envs.RadarAvoidEnv(_scenario(), action="attitude", shield=True)
    with pytest.raises(ValueError, match="action"):
        envs.RadarAvoidEnv(_scenario(), action="thrust")


def test_same_seed_same_episode_bit_for_bit():
    scn = _scenario(popup=True, disturbance=True)
    rng = np.random.default_rng(5)
    actions = rng.uniform(-0.3, 0.3, (60, 3)).astype(np.float32)
    a = _fly(envs.RadarAvoidEnv(scn, shield=True), actions, seed=11)
    b = _fly(envs.RadarAvoidEnv(scn, shield=True), actions, seed=11)
    c = _fly(envs.RadarAvoidEnv(scn, shield=True), actions, seed=12)
    assert len(a) == len(b) == 61
    for (oa, ra, *_, ia), (ob, rb, *_, ib) in zip(a, b, strict=True):
        assert oa.tobytes() == ob.tobytes() and ra == rb
        assert ia["cost"] == ib["cost"] and ia["p_seen"] == ib["p_seen"]
    # another seed draws other gusts and noise: the episode differs
    assert a[-1][0].tobytes() != c[-1][0].tobytes()


@pytest.mark.parametrize("popup", [False, True])
def test_step_cost_and_p_seen_equal_detection_probability(popup):
    """Per-step cost and final P(seen) against closed-form Swerling-1 looks along the flown track."""
    scn = _scenario(popup=popup)
    env = envs.RadarAvoidEnv(scn)
    # fly towards the radars (north-east, climbing a little), then hold: both radars see the vehicle
    actions = [np.array([0.6, 0.6, 0.05], np.float32)] * 60 + [np.array([-0.5, -0.5, 0.0], np.float32)] * 40
    steps = _fly(env, actions)
    costs = [s[4]["cost"] for s in steps]
    u = env.unwrapped
    t, pos, _euler = u.tracker.track()
    dt, n_inner = u.dt, u.n_inner
    assert len(t) == 1 + n_inner * (len(steps) - 1)
    world = u.world
    # independent: each radar's Pd at each sample from the closed form (flat: no masking; isotropic RCS)
    pd = {}
    for radar, cfg in zip(world.radars, scn.radars, strict=True):
        r = np.linalg.norm(pos - np.array([*cfg.position, 10.0]), axis=1)  # flat ground at 0, 10 m mast
        p = _pd_swerling1(r, radar.coverage_radius)
        p[t < radar.appears_at - 1e-12] = 0.0
        p[r > radar.exposure_range] = 0.0
        pd[radar.name] = p
    assert max(pd["C"]) > 0.1 and max(pd["S"]) > 0.1  # the looks matter
    # samples of step s: 0 at reset, then n_inner per step; a scanning look j T belongs to the step that
    # first reaches its time, at the sample nearest it
    last = [0] + [n_inner * s for s in range(1, len(steps))]
    expected = []
    n_looks = 0
    for s, hi in enumerate(last):
        lo = 0 if s == 0 else last[s - 1] + 1
        miss = 1.0
        for radar in world.radars:
            if radar.scan_period == 0.0:
                miss *= 1.0 - pd[radar.name][lo : hi + 1].max()
            else:
                count = int(math.floor(t[hi] / radar.scan_period * (1 + 1e-12))) + 1
                for j in range(n_looks, count):
                    miss *= 1.0 - pd[radar.name][int(np.rint(j * radar.scan_period / dt))]
                n_looks = count
        expected.append(1.0 - miss)
    np.testing.assert_allclose(costs, expected, rtol=0, atol=1e-9)
    # final P(seen): continuous radars as their largest Pd, scanning ones over their looks
    miss_all = 1.0
    for radar in world.radars:
        if radar.scan_period == 0.0:
            miss_all *= 1.0 - pd[radar.name].max()
        else:
            looks = np.rint(np.arange(n_looks) * radar.scan_period / dt).astype(int)
            miss_all *= np.prod(1.0 - pd[radar.name][looks])
    p_env = steps[-1][4]["p_seen"]
    assert p_env == pytest.approx(1.0 - miss_all, abs=1e-9)
    assert 0.2 < p_env < 1.0
    # and the flight metric of the flown track (the code rf.fly's metrics run)
    metric = detection_metrics(world, u.flight_log())["detection_probability"]
    assert p_env == pytest.approx(metric, abs=1e-12)
    fd = flight_detection(world, t, pos, _euler, dt)
    assert fd.probabilities[1] == pytest.approx(u.tracker.per_radar, abs=1e-12)


def test_popup_is_absent_from_the_observation_before_it_appears():
    scn = _scenario(popup=True)
    env = envs.RadarAvoidEnv(scn, n_radars=3)
    obs, _ = env.reset(seed=0)
    sl = env.layout.radar_slice
    slots = obs[sl].reshape(3, N_RADAR)
    # P (60 m range) stands 45 m from the start, but is not on: two slots filled, the third all zeros
    assert slots[:2, 8].tolist() == [1.0, 1.0] and not slots[2].any()
    near = slots[0, :3] * env.length  # the nearest known radar is C (92 m), not P (45 m)
    np.testing.assert_allclose(near, [65.0, 65.0, -10.0], atol=1e-3)
    for _ in range(40):  # 0.8 s: P is on from 0.7 s
        obs, *_ = env.step(np.zeros(3, np.float32))
    slots = obs[sl].reshape(3, N_RADAR)
    assert slots[:, 8].tolist() == [1.0, 1.0, 1.0]
    p = np.array([240.0, 180.0, 10.0])
    assert np.linalg.norm(slots[0, :3] * env.length - (p - env.state.pos)) < 1e-3  # P nearest, first
    assert slots[0, 6] > 0.5  # in its coverage: Pd of one look above 0.5


def test_terminations_goal_terrain_and_truncation():
    scn = _scenario()
    env = envs.RadarAvoidEnv(scn, time_limit_s=0.4)
    steps = _fly(env, [np.zeros(3, np.float32)] * 50)
    assert len(steps) == 21 and steps[-1][3] and not steps[-1][2]
    assert steps[-1][4]["status"] == "time_limit"
    env = envs.RadarAvoidEnv(scn)
    steps = _fly(env, [np.array([0.0, 0.0, -1.0], np.float32)] * 500)  # dive into the flat ground
    assert steps[-1][2] and steps[-1][4]["status"] == "terrain"
    assert steps[-1][1] < -env.weights.failure + 1.0


def test_planned_policy_reaches_the_goal_and_its_p_seen_is_the_metric():
    d = {
        "name": "env-planned",
        "seed": 1,
        "world": {"bounds": [[0.0, 300.0], [0.0, 300.0], [0.0, 120.0]]},
        "terrain": {"kind": "flat"},
        "radars": [{"name": "R", "position": [150.0, 150.0], "range": 50.0}],
        "mission": {
            "start": [40.0, 40.0, 15.0],
            "goal": [260.0, 260.0, 15.0],
            "clearance": 10.0,
            "margin": 10.0,
        },
        "trajectory": {"v_max": 12.0},
    }
    env = envs.RadarAvoidEnv(rf.Scenario.from_dict(d), shield=True)
    stats = envs.run_episode(env, envs.PlannedPolicy(env, max_samples=300), seed=0)
    assert stats.reached_goal and stats.status == "goal"
    u = env.unwrapped
    metric = detection_metrics(u.world, u.flight_log())["detection_probability"]
    assert stats.p_seen == pytest.approx(metric, abs=1e-12)
    bare = envs.RadarAvoidEnv(rf.Scenario.from_dict(d))
    straight = envs.run_episode(bare, envs.StraightPolicy(bare), seed=0)
    assert straight.reached_goal
    assert straight.p_seen > 0.999  # the straight line crosses the coverage
    assert stats.p_seen < 0.95  # the planned route keeps outside it (Pd 0.9 at its edge)


@pytest.mark.parametrize("vector", ["sync", "async"])
def test_vector_envs_equal_single_envs(vector):
    scn = _scenario(popup=True)
    fns = [lambda: envs.RadarAvoidEnv(scn) for _ in range(2)]
    venv = gym.vector.SyncVectorEnv(fns) if vector == "sync" else gym.vector.AsyncVectorEnv(fns)
    try:
        actions = np.random.default_rng(1).uniform(-0.5, 0.5, (10, 2, 3)).astype(np.float32)
        obs, info = venv.reset(seed=[4, 9])
        got = [obs]
        costs = []
        for a in actions:
            obs, _r, _te, _tr, info = venv.step(a)
            got.append(obs)
            costs.append(info["cost"])
    finally:
        venv.close()
    for i, seed in enumerate([4, 9]):
        single = _fly(envs.RadarAvoidEnv(scn), actions[:, i], seed=seed)
        assert all(np.array_equal(got[k][i], single[k][0]) for k in range(len(got)))
        assert [c[i] for c in costs] == [s[4]["cost"] for s in single[1:]]


def test_random_mission_is_the_campaign_flight():
    from radarfly.campaign import CampaignSpec, campaign_mission

    spec = CampaignSpec(n_radars=(2, 2), n_hills=(0, 1), planner_iterations=300)
    env = envs.RadarAvoidEnv(None, spec=spec, campaign_seed=7)
    _obs, info = env.reset(seed=0, options={"mission": 5})
    d, _ = campaign_mission(7, 5, spec)
    assert info["mission"] == 5
    assert env.scenario.name == d["name"] and env.flight_seed == d["seed"]
    np.testing.assert_allclose(env.start[:2], d["mission"]["start"][:2])
    assert [r.name for r in env.world.radars] == [r["name"] for r in d["radars"]]


@pytest.mark.parametrize(
    ("shield", "scanning", "action"),
    [(False, False, "acceleration"), (True, True, "acceleration"), (False, False, "attitude")],
)
def test_native_vector_env_equals_sync_vector_env_with_autoreset(shield, scanning, action):
    """RadarAvoidVectorEnv (plants and cascades in lockstep) against SyncVectorEnv, step by step.

    Autoresets included. Without a scanning radar the native env evaluates every vehicle's looks at once
    (one world).
    """
    scn = _scenario(popup=True, disturbance=True, scanning=scanning)
    kw = {"scenario": scn, "shield": shield, "time_limit_s": 2.5, "action": action}  # 125-step episodes
    n = 3
    sync = gym.vector.SyncVectorEnv([lambda: envs.RadarAvoidEnv(**kw) for _ in range(n)])
    native = envs.RadarAvoidVectorEnv(n, **kw)
    width = 3 if action == "acceleration" else 4
    actions = np.random.default_rng(2).uniform(-0.6, 0.6, (200, n, width)).astype(np.float32)
    # the second vehicle dives (the least lift): terrain at ~2.4 s (the least thrust: ~2 s)
    actions[:, 1] = [0.2, -0.3, -20.0] if action == "acceleration" else [-1.0, 0.0, 0.0, 0.0]
    statuses = set()
    lockstep = 0
    try:
        (oa, ia), (ob, ib) = sync.reset(seed=7), native.reset(seed=7)
        assert np.array_equal(oa, ob) and np.array_equal(ia["p_seen"], ib["p_seen"])
        assert (native.envs[0].tracker.step_looks is None) == scanning
        ends = 0
        for a in actions:
            oa, ra, ta, ua, ia = sync.step(a)
            ob, rb, tb, ub, ib = native.step(a)
            np.testing.assert_allclose(ob, oa, rtol=0, atol=1e-9)
            np.testing.assert_allclose(rb, ra, rtol=0, atol=1e-9)
            assert np.array_equal(ta, tb) and np.array_equal(ua, ub)
            np.testing.assert_allclose(ib["cost"], ia["cost"], rtol=0, atol=1e-9)
            np.testing.assert_allclose(ib["p_seen"], ia["p_seen"], rtol=0, atol=1e-9)
            assert ("shield" in ia) == ("shield" in ib) and ("shield" in ia or not shield or ends)
            if "shield" in ia:
                sa, sb = ia["shield"], ib["shield"]
                assert np.array_equal(sa["active"], sb["active"])
                np.testing.assert_allclose(sb["correction"], sa["correction"], rtol=0, atol=1e-9)
            lockstep += native._cascade is not None  # the cascades stepped as one array cascade
            ends += int(ta.sum() + ua.sum())
            if "status" in ib:
                statuses.update(ib["status"][ib["_status"]].tolist())
        assert ends >= n  # staggered: the diver ends on the terrain (and resets) before the time limit
        # without the shield the diver ends on the terrain and resets while the others fly on; the shield's
        # clearance barrier holds it up
        assert statuses == ({"time_limit"} if shield else {"terrain", "time_limit"})
        assert lockstep >= len(actions) - 2  # all but the steps at which every vehicle resets
    finally:
        sync.close()
        native.close()


def test_planned_policy_flies_the_campaign_flight():
    """With the shield on a campaign mission with a pop-up and a mover, PlannedPolicy's track is the
    campaign flight's (rf.fly's cascade with its CBF filter and online replanner) up to the goal."""
    from radarfly import pipeline
    from radarfly.campaign import CampaignSpec, campaign_mission
    from radarfly.scenario import Scenario

    spec = CampaignSpec(
        threats=True,
        size=350.0,
        n_radars=(2, 2),
        radar_range=(50.0, 70.0),
        planner_iterations=300,
        n_hills=(1, 1),
        hill_height=(20.0, 40.0),
        threat_range=(40.0, 60.0),
        n_movers=(1, 1),
    )
    env = envs.RadarAvoidEnv(None, shield=True, threats=True, campaign_seed=3, spec=spec)
    policy = envs.PlannedPolicy(env)
    stats = envs.run_episode(env, policy, seed=0, options={"mission": 0})
    u = env.unwrapped
    assert stats.reached_goal
    assert any(r.is_moving for r in u.world.radars) and any(r.appears_at > 0 for r in u.world.radars)
    d, _ = campaign_mission(3, 0, spec)  # the campaign's flight, as run_one flies it
    scn = Scenario.from_dict(d)
    res = pipeline.fly_prepared(pipeline.prepare_mission(scn, scn.seed), "lpv-mpc-itasmc")
    log, flown = u.flight_log(), res.log
    k = len(log.t)
    assert len(flown.t) > k  # the campaign flies on after the goal, to the reference's end
    np.testing.assert_allclose(log.pos, flown.pos[:k], rtol=0, atol=1e-9)
    np.testing.assert_allclose(log.euler, flown.euler[:k], rtol=0, atol=1e-9)
    replans = [e["t"] for e in res.info["replans"]]
    assert (
        len(policy.replanner.events) >= 5
        and [e.t for e in policy.replanner.events] == replans[: len(policy.replanner.events)]
    )
    prefix = flight_detection(u.world, flown.t[:k], flown.pos[:k], flown.euler[:k], flown.dt).probabilities[0]
    assert 0.1 < stats.p_seen == pytest.approx(prefix, abs=1e-9)
    assert stats.p_seen <= res.metrics["detection_probability"] + 1e-9


@pytest.mark.parametrize("n_radars", [0, 2, 4, 7])
def test_observation_fill_equals_build(n_radars):
    """The compiled fill (radars picked in it) against build with the slots of a stable argsort."""
    from radarfly.envs import observation as ob

    rng = np.random.default_rng(n_radars)
    layout = ob.ObservationLayout(n_radars, 5, 25.0)
    k = 6
    for trial in range(20):
        state = rng.normal(size=12) * [300, 300, 50, 5, 5, 2, 0.3, 0.3, 3, 1, 1, 1]
        ground = rng.uniform(0.0, 80.0, 26)
        goal, centre, half = rng.uniform(0, 900, 3), np.array([500.0, 500.0, 100.0]), np.array([500.0] * 3)
        dist = rng.uniform(10.0, 400.0, k)
        dist[rng.random(k) < 0.3] = np.inf  # radars not yet on
        if trial % 4 == 0:
            dist[1] = dist[3]  # a tie: the lower index first
        antenna, vel = rng.uniform(0, 1000, (k, 3)), rng.normal(size=(k, 2))
        radius, pd, sees = rng.uniform(50, 250, k), rng.random(k), rng.random(k) < 0.5
        got = np.zeros(layout.size, np.float32)
        args = (state, ground, goal, centre, half, 1000.0, dist, antenna, vel, radius, pd, sees)
        ob.fill(got, n_radars, *args)
        order = np.argsort(dist, kind="stable")[:n_radars]
        order = order[np.isfinite(dist[order])]
        slots = ob.RadarSlots(antenna[order], vel[order], radius[order], pd[order], sees[order])
        want = ob.build(
            layout, np.full(layout.size, 7.0, np.float32), pos=state[0:3], vel=state[3:6],
            euler=state[6:9], omega=state[9:12], ground=ground, goal=goal, centre=centre, half=half,
            length=1000.0, radars=slots,
        )  # fmt: skip
        assert got.tobytes() == want.tobytes()


def test_compiled_plant_flies_the_single_plant():
    """The env's compiled one-row plant against Quadrotor.step_lists: the same episode to roundoff."""
    from radarfly.sim import batch_kernel

    if not batch_kernel.AVAILABLE:
        pytest.skip("the compiled plant needs numba (fast extra)")
    scn = _scenario(popup=True, disturbance=True)
    actions = np.random.default_rng(5).uniform(-0.5, 0.5, (150, 3)).astype(np.float32)
    runs = []
    for compiled in (True, False):
        env = envs.RadarAvoidEnv(scn, shield=True)
        env.compiled_plant = compiled
        runs.append(_fly(env, actions, seed=11))
        assert (env._plant is not None) == compiled
    assert len(runs[0]) == len(runs[1]) == 151
    for a, b in zip(*runs, strict=True):
        np.testing.assert_allclose(a[0], b[0], rtol=0, atol=1e-6)  # float32 observations
        assert a[1] == pytest.approx(b[1], abs=1e-9) and a[4]["p_seen"] == pytest.approx(
            b[4]["p_seen"], abs=1e-9
        )


def test_compiled_hills_equal_the_terrain_bit_for_bit():
    from radarfly.envs.ground import ground_of
    from radarfly.runtime.jit import AVAILABLE

    scn = rf.load_scenario("scenarios/ridge.toml")
    world = rf.World.from_scenario(scn)
    xy = np.random.default_rng(3).uniform(-200.0, 1200.0, (5000, 2))
    height = ground_of(scn.terrain, world.terrain, xy[:10])
    assert (height is not None) == AVAILABLE
    if height is not None:
        assert height(xy).tobytes() == world.terrain.height(xy[:, 0], xy[:, 1]).tobytes()
        env = envs.RadarAvoidEnv(scn)
        env.reset(seed=0)
        assert env._height is not None
        # a step's points at once (under 2 samples, then the estimate and its grid): the same bits
        samples = np.column_stack([xy[:2], [50.0, 60.0]])
        pos = np.array([*xy[2], 40.0])
        stacked = np.vstack([samples[:, :2], env._under + pos[:2]])
        expect = world.terrain.height(stacked[:, 0], stacked[:, 1])
        assert height.at_step(samples, env._under, pos).tobytes() == expect.tobytes()
    assert (
        ground_of(_scenario().terrain, rf.World.from_scenario(_scenario()).terrain, xy[:10]) is None
    )  # flat
