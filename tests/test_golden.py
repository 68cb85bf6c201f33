"""The golden suite: each shipped scenario, ideal and rendered, does what its stored reference says it does.

A change of behaviour that no property pins down (a gain, an estimator's tuning, a biased extractor, shifted
intrinsics) changes the trace or the summary, and this fails. When the change is wanted, `make golden`
prints what changed, scenario by scenario, and rewrites the references (docs/golden.md).
"""

from __future__ import annotations

import pytest
from golden import golden as G

CASES = G.cases()


#: The cases over about 5 s on a quiet 2-core machine (the rendered run of the whole sequence on wheels).
SLOW = {"wall_and_corner-rendered"}


@pytest.mark.parametrize(
    "case", [pytest.param(c, id=c.name, marks=[pytest.mark.slow] if c.name in SLOW else []) for c in CASES]
)
def test_run_matches_its_reference(case):
    """Summary metrics exactly (status, iterations, ...) and the decimated trace within the case's tolerance."""
    ref = G.load(case)
    assert ref is not None, f"no reference for {case.name}: run `make golden`"
    new = G.record(G.run_case(case))
    diffs = G.differences(ref, new, case.tolerance)
    assert not diffs, f"{case.name} changed (run `make golden` if this is intended):\n  " + "\n  ".join(diffs)


def test_every_shipped_scenario_has_its_references():
    """A new scenario needs references, and no reference outlives its scenario."""
    stored = {p.stem for p in G.HERE.glob("*.json")}
    assert stored == {c.name for c in CASES}


def test_the_comparison_catches_a_small_change():
    """differences() reports a change just beyond the tolerance, and none within it."""
    case = G.Case("rigid", "ideal")
    ref = G.load(case)
    import copy

    near, far = copy.deepcopy(ref), copy.deepcopy(ref)
    near["trace"]["T_S"][5][0] += 0.5 * G.IDEAL_TOL.abs
    far["trace"]["T_S"][5][0] += 10 * G.IDEAL_TOL.abs + 1e-6
    assert G.differences(ref, near, G.IDEAL_TOL) == []
    assert [d for d in G.differences(ref, far, G.IDEAL_TOL) if d.startswith("trace.T_S")]


def test_the_comparison_catches_a_changed_pose_verdict():
    """The verdict is compared too: three_points reaching its desired pose, or its distance moved, is a change;
    a reference without a verdict is reported, not skipped."""
    import copy

    ref = G.load(G.Case("three_points", "ideal"))
    assert ref["summary"]["reached_desired_pose"] is False
    flipped, moved, bare = copy.deepcopy(ref), copy.deepcopy(ref), copy.deepcopy(ref)
    flipped["summary"]["reached_desired_pose"] = True
    moved["summary"]["pose_error"]["outside_kernel"][1] += 1e-4  # 16.1 deg: beyond 1e-9 + 1e-7 x 16
    del bare["summary"]["pose_error"]
    assert [d for d in G.differences(ref, flipped, G.IDEAL_TOL) if "reached_desired_pose" in d]
    assert [d for d in G.differences(ref, moved, G.IDEAL_TOL) if "pose_error.outside_kernel" in d]
    assert [d for d in G.differences(bare, ref, G.IDEAL_TOL) if "no pose verdict" in d]
