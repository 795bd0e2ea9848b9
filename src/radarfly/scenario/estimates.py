"""Estimates of what a scenario will cost before it runs: planning memory, table-building time, plant steps.

Every estimate is a count the scenario fixes (voxels, samples of the longest edge, horizon-table cells,
plant steps) times a stated per-unit cost below, measured on the development machine (2 cores, loaded by
other jobs; docs/planner.md, "Estimates and refusals"). They are used twice:

- at load (:meth:`radarfly.Scenario.from_dict`): an input whose estimate exceeds the machine's means is
  refused in one line naming the field and the estimate (:func:`check_estimates`,
  :func:`check_world_estimates`), instead of a ``MemoryError`` traceback or a flight that runs for hours;
- by ``radarfly check`` (printed, :func:`estimate`) and ``radarfly fly`` (a warning before a long flight).

This module imports neither the scenario nor the world at module level (the scenario is duck-typed), so
``radarfly.scenario`` can call it without an import cycle.
"""

from __future__ import annotations

import math
import os
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from radarfly.errors import ScenarioError

if TYPE_CHECKING:
    from radarfly.interfaces import ScenarioLike

#: Wall time of building one horizon-table cell (one azimuth x one range bin), s: 0.40-0.44 us measured
#: on the ridge (hills) and Jacksboro (DEM) worlds, rounded up.
TABLE_CELL_S = 4.5e-7
#: Wall time of setting up one horizon table whatever its size, s: 3,000 tables of 5 m radars took 22 s
#: for 17 M cells (7.7 s of cells), so about 5 ms each.
TABLE_S = 5.0e-3
#: Bytes held per horizon-table cell while planning: the table, its stacked copy in the validity checker
#: and the build's temporaries (3 float64).
TABLE_CELL_BYTES = 24
#: Wall time of one plant sub-step of the closed loop (RK4, the CBF's world columns), s (measured: a 10 s
#: flight at plant_dt 0.005 and at 0.0005 s, the difference over the extra sub-steps).
PLANT_STEP_S = 1.0e-4
#: Wall time of one controller step (LPV-MPC + IT-ASMC + CBF), s (the same measurement).
CONTROL_STEP_S = 6.0e-4
#: Controller period used by the flight estimate when the scenario sets none, s (the default controllers').
DEFAULT_CONTROL_DT = 0.01
#: A flight of more plant steps than this is refused at load (about an hour of wall time here).
MAX_PLANT_STEPS = 20_000_000
#: ``radarfly fly`` warns before a flight estimated to take longer than this, s of wall time.
LONG_FLIGHT_S = 600.0
#: Bytes per voxel of the ``grid`` backend: the points, their validity, the 13 neighbour pairs per voxel,
#: the valid edges, their lengths and the sparse graph (an upper bound; measured 1.3-1.5 kB).
GRID_VOXEL_BYTES = 1500
#: Edges the grid backend checks per call (``planning.grid._EDGE_CHUNK``).
GRID_EDGE_CHUNK = 200_000
#: Bytes per edge sample while checking it: the point, its owner/step/parameter, the terrain height, and
#: per radar the offsets, distance and masks (measured 130 B with 5 radars on the grid backend; rounded up).
SAMPLE_BYTES = 80
#: Additional bytes per edge sample and radar.
SAMPLE_RADAR_BYTES = 40
#: Bytes per DEM cell while loading: the file's array, its float64 copy and the cropped/shifted copy.
DEM_CELL_BYTES = 24


def memory_limit_bytes() -> int:
    """The planning memory an input may need: half the machine's physical memory, at most 8 GiB."""
    try:
        total = int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # not a POSIX system: assume 8 GiB
        total = 16 * 2**30
    return int(min(8 * 2**30, total // 2))


def human_bytes(n: float) -> str:
    """``1536`` -> ``"1.5 KiB"``; binary units up to EiB."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024.0 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1024.0
    return f"{n:.3g} EiB"  # pragma: no cover - the loop returns


def human_seconds(s: float) -> str:
    """``95`` -> ``"1.6 min"``, ``7200`` -> ``"2 h"``."""
    if s < 120.0:
        return f"{s:.3g} s"
    if s < 7200.0:
        return f"{s / 60.0:.3g} min"
    return f"{s / 3600.0:.3g} h"


# ---- counts the scenario fixes (no world needed) --------------------------------------------------------


def grid_shape(scn: ScenarioLike) -> tuple[int, int, int]:
    """Voxels of the ``grid`` backend per axis: the bounds (shrunk by the planner's buffer) / resolution."""
    b = scn.world.as_array()
    res = float(scn.planner.grid_resolution)
    return tuple(int(math.floor((hi - lo) / res + 1e-9)) + 1 for lo, hi in b)  # type: ignore[return-value]


def grid_bytes(scn: ScenarioLike) -> float:
    """Memory of the ``grid`` backend, B: the voxels and one chunk of edge checks."""
    nx, ny, nz = grid_shape(scn)
    voxels = float(nx) * ny * nz
    samples = math.ceil(float(scn.planner.grid_resolution) * math.sqrt(3.0) / scn.planner.edge_resolution) + 1
    chunk = min(13.0 * voxels, GRID_EDGE_CHUNK) * samples * sample_bytes(len(scn.radars))
    return voxels * GRID_VOXEL_BYTES + chunk


def sample_bytes(n_radars: int) -> int:
    """Bytes of one edge sample being checked against ``n_radars`` radars."""
    return SAMPLE_BYTES + SAMPLE_RADAR_BYTES * n_radars


def longest_edge_bytes(scn: ScenarioLike) -> float:
    """Memory of checking the longest edge a planner may try (the bounds' diagonal), B.

    The straight line from start to goal is the first edge every backend checks; a lattice edge or a
    shortcut can span the whole volume too.
    """
    b = scn.world.as_array()
    diag = float(np.linalg.norm(b[:, 1] - b[:, 0]))
    return (diag / float(scn.planner.edge_resolution) + 1.0) * sample_bytes(len(scn.radars))


def mission_distance(scn: ScenarioLike) -> float:
    """Straight-line distance from start to goal, ignoring the terrain under them, m (a lower bound)."""
    s = np.asarray(scn.mission.start, dtype=float)
    g = np.asarray(scn.mission.goal, dtype=float)
    return float(np.linalg.norm(g[:2] - s[:2]))


def control_dt(scn: ScenarioLike) -> float:
    """The controller's period, s (``controller.dt`` when set, else :data:`DEFAULT_CONTROL_DT`)."""
    dt = scn.controller.model_dump().get("dt")
    return float(dt) if isinstance(dt, int | float) and dt > 0 else DEFAULT_CONTROL_DT


def flight_time(scn: ScenarioLike, trajectory_s: float | None = None) -> float:
    """Simulated seconds of the mission's flight, capped by ``sim.max_time_s``.

    The trajectory's ``trajectory_s`` (default: a lower bound, the straight distance at ``trajectory.v_max``)
    + ``sim.extra_time_s``.
    """
    traj = mission_distance(scn) / float(scn.trajectory.v_max) if trajectory_s is None else trajectory_s
    return min(traj + float(scn.sim.extra_time_s), float(scn.sim.max_time_s))


def plant_steps(scn: ScenarioLike, sim_time_s: float | None = None) -> float:
    """Plant sub-steps of a flight of ``sim_time_s`` (default :func:`flight_time`)."""
    t = flight_time(scn) if sim_time_s is None else sim_time_s
    ctrl = control_dt(scn)
    n_sub = max(1, round(ctrl / float(scn.sim.plant_dt)))  # the simulator's own rounding (radarfly.sim)
    return t / ctrl * n_sub


def flight_wall_s(scn: ScenarioLike, sim_time_s: float | None = None) -> float:
    """Estimated wall time of a flight of ``sim_time_s`` simulated seconds (default :func:`flight_time`)."""
    t = flight_time(scn) if sim_time_s is None else sim_time_s
    return plant_steps(scn, t) * PLANT_STEP_S + t / control_dt(scn) * CONTROL_STEP_S


def dem_shape(path: str | Path) -> tuple[int, ...] | None:
    """Shape of a DEM file's elevation array read from its header, without loading it (None: unknown).

    ``.npz``: the ``elevation.npy`` member's header; a GeoTIFF: its size if rasterio is installed.
    """
    p = Path(path)
    if p.suffix.lower() == ".npz":
        try:
            with zipfile.ZipFile(p) as zf, zf.open("elevation.npy") as f:
                version = np.lib.format.read_magic(f)
                read = np.lib.format.read_array_header_1_0
                if version != (1, 0):
                    read = np.lib.format.read_array_header_2_0
                shape, _order, _dtype = read(f)
            return tuple(int(n) for n in shape)
        except Exception:  # a broken file: the loader itself says what is wrong with it
            return None
    try:
        import rasterio  # type: ignore[import-not-found, import-untyped, unused-ignore]

        with rasterio.open(p) as src:
            return (int(src.height), int(src.width))
    except Exception:
        return None


def check_grid(scn: ScenarioLike) -> None:
    """Refuse a ``grid`` backend whose voxels cannot fit in memory (naming ``planner.grid_resolution``)."""
    need, limit = grid_bytes(scn), memory_limit_bytes()
    if need > limit:
        nx, ny, nz = grid_shape(scn)
        raise ScenarioError(
            "planner.grid_resolution",
            f"grid of {nx:,} x {ny:,} x {nz:,} voxels needs {human_bytes(need)} "
            f"(limit {human_bytes(limit)}): raise planner.grid_resolution",
        )


def check_estimates(scn: ScenarioLike) -> None:
    """Refuse, at load, the inputs that cannot run within the machine's means (no world needed).

    Raises :class:`ScenarioError` naming the field and giving the estimate: a DEM too large to load, a
    ``grid`` backend whose voxels do not fit, bounds whose longest edge cannot be sampled, a flight of
    more than :data:`MAX_PLANT_STEPS` plant steps.
    """
    limit = memory_limit_bytes()
    if scn.terrain.kind == "dem" and scn.terrain.file:
        shape = dem_shape(scn.terrain.file)
        if shape is not None and len(shape) == 2:
            need = float(shape[0]) * shape[1] * DEM_CELL_BYTES
            if need > limit:
                raise ScenarioError(
                    "terrain.file",
                    f"DEM of {shape[0]:,} x {shape[1]:,} cells needs {human_bytes(need)} to load "
                    f"(limit {human_bytes(limit)}): coarsen or cut the file",
                )
    if scn.planner.backend == "grid":
        check_grid(scn)
    need = longest_edge_bytes(scn)
    if need > limit:
        raise ScenarioError(
            "world.bounds",
            "an edge across the bounds sampled every planner.edge_resolution = "
            f"{scn.planner.edge_resolution:g} m "
            f"against {len(scn.radars):,} radars needs {human_bytes(need)} (limit {human_bytes(limit)}): "
            "shrink world.bounds",
        )
    steps = plant_steps(scn)
    if steps > MAX_PLANT_STEPS:
        raise ScenarioError(
            "sim.plant_dt",
            f"the flight of about {flight_time(scn):.0f} s at plant_dt {scn.sim.plant_dt:g} s is {steps:.3g} "
            f"plant steps (limit {MAX_PLANT_STEPS:.0e}, about {human_seconds(flight_wall_s(scn))} of wall "
            "time): "
            "raise sim.plant_dt or lower sim.max_time_s",
        )


# ---- estimates that need the world (its radars' table layouts) ------------------------------------------


class _TableLayout(Protocol):
    """A horizon table's layout (:class:`radarfly.world.horizon.HorizonTable`)."""

    @property
    def azimuths(self) -> np.ndarray: ...
    @property
    def ranges(self) -> np.ndarray: ...


class _LaidOutRadar(Protocol):
    """A bound radar (:class:`radarfly.world.Radar`): its horizon table's layout."""

    @property
    def horizon(self) -> _TableLayout | None: ...


class _GriddedTerrain(Protocol):
    """A terrain (:class:`radarfly.world.Terrain`): its elevation grid, if any."""

    @property
    def grid(self) -> tuple[np.ndarray, float, tuple[float, float]] | None: ...


class EstimatedWorld(Protocol):
    """What the estimates read of a built world (:class:`radarfly.world.World`)."""

    @property
    def radars(self) -> Sequence[_LaidOutRadar]:
        """The world's radars, bound to its terrain."""
        ...

    @property
    def terrain(self) -> _GriddedTerrain:
        """The world's terrain."""
        ...



def table_cells(world: EstimatedWorld) -> list[int]:
    """Cells of each bound radar's horizon table (azimuths x range bins), from its layout (not built)."""
    out = []
    for r in world.radars:
        h = r.horizon
        out.append(0 if h is None else len(h.azimuths) * len(h.ranges))
    return out


def check_world_estimates(scn: ScenarioLike, world: EstimatedWorld) -> None:
    """Refuse a world whose line-of-sight tables cannot fit in memory (naming ``radars``)."""
    cells = table_cells(world)
    need = float(sum(cells)) * TABLE_CELL_BYTES
    limit = memory_limit_bytes()
    if need > limit:
        k = int(np.argmax(cells))
        raise ScenarioError(
            "radars",
            f"line-of-sight tables of {len(cells):,} radars ({sum(cells):,} cells) need {human_bytes(need)} "
            f"(limit {human_bytes(limit)}): fewer radars or shorter ranges (the largest is radars[{k}])",
        )


@dataclass(frozen=True)
class Estimates:
    """What a scenario is estimated to cost (the figures ``radarfly check`` prints)."""

    planning_bytes: float
    """Planning memory, B: the tables, the DEM, the longest edge check (+ the voxels for ``grid``)."""
    table_cells: int
    """Horizon-table cells of all radars."""
    table_build_s: float
    """Wall time to build the tables from cold, s (:data:`TABLE_CELL_S` a cell, :data:`TABLE_S` a table)."""
    flight_time_s: float
    """Simulated time of the flight, s (lower bound: straight distance at v_max, + extra, capped)."""
    plant_steps: float
    """Plant sub-steps of that flight."""
    flight_wall_s: float
    """Wall time of that flight, s."""

    def lines(self) -> list[tuple[str, str]]:
        """(item, value) rows for a table."""
        return [
            ("planning memory (est.)", human_bytes(self.planning_bytes)),
            (
                "line-of-sight tables (est.)",
                f"{self.table_cells:,} cells, {human_seconds(self.table_build_s)} to build from cold",
            ),
            (
                "flight (est.)",
                f">= {self.flight_time_s:.0f} s simulated, {self.plant_steps:,.0f} plant steps, "
                f"about {human_seconds(self.flight_wall_s)} of wall time",
            ),
        ]


def estimate(scn: ScenarioLike, world: EstimatedWorld) -> Estimates:
    """The estimates of a scenario on its (built) world."""
    cells = table_cells(world)
    grid = world.terrain.grid
    dem = float(grid[0].size) * 8.0 if grid is not None else 0.0
    mem = float(sum(cells)) * TABLE_CELL_BYTES + dem + longest_edge_bytes(scn)
    if scn.planner.backend == "grid":
        mem += grid_bytes(scn)
    t = flight_time(scn)
    return Estimates(
        planning_bytes=mem,
        table_cells=int(sum(cells)),
        table_build_s=float(sum(cells)) * TABLE_CELL_S + len(cells) * TABLE_S,
        flight_time_s=t,
        plant_steps=plant_steps(scn, t),
        flight_wall_s=flight_wall_s(scn, t),
    )
