"""Controllers: the paper's cascade (FL + IT-ASMC -> CBF -> LPV-MPC) and the PID / LQR baselines.

``make_controller(name, params, world=None, config=None)`` builds a registered controller. A new
controller is one module and one :func:`register_controller` call.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from radarfly.interfaces import Command, Controller, Reference
from radarfly.errors import ScenarioError
from radarfly.vehicle import VehicleParams

ControllerFactory = Callable[[VehicleParams, Any, dict[str, Any]], Controller]
_REGISTRY: dict[str, ControllerFactory] = {}


def register_controller(name: str, factory: ControllerFactory) -> None:
    """Register ``factory(params, world, config) -> Controller`` under ``name``."""
    _REGISTRY[name] = factory


def available_controllers() -> list[str]:
    """Names accepted by :func:`make_controller`."""
    _load_builtin()
    return sorted(_REGISTRY)


def make_controller(
    name: str,
    params: VehicleParams | None = None,
    world: Any = None,
    config: dict[str, Any] | None = None,
) -> Controller:
    """Build the controller ``name`` for the vehicle ``params``.

    Parameters
    ----------
    name
        ``"lpv-mpc-itasmc"``, ``"pid"``, ``"lqr"`` or any registered name.
    params
        The controller's model of the vehicle (None: the reference airframe).
    world
        A :class:`radarfly.World` for the CBF safety filter; None: no filter.
    config
        The scenario's ``[controller]`` table as a dict (None: defaults).
    """
    _load_builtin()
    if name not in _REGISTRY:
        raise ScenarioError(
            "controller.name", f"unknown controller {name!r}; expected one of {sorted(_REGISTRY)}"
        )
    return _REGISTRY[name](params or VehicleParams(), world, dict(config or {}))


_BUILTIN_LOADED = False


def _load_builtin() -> None:
    # Imported here, not at module import, so the registry fills itself on first use.
    global _BUILTIN_LOADED
    if _BUILTIN_LOADED:
        return
    from radarfly.control import baselines, cascade  # noqa: F401  (registration side effects)

    _BUILTIN_LOADED = True


__all__ = [
    "Command",
    "Controller",
    "Reference",
    "available_controllers",
    "make_controller",
    "register_controller",
]
