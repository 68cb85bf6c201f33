"""The Rerun recording of a run, read back from the file, and the drawing of features it relies on."""

from __future__ import annotations

import argparse
import threading

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb

from helpers import wait_until
from record_support import SQUARE, STEPS, K, camera_at, columns, decode, frame, iterations, links_at, record_run, wMo
from vservo_sim.app.commands.replay import cmd_replay
from vservo_sim.errors import InputError
from vservo_sim.features import FeatureSet, Point, SelectedFeature, Sphere
from vservo_sim.features.circle import Circle
from vservo_sim.features.cylinder import Cylinder
from vservo_sim.features.line import Line
from vservo_sim.features.segment import Segment
from vservo_sim.geometry import pose
from vservo_sim.pinhole.draw import clip_line_to_image, draw_feature, draw_target, ellipse_polyline
from vservo_sim.pinhole.intrinsics import Intrinsics
from vservo_sim.record import DEFAULT_INTRINSICS, TWIST_LABELS, Recorder, RecordingError, summarize
from vservo_sim.record import writer as record_writer
from vservo_sim.record.sinks import ThreadSink


@pytest.fixture(scope="module")
def square_run(tmp_path_factory):
    """A recorded run of four points with images on even steps, and what was logged."""
    fs = FeatureSet(SQUARE)
    fs.set_desired_pose(pose([0.0, 0.0, 0.6]))
    path = tmp_path_factory.mktemp("rec") / "square.rrd"
    return path, fs, record_run(path, fs, SQUARE, images=True, s_true=True)


# --- what a recording holds -----------------------------------------------------------------------------


def test_each_error_component_is_one_entity_with_one_row_per_step(square_run):
    """plots/error/<label> exists for every FeatureSet label, with one row per logged step."""
    path, fs, _ = square_run
    entities = summarize(path).entities
    for lab in fs.labels:
        assert entities[f"/plots/error/{lab}"].rows == STEPS


def test_error_series_equal_the_logged_errors(square_run):
    """The s_i - s_di series read back equal the error vectors that were logged."""
    path, fs, logged = square_run
    for k, lab in enumerate(fs.labels):
        its, vals = columns(path, f"/plots/error/{lab}", "Scalars:scalars")
        assert its == list(range(STEPS))
        np.testing.assert_allclose([v[0] for v in vals], [st["error"][k] for st in logged])


def test_error_norm_series_equals_the_logged_norms(square_run):
    """plots/error_norm read back equals ||s - s_d|| as logged, step by step."""
    path, _, logged = square_run
    _, vals = columns(path, "/plots/error_norm", "Scalars:scalars")
    np.testing.assert_allclose([v[0] for v in vals], [st["error_norm"] for st in logged])


def test_twist_components_are_six_series_of_T_S(square_run):
    """plots/T_S/<vx..wz> hold the six components of T_S, in order (linear first)."""
    path, _, logged = square_run
    for j, lab in enumerate(TWIST_LABELS):
        _, vals = columns(path, f"/plots/T_S/{lab}", "Scalars:scalars")
        np.testing.assert_allclose([v[0] for v in vals], [st["T_S"][j] for st in logged])


def test_extra_scalars_are_series_under_plots_extra(square_run):
    """A scalar named "qdot/0" becomes the series plots/extra/qdot/0 with the logged values."""
    path, _, logged = square_run
    _, vals = columns(path, "/plots/extra/qdot/0", "Scalars:scalars")
    np.testing.assert_allclose([v[0] for v in vals], [st["scalars"]["qdot/0"] for st in logged])


def test_measurement_error_series_is_s_minus_s_true(square_run):
    """With s_true given, plots/measurement_error/<label> holds s - s_true."""
    path, fs, logged = square_run
    _, vals = columns(path, f"/plots/measurement_error/{fs.labels[0]}", "Scalars:scalars")
    np.testing.assert_allclose([v[0] for v in vals], [st["s"][0] - st["s_true"][0] for st in logged])


def test_image_rows_equal_the_steps_that_had_an_image(square_run):
    """The image entity has one row per step given an image, at those iterations."""
    path, _, logged = square_run
    its, _ = columns(path, "/world/camera/image/rgb", "EncodedImage:blob")
    assert its == [st["iteration"] for st in logged if st["image"] is not None]


@pytest.mark.parametrize("every", [2, 3, 5])
def test_the_view_is_logged_at_one_step_in_view_every_and_at_the_last_step(tmp_path, every):
    """With view_every = k the view (image, features drawn, paths, robot links) is logged at steps 0, k, 2k...
    and at the last step, each at its own iteration with its own content; the series and the camera pose at
    every step."""
    fs = FeatureSet(SQUARE)
    fs.set_desired_pose(pose([0.0, 0.0, 0.6]))
    path = tmp_path / "every.rrd"
    logged = record_run(path, fs, SQUARE, images=True, s_true=True, robot=True, view_every=every)
    views = sorted(set(range(0, STEPS, every)) | {STEPS - 1})
    its, blobs = columns(path, "/world/camera/image/rgb", "EncodedImage:blob")
    assert its == [i for i in views if logged[i]["image"] is not None]  # record_run gives images on even steps
    for i, blob in zip(its, blobs):
        assert np.abs(decode(blob).astype(float) - frame(i)).mean() < 3.0
    for name in ("current", "true"):
        its, points = columns(path, f"/world/camera/image/features/{name}/points", "Points2D:positions")
        assert its == views
        key = "s" if name == "current" else "s_true"
        for i, p in zip(its, points):
            np.testing.assert_allclose(p, K.to_pixels(logged[i][key].reshape(-1, 2)), atol=1e-3)
    its, strips = columns(path, "/world/camera_path", "LineStrips3D:strips")
    assert its == views
    for i, strip in zip(its, strips):  # the path drawn at a view runs through every step before it
        np.testing.assert_allclose(np.asarray(strip[0]).reshape(-1, 3)[-1], logged[i]["wMc"][:3, 3], atol=1e-6)
        assert len(strip[0]) == i + 1
    for ent in ("/world/robot/skeleton", "/world/robot/base_path"):
        assert columns(path, ent, "LineStrips3D:strips")[0] == views
    for ent in ("/plots/error_norm", "/world/camera", "/plots/measurement_error/" + fs.labels[0]):
        assert iterations(path, ent) == list(range(STEPS)), ent


def test_view_every_below_one_and_an_unknown_worker_are_refused(tmp_path):
    fs = FeatureSet(SQUARE, s_d=np.zeros(8))
    with pytest.raises(RecordingError, match="view_every must be a positive integer"):
        Recorder(tmp_path / "x.rrd", scenario_name="x", features=fs, targets=[], intrinsics=K, wMo=wMo, view_every=0)
    with pytest.raises(RecordingError, match="worker must be one of process, thread, inline, got 'gpu'"):
        Recorder(tmp_path / "x.rrd", scenario_name="x", features=fs, targets=[], intrinsics=K, wMo=wMo, worker="gpu")


def test_images_are_jpeg_that_decode_to_the_logged_rgb_frame(square_run):
    """Each image is stored as JPEG and decodes (BGR->RGB) to the logged frame up to JPEG loss."""
    path, _, logged = square_run
    its, blobs = columns(path, "/world/camera/image/rgb", "EncodedImage:blob")
    _, media = columns(path, "/world/camera/image/rgb", "EncodedImage:media_type")
    assert all(m == ["image/jpeg"] for m in media)
    for it, blob in zip(its, blobs):
        assert np.abs(decode(blob).astype(float) - logged[it]["image"]).mean() < 3.0


def test_camera_transform_is_wMc(square_run):
    """world/camera holds wMc's translation and rotation at every step."""
    path, _, logged = square_run
    _, t = columns(path, "/world/camera", "Transform3D:translation")
    _, R = columns(path, "/world/camera", "Transform3D:mat3x3")
    np.testing.assert_allclose(np.array(t)[:, 0], [st["wMc"][:3, 3] for st in logged], atol=1e-6)
    # Rerun stores a Mat3x3 column-major.
    R_read = np.array(R)[:, 0].reshape(-1, 3, 3).transpose(0, 2, 1)
    np.testing.assert_allclose(R_read, [st["wMc"][:3, :3] for st in logged], atol=1e-6)


def test_camera_path_grows_by_one_centre_per_step(square_run):
    """The camera path's last strip passes through every camera centre logged."""
    path, _, logged = square_run
    _, strips = columns(path, "/world/camera_path", "LineStrips3D:strips")
    np.testing.assert_allclose(np.array(strips[-1][0]), [st["wMc"][:3, 3] for st in logged], atol=1e-6)


@pytest.mark.parametrize("bound", [3, 4])
def test_a_long_camera_path_is_drawn_with_a_bounded_number_of_vertices(tmp_path, monkeypatch, bound):
    """However long the run, each step's path strip has at most bound + 1 vertices, taken in order from the
    logged centres, from the first centre to the current one (so the work per step does not grow)."""
    monkeypatch.setattr(record_writer, "MAX_PATH_VERTICES", bound)
    fs = FeatureSet(SQUARE)
    fs.set_desired_pose(pose([0.0, 0.0, 0.6]))
    logged = record_run(tmp_path / "long.rrd", fs, SQUARE, images=False, worker="inline")  # the patch applies here
    centres = np.array([st["wMc"][:3, 3] for st in logged])
    its, strips = columns(tmp_path / "long.rrd", "/world/camera_path", "LineStrips3D:strips")
    assert its == list(range(STEPS))
    for i, cell in zip(its, strips):
        strip = np.array(cell[0])
        assert 1 <= len(strip) <= bound + 1
        np.testing.assert_allclose(strip[0], centres[0], atol=1e-6)
        np.testing.assert_allclose(strip[-1], centres[i], atol=1e-6)
        picked = [int(np.argmin(np.linalg.norm(centres[: i + 1] - v, axis=1))) for v in strip]
        np.testing.assert_allclose(strip, centres[picked], atol=1e-6)  # every vertex is a logged centre
        assert picked == sorted(set(picked))  # in order, none twice
    assert len(np.array(strips[-1][0])) > bound // 2  # subsampled, not cut to the first and last centres


def test_pinhole_is_static_with_the_intrinsics_and_rdf_convention(tmp_path):
    """The frustum is a static Pinhole with K, the image size and camera_xyz RDF (our x right, y down, z fwd)."""
    path = tmp_path / "p.rrd"
    fs = FeatureSet(SQUARE, s_d=np.zeros(8))
    with Recorder(path, scenario_name="p", features=fs, targets=SQUARE, intrinsics=K, wMo=wMo):
        pass
    store = rr.chunk.RrdReader(path).stream().collect()
    (ch,) = [c for c in store.stream() if c.entity_path == "/world/camera/image" and c.is_static]
    b = ch.to_record_batch()
    K_read = np.array(b.column("Pinhole:image_from_camera").to_pylist()[0][0]).reshape(3, 3).T
    np.testing.assert_allclose(K_read, K.K, rtol=1e-6)
    np.testing.assert_allclose(b.column("Pinhole:resolution").to_pylist()[0][0], [K.width, K.height])
    rdf = [d.value for d in rr.components.ViewCoordinates.RDF.coordinates]  # Right, Down, Forward
    assert b.column("Pinhole:camera_xyz").to_pylist()[0][0] == rdf


def test_default_image_plane_is_640x480_fovy_60():
    """Without intrinsics (ideal mode) features are drawn on a 640x480, fovy 60 deg image plane."""
    assert DEFAULT_INTRINSICS == Intrinsics.from_fovy(60.0, 640, 480)


def test_every_target_is_drawn_statically_in_the_world(square_run):
    """Each target primitive gives a static entity under world/targets, at wMo times its object-frame position."""
    path, _, _ = square_run
    for k, p in enumerate(SQUARE):
        store = rr.chunk.RrdReader(path).stream().collect()
        (ch,) = [c for c in store.stream() if c.entity_path == f"/world/targets/{k}_point/points"]
        assert ch.is_static
        xyz = ch.to_record_batch().column("Points3D:positions").to_pylist()[0][0]
        np.testing.assert_allclose(xyz, wMo[:3, :3] @ p.xyz + wMo[:3, 3], atol=1e-6)


def test_blueprint_is_sent_with_the_recording(square_run):
    """The file holds a blueprint store beside the recording (the Figure 6 layout)."""
    path, _, _ = square_run
    reader = rr.chunk.RrdReader(path)
    assert len(reader.recordings()) == 1
    assert len(reader.blueprints()) == 1


def test_summary_counts_iterations_and_reports_the_final_error_norm(square_run):
    """summarize() finds STEPS iterations, both timelines, and the last logged error norm."""
    path, _, logged = square_run
    s = summarize(path)
    assert s.iterations == STEPS
    assert {"iteration", "time"} <= s.timelines
    assert s.final_error_norm == pytest.approx(logged[-1]["error_norm"])
    assert s.scenario == "four-points"


def test_features_of_every_kind_are_drawn_each_step(tmp_path):
    """A set of point, line, segment, circle and cylinder draws one strip per line/curve each step (2 for
    the cylinder), and points for the point and the centres."""
    targets = [
        Point([0.0, 0.0, 0.0]),
        Line([0.0, 0.05, 0.0], [1.0, 0.2, 0.0]),
        Segment([-0.1, -0.1, 0.0], [0.1, -0.12, 0.0]),
        Circle([0.05, 0.05, 0.0], [0.0, 0.0, 1.0], 0.05),
        Cylinder([0.0, 0.0, 0.3], [0.0, 1.0, 0.0], 0.04),
    ]
    fs = FeatureSet(targets)
    fs.set_desired_pose(pose([0.0, 0.0, 0.9]))
    path = tmp_path / "kinds.rrd"
    record_run(path, fs, targets, images=False)
    _, strips = columns(str(path), "/world/camera/image/features/current/lines", "LineStrips2D:strips")
    _, points = columns(str(path), "/world/camera/image/features/current/points", "Points2D:positions")
    assert [len(x) for x in strips] == [1 + 1 + 1 + 2] * STEPS  # line, segment, circle, two limbs
    assert [len(x) for x in points] == [1 + 1 + 1] * STEPS  # the point, the segment's and circle's centres


def test_targets_of_every_kind_are_static_line_strips_in_the_world(tmp_path):
    """Line, segment, circle, cylinder targets each give a static LineStrips3D entity under world/targets."""
    targets = [
        Line([0.0, 0.05, 0.0], [1.0, 0.2, 0.0]),
        Segment([-0.1, -0.1, 0.0], [0.1, -0.12, 0.0]),
        Circle([0.05, 0.05, 0.0], [0.0, 0.0, 1.0], 0.05),
        Cylinder([0.0, 0.0, 0.3], [0.0, 1.0, 0.0], 0.04),
    ]
    fs = FeatureSet(targets)
    path = tmp_path / "targets.rrd"
    with Recorder(path, scenario_name="t", features=fs, targets=targets, intrinsics=K, wMo=wMo):
        pass
    entities = summarize(path).entities
    for k, t in enumerate(targets):
        e = entities[f"/world/targets/{k}_{t.kind}/lines"]
        assert e.static and "LineStrips3D:strips" in e.components


# --- bad input and the replay command -------------------------------------------------------------------


@pytest.mark.parametrize(
    "name, wrong, expected",
    [("s", np.zeros(6), 8), ("s_d", np.zeros(9), 8), ("error", [0.0] * 7, 8), ("T_S", np.zeros(5), 6),
     ("s_true", np.zeros(4), 8)],
)  # fmt: skip
def test_vectors_of_the_wrong_size_are_rejected_by_name(tmp_path, name, wrong, expected):
    """log_step with a vector of the wrong length raises RecordingError naming it and both sizes; a pose that
    is not 4x4 is rejected too; nothing is logged."""
    fs = FeatureSet(SQUARE, s_d=np.zeros(8))
    with Recorder(tmp_path / "x.rrd", scenario_name="x", features=fs, targets=[], intrinsics=K, wMo=wMo) as rec:
        step = quiet_step(0) | {"s_true": np.zeros(8)}
        with pytest.raises(RecordingError, match=f"^{name}: expected {expected} values, got {np.size(wrong)}"):
            rec.log_step(**step | {name: wrong})
        with pytest.raises(ValueError, match="4x4"):
            rec.log_step(**step | {"wMc": np.eye(3)})
        assert rec.steps == 0


def test_an_image_of_another_size_than_the_intrinsics_is_rejected(tmp_path):
    """An image whose size differs from the intrinsics' raises RecordingError naming both sizes."""
    fs = FeatureSet(SQUARE, s_d=np.zeros(8))
    with Recorder(tmp_path / "x.rrd", scenario_name="x", features=fs, targets=[], intrinsics=K, wMo=wMo) as rec:
        with pytest.raises(RecordingError, match="expected 480x640"):
            rec.log_step(
                iteration=0,
                t=0.0,
                s=np.zeros(8),
                s_d=np.zeros(8),
                error=np.zeros(8),
                error_norm=0.0,
                T_S=np.zeros(6),
                wMc=np.eye(4),
                image=np.zeros((240, 320, 3), np.uint8),
            )


def test_logging_after_close_is_an_error(tmp_path):
    """log_step on a closed Recorder raises RecordingError."""
    fs = FeatureSet(SQUARE, s_d=np.zeros(8))
    rec = Recorder(tmp_path / "x.rrd", scenario_name="x", features=fs, targets=[], intrinsics=K, wMo=wMo)
    rec.close()
    with pytest.raises(RecordingError, match="closed"):
        rec.log_step(
            iteration=0,
            t=0.0,
            s=np.zeros(8),
            s_d=np.zeros(8),
            error=np.zeros(8),
            error_norm=0.0,
            T_S=np.zeros(6),
            wMc=np.eye(4),
        )


def test_replay_prints_iterations_final_error_and_entities(square_run, capsys):
    """`vservo-sim replay FILE` prints the number of iterations, the final error norm and the entity paths."""
    path, _, logged = square_run
    assert cmd_replay(argparse.Namespace(rrd=str(path), viewer=False)) == 0
    out = capsys.readouterr().out
    assert f"iterations: {STEPS}" in out
    assert f"final error norm: {logged[-1]['error_norm']:.6g}" in out
    assert "/world/camera/image/rgb" in out and "/plots/error_norm" in out


def test_replay_of_a_missing_file_is_a_user_error(tmp_path):
    """A path that does not exist raises InputError naming it."""
    missing = tmp_path / "nope.rrd"
    with pytest.raises(InputError, match="nope.rrd"):
        cmd_replay(argparse.Namespace(rrd=str(missing), viewer=False))


def test_replay_of_a_file_that_is_not_a_recording_is_a_user_error(tmp_path):
    """A file that is not an .rrd raises InputError naming it."""
    bad = tmp_path / "bad.rrd"
    bad.write_text("not a recording\n")
    with pytest.raises(InputError, match="bad.rrd"):
        cmd_replay(argparse.Namespace(rrd=str(bad), viewer=False))


def test_viewer_without_a_display_is_a_user_error_that_says_so(square_run, monkeypatch):
    """--viewer with neither DISPLAY nor WAYLAND_DISPLAY raises InputError saying a display is needed."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    path, _, _ = square_run
    with pytest.raises(InputError, match="needs a display"):
        cmd_replay(argparse.Namespace(rrd=str(path), viewer=True))


# --- drawing --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("rho, theta", [(0.1, 0.3), (-0.2, 2.5), (0.0, np.pi), (0.3, -1.2), (0.05, np.pi / 2)])
def test_a_clipped_line_lies_on_the_line_and_ends_on_the_image_border(rho, theta):
    """Both end points satisfy X cos(theta) + Y sin(theta) = rho (Eq. 8) and lie on the image rectangle."""
    ends = clip_line_to_image(rho, theta, K)
    XY = K.to_normalized(ends)
    np.testing.assert_allclose(XY @ [np.cos(theta), np.sin(theta)], rho, atol=1e-9)
    on_x = np.isclose(ends[:, 0], -0.5) | np.isclose(ends[:, 0], K.width - 0.5)
    on_y = np.isclose(ends[:, 1], -0.5) | np.isclose(ends[:, 1], K.height - 0.5)
    assert np.all(on_x | on_y) and np.all(K.in_image(ends, margin=-1e-6))


def test_a_line_outside_the_image_draws_nothing():
    """A line that misses the image rectangle gives None."""
    assert clip_line_to_image(5.0, 0.0, K) is None


def test_ellipse_polyline_satisfies_the_moment_equation():
    """Every vertex satisfies (X - c)^T mu^-1 (X - c) = 1 (the Eq. 14 convention)."""
    c, mu = np.array([0.1, -0.05]), np.array([[0.04, 0.01], [0.01, 0.02]])
    d = ellipse_polyline(c, mu) - c
    np.testing.assert_allclose(np.einsum("ni,ij,nj->n", d, np.linalg.inv(mu), d), 1.0)


def test_drawn_circle_passes_through_the_projected_3d_circle():
    """Projected points of a 3D circle lie on the ellipse drawn from its moments (Eqs. 11-14)."""
    circle = Circle([0.02, -0.03, 0.0], [0.2, 0.1, 1.0], 0.08)
    cMo = pose([0.05, 0.02, 0.8], [0.3, -0.2, 0.1])
    s = circle.project(cMo)
    (strip,) = draw_feature(circle, s, K).strips
    c, mu = s[:2], np.array([[s[2], s[3]], [s[3], s[4]]])
    d = K.to_normalized(strip) - c
    np.testing.assert_allclose(np.einsum("ni,ij,nj->n", d, np.linalg.inv(mu), d), 1.0, rtol=1e-9)
    target = draw_target(circle, cMo)  # the 3D circle, in the camera frame
    P = target.strips[0]
    XY = P[:, :2] / P[:, 2:]
    d = XY - c
    np.testing.assert_allclose(np.einsum("ni,ij,nj->n", d, np.linalg.inv(mu), d), 1.0, rtol=1e-6)


def test_drawn_segment_joins_the_projected_end_points():
    """The segment drawn from (Xc, Yc, l, alpha) ends at the projections of p1 and p2, in that order."""
    seg = Segment([-0.1, 0.02, 0.0], [0.12, -0.03, 0.05])
    cMo = pose([0.0, 0.05, 1.0], [0.1, 0.2, -0.3])
    (strip,) = draw_feature(seg, seg.project(cMo), K).strips
    ends = [Point(p).project(cMo) for p in (seg.p1, seg.p2)]
    np.testing.assert_allclose(K.to_normalized(strip), ends, atol=1e-12)


def test_a_cylinder_draws_its_two_limb_lines():
    """(rho1, theta1, rho2, theta2) draws two clipped lines."""
    cyl = Cylinder([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], 0.05)
    d = draw_feature(cyl, cyl.project(pose([0.0, 0.0, 0.8])), K)
    assert len(d.strips) == 2 and not d.points


def test_a_reduced_sphere_draws_a_circle_of_radius_sqrt_mu():
    """(Xc, Yc, mu) draws a circle of normalized radius sqrt(mu) around (Xc, Yc)."""
    (strip,) = draw_feature(Sphere([0.0, 0.0, 1.0], 0.1, reduced=True), np.array([0.1, 0.05, 0.0225]), K).strips
    np.testing.assert_allclose(np.linalg.norm(K.to_normalized(strip) - [0.1, 0.05], axis=1), 0.15)


def test_components_that_cannot_be_drawn_draw_nothing():
    """A feature reduced to a segment's length alone draws nothing (and does not raise)."""
    d = draw_feature(SelectedFeature(Segment([0.0, 0.0, 1.0], [1.0, 0.0, 1.0]), ["l"]), np.array([0.2]), K)
    assert d.strips == [] and d.points == []


def test_a_target_of_unknown_kind_draws_nothing():
    """An object without a known kind gives an empty 3D drawing, not an exception."""
    d = draw_target(object(), np.eye(4))
    assert d.strips == [] and d.points == []


def test_a_cylinder_target_is_drawn_at_its_radius_around_its_axis():
    """Every drawn vertex of a cylinder except its axis is at the radius from the (world) axis."""
    cyl = Cylinder([0.1, 0.0, 0.2], [0.0, 0.6, 0.8], 0.05)
    d = draw_target(cyl, wMo)
    a = wMo[:3, :3] @ cyl.direction
    p = wMo[:3, :3] @ cyl.point + wMo[:3, 3]
    for strip in d.strips[1:]:
        r = np.linalg.norm(np.cross(strip - p, a), axis=1)
        np.testing.assert_allclose(r, 0.05, atol=1e-12)


def test_a_sphere_target_is_drawn_as_great_circles_on_its_surface():
    """Every drawn vertex of a sphere lies at its radius from its (world) centre."""
    sphere = pytest.importorskip("vservo_sim.features.sphere").Sphere([0.1, 0.2, 0.3], 0.07)
    d = draw_target(sphere, wMo)
    c = wMo[:3, :3] @ sphere.center + wMo[:3, 3]
    assert len(d.strips) == 3
    for strip in d.strips:
        np.testing.assert_allclose(np.linalg.norm(strip - c, axis=1), 0.07, atol=1e-12)


def test_robot_links_are_logged_as_frames_and_a_stick_figure(tmp_path):
    """log_robot gives one Transform3D per link at its pose and a strip through the link origins, in order."""
    fs = FeatureSet(SQUARE, s_d=np.zeros(8))
    links = {"base": np.eye(4), "shoulder": pose([0.0, 0.0, 0.3]), "tool0": pose([0.2, 0.1, 0.5], [0.0, 0.5, 0.0])}
    path = tmp_path / "robot.rrd"
    with Recorder(path, scenario_name="r", features=fs, targets=[], intrinsics=K, wMo=wMo) as rec:
        rec.log_step(
            iteration=0,
            t=0.0,
            s=np.zeros(8),
            s_d=np.zeros(8),
            error=np.zeros(8),
            error_norm=0.0,
            T_S=np.zeros(6),
            wMc=links["tool0"],
        )
        rec.log_robot(links)
    its, t = columns(path, "/world/robot/tool0", "Transform3D:translation")
    assert its == [0]
    np.testing.assert_allclose(t[0][0], [0.2, 0.1, 0.5])
    _, strips = columns(path, "/world/robot/skeleton", "LineStrips3D:strips")
    np.testing.assert_allclose(strips[0][0], [M[:3, 3] for M in links.values()])


def test_the_robot_base_path_follows_its_first_link(tmp_path):
    """A moving base (the cart's chassis) leaves its path in world/robot/base_path: the first link's origins."""
    fs = FeatureSet(SQUARE, s_d=np.zeros(8))
    path = tmp_path / "cart.rrd"
    with Recorder(path, scenario_name="r", features=fs, targets=[], intrinsics=K, wMo=wMo, view_every=1) as rec:
        for i in range(3):
            z = np.zeros(8)
            rec.log_step(iteration=i, t=0.04 * i, s=z, s_d=z, error=z, error_norm=0.0, T_S=np.zeros(6), wMc=np.eye(4))
            rec.log_robot({"chassis": pose([0.1 * i, 0.0, 0.0]), "arm": pose([0.1 * i, 0.0, 0.3])})
    its, strips = columns(path, "/world/robot/base_path", "LineStrips3D:strips")
    assert its == [0, 1, 2]
    np.testing.assert_allclose(strips[-1][0], [[0.0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]])


# --- the worker thread: same content, copies, failures --------------------------------------------------


def content(path) -> dict[tuple[str, str], list]:
    """Every (entity, component) of a recording: its static value, or its sorted (iteration, time ns, value) rows."""
    out: dict[tuple[str, str], list] = {}
    for ch in rr.chunk.RrdReader(path).stream().collect().stream():
        if ch.entity_path.startswith("/__"):
            continue
        b = ch.to_record_batch()
        for name in b.schema.names:
            if ":" not in name:
                continue
            vals = b.column(name).to_pylist()
            if ch.is_static:
                out[(ch.entity_path, name)] = vals
            else:
                keys = zip(b.column("iteration").to_pylist(), b.column("time").cast("int64").to_pylist())
                out.setdefault((ch.entity_path, name), []).extend(zip(keys, vals))
    return {k: sorted(v, key=lambda r: r[0]) if v and isinstance(v[0], tuple) else v for k, v in out.items()}


@pytest.mark.parametrize("worker", ["thread", "process"])
def test_a_worker_records_exactly_the_rows_of_the_inline_writer(tmp_path, monkeypatch, worker):
    """The worker thread (writing in several flushes) and the recording process record the same rows, values
    and times as inline logging, view steps and the last step's view included."""
    monkeypatch.setattr(record_writer, "FLUSH_EVERY", 5)  # in this process: the thread's and the inline writer's
    fs = FeatureSet(SQUARE)
    fs.set_desired_pose(pose([0.0, 0.0, 0.6]))
    paths = {w: tmp_path / f"{w}.rrd" for w in (worker, "inline")}
    for w, path in paths.items():
        record_run(path, fs, SQUARE, images=True, s_true=True, robot=True, worker=w, view_every=5)
    background, inline = content(paths[worker]), content(paths["inline"])
    assert background.keys() == inline.keys()
    for key in inline:
        assert background[key] == inline[key], key


@pytest.mark.parametrize("worker", ["thread", "process"])
def test_steps_logged_deferred_record_exactly_the_rows_of_steps_handed_over_at_once(tmp_path, worker):
    """The runner's way (each step deferred, hand_over() at the next frame) writes the same rows, values and
    times as the batches handed over at each view step."""
    fs = FeatureSet(SQUARE)
    fs.set_desired_pose(pose([0.0, 0.0, 0.6]))
    paths = {d: tmp_path / f"{d}.rrd" for d in (True, False)}
    for d, path in paths.items():
        record_run(path, fs, SQUARE, images=True, s_true=True, robot=True, worker=worker, view_every=3, deferred=d)
    deferred, at_once = content(paths[True]), content(paths[False])
    assert deferred.keys() == at_once.keys()
    for key in at_once:
        assert deferred[key] == at_once[key], key


def test_a_deferred_view_step_waits_for_hand_over_or_the_next_view_step(tmp_path, monkeypatch):
    """A view step logged deferred is handed over by hand_over() (and not before), or with the next view step
    when no hand_over() came; steps that are not view steps never trigger a hand-over; close hands over the
    rest."""
    handed: list[list[int]] = []
    submit = ThreadSink.submit

    def counting_submit(self, batch, **kw):
        if hasattr(batch, "items"):  # not the end-of-stream marker
            handed.append([it.iteration for it in batch.items if hasattr(it, "iteration")])
        return submit(self, batch, **kw)

    monkeypatch.setattr(ThreadSink, "submit", counting_submit)
    fs = FeatureSet(SQUARE, s_d=np.zeros(8))
    rec = Recorder(tmp_path / "d.rrd", scenario_name="d", features=fs, targets=[], intrinsics=K, wMo=wMo,
                   worker="thread", view_every=2)  # fmt: skip
    rec.hand_over()  # nothing waits: nothing is handed over
    rec.log_step(**quiet_step(0), deferred=True)  # a view step: it waits
    rec.log_step(**quiet_step(1), deferred=True)
    assert handed == []
    rec.hand_over()
    assert handed == [[0, 1]]
    rec.hand_over()  # nothing waits any more
    rec.log_step(**quiet_step(2), deferred=True)  # a view step, left waiting
    rec.log_step(**quiet_step(3), deferred=True)
    rec.log_step(**quiet_step(4), deferred=True)  # the next view step takes the waiting one with it
    assert handed == [[0, 1], [2, 3, 4]]
    rec.log_step(**quiet_step(5), deferred=True)
    rec.close()
    assert handed == [[0, 1], [2, 3, 4], [5]]
    assert iterations(tmp_path / "d.rrd") == list(range(6))


def test_times_are_the_logged_seconds_rounded_to_nanoseconds(square_run):
    """Every row's time is round(t * 1e9) ns, as rr.set_time(duration=t) would stamp it."""
    path, _, logged = square_run
    rows = content(path)[("/plots/error_norm", "Scalars:scalars")]
    assert [key for key, _ in rows] == [(st["iteration"], round(st["t"] * 1e9)) for st in logged]


@pytest.mark.parametrize("worker", ["thread", "process"])
def test_the_caller_may_overwrite_its_arrays_once_log_step_returns(tmp_path, monkeypatch, worker):
    """log_step copies s, the error and the image: overwriting them before the worker runs changes nothing."""
    gate, handle = threading.Event(), record_writer._Writer.handle
    if worker == "thread":  # the thread handles the step only once the caller has overwritten its arrays
        monkeypatch.setattr(record_writer._Writer, "handle", lambda self, item: gate.wait(10.0) and handle(self, item))
    fs = FeatureSet(SQUARE)
    fs.set_desired_pose(pose([0.0, 0.0, 0.6]))
    s, img = fs.project(camera_at(0)), frame(0)
    e = fs.error(s)
    kept_s, kept_e, kept_img = s.copy(), e.copy(), img.copy()
    path = tmp_path / "copy.rrd"
    with Recorder(path, scenario_name="c", features=fs, targets=SQUARE, intrinsics=K, wMo=wMo, worker=worker) as rec:
        for i in range(2):  # the first (a view step) is sent, the second is held for the last step's view
            rec.log_step(iteration=i, t=0.1 * i, s=s, s_d=fs.s_d, error=e, error_norm=1.0, T_S=np.zeros(6),
                         wMc=np.eye(4), image=img)  # fmt: skip
            s[:], e[:], img[:] = 9.0, 9.0, 0
            gate.set()
            s[:], e[:], img[:] = kept_s, kept_e, kept_img
        s[:], e[:], img[:] = 9.0, 9.0, 0
    _, vals = columns(path, f"/plots/error/{fs.labels[0]}", "Scalars:scalars")
    assert vals == [[kept_e[0]], [kept_e[0]]]
    _, points = columns(path, "/world/camera/image/features/current/points", "Points2D:positions")
    for p in points:
        np.testing.assert_allclose(p, K.to_pixels(kept_s.reshape(-1, 2)), atol=1e-3)
    _, blobs = columns(path, "/world/camera/image/rgb", "EncodedImage:blob")
    assert len(blobs) == 2
    for blob in blobs:
        assert np.abs(decode(blob).astype(float) - kept_img).mean() < 3.0


@pytest.mark.parametrize("worker", ["thread", "process"])
def test_an_image_handed_over_is_kept_without_a_copy(tmp_path, monkeypatch, worker):
    """With ``copy_image=False`` the recorder keeps the caller's array (what the runner does with a plant's
    frame, new each period): the held last step's view shows the array as it is at close; the series are
    still copies."""
    fs = FeatureSet(SQUARE)
    fs.set_desired_pose(pose([0.0, 0.0, 0.6]))
    s, img = fs.project(camera_at(0)), frame(0)
    e = fs.error(s)
    frames = [img.copy(), img.copy()]
    path = tmp_path / "owned.rrd"
    with Recorder(path, scenario_name="o", features=fs, targets=SQUARE, intrinsics=K, wMo=wMo, worker=worker) as rec:
        for i in range(2):  # the first (a view step) is sent, the second is held for the last step's view
            rec.log_step(iteration=i, t=0.1 * i, s=s, s_d=fs.s_d, error=e, error_norm=1.0, T_S=np.zeros(6),
                         wMc=np.eye(4), image=frames[i], copy_image=False)  # fmt: skip
        frames[1][:] = 0  # the caller breaks its word: the recording shows it, so no copy was made
        e[:] = 9.0
    _, vals = columns(path, f"/plots/error/{fs.labels[0]}", "Scalars:scalars")
    assert vals[1] != [9.0]
    _, blobs = columns(path, "/world/camera/image/rgb", "EncodedImage:blob")
    assert len(blobs) == 2
    assert np.abs(decode(blobs[0]).astype(float) - img).mean() < 3.0  # the view step's, sent before
    assert decode(blobs[1]).max() <= 8  # the held one, blackened after log_step


def _failing_recorder(tmp_path, monkeypatch, **kw) -> Recorder:
    """A recorder whose JPEG encoder raises, after one log_step with an image (iteration 0)."""

    def explode(self, img):
        raise RuntimeError("encoder exploded")

    monkeypatch.setattr(record_writer._Writer, "_jpeg", explode)
    fs = FeatureSet(SQUARE, s_d=np.zeros(8))
    kw.setdefault("worker", "thread")  # the patch applies in this process
    rec = Recorder(tmp_path / "f.rrd", scenario_name="f", features=fs, targets=[], intrinsics=K, wMo=wMo, **kw)
    rec.log_step(**quiet_step(0), image=frame(0))
    return rec


def quiet_step(i: int) -> dict:
    """log_step arguments of a zero step i for the four points."""
    z = np.zeros(8)
    return dict(iteration=i, t=0.0, s=z, s_d=z, error=z, error_norm=0.0, T_S=np.zeros(6), wMc=np.eye(4))


def test_a_worker_failure_is_raised_by_a_later_log_step_naming_the_iteration(tmp_path, monkeypatch):
    """An exception on the worker comes back as RecordingError from a later log_step."""
    rec = _failing_recorder(tmp_path, monkeypatch)
    wait_until(lambda: rec._failure is not None, 30, "failed on its worker")  # at the batch of iteration 0
    with pytest.raises(RecordingError, match="iteration 0: RuntimeError: encoder exploded"):
        rec.log_step(**quiet_step(1))
    rec.close()  # already reported: close finishes the file without raising again


def test_a_worker_failure_not_yet_reported_is_raised_by_close(tmp_path, monkeypatch):
    """close() raises the worker's failure when no log_step has reported it."""
    rec = _failing_recorder(tmp_path, monkeypatch)
    with pytest.raises(RecordingError, match="encoder exploded"):
        rec.close()


def test_an_inline_failure_is_raised_by_the_call_itself(tmp_path, monkeypatch):
    """With worker="inline" the failing log_step itself raises RecordingError."""
    with pytest.raises(RecordingError, match="iteration 0: RuntimeError: encoder exploded"):
        _failing_recorder(tmp_path, monkeypatch, worker="inline")


def test_a_fixed_s_d_is_drawn_once_and_a_changed_one_again(tmp_path):
    """The desired features get a row at the first view step and at each view step where s_d changes, not at
    every one (a view in 4 here)."""
    fs = FeatureSet(SQUARE, s_d=np.zeros(8))
    path = tmp_path / "sd.rrd"
    with Recorder(path, scenario_name="d", features=fs, targets=[], intrinsics=K, wMo=wMo, view_every=4) as rec:
        for i in range(6):
            s_d = fs.project(pose([0.0, 0.0, 0.6 if i < 4 else 0.7]))
            rec.log_step(**(quiet_step(i) | {"s_d": s_d}))
    its, _ = columns(path, "/world/camera/image/features/desired/points", "Points2D:positions")
    assert its == [0, 4]


# --- what the robot runs add ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def robot_run(tmp_path_factory):
    """A recorded run of four points with images, s_true, per-step scalars and the robot's links."""
    fs = FeatureSet(SQUARE)
    fs.set_desired_pose(pose([0.0, 0.0, 0.6]))
    path = tmp_path_factory.mktemp("robot") / "robot.rrd"
    return path, record_run(path, fs, SQUARE, images=True, s_true=True, robot=True)


def test_joint_velocities_and_cond_J_are_series_of_the_logged_values(robot_run):
    """plots/extra/qdot/0..5 and plots/extra/cond_J hold the scalars given to log_step, one row per step."""
    path, logged = robot_run
    for name in [f"qdot/{j}" for j in range(6)] + ["cond_J"]:
        its, vals = columns(path, f"/plots/extra/{name}", "Scalars:scalars")
        assert its == list(range(STEPS))
        np.testing.assert_allclose([v[0] for v in vals], [st["scalars"][name] for st in logged])


def test_log_joint_velocities_logs_at_the_latest_step(tmp_path):
    """log_joint_velocities(qdot) after log_step(i) gives plots/extra/qdot/<j> = qdot[j] at iteration i."""
    fs = FeatureSet(SQUARE, s_d=np.zeros(8))
    path = tmp_path / "qdot.rrd"
    with Recorder(path, scenario_name="q", features=fs, targets=[], intrinsics=K, wMo=wMo) as rec:
        for i in range(3):
            rec.log_step(**quiet_step(i))
            rec.log_joint_velocities(0.1 * i + np.arange(6))
    for j in range(6):
        its, vals = columns(path, f"/plots/extra/qdot/{j}", "Scalars:scalars")
        assert its == [0, 1, 2]
        np.testing.assert_allclose([v[0] for v in vals], [0.1 * i + j for i in range(3)])


def test_each_link_pose_is_logged_at_every_step(robot_run):
    """world/robot/<link> holds the link's world translation and rotation at each step's iteration."""
    path, _ = robot_run
    for name in links_at(0):
        its, t = columns(path, f"/world/robot/{name}", "Transform3D:translation")
        _, R = columns(path, f"/world/robot/{name}", "Transform3D:mat3x3")
        assert its == list(range(STEPS))
        np.testing.assert_allclose([v[0] for v in t], [links_at(i)[name][:3, 3] for i in its], atol=1e-6)
        R_read = np.array(R)[:, 0].reshape(-1, 3, 3).transpose(0, 2, 1)  # column-major
        np.testing.assert_allclose(R_read, [links_at(i)[name][:3, :3] for i in its], atol=1e-6)


def test_link_frames_and_the_camera_are_drawn_with_their_axes(robot_run):
    """Each link and the camera carry a static TransformAxes3D, so their frames show in the 3D view."""
    path, _ = robot_run
    entities = summarize(path).entities
    for ent in [f"/world/robot/{name}" for name in links_at(0)] + ["/world/camera"]:
        assert entities[ent].static and "TransformAxes3D:axis_length" in entities[ent].components


def test_the_stick_figure_and_joint_labels_follow_the_links_in_order(robot_run):
    """world/robot/skeleton joins the link origins in order; world/robot/joints labels them by name."""
    path, _ = robot_run
    its, strips = columns(path, "/world/robot/skeleton", "LineStrips3D:strips")
    assert its == list(range(STEPS))
    for i, strip in zip(its, strips):
        np.testing.assert_allclose(strip[0], [M[:3, 3] for M in links_at(i).values()], atol=1e-6)
    _, labels = columns(path, "/world/robot/joints", "Points3D:labels")
    assert all(lab == list(links_at(0)) for lab in labels)


def test_the_image_holds_the_current_desired_and_true_features_over_the_camera_image(robot_run):
    """world/camera/image holds the JPEG, and drawings of the current, desired and true features."""
    path, _ = robot_run
    entities = summarize(path).entities
    assert entities["/world/camera/image/rgb"].rows == len(range(0, STEPS, 2))
    for name in ("current", "desired", "true"):
        assert entities[f"/world/camera/image/features/{name}/points"].rows >= 1
        assert entities[f"/world/camera/image/features/{name}/lines"].static  # its colour and width


def blueprint_views(path) -> tuple[dict[str, tuple[str, str]], list[tuple[int, list[str]]]]:
    """The blueprint sent with a recording: view name -> (class, origin), and containers as (kind, view names)."""
    reader = rr.chunk.RrdReader(path)
    views, containers, ids = {}, [], {}
    for ch in reader.stream(store=reader.blueprints()[0]).collect().stream():
        b = ch.to_record_batch()
        if "ViewBlueprint:space_origin" in b.schema.names:
            name = b.column("ViewBlueprint:display_name").to_pylist()[0][0]
            views[name] = (b.column("ViewBlueprint:class_identifier").to_pylist()[0][0],
                           b.column("ViewBlueprint:space_origin").to_pylist()[0][0])  # fmt: skip
            ids[ch.entity_path.lstrip("/")] = name
        elif "ContainerBlueprint:contents" in b.schema.names:
            kind = b.column("ContainerBlueprint:container_kind").to_pylist()[0][0]
            containers.append((kind, b.column("ContainerBlueprint:contents").to_pylist()[0]))
    return views, [(kind, [ids.get(c, c) for c in contents]) for kind, contents in containers]


def test_blueprint_shows_the_scene_in_3d_and_the_image_in_2d(robot_run):
    """The blueprint has a 3D view of world (targets, robot, frustum) and a 2D view of the camera image."""
    views, _ = blueprint_views(robot_run[0])
    assert views["scene"] == ("3D", "world")
    assert views["image"] == ("2D", "world/camera/image")


def test_blueprint_plots_qdot_and_cond_J_in_tabs_beside_T_S(robot_run):
    """Time-series views of plots/extra/qdot and plots/extra/cond_J are tabs of the container holding T_S."""
    views, containers = blueprint_views(robot_run[0])
    assert views["qdot"] == ("TimeSeries", "plots/extra/qdot")
    assert views["cond(J)"] == ("TimeSeries", "plots/extra/cond_J")
    (kind,) = [k for k, contents in containers if "T_S" in contents and {"qdot", "cond(J)"} <= set(contents)]
    assert kind == rrb.components.ContainerKind.Tabs.value


def test_what_was_logged_before_a_worker_failure_is_still_in_the_file(tmp_path, monkeypatch):
    """After the worker fails at iteration 3, the series of iterations 0-2 are written at close."""
    jpeg = record_writer._Writer._jpeg

    def explode_at_3(self, img):
        if self._now[0] == 3:
            raise RuntimeError("encoder exploded")
        return jpeg(self, img)

    monkeypatch.setattr(record_writer._Writer, "_jpeg", explode_at_3)
    fs = FeatureSet(SQUARE, s_d=np.zeros(8))
    path = tmp_path / "partial.rrd"
    rec = Recorder(path, scenario_name="p", features=fs, targets=[], intrinsics=K, wMo=wMo, view_every=1,
                   worker="thread")  # fmt: skip
    errors = []
    for i in range(5):  # the failure surfaces at a later log_step or, if the worker is slower, at close
        try:
            rec.log_step(**quiet_step(i), image=frame(i))
        except RecordingError as exc:
            errors.append(exc)
    try:
        rec.close()
    except RecordingError as exc:
        errors.append(exc)
    assert len(errors) == 1 and "iteration 3" in str(errors[0])
    its, _ = columns(path, "/plots/error_norm", "Scalars:scalars")
    assert its[:3] == [0, 1, 2] and 4 not in its


@pytest.mark.parametrize("belief", [(1.0, (20.0, -10.0)), (1.1, (-8.0, 6.0))], ids=["principal-point", "both"])
def test_under_an_intrinsics_error_the_measured_features_are_drawn_where_the_image_shows_them(tmp_path, belief):
    """With a focal-length or principal-point error, s is in the controller's (believed) coordinates: drawn
    through the believed intrinsics it lies on the true projection drawn through the camera's, as the image
    shows it; drawn through the camera's intrinsics it would be off by the error."""
    from vservo_sim.loop.runner import run
    from vservo_sim.scenario.scenario import load_scenario
    from vservo_sim.sim.ideal import IdealPlant

    sc = load_scenario("rigid", {"task.stop.max_iterations": 3})
    Kc = Intrinsics.from_fovy(50.0, 640, 480)
    plant = IdealPlant(sc.features, sc.start_cMo, sc.dt, intrinsics=Kc, focal_scale=belief[0],
                       principal_point_px=belief[1])  # fmt: skip
    drawn = {}
    for name, believed in (("believed", plant.believed_intrinsics), ("camera", None)):
        path = tmp_path / f"{name}.rrd"
        rec = Recorder(path, scenario_name="b", features=sc.features, targets=sc.targets, intrinsics=Kc,
                       believed_intrinsics=believed, wMo=plant.wMo, worker="inline", view_every=1)  # fmt: skip
        run(sc, plant=plant, recorder=rec)
        rec.close()
        drawn[name] = {
            k: np.asarray(columns(path, f"/world/camera/image/features/{k}/points", "Points2D:positions")[1][0])
            for k in ("current", "true")
        }
    np.testing.assert_allclose(drawn["believed"]["current"], drawn["believed"]["true"], atol=1e-6)
    assert np.abs(drawn["camera"]["current"] - drawn["camera"]["true"]).max() > 5.0
