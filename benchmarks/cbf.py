"""CBF safety filter: microseconds per filter step (1, 10, 100 radars) and the robustness margin, measured.

Run ``python benchmarks/cbf.py`` (``--quick`` for fewer flights; ``--figure`` only redraws
``docs/img/cbf_shadow.png``, the terrain-masking figure of docs/cbf.md). Writes
``benchmarks/results/cbf.json``:

1. **Step time.** Median and p99 wall time of ``SafetyFilter.filter`` over seeded random states, for worlds
   of 1, 10 and 100 radars, with the number of radars inside the look-ahead (evaluated) and in the QP, the
   fraction of steps that solved a QP, and DAQP's own call on the same QPs for scale. Target: median
   <= 30 us with 10 radars in range.
2. **Tracking error of the real loop.** Random encounters flown by the full cascade on the nonlinear plant
   (the generator of ``tests/test_cbf_cascade.py``), with and without 3 m/s wind: the component of
   (flown acceleration - the filter's model of it, v + d_hat) along the radar's outward normal on the steps
   where the filter acted, with the disturbance observer on and off.
   Its most negative value is what the robustness term ``accel_error_bound`` must cover.
3. **The margin it buys.** The same encounters in wind for several ``accel_error_bound``: the least
   distance outside the keep-out sphere (coverage + mission margin) and the detected steps (target 0).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import daqp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _report import section, table, write_results  # noqa: E402
from radarfly import VehicleParams  # noqa: E402
from radarfly.control.cbf import SafetyFilter  # noqa: E402
from radarfly.report.shading import hillshade  # noqa: E402
from radarfly.world import Radar, Terrain, World  # noqa: E402

PARAMS = VehicleParams()
MISSION = {"margin": 10.0, "clearance": 10.0}


# ---- 1. step time ---------------------------------------------------------------------------------------


def ring_world(n: int, in_range: int, rng: np.random.Generator, hills: bool) -> World:
    """``in_range`` radars whose keep-out spheres pass 3-20 m from the origin's column, the rest far away."""
    radars = []
    for i in range(n):
        radius = rng.uniform(60.0, 150.0)
        if i < in_range:
            bearing = 2 * np.pi * i / max(in_range, 1) + rng.uniform(-0.2, 0.2)
            dist = radius + 10.0 + rng.uniform(3.0, 20.0)
        else:
            bearing, dist = rng.uniform(0, 2 * np.pi), rng.uniform(800.0, 4000.0)
        radars.append(Radar(f"R{i}", dist * np.cos(bearing), dist * np.sin(bearing), radius))
    bumps = [(0.0, 0.0, 40.0, 60.0), (300.0, -200.0, 80.0, 90.0)]
    terrain = Terrain.hills(bumps) if hills else Terrain.flat(0.0)
    bounds = [[-4500.0, 4500.0], [-4500.0, 4500.0], [0.0, 400.0]]
    # coarse horizon tables keep a 100-radar world small (the filter reads them at construction only)
    bound = [r.bind(terrain, max_range=r.coverage_radius + 120.0, n_azimuth=720) for r in radars]
    return World(terrain, bound, bounds)


def states(world: World, n: int, rng: np.random.Generator) -> Samples:
    """Seeded (pos, vel, v_nom) near the origin, 40-60 m above the terrain, moving at up to 8 m/s."""
    out = []
    for _ in range(n):
        xy = rng.uniform(-5.0, 5.0, 2)
        z = float(world.terrain.height(*xy)) + rng.uniform(40.0, 60.0)
        vel = rng.normal(size=3) * [4.0, 4.0, 1.0]
        out.append((np.array([*xy, z]), vel, rng.normal(size=3) * 3.0))
    return out


Samples = list[tuple[np.ndarray, np.ndarray, np.ndarray]]


def time_filter(filt: SafetyFilter, samples: Samples) -> dict[str, Any]:
    perf = time.perf_counter
    times, solved, evaluated, in_qp = [], 0, [], []
    for pos, vel, v_nom in samples:
        t0 = perf()
        _, info = filt.filter(0.0, pos, vel, v_nom)
        times.append(perf() - t0)
        solved += info["active"]
        in_qp.append(info["n_radars"])
        reach = filt.lookahead(float(np.linalg.norm(vel)))
        evaluated.append(
            sum(
                1
                for a, rho, _s in filt._candidates(*pos.tolist(), reach)
                if np.linalg.norm(pos - a) < rho + reach
            )
        )
    us = np.asarray(times) * 1e6
    return {
        "median_us": float(np.median(us)),
        "p99_us": float(np.percentile(us, 99)),
        "qp_fraction": solved / len(samples),
        "evaluated": float(np.mean(evaluated)),
        "in_qp": float(np.mean(in_qp)),
    }


def time_daqp_alone(filt: SafetyFilter, samples: Samples) -> float:
    """Median us of daqp.solve alone on the QPs of the samples that needed one."""
    perf, out = time.perf_counter, []
    for pos, vel, v_nom in samples[:2000]:
        grad, lb, _ = filt.constraint_rows(pos, vel)
        if len(lb) == 0:
            continue
        rows = [*np.column_stack([grad, lb]).ravel().tolist()]
        a, upper, lower, sense = filt.qp.data(rows)
        t0 = perf()
        daqp.solve(filt.qp.hessian, -v_nom, a, upper, lower, sense)
        out.append(perf() - t0)
    return float(np.median(out) * 1e6) if out else float("nan")


def step_time_table(n_samples: int) -> tuple[dict[str, object], dict[str, float]]:
    rows, key = [], {}
    cases = [
        ("1 radar", 1, 1, False, True),
        ("10 radars, all in range", 10, 10, False, True),
        ("100 radars, 10 in range", 100, 10, False, True),
        ("100 radars, 10 in range, hills + shadows", 100, 10, True, True),
        ("100 radars, 10 in range, masking off", 100, 10, True, False),
    ]
    for label, n, near, hills, masking in cases:
        rng = np.random.default_rng(n + near + hills)
        world = ring_world(n, near, rng, hills)
        filt = SafetyFilter.from_config(world, PARAMS, {**MISSION, "terrain_masking": masking})
        samples = states(world, n_samples, rng)
        for pos, vel, v_nom in samples[:200]:  # warm-up (caches, allocations)
            filt.filter(0.0, pos, vel, v_nom)
        res = time_filter(filt, samples)
        shadows = sum(s is not None for s in filt.shadows)
        rows.append(
            [
                label,
                round(res["evaluated"], 1),
                round(res["in_qp"], 1),
                shadows,
                round(res["qp_fraction"], 2),
                round(res["median_us"], 1),
                round(res["p99_us"], 1),
                round(time_daqp_alone(filt, samples), 1),
            ]
        )
        key[label] = res["median_us"]
    fast = fast_path_time(n_samples)
    columns = [
        "world",
        "radars evaluated",
        "radar rows in QP",
        "radars with a shadow",
        "steps with a QP",
        "median us",
        "p99 us",
        "daqp.solve alone, median us",
    ]
    key["fast path"] = fast
    title = f"Filter step time ({n_samples} seeded states per world, vehicle among the radars)"
    return table(columns, rows, title=title), key


def fast_path_time(n_samples: int) -> float:
    world = ring_world(1, 0, np.random.default_rng(0), False)
    filt = SafetyFilter.from_config(world, PARAMS, MISSION)
    rng = np.random.default_rng(1)
    perf, times = time.perf_counter, []
    for _ in range(n_samples):
        pos, vel, v_nom = np.array([0.0, 0.0, 100.0]), rng.normal(size=3) * 3.0, rng.normal(size=3) * 3.0
        t0 = perf()
        filt.filter(0.0, pos, vel, v_nom)
        times.append(perf() - t0)
    return float(np.median(times) * 1e6)


# ---- 2./3. the real loop ----------------------------------------------------------------------------------


def fly_encounters(
    n: int, wind_speed: float | None, accel_error_bound: float, observer: bool = True
) -> dict[str, float]:
    """Fly ``n`` seeded encounters; tracking-error and margin statistics.

    ``wind_speed`` None: the paper's nominal plant (no drag, no wind); else that wind through 0.25 N s/m drag.
    ``observer``: the filter's disturbance observer on (the default) or off; the error is measured against
    the filter's own model of the flown acceleration, ``v + d_hat`` (``v`` with the observer off).
    """
    from tests.test_cbf_cascade import encounter, wind  # the tests' generator: the same encounters

    from radarfly.control import make_controller
    from radarfly.sim import simulate

    rng = np.random.default_rng(2024)
    normal_err, worst_h, detected, slack = [], np.inf, 0, 0.0
    for k in range(n):
        world, ref, heading = encounter(rng)
        cfg = {**MISSION, "accel_error_bound": accel_error_bound, "disturbance_observer": observer}
        ctrl = make_controller("lpv-mpc-itasmc", PARAMS, world=world, config={"cbf": cfg})
        filt = ctrl.safety_filter
        record: dict[int, tuple[np.ndarray, bool]] = {}
        inner = filt.filter

        def recording(
            t: float,
            p: np.ndarray,
            v: np.ndarray,
            vn: np.ndarray,
            inner=inner,
            record=record,
            dt=ctrl.dt,
            filt=filt,
        ):
            out, info = inner(t, p, v, vn)
            # the filter's model of the acceleration this output will fly: v + d_hat
            model = np.array(out, float) + np.array(filt.disturbance_estimate)
            record[round(t / dt)] = (model, bool(info["active"]))
            return out, info

        filt.filter = recording
        dist = None if wind_speed is None else wind(wind_speed, heading, seed=k)
        res = simulate(ctrl, ref, params=PARAMS, world=world, disturbance=dist)
        detected += res.metrics["detected_steps"]
        slack = max(slack, filt.stats["max_radar_slack"])
        radar = world.radars[0]
        d = res.log.pos - radar.antenna
        dist = np.linalg.norm(d, axis=1)
        worst_h = min(worst_h, float(np.min(dist - radar.coverage_radius - MISSION["margin"])))
        flown = np.gradient(res.log.vel, res.log.dt, axis=0)
        held, active = np.full_like(flown, np.nan), np.zeros(len(flown), bool)
        last: tuple[np.ndarray, bool] | None = None
        for i in range(len(flown)):  # the outer loop's output is held until its next step
            last = record.get(i, last)
            if last is not None:
                held[i], active[i] = last
        err = np.einsum("ij,ij->i", flown - held, d / dist[:, None])
        keep = active.copy()
        keep[:3] = keep[-2:] = False
        normal_err.append(err[keep])
    e = np.concatenate(normal_err) if normal_err else np.zeros(1)
    return {
        "e_min": float(e.min()),
        "e_p1": float(np.percentile(e, 1)),
        "e_p50": float(np.median(e)),
        "worst_h": worst_h,
        "detected": detected,
        "radar_slack": slack,
    }


def robustness_tables(n: int) -> tuple[dict[str, object], dict[str, object], dict[str, float]]:
    lag = []
    key: dict[str, float] = {}
    for label, wind_speed in (
        ("no drag, no wind (the paper's plant)", None),
        ("drag, no wind", 0.0),
        ("drag, 3 m/s wind", 3.0),
    ):
        for observer in (True, False):
            r = fly_encounters(n, wind_speed, 1.5, observer)
            lag.append(
                [
                    label,
                    "on" if observer else "off",
                    round(r["e_min"], 3),
                    round(r["e_p1"], 3),
                    round(r["e_p50"], 3),
                    round(r["worst_h"], 2),
                    r["detected"],
                ]
            )
            key[f"e_min_{label}_{'obs' if observer else 'noobs'}"] = r["e_min"]
    lag_table = table(
        ["plant", "observer", "min e_n (m/s^2)", "1st percentile", "median", "least h (m)", "detected steps"],
        lag,
        title=f"Tracking error along the barrier normal ({n} encounters each, accel_error_bound 1.5 m/s^2)",
    )
    sweep = []
    for bound in (0.0, 0.5, 1.0, 1.5):
        cells: list[object] = []
        for observer in (True, False):
            r = fly_encounters(n, 3.0, bound, observer)
            cells += [round(r["worst_h"], 2), r["detected"], round(r["radar_slack"], 2)]
            key[f"worst_h_eps{bound:.1f}_{'obs' if observer else 'noobs'}"] = r["worst_h"]
        sweep.append([bound, *cells])
    sweep_table = table(
        [
            "accel_error_bound (m/s^2)",
            "least h outside the keep-out sphere (m), observer on",
            "detected",
            "largest radar slack (m/s^2)",
            "least h, observer off",
            "detected",
            "largest radar slack",
        ],
        sweep,
        title=f"Margin bought by accel_error_bound ({n} encounters, 3 m/s wind, drag 0.25 N s/m)",
    )
    return lag_table, sweep_table, key


# ---- the terrain-masking figure ---------------------------------------------------------------------------


def shadow_figure(path: Path) -> Path:
    """Draw docs/img/cbf_shadow.png from scenarios/shadow.toml: a section across the ridge and the flight."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from tests.test_cbf_cascade import Polyline

    from radarfly import load_scenario, plan
    from radarfly.control import make_controller
    from radarfly.sim import simulate

    root = Path(__file__).resolve().parents[1]
    scn = load_scenario(root / "scenarios" / "shadow.toml")
    world = World.from_scenario(scn)
    radar = world.radars[0]
    filt = SafetyFilter.from_config(world, PARAMS, MISSION)
    fig, (ax2, ax1) = plt.subplots(2, 1, figsize=(9.5, 9.5), gridspec_kw={"height_ratios": [1, 1.5]})

    x0 = 700.0  # a section 200 m east of the radar: the coverage boundary crosses it
    ys, zs = np.linspace(0.0, 300.0, 301), np.linspace(0.0, 200.0, 201)
    yy, zz = np.meshgrid(ys, zs)
    pts = np.stack([np.full_like(yy, x0), yy, zz], axis=-1)
    ground = world.terrain.height(np.full_like(ys, x0), ys)
    seen = world.detected(pts)
    barrier = np.array([[filt.barrier_terms(p, np.zeros(3))["R1"][0] for p in row] for row in pts])
    ax1.contourf(yy, zz, seen, levels=[0.5, 1.5], colors=["#f4a3a3"])
    ax1.contour(yy, zz, barrier, levels=[0.0], colors="k", linestyles="--", linewidths=1.2)
    inside = np.linalg.norm(pts - radar.antenna, axis=-1) < radar.coverage_radius
    ax1.contour(yy, zz, inside, levels=[0.5], colors="#b22222", linewidths=1.0)
    ax1.plot(ys, radar.horizon.mask_height(np.full_like(ys, x0), ys), color="#1f5fa8", lw=1.5)
    ax1.fill_between(ys, 0.0, ground, color="#8c7b6a")
    ax1.plot([240.0], [float(world.terrain.height(x0, 240.0)) + 20.0], "o", color="#2a9d3a")
    ax1.set(
        xlim=(0, 300),
        ylim=(0, 200),
        xlabel="y, m (north)",
        ylabel="z, m",
        title=f"Section x = {x0:.0f} m: R1 at y = 40 m, ridge crest at y = 130 m",
    )
    ax1.legend(
        handles=[
            plt.Rectangle((0, 0), 1, 1, color="#f4a3a3"),
            plt.Line2D([], [], color="#b22222"),
            plt.Line2D([], [], color="#1f5fa8"),
            plt.Line2D([], [], color="k", ls="--"),
            plt.Line2D([], [], color="#2a9d3a", marker="o", ls=""),
        ],
        labels=[
            "detected (in range, in line of sight)",
            "coverage radius",
            "masking ray z_mask",
            "filter barrier h = 0 (smooth max)",
            "planned path",
        ],
        loc="lower right",
        bbox_to_anchor=(1.0, 0.14),
        fontsize=7.5,
    )

    path_plan = plan(scn, seed=0)
    ref = Polyline(path_plan.waypoints, scn.trajectory.v_max)
    bounds = world.bounds
    ax2.imshow(
        hillshade(world.terrain, bounds, (150, 500)),
        cmap="gray",
        origin="lower",
        alpha=0.6,
        extent=(bounds[0, 0], bounds[0, 1], bounds[1, 0], bounds[1, 1]),
        vmin=0.0,
        vmax=1.0,
    )
    z_path = float(np.mean(path_plan.waypoints[:, 2]))
    angle = np.linspace(0.0, 2.0 * np.pi, 400)
    for radius, style in ((radar.coverage_radius, "-"), (radar.coverage_radius + MISSION["margin"], ":")):
        r_flat = np.sqrt(max(radius**2 - (z_path - radar.antenna[2]) ** 2, 0.0))
        ax2.plot(radar.x + r_flat * np.cos(angle), radar.y + r_flat * np.sin(angle), style, color="#b22222")
    ax2.plot([radar.x], [radar.y], "^", color="#b22222")
    for masking, colour in ((True, "#2a9d3a"), (False, "#e07b00")):
        cfg = {**MISSION, "terrain_masking": masking}
        ctrl = make_controller("lpv-mpc-itasmc", PARAMS, world=world, config={"cbf": cfg})
        res = simulate(ctrl, ref, params=PARAMS, world=world)
        pos = res.log.pos
        in_range = radar.distance(pos) < radar.coverage_radius
        label = (
            f"terrain_masking = {str(masking).lower()}: {in_range.sum() * res.log.dt:.0f} s in range, "
            f"{res.metrics['detected_steps']} detected steps, ends at x = {pos[-1, 0]:.0f} m"
        )
        ax2.plot(pos[:, 0], pos[:, 1], color=colour, lw=2.5 if masking else 1.5, label=label)
    ax2.set(
        xlim=tuple(bounds[0]),
        ylim=tuple(bounds[1]),
        aspect="equal",
        xlabel="x, m (east)",
        ylabel="y, m (north)",
        title=f"Plan view at z = {z_path:.0f} m: coverage (solid) and keep-out (dotted) circles of R1",
    )
    ax2.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), fontsize=8, ncol=1)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}")
    return path


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples and flights (a smoke run)")
    parser.add_argument("--figure", action="store_true", help="only draw docs/img/cbf_shadow.png")
    args = parser.parse_args(argv)
    figure = Path(__file__).resolve().parents[1] / "docs" / "img" / "cbf_shadow.png"
    if args.figure:
        shadow_figure(figure)
        return {}
    n_samples, n_flights = (2000, 4) if args.quick else (20000, 30)
    step_table, key = step_time_table(n_samples)
    print(step_table)
    lag_table, sweep_table, key_r = robustness_tables(n_flights)
    print(lag_table)
    print(sweep_table)
    what = (
        "The CBF safety filter. Step time: median and p99 wall time of `SafetyFilter.filter` over seeded "
        "random states in worlds of 1, 10 and 100 radars, with DAQP's own call on the same QPs for scale "
        "(target: median <= 30 us with 10 radars in range). Tracking error: random encounters flown by the "
        "cascade on the nonlinear plant; e_n = (flown acceleration - the filter's model of it, v + d_hat "
        "with the disturbance observer, v without) along the radar sphere's outward normal, on the steps "
        "where the filter acted (negative pushes towards the radar): what `accel_error_bound` must cover. "
        "Margin: the same encounters in wind for several `accel_error_bound` (target: 0 detected steps)."
        + (
            f" Quick mode (`--quick`): {n_samples} states per world, {n_flights} encounters."
            if args.quick
            else ""
        )
    )
    sec = section(
        "cbf",
        "CBF safety filter",
        what,
        tables=[step_table, lag_table, sweep_table],
        figures={
            "median step with 10 radars in range (100 radars), us": round(key["100 radars, 10 in range"], 1),
            "no row can bind (the exact fast path, v_nom returned bitwise), median us": round(
                key["fast path"], 1
            ),
        },
    )
    write_results("cbf", [sec])
    shadow_figure(figure)
    return {**key, **key_r}


if __name__ == "__main__":
    main()
