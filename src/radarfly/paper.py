"""The experiment behind ``radarfly paper``: the paper's simulation section, made quantitative.

Three radar layouts (``ridge``: DESIGN.md's hills and five radars; ``shadow``: a corridor whose only way
through is a radar's terrain shadow; ``jacksboro``: a real USGS DEM with four radars on its ridge), each
planned once and flown by the three controllers (the paper's ``lpv-mpc-itasmc``, ``pid``, ``lqr``) under
two conditions - ``nominal`` (the paper's plant) and ``disturbed`` (:data:`radarfly.compare.DISTURBED`:
wind and gusts through drag, +20 % mass and inertia, sensor noise; several seeds) - each twice: through the
CBF safety filter (the mission as the paper flies it) and without it (the tracking law alone, so tracking is
not confused with the filter's deliberate deviations). A sensitivity run on ``ridge`` applies each
disturbance on its own. :func:`write_results` turns the records into ``docs/results.md`` and its figures.

Every flight of a layout flies the same plan object and the same trajectory object; every controller of a
condition and seed the same disturbance draws (:func:`radarfly.compare.compare` asserts both).
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import platform
import subprocess
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from radarfly.compare import ABLATIONS, DISTURBED, compare, with_disturbance
from radarfly.control.position import DISTURBANCE_BOUND_G
from radarfly.metrics import UNBOUNDED_M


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
#: The layout of the sensitivity run.
SENSITIVITY_LAYOUT = "ridge"
#: Simulated seconds of each flight in ``--quick`` mode.
QUICK_DURATION_S = 8.0
#: Sensitivity rows of the quick mode.
QUICK_SENSITIVITY = ("wind 3 m/s (drag)", "all (disturbed)")
#: Distance to a constraint under which a CBF-active step is attributed to it (``FlightRecord.cbf_near``), m.
NEAR_M = 10.0


class Feedback(Protocol):
    """What :func:`run_paper` reports progress to (``radarfly.commands._console.RunProgress`` is one)."""

    def planning(self, name: str, backend: str, budget_s: float) -> AbstractContextManager[None]:
        """Context around one planning call."""

    def flight(self, label: str) -> Callable[[float, float], None]:
        """Progress callback of one flight."""

    def overall(self, total: int, description: str) -> None:
        """Announce the number of flights."""

    def advance(self, detail: str = "") -> None:
        """One flight done."""


@dataclass
class FlightRecord:
    """One flight of the experiment (its log kept for seed 0, for the figures)."""

    layout: str
    condition: str
    """``nominal``, ``disturbed`` or a :data:`SENSITIVITY` key."""
    seed: int
    controller: str
    cbf: bool
    """Flown through the CBF safety filter."""
    status: str
    metrics: dict[str, Any]
    in_masked_coverage_s: float
    """Time spent inside some radar's coverage sphere while its line of sight was masked by terrain, s."""
    log: Any = None
    rmse_axes: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Position RMSE per axis (x, y, z), m."""
    cbf_near: dict[str, float] = field(default_factory=dict)
    """Of the steps the CBF was active, the share within :data:`NEAR_M` of the ceiling, a radar's coverage
    (beyond the mission margin) and the terrain (above the mission clearance); empty when never active."""


@dataclass
class LayoutRun:
    """A layout's scenario, world, plan and trajectory."""

    layout: Layout
    scenario: Any
    world: Any
    plan: Any
    trajectory: Any


@dataclass
class PaperRun:
    """Everything :func:`write_results` needs."""

    layouts: list[LayoutRun]
    records: list[FlightRecord]
    sensitivity: list[FlightRecord]
    quick: bool
    seeds: int
    duration_s: float | None
    wall_s: float = 0.0
    started: str = ""
    jobs: int = 1
    machine: str = ""

    def select(
        self,
        *,
        layout: str | None = None,
        condition: str | None = None,
        controller: str | None = None,
        cbf: bool | None = None,
        seed: int | None = None,
    ) -> list[FlightRecord]:
        """Return the records matching every given field."""
        out = []
        for r in self.records:
            if (
                (layout is None or r.layout == layout)
                and (condition is None or r.condition == condition)
                and (controller is None or r.controller == controller)
                and (cbf is None or r.cbf == cbf)
                and (seed is None or r.seed == seed)
            ):
                out.append(r)
        return out


def _entries() -> list[tuple[str, str, dict[str, Any]]]:
    rows: list[tuple[str, str, dict[str, Any]]] = [(name, name, {}) for name in CONTROLLERS]
    rows += [(f"{name} -cbf", name, dict(ABLATIONS["cbf"])) for name in CONTROLLERS]
    return rows


def _cbf_near(world: Any, scn: Any, log: Any) -> dict[str, float]:
    active = np.asarray(log.cbf_active, bool)
    n = int(active.sum())
    if n == 0:
        return {}
    pos = log.pos[active]
    ceiling = pos[:, 2] > float(world.bounds[2, 1]) - NEAR_M
    margin = np.asarray(log.radar_margin[active], float)
    radar = np.isfinite(margin) & (margin < float(scn.mission.margin) + NEAR_M)
    terrain = np.asarray(log.terrain_clearance[active], float) < float(scn.mission.clearance) + NEAR_M
    return {"ceiling": float(ceiling.mean()), "radar": float(radar.mean()), "terrain": float(terrain.mean())}


def _rmse_axes(log: Any) -> tuple[float, float, float]:
    if len(log) == 0:
        return (0.0, 0.0, 0.0)
    r = np.sqrt(np.mean((log.pos - log.ref_pos) ** 2, axis=0))
    return (float(r[0]), float(r[1]), float(r[2]))


def _masked_coverage_time(world: Any, log: Any) -> float:
    if len(log) == 0 or not world.radars:
        return 0.0
    inside = np.asarray(world.radar_margin(log.pos), float) < 0.0
    seen = np.asarray(world.visible(log.pos), bool)
    return float(np.count_nonzero((inside & ~seen).any(axis=-1)) * log.dt)


@dataclass(frozen=True)
class _Task:
    """One group of flights: a layout under one condition and seed, every entry (picklable for workers)."""

    layout: str
    condition: str
    seed: int
    scenario: Any
    plan: Any
    trajectory: Any
    duration: float | None
    entries: tuple[tuple[str, str, dict[str, Any]], ...]
    keep_logs: bool


def _fly_task(task: _Task, world: Any = None, feedback: Feedback | None = None) -> list[FlightRecord]:
    import radarfly as rf

    world = rf.World.from_scenario(task.scenario) if world is None else world

    def hook(label: str) -> Callable[[float, float], None] | None:
        return feedback.flight(f"{task.layout} {task.condition} s{task.seed} {label}") if feedback else None

    comp = compare(
        task.scenario,
        entries=task.entries,
        seed=task.seed,
        plan=task.plan,
        world=world,
        trajectory=task.trajectory,
        duration=task.duration,
        progress=hook,
    )
    out = []
    for e in comp.entries:
        r = e.result
        out.append(
            FlightRecord(
                task.layout,
                task.condition,
                task.seed,
                e.controller,
                e.cbf,
                r.status,
                dict(r.metrics),
                _masked_coverage_time(world, r.log),
                r.log if task.keep_logs else None,
                _rmse_axes(r.log),
                _cbf_near(world, task.scenario, r.log),
            )
        )
        if feedback is not None:
            feedback.advance(task.layout)
    return out


def run_paper(
    scenario_dir: str | Path = "scenarios",
    *,
    quick: bool = False,
    seeds: int = 3,
    jobs: int = 1,
    layouts: Sequence[Layout] = LAYOUTS,
    feedback: Feedback | None = None,
) -> PaperRun:
    """Plan each layout once and fly every controller, condition, seed and CBF setting on it.

    Parameters
    ----------
    scenario_dir
        Folder holding the layouts' scenario files.
    quick
        A reduced run for tests: flights cut to :data:`QUICK_DURATION_S`, one disturbed seed, two
        sensitivity rows.
    seeds
        Seeds of the disturbed condition (the nominal plant is deterministic: seed 0 only).
    jobs
        Worker processes (1: in this process; more make step times noisier: they share the CPU).
    layouts
        The layouts (default :data:`LAYOUTS`).
    feedback
        Progress display (planning, flights).
    """
    import radarfly as rf

    t0 = time.perf_counter()
    started = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    seeds = 1 if quick else max(1, int(seeds))
    duration = QUICK_DURATION_S if quick else None
    entries = tuple(_entries())
    folder = Path(scenario_dir)
    runs: list[LayoutRun] = []
    tasks: list[_Task] = []
    for lay in layouts:
        scn = rf.load_scenario(folder / lay.file)
        world = rf.World.from_scenario(scn)
        ctx = (
            feedback.planning(lay.name, scn.planner.backend, float(scn.planner.time_budget_s))
            if feedback
            else nullcontext()
        )
        with ctx:
            plan = rf.plan(scn, seed=scn.seed, world=world)
        traj = plan.trajectory(scn, world)
        runs.append(LayoutRun(lay, scn, world, plan, traj))
        tasks.append(_Task(lay.name, "nominal", 0, scn, plan, traj, duration, entries, True))
        disturbed = with_disturbance(scn)
        for s in range(seeds):
            tasks.append(_Task(lay.name, "disturbed", s, disturbed, plan, traj, duration, entries, s == 0))
    sens_names = QUICK_SENSITIVITY if quick else tuple(SENSITIVITY)
    sens_tasks = []
    base = next((r for r in runs if r.layout.name == SENSITIVITY_LAYOUT), runs[0])
    tracking_only = tuple(e for e in entries if e[0].endswith("-cbf"))
    for name in sens_names:
        scn = with_disturbance(base.scenario, SENSITIVITY[name])
        sens_tasks.append(
            _Task(base.layout.name, name, 0, scn, base.plan, base.trajectory, duration, tracking_only, False)
        )
    all_tasks = tasks + sens_tasks
    if feedback is not None:
        feedback.overall(sum(len(t.entries) for t in all_tasks), "flights")
    worlds = {r.layout.name: r.world for r in runs}
    if jobs <= 1:
        results = [_fly_task(t, worlds[t.layout], feedback) for t in all_tasks]
    else:
        import multiprocessing

        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = [pool.submit(_fly_task, t) for t in all_tasks]
            results = []
            for fut, t in zip(futures, all_tasks, strict=True):
                results.append(fut.result())
                if feedback is not None:
                    for _ in t.entries:
                        feedback.advance(t.layout)
    records = [r for res in results[: len(tasks)] for r in res]
    sensitivity = [r for res in results[len(tasks) :] for r in res]
    return PaperRun(
        runs,
        records,
        sensitivity,
        quick,
        seeds,
        duration,
        time.perf_counter() - t0,
        started,
        jobs,
        machine_description(),
    )


def machine_description() -> str:
    """CPU, core count, Python and numpy versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores; Python {platform.python_version()}, numpy {np.__version__}"


def _commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=Path(__file__).resolve().parent,
            check=False,
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=Path(__file__).resolve().parent,
            check=False,
        )
        if out.returncode == 0:
            return out.stdout.strip() + (" + uncommitted changes" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return "unknown"


# ------------------------------------------------------------------------------------------------------------
# aggregation


@dataclass
class Summary:
    """One controller x CBF setting x condition on a layout, aggregated over seeds."""

    n: int
    rmse: float
    rmse_sd: float
    max_err: float
    detected: int
    margin: float
    clearance: float
    exposure: float
    effort: float
    step_median: float
    step_p99: float
    cbf_fraction: float
    slack_steps: int
    qp_infeasible: int
    reached: int
    failed: int
    masked_s: float
    statuses: list[str] = field(default_factory=list)


def _slack_steps(r: FlightRecord) -> int:
    if "cbf_slack_steps" in r.metrics:
        return int(r.metrics["cbf_slack_steps"])
    return int(np.count_nonzero(r.log.cbf_slack > 0)) if r.log is not None else 0


def summarise(records: Sequence[FlightRecord]) -> Summary | None:
    """Aggregate records (means of RMSE/exposure/effort, worst of max error/margin, sums of counts)."""
    if not records:
        return None
    m = [r.metrics for r in records]
    rmse = np.array([x["rmse_pos_m"] for x in m])
    slack = sum(_slack_steps(r) for r in records)
    return Summary(
        n=len(records),
        rmse=float(rmse.mean()),
        rmse_sd=float(rmse.std(ddof=1)) if len(rmse) > 1 else 0.0,
        max_err=float(max(x["max_err_pos_m"] for x in m)),
        detected=int(sum(x["detected_steps"] for x in m)),
        margin=float(min(x["min_radar_margin_m"] for x in m)),
        clearance=float(min(x["min_terrain_clearance_m"] for x in m)),
        exposure=float(np.mean([x["exposure_integral"] for x in m])),
        effort=float(np.mean([x["control_effort"] for x in m])),
        step_median=float(np.median([x["step_time_median_us"] for x in m])),
        step_p99=float(max(x["step_time_p99_us"] for x in m)),
        cbf_fraction=float(np.mean([x["cbf_active_fraction"] for x in m])),
        slack_steps=slack,
        qp_infeasible=int(sum(x["qp_infeasible_steps"] for x in m)),
        reached=int(sum(bool(x["reached_goal"]) for x in m)),
        failed=int(sum(r.status != "ok" for r in records)),
        masked_s=float(np.mean([r.in_masked_coverage_s for r in records])),
        statuses=sorted({r.status for r in records if r.status != "ok"}),
    )


def ratio(a: float, b: float) -> float:
    """Return ``a / b`` (nan when ``b`` is 0)."""
    return a / b if b > 0 else math.nan


# ------------------------------------------------------------------------------------------------------------
# figures


def _error_overlay(run: PaperRun, lr: LayoutRun, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 7), dpi=110, sharex=True, sharey=True)
    for i, cond in enumerate(("nominal", "disturbed")):
        for j, cbf in enumerate((True, False)):
            ax = axes[i, j]
            for k, name in enumerate(CONTROLLERS):
                recs = run.select(layout=lr.layout.name, condition=cond, controller=name, cbf=cbf, seed=0)
                if not recs or recs[0].log is None or len(recs[0].log) == 0:
                    continue
                log = recs[0].log
                err = np.maximum(np.linalg.norm(log.pos - log.ref_pos, axis=1), 1e-5)
                ax.plot(
                    log.t,
                    err,
                    color=f"C{k}",
                    lw=0.9,
                    label=f"{name} (RMSE {recs[0].metrics['rmse_pos_m']:.3g} m)",
                )
            ax.set_yscale("log")
            ax.grid(alpha=0.3, which="both")
            ax.set_title(
                f"{cond}, {'through the CBF (mission)' if cbf else 'CBF off (tracking law alone)'}",
                fontsize=10,
            )
            ax.legend(fontsize=7, loc="lower right")
    for ax in axes[:, 0]:
        ax.set_ylabel("|p - p_ref| [m]")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"{lr.layout.name}: tracking error, same plan, same seeded disturbances (seed 0)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _bars(run: PaperRun, path: Path) -> Path:
    import matplotlib.pyplot as plt

    groups = [(lr.layout.name, cond) for lr in run.layouts for cond in ("nominal", "disturbed")]
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.6), dpi=110, sharey=True)
    width = 0.26
    for ax, cbf in zip(axes, (True, False), strict=True):
        x = np.arange(len(groups))
        for k, name in enumerate(CONTROLLERS):
            vals, errs = [], []
            for lay, cond in groups:
                s = summarise(run.select(layout=lay, condition=cond, controller=name, cbf=cbf))
                vals.append(s.rmse if s else np.nan)
                errs.append(s.rmse_sd if s else 0.0)
            ax.bar(
                x + (k - 1) * width,
                np.maximum(vals, 1e-5),
                width,
                yerr=errs,
                label=name,
                color=f"C{k}",
                capsize=2,
            )
        ax.set_xticks(x, [f"{lay}\n{cond}" for lay, cond in groups], fontsize=8)
        ax.set_yscale("log")
        ax.grid(alpha=0.3, axis="y", which="both")
        ax.set_title("through the CBF (the mission)" if cbf else "CBF off (the tracking law alone)")
    axes[0].set_ylabel("position RMSE [m] (disturbed: mean +- sd over seeds)")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _sensitivity_bars(run: PaperRun, path: Path) -> Path:
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(r.condition for r in run.sensitivity))
    fig, ax = plt.subplots(figsize=(11, 4.2), dpi=110)
    width = 0.26
    x = np.arange(len(names))
    for k, ctrl in enumerate(CONTROLLERS):
        vals = []
        for n in names:
            recs = [r for r in run.sensitivity if r.condition == n and r.controller == ctrl]
            vals.append(recs[0].metrics["rmse_pos_m"] if recs else np.nan)
        ax.bar(x + (k - 1) * width, np.maximum(vals, 1e-5), width, label=ctrl, color=f"C{k}")
    ax.set_xticks(x, names, fontsize=8)
    ax.set_yscale("log")
    ax.set_ylabel("position RMSE [m]")
    ax.grid(alpha=0.3, axis="y", which="both")
    ax.legend(fontsize=8)
    ax.set_title(f"{SENSITIVITY_LAYOUT}, CBF off: each disturbance alone (seed 0)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write_figures(run: PaperRun, img_dir: Path) -> dict[str, Path]:
    """Write the figures of ``results.md`` into ``img_dir``; returns them by key."""
    from radarfly.report.flight_figures import flight_figures
    from radarfly.report.mission_figures import plan_figure, result_figure, scene3d_figure

    img_dir.mkdir(parents=True, exist_ok=True)
    out: dict[str, Path] = {}
    for lr in run.layouts:
        name = lr.layout.name
        planned = lr.trajectory.positions(2.0)
        out[f"{name}_plan"] = plan_figure(
            lr.world, lr.scenario, lr.plan, lr.trajectory, img_dir / f"paper_{name}_plan.png"
        )
        flights = {}
        for ctrl in CONTROLLERS:
            recs = run.select(layout=name, condition="disturbed", controller=ctrl, cbf=True, seed=0)
            if recs and recs[0].log is not None and len(recs[0].log) > 1:
                flights[ctrl] = recs[0].log
        if flights:
            out[f"{name}_paths"] = result_figure(
                lr.world,
                lr.scenario,
                planned,
                flights,
                img_dir / f"paper_{name}_paths.png",
                title=f"{name}: planned and flown paths, disturbed (seed 0), through the CBF",
            )
        nominal = run.select(layout=name, condition="nominal", controller=CASCADE, cbf=True, seed=0)
        if nominal and nominal[0].log is not None and len(nominal[0].log) > 1:
            out[f"{name}_3d"] = scene3d_figure(
                lr.world,
                lr.scenario,
                planned,
                nominal[0].log,
                img_dir / f"paper_{name}_3d.png",
                title=f"{name}: {CASCADE}, nominal, in 3-D (fig. 5)",
            )
        out[f"{name}_error"] = _error_overlay(run, lr, img_dir / f"paper_{name}_error.png")
    ridge = run.select(layout="ridge", condition="nominal", controller=CASCADE, cbf=True, seed=0)
    if ridge and ridge[0].log is not None and len(ridge[0].log) > 1:
        for p in flight_figures(ridge[0].log, img_dir / "paper_ridge", label=f"ridge, {CASCADE}, nominal"):
            out[f"ridge_{p.stem}"] = p
    out["rmse"] = _bars(run, img_dir / "paper_rmse.png")
    if run.sensitivity:
        out["sensitivity"] = _sensitivity_bars(run, img_dir / "paper_sensitivity.png")
    return out


# ------------------------------------------------------------------------------------------------------------
# the document


def _m(v: float, digits: int = 3) -> str:
    if not math.isfinite(v):
        return "-"
    if v >= UNBOUNDED_M:
        return "none in sight"
    return f"{v:.{digits}g}"


def _cm(v: float) -> str:
    return f"{100.0 * v:.2f} cm" if v < 0.995 else f"{v:.2f} m"


def _rel(path: Path, base: Path) -> str:
    return os.path.relpath(path, base).replace(os.sep, "/")


def _layout_table(run: PaperRun, lr: LayoutRun) -> list[str]:
    name = lr.layout.name
    lines = [
        "| controller | CBF | RMSE nominal | RMSE disturbed (mean +- sd) | max err nom / dist [m] | detected "
        "nom / dist | min radar margin nom / dist [m] | exposure nom / dist [s] | effort nom / dist | "
        "CBF active nom / dist | step median / p99 [us] | goal reached |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for cbf in (True, False):
        for ctrl in CONTROLLERS:
            nom = summarise(run.select(layout=name, condition="nominal", controller=ctrl, cbf=cbf))
            dis = summarise(run.select(layout=name, condition="disturbed", controller=ctrl, cbf=cbf))
            if nom is None or dis is None:
                continue
            both = summarise(run.select(layout=name, controller=ctrl, cbf=cbf))
            assert both is not None
            lines.append(
                f"| {ctrl} | {'on' if cbf else 'off'} | {_cm(nom.rmse)} | {_cm(dis.rmse)} +- "
                f"{_cm(dis.rmse_sd)} | "
                f"{_m(nom.max_err)} / {_m(dis.max_err)} | {nom.detected} / {dis.detected} | "
                f"{_m(nom.margin)} / {_m(dis.margin)} | {nom.exposure:.3g} / {dis.exposure:.3g} | "
                f"{nom.effort:.4g} / {dis.effort:.4g} | {100 * nom.cbf_fraction:.1f} % / "
                f"{100 * dis.cbf_fraction:.1f} % | {both.step_median:.0f} / {both.step_p99:.0f} | "
                f"{both.reached} / {both.n} |"
            )
    return lines


def _ratios(run: PaperRun, layout: str, condition: str, cbf: bool) -> dict[str, float]:
    s = {
        c: summarise(run.select(layout=layout, condition=condition, controller=c, cbf=cbf))
        for c in CONTROLLERS
    }
    base = s[CASCADE]
    if base is None:
        return {}
    return {c: ratio(v.rmse, base.rmse) for c, v in s.items() if v is not None and c != CASCADE}


def _rmses(records: Sequence[FlightRecord]) -> list[float]:
    return [float(r.metrics["rmse_pos_m"]) for r in records]


def _span_x(values: Sequence[float]) -> str:
    lo, hi = min(values), max(values)
    return f"{lo:.2f}x" if math.isclose(lo, hi, rel_tol=0.02) else f"{lo:.2f}-{hi:.2f}x"


def _span(values: Sequence[float]) -> str:
    lo, hi = min(values), max(values)
    return _cm(lo) if math.isclose(lo, hi, rel_tol=0.05) else f"{_cm(lo)} to {_cm(hi)}"


def _cbf_context(records: Sequence[FlightRecord]) -> str:
    """Where the CBF acted in these flights: its active share and what it was near (step-weighted)."""
    active = [(r.metrics["cbf_active_fraction"] * r.metrics["flight_time_s"], r) for r in records]
    total_t = sum(r.metrics["flight_time_s"] for r in records)
    act_t = sum(a for a, _ in active)
    if act_t <= 0.0:
        return "the filter never acted"
    near = {
        key: sum(a * r.cbf_near.get(key, 0.0) for a, r in active) / act_t
        for key in ("ceiling", "radar", "terrain")
    }
    words = {
        "ceiling": "of the world's ceiling",
        "radar": "of a radar's margin",
        "terrain": "of the clearance",
    }
    where = ", ".join(f"{100 * v:.0f} % within {NEAR_M:g} m {words[k]}" for k, v in near.items())
    return f"the filter acted on {100 * act_t / total_t:.1f} % of the time; of that, {where}"


def _claims(run: PaperRun) -> list[str]:
    """Check the paper's claims: one table row each, with a verdict computed from the records."""
    lines = ["| the paper says | verdict | measured |", "|---|---|---|"]
    lay = [lr.layout.name for lr in run.layouts]

    # 1 radar evasion
    casc = run.select(controller=CASCADE, cbf=True)
    det = sum(r.metrics["detected_steps"] for r in casc)
    off = run.select(cbf=False)
    det_off = sum(r.metrics["detected_steps"] for r in off)
    all_on = run.select(cbf=True)
    det_on = sum(r.metrics["detected_steps"] for r in all_on)
    margin = min(r.metrics["min_radar_margin_m"] for r in casc) if casc else math.nan
    verdict = "holds" if det == 0 and all(r.status == "ok" for r in casc) else "does not hold"
    extra = f"Without the filter the flights were detected on {det_off} steps in total: " + (
        "the plan (with its margin) alone already kept every controller out of coverage on these layouts, "
        "so the filter was never the deciding factor here."
        if det_off == 0
        else "the filter is what kept them undetected."
    )
    lines.append(
        f"| strict radar-evasion compliance (abstract) | **{verdict}** | {len(casc)} flights of the "
        f"cascade through the CBF: {det} detected steps, smallest radar margin {_m(margin)} m; all "
        f"{len(all_on)} filtered flights: {det_on} detected steps. {extra} |"
    )

    # 2 accurate tracking
    t_nom = _rmses(run.select(controller=CASCADE, cbf=False, condition="nominal"))
    t_dis = _rmses(run.select(controller=CASCADE, cbf=False, condition="disturbed"))
    on_nom = run.select(cbf=True, condition="nominal")
    on_dis = run.select(cbf=True, condition="disturbed")
    if t_nom and t_dis and on_dis:
        m_dis = _rmses(on_dis)
        dominated = []
        for lr in run.layouts:
            name = lr.layout.name
            rm_on = _rmses(run.select(layout=name, controller=CASCADE, cbf=True, condition="disturbed"))
            rm_off = _rmses(run.select(layout=name, controller=CASCADE, cbf=False, condition="disturbed"))
            if rm_on and rm_off and np.mean(rm_on) > 2.0 * np.mean(rm_off):
                dominated.append(name)
        verdict = (
            f"holds for the tracking law; on {', '.join(dominated)} the CBF's deviations dominate the "
            "mission's error under disturbance"
            if dominated
            else "holds"
        )
        lines.append(
            f"| accurate tracking (abstract, conclusion) | **{verdict}** | the cascade's tracking law alone "
            f"(CBF off): RMSE {_span(t_nom)} nominal, {_span(t_dis)} disturbed. Through the CBF, every "
            f"controller: {_span(_rmses(on_nom))} nominal ({_cbf_context(on_nom)}), {_span(m_dis)} disturbed "
            f"({_cbf_context(on_dis)}). |"
        )

    # 3 advantage over PID / LQR
    for cond in ("nominal", "disturbed"):
        parts, ok_all, worse = [], True, False
        for name in lay:
            r_off = _ratios(run, name, cond, False)
            r_on = _ratios(run, name, cond, True)
            if not r_off:
                continue
            parts.append(
                f"{name}: PID/cascade {r_off.get('pid', math.nan):.2f}, LQR/cascade "
                f"{r_off.get('lqr', math.nan):.2f} (through the CBF {r_on.get('pid', math.nan):.2f}, "
                f"{r_on.get('lqr', math.nan):.2f})"
            )
            ok_all &= all(v > 1.5 for v in r_off.values())
            worse |= any(v < 1.0 for v in r_off.values())
        if not parts:
            continue
        absolute = {c: _rmses(run.select(controller=c, cbf=False, condition=cond)) for c in CONTROLLERS}
        largest = max(max(v) for v in absolute.values() if v)
        losing = [name for name in lay if any(v < 1.0 for v in _ratios(run, name, cond, False).values())]
        if ok_all:
            verdict = "holds"
        elif worse and len(losing) == len(lay):
            verdict = "does not hold"
        elif worse:
            verdict = f"does not hold on {', '.join(losing)}"
        else:
            verdict = "weak"
        if ok_all and largest < 0.01:
            verdict = "holds, at the millimetre level"
        values = ", ".join(f"{c} {_span(v)}" for c, v in absolute.items() if v)
        lines.append(
            f"| clear advantages over PID and LQR (abstract), {cond} | **{verdict}** | RMSE ratios of the "
            f"tracking law alone (> 1: the cascade is better): {'; '.join(parts)}. RMSE, CBF off: {values}. |"
        )

    # 4 disturbance rejection: sensitivity
    if run.sensitivity:
        parts, better = [], 0
        names = list(dict.fromkeys(r.condition for r in run.sensitivity))
        for n in names:
            rm = {r.controller: r.metrics["rmse_pos_m"] for r in run.sensitivity if r.condition == n}
            if CASCADE not in rm:
                continue
            q = ratio(rm.get("pid", math.nan), rm[CASCADE])
            better += q > 1.0
            parts.append(f"{n}: cascade {_cm(rm[CASCADE])}, PID {_cm(rm.get('pid', math.nan))} ({q:.2f}x)")
        verdict = "holds" if better == len(parts) else ("partly" if better else "does not hold")
        lines.append(
            f"| robust, disturbance-rejected tracking (IT-ASMC, conclusion) | **{verdict}** | "
            f"{SENSITIVITY_LAYOUT}, CBF off, each disturbance alone (PID/cascade RMSE ratio): "
            f"{'; '.join(parts)}. |"
        )

    # 5 terrain occlusion
    shadow = [r for r in run.select(cbf=True) if r.in_masked_coverage_s > 0.0]
    if shadow:
        best = max(shadow, key=lambda r: r.in_masked_coverage_s)
        lines.append(
            f"| validated with terrain occlusions (abstract) | **holds** | {len(shadow)} filtered flights "
            f"spent time inside a radar's coverage sphere hidden by terrain, up to "
            f"{best.in_masked_coverage_s:.1f} s ({best.layout}, {best.controller}, {best.condition}), "
            "undetected: the plan and the CBF use terrain shadows. |"
        )

    # 6 real time
    cas = summarise(casc)
    if cas is not None:
        dt_us = 1e4  # the cascade's default inner period, 10 ms
        verdict = "holds on this machine" if cas.step_p99 < dt_us else "does not hold on this machine"
        cheaper = []
        for name in CONTROLLERS[1:]:
            b = summarise(run.select(controller=name, cbf=True))
            if b is not None and b.step_median > 0:
                cheaper.append(
                    f"{name} {b.step_median:.0f} us ({cas.step_median / b.step_median:.1f}x cheaper)"
                )
        lines.append(
            f"| a foundation for real-time implementation (conclusion) | **{verdict}** | cascade step "
            f"(Python, through the CBF): median {cas.step_median:.0f} us, worst p99 {cas.step_p99:.0f} us "
            f"against its 10 ms period; medians of {', '.join(cheaper)}. |"
        )
    return lines


#: Sensitivity rows that combine disturbances (the others apply one).
COMBINED = ("wind + 20 % mass", "all (disturbed)")


def _ratio_text(pairs: Sequence[tuple[str, float]]) -> str:
    return ", ".join(f"{n} {q:.2f}x" for n, q in pairs)


def _rmse_text(spans: dict[str, list[float]]) -> str:
    return ", ".join(f"{c} {_span(v)}" for c, v in spans.items() if v)


#: Why the cascade loses to PID under the combined disturbance (found by instrumenting it on ridge); printed
#: only when the measured pattern (the error mostly vertical, PID better) is there.
K_MAX_DIAGNOSIS = (
    "The likely cause (found by instrumenting the controller on ridge with the first design's "
    "K_max = 0.3 g): the IT-ASMC's switching gain is bounded by K_max (design bound "
    f"{DISTURBANCE_BOUND_G} g, control/position.py); where the disturbance needs more than that in z, "
    "K saturates at K_max, the error integral runs into its clamp and the sliding mode is lost. "
    "PID's integrator has no such bound."
)


def _headline(run: PaperRun) -> list[str]:
    """Summarise the findings in a few bullets, every number from the records."""
    out: list[str] = []
    every = run.records + run.sensitivity
    det = sum(r.metrics["detected_steps"] for r in every)
    det_on = sum(r.metrics["detected_steps"] for r in run.records if r.cbf)
    n_on = len(run.select(cbf=True))
    out.append(
        f"- **Never detected.** {det_on} detected steps in {n_on} flights through the CBF, {det} in all "
        f"{len(every)} flights (the filter off included)"
        + (": the plan alone keeps every controller out of coverage on these layouts." if det == 0 else ".")
    )
    nom = {c: _rmses(run.select(controller=c, cbf=False, condition="nominal")) for c in CONTROLLERS}
    if all(nom.values()):
        q = float(np.median([ratio(a, b) for a, b in zip(nom["pid"], nom[CASCADE], strict=True)]))
        small = max(max(v) for v in nom.values()) < 0.01
        out.append(
            f"- **Nominal, the tracking law alone** (RMSE: {_rmse_text(nom)}): the cascade is about {q:.1f}x "
            + ("better" if q >= 1.0 else "worse")
            + " than PID"
            + (
                ", on errors of millimetres: PID and LQR, with the reference acceleration fed forward, are "
                "near-perfect on the paper's own nominal plant too."
                if small
                else "."
            )
        )
    dis = {c: _rmses(run.select(controller=c, cbf=False, condition="disturbed")) for c in CONTROLLERS}
    if all(dis.values()):
        per = []
        for lr in run.layouts:
            rq = _ratios(run, lr.layout.name, "disturbed", False)
            if rq:
                per.append((lr.layout.name, rq["pid"]))
        cas = run.select(controller=CASCADE, cbf=False, condition="disturbed")
        z_share = float(
            np.mean([r.rmse_axes[2] ** 2 / max(sum(a * a for a in r.rmse_axes), 1e-18) for r in cas])
        )
        text = (
            "- **Disturbed (wind, gusts, +20 % mass and inertia, noise), the tracking law alone**: "
            f"PID/cascade RMSE ratio {_ratio_text(per)} (> 1: the cascade is better); RMSE {_rmse_text(dis)}."
        )
        pid_better = any(ratio(a, b) < 1.0 for a, b in zip(dis["pid"], dis[CASCADE], strict=True))
        if z_share > 0.7 and pid_better:
            text += f" {100 * z_share:.0f} % of the cascade's squared error is vertical. {K_MAX_DIAGNOSIS}"
        elif pid_better:
            text += (
                f" {100 * z_share:.0f} % of the cascade's squared error is vertical (mean over its flights)."
            )
        out.append(text)
    if run.sensitivity:
        single: list[tuple[str, float]] = []
        combo: list[tuple[str, float]] = []
        for n in dict.fromkeys(r.condition for r in run.sensitivity):
            rm = {r.controller: r.metrics["rmse_pos_m"] for r in run.sensitivity if r.condition == n}
            if CASCADE in rm and "pid" in rm:
                (combo if n in COMBINED else single).append((n, ratio(rm["pid"], rm[CASCADE])))
        if single:
            qs = [q for _, q in single]
            text = (
                f"- **Each disturbance alone** ({SENSITIVITY_LAYOUT}, CBF off): PID/cascade "
                f"{_span_x(qs)} ({_ratio_text(single)})"
            )
            if combo:
                text += f"; combined: {_ratio_text(combo)}"
                pair = [r for r in run.sensitivity if r.condition == COMBINED[0] and r.controller == CASCADE]
                if pair and dict(combo).get(COMBINED[0], math.inf) < 1.0:
                    ax = pair[0].rmse_axes
                    share = ax[2] ** 2 / max(sum(a * a for a in ax), 1e-18)
                    if share > 0.7:
                        text += (
                            f". Under {COMBINED[0]} {100 * share:.0f} % of the cascade's squared error is "
                            f"vertical (z RMSE {_cm(ax[2])}). {K_MAX_DIAGNOSIS[:-1]}"
                        )
            verdict = (
                "the paper's disturbance-rejection claim holds one disturbance at a time, "
                "not for their combination"
                if min(qs) > 1.0 and any(q < 1.0 for _, q in combo)
                else "see the claims table"
            )
            out.append(f"{text}: {verdict}.")
    on_dis = run.select(cbf=True, condition="disturbed")
    if on_dis:
        spans = {c: _rmses([r for r in on_dis if r.controller == c]) for c in CONTROLLERS}
        means = [float(np.mean(v)) for v in spans.values() if v]
        alike = max(means) < 1.2 * min(means)
        text = f"- **Disturbed, through the CBF (the mission)**: RMSE {_rmse_text(spans)}"
        text += (
            f", alike for every controller: the filter's deviations set the error ({_cbf_context(on_dis)})."
            if alike
            else f" ({_cbf_context(on_dis)})."
        )
        ceiling = _near_share(on_dis, "ceiling")
        off_dis = run.select(cbf=False, condition="disturbed")
        on_mean = float(np.mean(_rmses(on_dis)))
        off_mean = float(np.mean(_rmses(off_dis))) if off_dis else math.inf
        if on_mean > 2.0 * off_mean and ceiling > 0.5:
            text += (
                " Where the plan runs a few metres under the world's ceiling, the filter's bounds barrier, "
                "with its robustness allowance, pulls the disturbed vehicle down off the reference."
            )
        elif on_mean <= 2.0 * off_mean:
            text += (
                f" Mean RMSE through the CBF {_cm(on_mean)}, of the tracking law alone {_cm(off_mean)}: the "
                "filter costs the disturbed flights little (its rows are written on v + d_hat, the "
                "disturbance observer's estimate of the flown acceleration; docs/cbf.md)."
            )
        out.append(text)
    return out


def _near_share(records: Sequence[FlightRecord], key: str) -> float:
    weights = [r.metrics["cbf_active_fraction"] * r.metrics["flight_time_s"] for r in records]
    total = sum(weights)
    if total <= 0.0:
        return 0.0
    return sum(w * r.cbf_near.get(key, 0.0) for w, r in zip(weights, records, strict=True)) / total


def results_markdown(run: PaperRun, figures: dict[str, Path], md_dir: Path) -> str:
    """Compose the text of ``results.md``."""
    from radarfly.mission import disturbance_text

    dist_scn = with_disturbance(run.layouts[0].scenario).disturbance
    n_flights = len(run.records) + len(run.sensitivity)
    lines = [
        "# Results: the paper's simulation section, measured",
        "",
        f"Generated by `radarfly paper{' --quick' if run.quick else ''}` on {run.started} in "
        f"{run.wall_s / 60.0:.1f} min ({n_flights} flights, {run.jobs} "
        f"process{'es' if run.jobs > 1 else ''}); "
        f"commit {_commit()}; machine: {run.machine}. Do not edit by hand: rerun the command.",
        "",
    ]
    if run.quick:
        lines += [
            f"**Quick run**: every flight is cut to its first {QUICK_DURATION_S:g} s, one disturbed seed; "
            "the numbers only show that the pipeline works, not the missions.",
            "",
        ]
    lines += [
        'The paper (Vu Tien, Pham) validates its architecture "in MATLAB simulations with multiple '
        "radar layouts "
        "and terrain occlusions, demonstrating accurate tracking, strict radar-evasion compliance, and clear "
        'advantages over traditional controllers (PID, LQR, ...)" with figures only. Here each claim is '
        "measured.",
        "",
        "## Findings",
        "",
        *_headline(run),
        "",
        "## Setup",
        "",
        "- **Layouts** (planned once each by RRT* with the scenario's seed and time budget; every "
        "flight of a "
        "layout flies that same plan and trajectory object):",
        "",
        "| layout | what | radars | plan length [m] | trajectory [s] | plan exposure [m] | planning [s] |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for lr in run.layouts:
        lines.append(
            f"| {lr.layout.name} | {lr.layout.description} | {len(lr.world.radars)} | {lr.plan.length:.0f} "
            f"| {lr.trajectory.duration:.1f} | {lr.plan.exposure:.1f} | {lr.plan.planning_time_s:.2f} |"
        )
    lines += [
        "",
        "- **Controllers**: `lpv-mpc-itasmc` (the paper's cascade: FL + IT-ASMC, LPV-MPC attitude "
        "loop), `pid` "
        "and `lqr` - same rates, limits, mixer and design bandwidths (docs/control.md).",
        "- **CBF**: every controller's desired acceleration goes through the same CBF safety filter "
        "(docs/cbf.md) - the mission as the paper flies it (`CBF on`). Each is flown again with the "
        "filter off "
        "(`CBF off`): the tracking law alone, because with the filter on the error against the planned "
        "reference includes the deviations the filter makes on purpose.",
        "- **Conditions**: `nominal` = the paper's plant (no disturbance; deterministic, one flight); "
        f"`disturbed` = {disturbance_text(dist_scn)} (wind from the west; {run.seeds} seed"
        f"{'s' if run.seeds > 1 else ''}; every controller of a seed sees the same draws).",
        "- **Metrics** (DESIGN.md names): RMSE and max of |p - p_ref| over the flight; detected steps "
        "(`world.detected`, must be 0); smallest radar margin among radars in line of sight; "
        "exposure integral "
        "(s); control effort (integral of squared motor speeds / hover, 1 per second of hover); controller "
        "step time (wall clock, Python, this machine).",
        "",
        "## The paper's claims, checked",
        "",
    ]
    lines += _claims(run)
    lines += ["", "## Per layout", ""]
    for lr in run.layouts:
        name = lr.layout.name
        lines += [f"### {name}", "", lr.layout.description + ".", ""]
        lines += _layout_table(run, lr)
        lines.append("")
        for key, caption in (
            (f"{name}_paths", "planned and flown paths, disturbed, through the CBF (fig. 6)"),
            (f"{name}_error", "tracking error against time"),
            (f"{name}_3d", "3-D view of the cascade's nominal flight (fig. 5)"),
            (f"{name}_plan", "the RRT* plan (fig. 4)"),
        ):
            if key in figures:
                lines.append(f"![{name}: {caption}]({_rel(figures[key], md_dir)})")
                lines.append("")
    lines += ["## All layouts", ""]
    if "rmse" in figures:
        lines += [
            f"![position RMSE per layout, condition and controller]({_rel(figures['rmse'], md_dir)})",
            "",
        ]
    lines += [
        "RMSE ratios (> 1: the cascade tracks better):",
        "",
        "| layout | condition | PID / cascade, CBF off | LQR / cascade, CBF off | PID / cascade, CBF on | "
        "LQR / cascade, CBF on |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for lr in run.layouts:
        for cond in ("nominal", "disturbed"):
            off, on = _ratios(run, lr.layout.name, cond, False), _ratios(run, lr.layout.name, cond, True)
            if off and on:
                lines.append(
                    f"| {lr.layout.name} | {cond} | {off['pid']:.2f} | {off['lqr']:.2f} | {on['pid']:.2f} | "
                    f"{on['lqr']:.2f} |"
                )
    if run.sensitivity:
        lines += [
            "",
            f"## Each disturbance alone ({SENSITIVITY_LAYOUT}, CBF off, seed 0)",
            "",
            "| disturbance | " + " | ".join(f"{c} RMSE" for c in CONTROLLERS) + " | PID / cascade | "
            "max err cascade / PID [m] |",
            "|---|" + "---:|" * (len(CONTROLLERS) + 2),
        ]
        for n in dict.fromkeys(r.condition for r in run.sensitivity):
            rec = {r.controller: r for r in run.sensitivity if r.condition == n}
            if CASCADE not in rec or "pid" not in rec:
                continue
            rm = {c: rec[c].metrics["rmse_pos_m"] for c in rec}
            lines.append(
                f"| {n} | "
                + " | ".join(_cm(rm[c]) for c in CONTROLLERS if c in rm)
                + f" | {ratio(rm['pid'], rm[CASCADE]):.2f} | {rec[CASCADE].metrics['max_err_pos_m']:.3g} / "
                f"{rec['pid'].metrics['max_err_pos_m']:.3g} |"
            )
        if "sensitivity" in figures:
            lines += ["", f"![each disturbance alone]({_rel(figures['sensitivity'], md_dir)})"]
    ridge_figs = [figures[k] for k in sorted(figures) if k.startswith("ridge_fig")]
    if ridge_figs:
        lines += ["", f"## The paper's Figures 7-11 (ridge, {CASCADE}, nominal, through the CBF)", ""]
        lines += [f"![{p.stem}]({_rel(p, md_dir)})" for p in ridge_figs]
    lines += ["", "## Failures and warnings", ""]
    bad = [
        r
        for r in run.records + run.sensitivity
        if r.status != "ok"
        or not r.metrics["reached_goal"]
        or r.metrics["qp_infeasible_steps"]
        or r.metrics["detected_steps"]
    ]
    slack = [r for r in run.records if _slack_steps(r)]
    if not bad and not slack:
        lines.append(
            "None: every flight ran to its end and reached the goal, with no detection, no attitude-QP "
            "infeasibility and no CBF slack."
        )
    for r in bad:
        lines.append(
            f"- {r.layout} {r.condition} seed {r.seed} {r.controller} (CBF {'on' if r.cbf else 'off'}): "
            f"status {r.status}, reached goal {r.metrics['reached_goal']}, detected "
            f"{r.metrics['detected_steps']}, QP infeasible {r.metrics['qp_infeasible_steps']}"
        )
    for r in slack:
        lines.append(
            f"- {r.layout} {r.condition} seed {r.seed} {r.controller} (CBF {'on' if r.cbf else 'off'}): "
            f"CBF slack on {_slack_steps(r)} steps"
        )
    lines += [
        "",
        "How to reproduce: `radarfly paper` (add `--jobs 2` to use two processes; step times then "
        "share the CPU). The planner is anytime and limited by its time budget, so a rerun on a busier "
        "machine can find a slightly different path; the flights on a given plan are deterministic.",
        "",
    ]
    return "\n".join(lines)


def write_results(run: PaperRun, md_path: str | Path, img_dir: str | Path | None = None) -> list[Path]:
    """Write the figures and ``results.md``; returns every file written (the document first)."""
    md = Path(md_path)
    md.parent.mkdir(parents=True, exist_ok=True)
    img = Path(img_dir) if img_dir is not None else md.parent / "img"
    figures = write_figures(run, img)
    md.write_text(results_markdown(run, figures, md.parent))
    return [md, *figures.values()]


def iter_records(run: PaperRun) -> Iterator[FlightRecord]:
    """Every record, the sensitivity run last."""
    yield from run.records
    yield from run.sensitivity


__all__ = [
    "CASCADE",
    "CONTROLLERS",
    "LAYOUTS",
    "SENSITIVITY",
    "FlightRecord",
    "Layout",
    "LayoutRun",
    "PaperRun",
    "iter_records",
    "machine_description",
    "results_markdown",
    "run_paper",
    "summarise",
    "write_figures",
    "write_results",
]
