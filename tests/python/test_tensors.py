"""Tensors from cameras equal the minor formulas of docs/conventions.md, scale included."""

import itertools

import numpy as np
import pytest

import mvg
from conftest import random_cameras


def fundamental_reference(pi, pj):
    f = np.zeros((3, 3))
    for a, b in itertools.product(range(3), range(3)):
        rows = np.vstack([np.delete(pi, a, axis=0), np.delete(pj, b, axis=0)])
        f[b, a] = (-1) ** (a + b) * np.linalg.det(rows)
    return f


def trifocal_reference(pi, pj, pk):
    t = np.zeros((3, 3, 3))
    for a, b, c in itertools.product(range(3), range(3), range(3)):
        rows = np.vstack([np.delete(pi, a, axis=0), pj[b], pk[c]])
        t[a, b, c] = (-1) ** a * np.linalg.det(rows)
    return t


def centre(p):
    return np.array([(-1) ** k * np.linalg.det(np.delete(p, k, axis=1)) for k in range(4)])


def skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


@pytest.mark.parametrize("seed", range(20))
def test_fundamental_matches_formula_scale_included(seed):
    pi, pj = random_cameras(np.random.default_rng(seed), 2)
    f = mvg.fundamental_from_cameras(pi, pj)
    ref = fundamental_reference(pi, pj)
    assert np.linalg.norm(f - ref) <= 1e-9 * np.linalg.norm(ref)
    # Equal to [e_i^j]x Pj Pi^+ exactly, scale included.
    e = pj @ centre(pi)
    assert np.allclose(f, skew(e) @ pj @ np.linalg.pinv(pi), rtol=0, atol=1e-9 * np.linalg.norm(f))


@pytest.mark.parametrize("seed", range(20))
def test_trifocal_matches_formula_scale_included(seed):
    pi, pj, pk = random_cameras(np.random.default_rng(100 + seed), 3)
    t = mvg.trifocal_from_cameras(pi, pj, pk)
    ref = trifocal_reference(pi, pj, pk)
    assert t.shape == (3, 3, 3)
    assert np.linalg.norm(t - ref) <= 1e-9 * np.linalg.norm(ref)


def test_depth_relations_hold_with_ratio_one(rng):
    pi, pj, pk = random_cameras(rng, 3)
    X = np.append(rng.uniform(-1, 1, 3), 1.0)
    yi, yj, yk = pi @ X, pj @ X, pk @ X
    f = mvg.fundamental_from_cameras(pi, pj)
    e_ij, e_ik = mvg.epipole(pi, pj), mvg.epipole(pi, pk)
    assert np.allclose(f @ yi, np.cross(e_ij, yj), atol=1e-10 * np.linalg.norm(f) * np.linalg.norm(yi))
    t = mvg.trifocal_from_cameras(pi, pj, pk)
    m = np.einsum("a,abc->bc", yi, t)
    assert np.allclose(m, np.outer(e_ij, yk) - np.outer(yj, e_ik), atol=1e-10 * np.linalg.norm(t) * np.linalg.norm(yi))


def test_quadrifocal_and_transfer(rng):
    cams = random_cameras(rng, 4)
    q = mvg.quadrifocal_from_cameras(*cams)
    assert q.shape == (3, 3, 3, 3)
    X = np.append(rng.uniform(-1, 1, 3), 1.0)
    lines = [np.cross(p @ X, rng.uniform(-1, 1, 3)) for p in cams]
    value = np.einsum("abcd,a,b,c,d->", q, *lines)
    assert abs(value) <= 1e-9 * np.linalg.norm(q) * np.prod([np.linalg.norm(l) for l in lines])
    t = mvg.trifocal_from_cameras(*cams[:3])
    xk = mvg.transfer_point(t, cams[0] @ X, cams[1] @ X)
    truth = cams[2] @ X
    assert np.allclose(xk / xk[2], truth / truth[2], atol=1e-8)


def test_plane_homography(rng):
    pi, pj = random_cameras(rng, 2)
    plane = np.array([0.1, -0.2, 1.0, 0.3])
    h = mvg.homography_from_cameras(pi, pj, plane)
    x, y = rng.uniform(-1, 1, 2)
    X = np.array([x, y, -(0.1 * x - 0.2 * y + 0.3), 1.0])
    a, b = h @ (pi @ X), pj @ X
    assert np.allclose(a / a[2], b / b[2], atol=1e-9)


def test_bad_shapes_raise_value_error():
    p = np.eye(3, 4)
    with pytest.raises(ValueError, match="Pi"):
        mvg.fundamental_from_cameras(np.eye(3), p)
    with pytest.raises(ValueError, match="non-finite"):
        mvg.fundamental_from_cameras(np.full((3, 4), np.nan), p)
    # Lists are accepted like arrays.
    assert mvg.fundamental_from_cameras(p.tolist(), p.tolist()).shape == (3, 3)
