"""Golden-flight regression: today's flights must match the stored ones (tests/golden.py says how they are
made and how to regenerate them after a deliberate change of behaviour)."""

from __future__ import annotations

import numpy as np
import pytest

from . import golden

#: Relative and absolute tolerances. The flights are deterministic, so a pure restructuring reproduces them
#: to round-off (a re-ordered sum differs by ~1e-16 and the closed loop damps it); 1e-7 leaves room for that
#: and for a different BLAS, and is far below any change of behaviour (a gain changed in its 4th digit moves
#: the positions by ~1e-4 m).
RTOL, ATOL = 1e-7, 1e-7


@pytest.fixture(scope="module")
def stored() -> dict[str, np.ndarray]:
    with np.load(golden.DATA) as f:
        return {k: f[k] for k in f.files}


@pytest.fixture(scope="module")
def flown() -> dict[str, np.ndarray]:
    return golden.record()


def test_the_same_cases_are_recorded(stored: dict[str, np.ndarray], flown: dict[str, np.ndarray]) -> None:
    assert sorted(stored) == sorted(flown)
    assert len(stored) == 1 + len(golden.CASES) * len(golden.CONTROLLERS) * (
        len(golden.COLUMNS) + len(golden.METRICS)
    )


def test_the_plan_is_unchanged(stored: dict[str, np.ndarray], flown: dict[str, np.ndarray]) -> None:
    np.testing.assert_allclose(flown["plan/waypoints"], stored["plan/waypoints"], rtol=RTOL, atol=ATOL)


@pytest.mark.parametrize("case", golden.CASES)
@pytest.mark.parametrize("controller", golden.CONTROLLERS)
def test_flight_matches_the_stored_log(
    stored: dict[str, np.ndarray], flown: dict[str, np.ndarray], case: str, controller: str
) -> None:
    prefix = f"{case}/{controller}/"
    for key in [k for k in stored if k.startswith(prefix)]:
        np.testing.assert_allclose(flown[key], stored[key], rtol=RTOL, atol=ATOL, err_msg=key)


def test_the_cbf_case_makes_the_filter_decide(stored: dict[str, np.ndarray]) -> None:
    # the case is not void: the filter is active on a good share of the steps and keeps every flight out
    for name in golden.CONTROLLERS:
        assert stored[f"cbf/{name}/metric/cbf_active_fraction"] > 0.2
        assert stored[f"cbf/{name}/metric/detected_steps"] == 0
