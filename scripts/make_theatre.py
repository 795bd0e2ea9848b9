"""Make the theatre-scale bundled scenario: ``python scripts/make_theatre.py [--seed N]``.

Writes ``scenarios/data/theatre_dem.npz`` (a synthetic DEM, 20 km x 20 km at 40 m cells, 501 x 501, heights
in metres as float16 - 0.25 m steps at the top, finer below; SRTM ships whole metres - deflated: 0.37 MB)
and ``scenarios/theatre.toml`` (60 radars, a mission across the theatre). Everything is drawn from one
seeded ``numpy.random.Generator``, so the same seed gives the same files (tests/test_theatre.py re-makes
them and compares).

The terrain is fractal noise (random phases, power spectrum ~ k^-3.2 between 400 m and 20 km wavelengths)
plus a few broad ridges and valleys, scaled to 0-420 m. The radars are placed uniformly at random, at
least their range + 600 m from the start and the goal, with ranges 400-1,200 m and masts 8-30 m.
"""

from __future__ import annotations

import argparse
import io
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SIZE_M = 20_000.0
CELL_M = 40.0
N_CELLS = int(SIZE_M / CELL_M) + 1  # 501: the grid's nodes span [0, 20 km] exactly
N_RADARS = 60
RELIEF_M = 420.0
START = (1_000.0, 3_000.0, 40.0)
GOAL = (19_000.0, 17_000.0, 40.0)


def make_dem(seed: int) -> np.ndarray:
    """Heights (N_CELLS, N_CELLS) in metres (float16); the loader puts row 0 at the north edge."""
    rng = np.random.default_rng(seed)
    n = N_CELLS
    k = np.fft.fftfreq(n, d=CELL_M)
    kx, ky = np.meshgrid(k, k)
    kk = np.hypot(kx, ky)
    band = (kk >= 1.0 / SIZE_M) & (kk <= 1.0 / 400.0)
    amp = np.where(band, np.maximum(kk, 1e-12) ** -1.6, 0.0)  # |F| ~ k^-1.6: power ~ k^-3.2
    phase = np.exp(2j * np.pi * rng.uniform(size=(n, n)))
    noise = np.real(np.fft.ifft2(amp * phase * rng.rayleigh(size=(n, n))))
    x = np.arange(n) * CELL_M
    gx, gy = np.meshgrid(x, x)
    ridges = np.zeros((n, n))
    for _ in range(5):  # broad ridges (+) and valleys (-) along random directions
        cx, cy = rng.uniform(0.0, SIZE_M, size=2)
        theta = rng.uniform(0.0, np.pi)
        d = (gx - cx) * np.sin(theta) - (gy - cy) * np.cos(theta)
        along = (gx - cx) * np.cos(theta) + (gy - cy) * np.sin(theta)
        width, length = rng.uniform(600.0, 1_500.0), rng.uniform(4_000.0, 10_000.0)
        ridges += rng.choice([-1.0, 1.0]) * np.exp(-0.5 * (d / width) ** 2 - 0.5 * (along / length) ** 2)
    z = noise / noise.std() + 1.2 * ridges
    z = (z - z.min()) / (z.max() - z.min()) * RELIEF_M
    return z.astype(np.float16)


def write_dem(z: np.ndarray, path: Path) -> None:
    """Write the npz (elevation in m as float16; dx, dy the cell size in m) deflated at level 9."""

    def npy(a: np.ndarray) -> bytes:
        buf = io.BytesIO()
        np.save(buf, a)
        return buf.getvalue()

    # np.savez_compressed uses the default level; level 9 saves ~10 % on this terrain
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as zf:
        zf.writestr("elevation.npy", npy(z))
        zf.writestr("dx.npy", npy(np.array(CELL_M)))
        zf.writestr("dy.npy", npy(np.array(CELL_M)))


def place_radars(seed: int) -> list[dict[str, object]]:
    """Radars uniform over the theatre, away from the mission's ends; seeded (a stream after the DEM's)."""
    rng = np.random.default_rng([seed, 1])
    out: list[dict[str, object]] = []
    ends = np.array([START[:2], GOAL[:2]])
    while len(out) < N_RADARS:
        xy = rng.uniform(500.0, SIZE_M - 500.0, size=2)
        rng_m = float(np.round(rng.uniform(400.0, 1_200.0), -1))
        mast = float(np.round(rng.uniform(8.0, 30.0)))
        if np.min(np.linalg.norm(ends - xy, axis=1)) < rng_m + 600.0:
            continue
        out.append(
            {
                "name": f"R{len(out) + 1}",
                "position": [float(np.round(xy[0], 1)), float(np.round(xy[1], 1))],
                "mast": mast,
                "range": rng_m,
            }
        )
    return out


def scenario_text(seed: int, radars: list[dict[str, object]]) -> str:
    """The TOML of the theatre scenario."""
    lines = [
        "# A theatre-scale world (issue 15): 20 km x 20 km of synthetic terrain, 60 radars, a 22.8 km",
        f"# mission. Made by scripts/make_theatre.py --seed {seed} (the DEM and the radars are seeded).",
        "# The first plan builds the line-of-sight tables (cached on disk for the next runs).",
        'name = "theatre"',
        f"seed = {seed}",
        "",
        "[world]",
        f"bounds = [[0.0, {SIZE_M}], [0.0, {SIZE_M}], [0.0, {RELIEF_M + 280.0}]]",
        "",
        "[terrain]",
        'kind = "dem"',
        'file = "data/theatre_dem.npz"   # 501 x 501 heights (m, float16), 40 m cells',
        "",
        "[mission]",
        f"start = [{START[0]}, {START[1]}, {START[2]}]",
        f"goal = [{GOAL[0]}, {GOAL[1]}, {GOAL[2]}]",
        "clearance = 15.0",
        "margin = 20.0",
        "goal_tolerance = 5.0",
        "",
        "[planner]",
        "max_samples = 8000  # a work budget: the same plan on any machine",
        "step_size = 300.0",
        "",
        "[trajectory]",
        "v_max = 15.0",
        "a_max = 3.0",
        "",
        "[sim]",
        "max_time_s = 2400.0",
        "",
    ]
    for r in radars:
        lines += [
            "[[radars]]",
            f'name = "{r["name"]}"',
            f"position = {r['position']}",
            f"mast = {r['mast']}",
            f"range = {r['range']}",
            "",
        ]
    return "\n".join(lines)


def main() -> None:
    """Write the two files."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=15)
    ap.add_argument("--out", default=str(ROOT / "scenarios"), help="scenarios folder")
    args = ap.parse_args()
    out = Path(args.out)
    (out / "data").mkdir(parents=True, exist_ok=True)
    write_dem(make_dem(args.seed), out / "data" / "theatre_dem.npz")
    (out / "theatre.toml").write_text(scenario_text(args.seed, place_radars(args.seed)))
    print(f"wrote {out / 'theatre.toml'} and {out / 'data' / 'theatre_dem.npz'}")


if __name__ == "__main__":
    main()
