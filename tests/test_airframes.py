"""Airframes (issue 12, item 1): presets, the x frame, the derived reserve, physical refusals, feasibility.

Closed forms: the x-frame moments from the rotor positions (r_i x ct w_i^2 z), the moment bounds over the 16
motor corners, the reserve as a third of the tighter hover headroom, the tilt and thrust of a trajectory.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import radarfly as rf
from radarfly.control import make_controller
from radarfly.control.config import MIN_THRUST_MARGIN
from radarfly.control.feasibility import feasibility, mission_feasibility
from radarfly.control.mpc.config import MPCConfig, derived_moment_reserve
from radarfly.control.mpc.model import motor_rows
from radarfly.errors import ScenarioError
from radarfly.interfaces import Reference
from radarfly.scenario import DisturbanceConfig, vehicle_params
from radarfly.vehicle import QuadState, VehicleParams, derivative, mix, mixer_matrix, unmix
from radarfly.vehicle.airframes import PRESET_NAMES

X = VehicleParams(frame="x")


def moments_from_geometry(w: np.ndarray, p: VehicleParams) -> np.ndarray:
    """(U1..U4) by summing each rotor's force and torque: an implementation independent of the mixer."""
    d = p.arm / math.sqrt(2.0)
    pos = (
        [(d, d), (-d, d), (-d, -d), (d, -d)]
        if p.frame == "x"
        else [(p.arm, 0), (0, p.arm), (-p.arm, 0), (0, -p.arm)]
    )
    spin = [-1.0, 1.0, -1.0, 1.0]  # reaction torque of rotors 1, 3 about -z
    u = np.zeros(4)
    for (x, y), s, wi in zip(pos, spin, w, strict=True):
        f = np.array([0.0, 0.0, p.ct * wi * wi])
        tau = np.cross([x, y, 0.0], f)
        u += [f[2], tau[0], tau[1], s * p.cq * wi * wi]
    return u


@pytest.mark.parametrize("frame", ["+", "x"])
def test_mixer_matches_rotor_geometry_and_round_trips(frame: str) -> None:
    p = VehicleParams(frame=frame)
    rng = np.random.default_rng(3)
    for _ in range(20):
        w = rng.uniform(p.omega_min, p.omega_max, 4)
        u = mix(w, p)
        np.testing.assert_allclose(u, moments_from_geometry(w, p), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(unmix(u, p), w, rtol=1e-10)
        # the MPC's motor rows: w_i^2 = U1/(4 ct) + span (T u)_i
        span = p.omega_max**2 - p.omega_min**2
        np.testing.assert_allclose(w**2, u[0] / (4 * p.ct) + span * motor_rows(p) @ u[1:], rtol=1e-10)
        # the plant's own motor terms: body accelerations at rest, no gyroscopic term (J = 0)
        q = VehicleParams(frame=frame, rotor_inertia=0.0)
        dx = derivative(np.zeros(12), w, params=q)
        np.testing.assert_allclose(dx[9:12], u[1:] / q.inertia, rtol=1e-10)


def test_x_frame_moment_bounds_are_the_closed_form_and_attained_at_corners() -> None:
    lo2, hi2 = X.omega_min**2, X.omega_max**2
    span = hi2 - lo2
    _, hi = X.input_bounds()
    assert hi[1] == pytest.approx(math.sqrt(2.0) * X.ct * X.arm * span, rel=1e-12)
    assert hi[2] == pytest.approx(math.sqrt(2.0) * X.ct * X.arm * span, rel=1e-12)
    assert hi[3] == pytest.approx(2.0 * X.cq * span, rel=1e-12)
    corners = np.array([mix(np.array(c), X) for c in itertools.product((X.omega_min, X.omega_max), repeat=4)])
    np.testing.assert_allclose(corners.max(axis=0)[1:], hi[1:], rtol=1e-12)
    np.testing.assert_allclose(corners.min(axis=0)[1:], -hi[1:], rtol=1e-12)
    # the + frame's roll bound is one pair's: sqrt 2 smaller for the same arm
    assert VehicleParams().input_bounds()[1][1] == pytest.approx(hi[1] / math.sqrt(2.0), rel=1e-12)
    np.testing.assert_allclose(
        np.linalg.inv(mixer_matrix(X)) @ mix(np.full(4, 500.0), X), np.full(4, 500.0**2)
    )


def test_presets_build_with_their_published_values() -> None:
    assert PRESET_NAMES == ("reference", "crazyflie2", "hummingbird", "f450")
    assert VehicleParams.preset("reference") == VehicleParams()
    cf = VehicleParams.preset("crazyflie2")
    assert cf.frame == "x" and 0.025 <= cf.mass <= 0.035 and cf.motor_tau > 0.0
    hb = VehicleParams.preset("hummingbird")
    assert (hb.mass, hb.ct, hb.cq, hb.arm, hb.omega_min, hb.omega_max) == (
        0.5,
        5.57e-6,
        1.36e-7,
        0.17,
        0.0,
        1500.0,
    )
    f450 = VehicleParams.preset("f450", mass=1.6)  # explicit fields override the preset
    assert f450.mass == 1.6 and f450.frame == "x" and f450.ct == VehicleParams.preset("f450").ct
    for name in PRESET_NAMES:
        p = VehicleParams.preset(name)
        tw = 4 * p.ct * p.omega_max**2 / p.hover_thrust
        assert 1.5 <= tw <= 12.0, name
        for ctrl in ("lpv-mpc-itasmc", "pid", "lqr"):  # every controller builds on every preset
            cmd = make_controller(ctrl, p).step(0.0, QuadState(), Reference(pos=np.zeros(3)))
            np.testing.assert_allclose(cmd.motor_speeds, p.hover_speed, rtol=1e-6, err_msg=f"{ctrl} {name}")
    with pytest.raises(ValueError, match="known: reference, crazyflie2"):
        VehicleParams.preset("dji-mavic")


def test_scenario_vehicle_preset_and_overrides() -> None:
    base = {
        "world": {"bounds": [[0, 100], [0, 100], [0, 50]]},
        "radars": [{"position": [50, 50], "range": 30}],
        "mission": {"start": [5, 5, 10], "goal": [95, 95, 10]},
    }
    scn = rf.Scenario.from_dict(
        {**base, "vehicle": {"preset": "hummingbird", "motor_tau": 0.03, "frame": "x"}}
    )
    p = vehicle_params(scn)
    assert p == VehicleParams.preset("hummingbird", motor_tau=0.03, frame="x")
    assert vehicle_params(rf.Scenario.from_dict(base)) == VehicleParams()
    with pytest.raises(ScenarioError) as err:
        rf.Scenario.from_dict({**base, "vehicle": {"preset": "nope"}})
    assert err.value.field == "vehicle.preset"
    for bad in ({"input_delay": -0.01}, {"frame": "h"}):
        with pytest.raises(ScenarioError) as err:
            rf.Scenario.from_dict({**base, "vehicle": bad})
        assert err.value.field == f"vehicle.{next(iter(bad))}"
    with pytest.raises(ValueError, match="input_delay"):
        VehicleParams(input_delay=math.nan)


def sweep() -> list[VehicleParams]:
    """Airframes from 25 g to 3 kg, thrust-to-weight 1.5-12, idle at zero or up to hover / 1.5, both frames.

    Size laws (illustrative, not a fit): arm ~ 0.15 m (m / 0.5 kg)^(1/3), inertia ~ m arm^2, top speed
    falling with size, ct from the thrust-to-weight, cq = 0.02 m ct.
    """
    out = []
    for mass, tw, idle, frame in itertools.product(
        (0.025, 0.3, 1.5, 3.0), (1.5, 4.0, 12.0), (0.0, 0.8), ("+", "x")
    ):
        arm = 0.15 * (mass / 0.5) ** (1.0 / 3.0)
        w_max = 2500.0 * (0.025 / mass) ** 0.2
        ct = tw * mass * 9.81 / (4.0 * w_max**2)
        hover = math.sqrt(mass * 9.81 / (4.0 * ct))
        w_min = idle * hover / math.sqrt(MIN_THRUST_MARGIN + 0.3)  # idle thrust <= weight / 1.5
        ixx = 0.4 * mass * arm**2
        out.append(
            VehicleParams(
                mass=mass, Ixx=ixx, Iyy=ixx, Izz=1.8 * ixx, ct=ct, cq=0.02 * ct, arm=arm,
                rotor_inertia=1e-6 * mass, omega_min=w_min, omega_max=w_max, frame=frame,
            )
        )  # fmt: skip
    return out


def test_no_physically_valid_airframe_is_refused_and_each_holds_hover() -> None:
    airframes = sweep()
    hover = Reference(pos=np.zeros(3))
    for i, p in enumerate(airframes):
        names = ("lpv-mpc-itasmc", "pid") + (("lqr",) if i % 8 == 0 else ())  # LQR's build is slow: a subset
        for name in names:
            ctrl = make_controller(name, p)  # never refused
            cmd = ctrl.step(0.0, QuadState(), hover)
            # at rest on the reference: the command is hover, every motor at the hover speed
            assert cmd.thrust == pytest.approx(p.hover_thrust, rel=1e-6), (name, p)
            np.testing.assert_allclose(cmd.motor_speeds, p.hover_speed, rtol=1e-6, err_msg=f"{name} {p}")
        r = MPCConfig().reserve(p)
        lo2, hi2 = p.omega_min**2, p.omega_max**2
        h = (p.hover_speed**2 - lo2) / (hi2 - lo2)
        assert r == pytest.approx(min(h, 1.0 - h) / 3.0, rel=1e-12) and 0.0 < r < min(h, 1.0 - h)


def test_the_issue_airframe_flies_its_defaults() -> None:
    # issue 12: 0.5 kg, ct 5.57e-6, cq 1.36e-7, arm 0.17, 0-1500 rad/s: TW ~10, hover at 10 % of the span
    p = VehicleParams(mass=0.5, ct=5.57e-6, cq=1.36e-7, arm=0.17, omega_min=0.0, omega_max=1500.0)
    hover_share = p.hover_speed**2 / p.omega_max**2
    assert derived_moment_reserve(p) == pytest.approx(hover_share / 3.0, rel=1e-12)
    for name in ("lpv-mpc-itasmc", "pid", "lqr"):
        make_controller(name, p)
    # an explicit reserve that leaves no authority at hover is still refused, naming the setting
    with pytest.raises(ScenarioError) as err:
        make_controller("lpv-mpc-itasmc", p, config={"mpc": {"moment_reserve": 0.1}})
    assert err.value.field == "controller.mpc.moment_reserve" and "unset it" in err.value.message


def test_refused_only_for_a_physical_reason_named_in_the_error() -> None:
    ref = VehicleParams()
    weak = VehicleParams(omega_max=ref.hover_speed * math.sqrt(1.1))  # thrust-to-weight 1.1
    idle = VehicleParams(omega_min=ref.hover_speed * math.sqrt(0.9))  # idle thrust 0.9 of the weight
    for p, reason in ((weak, "thrust-to-weight 1.10 is below 1.2"), (idle, "idle thrust")):
        for name in ("lpv-mpc-itasmc", "pid", "lqr"):
            with pytest.raises(ScenarioError) as err:
                make_controller(name, p)
            assert err.value.field == "vehicle" and reason in err.value.message
    # just inside the margins: built
    make_controller("pid", VehicleParams(omega_max=ref.hover_speed * math.sqrt(1.21)))
    with pytest.raises(ValueError, match="cannot lift"):  # below 1: not even a plant
        VehicleParams(omega_max=ref.hover_speed * 0.99)


def test_feasibility_against_closed_forms() -> None:
    p = VehicleParams()
    f = feasibility(p, v_max=8.0, a_max=2.0, tilt_max_deg=35.0)
    w = p.hover_thrust
    assert f.tilt_needed_deg == pytest.approx(math.degrees(math.atan(2.0 / p.g)), rel=1e-12)
    assert f.thrust_needed == pytest.approx(p.mass * (p.g + 2.0), rel=1e-12)  # the climb is the larger
    assert f.thrust_available == pytest.approx(4 * p.ct * p.omega_max**2, rel=1e-12)
    assert f.tilt_available_deg == 35.0 and f.tilt_limited_by == "controller" and f.tilt_ok and f.thrust_ok
    # drag at v_max + wind and a heavier plant: a_h = a + d (v + |wind|) / m
    g = feasibility(p, 8.0, 2.0, 35.0, drag=(0.25, 0.25, 0.0), wind=(3.0, 4.0, 0.0), mass_scale=1.2)
    a_h = 2.0 + 0.25 * 13.0 / (1.2 * p.mass)
    assert g.tilt_needed_deg == pytest.approx(math.degrees(math.atan(a_h / p.g)), rel=1e-12)
    climb = 1.2 * p.mass * (p.g + 2.0)  # no vertical drag here
    assert g.thrust_needed == pytest.approx(max(1.2 * p.mass * math.hypot(p.g, a_h), climb), rel=1e-12)
    # the horizontal demand dominates only through drag (g + a >= hypot(g, a) otherwise)
    a_h = 2.0 + 0.5 * 8.0 / p.mass
    strong = feasibility(p, 8.0, 2.0, 35.0, drag=(0.5, 0.5, 0.0))
    assert strong.thrust_needed == pytest.approx(p.mass * math.hypot(p.g, a_h), rel=1e-12)
    assert g.tilt_ok and g.lines()[0][1].endswith(": ok")
    assert not strong.tilt_ok and "NOT flyable" in strong.lines()[0][1]  # atan(a_h / g) = 40 deg > 35
    # a weak airframe: the thrust, not the controller, limits the tilt: acos(W / T_max)
    weak = VehicleParams(omega_max=p.hover_speed * math.sqrt(1.15))
    h = feasibility(weak, 2.0, 1.0, 35.0)
    assert h.tilt_limited_by == "thrust"
    assert h.tilt_available_deg == pytest.approx(math.degrees(math.acos(1 / 1.15)), rel=1e-9)
    assert h.thrust_available / w == pytest.approx(1.15, rel=1e-9)
    m = mission_feasibility(p, {"name": "pid", "tilt_max_deg": 20.0}, 8.0, 2.0, DisturbanceConfig())
    assert m.tilt_available_deg == 20.0


def test_cli_check_says_whether_the_airframe_flies_the_trajectory_limits(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import subprocess
    import sys
    from pathlib import Path

    ridge = (Path(__file__).resolve().parents[1] / "scenarios" / "ridge.toml").read_text()
    scn = tmp_path / "cf.toml"
    # a Crazyflie asked for 9 m/s^2: atan(9 / 9.81) = 42.5 deg of tilt, more than the 35 it may use
    scn.write_text(ridge + '\n[vehicle]\npreset = "crazyflie2"\n')
    text = scn.read_text()
    text = (
        text.replace("[trajectory]\n", "[trajectory]\na_max = 9.0\n")
        if "[trajectory]" in text
        else (text + "\n[trajectory]\na_max = 9.0\n")
    )
    scn.write_text(text)
    proc = subprocess.run(
        [sys.executable, "-m", "radarfly.commands.cli", "check", str(scn), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        env={"COLUMNS": "200", "PATH": "/usr/bin:/bin"},
    )
    assert proc.returncode == 0, proc.stderr
    tilt = next(ln for ln in proc.stdout.splitlines() if "tilt needed / available" in ln)
    assert "42.5 / 35.0" in tilt and "NOT flyable" in tilt
    thrust = next(ln for ln in proc.stdout.splitlines() if "thrust needed / available" in ln)
    assert "TW" not in thrust and "thrust-to-weight 1.95" in thrust and ": ok" in thrust
    assert "crazyflie2, x frame, 0.03 kg" in proc.stdout


def test_feasibility_reads_a_tuned_gains_table_as_make_controller_does() -> None:
    # `[controller] gains = "tuned"` is a valid table (control/gains); the feasibility check of `radarfly
    # check` must expand it before reading tilt_max_deg, not refuse `gains` as an unknown key
    from radarfly.control.config import CommonConfig
    from radarfly.control.feasibility import mission_feasibility
    from radarfly.control.gains import resolve_gains
    from radarfly.scenario import DisturbanceConfig

    params = VehicleParams()
    table = {"name": "lqr", "gains": "tuned"}
    f = mission_feasibility(params, table, 8.0, 2.0, DisturbanceConfig())
    expected_tilt = CommonConfig.from_dict(resolve_gains("lqr", dict(table)), params).tilt_max_deg
    assert f.tilt_available_deg <= expected_tilt + 1e-12
    assert f.thrust_available > f.weight
