"""A fair comparison of controllers on one mission: the same plan, the same seeded disturbances.

The mission is planned once (``rf.plan``) and timed once (the planner's spline, ``Plan.trajectory``); every
controller then flies that same trajectory object with the same seed, so the disturbance and noise draws
are identical (:meth:`Comparison.check_same_plan` asserts it). Ablations fly the paper's cascade with one
part switched off:

* ``cbf``: no safety filter (``controller.cbf.enabled = false``) - does the CBF earn its keep? It also
  separates tracking from the filter: with the filter on, the reference is what the *planner* wanted and the
  filter may deliberately leave it.
* ``adaptation``: the IT-ASMC switching gain held fixed at ``K_max`` (``alpha = sigma = 0``) - a
  conventional integral-terminal SMC; does the adaptive law (30) earn its keep?

Every controller given a world flies through the same CBF safety filter (the baselines apply it to their
desired acceleration exactly as the cascade does), so with the filter on the rows differ in the tracking law
only. Whether each flight was filtered is read from the flight (``result.info["safety_filter"]``) and
stated in the tables; the ``cbf`` ablation (or :func:`without_cbf` for every controller) takes the filter
out, which separates tracking from the deviations the filter makes on purpose.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from radarfly.errors import ScenarioError
from radarfly.sim.metrics import EXTRA_METRIC_NAMES, METRIC_NAMES

if TYPE_CHECKING:
    from radarfly.interfaces import TrajectoryLike
    from radarfly.planning import Plan
    from radarfly.scenario import Scenario
    from radarfly.sim.flightlog import FlightResult
    from radarfly.world import World

#: Configuration overrides of each ablation of the paper's cascade.
ABLATIONS: dict[str, dict[str, Any]] = {
    "cbf": {"cbf": {"enabled": False}},
    "adaptation": {"position": {"alpha": 0.0, "sigma": 0.0}},
}

#: The "disturbed" condition of ``radarfly compare --disturbed`` and ``radarfly paper``: 3 m/s wind from the
#: west with 0.5 m/s gusts (tau 2 s) acting through linear drag 0.25 N s/m per axis, a plant 20 % heavier
#: than the controllers' model (inertia +20 %), and measurement noise of a good GNSS/INS (1 cm, 2 cm/s,
#: 0.1 deg, 0.3 deg/s, 1 sigma).
DISTURBED: dict[str, Any] = {
    "wind": (3.0, 0.0, 0.0),
    "gust_std": 0.5,
    "gust_tau": 2.0,
    "drag": (0.25, 0.25, 0.25),
    "mass_scale": 1.2,
    "inertia_scale": 1.2,
    "noise_pos_std": 0.01,
    "noise_vel_std": 0.02,
    "noise_att_std": 0.00175,
    "noise_rate_std": 0.005,
}

#: Metric columns of the comparison table, in order (binding names).
COLUMNS = METRIC_NAMES + EXTRA_METRIC_NAMES

#: ``progress(label)`` is called before each flight; it may return a ``(t, duration)`` flight callback.
ProgressHook = Callable[[str], "Callable[[float, float], None] | None"]


@dataclass
class Entry:
    """One row: a controller (or ablation) and its flight."""

    label: str
    """Row label, e.g. ``lpv-mpc-itasmc`` or ``lpv-mpc-itasmc -cbf``."""
    controller: str
    """Registered controller name."""
    config: dict[str, Any]
    """Controller configuration overrides."""
    result: FlightResult
    """The :class:`~radarfly.sim.flightlog.FlightResult`."""
    cbf: bool = False
    """The flight went through the CBF safety filter."""


@dataclass
class Comparison:
    """The outcome of :func:`compare`."""

    plan: Plan
    """The one plan every entry flew."""
    trajectory: TrajectoryLike
    """The one trajectory object every entry flew."""
    world: World | None
    scenario: Scenario | None = None
    seed: int = 0
    """The one seed of every flight (planner and disturbances)."""
    entries: list[Entry] = field(default_factory=list)

    def rows(self) -> list[dict[str, Any]]:
        """One dict per entry: label, status, CBF and every metric."""
        out = []
        for e in self.entries:
            row: dict[str, Any] = {"controller": e.label, "status": e.result.status, "cbf": e.cbf}
            row.update({k: e.result.metrics.get(k) for k in COLUMNS})
            out.append(row)
        return out

    def check_same_plan(self) -> None:
        """Raise ``AssertionError`` unless every entry flew this plan, this trajectory and this seed."""
        for e in self.entries:
            if e.result.info.get("plan") is not self.plan:
                raise AssertionError(f"{e.label} flew another plan")
            ref = e.result.reference
            while hasattr(ref, "old"):  # a replanned flight's stitched reference starts as the planned one
                ref = ref.old
            if ref is not self.trajectory:
                raise AssertionError(f"{e.label} flew another trajectory")
            if e.result.info.get("seed") != self.seed:
                raise AssertionError(f"{e.label} flew with seed {e.result.info.get('seed')}, not {self.seed}")

    def notes(self) -> list[str]:
        """Facts a reader of the table needs."""
        out = [
            f"every row flew the same plan ({len(self.plan.waypoints)} waypoints, {self.plan.length:.1f} m, "
            f"{self.plan.backend} seed {self.plan.seed}), the same trajectory "
            f"({self.trajectory.duration:.1f} s) "
            f"and the same seed ({self.seed}: identical disturbance and noise draws)"
        ]
        no_cbf = [e.label for e in self.entries if not e.cbf]
        with_cbf = [e.label for e in self.entries if e.cbf]
        if with_cbf:
            out.append(
                f"through the CBF safety filter: {', '.join(with_cbf)}; their tracking error includes the "
                "deviations the filter makes on purpose"
            )
        if no_cbf:
            out.append(
                f"without a CBF safety filter: {', '.join(no_cbf)} (only the plan keeps them out of "
                "coverage; their error is the tracking law's alone)"
            )
        if self.scenario is not None:
            from radarfly.sim.disturbance import disturbance_text

            d = self.scenario.disturbance
            out.append(
                "disturbance: none (the paper's nominal plant)"
                if d.is_nominal()
                else f"disturbance: {disturbance_text(d)}"
            )
        return out


def with_disturbance(scn: Scenario, disturbance: dict[str, Any] | None = None) -> Scenario:
    """``scn`` with its ``[disturbance]`` section replaced by ``disturbance`` (default: :data:`DISTURBED`)."""
    return scn.with_updates(disturbance=dict(DISTURBED if disturbance is None else disturbance))


def without_cbf(controllers: Sequence[str]) -> list[tuple[str, str, dict[str, Any]]]:
    """Entries ``(f"{name} -cbf", name, {"cbf": {"enabled": False}})``: each controller without the filter."""
    return [(f"{name} -cbf", name, dict(ABLATIONS["cbf"])) for name in controllers]


def parse_entries(
    controllers: Sequence[str], ablations: Sequence[str]
) -> list[tuple[str, str, dict[str, Any]]]:
    """(label, controller, config) for each controller and each ablation of the paper's cascade."""
    from radarfly.control import available_controllers

    known = available_controllers()
    out: list[tuple[str, str, dict[str, Any]]] = []
    if not controllers and not ablations:
        raise ScenarioError("--controllers", "name at least one controller")
    for name in controllers:
        if name not in known:
            raise ScenarioError("--controllers", f"unknown controller {name!r}; expected some of {known}")
        out.append((name, name, {}))
    for ab in ablations:
        if ab not in ABLATIONS:
            raise ScenarioError("--ablate", f"unknown ablation {ab!r}; expected some of {sorted(ABLATIONS)}")
        out.append((f"lpv-mpc-itasmc -{ab}", "lpv-mpc-itasmc", ABLATIONS[ab]))
    return out


def compare(
    scn: Scenario,
    controllers: Sequence[str] = ("lpv-mpc-itasmc", "pid", "lqr"),
    *,
    ablations: Sequence[str] = (),
    seed: int | None = None,
    plan: Plan | None = None,
    world: World | None = None,
    trajectory: TrajectoryLike | None = None,
    duration: float | None = None,
    progress: ProgressHook | None = None,
    entries: Sequence[tuple[str, str, dict[str, Any]]] | None = None,
) -> Comparison:
    """Plan once, then fly every controller (and ablation) on that plan with the same seed.

    Parameters
    ----------
    scn
        The scenario (its ``[disturbance]`` applies to every flight).
    controllers, ablations
        Registered names, and ablations of the cascade (:data:`ABLATIONS`).
    seed
        Planner and flight seed (None: ``scn.seed``).
    plan, world, trajectory
        Reuse a plan / world / trajectory made for ``scn`` (e.g. the same plan under another disturbance).
    duration
        Simulated time of each flight, s (None: the trajectory + ``sim.extra_time_s``).
    progress
        Called with each row's label before its flight; may return a ``progress(t, duration)`` callback.
    entries
        ``(label, controller, config)`` rows instead of ``controllers`` and ``ablations``.
    """
    from radarfly.pipeline import flew_with_cbf, fly_prepared, prepare_mission

    rows = list(entries) if entries is not None else parse_entries(controllers, ablations)
    prep = prepare_mission(
        scn, seed, world=world, plan=plan, trajectory=trajectory, duration=duration, mission=True
    )
    comp = Comparison(
        plan=prep.plan, trajectory=prep.trajectory, world=prep.world, scenario=scn, seed=prep.seed
    )
    for label, name, cfg in rows:
        hook = progress(label) if progress is not None else None
        result = fly_prepared(prep.with_config(cfg), name, progress=hook)
        comp.entries.append(Entry(label, name, cfg, result, cbf=flew_with_cbf(result)))
    comp.check_same_plan()
    return comp


def _fmt(v: object) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        from radarfly.sim.metrics import UNBOUNDED_M

        if v >= UNBOUNDED_M:
            return "none in sight"
        return f"{v:.4g}"
    if isinstance(v, list):  # a per-radar metric (detection_probability_per_radar)
        return " ".join(_fmt(x) for x in v)
    return "" if v is None else str(v)


def write_tables(comp: Comparison, out: Path) -> tuple[Path, Path]:
    """``comparison.md`` and ``comparison.csv`` in ``out`` (every metric, one row per entry)."""
    rows = comp.rows()
    cols = ["controller", "status", "cbf", *COLUMNS]
    md = out / "comparison.md"
    name = comp.scenario.name if comp.scenario is not None else "mission"
    lines = [f"# Comparison: {name}", ""]
    lines += [f"- {n}" for n in comp.notes()]
    lines += ["", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_fmt(r[c]) for c in cols) + " |" for r in rows]
    lines += [
        "",
        "Metric definitions: docs/control.md (section Metrics); `min_radar_margin_m` counts only radars "
        "in line of sight (`none in sight`: the vehicle stayed in terrain shadow the whole flight).",
    ]
    md.write_text("\n".join(lines) + "\n")
    path_csv = out / "comparison.csv"
    with path_csv.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({c: r[c] for c in cols})
    return md, path_csv


def overlay_figure(comp: Comparison, path: Path, *, title: str | None = None) -> Path:
    """Tracking error |p - p_ref| and radar margin of every entry against time, one figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), dpi=120, sharex=True)
    for i, e in enumerate(comp.entries):
        log = e.result.log
        if len(log) == 0:
            continue
        err = np.linalg.norm(log.pos - log.ref_pos, axis=1)
        style = "-" if e.cbf or e.controller != "lpv-mpc-itasmc" else "--"
        axes[0].plot(log.t, np.maximum(err, 1e-5), style, color=f"C{i}", label=e.label, lw=1.0)
        margin = np.where(np.isfinite(log.radar_margin), log.radar_margin, np.nan)
        axes[1].plot(log.t, margin, style, color=f"C{i}", label=e.label, lw=1.0)
    axes[0].set_ylabel("|p - p_ref| [m]")
    axes[0].set_yscale("log")
    axes[0].legend(fontsize=8)
    axes[0].grid(alpha=0.3, which="both")
    if comp.scenario is not None:
        axes[1].axhline(
            float(comp.scenario.mission.margin), color="k", ls="--", lw=0.8, label="mission margin"
        )
    axes[1].axhline(0.0, color="r", ls=":", lw=0.8)
    axes[1].set_ylabel("radar margin [m]\n(radars in sight)")
    axes[1].set_xlabel("t [s]")
    axes[1].grid(alpha=0.3)
    axes[0].set_title(title or "tracking error and radar margin: same plan, same seeded disturbances")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


__all__ = [
    "ABLATIONS",
    "COLUMNS",
    "DISTURBED",
    "Comparison",
    "Entry",
    "compare",
    "overlay_figure",
    "parse_entries",
    "with_disturbance",
    "without_cbf",
    "write_tables",
]
