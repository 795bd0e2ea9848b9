"""The paper's figures 7-11 from a flight log, as PNG files (matplotlib, headless Agg backend).

* fig. 7, 8, 9: tracking of x, y, z (reference and flown, with the error on a second axis);
* fig. 10: attitude tracking (roll, pitch, yaw: the references the outer loop produced and the flown angles);
* fig. 11: the control inputs U1 (N) and U2, U3, U4 (N m) wanted by the controller.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from radarfly.sim.flightlog import FlightLog

#: File names of the figures, in the paper's numbering.
FIGURE_FILES = {
    7: "fig07_x_tracking.png",
    8: "fig08_y_tracking.png",
    9: "fig09_z_tracking.png",
    10: "fig10_attitude.png",
    11: "fig11_inputs.png",
}


def _axis_figure(log: FlightLog, axis: int, title: str, path: Path) -> None:
    import matplotlib.pyplot as plt

    name = "xyz"[axis]
    fig, (ax, ax_err) = plt.subplots(2, 1, figsize=(8, 5), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    ax.plot(log.t, log.ref_pos[:, axis], "k--", lw=1.2, label=f"{name} reference")
    ax.plot(log.t, log.pos[:, axis], "C0", lw=1.2, label=f"{name} flown")
    ax.set_ylabel(f"{name} [m]")
    ax.set_title(title)
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    ax_err.plot(log.t, 100.0 * (log.pos[:, axis] - log.ref_pos[:, axis]), "C3", lw=1.0)
    ax_err.set_ylabel("error [cm]")
    ax_err.set_xlabel("t [s]")
    ax_err.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _attitude_figure(log: FlightLog, title: str, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for i, (ax, name) in enumerate(zip(axes, ("roll phi", "pitch theta", "yaw psi"), strict=True)):
        ref = log.euler_ref[:, i]
        if np.any(np.isfinite(ref)):
            ax.plot(log.t, np.degrees(ref), "k--", lw=1.2, label="reference")
        ax.plot(log.t, np.degrees(log.euler[:, i]), "C0", lw=1.2, label="flown")
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best")
    axes[0].set_title(title)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _inputs_figure(log: FlightLog, title: str, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    axes[0].plot(log.t, log.thrust, "C0", lw=1.0)
    axes[0].set_ylabel("U1 [N]")
    for i in range(3):
        axes[i + 1].plot(log.t, log.moments[:, i], f"C{i + 1}", lw=1.0)
        axes[i + 1].set_ylabel(f"U{i + 2} [N m]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def flight_figures(log: FlightLog, out_dir: str | Path, *, label: str = "") -> list[Path]:
    """Write figures 7-11 of the paper for ``log`` into ``out_dir``; returns the PNG paths.

    Parameters
    ----------
    log
        A flight log (:class:`radarfly.sim.flightlog.FlightLog`).
    out_dir
        Folder (created if needed).
    label
        Prefix of the titles (e.g. the controller and trajectory).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    prefix = f"{label}: " if label else ""
    paths = {k: out / v for k, v in FIGURE_FILES.items()}
    for axis, num in ((0, 7), (1, 8), (2, 9)):
        _axis_figure(log, axis, f"{prefix}tracking in the {'xyz'[axis]}-axis (fig. {num})", paths[num])
    _attitude_figure(log, f"{prefix}attitude tracking (fig. 10)", paths[10])
    _inputs_figure(log, f"{prefix}control inputs U1-U4 (fig. 11)", paths[11])
    return list(paths.values())
