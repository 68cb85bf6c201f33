"""The golden regression suite: what each shipped scenario does, stored, and compared on every test run.

Each case is a shipped scenario run in one mode: ``ideal`` (the free-flying camera, exact features; the whole
run up to ``IDEAL_MAX`` periods) or ``rendered`` (its robot on rendered images; a short run of
``RENDERED_PERIODS`` periods, at the scenario's own image size). A reference (``tests/golden/<case>.json``)
holds the summary's metrics and a decimated trace: ``s - s_d``, ``||s - s_d||``, ``T_S`` and the true pose
(translation and rotation matrix).

``python tests/golden/golden.py`` (``make golden``) re-runs every case, prints what changed against the stored
reference, scenario by scenario (the largest difference of each quantity, and where), and rewrites the
references. The test (``tests/test_golden.py``) re-runs each case and fails on any difference beyond the
tolerances below, which docs/golden.md justifies from measured run-to-run and machine-to-machine variation.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from vservo_sim.app.process import configure  # noqa: E402 - after sys.path names the repository

configure()  # an entry point (make golden): MUJOCO_GL=egl before MuJoCo is imported

from vservo_sim.loop.runner import RunResult, run  # noqa: E402 - after configure(): MUJOCO_GL first
from vservo_sim.scenario.plants import make_plant  # noqa: E402 - after configure(): MUJOCO_GL first
from vservo_sim.scenario.scenario import SCENARIO_DIR, load_scenario  # noqa: E402 - after configure(): MUJOCO_GL first

#: The most periods of an ideal case (the shipped runs are all shorter but the cylinder's 5,000).
IDEAL_MAX = 5000
#: Periods of a rendered case.
RENDERED_PERIODS = 60
#: Rows kept of a trace (evenly spaced, the first and the last always).
ROWS = 60
#: Summary keys compared exactly (strings, counts) and as numbers.
EXACT_KEYS = ("status", "iterations", "converged_at", "features", "interaction", "robot", "reached_desired_pose")
NUMBER_KEYS = ("final_error_norm", "sim_time", "lambda", "dt")
#: The pose verdict's numbers kept (vservo_sim/linkage/pose_error.py): the total error, along and outside ker L.
VERDICT_PARTS = ("total", "along_kernel", "outside_kernel")


@dataclass(frozen=True)
class Tolerance:
    """``|new - ref| <= abs + rel * |ref|``, elementwise."""

    abs: float
    rel: float


#: Ideal runs are deterministic arithmetic: the same machine repeats them bit for bit; another CPU (another
#: BLAS kernel, FMA or not) moves the last bits, which the contracting loop keeps near 1e-12.
IDEAL_TOL = Tolerance(abs=1e-9, rel=1e-7)
#: Exact features on the simulated cart: MuJoCo's physics is deterministic arithmetic too, but a contact solver
#: amplifies last-bit differences more than the free camera does.
EXACT_TOL = Tolerance(abs=1e-7, rel=1e-6)
#: Rendered runs: llvmpipe's rasterisation repeats exactly on one machine; across machines the extraction may
#: move by a fraction of its noise floor (0.02-0.08 px median, about 1e-4 in normalised units); a biased edge
#: of 0.5 px is about 1e-3. The bound sits between the two.
RENDERED_TOL = Tolerance(abs=3e-4, rel=1e-3)


@dataclass(frozen=True)
class Case:
    scenario: str
    mode: str  # "ideal" | "exact" (a phased cart scenario, exact features) | "rendered"

    @property
    def name(self) -> str:
        return f"{self.scenario}-{self.mode}"

    @property
    def path(self) -> Path:
        return HERE / f"{self.name}.json"

    @property
    def tolerance(self) -> Tolerance:
        return {"ideal": IDEAL_TOL, "exact": EXACT_TOL}.get(self.mode, RENDERED_TOL)


def cases() -> list[Case]:
    """Every shipped scenario in ideal mode, and on its robot where it has one."""
    out = []
    for p in sorted(SCENARIO_DIR.glob("*.toml")):
        sc = load_scenario(p.stem)
        # a phased scenario has joint moves the free camera cannot make: its "ideal" run is the robot's, with
        # exact features (ground truth) instead of rendered ones
        out.append(Case(p.stem, "ideal" if sc.phases is None else "exact"))
        if sc.robot != "ideal":
            out.append(Case(p.stem, "rendered"))
    return out


#: Scenario edits per mode: a phased rendered case runs whole, at a quarter of the pixels.
OVERRIDES = {"exact": {"cart.features": "exact"}}
PHASED_RENDERED = {"camera.width": 320, "camera.height": 240}


def run_case(case: Case) -> RunResult:
    sc = load_scenario(case.scenario, OVERRIDES.get(case.mode))
    if sc.phases is not None and case.mode == "rendered":
        sc = load_scenario(case.scenario, PHASED_RENDERED)
    ideal = case.mode == "ideal"
    plant = make_plant(sc, ideal=ideal)
    try:
        if sc.phases is not None:
            return run(sc, plant=plant)
        n = min(sc.stop.max_iterations, IDEAL_MAX) if ideal else RENDERED_PERIODS
        return run(sc, plant=plant, max_iterations=n)
    finally:
        plant.close()


def record(result: RunResult) -> dict[str, Any]:
    """What a reference keeps of a run: summary metrics and a decimated trace."""
    n = len(result.iters)
    nan_free = lambda a: [None if not math.isfinite(x) else x for x in np.asarray(a, dtype=float).ravel()]  # noqa: E731
    rows = sorted({0, n - 1, *np.linspace(0, n - 1, ROWS).round().astype(int).tolist()}) if n else []
    # the pose as t and the rotation matrix: theta-u is ambiguous at pi (camera_retreat starts there, and the
    # last bit decides between +pi and -pi about the axis), a matrix is not
    pose = np.concatenate([result.cMo[:, :3, 3], result.cMo[:, :3, :3].reshape(-1, 9)], axis=1) if n else []
    s = result.summary
    return {
        "summary": {k: s.get(k) for k in (*EXACT_KEYS, *NUMBER_KEYS)}
        | {"final_cMo": s["final_cMo"], "limit_hits": (s["limits"] or {}).get("hits"),
           "pose_error": pose_error(s["pose_error"])},
        "trace": {
            "iter": [int(result.iters[i]) for i in rows],
            "error": [nan_free(result.error[i]) for i in rows],
            "error_norm": nan_free([result.error_norm[i] for i in rows]),
            "phase": None if result.phase is None else [int(result.phase[i]) for i in rows],
            "T_S": [result.T_S[i].tolist() for i in rows],
            "pose": [pose[i].tolist() for i in rows],
        },
    }


def pose_error(err: dict[str, Any] | None) -> dict[str, list[float]] | None:
    """The verdict's pose error as ``{part: [m, deg]}`` for each of :data:`VERDICT_PARTS` (None: no desired
    pose)."""
    if err is None:
        return None
    parts = {"total": err, "along_kernel": err["along_kernel"], "outside_kernel": err["outside_kernel"]}
    return {k: [parts[k]["translation_m"], parts[k]["rotation_deg"]] for k in VERDICT_PARTS}


def _rotation(thetau_deg) -> list[float]:
    """The rotation matrix of a theta-u vector (degrees): unambiguous where theta-u flips sign at pi."""
    import pinocchio as pin

    return pin.exp3(np.deg2rad(np.asarray(thetau_deg, dtype=float))).reshape(-1).tolist()


def _flat(x: Any) -> np.ndarray:
    """Numbers as a flat float array; None (a value a phase does not have) is NaN, compared as equal to NaN."""
    if x is None:
        return np.array([])
    return np.array([np.nan if v is None else v for v in np.ravel(np.asarray(x, dtype=object))], dtype=float)


def differences(ref: dict[str, Any], new: dict[str, Any], tol: Tolerance) -> list[str]:
    """Each quantity that differs beyond ``tol``, with the largest difference and where it is."""
    out = []
    rs, ns = ref["summary"], new["summary"]
    for k in EXACT_KEYS:
        if rs.get(k) != ns.get(k):
            out.append(f"summary.{k}: {rs.get(k)!r} -> {ns.get(k)!r}")
    if rs.get("limit_hits") != ns.get("limit_hits"):
        out.append(f"summary.limit_hits: {rs.get('limit_hits')} -> {ns.get('limit_hits')}")
    numbers = {f"summary.{k}": (rs.get(k), ns.get(k)) for k in NUMBER_KEYS}
    numbers["summary.final_cMo.t"] = (rs["final_cMo"]["t"], ns["final_cMo"]["t"])
    numbers["summary.final_cMo.R"] = tuple(_rotation(x["final_cMo"]["thetau_deg"]) for x in (rs, ns))
    if "pose_error" not in rs:
        out.append("summary.pose_error: the reference has no pose verdict (run `make golden`)")
    else:
        rp, np_ = rs["pose_error"], ns["pose_error"]
        if (rp is None) != (np_ is None):
            out.append(f"summary.pose_error: {rp} -> {np_}")
        elif rp is not None:
            for k in VERDICT_PARTS:
                numbers[f"summary.pose_error.{k}"] = (rp[k], np_[k])
    if ref["trace"].get("phase") != new["trace"].get("phase"):
        out.append("trace.phase: the phases' rows moved")
    if ref["trace"]["iter"] != new["trace"]["iter"]:
        out.append(f"trace: rows {len(ref['trace']['iter'])} -> {len(new['trace']['iter'])} (iterations differ)")
    else:
        for k in ("error", "error_norm", "T_S", "pose"):
            numbers[f"trace.{k}"] = (ref["trace"][k], new["trace"][k])
    for key, (a, b) in numbers.items():
        if (a is None) != (b is None):
            out.append(f"{key}: {a} -> {b}")
            continue
        a, b = _flat(a), _flat(b)
        if a.shape != b.shape:
            out.append(f"{key}: shape {a.shape} -> {b.shape}")
            continue
        if not a.size:
            continue
        same_gaps = np.isnan(a) == np.isnan(b)
        if not same_gaps.all():
            out.append(f"{key}: the empty entries moved ({int((~same_gaps).sum())} differ)")
            continue
        a, b = a[~np.isnan(a)], b[~np.isnan(b)]
        if not a.size:
            continue
        excess = np.abs(b - a) - (tol.abs + tol.rel * np.abs(a))
        if not np.all(np.isfinite(b)) or excess.max() > 0:
            i = int(np.nanargmax(np.where(np.isfinite(excess), excess, math.inf)))
            out.append(f"{key}: max |diff| {np.abs(b - a).max():.3g} (at {i}: {a[i]:.6g} -> {b[i]:.6g})")
    return out


def load(case: Case) -> dict[str, Any] | None:
    return json.loads(case.path.read_text()) if case.path.is_file() else None


def regenerate(scenarios: list[str] | None = None) -> int:
    """Re-run every case (or those of the named ``scenarios``), print what changed, write the references.
    Returns the number of changed cases."""
    known = {c.scenario for c in cases()}
    unknown = sorted(set(scenarios or ()) - known)
    if unknown:
        raise SystemExit(f"golden.py: no shipped scenario {', '.join(unknown)} (scenarios: {', '.join(sorted(known))})")
    changed = 0
    for case in cases():
        if scenarios and case.scenario not in scenarios:
            continue
        new = record(run_case(case))
        ref = load(case)
        if ref is None:
            print(f"{case.name}: new reference ({new['summary']['status']}, {new['summary']['iterations']} periods)")
            changed += 1
        else:
            diffs = differences(ref, new, Tolerance(0.0, 0.0))
            beyond = differences(ref, new, case.tolerance)
            if diffs:
                changed += 1
                print(f"{case.name}: {len(diffs)} quantities changed ({len(beyond)} beyond the test's tolerance)")
                for d in diffs:
                    print(f"    {d}")
            else:
                print(f"{case.name}: unchanged")
        case.path.write_text(json.dumps(new, indent=1, allow_nan=False) + "\n")
    return changed


if __name__ == "__main__":
    import sys

    n = regenerate(sys.argv[1:])  # `python tests/golden/golden.py [SCENARIO ...]`: only those scenarios' cases
    print(f"{n} reference(s) changed or new; written to {HERE}")
