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


def test_one_sample_from_rest_corrects_position_velocity_and_acceleration_by_alpha_beta_gamma():
    """From rest, a sample y gives the residual r = y dt, then p = alpha r, v = beta r / dt, a = 2 gamma r / dt^2;
    the default gains are alpha = 0.5, beta = 0.2, gamma = 0.02."""
    y = 0.3
    for f, (alpha, beta, gamma) in (
        (AlphaBetaGamma(1, DT), (0.5, 0.2, 0.02)),
        (AlphaBetaGamma(1, DT, alpha=0.3, beta=0.1, gamma=0.01), (0.3, 0.1, 0.01)),
    ):
        v = f.update(np.array([y]))
        r = y * DT
        np.testing.assert_allclose([f.p[0], v[0], f.a[0]], [alpha * r, beta * r / DT, 2 * gamma * r / DT**2],
                                   rtol=1e-12)  # fmt: skip


def test_a_scenario_without_gains_gets_the_default_alpha_beta_gamma():
    """[task.feedforward] filter = "abg" without alpha, beta, gamma: the estimator has 0.5, 0.2 and 0.02."""
    from vservo_sim.scenario.scenario import load_scenario
    from vservo_sim.scenario.task import make_task

    keys = {"task.feedforward.filter": "abg"} | {f"task.feedforward.{k}": None for k in ("alpha", "beta", "gamma")}
    f = make_task(load_scenario("tracking", keys)).estimator
    assert isinstance(f, AlphaBetaGamma) and (f.alpha, f.beta, f.gamma) == (0.5, 0.2, 0.02)


GAMMA_BOUND = 2 * 0.5 * 0.2 / (2 - 0.5)  #: 2 alpha beta / (2 - alpha) at alpha = 0.5, beta = 0.2


@pytest.mark.parametrize(
    "gains, stable",
    [
        ({"gamma": np.nextafter(GAMMA_BOUND, 0.0)}, True),
        ({"gamma": GAMMA_BOUND}, False),
        ({"gamma": np.nextafter(GAMMA_BOUND, 1.0)}, False),
        ({"alpha": np.nextafter(1.0, 0.0), "gamma": 0.0}, True),
        ({"alpha": 1.0, "gamma": 0.0}, False),
        ({"alpha": np.nextafter(1.0, 2.0), "gamma": 0.0}, False),
        ({"beta": np.nextafter(2.0, 0.0)}, True),
        ({"beta": 2.0}, False),
        ({"beta": np.nextafter(2.0, 3.0)}, False),
    ],
    ids=lambda x: str(x) if isinstance(x, bool) else ",".join(f"{k}={v!r}" for k, v in x.items()),
)
def test_the_gains_are_accepted_strictly_inside_the_stability_region(gains, stable):
    """0 < alpha < 1, 0 < beta < 2 and gamma < 2 alpha beta / (2 - alpha) (alpha = 0.5, beta = 0.2 unless given):
    just inside each bound the filter is made; at it and just past it, FilterError."""
    kw = {"alpha": 0.5, "beta": 0.2} | gains
    if stable:
        AlphaBetaGamma(1, DT, **kw)
    else:
        with pytest.raises(FilterError):
            AlphaBetaGamma(1, DT, **kw)
