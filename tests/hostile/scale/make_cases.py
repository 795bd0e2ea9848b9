"""Write the hostile-but-valid scale corpus (issue 15): ``python tests/hostile/scale/make_cases.py``.

Each case is the ridge scenario with one thing pushed far; its first line says what must happen:
``# expect: <field>`` (refused at load naming that field, one line from ``radarfly check``) or
``# expect: bounded`` (accepted; planning with a small budget returns a plan or a PlanningError within
the budget, and the flight's plant steps are within the limit) or ``# expect: bounded-slow`` (accepted;
the cold table build takes longer than a fast test allows, so the test checks the load and the
estimate ``radarfly check`` prints, the bound of the run). The files are committed; this script
documents how they were made (seeded) and remakes them.
"""

from __future__ import annotations

import copy
import io
import tomllib
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).parent
RIDGE = HERE.parents[2] / "scenarios" / "ridge.toml"


def ridge() -> dict[str, Any]:
    return tomllib.loads(RIDGE.read_text())


def radars(n: int, lo: float, hi: float, rng_m: float, seed: int) -> list[dict[str, Any]]:
    xy = np.random.default_rng(seed).uniform(lo, hi, size=(n, 2))
    return [{"position": [round(float(x), 1), round(float(y), 1)], "range": rng_m} for x, y in xy]


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v + '"'
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return repr(float(v)) if isinstance(v, float) else str(v)


def dumps(data: dict[str, Any]) -> str:
    """TOML of a scenario: scalars, then one table per section, ``[[radars]]`` last (no tomli_w here)."""
    top = [f"{k} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict) and k != "radars"]
    out = "\n".join(top) + "\n"
    for k, v in data.items():
        if isinstance(v, dict):
            out += f"\n[{k}]\n" + "".join(f"{kk} = {_value(vv)}\n" for kk, vv in v.items())
    for r in data.get("radars", []):
        out += "\n[[radars]]\n" + "".join(f"{kk} = {_value(vv)}\n" for kk, vv in r.items())
    return out


def write(name: str, expect: str, what: str, data: dict[str, Any]) -> None:
    text = f"# expect: {expect}\n# {what}\n" + dumps(data)
    (HERE / f"{name}.toml").write_text(text)


def dem_20000() -> None:
    """A 20,000 x 20,000-cell DEM (uint8 zeros, 1 m cells), deflated: 400 MB of array in 390 KB.

    Deflate, not bzip2 or LZMA: zipfile reads a deflated member in bounded pieces, so the loader's header
    check reads a few bytes; a bzip2 member decompresses hundreds of MB at the first read.
    """
    header = io.BytesIO()  # numpy's own .npy header (magic included), then the rows streamed
    np.lib.format.write_array_header_1_0(
        header,
        {
            "descr": np.lib.format.dtype_to_descr(np.dtype(np.uint8)),
            "fortran_order": False,
            "shape": (20_000, 20_000),
        },
    )
    row = bytes(20_000)
    with zipfile.ZipFile(
        HERE / "dem_20000.npz", "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9
    ) as zf:
        with zf.open("elevation.npy", "w", force_zip64=True) as f:
            f.write(header.getvalue())
            for _ in range(20_000):
                f.write(row)
        zf.writestr("dx.npy", _npy(np.array(1.0)))
        zf.writestr("dy.npy", _npy(np.array(1.0)))


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def main() -> None:
    d = ridge()
    d["planner"] = {"backend": "grid", "grid_resolution": 0.05}
    write("grid_resolution_tiny", "planner.grid_resolution", "a 5 cm voxel grid over 1 km x 1 km x 200 m", d)

    d = ridge()
    d["world"]["bounds"] = [[0.0, 1.0e6], [0.0, 1.0e6], [0.0, 200.0]]
    d["mission"]["goal"] = [990_000.0, 990_000.0, 20.0]
    write("bounds_1000km", "bounded", "1,000 km x 1,000 km bounds, the ridge's five radars", d)

    d = copy.deepcopy(d)
    d["radars"] = radars(3000, 1.0e5, 9.0e5, 5.0, seed=15)
    write(
        "bounds_1000km_3000_radars",
        "world.bounds",
        "1,000 km bounds and 3,000 radars: one edge cannot be checked",
        d,
    )

    d = ridge()
    d["radars"] = radars(3000, 100.0, 900.0, 5.0, seed=15)
    write("radars_3000", "bounded-slow", "3,000 radars of 5 m range on 1 km (issue 15)", d)

    d = ridge()
    d["world"]["bounds"] = [[0.0, 10_000.0], [0.0, 10_000.0], [0.0, 300.0]]
    d["mission"]["goal"] = [9_950.0, 9_950.0, 20.0]
    d["radars"] = radars(600, 1_500.0, 8_500.0, 1_000.0, seed=16)
    write("radars_600_long_range", "radars", "600 radars of 1 km range on 10 km: tables that cannot fit", d)

    d = ridge()
    d["sim"] = {"plant_dt": 1.0e-6}
    write("plant_dt_1us", "sim.plant_dt", "a 1 microsecond plant step (1.6e8 steps)", d)

    d = ridge()
    d["sim"] = {"max_time_s": 1.0e5}
    write(
        "max_time_100000s",
        "bounded",
        "max_time_s = 100,000 s: a cap, the flight still ends with its trajectory",
        d,
    )

    d = ridge()
    d["planner"] = {"max_iterations": 10_000_000, "time_budget_s": 3600.0}
    write(
        "iterations_1e7_budget_3600s",
        "bounded",
        "1e7 samples and an hour of budget (the test sets a small one)",
        d,
    )

    d = ridge()
    d["terrain"] = {"kind": "dem", "file": "dem_20000.npz"}
    write("dem_20000_cells", "terrain.file", "a DEM of 20,000 x 20,000 cells (3 GiB as float64)", d)
    dem_20000()

    d = ridge()
    d["radars"][0]["range"] = 1.0e6
    write("radar_range_1e6", "radars[0].range", "a radar of 1,000 km range on a 1 km world", d)

    d = ridge()
    d["world"]["bounds"] = [[0.0, 52_000.0], [0.0, 2_000.0], [0.0, 300.0]]
    d["mission"]["start"] = [500.0, 1_000.0, 20.0]
    d["mission"]["goal"] = [50_500.0, 1_000.0, 20.0]
    d["trajectory"] = {"v_max": 0.1}
    d["radars"] = [{"position": [25_000.0, 100.0], "range": 300.0}]
    d["terrain"] = {"kind": "flat"}
    write(
        "mission_50km_at_0.1mps",
        "bounded",
        "a 50 km mission at v_max 0.1 m/s: the flight is cut at max_time_s",
        d,
    )

    d = ridge()
    d["planner"] = {"step_size": 1.0e6, "goal_bias": 0.99}
    write("step_size_1e6", "bounded", "a steering distance of 1,000 km and a goal bias of 0.99", d)

    d = ridge()
    d["terrain"]["hills"].append({"x": 500.0, "y": 500.0, "height": 1.0, "sigma": 0.01})
    write("hill_sigma_1cm", "bounded-slow", "a 1 cm hill: the finest table resolution, capped bins", d)


if __name__ == "__main__":
    import sys

    main() if "--dem-only" not in sys.argv else dem_20000()
