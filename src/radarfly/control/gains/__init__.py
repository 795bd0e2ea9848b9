"""Shipped gain presets: ``[controller] gains = "<preset>"`` selects a stored ``[controller]`` table.

Each preset is one TOML file per controller in this package, ``<preset>-<controller>.toml``, holding a
``[controller]`` table exactly as ``radarfly tune --out`` writes it (the ``tuned`` preset is that output for
the cascade, ``pid`` and ``lqr``: ratios to each controller's derived design, resolved by
:mod:`radarfly.control.gains.relative` and :class:`radarfly.control.config.BaselineConfig`, so the design's
lag derating and airframe scaling apply on top). :func:`resolve_gains` expands the key for the controller
being built: the preset's sub-tables first, the scenario's own keys on top (an explicit key always wins),
and the merged table is then checked by the controller's settings schema like any other. One scenario with
``gains = "tuned"`` flown by every controller (``radarfly compare``) gives each its own tuned gains.

A leaf of the control layer (standard library only), so :mod:`radarfly.control` imports it without a cycle
(its submodule ``relative`` is not: it imports the cascade's design rule, and nothing here imports it).
"""

from __future__ import annotations

import tomllib
from importlib import resources
from typing import Any

from radarfly.errors import ScenarioError

#: The key of the ``[controller]`` table that selects a preset.
GAINS_KEY = "gains"
#: The value that selects no preset: the gains derived from the airframe (the default).
DESIGN = "design"


def available_gain_presets() -> dict[str, list[str]]:
    """``{preset: [controllers it has gains for]}`` over the shipped files."""
    out: dict[str, list[str]] = {}
    for item in resources.files(__name__).iterdir():
        name = item.name
        if name.endswith(".toml") and "-" in name:
            preset, controller = name[: -len(".toml")].split("-", 1)
            out.setdefault(preset, []).append(controller)
    return {k: sorted(v) for k, v in sorted(out.items())}


def gain_preset(preset: str, controller: str) -> dict[str, Any]:
    """The stored ``[controller]`` table of ``preset`` for ``controller`` (without ``name``).

    Raises ``ScenarioError("controller.gains")`` for an unknown preset or one without gains for it.
    """
    have = available_gain_presets()
    if not isinstance(preset, str) or preset not in have:
        raise ScenarioError(
            f"controller.{GAINS_KEY}",
            f"unknown gain preset {preset!r}; expected {DESIGN!r} or one of {sorted(have)}",
        )
    if controller not in have[preset]:
        raise ScenarioError(
            f"controller.{GAINS_KEY}",
            f"preset {preset!r} has no gains for {controller!r}; it has {have[preset]}",
        )
    text = resources.files(__name__).joinpath(f"{preset}-{controller}.toml").read_text(encoding="utf-8")
    table = dict(tomllib.loads(text).get("controller", {}))
    table.pop("name", None)
    return table


def merge_tables(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``top``'s keys on top; sub-tables present in both are merged key by key."""
    out = dict(base)
    for key, value in top.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = {**out[key], **value}
        else:
            out[key] = value
    return out


def resolve_gains(controller: str, table: dict[str, Any]) -> dict[str, Any]:
    """``table`` with its ``gains`` key expanded for ``controller`` (unchanged without the key)."""
    if GAINS_KEY not in table:
        return table
    rest = {k: v for k, v in table.items() if k != GAINS_KEY}
    if table[GAINS_KEY] == DESIGN:
        return rest
    return merge_tables(gain_preset(table[GAINS_KEY], controller), rest)


__all__ = ["DESIGN", "GAINS_KEY", "available_gain_presets", "gain_preset", "merge_tables", "resolve_gains"]
