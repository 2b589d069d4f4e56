"""Robust fundamental matrices on real image pairs: mvg against PoseLib and OpenCV USAC_MAGSAC.

    target/py-venv/bin/python benches/peers_real_pairs.py [--seeds 5] [--first-seed 0] [--outliers 0.3]
        [--sigma 0.5] [--min-tracks 30] [--worst 10] [--methods mvg,poselib,magsac]

The protocol ("real pairs"): every pair of views sharing at least --min-tracks tracks in the
Oxford sets of shared/data (house, corridor, merton1-3, library, wadham: 111 pairs at 30), as a
user would meet them: the observed corners of the shared tracks, with a fraction --outliers of
the view-j points (a seeded choice) replaced by points uniform over the image, --seeds seeds per
pair (555 cases by default). Accuracy is the RMS Sampson distance, in pixels, of the ground-truth
correspondences — the ground-truth 3D points (p3d) projected through the ground-truth cameras
(*.P) of the two views, for every shared track — from the estimated F.

Thresholds: mvg takes sigma = --sigma px and keeps a match whose Sampson distance is below
sigma sqrt(chi2_1(0.99)) (1.29 px at sigma = 0.5); PoseLib and MAGSAC get that threshold in pixels.
Confidence 0.999 everywhere; PoseLib otherwise runs with its defaults.

Reported per method: median, 90 % and 99 % quantiles and maximum of the RMS distance over the
cases, the count of cases above 1 px, and failures (an error or no model). --worst lists the
worst cases of the first method, with each method's RMS distance on that case and the truncated
cost sum min(d^2 / sigma^2, t^2) over all given matches of each answer (mvg's own score).

Data: ../shared/data beside the repository, or $MVG_DATA_DIR.
"""

import argparse
import itertools
import os
import pathlib
import sys

import numpy as np

from peers_estimation import sampson_f as sampson_sq

CHI2_1_99 = 6.634896601021214
# Image sizes (docs/protocols.md, protocol A): house 768x576, corridor 512x512, the others 1024x768.
IMAGE_SIZE = {"house": (768, 576), "corridor": (512, 512)}
DEFAULT_SIZE = (1024, 768)
SETS = ["house", "corridor", "merton1", "merton2", "merton3", "library", "wadham"]


def data_dir():
    env = os.environ.get("MVG_DATA_DIR")
    return pathlib.Path(env) if env else pathlib.Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def load_set(folder):
    """Views (corners, camera) in file order, the track table and the 3D points of one set."""
    folder = pathlib.Path(folder)
    corners = sorted(folder.glob("*corners"))
    corners = [p for p in corners if not p.name.endswith("nview-corners")]
    views = []
    for p in corners:
        stem = p.name[: -len("corners")]
        views.append((np.loadtxt(p, ndmin=2), np.loadtxt(folder / f"{stem}P")))
    nview = next(folder.glob("*nview-corners"))
    tracks = []
    for line in nview.read_text().split("\n"):
        if line.strip():
            tracks.append([-1 if v == "*" else int(v) for v in line.split()])
    p3d = np.loadtxt(next(folder.glob("*p3d")), ndmin=2)
    return views, np.array(tracks), p3d


def project(P, X):
    y = np.concatenate([X, np.ones((len(X), 1))], axis=1) @ P.T
    return y[:, :2] / y[:, 2:]


def pairs(min_tracks):
    """Every pair of views sharing >= min_tracks tracks: (set, a, b, xi, xj, ci, cj)."""
    root = data_dir()
    out = []
    for name in SETS:
        views, tracks, p3d = load_set(root / name)
        for a, b in itertools.combinations(range(len(views)), 2):
            shared = np.flatnonzero((tracks[:, a] >= 0) & (tracks[:, b] >= 0))
            if len(shared) < min_tracks:
                continue
            xi = views[a][0][tracks[shared, a]]
            xj = views[b][0][tracks[shared, b]]
            ci = project(views[a][1], p3d[shared])
            cj = project(views[b][1], p3d[shared])
            out.append((name, a, b, xi, xj, ci, cj))
    return out


class SplitMix64:
    """SplitMix64 (Steele, Lea & Flood, OOPSLA 2014), as tests/support/real_pairs.rs: the same
    seeds give the Rust runs and this one the same cases."""

    MASK = (1 << 64) - 1

    def __init__(self, seed):
        self.state = seed & self.MASK

    def next(self):
        self.state = (self.state + 0x9E3779B97F4A7C15) & self.MASK
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & self.MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & self.MASK
        return z ^ (z >> 31)

    def unit(self):
        return (self.next() >> 11) / float(1 << 53)


def contaminate(name, a, b, xj, fraction, seed):
    """View-j points with a seeded fraction replaced by points uniform over the image."""
    rng = SplitMix64(((seed * 100 + SETS.index(name)) * 100 + a) * 100 + b)
    w, h = IMAGE_SIZE.get(name, DEFAULT_SIZE)
    n = len(xj)
    m = int(np.floor(fraction * n + 0.5))
    order = list(range(n))
    for k in range(m):
        r = k + rng.next() % (n - k)
        order[k], order[r] = order[r], order[k]
    out = xj.copy()
    for k in order[:m]:
        u = rng.unit()
        out[k] = (w * u, h * rng.unit())
    return out


def make_methods(sigma, names):
    threshold = sigma * np.sqrt(CHI2_1_99)
    conf = 0.999
    methods = {}
    if "mvg" in names or "mvg-nogate" in names:
        import mvg
    if "mvg" in names:
        methods["mvg"] = lambda xi, xj, seed: mvg.estimate_fundamental(xi, xj, "robust", seed=seed, sigma=sigma)[0]
    if "mvg-nogate" in names:
        methods["mvg-nogate"] = lambda xi, xj, seed: mvg.estimate_fundamental(
            xi, xj, "robust", seed=seed, sigma=sigma, parallax_gate=False)[0]
    if "poselib" in names:
        import poselib

        opt = {"max_epipolar_error": threshold, "success_prob": conf}
        methods["poselib"] = lambda xi, xj, seed: poselib.estimate_fundamental(xi, xj, {**opt, "seed": seed}, {})[0]
    if "magsac" in names:
        import cv2

        def magsac(xi, xj, seed):
            cv2.setRNGSeed(seed)
            f = cv2.findFundamentalMat(xi, xj, cv2.USAC_MAGSAC, threshold, conf)[0]
            return None if f is None or f.shape[0] < 3 else np.asarray(f[:3], dtype=float)

        methods["magsac"] = magsac
    return methods


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=5, help="outlier draws per pair")
    ap.add_argument("--first-seed", type=int, default=0, help="seeds first..first+N-1")
    ap.add_argument("--outliers", type=float, default=0.3)
    ap.add_argument("--sigma", type=float, default=0.5, help="mvg's sigma (px); peers get its threshold")
    ap.add_argument("--min-tracks", type=int, default=30)
    ap.add_argument("--worst", type=int, default=10, help="worst cases of the first method to list")
    ap.add_argument("--methods", default="mvg,poselib,magsac")
    args = ap.parse_args()
    names = args.methods.split(",")
    methods = make_methods(args.sigma, names)
    t2 = CHI2_1_99
    cases = pairs(args.min_tracks)
    print(f"{len(cases)} pairs with >= {args.min_tracks} shared tracks, {args.seeds} seeds each, "
          f"{args.outliers:.0%} of view j replaced, sigma = {args.sigma} px "
          f"(threshold {args.sigma * np.sqrt(t2):.3f} px)", file=sys.stderr)
    rms = {m: [] for m in methods}
    cost = {m: [] for m in methods}
    labels = []
    for name, a, b, xi, xj, ci, cj in cases:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            xj_bad = contaminate(name, a, b, xj, args.outliers, seed)
            labels.append(f"{name} {a}-{b} seed {seed} ({len(xi)} tracks)")
            for m, fn in methods.items():
                try:
                    F = fn(xi, xj_bad, seed)
                except Exception:  # noqa: BLE001 - a failed estimate counts as a failure
                    F = None
                if F is None or not np.all(np.isfinite(F)):
                    rms[m].append(np.nan)
                    cost[m].append(np.nan)
                    continue
                rms[m].append(float(np.sqrt(np.mean(sampson_sq(F, ci, cj)))))
                r = sampson_sq(F, xi, xj_bad) / args.sigma**2
                cost[m].append(float(np.minimum(r, t2).sum()))
    print(f"| method | cases | median px | 90 % px | 99 % px | max px | > 1 px | fail |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for m in methods:
        v = np.array(rms[m])
        ok = v[np.isfinite(v)]
        q = np.quantile(ok, [0.5, 0.9, 0.99]) if len(ok) else [np.nan] * 3
        print(f"| {m} | {len(v)} | {q[0]:.3f} | {q[1]:.3f} | {q[2]:.3f} | {ok.max():.3f} | "
              f"{int((ok > 1.0).sum())} | {int((~np.isfinite(v)).sum())} |")
    first = next(iter(methods))
    order = np.argsort(-np.nan_to_num(np.array(rms[first]), nan=np.inf))
    if args.worst:
        print(f"\nworst cases of {first} (RMS px / truncated cost):")
        for k in order[: args.worst]:
            row = "  ".join(f"{m} {rms[m][k]:.3f} / {cost[m][k]:.1f}" for m in methods)
            print(f"  {labels[k]}: {row}")


if __name__ == "__main__":
    main()
