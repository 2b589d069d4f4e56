"""Projective factorization from Python: recovery of seeded scenes, options, errors."""

import numpy as np
import pytest

import mvg


def reprojection(P, X, x):
    y = np.einsum("mij,nj->mni", P, X)
    return np.linalg.norm(y[..., :2] / y[..., 2:] - x, axis=-1)


@pytest.mark.parametrize("protocol", ["lateral", "circular", "toward"])
def test_noise_free_scene_is_reconstructed_exactly(protocol):
    s = mvg.synth(protocol, views=10, points=50, noise=0.0, seed=3)
    P, X, info = mvg.factorize(s["x"])
    assert P.shape == (10, 3, 4) and X.shape == (50, 4)
    assert np.allclose(np.linalg.norm(P, axis=(1, 2)), 1.0)
    assert np.allclose(np.linalg.norm(X, axis=1), 1.0)
    assert reprojection(P, X, s["x"]).max() < 1e-6
    assert info["mean_error_px"] < 1e-6 and info["negative_depths"] == 0
    assert info["rank_gap"] is None or info["rank_gap"] > 1e6
    # The depths are those of the returned cameras and points.
    y = np.einsum("mij,nj->mni", P, X)
    assert np.allclose(info["depths"], y[..., 2])
    # Projectively equal to the truth: the aligned points match the Euclidean ones.
    cmp = mvg.compare_to_truth(X, s["X"], alignment="projective")
    assert cmp["error_3d_percent"] < 1e-6


SEEDS = range(100, 150)


def test_noisy_lateral_motion_matches_the_papers_claims():
    # ECCV'96 for lateral motion: a 2D error of the order of the noise, sigma1/sigma4 small and
    # a wide gap after the fourth singular value; each of 50 scenes is bounded on its own, the
    # residual against the maximum-likelihood floor sigma sqrt(1 - d/N).
    views, points = 10, 50
    floor = mvg.ml_residual_floor(1.0, 11 * views + 3 * points - 15, 2 * views * points)
    for seed in SEEDS:
        s = mvg.synth("lateral", views=views, points=points, noise=1.0, seed=seed)
        P, X, info = mvg.factorize(s["x"])
        err = reprojection(P, X, s["x"])
        assert abs(err.mean() - info["mean_error_px"]) < 1e-9
        ratio = np.sqrt(np.mean(err**2) / 2) / floor
        # (Measured on these seeds: ratio 1.00-1.14, sigma1/sigma4 1.8-2.9, gap 180-275.)
        assert 0.95 < ratio < 1.25, (seed, ratio)
        assert info["conditioning"] < 3.5 and info["rank_gap"] > 100, (seed, info)
        assert info["links"] == [(i, i + 1) for i in range(views - 1)]
        assert info["warnings"] == []


def test_options_change_the_method_and_iterations_help():
    s = mvg.synth("circular", views=10, points=50, noise=1.0, seed=4)
    x = s["x"]
    _, _, one = mvg.factorize(x)
    _, _, it = mvg.factorize(x, iterations=10)
    assert it["factorizations"] > 1 and it["mean_error_px"] <= one["mean_error_px"]
    _, _, par = mvg.factorize(x, chain="parallel", key=5)
    assert par["chain"] == "parallel" and all(i == 5 for i, _ in par["links"])
    _, _, aff = mvg.factorize(x, start="affine", iterations=50)
    assert aff["start"] == "affine" and aff["links"] == [] and aff["chain"] is None
    assert aff["history_px"][-1] < aff["history_px"][0]
    _, _, sub = mvg.factorize(x, rank4="subspace", balancing="depths", standardization="unit_box")
    assert sub["rank4_method"] == "subspace" and sub["balancing"] == "depths"
    assert sub["mean_error_px"] < 2 * one["mean_error_px"]
    _, _, rob = mvg.factorize(x, pair_method="robust", sigma=1.0, seed=2)
    assert rob["mean_error_px"] < 2 * one["mean_error_px"]


def test_bad_input_and_options_are_refused():
    s = mvg.synth("lateral", views=4, points=20, noise=0.5, seed=1)
    x = s["x"].copy()
    with pytest.raises(ValueError, match="chain"):
        mvg.factorize(x, chain="zigzag")
    with pytest.raises(ValueError, match="rank4"):
        mvg.factorize(x, rank4="qr")
    with pytest.raises(ValueError, match="at least 8 points"):
        mvg.factorize(x[:, :7])
    with pytest.raises(ValueError, match="x"):
        mvg.factorize(x[:, :, 0])
    x[2, 5] = np.nan
    with pytest.raises(ValueError, match="track 5 is not seen in view 2"):
        mvg.factorize(x)
    # Identical views: no parallax, the pair estimate is degenerate.
    same = np.repeat(s["x"][:1], 3, axis=0)
    with pytest.raises(mvg.DegenerateError):
        mvg.factorize(same)


def project(P, X):
    y = np.einsum("mij,nj->mni", P, np.c_[X, np.ones(len(X))])
    return y[..., :2] / y[..., 2:]


def test_points_and_lines_are_factorized_together():
    s = mvg.synth("arc", views=8, points=40, noise=0.0, seed=6)
    rng = np.random.default_rng(1)
    A, B = rng.uniform(-1, 1, (20, 3)), rng.uniform(-1, 1, (20, 3))
    a, b = project(s["P"], A), project(s["P"], B)
    segments = np.concatenate([a, b], axis=-1)
    P, X, L, info = mvg.factorize_lines(s["x"], segments)
    assert P.shape == (8, 3, 4) and X.shape == (40, 4) and L.shape == (20, 2, 4)
    assert info["point_error_px"] < 1e-6 and info["line_error_px"] < 1e-6
    # Each reconstructed line projects through its image segment's ends.
    for i in range(8):
        for k in range(20):
            l = np.cross(P[i] @ L[k, 0], P[i] @ L[k, 1])
            l /= np.linalg.norm(l[:2])
            for e in (a[i, k], b[i, k]):
                assert abs(l @ np.r_[e, 1.0]) < 1e-6
    noisy = segments + rng.uniform(-1, 1, segments.shape)
    x = s["x"] + rng.uniform(-1, 1, s["x"].shape)
    _, _, _, one = mvg.factorize_lines(x, noisy)
    _, _, _, it = mvg.factorize_lines(x, noisy, chain="parallel", iterations=2)
    # One-shot serial transfer: ~1.7 px here (line 17 passes near an epipolar plane and is
    # flagged); the refined parallel transfer puts the via-points back on their lines.
    assert one["line_error_px"] < 3.0 and it["line_error_px"] < one["line_error_px"], (one, it)
    assert all(isinstance(k, int) and isinstance(why, str) for k, why in one["flagged"])
    assert it["factorizations"] == 3 and all(i == 0 for i, _ in it["links"])
    with pytest.raises(ValueError, match="segments"):
        mvg.factorize_lines(x, noisy[:, :, :3])
    bad = noisy.copy()
    bad[1, 3] = [5.0, 5.0, 5.0, 5.0]
    with pytest.raises(ValueError, match="line 3 in view 1"):
        mvg.factorize_lines(x, bad)


def test_house_lines_load_and_factorize_with_the_points(data_dir, tmp_path):
    house = data_dir / "house"
    seg = mvg.load_lines(house)
    x = mvg.load_tracks(house)
    assert seg.shape == (10, 30, 4) and x.shape[0] == 10
    assert int(np.isfinite(seg[..., 0]).sum()) == 223
    # Views 0-4: the points and lines seen in all five.
    views = range(5)
    pts = np.isfinite(x[views, :, 0]).all(axis=0)
    lines = np.isfinite(seg[views, :, 0]).all(axis=0)
    assert lines.sum() == 26
    P, X, L, info = mvg.factorize_lines(x[views][:, pts], seg[views][:, lines], iterations=1)
    # Sub-pixel line fit, computed here from the result (a wrong sign or scale gives tens of
    # pixels), and it agrees with the reported one.
    errs = []
    for i in views:
        for k, s in enumerate(seg[i, lines]):
            l = np.cross(P[i] @ L[k, 0], P[i] @ L[k, 1])
            l /= np.linalg.norm(l[:2])
            errs += [abs(l @ np.r_[s[:2], 1.0]), abs(l @ np.r_[s[2:], 1.0])]
    assert np.mean(errs) < 1.0 and abs(np.mean(errs) - info["line_error_px"]) < 1e-9
    assert all(isinstance(k, int) for k, _ in info["flagged"])
    assert info["warnings"] == [] and info["factorizations"] == 2
    # The lines travel through the reconstruction file.
    full = np.full((30, 2, 4), np.nan)
    full[lines] = L
    Pf = np.full((10, 3, 4), np.nan)
    Pf[list(views)] = P
    Xf = np.full((x.shape[1], 4), np.nan)
    Xf[pts] = X
    rec = mvg.Reconstruction(Pf, Xf, L=full)
    rec.save(tmp_path / "rec.json")
    back = mvg.Reconstruction.load(tmp_path / "rec.json")
    assert back.L.shape == (30, 2, 4)
    assert np.array_equal(np.isnan(back.L), np.isnan(full))
    assert np.allclose(back.L[lines], L, rtol=0, atol=1e-15)
    assert mvg.Reconstruction(Pf, Xf).L.shape == (0, 2, 4)
    k0 = int(np.flatnonzero(lines)[0])
    bad = full.copy()
    bad[k0, 0, 1] = np.nan
    with pytest.raises(ValueError, match=f"line {k0} is partly NaN"):
        mvg.Reconstruction(Pf, Xf, L=bad)
    with pytest.raises(ValueError, match="nview-lines"):
        mvg.load_lines(tmp_path)
