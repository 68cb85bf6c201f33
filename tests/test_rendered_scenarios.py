"""The shipped cylinder and sphere tasks closed on rendered 640x480 images on the UR5 (the paper's §5.1-5.2).

Full runs, so they carry the ``slow`` marker (CI runs them too). Each rendered run is compared with the
ideal run (free-flying camera, exact features) of the same scenario. The features used for control come
from the image; the true features (``features.project`` of the simulator's ``cMo``) are ground truth, used
here only to measure.
"""

from __future__ import annotations

import numpy as np
import pytest

from vservo_sim.loop.runner import run
from vservo_sim.scenario.plants import make_plant
from vservo_sim.scenario.scenario import load_scenario

pytestmark = pytest.mark.slow


def _runs(name: str):
    sc = load_scenario(name)
    assert sc.robot == "ur5", f"scenarios/{name}.toml should run on the arm by default"
    plant = make_plant(sc)
    try:
        rendered = run(sc, plant=plant)
    finally:
        plant.close()
    ideal = run(sc, plant=make_plant(sc, ideal=True))
    return sc, rendered, ideal


@pytest.fixture(scope="module")
def cylinder():
    return _runs("cylinder")


@pytest.fixture(scope="module")
def sphere():
    return _runs("sphere")


def _final_true_gap(sc, rendered, ideal) -> float:
    """max |s_true(rendered end) - s(ideal end)| in normalized units (angles wrapped)."""
    s_r = sc.features.project(rendered.cMo[-1])
    s_i = sc.features.project(ideal.cMo[-1])
    return float(np.abs(sc.features.error(s_r, s_i)).max())


@pytest.mark.parametrize("name", ["cylinder", "sphere"])
def test_rendered_run_tracks_every_frame_to_the_end(name, request):
    """No feature is lost and no arm limit stops the run: every frame of the run was tracked to its end."""
    sc, rendered, ideal = request.getfixturevalue(name)
    assert rendered.status in ("converged", "max_iterations"), rendered.summary["message"]
    assert rendered.summary["plant"]["frames"] == len(rendered.iters)


@pytest.mark.parametrize("name", ["cylinder", "sphere"])
def test_rendered_run_converges_to_the_ideal_final_features(name, request):
    """The true features at the end of the rendered run are those of the ideal run within 1e-3."""
    sc, rendered, ideal = request.getfixturevalue(name)
    assert _final_true_gap(sc, rendered, ideal) < 1e-3


def test_cylinder_secondary_task_moves_the_camera_as_in_the_ideal_run(cylinder):
    """Once e ~ 0, the commanded (Vx, Vy) along the camera axes match the ideal run's, i.e. the Eq. 54 values."""
    sc, rendered, ideal = cylinder
    V = sc.secondary.velocity
    late = slice(len(rendered.iters) // 2 + len(rendered.iters) // 4, -1)  # the last quarter: e ~ 0 in both runs
    for axis in (0, 1):
        np.testing.assert_allclose(np.median(rendered.T_S[late, axis]), V[axis], rtol=0.02)
        np.testing.assert_allclose(np.median(ideal.T_S[late, axis]), V[axis], rtol=0.02)
    # and the camera really moved along the linkage: the true features stayed at s_d meanwhile
    s_true = np.array([sc.features.project(M) for M in rendered.cMo[late]])
    err = np.array([sc.features.error(s, sc.features.s_d) for s in s_true])
    assert np.abs(err).max() < 2e-3


#: Median extraction errors over the whole runs, allowed: about twice those measured (2-core CPU, llvmpipe,
#: 640x480): cylinder limbs rho 0.075 px, theta 0.0016 deg; sphere outline centre 0.017 px, moments mu20 0.39 %,
#: mu11 0.13 %, mu02 0.48 % (relative to (mu20 + mu02) / 2). The runs are deterministic on one machine.
BOUNDS = {
    "cylinder": {"rho_px": 0.15, "theta_deg": 0.004},
    "sphere": {"centre_px": 0.04, "mu20_rel": 0.01, "mu11_rel": 0.005, "mu02_rel": 0.01},
}


@pytest.mark.parametrize("name", ["cylinder", "sphere"])
def test_extraction_over_the_run_is_as_accurate_as_measured(name, request):
    """Over the whole run, each parameter's median extraction error (the measured feature against the exact
    projection of the same frame) is within about twice what was measured: cylinder rho 0.15 px and theta
    0.004 degree, sphere centre 0.04 px and moments 1 %."""
    ee = request.getfixturevalue(name)[1].summary["extraction_error"][name]
    over = {k: (ee[k]["median"], b) for k, b in BOUNDS[name].items() if not ee[k]["median"] <= b}
    assert not over, f"{name}: medians over their bounds (median, bound): {over}"
