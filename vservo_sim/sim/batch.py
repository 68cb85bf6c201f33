"""N ideal runs of one scenario at once: the loop of ``vservo_sim.loop.runner.run`` vectorised over N.

The runs share the scenario (features, desired pose, dt, stop rule, limits, secondary task, camera) and may
differ in their initial pose ``start_cMo``, gain ``lam``, interaction-matrix choice (``desired``, ``current``,
``mean``), noise seed and noise level. Each period, for the runs still going: the pose ``cMo``; the exact
projection and, where L is rebuilt, the true 3D terms (each feature's batched forms,
:meth:`vservo_sim.features.FeatureSet.batch_parts`); lost when a feature has no image or leaves the image; the
perceived ``s`` (:mod:`.perception`, as the ideal camera); ``e_s = s - s_d`` (angles wrapped); the stop tests;
``L+`` (and ``I - L+ L``) from one batched SVD; the twist of the task's control law on the stacked errors
(:func:`vservo_sim.control.task.control_law`, Eqs. 42-47, with its limits and fixed DOFs);
``cMo <- exp(-T_S dt) cMo`` (:mod:`.batch_lie`; the single run integrates ``wMc <- wMc exp(T_S dt)`` and
inverts it, the same pose to rounding). A run that ends leaves the arrays: it costs nothing more. The state
is kept by rows, runs along the last axis (poses 3 x 4 x N, features and errors k x N; the twists of the
control law M x 6, one row per run, as it stacks them): each
entry is one contiguous vector over the runs, and one stacked product (n x 4 by 4 x N, one per coordinate)
projects n grouped points for all runs. More than ``BLOCK_RUNS`` runs are looped in blocks, one after another.

Each run's trace equals the single-run loop's (same statuses, iterations, errors, twists, poses; the floating
values to rounding, tested to 1e-12; the messages word for word). Options the batch cannot reproduce exactly
are refused with a :class:`BatchError`: a feedforward estimator (``task.feedforward``, or a task function with
an ``estimator``), latency (``perturbations.latency_frames``), a moving target (``[target_motion]``) and 3D
terms estimated on-line (``task.terms = "estimated"``: the filter is per run, in :mod:`vservo_sim.loop`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from ..control.task import RANK_RTOL, TaskFunction, control_law, pinv_and_projector_stack
from ..errors import InputError
from ..loop.stop import diverged_message
from ..pinhole.calibration import CameraBelief
from ..pinhole.intrinsics import Intrinsics
from ..pinhole.visibility import FieldOfView
from ..scenario.scenario import Scenario
from ..scenario.verdict import scenario_pose_verdicts
from . import batch_lie
from .perception import noise_sigma

__all__ = ["BatchError", "BatchResult", "check_batchable", "run_batch", "MODES"]

#: Interaction-matrix choices, in the order of their codes in :attr:`BatchResult.interaction`.
MODES = ("desired", "current", "mean")
#: Noise draws buffered per run (each run draws k normals per observation from its own seeded generator).
_NOISE_BLOCK = 64
#: Most runs looped together: more are cut into blocks of at most this many, run one after the other, so that
#: the temporaries stay a few MB (about 1 kB per run) whatever N. Measured on 2 cores: the cost of a
#: run-iteration is flat from 4,096 to 16,384 runs per block, and 4x higher with 50,000 runs in one block.
BLOCK_RUNS = 8192


class BatchError(InputError):
    """A scenario option or run parameter that the batched loop cannot reproduce exactly; the message says which."""


@dataclass
class BatchResult:
    """What N runs produced, one entry per run (in the order of the parameters given)."""

    status: list[str]  #: converged, max_iterations, lost, diverged, error (as ``RunResult.status``)
    message: list[str]
    iterations: np.ndarray  #: twists sent (as ``summary["iterations"]``)
    converged_at: np.ndarray  #: first iteration with ``||e||^2 < error_sq_below``, -1 if none
    final_error_norm: np.ndarray  #: ``||s - s_d||`` at the last recorded observation (nan if none)
    final_cMo: np.ndarray  #: (N, 4, 4) the last recorded pose, or the pose where the run was lost
    cond_min: np.ndarray  #: smallest cond(L) of the L whose pseudo-inverse drove the run (inf: rank lost)
    cond_max: np.ndarray  #: largest such cond(L)
    max_distance: np.ndarray  #: largest distance from the optical centre to the object origin, over the run (m)
    limit_hits: np.ndarray  #: twists scaled or clipped by ``task.limits``
    #: per run, the summary's pose verdict (``pose_error``, ``reached_desired_pose``, ``pose_verdict``) of its
    #: ``final_cMo``, by the single run's function (:func:`vservo_sim.scenario.verdict.scenario_pose_verdicts`)
    pose_verdict: list[dict]
    lam: np.ndarray
    interaction: list[str]
    seed: np.ndarray
    noise_px: np.ndarray
    traces: list[dict[str, np.ndarray]] | None  #: per run, when asked: error, error_norm, T_S, cMo, limited
    run_iterations: int  #: run-iterations computed (the cost), summed over the runs
    wall_time: float

    def __len__(self) -> int:
        return len(self.status)


def _param(value, n: int, name: str, dtype) -> np.ndarray:
    a = np.asarray(value, dtype=dtype)
    if a.ndim == 0:
        return np.full(n, a.item(), dtype=dtype)
    if a.shape != (n,):
        raise BatchError(f"{name}: expected one value or {n}, got shape {a.shape}")
    return a


def check_batchable(sc: Scenario) -> None:
    """Refuse (:class:`BatchError`, naming the option) a scenario whose options the batch cannot reproduce; a sweep
    calls it before it makes its folder."""
    if sc.phases is not None:
        raise BatchError(f"{sc.name}: a scenario with [[phases]] is not supported by the batch (one task per run)")
    if sc.feedforward is not None:
        raise BatchError(f"{sc.name}: task.feedforward (a target-motion estimator) is not supported by the batch")
    if sc.perturbations.latency_frames:
        raise BatchError(f"{sc.name}: perturbations.latency_frames > 0 is not supported by the batch")
    if sc.target_motion is not None:
        raise BatchError(f"{sc.name}: a moving target ([target_motion]) is not supported by the batch")
    if sc.spec.task.terms == "estimated":
        raise BatchError(f"{sc.name}: task.terms = 'estimated' (3D terms estimated on-line) is not supported by the"
                         " batch; run the scenarios one by one (vservo-sim run)")
    if sc.spec.task.visibility_band_px is not None:
        raise BatchError(f"{sc.name}: task.visibility_band_px (weighted features) is not supported by the batch")


def _camera(sc: Scenario) -> Intrinsics | None:
    cam = sc.camera
    if cam is not None and cam.complete:
        return Intrinsics.from_fovy(float(cam.fovy_deg), int(cam.width), int(cam.height))
    return None


def run_batch(
    sc: Scenario,
    *,
    start_cMo: np.ndarray | None = None,
    lam: float | Sequence[float] | None = None,
    interaction: str | Sequence[str] | None = None,
    seed: int | Sequence[int] | None = None,
    noise_px: float | Sequence[float] | None = None,
    task: TaskFunction | None = None,
    max_iterations: int | None = None,
    trace: bool = False,
) -> BatchResult:
    """Run N ideal runs of ``sc`` at once; each parameter is one value for all runs or one per run.

    Args:
        sc: the scenario (its robot is ignored: the free-flying camera, as ``run --ideal``).
        start_cMo: (N, 4, 4) initial poses, default the scenario's.
        lam, interaction, seed, noise_px: per-run gain, L choice, noise seed and noise sigma (pixels); the gain
            and the L choice default to the task's ``lam`` and ``mode``, the others to the scenario's.
        task: the scenario's task function (``runner.make_task(sc)``): its L at s_d, L+ there, projector, limits,
            fixed DOFs and bound secondary task are shared by the runs. Required (the batch does not build tasks
            itself); one with an ``estimator`` is refused.
        max_iterations: overrides ``task.stop.max_iterations``.
        trace: keep each run's per-iteration trace (memory N x iterations x k).

    Raises:
        BatchError: an option the batch refuses, a bad parameter shape, or no task given.
    """
    check_batchable(sc)
    if task is None:
        raise BatchError("run_batch needs the scenario's task function (vservo_sim.scenario.task.make_task(sc))")
    if task.estimator is not None:
        raise BatchError(f"{sc.name}: a task function with an estimator (ds/dt hat, Eq. 47) is not supported by the"
                         " batch")
    if task.dt != sc.dt:
        raise BatchError(f"{sc.name}: the task function's dt ({task.dt:g} s) is not the scenario's ({sc.dt:g} s)")
    lens = [len(np.asarray(x)) for x in (lam, seed, noise_px) if x is not None and np.ndim(x) == 1]
    if start_cMo is not None and np.ndim(start_cMo) == 3:
        lens.append(len(start_cMo))
    if interaction is not None and not isinstance(interaction, str):
        lens.append(len(interaction))
    N = max(lens, default=1)
    starts = np.broadcast_to(sc.start_cMo if start_cMo is None else np.asarray(start_cMo, float), (N, 4, 4)).copy()
    lam_ = _param(task.lam if lam is None else lam, N, "lam", float)
    if not (lam_ > 0).all():
        raise BatchError("lam: every gain must be positive")
    modes_in = [task.mode] * N if interaction is None else [interaction] * N if isinstance(interaction, str) \
        else list(interaction)
    if len(modes_in) != N or any(m not in MODES for m in modes_in):
        raise BatchError(f"interaction: expected {N} of {', '.join(MODES)}, got {modes_in[:5]}...")
    mode = np.array([MODES.index(m) for m in modes_in])
    seed_ = _param(sc.seed if seed is None else seed, N, "seed", np.int64)
    noise_ = _param(sc.perturbations.noise_px if noise_px is None else noise_px, N, "noise_px", float)
    K_cam = _camera(sc)
    if (noise_ > 0).any() and K_cam is None:
        raise BatchError(f"{sc.name}: image noise in pixels needs the camera intrinsics ([camera])")
    if CameraBelief.of(sc.perturbations).shifted and K_cam is None:
        raise BatchError(f"{sc.name}: a principal-point error in pixels needs the camera intrinsics ([camera])")
    if N <= BLOCK_RUNS:
        return _Loop(sc, task, starts, lam_, mode, seed_, noise_, K_cam, max_iterations, trace).run()
    wall0 = time.perf_counter()
    n_blocks = -(-N // BLOCK_RUNS)
    edges = np.linspace(0, N, n_blocks + 1).round().astype(int)  # blocks of equal size, to one run
    parts = [_Loop(sc, task, starts[a:b], lam_[a:b], mode[a:b], seed_[a:b], noise_[a:b], K_cam, max_iterations,
                   trace).run() for a, b in zip(edges[:-1], edges[1:])]
    return _joined(parts, time.perf_counter() - wall0)


def _joined(parts: list[BatchResult], wall: float) -> BatchResult:
    """The results of consecutive blocks of runs as one result, in the order of the runs."""
    joined = {}
    for f in fields(BatchResult):
        values = [getattr(p, f.name) for p in parts]
        if f.name == "traces":
            joined[f.name] = None if values[0] is None else [t for v in values for t in v]
        elif f.name == "run_iterations":
            joined[f.name] = sum(values)
        elif f.name == "wall_time":
            joined[f.name] = wall
        elif isinstance(values[0], list):
            joined[f.name] = [x for v in values for x in v]
        else:
            joined[f.name] = np.concatenate(values)
    return BatchResult(**joined)


class _Loop:
    """The state of the runs still going (rows) and the per-run results (indexed by run)."""

    def __init__(self, sc, task, starts, lam, mode, seed, noise, K_cam, max_iterations, trace) -> None:
        self.sc, self.task, self.trace = sc, task, trace
        feats = self.feats = sc.features
        self.parts = feats.batch_parts()
        self.N, self.k = len(starts), feats.size
        self.n_max = sc.stop.max_iterations if max_iterations is None else int(max_iterations)
        self.s_d, self.mask = feats.s_d, feats.angle_mask
        self.has_angles = bool(self.mask.any())
        self.fov = FieldOfView(K_cam) if K_cam is not None and sc.camera.check_fov else None
        self.K_cam = K_cam
        self.belief = CameraBelief.of(sc.perturbations)
        self.scale = self.belief.scale_of(feats)
        self.perceived = not self.belief.exact
        self.noise_n = np.zeros(self.N) if K_cam is None else noise / K_cam.fx
        self.starts, self.lam, self.mode, self.seed, self.noise = starts, lam, mode, seed, noise
        # results
        N = self.N
        self.status = ["max_iterations"] * N
        self.message = [""] * N
        self.iterations = np.zeros(N, dtype=np.int64)
        self.converged_at = np.full(N, -1, dtype=np.int64)
        self.final_en = np.full(N, np.nan)
        self.final_cMo = starts.copy()
        self.cond_min = np.full(N, np.inf)
        self.cond_max = np.zeros(N)
        self.max_dist = np.zeros(N)
        self.hits = np.zeros(N, dtype=np.int64)
        self.cost = 0
        if trace:
            n1 = self.n_max + 1
            self.E, self.EN = np.empty((N, n1, self.k)), np.empty((N, n1))
            self.TS, self.CM = np.zeros((N, n1, 6)), np.empty((N, n1, 4, 4))
            self.LIM, self.n = np.zeros((N, n1), dtype=bool), np.zeros(N, dtype=np.int64)
        # the shared task: L at s_d, its pseudo-inverse and projector (reduced to the allowed motions)
        self.S = task.S
        self.K_d, self.P_d = task.desired.K, task.desired.P
        sv = np.linalg.svd(task.reduced(task.L_d), compute_uv=False)
        self.cond_d = sv[0] / sv[-1] if sv[-1] > RANK_RTOL * sv[0] else np.inf
        self.sec, self.limits = task.secondary, task.limits
        self.law = dict(secondary=self.sec, S=self.S, limits=self.limits)

    # ---- per-run results -------------------------------------------------------------------------------
    def _end(self, rows: np.ndarray, status: str, it: int, messages: list[str] | None = None) -> None:
        runs = self.idx[rows]
        self.final_en[runs], self.max_dist[runs] = self.r_en[rows], np.sqrt(self.r_maxd2[rows])
        self.final_cMo[runs] = batch_lie.pose(self.r_P[..., rows])
        for j, r in enumerate(runs):
            self.status[r] = status
            if messages is not None:
                self.message[r] = messages[j]
            self.iterations[r] = it

    def _drop(self, keep: np.ndarray) -> None:
        if keep.all():
            return
        self.idx, self.P, self.X = self.idx[keep], self.P[..., keep], self.X[keep]
        self.r_en, self.r_P, self.r_maxd2 = self.r_en[keep], self.r_P[..., keep], self.r_maxd2[keep]
        self.r_lam = self.r_lam[keep]
        self._prev = tuple(a[..., keep] for a in self._prev)
        if self.noise_buf is not None:
            self.noise_buf = self.noise_buf[keep]
            self.rngs = [g for g, k in zip(self.rngs, keep) if k]

    def _noise(self, it: int, s_true: np.ndarray) -> np.ndarray:
        """The noise of this observation for each row (k x N, as ``s_true``): ``sigma * N(0, 1)`` from each
        run's seeded stream."""
        s_true = s_true.T
        b = it % _NOISE_BLOCK
        if b == 0:
            self.noise_buf = np.stack([g.standard_normal((_NOISE_BLOCK, self.k)) for g in self.rngs])
        sigma = noise_sigma(self.feats, s_true, self.noise_n[self.idx][:, None])
        return (sigma * self.noise_buf[:, b]).T


    # ---- the loop ----------------------------------------------------------------------------------------
    def run(self) -> BatchResult:
        wall0 = time.perf_counter()
        sc, stop = self.sc, self.sc.stop
        thr, div, dt = stop.error_sq_below, stop.diverge_above, sc.dt
        self.idx = np.arange(self.N)
        self.P = batch_lie.rows(self.starts)  # cMo by rows, 3 x 4 x N
        self.X = np.zeros((self.N, 6))
        self.r_en, self.r_P, self.r_maxd2 = np.full(self.N, np.nan), self.P, np.zeros(self.N)
        self._prev = (self.r_en, self.r_P, self.r_maxd2)
        self.r_lam = self.lam
        noisy = (self.noise_n > 0).any()
        self.rngs = [np.random.default_rng(int(s)) for s in self.seed] if noisy else []
        self.noise_buf = np.zeros((self.N, _NOISE_BLOCK, self.k)) if noisy else None
        own_L = bool((self.mode != 0).any())  # some runs rebuild L (current, mean): else none ever does
        one_part = len(self.parts) == 1
        features = self.feats.features
        t_plant = t_task = 0.0
        for it in range(self.n_max + 1):
            if self.idx.size == 0:
                break
            self.cost += self.idx.size
            P = self.P
            M = self.idx.size
            lost: dict[int, str] = {}
            if one_part:
                s_true, lost = self.parts[0][0].project_batch(P)
            else:
                s_true = np.empty((self.k, M))
                for ev, sl, _ in self.parts:
                    s_true[sl], bad = ev.project_batch(P)
                    for i, m in bad.items():
                        lost.setdefault(i, m)
            needL = self.mode[self.idx] != 0 if own_L else None
            terms = []
            if needL is not None and needL.any():
                rows = np.flatnonzero(needL)
                for ev, _, _ in self.parts:
                    tm, bad = ev.terms_batch(P[..., rows])
                    terms.append(tm)
                    for j, m in bad.items():
                        lost.setdefault(int(rows[j]), m)
            if self.fov is not None:  # (as FieldOfView.out_of_view: the first feature out of view)
                for ev, sl, k0 in self.parts:
                    for i, (j, why) in ev.out_of_view_batch(self.fov, s_true[sl].T, P).items():
                        if i not in lost:
                            lost[i] = f"feature {k0 + j} ({features[k0 + j].kind}) left the field of view: {why}"
            s = s_true
            if self.perceived:
                s = self.belief.perceive_features_batch(self.feats, P, s_true, self.K_cam, self.scale)
            if self.noise_buf is not None:
                s = s + self._noise(it, s_true)
            e = s - self.s_d[:, None]
            if self.has_angles:
                e[self.mask] = np.pi - np.mod(np.pi - e[self.mask], 2.0 * np.pi)
            en = np.sqrt(np.einsum("ij,ij->j", e, e))
            going = np.ones(M, dtype=bool)
            if lost:  # lost at this observation: nothing recorded, the pose where it was lost is kept
                rows = np.fromiter(lost, dtype=np.int64)
                self._end(rows, "lost", it, [f"t={t_plant:.3f}s: {m}" for m in lost.values()])
                self.final_cMo[self.idx[rows]] = batch_lie.pose(P[..., rows])  # where it was lost
                going[rows] = False
            self._record(going, not lost, e, en, P)
            ended = np.zeros(M, dtype=bool)  # recorded, then stopped: counted in the trace (as run())
            if not en.max() < div:  # one reduction when none diverges (a NaN goes on to the test)
                diverged = going & ~(en < div)
                if diverged.any():
                    rows = np.flatnonzero(diverged)
                    why = [diverged_message(float(en[j]), div, it) for j in rows]
                    self._end(rows, "diverged", it, why)
                    going &= ~diverged
                    ended |= diverged
            en_min = np.fmin.reduce(en)  # the smallest error of a row (NaN ignored); en >= 0, so its square is
            if en_min * en_min < thr:  # the smallest ||e||^2: one reduction when none has converged
                conv = going & (en * en < thr)
                if conv.any():
                    first = conv & (self.converged_at[self.idx] < 0)
                    self.converged_at[self.idx[first]] = it
                if stop.at_convergence and conv.any():
                    self._end(np.flatnonzero(conv), "converged", it)
                    going &= ~conv
                    ended |= conv
            if it == self.n_max:
                self._end(np.flatnonzero(going), "max_iterations", it)
                ended |= going
                going[:] = False
            if self.trace:
                self.n[self.idx[ended]] += 1
            if not going.any():
                self._drop(going)
                break
            if not going.all():
                if needL is not None:
                    keep = np.flatnonzero(going[needL])
                    terms = [ev.select_terms(tm, keep) for (ev, _, _), tm in zip(self.parts, terms)]
                    needL = needL[going]
                e, s = e[:, going], s[:, going]
            self._drop(going)
            T = self._control(e, s, terms, needL, t_task, it)
            if self.idx.size == 0:
                break
            if self.sec is not None:
                self.X += T * dt  # the integral the secondary task reads (as TaskFunction.commit)
            mTdt = np.ascontiguousarray(T.T) * -dt  # -T dt (6 x M): exp(T dt)^-1 = exp(-T dt)
            self.P = batch_lie.compose(batch_lie.exp_rows(mTdt), self.P)
            t_plant += dt
            t_task += dt
        for r in range(self.N):
            if self.status[r] == "max_iterations" and self.final_en[r] ** 2 < thr:
                self.status[r] = "converged"
        return self._result(time.perf_counter() - wall0)

    def _record(self, going: np.ndarray, all_going: bool, e, en, P) -> None:
        """This observation becomes each going row's last recorded one (row state; the results are written
        when a run ends). The previous one is kept for a row whose step then fails."""
        self._prev = (self.r_en, self.r_P, self.r_maxd2)
        t = P[:, 3]
        d2 = np.einsum("ij,ij->j", t, t)  # |cMo t|^2: the squared distance to the object origin (sqrt at the end)
        if all_going:
            self.r_en, self.r_P, self.r_maxd2 = en, P, np.maximum(self.r_maxd2, d2)
        else:
            self.r_en = np.where(going, en, self.r_en)
            self.r_P = np.where(going, P, self.r_P)
            self.r_maxd2 = np.where(going, np.maximum(self.r_maxd2, d2), self.r_maxd2)
        if self.trace:
            rows = np.flatnonzero(going)
            runs = self.idx[rows]
            n = self.n[runs]
            self.E[runs, n], self.EN[runs, n] = e[:, rows].T, en[rows]
            self.CM[runs, n] = batch_lie.pose(P[..., rows])

    def _fail(self, rows: np.ndarray, messages: list[str], it: int) -> None:
        """Rows whose L or its pseudo-inverse failed: status error, this observation not counted (as run())."""
        restored = []
        for now, before in zip((self.r_en, self.r_P, self.r_maxd2), self._prev):  # aligned by _drop
            now = now.copy()
            now[..., rows] = before[..., rows]
            restored.append(now)
        self.r_en, self.r_P, self.r_maxd2 = restored
        self._end(rows, "error", it, messages)

    def _control(self, e, s, terms, needL, t_task, it) -> np.ndarray:
        """``T_S`` (M x 6) for the rows still going: the task's control law on their stacked errors, with L at
        s_d or each row's own L (``current``, ``mean``) from their features (k x M). Rows whose L fails end in
        ``error`` and are dropped."""
        M = e.shape[1]
        E = e.T
        rows = np.flatnonzero(needL) if needL is not None else np.zeros(0, dtype=np.int64)
        errors: dict[int, str] = {}
        runs = self.idx
        if not rows.size:
            T, limited = control_law(E, self.K_d, self.r_lam, P=self.P_d, t=t_task, x=self.X, **self.law)
        else:
            L = np.empty((rows.size, self.k, 6))
            s_rows = s[:, rows].T
            for (ev, sl, _), tm in zip(self.parts, terms):
                L[:, sl], bad = ev.interaction_from_batch(s_rows[:, sl], tm)
                for j, m in bad.items():
                    errors.setdefault(int(rows[j]), f"DegenerateGeometryError: {m}")
            mean = self.mode[self.idx[rows]] == 2
            if mean.any():
                L[mean] = self.task.driving_L(L[mean], "mean")
            Lr = self.task.reduced(L)
            finite = np.isfinite(Lr).all(axis=(1, 2))
            K, P, rank, sv = pinv_and_projector_stack(np.where(finite[:, None, None], Lr, 1.0),
                                                      projector=self.sec is not None)
            for j in np.flatnonzero(finite & (rank == 0)):
                errors.setdefault(int(rows[j]), "TaskError: interaction matrix is zero: the features do not"
                                  " constrain the camera")
            cond = np.where(rank == sv.shape[1], sv[:, 0] / sv[:, -1], np.inf)
            own = runs[rows]
            self.cond_min[own] = np.minimum(self.cond_min[own], cond)
            self.cond_max[own] = np.maximum(self.cond_max[own], cond)
            T = np.empty((M, 6))
            limited = np.zeros(M, dtype=bool)
            T[rows], limited[rows] = control_law(E[rows], K, self.r_lam[rows], P=P, t=t_task, x=self.X[rows],
                                                 **self.law)
            d = np.flatnonzero(~needL)
            if d.size:
                T[d], limited[d] = control_law(E[d], self.K_d, self.r_lam[d], P=self.P_d, t=t_task, x=self.X[d],
                                               **self.law)
        if self.limits is None:
            limited = None
        if not errors:  # the usual case: every row steps
            if limited is not None:
                self.hits[runs[limited]] += 1
            if self.trace:
                self.TS[runs, self.n[runs]] = T
                if limited is not None:
                    self.LIM[runs, self.n[runs]] = limited
                self.n[runs] += 1
            return T
        ok = np.ones(M, dtype=bool)
        bad_rows = np.fromiter(errors, dtype=np.int64)
        self._fail(bad_rows, list(errors.values()), it)
        ok[bad_rows] = False
        if limited is not None:
            self.hits[runs[ok & limited]] += 1
        if self.trace:
            g = runs[ok]
            self.TS[g, self.n[g]] = T[ok]
            if limited is not None:
                self.LIM[g, self.n[g]] = limited[ok]
            self.n[g] += 1
        self._drop(ok)
        return T[ok]

    def _result(self, wall: float) -> BatchResult:
        stepped = (self.mode == 0) & (self.iterations > 0)  # the desired L drove at least one step
        self.cond_min[stepped] = np.minimum(self.cond_min[stepped], self.cond_d)
        self.cond_max[stepped] = np.maximum(self.cond_max[stepped], self.cond_d)
        traces = None
        if self.trace:
            traces = []
            for r in range(self.N):
                n = int(self.n[r])
                traces.append({"error": self.E[r, :n], "error_norm": self.EN[r, :n], "T_S": self.TS[r, :n],
                               "cMo": self.CM[r, :n], "limited": self.LIM[r, :n]})
        return BatchResult(
            status=self.status, message=self.message, iterations=self.iterations, converged_at=self.converged_at,
            final_error_norm=self.final_en, final_cMo=self.final_cMo, cond_min=self.cond_min,
            cond_max=self.cond_max, max_distance=self.max_dist, limit_hits=self.hits,
            pose_verdict=scenario_pose_verdicts(self.sc, self.final_cMo), lam=self.lam,
            interaction=[MODES[m] for m in self.mode],
            seed=self.seed, noise_px=self.noise, traces=traces, run_iterations=int(self.cost), wall_time=wall,
        )

