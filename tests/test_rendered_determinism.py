"""Determinism of the rendered loop: the same scenario gives the same run, frame for frame."""

import numpy as np

from vservo_sim.loop.runner import run
from vservo_sim.scenario.plants import make_plant
from vservo_sim.scenario.scenario import load_scenario


def _short_rendered_run():
    sc = load_scenario("cylinder", {"camera.width": 320, "camera.height": 240})
    plant = make_plant(sc)
    try:
        return run(sc, plant=plant, max_iterations=20)
    finally:
        plant.close()


def test_two_rendered_runs_of_the_same_scenario_are_identical():
    """Rendering, extraction, control and physics are deterministic: errors, twists and poses repeat exactly."""
    a, b = _short_rendered_run(), _short_rendered_run()
    assert a.status == b.status == "max_iterations"
    np.testing.assert_array_equal(a.error, b.error)
    np.testing.assert_array_equal(a.T_S, b.T_S)
    np.testing.assert_array_equal(a.cMo, b.cMo)
