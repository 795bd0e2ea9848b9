"""Scenarios as the page sends them: JSON in, validated by the scenario's own schema, TOML out; worlds cached.

The page holds the scenario it edits and sends it whole with every request (the server keeps no per-tab
state: two tabs cannot corrupt each other). Each request's scenario is validated by
:meth:`radarfly.scenario.Scenario.from_dict` exactly as a file would be, so an edit the schema refuses comes
back as that :class:`~radarfly.ScenarioError` (its field and its words) and the page keeps its last valid
state. The worlds built from the scenarios are cached by content (a drag of the goal reuses the world and
its line-of-sight tables; a moved radar rebuilds only what changed, the other tables come from the disk
cache).
"""

from __future__ import annotations

import hashlib
import json
import threading
import tomllib
from collections import OrderedDict
from pathlib import Path
from typing import TYPE_CHECKING, Any

from radarfly.errors import ScenarioError

if TYPE_CHECKING:
    from radarfly.scenario import Scenario
    from radarfly.world import World

#: Most radars a scenario sent to the page's server may have (a larger one is refused with a message).
MAX_RADARS = 500
#: Worlds kept in memory (least recently used dropped first).
WORLD_CACHE_SIZE = 8
#: Keys resolved at load into local positions: dropped when the page sends a scenario back, so a moved
#: radar's ``position`` is not contradicted by its old ``latlon``.
_LATLON_KEYS = {"mission": ("start_latlon", "goal_latlon"), "radars": ("latlon",)}


class Folders:
    """The two folders the server may touch: the scenario's (read) and the output folder (write)."""

    def __init__(self, scenario_dir: Path, out_dir: Path) -> None:
        self.scenario_dir = scenario_dir.resolve()
        self.out_dir = out_dir.resolve()

    def readable(self, path: Path) -> bool:
        """Whether ``path`` lies in the scenario's folder or the output folder."""
        p = path.resolve()
        return any(p == d or d in p.parents for d in (self.scenario_dir, self.out_dir))


def scenario_json(scn: Scenario) -> dict[str, Any]:
    """The scenario as the page holds it: its validated fields (defaults filled), JSON types, no None."""
    data: dict[str, Any] = scn.model_dump(mode="json", exclude_none=True)
    for section, keys in _LATLON_KEYS.items():
        items = data.get(section)
        for item in items if isinstance(items, list) else [items] if isinstance(items, dict) else []:
            for k in keys:
                item.pop(k, None)
    return data


def parse_scenario(data: object, folders: Folders) -> Scenario:
    """Validate a scenario the page sent (a dict) with the scenario's schema.

    Raises
    ------
    ScenarioError
        Naming the field, in the schema's words; also for more than :data:`MAX_RADARS` radars and for a
        terrain file outside the scenario's and the output folders.
    """
    from radarfly.scenario import Scenario

    if not isinstance(data, dict):
        raise ScenarioError("<root>", f"expected a table, got {type(data).__name__}")
    radars = data.get("radars")
    if isinstance(radars, list) and len(radars) > MAX_RADARS:
        raise ScenarioError("radars", f"{len(radars)} radars; the planner page takes at most {MAX_RADARS}")
    terrain = data.get("terrain")
    if isinstance(terrain, dict) and isinstance(terrain.get("file"), str):
        path = Path(terrain["file"])
        path = path if path.is_absolute() else folders.scenario_dir / path
        if not folders.readable(path):
            raise ScenarioError("terrain.file", "outside the scenario's folder and the output folder")
    return Scenario.from_dict(data, base_dir=folders.scenario_dir)


def parse_toml(text: str, folders: Folders) -> Scenario:
    """Validate an uploaded TOML document as a scenario (its relative paths: the scenario's folder)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("<file>", f"not valid TOML ({exc})") from None
    return parse_scenario(data, folders)


def _plain(value: object) -> object:
    """TOML has no null: drop None, recursively (a missing key means the default)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value if v is not None]
    return value


def scenario_toml(scn: Scenario) -> str:
    """The scenario as a TOML document that :func:`radarfly.load_scenario` loads to the same scenario."""
    import tomli_w

    data = {k: _plain(v) for k, v in scenario_json(scn).items() if v is not None}
    controller = data.get("controller")
    if isinstance(controller, dict) and not any(k != "name" for k in controller):
        pass  # the controller table keeps its name only
    head = f"# {scn.name}: saved by the radarfly planner page\n"
    return head + tomli_w.dumps(data)


def content_key(*parts: object) -> str:
    """A stable digest of JSON-able parts (the cache keys)."""
    text = json.dumps(parts, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def world_key(scn: Scenario) -> str:
    """What a world depends on: terrain, radars, bounds, the vehicle's cross-section and the globe."""
    d = scenario_json(scn)
    return content_key(d["world"], d["terrain"], d["radars"], d.get("vehicle", {}).get("rcs"), d.get("geo"))


class WorldCache:
    """Worlds by :func:`world_key`, least recently used dropped; built once per key even from two threads."""

    def __init__(self, size: int = WORLD_CACHE_SIZE) -> None:
        self.size = size
        self._worlds: OrderedDict[str, World] = OrderedDict()
        self._lock = threading.Lock()
        self._building: dict[str, threading.Lock] = {}

    def get(self, scn: Scenario) -> World:
        """The world of ``scn`` (built and its tables prepared on first use)."""
        from radarfly.world import World

        key = world_key(scn)
        with self._lock:
            if key in self._worlds:
                self._worlds.move_to_end(key)
                return self._worlds[key]
            gate = self._building.setdefault(key, threading.Lock())
        with gate:
            with self._lock:
                if key in self._worlds:
                    return self._worlds[key]
            world = World.from_scenario(scn)
            world.prepare_tables(extra=float(scn.mission.margin), workers=1)
            with self._lock:
                self._worlds[key] = world
                self._building.pop(key, None)
                while len(self._worlds) > self.size:
                    self._worlds.popitem(last=False)
            return world


__all__ = [
    "MAX_RADARS",
    "Folders",
    "WorldCache",
    "content_key",
    "parse_scenario",
    "parse_toml",
    "scenario_json",
    "scenario_toml",
    "world_key",
]
