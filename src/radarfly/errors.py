"""Typed errors of radarfly: every user-facing failure is one of these, never a bare exception."""

from __future__ import annotations


class RadarflyError(Exception):
    """Base class of radarfly's own errors."""


class ScenarioError(RadarflyError, ValueError):
    """A scenario file (or a value derived from it) is invalid.

    Parameters
    ----------
    field
        Dotted path of the offending field, e.g. ``"radars[2].range"`` or ``"terrain.file"``.
    message
        What was expected, e.g. ``"must be a finite number > 0, got -5.0"``.
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


class PlanningError(RadarflyError):
    """The planner found no valid path within its budget; ``reason`` says why."""

    def __init__(self, reason: str, *, partial: object | None = None) -> None:
        self.reason = reason
        self.partial = partial
        super().__init__(reason)


class FlightError(RadarflyError):
    """A flight could not start (bad controller name, incompatible configuration)."""
