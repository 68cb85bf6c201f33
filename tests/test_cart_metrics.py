"""Specs of the ground-truth metrics of the §5.3 phases (vservo_sim.sim.cart_metrics): pure functions of the
camera's positions."""

from __future__ import annotations

import numpy as np
import pytest

from vservo_sim.sim.cart_metrics import MetricsError, corner_metrics, wall_metrics


def test_a_slide_along_wall_a_keeps_distance_and_height_and_travels_its_length():
    """0.5 m along x at 0.42 m from wall A (y = 0) and 0.45 m high: ranges 0, travel 0.5 m."""
    x = np.linspace(-3.3, -2.8, 26)
    p = np.c_[x, np.full_like(x, -0.42), np.full_like(x, 0.45)]
    m = wall_metrics(p)
    assert m["wall_distance_m"] == pytest.approx([0.42, 0.42])
    assert m["wall_distance_range_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["height_range_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["travel_m"] == pytest.approx(0.5)
    assert m["path_length_m"] == pytest.approx(0.5)


def test_wall_ranges_are_max_minus_min_and_travel_is_signed():
    """A camera drifting 3 mm towards the wall and bobbing 2 mm while going back 0.2 m."""
    p = np.array([[-1.0, -0.420, 0.450], [-1.1, -0.418, 0.452], [-1.2, -0.417, 0.449]])
    m = wall_metrics(p)
    assert m["wall_distance_range_m"] == pytest.approx(0.003)
    assert m["height_range_m"] == pytest.approx(0.003)
    assert m["travel_m"] == pytest.approx(-0.2)


def test_a_quarter_circle_about_the_corner_edge_sweeps_90_degrees_at_a_constant_distance():
    """Positions on a circle of 1.8 m about x = y = 0, from bearing -170 to -80 degrees (counter-clockwise)."""
    a = np.deg2rad(np.linspace(-170.0, -80.0, 91))
    p = np.c_[1.8 * np.cos(a), 1.8 * np.sin(a), np.full_like(a, 0.9)]
    m = corner_metrics(p)
    assert m["corner_distance_range_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["corner_bearing_sweep_deg"] == pytest.approx(90.0)
    assert m["corner_turn_deg"] == pytest.approx(90.0)
    assert m["corner_bearing_deg"] == pytest.approx([-170.0, -80.0])


def test_the_bearing_is_unwrapped_across_180_degrees():
    """From 170 to 190 degrees (through the -x axis, where atan2 jumps) the sweep is 20, not 340 degrees."""
    a = np.deg2rad(np.linspace(170.0, 190.0, 21))
    p = np.c_[2.0 * np.cos(a), 2.0 * np.sin(a), np.zeros_like(a)]
    m = corner_metrics(p)
    assert m["corner_bearing_sweep_deg"] == pytest.approx(20.0)
    assert m["corner_turn_deg"] == pytest.approx(20.0)


def test_the_sweep_counts_a_return_and_the_distance_ignores_height():
    """Out 30 degrees and back 10, rising 1 m: sweep 30, turn 20; the distance to a vertical edge is horizontal."""
    a = np.deg2rad(np.r_[np.linspace(-160.0, -130.0, 31), np.linspace(-131.0, -140.0, 10)])
    p = np.c_[1.5 * np.cos(a), 1.5 * np.sin(a), np.linspace(0.0, 1.0, a.size)]
    m = corner_metrics(p)
    assert m["corner_bearing_sweep_deg"] == pytest.approx(30.0)
    assert m["corner_turn_deg"] == pytest.approx(20.0)
    assert m["corner_distance_range_m"] == pytest.approx(0.0, abs=1e-12)


def test_bad_positions_are_metrics_errors():
    """A wrong shape, a zero normal, a position on the edge: MetricsError saying what is wrong."""
    with pytest.raises(MetricsError, match="positions"):
        wall_metrics(np.zeros((3, 2)))
    with pytest.raises(MetricsError, match="normal"):
        wall_metrics(np.zeros((2, 3)), normal=(0.0, 0.0, 0.0))
    with pytest.raises(MetricsError, match="on the edge"):
        corner_metrics(np.array([[0.0, 0.0, 0.5], [1.0, 0.0, 0.5]]))
