"""Pose features: position-based servoing (PBVS) as a feature type of the task function (§4).

``s = (t, theta u)``, 6 components, with the rotation always ``theta u`` of ``c*Rc`` (the camera's rotation
relative to its desired pose ``c*``) and the translation either

- ``translation = "camera"``: ``c*tc``, the camera's position in its desired frame (``s_d = 0``);
- ``translation = "object"``: ``ctO``, the object's origin in the camera frame (``s_d = c*tO``).

Their interaction matrices (Chaumette & Hutchinson, "Visual servo control, Part I", IEEE RAM 2006, §V-A,
Eqs. 24-27; ViSP ``vpFeatureTranslation`` (``cdMc`` / ``cMo``) and ``vpFeatureThetaU`` (``cdRc``)), with ``L``'s
columns the camera twist ``(v, omega)`` in its own frame as everywhere here:

.. math::
    L_{c^*t_c} = [\\,{}^{c^*}R_c \\;\\; 0\\,], \\qquad
    L_{{}^ct_O} = [\\,-I_3 \\;\\; [{}^ct_O]_\\times\\,], \\qquad
    L_{\\theta u} = [\\,0 \\;\\; I_3 - \\tfrac{\\theta}{2}[u]_\\times
        + (1 - \\tfrac{\\mathrm{sinc}\\,\\theta}{\\mathrm{sinc}^2(\\theta/2)})[u]_\\times^2\\,].

Both are functions of ``s`` alone (``c*Rc = exp(theta u)``): no 3D terms. The pose is relative to the desired
pose, which the feature takes from :meth:`FeatureSet.set_desired_pose` (:meth:`Feature.at_desired_pose`).

Where the pose comes from: the image. The image measures the target's points (:class:`ModelPoints`, the
:meth:`Feature.measured` of a pose feature), and :meth:`PoseFeature.from_measured` estimates ``cMo`` from them
(:func:`pose_from_points`: a linear start, then Gauss-Newton on the reprojection error with Eq. 5, the
"virtual visual servoing" pose estimate). So a calibration error or pixel noise acts on the pose as on a real
PBVS: :class:`~vservo_sim.pinhole.calibration.CameraBelief` perturbs the measured points of an
:attr:`Feature.estimated` feature, then the pose is estimated from them. On the ideal camera without
perturbations the pose is exact; on the rendered robots it is the estimate from the tracked points.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
import pinocchio as pin
from pydantic import Field

from ..geometry import as_matrix, exp_twist, inverse, skew, thetau
from ..values import Vec3
from .base import DegenerateGeometryError, Feature
from .point import MIN_DEPTH, points_interaction
from .shapes import ImagePoint, ImageShape, Solid, SolidPoint, xyz
from .target import TargetModel

__all__ = ["ModelPoints", "PoseFeature", "estimated_noise_sigma", "pose_from_points", "thetau_interaction"]

#: Gauss-Newton iterations of :func:`pose_from_points` at most, and the step (twist norm) that ends them.
PNP_ITERATIONS, PNP_STEP = 50, 1e-12


def thetau_interaction(tu: np.ndarray) -> np.ndarray:
    """``L_w`` (3 x 3) with ``d(theta u)/dt = L_w omega`` for ``theta u`` of ``c*Rc`` and the camera's rotation
    velocity ``omega`` in its own frame (Chaumette & Hutchinson 2006, Eq. 27, with the sign this module's
    docstring gives)."""
    tu = np.asarray(tu, dtype=float).reshape(3)
    theta = float(np.linalg.norm(tu))
    if theta < 1e-12:
        return np.eye(3)
    ux = skew(tu / theta)
    sinc = math.sin(theta) / theta
    sinc_half = math.sin(theta / 2) / (theta / 2)
    return np.eye(3) + 0.5 * theta * ux + (1.0 - sinc / sinc_half**2) * (ux @ ux)


class ModelPoints(Feature):
    """The target's points seen as one feature, ``s = (X_1, Y_1, ..., X_n, Y_n)`` (Eq. 4): what the image
    measures for a feature estimated from the pose (:class:`PoseFeature`, the 2½-D set)."""

    kind: ClassVar[str] = "model_points"
    dims: ClassVar[tuple[int, ...]] = ()

    def __init__(self, points) -> None:
        self.xyz = np.asarray(points, dtype=float).reshape(-1, 3).T  # 3 x n
        n = self.xyz.shape[1]
        if n < 4:
            raise ValueError(f"a pose from the image needs at least 4 points, got {n}")
        self.labels = tuple(f"{c}{i}" for i in range(n) for c in "XY")  # type: ignore[misc]
        self.angles = (False,) * (2 * n)  # type: ignore[misc]
        self.dims = (1,) * (2 * n)  # type: ignore[misc]

    def camera_points(self, cMo: np.ndarray) -> np.ndarray:
        M = as_matrix(cMo)
        return M[:3, :3] @ self.xyz + M[:3, 3:4]

    def project(self, cMo: np.ndarray) -> np.ndarray:
        c = self.camera_points(cMo)
        if not c[2].min() > MIN_DEPTH:
            j = int(np.argmin(c[2]))
            raise DegenerateGeometryError(
                f"point {self.xyz[:, j].tolist()} has depth z={c[2, j]:g} m: it is on or behind the image plane"
            )
        return (c[:2] / c[2]).T.reshape(-1)

    def terms(self, cMo: np.ndarray) -> dict[str, Any]:
        return {"z": self.camera_points(cMo)[2]}

    def interaction_from(self, s: np.ndarray, *, z) -> np.ndarray:
        """Eq. 5 for each point."""
        return points_interaction(s, list(np.asarray(z, dtype=float)))

    def shift_principal_point(self, s: np.ndarray, dX: float, dY: float) -> np.ndarray:
        out = np.array(s, dtype=float)
        out[0::2] -= dX
        out[1::2] -= dY
        return out

    def image_shapes(self, s: np.ndarray) -> list[ImageShape]:
        return [ImagePoint(float(x), float(y)) for x, y in np.asarray(s, dtype=float).reshape(-1, 2)]

    def solids(self) -> list[Solid]:
        return [SolidPoint(xyz(p)) for p in self.xyz.T]

    def describe(self) -> str:
        return f"{self.xyz.shape[1]} model points"


def _orthonormal(R: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(R)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def _linear_pose(P: np.ndarray, s: np.ndarray) -> np.ndarray:
    """A first ``cMo`` from the points ``P`` (3 x n) and their images ``s`` (2n): the plane's homography (DLT)
    for coplanar points, else the 3 x 4 projection (DLT, 6 points or more)."""
    n = P.shape[1]
    X, Y = s[0::2], s[1::2]
    c = P.mean(axis=1, keepdims=True)
    _, sv, Vt = np.linalg.svd((P - c).T, full_matrices=True)
    if sv[2] <= 1e-9 * sv[0]:  # coplanar: the plane frame p, p = V (o - c)
        Vt = Vt * np.array([[1.0], [1.0], [np.linalg.det(Vt)]])  # a rotation
        ab = (Vt @ (P - c))[:2]
        A = np.zeros((2 * n, 9))
        one = np.ones(n)
        h = np.stack([ab[0], ab[1], one], axis=1)
        A[0::2, 0:3], A[0::2, 6:9] = h, -X[:, None] * h
        A[1::2, 3:6], A[1::2, 6:9] = h, -Y[:, None] * h
        H = np.linalg.svd(A)[2][-1].reshape(3, 3)
        lam = 2.0 / (np.linalg.norm(H[:, 0]) + np.linalg.norm(H[:, 1]))
        if H[2, 2] * lam < 0:  # the plane's origin in front of the camera
            lam = -lam
        r1, r2, t = lam * H[:, 0], lam * H[:, 1], lam * H[:, 2]
        cMp = np.eye(4)
        cMp[:3, :3] = _orthonormal(np.stack([r1, r2, np.cross(r1, r2)], axis=1))
        cMp[:3, 3] = t
        pMo = np.eye(4)
        pMo[:3, :3], pMo[:3, 3] = Vt, -(Vt @ c).ravel()
        return cMp @ pMo
    if n < 6:
        raise DegenerateGeometryError(f"a pose from {n} non-coplanar points needs 6 or more of them")
    hP = np.vstack([P, np.ones(n)]).T
    A = np.zeros((2 * n, 12))
    A[0::2, 0:4], A[0::2, 8:12] = hP, -X[:, None] * hP
    A[1::2, 4:8], A[1::2, 8:12] = hP, -Y[:, None] * hP
    M = np.linalg.svd(A)[2][-1].reshape(3, 4)
    lam = 1.0 / np.cbrt(np.linalg.det(M[:, :3]))
    M = lam * M
    cMo = np.eye(4)
    cMo[:3, :3], cMo[:3, 3] = _orthonormal(M[:, :3]), M[:, 3]
    return cMo


def pose_from_points(model: ModelPoints, s: np.ndarray, prior: np.ndarray | None = None) -> np.ndarray:
    """The pose ``cMo`` whose projection of ``model``'s points is closest to the measured ``s`` (2n): from
    ``prior`` or :func:`_linear_pose`, Gauss-Newton steps ``T = -L^+ (s(cMo) - s)``, ``cMo <- exp(T)^-1 cMo``
    (Eq. 5's ``L``, the pose estimate by virtual visual servoing; exact for exact ``s``).

    Raises:
        DegenerateGeometryError: ``s`` is not finite, or no pose puts the points in front of the camera.
    """
    s = np.asarray(s, dtype=float).reshape(-1)
    if s.shape != (model.size,) or not np.all(np.isfinite(s)):
        raise DegenerateGeometryError(f"no pose from the image points {s.tolist()}")
    cMo = _linear_pose(model.xyz, s) if prior is None else as_matrix(prior).copy()
    for _ in range(PNP_ITERATIONS):
        c = model.camera_points(cMo)
        if not c[2].min() > MIN_DEPTH:
            raise DegenerateGeometryError("the pose estimate puts a point behind the camera")
        s_hat = (c[:2] / c[2]).T.reshape(-1)
        L = points_interaction(s_hat, c[2].tolist())
        T = -np.linalg.lstsq(L, s_hat - s, rcond=None)[0]
        cMo = inverse(exp_twist(T)) @ cMo
        if np.linalg.norm(T) < PNP_STEP:
            break
    return cMo


def estimated_noise_sigma(f: Feature, s: np.ndarray, sigma) -> np.ndarray:
    """First order, for a feature estimated from the pose (``f.pose_of``, ``f.model``): ``sigma`` on each point's
    ``(X, Y)`` gives the twist covariance ``sigma^2 (L_p^T L_p)^-1`` (``L_p``: Eq. 5 of the points), then
    ``L cov L^T`` on ``s``; its diagonal (the correlations are left out, as for every type). ``s``: one value
    or N rows, ``sigma`` one or one per row."""
    s = np.asarray(s, dtype=float)
    rows = np.atleast_2d(s)
    sig = np.broadcast_to(np.asarray(sigma, dtype=float).reshape(-1, 1), (rows.shape[0], 1))
    out = np.empty(rows.shape)
    for i, (row, si) in enumerate(zip(rows, sig[:, 0])):
        Lp = f.model.interaction(f.pose_of(row))
        Ls = f.interaction_from(row)
        out[i] = si * np.sqrt(np.clip(np.diag(Ls @ np.linalg.inv(Lp.T @ Lp) @ Ls.T), 0.0, None))
    return out.reshape(s.shape)


class FromModelPoints(Feature):
    """A feature estimated from the image of the target's points (``self.model``, :class:`ModelPoints`): what the
    image measures, draws and checks in view is the points; a calibration error acts through them. Subclasses give
    ``pose_of(s)`` (the pose ``s`` stands for) and ``from_measured`` (the estimate from measured points)."""

    estimated: ClassVar[bool] = True
    model: ModelPoints

    @abstractmethod
    def pose_of(self, s: np.ndarray) -> np.ndarray:
        """The pose ``cMo`` that ``s`` stands for."""

    @abstractmethod
    def from_measured(self, s_m: np.ndarray) -> np.ndarray:
        """``s`` estimated from the measured points ``s_m``."""

    def shift_principal_point(self, s: np.ndarray, dX: float, dY: float) -> np.ndarray:
        """The feature as estimated from the points shifted by ``(dX, dY)``."""
        m = self.model
        return self.from_measured(m.shift_principal_point(m.project(self.pose_of(s)), dX, dY))

    def image_shapes(self, s: np.ndarray) -> list[ImageShape]:
        return self.model.image_shapes(self.to_measured(s))

    def solids(self) -> list[Solid]:
        return self.model.solids()

    def measured(self) -> Feature:
        return self.model

    def to_measured(self, s: np.ndarray, prior: np.ndarray | None = None) -> np.ndarray:
        return self.model.project(self.pose_of(s))


class PoseFeature(FromModelPoints):
    """``s = (t, theta u(c*Rc))``, ``t = c*tc`` (``translation="camera"``) or ``ctO`` (``"object"``), estimated
    from the image of ``points`` (the module docstring gives the forms)."""

    kind: ClassVar[str] = "pose"
    labels: ClassVar[tuple[str, ...]] = ("tx", "ty", "tz", "tux", "tuy", "tuz")
    angles: ClassVar[tuple[bool, ...]] = (False, False, False, True, True, True)
    dims: ClassVar[tuple[int, ...]] = (1, 1, 1, 0, 0, 0)

    def __init__(self, points, translation: str = "camera") -> None:
        if translation not in ("camera", "object"):
            raise ValueError(f'translation must be "camera" (c*tc) or "object" (ctO), got {translation!r}')
        self.model = ModelPoints(points)
        self.translation = translation
        self.cdMo: np.ndarray | None = None

    def at_desired_pose(self, cdMo: np.ndarray) -> None:
        self.cdMo = as_matrix(cdMo).copy()

    def _desired(self) -> np.ndarray:
        if self.cdMo is None:
            raise DegenerateGeometryError("a pose feature is relative to the desired pose: give it as cMo")
        return self.cdMo

    def project(self, cMo: np.ndarray) -> np.ndarray:
        cMo = as_matrix(cMo)
        cdMc = self._desired() @ inverse(cMo)
        t = cdMc[:3, 3] if self.translation == "camera" else cMo[:3, 3]
        return np.concatenate([t, thetau(cdMc)])

    def pose_of(self, s: np.ndarray) -> np.ndarray:
        """The pose ``cMo`` that has the values ``s`` (the inverse of :meth:`project`)."""
        s = np.asarray(s, dtype=float)
        cdMo = self._desired()
        cMcd = np.eye(4)
        cMcd[:3, :3] = np.array(pin.exp3(s[3:6])).T
        if self.translation == "camera":
            cMcd[:3, 3] = -cMcd[:3, :3] @ s[:3]
            return cMcd @ cdMo
        cMo = cMcd @ cdMo
        cMo[:3, 3] = s[:3]
        return cMo

    def terms(self, cMo: np.ndarray) -> dict[str, Any]:
        """None (``L`` is a function of ``s``); raises without a desired pose, as :meth:`project` would."""
        self._desired()
        return {}

    def interaction_from(self, s: np.ndarray) -> np.ndarray:
        """CH2006 Eqs. 24-27 from ``s`` alone (``c*Rc = exp(theta u)``)."""
        s = np.asarray(s, dtype=float)
        L = np.zeros((6, 6))
        if self.translation == "camera":
            L[:3, :3] = pin.exp3(s[3:6])
        else:
            L[:3, :3], L[:3, 3:] = -np.eye(3), skew(s[:3])
        L[3:, 3:] = thetau_interaction(s[3:6])
        return L

    def from_measured(self, s_m: np.ndarray) -> np.ndarray:
        """The pose estimated from the measured points (:func:`pose_from_points`), as ``s``."""
        return self.project(pose_from_points(self.model, s_m))

    def noise_sigma(self, s: np.ndarray, sigma) -> np.ndarray:
        return estimated_noise_sigma(self, s, sigma)

    def describe(self) -> str:
        t = "c*tc" if self.translation == "camera" else "ctO"
        return f"pose ({t}, theta u of c*Rc) from {self.model.describe()}"


# -- the scenario file's target: type = "pose" --------------------------------------------------------------


class PoseTarget(TargetModel):
    type: Literal["pose"]
    points: Annotated[list[Vec3], Field(min_length=4, max_length=1000)] = Field(
        description="the target's points in the object frame (m), [[x, y, z], ...]: the image measures them and the "
        "pose is estimated from them (4 or more coplanar, or 6 or more)"
    )
    translation: Literal["camera", "object"] = Field(
        default="camera", description='"camera": c*tc (the camera in its desired frame); "object": ctO'
    )

    def build(self) -> list[Feature]:
        return [PoseFeature(np.asarray(self.points), self.translation)]
