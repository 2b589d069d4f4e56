//! Tests of the projective bundle and of the sparse method on it.

use super::*;
use crate::factorize::{factorize_tracks, FactorizeOptions};
use crate::geom::{projective_distance, Mat34, Vec4};
use crate::metrics::{
    ml_estimation_floor, ml_residual_floor, projective_dof, reprojection_stats_of,
};
use crate::optimize::{
    check_bundle_derivatives, BundleProblem, DerivativeTolerances, LocalModel, Loss,
    NumericalMethod, ReducedSolver, SchurMethod, SolverOptions, Tolerance,
};
use crate::standardize::{hartley, hartley_3d};
use crate::synth::{generate, Missing, Noise, Outliers, Protocol, Scene, SynthOptions};
use crate::testing::{
    assert_count_failing, assert_per_trial, same_for_thread_counts, THREAD_COUNTS,
};
use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// A protocol B scene (circular motion, Gaussian σ) with a random fraction of missing entries.
fn scene(seed: u64, views: usize, points: usize, missing: f64, sigma: f64) -> Scene {
    let missing = if missing > 0.0 {
        Missing::Random { fraction: missing }
    } else {
        Missing::None
    };
    let opts = SynthOptions::seeded(seed)
        .with_views(views)
        .with_points(points)
        .with_noise(Noise::Gaussian { sigma })
        .with_missing(missing);
    generate(Protocol::Circular, &opts).unwrap()
}

/// The true cameras and points moved by Gaussian offsets in standardized coordinates: `eps`
/// per entry of each unit camera `T_i P_i H⁻¹` and of each unit point `H X_j` (`T_i`, `H` the
/// Hartley transforms of the observations and the true points).
fn perturbed_start(s: &Scene, seed: u64, eps: f64) -> (Vec<Mat34>, Vec<Vec4>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let mut gauss = || -> f64 { StandardNormal.sample(&mut rng) };
    let world = hartley_3d(s.points.iter().copied()).unwrap();
    let cameras = s
        .projective_cameras()
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let t = hartley(s.tracks.view_observations(i).map(|(_, x)| x)).unwrap();
            let q = t.standardize_camera(&world.standardize_camera(p));
            let q = q / q.norm() + Mat34::from_fn(|_, _| eps * gauss());
            world.unstandardize_camera(&t.unstandardize_camera(&q))
        })
        .collect();
    let points = s
        .homogeneous_points()
        .iter()
        .map(|x| {
            let y = world.apply(x);
            let y = y / y.norm() + Vec4::from_fn(|_, _| eps * gauss());
            world.h_inv * y
        })
        .collect();
    (cameras, points)
}

fn options(reduced: ReducedSolver) -> BundleOptions {
    BundleOptions {
        reduced,
        ..Default::default()
    }
}

/// The observation Jacobians agree with central differences through the retractions, on
/// noisy data at a perturbed state (every camera role: fixed, restricted, free).
#[test]
fn observation_jacobians_match_central_differences() {
    for seed in 0..3 {
        let s = scene(seed, 6, 40, 0.3, 1.0);
        let (cams, pts) = perturbed_start(&s, seed, 1e-3);
        let (problem, state) = ProjectiveBundle::new(&cams, &pts, &s.tracks, 1.0).unwrap();
        let report = check_bundle_derivatives(&problem, &state, 1e-6);
        assert_eq!(report.groups.len(), s.tracks.observations());
        assert_eq!(report.directions, 11 * 6 - 15 + 3 * 40);
        let tol = DerivativeTolerances::all(Tolerance::new(1e-8, 1e-6));
        report.verify(&tol).unwrap();
    }
}

/// One damped step of the Schur method equals the dense solution of `(JᵀJ + μD²) δ = −g`
/// with the Jacobian stacked from the observations, and its predicted cost is `‖e + Jδ‖²`.
#[test]
fn schur_step_equals_the_dense_normal_equations() {
    let s = scene(4, 5, 30, 0.2, 1.0);
    let (cams, pts) = perturbed_start(&s, 4, 1e-3);
    let (problem, state) = ProjectiveBundle::new(&cams, &pts, &s.tracks, 1.0).unwrap();
    let opts = SolverOptions::default();
    let dims: Vec<usize> = (0..5).map(|i| problem.camera_dim(i)).collect();
    let offsets: Vec<usize> = (0..5).map(|i| dims[..i].iter().sum()).collect();
    let nc: usize = dims.iter().sum();
    let p = nc + 3 * 30;
    let v = problem.observations();
    let mut jac = DMatrix::zeros(2 * v, p);
    let mut e = nalgebra::DVector::zeros(2 * v);
    for k in 0..v {
        let (i, j) = problem.observation(k);
        let cols = dims[i] + 3;
        let (mut ek, mut jk) = ([0.0; 2], vec![0.0; 2 * cols]);
        problem.linearize(k, &state.cameras[i], &state.points[j], &mut ek, &mut jk);
        for r in 0..2 {
            e[2 * k + r] = ek[r];
            for l in 0..dims[i] {
                jac[(2 * k + r, offsets[i] + l)] = jk[r * cols + l];
            }
            for l in 0..3 {
                jac[(2 * k + r, nc + 3 * j + l)] = jk[r * cols + dims[i] + l];
            }
        }
    }
    let h = jac.transpose() * &jac;
    let g = jac.transpose() * &e;
    let mu = 1e-3;
    let mut damped = h.clone();
    for r in 0..p {
        damped[(r, r)] += mu * h[(r, r)].clamp(1e-6, 1e32);
    }
    let dense = damped.cholesky().unwrap().solve(&(-&g));
    for solver in [ReducedSolver::Dense, ReducedSolver::Sparse] {
        let method = SchurMethod::new(&problem, &opts, solver).unwrap();
        let local = method.linearize(&state);
        assert_eq!(local.model_dof(), p);
        assert!((local.model_cost() - e.norm_squared()).abs() <= 1e-12 * e.norm_squared());
        let (delta, predicted) = local.step(mu).unwrap();
        let delta = nalgebra::DVector::from_vec(delta);
        assert!(
            (&delta - &dense).amax() <= 1e-9 * dense.amax(),
            "{solver:?}: {:e}",
            (&delta - &dense).amax()
        );
        let model = (&e + &jac * &delta).norm_squared();
        assert!(
            (predicted - model).abs() <= 1e-9 * e.norm_squared(),
            "{predicted} vs {model}"
        );
        assert!((local.gradient_max() - g.amax()).abs() <= 1e-9 * g.amax());
        // The covariance is the camera block of (JᵀJ)⁻¹.
        let inverse = h.clone().cholesky().unwrap().inverse();
        let camera_block = inverse.view((0, 0), (nc, nc));
        let cov = local.covariance();
        assert!(
            (&cov - camera_block).amax() <= 1e-8 * camera_block.amax(),
            "{solver:?}: {:e}",
            (&cov - camera_block).amax()
        );
    }
}

/// Runs the bundle from the perturbed truth of `s`; the normalized cost (px) at the start, at
/// the truth and at the end, and the summary.
fn adjust(s: &Scene, seed: u64, opts: &BundleOptions) -> (f64, f64, f64, BundleSummary) {
    let (cams, pts) = perturbed_start(s, seed, 2e-3);
    let start: Vec<Option<Mat34>> = cams.iter().copied().map(Some).collect();
    let start_pts: Vec<Option<Vec4>> = pts.iter().copied().map(Some).collect();
    let before = reprojection_stats_of(&start, &start_pts, &s.tracks).unwrap();
    let truth = reprojection_stats_of(
        &s.projective_cameras()
            .into_iter()
            .map(Some)
            .collect::<Vec<_>>(),
        &s.homogeneous_points()
            .into_iter()
            .map(Some)
            .collect::<Vec<_>>(),
        &s.tracks,
    )
    .unwrap();
    let (_, summary) = bundle_adjust_projective(&cams, &pts, &s.tracks, opts).unwrap();
    (
        before.normalized_cost_px,
        truth.normalized_cost_px,
        summary.stats.normalized_cost_px,
        summary,
    )
}

/// From the perturbed truth of 50 scenes of 20 views × 1500 points with 50 % of the entries
/// missing (σ = 1 px), the bundle ends within 1 % of the ML floor `σ sqrt(1 − d/2V)` and below
/// the cost of the truth.
#[test]
fn converges_to_the_ml_floor_with_missing_data() {
    let (m, n, sigma) = (20, 1500, 1.0);
    let runs: Vec<(f64, f64, f64, f64)> = (0..50u64)
        .into_par_iter()
        .map(|seed| {
            let s = scene(seed, m, n, 0.5, sigma);
            let (before, truth, after, summary) = adjust(&s, seed, &BundleOptions::default());
            let floor = ml_residual_floor(sigma, projective_dof(m, n), 2 * s.tracks.observations());
            assert!(summary.optimizer.termination.converged());
            (
                before / floor,
                truth / floor,
                after / floor,
                summary.optimizer.iterations as f64,
            )
        })
        .collect();
    let ratio: Vec<f64> = runs.iter().map(|r| (r.2 - 1.0).abs()).collect();
    // Measured: the start is 3.6–3.9 times the floor; 4–5 iterations; |final / floor − 1| has
    // median 0.0030 and maximum 0.0103 (one trial over the bound).
    assert!(runs.iter().all(|r| r.0 > 3.0 && r.3 <= 10.0), "{runs:?}");
    assert_per_trial(&ratio, 0.01, 1, "|final / floor − 1|");
    let below_truth: Vec<bool> = runs.iter().map(|r| r.2 <= r.1).collect();
    assert_count_failing(&below_truth, 0, "final cost at most the truth's");
}

/// The dense and the sparse factorization of the reduced camera system reach the same minimum
/// (10 scenes of 12 views × 200 points, 40 % missing).
#[test]
fn dense_and_sparse_solves_agree() {
    let rel: Vec<f64> = (0..10u64)
        .into_par_iter()
        .map(|seed| {
            let s = scene(seed, 12, 200, 0.4, 1.0);
            let (_, _, _, dense) = adjust(&s, seed, &options(ReducedSolver::Dense));
            let (_, _, _, sparse) = adjust(&s, seed, &options(ReducedSolver::Sparse));
            let (d, p) = (dense.optimizer.final_cost, sparse.optimizer.final_cost);
            (d - p).abs() / d
        })
        .collect();
    assert_per_trial(
        &rel,
        1e-9,
        0,
        "relative cost difference, dense against sparse",
    );
}

/// Cameras, points and the summary are bit-identical for 1, 2 and 3 threads, with either
/// factorization (the dense one with least squares, the sparse one with a Cauchy loss).
#[test]
fn results_do_not_depend_on_the_thread_count() {
    let s = scene(3, 15, 300, 0.5, 1.0);
    let (cams, pts) = perturbed_start(&s, 3, 2e-3);
    let losses = [Loss::Squared, Loss::Cauchy { scale: 2.0 }];
    for (solver, loss) in [ReducedSolver::Dense, ReducedSolver::Sparse]
        .into_iter()
        .zip(losses)
    {
        let mut opts = options(solver);
        opts.solver.loss = loss;
        same_for_thread_counts(&THREAD_COUNTS, || {
            let (rec, summary) = bundle_adjust_projective(&cams, &pts, &s.tracks, &opts).unwrap();
            let mut bits: Vec<u64> = Vec::new();
            for c in &rec.cameras {
                bits.extend(c.unwrap().p.iter().map(|v| v.to_bits()));
            }
            for x in &rec.points {
                bits.extend(x.unwrap().iter().map(|v| v.to_bits()));
            }
            bits.push(summary.optimizer.final_cost.to_bits());
            bits.push(summary.optimizer.iterations as u64);
            bits
        });
    }
}

/// The reprojection error (px) of a reconstruction against the noise-free tracks: how well
/// it predicts the true image points.
fn error_to_clean(rec: &crate::Reconstruction, s: &Scene) -> f64 {
    let cams: Vec<Option<Mat34>> = rec.cameras.iter().map(|c| c.map(|c| c.p)).collect();
    reprojection_stats_of(&cams, &rec.points, &s.clean)
        .unwrap()
        .normalized_cost_px
}

/// With 5 % gross outliers (≥ 20 px), a robust loss recovers the reconstruction to the
/// estimation floor `σ sqrt(d/2V)` against the noise-free tracks, where least squares is
/// biased well above it (20 scenes of 10 views × 200 points, 30 % missing).
#[test]
fn robust_losses_resist_gross_outliers() {
    let outliers = Outliers {
        fraction: 0.05,
        magnitude_px: 30.0,
    };
    let runs: Vec<[f64; 3]> = (0..20u64)
        .into_par_iter()
        .map(|seed| {
            let opts = SynthOptions::seeded(seed)
                .with_views(10)
                .with_points(200)
                .with_noise(Noise::Gaussian { sigma: 1.0 })
                .with_missing(Missing::Random { fraction: 0.3 })
                .with_outliers(outliers);
            let s = generate(Protocol::Circular, &opts).unwrap();
            let (cams, pts) = perturbed_start(&s, seed, 2e-3);
            let floor =
                ml_estimation_floor(1.0, projective_dof(10, 200), 2 * s.tracks.observations());
            let run = |loss: Loss| {
                let mut o = BundleOptions::default();
                o.solver.loss = loss;
                let (rec, _) = bundle_adjust_projective(&cams, &pts, &s.tracks, &o).unwrap();
                error_to_clean(&rec, &s) / floor
            };
            [
                run(Loss::Squared),
                run(Loss::Huber { scale: 2.0 }),
                run(Loss::Cauchy { scale: 2.0 }),
            ]
        })
        .collect();
    let column = |k: usize| -> Vec<f64> { runs.iter().map(|r| r[k]).collect() };
    // Measured: least squares 3.67–4.24 times the floor, Huber 1.07–1.73, Cauchy 0.99–1.49.
    let biased: Vec<bool> = column(0).iter().map(|&v| v > 3.0).collect();
    assert_count_failing(&biased, 1, "least squares above 3 × the estimation floor");
    assert_per_trial(
        &column(1),
        2.0,
        1,
        "Huber (s = 2σ) error / estimation floor",
    );
    assert_per_trial(
        &column(2),
        1.6,
        1,
        "Cauchy (s = 2σ) error / estimation floor",
    );
}

/// The gauge: 11m − 15 camera parameters (one camera fixed, one restricted to 7), and the
/// fixed camera comes back unchanged up to scale.
#[test]
fn the_gauge_is_fixed_explicitly() {
    let s = scene(8, 9, 120, 0.4, 1.0);
    let (cams, pts) = perturbed_start(&s, 8, 2e-3);
    let (problem, _) = ProjectiveBundle::new(&cams, &pts, &s.tracks, 1.0).unwrap();
    let camera_dof: usize = (0..9).map(|i| problem.camera_dim(i)).sum();
    assert_eq!(camera_dof, 11 * 9 - 15);
    let (a, b) = problem.gauge_views();
    assert_eq!((problem.camera_dim(a), problem.camera_dim(b)), (0, 7));
    let (rec, summary) =
        bundle_adjust_projective(&cams, &pts, &s.tracks, &BundleOptions::default()).unwrap();
    assert_eq!(summary.optimizer.model_dof, projective_dof(9, 120));
    assert_eq!((summary.fixed_view, summary.restricted_view), (a, b));
    let out = rec.cameras[a].unwrap().p;
    assert!(projective_distance(out.as_slice(), cams[a].as_slice()) < 1e-12);
    assert!(projective_distance(rec.cameras[b].unwrap().p.as_slice(), cams[b].as_slice()) > 1e-6);
    assert_eq!(summary.per_view_rms_px.len(), 9);
}

/// Degenerate and invalid input is refused with a reason.
#[test]
fn degenerate_input_is_refused() {
    let s = scene(2, 6, 30, 0.0, 1.0);
    let (cams, pts) = (s.projective_cameras(), s.homogeneous_points());
    let opts = BundleOptions::default();
    let mut short = s.tracks.clone();
    for i in 1..6 {
        short.clear(i, 7);
    }
    let err = bundle_adjust_projective(&cams, &pts, &short, &opts).unwrap_err();
    assert!(
        err.is_degenerate() && err.to_string().contains("track 7 is seen in 1 view"),
        "{err}"
    );
    let mut sparse_view = s.tracks.clone();
    for j in 5..30 {
        sparse_view.clear(4, j);
    }
    let err = bundle_adjust_projective(&cams, &pts, &sparse_view, &opts).unwrap_err();
    assert!(
        err.is_degenerate() && err.to_string().contains("view 4 has 5 observations"),
        "{err}"
    );
    let err = bundle_adjust_projective(&cams[..5], &pts, &s.tracks, &opts).unwrap_err();
    assert!(!err.is_degenerate(), "{err}");
    let bad = BundleOptions { sigma: 0.0, ..opts };
    assert!(bundle_adjust_projective(&cams, &pts, &s.tracks, &bad).is_err());
}

/// From the library's projective factorization of complete tracks (50 scenes of 10 views ×
/// 2000 points, σ = 1 px), the bundle ends within 1 % of the ML floor and below the
/// factorization's cost.
#[test]
fn refines_the_factorization_to_the_ml_floor() {
    let (m, n) = (10, 2000);
    let runs: Vec<(f64, f64)> = (0..50u64)
        .into_par_iter()
        .map(|seed| {
            let s = scene(100 + seed, m, n, 0.0, 1.0);
            let fact = factorize_tracks(&s.tracks, &FactorizeOptions::default()).unwrap();
            let start = reprojection_stats_of(
                &fact.cameras.iter().copied().map(Some).collect::<Vec<_>>(),
                &fact.points.iter().copied().map(Some).collect::<Vec<_>>(),
                &s.tracks,
            )
            .unwrap();
            let (_, summary) = bundle_adjust_projective(
                &fact.cameras,
                &fact.points,
                &s.tracks,
                &BundleOptions::default(),
            )
            .unwrap();
            let floor = ml_residual_floor(1.0, projective_dof(m, n), 2 * m * n);
            (
                start.normalized_cost_px / floor,
                summary.stats.normalized_cost_px / floor,
            )
        })
        .collect();
    // Measured: the factorization starts at 1.002–1.019 times the floor; |final / floor − 1|
    // has median 0.0028 and maximum 0.0090 (no trial over the bound).
    let off: Vec<f64> = runs.iter().map(|r| (r.1 - 1.0).abs()).collect();
    assert_per_trial(&off, 0.01, 2, "|final / floor − 1| from the factorization");
    let improved: Vec<bool> = runs.iter().map(|r| r.1 <= r.0).collect();
    assert_count_failing(&improved, 0, "final cost at most the factorization's");
}
