"""Monte Carlo campaigns: many seeded random missions, run on local processes or a Dask cluster.

Each flight ``i`` of a campaign with seed ``S`` draws its whole mission (radar layout, terrain, start/goal,
wind and gusts, mass and inertia mismatch, sensor noise) from ``numpy.random.default_rng([S, i])``, so a
flight is reproducible on its own, on any worker, in any order.

Results stream to ``OUT/flights/flight-<i>.parquet`` (one row, written to a temporary name and renamed, so a
file that exists is complete). A campaign interrupted at any point resumes by skipping the flights whose file
exists; ``OUT/campaign.parquet`` is the consolidated table, rewritten at the end of every run.

Failures are data: a planning failure, a NaN, a flyaway, a QP infeasibility, a terrain collision is a row
with ``status`` and ``reason``; an exception inside a flight is caught in the worker and recorded as
``status = "error"`` with its type and message (counted as an unhandled exception: the target is zero).

Threats (``CampaignSpec.threats`` / ``radarfly campaign --threats``): each flight also draws
pop-ups near its route and movers that drive across it (:func:`draw_threats`), from the same seeded
generator after every other draw (so the rest of the mission is the one drawn without threats). Each
encounter is classified avoidable or unavoidable and scored apart (:mod:`radarfly.sim.encounters`).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import os
import time
import tomllib
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from radarfly.campaign.threats import Route, draw_threats, trajectory_route
from radarfly.errors import PlanningError, ScenarioError
from radarfly.runtime.parallel import process_map
from radarfly.scenario import Scenario
from radarfly.sim.encounters import encounter_columns
from radarfly.sim.metrics import EXTRA_METRIC_NAMES, METRIC_NAMES

if TYPE_CHECKING:
    import pyarrow as pa
    from distributed import Client

    from radarfly.pipeline import PreparedMission
    from radarfly.planning import Plan
    from radarfly.sim.flightlog import FlightResult

#: Metrics stored per flight (the FlightResult.metrics names).
METRIC_KEYS = METRIC_NAMES + EXTRA_METRIC_NAMES
#: Missions a worker prepares and then flies together in lockstep (:func:`run_batch`).
CAMPAIGN_BATCH = 64


@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign varies; the defaults are a hard but honest mix of missions."""

    n_radars: tuple[int, int] = (2, 5)
    """Inclusive range of the number of radars."""
    radar_range: tuple[float, float] = (90.0, 160.0)
    """Coverage radius range, m."""
    size: float = 700.0
    """Side of the square world, m."""
    ceiling: float = 160.0
    """World ceiling, m."""
    n_hills: tuple[int, int] = (0, 3)
    """Inclusive range of the number of Gaussian hills."""
    hill_height: tuple[float, float] = (20.0, 80.0)
    """Hill height range, m."""
    wind_max: float = 3.0
    """Largest constant wind speed, m/s (horizontal, random direction)."""
    gust_std_max: float = 0.5
    """Largest gust standard deviation, m/s."""
    mass_scale: tuple[float, float] = (0.9, 1.2)
    """Plant mass / nominal mass range."""
    inertia_scale: tuple[float, float] = (0.9, 1.1)
    """Plant inertia / nominal inertia range."""
    noise_pos_std_max: float = 0.01
    """Largest position noise, m."""
    drag: float = 0.25
    """Linear drag coefficient used with the wind, N s/m."""
    planner_iterations: int = 3000
    """RRT* work budget of each flight (``planner.max_samples``: deterministic, unlike a time budget)."""
    threats: bool = False
    """Draw pop-ups and movers too (:func:`draw_threats`)."""
    n_popups: tuple[int, int] = (1, 2)
    """Inclusive range of the number of pop-ups (with ``threats``)."""
    n_movers: tuple[int, int] = (0, 1)
    """Inclusive range of the number of moving radars (with ``threats``)."""
    threat_range: tuple[float, float] = (60.0, 110.0)
    """Coverage radius range of the pop-ups and movers, m."""
    mover_speed: tuple[float, float] = (2.0, 5.0)
    """Ground speed range of the movers, m/s."""
    cruise_speed: float = 8.0
    """Speed used to time a pop-up's appearance on the route, m/s (the default trajectory.v_max)."""
    replan: bool = True
    """Fly a mission with threats with the online replanner (False: the safety filter alone)."""
    aim_at_plan: bool = True
    """Aim the threats at the plan flown without them (one more plan per flight; False: at the straight
    start -> goal line at ``cruise_speed``)."""


def flight_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of flight ``index`` of campaign ``seed`` (independent streams via SeedSequence)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def random_scenario(
    seed: int,
    index: int,
    spec: CampaignSpec | None = None,
    template: dict[str, Any] | None = None,
    route: Route | None = None,
) -> tuple[dict[str, Any], dict[str, float]]:
    """Draw flight ``index``'s scenario (as a dict) and the parameters that describe it (for the table).

    With ``spec.threats`` the threats are aimed at ``route`` (:func:`~radarfly.campaign.threats.draw_threats`;
    None: the straight line).
    """
    spec = spec or CampaignSpec()
    rng = flight_rng(seed, index)
    if template is not None:
        d = copy.deepcopy(template)
        d.pop("source", None)
        d["planner"] = {**d.get("planner", {}), "max_samples": spec.planner_iterations}
    else:
        d = _random_world(rng, spec)
    wind_speed = float(rng.uniform(0.0, spec.wind_max))
    wind_dir = float(rng.uniform(0.0, 2.0 * math.pi))
    gust = float(rng.uniform(0.0, spec.gust_std_max))
    mass_scale = float(rng.uniform(*spec.mass_scale))
    inertia_scale = float(rng.uniform(*spec.inertia_scale))
    noise = float(rng.uniform(0.0, spec.noise_pos_std_max))
    d["disturbance"] = {
        "wind": [wind_speed * math.cos(wind_dir), wind_speed * math.sin(wind_dir), 0.0],
        "gust_std": gust,
        "drag": [spec.drag] * 3,
        "mass_scale": mass_scale,
        "inertia_scale": inertia_scale,
        "noise_pos_std": noise,
    }
    d["seed"] = int(rng.integers(0, 2**31 - 1))
    d["name"] = f"campaign-{seed}-{index}"
    n_popups = n_movers = 0
    if spec.threats:
        n_popups, n_movers = draw_threats(rng, d, spec, route)
    params = {
        "n_radars": float(len(d["radars"])),
        "wind_speed": wind_speed,
        "gust_std": gust,
        "mass_scale": mass_scale,
        "inertia_scale": inertia_scale,
        "noise_pos_std": noise,
        "flight_seed": float(d["seed"]),
    }
    if spec.threats:
        params.update(n_popups=float(n_popups), n_movers=float(n_movers))
    return d, params


def _random_world(rng: np.random.Generator, spec: CampaignSpec) -> dict[str, Any]:
    s = spec.size
    hills = [
        {
            "x": float(rng.uniform(0.15 * s, 0.85 * s)),
            "y": float(rng.uniform(0.15 * s, 0.85 * s)),
            "height": float(rng.uniform(*spec.hill_height)),
            "sigma": float(rng.uniform(0.06 * s, 0.15 * s)),
        }
        for _ in range(int(rng.integers(spec.n_hills[0], spec.n_hills[1] + 1)))
    ]
    terrain: dict[str, Any] = {"kind": "hills", "hills": hills} if hills else {"kind": "flat"}
    # Start and goal in opposite corners (random which), radars in the middle band so they matter.
    corner = int(rng.integers(0, 4))
    a = np.array([0.07 * s, 0.07 * s])
    b = np.array([0.93 * s, 0.93 * s])
    if corner % 2:
        a[0], b[0] = b[0], a[0]
    if corner >= 2:
        a, b = b, a
    radars = []
    for i in range(int(rng.integers(spec.n_radars[0], spec.n_radars[1] + 1))):
        rr = float(rng.uniform(*spec.radar_range))
        for _ in range(50):
            xy = rng.uniform(0.2 * s, 0.8 * s, 2)
            if min(np.linalg.norm(xy - a), np.linalg.norm(xy - b)) > rr + 60.0:
                break
        radars.append({"name": f"R{i + 1}", "position": [float(xy[0]), float(xy[1])], "range": rr})
    return {
        "world": {
            "bounds": [
                [0.0, s],
                [0.0, s],
                [0.0, spec.ceiling + (max((h["height"] for h in hills), default=0.0))],
            ]
        },
        "terrain": terrain,
        "radars": radars,
        "mission": {
            "start": [float(a[0]), float(a[1]), 20.0],
            "goal": [float(b[0]), float(b[1]), 20.0],
            "clearance": 10.0,
            "margin": 10.0,
        },
        # A work budget, not a time budget: a flight must not depend on how loaded its worker is (the same
        # campaign seed gives the same rows on any machine, local or Dask; the replanner's too, by default).
        "planner": {"max_samples": spec.planner_iterations},
    }


def campaign_mission(
    seed: int,
    index: int,
    spec: CampaignSpec | None = None,
    template: dict[str, Any] | None = None,
) -> tuple[dict[str, Any], dict[str, float]]:
    """Flight ``index``'s scenario dict and parameters as the campaign flies it (:func:`run_one`).

    :func:`random_scenario`, with the threats of ``spec.threats`` aimed at the plan of the same mission
    without them when ``spec.aim_at_plan`` (one more plan; :class:`radarfly.PlanningError` when it fails).
    """
    d, params, _ = _campaign_mission(seed, index, spec, template)
    return d, params


def _campaign_mission(
    seed: int,
    index: int,
    spec: CampaignSpec | None,
    template: dict[str, Any] | None,
) -> tuple[dict[str, Any], dict[str, float], Plan | None]:
    """:func:`campaign_mission` and the plan without threats when it is also the flight's take-off plan.

    That is so when no drawn threat moves and the mission without threats has no timed radar: the take-off
    picture (``rf.plan``: the radars on at t = 0, standing still) is then that mission's world, with the
    same seed and work budget, so the planner returns the same plan (None otherwise).
    """
    from radarfly import pipeline

    d, params = random_scenario(seed, index, spec, template)
    if spec is None or not (spec.threats and spec.aim_at_plan):
        return d, params, None
    # the same mission without its threats, planned: the threats are aimed at that route
    plain = dataclasses.replace(spec, threats=False)
    nominal = pipeline.prepare_mission(Scenario.from_dict(random_scenario(seed, index, plain, template)[0]))
    route = trajectory_route(nominal.trajectory)
    d, params = random_scenario(seed, index, spec, template, route)
    assert nominal.world is not None  # a mission: planned in its world
    still = not nominal.world.has_timed_radars and params.get("n_movers", 0.0) == 0.0
    return d, params, nominal.plan if still else None


def _prepare(
    seed: int,
    index: int,
    controller: str,
    template: dict[str, Any] | None,
    spec: CampaignSpec | None,
    share_plan: bool,
) -> tuple[dict[str, Any], PreparedMission | None, float]:
    """Flight ``index``'s row so far, its prepared mission and the wall time that took, s.

    The mission is None when the row is finished already (a failure before the flight).
    """
    from radarfly import pipeline

    t0 = time.perf_counter()
    row: dict[str, Any] = {"index": int(index), "campaign_seed": int(seed), "controller": controller}
    try:
        d, params, plan = _campaign_mission(seed, index, spec, template)
        row.update(params)
        try:
            scn = Scenario.from_dict(d)
        except ScenarioError as exc:
            return _finish(row, "invalid_scenario", str(exc), t0), None, 0.0
        replan = None if spec is None or spec.replan else False
        prep = pipeline.prepare_mission(scn, scn.seed, replan=replan, plan=plan if share_plan else None)
    except PlanningError as exc:
        return _finish(row, "planning_failed", exc.reason, t0), None, 0.0
    except Exception as exc:  # noqa: BLE001 - failures are data: record, never crash the campaign
        return _error(row, exc, t0), None, 0.0
    return row, prep, time.perf_counter() - t0


def _flown(row: dict[str, Any], result: FlightResult, t0: float) -> dict[str, Any]:
    """The row of a flown mission (``t0``: when its wall time started)."""
    row.update({k: _scalar(result.metrics.get(k)) for k in METRIC_KEYS})
    if "encounters" in result.info:  # a world with radars that appear or move (pipeline.fly_prepared)
        row.update(encounter_columns(result.info["encounters"]))
    status = result.status
    return _finish(row, "ok" if status == "ok" else "failed", "" if status == "ok" else str(status), t0)


def _error(row: dict[str, Any], exc: Exception, t0: float) -> dict[str, Any]:
    tb = traceback.format_exc(limit=3).strip().splitlines()[-1]
    return _finish(row, "error", f"{type(exc).__name__}: {exc} [{tb}]", t0)


def run_one(
    seed: int,
    index: int,
    controller: str = "lpv-mpc-itasmc",
    template: dict[str, Any] | None = None,
    spec: CampaignSpec | None = None,
) -> dict[str, Any]:
    """Fly flight ``index``; always returns a row (failures included), never raises.

    Every plan made afresh and the flight alone (:func:`radarfly.pipeline.fly_prepared`): the
    specification of :func:`run_batch`.
    """
    from radarfly import pipeline

    t0 = time.perf_counter()
    row, prep, _ = _prepare(seed, index, controller, template, spec, share_plan=False)
    if prep is None:
        return row
    try:
        return _flown(row, pipeline.fly_prepared(prep, controller), t0)
    except Exception as exc:  # noqa: BLE001 - failures are data: record, never crash the campaign
        return _error(row, exc, t0)


def run_batch(
    seed: int,
    indices: Sequence[int],
    controller: str = "lpv-mpc-itasmc",
    template: dict[str, Any] | None = None,
    spec: CampaignSpec | None = None,
) -> list[dict[str, Any]]:
    """The rows of the flights ``indices``, flown together in lockstep; equal to :func:`run_one`'s.

    Each mission is prepared alone (its take-off plan reused from the plan the threats were aimed at when
    it is the same plan, :func:`_campaign_mission`), then all are flown by
    :func:`radarfly.pipeline.fly_prepared_many` when the controller has an array form, else one by one.
    The rows equal :func:`run_one`'s but for
    ``wall_time_s``: a row's preparation plus its share of the lockstep's time. An exception outside a
    flight's own controller (which stops that flight alone) flies the batch again one flight at a time, as
    :func:`run_one` does, so that its row is the error it would be there.
    """
    from radarfly import pipeline

    rows: list[dict[str, Any]] = []
    todo: list[tuple[dict[str, Any], PreparedMission, float]] = []
    for index in indices:
        row, prep, took = _prepare(seed, index, controller, template, spec, share_plan=True)
        if prep is None:
            rows.append(row)
        else:
            todo.append((row, prep, took))
    t0 = time.perf_counter()
    results = None
    # an array form steps the batch as arrays; objects in lockstep would gain only the plant's share
    if len(todo) > 1 and _has_array_form(controller):
        try:
            results = pipeline.fly_prepared_many([p for _, p, _ in todo], controller, batch=len(todo))
        except Exception:  # noqa: BLE001 - one flight's failure must not take the others' rows with it
            results = None
    share = (time.perf_counter() - t0) / max(1, len(todo))
    for j, (row, prep, took) in enumerate(todo):
        start = time.perf_counter() - took
        if results is None:
            try:
                rows.append(_flown(row, pipeline.fly_prepared(prep, controller), start))
            except Exception as exc:  # noqa: BLE001 - failures are data, as in run_one
                rows.append(_error(row, exc, start))
            continue
        rows.append(_flown(row, results[j], start - share))
    return sorted(rows, key=lambda r: int(r["index"]))


def _scalar(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    return v


def _finish(row: dict[str, Any], status: str, reason: str, t0: float) -> dict[str, Any]:
    row["status"] = status
    row["reason"] = reason
    row["wall_time_s"] = time.perf_counter() - t0
    for k in METRIC_KEYS:
        row.setdefault(k, None)
    return row


def _row_path(out: Path, index: int) -> Path:
    return out / "flights" / f"flight-{index:06d}.parquet"


def write_row(out: Path, row: dict[str, Any]) -> None:
    """Write one flight's row atomically (tmp + rename): an existing file is always complete."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = _row_path(out, int(row["index"]))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    clean = {k: [_arrow_value(v)] for k, v in row.items()}
    pq.write_table(pa.table(clean), tmp)
    os.replace(tmp, path)


def _arrow_value(v: Any) -> Any:
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    if isinstance(v, list):  # detection_probability_per_radar: its values, space-separated
        return " ".join(f"{float(x):.6g}" for x in v)
    if isinstance(v, int | float | np.number):
        f = float(v)
        return f if math.isfinite(f) else None
    return str(v)


def done_indices(out: Path) -> set[int]:
    """Indices of the flights already on disk."""
    folder = out / "flights"
    if not folder.is_dir():
        return set()
    return {int(p.stem.split("-")[1]) for p in folder.glob("flight-*.parquet")}


def consolidate(out: Path) -> pa.Table:
    """Read every flight file into one pyarrow Table sorted by index and write ``OUT/campaign.parquet``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted((out / "flights").glob("flight-*.parquet"))
    if not files:
        return pa.table({})
    tables = [pq.read_table(f) for f in files]
    table = pa.concat_tables(tables, promote_options="permissive").sort_by("index")
    pq.write_table(table, out / "campaign.parquet")
    return table


def run_campaign(
    n: int,
    seed: int,
    out: str | Path,
    *,
    controller: str = "lpv-mpc-itasmc",
    template: str | Path | None = None,
    workers: int = 1,
    dask_address: str | None = None,
    dask_client: Client | None = None,
    spec: CampaignSpec | None = None,
    progress: Callable[[int, int, dict[str, Any]], None] | None = None,
    batch: int | None = CAMPAIGN_BATCH,
) -> pa.Table:
    """Run (or resume) a campaign of ``n`` flights; returns the consolidated pyarrow Table.

    ``workers`` local processes (1: in this process), or a Dask cluster: an existing ``dask_client`` or the
    scheduler at ``dask_address``. Each task is up to ``batch`` missions flown together (:func:`run_batch`;
    fewer so that every worker gets one), its rows written when it ends; one mission per task when the
    controller has no array form (the cascade's objects gain nothing in lockstep); None: one mission per
    task and every plan made afresh (:func:`run_one`). The rows are the same (``wall_time_s`` aside).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tmpl = _load_template(template)
    todo = [i for i in range(n) if i not in done_indices(out)]
    total, finished = n, n - len(todo)
    dask = dask_client is not None or dask_address is not None
    if batch is not None and not _has_array_form(controller):
        _tasks(todo, batch, 1)  # checks batch
        batch = 1  # no lockstep to gain: one mission per task (balanced over the workers), plans shared
    tasks = _tasks(todo, batch, 2 if dask else workers)
    if dask:
        rows = _run_dask(tasks, seed, controller, tmpl, spec, dask_client, dask_address)
    elif workers > 1:
        rows = _run_processes(tasks, seed, controller, tmpl, spec, workers)
    else:
        rows = (row for task in tasks for row in _run_task(task, seed, controller, tmpl, spec))
    try:
        for row in rows:
            write_row(out, row)
            finished += 1
            if progress is not None:
                progress(finished, total, row)
    finally:
        table = consolidate(out)
    return table


def _load_template(template: str | Path | None) -> dict[str, Any] | None:
    if template is None:
        return None
    from radarfly.scenario import load_scenario

    scn = load_scenario(template)  # validates; the dict keeps the absolute DEM path
    data = tomllib.loads(Path(template).read_text())
    if scn.terrain.kind == "dem":
        data["terrain"]["file"] = scn.terrain.file
    return data


def _has_array_form(controller: str) -> bool:
    """Tell whether ``controller`` steps as arrays in the lockstep (PID, LQR, the cascade)."""
    from radarfly.control import make_controller
    from radarfly.control.batch import batched_controller
    from radarfly.control.batch_cascade import batched_cascade
    from radarfly.vehicle import VehicleParams

    try:
        ctrl = [make_controller(controller, VehicleParams())]
        return batched_controller(ctrl) is not None or batched_cascade(ctrl) is not None
    except Exception:  # noqa: BLE001 - an unknown name: each flight records its own error row
        return False


def _tasks(todo: list[int], batch: int | None, workers: int) -> list[int | list[int]]:
    """The campaign's tasks: single indices (``batch`` None) or runs of up to ``batch`` indices.

    The runs are of equal length (within one) and their number a multiple of ``workers``, so that the
    workers finish together.
    """
    if batch is None:
        return list(todo)
    if not (isinstance(batch, int) and not isinstance(batch, bool) and batch >= 1):
        raise ValueError(f"batch must be an integer >= 1 or None, got {batch!r}")
    if not todo:
        return []
    workers = max(1, workers)
    n_runs = min(len(todo), workers * math.ceil(math.ceil(len(todo) / batch) / workers))
    return [[int(i) for i in run] for run in np.array_split(np.array(todo, dtype=int), n_runs) if len(run)]


def _run_task(
    task: int | list[int],
    seed: int,
    controller: str,
    template: dict[str, Any] | None,
    spec: CampaignSpec | None,
) -> list[dict[str, Any]]:
    """The rows of one task: a single mission (:func:`run_one`) or a batch (:func:`run_batch`)."""
    if isinstance(task, int):
        return [run_one(seed, task, controller, template, spec)]
    return run_batch(seed, task, controller, template, spec)


def _run_processes(
    tasks: list[int | list[int]],
    seed: int,
    controller: str,
    tmpl: dict[str, Any] | None,
    spec: CampaignSpec | None,
    workers: int,
) -> Iterable[dict[str, Any]]:
    fly = functools.partial(_run_task, seed=seed, controller=controller, template=tmpl, spec=spec)
    # as they complete (each task's rows written on arrival); closing the stream cancels the tasks not started
    for rows in process_map(fly, tasks, workers=workers, ordered=False):
        yield from rows


def _run_dask(
    tasks: list[int | list[int]],
    seed: int,
    controller: str,
    tmpl: dict[str, Any] | None,
    spec: CampaignSpec | None,
    client: Any,
    address: str | None,
) -> Iterable[dict[str, Any]]:
    from distributed import Client
    from distributed import as_completed as dask_completed

    own = client is None
    if own:
        client = Client(address, timeout="10s")
    try:
        futures = client.map(
            _run_task, tasks, seed=seed, controller=controller, template=tmpl, spec=spec, pure=False
        )
        for fut in dask_completed(futures):
            yield from fut.result()
    finally:
        if own:
            client.close()


def summarize(table: pa.Table) -> dict[str, Any]:
    """Counts and distributions of a campaign table (for the summary and the benchmark)."""
    rows = table.to_pylist()
    status: dict[str, int] = {}
    for r in rows:
        status[r["status"]] = status.get(r["status"], 0) + 1
    ok = [r for r in rows if r["status"] == "ok"]

    def dist(key: str) -> dict[str, float]:
        vals = np.array([r[key] for r in ok if r.get(key) is not None], dtype=float)
        if vals.size == 0:
            return {}
        return {
            "min": float(vals.min()),
            "p5": float(np.percentile(vals, 5)),
            "median": float(np.median(vals)),
            "p95": float(np.percentile(vals, 95)),
            "max": float(vals.max()),
        }

    flown = [r for r in rows if r.get("detected_steps") is not None]
    summary = {
        "flights": len(rows),
        "status": status,
        "detected_steps_total": int(sum(r["detected_steps"] or 0 for r in flown)),
        "flights_detected": int(sum(1 for r in flown if (r["detected_steps"] or 0) > 0)),
        "terrain_collisions": int(sum(1 for r in rows if "terrain" in (r.get("reason") or "").lower())),
        "unhandled_exceptions": status.get("error", 0),
        "reached_goal": int(sum(1 for r in ok if r.get("reached_goal"))),
        "min_radar_margin_m": dist("min_radar_margin_m"),
        "rmse_pos_m": dist("rmse_pos_m"),
        "exposure_integral": dist("exposure_integral"),
        "detection_probability": dist("detection_probability"),
    }
    if any(r.get("encounters") is not None for r in rows):  # threats drawn: the encounters apart
        summary["encounters"] = _encounter_summary(rows)
    return summary


def _encounter_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Encounter totals of a campaign with threats (:mod:`radarfly.sim.encounters`).

    The target is 0 detected steps in every avoidable one; the unavoidable ones are counted apart, with
    their times to get out.
    """
    met = [r for r in rows if r.get("encounters") is not None]
    n_all = int(sum(r["encounters"] for r in met))
    n_unavoidable = int(sum(r["encounters_unavoidable"] for r in met))
    exits = np.array(
        [float(x) for r in met for x in (r.get("time_to_exit_s_list") or "").split()], dtype=float
    )
    return {
        "flights": len(met),
        "avoidable": n_all - n_unavoidable,
        "avoidable_detected": int(sum(r["avoidable_encounters_detected"] for r in met)),
        "avoidable_detected_steps": int(sum(r["avoidable_detected_steps"] for r in met)),
        "unavoidable": n_unavoidable,
        "unavoidable_detected_steps": int(sum(r["unavoidable_detected_steps"] for r in met)),
        "time_to_exit_s": {
            "median": float(np.median(exits)),
            "p95": float(np.percentile(exits, 95)),
            "max": float(exits.max()),
        }
        if exits.size
        else {},
    }
