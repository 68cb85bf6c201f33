"""Virtual linkages (paper §3.1-3.2): the camera motions that leave the features unchanged.

At a location where ``s = s_d``, the screws ``T_ST*`` with ``L T_ST* = 0`` (the kernel of the interaction
matrix) are the motions the constraints ``s - s_d = 0`` leave free; the dimension ``N`` of that space is the
*class* of the virtual linkage (§3.1). :func:`analyse` computes the kernel, within the motions the robot can
produce when they are restricted (``allowed``, e.g. ``omega_z`` fixed as for Eq. 58 -> 59), reduces it to a
readable basis, finds the axis, point and pitch of each screw, re-expresses the screws at a point (Eq. 34 ->
35) and names the linkage: rigid, prismatic, revolute, screw, cylindrical, planar, spherical, or class N.

Screws are camera twists ``(v, omega)`` in the camera frame at its origin (docs/design.md). A screw with
``omega != 0`` is the motion about the axis through ``p = omega x v / |omega|^2`` along ``omega`` with pitch
``h = omega . v / |omega|^2``: the points of the camera on that axis move along it only. Points and axes are
in the camera frame at the analysed location.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..geometry import screw_at, skew

__all__ = ["Linkage", "Screw", "analyse", "screw_of", "DEFAULT_TOL", "DEFAULT_GEOM_TOL"]

#: Relative singular-value threshold of :func:`analyse` (see its docstring).
DEFAULT_TOL = 1e-4
#: Geometric tolerance: a unit screw whose ``|omega|`` is below it is a translation; directions whose sine
#: of angle is below it are parallel; a pitch below it times the screw's size is zero.
DEFAULT_GEOM_TOL = 1e-3
#: Rows of L whose norm is below this fraction of the largest row norm are zero rows (rounding noise).
ZERO_ROW = 1e-9


@dataclass(frozen=True, eq=False)
class Screw:
    """One kernel screw in geometric form.

    Attributes:
        kind: ``"translation"``, ``"rotation"`` (pitch 0) or ``"screw"``.
        direction: unit direction of the translation or of the axis.
        point: the point of the axis nearest the camera origin (None for a translation).
        pitch: translation per radian along the axis (m/rad); ``inf`` for a translation.
    """

    kind: str
    direction: np.ndarray
    point: np.ndarray | None
    pitch: float

    def describe(self) -> str:
        d = _fmt(self.direction)
        if self.kind == "translation":
            return f"translation along {d}"
        axis = f"the axis through {_fmt(self.point)} along {d}"
        if self.kind == "rotation":
            return f"rotation about {axis}"
        return f"screw motion of pitch {_num(self.pitch)} m/rad about {axis}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "direction": _list(self.direction),
            "point": None if self.point is None else _list(self.point),
            "pitch": None if math.isinf(self.pitch) else _clean(self.pitch),
        }


def screw_of(twist: np.ndarray, *, geom_tol: float = DEFAULT_GEOM_TOL) -> Screw:
    """The axis, point and pitch of a twist ``(v, omega)`` given at the camera origin.

    ``|omega| <= geom_tol |twist|`` counts as a pure translation; a pitch with ``|h| |omega| <= geom_tol |v|``
    counts as zero (a rotation).

    Raises:
        ValueError: the twist is not 6 finite numbers, or it is zero.
    """
    T = np.asarray(twist, dtype=float)
    if T.shape != (6,) or not np.all(np.isfinite(T)):
        raise ValueError(f"a twist must be 6 finite numbers (v, omega), got {T.tolist()}")
    size = float(np.linalg.norm(T))
    if size == 0.0:
        raise ValueError("the zero twist has no axis")
    v, w = T[:3], T[3:]
    nw = float(np.linalg.norm(w))
    if nw <= geom_tol * size:
        return Screw("translation", _sign(v / np.linalg.norm(v)), None, math.inf)
    u = w / nw
    pitch = float(u @ v) / nw
    point = np.cross(w, v) / nw**2
    kind = "rotation" if abs(pitch) * nw <= geom_tol * max(float(np.linalg.norm(v)), nw) else "screw"
    if kind == "rotation":
        pitch = 0.0
    return Screw(kind, u, point, pitch)


@dataclass(frozen=True, eq=False)
class Linkage:
    """The virtual linkage realised by an interaction matrix at ``s_d`` (§3.1).

    Attributes:
        rank: rank of ``L`` on the allowed motions (``rank + linkage_class`` = their dimension).
        linkage_class: ``N``, the dimension of the kernel within the allowed motions.
        kernel: 6xN basis of the kernel at the camera origin: first the pure translations (unit ``v``,
            coordinate axes where they belong to the kernel), then screws with unit, orthogonal ``omega``
            whose ``v`` has no component along the kernel's translations.
        kernel_at: the same screws expressed at ``at`` (``V(m) = V(O) + omega x Om``, Eq. 34 -> 35).
        at: the point (camera frame) of ``kernel_at``.
        screws: the geometric form of each kernel column.
        name: ``rigid``, ``prismatic``, ``revolute``, ``screw``, ``cylindrical``, ``planar``, ``spherical`` or
            ``class N``.
        axis_direction, axis_point: the axis (prismatic: its direction only; revolute, screw, cylindrical).
        pitch: the pitch of a screw linkage (m/rad).
        centre: the centre of a spherical linkage, or the common point of the rotations of a class-N one.
        normal: the plane normal of a planar linkage (or of the translations' plane of a class-N one).
        singular_values: of the row-equilibrated ``L`` on the allowed motions (descending), to judge the gap.
        allowed_dim: dimension of the allowed motions (6 when unrestricted).
        tol: the relative singular-value threshold used.
    """

    rank: int
    linkage_class: int
    kernel: np.ndarray
    kernel_at: np.ndarray
    at: np.ndarray
    screws: tuple[Screw, ...]
    name: str
    axis_direction: np.ndarray | None
    axis_point: np.ndarray | None
    pitch: float | None
    centre: np.ndarray | None
    normal: np.ndarray | None
    singular_values: np.ndarray
    allowed_dim: int
    tol: float

    def describe(self) -> str:
        """One sentence in words, e.g. ``cylindrical linkage (class 2): translation along and rotation about
        the axis through (0, 0, 0.5) along (0, 1, 0)``."""
        if self.name.startswith("class"):
            head = f"class {self.linkage_class} linkage"
        else:
            head = f"{self.name} linkage (class {self.linkage_class})"
        return f"{head}: {self._what()}"

    def _what(self) -> str:
        N, name = self.linkage_class, self.name
        if N == 0:
            return "no allowed camera motion leaves s unchanged"
        if name == "prismatic":
            return f"translation along {_fmt(self.axis_direction)}"
        axis = f"the axis through {_fmt(self.axis_point)} along {_fmt(self.axis_direction)}"
        if name == "revolute":
            return f"rotation about {axis}"
        if name == "screw":
            return f"screw motion of pitch {_num(self.pitch)} m/rad about {axis}"
        if name == "cylindrical":
            return f"translation along and rotation about {axis}"
        if name == "planar":
            return f"translations in and rotation normal to the plane with normal {_fmt(self.normal)}"
        if name == "spherical":
            return f"rotations about the centre {_fmt(self.centre)}"
        trans = [s for s in self.screws if s.kind == "translation"]
        rots = [s for s in self.screws if s.kind != "translation"]
        parts = []
        if len(trans) == 1:
            parts.append(f"translation along {_fmt(trans[0].direction)}")
        elif len(trans) == 2:
            parts.append(f"translations in the plane with normal {_fmt(self.normal)}")
        elif len(trans) == 3:
            parts.append("all translations")
        if len(rots) >= 2 and self.centre is not None:
            which = "all rotations" if len(rots) == 3 else f"{len(rots)} independent rotations"
            parts.append(f"{which} about the point {_fmt(self.centre)}")
        else:
            parts += [s.describe() for s in rots]
        return " and ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """The report as JSON-ready data (no NaN or infinity: a translation's pitch is null)."""
        opt = lambda a: None if a is None else _list(a)  # noqa: E731
        return {
            "name": self.name,
            "class": self.linkage_class,
            "rank": self.rank,
            "allowed_dim": self.allowed_dim,
            "description": self.describe(),
            "axis_direction": opt(self.axis_direction),
            "axis_point": opt(self.axis_point),
            "pitch": None if self.pitch is None else _clean(self.pitch),
            "centre": opt(self.centre),
            "normal": opt(self.normal),
            "kernel": [_list(c) for c in self.kernel.T],
            "at": _list(self.at),
            "kernel_at": [_list(c) for c in self.kernel_at.T],
            "screws": [s.to_dict() for s in self.screws],
            "singular_values": _list(self.singular_values),
            "tol": self.tol,
        }


def analyse(
    L: np.ndarray,
    *,
    allowed: np.ndarray | None = None,
    at: np.ndarray | None = None,
    tol: float = DEFAULT_TOL,
    geom_tol: float = DEFAULT_GEOM_TOL,
) -> Linkage:
    """Analyse the virtual linkage of an interaction matrix ``L`` (k x 6) at ``s_d`` (§3.1).

    The kernel is taken inside the span of ``allowed`` (6 x m, columns = the camera twists the robot can
    produce; None = all six). Rank decisions use the singular values of ``L`` with each non-zero row scaled to
    unit norm (so feature units, pixels or ``R^2``-sized moments, do not matter): a singular value at most
    ``tol`` times the largest counts as zero.

    Why ``tol = 1e-4``: a matrix printed to six significant digits (as in papers, e.g. Eq. 58) has entries
    with relative errors up to ``5e-6``, so each scaled row moves by at most ``5e-6`` and the whole matrix by
    ``5e-6 sqrt(k)`` in the 2-norm, while its largest singular value is at least 1. ``1e-4`` leaves a margin of
    20 for four rows (about 5 for 16) and still treats as non-zero any singular value that a well-posed task
    has (the shipped examples have ratios above 1e-2). Rows below ``1e-9`` of the largest row are zero rows
    (the rounding noise of an exactly zero row, e.g. ``mu11`` of Eq. 27).

    Args:
        L: the interaction matrix at ``s_d``.
        allowed: 6 x m basis of the allowed camera twists, or None.
        at: the point (camera frame, m) where ``kernel_at`` expresses the screws (default: the origin).
        tol: relative singular-value threshold (see above).
        geom_tol: geometric tolerance for translations, parallel directions and zero pitch.

    Raises:
        ValueError: ``L`` is not a non-empty k x 6 matrix of finite numbers, ``allowed`` is not 6 x m and
            finite, ``at`` is not a finite 3-vector, or a tolerance is not in (0, 1).
    """
    L = _check_matrix(L, "L", rows=None, cols=6)
    if L.shape[0] == 0:
        raise ValueError("L has no rows: an interaction matrix is k x 6 with k >= 1")
    A = np.eye(6) if allowed is None else _allowed_basis(allowed)
    p = np.zeros(3) if at is None else _check_point(at)
    for label, t in (("tol", tol), ("geom_tol", geom_tol)):
        if not 0.0 < t < 1.0:
            raise ValueError(f"{label} must be in (0, 1), got {t!r}")

    norms = np.linalg.norm(L, axis=1)
    keep = norms > ZERO_ROW * norms.max() if norms.max() > 0 else np.zeros(len(norms), dtype=bool)
    Leq = L[keep] / norms[keep, None]
    m = A.shape[1]
    if m == 0 or Leq.shape[0] == 0:
        sv = np.zeros(0) if m == 0 else np.zeros(min(Leq.shape[0], m))
        K0 = A
        rank = 0
    else:
        ref = np.linalg.svd(Leq, compute_uv=False)[0]
        _, sv, Vt = np.linalg.svd(Leq @ A)
        rank = int(np.sum(sv > tol * ref))
        K0 = A @ Vt[rank:].T
    K, screws = _reduce(K0, geom_tol)
    geo = _name(screws, K, geom_tol)
    return Linkage(
        rank=rank,
        linkage_class=K.shape[1],
        kernel=K,
        kernel_at=screw_at(K, p),
        at=p,
        screws=tuple(screws),
        singular_values=sv,
        allowed_dim=m,
        tol=tol,
        **geo,
    )


# --- kernel reduction -------------------------------------------------------------------------------------


def _reduce(K0: np.ndarray, geom_tol: float) -> tuple[np.ndarray, list[Screw]]:
    """A readable basis of span(K0) (6xN orthonormal): translations first, then unit-omega screws."""
    N = K0.shape[1]
    if N == 0:
        return np.zeros((6, 0)), []
    # Translations: combinations with (numerically) no rotation.
    _, sw, Vt = np.linalg.svd(K0[3:], full_matrices=True)
    sw = np.concatenate([sw, np.zeros(N - len(sw))])
    Ct = Vt[sw <= geom_tol].T  # N x nt, orthonormal
    Cr = Vt[sw > geom_tol].T  # N x nr, its orthogonal complement
    cols: list[np.ndarray] = []
    if Ct.shape[1]:
        Kt = K0 @ Ct
        for t in _nice_basis(Kt[:3]).T:
            c, *_ = np.linalg.lstsq(Kt[:3], t, rcond=None)
            cols.append(Kt @ c)
    trans = np.array(cols).T if cols else np.zeros((6, 0))
    if Cr.shape[1]:
        Kr = K0 @ Cr
        W = Kr[3:]
        for w in _nice_basis(W).T:
            c, *_ = np.linalg.lstsq(W, w, rcond=None)
            col = Kr @ c
            if trans.shape[1]:  # drop the part of v along the kernel's translations
                coef, *_ = np.linalg.lstsq(trans[:3], col[:3], rcond=None)
                col = col - trans @ coef
            cols.append(col)
    K = np.array(cols).T
    return K, [screw_of(k, geom_tol=geom_tol) for k in K.T]


def _nice_basis(B: np.ndarray) -> np.ndarray:
    """An orthonormal basis of span(B) (3 x n) built from the coordinate axes projected on it, largest
    first (pivoted Gram-Schmidt), so that axes in the span appear as themselves; signs made positive."""
    U, s, _ = np.linalg.svd(B, full_matrices=False)
    Q = U[:, s > 1e-12 * max(1.0, s.max(initial=0.0))]
    P = Q @ Q.T
    out: list[np.ndarray] = []
    for _ in range(Q.shape[1]):
        R = P - sum((np.outer(q, q) @ P for q in out), np.zeros((3, 3)))
        j = int(np.argmax(np.round(np.linalg.norm(R, axis=0), 9)))  # ties: lowest axis
        out.append(_sign(R[:, j] / np.linalg.norm(R[:, j])))
    return np.array(out).T if out else np.zeros((3, 0))


def _name(screws: list[Screw], K: np.ndarray, geom_tol: float) -> dict[str, Any]:
    """The linkage's name and geometric description from its reduced screws."""
    out: dict[str, Any] = {
        "name": f"class {len(screws)}",
        "axis_direction": None,
        "axis_point": None,
        "pitch": None,
        "centre": None,
        "normal": None,
    }
    trans = [s for s in screws if s.kind == "translation"]
    rots = [s for s in screws if s.kind != "translation"]
    N = len(screws)
    if len(trans) == 2:
        out["normal"] = _sign(np.cross(trans[0].direction, trans[1].direction))
        out["normal"] /= np.linalg.norm(out["normal"])
    if len(rots) >= 2:
        out["centre"] = _common_point(K[:, len(trans) :], geom_tol)
    if N == 0:
        out["name"] = "rigid"
    elif N == 1:
        s = screws[0]
        out["axis_direction"] = s.direction
        if s.kind == "translation":
            out["name"] = "prismatic"
        else:
            out["axis_point"] = s.point
            out["name"] = "revolute" if s.kind == "rotation" else "screw"
            out["pitch"] = s.pitch
    elif N == 2 and len(trans) == 1 and _parallel(trans[0].direction, rots[0].direction, geom_tol):
        out.update(name="cylindrical", axis_direction=trans[0].direction, axis_point=rots[0].point)
    elif (
        N == 3
        and len(trans) == 2
        and _parallel(out["normal"], rots[0].direction, geom_tol)
        and rots[0].kind == "rotation"
    ):
        out["name"] = "planar"
    elif N == 3 and len(rots) == 3 and out["centre"] is not None:
        out["name"] = "spherical"
    return out


def _common_point(R: np.ndarray, geom_tol: float) -> np.ndarray | None:
    """The point where all screws of R (6 x n) have zero velocity, or None if there is none."""
    M = np.vstack([skew(w) for w in R[3:].T])  # omega x c = -v for each screw
    b = -R[:3].T.reshape(-1)
    c, *_ = np.linalg.lstsq(M, b, rcond=None)
    resid = np.linalg.norm(M @ c - b)
    return c if resid <= geom_tol * max(1.0, float(np.linalg.norm(b))) else None


def _parallel(a: np.ndarray, b: np.ndarray, geom_tol: float) -> bool:
    return float(np.linalg.norm(np.cross(a, b))) <= geom_tol * float(np.linalg.norm(a) * np.linalg.norm(b))


# --- validation and formatting ----------------------------------------------------------------------------


def _check_matrix(M: Any, label: str, rows: int | None, cols: int | None) -> np.ndarray:
    try:
        A = np.asarray(M, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{label} must be a matrix of numbers: {exc}") from exc
    want = f"{rows if rows is not None else 'k'} x {cols if cols is not None else 'm'}"
    if A.ndim != 2 or (rows is not None and A.shape[0] != rows) or (cols is not None and A.shape[1] != cols):
        raise ValueError(f"{label} must be a {want} matrix, got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        bad = np.argwhere(~np.isfinite(A))[0].tolist()
        raise ValueError(f"{label} has a non-finite entry (NaN or infinity) at row {bad[0]}, column {bad[1]}")
    return A


def _allowed_basis(allowed: Any) -> np.ndarray:
    """An orthonormal basis (6 x m) of the span of the allowed twists."""
    A = _check_matrix(allowed, "allowed", rows=6, cols=None)
    if A.shape[1] == 0:
        return np.zeros((6, 0))
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    return U[:, s > 1e-9 * max(s.max(), 1e-300)] if s.max() > 0 else np.zeros((6, 0))


def _check_point(at: Any) -> np.ndarray:
    p = np.asarray(at, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"at must be a finite 3D point (camera frame, m), got {p.tolist()}")
    return p


def _sign(u: np.ndarray) -> np.ndarray:
    """Flip ``u`` so its largest-magnitude component is positive."""
    return -u if u[int(np.argmax(np.abs(u)))] < 0 else u


def _clean(x: float, digits: int = 12) -> float:
    y = round(float(x), digits)
    return 0.0 if y == 0 else y


def _list(a: np.ndarray) -> list[float]:
    return [_clean(x) for x in np.asarray(a, dtype=float).reshape(-1)]


def _num(x: float | None) -> str:
    """A number to 4 significant digits, without ``-0``."""
    if x is None:
        return "?"
    return f"{x:.4g}" if abs(x) >= 5e-10 else "0"


def _fmt(a: np.ndarray | None) -> str:
    if a is None:
        return "?"
    return "(" + ", ".join(_num(x) for x in np.asarray(a).reshape(-1)) + ")"
