"""The virtual-linkage analyser (§3.1) on matrices built with a known kernel."""

import json

import numpy as np
import pytest

from vservo_sim.geometry import screw_at
from vservo_sim.linkage.kernel import analyse, screw_of

RNG_SEED = 7


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def rotation_about(d, p, pitch=0.0):
    """The camera twist at the origin of the screw about the axis through p along d (unit omega)."""
    d = unit(d)
    return np.concatenate([pitch * d - np.cross(d, p), d])


def translation(d):
    return np.concatenate([unit(d), np.zeros(3)])


def matrix_with_kernel(K, rows=8, seed=RNG_SEED):
    """A random rows x 6 interaction matrix whose kernel is exactly span(K)."""
    K = np.atleast_2d(np.asarray(K, dtype=float).T).T if np.ndim(K) == 1 else np.asarray(K, dtype=float)
    P = np.eye(6) - K @ np.linalg.pinv(K) if K.size else np.eye(6)
    return np.random.default_rng(seed).normal(size=(rows, 6)) @ P


def round_sig(M, digits=6):
    """Each entry printed to ``digits`` significant digits, as in the paper."""
    return np.vectorize(lambda x: float(f"{x:.{digits}g}"))(M)


def same_span(A, B, tol=1e-6):
    """Whether two 6xN matrices span the same subspace."""
    if A.shape[1] != B.shape[1]:
        return False
    return np.linalg.matrix_rank(np.hstack([A, B]), tol=tol) == A.shape[1]


def parallel(a, b, tol=1e-6):
    return np.linalg.norm(np.cross(unit(a), unit(b))) < tol


def distance_to_line(x, p, d):
    return np.linalg.norm(np.cross(np.asarray(x) - p, unit(d)))


D = unit([0.3, -0.5, 0.8])
P = np.array([0.2, -0.1, 0.9])
N = unit([0.1, 0.2, 1.0])
E1 = unit(np.cross(N, [1.0, 0.0, 0.0]))
E2 = np.cross(N, E1)
CASES = {
    "rigid": np.zeros((6, 0)),
    "prismatic": translation(D)[:, None],
    "revolute": rotation_about(D, P)[:, None],
    "screw": rotation_about(D, P, pitch=0.05)[:, None],
    "cylindrical": np.column_stack([translation(D), rotation_about(D, P)]),
    "planar": np.column_stack([translation(E1), translation(E2), rotation_about(N, P)]),
    "spherical": np.column_stack([rotation_about(e, P) for e in np.eye(3)]),
}


@pytest.mark.parametrize("name", CASES)
def test_the_linkage_is_named_from_its_kernel(name):
    """A matrix whose kernel is a rigid/prismatic/revolute/screw/cylindrical/planar/spherical one is named so."""
    lk = analyse(matrix_with_kernel(CASES[name]))
    assert (lk.name, lk.linkage_class) == (name, CASES[name].shape[1])


@pytest.mark.parametrize("name", CASES)
def test_matrices_printed_to_six_significant_digits_are_classified_as_their_exact_counterpart(name):
    """Rounding every entry of L to 6 significant digits changes neither the name nor the class."""
    L = round_sig(matrix_with_kernel(CASES[name]))
    lk = analyse(L)
    assert (lk.name, lk.linkage_class) == (name, CASES[name].shape[1])


@pytest.mark.parametrize("name", CASES)
def test_the_kernel_basis_spans_the_kernel(name):
    """The returned kernel columns span exactly the kernel of L."""
    lk = analyse(matrix_with_kernel(CASES[name]))
    assert lk.kernel.shape == CASES[name].shape
    assert same_span(lk.kernel, CASES[name])


def test_revolute_axis_is_recovered():
    """The revolute axis has the kernel screw's direction and passes through its point."""
    lk = analyse(matrix_with_kernel(CASES["revolute"]))
    assert parallel(lk.axis_direction, D)
    assert distance_to_line(lk.axis_point, P, D) < 1e-9
    assert lk.pitch == 0.0


def test_screw_pitch_is_recovered():
    """A screw linkage reports its pitch (m/rad) and its axis."""
    lk = analyse(matrix_with_kernel(CASES["screw"]))
    assert lk.pitch == pytest.approx(0.05, abs=1e-9)
    assert distance_to_line(lk.axis_point, P, D) < 1e-9


def test_cylindrical_axis_is_recovered():
    """A cylindrical linkage reports the common axis of its translation and rotation."""
    lk = analyse(matrix_with_kernel(CASES["cylindrical"]))
    assert parallel(lk.axis_direction, D)
    assert distance_to_line(lk.axis_point, P, D) < 1e-9


def test_planar_normal_is_recovered():
    """A planar linkage reports the normal of its plane."""
    assert parallel(analyse(matrix_with_kernel(CASES["planar"])).normal, N)


def test_spherical_centre_is_recovered():
    """A spherical linkage reports the centre of its rotations."""
    np.testing.assert_allclose(analyse(matrix_with_kernel(CASES["spherical"])).centre, P, atol=1e-9)


def test_pure_translations_of_the_kernel_appear_as_pure_translations():
    """Whatever basis the SVD gives, the reduced kernel shows a translation with omega = 0 and unit v."""
    mixed = CASES["cylindrical"] @ np.array([[0.8, -0.6], [0.6, 0.8]])
    lk = analyse(matrix_with_kernel(mixed))
    np.testing.assert_allclose(lk.kernel[3:, 0], 0.0, atol=1e-12)
    assert np.linalg.norm(lk.kernel[:3, 0]) == pytest.approx(1.0)
    assert lk.screws[0].kind == "translation" and np.isinf(lk.screws[0].pitch)


def test_coordinate_axes_in_the_kernel_appear_as_themselves():
    """A kernel spanned by vx and wz is shown as exactly those two unit screws."""
    K = np.eye(6)[:, [0, 5]] @ np.array([[1.0, 2.0], [-1.0, 1.0]])
    lk = analyse(matrix_with_kernel(K))
    np.testing.assert_allclose(lk.kernel, np.eye(6)[:, [0, 5]], atol=1e-12)


def test_kernel_at_a_point_is_the_screw_re_expressed_there():
    """kernel_at is V(m) = V(O) + omega x Om of each kernel column (Eq. 34 -> 35)."""
    lk = analyse(matrix_with_kernel(CASES["cylindrical"]), at=P)
    np.testing.assert_allclose(lk.kernel_at, screw_at(lk.kernel, P))
    np.testing.assert_allclose(lk.kernel_at[:3, 1], 0.0, atol=1e-12)  # the rotation is pure on its axis


def test_allowed_motions_restrict_the_kernel():
    """With omega_z not allowed, a kernel spanned by vx and vx + wz leaves only the translation vx."""
    K = np.column_stack([translation([1, 0, 0]), np.eye(6)[:, 0] + np.eye(6)[:, 5]])
    lk = analyse(matrix_with_kernel(K), allowed=np.eye(6)[:, :5])
    assert (lk.name, lk.allowed_dim, lk.rank) == ("prismatic", 5, 4)
    assert parallel(lk.axis_direction, [1, 0, 0])


def test_allowed_columns_need_not_be_orthonormal():
    """Only the span of the allowed twists matters."""
    L = matrix_with_kernel(CASES["revolute"])
    A = np.random.default_rng(1).normal(size=(6, 6))
    assert analyse(L, allowed=A).name == "revolute"


def test_tiny_rows_of_rounding_noise_count_as_zero_rows():
    """A row of 1e-17 noise (an exactly-zero row computed in floating point) does not add a constraint."""
    L = np.vstack([matrix_with_kernel(CASES["revolute"], rows=5), 1e-17 * np.ones(6)])
    assert analyse(L).linkage_class == 1


def test_singular_values_are_reported_for_the_allowed_motions():
    """The singular values (rows scaled to unit norm) are given, descending, one per allowed motion at most."""
    lk = analyse(matrix_with_kernel(CASES["revolute"]))
    assert len(lk.singular_values) == 6 and np.all(np.diff(lk.singular_values) <= 0)
    assert lk.singular_values[-1] < lk.tol * lk.singular_values[0] < lk.singular_values[-2]


@pytest.mark.parametrize(
    ("L", "kwargs", "match"),
    [
        (np.ones((4, 5)), {}, "k x 6"),
        (np.ones(6), {}, "k x 6"),
        (np.zeros((0, 6)), {}, "no rows"),
        (np.array([[np.nan, 0, 0, 0, 0, 1.0]]), {}, "non-finite"),
        (np.ones((3, 6)), {"allowed": np.eye(5)}, "allowed must be a 6 x m"),
        (np.ones((3, 6)), {"allowed": np.full((6, 2), np.inf)}, "allowed has a non-finite"),
        (np.ones((3, 6)), {"at": [0.0, 1.0]}, "at must be"),
        (np.ones((3, 6)), {"tol": 0.0}, "tol must be"),
    ],
)
def test_bad_input_raises_value_error_naming_the_problem(L, kwargs, match):
    """A malformed L, allowed, at or tolerance raises ValueError that says which."""
    with pytest.raises(ValueError, match=match):
        analyse(L, **kwargs)


def test_screw_of_a_translation_has_infinite_pitch_and_no_point():
    """A twist with omega = 0 is a translation along v."""
    s = screw_of(translation([0, 0, 2.0]))
    assert (s.kind, s.point, s.pitch) == ("translation", None, np.inf)
    np.testing.assert_allclose(s.direction, [0, 0, 1])


def test_screw_of_a_rotation_gives_the_axis_point_nearest_the_origin():
    """p = omega x v / |omega|^2 lies on the axis and is its point nearest the origin."""
    s = screw_of(2.0 * rotation_about(D, P))
    assert s.kind == "rotation"
    assert distance_to_line(s.point, P, D) < 1e-12 and abs(s.point @ D) < 1e-12


def test_screw_of_rejects_the_zero_twist():
    """The zero twist has no axis."""
    with pytest.raises(ValueError, match="zero twist"):
        screw_of(np.zeros(6))


def test_report_is_valid_json_without_infinities():
    """to_dict() survives json.dumps(allow_nan=False) (a translation's pitch is null)."""
    d = analyse(matrix_with_kernel(CASES["cylindrical"])).to_dict()
    back = json.loads(json.dumps(d, allow_nan=False))
    assert back["name"] == "cylindrical" and back["screws"][0]["pitch"] is None


def test_description_names_the_linkage_and_its_axis():
    """describe() says the name, the class and where the axis is, in words."""
    K = np.column_stack([translation([0, 1, 0]), rotation_about([0, 1, 0], [0, 0, 0.5])])
    text = analyse(matrix_with_kernel(K)).describe()
    assert text == (
        "cylindrical linkage (class 2): translation along and rotation about "
        "the axis through (0, 0, 0.5) along (0, 1, 0)"
    )
