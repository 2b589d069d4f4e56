"""Projective bundle adjustment from Python: the ML floor on scenes with missing data, losses,
errors."""

import numpy as np
import pytest

import mvg

SEEDS = range(300, 350)


def rotation(w):
    """Rodrigues: the rotation by the angle |w| about w."""
    a = np.linalg.norm(w)
    k = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) / a
    return np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k


def perturbed_start(s, seed, angle=2e-3, shift=0.5):
    """The true cameras, each turned by about `angle` rad and moved by `shift` scene units
    per axis, and the true points, each moved by `shift` per axis (the scene's radius is
    100, its distance 200)."""
    rng = np.random.default_rng(seed)
    P = np.stack([
        K @ np.c_[rotation(angle * rng.standard_normal(3)) @ R, t + shift * rng.standard_normal(3)]
        for K, R, t in zip(s["K"], s["R"], s["t"])
    ])
    X = s["X"] + shift * rng.standard_normal(s["X"].shape)
    return P, np.c_[X, np.ones(len(X))]


def test_reaches_the_ml_optimum_with_half_the_entries_missing():
    # Each of 50 scenes (10 views, 200 points, 50 % missing, sigma = 1 px) on its own. At the
    # optimum E / sigma^2 follows chi^2 with k = 2V - d degrees of freedom (d = 11m + 3n - 15):
    # within 3.3 sqrt(2k) of k (two-sided 99.9 %), i.e. the normalized cost at the floor
    # sigma sqrt(1 - d/2V) up to the spread of the noise; and never above the cost of the
    # true cameras and points, which a least-squares optimum must beat.
    off, above_truth = [], 0
    d = mvg.projective_dof(10, 200)
    for seed in SEEDS:
        s = mvg.synth("circular", views=10, points=200, noise=1.0, seed=seed, missing=0.5)
        x = s["x"]
        V = int(np.isfinite(x[..., 0]).sum())
        P, X, info = mvg.bundle_adjust(*perturbed_start(s, seed), x)
        assert info["observations"] == V
        assert info["termination"] in ("cost_converged", "gradient_converged", "step_converged")
        assert info["summary"]["final_cost"] < info["summary"]["initial_cost"]
        assert P.shape == (10, 3, 4) and X.shape == (200, 4)
        E = 2 * V * info["normalized_cost_px"] ** 2
        k = 2 * V - d
        if abs(E - k) > 3.3 * np.sqrt(2 * k):
            off.append((seed, E / k))
        truth = mvg.reprojection_stats(s["P"], np.c_[s["X"], np.ones(200)], x)
        above_truth += info["normalized_cost_px"] > truth["normalized_cost_px"]
    assert len(off) <= 1, f"{len(off)} of 50 outside the chi-square band: {off}"
    assert above_truth == 0, f"{above_truth} of 50 above the truth's cost"


def test_returned_figures_are_those_of_the_returned_cameras():
    s = mvg.synth("circular", views=8, points=120, noise=1.0, seed=7, missing=0.4)
    P, X, info = mvg.bundle_adjust(*perturbed_start(s, 7), s["x"])
    stats = mvg.reprojection_stats(P, X, s["x"])
    assert np.isclose(stats["normalized_cost_px"], info["normalized_cost_px"], rtol=1e-9)
    assert np.allclose(np.linalg.norm(P, axis=(1, 2)), 1.0)
    assert np.allclose(np.linalg.norm(X, axis=1), 1.0)
    assert info["per_view_rms_px"].shape == (8,)
    assert info["fixed_view"] != info["restricted_view"]
    # The dense and the sparse reduced system reach the same minimum.
    _, _, sparse = mvg.bundle_adjust(*perturbed_start(s, 7), s["x"], reduced="sparse")
    _, _, dense = mvg.bundle_adjust(*perturbed_start(s, 7), s["x"], reduced="dense")
    assert np.isclose(sparse["normalized_cost_px"], dense["normalized_cost_px"], rtol=1e-9)


def test_a_robust_loss_resists_gross_outliers():
    # 3 % of the observations displaced by 25-50 px: the error of the result against the
    # noise-free tracks, per scene, is much smaller with the Cauchy loss than with squares.
    worse = 0
    for seed in range(400, 420):
        s = mvg.synth(
            "circular", views=10, points=150, noise=1.0, seed=seed, missing=0.3,
            outliers=0.03, outlier_px=50.0,
        )
        start = perturbed_start(s, seed)
        clean = s["x_clean"]

        def error(P, X):
            y = np.einsum("mij,nj->mni", P, X)
            d = np.linalg.norm(y[..., :2] / y[..., 2:] - clean, axis=-1)
            return np.sqrt(np.nanmean(d**2))

        Pq, Xq, _ = mvg.bundle_adjust(*start, s["x"])
        Pc, Xc, _ = mvg.bundle_adjust(*start, s["x"], loss="cauchy", loss_scale=2.0)
        worse += error(Pc, Xc) > 0.5 * error(Pq, Xq)
    assert worse <= 1, f"{worse} of 20 scenes"


def test_bad_input_is_refused():
    s = mvg.synth("circular", views=6, points=60, noise=1.0, seed=1, missing=0.2)
    P, X = perturbed_start(s, 1)
    X_bad = X.copy()
    X_bad[3] = np.nan
    with pytest.raises(ValueError, match="row 3"):
        mvg.bundle_adjust(P, X_bad, s["x"])
    with pytest.raises(ValueError, match="loss"):
        mvg.bundle_adjust(P, X, s["x"], loss="tukey")
    with pytest.raises(ValueError, match="reduced"):
        mvg.bundle_adjust(P, X, s["x"], reduced="qr")
    with pytest.raises(ValueError):
        mvg.bundle_adjust(P[:5], X, s["x"])
    x = s["x"].copy()
    x[1:, 0] = np.nan  # track 0 seen in one view only
    with pytest.raises(mvg.DegenerateError, match="track"):
        mvg.bundle_adjust(P, X, x)
