"""Controllers: the paper's cascade (FL + IT-ASMC -> CBF -> LPV-MPC) and the PID / LQR baselines.

``make_controller(name, params, world=None, config=None)`` builds a registered controller. A new
controller is one module and one :func:`register_controller` call, which may carry the schema of the
settings it reads (:class:`ControllerSettings`); :func:`validate_controller_config` checks a scenario's
``[controller]`` table against it before any flight (``load_scenario``, ``radarfly check`` and
``make_controller`` all do).

Which controller validates which table: a scenario's ``[controller]`` table is flown by every controller
(``radarfly compare`` and the paper's experiments fly one scenario with each), so every controller accepts
the common keys, ``cbf`` and the sub-tables of every registered controller; the named controller checks
the common keys, ``cbf`` and its own sub-tables, and each other sub-table present is checked by the
schema of the controller that owns it (``[controller.mpc]`` by the cascade's, also when flying ``pid``).
A sub-table no registered controller owns is an unknown key.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from radarfly.control.gains import resolve_gains
from radarfly.control.gains.relative import resolve_relative
from radarfly.control.registry import (
    REGISTRY,
    ControllerFactory,
    ControllerSettings,
    Registration,
    owned_tables,
    register_controller,
)
from radarfly.errors import ScenarioError
from radarfly.interfaces import Command, Controller, Reference
from radarfly.vehicle import VehicleParams

if TYPE_CHECKING:
    from radarfly.world.world import World


def available_controllers() -> list[str]:
    """Names accepted by :func:`make_controller`."""
    _load_builtin()
    return sorted(REGISTRY)


def _lookup(name: str) -> Registration:
    _load_builtin()
    if name not in REGISTRY:
        raise ScenarioError(
            "controller.name", f"unknown controller {name!r}; expected one of {sorted(REGISTRY)}"
        )
    return REGISTRY[name]


def validate_controller_config(
    name: str, config: dict[str, Any] | None = None, params: VehicleParams | None = None
) -> None:
    """Check the ``[controller]`` table ``config`` for flying the controller ``name`` on ``params``.

    The named controller's schema checks the common keys, ``cbf`` and its sub-tables (unknown keys
    included); every other registered controller's sub-table present is checked by its owner's schema
    (see the module docstring). Nothing is built.

    Raises
    ------
    ScenarioError
        Field ``controller.name`` for an unknown controller, else the full path of the offending key
        (``controller.mpc.horizon``).
    """
    reg = _lookup(name)
    params = params or VehicleParams()
    # `gains = "<preset>"` expanded, the cascade's ratios to its design resolved (control/gains)
    table = resolve_relative(resolve_gains(name, dict(config or {})), params)
    checked = set()
    if reg.settings is not None:
        reg.settings.check(table, params)
        checked.add(name)
    owners = owned_tables()
    for key in table:
        owner = owners.get(key)
        if owner is not None and owner not in checked:
            settings = REGISTRY[owner].settings
            assert settings is not None  # owned_tables lists schemas only
            settings.check(table, params)
            checked.add(owner)


def make_controller(
    name: str,
    params: VehicleParams | None = None,
    world: World | None = None,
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
        The scenario's ``[controller]`` table as a dict (None: defaults), validated first
        (:func:`validate_controller_config`).
    """
    reg = _lookup(name)
    params = params or VehicleParams()
    # `gains = "<preset>"` expanded, the cascade's ratios to its design resolved (control/gains)
    table = resolve_relative(resolve_gains(name, dict(config or {})), params)
    validate_controller_config(name, table, params)
    return reg.factory(params, world, table)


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
    "ControllerFactory",
    "ControllerSettings",
    "Reference",
    "available_controllers",
    "make_controller",
    "register_controller",
    "validate_controller_config",
]
