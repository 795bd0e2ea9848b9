"""HorizonStack: every radar's line of sight at once, bit for bit each table's own answer."""

from __future__ import annotations

import numpy as np
import pytest

import radarfly as rf
from radarfly.world.horizon_stack import HorizonStack


def test_stack_equals_each_table():
    world = rf.World.from_scenario(rf.load_scenario("scenarios/ridge.toml"))
    tables = [r.horizon for r in world.radars]
    stack = HorizonStack(tables)
    rng = np.random.default_rng(0)
    b = world.bounds
    # points over the whole world, at heights from the ground to the ceiling, and beyond the tables' reach
    p = np.column_stack(
        [
            rng.uniform(b[0, 0] - 200, b[0, 1] + 200, 4000),
            rng.uniform(b[1, 0] - 200, b[1, 1] + 200, 4000),
            rng.uniform(0.0, b[2, 1], 4000),
        ]
    )
    got = stack.visible(p)
    want = np.column_stack([t.visible(p) for t in tables])
    assert got.shape == (4000, len(tables))
    assert np.array_equal(got, want)
    assert 0.1 < want.mean() < 0.9  # both answers occur


def test_stack_refuses_curved_tables():
    class Curved:
        lowering = 1e-7

    with pytest.raises(ValueError, match="flat"):
        HorizonStack([Curved()])  # type: ignore[list-item]
