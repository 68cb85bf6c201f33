"""§5.3: a camera fixed on the cart's base (``[cart] arm = "locked"``) cannot be positioned by a gradient law in the
image, while the same task with the arm driven converges."""

from __future__ import annotations

import numpy as np
import pytest

from vservo_sim.loop.runner import run
from vservo_sim.robots.cart import Cart
from vservo_sim.scenario.scenario import load_scenario

Q0 = np.array([-1.508491007, -1.641716602, 0.7853981634, 0.0, 0.0, 0.0])


def test_a_locked_arm_moves_only_the_base():
    """With the arm locked the inputs are (v, omega, 0, 0, 0), and the applied twist lies in the span of the base's
    two columns of J_c."""
    cart = Cart()
    cart.locked_arm = True
    T_S = np.array([0.05, 0.02, 0.1, 0.0, 0.1, 0.0])
    cmd = cart.velocity(Q0, T_S)
    assert cmd.status == "ok"
    np.testing.assert_array_equal(cmd.u[2:], 0.0)
    np.testing.assert_array_equal(cmd.qdot[3:], 0.0)
    J = cart.jacobian(Q0)[:, :2]
    np.testing.assert_allclose(cmd.T_S_applied, J @ cmd.u[:2], atol=1e-14)
    # the least-squares twist of the base alone: the residual is orthogonal to its two columns
    np.testing.assert_allclose(J.T @ (T_S - cmd.T_S_applied), 0.0, atol=1e-12)
    driven = Cart().velocity(Q0, T_S)
    assert np.linalg.norm(T_S - driven.T_S_applied) < np.linalg.norm(T_S - cmd.T_S_applied)


def test_the_camera_on_the_base_stalls_short_of_a_sideways_pose():
    """The base cannot move sideways: the error drops by what (v, omega) can do, then stays."""
    r = run(load_scenario("base_camera", {"task.stop.max_iterations": 120}))
    e = r.error_norm
    assert r.status == "max_iterations"
    assert e[-1] > 0.5 * e[0]
    assert abs(e[-1] - e[60]) < 1e-2 * e[0]  # from period 60 on it moves by less than 1 % of where it began


@pytest.mark.slow
def test_the_same_task_converges_with_the_arm_driven():
    r = run(load_scenario("base_camera", {"cart.arm": "driven"}))
    assert r.status == "converged"
    np.testing.assert_allclose(r.cMo[-1][:3, 3], load_scenario("base_camera").desired_cMo[:3, 3], atol=2e-3)


def test_the_arm_setting_is_checked():
    with pytest.raises(Exception, match="cart.arm"):
        load_scenario("base_camera", {"cart.arm": "welded"})
