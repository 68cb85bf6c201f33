"""Moving edges (vservo_sim.vision.moving_edges and the track_* fits) on synthetic anti-aliased images whose
edges are known exactly: sub-pixel accuracy, the contrast and gradient-direction tests, outlier rejection,
the second search after a rotation, the support of a partly hidden line, and the grey-level sampling."""

import numpy as np
import pytest

from vservo_sim.features import Line
from vservo_sim.pinhole.intrinsics import Intrinsics
from vservo_sim.vision import FeatureTracker, GreyImage, search_normals, track_ellipse, track_line
from vservo_sim.vision.ellipses import ellipse_to_normalized
from vservo_sim.vision.lines import line_to_normalized, to_grey

W, H = 320, 240
K = Intrinsics(300.0, 310.0, (W - 1) / 2, (H - 1) / 2, W, H)
DARK, BRIGHT = 40.0, 200.0


def step_image(signed_distance: np.ndarray, dark: float = DARK, bright: float = BRIGHT) -> np.ndarray:
    """A grey image of a step edge, anti-aliased as a one-pixel linear ramp centred on distance 0."""
    return (dark + (bright - dark) * np.clip(0.5 + signed_distance, 0.0, 1.0)).astype(np.float32)


def pixel_grid() -> tuple[np.ndarray, np.ndarray]:
    v, u = np.mgrid[0:H, 0:W].astype(float)
    return u, v


def line_image(n: np.ndarray, r: float) -> np.ndarray:
    u, v = pixel_grid()
    return step_image(n[0] * u + n[1] * v - r)


def unit(angle_deg: float) -> np.ndarray:
    return np.array([np.cos(np.deg2rad(angle_deg)), np.sin(np.deg2rad(angle_deg))])


N_TRUE, R_TRUE = unit(70.0), 150.3  # a line crossing the image, pixel units


def test_search_finds_a_step_edge_within_a_tenth_of_a_pixel():
    """Sites 1.7 px off a sub-pixel step edge find it along their normals within 0.1 px (0.05 median:
    the parabola's pixel-locking on a one-pixel ramp, which averages out along a line)."""
    grey = GreyImage(line_image(N_TRUE, R_TRUE))
    d = np.array([-N_TRUE[1], N_TRUE[0]])
    sites = (R_TRUE + 1.7) * N_TRUE + np.arange(-45.0, 45.0, 3.0)[:, None] * d
    found = search_normals(grey, sites, N_TRUE, 4.0, min_contrast=7.5, max_angle_deg=20.0)
    assert found.sites == len(sites) and len(found.uv) == len(sites)
    err = np.abs(found.uv @ N_TRUE - R_TRUE)
    assert np.median(err) < 0.05 and err.max() < 0.1
    np.testing.assert_allclose(found.offset, -1.7, atol=0.1)


def test_edges_weaker_than_the_contrast_threshold_are_not_found():
    """A step of 5 grey levels (2.5 per px of derivative) is no edge for a 7.5 grey-level/px threshold."""
    u, v = pixel_grid()
    grey = GreyImage(step_image(N_TRUE[0] * u + N_TRUE[1] * v - R_TRUE, 100.0, 105.0))
    d = np.array([-N_TRUE[1], N_TRUE[0]])
    sites = R_TRUE * N_TRUE + np.arange(-30.0, 30.0, 3.0)[:, None] * d
    assert len(search_normals(grey, sites, N_TRUE, 4.0, min_contrast=7.5, max_angle_deg=20.0).uv) == 0


def test_edges_oblique_to_the_normal_are_rejected():
    """An edge at 45 deg to the search direction fails a 20 deg gradient test, passes a 60 deg one."""
    grey = GreyImage(line_image(N_TRUE, R_TRUE))
    n_search = unit(70.0 + 45.0)
    d = np.array([-N_TRUE[1], N_TRUE[0]])
    sites = R_TRUE * N_TRUE + np.arange(-30.0, 30.0, 3.0)[:, None] * d
    assert len(search_normals(grey, sites, n_search, 4.0, min_contrast=7.5, max_angle_deg=20.0).uv) == 0
    assert len(search_normals(grey, sites, n_search, 4.0, min_contrast=7.5, max_angle_deg=60.0).uv) == len(sites)


def test_track_line_measures_a_line_to_a_hundredth_of_a_pixel_with_anisotropic_intrinsics():
    """A predicted line 2 px and 0.3 deg off is measured within 0.02 px and 0.01 deg (fx != fy)."""
    grey = GreyImage(line_image(N_TRUE, R_TRUE))
    rho_t, theta_t = line_to_normalized(N_TRUE, R_TRUE, K)
    rho_p, theta_p = line_to_normalized(unit(70.3), R_TRUE + 2.0, K)
    fit = track_line(grey, rho_p, theta_p, K)
    assert fit is not None and fit.support == fit.expected
    assert abs(np.rad2deg(fit.theta - theta_t)) < 0.01
    c = np.array([K.cx, K.cy])  # rho's error as the normal shift (px) at the image centre
    assert abs((c @ fit.n - fit.r) - (c @ N_TRUE - R_TRUE)) < 0.02
    assert abs(fit.rho - rho_t) * np.hypot(K.fx * np.cos(theta_t), K.fy * np.sin(theta_t)) < 0.02


def test_a_stronger_parallel_edge_on_part_of_the_line_is_rejected():
    """A stronger parallel edge 3 px away over a third of the line (inside the band) leaves the fit within
    0.02 px: the points found on it are outliers of the gated fit, not support."""
    u, v = pixel_grid()
    dist = N_TRUE[0] * u + N_TRUE[1] * v - R_TRUE
    img = step_image(dist)
    along = -N_TRUE[1] * u + N_TRUE[0] * v
    part = along < np.percentile(along[np.abs(dist) < 1], 33)
    img[part & (dist > 3.0)] = 0.0  # a second step, of 200 grey levels against the edge's 160, on that part
    grey = GreyImage(img)
    fit = track_line(grey, *line_to_normalized(N_TRUE, R_TRUE + 1.0, K), K)
    c = np.array([K.cx, K.cy])
    assert abs((c @ fit.n - fit.r) - (c @ N_TRUE - R_TRUE)) < 0.02
    assert 0.55 < fit.support / fit.expected < 0.8


def test_a_line_rotated_beyond_the_band_is_recovered_by_a_second_search():
    """A prediction rotated 5 deg about the image centre (over 4 px off at the image border) is
    corrected: the second search from the first fit supports the whole line."""
    c = np.array([K.cx, K.cy])
    n_true = unit(95.0)
    r_true = float(n_true @ c)
    grey = GreyImage(line_image(n_true, r_true))
    n_pred = unit(100.0)
    fit = track_line(grey, *line_to_normalized(n_pred, float(n_pred @ c), K), K)
    assert fit is not None and fit.support / fit.expected > 0.95
    assert abs(np.rad2deg(np.arccos(abs(fit.n @ n_true)))) < 0.01
    assert track_line(grey, *line_to_normalized(n_pred, float(n_pred @ c), K), K, passes=1).support < 0.6 * fit.expected


def test_support_is_the_visible_fraction_of_a_partly_hidden_line():
    """With the left 40 % of the line painted over, the support is 60 % of the sites (within 3 %)."""
    img = line_image(N_TRUE, R_TRUE)
    u, _ = pixel_grid()
    d = np.array([-N_TRUE[1], N_TRUE[0]])
    fit = track_line(GreyImage(img), *line_to_normalized(N_TRUE, R_TRUE, K), K)
    t = fit.inliers @ d
    cut = t.min() + 0.4 * (t.max() - t.min())
    foot = R_TRUE * N_TRUE
    hide = (((np.stack([u, pixel_grid()[1]], -1) - foot) @ d) < cut) & np.ones_like(u, dtype=bool)
    img[hide] = 120.0
    hidden = track_line(GreyImage(img), *line_to_normalized(N_TRUE, R_TRUE, K), K)
    assert abs(hidden.support / hidden.expected - 0.6) < 0.03


def test_track_ellipse_measures_a_tilted_ellipse_within_a_hundredth_of_a_pixel():
    """A dark tilted ellipse on a bright background, predicted 2 px off and 5 % too large, is measured
    with centre and moments within 0.05 px and 0.5 %."""
    centre = np.array([170.4, 110.7])
    R = np.array([[np.cos(0.5), -np.sin(0.5)], [np.sin(0.5), np.cos(0.5)]])
    mu_px = R @ np.diag([60.0**2, 35.0**2]) @ R.T
    u, v = pixel_grid()
    dd = np.stack([u - centre[0], v - centre[1]], -1)
    q = np.einsum("...i,ij,...j->...", dd, np.linalg.inv(mu_px), dd)
    signed = np.linalg.norm(dd, axis=-1) * (1.0 - 1.0 / np.sqrt(np.maximum(q, 1e-12)))  # radial, + outside
    grey = GreyImage(step_image(signed))
    s_true = ellipse_to_normalized(centre, mu_px, K)
    s_pred = ellipse_to_normalized(centre + [2.0, -1.0], 1.05**2 * mu_px, K)
    fit = track_ellipse(grey, s_pred, K)
    assert fit is not None and fit.support / fit.expected > 0.95
    assert np.linalg.norm(fit.centre_px - centre) < 0.05
    np.testing.assert_allclose(fit.s[2:], s_true[2:], atol=5e-3 * 0.5 * (s_true[2] + s_true[4]))


def _bilinear(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """``img`` (H, W[, C]) at float positions ``uv`` (N, 2), bilinear, in float64."""
    u0, v0 = np.floor(uv).astype(int).T
    fu, fv = (uv - np.floor(uv)).T
    if img.ndim == 3:
        fu, fv = fu[:, None], fv[:, None]
    u1, v1 = np.minimum(u0 + 1, img.shape[1] - 1), np.minimum(v0 + 1, img.shape[0] - 1)
    img = img.astype(float)
    return (
        img[v0, u0] * (1 - fu) * (1 - fv)
        + img[v0, u1] * fu * (1 - fv)
        + img[v1, u0] * (1 - fu) * fv
        + img[v1, u1] * fu * fv
    )


def test_a_grey_frame_is_sampled_bilinearly():
    """A grey frame's samples at random sub-pixel positions are its bilinear interpolation (float32)."""
    rng = np.random.default_rng(0)
    grey = rng.uniform(0, 255, size=(H, W)).astype(np.float32)
    uv = rng.uniform([0, 0], [W - 1, H - 1], size=(500, 2))
    np.testing.assert_allclose(GreyImage(grey).sample(uv), _bilinear(grey, uv), atol=5e-3)


def test_an_rgb_frame_is_sampled_in_colour_then_weighted_to_grey():
    """At pixel centres, an RGB frame's samples are its cv2.COLOR_RGB2GRAY grey levels (within that
    conversion's rounding and fixed-point weights, 0.51); between them, the BT.601 grey of its bilinear
    colours, within half a grey level (the colours' own rounding) and 1/64 px (remap's position grid)."""
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, size=(H, W, 3), dtype=np.uint8)
    v, u = np.mgrid[0:H:7, 0:W:5]
    centres = np.stack([u.ravel(), v.ravel()], axis=1).astype(float)
    np.testing.assert_allclose(GreyImage(rgb).sample(centres), to_grey(rgb)[v.ravel(), u.ravel()], atol=0.51)
    uu, vv = pixel_grid()
    ramp = np.clip(np.stack([2.5 * uu, 2.5 * uu, 2.5 * vv], axis=-1), 0, 255).astype(np.uint8)  # steep: 2.5 levels/px
    uv = rng.uniform(0, 100, size=(500, 2))  # where the ramp is not clipped
    exact = _bilinear(ramp, uv) @ np.array([0.299, 0.587, 0.114])
    np.testing.assert_allclose(GreyImage(ramp).sample(uv), exact, atol=0.5 + 2.5 * np.sqrt(2) / 64)


def test_an_edge_in_an_rgb_frame_is_found_within_a_tenth_of_a_pixel():
    """The step edge of the first test, as a uint8 RGB frame (its colours rounded, as a render's are): the
    same accuracy as from the float grey frame."""
    rgb = np.repeat(np.round(line_image(N_TRUE, R_TRUE))[..., None], 3, axis=2).astype(np.uint8)
    d = np.array([-N_TRUE[1], N_TRUE[0]])
    sites = (R_TRUE + 1.7) * N_TRUE + np.arange(-45.0, 45.0, 3.0)[:, None] * d
    found = search_normals(GreyImage(rgb), sites, N_TRUE, 4.0, min_contrast=7.5, max_angle_deg=20.0)
    assert len(found.uv) == len(sites)
    err = np.abs(found.uv @ N_TRUE - R_TRUE)
    assert np.median(err) < 0.05 and err.max() < 0.1


LINE = Line([0, 0, 1], [0, 1, 0])


def test_tracker_rejects_non_positive_steps():
    """FeatureTracker refuses a zero step or band."""
    with pytest.raises(ValueError, match="positive"):
        FeatureTracker([LINE], K, step_px=0.0)
    with pytest.raises(ValueError, match="positive"):
        FeatureTracker([LINE], K, band_px=-1.0)
