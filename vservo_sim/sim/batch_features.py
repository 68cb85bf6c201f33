"""Projections, 3D terms, interaction matrices and field-of-view tests for N camera poses at once.

One evaluator per feature of a :class:`~vservo_sim.features.FeatureSet`, chosen by the feature's class:

- :class:`Point` (Eqs. 4-5; consecutive points as one group), :class:`Line` (Eqs. 7-9) and :class:`Cylinder`
  (Eqs. 20-22) are vectorised with numpy over the N poses, with the arithmetic of their scalar code (same
  formulas, same degenerate cases);
- any other feature (segment, circle, sphere, a selection, ...) is evaluated pose by pose with its own
  ``project`` / ``terms`` / ``interaction_from``, so that a batch accepts every feature, exactly.

Each evaluator answers for N poses ``cMo`` given as their rows ``P`` (3 x 4 x N, see :mod:`.batch_lie`):
``project -> (s, lost)``, ``s`` by rows (size x N), with ``lost`` a dict ``{run: message}`` of the poses where
the feature has no image
(as :class:`DegenerateGeometryError` says in the single run); ``terms -> (terms, lost)`` (an array, or a list
for the per-pose ones); ``interaction(s, terms) -> (L, errors)`` (N x k x 6) from observed features (N x k)
and true terms, ``errors`` the poses where the feature's L raised; ``out_of_view(fov, s) -> {run: message}``
(``s`` N x k) the poses
where the feature left the image, with the reason that :class:`FieldOfView` gives.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..features import Cylinder, DegenerateGeometryError, Feature, Line, Point
from ..features.line import MIN_DISTANCE, MIN_IMAGE_SLOPE
from ..features.point import MIN_DEPTH
from ..pinhole.visibility import FieldOfView

__all__ = ["evaluators", "PointsBatch", "LineBatch", "CylinderBatch", "PerPose"]


def _apply(hT: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``[R_m | t_m] @ h`` for N poses given as rows (3 x 4 x N) and homogeneous columns ``h`` given as the rows
    of ``hT`` (n x 4; last entry 1 for a point, 0 for a direction): entry ``(i, p, m)`` (3 x n x N) is coordinate
    i of column p at pose m. Three products ``hT @ P[i]``, one per coordinate, over all poses at once."""
    return hT @ P


def _point_and_direction(hT: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A point ``R p + t`` and a direction ``R u`` in the camera frame for N poses (N x 3 each), with ``hT``
    ``[[p, 1], [u, 0]]``."""
    pu = _apply(hT, P)
    return pu[:, 0].T, pu[:, 1].T


def _pu_rows(point: np.ndarray, direction: np.ndarray) -> np.ndarray:
    return np.array([[*point, 1.0], [*direction, 0.0]])


def _lines_from_normals(n: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rho, theta)`` of Eq. 8 for N interpretation-plane normals (N x 3), and where they are degenerate."""
    a, b, c = n[:, 0], n[:, 1], n[:, 2]
    k = np.hypot(a, b)
    bad = ~(k > MIN_IMAGE_SLOPE * np.sqrt(k * k + c * c))
    theta = np.arctan2(b, a)
    theta[theta == -np.pi] = np.pi
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = -c / k
    return rho, theta, bad


def _line_rows(rho: np.ndarray, theta: np.ndarray, lr: np.ndarray, lt: np.ndarray) -> np.ndarray:
    """Eq. 9 for N lines: (N x 2 x 6)."""
    ct, st = np.cos(theta), np.sin(theta)
    r2 = 1.0 + rho * rho
    L = np.empty((rho.size, 2, 6))
    L[:, 0, 0], L[:, 0, 1], L[:, 0, 2] = lr * ct, lr * st, -lr * rho
    L[:, 0, 3], L[:, 0, 4], L[:, 0, 5] = r2 * st, -r2 * ct, 0.0
    L[:, 1, 0], L[:, 1, 1], L[:, 1, 2] = lt * ct, lt * st, -lt * rho
    L[:, 1, 3], L[:, 1, 4], L[:, 1, 5] = -rho * ct, -rho * st, -1.0
    return L


def _lambdas(rho: np.ndarray, theta: np.ndarray, plane: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 9's ``(lambda_rho, lambda_theta)`` for N lines and their second planes (N x 4)."""
    a2, b2, c2, d2 = plane[:, 0], plane[:, 1], plane[:, 2], plane[:, 3]
    ct, st = np.cos(theta), np.sin(theta)
    return (a2 * rho * ct + b2 * rho * st + c2) / d2, (a2 * st - b2 * ct) / d2


def _crosses(fov: FieldOfView, rho: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """:meth:`FieldOfView.line_crosses` for N lines."""
    c, s = np.cos(theta), np.sin(theta)
    sides = np.stack([X * c + Y * s - rho for X, Y in fov.corners])
    return (sides.min(axis=0) <= 0.0) & (sides.max(axis=0) >= 0.0)


class PointsBatch:
    """Consecutive :class:`Point` features (indices ``index``): ``s = (x/z, y/z)`` each, term ``z``, Eq. 5."""

    def __init__(self, points: list[Point], index: list[int]) -> None:
        self.xyz = np.stack([p.xyz for p in points], axis=1)  # 3 x n
        h = np.vstack([self.xyz, np.ones(len(points))])  # homogeneous, 4 x n
        self.hT = np.ascontiguousarray(h.T)
        self.index = index

    def project(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        n = self.xyz.shape[1]
        c = _apply(self.hT, P)  # the points in the camera frame, by rows (3 x n x N)
        z = c[2]
        lost: dict[int, str] = {}
        if not z.min(initial=np.inf) > MIN_DEPTH:  # one reduction when every point is in front (NaN fails too)
            bad = ~(z > MIN_DEPTH)
            for i in np.flatnonzero(bad.any(axis=0)):
                j = int(np.argmax(bad[:, i]))
                lost[int(i)] = (f"point {self.xyz[:, j].tolist()} has depth z={z[j, i]:g} m: it is on or behind the"
                                " image plane")
        s = np.empty((n, 2, z.shape[1]))  # rows X_1, Y_1, X_2, ...
        if lost:
            with np.errstate(divide="ignore", invalid="ignore"):
                np.divide(c[:2], z, out=s.transpose(1, 0, 2))
        else:  # every depth beyond MIN_DEPTH: no division can fail
            np.divide(c[:2], z, out=s.transpose(1, 0, 2))
        return s.reshape(2 * n, -1), lost

    def terms(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        return (self.hT @ P[2]).T, {}  # the depths, N x n

    @staticmethod
    def select(terms: np.ndarray, idx: np.ndarray) -> np.ndarray:
        return terms[idx]

    def interaction(self, s: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        X, Y, iz = s[:, 0::2], s[:, 1::2], 1.0 / z  # z > MIN_DEPTH: checked by project at the same pose
        M, n = z.shape
        L = np.zeros((M, n, 2, 6))
        L[:, :, 0, 0], L[:, :, 0, 2], L[:, :, 0, 3], L[:, :, 0, 4], L[:, :, 0, 5] = -iz, X * iz, X * Y, -1.0 - X * X, Y
        L[:, :, 1, 1], L[:, :, 1, 2], L[:, :, 1, 3], L[:, :, 1, 4], L[:, :, 1, 5] = -iz, Y * iz, 1.0 + Y * Y, -X * Y, -X
        return L.reshape(M, 2 * n, 6), {}

    def out_of_view(self, fov: FieldOfView, s: np.ndarray) -> dict[int, str]:
        X, Y = s[:, 0::2], s[:, 1::2]
        out = ~((fov.x0 <= X) & (X <= fov.x1) & (fov.y0 <= Y) & (Y <= fov.y1))
        return {int(i): f"feature {self.index[int(np.argmax(out[i]))]} (point) left the field of view: the point is"
                " outside the image" for i in np.flatnonzero(out.any(axis=1))}


class LineBatch:
    """A :class:`Line`: ``(rho, theta)`` of the interpretation plane ``n = P x u``, terms the lambdas of Eq. 9."""

    def __init__(self, f: Line, index: int) -> None:
        self.f, self.index = f, index
        self.hT = _pu_rows(f.point, f.direction)

    def _normal(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[int, str]]:
        p, u = _point_and_direction(self.hT, P)
        n = np.cross(p, u)
        lost: dict[int, str] = {}
        for i in np.flatnonzero(~(np.sqrt(np.einsum("ij,ij->i", n, n)) > MIN_DISTANCE)):
            lost[int(i)] = "the line passes through the optical centre: its image is a point, (rho, theta) is undefined"
        for i in np.flatnonzero((np.abs(u[:, 2]) < MIN_IMAGE_SLOPE) & (p[:, 2] < 0.0)):
            lost.setdefault(int(i), f"the line is parallel to the image plane at depth z={p[i, 2]:g} m: it is behind"
                            " the camera")
        return n, u, lost

    def project(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        n, _, lost = self._normal(P)
        rho, theta, bad = _lines_from_normals(n)
        for i in np.flatnonzero(bad):
            lost.setdefault(int(i), "interpretation plane normal along the optical axis: the line has no finite image")
        return np.stack([rho, theta]), lost

    def terms(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        n, u, _ = self._normal(P)
        rho, theta, _ = _lines_from_normals(n)
        plane = np.concatenate([np.cross(u, n), -np.einsum("ij,ij->i", n, n)[:, None]], axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            lr, lt = _lambdas(rho, theta, plane)
        return np.stack([lr, lt], axis=1), {}

    @staticmethod
    def select(terms: np.ndarray, idx: np.ndarray) -> np.ndarray:
        return terms[idx]

    def interaction(self, s: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        return _line_rows(s[:, 0], s[:, 1], lam[:, 0], lam[:, 1]), {}

    def out_of_view(self, fov: FieldOfView, s: np.ndarray) -> dict[int, str]:
        out = ~_crosses(fov, s[:, 0], s[:, 1])
        why = f"feature {self.index} (line) left the field of view: the line (rho, theta) misses the image"
        return {int(i): why for i in np.flatnonzero(out)}


class CylinderBatch:
    """A :class:`Cylinder`: its limb lines (Eq. 21), term the axis point ``x0`` nearest the optical centre, Eq. 22."""

    def __init__(self, f: Cylinder, index: int) -> None:
        self.f, self.index = f, index
        self.r = f.radius
        self.hT = _pu_rows(f.point, f.direction)

    def _axis(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p, u = _point_and_direction(self.hT, P)
        k = np.einsum("ij,ij->i", p, u)
        return p - k[:, None] * u, u

    def _A2(self, x0: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        d2 = np.einsum("ij,ij->i", x0, x0)
        A2 = d2 - self.r * self.r
        lost: dict[int, str] = {}
        for i in np.flatnonzero(d2 < MIN_DISTANCE**2):
            lost[int(i)] = "the cylinder axis passes through the optical centre: it has no limb lines"
        for i in np.flatnonzero(~(A2 > 0.0)):
            lost.setdefault(int(i), f"the camera is inside or on the cylinder (axis at {np.sqrt(d2[i]):g} m, radius"
                            f" {self.r:g} m): no limb lines")
        return A2, lost

    def project(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        x0, u = self._axis(P)
        A2, lost = self._A2(x0)
        for i in np.flatnonzero((np.abs(u[:, 2]) < MIN_IMAGE_SLOPE) & (x0[:, 2] < 0.0)):
            lost.setdefault(int(i), f"the cylinder is parallel to the image plane at depth z={x0[i, 2]:g} m: it is"
                            " behind the camera")
        with np.errstate(invalid="ignore"):
            k = self.r / np.sqrt(A2)
        abg = np.cross(x0, u)
        s = np.empty((4, x0.shape[0]))
        for j, n in ((0, k[:, None] * x0 - abg), (2, k[:, None] * x0 + abg)):
            s[j], s[j + 1], bad = _lines_from_normals(n)
            for i in np.flatnonzero(bad):
                lost.setdefault(int(i), "a limb's interpretation plane is along the optical axis: no finite image")
        return s, lost

    def terms(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        return self._axis(P)[0], {}

    @staticmethod
    def select(terms: np.ndarray, idx: np.ndarray) -> np.ndarray:
        return terms[idx]

    def interaction(self, s: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        A2, errors = self._A2(x0)
        plane = np.concatenate([x0, -A2[:, None]], axis=1)
        L = np.empty((s.shape[0], 4, 6))
        for j in (0, 2):
            lr, lt = _lambdas(s[:, j], s[:, j + 1], plane)
            L[:, j : j + 2] = _line_rows(s[:, j], s[:, j + 1], lr, lt)
        return L, errors

    def out_of_view(self, fov: FieldOfView, s: np.ndarray) -> dict[int, str]:
        out1 = ~_crosses(fov, s[:, 0], s[:, 1])
        out2 = ~_crosses(fov, s[:, 2], s[:, 3])
        head = f"feature {self.index} (cylinder) left the field of view: the line"
        return {int(i): f"{head} {'(rho1, theta1)' if out1[i] else '(rho2, theta2)'} misses the image"
                for i in np.flatnonzero(out1 | out2)}


class PerPose:
    """Any other feature, evaluated pose by pose with its own methods (exact, not vectorised)."""

    def __init__(self, f: Feature, index: int) -> None:
        self.f, self.index = f, index

    @staticmethod
    def _cMo(P: np.ndarray, i: int) -> np.ndarray:
        M = np.eye(4)
        M[:3] = P[:, :, i]
        return M

    def project(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        s = np.full((P.shape[2], self.f.size), np.nan)
        lost: dict[int, str] = {}
        for i in range(P.shape[2]):
            try:
                s[i] = self.f.project(self._cMo(P, i))
            except DegenerateGeometryError as exc:
                lost[i] = str(exc)
        return s.T, lost

    def terms(self, P: np.ndarray) -> tuple[list[dict[str, Any]], dict[int, str]]:
        out: list[dict[str, Any]] = []
        lost: dict[int, str] = {}
        for i in range(P.shape[2]):
            try:
                out.append(self.f.terms(self._cMo(P, i)))
            except DegenerateGeometryError as exc:
                out.append({})
                lost[i] = str(exc)
        return out, lost

    @staticmethod
    def select(terms: list, idx: np.ndarray) -> list:
        return [terms[i] for i in idx]

    def interaction(self, s: np.ndarray, terms: list) -> tuple[np.ndarray, dict[int, str]]:
        L = np.full((s.shape[0], self.f.size, 6), np.nan)
        errors: dict[int, str] = {}
        for i, tm in enumerate(terms):
            try:
                L[i] = self.f.interaction_from(s[i], **tm)
            except DegenerateGeometryError as exc:
                errors[i] = str(exc)
        return L, errors

    def out_of_view(self, fov: FieldOfView, s: np.ndarray) -> dict[int, str]:
        head = f"feature {self.index} ({self.f.kind}) left the field of view"
        why = [fov.why_out(self.f, row) for row in s]
        return {i: f"{head}: {w}" for i, w in enumerate(why) if w is not None}


def evaluators(features: list[Feature]) -> list[tuple[PointsBatch | LineBatch | CylinderBatch | PerPose, slice]]:
    """The batch evaluators of a stack of features with the slice of ``s`` each covers: consecutive points are
    grouped (one product for all), lines and cylinders vectorised, any other feature evaluated per pose."""
    out: list[tuple[Any, slice]] = []
    i = k = 0
    while k < len(features):
        f = features[k]
        if type(f) is Point:
            j = k
            while j < len(features) and type(features[j]) is Point:
                j += 1
            out.append((PointsBatch(features[k:j], list(range(k, j))), slice(i, i + 2 * (j - k))))
            i, k = i + 2 * (j - k), j
            continue
        ev = LineBatch(f, k) if type(f) is Line else CylinderBatch(f, k) if type(f) is Cylinder else PerPose(f, k)
        out.append((ev, slice(i, i + f.size)))
        i, k = i + f.size, k + 1
    return out
