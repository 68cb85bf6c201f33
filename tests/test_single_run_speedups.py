"""The single-run fast paths (points stacked, the reduced SVD, the pseudo-inverse and projector) give the values
of the general code they replace."""

from __future__ import annotations

import numpy as np
import pytest

from vservo_sim.control.task import TaskError, decompose, pinv_and_projector, svd_reduced
from vservo_sim.features import DegenerateGeometryError, FeatureSet, Line, Point
from vservo_sim.geometry import pose

XYZ = [[-0.1, -0.1, 0.0], [0.1, -0.1, 0.02], [0.1, 0.1, 0.0], [-0.1, 0.12, 0.0]]


def test_points_only_set_gives_the_stacked_per_point_terms_and_interaction_bit_for_bit():
    """A set of points builds L in one step: the same bits as stacking each point's Eq. 5."""
    fs = FeatureSet([Point(p) for p in XYZ])
    cMo = pose([0.05, -0.04, 1.3], [8.0, -6.0, 25.0], degrees=True)
    s, terms = fs.project(cMo), fs.terms(cMo)
    assert terms == [f.terms(cMo) for f in fs.features]
    stacked = np.vstack([f.interaction_from(s[sl], **t) for f, sl, t in zip(fs.features, fs.slices, terms)])
    np.testing.assert_array_equal(fs.interaction_from(s, terms), stacked)


def test_points_only_set_rejects_a_point_behind_the_camera():
    """The fast path raises the same domain error as Eq. 5 per point for z <= 0."""
    fs = FeatureSet([Point(p) for p in XYZ])
    with pytest.raises(DegenerateGeometryError, match="behind"):
        fs.interaction_from(np.zeros(8), [{"z": 1.0}, {"z": -0.5}, {"z": 1.0}, {"z": 1.0}])


def test_a_mixed_set_still_goes_feature_by_feature():
    """A point with a line is not a points-only set: its L is each feature's rows stacked."""
    fs = FeatureSet([Point(XYZ[0]), Line([0, 0, 0], [1, 0, 0])])
    cMo = pose([0.0, 0.05, 1.0], [0.0, 5.0, 0.0], degrees=True)
    np.testing.assert_array_equal(fs.interaction_from(fs.project(cMo), fs.terms(cMo)), fs.interaction(cMo))


def test_svd_reduced_is_numpys_reduced_svd_bit_for_bit_also_for_a_stack():
    """The direct LAPACK call returns exactly what np.linalg.svd(full_matrices=False) returns."""
    L = np.random.default_rng(3).normal(size=(5, 8, 6))
    for got, want in zip(svd_reduced(L), np.linalg.svd(L, full_matrices=False)):
        np.testing.assert_array_equal(got, want)
    for got, want in zip(svd_reduced(L[2]), np.linalg.svd(L[2], full_matrices=False)):
        np.testing.assert_array_equal(got, want)


def test_pinv_and_projector_are_those_of_the_decomposition_full_rank_or_not():
    """L+ and I - L+ L from one SVD equal decompose's K and P (rank 6 and rank-deficient L)."""
    rng = np.random.default_rng(4)
    A = rng.normal(size=(3, 6))
    for L in (rng.normal(size=(8, 6)), rng.normal(size=(4, 6)), np.vstack([A, A[0] - A[2]])):
        K, P, rank = pinv_and_projector(L)
        d = decompose(L)
        assert rank == d.rank
        np.testing.assert_allclose(K, np.linalg.pinv(L), atol=1e-12)
        np.testing.assert_allclose(P, d.P, atol=1e-12)
    assert pinv_and_projector(rng.normal(size=(8, 6)), projector=False)[1] is None


def test_pinv_and_projector_refuses_a_zero_matrix():
    """A zero L is a TaskError, as in decompose."""
    with pytest.raises(TaskError, match="zero"):
        pinv_and_projector(np.zeros((4, 6)))


def test_svd_reduced_falls_back_to_the_public_svd_when_numpys_private_gufunc_is_gone(monkeypatch):
    """Without ``numpy.linalg._umath_linalg`` (another numpy layout) no gufunc is found, and svd_reduced then
    gives np.linalg.svd's values, for one matrix and a stack."""
    import sys

    import numpy.linalg

    from vservo_sim.control import task

    monkeypatch.delattr(numpy.linalg, "_umath_linalg", raising=False)
    monkeypatch.setitem(sys.modules, "numpy.linalg._umath_linalg", None)  # import now raises ImportError
    assert task._private_svd() is None
    monkeypatch.setattr(task, "_SVD_REDUCED", None)
    L = np.random.default_rng(5).normal(size=(3, 8, 6))
    for A in (L, L[0]):
        for got, want in zip(svd_reduced(A), np.linalg.svd(A, full_matrices=False)):
            np.testing.assert_array_equal(got, want)


def test_svd_reduced_uses_the_private_gufunc_where_numpy_has_it():
    """With this numpy the gufunc is found (else the measured gain written beside it is gone unnoticed)."""
    from vservo_sim.control import task

    assert task._SVD_REDUCED is not None
