"""Bundled airframes: the field values of :class:`radarfly.vehicle.VehicleParams` for each preset.

Plain data (no import of the vehicle module, so no import cycle): ``VehicleParams.preset(name)`` and the
scenario's ``vehicle.preset`` read :data:`PRESETS`. Each value's publication is listed in docs/model.md,
section "Presets"; a field a preset leaves out takes the reference airframe's value only where the
source gives none and the field is a modelling choice (``g``, ``input_delay``).
"""

from __future__ import annotations

#: name -> the VehicleParams fields that the preset sets.
PRESETS: dict[str, dict[str, float | str]] = {
    # The teaching example's airframe (DESIGN.md "The reference airframe"): the defaults of VehicleParams.
    "reference": {},
    # Crazyflie 2.x (about 30 g, x frame): inertia from Landry (2015), rotor coefficients and speed range
    # after Foerster (2015), motor time constant as used by RotorPy (Folk et al. 2023).
    "crazyflie2": {
        "mass": 0.030,
        "Ixx": 1.43e-5,
        "Iyy": 1.43e-5,
        "Izz": 2.89e-5,
        "ct": 2.3e-8,
        "cq": 7.8e-10,
        "arm": 0.043,
        "rotor_inertia": 0.0,
        "omega_min": 0.0,
        "omega_max": 2500.0,
        "motor_tau": 0.072,
        "frame": "x",
    },
    # AscTec Hummingbird (0.5 kg, + frame): the values of RotorPy's hummingbird parameters (Folk et al.
    # 2023), whose rotor coefficients are the ct 5.57e-6, cq 1.36e-7 at 0-1500 rad/s.
    "hummingbird": {
        "mass": 0.500,
        "Ixx": 3.65e-3,
        "Iyy": 3.68e-3,
        "Izz": 7.03e-3,
        "ct": 5.57e-6,
        "cq": 1.36e-7,
        "arm": 0.17,
        "rotor_inertia": 0.0,
        "omega_min": 0.0,
        "omega_max": 1500.0,
        "motor_tau": 0.005,
        "frame": "+",
    },
    # DJI F450-class (1.5 kg, x frame): Quan (2017), "Introduction to Multicopter Design and Control",
    # its 450 mm / 1.5 kg DJI model (FlyEval): rotor speed C_R sigma + w_b over throttle sigma in [0, 1].
    "f450": {
        "mass": 1.5,
        "Ixx": 1.745e-2,
        "Iyy": 1.745e-2,
        "Izz": 3.175e-2,
        "ct": 1.105e-5,
        "cq": 1.489e-7,
        "arm": 0.255,
        "rotor_inertia": 9.90e-5,
        "omega_min": 324.68,
        "omega_max": 646.53 + 324.68,
        "motor_tau": 0.0136,
        "frame": "x",
    },
}

PRESET_NAMES: tuple[str, ...] = tuple(PRESETS)


def preset_fields(name: str) -> dict[str, float | str]:
    """The fields of preset ``name`` (a copy); ValueError naming the known presets otherwise."""
    try:
        return dict(PRESETS[name])
    except KeyError:
        raise ValueError(f"unknown airframe preset {name!r}; known: {', '.join(PRESET_NAMES)}") from None
