"""Detection per look (Swerling 0/1/3, North's region), calibration, cumulative probability and risk.

The references are independent of the code under test: the steady-target Pd by the Poisson mixture of
regularised incomplete gamma functions (and by quadrature of the Rice density), the fluctuating cases by
quadrature of the steady-target Pd over the RCS density and by Monte Carlo of the square-law detector.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, quad_vec
from scipy.special import gammainc, gammaincc, gammaln, i0e, logsumexp
from scipy.stats import ncx2

from radarfly.world.detection import (
    LOG_MISS_FLOOR,
    PFA_NORTH_MAX,
    PFA_NORTH_MIN,
    LookModel,
    Swerling0Table,
    cumulative_over_time,
    cumulative_probability,
    db_to_linear,
    detection_probability,
    linear_to_db,
    log_miss_single_look,
    look_times,
    north_pd,
    north_within_tolerance,
    pd_north,
    pd_single_look,
    pd_swerling0,
    pd_swerling0_fast,
    pd_swerling1,
    pd_swerling3,
    positions_at,
    risk_from_pd,
    risk_rate,
    snr_required,
    snr_required_north,
)
from radarfly.world.radar import pd_from_snr

SNR_DB_GRID = np.arange(-5.0, 30.0 + 1e-9, 0.5)
PFA_GRID = np.logspace(-8, -3, 11)


def marcum_series(snr: float, pfa: float) -> float:
    """Steady-target Pd as a Poisson mixture: sum_j e^-s s^j / j! * Q(j + 1, -ln pfa) (Q: upper gamma)."""
    y = -math.log(pfa)
    if snr == 0.0:
        return pfa
    j = np.arange(int(snr + 12.0 * math.sqrt(snr) + 60.0))
    log_w = j * math.log(snr) - snr - gammaln(j + 1.0)
    return float(np.sum(np.exp(log_w) * gammaincc(j + 1.0, y)))


def log_miss_series(snr: float, pfa: float) -> float:
    """log(1 - Pd) of a steady target in the log domain: logsumexp_j [log Pois(j; s) + log P(j + 1, Y)]."""
    y = -math.log(pfa)
    j = np.arange(int(snr + 12.0 * math.sqrt(snr) + 60.0))
    with np.errstate(divide="ignore"):
        terms = j * math.log(snr) - snr - gammaln(j + 1.0) + np.log(gammainc(j + 1.0, y))
    return float(logsumexp(terms))


def rice_quadrature(snr: float, pfa: float) -> float:
    """Steady-target Pd by integrating the Rice density exp(-(x + s)) I0(2 sqrt(x s)) above -ln pfa."""
    y = -math.log(pfa)

    def density(x: float) -> float:
        return math.exp(-((math.sqrt(x) - math.sqrt(snr)) ** 2)) * float(i0e(2.0 * math.sqrt(x * snr)))

    peak = max(y, snr)
    a = quad(density, y, peak + 1.0, epsabs=1e-13, epsrel=1e-12, limit=200)[0] if peak + 1.0 > y else 0.0
    b = quad(density, peak + 1.0, np.inf, epsabs=1e-13, epsrel=1e-12, limit=200)[0]
    return a + b


def fluctuating_by_quadrature(snr: np.ndarray, pfa: np.ndarray, dof: int) -> np.ndarray:
    """Pd of a chi-square(dof) RCS target: the steady Pd (ncx2) averaged over the RCS density, mean snr.

    Vectorised over (snr, pfa) pairs with quad_vec; u = rcs / mean has the Gamma(k, 1/k) density, k = dof/2.
    """
    k = dof / 2.0
    y = -np.log(pfa)

    def integrand(u: float) -> np.ndarray:
        if u == 0.0:
            return np.zeros_like(snr) if k > 1 else pfa * k
        density = math.exp(k * math.log(k) + (k - 1) * math.log(u) - k * u - gammaln(k))
        return ncx2.sf(2.0 * y, 2.0, 2.0 * snr * u) * density

    return quad_vec(
        integrand, 0.0, 60.0 / k, epsabs=1e-11, epsrel=1e-10, limit=2000, points=[0.5, 1.0, 2.0, 5.0]
    )[0]


# ---- published figures --------------------------------------------------------------------------------


def test_published_single_look_snr_at_pfa_1e6_pd_09() -> None:
    # Steady target ~13.2 dB, Swerling 1 ~21.1 dB (e.g. Richards, Fundamentals of Radar Signal Processing).
    assert float(linear_to_db(snr_required(0.9, 1e-6, 0))) == pytest.approx(13.2, abs=0.05)
    assert float(linear_to_db(snr_required(0.9, 1e-6, 1))) == pytest.approx(21.1, abs=0.05)
    # and the forward forms give 0.9 there
    assert float(pd_swerling0(13.18349, 1e-6, db=True)) == pytest.approx(0.9, abs=1e-5)
    assert float(pd_swerling1(db_to_linear(21.1436), 1e-6)) == pytest.approx(0.9, abs=1e-5)


# ---- Pd per look against independent references -------------------------------------------------------


def test_swerling0_matches_the_poisson_series_over_the_grid() -> None:
    snr = db_to_linear(SNR_DB_GRID)
    worst = 0.0
    for pfa in PFA_GRID:
        ref = np.array([marcum_series(float(s), float(pfa)) for s in snr])
        worst = max(worst, float(np.max(np.abs(pd_swerling0(snr, pfa) - ref))))
    assert worst < 1e-4
    assert worst < 1e-9  # in fact far tighter than the target


def test_swerling0_matches_rice_density_quadrature() -> None:
    for pfa in (1e-8, 1e-6, 1e-3):
        for s_db in (-5.0, 0.0, 7.0, 13.0, 20.0, 30.0):
            s = float(db_to_linear(s_db))
            assert float(pd_swerling0(s, pfa)) == pytest.approx(rice_quadrature(s, pfa), abs=1e-8)


def test_swerling0_limits() -> None:
    assert float(pd_swerling0(0.0, 1e-6)) == pytest.approx(1e-6, rel=1e-9)  # Pd(0) = Pfa
    assert float(pd_swerling0(np.inf, 1e-6)) == 1.0
    pd = pd_swerling0(db_to_linear(SNR_DB_GRID), 1e-6)
    assert np.all(np.diff(pd) >= 0.0) and np.all(np.diff(pd[pd < 0.999]) > 0.0)  # rounds to 1 at high SNR


@pytest.mark.parametrize(("swerling", "dof"), [(1, 2), (3, 4)])
def test_closed_forms_match_quadrature_over_the_rcs_density(swerling: int, dof: int) -> None:
    s_grid, pfa_grid = np.meshgrid(db_to_linear(np.arange(-5.0, 30.1, 1.25)), np.logspace(-8, -3, 6))
    ref = fluctuating_by_quadrature(s_grid.ravel(), pfa_grid.ravel(), dof)
    assert np.max(np.abs(pd_single_look(s_grid.ravel(), pfa_grid.ravel(), swerling) - ref)) < 1e-6


def test_closed_forms_on_the_full_grid_against_their_textbook_expressions() -> None:
    # The closed forms written another way: SW1 = pfa^(1/(1+s)); SW3 = exp(-Y/(1+s/2))(1 + (s/2)Y/(1+s/2)^2).
    snr = db_to_linear(SNR_DB_GRID)[:, None]
    pfa = PFA_GRID[None, :]
    y = -np.log(pfa)
    assert np.max(np.abs(pd_swerling1(snr, pfa) - pfa ** (1.0 / (1.0 + snr)))) < 1e-12
    h = snr / 2.0
    sw3 = np.exp(-y / (1.0 + h)) * (1.0 + h * y / (1.0 + h) ** 2)
    assert np.max(np.abs(pd_swerling3(snr, pfa) - sw3)) < 1e-12


@pytest.mark.parametrize("swerling", [0, 1, 3])
def test_square_law_detector_monte_carlo(swerling: int) -> None:
    rng = np.random.default_rng(16)
    n, pfa = 400_000, 1e-3
    y = -math.log(pfa)
    for s in (3.0, 10.0, 40.0):
        if swerling == 0:
            rcs = np.full(n, s)
        elif swerling == 1:
            rcs = rng.exponential(s, n)
        else:
            rcs = rng.gamma(2.0, s / 2.0, n)
        amp = np.sqrt(rcs) * np.exp(1j * rng.uniform(0.0, 2.0 * np.pi, n))
        noise = (rng.standard_normal(n) + 1j * rng.standard_normal(n)) / math.sqrt(2.0)  # unit power
        hits = np.mean(np.abs(amp + noise) ** 2 > y)
        p = float(pd_single_look(s, pfa, swerling))
        assert abs(hits - p) < 5.0 * math.sqrt(p * (1.0 - p) / n) + 1e-4


# ---- North's approximation ----------------------------------------------------------------------------


def test_north_is_the_world_formula() -> None:
    # one implementation: the radar's coverage model is North's approximation of this module, unchecked
    assert pd_from_snr is north_pd
    snr = db_to_linear(SNR_DB_GRID)
    for pfa in PFA_GRID:  # the formula itself, against its closed form
        np.testing.assert_array_equal(pd_north(snr, pfa), pd_from_snr(snr, pfa))
        expect = 0.5 * np.array([math.erfc(math.sqrt(-math.log(pfa)) - math.sqrt(v + 0.5)) for v in snr])
        np.testing.assert_allclose(pd_north(snr, pfa), expect, rtol=1e-12, atol=1e-300)


def test_north_within_001_in_its_region_and_not_beyond() -> None:
    snr = np.concatenate([[0.0], db_to_linear(np.arange(-30.0, 50.0, 0.02))])
    for pfa in np.logspace(np.log10(PFA_NORTH_MIN), np.log10(PFA_NORTH_MAX), 45):
        assert north_within_tolerance(pfa)
        assert np.max(np.abs(pd_north(snr, pfa) - pd_swerling0(snr, pfa))) <= 0.01
    for pfa in (6e-3, 1e-2, 0.1):  # just past the bound the claim fails somewhere
        assert not north_within_tolerance(pfa)
        assert np.max(np.abs(pd_north(snr, pfa) - pd_swerling0(snr, pfa))) > 0.01


def test_fast_path_uses_north_inside_and_exact_outside() -> None:
    snr = db_to_linear(SNR_DB_GRID)
    np.testing.assert_array_equal(pd_swerling0_fast(snr, 1e-6), pd_north(snr, 1e-6))
    np.testing.assert_array_equal(pd_swerling0_fast(snr, 0.05), pd_swerling0(snr, 0.05))
    pfa = np.where(np.arange(snr.size) % 2 == 0, 1e-6, 0.05)  # mixed, elementwise
    expect = np.where(pfa < 0.01, pd_north(snr, pfa), pd_swerling0(snr, pfa))
    np.testing.assert_array_equal(pd_swerling0_fast(snr, pfa), expect)
    for p in (1e-10, 1e-6, 1e-3, 0.05, 0.2):
        assert np.max(np.abs(pd_swerling0_fast(snr, p) - pd_swerling0(snr, p))) <= 0.01


def test_swerling0_table_against_the_exact_path() -> None:
    rng = np.random.default_rng(11)
    snr = np.concatenate([[0.0, np.inf], db_to_linear(rng.uniform(-90.0, 70.0, 100_000))])
    for pfa in (1e-12, 1e-8, 1e-6, 1e-3, 0.1):
        table = Swerling0Table(pfa)
        assert np.max(np.abs(table.pd(snr) - pd_swerling0(snr, pfa))) < 5e-7
        exact = log_miss_single_look(snr, pfa, 0)
        np.testing.assert_allclose(table.log_miss(snr), exact, rtol=2e-4, atol=1e-12)
        np.testing.assert_allclose(table.pd(linear_to_db(snr[2:]), db=True), table.pd(snr[2:]), atol=1e-12)
    anchored = Swerling0Table(1e-6, anchor_db=13.18349)  # a knot at the anchor: exact there
    assert float(anchored.pd(13.18349, db=True)) == pytest.approx(
        float(pd_swerling0(13.18349, 1e-6, db=True)), abs=1e-12
    )
    assert float(anchored.pd(db_to_linear(13.18349))) == pytest.approx(
        float(anchored.pd(13.18349, db=True)), abs=1e-12
    )


# ---- inverse and calibration --------------------------------------------------------------------------


@pytest.mark.parametrize("swerling", [0, 1, 3])
def test_snr_required_inverts_pd(swerling: int) -> None:
    for pfa in (1e-8, 1e-6, 1e-3):
        pd = np.array([2.0 * pfa, 0.01, 0.5, 0.9, 0.999])
        snr = snr_required(pd, pfa, swerling)
        np.testing.assert_allclose(pd_single_look(snr, pfa, swerling), pd, rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError):
        snr_required(1e-7, 1e-6, swerling)  # below Pd(0) = Pfa
    with pytest.raises(ValueError):
        snr_required(1.0, 1e-6, swerling)


@pytest.mark.parametrize("swerling", [0, 1, 3])
def test_look_model_keeps_the_meaning_of_range(swerling: int) -> None:
    m = LookModel(range=220.0, rcs_reference=0.0333, pd_at_range=0.9, pfa=1e-6, swerling=swerling)
    assert float(m.pd(220.0, 0.0333)) == pytest.approx(0.9, abs=1e-9)
    # SNR = snr_ref (rcs / rcs_ref) (R / r)^4, by hand
    r, rcs = np.array([110.0, 220.0, 440.0]), np.array([0.05, 0.0333, 0.01])
    expect = m.snr_ref * (rcs / 0.0333) * (220.0 / r) ** 4
    np.testing.assert_allclose(m.snr(r, rcs), expect, rtol=1e-14)
    tol = 5e-7 if swerling == 0 else 1e-14  # Swerling 0 looks up its table by default
    np.testing.assert_allclose(m.pd(r, rcs), pd_single_look(expect, 1e-6, swerling), rtol=0, atol=tol)
    np.testing.assert_array_equal(m.pd(r, rcs, visible=[True, False, True])[1], 0.0)
    assert float(m.pd(0.0, 0.0333)) == 1.0  # at the antenna
    exact = LookModel(220.0, 0.0333, pfa=1e-6, swerling=swerling, tabulated=False)
    np.testing.assert_allclose(exact.pd(r, rcs), pd_single_look(expect, 1e-6, swerling), rtol=1e-14)
    np.testing.assert_allclose(exact.risk(r, rcs), -log_miss_single_look(expect, 1e-6, swerling), rtol=1e-14)


def test_look_model_reference_snr_depends_on_the_case() -> None:
    snrs = [LookModel(200.0, 0.03, swerling=k).snr_ref for k in (0, 1, 3)]
    assert snrs[0] < snrs[2] < snrs[1]  # fluctuation costs SNR at high Pd: SW1 most
    with pytest.raises(ValueError):
        LookModel(200.0, 0.03, swerling=2)


# ---- looks along a flight, cumulative probability, risk -----------------------------------------------


def test_look_times() -> None:
    np.testing.assert_allclose(look_times(10.0, 2.0, 0.01), [0, 2, 4, 6, 8, 10])
    np.testing.assert_allclose(look_times(9.99, 2.0, 0.01), [0, 2, 4, 6, 8])
    np.testing.assert_allclose(look_times(0.3, 0.0, 0.1), [0.0, 0.1, 0.2, 0.3])  # continuous: every step
    t = np.linspace(0.0, 10.0, 1001)
    pos = np.column_stack([t, 2.0 * t, np.full_like(t, 5.0)])
    np.testing.assert_allclose(positions_at(t, pos, [0.0, 2.5, 10.0]), [[0, 0, 5], [2.5, 5, 5], [10, 20, 5]])


def test_cumulative_probability_hand_computed() -> None:
    pd = np.array([0.1, 0.2, 0.5])
    assert float(cumulative_probability(pd)) == pytest.approx(1.0 - 0.9 * 0.8 * 0.5, abs=1e-15)
    np.testing.assert_allclose(cumulative_over_time(pd), [0.1, 1 - 0.72, 1 - 0.36], atol=1e-15)
    two = np.array([[0.1, 0.2], [0.3, 0.0]])
    np.testing.assert_allclose(cumulative_probability(two, axis=1), [0.28, 0.3], atol=1e-15)


def test_a_masked_look_adds_no_probability() -> None:
    pd = np.array([0.1, 0.7, 0.5])
    masked = cumulative_probability(pd, visible=[True, False, True])
    assert float(masked) == pytest.approx(float(cumulative_probability(pd[[0, 2]])), abs=1e-15)
    total, per = detection_probability([[0.1, 0.2], [0.9, 0.9]], [[True, True], [False, False]])
    assert per == pytest.approx([0.28, 0.0], abs=1e-15)
    assert total == pytest.approx(0.28, abs=1e-15)  # the masked radar adds nothing


def test_detection_probability_over_radars_hand_computed() -> None:
    total, per = detection_probability([np.array([0.1, 0.2]), np.array([0.5]), np.array([])])
    assert per == pytest.approx([0.28, 0.5, 0.0], abs=1e-15)
    assert total == pytest.approx(1.0 - 0.72 * 0.5, abs=1e-15)
    with pytest.raises(ValueError):
        detection_probability([[0.1]], [None, None])
    with pytest.raises(ValueError):
        cumulative_probability([1.5])


def test_cumulative_probability_is_stable_for_many_tiny_looks() -> None:
    p = cumulative_probability(np.full(1_000_000, 1e-12))
    assert float(p) == pytest.approx(-math.expm1(1e6 * math.log1p(-1e-12)), rel=1e-12)
    assert float(p) == pytest.approx(1e-6, rel=1e-6)


def test_risk_is_additive_and_accurate() -> None:
    pd = np.array([0.1, 0.2, 0.5, 0.0])
    assert float(np.sum(risk_from_pd(pd))) == pytest.approx(
        -math.log(1.0 - float(cumulative_probability(pd)))
    )
    assert float(risk_from_pd(1.0)) == np.inf
    np.testing.assert_allclose(risk_rate([1.0, 2.0], 2.0, 0.01), [0.5, 1.0])
    np.testing.assert_allclose(risk_rate([1.0], 0.0, 0.01), [100.0])
    for k in (0, 1, 3):
        s = db_to_linear(np.arange(-5.0, 12.0, 1.0))
        ref = np.log1p(-pd_single_look(s, 1e-6, k))
        np.testing.assert_allclose(log_miss_single_look(s, 1e-6, k), ref, rtol=1e-9)
    # Swerling 0 against the log-domain series, down to the floor (1 - Pd ~ 1e-43)
    for pfa in (1e-8, 1e-6, 1e-3):
        for s_db in (-5.0, 5.0, 13.0, 17.0, 20.0, 22.0):
            s = float(db_to_linear(s_db))
            ref = max(log_miss_series(s, pfa), LOG_MISS_FLOOR)
            assert float(log_miss_single_look(s, pfa, 0)) == pytest.approx(ref, rel=1e-8)
    assert float(log_miss_single_look(db_to_linear(28.0), 1e-6, 0)) == LOG_MISS_FLOOR  # floored, not -inf
    assert float(log_miss_single_look(np.inf, 1e-6, 1)) == LOG_MISS_FLOOR
    # where 1 - Pd cancels in double precision the log form keeps its value: SW1 at 60 dB, by series
    s, y = 1e6, -math.log(1e-6)
    assert float(log_miss_single_look(s, 1e-6, 1)) == pytest.approx(math.log(-math.expm1(-y / (1 + s))))
    m = LookModel(220.0, 0.03, swerling=3)
    np.testing.assert_allclose(
        m.risk([300.0, 220.0], 0.03), risk_from_pd(m.pd([300.0, 220.0], 0.03)), rtol=1e-9
    )
    assert float(m.risk(220.0, 0.03, visible=False)) == 0.0


def test_input_validation() -> None:
    with pytest.raises(ValueError):
        pd_swerling0(-1.0, 1e-6)
    with pytest.raises(ValueError):
        pd_swerling1(1.0, 0.0)
    with pytest.raises(ValueError):
        pd_single_look(1.0, 1e-6, 2)
    assert float(pd_swerling3(10.0, 1e-6, db=True)) == pytest.approx(float(pd_swerling3(10.0**1.0, 1e-6)))
    assert float(ncx2.sf(-2 * math.log(1e-6), 2, 0.0)) == pytest.approx(1e-6)  # the threshold convention


def test_north_look_model_is_todays_radar_bit_for_bit() -> None:
    from radarfly.world.radar import Radar, snr_for_pd

    assert snr_for_pd is snr_required_north  # one implementation of the calibration
    for pd_at, pfa in ((0.9, 1e-6), (0.5, 1e-4), (0.99, 1e-3)):
        radar = Radar("R", 0.0, 0.0, coverage_radius=220.0, pd_at_range=pd_at, pfa=pfa)
        model = LookModel(220.0, 0.0333, pd_at_range=pd_at, pfa=pfa, north=True)
        r = np.array([1.0, 50.0, 219.9, 220.0, 400.0, 550.0])
        np.testing.assert_array_equal(model.snr(r, 0.0333), radar.snr(r))
        np.testing.assert_array_equal(model.pd(r, 0.0333), radar.pd(r))
        np.testing.assert_allclose(model.risk(r[2:], 0.0333), risk_from_pd(radar.pd(r[2:])), rtol=1e-12)
        assert float(model.risk(50.0, 0.0333)) == -LOG_MISS_FLOOR  # capped where Pd rounds to 1
    with pytest.raises(ValueError, match="north"):
        LookModel(220.0, 0.03, pfa=1e-2, north=True)
    with pytest.raises(ValueError, match="north"):
        LookModel(220.0, 0.03, swerling=1, north=True)


@pytest.mark.parametrize("swerling", [0, 1, 3])
def test_range_at_pd_inverts_the_range_equation(swerling: int) -> None:
    m = LookModel(220.0, 0.0333, swerling=swerling, tabulated=False)
    assert m.range_at_pd(0.9) == pytest.approx(220.0, rel=1e-12)
    for pd, rcs in ((1e-4, None), (0.5, 0.05), (0.99, 0.012)):
        r = m.range_at_pd(pd, rcs)
        assert float(m.pd(r, 0.0333 if rcs is None else rcs)) == pytest.approx(pd, rel=1e-9)
    assert m.range_at_pd(0.9, 0.0333 * 16.0) == pytest.approx(440.0, rel=1e-12)  # rcs x16 -> range x2
