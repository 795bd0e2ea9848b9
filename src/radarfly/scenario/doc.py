"""Generate ``docs/scenario.md`` from the pydantic models, so the reference never drifts from the code.

Run ``python -m radarfly.scenario.doc > docs/scenario.md``; a test checks the file is current.
"""

from __future__ import annotations

import types
import typing
from typing import Any

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from radarfly import scenario as s

_INTRO = """# Scenario files

A scenario is a TOML file validated by pydantic (`radarfly.load_scenario`). Sections `world`, `radars` and
`mission` are required; every other key has the default shown. Unknown keys, wrong types, NaN/inf, values
out of range and impossible missions (start or goal outside the bounds, below terrain + clearance, or
detected by a radar) raise `radarfly.ScenarioError` naming the field, e.g. `radars[2].range: Input should be
greater than 0 (got -5.0)`; the CLI prints that one line and exits with code 2.

Units: SI (m, s, rad, kg, N). `mission.start` / `mission.goal` z values are heights above ground level;
all other heights are absolute. Lengths are limited to |x| <= 1e6 m: anything larger is a unit mistake.

Decisions named here:
- `radars` needs at least one radar: a radar-avoidance scenario without radars is almost always a mistake
  (an open-field tracking test sets a radar far away).
- Wind and gusts act only through linear drag (`disturbance.drag`, N s/m on the air-relative velocity);
  wind with zero drag is rejected rather than silently doing nothing.
- A DEM (`terrain.kind = "dem"`) is a `.npz` with `elevation` (2-D), `dx`, `dy`, or a GeoTIFF (extra
  `radarfly[dem]`); `crop` selects cells, `cell_size` gives metres per cell (geographic DEMs, such as
  matplotlib's `jacksboro_fault_dem.npz` in degrees, need it), `subtract_min` puts the lowest cell at 0 m.
- The `[controller]` table is checked at load (`load_scenario`, hence `radarfly check`, exit 2) by the
  settings schema the named controller (`controller.name`) registered with its factory: the common keys
  (`docs/control.md`), its own sub-tables (`position` and `mpc` for `lpv-mpc-itasmc`, `pid`, `lqr`) and
  `[controller.cbf]` (`docs/cbf.md`), each by the controller's own config class, the error naming the full
  path (`controller.mpc.horizon: must be an integer in [1, 100], got -1`). One scenario is flown by every
  controller (`radarfly compare`, the paper's experiments), so a sub-table of another registered controller
  is allowed and checked by its owner's schema (`[controller.mpc]` is checked even when `pid` is named);
  a sub-table no registered controller owns is an unknown key. `make_controller` applies the same check.
- `[controller] gains = "tuned"` selects a shipped gain preset (`radarfly/control/gains/`, one
  `<preset>-<controller>.toml` per controller, as `radarfly tune --out` writes it): the preset's table for
  the controller being built, with the scenario's own keys on top (an explicit key always wins), checked by
  the controller's schema like any other table; one scenario flown by every controller gives each its own
  tuned gains. `"design"` (the same as leaving the key out) flies the gains derived from the airframe. An
  unknown preset, or one without gains for the controller, is a `controller.gains` error (docs/control.md,
  section 11).
- Gains relative to the derived design (what `radarfly tune` writes and the `tuned` presets hold):
  `[controller.position] bandwidth_scale` (the cascade's position bandwidth over the one it derives, after
  the motor-lag/delay rule) and `boundary_layer_scale` (`Phi` over its design value at the bandwidth flown;
  not with `law = "pd"`); `[controller.pid]` / `[controller.lqr]` `bandwidth_position_scale`,
  `bandwidth_attitude_scale`, `bandwidth_yaw_scale` (over each baseline's own derived design: PID's is
  derated for lag/delay, LQR's is not). The airframe scaling and the lag derating of the design apply on
  top of the ratio. Each ratio is a number in (0, 100], else an error naming it
  (`controller.position.bandwidth_scale`). The absolute key (`bandwidth`, `boundary_layer`,
  `bandwidth_position`...) wins over its ratio when both are set, in a preset or a scenario
  (docs/control.md, section 11).
- `[geo] origin = [lat_deg, lon_deg, alt_m]` places the local frame (x east, y north, z up) on the WGS84
  globe (docs/geo.md). With it, a radar may give `latlon = [lat, lon]` instead of `position`, and the
  mission `start_latlon` / `goal_latlon = [lat, lon, z above ground level]` instead of `start` / `goal`.
  They are converted to local x, y at load (the point at the origin's altitude), so everything downstream
  sees metres; the `*_latlon` keys stay as a record. Without `[geo]` a `latlon` is an error naming it;
  giving both forms of one position is accepted only when they agree to 1 mm (a dumped scenario has both).

- Threats that appear and move: `radars[].appears_at` (s) and `radars[].velocity = [vx, vy]` (m/s).
  A start or goal inside a radar on at t = 0 stays an error; a radar that appears later may appear on top
  of either (the flight reports it); a moving radar must start inside the world's x/y bounds, where it
  stops (`radars[i].velocity` otherwise). docs/world.md, "Time in the world".
  Detection as a probability: `radars[].scan_period`, `swerling`, `rcs_reference` and
  `[vehicle] rcs = {front, side, top, bottom}` (docs/detection.md). Every one of them defaults to the
  first round's model (on from take-off, still, a continuous look at a steady target of the vehicle's
  mean cross-section). The radar and cross-section tables live in `src/radarfly/scenario/radar.py`.

Generated from `src/radarfly/scenario/model.py` by `python -m radarfly.scenario.doc`.
"""


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return _type_name(typing.get_args(tp)[0])
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(tp))
    if origin is typing.Literal:
        return " / ".join(f'"{a}"' for a in typing.get_args(tp))
    if origin in (list, tuple):
        args = [a for a in typing.get_args(tp) if a is not Ellipsis]
        inner = ", ".join(_type_name(a) for a in args)
        return f"[{inner}]"
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return "table"
    return getattr(tp, "__name__", str(tp)).replace("NoneType", "none")


def _default(field: Any) -> str:
    if field.is_required():
        return "**required**"
    if field.default_factory is not None:
        v = field.default_factory()
        return "(table)" if isinstance(v, BaseModel) else f"`{v!r}`"
    if field.default is PydanticUndefined:
        return ""
    return f"`{field.default!r}`"


def _constraints(field: Any) -> str:
    parts = []
    for m in field.metadata:
        for key, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
            v = getattr(m, key, None)
            if v is not None:
                parts.append(f"{sym} {v:g}")
    return ", ".join(parts)


def _section(title: str, model: type[BaseModel]) -> str:
    lines = [
        f"## `{title}`",
        "",
        (model.__doc__ or "").strip().splitlines()[0],
        "",
        "| key | type | default | limits | meaning |",
        "|---|---|---|---|---|",
    ]
    for name, f in model.model_fields.items():
        if f.exclude:
            continue
        desc = (f.description or "").replace("\n", " ").replace("|", "\\|")
        lines.append(
            f"| `{name}` | {_type_name(f.annotation)} | {_default(f)} | {_constraints(f)} | {desc} |"
        )
    return "\n".join(lines) + "\n"


# (heading, model) pairs, one per scenario section: data, alike in shape line by line
SECTIONS: list[tuple[str, type[BaseModel]]] = [
    ("(top level)", s.Scenario),
    ("world", s.WorldConfig),
    ("terrain", s.TerrainConfig),
    ("terrain.hills[]", s.Hill),
    ("radars[]", s.RadarConfig),
    ("mission", s.MissionConfig),
    ("planner", s.PlannerConfig),
    ("trajectory", s.TrajectoryConfig),
    ("vehicle", s.VehicleConfig),
    ("vehicle.rcs", s.RCSConfig),
    ("controller", s.ControllerConfig),
    ("disturbance", s.DisturbanceConfig),
    ("sim", s.SimConfig),
    ("geo", s.GeoConfig),
]


def render() -> str:
    """The whole of docs/scenario.md."""
    return _INTRO + "\n" + "\n".join(_section(t, m) for t, m in SECTIONS)


if __name__ == "__main__":
    print(render(), end="")
