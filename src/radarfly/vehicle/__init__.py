"""The vehicle: the quadrotor plant, its state, the airframe presets and the Z-Y-X Euler kinematics.

=====================  ================================================================================
:mod:`.plant`          :class:`VehicleParams`, the mixer, the Newton-Euler model, :class:`Quadrotor`
:mod:`.state`          :class:`QuadState` and :class:`ExternalInput` (plain data)
:mod:`.airframes`      the bundled presets' field values
:mod:`.kinematics`     the Euler rates from the body rates
=====================  ================================================================================
"""

from radarfly.vehicle.plant import (
    ROTOR_LAYOUT,
    G,
    Quadrotor,
    VehicleParams,
    derivative,
    mix,
    mixer_matrix,
    rk4_step,
    rotation_matrix,
    squared_speeds,
    unmix,
)
from radarfly.vehicle.state import ExternalInput, QuadState

__all__ = [
    "G",
    "ROTOR_LAYOUT",
    "ExternalInput",
    "QuadState",
    "Quadrotor",
    "VehicleParams",
    "derivative",
    "mix",
    "mixer_matrix",
    "rk4_step",
    "rotation_matrix",
    "squared_speeds",
    "unmix",
]
