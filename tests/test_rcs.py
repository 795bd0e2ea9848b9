"""The vehicle's RCS by aspect: table values on the axes, continuity, range, mean, body-frame transform."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radarfly.vehicle import rotation_matrix
from radarfly.world.rcs import DEFAULT_RCS, AspectRCS, to_body

TABLE = AspectRCS(front=0.012, side=0.03, top=0.08, bottom=0.05)


def test_table_values_on_the_axes() -> None:
    cases = {
        (1, 0, 0): TABLE.front,
        (-1, 0, 0): TABLE.front,  # no "back": front both ways
        (0, 1, 0): TABLE.side,
        (0, -1, 0): TABLE.side,
        (0, 0, 1): TABLE.bottom,  # radar-to-vehicle pointing up the body z: the radar is below
        (0, 0, -1): TABLE.top,
    }
    for d, value in cases.items():
        for scale in (1.0, 250.0, 1e-3):  # not necessarily unit vectors
            assert float(TABLE.of_body_direction(scale * np.array(d, float))) == pytest.approx(
                value, rel=1e-15
            )


def great_circle(n: int, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    a, b = rng.standard_normal(3), rng.standard_normal(3)
    a /= np.linalg.norm(a)
    b -= a * (a @ b)
    b /= np.linalg.norm(b)
    th = np.linspace(0.0, 2.0 * np.pi, n)
    return np.cos(th)[:, None] * a + np.sin(th)[:, None] * b, float(th[1] - th[0])


def test_continuous_jumps_bounded_by_the_step() -> None:
    # On a great circle d(t), |d sigma / dt| = |2 d^T C d'| <= max(C) - min(C) (d'  _|_ d): a jump between
    # neighbours at angular step h is at most (max - min) h. Also crossing the top/bottom seam dz = 0.
    rng = np.random.default_rng(3)
    spread = max(TABLE.front, TABLE.side, TABLE.top, TABLE.bottom) - min(
        TABLE.front, TABLE.side, TABLE.top, TABLE.bottom
    )
    for _ in range(20):
        d, h = great_circle(100_001, rng)
        jumps = np.abs(np.diff(TABLE.of_body_direction(d)))
        assert np.max(jumps) <= spread * h * (1.0 + 1e-9)
        assert np.any(np.diff(np.sign(d[:, 2])) != 0)  # the circle does cross the seam
    # a meridian through the seam: front -> bottom -> front -> top
    th = np.linspace(0.0, 2.0 * np.pi, 200_001)
    d = np.column_stack([np.cos(th), np.zeros_like(th), np.sin(th)])
    sigma = TABLE.of_body_direction(d)
    assert np.max(np.abs(np.diff(sigma))) <= spread * (th[1] - th[0]) * (1.0 + 1e-9)
    # continuously differentiable across the seam: the one-sided slopes at dz = 0 are both ~0
    eps = 1e-6
    up = TABLE.of_body_direction([math.cos(eps), 0.0, math.sin(eps)])
    down = TABLE.of_body_direction([math.cos(eps), 0.0, -math.sin(eps)])
    assert abs(float(up) - TABLE.front) / eps < 1e-5 and abs(float(down) - TABLE.front) / eps < 1e-5


def test_within_the_table_range_and_mean_over_the_sphere() -> None:
    rng = np.random.default_rng(5)
    d = rng.standard_normal((400_000, 3))
    sigma = TABLE.of_body_direction(d)
    assert sigma.min() >= TABLE.front - 1e-15 and sigma.max() <= TABLE.top + 1e-15
    # Fibonacci lattice: near-uniform points on the sphere, a quadrature of the sphere mean
    n = 200_001
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5.0**0.5) * k
    pts = np.column_stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z])
    assert float(np.mean(TABLE.of_body_direction(pts))) == pytest.approx(TABLE.mean, rel=1e-5)
    assert TABLE.mean == pytest.approx((0.012 + 0.03) / 3 + (0.08 + 0.05) / 6, rel=1e-15)


def test_to_body_matches_the_plant_rotation_matrix() -> None:
    rng = np.random.default_rng(7)
    euler = rng.uniform([-1.2, -1.4, -np.pi], [1.2, 1.4, np.pi], (200, 3))
    v = rng.standard_normal((200, 3))
    ours = to_body(v, euler)
    ref = np.array([rotation_matrix(e).T @ x for e, x in zip(euler, v, strict=True)])
    np.testing.assert_allclose(ours, ref, atol=1e-14)
    # broadcasting: one attitude, many vectors
    np.testing.assert_allclose(to_body(v, euler[0]), (rotation_matrix(euler[0]).T @ v.T).T, atol=1e-14)


def test_seen_from_a_radar() -> None:
    vehicle = np.array([100.0, 100.0, 50.0])
    yaw90 = np.array([0.0, 0.0, np.pi / 2])  # nose north, body y west
    # radar due north of the vehicle, same height: it sees the front
    assert float(TABLE.seen_from([100.0, 400.0, 50.0], vehicle, yaw90)) == pytest.approx(TABLE.front)
    # radar due east: it sees the side
    assert float(TABLE.seen_from([400.0, 100.0, 50.0], vehicle, yaw90)) == pytest.approx(TABLE.side)
    # radar straight below a level vehicle sees the bottom; above, the top
    level = np.zeros(3)
    assert float(TABLE.seen_from([100.0, 100.0, 0.0], vehicle, level)) == pytest.approx(TABLE.bottom)
    assert float(TABLE.seen_from([100.0, 100.0, 90.0], vehicle, level)) == pytest.approx(TABLE.top)
    # rolled 90 deg (body y, the left, points up): a radar below now sees the side
    rolled = np.array([np.pi / 2, 0.0, 0.0])
    assert float(TABLE.seen_from([100.0, 100.0, 0.0], vehicle, rolled)) == pytest.approx(TABLE.side)
    # vectorised over N points and attitudes
    pts = np.tile(vehicle, (4, 1))
    att = np.array([yaw90, yaw90, level, level])
    radars = np.array([[100.0, 400.0, 50.0], [400.0, 100.0, 50.0], [100.0, 100.0, 0.0], [100.0, 100.0, 90.0]])
    np.testing.assert_allclose(
        TABLE.seen_from(radars, pts, att), [TABLE.front, TABLE.side, TABLE.bottom, TABLE.top], rtol=1e-12
    )


def test_table_validation_and_defaults() -> None:
    assert AspectRCS.from_mapping({"front": 0.01, "top": 0.2}) == AspectRCS(front=0.01, top=0.2)
    with pytest.raises(ValueError, match="back"):
        AspectRCS.from_mapping({"back": 0.01})
    with pytest.raises(ValueError, match="side"):
        AspectRCS(side=0.0)
    with pytest.raises(ValueError, match="top"):
        AspectRCS(top=float("nan"))
    assert float(TABLE.of_body_direction([0.0, 0.0, 0.0])) == TABLE.mean  # no aspect at zero range
    # the default is of the order of small-quadrotor X-band measurements (0.01-0.1 m^2)
    for value in (DEFAULT_RCS.front, DEFAULT_RCS.side, DEFAULT_RCS.top, DEFAULT_RCS.bottom, DEFAULT_RCS.mean):
        assert 0.01 <= value <= 0.1
