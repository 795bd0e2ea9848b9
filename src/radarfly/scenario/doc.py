"""Generate ``docs/scenario.md`` from the pydantic models, so the reference never drifts from the code.

Run ``python -m radarfly.scenario.doc > docs/scenario.md``; a test checks the file is current.
"""

from __future__ import annotations

import types
import typing

from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from radarfly import scenario as s

_INTRO = """# Scenario reference

Every field of a scenario file, with its type, default and range. This page is generated from the models
that validate the file, so it cannot drift from the code: do not edit it by hand. How to write a
scenario, the conventions and the validation rules are in the [user guide](guide/scenarios.md).

A file holding only `world`, `terrain`, `radars` and `mission` is complete. Units are SI (m, s, rad, kg,
N); `mission.start` and `mission.goal` heights are above ground level, all other heights absolute. Bad
input raises `radarfly.ScenarioError` naming the field, e.g. `radars[2].range: Input should be greater
than 0 (got -5.0)`; the command line prints that one line and exits with code 2.
"""


def _type_name(tp: object) -> str:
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


def _default(field: FieldInfo) -> str:
    if field.is_required():
        return "**required**"
    if field.default_factory is not None:
        v = field.get_default(call_default_factory=True)
        return "(table)" if isinstance(v, BaseModel) else f"`{v!r}`"
    if field.default is PydanticUndefined:
        return ""
    return f"`{field.default!r}`"


def _constraints(field: FieldInfo) -> str:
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
