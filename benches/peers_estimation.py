"""Estimation of matching tensors: mvg against OpenCV and PoseLib in the same process.

    target/py-venv/bin/python benches/peers_estimation.py [--repeat 200] [--seeds 200]
        [--threshold PX] [--threads N] [--jobs a,b,c,d,e]

Scenes are generated here in numpy, like protocol J: f = 1000 px, 1000 x 1000 px images, points
at depth 8-12 (a slanted plane at depth ~10 for homographies), the second camera 1.5 units
forward (epipoles inside the image), sigma = 1 px. Outliers replace the view-2 point of a seeded
30 % of the correspondences by a point uniform in the image.

Jobs: (a) 8-point F, 100 points; (b) robust F with 30 % outliers, 100 and 1000 points; (c)
homography: all-inlier fits and robust with 30 % outliers, 100 points; (d) robust essential
matrix with 30 % outliers, 100 points; (e) mvg batch API against single calls, per pair.

Time: the median over --repeat timeit repeats (each repeat runs enough calls to last >= 5 ms),
after a warm-up, on the scene of seed 0; "mvg/peer" is the time of the job's first row (an
mvg method) over the peer's time (< 1: mvg faster); in job (e) it is the speed-up of the batch
call over single calls. Accuracy:
the mean (and median) over --seeds scenes of GFR / nu, the ground-truth feature residual —
the Sampson distances of the noise-free (true-inlier) correspondences from the estimated
relation, over sigma^2, summed — divided by the relation's degrees of freedom (nu = 7 for F,
8 for H, 5 for E, whose GFR is measured on the pixel F = K^-T E K^-1). A statistically optimal
estimator gives GFR / nu ~ 1; a failed estimate counts in "fail".

Thresholds ("1 px-equivalent"): mvg takes sigma = 1 px and keeps a correspondence when its
Mahalanobis distance is below sqrt(chi2_r(0.99)) sigma (r = 1 for F and E, 2 for H). The peers
take a threshold in pixels on their own error, so by default each gets the threshold that
keeps inliers with the same probability at sigma = 1 px: sqrt(chi2_1(0.99)) = 2.58 px for
Sampson errors (PoseLib F and E, cv2.findEssentialMat, cv2 USAC for F); sqrt(2) x that = 3.64
px for cv2 FM_RANSAC, whose error is the larger of the two point-to-epipolar-line distances
(each carries the noise of both images); sqrt(2 chi2_2(0.99)) = 4.29 px for the one-sided
transfer error ||x2 - H x1|| of cv2.findHomography and PoseLib. --threshold PX gives every peer
the same fixed threshold instead. Confidence 0.999 everywhere; PoseLib otherwise runs with
its defaults (note its minimum of 1000 RANSAC iterations). Every robust job also shows
"mvg optimal on the true inliers", the outlier-free optimum (not timed against the peers).
"""

import argparse
import os
import statistics
import sys
import timeit

import numpy as np

F_PX = 1000.0
IMAGE_PX = 1000.0
K = np.array([[F_PX, 0.0, IMAGE_PX / 2], [0.0, F_PX, IMAGE_PX / 2], [0.0, 0.0, 1.0]])
SIGMA = 1.0
# chi2 quantiles at 0.99 for 1 and 2 degrees of freedom (inlier thresholds).
CHI2_1_99 = 6.634896601021214
CHI2_2_99 = 9.210340371976184


# --- scenes -----------------------------------------------------------------------------------


def look_at(c, target, up=np.array([0.0, -1.0, 0.0])):
    """World-to-camera rotation and translation of a camera at c looking at target."""
    z = target - c
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    r = np.stack([x, y, z])
    return r, -r @ c


def project(r, t, X):
    p = (K @ (X @ r.T + t).T).T
    return p[:, :2] / p[:, 2:], p[:, 2]


def scene(n, seed, planar=False, outliers=0.0):
    """A forward-motion pair: noisy and noise-free points of both views, the true-inlier mask
    and the relative pose (X_2 = R X_1 + t)."""
    rng = np.random.default_rng(seed)
    c2 = np.array([0.0, 0.0, 1.5]) + rng.uniform(-0.05, 0.05, 3)
    r2, t2 = look_at(c2, np.array([0.0, 0.0, 10.0]))
    a = rng.uniform(-0.025, 0.025)
    roll = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    r2, t2 = roll @ r2, roll @ t2
    kept = []
    while sum(len(k) for k in kept) < n:
        m = 4 * n
        u, v = rng.uniform(-0.4, 0.4, m), rng.uniform(-0.4, 0.4, m)
        z = 10.0 / (1.0 + 0.3 * u) if planar else rng.uniform(8.0, 12.0, m)
        X = np.stack([u * z, v * z, z], axis=1)
        x1, d1 = project(np.eye(3), np.zeros(3), X)
        x2, d2 = project(r2, t2, X)
        ok = (d1 > 0) & (d2 > 0) & np.all((x1 >= 0) & (x1 <= IMAGE_PX) & (x2 >= 0) & (x2 <= IMAGE_PX), axis=1)
        kept.append(np.concatenate([x1, x2], axis=1)[ok])
    clean = np.concatenate(kept)[:n]
    c1, c2 = clean[:, :2].copy(), clean[:, 2:].copy()
    x1 = c1 + SIGMA * rng.standard_normal(c1.shape)
    x2 = c2 + SIGMA * rng.standard_normal(c2.shape)
    inlier = np.ones(n, bool)
    m = int(round(outliers * n))
    if m:
        idx = rng.permutation(n)[:m]
        inlier[idx] = False
        x2[idx] = rng.uniform(0.0, IMAGE_PX, (m, 2))
    return dict(x1=x1, x2=x2, c1=c1, c2=c2, inlier=inlier, R=r2, t=t2)


# --- ground-truth feature residual -------------------------------------------------------------


def hom(x):
    return np.concatenate([x, np.ones((len(x), 1))], axis=1)


def sampson_f(F, x1, x2):
    """Squared Sampson distances of pairs from x2^T F x1 = 0."""
    a, b = hom(x1), hom(x2)
    fx1, ftx2 = a @ F.T, b @ F
    num = np.sum(b * fx1, axis=1) ** 2
    return num / (fx1[:, 0] ** 2 + fx1[:, 1] ** 2 + ftx2[:, 0] ** 2 + ftx2[:, 1] ** 2)


def sampson_h(H, x1, x2):
    """Squared Sampson distances of pairs from x2 ~ H x1 (residual u2 h3 - h1, v2 h3 - h2)."""
    h = hom(x1) @ H.T
    u2, v2 = x2[:, 0], x2[:, 1]
    r = np.stack([u2 * h[:, 2] - h[:, 0], v2 * h[:, 2] - h[:, 1]], axis=1)
    j = np.zeros((len(x1), 2, 4))
    j[:, 0, 0], j[:, 0, 1] = u2 * H[2, 0] - H[0, 0], u2 * H[2, 1] - H[0, 1]
    j[:, 1, 0], j[:, 1, 1] = v2 * H[2, 0] - H[1, 0], v2 * H[2, 1] - H[1, 1]
    j[:, 0, 2] = j[:, 1, 3] = h[:, 2]
    jjt = j @ j.transpose(0, 2, 1)
    return np.einsum("ni,nij,nj->n", r, np.linalg.inv(jjt), r)


def gfr(kind, model, s):
    """GFR of an estimate over the true inliers' noise-free features (sigma units)."""
    c1, c2 = s["c1"][s["inlier"]], s["c2"][s["inlier"]]
    if kind == "H":
        return sampson_h(model, c1, c2).sum() / SIGMA**2
    if kind == "E":
        ki = np.linalg.inv(K)
        model = ki.T @ model @ ki
    return sampson_f(model, c1, c2).sum() / SIGMA**2


def essential_from_pose(r, t):
    tx = np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])
    return tx @ r


# --- timing -----------------------------------------------------------------------------------


def median_seconds(fn, repeat):
    fn()  # warm-up
    number = 1
    while timeit.timeit(fn, number=number) < 0.005 and number < 1 << 20:
        number *= 2
    return statistics.median(t / number for t in timeit.repeat(fn, number=number, repeat=repeat))


def fmt_time(t):
    return f"{t * 1e6:.1f} us" if t < 1e-3 else f"{t * 1e3:.2f} ms"


# --- the methods ------------------------------------------------------------------------------


def first3(m):
    """OpenCV may stack several solutions (k*3, 3); None when it found none."""
    if m is None or m.shape[0] < 3:
        return None
    return np.asarray(m[:3], dtype=float)


def make_methods(args):
    import cv2
    import mvg
    import poselib

    conf = 0.999
    sampson = args.threshold or SIGMA * np.sqrt(CHI2_1_99)
    line_max = args.threshold or np.sqrt(2.0) * SIGMA * np.sqrt(CHI2_1_99)
    transfer = args.threshold or SIGMA * np.sqrt(2.0 * CHI2_2_99)
    cam = {"model": "PINHOLE", "width": int(IMAGE_PX), "height": int(IMAGE_PX),
           "params": [F_PX, F_PX, IMAGE_PX / 2, IMAGE_PX / 2]}

    def pl_opt(seed, thr):
        return {"max_epipolar_error": thr, "max_reproj_error": thr, "success_prob": conf, "seed": seed}

    def cv_seeded(fn):
        def run(s, seed):
            cv2.setRNGSeed(seed)
            return fn(s["x1"], s["x2"])
        return run

    def poselib_pose(s, seed):
        pose, _ = poselib.estimate_relative_pose(s["x1"], s["x2"], cam, cam, pl_opt(seed, sampson), {})
        return essential_from_pose(pose.R, pose.t)

    def inliers_only(fn):
        """The estimator on the true inliers alone: the outlier-free optimum."""
        def run(s, seed):
            m = s["inlier"]
            return fn({**s, "x1": s["x1"][m], "x2": s["x2"][m]}, seed)
        return run

    def seeded(method, seed, searched=("robust",)):
        """The seed for the methods that search (the others refuse it)."""
        return {"seed": seed} if method in searched else {}

    def mvg_f(method, **kw):
        return lambda s, seed: mvg.estimate_fundamental(
            s["x1"], s["x2"], method, sigma=SIGMA, **seeded(method, seed), **kw)[0]

    def mvg_h(method, **kw):
        return lambda s, seed: mvg.estimate_homography(
            s["x1"], s["x2"], method, sigma=SIGMA, **seeded(method, seed), **kw)[0]

    def mvg_e(method, **kw):
        return lambda s, seed: mvg.estimate_essential(
            s["x1"], s["x2"], K, method, sigma=SIGMA, **seeded(method, seed, ("robust", "optimal")), **kw)[0]

    def cv_f(*a):
        return cv_seeded(lambda x1, x2: first3(cv2.findFundamentalMat(x1, x2, *a)[0]))

    def cv_h(*a):
        return cv_seeded(lambda x1, x2: first3(cv2.findHomography(x1, x2, *a)[0]))

    def px(t):
        return f"{t:.2f} px"

    fundamental_8 = [
        ("mvg 8point", mvg_f("8point")),
        ("cv2 FM_8POINT", cv_f(cv2.FM_8POINT)),
        ("mvg optimal (reduced)", mvg_f("optimal", optimal="reduced")),
        ("mvg optimal (direct)", mvg_f("optimal")),
    ]
    fundamental_robust = [
        ("mvg robust", mvg_f("robust")),
        ("mvg robust, no refinement", mvg_f("robust", refine=False)),
        (f"cv2 FM_RANSAC ({px(line_max)})", cv_f(cv2.FM_RANSAC, line_max, conf)),
        (f"cv2 USAC_MAGSAC ({px(sampson)})", cv_f(cv2.USAC_MAGSAC, sampson, conf)),
        (f"cv2 USAC_ACCURATE ({px(sampson)})", cv_f(cv2.USAC_ACCURATE, sampson, conf)),
        (f"poselib ({px(sampson)})",
         lambda s, seed: poselib.estimate_fundamental(s["x1"], s["x2"], pl_opt(seed, sampson), {})[0]),
        ("mvg optimal on the true inliers", inliers_only(mvg_f("optimal"))),
    ]
    homography_all = [
        ("mvg dlt", mvg_h("dlt")),
        ("cv2 findHomography(0)", cv_h(0)),
        ("mvg optimal (direct)", mvg_h("optimal")),
    ]
    homography_robust = [
        ("mvg robust", mvg_h("robust")),
        ("mvg robust, reduced (Sampson) refit", mvg_h("robust", optimal="reduced")),
        (f"cv2 RANSAC ({px(transfer)})", cv_h(cv2.RANSAC, transfer, None, 2000, conf)),
        (f"cv2 USAC_MAGSAC ({px(transfer)})", cv_h(cv2.USAC_MAGSAC, transfer, None, 2000, conf)),
        (f"cv2 USAC_ACCURATE ({px(transfer)})", cv_h(cv2.USAC_ACCURATE, transfer, None, 2000, conf)),
        (f"poselib ({px(transfer)})",
         lambda s, seed: poselib.estimate_homography(s["x1"], s["x2"], pl_opt(seed, transfer), {})[0]),
        ("mvg optimal on the true inliers", inliers_only(mvg_h("optimal"))),
    ]
    essential_robust = [
        ("mvg robust (5point)", mvg_e("robust")),
        ("mvg robust (5point), reduced (Sampson) refit", mvg_e("robust", optimal="reduced")),
        (f"cv2 findEssentialMat RANSAC ({px(sampson)})",
         cv_seeded(lambda x1, x2: first3(cv2.findEssentialMat(x1, x2, K, method=cv2.RANSAC, prob=conf,
                                                               threshold=sampson)[0]))),
        (f"poselib relative pose ({px(sampson)})", poselib_pose),
        ("mvg optimal on the true inliers", inliers_only(mvg_e("optimal"))),
    ]
    return dict(
        a=[("8-point F, 100 points", "F", dict(n=100), fundamental_8)],
        b=[(f"robust F, {n} points, 30 % outliers", "F", dict(n=n, outliers=0.3), fundamental_robust)
           for n in (100, 1000)],
        c=[("homography, 100 points, no outliers", "H", dict(n=100, planar=True), homography_all),
           ("robust homography, 100 points, 30 % outliers", "H", dict(n=100, planar=True, outliers=0.3),
            homography_robust)],
        d=[("robust essential, 100 points, 30 % outliers", "E", dict(n=100, outliers=0.3), essential_robust)],
    )


NU = {"F": 7, "H": 8, "E": 5}


def check_orientation(kind, methods, kw):
    """On noise-free data every method should be exact, and its model should not fit better
    once transposed (F, E) or inverted (H) — that would be a convention mismatch."""
    s = scene(seed=12345, **{k: v for k, v in kw.items() if k != "outliers"})
    s["x1"], s["x2"] = s["c1"], s["c2"]
    for name, fn in methods:
        try:
            m = fn(s, 0)
            g = gfr(kind, m, s)
            swapped = gfr(kind, np.linalg.inv(m) if kind == "H" else m.T, s)
        except Exception as e:  # noqa: BLE001 - report, do not stop the run
            print(f"  note: {name} failed on noise-free data: {e}")
            continue
        if swapped < g:
            print(f"  warning: {name} fits noise-free data better swapped ({swapped:.3g} < {g:.3g}): orientation?")
        elif not g < 1e-3:
            print(f"  note: {name} is not exact on noise-free data (GFR {g:.3g}): presumably an unrefined minimal-sample model")


def run_job(title, kind, kw, methods, args, rows):
    check_orientation(kind, methods, kw)
    s0 = scene(seed=0, **kw)
    times = [median_seconds(lambda fn=fn: fn(s0, 0), args.repeat) for _, fn in methods]
    for (name, fn), t in zip(methods, times):
        g, fails = [], 0
        for seed in range(args.seeds):
            s = scene(seed=seed, **kw)
            try:
                m = fn(s, seed)
                v = gfr(kind, m, s) if m is not None else np.nan
            except Exception:  # noqa: BLE001 - a failed estimate counts as a failure
                v = np.nan
            if np.isfinite(v):
                g.append(v)
            else:
                fails += 1
        nu = NU[kind]
        mean = np.mean(g) / nu if g else np.nan
        median = np.median(g) / nu if g else np.nan
        ratio = times[0] / t if not name.startswith("mvg") else np.nan
        rows.append((title, name, t, ratio, kind, mean, median, fails))


def run_batch(args, rows):
    import mvg

    b, n = args.batch, 100
    scenes = [scene(n, seed, outliers=0.0) for seed in range(b)]
    xis = np.stack([s["x1"] for s in scenes])
    xjs = np.stack([s["x2"] for s in scenes])
    for method in ("8point", "optimal", "robust"):
        fb, _ = mvg.estimate_fundamental_batch(xis, xjs, method)
        single = np.stack([mvg.estimate_fundamental(xis[k], xjs[k], method)[0] for k in range(b)])
        assert np.allclose(fb, single, rtol=0, atol=1e-12), f"batch {method} differs from single calls"
        rep = max(5, args.repeat // 20)
        t_single = median_seconds(lambda: [mvg.estimate_fundamental(xis[k], xjs[k], method) for k in range(b)], rep) / b
        t_batch = median_seconds(lambda: mvg.estimate_fundamental_batch(xis, xjs, method), rep) / b
        title = f"batch F {method}, {b} pairs of {n} points (per pair)"
        rows.append((title, "mvg single calls", t_single, np.nan, None, np.nan, np.nan, 0))
        rows.append((title, "mvg estimate_fundamental_batch", t_batch, t_single / t_batch, None, np.nan, np.nan, 0))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=200, help="timeit repeats per method (median reported)")
    ap.add_argument("--seeds", type=int, default=200, help="scenes for the accuracy columns")
    ap.add_argument("--threshold", type=float, default=None,
                    help="one fixed OpenCV / PoseLib inlier threshold in px (default: matched to sigma = 1 px)")
    ap.add_argument("--batch", type=int, default=64, help="pairs in the batch job (e)")
    ap.add_argument("--threads", type=int, default=None, help="threads of mvg (rayon) and OpenCV")
    ap.add_argument("--jobs", default="a,b,c,d,e", help="comma-separated subset of a,b,c,d,e")
    args = ap.parse_args()
    if args.threads:
        os.environ["RAYON_NUM_THREADS"] = str(args.threads)  # before mvg starts its pool
    import cv2
    import poselib

    import mvg

    if args.threads:
        cv2.setNumThreads(args.threads)
    jobs = set(args.jobs.split(","))
    print(f"mvg {getattr(mvg, '__version__', '?')}, OpenCV {cv2.__version__}, PoseLib {poselib.__version__}, "
          f"numpy {np.__version__}, Python {sys.version.split()[0]}; cv2 threads {cv2.getNumThreads()}, "
          f"RAYON_NUM_THREADS={os.environ.get('RAYON_NUM_THREADS', 'default')}, {os.cpu_count()} CPUs")
    thr = f"{args.threshold:g} px for every peer" if args.threshold else "matched to sigma = 1 px"
    print(f"timing: median of {args.repeat} repeats; accuracy: {args.seeds} seeds; peer thresholds {thr}\n")
    rows = []
    methods = make_methods(args)
    for key in "abcd":
        if key in jobs:
            for title, kind, kw, ms in methods[key]:
                run_job(title, kind, kw, ms, args, rows)
    if "e" in jobs:
        run_batch(args, rows)

    print("| job | method | median time | mvg/peer | mean GFR/ν | median GFR/ν | fail |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for title, name, t, ratio, kind, mean, median, fails in rows:
        acc = "–" if kind is None else f"{mean:.3f}"
        med = "–" if kind is None else f"{median:.3f}"
        nu = "" if kind is None else f" (ν={NU[kind]})"
        rat = "–" if np.isnan(ratio) else f"{ratio:.2f}"
        print(f"| {title}{nu} | {name} | {fmt_time(t)} | {rat} | {acc} | {med} | {fails} |")


if __name__ == "__main__":
    main()
