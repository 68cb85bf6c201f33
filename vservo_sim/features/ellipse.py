"""Image ellipses by their moments (paper §2.2.4, Eqs. 11-15): shared by circles and spheres.

An ellipse is ``s = (Xc, Yc, mu20, mu11, mu02)``, its centre and the moments of Eq. 14. With
``mu = [[mu20, mu11], [mu11, mu02]]`` its points are ``(X - Xc)^T mu^-1 (X - Xc) = 1``, so a circle of
normalized radius ``R`` has ``mu20 = mu02 = R^2`` and ``mu11 = 0`` (4 times the area-normalized centred
second moments). The 3D terms of the interaction matrix are the plane ``1/z = aX + bY + c`` (Eq. 19)
through the 3D points whose image is the ellipse: the circle's plane, or a sphere's limb plane.
"""

from __future__ import annotations

import numpy as np

from .base import DegenerateGeometryError

__all__ = ["ELLIPSE_DIMS", "ELLIPSE_LABELS", "conic_moments", "ellipse_interaction", "shift_centre"]

#: Names of the components of an ellipse's ``s``.
ELLIPSE_LABELS: tuple[str, ...] = ("Xc", "Yc", "mu20", "mu11", "mu02")
#: Their powers of the normalized length (:attr:`vservo_sim.features.Feature.dims`): a centre, then second moments.
ELLIPSE_DIMS: tuple[int, ...] = (1, 1, 2, 2, 2)


def shift_centre(s: np.ndarray, dX: float, dY: float) -> np.ndarray:
    """An ellipse's values (full ``(Xc, Yc, mu20, mu11, mu02)`` or a sphere's reduced ``(Xc, Yc, mu)``) in
    coordinates moved by ``(dX, dY)``: the centre shifts, the central moments of Eq. 14 do not."""
    out = np.array(s, dtype=float)
    out[0] -= dX
    out[1] -= dY
    return out


def conic_moments(K0: float, K1: float, K2: float, K3: float, K4: float, K5: float) -> np.ndarray:
    """The moments ``(Xc, Yc, mu20, mu11, mu02)`` of the conic of Eq. 12.

    ``K0 X^2 + K1 Y^2 + 2 K2 XY + 2 K3 X + 2 K4 Y + K5 = 0``, known up to a factor. The centre is Eq. 11's
    ``(Xc, Yc)``; writing the conic ``(X - Xc)^T M (X - Xc) = k`` with ``M = [[K0, K2], [K2, K1]]`` and
    ``k = K0 Xc^2 + 2 K2 Xc Yc + K1 Yc^2 - K5`` (the numerator of Eq. 11's ``A^2``), the moments of Eq. 14
    are ``mu = k M^-1``: the same as Eq. 11's ``(E, A, B)`` put into Eq. 14, without the ambiguity of ``E``.

    Raises:
        DegenerateGeometryError: the conic is not a real, non-degenerate ellipse.
    """
    det = K0 * K1 - K2 * K2
    if not det > 1e-14 * (K0 * K0 + K1 * K1 + 2.0 * K2 * K2):
        raise DegenerateGeometryError(
            f"the image conic is not an ellipse (K0 K1 - K2^2 = {det:.3g}): a parabola, hyperbola or segment"
        )
    Xc = (K2 * K4 - K1 * K3) / det
    Yc = (K2 * K3 - K0 * K4) / det
    k = -(K3 * Xc + K4 * Yc) - K5
    f = k / det
    if not f * K0 > 0.0:
        raise DegenerateGeometryError(f"the image conic has no real points (k / det = {f:.3g}): no ellipse")
    return np.array([Xc, Yc, f * K1, -f * K2, f * K0])


def ellipse_interaction(s: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
    """Interaction matrix (5 x 6) of the ellipse moments ``s`` (Eq. 15), ``s_dot = L T_S``.

    Args:
        s: ``(Xc, Yc, mu20, mu11, mu02)`` as in Eq. 14.
        a, b, c: the plane ``1/z = aX + bY + c`` of the 3D points imaged as the ellipse (Eqs. 13, 18-19).

    Returns:
        The rows ``L_Xc, L_Yc, L_mu20, L_mu11, L_mu02``, with ``1/z_c = a Xc + b Yc + c``.

    Raises:
        DegenerateGeometryError: ``1/z_c <= 0``: the plane is not in front of the camera along the ray
            through the ellipse centre.
    """
    Xc, Yc, m20, m11, m02 = (float(v) for v in s)
    iz = a * Xc + b * Yc + c
    if not iz > 0.0:
        raise DegenerateGeometryError(
            f"1/z_c = a Xc + b Yc + c = {iz:.3g} <= 0: the ellipse's plane is not in front of the camera"
        )
    A20 = a * m20 + b * m11
    A02 = a * m11 + b * m02
    return np.array(
        [
            [-iz, 0.0, Xc * iz + A20, Xc * Yc + m11, -1.0 - Xc * Xc - m20, Yc],
            [0.0, -iz, Yc * iz + A02, 1.0 + Yc * Yc + m02, -Xc * Yc - m11, -Xc],
            [
                -2.0 * A20,
                0.0,
                2.0 * ((iz + a * Xc) * m20 + b * Xc * m11),
                2.0 * (Yc * m20 + Xc * m11),
                -4.0 * m20 * Xc,
                2.0 * m11,
            ],
            [
                -A02,
                -A20,
                a * Yc * m20 + (3.0 * iz - c) * m11 + b * Xc * m02,
                3.0 * Yc * m11 + Xc * m02,
                -Yc * m20 - 3.0 * Xc * m11,
                m02 - m20,
            ],
            [
                0.0,
                -2.0 * A02,
                2.0 * ((iz + b * Yc) * m02 + a * Yc * m11),
                4.0 * Yc * m02,
                -2.0 * (Yc * m11 + Xc * m02),
                -2.0 * m11,
            ],
        ]
    )
