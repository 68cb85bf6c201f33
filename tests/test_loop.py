"""One control loop for every scenario: a scenario without phases is one visual phase, with one trace, one
summary, one set of stop rules and one place where a run ends and says why."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from vservo_sim.app import cli
from vservo_sim.app.commands.run import EXIT_CODES
from vservo_sim.app.outputs import write_trace
from vservo_sim.loop.run_result import STATUSES
from vservo_sim.loop.runner import run
from vservo_sim.loop.stop import arrived, diverged_message, error_stop
from vservo_sim.record.reader import summarize
from vservo_sim.scenario.plants import make_plant
from vservo_sim.scenario.scenario import SCENARIO_DIR, build_scenario, load_scenario
from vservo_sim.sim.ideal import IdealPlant

#: Twists of each run compared (short: the property holds period by period).
N = 40
PLAIN = [p.stem for p in sorted(SCENARIO_DIR.glob("*.toml")) if "[[phases]]" not in p.read_text()]
#: Summary keys that differ between two runs of the same thing: where the file is, how long it took.
UNSTABLE = ("path", "wall_time", "seconds_per_iteration")


def as_one_phase(name: str, tmp_path: Path, max_iterations: int = N, edits: dict | None = None):
    """The shipped scenario ``name`` rewritten with a single ``[[phases]]`` entry that does the same task."""
    raw = tomllib.loads((SCENARIO_DIR / f"{name}.toml").read_text())
    for k, v in (edits or {}).items():
        raw["task"][k] = v
    sc = build_scenario(copy.deepcopy(raw), SCENARIO_DIR / f"{name}.toml")
    task = raw["task"]
    phase = {
        "name": "main", "type": "visual", "targets": raw.pop("targets"), "desired": task.pop("desired"),
        "stop": {"max_iterations": max_iterations, "error_sq_below": sc.stop.error_sq_below,
                 "diverge_above": sc.stop.diverge_above},
    }  # fmt: skip
    for key in ("secondary", "limits"):
        if key in task:
            phase[key] = task.pop(key)
    task["stop"] = {"at_convergence": sc.stop.at_convergence}
    raw["phases"] = [phase]
    return sc, build_scenario(raw, tmp_path / f"{name}.toml")


def ideal_run(sc, **kw):
    plant = make_plant(sc, ideal=True)
    try:
        return run(sc, plant=plant, **kw)
    finally:
        plant.close()


def trace_text(result, tmp_path: Path, name: str, drop_phase: bool) -> str:
    """The trace's CSV text; ``drop_phase``: less the phase column, and the columns' phase prefix (``main.``)."""
    lines = write_trace(result, tmp_path / name).read_text().splitlines()
    if not drop_phase:
        return "\n".join(lines)
    j = lines[0].split(",").index("phase")
    rows = [line.split(",") for line in [lines[0].replace("main.", "")] + lines[1:]]
    return "\n".join(",".join(r[:j] + r[j + 1 :]) for r in rows)


def stable(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in (*UNSTABLE, "phases")}


@pytest.mark.parametrize("name", PLAIN)
def test_a_plain_scenario_and_the_same_task_as_one_phase_give_the_same_trace_and_summary(name, tmp_path):
    """Ideal camera: trace.csv (less the phase column and the phase's name before each feature's) and the summary
    (less phases, path, timings and the phase's name in the features') are equal bit for bit."""
    plain, phased = as_one_phase(name, tmp_path)
    a, b = ideal_run(plain, max_iterations=N), ideal_run(phased)
    assert trace_text(a, tmp_path, "a.csv", False) == trace_text(b, tmp_path, "b.csv", True)
    assert b.summary["features"] == [f"main.{lab}" for lab in a.summary["features"]]
    b.summary["features"] = a.summary["features"]
    assert json.dumps(stable(a.summary)) == json.dumps(stable(b.summary))
    assert b.summary["phases"][0]["status"] == a.status or a.status == "converged"


def test_the_trace_has_a_row_per_twist_and_a_final_row_with_the_last_observation():
    """rigid, 7 twists: 8 rows; the last one is the observation after the 7th twist, with no twist sent."""
    r = ideal_run(load_scenario("rigid"), max_iterations=7)
    assert r.summary["iterations"] == 7 and len(r.iters) == 8
    assert r.T_S[:7].any(axis=1).all() and not r.T_S[7].any()
    assert r.error_norm[-1] == r.summary["final_error_norm"]


def test_a_phased_trace_ends_with_the_last_observation_too(tmp_path):
    """Two visual phases, the last stopping on max_iterations = 2: a row per twist plus one."""
    sc, one = as_one_phase("rigid", tmp_path, max_iterations=5)
    raw = one.spec.model_dump(by_alias=True, exclude_none=True)
    second = copy.deepcopy(raw["phases"][0]) | {"name": "again"}
    second["stop"]["max_iterations"] = 2
    raw["phases"].append(second)
    r = ideal_run(build_scenario(raw, tmp_path / "two.toml"))
    assert r.summary["iterations"] == 7 and len(r.iters) == 8 and list(r.phase) == [0] * 5 + [1] * 3
    assert not r.T_S[-1].any() and np.isfinite(r.error_norm[-1])


def test_a_phase_honours_at_convergence(tmp_path):
    """A phase whose error falls below error_sq_below stops there, unless task.stop.at_convergence is false."""
    _, stops = as_one_phase("rigid", tmp_path, max_iterations=400, edits={"stop": {"error_sq_below": 1e-4}})
    _, runs_on = as_one_phase("rigid", tmp_path, max_iterations=400,
                              edits={"stop": {"error_sq_below": 1e-4, "at_convergence": False}})
    a, b = ideal_run(stops), ideal_run(runs_on)
    assert a.status == "converged" and a.summary["iterations"] == a.summary["converged_at"] < 400
    assert b.status == "converged" and b.summary["iterations"] == 400
    assert b.summary["converged_at"] == a.summary["converged_at"]


def test_a_phase_needs_the_3d_terms_that_current_needs(tmp_path, monkeypatch):
    """A 'current' phase on a plant that supplies no 3D terms ends with status error, naming them."""
    _, sc = as_one_phase("rigid", tmp_path, edits={"interaction": "current"})
    plant = make_plant(sc, ideal=True)
    bind = IdealPlant.set_features
    monkeypatch.setattr(plant, "set_features", lambda f, supply_terms=None: bind(plant, f, supply_terms=False))
    r = run(sc, plant=plant)
    assert r.status == "error" and "needs 3D terms" in r.summary["message"]


def test_run_refuses_a_task_for_a_phased_scenario(tmp_path):
    """task= cannot be honoured for [[phases]] (each phase builds its own): a clear error, not a silent drop."""
    plain, phased = as_one_phase("rigid", tmp_path)
    from vservo_sim.scenario.task import make_task

    with pytest.raises(ValueError, match=r"\[\[phases\]\].*task="):
        run(phased, plant=make_plant(phased, ideal=True), task=make_task(plain))


def test_a_run_does_not_write_to_its_scenario(tmp_path):
    """The scenario is frozen, and a run leaves its features' s_d (plain, and a phase from its start) as built."""
    sc = load_scenario("rigid")
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.start_cMo = np.eye(4)  # type: ignore[misc]
    s_d = sc.s_d.copy()
    ideal_run(sc, max_iterations=5)
    np.testing.assert_array_equal(sc.s_d, s_d)
    wc = load_scenario("wall_and_corner")
    assert all(ph.features.s_d is None for ph in wc.phases if ph.kind == "visual" and ph.from_start)
    with pytest.raises(dataclasses.FrozenInstanceError):
        wc.phases[0].lam = 2.0  # type: ignore[misc]


def test_every_status_has_an_exit_code():
    """EXIT_CODES covers every status a run can end with (interrupted exits 128 + the signal's number)."""
    assert set(EXIT_CODES) == set(STATUSES) - {"interrupted"}
    assert {s for s, c in EXIT_CODES.items() if c == 0} == {"converged", "max_iterations", "completed"}


def test_replay_gives_the_summarys_final_error_norm(tmp_path):
    """The recording's last step is the run's last observation: replay's final error norm is the summary's."""
    f, out = tmp_path / "r.rrd", tmp_path / "o"
    assert cli.main(["run", "rigid", "--quiet", "--max-iter", "20", "--rrd", str(f), "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert summarize(f).final_error_norm == s["final_error_norm"]


# -- the stop rules, at their thresholds ---------------------------------------------------------------------


@pytest.mark.parametrize(("en", "rule"), [(0.5, None), (math.nextafter(0.5, 0.0), "converged"), (0.5001, None),
                                          (0.4, "converged")])
def test_convergence_compares_the_squared_norm_strictly(en, rule):
    """||e||^2 < error_sq_below (0.25): not at ||e|| = 0.5, just below it yes, just above no; ||e|| = 0.4 (which
    a rule on ||e|| would not accept) converges."""
    assert error_stop(en, 0.25, 1e3) == rule


@pytest.mark.parametrize(("en", "rule"), [(1e3, "diverged"), (math.nextafter(1e3, 0.0), None), (1e3 + 1e-9, "diverged"),
                                          (math.nan, "diverged"), (math.inf, "diverged")])
def test_divergence_is_at_or_above_the_bound_or_not_finite(en, rule):
    """||e|| >= diverge_above diverges (at the bound too); NaN and inf are divergences, not convergence."""
    assert error_stop(en, None, 1e3) == rule


def test_a_non_finite_error_is_reported_as_a_divergence():
    """The message of a NaN error says the run diverged (an overflow), not that a feature was lost."""
    text = diverged_message(math.nan, 1e3, 12)
    assert "diverged" in text and "overflow" in text and "iteration 12" in text


@pytest.mark.parametrize(("off", "done"), [(2e-3, False), (math.nextafter(2e-3, 0.0), True), (2.0001e-3, False)])
def test_a_joint_move_arrives_strictly_within_its_tolerance(off, done):
    """tolerance 2e-3 rad: not arrived at 2e-3 off, arrived just below, not just above (the largest joint)."""
    q = np.array([0.0, 0.0, 0.0])  # exact differences
    target = q + np.array([0.0, off, -1e-4])
    assert arrived(q, target, 2e-3) is done


def test_an_overflow_ends_the_run_diverged_not_lost(monkeypatch):
    """A pose that overflows to NaN (the camera pose not finite) is a divergence, with a message that says so."""
    sc = load_scenario("rigid")
    plant = make_plant(sc, ideal=True)
    apply = plant.apply

    def overflowing(T):
        info = apply(T)
        if plant.t > 0.2:
            plant._wMc = np.full((4, 4), np.nan)
        return info

    monkeypatch.setattr(plant, "apply", overflowing)
    r = run(sc, plant=plant)
    assert r.status == "diverged" and "not finite" in r.summary["message"] and "behind" not in r.summary["message"]


def test_a_non_finite_twist_ends_the_run_diverged(monkeypatch):
    """A twist that is not finite is never sent: status diverged, naming the twist."""
    sc = load_scenario("rigid")
    from vservo_sim.scenario.task import make_task

    task = make_task(sc)
    step, calls = task.step, []

    def overflowing(e, L=None):
        calls.append(1)
        return step(e, L) * (np.inf if len(calls) > 3 else 1.0)

    monkeypatch.setattr(task, "step", overflowing)
    r = ideal_run(sc, task=task)
    assert r.status == "diverged" and "T_S" in r.summary["message"]
    assert np.isfinite(r.T_S).all()
