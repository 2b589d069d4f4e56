"""Cameras, standardization, triangulation and resection."""

import numpy as np
import pytest

import mvg
from conftest import random_cameras


def test_centre_sign_convention():
    assert np.array_equal(mvg.camera_center(np.eye(3, 4)), [0, 0, 0, -1])


def test_decompose_and_compose_round_trip(rng):
    for p in random_cameras(rng, 10):
        k, r, t, s = mvg.decompose_camera(p)
        assert abs(np.linalg.det(r) - 1) < 1e-10
        assert np.all(np.diag(k) > 0) and k[2, 2] == 1.0
        assert np.allclose(np.tril(k, -1), 0)
        assert np.allclose(s * mvg.compose_camera(k, r, t), p, atol=1e-10)


def test_decompose_camera_at_infinity_is_degenerate():
    p = np.array([[1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
    with pytest.raises(mvg.DegenerateError):
        mvg.decompose_camera(p)


def test_standardizing_transforms(rng):
    pts = rng.uniform(0, 1000, (50, 2))
    t = mvg.standardizing_transform(pts)
    q = (t @ np.c_[pts, np.ones(50)].T).T[:, :2]
    assert np.allclose(q.mean(axis=0), 0, atol=1e-12)
    assert np.isclose(np.linalg.norm(q, axis=1).mean(), np.sqrt(2))
    u = mvg.standardizing_transform(pts, scheme="unit_box")
    q = (u @ np.c_[pts, np.ones(50)].T).T[:, :2]
    assert np.abs(q).max() <= 1 + 1e-12
    with pytest.raises(ValueError):
        mvg.standardizing_transform(pts, scheme="nope")


def test_triangulate_and_resect_recover_truth():
    s = mvg.synth("circular", views=6, points=30, noise=0.0, seed=4)
    X, depths = mvg.triangulate(s["P"], s["x"])
    Xe = X[:, :3] / X[:, 3:]
    assert np.allclose(Xe, s["X"], atol=1e-8)
    assert np.all(depths > 0)
    y = np.einsum("mij,nj->mni", s["P"], X)
    assert np.allclose(y[..., 2], depths)
    P, d = mvg.resect(s["X"], s["x"][0])
    ref = s["P"][0] / np.linalg.norm(s["P"][0])
    assert min(np.linalg.norm(P - ref), np.linalg.norm(P + ref)) < 1e-9
    assert np.all(d > 0)


def test_triangulate_missing_and_degenerate():
    s = mvg.synth("circular", views=4, points=10, noise=0.5, seed=1)
    x = s["x"].copy()
    x[1:, 0] = np.nan  # track 0 seen once
    X, depths = mvg.triangulate(s["P"], x)
    assert np.all(np.isnan(X[0])) and np.all(np.isfinite(X[1:]))
    assert np.isnan(depths[1, 0])
    x[0, 1, 0] = np.inf
    with pytest.raises(ValueError, match="infinity"):
        mvg.triangulate(s["P"], x)
    flat = s["X"].copy()
    flat[:, 2] = 0.0
    with pytest.raises(mvg.DegenerateError, match="coplanar"):
        mvg.resect(flat, s["x"][0])
