"""Projective factorization: mvg.factorize against a plain numpy Sturm–Triggs in the same process.

    target/py-venv/bin/python benches/peers_factorize.py [--seeds 50] [--repeat 15]
        [--views 50] [--points 2000]

The numpy reference is the ECCV'96 algorithm written directly: Hartley normalization of each
image, normalized 8-point F for each consecutive pair (numpy SVDs, rank-2 projection), epipoles
from the SVD, serial depth chain λ_j = ((e × x_j)·(F x_i)) / ‖e × x_j‖² λ_i, balancing of W
(columns, then row triplets, 3 sweeps), thin SVD (numpy.linalg.svd, full_matrices=False) at
rank 4, un-normalization.

Accuracy (protocol B, 10 views, 50 points, Gaussian noise 1 px, --seeds scenes per motion, the
same scenes for both): mean 2D error (px) and 3D error after projective alignment (% of the
sphere diameter 200), computed by the same code for both.

Speed: a protocol-C-like scene (arc of cameras round the unit cube, ±1 px noise) with --views
views × --points points, timed two ways: back to back (the median of --repeat consecutive calls
of each method, after a warm-up, so its data stays in the caches) and interleaved (one call of
each method per round for --repeat rounds, so each call finds the caches filled by the
others, as a single call in a larger program does); the ratio numpy / mvg of the medians
(> 1: mvg faster).
"""

import argparse
import os
import statistics
import time

# Multi-threaded OpenBLAS busy-waits and collapses on a loaded 2-core machine (a 150 x 2000 thin
# SVD took 4-6 s with 2 BLAS threads under load, 0.12 s with one): the reference runs with one
# BLAS thread unless told otherwise, its best case here.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import mvg  # noqa: E402


def hartley(x):
    c = x.mean(axis=0)
    s = np.sqrt(2) / np.linalg.norm(x - c, axis=1).mean()
    return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]])


def eight_point(a, b):
    """F with b^T F a = 0 from homogeneous normalized points (n, 3)."""
    A = np.einsum("ni,nj->nij", b, a).reshape(len(a), 9)
    F = np.linalg.svd(A, full_matrices=False)[2][-1].reshape(3, 3)
    u, s, vt = np.linalg.svd(F)
    return u @ np.diag([s[0], s[1], 0.0]) @ vt


def sturm_triggs(x):
    """x (m, n, 2) pixels -> P (m, 3, 4), X (n, 4)."""
    m, n, _ = x.shape
    T = [hartley(x[i]) for i in range(m)]
    q = np.stack([(T[i] @ np.c_[x[i], np.ones(n)].T).T for i in range(m)])
    lam = np.ones((m, n))
    for i in range(1, m):
        F = eight_point(q[i - 1], q[i])
        e = np.linalg.svd(F)[0][:, -1]
        ex = np.cross(e, q[i])
        fx = q[i - 1] @ F.T
        lam[i] = lam[i - 1] * np.einsum("nk,nk->n", ex, fx) / np.einsum("nk,nk->n", ex, ex)
    W = (lam[:, :, None] * q).transpose(0, 2, 1).reshape(3 * m, n)
    for _ in range(3):
        W /= np.linalg.norm(W, axis=0, keepdims=True)
        W = W.reshape(m, 3, n)
        W /= np.linalg.norm(W, axis=(1, 2), keepdims=True)
        W = W.reshape(3 * m, n)
    u, s, vt = np.linalg.svd(W, full_matrices=False)
    P = (u[:, :4] * np.sqrt(s[:4])).reshape(m, 3, 4)
    X = (np.sqrt(s[:4])[:, None] * vt[:4]).T
    P = np.stack([np.linalg.inv(T[i]) @ P[i] for i in range(m)])
    return P, X


def errors(P, X, s):
    y = np.einsum("mij,nj->mni", P, X)
    e2 = np.linalg.norm(y[..., :2] / y[..., 2:] - s["x"], axis=-1).mean()
    cmp = mvg.compare_to_truth(X, s["X"], alignment="projective")
    return e2, 100 * cmp["rms_3d"] / 200.0


def median_time(f, repeat):
    """Median of `repeat` back-to-back calls after a warm-up: the data of the calls stays in
    the caches between them."""
    f()
    t = []
    for _ in range(repeat):
        start = time.perf_counter()
        f()
        t.append(time.perf_counter() - start)
    return statistics.median(t)


def interleaved_times(fs, repeat):
    """Per-call times of each function in `fs`, the calls interleaved (one of each per round,
    after a warm-up round), so that every method sees the same stretches of machine load."""
    for f in fs:
        f()
    t = [[] for _ in fs]
    for _ in range(repeat):
        for f, ti in zip(fs, t):
            start = time.perf_counter()
            f()
            ti.append(time.perf_counter() - start)
    return t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--views", type=int, default=50)
    ap.add_argument("--points", type=int, default=2000)
    a = ap.parse_args()

    print("## Accuracy, protocol B (10 views, 50 points, 1 px): mean 2D error (px) / 3D error (%)\n")
    print("| motion | numpy Sturm–Triggs | mvg.factorize | mvg, 10 iterations |")
    print("|---|---|---|---|")
    for motion in ["lateral", "circular", "toward"]:
        rows = {"numpy": [], "mvg": [], "iter": []}
        for seed in range(a.seeds):
            s = mvg.synth(motion, views=10, points=50, noise=1.0, seed=seed)
            rows["numpy"].append(errors(*sturm_triggs(s["x"]), s))
            P, X, _ = mvg.factorize(s["x"])
            rows["mvg"].append(errors(P, X, s))
            P, X, _ = mvg.factorize(s["x"], iterations=10)
            rows["iter"].append(errors(P, X, s))
        cells = []
        for k in ["numpy", "mvg", "iter"]:
            e = np.array(rows[k])
            cells.append(f"{e[:, 0].mean():.3f} / {e[:, 1].mean():.3f}")
        print(f"| {motion} | " + " | ".join(cells) + " |")

    s = mvg.synth("arc", views=a.views, points=a.points, noise=1.0, seed=1)
    x = s["x"]
    methods = [
        ("numpy Sturm–Triggs (thin SVD)", lambda: sturm_triggs(x)),
        ("mvg.factorize (auto)", lambda: mvg.factorize(x)),
        ("mvg.factorize (rank4='svd')", lambda: mvg.factorize(x, rank4="svd")),
    ]
    warm = [median_time(f, a.repeat) for _, f in methods]
    runs = interleaved_times([f for _, f in methods], a.repeat)
    cold = [statistics.median(t) for t in runs]
    print(f"\n## Speed, {a.views} views × {a.points} points (medians of {a.repeat})\n")
    print(
        "Back to back: each method's calls one after another. Interleaved: one call of each "
        "method per round, so each call starts after the others have used the caches.\n"
    )
    print("| method | back to back (ms) | numpy / method | interleaved (ms) | numpy / method |")
    print("|---|---|---|---|---|")
    for (name, _), w, c in zip(methods, warm, cold):
        print(f"| {name} | {w * 1e3:.2f} | {warm[0] / w:.1f}× | {c * 1e3:.2f} | {cold[0] / c:.1f}× |")


if __name__ == "__main__":
    main()
