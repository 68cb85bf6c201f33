"""The ranges of the scenario keys a user sets most (lambda, dt, the image noise): each bound is where the schema
says it is, included or excluded as documented, and a value past it is refused naming the key and the range."""

from __future__ import annotations

import math
import re

import pytest

from vservo_sim.scenario.scenario import ScenarioError, load_scenario

#: How the scenario holds each key's value, and a shipped scenario the key applies to.
READ = {
    "task.lambda": ("rigid", lambda sc: sc.lam),
    "task.dt": ("rigid", lambda sc: sc.dt),
    "perturbations.noise_px": ("cylinder", lambda sc: sc.perturbations.noise_px),  # noise needs a [camera]
    "arm.cond_stop": ("cylinder", lambda sc: sc.section("arm").cond_stop),
    "arm.joint_limit_gain": ("cylinder", lambda sc: sc.section("arm").joint_limit_gain),
    "arm.manipulability_gain": ("cylinder", lambda sc: sc.section("arm").manipulability_gain),
}
#: key, bound, whether it is the upper one, whether it is accepted, the range as the error says it
BOUNDS = [
    ("task.lambda", 0.0, False, False, "a positive number (at most 1000)"),
    ("task.lambda", 1000.0, True, True, "a positive number (at most 1000)"),
    ("task.dt", 0.0, False, False, "a period in (0, 10] s"),
    ("task.dt", 10.0, True, True, "a period in (0, 10] s"),
    ("perturbations.noise_px", 0.0, False, True, "a noise in [0, 100] pixels"),
    ("perturbations.noise_px", 100.0, True, True, "a noise in [0, 100] pixels"),
    ("arm.cond_stop", 10.0, False, True, "a condition number in [10, 1e12]"),
    ("arm.cond_stop", 1e12, True, True, "a condition number in [10, 1e12]"),
    ("arm.joint_limit_gain", 0.0, False, True, "a gain in [0, 10] 1/s"),
    ("arm.joint_limit_gain", 10.0, True, True, "a gain in [0, 10] 1/s"),
    ("arm.manipulability_gain", 0.0, False, True, "a gain in [0, 10] rad/s"),
    ("arm.manipulability_gain", 10.0, True, True, "a gain in [0, 10] rad/s"),
]


def _id(case) -> str:
    key, bound, upper, included, _ = case
    return f"{key} {'<' if upper else '>'}{'=' if included else ''} {bound:g}"


@pytest.mark.parametrize("key, bound, upper, included, kind", BOUNDS, ids=[_id(c) for c in BOUNDS])
def test_each_bound_is_where_the_schema_says_and_a_value_past_it_names_the_key(key, bound, upper, included, kind):
    """Just inside the bound: accepted; at it: accepted when included; just past it (and at it when excluded):
    a ScenarioError naming the key, the expected range and the value."""
    name, read = READ[key]
    past = math.inf if upper else -math.inf
    inside = math.nextafter(bound, -past)
    assert read(load_scenario(name, {key: inside})) == inside
    if included:
        assert read(load_scenario(name, {key: bound})) == bound
    for value in [math.nextafter(bound, past)] + ([] if included else [bound]):
        said = f"{key}: expected {kind}, got {value!r}"
        with pytest.raises(ScenarioError, match=re.escape(said)):
            load_scenario(name, {key: value})
