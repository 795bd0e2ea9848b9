"""The tests' disturbed flights: every disturbance on, one definition for every test module.

``from tests.disturbances import ALL_ON``; a test that needs a variant updates a copy
(``{**ALL_ON, "noise_att_std": 0.0}``). The benchmarks keep their own copy (``benchmarks/_disturbed.py``).
"""

from __future__ import annotations

#: Every disturbance on: wind, gusts, drag, a force, a mismatched plant, noise on every measured state.
ALL_ON = {
    "wind": [2.0, 0.5, 0.0],
    "drag": [0.2, 0.2, 0.3],
    "gust_std": 0.5,
    "gust_tau": 0.7,
    "force": [0.1, 0.0, -0.05],
    "mass_scale": 1.1,
    "inertia_scale": 0.9,
    "noise_pos_std": 0.01,
    "noise_vel_std": 0.02,
    "noise_att_std": 0.002,
    "noise_rate_std": 0.01,
}
