"""What ``radarfly paper`` flies: the layouts, the controllers, the conditions and the quick mode."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from radarfly.campaign.compare import DISTURBED, without_cbf


@dataclass(frozen=True)
class Layout:
    """A radar layout of the experiment."""

    name: str
    """Label (and the scenario file's stem)."""
    file: str
    """Scenario file name in the scenarios folder."""
    description: str
    """One line for the results."""


#: The layouts flown.
LAYOUTS = (
    Layout("ridge", "ridge.toml", "DESIGN.md's world: three hills, five radars, 1 km x 1 km"),
    Layout(
        "shadow",
        "shadow.toml",
        "a 1 km corridor whose only way through is radar R1's terrain shadow, inside its range",
    ),
    Layout("jacksboro", "jacksboro.toml", "real terrain (USGS DEM, Jacksboro fault), four radars, 3.2 km"),
)
#: Controllers flown, the paper's first.
CONTROLLERS = ("lpv-mpc-itasmc", "pid", "lqr")
#: The paper's controller.
CASCADE = "lpv-mpc-itasmc"
#: The two conditions of every layout: the paper's plant and :data:`radarfly.campaign.compare.DISTURBED`.
CONDITIONS = ("nominal", "disturbed")
#: Each disturbance of :data:`DISTURBED` alone (sensitivity run, tracking only, on ``ridge``).
SENSITIVITY: dict[str, dict[str, Any]] = {
    "wind 3 m/s (drag)": {"wind": DISTURBED["wind"], "drag": DISTURBED["drag"]},
    "gusts 0.5 m/s (drag)": {
        "gust_std": DISTURBED["gust_std"],
        "gust_tau": DISTURBED["gust_tau"],
        "drag": DISTURBED["drag"],
    },
    "+20 % mass": {"mass_scale": DISTURBED["mass_scale"]},
    "+20 % inertia": {"inertia_scale": DISTURBED["inertia_scale"]},
    "sensor noise": {k: v for k, v in DISTURBED.items() if k.startswith("noise")},
    "wind + 20 % mass": {
        "wind": DISTURBED["wind"],
        "drag": DISTURBED["drag"],
        "mass_scale": DISTURBED["mass_scale"],
    },
    "all (disturbed)": dict(DISTURBED),
}
#: Sensitivity rows that combine disturbances (the others apply one).
COMBINED = ("wind + 20 % mass", "all (disturbed)")
#: The layout of the sensitivity run.
SENSITIVITY_LAYOUT = "ridge"
#: Simulated seconds of each flight in ``--quick`` mode.
QUICK_DURATION_S = 8.0
#: Sensitivity rows of the quick mode.
QUICK_SENSITIVITY = ("wind 3 m/s (drag)", "all (disturbed)")
#: Distance to a constraint under which a CBF-active step is attributed to it (``FlightRecord.cbf_near``), m.
NEAR_M = 10.0


#: The paper-rate variant of the tracking evaluation (:mod:`radarfly.experiments.tuned`): every controller
#: at the teaching example's rates (``preset = "paper"``: attitude 10 Hz, position 2.5 Hz) and at one
#: position bandwidth, :func:`paper_rate_bandwidth`.
PAPER_RATE_VARIANT = "paper rate"


def paper_rate_bandwidth(params: Any) -> float:
    """The position bandwidth of the paper-rate variant, rad/s: the rates' own (``design_bandwidths``).

    At 2.5 Hz the hold-delay rule binds: 0.5 rad/s on the reference airframe. PID and LQR take it by default;
    the cascade is given it too (its ``paper`` preset otherwise flies the teaching example's poles -1, -2,
    sqrt(2) rad/s, which made the comparison unequal: 1.41 against 0.5 rad/s).
    """
    from radarfly.control.config import CommonConfig, design_bandwidths

    return design_bandwidths(params, CommonConfig.from_dict({"preset": "paper"}, params)).position


def paper_rate_tables(params: Any) -> dict[str, dict[str, Any]]:
    """``controller -> [controller] table`` of the paper-rate variant (equal position bandwidths)."""
    w = paper_rate_bandwidth(params)
    return {
        CASCADE: {"preset": "paper", "position": {"bandwidth": w}},
        "pid": {"preset": "paper", "pid": {"bandwidth_position": w}},
        "lqr": {"preset": "paper", "lqr": {"bandwidth_position": w}},
    }


def entries() -> list[tuple[str, str, dict[str, Any]]]:
    """``(label, controller, config)`` of every flight of a condition.

    Each controller through the CBF, then each with the filter off (label ``"<name> -cbf"``).
    """
    rows: list[tuple[str, str, dict[str, Any]]] = [(name, name, {}) for name in CONTROLLERS]
    return rows + without_cbf(CONTROLLERS)


__all__ = [
    "CASCADE",
    "COMBINED",
    "CONDITIONS",
    "CONTROLLERS",
    "LAYOUTS",
    "NEAR_M",
    "PAPER_RATE_VARIANT",
    "QUICK_DURATION_S",
    "QUICK_SENSITIVITY",
    "SENSITIVITY",
    "SENSITIVITY_LAYOUT",
    "Layout",
    "entries",
    "paper_rate_bandwidth",
    "paper_rate_tables",
]
