"""Estimation of matching tensors from correspondences: recovery of the true tensors on
seeded scenes, the info dict, covariances, robust masks, batches and errors."""

import numpy as np
import pytest

import mvg

K = np.array([[800.0, 0.0, 320.0], [0.0, 780.0, 240.0], [0.0, 0.0, 1.0]])


def rotation(w):
    """Rodrigues: the rotation by angle |w| about w."""
    a = np.linalg.norm(w)
    if a == 0:
        return np.eye(3)
    k = w / a
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(a) * kx + (1 - np.cos(a)) * kx @ kx


def scene(seed, views, points, noise=0.0, plane=None):
    """Cameras `x ≃ K (R X + t)` around a box of points 4–8 units ahead (pixels ~ 640×480).

    With `plane = (a, b, c, d)` the points lie on `a x + b y + c z + d = 0` (c ≠ 0)."""
    rng = np.random.default_rng(seed)
    X = np.c_[rng.uniform(-2, 2, (points, 2)), rng.uniform(4, 8, points)]
    if plane is not None:
        a, b, c, d = plane
        X[:, 2] = -(a * X[:, 0] + b * X[:, 1] + d) / c
    Rs, ts, Ps, xs = [], [], [], []
    for v in range(views):
        R = rotation(rng.normal(0, 0.08, 3)) if v else np.eye(3)
        centre = np.r_[rng.uniform(-1, 1, 2), rng.uniform(-0.3, 0.3)] * (v > 0)
        t = -R @ centre
        P = K @ np.c_[R, t]
        y = (P @ np.c_[X, np.ones(points)].T).T
        Rs.append(R)
        ts.append(t)
        Ps.append(P)
        xs.append(y[:, :2] / y[:, 2:] + rng.normal(0, noise, (points, 2)))
    return {"P": np.array(Ps), "R": np.array(Rs), "t": np.array(ts), "X": X, "x": np.array(xs)}


def unit(a):
    return a / np.linalg.norm(a)


def scale_distance(a, b):
    """Distance between two tensors as points of projective space (sign and scale free)."""
    a, b = unit(np.asarray(a)), unit(np.asarray(b))
    return min(np.linalg.norm(a - b), np.linalg.norm(a + b))


def epipolar_distances(F, xi, xj):
    """Pixel distance of x_j from the epipolar line F x_i."""
    hi, hj = np.c_[xi, np.ones(len(xi))], np.c_[xj, np.ones(len(xj))]
    lines = hi @ F.T
    return np.abs(np.sum(hj * lines, axis=1)) / np.linalg.norm(lines[:, :2], axis=1)


def cofactor(F):
    return np.array(
        [[(-1) ** (i + j) * np.linalg.det(np.delete(np.delete(F, i, 0), j, 1)) for j in range(3)] for i in range(3)]
    )


# ---------------------------------------------------------------------------------------------
# Fundamental matrix


@pytest.mark.parametrize("seed", range(3))
def test_fundamental_8point_recovers_the_true_matrix(seed):
    s = scene(seed, 2, 60)
    F, info = mvg.estimate_fundamental(s["x"][0], s["x"][1])
    assert F.shape == (3, 3) and F.dtype == np.float64
    assert abs(np.linalg.norm(F) - 1) < 1e-12
    assert np.abs(F).max() == F.max(), "largest-magnitude entry positive"
    assert epipolar_distances(F, s["x"][0], s["x"][1]).max() < 1e-7
    truth = mvg.fundamental_from_cameras(s["P"][0], s["P"][1])
    assert scale_distance(F, truth) < 1e-9
    assert info["method"] == "8point" and info["correspondences"] == 60
    assert info["iterations"] == 0 and info["warnings"] == []
    assert info["cost"] < 1e-12 and info["rms_px"] < 1e-7
    assert "inliers" not in info and "covariance" not in info


def test_fundamental_accepts_lists_and_is_case_insensitive():
    s = scene(7, 2, 20)
    F1, _ = mvg.estimate_fundamental(s["x"][0].tolist(), s["x"][1].tolist(), "8POINT")
    F2, _ = mvg.estimate_fundamental(s["x"][0], s["x"][1], method="8point")
    assert np.array_equal(F1, F2)


def test_any_memory_layout_gives_the_same_result():
    # Fortran-ordered and strided inputs are read in logical order, like C-ordered ones.
    s = scene(8, 2, 30)
    xi, xj = s["x"][0], s["x"][1]
    F, _ = mvg.estimate_fundamental(np.ascontiguousarray(xi), np.ascontiguousarray(xj))
    Ff, _ = mvg.estimate_fundamental(np.asfortranarray(xi), np.asfortranarray(xj))
    wide_i = np.zeros((30, 4))
    wide_j = np.zeros((30, 4))
    wide_i[:, ::2], wide_j[:, ::2] = xi, xj
    Fs, _ = mvg.estimate_fundamental(wide_i[:, ::2], wide_j[:, ::2])
    assert np.array_equal(F, Ff) and np.array_equal(F, Fs)
    stacks = np.stack([xi, xi + 1.0]), np.stack([xj, xj + 1.0])
    Fb, _ = mvg.estimate_fundamental_batch(*stacks)
    Fbf, _ = mvg.estimate_fundamental_batch(*(np.asfortranarray(a) for a in stacks))
    assert np.array_equal(Fb, Fbf)


def test_fundamental_7point_returns_every_root():
    hits = 0
    for seed in range(6):
        s = scene(10 + seed, 2, 7)
        F, info = mvg.estimate_fundamental(s["x"][0], s["x"][1], method="7point")
        roots = info["roots"]
        assert len(roots) in (1, 3)
        assert np.array_equal(F, roots[0])
        for r in roots:
            assert r.shape == (3, 3)
            assert abs(np.linalg.det(unit(r))) < 1e-9
            assert epipolar_distances(r, s["x"][0], s["x"][1]).max() < 1e-6
        truth = mvg.fundamental_from_cameras(s["P"][0], s["P"][1])
        assert min(scale_distance(r, truth) for r in roots) < 1e-7, "the true F is one of the roots"
        hits += len(roots) == 3
    assert hits >= 1, "some seeded scene has three real roots"
    with pytest.raises(ValueError, match="exactly 7"):
        s = scene(1, 2, 9)
        mvg.estimate_fundamental(s["x"][0], s["x"][1], method="7point")


def test_fundamental_optimal_covariance_is_rank_7_in_the_unit_gauge():
    sigma = 0.5
    s = scene(3, 2, 150, noise=sigma)
    F, info = mvg.estimate_fundamental(s["x"][0], s["x"][1], method="optimal", sigma=sigma)
    assert abs(np.linalg.norm(F) - 1) < 1e-12
    assert abs(np.linalg.det(F)) < 1e-12, "rank 2"
    C = info["covariance"]
    assert C.shape == (9, 9)
    assert np.allclose(C, C.T, rtol=0, atol=1e-12 * np.abs(C).max())
    # In pixels the entries of F differ in scale by up to (image size)², so the rank is read
    # in standardized coordinates, where F' = Tj⁻ᵀ F Ti⁻¹ is an invertible linear map of F.
    Ti, Tj = (mvg.standardizing_transform(x) for x in s["x"][:2])
    M = np.kron(np.linalg.inv(Tj).T, np.linalg.inv(Ti).T)
    w = np.linalg.eigvalsh(M @ C @ M.T)
    assert w.min() > -1e-10 * w.max(), "positive semi-definite"
    assert np.sum(w > 1e-8 * w.max()) == 7, w
    # Its null space: the scale gauge (F itself) and the normal of det F = 0 (the cofactors).
    for v in (F.ravel(), unit(cofactor(F)).ravel()):
        assert np.linalg.norm(C @ v) < 1e-9 * np.linalg.norm(C)
    assert info["summary"]["termination"] in ("cost_converged", "step_converged", "gradient_converged")
    assert info["summary"]["converged"] is True
    assert info["iterations"] == info["summary"]["iterations"] >= 1
    # Maximum likelihood: residual floor σ √((n − 7)/n) per correspondence.
    floor = sigma * np.sqrt((150 - 7) / 150)
    assert 0.8 * floor < info["rms_px"] < 1.2 * floor
    ci, cj = info["corrected"]
    assert ci.shape == cj.shape == (150, 2)
    assert epipolar_distances(F, ci, cj).max() < 1e-6, "corrected pairs satisfy the constraint"
    truth = unit(mvg.fundamental_from_cameras(s["P"][0], s["P"][1]))
    F8, _ = mvg.estimate_fundamental(s["x"][0], s["x"][1], method="8point")
    assert scale_distance(F, truth) < 0.02
    assert scale_distance(F, F8) < 0.02


def test_fundamental_optimal_covariance_predicts_the_spread():
    """Monte Carlo over noise draws: the empirical covariance of F.ravel() matches the
    predicted one (total variance within statistical error for 60 draws)."""
    sigma = 0.5
    clean = scene(5, 2, 80)
    truth_F, truth_info = mvg.estimate_fundamental(clean["x"][0], clean["x"][1], method="optimal", sigma=sigma)
    rng = np.random.default_rng(99)
    samples = []
    for _ in range(60):
        xi = clean["x"][0] + rng.normal(0, sigma, (80, 2))
        xj = clean["x"][1] + rng.normal(0, sigma, (80, 2))
        F, _ = mvg.estimate_fundamental(xi, xj, method="optimal", sigma=sigma)
        samples.append(F.ravel() * np.sign(F.ravel() @ truth_F.ravel()))
    dev = np.array(samples) - truth_F.ravel()
    empirical = dev.T @ dev / len(samples)
    ratio = np.trace(empirical) / np.trace(truth_info["covariance"])
    assert 0.6 < ratio < 1.6, ratio


def test_fundamental_reduced_and_robust_kernels_run():
    s = scene(4, 2, 60, noise=0.3)
    Fd, _ = mvg.estimate_fundamental(s["x"][0], s["x"][1], method="optimal", sigma=0.3)
    Fr, info = mvg.estimate_fundamental(s["x"][0], s["x"][1], method="optimal", optimal="reduced", sigma=0.3)
    assert "corrected" not in info
    assert scale_distance(Fd, Fr) < 0.01
    for loss in ("huber", "cauchy", "total"):
        F, info = mvg.estimate_fundamental(
            s["x"][0], s["x"][1], method="optimal", sigma=0.3, loss=loss, loss_scale=2.0
        )
        assert scale_distance(F, Fd) < 0.01, loss
    with pytest.raises(ValueError, match="squared, huber, cauchy, total"):
        mvg.estimate_fundamental(s["x"][0], s["x"][1], method="optimal", loss="tukey")
    with pytest.raises(ValueError, match="loss_scale"):
        mvg.estimate_fundamental(s["x"][0], s["x"][1], method="optimal", loss="huber", loss_scale=-1.0)
    with pytest.raises(ValueError, match="direct, reduced"):
        mvg.estimate_fundamental(s["x"][0], s["x"][1], method="optimal", optimal="best")


def with_outliers(s, fraction, seed):
    """Replace a fraction of view j's points by uniform random pixels. Returns the new x_j
    and the true inlier mask, with `None` for replaced points that happen to lie within 4 px
    of their true epipolar line (they are consistent, neither inlier nor outlier)."""
    rng = np.random.default_rng(seed)
    xi, xj = s["x"][0], s["x"][1].copy()
    n = len(xi)
    bad = rng.choice(n, int(round(fraction * n)), replace=False)
    xj[bad] = np.c_[rng.uniform(0, 640, len(bad)), rng.uniform(0, 480, len(bad))]
    F = mvg.fundamental_from_cameras(s["P"][0], s["P"][1])
    d = epipolar_distances(F, xi, xj)
    truth = np.ones(n, dtype=object)
    truth[bad] = [None if d[k] < 4 else False for k in bad]
    return xj, truth


def precision_recall(mask, truth):
    known = np.array([t is not None for t in truth])
    t = np.array([bool(v) for v in truth])[known]
    m = mask[known]
    tp = np.sum(m & t)
    return tp / max(np.sum(m), 1), tp / np.sum(t)


@pytest.mark.parametrize("seed", range(2))
def test_fundamental_robust_finds_the_outliers(seed):
    s = scene(20 + seed, 2, 200, noise=0.5)
    xj, truth = with_outliers(s, 0.3, seed)
    F, info = mvg.estimate_fundamental(s["x"][0], xj, method="robust", sigma=0.5, seed=seed)
    mask = info["inliers"]
    assert mask.dtype == np.bool_ and mask.shape == (200,)
    assert info["inlier_count"] == mask.sum()
    precision, recall = precision_recall(mask, truth)
    assert precision >= 0.95 and recall >= 0.95, (precision, recall)
    assert scale_distance(F, mvg.fundamental_from_cameras(s["P"][0], s["P"][1])) < 0.02
    search = info["search"]
    assert search["trials"] >= 1 and search["models_evaluated"] >= 1
    assert isinstance(search["termination"], str)
    assert info["degeneracy"]["dominant_plane"] is False
    assert isinstance(info["degeneracy"]["note"], str)
    assert info["covariance"].shape == (9, 9)
    # Seeded: the same call gives the same answer; no refinement gives the consensus mask.
    F2, info2 = mvg.estimate_fundamental(s["x"][0], xj, method="robust", sigma=0.5, seed=seed)
    assert np.array_equal(F, F2) and np.array_equal(mask, info2["inliers"])
    _, raw = mvg.estimate_fundamental(s["x"][0], xj, method="robust", sigma=0.5, seed=seed, refine=False)
    assert "summary" not in raw and raw["inliers"].sum() >= 0.9 * mask.sum()


def forward_scene(seed, points, outliers, centre=(0.05, -0.03, 1.0)):
    """Camera j one unit ahead of camera i (epipoles near the image centre; another `centre`
    of camera j for other motions), σ = 1 px, a fraction `outliers` of the matches with one
    point replaced by a point uniform in the image."""
    rng = np.random.default_rng(seed)
    X = np.c_[rng.uniform(-3, 3, (points, 2)), rng.uniform(4, 9, points)]
    R = rotation(rng.normal(0, 0.02, 3))
    Ps = [K @ np.c_[np.eye(3), np.zeros(3)], K @ np.c_[R, -R @ np.array(centre)]]
    xs = []
    for P in Ps:
        y = (P @ np.c_[X, np.ones(points)].T).T
        xs.append(y[:, :2] / y[:, 2:] + rng.normal(0, 1.0, (points, 2)))
    truth = np.ones(points, bool)
    bad = rng.choice(points, int(outliers * points), replace=False)
    truth[bad] = False
    for k in bad:
        xs[rng.integers(2)][k] = rng.uniform(0, [640, 480])
    return Ps, xs[0], xs[1], truth


def test_fundamental_robust_parallax_gate_on_forward_motion():
    # Outliers near an epipole fit every F through it; the gate removes those whose depth ratio
    # puts the point behind a camera or at a camera centre, so fewer outliers are accepted and
    # the epipole is closer to the truth than with the gate switched off.
    gated, accepted_on, accepted_off, err_on, err_off = 0, 0, 0, 0.0, 0.0
    for seed in range(3):
        Ps, xi, xj, truth = forward_scene(40 + seed, 1000, 0.3)
        e_true = unit(mvg.epipole(Ps[1], Ps[0]))
        for gate in (True, False):
            F, info = mvg.estimate_fundamental(xi, xj, method="robust", seed=seed, parallax_gate=gate)
            mask, g = info["inliers"], info["degeneracy"]["parallax_gated"]
            assert isinstance(g, int) and (gate or g == 0), (gate, g)
            _, recall = precision_recall(mask, truth)
            assert recall >= 0.97, (seed, gate, recall)
            e = unit(np.linalg.svd(F)[2][-1])
            err = min(np.linalg.norm(e - e_true), np.linalg.norm(e + e_true))
            if gate:
                gated += g
                accepted_on += np.sum(mask & ~truth)
                err_on += err
            else:
                accepted_off += np.sum(mask & ~truth)
                err_off += err
    assert gated >= 3 and accepted_on < accepted_off, (gated, accepted_on, accepted_off)
    assert err_on < err_off, (err_on, err_off)


def sampson_cost(F, xi, xj):
    """Σ of the squared Sampson errors (px²) of the matches under F."""
    a, b = np.c_[xi, np.ones(len(xi))], np.c_[xj, np.ones(len(xj))]
    lj, li = a @ F.T, b @ F
    r = np.sum(b * lj, axis=1)
    return float(np.sum(r**2 / (lj[:, 0] ** 2 + lj[:, 1] ** 2 + li[:, 0] ** 2 + li[:, 1] ** 2)))


def test_fundamental_robust_relief_gate_on_lateral_motion():
    # Sideways motion: epipoles far outside the image, every depth ratio near 1. About 1 % of
    # the outliers land within the threshold of their epipolar line, anywhere along it; the
    # relief test of the default rules removes those far outside the scene's relief, so fewer
    # outliers are accepted and the cost of the true inliers comes much closer to that of the
    # optimal fit to them alone than with the gate switched off. The orientation test alone
    # never rejects for relief.
    relief, accepted_on, accepted_off, excess_on, excess_off = 0, 0, 0, 0.0, 0.0
    for seed in range(3):
        _, xi, xj, truth = forward_scene(50 + seed, 1000, 0.5, centre=(0.6, 0.02, 0.03))
        F_opt, _ = mvg.estimate_fundamental(xi[truth], xj[truth], method="optimal")
        floor = sampson_cost(F_opt, xi[truth], xj[truth])
        for gate in ("depth_and_relief", "cheirality", "off"):
            F, info = mvg.estimate_fundamental(xi, xj, method="robust", seed=seed, parallax_gate=gate)
            mask, d = info["inliers"], info["degeneracy"]
            assert isinstance(d["relief_gated"], int) and d["relief_gated"] <= d["parallax_gated"]
            _, recall = precision_recall(mask, truth)
            assert recall >= 0.97, (seed, gate, recall)
            excess = sampson_cost(F, xi[truth], xj[truth]) - floor
            if gate == "depth_and_relief":
                relief += d["relief_gated"]
                accepted_on += np.sum(mask & ~truth)
                excess_on += excess
            elif gate == "cheirality":
                assert d["relief_gated"] == 0, (seed, d["relief_gated"])
            else:
                assert d["parallax_gated"] == 0
                accepted_off += np.sum(mask & ~truth)
                excess_off += excess
    assert relief >= 3 and accepted_on < accepted_off, (relief, accepted_on, accepted_off)
    assert excess_on < 0.1 * excess_off, (excess_on, excess_off)


def test_robust_options_are_validated():
    s = scene(2, 2, 40)
    x0, x1 = s["x"][0], s["x"][1]
    with pytest.raises(ValueError, match="scores"):
        mvg.estimate_fundamental(x0, x1, method="robust", scores=np.ones(39))
    with pytest.raises(ValueError, match="parallax_gate.*cheirality"):
        mvg.estimate_fundamental(x0, x1, method="robust", parallax_gate="relief")
    with pytest.raises(ValueError, match="parallax_gate"):
        mvg.estimate_fundamental(x0, x1, method="robust", parallax_gate=3)
    with pytest.raises(ValueError, match="confidence"):
        mvg.estimate_fundamental(x0, x1, method="robust", confidence=1.5)
    with pytest.raises(ValueError, match="sigma"):
        mvg.estimate_fundamental(x0, x1, sigma=0.0)
    with pytest.raises(ValueError, match="max_trials"):
        mvg.estimate_fundamental(x0, x1, method="robust", max_trials=0)
    # PROSAC scores, SPRT and local optimization switches are accepted.
    F, info = mvg.estimate_fundamental(
        x0, x1, method="robust", scores=np.linspace(1, 0, 40), sprt=False, local_optimization=False
    )
    assert info["inlier_count"] == 40


# ---------------------------------------------------------------------------------------------
# Method names and their options


def method_inputs(function, method):
    """Noise-free inputs of `function` sized for `method` (the minimal methods take exactly
    their sample size)."""
    if function == "estimate_fundamental":
        s = scene(61, 2, 7 if method == "7point" else 30)
        return (s["x"][0], s["x"][1])
    if function == "estimate_homography":
        s = scene(62, 2, 30, plane=PLANE)
        return (s["x"][0], s["x"][1])
    if function == "estimate_essential":
        s = scene(63, 2, 5 if method == "5point" else 30)
        return (s["x"][0], s["x"][1], K)
    if function == "estimate_trifocal":
        return tuple(scene(64, 3, 30)["x"])
    return tuple(scene(65, 4, 30)["x"])


METHODS = [
    ("estimate_fundamental", m) for m in ("7point", "8point", "optimal", "robust")
] + [("estimate_homography", m) for m in ("dlt", "optimal", "robust")] + [
    ("estimate_essential", m) for m in ("5point", "8point", "optimal", "robust")
] + [("estimate_trifocal", m) for m in ("linear", "algebraic", "optimal", "robust")] + [
    ("estimate_quadrifocal", "linear")
]


@pytest.mark.parametrize("function, method", METHODS)
def test_every_method_name_runs_and_is_reported(function, method):
    args = method_inputs(function, method)
    model, info = getattr(mvg, function)(*args, method.upper(), sigma=0.5)
    assert info["method"] == method
    assert info["correspondences"] == len(args[0])
    assert abs(np.linalg.norm(model) - 1) < 1e-9
    assert ("inliers" in info) == (method == "robust")
    assert ("search" in info) == (method == "robust")
    assert info["rms_px"] < 1e-5, "noise-free data"


@pytest.mark.parametrize(
    "function, method, option, value",
    [
        ("estimate_homography", "robust", "parallax_gate", False),
        ("estimate_essential", "robust", "parallax_gate", False),
        ("estimate_trifocal", "robust", "parallax_gate", False),
        ("estimate_fundamental", "8point", "seed", 1),
        ("estimate_fundamental", "7point", "scores", np.ones(7)),
        ("estimate_fundamental", "8point", "parallax_gate", True),
        ("estimate_fundamental", "optimal", "max_trials", 10),
        ("estimate_fundamental", "optimal", "refine", False),
        ("estimate_fundamental", "robust", "loss", "huber"),
        ("estimate_fundamental", "robust", "max_iterations_typo", 3),
        ("estimate_homography", "dlt", "optimal", "reduced"),
        ("estimate_essential", "8point", "confidence", 0.9),
        ("estimate_trifocal", "optimal", "optimal", "reduced"),
        ("estimate_trifocal", "linear", "max_iterations", 5),
        ("estimate_quadrifocal", "linear", "seed", 0),
    ],
)
def test_an_option_the_method_does_not_use_is_refused(function, method, option, value):
    args = method_inputs(function, method)
    with pytest.raises(ValueError, match=f"^{option}: not an option of {function} with method"):
        getattr(mvg, function)(*args, method, **{option: value})


def test_the_refit_options_need_the_refit():
    s = scene(66, 2, 30)
    with pytest.raises(ValueError, match="^optimal: not an option"):
        mvg.estimate_fundamental(s["x"][0], s["x"][1], "robust", refine=False, optimal="reduced")
    with pytest.raises(ValueError, match="^max_iterations: not an option"):
        mvg.estimate_homography(s["x"][0], s["x"][1], "robust", refine=False, max_iterations=5)
    # With the refit they are taken.
    _, info = mvg.estimate_fundamental(s["x"][0], s["x"][1], "robust", optimal="reduced", max_iterations=5)
    assert info["iterations"] <= 5 * 4, "at most the refit rounds' iteration limits"


def test_batches_refuse_options_like_single_calls():
    x = np.array([scene(67 + b, 2, 20)["x"] for b in range(2)])
    with pytest.raises(ValueError, match="^parallax_gate: not an option of estimate_homography_batch"):
        mvg.estimate_homography_batch(x[:, 0], x[:, 1], "robust", parallax_gate=False)
    with pytest.raises(ValueError, match="^seed: not an option of estimate_fundamental_batch"):
        mvg.estimate_fundamental_batch(x[:, 0], x[:, 1], "8point", seed=3)
    with pytest.raises(ValueError, match="max_trials"):
        mvg.estimate_fundamental_batch(x[:, 0], x[:, 1], "robust", max_trials=0)


def test_a_wrongly_typed_option_names_itself():
    s = scene(68, 2, 20)
    with pytest.raises(TypeError, match="^seed: "):
        mvg.estimate_fundamental(s["x"][0], s["x"][1], "robust", seed="three")
    with pytest.raises(ValueError, match="max_iterations"):
        mvg.estimate_fundamental(s["x"][0], s["x"][1], "optimal", max_iterations=0)


# ---------------------------------------------------------------------------------------------
# Errors


def test_bad_input_raises_value_error_naming_the_argument():
    s = scene(1, 2, 20)
    x0, x1 = s["x"][0], s["x"][1]
    with pytest.raises(ValueError, match="xi"):
        mvg.estimate_fundamental(np.c_[x0, np.ones(20)], x1)
    with pytest.raises(ValueError, match="xj"):
        mvg.estimate_fundamental(x0, x1[:10])
    with pytest.raises(ValueError, match="xj"):
        mvg.estimate_homography(x0, x1.ravel())
    bad = x0.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="xi.*non-finite"):
        mvg.estimate_fundamental(bad, x1)
    with pytest.raises(ValueError, match="7point, 8point, optimal, robust"):
        mvg.estimate_fundamental(x0, x1, method="9point")
    with pytest.raises(ValueError, match="xk"):
        mvg.estimate_trifocal(x0, x1, x1[:5])
    with pytest.raises(ValueError, match="K"):
        mvg.estimate_essential(x0, x1, np.eye(2))
    with pytest.raises(ValueError, match="8 correspondences"):
        mvg.estimate_fundamental(x0[:6], x1[:6])
    with pytest.raises(TypeError):
        mvg.estimate_fundamental(x0, x1, "8point", 1.0)  # options are keyword-only


def test_degenerate_data_raise_degenerate_error():
    # All world points on one plane: the 8-point design has a 3-dimensional null space.
    s = scene(2, 2, 30, plane=(0.1, 0.2, -1.0, 6.0))
    with pytest.raises(mvg.DegenerateError, match="plane"):
        mvg.estimate_fundamental(s["x"][0], s["x"][1], method="8point")
    # Collinear points do not fix a homography.
    u = np.linspace(0, 500, 12)
    xi = np.c_[u, 0.5 * u + 20]
    xj = np.c_[1.1 * u + 3, 0.4 * u - 7]
    with pytest.raises(mvg.DegenerateError):
        mvg.estimate_homography(xi, xj)
    assert issubclass(mvg.DegenerateError, RuntimeError)


# ---------------------------------------------------------------------------------------------
# Homography

PLANE = (0.2, -0.1, -1.0, 6.0)


def test_homography_dlt_and_optimal_recover_the_plane_homography():
    s = scene(8, 2, 40, plane=PLANE)
    truth = mvg.homography_from_cameras(s["P"][0], s["P"][1], np.array(PLANE))
    H, info = mvg.estimate_homography(s["x"][0], s["x"][1])
    assert info["method"] == "dlt"
    assert scale_distance(H, truth) < 1e-9
    assert abs(np.linalg.norm(H) - 1) < 1e-12 and H[2, 2] > 0
    noisy = scene(8, 2, 40, noise=0.4, plane=PLANE)
    Ho, info = mvg.estimate_homography(noisy["x"][0], noisy["x"][1], method="optimal", sigma=0.4)
    # Estimation error of an 8-parameter fit to 40 pairs: ~σ √(8/40) per coordinate.
    assert rms(transfer_error(Ho, truth, s["x"][0])) < 0.4
    C = info["covariance"]
    Ti, Tj = (mvg.standardizing_transform(x) for x in noisy["x"][:2])
    M = np.kron(Tj, np.linalg.inv(Ti).T)  # H' = Tj H Ti⁻¹, row-major
    w = np.linalg.eigvalsh(M @ C @ M.T)
    assert C.shape == (9, 9) and np.sum(w > 1e-8 * w.max()) == 8, w
    assert np.linalg.norm(C @ Ho.ravel()) < 1e-9 * np.linalg.norm(C)


def test_homography_robust_finds_the_outliers():
    s = scene(9, 2, 150, noise=0.5, plane=PLANE)
    rng = np.random.default_rng(4)
    xj = s["x"][1].copy()
    bad = rng.choice(150, 45, replace=False)
    xj[bad] += rng.uniform(15, 60, (45, 1)) * unit_rows(rng.normal(size=(45, 2)))
    H, info = mvg.estimate_homography(s["x"][0], xj, method="robust", sigma=0.5)
    truth = np.ones(150, dtype=bool)
    truth[bad] = False
    m = info["inliers"]
    assert np.sum(m & truth) / m.sum() >= 0.95 and np.sum(m & truth) / truth.sum() >= 0.95
    truth_H = mvg.homography_from_cameras(s["P"][0], s["P"][1], np.array(PLANE))
    assert rms(transfer_error(H, truth_H, s["x"][0])) < 0.5, "px, for σ = 0.5 on ~100 inliers"


def transfer_error(H, G, x):
    """Pixel distance between the transfers of points x by H and by G."""
    h = np.c_[x, np.ones(len(x))]
    a, b = h @ H.T, h @ G.T
    return np.linalg.norm(a[:, :2] / a[:, 2:] - b[:, :2] / b[:, 2:], axis=1)


def rms(v):
    return np.sqrt(np.mean(np.square(v)))


def unit_rows(a):
    return a / np.linalg.norm(a, axis=1, keepdims=True)


# ---------------------------------------------------------------------------------------------
# Batches


def batch_of_pairs(b, n, noise, seed):
    return [scene(seed + k, 2, n, noise=noise) for k in range(b)]


def test_fundamental_batch_equals_single_calls():
    scenes = batch_of_pairs(6, 50, 0.3, 40)
    xis = np.array([s["x"][0] for s in scenes])
    xjs = np.array([s["x"][1] for s in scenes])
    for method in ("8point", "optimal", "robust"):
        Fs, info = mvg.estimate_fundamental_batch(xis, xjs, method, sigma=0.3)
        assert Fs.shape == (6, 3, 3)
        assert info["ok"].dtype == np.bool_ and info["ok"].all()
        assert info["errors"] == [None] * 6
        assert info["iterations"].shape == (6,)
        for b in range(6):
            F, single = mvg.estimate_fundamental(xis[b], xjs[b], method, sigma=0.3)
            assert np.array_equal(Fs[b], F), method
            assert info["cost"][b] == single["cost"] and info["rms_px"][b] == single["rms_px"]
            assert info["iterations"][b] == single["iterations"]
            if method == "robust":
                assert np.array_equal(info["inliers"][b], single["inliers"])
                assert info["inlier_count"][b] == single["inlier_count"]
        if method == "robust":
            assert info["inliers"].shape == (6, 50) and info["inliers"].dtype == np.bool_
        else:
            assert "inliers" not in info
        again, _ = mvg.estimate_fundamental_batch(xis, xjs, method, sigma=0.3)
        assert np.array_equal(Fs, again), "deterministic"


def test_a_failing_pair_does_not_fail_the_batch():
    scenes = batch_of_pairs(3, 30, 0.0, 50)
    xis = np.array([s["x"][0] for s in scenes])
    xjs = np.array([s["x"][1] for s in scenes])
    flat = scene(1, 2, 30, plane=PLANE)
    xis[1], xjs[1] = flat["x"][0], flat["x"][1]
    Fs, info = mvg.estimate_fundamental_batch(xis, xjs)
    assert info["ok"].tolist() == [True, False, True]
    assert np.isnan(Fs[1]).all() and np.isnan(info["cost"][1])
    assert info["errors"][0] is None and "degenerate" in info["errors"][1]
    assert np.array_equal(Fs[2], mvg.estimate_fundamental(xis[2], xjs[2])[0])
    # Homographies of the same batch: pair 1 is the planar one, the others are not planar
    # but still give a (poor) least-squares homography.
    Hs, hinfo = mvg.estimate_homography_batch(xis, xjs)
    assert hinfo["ok"].all()
    truth = mvg.homography_from_cameras(flat["P"][0], flat["P"][1], np.array(PLANE))
    assert scale_distance(Hs[1], truth) < 1e-9
    for b in range(3):
        assert np.array_equal(Hs[b], mvg.estimate_homography(xis[b], xjs[b])[0])


def test_batch_arguments_are_checked():
    x = np.zeros((2, 10, 2))
    with pytest.raises(ValueError, match="xjs"):
        mvg.estimate_fundamental_batch(x, np.zeros((2, 11, 2)))
    with pytest.raises(ValueError, match="xis"):
        mvg.estimate_fundamental_batch(np.zeros((10, 2)), np.zeros((10, 2)))
    with pytest.raises(ValueError, match="method"):
        mvg.estimate_homography_batch(x, x, "8point")
    with pytest.raises(ValueError, match="sigma"):
        mvg.estimate_fundamental_batch(x, x, sigma=-1.0)
    Fs, info = mvg.estimate_fundamental_batch(np.zeros((0, 10, 2)), np.zeros((0, 10, 2)))
    assert Fs.shape == (0, 3, 3) and info["ok"].shape == (0,)


# ---------------------------------------------------------------------------------------------
# Essential matrix


def relative_pose(s, i, j):
    R = s["R"][j] @ s["R"][i].T
    return R, s["t"][j] - R @ s["t"][i]


@pytest.mark.parametrize("method", ["8point", "optimal", "robust"])
def test_essential_recovers_the_relative_pose(method):
    s = scene(30, 2, 60)
    E, info = mvg.estimate_essential(s["x"][0], s["x"][1], K, method)
    R, t = relative_pose(s, 0, 1)
    assert abs(np.linalg.norm(E) - 1) < 1e-12
    assert scale_distance(E, np.cross(np.eye(3), t) @ R) < 1e-7  # [t]x R, row by row
    assert np.allclose(info["R"], R, atol=1e-7)
    assert np.allclose(info["t"] / np.linalg.norm(info["t"]), unit(t), atol=1e-7)
    if method != "8point":
        assert info["covariance"].shape == (5, 5)


def test_essential_5point_roots_and_separate_intrinsics():
    s = scene(31, 2, 5)
    R, t = relative_pose(s, 0, 1)
    E, info = mvg.estimate_essential(s["x"][0], s["x"][1], K, "5point")
    assert 1 <= len(info["roots"]) <= 10
    true_E = np.cross(np.eye(3), t) @ R
    assert min(scale_distance(r, true_E) for r in info["roots"]) < 1e-6
    # A second camera with other intrinsics: the pixels change, the pose does not.
    K2 = np.array([[650.0, 0.0, 300.0], [0.0, 640.0, 250.0], [0.0, 0.0, 1.0]])
    s = scene(32, 2, 40)
    R, t = relative_pose(s, 0, 1)
    y = (K2 @ np.linalg.inv(K) @ np.c_[s["x"][1], np.ones(40)].T).T
    xj = y[:, :2] / y[:, 2:]
    E, info = mvg.estimate_essential(s["x"][0], xj, K, K2=K2)
    assert np.allclose(info["R"], R, atol=1e-7)
    assert np.allclose(unit(info["t"]), unit(t), atol=1e-7)


# ---------------------------------------------------------------------------------------------
# Trifocal and quadrifocal tensors


@pytest.mark.parametrize("method", ["linear", "algebraic", "optimal"])
def test_trifocal_recovers_the_true_tensor(method):
    s = scene(40, 3, 30)
    T, info = mvg.estimate_trifocal(*s["x"], method=method)
    truth = mvg.trifocal_from_cameras(*s["P"])
    assert T.shape == (3, 3, 3)
    assert abs(np.linalg.norm(T) - 1) < 1e-12
    assert scale_distance(T, truth) < 1e-7
    cams = info["cameras"]
    assert cams.shape == (3, 3, 4)
    assert scale_distance(mvg.trifocal_from_cameras(*cams), T) < 1e-7
    assert info["rms_px"] < 1e-6


def test_trifocal_robust_rejects_outliers():
    s = scene(41, 3, 80, noise=0.3)
    x = s["x"].copy()
    rng = np.random.default_rng(2)
    bad = rng.choice(80, 16, replace=False)
    x[2, bad] += rng.uniform(20, 60, (16, 1)) * unit_rows(rng.normal(size=(16, 2)))
    T, info = mvg.estimate_trifocal(*x, method="robust", sigma=0.3)
    m = info["inliers"]
    assert not m[bad].any() and m.sum() >= 0.95 * (80 - 16)
    assert scale_distance(T, mvg.trifocal_from_cameras(*s["P"])) < 0.02


def test_quadrifocal_linear_recovers_the_true_tensor():
    s = scene(50, 4, 30)
    Q, info = mvg.estimate_quadrifocal(*s["x"])
    assert Q.shape == (3, 3, 3, 3)
    assert scale_distance(Q, mvg.quadrifocal_from_cameras(*s["P"])) < 1e-7
    assert info["method"] == "linear" and info["correspondences"] == 30
    if "cameras" in info:
        assert info["cameras"].shape == (4, 3, 4)
        assert scale_distance(mvg.quadrifocal_from_cameras(*info["cameras"]), Q) < 1e-6
    with pytest.raises(ValueError, match="x3"):
        mvg.estimate_quadrifocal(s["x"][0], s["x"][1], s["x"][2][:4], s["x"][3])
    with pytest.raises(mvg.DegenerateError):
        mvg.estimate_quadrifocal(*s["x"][:, :4])


def test_batch_releases_the_gil():
    """Another Python thread runs while a batch is computed. With a switch interval of 100 s
    the interpreter never takes the GIL from this thread between `inside.set()`, the call and
    `inside.clear()`, so the counter thread can see `inside` set only if the call itself
    released the GIL; if it held it, `seen` would stay 0 however often the loop runs."""
    import sys
    import threading
    import time

    s = scene(60, 2, 16, noise=0.5)
    rng = np.random.default_rng(0)
    B = 2000
    xis = s["x"][0] + rng.normal(0, 0.5, (B, 16, 2))
    xjs = s["x"][1] + rng.normal(0, 0.5, (B, 16, 2))
    inside, stop = threading.Event(), threading.Event()
    seen = [0]

    def counter():
        while not stop.is_set():
            if inside.is_set():
                seen[0] += 1
            time.sleep(1e-4)  # gives the GIL back at once, so the caller never waits on it

    old = sys.getswitchinterval()
    sys.setswitchinterval(100.0)
    t = threading.Thread(target=counter)
    t.start()
    try:
        for _ in range(200):
            inside.set()
            out = mvg.estimate_fundamental_batch(xis, xjs)
            inside.clear()
            if seen[0] > 0:
                break
    finally:
        stop.set()
        t.join()
        sys.setswitchinterval(old)
    assert out[0].shape == (B, 3, 3)
    assert seen[0] > 0, "no other Python thread ran during the batch: the GIL was held"
