"""The controller registry: each name maps to its factory and the schema of the settings it reads.

A leaf of the control layer (the controller modules import it to register themselves; the package's
``__init__`` loads the built-in controllers and validates through it), so registering never makes an import
cycle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from radarfly.interfaces import Controller
from radarfly.vehicle import VehicleParams

ControllerFactory = Callable[[VehicleParams, Any, dict[str, Any]], Controller]


@dataclass(frozen=True)
class ControllerSettings:
    """The schema of the ``[controller]`` table as one controller reads it.

    ``check(table, params)`` validates the whole table for this controller - the common keys of
    :mod:`radarfly.control.config`, the controller's own sub-tables and ``cbf`` - with the controller's
    own config classes, raising :class:`~radarfly.errors.ScenarioError` whose field is the full path
    (``controller.mpc.horizon``). It must not build the controller (no solver set-up, no world).
    """

    tables: tuple[str, ...]
    """The ``[controller.<sub>]`` tables this controller owns (``cbf`` is everyone's and is not listed)."""
    check: Callable[[dict[str, Any], VehicleParams], None]
    """Validator of the whole ``[controller]`` table (the ``name`` key included)."""


@dataclass(frozen=True)
class Registration:
    """One registered controller."""

    factory: ControllerFactory
    """``factory(params, world, config) -> Controller``."""
    settings: ControllerSettings | None
    """Its settings' schema; None: the controller validates its table itself, at construction."""


REGISTRY: dict[str, Registration] = {}
"""Every registered controller by name (filled by :func:`register_controller`)."""


def register_controller(
    name: str, factory: ControllerFactory, settings: ControllerSettings | None = None
) -> None:
    """Register ``factory(params, world, config) -> Controller`` under ``name``, with its settings' schema.

    ``settings`` lets ``load_scenario`` / ``radarfly check`` / ``make_controller`` validate a scenario's
    ``[controller]`` table before any flight (see :func:`radarfly.control.validate_controller_config`).
    A controller registered without one is handed its table unchecked and validates it itself.
    """
    REGISTRY[name] = Registration(factory, settings)


def owned_tables() -> dict[str, str]:
    """``{sub-table: owning controller}`` over every registered schema."""
    return {table: name for name, reg in REGISTRY.items() if reg.settings for table in reg.settings.tables}
