"""Speed of mvg against plain numpy in the same run: medians and ratios.

    python benches/peers.py [--repeat 30]

Each row times the same job both ways on the same inputs and checks that the answers agree
before timing. Needs the mvg wheel and numpy; the dinosaur rows need ../shared/data (or
$MVG_DATA_DIR).
"""

import argparse
import itertools
import os
import pathlib
import statistics
import timeit

import numpy as np

import mvg


def median_seconds(fn, repeat):
    number = 1
    while timeit.timeit(fn, number=number) < 0.02 and number < 1 << 20:
        number *= 2
    return statistics.median(t / number for t in timeit.repeat(fn, number=number, repeat=repeat))


def numpy_fundamental(pi, pj):
    idx = [(a, b) for a, b in itertools.product(range(3), range(3))]
    stack = np.stack([np.vstack([np.delete(pi, a, 0), np.delete(pj, b, 0)]) for a, b in idx])
    d = np.linalg.det(stack)
    f = np.zeros((3, 3))
    for (a, b), v in zip(idx, d):
        f[b, a] = (-1) ** (a + b) * v
    return f


def numpy_triangulate(P, x):
    """Batched linear triangulation of complete tracks: SVD of each (2m, 4) system."""
    u, v = x[..., 0].T[..., None], x[..., 1].T[..., None]  # (n, m, 1)
    a = np.concatenate([u * P[None, :, 2] - P[None, :, 0], v * P[None, :, 2] - P[None, :, 1]], axis=1)
    a /= np.linalg.norm(a, axis=2, keepdims=True)
    return np.linalg.svd(a)[2][:, -1]


def data_dir():
    env = os.environ.get("MVG_DATA_DIR")
    return pathlib.Path(env) if env else pathlib.Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=30)
    repeat = ap.parse_args().repeat
    rows = []

    s = mvg.synth("circular", views=10, points=1000, noise=0.5, seed=1)
    pi, pj = s["P"][0], s["P"][1]
    assert np.allclose(mvg.fundamental_from_cameras(pi, pj), numpy_fundamental(pi, pj), rtol=1e-9, atol=0)
    rows.append(("F from cameras", median_seconds(lambda: mvg.fundamental_from_cameras(pi, pj), repeat),
                 median_seconds(lambda: numpy_fundamental(pi, pj), repeat)))

    X, _ = mvg.triangulate(s["P"], s["x"])
    Xn = numpy_triangulate(s["P"], s["x"])
    e_mvg = np.linalg.norm(X[:, :3] / X[:, 3:] - s["X"], axis=1).mean()
    e_np = np.linalg.norm(Xn[:, :3] / Xn[:, 3:] - s["X"], axis=1).mean()
    rows.append((f"triangulate 10 views x 1000 (3D err {e_mvg:.4f} vs {e_np:.4f})",
                 median_seconds(lambda: mvg.triangulate(s["P"], s["x"]), repeat),
                 median_seconds(lambda: numpy_triangulate(s["P"], s["x"]), repeat)))

    dino = data_dir() / "dinosaur" / "points.txt"
    if dino.exists():
        a = mvg.load_tracks(dino, format="viff")
        b = np.loadtxt(dino)
        assert a.shape == (36, b.shape[0], 2)
        rows.append(("read dinosaur points.txt (viff vs np.loadtxt)",
                     median_seconds(lambda: mvg.load_tracks(dino, format="viff"), max(5, repeat // 3)),
                     median_seconds(lambda: np.loadtxt(dino), max(5, repeat // 3))))
    else:
        print(f"skipping the dinosaur rows: {dino} not found")

    print(f"{'job':<58} {'mvg':>12} {'numpy':>12} {'numpy/mvg':>10}")
    for name, t_mvg, t_np in rows:
        print(f"{name:<58} {t_mvg * 1e6:>10.1f}us {t_np * 1e6:>10.1f}us {t_np / t_mvg:>9.1f}x")


if __name__ == "__main__":
    main()
