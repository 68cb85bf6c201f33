"""SelectedFeature: some components of another feature, with that feature's interaction rows."""

import numpy as np
import pytest

from helpers import assert_interaction_matches_fd, random_pose
from vservo_sim.features import Circle, Segment, SelectedFeature


@pytest.mark.parametrize(
    "base, labels",
    [
        (Segment([-0.1, 0.0, 0.0], [0.1, 0.05, 0.1]), ["l"]),
        (Segment([-0.1, 0.0, 0.0], [0.1, 0.05, 0.1]), ["Xc", "alpha"]),
        (Circle([0.0, 0.0, 0.0], [0.1, 0.0, 1.0], 0.1), ["Xc", "Yc"]),
    ],
)
def test_selected_rows_match_finite_differences_at_50_random_poses(base, labels):
    """L of the selection equals the finite difference of its own projection."""
    rng = np.random.default_rng(3)
    f = SelectedFeature(base, labels)
    for _ in range(50):
        assert_interaction_matches_fd(f, random_pose(rng))


def test_selection_keeps_the_base_components_and_rows():
    """s and L are the base feature's, restricted to the chosen components in the chosen order."""
    base = Segment([-0.1, 0.0, 0.0], [0.1, 0.05, 0.1])
    f = SelectedFeature(base, ["alpha", "l"])
    cMo = random_pose(np.random.default_rng(0))
    np.testing.assert_allclose(f.project(cMo), base.project(cMo)[[3, 2]])
    np.testing.assert_allclose(f.interaction(cMo), base.interaction(cMo)[[3, 2]])
    assert f.labels == ("alpha", "l") and f.angles == (True, False)


def test_an_unknown_component_is_rejected_naming_what_the_feature_has():
    """Selecting a component the base does not have raises ValueError listing its components."""
    with pytest.raises(ValueError, match="Xc"):
        SelectedFeature(Segment([0, 0, 0], [1, 0, 0]), ["radius"])
