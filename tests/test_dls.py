"""Resolved-rate control shared by the arm and the cart (vservo_sim.robots._dls)."""

import numpy as np

from vservo_sim.control.limits import scale_to_limits
from vservo_sim.robots._dls import damped_solve, limit_reached


def test_well_conditioned_jacobian_is_solved_exactly():
    """Away from singularities, x = J+ b with no damping: J x = b."""
    rng = np.random.default_rng(0)
    J, b = rng.normal(size=(6, 6)), rng.normal(size=6)
    sol = damped_solve(J, b, sigma_damp=1e-3, damping_max=0.05, sigma_stop=1e-9)
    assert sol.lam2 == 0.0 and sol.message == ""
    np.testing.assert_allclose(J @ sol.x, b, atol=1e-10)
    np.testing.assert_allclose(sol.cond, np.linalg.cond(J))


def test_near_singular_jacobian_is_damped_and_bounded():
    """Below sigma_damp the solution is damped: smaller than the undamped one, with lambda > 0."""
    J = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, 1e-4])
    b = np.ones(6)
    sol = damped_solve(J, b, sigma_damp=1e-2, damping_max=0.05, sigma_stop=1e-9)
    assert sol.damping > 0
    assert abs(sol.x[5]) < 1e4 * 0.01  # the undamped solution would be 1e4


def test_singular_jacobian_stops_with_a_reason():
    """Below sigma_stop there is no solution, and the message names sigma_min."""
    sol = damped_solve(np.diag([1.0, 1.0, 0.0]), np.ones(3), sigma_damp=1e-2, damping_max=0.05, sigma_stop=1e-6)
    assert sol.x is None and "sigma_min" in sol.message


def test_scaling_keeps_the_direction_and_meets_every_limit():
    """The whole command is scaled by one factor so that every |x_i| <= x_max_i."""
    x, x_max = np.array([2.0, -1.0, 0.5]), np.array([1.0, 1.0, 1.0])
    y, limited = scale_to_limits(x, x_max)
    assert limited and np.all(np.abs(y) <= x_max + 1e-12)
    np.testing.assert_allclose(y / np.linalg.norm(y), x / np.linalg.norm(x))
    z, limited = scale_to_limits(x / 4, x_max)
    assert not limited
    np.testing.assert_array_equal(z, x / 4)


def test_limit_stop_ignores_motion_away_from_the_limit():
    """A joint at its lower limit moving up is fine; moving further down is reported with that bound."""
    q, lo, hi = np.array([-1.0, 0.0]), np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    assert limit_reached(q, np.array([0.5, 0.0]), 0.1, lo, hi, margin=0.01) is None
    assert limit_reached(q, np.array([-0.5, 0.0]), 0.1, lo, hi, margin=0.01) == (0, -1.0)
