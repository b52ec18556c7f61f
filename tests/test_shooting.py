"""Limit cycles by shooting (railhunt/shooting.py): systems with a known answer, the
kinked Bautin form, and the vehicle's flange-limited cycles."""

import math

import numpy as np
import pytest

from cycle_systems import WALL_K, WALL_R, Bautin, BautinWall, Oscillator
from railhunt import cycles
from railhunt.shooting import Shooting

START = cycles.HopfStart(0.0, 1.0, np.zeros(Bautin.n_states), Bautin.q, Bautin.l1)


def _branch(system, speed_range):
    opt = cycles.Options(speed_range, np.ones(system.n_states), max_size=3.0,
                         corrector=cycles.SHOOTING, rtol=1e-10)
    return cycles.follow(system, np.array([0.0]), START, opt)


def _radius(pt):
    return float(np.mean(Bautin.radius(pt.orbit.U)))


def test_linear_oscillator_monodromy():
    """Over one period the variational equations give the oscillator's monodromy: two
    multipliers 1 (the orbit and its neighbour), the rest exp(-2 pi d)."""
    sh = Shooting(Oscillator, np.ones(Oscillator.n_states), 2 * math.pi, 1.0, rtol=1e-10)
    x0 = Oscillator.orbit(np.array([0.0]), 0.3)[0]
    xT, Phi, _ = sh.integrate(x0, 2 * math.pi, np.array([0.0]))
    np.testing.assert_allclose(xT, x0, atol=1e-9)
    mu = np.linalg.eigvals(Phi)
    assert np.sum(np.abs(mu - 1) < 1e-8) == 2
    expected = np.exp(-2 * math.pi * np.array([0.7, 1.3, 2.1, 3.4]))
    rest = np.sort(np.abs(mu[np.abs(mu - 1) >= 1e-8]))
    np.testing.assert_allclose(rest, np.sort(expected), rtol=1e-6, atol=1e-12)


def test_bautin_fold_and_multipliers_by_shooting():
    br = _branch(Bautin, (-1.0, 1.0))
    assert br.stop == cycles.STOP_RANGE, br.reason
    folds = br.of_kind(cycles.FOLD)
    assert len(folds) == 1 and folds[0].V == pytest.approx(-0.25, abs=1e-8)
    assert folds[0].T == pytest.approx(2 * math.pi, rel=1e-9)
    inner = outer = 0
    for pt in br.points:
        if pt.special:
            continue
        r2 = _radius(pt) ** 2
        assert pt.stable == (r2 > 0.5)
        inner += r2 < 0.5
        outer += r2 > 0.5
        radial = math.exp(2 * r2 * (1 - 2 * r2) * 2 * math.pi)
        assert abs(pt.multipliers[0] - 1) < 1e-8
        assert np.min(np.abs(pt.multipliers - radial)) < 1e-6 * max(1.0, radial)
    assert inner >= 3 and outer >= 3
    assert cycles.lowest_stable([br]).V == pytest.approx(-0.25, abs=1e-8)


def test_shooting_through_the_wall_of_the_kinked_bautin_form():
    """Past the wall (a kink crossed by the whole orbit at once) every orbit is on its
    exact curve, stable, with an exact trivial multiplier; the branch's corner (the
    non-smooth fold at mu = -3/16) is the lowest stable speed."""
    br = _branch(BautinWall, (-1.0, 0.4))
    assert br.stop == cycles.STOP_RANGE, br.reason
    beyond = 0
    for pt in br.points:
        r = _radius(pt)
        assert pt.trivial_error < 1e-8
        if r > WALL_R + 1e-6 and not pt.special:
            beyond += 1
            assert pt.V == pytest.approx(WALL_K * (r - WALL_R) / r - r ** 2 + r ** 4, abs=1e-8)
            assert pt.stable
    assert beyond >= 3
    folds = br.of_kind(cycles.FOLD)
    assert len(folds) == 1 and folds[0].V == pytest.approx(-3 / 16, abs=1e-4)
    assert cycles.lowest_stable([br]).V == pytest.approx(-3 / 16, abs=1e-4)
