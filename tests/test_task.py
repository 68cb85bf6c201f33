"""The task function and control law of §4 (Eqs. 42-47), and the closed forms of §5 (Eqs. 50-51, 54, 56-57)."""

from __future__ import annotations

import numpy as np
import pytest

from vservo_sim.control.filters import KalmanCV
from vservo_sim.control.task import (
    GeneralCost,
    ScrewMotion,
    TaskError,
    TaskFunction,
    TrajectoryTracking,
    VelocityLimits,
    control_law,
    decompose,
    kernel_basis,
    limit_twists,
    pinv_and_projector,
    pinv_and_projector_stack,
)


def cylinder_L(z_d: float = 1.0, r: float = 0.1) -> tuple[np.ndarray, float, float]:
    """Eq. 50: L at s_d = (rho_d, 0, rho_d, pi) for the cylinder of §5.1."""
    rho = -r / np.sqrt(z_d**2 - r**2)
    lr = -z_d / (z_d**2 - r**2)
    L = np.array(
        [
            [lr, 0, -lr * rho, 0, -(1 + rho**2), 0],
            [0, 0, 0, -rho, 0, -1],
            [-lr, 0, -lr * rho, 0, 1 + rho**2, 0],
            [0, 0, 0, rho, 0, -1],
        ]
    )
    return L, rho, lr


def sphere_L(z_d: float = 0.8, mu: float = 0.02) -> np.ndarray:
    """Eq. 55 as printed (docs/errata.md corrects 1/z_d to (1 + mu_d)/z_d): the W that Eq. 57 inverts."""
    return np.array([[-1 / z_d, 0, 0, 0, -1 - mu, 0], [0, -1 / z_d, 0, 1 + mu, 0, 0], [0, 0, 2 * mu / z_d, 0, 0, 0]])


def test_full_row_rank_uses_W_equal_L_and_C_identity():
    """With L of full row rank, W = L and C = W L+ = I (Eqs. 50-51, 56)."""
    L, _, _ = cylinder_L()
    d = decompose(L)
    assert d.rank == 4
    np.testing.assert_allclose(d.W, L)
    np.testing.assert_allclose(d.C, np.eye(4), atol=1e-12)


def test_rank_deficient_W_is_an_orthonormal_row_space_basis_with_the_same_kernel():
    """When L loses row rank, W has orthonormal rows, full rank and Ker W = Ker L."""
    rng = np.random.default_rng(1)
    L = rng.normal(size=(3, 6))
    L = np.vstack([L, L[0] + 2 * L[1]])  # 4 rows, rank 3
    d = decompose(L)
    assert d.rank == 3 and d.W.shape == (3, 6)
    np.testing.assert_allclose(d.W @ d.W.T, np.eye(3), atol=1e-12)
    Kb = kernel_basis(L)
    np.testing.assert_allclose(d.W @ Kb, 0, atol=1e-12)
    np.testing.assert_allclose(L @ Kb, 0, atol=1e-12)


def test_products_used_by_the_loop_are_the_pseudo_inverse_and_the_kernel_projector():
    """W+ C = L+ and I - W+ W is the orthogonal projector on Ker L, whatever W is."""
    rng = np.random.default_rng(2)
    for L in (rng.normal(size=(4, 6)), np.vstack([rng.normal(size=(2, 6))] * 2)):
        d = decompose(L)
        np.testing.assert_allclose(d.K, np.linalg.pinv(L), atol=1e-10)
        np.testing.assert_allclose(d.P @ d.P, d.P, atol=1e-12)
        np.testing.assert_allclose(d.P, d.P.T, atol=1e-12)
        np.testing.assert_allclose(L @ d.P, 0, atol=1e-10)


def test_zero_interaction_matrix_is_rejected():
    """An all-zero L constrains nothing: a TaskError, not a silent zero twist."""
    with pytest.raises(TaskError, match="zero"):
        decompose(np.zeros((2, 6)))


def test_control_law_without_secondary_task_is_minus_lambda_L_pinv_error():
    """Eq. 46 with g_s = 0 and no target motion: T_S = -lambda L+ (s - s_d)."""
    L, _, _ = cylinder_L()
    task = TaskFunction(L, 0.7, 0.04)
    e_s = np.array([0.01, -0.02, 0.005, 0.03])
    np.testing.assert_allclose(task.step(e_s), -0.7 * np.linalg.pinv(L) @ e_s, atol=1e-14)


def test_cylinder_projector_matches_eq_51():
    """I - W+ W at the cylinder's s_d has the entries printed after Eq. 51 (l = lambda_rho^2 + (1+rho_d^2)^2)."""
    L, rho, lr = cylinder_L(z_d=1.3, r=0.2)
    l = lr**2 + (1 + rho**2) ** 2
    P = np.zeros((6, 6))
    P[0, 0] = (1 + rho**2) ** 2 / l
    P[0, 4] = P[4, 0] = lr * (1 + rho**2) / l
    P[1, 1] = 1.0
    P[4, 4] = lr**2 / l
    np.testing.assert_allclose(decompose(L).P, P, atol=1e-12)


def test_cylinder_pseudo_inverse_matches_eq_51():
    """The W+ printed after Eq. 51 is the true pseudo-inverse of Eq. 50's L."""
    L, rho, lr = cylinder_L(z_d=1.3, r=0.2)
    l = lr**2 + (1 + rho**2) ** 2
    Wp = np.zeros((6, 4))
    Wp[0, 0], Wp[0, 2] = lr / (2 * l), -lr / (2 * l)
    Wp[2, 0] = Wp[2, 2] = -1 / (2 * lr * rho)
    Wp[3, 1], Wp[3, 3] = -1 / (2 * rho), 1 / (2 * rho)
    Wp[4, 0], Wp[4, 2] = -(1 + rho**2) / (2 * l), (1 + rho**2) / (2 * l)
    Wp[5, 1] = Wp[5, 3] = -0.5
    np.testing.assert_allclose(decompose(L).W_pinv, Wp, atol=1e-12)


def test_automatic_beta_is_that_of_eq_54_and_gives_the_asked_velocities_at_e_zero():
    """beta 'auto' gives beta_x = l/(1+rho_d^2)^2, beta_y = 1, and T_S = (Vx, Vy, 0, 0, wy, 0) at e = 0 (Eq. 54)."""
    L, rho, lr = cylinder_L()
    l = lr**2 + (1 + rho**2) ** 2
    V = np.array([0.005, -0.005, 0, 0, 0, 0])
    sec = TrajectoryTracking(V)
    task = TaskFunction(L, 0.1, 0.04, secondary=sec)
    np.testing.assert_allclose(sec.beta[:2], [l / (1 + rho**2) ** 2, 1.0], rtol=1e-12)
    T = task.step(np.zeros(4))
    expected = np.array([V[0], V[1], 0, 0, sec.beta[0] * V[0] * (1 + rho**2) * lr / l, 0])
    np.testing.assert_allclose(T, expected, atol=1e-15)


def test_printed_eq_57_matrix_is_a_right_inverse_but_not_the_pseudo_inverse():
    """Eq. 57's matrix G satisfies W G = I, but differs from W+ unless z_d (1 + mu_d) = 1 (docs/errata.md)."""
    z, mu = 0.8, 0.02
    W = sphere_L(z, mu)
    G = np.zeros((6, 3))
    G[0, 0] = G[1, 1] = -z / 2
    G[2, 2] = z / (2 * mu)
    G[3, 1] = 1 / (2 * (1 + mu))
    G[4, 0] = -1 / (2 * (1 + mu))
    np.testing.assert_allclose(W @ G, np.eye(3), atol=1e-12)
    assert np.abs(G - np.linalg.pinv(W)).max() > 0.05
    np.testing.assert_allclose(decompose(W).W_pinv, np.linalg.pinv(W), atol=1e-12)


def test_trajectory_tracking_cost_follows_eq_53():
    """g_s = beta (x - V t) and dg_s/dt = -beta V (Eq. 53)."""
    sec = TrajectoryTracking([0.1, 0, 0, 0, 0, 0.2], beta=[2, 0, 0, 0, 0, 3])
    x = np.array([0.5, 1, 0, 0, 0, 0.1])
    np.testing.assert_allclose(sec.g(2.0, x), [2 * (0.5 - 0.2), 0, 0, 0, 0, 3 * (0.1 - 0.4)])
    np.testing.assert_allclose(sec.dg_dt(2.0, x), [-0.2, 0, 0, 0, 0, -0.6])


def test_trajectory_along_a_constrained_axis_is_refused():
    """Asking for a velocity along an axis the features fix raises TaskError."""
    L, _, _ = cylinder_L()
    with pytest.raises(TaskError, match="constrained"):
        TaskFunction(L, 0.1, 0.04, secondary=TrajectoryTracking([0, 0, 0.01, 0, 0, 0]))


def test_screw_motion_drives_the_camera_along_a_kernel_screw_at_e_zero():
    """A kernel screw given at a point of its axis is converted to the origin and applied as is at e = 0."""
    L, _, _ = cylinder_L()
    # rotation about the cylinder axis (0, 1, 0) through m = (0, 0, 1): at the origin V(O) = omega x mO = (-1, 0, 0)
    sec = ScrewMotion([0, 0, 0, 0, 1, 0], point=[0, 0, 1], speed=0.2)
    np.testing.assert_allclose(L @ sec.screw, 0, atol=1e-12)
    task = TaskFunction(L, 0.1, 0.04, secondary=sec)
    np.testing.assert_allclose(task.step(np.zeros(4)), 0.2 * sec.screw, atol=1e-14)


def test_general_cost_enters_through_the_projector():
    """A general cost adds -lambda P g_s - P dg_s/dt to the twist (Eqs. 42, 46-47)."""
    L, _, _ = cylinder_L()
    g = np.array([0.3, -0.2, 0.1, 0.0, 0.4, 0.2])
    dg = np.array([0.0, 0.1, 0.0, 0.2, 0.0, 0.0])
    task = TaskFunction(L, 0.5, 0.04, secondary=GeneralCost(lambda t, x: g, lambda t, x: dg))
    P = decompose(L).P
    np.testing.assert_allclose(task.step(np.zeros(4)), -0.5 * P @ g - P @ dg, atol=1e-14)


def test_scaling_limit_keeps_the_direction_and_counts_the_hit():
    """Scale mode divides the whole twist by its worst ratio; the hit is counted and flagged."""
    lim = VelocityLimits([0.1] * 3 + [0.5] * 3, mode="scale")
    T, hit = lim.apply(np.array([0.2, 0.05, 0, 0, 0, 0.25]))
    np.testing.assert_allclose(T, [0.1, 0.025, 0, 0, 0, 0.125])
    assert hit and lim.hits == 1


def test_clipping_limit_clips_each_component_and_counts_the_hit():
    """Clip mode bounds each component separately."""
    lim = VelocityLimits([0.1] * 6, mode="clip")
    T, hit = lim.apply(np.array([0.2, -0.3, 0.05, 0, 0, 0]))
    np.testing.assert_allclose(T, [0.1, -0.1, 0.05, 0, 0, 0])
    assert hit and lim.hits == 1


def test_a_twist_within_limits_is_untouched_and_not_counted():
    """No hit, no change."""
    lim = VelocityLimits([1.0] * 6)
    T, hit = lim.apply(np.full(6, 0.5))
    np.testing.assert_allclose(T, 0.5)
    assert not hit and lim.hits == 0


def test_task_records_limit_hits():
    """The task function flags the limited step."""
    L, _, _ = cylinder_L()
    task = TaskFunction(L, 10.0, 0.04, limits=VelocityLimits([0.01] * 6))
    task.step(np.array([0.1, 0.1, 0.1, 0.1]))
    assert task.limited and task.limits.hits == 1


def test_fixed_dof_is_never_commanded():
    """With wz fixed, the twist has wz = 0 and is the pseudo-inverse solution on the other five."""
    rng = np.random.default_rng(3)
    L = rng.normal(size=(4, 6))
    S = np.eye(6)[:, :5]
    task = TaskFunction(L, 1.0, 0.04, allowed=S)
    e_s = rng.normal(size=4)
    T = task.step(e_s)
    assert T[5] == 0.0
    np.testing.assert_allclose(T[:5], -np.linalg.pinv(L[:, :5]) @ e_s, atol=1e-12)


def test_current_mode_without_current_L_is_an_error():
    """Mode 'current' needs L at the current features."""
    L, _, _ = cylinder_L()
    with pytest.raises(TaskError, match="current"):
        TaskFunction(L, 1.0, 0.04, mode="current").step(np.zeros(4))


def test_mean_mode_uses_the_mean_of_desired_and_current_L():
    """Mode 'mean': T_S = -lambda ((L_d + L_c)/2)+ e_s."""
    rng = np.random.default_rng(4)
    L_d, L_c = rng.normal(size=(6, 6)), rng.normal(size=(6, 6))
    e_s = rng.normal(size=6)
    T = TaskFunction(L_d, 1.0, 0.04, mode="mean").step(e_s, L_c)
    np.testing.assert_allclose(T, -np.linalg.pinv(0.5 * (L_d + L_c)) @ e_s, atol=1e-10)


def test_feedforward_cancels_a_constant_target_velocity_in_the_linear_model():
    """With s_dot = L T_S + v_T, feeding the filtered estimate through Eq. 47 removes the tracking error."""
    rng = np.random.default_rng(5)
    L = rng.normal(size=(2, 6))
    v_T = np.array([0.05, -0.03])
    dt, lam = 0.04, 1.0
    errors = {}
    for name, est in (("none", None), ("kalman", KalmanCV(2, dt))):
        task = TaskFunction(L, lam, dt, estimator=est)
        e = np.zeros(2)
        for _ in range(400):
            T = task.step(e.copy())
            task.commit(T)
            e = e + (L @ T + v_T) * dt
        errors[name] = np.linalg.norm(e)
    assert errors["none"] == pytest.approx(np.linalg.norm(v_T) / lam, rel=0.05)
    assert errors["kalman"] < 1e-6


def test_estimation_without_commit_between_steps_is_a_named_error():
    """With a target-motion estimator, a second step without commit() raises TaskError saying what to do."""
    from vservo_sim.control.filters import make_filter

    L = np.array([[-1.0, 0, 0.1, 0, -1.0, 0], [0, -1.0, 0.1, 1.0, 0, 0]])
    task = TaskFunction(L, 1.0, 0.04, estimator=make_filter("kalman", 2, 0.04))
    task.step(np.array([0.1, 0.0]))
    with pytest.raises(TaskError, match="commit"):
        task.step(np.array([0.1, 0.0]))


@pytest.mark.parametrize("estimator", [None, "kalman"])
def test_every_step_needs_its_commit_not_only_the_first(estimator):
    """A step without commit() is refused every time, not once: a stale estimate is never reused silently."""
    from vservo_sim.control.filters import make_filter

    L = np.array([[-1.0, 0, 0.1, 0, -1.0, 0], [0, -1.0, 0.1, 1.0, 0, 0]])
    task = TaskFunction(L, 1.0, 0.04, estimator=None if estimator is None else make_filter(estimator, 2, 0.04))
    for _ in range(3):
        T = task.step(np.array([0.1, 0.0]))
        task.commit(T)
    task.step(np.array([0.1, 0.0]))
    for _ in range(2):
        with pytest.raises(TaskError, match="commit"):
            task.step(np.array([0.1, 0.0]))
    assert task.t == pytest.approx(3 * 0.04)


def test_commit_before_any_step_is_a_named_error():
    """commit() with no step waiting is a TaskError that says what it needs, not an AttributeError."""
    L = np.array([[-1.0, 0, 0.1, 0, -1.0, 0], [0, -1.0, 0.1, 1.0, 0, 0]])
    task = TaskFunction(L, 1.0, 0.04)
    with pytest.raises(TaskError, match="commit\\(\\) without a step"):
        task.commit(np.zeros(6))


def test_an_angle_mask_of_the_wrong_length_is_rejected():
    """angle_mask needs one entry per row of L."""
    L = np.array([[-1.0, 0, 0.1, 0, -1.0, 0], [0, -1.0, 0.1, 1.0, 0, 0]])
    with pytest.raises(TaskError, match="angle_mask"):
        TaskFunction(L, 1.0, 0.04, angle_mask=[True])


VMAX = np.array([0.1, 0.1, 0.1, 0.5, 0.5, 0.5])
#: twists whose largest ratio |T_i| / vmax_i is exactly 1 (at), just below and just above
AT = np.array([0.05, -0.1, 0.02, 0.2, -0.3, 0.1])
BELOW, ABOVE = AT * (1.0 - 1e-12), AT * (1.0 + 1e-9)
FAR = np.array([0.4, -0.05, 0.0, 0.1, 0.9, -0.2])


@pytest.mark.parametrize("mode", ["scale", "clip"])
def test_a_twist_at_or_just_below_its_limits_is_untouched_and_just_above_is_limited(mode):
    """The rule of both modes at the threshold ``max |T_i| / vmax_i = 1``: at it and just below, unchanged and
    not flagged; just above, flagged, and ``scale`` divides the whole twist by that ratio (direction kept) while
    ``clip`` clips each component to its bound."""
    for T in (AT, BELOW):
        out, limited = limit_twists(T, VMAX, mode)
        assert not limited and out is T
    for T in (ABOVE, FAR):
        out, limited = limit_twists(T, VMAX, mode)
        r = np.max(np.abs(T) / VMAX)
        want = T / r if mode == "scale" else np.clip(T, -VMAX, VMAX)
        assert limited
        np.testing.assert_array_equal(out, want)
        assert np.all(np.abs(out) <= VMAX)
    assert limit_twists(FAR, VMAX, "clip")[0][1] == FAR[1]  # a component within its bound stays
    assert limit_twists(FAR, VMAX, "scale")[0][1] != FAR[1]  # scaled with the rest


@pytest.mark.parametrize("mode", ["scale", "clip"])
def test_stacked_twists_are_limited_row_by_row_as_each_alone(mode):
    """The batch's form (M x 6): each row, at, below or above its limits, gets exactly what it gets alone."""
    rows = np.stack([AT, BELOW, ABOVE, FAR, -FAR, np.zeros(6)])
    out, limited = limit_twists(rows, VMAX, mode)
    for i, T in enumerate(rows):
        one, lim = limit_twists(T, VMAX, mode)
        assert limited[i] == lim
        np.testing.assert_array_equal(out[i], one)
    np.testing.assert_array_equal(limited, [False, False, True, True, True, False])


def test_task_steps_are_the_control_law_on_stacked_errors_row_by_row():
    """With a secondary task, a fixed DOF and clipping limits, M steps of TaskFunction (each from its own
    displacement x) equal control_law on the M errors stacked (one L+ for all, or one per row)."""
    rng = np.random.default_rng(7)
    L_d = rng.normal(size=(4, 6))
    S = np.eye(6)[:, :5]  # wz fixed
    M = 5
    E, X = rng.normal(size=(M, 4)) * 0.3, rng.normal(size=(M, 6)) * 0.1
    L_c = rng.normal(size=(M, 4, 6))
    for mode in ("desired", "current"):
        sec = TrajectoryTracking([0.0, 0.0, 0.05, 0.0, 0.0, 0.0], beta=[0, 0, 1.0, 0, 0, 0])
        task = TaskFunction(L_d, 0.7, 0.04, mode=mode, secondary=sec, limits=VelocityLimits(VMAX * 0.5, "clip"),
                            allowed=S)
        singles = []
        for i in range(M):
            task.reset()
            task.x = X[i].copy()
            singles.append(task.step(E[i], L_c[i]))
        if mode == "desired":
            K, P = task.desired.K, task.desired.P
        else:
            K, P, _, _ = pinv_and_projector_stack(L_c @ S)
        T, limited = control_law(E, K, np.full(M, 0.7), P=P, secondary=sec, t=0.0, x=X, S=S, limits=task.limits)
        np.testing.assert_allclose(T, np.array(singles), rtol=0, atol=1e-14)
        assert limited.any() and (T[:, 5] == 0).all()


def test_the_stacked_pseudo_inverse_is_each_matrix_own_full_rank_or_not():
    """pinv_and_projector_stack gives each matrix's L+, I - L+ L and rank, as pinv_and_projector alone; a zero
    matrix has rank 0."""
    rng = np.random.default_rng(8)
    A = rng.normal(size=(3, 6))
    Ls = np.stack([rng.normal(size=(4, 6)), np.vstack([A, A[0] - A[2]]), np.zeros((4, 6))])
    K, P, rank, _ = pinv_and_projector_stack(Ls)
    for i in range(2):
        K1, P1, r1 = pinv_and_projector(Ls[i])
        assert rank[i] == r1
        np.testing.assert_allclose(K[i], K1, atol=1e-12)
        np.testing.assert_allclose(P[i], P1, atol=1e-12)
    assert rank[2] == 0


def test_every_secondary_task_gives_stacked_gradients_row_by_row():
    """g_stack and dg_dt_stack (M x 6) of each kind of secondary task are its g and dg_dt per row."""
    X = np.random.default_rng(9).normal(size=(4, 6))
    tasks = [TrajectoryTracking([0.1, 0, 0, 0, 0.2, 0], beta=[1, 0, 0, 0, 2, 0]),
             ScrewMotion([0, 0, 1, 0, 0, 0.5], speed=0.3, ramp=1.0),
             GeneralCost(lambda t, x: np.sin(x) * t, lambda t, x: np.cos(x))]
    for sec in tasks:
        for t in (0.0, 0.4, 2.0):
            np.testing.assert_array_equal(sec.g_stack(t, X), np.array([sec.g(t, x) for x in X]))
            np.testing.assert_array_equal(sec.dg_dt_stack(t, X), np.array([sec.dg_dt(t, x) for x in X]))
