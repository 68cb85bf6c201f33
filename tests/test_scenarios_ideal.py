"""The shipped scenarios on the ideal camera: what each task does (§5, §3.2), measured on the run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vservo_sim.app import cli
from vservo_sim.app.outputs import write_outputs
from vservo_sim.geometry import inverse, log_pose
from vservo_sim.linkage.kernel import analyse
from vservo_sim.loop.runner import run
from vservo_sim.scenario.scenario import SCENARIO_DIR, load_scenario


def load_ideal(name, overrides: dict | None = None):
    """A shipped scenario on the ideal free-flying camera (exact features), whatever its robot."""
    return load_scenario(name, {**(overrides or {}), "robot": "ideal"})


def linkage_report(name: str, capsys) -> dict:
    """What `vservo-sim linkage NAME --json` says."""
    assert cli.main(["linkage", name, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def camera_path(r) -> np.ndarray:
    """Camera positions in the object frame along a run, (n, 3)."""
    return np.array([inverse(M)[:3, 3] for M in r.cMo])


# -- §5.1: the cylinder ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cylinder_run():
    sc = load_ideal("cylinder")
    return sc, run(sc)


def test_cylinder_error_decays_exponentially_at_rate_lambda(cylinder_run):
    """log ||s - s_d|| has a slope of -lambda within 10 % once the transient is over (Eq. 44)."""
    sc, r = cylinder_run
    w = (r.error_norm < 1e-2) & (r.error_norm > 1e-7)
    assert w.sum() > 100
    slope = np.polyfit(r.t[w], np.log(r.error_norm[w]), 1)[0]
    assert slope == pytest.approx(-sc.lam, rel=0.10)


def test_cylinder_secondary_task_moves_the_camera_at_vx_vy_while_s_stays(cylinder_run):
    """Once e ~ 0, the camera translates at Vx, Vy along its x, y axes within 2 % and s stays at s_d (Eq. 54)."""
    sc, r = cylinder_run
    V = sc.secondary.velocity
    late = r.error_norm < 1e-6
    assert late.sum() > 200
    np.testing.assert_allclose(r.T_S[late][:-1, 0], V[0], rtol=0.02)
    np.testing.assert_allclose(r.T_S[late][:-1, 1], V[1], rtol=0.02)
    assert np.all(np.diff(np.flatnonzero(late)) == 1), "s left s_d after reaching it"


def test_cylinder_linkage_is_named(capsys):
    """The cylinder realises the prismatic/revolute (cylindrical) linkage of class 2 (§3.2.4)."""
    rep = linkage_report("cylinder", capsys)
    assert rep["class"] == 2 and rep["name"] == "cylindrical"


# -- §5.2: the sphere -----------------------------------------------------------------------------------------


def test_sphere_converges_to_the_desired_distance_from_the_centre():
    """Ball-and-socket: the run converges and the camera ends at the desired distance from the centre."""
    sc = load_ideal("sphere")
    r = run(sc)
    assert r.status == "converged"
    centre = sc.spec.targets[0].center
    d_final = np.linalg.norm(r.cMo[-1][:3, :3] @ centre + r.cMo[-1][:3, 3])
    assert d_final == pytest.approx(np.linalg.norm(sc.desired_cMo[:3, 3]), abs=1e-5)


def test_sphere_linkage_is_spherical(capsys):
    """s = (Xc, Yc, mu) leaves the three rotations about the centre free (Eq. 39)."""
    rep = linkage_report("sphere", capsys)
    assert rep["class"] == 3 and rep["name"] == "spherical"


# -- §3.2: one scenario per canonical linkage ----------------------------------------------------------------

CANONICAL = [
    ("rigid", 0, "rigid"),
    ("three_lines", 0, "rigid"),  # §3.2.1's other example
    ("prismatic", 1, "prismatic"),
    ("revolute", 1, "revolute"),
    ("two_circles", 1, "revolute"),  # §3.2.3: the second circle in another plane
    ("circle_centres", 2, "cylindrical"),  # §3.2.4: the axis z, from the circle centres
    ("plane", 3, "planar"),
    ("plane_mesh", 3, "planar"),  # §3.2.5: the larger edge set, weighted in and out of the image
    ("tracking", 4, "class 4"),
]
STATIC = {"target_motion": None, "task.feedforward": None}
#: a pose at s_d for the scenarios whose desired value is given as s
AT_S_D = {"tracking": {"t": [0.0, 0.0, 1.2], "thetau_deg": [0.0, 0.0, 0.0]}}


@pytest.mark.parametrize(("name", "cls", "linkage"), CANONICAL)
def test_canonical_scenario_converges(name, cls, linkage):
    """From its start pose, the task converges to s = s_d (target held still for tracking)."""
    r = run(load_ideal(name, STATIC | {"task.stop.at_convergence": True}))
    assert r.status == "converged"
    assert r.error_norm[-1] ** 2 < load_ideal(name).stop.error_sq_below


@pytest.mark.parametrize(("name", "cls", "linkage"), CANONICAL)
def test_linkage_command_names_the_canonical_linkage(name, cls, linkage, capsys):
    """`vservo-sim linkage` gives the class and the name of §3.2 for each scenario's L at s_d."""
    rep = linkage_report(name, capsys)
    assert rep["class"] == cls and rep["name"] == linkage


@pytest.mark.parametrize(("name", "cls", "linkage"), [c for c in CANONICAL if c[1] > 0])
def test_secondary_task_along_the_kernel_moves_the_camera_while_s_stays(name, cls, linkage):
    """Started at s_d, a secondary task along each kernel screw moves the camera, and s stays at s_d."""
    base = load_ideal(name, STATIC)
    desired = base.spec.task.desired
    start = desired.cMo.model_dump() if desired.cMo is not None else AT_S_D[name]
    K = analyse(base.L_desired()).kernel
    assert K.shape[1] == cls
    for j in range(cls):
        sec = {"type": "screw", "screw": K[:, j].tolist(), "speed": 0.05}
        sc = load_ideal(
            name,
            STATIC
            | {
                "start.cMo": start,
                "task.secondary": sec,
                "task.stop.at_convergence": False,
                "task.stop.max_iterations": 100,
            },
        )
        r = run(sc)
        moved = np.abs(r.T_S[:-1] - 0.05 * K[:, j]).max()
        assert moved < 1e-3, f"{name}: the twist is not the kernel screw"
        travel = log_pose(r.cMo[0] @ inverse(r.cMo[-1]))  # the camera's displacement c0Mc_end as a twist
        assert np.linalg.norm(travel) > 0.1, f"{name}: the camera did not move along kernel screw {j}"
        assert r.error_norm.max() < 1e-4, f"{name}: s left s_d along kernel screw {j}"


def test_rigid_kernel_is_empty_so_a_secondary_task_cannot_move_the_camera():
    """Class 0: I - W+ W = 0, so any secondary cost leaves the camera where s = s_d."""
    desired = load_ideal("rigid").spec.task.desired.cMo.model_dump()
    sc = load_ideal(
        "rigid",
        {
            "start.cMo": desired,
            "task.stop.at_convergence": False,
            "task.stop.max_iterations": 50,
            "task.secondary": {"type": "screw", "screw": [0.1, 0, 0, 0, 0, 0.1]},
        },
    )
    r = run(sc)
    assert np.abs(r.T_S).max() < 1e-12 and r.error_norm.max() < 1e-12


# -- tracking a moving target --------------------------------------------------------------------------------


@pytest.mark.parametrize("law", ["constant", "sinusoid"])
def test_feedforward_reduces_the_tracking_error(law):
    """With the target moving, alpha-beta-gamma and Kalman feed-forward (Eq. 47) cut the steady tracking error
    at least tenfold compared with none."""
    ov = (
        {}
        if law == "constant"
        else {"target_motion": {"law": "sinusoid", "amplitude": [0.2, 0.1, 0, 0, 0, 0], "frequency": 0.1}}
    )
    err = {}
    for f in ("none", "abg", "kalman"):
        r = run(load_ideal("tracking", ov | {"task.feedforward.filter": f}))
        err[f] = r.error_norm[len(r.error_norm) // 2 :].mean()
    assert err["abg"] < 0.1 * err["none"]
    assert err["kalman"] < 0.1 * err["none"]


# -- camera_retreat: a rotation of pi about the optical axis -------------------------------------------------


def retreat(mode: str, angle_deg: float = 180.0):
    sc = load_ideal("camera_retreat", {"task.interaction": mode, "start.cMo.thetau_deg": [0.0, 0.0, angle_deg]})
    return sc, run(sc)


def test_retreat_with_current_L_backs_away_along_the_optical_axis_without_turning():
    """Current L: the camera only moves backwards along z (at the velocity limit) and never turns."""
    sc, r = retreat("current")
    tz = r.cMo[:, 2, 3]
    assert r.status == "max_iterations"
    assert np.all(np.diff(tz) > 0) and tz[-1] > 10 * tz[0]
    np.testing.assert_allclose(np.abs(r.T_S[:-1, [0, 1, 3, 4, 5]]).max(), 0, atol=1e-9)
    assert r.error_norm[-1] > 0.9 * np.linalg.norm(sc.s_d)


def test_retreat_with_desired_L_advances_into_the_target_and_loses_it():
    """Desired L: the camera moves forward along z without turning until the points pass behind it."""
    _, r = retreat("desired")
    tz = r.cMo[:, 2, 3]
    assert r.status == "lost" and "behind" in r.summary["message"]
    assert np.all(np.diff(tz) < 0)
    np.testing.assert_allclose(np.abs(r.T_S[:-1, [0, 1, 3, 4, 5]]).max(), 0, atol=1e-9)


def test_retreat_with_mean_L_starts_singular_at_exactly_pi():
    """Mean L at exactly pi: vz and wz vanish from (L_d + L_c)/2, so the first twist is zero."""
    _, r = retreat("mean")
    assert np.abs(r.T_S[0]).max() < 1e-10


def test_retreat_with_mean_L_turns_about_the_optical_axis_near_pi():
    """Mean L from 170 degrees: converges by turning about the optical axis, staying at its depth."""
    _, r = retreat("mean", 170.0)
    assert r.status == "converged"
    np.testing.assert_allclose(r.cMo[:, 2, 3], 1.0, atol=1e-6)
    assert np.abs(r.T_S[:-1, 5]).max() > 0.5


# -- determinism ----------------------------------------------------------------------------------------------


def test_same_scenario_and_seed_write_identical_traces(tmp_path: Path):
    """Two runs with image noise and the same seed write byte-identical trace.csv files."""
    text = (SCENARIO_DIR / "rigid.toml").read_text()
    text += "\n[camera]\nwidth = 640\nheight = 480\nfovy_deg = 60.0\n[perturbations]\nnoise_px = 0.5\n"
    p = tmp_path / "noisy.toml"
    p.write_text(text)
    traces = []
    for k in range(2):
        write_outputs(run(load_ideal(p)), tmp_path / f"o{k}")
        traces.append((tmp_path / f"o{k}" / "trace.csv").read_bytes())
    assert traces[0] == traces[1]
    other = load_ideal(p, {"seed": 1})
    write_outputs(run(other), tmp_path / "o2")
    assert (tmp_path / "o2" / "trace.csv").read_bytes() != traces[0]
