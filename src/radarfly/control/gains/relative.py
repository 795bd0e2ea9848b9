"""The cascade's relative position keys: ``position.bandwidth_scale`` and ``position.boundary_layer_scale``.

A tuned gain is stored as a ratio to the derived design, so the design's airframe scaling and its lag/delay
derating apply on top of it (``radarfly tune`` writes ratios; ``docs/control.md``, section 11). The
baselines read their ratios (``<table>.bandwidth_*_scale``) in their own schema
(:class:`radarfly.control.config.BaselineConfig`); the cascade's two are resolved here into the absolute keys
its schema reads, before any schema sees the table (:func:`radarfly.control.validate_controller_config` and
:func:`radarfly.control.make_controller` call :func:`resolve_relative` after the preset is expanded):

* ``bandwidth = bandwidth_scale x omega_design``, ``omega_design`` the bandwidth the cascade flies without a
  ``bandwidth`` key (:func:`radarfly.control.cascade.position_settings`: the derived one after
  :func:`radarfly.control.delay.lag_position_bandwidth`, or the ``paper`` preset's poles);
* ``boundary_layer = boundary_layer_scale x Phi_design(omega)`` (:meth:`ITASMCGains.design` at the bandwidth
  flown), the IT-ASMC's boundary-layer ratio.

An absolute key in the table wins over its ratio (the ratio is still checked). A ratio outside (0, 100] is a
``ScenarioError`` naming it; ``boundary_layer_scale`` with the ``pd`` law too (it has no boundary layer).
"""

from __future__ import annotations

from typing import Any

from radarfly.control.config import MAX_BANDWIDTH_SCALE, CommonConfig, number
from radarfly.errors import ScenarioError
from radarfly.vehicle import VehicleParams

#: The cascade's relative ``[controller.position]`` keys -> the absolute key each resolves into.
POSITION_SCALE_KEYS = {"bandwidth_scale": "bandwidth", "boundary_layer_scale": "boundary_layer"}


def resolve_relative(table: dict[str, Any], params: VehicleParams) -> dict[str, Any]:
    """``table`` with ``position.bandwidth_scale`` / ``boundary_layer_scale`` resolved (else unchanged)."""
    pos = table.get("position")
    if not isinstance(pos, dict) or not any(k in pos for k in POSITION_SCALE_KEYS):
        return table
    from radarfly.control.cascade import position_settings  # the cascade's own design rule
    from radarfly.control.position import ITASMCGains

    scales = {
        key: number(pos[key], f"position.{key}", lo=0.0, hi=MAX_BANDWIDTH_SCALE)
        for key in POSITION_SCALE_KEYS
        if key in pos
    }
    if "boundary_layer_scale" in scales and pos.get("law", "itasmc") == "pd":
        raise ScenarioError(
            "controller.position.boundary_layer_scale",
            "is an IT-ASMC gain; the 'pd' law has no boundary layer",
        )
    out = {k: v for k, v in pos.items() if k not in POSITION_SCALE_KEYS}
    if "bandwidth_scale" in scales and "bandwidth" not in out:
        bare = {k: v for k, v in out.items() if k != "boundary_layer"}
        common = CommonConfig.from_dict({**table, "position": bare}, params)
        out["bandwidth"] = scales["bandwidth_scale"] * position_settings(params, common)[1]
    if "boundary_layer_scale" in scales and "boundary_layer" not in out:
        bare = {k: v for k, v in out.items() if k != "boundary_layer"}
        common = CommonConfig.from_dict({**table, "position": bare}, params)
        omega = position_settings(params, common)[1]
        phi = ITASMCGains.design(omega, params, common.tilt_max, common.outer_dt).phi
        out["boundary_layer"] = scales["boundary_layer_scale"] * phi
    return {**table, "position": out}


__all__ = ["POSITION_SCALE_KEYS", "resolve_relative"]
