"""Track files, reconstruction files, metrics and synthetic scenes."""

import json

import numpy as np
import pytest

import mvg

COUNTS = {
    "house": (10, 672, 2846),
    "corridor": (11, 737, 4035),
    "merton1": (3, 717, 1675),
    "merton2": (3, 475, 1117),
    "merton3": (3, 575, 1277),
    "library": (3, 667, 1416),
    "wadham": (5, 1331, 3019),
    "dinosaur/points.txt": (36, 4983, 16432),
    "dinosaur_trimmed/rotdino.M_inliers.txt": (36, 319, 2651),
}


FORMATS = {"dinosaur/points.txt": "viff", "dinosaur_trimmed/rotdino.M_inliers.txt": "matrix"}


@pytest.mark.parametrize("name", sorted(COUNTS))
def test_load_every_dataset(data_dir, name):
    assert mvg.detect_track_format(data_dir / name) == FORMATS.get(name, "vgg")
    x = mvg.load_tracks(data_dir / name)
    m, n, v = COUNTS[name]
    assert x.shape == (m, n, 2)
    assert int(np.isfinite(x[..., 0]).sum()) == v
    assert np.array_equal(np.isnan(x[..., 0]), np.isnan(x[..., 1]))


def test_load_tracks_errors(tmp_path):
    with pytest.raises(ValueError, match="nothing.csv"):
        mvg.load_tracks(tmp_path / "nothing.csv", format="csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("view,track,x,y\n0,0,1,2\n0,0,3,4\n")
    with pytest.raises(ValueError, match=r"bad.csv:3"):
        mvg.load_tracks(bad)
    with pytest.raises(ValueError, match="format"):
        mvg.load_tracks(bad, format="nope")


BAD_FILES = {
    "csv": ({"t.csv": "view,track,x,y\n0,0,1,2\n0,1,inf,2\n"}, "t.csv", r"t\.csv:3.*non-finite"),
    "viff": ({"v.txt": "1 2 -1 -1\n3 4 nan 6\n"}, "v.txt", r"v\.txt:2.*NaN"),
    "matrix": ({"m.txt": "1 0 3\n4 0\n"}, "m.txt", r"m\.txt:2.*ragged"),
    "vgg": (
        {"a.000.corners": "1 2\n", "a.001.corners": "3 4\n", "a.nview-corners": "0 0\n0 0\n"},
        ".",
        r"a\.nview-corners:2.*duplicate",
    ),
}


@pytest.mark.parametrize("fmt", sorted(BAD_FILES))
def test_bad_track_files_name_the_file_line_and_reason(tmp_path, fmt):
    files, name, message = BAD_FILES[fmt]
    for f, body in files.items():
        (tmp_path / f).write_text(body)
    for given in (fmt, "auto"):
        with pytest.raises(ValueError, match=message):
            mvg.load_tracks(tmp_path / name, format=given)


def test_bad_line_files_name_the_file_line_and_reason(tmp_path):
    (tmp_path / "x.000.lines").write_text("0 0 5 5\n")
    (tmp_path / "x.001.lines").write_text("0 0 1 nan\n")
    (tmp_path / "x.nview-lines").write_text("0 0\n")
    with pytest.raises(ValueError, match=r"x\.001\.lines:1.*NaN"):
        mvg.load_lines(tmp_path)
    (tmp_path / "x.001.lines").write_text("0 0 1 1\n")
    (tmp_path / "x.nview-lines").write_text("0 0\n0 3\n")
    with pytest.raises(ValueError, match=r"x\.nview-lines:2.*out of range"):
        mvg.load_lines(tmp_path)
    (tmp_path / "x.nview-lines").write_text("0 0\n")
    seg = mvg.load_lines(tmp_path / "x.nview-lines")
    assert seg.shape == (2, 1, 4) and np.array_equal(seg[1, 0], [0, 0, 1, 1])


def test_save_and_load_tracks_round_trip(tmp_path):
    s = mvg.synth("arc", views=5, points=20, seed=2)
    x = s["x"].copy()
    x[2, 3] = np.nan
    mvg.save_tracks(tmp_path / "t.csv", x)
    y = mvg.load_tracks(tmp_path / "t.csv")
    assert np.array_equal(np.isnan(x), np.isnan(y))
    assert np.array_equal(x[np.isfinite(x)], y[np.isfinite(y)])


def test_reconstruction_save_load(tmp_path):
    s = mvg.synth("cone", seed=3)
    X = np.c_[s["X"], np.ones(len(s["X"]))]
    X[0] = np.nan
    rec = mvg.Reconstruction(s["P"], X, K=s["K"], R=s["R"], t=s["t"], stats={"note": "truth"})
    assert rec.frame == "metric"
    rec.save(tmp_path / "r.json")
    back = mvg.Reconstruction.load(tmp_path / "r.json")
    assert np.allclose(back.P, s["P"]) and np.array_equal(np.isnan(back.X), np.isnan(X))
    assert np.allclose(back.K, s["K"]) and back.stats["note"] == "truth"
    doc = json.loads(back.to_json())
    assert doc["format"] == "mvg.reconstruction" and doc["version"] == 1
    assert len(doc["points"]) == len(X) - 1
    proj = mvg.Reconstruction(s["P"], X)
    assert proj.frame == "projective" and proj.K is None
    with pytest.raises(ValueError):
        mvg.Reconstruction(s["P"], X, K=s["K"])
    with pytest.raises(ValueError):
        mvg.Reconstruction.from_json('{"format": "other"}')


def test_normalized_cost_reports_the_noise():
    s = mvg.synth("circular", views=20, points=100, noise=0.5, seed=9)
    X = np.c_[s["X"], np.ones(len(s["X"]))]
    st = mvg.reprojection_stats(s["P"], X, s["x"])
    assert st["observations"] == 2000
    assert abs(st["normalized_cost_px"] / 0.5 - 1) < 0.1
    assert np.isclose(st["rms_point_px"], np.sqrt(2) * st["normalized_cost_px"])
    assert np.isclose(mvg.normalized_cost(s["P"], X, s["x"]), st["normalized_cost_px"])
    assert np.isclose(mvg.rms_point(s["P"], X, s["x"]), st["rms_point_px"])
    assert np.isclose(mvg.ml_residual_floor(1.0, 3, 12), np.sqrt(0.75))
    assert mvg.projective_dof(10, 50) == 110 + 150 - 15


def test_alignment_recovers_transforms(rng):
    src = rng.uniform(-1, 1, (30, 3))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    dst = 2.5 * src @ q.T + [1, 2, 3]
    s, r, t = mvg.align_similarity(src, dst)
    assert np.isclose(s, 2.5) and np.allclose(r, q) and np.allclose(t, [1, 2, 3])
    h = np.eye(4) + 0.1 * rng.normal(size=(4, 4))
    Xh = np.c_[src, np.ones(30)] @ np.linalg.inv(h).T
    H = mvg.align_projective(Xh, src)
    back = Xh @ H.T
    assert np.allclose(back[:, :3] / back[:, 3:], src, atol=1e-8)
    cmp = mvg.compare_to_truth(Xh, src)
    assert cmp["error_3d_percent"] < 1e-6 and cmp["aligned_by"] == "projective"
    with pytest.raises(mvg.DegenerateError):
        mvg.align_similarity(np.zeros((5, 3)), np.zeros((5, 3)))


def test_synth_is_seeded_and_validated():
    a = mvg.synth("lateral", seed=1)
    b = mvg.synth("lateral", seed=1)
    c = mvg.synth("lateral", seed=2)
    assert np.array_equal(a["x"], b["x"]) and not np.array_equal(a["x"], c["x"])
    assert a["x"].shape == (10, 50, 2)
    p = mvg.synth("plane", seed=1)
    X = np.c_[p["X"], np.ones(len(p["X"]))]
    assert np.allclose(X @ p["plane"], 0, atol=1e-9)
    with pytest.raises(ValueError, match="protocol"):
        mvg.synth("nope")
    with pytest.raises(ValueError):
        mvg.synth("circular", views=1)
    with pytest.raises(ValueError):
        mvg.synth("circular", noise=-1)


def test_synth_outliers_and_missing():
    s = mvg.synth("arc", views=10, points=50, seed=4, outliers=0.1, missing=0.3)
    seen = np.isfinite(s["x"][..., 0])
    assert abs(1 - seen.mean() - 0.3) < 0.01
    assert np.all(seen.sum(axis=0) >= 2)
    assert len(s["outliers"]) == round(0.1 * seen.sum())
    i, j = s["outliers"][0]
    assert np.linalg.norm(s["x"][i, j] - s["x_clean"][i, j]) >= 25
    t = mvg.synth("arc", views=10, points=50, seed=4, track_length=4)
    runs = np.isfinite(t["x"][..., 0]).T
    for r in runs:  # each track is seen in one run of consecutive views
        idx = np.flatnonzero(r)
        assert len(idx) >= 2 and np.all(np.diff(idx) == 1)
    with pytest.raises(ValueError):
        mvg.synth("arc", missing=0.2, track_length=3)


def test_missing_views_round_trip_through_reconstruction_and_metrics(tmp_path):
    s = mvg.synth("cone", seed=5)
    X = np.c_[s["X"], np.ones(len(s["X"]))]
    P, K, R, t = s["P"].copy(), s["K"].copy(), s["R"].copy(), s["t"].copy()
    P[2], K[2], R[2], t[2] = np.nan, np.nan, np.nan, np.nan
    rec = mvg.Reconstruction(P, X, K=K, R=R, t=t)
    again = mvg.Reconstruction(rec.P, rec.X, K=rec.K, R=rec.R, t=rec.t)
    assert np.all(np.isnan(again.P[2])) and np.allclose(again.K[0], s["K"][0])
    full = mvg.reprojection_stats(s["P"], X, s["x"])
    part = mvg.reprojection_stats(rec.P, rec.X, s["x"])
    assert part["observations"] == full["observations"] - s["x"].shape[1]
    P[1, 0, 0] = np.nan
    with pytest.raises(ValueError, match="partly NaN"):
        mvg.reprojection_stats(P, X, s["x"])
    K[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN intrinsics"):
        mvg.Reconstruction(s["P"], X, K=K, R=s["R"], t=s["t"])


def test_truth_stats_carry_the_noise_level():
    s = mvg.synth("circular", views=10, points=100, noise=1.0, seed=2)
    X = np.c_[s["X"], np.ones(len(s["X"]))]
    assert abs(mvg.normalized_cost(s["P"], X, s["x"]) - 1.0) < 0.1
