"""The common shape of every visual feature (paper §2).

A primitive is defined in the object frame. For a pose ``cMo`` it has

- ``project(cMo) -> s`` (shape ``(k,)``), its image parameters in normalized coordinates;
- ``terms(cMo) -> dict``: the 3D terms its interaction matrix needs beyond ``s`` (a depth, a plane
  ``1/z = aX + bY + c``, the lambdas of Eq. 9, ...);
- ``interaction_from(s, **terms) -> L`` (shape ``(k, 6)``), the interaction matrix from image
  features plus those 3D terms: what a controller that does not know ``cMo`` uses;
- ``interaction(cMo) = interaction_from(project(cMo), **terms(cMo))``.

What the layers outside ``features/`` need of a type is said here, by the class: its size and angle components
(``labels``, ``angles``), how its components scale with the focal length and take pixel noise (``dims``,
:meth:`Feature.noise_sigma`), what a principal point believed elsewhere does to them
(:meth:`Feature.shift_principal_point`), what it looks like in the image (:meth:`Feature.image_shapes`, which
the drawing and the field-of-view check read), and which feature the image measures for it (:meth:`Feature.measured`: a
selection of components or a reduced sphere is measured as its full feature, then reduced). The vision side
finds a type's extractor by its class (:func:`vservo_sim.vision.extractors.extractors`).

Columns of ``L`` are ``(vx, vy, vz, wx, wy, wz)`` of the camera's own twist in the camera frame, so that
``s_dot = L T_S`` for a static target (Eq. 3 with ``T_T = 0``).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from ..geometry import as_matrix, wrap_angle
from .shapes import ImageShape, Solid

__all__ = ["DegenerateGeometryError", "Feature", "wrap_angle", "to_camera", "unit_vector", "pose_of_rows"]


class DegenerateGeometryError(ValueError):
    """The primitive has no well-defined image (or interaction matrix) at this pose; the message says why."""


def unit_vector(v, what: str) -> np.ndarray:
    """``v / |v|`` as a float 3-vector; a zero or non-finite ``v`` raises, naming ``what``."""
    u = np.asarray(v, dtype=float).reshape(3)
    norm = float(np.linalg.norm(u))
    if not (norm > 0.0 and math.isfinite(norm)):
        raise DegenerateGeometryError(f"{what} {u.tolist()} is zero or not finite")
    return u / norm


def to_camera(cMo: np.ndarray, p: np.ndarray) -> np.ndarray:
    """A point of the object frame, in the camera frame."""
    M = as_matrix(cMo)
    return M[:3, :3] @ p + M[:3, 3]


def pose_of_rows(P: np.ndarray, i: int) -> np.ndarray:
    """Pose ``i`` (4 x 4) of N poses given as the rows of their top three lines, ``P[r, c, i] = cMo_i[r, c]``."""
    M = np.eye(4)
    M[:3] = P[:, :, i]
    return M


class Feature(ABC):
    """A geometric primitive with its image features ``s`` and interaction matrix ``L``."""

    #: Short type name used in scenario files (``"point"``, ``"line"``, ...).
    kind: ClassVar[str] = ""
    #: Names of the components of ``s``, in order.
    labels: ClassVar[tuple[str, ...]] = ()
    #: Which components of ``s`` are angles (their errors are wrapped to (-pi, pi]).
    angles: ClassVar[tuple[bool, ...]] = ()
    #: The power of the normalized length in each component: 1 for positions and lengths (``X``, ``rho``,
    #: ``l``), 0 for angles, 2 for second moments (``mu..``). A focal length ``k f`` believed for ``f`` scales a
    #: component by ``k^-dim``; pixel noise acts on it as :meth:`noise_sigma` says.
    dims: ClassVar[tuple[int, ...]] = ()
    #: The values are estimated from those of :meth:`measured` (a pose from the image points): a camera belief
    #: and pixel noise act on the measured values, then :meth:`from_measured` (pinhole/calibration.py).
    estimated: ClassVar[bool] = False

    @property
    def size(self) -> int:
        """Number of components of ``s``."""
        return len(self.labels)

    @property
    def angle_mask(self) -> np.ndarray:
        return np.array(self.angles, dtype=bool)

    @abstractmethod
    def project(self, cMo: np.ndarray) -> np.ndarray:
        """The image features ``s`` for the pose ``cMo``."""

    @abstractmethod
    def terms(self, cMo: np.ndarray) -> dict[str, Any]:
        """The 3D terms that :meth:`interaction_from` needs, at pose ``cMo``."""

    @abstractmethod
    def interaction_from(self, s: np.ndarray, **terms: Any) -> np.ndarray:
        """The interaction matrix ``L`` (k x 6) from image features ``s`` and 3D ``terms``."""

    def interaction(self, cMo: np.ndarray) -> np.ndarray:
        """The interaction matrix ``L`` (k x 6) at pose ``cMo``."""
        cMo = as_matrix(cMo)
        return self.interaction_from(self.project(cMo), **self.terms(cMo))

    def at_desired_pose(self, cdMo: np.ndarray) -> None:
        """Take the desired pose (:meth:`FeatureSet.set_desired_pose`): what a feature defined relative to it
        needs (the pose features' ``c*Mc``); the image features ignore it."""
        return None

    def error(self, s: np.ndarray, s_d: np.ndarray) -> np.ndarray:
        """``s - s_d`` with angle components wrapped to (-pi, pi]."""
        e = np.asarray(s, dtype=float) - np.asarray(s_d, dtype=float)
        mask = self.angle_mask
        if mask.any():
            e[mask] = wrap_angle(e[mask])
        return e

    def describe(self) -> str:
        """One line for reports."""
        return f"{self.kind}"

    @abstractmethod
    def shift_principal_point(self, s: np.ndarray, dX: float, dY: float) -> np.ndarray:
        """The values ``s`` as measured from an image origin moved to ``(dX, dY)`` (normalized): what a
        controller that believes the principal point is at ``(cx + dX fx, cy + dY fy)`` reads.

        Every position ``(X, Y)`` becomes ``(X - dX, Y - dY)``; what depends on differences of positions
        (lengths, angles, central moments) does not change. Shifting by ``(-dX, -dY)`` undoes it.
        """

    @abstractmethod
    def image_shapes(self, s: np.ndarray) -> list[ImageShape]:
        """The image shapes (normalized) that the values ``s`` describe: what is drawn and what must be in view."""

    @abstractmethod
    def solids(self) -> list[Solid]:
        """The primitive in the object frame, as the solids the 3D view draws."""

    def measured(self) -> Feature:
        """The feature an image measures to give this one: itself, or for a derived feature (a choice of
        components, the reduced sphere) the full feature it is computed from. Trackers and the field of view
        work on it; :meth:`from_measured` then gives this feature's ``s``."""
        return self

    def from_measured(self, s_m: np.ndarray) -> np.ndarray:
        """This feature's ``s`` from the values ``s_m`` of :meth:`measured`."""
        return np.asarray(s_m, dtype=float)

    def to_measured(self, s: np.ndarray, prior: np.ndarray | None = None) -> np.ndarray:
        """The values of :meth:`measured` that give ``s``; ``prior`` (earlier values of the measured feature)
        supplies what ``s`` does not hold.

        Raises:
            DegenerateGeometryError: ``s`` does not determine them and there is no ``prior``.
        """
        return np.array(s, dtype=float)

    def noise_sigma(self, s: np.ndarray, sigma: float) -> np.ndarray:
        """Per-component standard deviation of Gaussian pixel noise of ``sigma`` (normalized units) on ``s``.

        To first order: ``sigma`` on positions and lengths, ``sigma`` radians on angles (exact for points);
        a second moment ``mu ~ R^2`` gets ``2 R sigma`` (a radius error of ``sigma``), ``R^2`` the mean of the
        feature's first and last second moments (``mu20`` and ``mu02``, or the reduced ``mu``).
        ``s`` may be N stacked values (N x size) with ``sigma`` one per row (N x 1): then N x size.
        """
        dims = np.array(self.dims)
        s = np.asarray(s, dtype=float)
        out = np.empty(s.shape)
        out[...] = sigma
        mom = np.flatnonzero(dims == 2)
        if mom.size:
            R2 = 0.5 * (np.abs(s[..., mom[0]]) + np.abs(s[..., mom[-1]]))
            out[..., mom] = (2.0 * np.sqrt(R2))[..., None] * sigma
        return out

    # ---- batched forms: N poses at once, given as rows P (3 x 4 x N, ``P[r, c, i] = cMo_i[r, c]``) -----------
    # The defaults loop over the poses with the scalar methods above (exact for every type); a type may
    # vectorise them with the same arithmetic and the same degenerate cases.

    def project_batch(self, P: np.ndarray) -> tuple[np.ndarray, dict[int, str]]:
        """``s`` by rows (size x N) for N poses, and ``{pose: message}`` where it has no image (the message of
        the :class:`DegenerateGeometryError` that :meth:`project` raises there; those columns are NaN)."""
        s = np.full((P.shape[2], self.size), np.nan)
        lost: dict[int, str] = {}
        for i in range(P.shape[2]):
            try:
                s[i] = self.project(pose_of_rows(P, i))
            except DegenerateGeometryError as exc:
                lost[i] = str(exc)
        return s.T, lost

    def terms_batch(self, P: np.ndarray) -> tuple[Any, dict[int, str]]:
        """The 3D terms of :meth:`terms` for N poses (for :meth:`interaction_from_batch`), and where they fail."""
        out: list[dict[str, Any]] = []
        lost: dict[int, str] = {}
        for i in range(P.shape[2]):
            try:
                out.append(self.terms(pose_of_rows(P, i)))
            except DegenerateGeometryError as exc:
                out.append({})
                lost[i] = str(exc)
        return out, lost

    @staticmethod
    def select_terms(terms: Any, idx: np.ndarray) -> Any:
        """The terms of the poses ``idx`` among those of :meth:`terms_batch`."""
        return [terms[i] for i in idx] if isinstance(terms, list) else terms[idx]

    def interaction_from_batch(self, s: np.ndarray, terms: Any) -> tuple[np.ndarray, dict[int, str]]:
        """``L`` (N x size x 6) from N observed ``s`` (N x size) and their terms, and ``{pose: message}`` where
        :meth:`interaction_from` raises (those rows are NaN)."""
        L = np.full((s.shape[0], self.size, 6), np.nan)
        errors: dict[int, str] = {}
        for i, tm in enumerate(terms):
            try:
                L[i] = self.interaction_from(s[i], **tm)
            except DegenerateGeometryError as exc:
                errors[i] = str(exc)
        return L, errors

    def outside_batch(self, view, s: np.ndarray) -> np.ndarray | None:
        """Which of N observed ``s`` (N x size) are not in ``view`` (a bool per pose), or None when only
        :meth:`out_of_view_batch`'s per-pose test can tell. A type vectorises its shapes' tests here."""
        return None

    def out_of_view_batch(self, view, s: np.ndarray, P: np.ndarray) -> dict[int, tuple[int, str]]:
        """``{pose: (0, why)}`` for the poses where this feature is not in ``view`` (a
        :class:`vservo_sim.pinhole.visibility.FieldOfView`), ``why`` as ``view.why_out`` says; a derived feature
        is checked as the feature the image measures for it (:meth:`measured`), at the pose in ``P``."""
        m = self.measured()
        if m is self:
            out = self.outside_batch(view, s)
            rows = range(s.shape[0]) if out is None else np.flatnonzero(out).tolist()
            why = {i: view.why_out(self, s[i]) for i in rows}
        else:
            why = {}
            for i in range(s.shape[0]):
                try:
                    why[i] = view.why_out(m, m.project(pose_of_rows(P, i)))
                except DegenerateGeometryError:  # no image at all: lost by the projection, not by the view
                    continue
        return {i: (0, w) for i, w in why.items() if w is not None}
