"""Malformed scenario files: each is rejected naming its field; the CLI exits 2 with one line.

The ``controller_*`` files are bad controller settings, checked at load by the settings schema the named
controller registered (``radarfly.control.validate_controller_config``).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import radarfly as rf
from radarfly.commands.cli import main
from radarfly.control import (
    ControllerSettings,
    available_controllers,
    make_controller,
    register_controller,
    validate_controller_config,
)
from radarfly.control.cbf.config import CBFConfig
from radarfly.control.config import BaselineConfig
from radarfly.control.position import ITASMCGains
from radarfly.control.registry import REGISTRY
from radarfly.vehicle import VehicleParams

HOSTILE = Path(__file__).parent / "hostile"
FILES = sorted(HOSTILE.glob("*.toml"))


def expected_field(path: Path) -> str:
    first = path.read_bytes().split(b"\n", 1)[0].decode()
    assert first.startswith("# expect: "), path
    return first.removeprefix("# expect: ").strip()


def test_corpus_is_large() -> None:
    assert len(FILES) >= 30


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_rejected_with_field_named(path: Path) -> None:
    with pytest.raises(rf.ScenarioError) as info:
        rf.load_scenario(path)
    assert info.value.field == expected_field(path), str(info.value)
    assert info.value.message  # says what was expected


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_cli_exit_2_one_line(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["check", str(path), "--out", str(path.parent / "_unused")])
    err = capsys.readouterr().err
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and expected_field(path) in lines[0], err
    assert not (path.parent / "_unused").exists()


# ---- controller settings: checked at load by the named controller's registered schema ----------------------

CONTROLLER_FILES = [p for p in FILES if p.stem.startswith("controller_")]
RIDGE = Path(__file__).resolve().parents[1] / "scenarios" / "ridge.toml"


def test_controller_corpus_is_large() -> None:
    assert len(CONTROLLER_FILES) >= 10


def _ridge_with(controller: dict[str, Any]) -> dict[str, Any]:
    data = tomllib.loads(RIDGE.read_text())
    data["controller"] = controller
    return data


@pytest.mark.parametrize("path", CONTROLLER_FILES, ids=[p.stem for p in CONTROLLER_FILES])
def test_controller_setting_message_has_the_full_path(path: Path) -> None:
    with pytest.raises(rf.ScenarioError) as info:
        rf.load_scenario(path)
    assert str(info.value).startswith(expected_field(path) + ": "), str(info.value)


def test_the_issue_example_exits_2_naming_the_horizon(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = RIDGE.read_text() + "\n[controller.mpc]\nhorizon = -1\n"
    path = tmp_path / "ridge_bad_horizon.toml"
    path.write_text(text)
    assert main(["check", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "radarfly: invalid scenario: controller.mpc.horizon: must be an integer in [1, 100], got -1"


@pytest.mark.parametrize("name", ["pid", "lqr", "lpv-mpc-itasmc"])
def test_make_controller_checks_another_controllers_table(name: str) -> None:
    with pytest.raises(rf.ScenarioError) as info:
        make_controller(name, VehicleParams(), config={"mpc": {"horizon": -1}})
    assert info.value.field == "controller.mpc.horizon"


def test_shared_tables_of_every_controller_are_accepted_when_valid() -> None:
    # one scenario flown by each controller (radarfly compare): every owner's valid table passes for any name
    table = {
        "position": {"mu": 0.6},
        "mpc": {"horizon": 6},
        "pid": {"bandwidth_position": 2.0},
        "lqr": {"integral": False},
        "cbf": {"margin": 12.0},
    }
    for name in available_controllers():
        scn = rf.Scenario.from_dict(_ridge_with({"name": name, **table}))
        assert scn.controller.name == name
        validate_controller_config(name, table)


def test_the_schema_is_the_config_classes_own_rule() -> None:
    # the same rule, the same message, through the class and through the schema (one implementation)
    with pytest.raises(rf.ScenarioError) as direct:
        CBFConfig(margin=-1.0)
    with pytest.raises(rf.ScenarioError) as schema:
        validate_controller_config("pid", {"cbf": {"margin": -1.0}})
    assert str(direct.value) == str(schema.value)
    assert direct.value.field == "controller.cbf.margin"
    gains = ITASMCGains.design(3.0, VehicleParams(), math.radians(35.0), 0.02)
    with pytest.raises(rf.ScenarioError) as info:
        dataclasses.replace(gains, mu=1.0)
    assert info.value.field == "controller.position.mu"
    with pytest.raises(rf.ScenarioError) as info:
        dataclasses.replace(gains, k_min=gains.k_max + 1.0)
    assert info.value.field == "controller.position.k_max"
    with pytest.raises(rf.ScenarioError) as info:
        BaselineConfig("lqr", integral=1)  # type: ignore[arg-type]
    assert info.value.field == "controller.lqr.integral"


def test_register_controller_keeps_its_positional_form_and_takes_a_schema() -> None:
    def check(config: dict[str, Any], params: VehicleParams) -> None:
        gain = dict(config.get("toy") or {}).get("gain", 1.0)
        if not isinstance(gain, float) or gain <= 0.0:
            raise rf.ScenarioError("controller.toy.gain", f"must be a float > 0, got {gain!r}")

    available_controllers()  # the built-ins first
    try:
        register_controller("toy-unchecked", lambda p, w, c: make_controller("pid", p, w, {}))
        register_controller(
            "toy",
            lambda p, w, c: make_controller("pid", p, w, {}),
            settings=ControllerSettings(("toy",), check),
        )
        assert make_controller("toy-unchecked").dt == pytest.approx(0.01)
        # the toy's table is known to every controller now, and checked by the toy's schema
        validate_controller_config("pid", {"toy": {"gain": 2.0}})
        with pytest.raises(rf.ScenarioError) as info:
            validate_controller_config("lqr", {"toy": {"gain": -2.0}})
        assert info.value.field == "controller.toy.gain"
        with pytest.raises(rf.ScenarioError) as info:
            rf.Scenario.from_dict(_ridge_with({"name": "pid", "toy": {"gain": "big"}}))
        assert info.value.field == "controller.toy.gain"
    finally:
        REGISTRY.pop("toy", None)
        REGISTRY.pop("toy-unchecked", None)
    with pytest.raises(rf.ScenarioError) as info:
        validate_controller_config("pid", {"toy": {"gain": 2.0}})
    assert info.value.field == "controller.toy"
    assert "mpc" in info.value.message  # the allowed names are listed


_SUBTABLE_KEYS = {
    "mpc": ["horizon", "q", "r", "s", "du_max", "discretisation", "moment_reserve", "warm_start", "max_iter"],
    "position": ["law", "bandwidth", "lambda", "k", "mu", "eps", "k_min", "k_max", "k_init", "alpha"],
    "cbf": ["margin", "rate", "k1", "tilt_facets", "lookahead", "enabled", "speed_limit", "observer_tau"],
    "pid": ["bandwidth_position", "bandwidth_yaw", "kp"],
    "lqr": ["integral", "bandwidth_attitude"],
}
_ANY = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
    st.text(max_size=5),
    st.booleans(),
    st.lists(st.floats(-1e3, 1e3), max_size=4),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


@settings(max_examples=200, deadline=None)
@given(
    name=st.sampled_from(["lpv-mpc-itasmc", "pid", "lqr"]),
    table=st.sampled_from(sorted(_SUBTABLE_KEYS)),
    data=st.data(),
    value=_ANY,
)
def test_bad_controller_values_never_escape_as_other_exceptions(
    name: str, table: str, data: st.DataObject, value: Any
) -> None:
    key = data.draw(st.sampled_from(_SUBTABLE_KEYS[table]))
    try:
        validate_controller_config(name, {table: {key: value}})
    except rf.ScenarioError as exc:
        assert exc.field.startswith(f"controller.{table}"), str(exc)
        return
    # accepted: the controller can then be built from it (the check and the constructor agree), for the
    # magnitudes a setting can mean (|x| <= 1e6; beyond, see test_absurd_mpc_weights_are_rejected_at_load)
    if _plausible(value):
        make_controller(name, VehicleParams(), config={table: {key: value}})


def _plausible(value: Any) -> bool:
    if isinstance(value, float):
        return abs(value) <= 1.0e6
    if isinstance(value, list):
        return all(_plausible(v) for v in value)
    return True


def test_absurd_mpc_weights_are_rejected_at_load() -> None:
    # found by the property test above: r = 1e12 passed the check and the Riccati terminal cost then failed
    # at make_controller; MPCConfig now bounds the weights (control/mpc/config.py, WEIGHT_MAX)
    with pytest.raises(rf.ScenarioError) as info:
        validate_controller_config("lpv-mpc-itasmc", {"mpc": {"r": 1.0e12}})
    assert info.value.field == "controller.mpc.r"


# ---- hostile but valid: scale (issue 15) ------------------------------------------------------------------
# Each file of tests/hostile/scale (made by its make_cases.py) is refused at load in one line naming the
# field and the estimate, or runs within a stated bound; none may end in a traceback.

SCALE = sorted((HOSTILE / "scale").glob("*.toml"))
SCALE_REFUSED = [p for p in SCALE if not expected_field(p).startswith("bounded")]
SCALE_BOUNDED = [p for p in SCALE if expected_field(p) == "bounded"]
SCALE_SLOW = [p for p in SCALE if expected_field(p) == "bounded-slow"]
#: The budget the test gives a bounded case's plan (its own may be an hour), s.
SCALE_BUDGET_S = 0.3


def test_scale_corpus_is_large() -> None:
    assert len(SCALE) >= 10 and len(SCALE_REFUSED) >= 5 and len(SCALE_BOUNDED) >= 4


@pytest.mark.parametrize("path", SCALE_REFUSED, ids=[p.stem for p in SCALE_REFUSED])
def test_scale_refused_in_one_line_naming_field_and_estimate(
    path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["check", str(path), "--out", str(path.parent / "_unused")])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith(f"radarfly: invalid scenario: {expected_field(path)}: "), err
    assert not (path.parent / "_unused").exists()


def test_scale_refusals_state_their_estimates() -> None:
    from radarfly.scenario import estimates as est

    def refusal(name: str) -> str:
        with pytest.raises(rf.ScenarioError) as info:
            rf.load_scenario(HOSTILE / "scale" / f"{name}.toml")
        return str(info.value)

    # 5 cm voxels over 1 km x 1 km x 200 m: 20,001 x 20,001 x 4,001 lattice points, each GRID_VOXEL_BYTES
    msg = refusal("grid_resolution_tiny")
    assert "grid of 20,001 x 20,001 x 4,001 voxels" in msg and "raise planner.grid_resolution" in msg
    assert f"{20_001 * 20_001 * 4_001 * est.GRID_VOXEL_BYTES / 2**50:.3g} PiB" in msg
    # the ridge's 1,272.8 m at 8 m/s + 3 s, in 10,000 sub-steps of each 10 ms controller step
    msg = refusal("plant_dt_1us")
    assert msg.startswith("sim.plant_dt: ") and f"{(1272.79 / 8.0 + 3.0) / 1e-6:.3g} plant steps" in msg
    # the DEM's shape comes from its header (the 400 MB array is never read): 20,000^2 cells x 24 B
    msg = refusal("dem_20000_cells")
    assert "DEM of 20,000 x 20,000 cells needs " + est.human_bytes(4e8 * est.DEM_CELL_BYTES) in msg
    # 700,000 samples of the 1,414 km diagonal x (80 + 40 x 3,000) bytes
    diag = math.hypot(1e6, 1e6, 200.0)
    msg = refusal("bounds_1000km_3000_radars")
    assert est.human_bytes((diag / 2.0 + 1.0) * (80 + 40 * 3000)) in msg and msg.startswith("world.bounds")
    assert refusal("radars_600_long_range").startswith("radars: line-of-sight tables of 600 radars")


@pytest.mark.parametrize("path", SCALE_BOUNDED, ids=[p.stem for p in SCALE_BOUNDED])
def test_scale_bounded_run(path: Path) -> None:
    import time

    from radarfly.planning.budget import SetupTimeoutError
    from radarfly.planning.registry import planner_backend
    from radarfly.scenario import estimates as est
    from radarfly.world import World

    scn = rf.load_scenario(path)
    assert est.plant_steps(scn) <= est.MAX_PLANT_STEPS
    # the flight is the trajectory (>= the straight line at v_max) + extra, never more than max_time_s
    assert est.flight_time(scn) == pytest.approx(
        min(est.mission_distance(scn) / scn.trajectory.v_max + scn.sim.extra_time_s, scn.sim.max_time_s)
    )
    world = World.from_scenario(scn)
    plan = rf.plan  # the planning modules are imported on first use: not part of any budget
    planner_backend(scn.planner.backend)
    t0 = time.perf_counter()
    failed = False
    try:
        result = plan(scn, time_budget_s=SCALE_BUDGET_S, world=world)
    except SetupTimeoutError as exc:  # the cold table build stopped at the budget: says how far it got
        assert f"of the {SCALE_BUDGET_S:g} s budget;" in exc.reason and "radars built" in exc.reason, (
            exc.reason
        )
    except rf.PlanningError as exc:  # a clean failure that says what happened
        assert "budget too small" in exc.reason and "set-up took" in exc.reason, exc.reason
        failed = True
    else:
        assert result.info["setup_s"] <= result.planning_time_s
    wall = time.perf_counter() - t0
    # the budget holds: 1.1 x the budget + the pieces no deadline interrupts (one straight-line piece, the
    # metrics of the result), which stretch 3-4x when the 2 cores run several test jobs at once
    # a failure adds its diagnosis after the budget (the flood fill and a rerun of at most 0.3 s here)
    assert wall <= 1.1 * SCALE_BUDGET_S + 0.75 + (1.0 if failed else 0.0), wall


@pytest.mark.parametrize("path", SCALE_SLOW, ids=[p.stem for p in SCALE_SLOW])
def test_scale_slow_cases_load_and_state_their_bound(path: Path) -> None:
    from radarfly.scenario import estimates as est
    from radarfly.world import World

    scn = rf.load_scenario(path)
    world = World.from_scenario(scn)
    e = est.estimate(scn, world)
    cells = sum(len(r.horizon.azimuths) * len(r.horizon.ranges) for r in world.radars)
    assert e.table_cells == cells
    assert e.table_build_s == pytest.approx(cells * est.TABLE_CELL_S + len(world.radars) * est.TABLE_S)
    assert e.table_build_s > 5.0  # why the test does not plan it: a cold build takes that long
