"""The benchmarks' disturbed flights: every disturbance on, in one place.

Imported by ``batch.py``, ``_speed_worker.py`` and ``control_step.py`` (the worker also runs against an
older tree, so this module uses only the scenario API that every version has). The tests keep their own
copy in ``tests/disturbances.py``: the test suite does not import the benchmarks.
"""

from __future__ import annotations

#: Every disturbance on: wind through drag, gusts, a constant force, a mismatched plant (mass and inertia
#: scaled), noise on every measured state.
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
