"""Batched ideal runs: each run of a batch is the single-run loop's run, to 1e-12, with the same messages."""

from __future__ import annotations

import re

import numpy as np
import pytest

from vservo_sim.control.task import GeneralCost, TaskFunction
from vservo_sim.geometry import pose, thetau
from vservo_sim.loop.runner import run
from vservo_sim.scenario.plants import make_plant
from vservo_sim.scenario.scenario import load_scenario
from vservo_sim.scenario.task import make_task
from vservo_sim.sim.batch import BatchError, run_batch
from vservo_sim.sim.batch_lie import exp6

CAMERA = {"camera.width": 640, "camera.height": 480, "camera.fovy_deg": 45.0}
FULL_SPHERE = {"targets": [{"type": "sphere", "center": [0.0, 0.0, 0.0], "radius": 0.1}]}


def near_starts(name: str, overrides: dict, k: int = 3, seed: int = 1) -> list[tuple[list, list]]:
    """k start poses (t, theta-u in degrees) drawn around the scenario's own start."""
    sc = load_scenario(name, overrides)
    t0, tu0 = sc.start_cMo[:3, 3], np.rad2deg(thetau(sc.start_cMo))
    rng = np.random.default_rng(seed)
    return [((t0 + rng.uniform(-0.05, 0.05, 3)).tolist(), (tu0 + rng.uniform(-5, 5, 3)).tolist()) for _ in range(k)]


def assert_batch_equals_single_runs(name, overrides, starts, modes, lams, seeds=None, noise=None, make=make_task):
    """Run each configuration alone with runner.run, then all in one batch; compare run by run (``make``: the
    task function of a scenario)."""
    singles = []
    for i, ((t, tu), mode, lam) in enumerate(zip(starts, modes, lams)):
        o = {**overrides, "task.interaction": mode, "task.lambda": lam, "start.cMo": {"t": t, "thetau_deg": tu}}
        if seeds is not None:
            o["seed"], o["perturbations.noise_px"] = int(seeds[i]), float(noise[i])
        sc = load_scenario(name, o)
        singles.append(run(sc, plant=make_plant(sc, ideal=True), task=make(sc)))
    sc = load_scenario(name, overrides)
    S = np.stack([pose(t, tu, degrees=True) for t, tu in starts])
    b = run_batch(sc, start_cMo=S, lam=lams, interaction=modes, seed=seeds, noise_px=noise, task=make(sc),
                  trace=True)
    for i, r in enumerate(singles):
        tr = b.traces[i]
        assert (b.status[i], int(b.iterations[i])) == (r.status, r.summary["iterations"]), f"run {i}"
        assert b.message[i] == r.summary["message"], f"run {i}: message"
        # the single run's trace ends with the end state; after a lost feature it is a row without an observation,
        # which the batch's trace does not keep
        end_only = np.isnan(r.error_norm[-1]) and not r.T_S[-1].any()
        n = len(r.iters) - 1 if end_only and len(tr["error"]) == len(r.iters) - 1 else len(r.iters)
        assert len(tr["error"]) == n, f"run {i}: trace length"
        for key, want in (("error", r.error[:n]), ("error_norm", r.error_norm[:n]), ("T_S", r.T_S[:n]),
                          ("cMo", r.cMo[:n])):
            scale = max(1.0, float(np.abs(want).max(initial=0.0)))
            np.testing.assert_allclose(tr[key], want, rtol=0, atol=1e-12 * scale, err_msg=f"run {i} {key}")
        np.testing.assert_array_equal(tr["limited"], r.limited[:n])
        fen = r.summary["final_error_norm"]  # None when no observation was made: NaN in a BatchResult
        assert b.final_error_norm[i] == pytest.approx(np.nan if fen is None else fen, abs=1e-12, nan_ok=True)
        farthest = np.sqrt((r.cMo[:n, :3, 3] ** 2).sum(axis=1)).max(initial=0.0)  # as a rendered sweep row
        assert b.max_distance[i] == pytest.approx(farthest, rel=1e-12), f"run {i}: max_distance"
    return b


@pytest.mark.parametrize(
    ("name", "overrides", "modes"),
    [
        ("rigid", {}, ["desired", "current", "mean"]),  # four points
        ("corner", {}, ["desired", "current", "desired"]),  # a segment, wz fixed, secondary task along Ker L
        ("plane", {}, ["desired", "current", "mean"]),  # segment lengths only (a selection)
        ("prismatic", {}, ["desired", "current", "desired"]),  # three lines
        ("revolute", {}, ["desired", "current", "desired"]),  # a circle and a point
        ("sphere", {}, ["desired", "current", "mean"]),  # the reduced sphere (Xc, Yc, mu)
        ("sphere", FULL_SPHERE, ["desired", "current", "desired"]),  # the full sphere (5 moments)
        ("cylinder", {}, ["desired", "current", "mean"]),  # limb lines, field of view, trajectory secondary task
    ],
    ids=["point", "segment", "segment-length", "line", "circle+point", "sphere-reduced", "sphere", "cylinder"],
)
def test_every_run_of_a_batch_has_the_trace_of_the_single_run_loop(name, overrides, modes):
    """For each feature type: status, iterations, errors, twists and poses equal runner.run's, run by run.

    ``mean`` is left out where L is rank-deficient by construction (lines, circle, segment, full sphere): there
    the mean of two such L has a singular value at the rank threshold, the rank flips from step to step and
    rounding decides the trace, in the single run as in the batch.
    """
    o = {**overrides, "task.stop.max_iterations": 120}
    assert_batch_equals_single_runs(name, o, near_starts(name, o), modes, [0.5, 1.0, 0.8])


def test_noise_seeds_limits_loss_and_divergence_match_the_single_runs():
    """Seeded pixel noise per run, velocity limits, a run lost behind the camera and one diverging."""
    starts = [([0.05, -0.04, 1.3], [8, -6, 25]), ([0.3, 0.2, 1.0], [0, 0, 10]), ([0.0, 0.0, 1.0], [0, 0, 175]),
              ([0.0, 0.0, 1.0], [0, 0, 120])]
    o = {**CAMERA, "task.stop.max_iterations": 200, "task.limits": {"mode": "scale", "max": [0.2] * 3 + [0.5] * 3}}
    b = assert_batch_equals_single_runs("rigid", o, starts, ["desired", "current", "desired", "mean"],
                                        [1.0, 0.5, 1.0, 1.0], seeds=[1, 2, 3, 4], noise=[0.5, 0.0, 1.0, 2.0])
    assert "lost" in b.status and b.limit_hits.sum() > 0
    o = {"task.stop.max_iterations": 200, "task.stop.diverge_above": 0.6}
    b = assert_batch_equals_single_runs("camera_retreat", o, starts[2:], ["desired", "current"], [1.0, 1.0])
    assert "diverged" in b.status


def test_a_batch_cut_into_blocks_gives_each_run_the_same_result():
    """Beyond BLOCK_RUNS runs the batch loops over blocks of runs, one after the other: every run's result and
    trace are those of the same batch looped at once, in the order of the runs, to rounding (here 7 runs in blocks
    of 2-3, with noise, a run lost and the three L choices)."""
    import vservo_sim.sim.batch as batch

    o = {**CAMERA, "task.stop.max_iterations": 150}
    starts = [([0.05, -0.04, 1.3], [8, -6, 25]), ([0.3, 0.2, 1.0], [0, 0, 10]), ([0.0, 0.0, 1.0], [0, 0, 175])]
    starts += near_starts("rigid", o, k=4)
    sc = load_scenario("rigid", o)
    S = np.stack([pose(t, tu, degrees=True) for t, tu in starts])
    modes = ["desired", "current", "desired", "mean", "current", "desired", "mean"]
    kw = dict(start_cMo=S, lam=[1.0, 0.5, 1.0, 0.8, 1.2, 0.6, 1.0], interaction=modes, seed=list(range(7)),
              noise_px=[0.5, 0.0, 1.0, 0.0, 0.3, 0.0, 0.2], task=make_task(sc), trace=True)
    whole = run_batch(sc, **kw)
    batch_runs = batch.BLOCK_RUNS
    try:
        batch.BLOCK_RUNS = 3
        cut = run_batch(sc, **kw)
    finally:
        batch.BLOCK_RUNS = batch_runs
    assert "lost" in whole.status
    assert (cut.status, cut.message, cut.interaction) == (whole.status, whole.message, whole.interaction)
    assert cut.run_iterations == whole.run_iterations
    for name in ("iterations", "converged_at", "final_error_norm", "final_cMo", "cond_min", "cond_max", "max_distance",
                 "limit_hits", "lam", "seed", "noise_px"):
        np.testing.assert_allclose(getattr(cut, name), getattr(whole, name), rtol=1e-12, atol=1e-12, err_msg=name)
    for i, (a, b) in enumerate(zip(cut.traces, whole.traces, strict=True)):
        for key in b:
            np.testing.assert_allclose(a[key], b[key], rtol=0, atol=1e-12, err_msg=f"run {i} {key}")


def test_finished_runs_stop_costing():
    """The work done is one observation per iteration of each run while it goes: sum(iterations + 1)."""
    sc = load_scenario("rigid", {"task.stop.max_iterations": 400})
    S = np.stack([pose([0.0, 0.0, z], [0, 0, 10.0], degrees=True) for z in (1.02, 1.3, 2.0)])
    b = run_batch(sc, start_cMo=S, lam=[2.0, 1.0, 0.2], task=make_task(sc))
    assert len(set(b.iterations.tolist())) == 3
    assert b.run_iterations == int((b.iterations + 1).sum())


def test_options_the_batch_cannot_reproduce_are_refused_by_name():
    """A feedforward estimator, latency or a moving target raise BatchError naming the option."""
    sc = load_scenario("tracking")
    with pytest.raises(BatchError, match="feedforward"):
        run_batch(sc, task=make_task(sc))
    sc = load_scenario("rigid", {"perturbations.latency_frames": 2})
    with pytest.raises(BatchError, match="latency"):
        run_batch(sc, task=make_task(sc))
    sc = load_scenario("rigid")
    with pytest.raises(BatchError, match="noise"):
        run_batch(sc, noise_px=[0.0, 1.0], task=make_task(sc))
    with pytest.raises(BatchError, match="interaction"):
        run_batch(sc, interaction=["desired", "inverse"], task=make_task(sc))


def test_batched_exponential_is_pinocchios():
    """exp6 over N twists (large, small and zero rotations) equals pinocchio.exp6 to rounding."""
    import pinocchio as pin

    rng = np.random.default_rng(0)
    xi = np.concatenate([rng.normal(size=(20, 6)), 1e-7 * rng.normal(size=(20, 6)), np.zeros((1, 6))])
    want = np.stack([pin.exp6(x).homogeneous for x in xi])
    np.testing.assert_allclose(exp6(xi), want, rtol=0, atol=1e-15)


def random_starts(rng, k: int, *, behind: int = 0) -> list[tuple[list, list]]:
    """k start poses drawn over a wide range (t in m, theta-u in degrees), the first ``behind`` of them with
    the object behind the camera or across the image plane."""
    out = []
    for j in range(k):
        t = [*rng.uniform(-0.3, 0.3, 2), rng.uniform(0.6, 2.0)]
        tu = rng.uniform(-40, 40, 3)
        if j < behind:
            t[2], tu[0] = rng.uniform(-0.5, 0.05), rng.uniform(150, 180)
        out.append((t, tu.tolist()))
    return out


@pytest.mark.parametrize(
    ("name", "overrides", "modes"),
    [
        ("rigid", CAMERA, ["desired", "current", "mean"]),
        ("prismatic", CAMERA, ["desired", "current", "desired"]),
        ("cylinder", {}, ["desired", "current", "mean"]),
        ("revolute", {}, ["desired", "current", "desired"]),
        ("sphere", CAMERA, ["desired", "current", "mean"]),
    ],
    ids=["point", "line", "cylinder", "circle+point", "sphere-reduced"],
)
def test_random_and_degenerate_starts_end_as_the_single_runs_with_the_same_message(name, overrides, modes):
    """Random starts, some behind the camera or across the image plane, and high gains that lose features
    mid-run: the same status, iterations, trace and message word for word (which feature, which depth).

    (Segment lengths alone leave the camera free along several axes: from random starts it wanders where the
    loop amplifies rounding, so that scenario keeps its starts near its own, above.)"""
    rng = np.random.default_rng(sum(map(ord, name)))
    o = {**overrides, "task.stop.max_iterations": 60}
    starts = random_starts(rng, 9, behind=3)
    lams = [1.0, 0.6, 1.4, 1.0, 0.6, 1.4, 30.0, 60.0, 200.0]
    b = assert_batch_equals_single_runs(name, o, starts, (modes * 3)[:9], lams)
    assert "lost" in b.status


def test_rigid_at_unstable_gains_is_lost_at_the_same_time_and_point_as_the_single_run():
    """``rigid`` at lambda = 60 and 200 (a sweep's grid; lambda dt = 2.4 and 8, an unstable loop whose twists
    reach 1e4 m/s, so that rounding grows by orders of magnitude each period): lost at the same iteration, the
    same point named in the same words; the depth agrees to the rounding that such a run amplifies."""
    sc = load_scenario("rigid")
    b = run_batch(sc, lam=[60.0, 200.0], task=make_task(sc))
    pattern = re.compile(r"(t=[0-9.]+s: point \[[^]]+\] has depth z=)(\S+)( m: it is on or behind the image plane)")
    for i, lam in enumerate((60.0, 200.0)):
        one = load_scenario("rigid", {"task.lambda": lam})
        r = run(one, plant=make_plant(one, ideal=True), task=make_task(one))
        assert (b.status[i], int(b.iterations[i])) == (r.status, r.summary["iterations"]) == ("lost", b.iterations[i])
        got, want = pattern.fullmatch(b.message[i]), pattern.fullmatch(r.summary["message"])
        assert got and want, (b.message[i], r.summary["message"])
        assert (got[1], got[3]) == (want[1], want[3])
        assert float(got[2]) == pytest.approx(float(want[2]), rel=1e-2)


@pytest.mark.parametrize("mode", ["scale", "clip"])
def test_velocity_limits_in_both_modes_give_the_single_runs(mode):
    """Limits in ``scale`` and ``clip`` mode, tight enough that most twists hit them: batch == single, hits
    and the per-iteration ``limited`` flags included."""
    o = {"task.stop.max_iterations": 150, "task.limits": {"mode": mode, "max": [0.05] * 3 + [0.2] * 3}}
    starts = near_starts("rigid", o, k=3) + [([0.05, -0.04, 1.3], [8, -6, 25])]
    b = assert_batch_equals_single_runs("rigid", o, starts, ["desired", "current", "mean", "desired"],
                                        [1.0, 2.0, 0.7, 3.0])
    assert (b.limit_hits > 0).all() and (b.limit_hits < b.iterations).any()


def test_a_general_cost_secondary_task_is_evaluated_per_run():
    """A ``GeneralCost`` secondary task (callables of one 6-vector x) drives each run as in the single run."""

    def with_general_cost(sc):
        t = make_task(sc)
        g = GeneralCost(lambda t, x: 0.3 * x + np.array([0, 0, 0.01, 0, 0, 0]), lambda t, x: np.full(6, 0.002))
        return TaskFunction(t.L_d, t.lam, t.dt, mode=t.mode, secondary=g, limits=t.limits, allowed=t.S,
                            angle_mask=t.angle_mask)

    o = {"task.stop.max_iterations": 80}
    assert_batch_equals_single_runs("prismatic", o, near_starts("prismatic", o), ["desired", "current", "desired"],
                                    [0.5, 1.0, 0.8], make=with_general_cost)


def test_the_task_functions_gain_and_mode_are_the_defaults_and_an_estimator_is_refused():
    """Without per-run ``lam`` and ``interaction`` the batch runs the task's, not the scenario's; a task with
    an estimator is refused by name."""
    o = {"task.stop.max_iterations": 80}
    sc = load_scenario("rigid", o)
    base = make_task(sc)
    task = TaskFunction(base.L_d, 2.5, base.dt, mode="current", angle_mask=base.angle_mask)
    b = run_batch(sc, task=task, trace=True)
    r = run(sc, plant=make_plant(load_scenario("rigid", {**o, "task.interaction": "current"}), ideal=True), task=task)
    assert (b.lam[0], b.interaction[0], b.status[0], int(b.iterations[0])) == (2.5, "current", r.status,
                                                                              r.summary["iterations"])
    np.testing.assert_allclose(b.traces[0]["T_S"], r.T_S, rtol=0, atol=1e-12)
    with pytest.raises(BatchError, match="estimator"):
        run_batch(load_scenario("rigid"), task=make_task(load_scenario("tracking")))


def test_a_believed_principal_point_and_focal_length_act_on_the_batch_as_on_the_ideal_camera():
    """An intrinsics error (focal scale and principal point) perturbs each batched run as the single run."""
    o = {**CAMERA, "task.stop.max_iterations": 100, "perturbations.focal_scale": 1.2,
         "perturbations.principal_point_px": [6.0, -4.0]}
    for name, modes in (("rigid", ["desired", "current", "mean"]), ("cylinder", ["desired", "current", "desired"])):
        assert_batch_equals_single_runs(name, o, near_starts(name, o), modes, [0.5, 1.0, 0.8])


def poses_rows(rng, n: int) -> np.ndarray:
    """n camera poses as rows (3 x 4 x n): random ones in front, some behind, some through the features."""
    from vservo_sim.sim.batch_lie import rows

    M = []
    for j in range(n):
        t = [*rng.uniform(-0.3, 0.3, 2), rng.uniform(0.4, 2.0) if j % 4 else rng.uniform(-1.0, 0.1)]
        M.append(pose(t, rng.uniform(-60, 60, 3), degrees=True))
    M += [pose([0.0, 0.0, 0.0], [0, 0, 0]), pose([0.0, 0.0, 1.0], [90, 0, 0], degrees=True),
          pose([0.1, 0.0, 0.0], [0, 90, 0], degrees=True)]  # on the features, along them, edge-on
    return rows(np.stack(M))


@pytest.mark.parametrize(
    "feature",
    [
        "Point([0.1, -0.1, 0.02])",
        "Line([0.0, 0.1, 0.0], [1.0, 0.2, 0.0])",
        "Cylinder([0.0, 0.0, 0.0], [0.0, 1.0, 0.1], 0.05)",
    ],
)
def test_a_features_vectorised_batched_forms_are_its_per_pose_forms(feature):
    """Point, Line and Cylinder vectorise the base class's per-pose loop: the same s, the same lost poses with
    the same messages, the same L (to rounding) and the same view test, on random and degenerate poses."""
    from vservo_sim.features import Cylinder, Feature, Line, Point  # noqa: F401 (named by the parameters)
    from vservo_sim.pinhole.intrinsics import Intrinsics
    from vservo_sim.pinhole.visibility import FieldOfView

    f = eval(feature)
    P = poses_rows(np.random.default_rng(11), 40)
    s, lost = f.project_batch(P)
    s0, lost0 = Feature.project_batch(f, P)
    assert lost == lost0 and lost
    ok = np.setdiff1d(np.arange(P.shape[2]), list(lost))
    np.testing.assert_allclose(s[:, ok], s0[:, ok], rtol=0, atol=1e-12)
    tm, _ = f.terms_batch(P[..., ok])
    tm0, _ = Feature.terms_batch(f, P[..., ok])
    L, err = f.interaction_from_batch(s0[:, ok].T, tm)
    L0, err0 = Feature.interaction_from_batch(f, s0[:, ok].T, tm0)
    assert err == err0
    good = np.setdiff1d(np.arange(ok.size), list(err))
    np.testing.assert_allclose(L[good], L0[good], rtol=0, atol=1e-9)
    view = FieldOfView(Intrinsics.from_fovy(45.0, 640, 480))
    out = f.out_of_view_batch(view, s0[:, ok].T, P[..., ok])
    assert out == Feature.out_of_view_batch(f, view, s0[:, ok].T, P[..., ok]) and out


def test_a_group_of_points_names_the_first_point_with_no_image_as_the_single_run():
    """Consecutive points batched as one group: a pose where several are behind the camera names the first in
    stacking order, in the words and with the depth of FeatureSet.observe and Point.project."""
    from vservo_sim.features import DegenerateGeometryError, FeatureSet, Point

    fs = FeatureSet([Point(p) for p in ([-0.1, -0.1, 0.3], [0.1, -0.1, 0.0], [0.1, 0.1, 0.6])])
    cMo = pose([0.0, 0.0, -0.4], [0, 0, 0])  # depths -0.1, -0.4, 0.2: the first two have no image, the second deeper
    (group, _, _), = fs.batch_parts()
    _, lost = group.project_batch(cMo[:3, :, None])
    for call in (lambda: fs.observe(cMo), lambda: fs.project(cMo)):
        with pytest.raises(DegenerateGeometryError) as exc:
            call()
        assert lost == {0: str(exc.value)}
    assert lost[0] == "point [-0.1, -0.1, 0.3] has depth z=-0.1 m: it is on or behind the image plane"
