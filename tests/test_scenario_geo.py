"""The [geo] table and positions given in degrees: converted at load against the closed-form ENU chain,
and every refusal naming its key."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from radarfly.errors import ScenarioError
from radarfly.scenario import Scenario
from radarfly.world.geo import geodetic_to_enu_closed_form

pytest.importorskip("pyproj")

ROOT = Path(__file__).resolve().parents[1]
ORIGIN = (35.96, -83.92, 270.0)


def _ridge(geo: bool = True) -> dict[str, Any]:
    data = tomllib.loads((ROOT / "scenarios" / "ridge.toml").read_text())
    if geo:
        data["geo"] = {"origin": list(ORIGIN)}
    return data


def _closed_form_xy(lat: float, lon: float) -> np.ndarray:
    # independent of pyproj: geodetic -> ECEF -> ENU, the point at the origin's altitude (N = 0)
    return geodetic_to_enu_closed_form(lat, lon, ORIGIN[2], ORIGIN[0], ORIGIN[1], ORIGIN[2])[:2]


def test_latlon_positions_become_local_xy_at_load() -> None:
    data = _ridge()
    radar_ll = (35.9623, -83.9172)
    start_ll = (35.9605, -83.9195, 20.0)
    goal_ll = (35.9680, -83.9105, 25.0)
    del data["radars"][1]["position"]
    data["radars"][1]["latlon"] = list(radar_ll)
    del data["mission"]["start"], data["mission"]["goal"]
    data["mission"]["start_latlon"] = list(start_ll)
    data["mission"]["goal_latlon"] = list(goal_ll)
    scn = Scenario.from_dict(data)
    assert scn.geo is not None and scn.geo.origin == ORIGIN
    np.testing.assert_allclose(scn.radars[1].position, _closed_form_xy(*radar_ll), atol=0.01)
    np.testing.assert_allclose(scn.mission.start[:2], _closed_form_xy(*start_ll[:2]), atol=0.01)
    np.testing.assert_allclose(scn.mission.goal[:2], _closed_form_xy(*goal_ll[:2]), atol=0.01)
    assert scn.mission.start[2] == 20.0 and scn.mission.goal[2] == 25.0  # AGL unchanged
    assert scn.radars[1].latlon == radar_ll  # kept as a record
    # ~ 111 km per degree of latitude, ~ 90 km per degree of longitude here: a sanity scale
    assert 200.0 < scn.radars[1].position[0] < 300.0 and 200.0 < scn.radars[1].position[1] < 400.0
    # a dump (both forms, consistent) re-validates to the same scenario
    again = scn.with_updates(sim={"plant_dt": 0.005})
    assert again.radars[1].position == scn.radars[1].position and again.mission.start == scn.mission.start


def test_a_plain_scenario_is_unchanged_by_the_geo_table() -> None:
    plain = Scenario.from_dict(_ridge(geo=False))
    placed = Scenario.from_dict(_ridge(geo=True))
    assert plain.geo is None
    assert placed.model_dump(exclude={"geo"}) == plain.model_dump(exclude={"geo"})


def _no_geo(key: str, value: list[float]) -> Any:
    def edit(d: dict[str, Any]) -> None:
        d.pop("geo")
        (d["radars"][0] if key == "latlon" else d["mission"]).update({key: value})

    return edit


R0 = "radars[0].latlon"


@pytest.mark.parametrize(
    ("edit", "field", "words"),
    [
        (_no_geo("latlon", [35.96, -83.92]), R0, "[geo]"),
        (_no_geo("goal_latlon", [35.96, -83.92, 5.0]), "mission.goal_latlon", "[geo]"),
        (lambda d: d["geo"].update(origin=[90.0, 0.0, 0.0]), "geo.origin[0]", "less than 90"),
        (lambda d: d["geo"].update(origin=[10.0, 181.0, 0.0]), "geo.origin[1]", "180"),
        (lambda d: d["geo"].update(origin=[10.0, 1.0]), "geo.origin", "too few"),
        (lambda d: d["geo"].update(extra=1), "geo.extra", "unknown key"),
        (lambda d: d["radars"][0].update(latlon=[91.0, 0.0]), R0, "[-90, 90]"),
        (lambda d: d["radars"][0].update(latlon=[35.0, -83.0, 1.0]), R0, "[lat, lon]"),
        (lambda d: d["radars"][0].update(latlon=[35.97, -83.92]), R0, "not both"),
        (lambda d: d["radars"][0].update(latlon=[-35.96, 96.08]), R0, "from the [geo] origin"),
        (lambda d: d["mission"].update(start_latlon=[35.9, -83.9, 2.0]), "mission.start_latlon", "not both"),
    ],
)  # fmt: skip
def test_geo_refusals_name_the_key(edit: Any, field: str, words: str) -> None:
    data = copy.deepcopy(_ridge())
    if field == R0 and "not both" not in words:
        del data["radars"][0]["position"]
    edit(data)
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data)
    assert info.value.field == field, str(info.value)
    assert words in info.value.message, str(info.value)


def test_negative_agl_in_start_latlon_is_refused_naming_it() -> None:
    data = _ridge()
    del data["mission"]["start"]
    data["mission"]["start_latlon"] = [35.9605, -83.9195, -1.0]
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data)
    assert info.value.field == "mission.start_latlon", str(info.value)
    assert "above ground level" in info.value.message
