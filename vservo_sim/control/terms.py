"""3D terms estimated on-line (Eq. 43: "its 3D terms ... estimated on-line, using for example structure from
known motion techniques [4]"), for a ``current`` or ``mean`` interaction matrix.

For a static target ``s_dot = L(s, theta) T_S`` (Eq. 3 with ``T_T = 0``), and ``L`` is *affine* in the 3D
terms ``theta`` a feature's L needs:

- a point (Eq. 5): ``theta = 1/z``; ``s_dot = theta A(s) v + B(s) omega``;
- a cylinder (Eq. 22): ``theta = pi``, the plane ``pi . x = 1`` of its limbs (``pi = x0 / A^2``): every lambda of
  Eq. 9 is linear in ``pi`` (:func:`~vservo_sim.features.cylinder.limb_plane_interaction`).

So ``s_dot = H(s, T_S) theta + L(s, 0) T_S`` with ``H = [L(s, e_j) - L(s, 0)] T_S``: a linear measurement of
``theta`` from the measured feature motion and the camera's known twist. Each period, from the observation
``s_{k-1}``, the twist ``T_S`` applied over the period and the observation ``s_k``:

1. predict ``theta`` half a period with its own motion under ``T_S`` (:meth:`TermsFilter.rate`);
2. correct it (a Kalman update) with ``y = (s_k - s_{k-1}) / dt - L(s_m, 0) T_S = H(s_m, T_S) theta``, at the
   midpoint ``s_m`` (second order in ``dt``); when the translation's image motion ``|H theta|`` is below
   :data:`MIN_FLOW` (a pure rotation, or too little translation to tell a depth from the noise) there is no
   update: the estimate keeps its prediction;
3. predict the other half period.

This is a Kalman filter on inverse depth from known camera motion, as in L. Matthies, T. Kanade, R. Szeliski,
"Kalman filter-based algorithms for estimating depth from image sequences", IJCV 3(3), 1989, applied to each
feature's own interaction matrix (the structure-from-known-motion of the paper's [4], F. Chaumette, S. Boukir,
ICPR 1992, which estimates the 3D parameters of points, lines and cylinders from the same relation). The
filter sees only the measured ``s`` and the twist; the ground truth gives the initial guess (the scene scaled
by ``terms_guess``, which has the same image) and the accuracy reported beside each estimate.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..features import Cylinder, Feature, FeatureSet, Point
from ..features.cylinder import cylinder_from_limb_plane, limb_plane_interaction
from ..features.point import points_interaction
from ..geometry import skew

__all__ = [
    "MIN_FLOW", "TermsFilter", "InverseDepth", "LimbPlane", "OnlineTerms", "estimable", "terms_filter", "scaled_terms",
]

#: The smallest image motion due to the translation, ``|H theta|`` (normalized image units per second), that
#: updates an estimate: below it (a pure rotation, a camera nearly at rest) the motion does not reveal ``theta``
#: above the extraction's noise and the twist's errors, and an update would only let them drift the estimate.
MIN_FLOW = 5e-3
#: Standard deviation of a measured feature rate ``(s_k - s_{k-1}) / dt`` (normalized units / s): about 0.1 px
#: at 300 px focal length over 40 ms.
FLOW_SIGMA = 1e-2
#: Random walk of the estimate, relative to its value, per square root of a second.
DRIFT = 0.02
#: The initial guess's standard deviation, relative to its value (a guess may be off by its own size).
GUESS_SIGMA = 1.0
#: The smallest inverse depth (1/m) a point's estimate keeps (1 km).
MIN_INVERSE_DEPTH = 1e-3


class TermsFilter(ABC):
    """A Kalman filter on the ``d`` parameters ``theta`` in which one feature's L is affine."""

    #: The names of the values :meth:`values_of` reports, after the feature's label.
    value_names: tuple[str, ...] = ()

    def __init__(self, theta0: np.ndarray) -> None:
        self.theta = np.array(theta0, dtype=float)
        s0 = GUESS_SIGMA * max(float(np.linalg.norm(self.theta)), 1e-6)
        self.P = np.eye(self.theta.size) * s0 * s0
        self.updates = 0  #: periods with an update
        self.skipped = 0  #: periods without one (unobservable)

    @abstractmethod
    def L(self, s: np.ndarray, theta: np.ndarray | None) -> np.ndarray:
        """The feature's L at ``s`` for ``theta`` (None: ``theta = 0``, the part that does not depend on it)."""

    @abstractmethod
    def rate(self, theta: np.ndarray, s: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``d theta / dt`` under the camera twist ``T`` at ``s``, and its Jacobian in ``theta`` (d x d)."""

    @classmethod
    @abstractmethod
    def start(cls, guess: dict[str, Any]) -> TermsFilter:
        """The filter started from ``guess``, a terms dict of the feature (its ``Feature.terms``)."""

    @abstractmethod
    def terms(self, s: np.ndarray) -> dict[str, Any]:
        """The terms of ``Feature.interaction_from`` from ``s`` and the estimate."""

    @staticmethod
    @abstractmethod
    def values_of(terms: dict[str, Any]) -> list[float]:
        """The reported values (:attr:`value_names`) of a terms dict (the estimate's or the ground truth's)."""

    @staticmethod
    @abstractmethod
    def relative_error(est: Sequence[float], true: Sequence[float]) -> float:
        """One figure of the estimate's error, relative to the true distances."""

    def H(self, s: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(H, b)`` with ``s_dot = H theta + b`` under the twist ``T`` at ``s``."""
        b = self.L(s, None) @ T
        cols = [self.L(s, e) @ T - b for e in np.eye(self.theta.size)]
        return np.stack(cols, axis=1), b

    def predict(self, s: np.ndarray, T: np.ndarray, h: float) -> None:
        """Advance ``theta`` by ``h`` seconds under ``T`` (Euler, with the covariance)."""
        f, F = self.rate(self.theta, s, T)
        self.theta = self.theta + h * f
        Phi = np.eye(self.theta.size) + h * F
        q = (DRIFT * float(np.linalg.norm(self.theta))) ** 2 * h
        self.P = Phi @ self.P @ Phi.T + q * np.eye(self.theta.size)
        self._bound()

    def correct(self, s: np.ndarray, s_dot: np.ndarray, T: np.ndarray) -> bool:
        """A Kalman update from a measured ``s_dot`` at ``s`` under ``T``; False (no update) when the translation's
        image motion ``|H theta|`` is below :data:`MIN_FLOW` (the motion does not reveal ``theta``)."""
        H, b = self.H(s, T)
        if not float(np.linalg.norm(H @ self.theta)) >= MIN_FLOW:
            self.skipped += 1
            return False
        y = s_dot - b
        S = H @ self.P @ H.T + FLOW_SIGMA**2 * np.eye(H.shape[0])
        K = np.linalg.solve(S, H @ self.P).T
        self.theta = self.theta + K @ (y - H @ self.theta)
        self.P = (np.eye(self.theta.size) - K @ H) @ self.P
        self.P = 0.5 * (self.P + self.P.T)
        self.updates += 1
        self._bound()
        return True

    def step(self, s_prev: np.ndarray, s: np.ndarray, T: np.ndarray, dt: float, e_s: np.ndarray) -> bool:
        """One period from ``s_prev`` to ``s`` under ``T`` (steps 1-3 of the module's docstring); ``e_s`` is
        ``s - s_prev`` with the angles wrapped. Returns whether it updated."""
        s_m = s_prev + 0.5 * e_s
        self.predict(s_prev, T, 0.5 * dt)
        done = self.correct(s_m, e_s / dt, T)
        self.predict(s, T, 0.5 * dt)
        return done

    @abstractmethod
    def _bound(self) -> None:
        """Keep the estimate where the feature has an L."""


class InverseDepth(TermsFilter):
    """A point's ``theta = 1/z`` (Eq. 5); ``d(1/z)/dt = vz / z^2 + (wx Y - wy X) / z`` for a static point."""

    value_names = ("z",)

    def L(self, s: np.ndarray, theta: np.ndarray | None) -> np.ndarray:
        return points_interaction(s, (math.inf if theta is None or theta[0] == 0.0 else 1.0 / theta[0],))

    def rate(self, theta: np.ndarray, s: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        X, Y = float(s[0]), float(s[1])
        r, vz, w = float(theta[0]), float(T[2]), float(T[3]) * Y - float(T[4]) * X
        return np.array([r * r * vz + r * w]), np.array([[2.0 * r * vz + w]])

    @classmethod
    def start(cls, guess: dict[str, Any]) -> InverseDepth:
        return cls(np.array([1.0 / float(guess["z"])]))

    def terms(self, s: np.ndarray) -> dict[str, Any]:
        return {"z": 1.0 / float(self.theta[0])}

    @staticmethod
    def values_of(terms: dict[str, Any]) -> list[float]:
        return [float(terms["z"])]

    @staticmethod
    def relative_error(est: Sequence[float], true: Sequence[float]) -> float:
        return abs(est[0] - true[0]) / abs(true[0])

    def _bound(self) -> None:
        self.theta[0] = max(float(self.theta[0]), MIN_INVERSE_DEPTH)


class LimbPlane(TermsFilter):
    """A cylinder's limb plane ``pi = x0 / A^2`` (Eq. 22); for a static cylinder ``x0_dot = -P v - omega x x0``
    (``P = I - u u^T``) and ``(A^2)_dot = -2 x0 . v``, so ``pi_dot = -P v / A^2 - omega x pi + 2 pi (pi . v)``,
    with ``u`` and ``A`` from the limb lines and ``pi``
    (:func:`~vservo_sim.features.cylinder.cylinder_from_limb_plane`)."""

    value_names = ("x0_x", "x0_y", "x0_z", "radius")

    def L(self, s: np.ndarray, theta: np.ndarray | None) -> np.ndarray:
        return limb_plane_interaction(s, (0.0, 0.0, 0.0) if theta is None else theta)

    def rate(self, theta: np.ndarray, s: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v, W = T[:3], skew(T[3:])
        x0, _, u = cylinder_from_limb_plane(s, theta)
        A2 = math.sqrt(float(x0 @ x0) / float(theta @ theta))  # x0 = A^2 pi
        pv = float(theta @ v)
        f = (u * float(u @ v) - v) / A2 - W @ theta + 2.0 * pv * theta
        F = -W + 2.0 * (pv * np.eye(3) + np.outer(theta, v))  # A^2's dependence on pi left out (small)
        return f, F

    @classmethod
    def start(cls, guess: dict[str, Any]) -> LimbPlane:
        x0 = np.asarray(guess["x0"], dtype=float)
        return cls(x0 / (float(x0 @ x0) - float(guess["radius"]) ** 2))

    def terms(self, s: np.ndarray) -> dict[str, Any]:
        x0, r, _ = cylinder_from_limb_plane(s, self.theta)
        return {"x0": tuple(float(c) for c in x0), "radius": r}

    @staticmethod
    def values_of(terms: dict[str, Any]) -> list[float]:
        return [*(float(c) for c in terms["x0"]), float(terms["radius"])]

    def _bound(self) -> None:
        n = float(np.linalg.norm(self.theta))
        if n < MIN_INVERSE_DEPTH:  # a plane at infinity has no cylinder: keep its direction at 1 km
            self.theta = self.theta * (MIN_INVERSE_DEPTH / max(n, 1e-300))

    @staticmethod
    def relative_error(est: Sequence[float], true: Sequence[float]) -> float:
        e, t = np.asarray(est, dtype=float), np.asarray(true, dtype=float)
        return max(float(np.linalg.norm(e[:3] - t[:3]) / np.linalg.norm(t[:3])), abs(e[3] - t[3]) / t[3])


#: The filter of each feature type whose 3D terms are estimated.
_FILTERS: dict[type, type[TermsFilter]] = {Point: InverseDepth, Cylinder: LimbPlane}


def estimable(feature: Feature) -> bool:
    """Whether :func:`terms_filter` has an estimator for this feature's 3D terms (points and cylinders)."""
    return type(feature) in _FILTERS


def terms_filter(feature: Feature, guess: dict[str, Any]) -> TermsFilter:
    """The filter of one feature, started from the terms ``guess`` (a terms dict of the feature)."""
    return _filter_type(feature).start(guess)


def scaled_terms(feature: Feature, terms: dict[str, Any], factor: float) -> dict[str, Any]:
    """The terms of the scene scaled by ``factor`` about the optical centre (the same image): the initial guess
    ``terms_guess`` makes from the true terms at the start."""
    if type(feature) is Point:
        return {"z": factor * float(terms["z"])}
    return {"x0": tuple(factor * float(c) for c in terms["x0"]), "radius": factor * float(terms["radius"])}


class OnlineTerms:
    """The 3D terms of a feature set estimated over a run: one :class:`TermsFilter` per feature.

    Args:
        features: the task's features (points and cylinders only: :func:`estimable`).
        dt: the control period (s).
        guess: the initial guess, a factor on the true terms at the first observation (1.5: every distance
            50 % too long).
    """

    def __init__(self, features: FeatureSet, dt: float, guess: float) -> None:
        self.features, self.dt, self.guess = features, float(dt), float(guess)
        self.labels = [
            f"{f.kind}{k}.{n}" for k, f in enumerate(features.features) for n in _filter_type(f).value_names
        ]
        self.filters: list[TermsFilter] | None = None
        self.s_prev: np.ndarray | None = None
        self.T_prev: np.ndarray | None = None

    def reset(self) -> None:
        self.filters = self.s_prev = self.T_prev = None

    def observe(self, s: np.ndarray, true_terms: Sequence[dict[str, Any]] | None) -> list[dict[str, Any]]:
        """The terms for L at the observation ``s``, after updating every filter with the motion since the last
        one. ``true_terms`` (ground truth) are read only at the first observation, for the initial guess."""
        s = np.asarray(s, dtype=float)
        fs = self.features
        if self.filters is None:
            if true_terms is None:
                raise ValueError("terms = 'estimated' needs the true terms at the start for its guess")
            self.filters = [
                terms_filter(f, scaled_terms(f, t, self.guess))
                for f, sl, t in zip(fs.features, fs.slices, true_terms)
            ]
        elif self.T_prev is not None and self.s_prev is not None:
            e = fs.error(s, self.s_prev)
            for flt, sl in zip(self.filters, fs.slices):
                flt.step(self.s_prev[sl], s[sl], self.T_prev, self.dt, e[sl])
        self.s_prev, self.T_prev = s, None
        return [flt.terms(s[sl]) for flt, sl in zip(self.filters, fs.slices)]

    def moved(self, T_applied: np.ndarray) -> None:
        """The twist the camera was given after the last observation (its next observation's motion)."""
        self.T_prev = np.asarray(T_applied, dtype=float)

    def values_of(self, terms: Sequence[dict[str, Any]]) -> list[float]:
        """The reported values (:attr:`labels`) of a list of terms, one dict per feature."""
        out: list[float] = []
        for f, t in zip(self.features.features, terms):
            out += _filter_type(f).values_of(t)
        return out

    def errors(self, est: Sequence[float], true: Sequence[float]) -> dict[str, float]:
        """Per feature, the estimate's relative error (:meth:`TermsFilter.relative_error`)."""
        out, i = {}, 0
        for k, f in enumerate(self.features.features):
            cls = _filter_type(f)
            n = len(cls.value_names)
            out[f"{f.kind}{k}"] = cls.relative_error(est[i : i + n], true[i : i + n])
            i += n
        return out

    def counts(self) -> dict[str, int]:
        """``updates``: the fewest periods any feature's filter was updated in; ``skipped``: the most periods
        any went without an update (its motion did not reveal its terms)."""
        fl = self.filters or []
        return {"updates": min((f.updates for f in fl), default=0), "skipped": max((f.skipped for f in fl), default=0)}


def _filter_type(feature: Feature) -> type[TermsFilter]:
    cls = _FILTERS.get(type(feature))
    if cls is not None:
        return cls
    raise ValueError(f"no on-line estimator of the 3D terms of a {feature.kind} (points and cylinders have one)")
