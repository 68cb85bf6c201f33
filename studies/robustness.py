"""The robustness table (docs/robustness.md): the cylinder, sphere and four-point tasks under image noise, an
intrinsics error and latency, on the ideal camera and on the rendered UR5, each case against what the theory
predicts.

``python studies/robustness.py [OUT.md]`` (``make robustness``) runs the matrix and writes the table; the
test (tests/test_robustness.py) runs a reduced one. Each case is a shipped scenario with ``[perturbations]``
set (and, for the rendered four points, the UR5 scene ``ur5_points``) run to a fixed number of periods (stop
at convergence off, so that a floor shows), and reads:

- the status, and the first period with ``||s - s_d||`` under the threshold (the scenario's on the ideal
  camera; on rendered images :data:`RENDERED_RMS_PX` per component, above the extraction's floor);
- the error floor: the RMS of ``||s - s_d||`` (what the controller reads) over the last quarter of the run,
  and the same of the true features (``s_true``, the exact projection with the true camera);
- the pose error at the end, modulo the task's linkage (what the features fix): the whole pose (four
  points), the sphere's centre, the cylinder's axis;
- what the theory predicts (:func:`prediction`) and whether the case did it.

The theory (the loop ``e_{k+1} = e_k - a e_k``, ``a = lambda dt``, near ``s_d``):

- noise of ``sigma_i`` per component: ``e = e_true + n``, so ``||s - s_d||`` has a floor of
  ``sqrt(sum sigma_i^2)``; the camera filters it: the true error floor is about ``sqrt(a / (2 - a))`` of it;
- an intrinsics error: the features read are ``perceive(s_true)``, an affine map of the image with a
  positive definite Jacobian, so ``||s - s_d||`` still converges, but the true features converge to
  ``true_of(s_d)`` (:class:`vservo_sim.pinhole.calibration.CameraBelief`): another pose, the error the table reports.
  With a secondary task (the cylinder's), the motion ``T_2 = (I - W+W) beta V`` that ``L_d`` says leaves the
  features still moves the features actually read (their Jacobian ``L^`` is not ``L_d``): the primary task
  balances it at ``e_ss = (L^ L_d^+)^-1 L^ T_2 / lambda`` (:func:`secondary_bias`), a floor of its own;
- one frame of latency: ``e_{k+1} = e_k - a e_{k-1}`` is stable for ``a < 1`` (the roots of
  ``z^2 - z + a``); at the scenarios' ``a <= 0.04`` it converges, its dominant root ``1 - a - a^2 - ...``
  slightly faster than ``1 - a``: in about ``n_nominal / (1 + a)`` periods (one period later, a rate
  ``1 + a`` faster).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vservo_sim.geometry import inverse
from vservo_sim.pinhole.calibration import CameraBelief
from vservo_sim.pinhole.intrinsics import Intrinsics

__all__ = ["CASES", "PERTURBATIONS", "TASKS", "Case", "Outcome", "main", "run_case", "table"]

#: Rendered runs: the image (a quarter of the scenarios' pixels) and the convergence threshold (px RMS per component).
RENDERED_CAMERA = {"camera.width": 320, "camera.height": 240, "camera.fovy_deg": 45.0}
RENDERED_RMS_PX = 0.25
#: The ideal four-point task has no [camera]: the UR5's (pixels give the noise and the principal point a unit).
IDEAL_CAMERA = {"camera.width": 640, "camera.height": 480, "camera.fovy_deg": 45.0}

#: The perturbations of the matrix: ``[perturbations]`` keys.
NOISE = {"perturbations.noise_px": 0.5}
INTRINSICS = {"perturbations.focal_scale": 1.1, "perturbations.principal_point_px": [4.0, 3.0]}
LATENCY = {"perturbations.latency_frames": 1}
PERTURBATIONS: dict[str, dict[str, Any]] = {
    "nominal": {},
    "noise 0.5 px": NOISE,
    "focal +10 %, pp (4, 3) px": INTRINSICS,
    "latency 1 frame": LATENCY,
    "all three": {**NOISE, **INTRINSICS, **LATENCY},
}


def _rigid_pose_error(cMo: np.ndarray, cdMo: np.ndarray, feature) -> str:
    """The whole pose: translation (mm) and rotation (deg) of ``cdMc``."""
    import pinocchio as pin

    M = cdMo @ inverse(cMo)
    return f"{1e3 * np.linalg.norm(M[:3, 3]):.1f} mm, {math.degrees(np.linalg.norm(pin.log3(M[:3, :3]))):.2f} deg"


def _centre_error(cMo: np.ndarray, cdMo: np.ndarray, feature) -> str:
    """The sphere's centre in the camera frame (its orientation about the centre is free: a ball-and-socket)."""
    c, cd = (M[:3, :3] @ feature.center + M[:3, 3] for M in (cMo, cdMo))
    return f"centre {1e3 * np.linalg.norm(c - cd):.1f} mm"


def _axis_error(cMo: np.ndarray, cdMo: np.ndarray, feature) -> str:
    """The cylinder's axis in the camera frame: its nearest point (mm) and direction (deg); the motion along
    and about it is free (the prismatic/revolute linkage)."""
    (x0, u), (x0d, ud) = (feature.axis(M) for M in (cMo, cdMo))
    angle = math.degrees(math.acos(min(1.0, abs(float(np.dot(u, ud))))))
    return f"axis {1e3 * np.linalg.norm(np.subtract(x0, x0d)):.1f} mm, {angle:.2f} deg"


@dataclass(frozen=True)
class Task:
    """A task of the matrix: a shipped scenario, its edits per mode, its rendered length, its pose error."""

    label: str
    scenario: str
    ideal: dict[str, Any]
    rendered: dict[str, Any]
    rendered_periods: int
    pose_error: Callable[[np.ndarray, np.ndarray, Any], str]


TASKS: dict[str, Task] = {
    "cylinder": Task("cylinder (5.1)", "cylinder", {}, dict(RENDERED_CAMERA), 2000, _axis_error),
    "sphere": Task("sphere (5.2)", "sphere", {}, dict(RENDERED_CAMERA), 800, _centre_error),
    "points": Task(
        "four points (3.2.1)",
        "rigid",
        dict(IDEAL_CAMERA),
        {"robot": "ur5", "arm.scene": "ur5_points", **RENDERED_CAMERA},
        600,
        _rigid_pose_error,
    ),
}


@dataclass(frozen=True)
class Case:
    task: str
    mode: str  # "ideal" | "rendered"
    perturbation: str
    periods: int | None = None  # None: the scenario's max_iterations (ideal) or the task's rendered length
    #: Its ``[perturbations]`` keys, a copy of its own: by default PERTURBATIONS[perturbation]'s.
    keys: dict[str, Any] | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        own = PERTURBATIONS[self.perturbation] if self.keys is None else self.keys
        object.__setattr__(self, "keys", dict(own))

    @property
    def name(self) -> str:
        return f"{self.task}/{self.mode}/{self.perturbation}"


CASES = [Case(t, m, p) for t in TASKS for m in ("ideal", "rendered") for p in PERTURBATIONS]


@dataclass
class Outcome:
    """What a case did, and what the theory predicted of it."""

    case: Case
    status: str
    periods: int
    converged_at: int | None
    threshold: float
    final_error: float
    floor: float
    true_floor: float
    pose_error: str
    equilibrium_residual: float  #: ||s_true - true_of(s_d)|| at the end (the predicted equilibrium)
    lam_dt: float
    noise_floor: float  #: sqrt(sum sigma_i^2), 0 without noise
    bias: float  #: ||e_ss|| of :func:`secondary_bias`, 0 without a secondary task or without an intrinsics error
    fx: float  #: the camera's focal length (px): normalized units to pixels
    seconds: float
    error_rows: np.ndarray = field(repr=False)  #: s - s_d, per period
    true_rows: np.ndarray = field(repr=False)  #: s_true - s_d, per period
    message: str = ""
    terms: dict[str, Any] | None = None  #: the summary's estimated 3D terms (``task.terms = "estimated"``)

    @property
    def predicted_floor(self) -> float:
        """The floor of ``||s - s_d||`` the theory predicts: the noise and the secondary task's bias."""
        return math.hypot(self.noise_floor, self.bias)


def secondary_bias(sc, belief: CameraBelief, K: Intrinsics, cMo: np.ndarray) -> float:
    """``||e_ss||`` for ``e_ss = (L^ L_d^+)^-1 L^ (I - W+W) beta V / lambda``: the steady error a trajectory
    secondary task (Eqs. 52-54) leaves through an intrinsics error, ``L^`` the finite-difference Jacobian of
    the features as read (:meth:`CameraBelief.perceive_measured`) at ``cMo``; 0 without either (W = L_d, the
    scenarios' ``interaction = "desired"``)."""
    from vservo_sim.geometry import move_camera

    if belief.exact or sc.secondary is None or sc.secondary.type != "trajectory":
        return 0.0
    fs = sc.features
    L_d = sc.L_desired()
    pinv = np.linalg.pinv(L_d)
    P = np.eye(6) - pinv @ L_d
    V = np.asarray(sc.secondary.velocity, dtype=float)
    d = np.diag(P)
    beta = np.where(V != 0, 1.0 / np.where(V != 0, d, 1.0), 0.0) if sc.secondary.beta == "auto" else sc.secondary.beta

    def read(M: np.ndarray) -> np.ndarray:
        return np.concatenate([belief.perceive_measured(f, f.measured().project(M), K) for f in fs.features])

    h = 1e-6
    L_hat = np.empty((fs.size, 6))
    for j in range(6):
        xi = np.zeros(6)
        xi[j] = 1.0
        L_hat[:, j] = fs.error(read(move_camera(cMo, xi, h)), read(move_camera(cMo, xi, -h))) / (2 * h)
    e_ss = np.linalg.lstsq(L_hat @ pinv, L_hat @ P @ (np.asarray(beta) * V), rcond=None)[0] / sc.lam
    return float(np.linalg.norm(e_ss))


def scenario_of(case: Case):
    """The case's scenario: the task's, with its mode's edits and the perturbation's keys."""
    from vservo_sim.scenario.scenario import load_scenario

    task = TASKS[case.task]
    edits = dict(task.ideal if case.mode == "ideal" else task.rendered)
    edits |= case.keys | {"task.stop.at_convergence": False}
    return load_scenario(task.scenario, edits)


def _intrinsics(sc) -> Intrinsics:
    cam = sc.camera
    return Intrinsics.from_fovy(float(cam.fovy_deg), int(cam.width), int(cam.height))


def run_case(case: Case) -> Outcome:
    """Run one case and measure it (see the module's docstring)."""
    from vservo_sim.loop.runner import run
    from vservo_sim.scenario.plants import make_plant

    sc = scenario_of(case)
    task = TASKS[case.task]
    n = case.periods or (sc.stop.max_iterations if case.mode == "ideal" else task.rendered_periods)
    K = _intrinsics(sc)
    fs = sc.features
    t0 = time.perf_counter()
    plant = make_plant(sc, ideal=case.mode == "ideal")
    try:
        result = run(sc, plant=plant, max_iterations=n)
    finally:
        plant.close()
    seconds = time.perf_counter() - t0
    s = result.summary
    seen = ~np.isnan(result.error_norm)  # the rows of observations (a lost run's end state has none)
    E, cMos = np.asarray(result.error, dtype=float)[seen], result.cMo[seen]
    norms, iters = result.error_norm[seen], result.iters[seen]
    true = np.array([fs.error(fs.project(M)) for M in cMos])
    tail = slice(max(0, 3 * len(E) // 4), len(E)) if len(E) else slice(0, 0)
    rms = lambda A: float(np.sqrt(np.mean(np.sum(A[tail] ** 2, axis=1)))) if len(A) else math.nan  # noqa: E731
    belief = CameraBelief.of(sc.perturbations)
    s_eq = np.concatenate([belief.true_of(f, fs.s_d[sl], K) for f, sl in zip(fs.features, fs.slices, strict=True)])
    cMo_end = cMos[-1] if len(cMos) else sc.start_cMo
    feature = sc.targets[0]
    sigma = sc.perturbations.noise_px / K.fx
    sig = np.concatenate([f.noise_sigma(fs.s_d[sl], sigma) for f, sl in zip(fs.features, fs.slices, strict=True)])
    threshold = (
        math.sqrt(sc.stop.error_sq_below) if case.mode == "ideal" else RENDERED_RMS_PX / K.fx * math.sqrt(fs.size)
    )
    conv = np.nonzero(norms < threshold)[0] if len(E) else []
    return Outcome(
        case=case,
        status=s["status"],
        periods=int(s["iterations"]),
        converged_at=int(iters[conv[0]]) if len(conv) else None,
        threshold=threshold,
        final_error=float(norms[-1]) if len(E) else math.nan,
        floor=rms(E),
        true_floor=rms(true),
        pose_error=task.pose_error(cMo_end, sc.desired_cMo, feature),
        equilibrium_residual=float(np.linalg.norm(fs.error(fs.project(cMo_end), s_eq))),
        lam_dt=sc.lam * sc.dt,
        noise_floor=float(np.sqrt(np.sum(sig**2))),
        bias=secondary_bias(sc, belief, K, cMo_end),
        fx=K.fx,
        seconds=seconds,
        error_rows=E,
        true_rows=true,
        message=s.get("message", ""),
        terms=s.get("terms"),
    )


def _has(case: Case, key: str) -> bool:
    return any(k.startswith(key) for k in case.keys)


def prediction(o: Outcome) -> str:
    """What the theory predicts of this case, in words and figures."""
    c = o.case
    parts = []
    noisy, calib, late = (_has(c, k) for k in ("perturbations.noise", "perturbations.focal", "perturbations.latency"))
    if noisy:
        parts.append(
            f"a floor of the noise: ||s - s_d|| ~ sqrt(sum sigma_i^2) = {o.noise_floor:.2e}, the true error "
            f"~ sqrt(a/(2-a)) = {math.sqrt(o.lam_dt / (2 - o.lam_dt)):.2f} of it"
        )
    if calib and o.bias > 0:
        parts.append(f"the secondary task leaks through the wrong L: a floor e_ss = {o.bias:.2e}, the pose off")
    elif calib:
        parts.append("||s - s_d|| converges, to the wrong pose: s_true -> true_of(s_d)")
    if late:
        parts.append(f"a = lambda dt = {o.lam_dt:.3g} < 1: stable, in ~ n_nominal / (1 + a) periods")
    if not parts:
        parts.append("converges" + (" to the extraction floor" if c.mode == "rendered" else ""))
    return "; ".join(parts)


#: Bounds of the checks: the measured noise floor within this factor of sqrt(sum sigma_i^2); on rendered
#: images the true features reach the predicted equilibrium within this many px RMS per component.
FLOOR_RATIO = (0.7, 1.4)
RENDERED_EQUILIBRIUM_PX = 1.0


#: Latency: the periods to the threshold within this many of ``n_nominal / (1 + a)``.
LATENCY_PERIODS = 3


def verdict(o: Outcome, nominal: Outcome | None = None) -> tuple[bool, str]:
    """Whether the case did what :func:`prediction` says, and why not (``nominal``: the same task and mode
    unperturbed, for the latency's period count)."""
    c = o.case
    if o.status not in ("max_iterations", "converged"):
        return False, f"status {o.status}: {o.message}"
    noisy, calib = _has(c, "perturbations.noise"), _has(c, "perturbations.focal")
    late = _has(c, "perturbations.latency")
    if late and not noisy and not calib and c.mode == "ideal" and nominal is not None:
        if nominal.converged_at is None or o.converged_at is None:
            return False, "no period count to compare"
        want = nominal.converged_at / (1 + o.lam_dt)
        if abs(o.converged_at - want) > LATENCY_PERIODS:
            return False, f"under the threshold at {o.converged_at}, predicted ~{want:.0f}"
    if o.predicted_floor > 0:
        ratio = o.floor / o.predicted_floor
        lo, hi = FLOOR_RATIO
        if not lo <= ratio <= hi:
            return False, f"noise floor {o.floor:.2e} is {ratio:.2f} x the predicted {o.predicted_floor:.2e}"
    elif o.floor >= o.threshold:
        return False, f"||s - s_d|| floor {o.floor:.2e} >= threshold {o.threshold:.2e}: not converged"
    if calib and o.bias == 0:
        n = o.true_rows.shape[1] if o.true_rows.ndim == 2 else 1
        tol = (RENDERED_EQUILIBRIUM_PX / o.fx if c.mode == "rendered" else 1e-6) * math.sqrt(n)
        if noisy:
            tol += 3 * o.noise_floor
        if o.equilibrium_residual > tol:
            return False, f"||s_true - true_of(s_d)|| = {o.equilibrium_residual:.2e} > {tol:.2e}"
    return True, ""


def _fmt(x: float) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{x:.2e}"


def _cell(text: str) -> str:
    """Text for a Markdown table cell (its pipes escaped)."""
    return text.replace("|", "\\|")


def table(outcomes: list[Outcome]) -> str:
    """The Markdown table of docs/robustness.md."""
    rows = [
        "| task | mode | perturbation | status | periods | under threshold at | final \\|\\|s - s_d\\|\\| | floor "
        "(read) | floor (true) | pose error at the end | theory predicts | as predicted |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    nominal = {(o.case.task, o.case.mode): o for o in outcomes if o.case.perturbation == "nominal"}
    for o in outcomes:
        ok, why = verdict(o, nominal.get((o.case.task, o.case.mode)))
        rows.append(
            f"| {TASKS[o.case.task].label} | {o.case.mode} | {o.case.perturbation} | {o.status} | {o.periods} | "
            f"{'never' if o.converged_at is None else o.converged_at} | {_fmt(o.final_error)} | {_fmt(o.floor)} | "
            f"{_fmt(o.true_floor)} | {o.pose_error} | {_cell(prediction(o))} | "
            f"{'yes' if ok else '**no**: ' + _cell(why)} |"
        )
    return "\n".join(rows) + "\n"


HEADER = """# Robustness: noise, calibration errors and latency, measured

Regenerated by `make robustness` (`python studies/robustness.py docs/robustness.md`); never edit by hand.
The module's docstring (studies/robustness.py) gives the theory each row is checked against.

What was run: the cylinder (scenarios/cylinder.toml, with its secondary task), sphere (sphere.toml) and
four-point (rigid.toml) tasks, each on the ideal camera (the scenario's whole length: {ideal}) and on the rendered
UR5 ({rendered_camera}; the four points on models/scenes/ur5_points.xml, four white dots on the floor), under
each perturbation of `[perturbations]` (docs/scenarios.md): image noise `noise_px = 0.5` (on rendered plants
added to the measured features: a noisier extractor, not pixel intensities), an intrinsics error
`focal_scale = 1.1` with `principal_point_px = [4, 3]` (5 px; on rendered plants the tracker converts pixels
with these believed intrinsics), `latency_frames = 1`, and the three together. Every run goes its whole length
(stop at convergence off) so that a floor shows. The ideal four-point task uses a 640x480, 45 degree camera.

Columns: *under threshold at*: the first period with `||s - s_d||` below the threshold (the scenario's
`sqrt(error_sq_below)` on the ideal camera; {rendered_rms} px RMS per component on rendered images, above the
extraction floor; under noise a sample may dip below it by chance: the floor is the measure); *floor*: the
RMS of `||s - s_d||` over the last quarter of the run, as read by the controller and for the true features
(exact projection, true camera), normalized units; *pose error*: at the end, of what the features fix (the
whole pose for the four points, the sphere's centre, the cylinder's axis); *as predicted*: the checks of
`studies/robustness.py` (`verdict`): a predicted floor (noise, and the cylinder's secondary-task bias under an
intrinsics error) met within {lo}-{hi} x; otherwise `||s - s_d||` under the threshold; with an intrinsics error
(and no secondary task) the true features at the predicted equilibrium `true_of(s_d)` (1e-6 on the ideal
camera, {eq_px} px RMS rendered); latency on the ideal camera: under the threshold within {lat} periods of
`n_nominal / (1 + lambda dt)`.

The same runs with `interaction = "current"` and the 3D terms estimated on-line (`task.terms = "estimated"`)
against the simulator's are the last section (from docs/studies/estimated_terms.md, `make estimated-terms`).

"""


#: The markers of the section that ``studies/estimated_terms.py`` writes into this page and :func:`main` keeps.
TERMS_BEGIN, TERMS_END = "<!-- estimated-terms: begin -->", "<!-- estimated-terms: end -->"


def terms_section(page: Path) -> str:
    """The estimated-terms section of a robustness page (between the markers, markers included), or ``""``."""
    text = page.read_text() if page.is_file() else ""
    i, j = text.find(TERMS_BEGIN), text.find(TERMS_END)
    return text[i : j + len(TERMS_END)] + "\n" if 0 <= i < j else ""


def put_terms_section(page: Path, table: str) -> None:
    """Write ``table`` (the estimated-terms rows) as the page's last section, replacing the one there."""
    text = page.read_text()
    old = terms_section(page)
    if old:
        text = text.replace(old, "")
    section = f"{TERMS_BEGIN}\n## 3D terms estimated on-line (Eq. 43)\n\n{table.strip()}\n{TERMS_END}\n"
    page.write_text(text.rstrip("\n") + "\n\n" + section)


def main(argv: list[str] | None = None) -> int:
    """Run the whole matrix and write the table (default docs/robustness.md), keeping its estimated-terms section."""
    from vservo_sim.app.process import configure

    configure()
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0] if argv else "docs/robustness.md")
    outcomes = []
    for case in CASES:
        o = run_case(case)
        print(f"{case.name}: {o.status}, {o.periods} periods, floor {o.floor:.2e}, {o.seconds:.1f} s", flush=True)
        outcomes.append(o)
    ideal = ", ".join(
        f"{t.scenario} {scenario_of(Case(k, 'ideal', 'nominal')).stop.max_iterations}" for k, t in TASKS.items()
    )
    rend = ", ".join(f"{t.scenario} {t.rendered_periods}" for t in TASKS.values())
    head = HEADER.format(
        ideal=f"{ideal} periods",
        rendered_camera=f"320x240, 45 degrees, {rend} periods",
        rendered_rms=RENDERED_RMS_PX,
        lo=FLOOR_RATIO[0],
        hi=FLOOR_RATIO[1],
        eq_px=RENDERED_EQUILIBRIUM_PX,
        lat=LATENCY_PERIODS,
    )
    total = sum(o.seconds for o in outcomes)
    nominal = {(o.case.task, o.case.mode): o for o in outcomes if o.case.perturbation == "nominal"}
    failing = [o for o in outcomes if not verdict(o, nominal.get((o.case.task, o.case.mode)))[0]]
    tail = f"\n{len(outcomes)} cases, {total:.0f} s of runs; {len(failing)} not as predicted.\n"
    kept = terms_section(out)  # written by studies/estimated_terms.py
    out.write_text(head + table(outcomes) + tail + ("\n" + kept if kept else ""))
    print(f"wrote {out}: {len(failing)} case(s) not as predicted")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
