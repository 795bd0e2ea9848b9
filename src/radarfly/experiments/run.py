"""Run the experiment: plan each layout once, then fly every controller, condition, seed and CBF setting.

Each layout is prepared once by the mission pipeline (:func:`radarfly.pipeline.prepare_mission`); every
flight of a layout flies that plan object and that trajectory object (through
:func:`radarfly.campaign.compare.compare`, which prepares each group with them), every controller of a
condition and seed the same disturbance draws (``compare`` asserts both).
"""

from __future__ import annotations

import datetime as _dt
import time
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, cast

from radarfly.campaign.compare import compare, with_disturbance
from radarfly.experiments.definitions import (
    LAYOUTS,
    QUICK_DURATION_S,
    QUICK_SENSITIVITY,
    SENSITIVITY,
    SENSITIVITY_LAYOUT,
    Layout,
    entries,
)
from radarfly.experiments.records import (
    FlightRecord,
    LayoutRun,
    PaperRun,
    cbf_near,
    masked_coverage_time,
    rmse_axes,
)
from radarfly.pipeline import prepare_mission
from radarfly.planning.budget import resolve_budget
from radarfly.runtime.parallel import process_map
from radarfly.runtime.provenance import commit_description, machine_description

if TYPE_CHECKING:
    from radarfly.planning import Plan, Trajectory
    from radarfly.scenario import Scenario
    from radarfly.world import World


class Feedback(Protocol):
    """What :func:`run_paper` reports progress to (``radarfly.commands._console.RunProgress`` is one)."""

    def planning(
        self, name: str, backend: str, budget_s: float | None, samples: int | None = None
    ) -> AbstractContextManager[None]:
        """Context around one planning call."""

    def flight(self, label: str) -> Callable[[float, float], None]:
        """Progress callback of one flight."""

    def overall(self, total: int, description: str) -> None:
        """Announce the number of flights."""

    def advance(self, detail: str = "") -> None:
        """One flight done."""


@dataclass(frozen=True)
class FlightGroup:
    """One group of flights: a layout under one condition and seed, every entry (picklable for workers)."""

    layout: str
    condition: str
    seed: int
    scenario: Scenario
    plan: Plan
    trajectory: Trajectory
    duration: float | None
    entries: tuple[tuple[str, str, dict[str, Any]], ...]
    keep_logs: bool


def fly_group(
    group: FlightGroup, world: World | None = None, feedback: Feedback | None = None
) -> list[FlightRecord]:
    """Fly every entry of ``group`` on its plan and trajectory and measure each flight.

    ``world`` None builds it from the scenario, as a worker process does.
    """
    import radarfly as rf

    world = rf.World.from_scenario(group.scenario) if world is None else world

    def hook(label: str) -> Callable[[float, float], None] | None:
        if feedback is None:
            return None
        return feedback.flight(f"{group.layout} {group.condition} s{group.seed} {label}")

    comp = compare(
        group.scenario,
        entries=group.entries,
        seed=group.seed,
        plan=group.plan,
        world=world,
        trajectory=group.trajectory,
        duration=group.duration,
        progress=hook,
    )
    out = []
    for e in comp.entries:
        r = e.result
        out.append(
            FlightRecord(
                group.layout,
                group.condition,
                group.seed,
                e.controller,
                e.cbf,
                r.status,
                dict(r.metrics),
                masked_coverage_time(world, r.log),
                r.log if group.keep_logs else None,
                rmse_axes(r.log),
                cbf_near(world, group.scenario, r.log),
            )
        )
        if feedback is not None:
            feedback.advance(group.layout)
    return out


def plan_budget(scn: Scenario) -> tuple[float | None, int | None]:
    """``(seconds, samples)`` of a layout's plan: the scenario's budget (a work budget by default)."""
    b = resolve_budget(scn.planner)
    return b.seconds, b.samples


def prepare_layout(lay: Layout, folder: Path, feedback: Feedback | None = None) -> LayoutRun:
    """Load a layout's scenario and prepare its mission once; every flight of the layout reuses it.

    :func:`radarfly.pipeline.prepare_mission` builds the world, plans with the scenario's seed and makes the
    planner's trajectory.
    """
    import radarfly as rf

    scn = rf.load_scenario(folder / lay.file)
    ctx = feedback.planning(lay.name, scn.planner.backend, *plan_budget(scn)) if feedback else nullcontext()
    with ctx:
        prep = prepare_mission(scn)
    assert prep.world is not None  # a scenario mission always has its world
    trajectory = cast("Trajectory", prep.trajectory)  # a planned mission flies its plan's spline
    return LayoutRun(lay, scn, prep.world, prep.plan, trajectory)


def run_paper(
    scenario_dir: str | Path = "scenarios",
    *,
    quick: bool = False,
    seeds: int = 3,
    jobs: int = 1,
    layouts: Sequence[Layout] = LAYOUTS,
    feedback: Feedback | None = None,
    tuned: bool = True,
    eval_seeds: int | None = None,
    threats: bool = True,
    exposure: bool = True,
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
    tuned
        Also fly the tuned/untuned evaluation (:func:`radarfly.experiments.tuned.run_tuned`: held-out
        references, randomised seeds, the Pareto sweep) and the agile set
        (:func:`radarfly.experiments.agile.run_agile`); reduced in ``quick`` mode.
    eval_seeds
        Seeds of the tuned evaluation (None: :data:`radarfly.experiments.tuned.EVAL_SEEDS`, quick: 2).
    exposure
        Also plan and fly the exposure field (:func:`radarfly.experiments.exposure.run_exposure`: ridge
        and jacksboro at several exposure weights and on risk; quick: ridge, two weights, short flights).
    threats
        Also fly the threat experiment (:func:`radarfly.experiments.threats.run_threats`: pop-ups and a
        mover, four ways each; quick: the two flat layouts).
    """
    t0 = time.perf_counter()
    started = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    # the checkout as it stands now: the figures this run writes into docs/ must not mark it dirty
    commit = commit_description()
    seeds = 1 if quick else max(1, int(seeds))
    duration = QUICK_DURATION_S if quick else None
    rows = tuple(entries())
    folder = Path(scenario_dir)
    runs: list[LayoutRun] = []
    groups: list[FlightGroup] = []
    for lay in layouts:
        lr = prepare_layout(lay, folder, feedback)
        runs.append(lr)
        plan, traj = lr.plan, lr.trajectory
        groups.append(FlightGroup(lay.name, "nominal", 0, lr.scenario, plan, traj, duration, rows, True))
        disturbed = with_disturbance(lr.scenario)
        for s in range(seeds):
            keep = s == 0
            groups.append(FlightGroup(lay.name, "disturbed", s, disturbed, plan, traj, duration, rows, keep))
    sens_names = QUICK_SENSITIVITY if quick else tuple(SENSITIVITY)
    base = next((r for r in runs if r.layout.name == SENSITIVITY_LAYOUT), runs[0])
    tracking_only = tuple(e for e in rows if e[0].endswith("-cbf"))
    sens_groups = [
        FlightGroup(
            base.layout.name,
            name,
            0,
            with_disturbance(base.scenario, SENSITIVITY[name]),
            base.plan,
            base.trajectory,
            duration,
            tracking_only,
            False,
        )
        for name in sens_names
    ]
    every = groups + sens_groups
    if feedback is not None:
        feedback.overall(sum(len(g.entries) for g in every), "flights")
    if jobs <= 1:
        worlds = {r.layout.name: r.world for r in runs}
        results = list(process_map(lambda g: fly_group(g, worlds[g.layout], feedback), every, workers=1))
    else:

        def advance(_done: int, _total: int, group: FlightGroup, _result: list[FlightRecord]) -> None:
            if feedback is not None:
                for _ in group.entries:
                    feedback.advance(group.layout)

        # spawn, as paper.py had it: each worker starts from a fresh interpreter, not a fork of this one
        results = list(process_map(fly_group, every, workers=jobs, progress=advance, start_method="spawn"))
    tuned_run = agile = None
    if tuned:
        tuned_run, agile = run_tuned_and_agile(quick, eval_seeds, jobs)
    from radarfly.experiments.threats import run_threats

    threat_run = run_threats(folder, quick) if threats else None
    from radarfly.experiments.exposure import run_exposure

    exposure_run = run_exposure(folder, quick) if exposure else None
    return PaperRun(
        runs,
        [r for res in results[: len(groups)] for r in res],
        [r for res in results[len(groups) :] for r in res],
        quick,
        seeds,
        duration,
        time.perf_counter() - t0,
        started,
        jobs,
        machine_description(),
        commit,
        tuned_run,
        agile,
        threat_run,
        exposure=exposure_run,
    )


def run_tuned_and_agile(quick: bool, eval_seeds: int | None, jobs: int) -> tuple[Any, Any]:
    """The tuned/untuned evaluation and the agile set (on the reference airframe, without a world)."""
    from radarfly.experiments.agile import run_agile
    from radarfly.experiments.tuned import run_tuned

    return run_tuned(quick=quick, seeds=eval_seeds, jobs=jobs), run_agile(quick=quick, jobs=jobs)


__all__ = ["Feedback", "FlightGroup", "fly_group", "prepare_layout", "run_paper", "run_tuned_and_agile"]
