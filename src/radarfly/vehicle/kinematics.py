"""Z-Y-X Euler-angle kinematics: the one implementation of the Euler rates from the body rates.

The plant (:func:`radarfly.vehicle.derivative`), the LPV model of the MPC
(:func:`radarfly.control.mpc.model.rate_model_floats`) and the PID / LQR baselines all call
:func:`euler_rates_from_trig` (or :func:`euler_rates`, which computes the sines and cosines first), so the
three cannot drift apart. A bottom-layer module: it imports nothing of radarfly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def euler_rates_from_trig(
    sin_phi: float, cos_phi: float, sin_theta: float, cos_theta: float, p: float, q: float, r: float
) -> tuple[float, float, float]:
    """Euler rates (phi', theta', psi') in rad/s from the body rates (p, q, r) in rad/s, given the trig.

    ``phi' = p + (sin phi q + cos phi r) tan theta``, ``theta' = cos phi q - sin phi r``,
    ``psi' = (sin phi q + cos phi r) / cos theta``. ``cos_theta`` is used as given (the caller keeps it away
    from 0 if it needs to: the plant does not, the MPC's model clamps it at +-1e-6).
    """
    tan_theta = sin_theta / cos_theta
    yaw_part = sin_phi * q + cos_phi * r
    return p + yaw_part * tan_theta, cos_phi * q - sin_phi * r, yaw_part / cos_theta


def euler_rates(
    euler: Sequence[float] | np.ndarray, body_rates: Sequence[float] | np.ndarray
) -> tuple[float, float, float]:
    """Euler rates (phi', theta', psi') in rad/s at the attitude ``euler`` (phi, theta, psi) rad.

    :func:`euler_rates_from_trig` with the sines and cosines of ``euler``; ``body_rates`` (p, q, r) rad/s.
    """
    phi, theta = float(euler[0]), float(euler[1])
    p, q, r = float(body_rates[0]), float(body_rates[1]), float(body_rates[2])
    return euler_rates_from_trig(math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta), p, q, r)


__all__ = ["euler_rates", "euler_rates_from_trig"]
