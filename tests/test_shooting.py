"""Limit cycles by shooting (railhunt/nonlinear/shooting.py) on systems with a known answer (the
kinked Bautin form for both correctors: tests/test_cycles.py; the vehicle's
flange-limited cycles: tests/test_flange_cycles.py)."""

import math

import numpy as np
import pytest
from cycle_systems import Bautin, Oscillator, check_bautin_points

from railhunt.nonlinear import continuation, cycles
from railhunt.nonlinear.shooting import Shooting

START = cycles.HopfStart(0.0, 1.0, np.zeros(Bautin.n_states), Bautin.q, Bautin.l1)


def _branch(system, speed_range):
    opt = cycles.Options(speed_range, np.ones(system.n_states), max_size=3.0,
                         corrector=cycles.SHOOTING, rtol=1e-10)
    return continuation.follow(system, np.array([0.0]), START, opt)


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
    check_bautin_points(br.points)
    assert cycles.lowest_stable([br]).V == pytest.approx(-0.25, abs=1e-8)


def test_a_models_kinematic_rows_are_taken_from_the_variations_not_multiplied():
    """A generated model's state is [q; qdot], so the first half of J(x) P is the second
    half of P: the flow that copies those rows (and multiplies only the others) gives
    the monodromy matrix and dx(T)/dV of the flow that multiplies all of J(x) P, on the
    6-DOF model with flange contact near its limit cycle (a switching surface crossed)."""
    from railhunt.linear.analysis import Workspace
    from railhunt.model import kernels
    from railhunt.model.params import KMH, Parameters
    from railhunt.nonlinear import timedomain

    k = kernels.load(6, "nonlinear", contact="flange")
    assert k.kinematic_rows == k.n_coords == k.n_states // 2
    p = Parameters().vector(420 * KMH)
    x0 = np.zeros(k.n_states)
    x0[Workspace(k).lateral] = 0.006  # the wheelsets beyond their clearance, at rest
    surfaces = timedomain.flange_surfaces(Workspace(k), p)
    assert surfaces
    copied = Shooting(k, np.full(k.n_states, 1e-3), 0.5, 10 * KMH, surfaces)
    multiplied = Shooting(k, np.full(k.n_states, 1e-3), 0.5, 10 * KMH, surfaces)
    multiplied.kinematic = 0
    a = copied.integrate(x0, 0.5, p)
    b = multiplied.integrate(x0, 0.5, p)
    assert copied.last_stats["landings"] > 0  # the surface was crossed
    for u, v in zip(a, b):
        np.testing.assert_allclose(u, v, rtol=1e-12, atol=1e-15)
