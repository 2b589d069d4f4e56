//! The differential (tracking) update of F (Triggs, ICCV'99 (differential), §5).
//!
//! Given a previous estimate `F` (for example of the pair 1–2) and correspondences of a new
//! pair 1–2′ with `P₂′ = P₂ + ΔP₂`, the first-order expansion of the 1–2′ epipolar constraint
//! `x₁ᵀ F₁₂′ x₂′ ≈ x₁ᵀ (F + ΔF) x₂′ = 0` is linear in `ΔF`. With the error weights precomputed
//! from `F` (the Sampson normalizers), the linearized consistency constraint
//! `tr(cof(F)ᵀ ΔF) + det F = 0` and the gauge condition `tr(Fᵀ ΔF) = 0`, estimating `ΔF` is a
//! 9-variable linear least-squares problem with 2 linear constraints — exactly one SQP step of
//! the optimal (reduced) estimator started from `F`. Seven correspondences suffice, and
//! repeated updates converge to consistency (`det F → 0` quadratically) as the tensor is
//! tracked along the sequence.

use super::optimal::EpipolarModel;
use crate::error::{MvgError, Result};
use crate::estimate::pairs::StandardizedPairs;
use crate::geom::{Mat3, Vec2};
use crate::optimize::{
    DenseMethod, ImplicitProblem, NumericalMethod, OptimalMethod, Problem, SolverOptions,
};

/// The result of [`fundamental_update`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FundamentalUpdate {
    /// The updated `F + ΔF` in pixels, unit Frobenius norm, largest-magnitude entry positive.
    /// It satisfies `det F = 0` to first order only; apply
    /// [`super::enforce_rank2`] for an exactly consistent matrix.
    pub f: Mat3,
    /// `|det|` of the unit-norm updated F in standardized coordinates (the consistency left).
    pub det_residual: f64,
    /// Sampson cost `Σ d_i²/σ²` of the updated F (χ²).
    pub sampson_cost: f64,
}

/// One differential update of `previous` (pixels, `x_jᵀ F x_i = 0`) from `n ≥ 7`
/// correspondences of the new pair, with pixel noise σ = `sigma_px` for the weights.
///
/// Errors: bad shapes → invalid input; a zero or non-finite `previous` → invalid input.
pub fn fundamental_update(
    previous: &Mat3,
    xi: &[Vec2],
    xj: &[Vec2],
    sigma_px: f64,
) -> Result<FundamentalUpdate> {
    if previous.iter().any(|v| !v.is_finite()) || previous.norm() == 0.0 {
        return Err(MvgError::argument(
            "previous",
            "the previous F must be finite and non-zero",
        ));
    }
    let data = StandardizedPairs::new(xi, xj, sigma_px, 7)?;
    let obs = data.observations();
    // The previous F in standardized coordinates, unit norm but not projected: an
    // inconsistent F is driven towards det F = 0 by the linearized constraint.
    let g = data.tj.t_inv.transpose() * previous * data.ti.t_inv;
    let f0 = g / g.norm();
    let problem = ImplicitProblem {
        model: &EpipolarModel,
        obs: &obs,
        method: OptimalMethod::Reduced,
    };
    let delta = DenseMethod::new(&problem, &SolverOptions::default())
        .linearize(&problem.start(f0))
        .gauss_newton();
    let g = f0 + Mat3::from_row_slice(delta.as_slice());
    let f_std = g / g.norm();
    let updated = problem.start(f_std);
    let sampson_cost = (0..problem.groups())
        .map(|i| problem.group_cost(&updated, i))
        .sum();
    Ok(FundamentalUpdate {
        f: data.to_pixels(&f_std),
        det_residual: f_std.determinant().abs(),
        sampson_cost,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::fundamental::{fundamental_optimal, OptimalOptions};
    use crate::estimate::robust::chi2_quantile;
    use crate::metrics::gfr_fundamental;
    use crate::synth::protocol_j::{trial, Geometry, Motion};
    use crate::testing::{assert_count_failing, assert_per_trial};

    /// Protocol J (strong geometry, forward motion, 60 pairs, σ = 1 px), 50 scenes: four
    /// updates from a perturbed, inconsistent optimal F drive it towards consistency (they
    /// shrink `|det|` 1000-fold; one of 50 may miss) and reach the ML floor (each trial's
    /// GFR below the 0.999 quantile of χ²₇ — one of 50 may exceed it — and within 5 % of the
    /// optimal estimate's, five of 50 may miss).
    #[test]
    fn repeated_updates_converge_to_consistency_and_optimality() {
        let (mut converged, mut close) = (vec![], vec![]);
        let mut gfr = vec![];
        for seed in 0..50 {
            let t = trial(2, Geometry::Strong, Motion::Forward, 60, 1.0, 2100 + seed).unwrap();
            let (xi, xj) = (&t.noisy[0], &t.noisy[1]);
            let opt = fundamental_optimal(xi, xj, 1.0, &OptimalOptions::default()).unwrap();
            let mut f = opt.f.component_mul(&Mat3::from_fn(|a, b| {
                1.0 + 1e-3 * ((a * 3 + b) as f64 - 4.0)
            }));
            let mut dets = Vec::new();
            for _ in 0..4 {
                let up = fundamental_update(&f, xi, xj, 1.0).unwrap();
                dets.push(up.det_residual);
                f = up.f;
            }
            converged.push(dets[3] <= 1e-3 * dets[0]);
            let g_opt = gfr_fundamental(&opt.f, &t.clean[0], &t.clean[1], 1.0);
            let g_up = gfr_fundamental(&f, &t.clean[0], &t.clean[1], 1.0);
            close.push((g_up - g_opt).abs() < 0.05 * g_opt.max(1.0));
            gfr.push(g_up);
        }
        assert_count_failing(&converged, 1, "four updates shrink |det| 1000-fold");
        assert_count_failing(&close, 5, "GFR within 5 % of the optimal estimate's");
        assert_per_trial(&gfr, chi2_quantile(7, 0.999), 1, "GFR of the updated F");
    }

    /// Tracking F along protocol-J sequences (strong geometry, lateral motion, 80 points,
    /// σ = 0.5 px; the second camera moving 0.02 units per frame, 10 frames, one update per
    /// frame), 50 sequences: at every frame the tracked F stays near the frame's optimal
    /// estimate (GFR at most twice its own plus 10) and, at the last frame, below the 0.999
    /// quantile of χ²₇; one sequence of the 50 may miss each bound.
    #[test]
    fn tracks_f_along_a_sequence() {
        let (mut near, mut last) = (vec![], vec![]);
        for seed in 0..50 {
            let base = trial(2, Geometry::Strong, Motion::Lateral, 80, 0.5, 2200 + seed).unwrap();
            let opts = OptimalOptions::default();
            let mut f = fundamental_optimal(&base.noisy[0], &base.noisy[1], 0.5, &opts)
                .unwrap()
                .f;
            let mut ok = true;
            let mut g_last = 0.0;
            for frame in 1..=10u64 {
                let mut cameras = base.cameras.clone();
                cameras[1].t += nalgebra::Vector3::new(0.02 * frame as f64, 0.01, 0.0);
                let (clean, noisy) = views(&cameras, &base.points, 0.5, 100 * seed + frame);
                f = fundamental_update(&f, &noisy[0], &noisy[1], 0.5).unwrap().f;
                let opt = fundamental_optimal(&noisy[0], &noisy[1], 0.5, &opts).unwrap();
                g_last = gfr_fundamental(&f, &clean[0], &clean[1], 0.5);
                let g_opt = gfr_fundamental(&opt.f, &clean[0], &clean[1], 0.5);
                ok &= g_last < 2.0 * g_opt + 10.0;
            }
            near.push(ok);
            last.push(g_last);
        }
        assert_count_failing(&near, 1, "tracked F near the per-frame optimal estimate");
        assert_per_trial(&last, chi2_quantile(7, 0.999), 1, "GFR of the tracked F");
    }

    /// Noise-free and noisy (Gaussian, `sigma` px, seeded) projections of `points` in the
    /// first two `cameras`.
    fn views(
        cameras: &[crate::camera::MetricCamera],
        points: &[nalgebra::Vector3<f64>],
        sigma: f64,
        seed: u64,
    ) -> ([Vec<Vec2>; 2], [Vec<Vec2>; 2]) {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let clean = [0, 1].map(|v| {
            let p = cameras[v].projection();
            points
                .iter()
                .map(|x| crate::geom::dehom(&(p * x.push(1.0))).unwrap())
                .collect::<Vec<Vec2>>()
        });
        let noisy = clean.clone().map(|c| {
            c.iter()
                .map(|x| {
                    let n: f64 = rng.sample(rand_distr::StandardNormal);
                    let m: f64 = rng.sample(rand_distr::StandardNormal);
                    x + Vec2::new(n, m) * sigma
                })
                .collect()
        });
        (clean, noisy)
    }
}
