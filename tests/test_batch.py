"""Batched ideal runs: each run of a batch is the single-run loop's run, to 1e-12."""

from __future__ import annotations

import numpy as np
import pytest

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


def assert_batch_equals_single_runs(name, overrides, starts, modes, lams, seeds=None, noise=None):
    """Run each configuration alone with runner.run, then all in one batch; compare run by run."""
    singles = []
    for i, ((t, tu), mode, lam) in enumerate(zip(starts, modes, lams)):
        o = {**overrides, "task.interaction": mode, "task.lambda": lam, "start.cMo": {"t": t, "thetau_deg": tu}}
        if seeds is not None:
            o["seed"], o["perturbations.noise_px"] = int(seeds[i]), float(noise[i])
        sc = load_scenario(name, o)
        singles.append(run(sc, plant=make_plant(sc, ideal=True), task=make_task(sc)))
    sc = load_scenario(name, overrides)
    S = np.stack([pose(t, tu, degrees=True) for t, tu in starts])
    b = run_batch(sc, start_cMo=S, lam=lams, interaction=modes, seed=seeds, noise_px=noise, task=make_task(sc),
                  trace=True)
    for i, r in enumerate(singles):
        tr = b.traces[i]
        assert (b.status[i], int(b.iterations[i])) == (r.status, r.summary["iterations"]), f"run {i}"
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
        assert b.final_error_norm[i] == pytest.approx(r.summary["final_error_norm"], abs=1e-12, nan_ok=True)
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
