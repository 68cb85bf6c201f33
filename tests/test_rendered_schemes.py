"""PBVS and 2½-D on the rendered UR5: the four dots of ``ur5_points`` tracked in the image, the pose estimated
from them (an estimate, compared here with the ground truth), and the loop closed on the plant itself
(``T_S = -lambda L(s)^+ (s - s_d)``, Eq. 43 with the current L). Small and short: 320 x 240, 60 periods."""

from __future__ import annotations

import numpy as np
import pytest

from vservo_sim.scenario.scenario import load_scenario
from vservo_sim.sim.arm_plant import ArmPlant
from vservo_sim.sim.world import World

W, H, FOVY = 320, 240, 45.0
DT, LAMBDA, PERIODS = 0.04, 1.0, 60


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pbvs_ur5", "twohalf_d_ur5"])
def test_pbvs_and_twohalf_d_converge_on_the_rendered_arm_with_the_pose_estimated_from_the_image(name):
    """Every frame is tracked; the error (on the estimated pose) falls below a quarter of its start, the true one
    too (exp(-lambda dt k) gives 0.09 after 60 periods; the arm's one-period lag leaves more), and the estimate
    stays within about twice what is measured of the truth (s - s_true: at 320 x 240, up to 16 mm and 0.9 degree
    for PBVS, the tilt and the lateral translation of four coplanar dots trading off)."""
    sc = load_scenario(name)
    fs = sc.features
    plant = ArmPlant(World("ur5_points", width=W, height=H, fovy_deg=FOVY), fs, DT, start_cMo=sc.start_cMo)
    try:
        errors, true_errors, estimate = [], [], []
        for k in range(PERIODS):
            obs = plant.observe()
            assert obs.status == "ok", f"period {k}: {obs.message}"
            e = fs.error(obs.s)
            errors.append(np.linalg.norm(e))
            true_errors.append(np.linalg.norm(fs.error(obs.s_true)))
            estimate.append(np.abs(obs.s - obs.s_true))
            L = fs.interaction_from(obs.s, fs.terms(obs.cMo_true))
            assert plant.apply(-LAMBDA * np.linalg.pinv(L) @ e).status == "ok"
        summary = plant.summary()
    finally:
        plant.close()
    assert errors[-1] < 0.25 * errors[0] and true_errors[-1] < 0.25 * true_errors[0], (errors, true_errors)
    est = np.array(estimate)
    assert est[:, 3:].max() < np.radians(2.0), est.max(axis=0)
    if name == "pbvs_ur5":
        assert est[:, :3].max() < 0.03, est.max(axis=0)
    # the summary labels it an estimate and carries its error against the truth, per component
    f = fs.features[0]
    entry = summary["extraction_error"][f"{f.kind}0 (estimate)"]
    assert entry["tz"]["max"] == pytest.approx(est[:, 2].max()) if name == "pbvs_ur5" else "logZ" in entry
    assert entry["tuz_deg"]["max"] == pytest.approx(np.degrees(est[:, 5].max()))
