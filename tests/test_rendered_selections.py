"""A choice of components runs on the rendered UR5 wherever its base feature does: the image
measures the whole feature (the base), the controller uses the chosen components.

Small and short: 320x240 images, a few dozen periods, the loop closed here on the plant itself
(``s = observe()``, ``T_S = -lambda L_d^+ (s - s_d)``, ``apply(T_S)``, Eq. 43 with the desired ``L``).
"""

from __future__ import annotations

import numpy as np
import pytest

from vservo_sim.features import Cylinder, FeatureSet, Segment, SelectedFeature
from vservo_sim.scenario.scenario import load_scenario
from vservo_sim.sim.arm_plant import ArmPlant
from vservo_sim.sim.world import World

W, H, FOVY = 320, 240, 45.0
DT, LAMBDA, PERIODS = 0.04, 1.0, 60


def _servo(scene: str, fs: FeatureSet, start_cMo: np.ndarray, cdMo: np.ndarray, periods: int):
    """Close the loop for ``periods`` periods; returns the error norms, the true-feature error norms and the
    plant's summary."""
    fs.set_desired_pose(cdMo)
    L_pinv = np.linalg.pinv(fs.interaction(cdMo))
    plant = ArmPlant(World(scene, width=W, height=H, fovy_deg=FOVY), fs, DT, start_cMo=start_cMo)
    try:
        errors, true_errors = [], []
        for k in range(periods):
            obs = plant.observe()
            assert obs.status == "ok", f"period {k}: {obs.message}"
            e = fs.error(obs.s)
            errors.append(float(np.linalg.norm(e)))
            true_errors.append(float(np.linalg.norm(fs.error(obs.s_true))))
            step = plant.apply(-LAMBDA * L_pinv @ e)
            assert step.status == "ok", f"period {k}: {step.message}"
        return np.array(errors), np.array(true_errors), plant.summary()
    finally:
        plant.close()


@pytest.fixture(scope="module")
def plane():
    """scenarios/plane.toml's three segment lengths (Eq. 37), from its start, on the triangle of ur5_plane."""
    sc = load_scenario("plane")
    fs = FeatureSet([SelectedFeature(f.base, ["l"]) for f in sc.features.features])
    assert all(isinstance(f.base, Segment) for f in fs.features)
    return _servo("ur5_plane", fs, sc.start_cMo, sc.desired_cMo, PERIODS)


@pytest.fixture(scope="module")
def cylinder_rho():
    """scenarios/cylinder.toml's cylinder reduced to its two rho components, from that scenario's start."""
    sc = load_scenario("cylinder")
    (cyl,) = sc.features.features
    assert isinstance(cyl, Cylinder)
    fs = FeatureSet([SelectedFeature(cyl, ["rho1", "rho2"])])
    return _servo("ur5_cylinder", fs, sc.start_cMo, sc.desired_cMo, PERIODS)


@pytest.mark.parametrize("name", ["plane", "cylinder_rho"])
def test_a_selection_is_tracked_on_the_rendered_arm_and_its_error_decays(name, request):
    """Every frame is tracked, and the error of the chosen components falls below a quarter of its start, in the
    image and in truth (``exp(-lambda dt k)`` would give 0.09 after 60 periods; the arm's one-period lag leaves
    0.12-0.17 in the image; the measured lengths' bias of about 2 px at the triangle's corners stays in it)."""
    errors, true_errors, summary = request.getfixturevalue(name)
    assert summary["frames"] == len(errors)
    assert errors[-1] < 0.25 * errors[0], errors
    assert true_errors[-1] < 0.25 * true_errors[0], true_errors


@pytest.mark.parametrize(("name", "kind"), [("plane", "segment"), ("cylinder_rho", "cylinder")])
def test_the_extraction_error_is_that_of_the_whole_base_feature(name, kind, request):
    """The summary's extraction error is that of the measured base, with all its parameters: the segments'
    centres and the limbs' lines within a pixel over the run."""
    _, _, summary = request.getfixturevalue(name)
    err = summary["extraction_error"][kind]
    if kind == "segment":
        assert set(err) == {"centre_px", "length_px", "alpha_deg"}
        assert err["centre_px"]["max"] < 1.0, err
    else:
        assert set(err) == {"rho_px", "theta_deg"}
        assert err["rho_px"]["max"] < 1.0, err
