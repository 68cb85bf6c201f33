"""The rules input is checked against, each with one home: what the schema accepts is what the code that uses
the value accepts (filter gains), and sizes are refused before anything is allocated (the camera's memory)."""

from __future__ import annotations

import itertools

import mujoco
import pytest
from pydantic import ValidationError

from vservo_sim.control.filters import AlphaBetaGamma, FilterError
from vservo_sim.scenario.schema.models import Feedforward
from vservo_sim.sim import camera
from vservo_sim.sim.camera import CameraSizeError, check_size, render_bytes
from vservo_sim.values import MAX_SHOWN, _show

GAINS = [0.0, 0.01, 0.1, 0.3, 0.5, 0.9, 0.99, 1.0, 1.5, 1.99, 2.0]


@pytest.mark.parametrize(("alpha", "beta"), list(itertools.product(GAINS[:8], GAINS)))
def test_the_schema_accepts_exactly_the_alpha_beta_gamma_gains_the_filter_accepts(alpha, beta):
    """For every alpha in [0, 1], beta and gamma in [0, 2] (the schema's ranges): valid in the schema iff the
    filter builds."""
    for gamma in GAINS:
        try:
            AlphaBetaGamma(1, 0.04, alpha=alpha, beta=beta, gamma=gamma)
            filter_ok = True
        except FilterError:
            filter_ok = False
        try:
            Feedforward.model_validate({"filter": "abg", "alpha": alpha, "beta": beta, "gamma": gamma})
            schema_ok = True
        except ValidationError:
            schema_ok = False
        assert schema_ok == filter_ok, (alpha, beta, gamma)


def test_the_gains_rule_binds_only_the_abg_filter():
    """kalman and raw ignore alpha, beta, gamma: their defaults or any value in range are accepted."""
    Feedforward.model_validate({"filter": "kalman", "alpha": 1.0, "beta": 2.0, "gamma": 2.0})


def test_a_quoted_value_is_cut_and_its_size_said():
    """_show keeps a short value whole and cuts a long one to MAX_SHOWN characters, saying how many items."""
    assert _show([1.0, 2.0]) == "[1.0, 2.0]"
    long = _show(list(range(1001)))
    assert len(long) <= MAX_SHOWN + 20 and long.endswith("(1001 items)")


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(
        '<mujoco><visual><global offwidth="8192" offheight="8192"/></visual>'
        '<worldbody><camera name="c" pos="0 0 1"/></worldbody></mujoco>'
    )


def test_an_image_beyond_the_free_memory_is_refused_with_the_estimate(model, monkeypatch):
    """8192x8192 from an 8192x8192 buffer needs a few GiB: refused, with the figure, when 2 GiB are free."""
    need = render_bytes(model, 8192, 8192)
    assert 2 * 2**30 < need < 8 * 2**30
    monkeypatch.setattr(camera, "_free_bytes", lambda: 2 * 2**30)
    with pytest.raises(CameraSizeError, match=rf"needs about {need / 2**30:.2f} GiB.*2.00 GiB free"):
        check_size(model, 8192, 8192)


def test_an_image_that_fits_the_buffer_and_the_memory_is_accepted(model, monkeypatch):
    """The same size with 64 GiB free passes; one pixel beyond the buffer does not."""
    monkeypatch.setattr(camera, "_free_bytes", lambda: 64 * 2**30)
    check_size(model, 8192, 8192)
    with pytest.raises(CameraSizeError, match="exceeds the model's offscreen buffer 8192x8192"):
        check_size(model, 8193, 8192)
