"""Target-motion estimators for the feed-forward of Eq. 47."""

from __future__ import annotations

import numpy as np
import pytest

from vservo_sim.control.filters import AlphaBetaGamma, FilterError, KalmanCV, RawRate, make_filter

DT = 0.04


def feed(f, samples: np.ndarray) -> np.ndarray:
    return np.array([f.update(y).copy() for y in samples])


@pytest.mark.parametrize("make", [lambda: AlphaBetaGamma(2, DT), lambda: KalmanCV(2, DT)])
def test_constant_rate_is_recovered_without_steady_state_error(make):
    """A constant ds/dt is estimated exactly once the filter has settled."""
    v = np.array([0.3, -0.1])
    est = feed(make(), np.tile(v, (300, 1)))
    np.testing.assert_allclose(est[-1], v, atol=1e-9)


def test_alpha_beta_gamma_tracks_a_linearly_growing_rate():
    """The constant-acceleration model of the alpha-beta-gamma filter follows a ramp in ds/dt within one period."""
    t = np.arange(400) * DT
    y = (0.2 * t)[:, None]
    est = feed(AlphaBetaGamma(1, DT), y)
    # the sample y_k is the mean rate over the last period: the estimate is the rate at its midpoint or later
    assert abs(est[-1, 0] - y[-1, 0]) < 0.2 * DT


def test_filters_reduce_measurement_noise():
    """On a noisy constant rate, both filters have a smaller error spread than the raw samples."""
    rng = np.random.default_rng(0)
    v = 0.1
    y = v + 0.05 * rng.standard_normal((2000, 1))
    raw = feed(RawRate(1, DT), y)[500:, 0]
    for f in (AlphaBetaGamma(1, DT, alpha=0.2, beta=0.02, gamma=0.0), KalmanCV(1, DT, 1e-3, 1e-4)):
        est = feed(f, y)[500:, 0]
        assert np.std(est - v) < 0.5 * np.std(raw - v)


def test_reset_forgets_the_past():
    """After reset the estimate starts again from zero."""
    f = KalmanCV(1, DT)
    feed(f, np.ones((50, 1)))
    f.reset()
    assert f.update(np.zeros(1))[0] == 0.0


def test_unstable_alpha_beta_gamma_gains_are_rejected():
    """Gains outside the stability region raise FilterError."""
    with pytest.raises(FilterError, match="unstable"):
        AlphaBetaGamma(1, DT, alpha=0.5, beta=0.2, gamma=0.5)
    with pytest.raises(FilterError):
        AlphaBetaGamma(1, DT, alpha=1.5)


def test_make_filter_names():
    """'none' gives no filter; unknown names raise FilterError."""
    assert make_filter("none", 2, DT) is None
    assert isinstance(make_filter("kalman", 2, DT, alpha=0.3), KalmanCV)
    with pytest.raises(FilterError, match="unknown"):
        make_filter("median", 2, DT)
