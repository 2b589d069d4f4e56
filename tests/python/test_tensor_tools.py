"""Cameras and poses from estimated tensors, line transfer and the differential F update."""

import numpy as np
import pytest

import mvg
from test_estimate import K, rotation, scene


def unit(a):
    a = np.asarray(a, dtype=float).ravel()
    return a / np.linalg.norm(a)


def same_up_to_scale(a, b, tol=1e-8):
    a, b = unit(a), unit(b)
    return min(np.linalg.norm(a - b), np.linalg.norm(a + b)) < tol


def test_cameras_from_trifocal_reproduce_the_tensor():
    s = scene(3, 3, 30)
    T = mvg.trifocal_from_cameras(*s["P"][:3])
    P = mvg.cameras_from_trifocal(T)
    assert P.shape == (3, 3, 4)
    assert np.allclose(P[0], np.c_[np.eye(3), np.zeros(3)])
    assert same_up_to_scale(mvg.trifocal_from_cameras(*P), T)


def test_cameras_from_quadrifocal_reproduce_the_tensor():
    s = scene(4, 4, 30)
    Q = mvg.quadrifocal_from_cameras(*s["P"][:4])
    P = mvg.cameras_from_quadrifocal(Q)
    assert P.shape == (4, 3, 4)
    assert same_up_to_scale(mvg.quadrifocal_from_cameras(*P), Q, 1e-6)


def test_transfer_line_matches_the_cameras():
    s = scene(5, 3, 10)
    P = s["P"]
    T = mvg.trifocal_from_cameras(*P[:3])
    # A world line through two points; its images in views j, k transfer to its image in i.
    X1, X2 = np.array([0.3, -0.2, 5.0, 1.0]), np.array([-0.5, 0.4, 6.5, 1.0])
    line = lambda p: np.cross(p @ X1, p @ X2)
    assert same_up_to_scale(mvg.transfer_line(T, line(P[1]), line(P[2])), line(P[0]))


def test_decompose_essential_contains_the_true_pose():
    R = rotation(np.array([0.05, -0.1, 0.02]))
    t = unit([0.3, -0.1, 0.9])
    E = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]]) @ R
    poses = mvg.decompose_essential(E)
    assert len(poses) == 4
    assert any(np.allclose(Rk, R, atol=1e-9) and np.allclose(tk, t, atol=1e-9) for Rk, tk in poses)
    with pytest.raises(mvg.DegenerateError):
        mvg.decompose_essential(np.zeros((3, 3)))


@pytest.mark.parametrize("seed", range(100, 150))
def test_update_fundamental_converges_to_consistency(seed):
    # Started off the rank-2 variety near the optimum, four updates restore det F = 0 and land
    # on the optimum again, on every scene.
    s = scene(seed, 2, 60, noise=0.5)
    xi, xj = s["x"][0], s["x"][1]
    F, _ = mvg.estimate_fundamental(xi, xj, "optimal", sigma=0.5)
    G = F * (1 + 1e-3 * np.arange(9).reshape(3, 3))
    for _ in range(4):
        G, info = mvg.update_fundamental(G, xi, xj, sigma=0.5)
    assert info["det_residual"] < 1e-10
    assert same_up_to_scale(G, F, 1e-3)


def test_update_fundamental_refuses_a_zero_matrix():
    s = scene(8, 2, 60, noise=0.5)
    xi, xj = s["x"][0], s["x"][1]
    with pytest.raises(ValueError):
        mvg.update_fundamental(np.zeros((3, 3)), xi, xj)
