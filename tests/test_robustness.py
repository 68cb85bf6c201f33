"""The robustness table's smallest version (docs/robustness.md, studies/robustness.py): every ideal case does
what the theory predicts, the predictions hold quantitatively where the theory gives a number, and the
rendered plant applies each perturbation (one short UR5 run)."""

import copy
import math

import numpy as np
import pytest

from studies.robustness import CASES, PERTURBATIONS, Case, _intrinsics, run_case, scenario_of, verdict
from vservo_sim.loop.runner import run
from vservo_sim.pinhole.calibration import CameraBelief
from vservo_sim.scenario.plants import make_plant
from vservo_sim.scenario.scenario import load_scenario

IDEAL = [c for c in CASES if c.mode == "ideal"]


@pytest.fixture(scope="module")
def ideal_outcomes():
    return {c.name: run_case(c) for c in IDEAL}


@pytest.mark.slow
@pytest.mark.parametrize("case", IDEAL, ids=[c.name for c in IDEAL])
def test_each_ideal_case_does_what_the_theory_predicts(case, ideal_outcomes):
    """Noise: a floor of sqrt(sum sigma_i^2); an intrinsics error: ||s - s_d|| converges with the true features
    at true_of(s_d) (or, with the cylinder's secondary task, the floor e_ss); latency: converges in
    ~n_nominal / (1 + lambda dt) periods (robustness.verdict)."""
    o = ideal_outcomes[case.name]
    nominal = ideal_outcomes[Case(case.task, "ideal", "nominal").name]
    ok, why = verdict(o, nominal)
    assert ok, f"{case.name}: {why}"


def _floor(task: str, noise_px: float) -> float:
    return run_case_with(task, {"perturbations.noise_px": noise_px}).floor


def run_case_with(task: str, keys: dict):
    """A case with perturbation keys of its own (the study's table is left as it is)."""
    return run_case(Case(task, "ideal", f"test {sorted(keys.items())}", keys=keys))


def test_a_case_holds_its_own_copy_of_its_perturbation_keys():
    """A table case copies its entry of PERTURBATIONS and a case given keys keeps them: neither changes the
    study's table."""
    before = copy.deepcopy(PERTURBATIONS)
    table_case = Case("points", "ideal", "noise 0.5 px")
    table_case.keys["perturbations.noise_px"] = 9.0
    own = Case("points", "ideal", "two frames late", keys={"perturbations.latency_frames": 2})
    assert own.keys == {"perturbations.latency_frames": 2} and scenario_of(own).perturbations.latency_frames == 2
    assert PERTURBATIONS == before and "two frames late" not in PERTURBATIONS


@pytest.mark.slow
def test_the_noise_floor_scales_with_sigma_and_the_camera_filters_it(ideal_outcomes):
    """Twice the noise, twice the floor of ||s - s_d||; the true error is a fraction ~ sqrt(a / (2 - a)) of it."""
    half, one = _floor("points", 0.5), _floor("points", 1.0)
    assert one / half == pytest.approx(2.0, rel=0.1)
    o = ideal_outcomes["points/ideal/noise 0.5 px"]
    a = o.lam_dt
    assert o.true_floor / o.floor == pytest.approx(math.sqrt(a / (2 - a)), rel=0.5)


@pytest.mark.slow
def test_an_intrinsics_error_moves_the_equilibrium_to_the_predicted_pose(ideal_outcomes):
    """Four points seen fronto-parallel at 1 m with f believed 1.1 f and the principal point believed at
    (4, 3) px: the run converges in the features it reads, the camera at z = 1/1.1 m, shifted by
    (du, dv) / (f k) m, no rotation."""
    o = ideal_outcomes["points/ideal/focal +10 %, pp (4, 3) px"]
    assert o.status == "converged"
    sc = scenario_of(o.case)
    K = _intrinsics(sc)
    k = sc.perturbations.focal_scale
    du, dv = sc.perturbations.principal_point_px
    res = run(sc, plant=make_plant(sc, ideal=True))
    cMo = res.cMo[-1]
    np.testing.assert_allclose(cMo[:3, 3], [du / K.fx / k, dv / K.fy / k, 1.0 / k], atol=1e-7)
    np.testing.assert_allclose(cMo[:3, :3], np.eye(3), atol=1e-6)


def test_one_frame_of_latency_repeats_the_first_observation_and_is_stable_below_lambda_dt_1():
    """Latency 1: the first two periods read the same features; at lambda dt = 1.5 (stable without delay, below
    2) the delayed loop z^2 - z + a has roots outside the unit circle: the error grows until the points leave
    the image (lost) or pass diverge_above."""
    late = run_case_with("points", {"perturbations.latency_frames": 1})
    np.testing.assert_array_equal(late.error_rows[0], late.error_rows[1])
    # a = 1.5 with dt = 0.04, from near s_d, where the linear theory holds: |z| = sqrt(1.5) a period
    near = {"start.cMo": {"t": [0.002, -0.001, 1.01], "thetau_deg": [0.2, -0.1, 0.5]}}
    fast = {"task.lambda": 37.5, **near}
    assert run_case_with("points", fast).status == "converged"
    unstable = run_case_with("points", fast | {"perturbations.latency_frames": 1})
    assert unstable.status in ("lost", "diverged")
    norms = np.linalg.norm(unstable.error_rows, axis=1)
    assert norms[-1] > 100 * norms[0]


RENDERED = {
    "points": ("rigid", {"robot": "ur5", "arm.scene": "ur5_points"}),
    "cylinder": ("cylinder", {}),
}


def _rendered(task: str, keys: dict, periods: int = 3):
    cam = {"camera.width": 320, "camera.height": 240, "camera.fovy_deg": 45.0}
    name, edits = RENDERED[task]
    sc = load_scenario(name, {**edits, **cam, **keys})
    plant = make_plant(sc)
    try:
        return sc, run(sc, plant=plant, max_iterations=periods)
    finally:
        plant.close()


@pytest.mark.parametrize("task", RENDERED)
def test_the_rendered_plant_reads_the_image_with_the_believed_intrinsics_adds_noise_and_delays(task):
    """On the UR5's first image (the same in both runs): the tracker with the believed intrinsics reads each
    feature class's perceive() of what it reads with the true ones (dots, and the cylinder's limb lines), plus
    the seeded noise; the next period reads the same features again (one frame of latency), which the
    unperturbed run does not."""
    keys = {
        "perturbations.noise_px": 0.5,
        "perturbations.focal_scale": 1.1,
        "perturbations.principal_point_px": [4.0, 3.0],
        "perturbations.latency_frames": 1,
    }
    sc0, nominal = _rendered(task, {})
    sc, perturbed = _rendered(task, keys)
    K = _intrinsics(sc)
    fs = sc.features
    s0 = nominal.error[0] + fs.s_d
    belief = CameraBelief.of(sc.perturbations)
    read = np.concatenate([belief.perceive(f, s0[sl], K) for f, sl in zip(fs.features, fs.slices)])
    sigma = np.concatenate([f.noise_sigma(read[sl], 0.5 / K.fx) for f, sl in zip(fs.features, fs.slices)])
    noise = sigma * np.random.default_rng(sc.seed).standard_normal(fs.size)
    np.testing.assert_allclose(perturbed.error[0] + fs.s_d, read + noise, atol=1e-9)
    np.testing.assert_array_equal(perturbed.error[1], perturbed.error[0])
    assert np.abs(nominal.error[1] - nominal.error[0]).max() > 1e-5
