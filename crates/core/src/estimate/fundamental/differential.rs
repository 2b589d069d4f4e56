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
use crate::optimize::{gauss_newton_step, Problem, ReducedProblem, SolverOptions};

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
    let problem = ReducedProblem {
        model: &EpipolarModel,
        obs: &obs,
    };
    let delta = gauss_newton_step(&problem, &f0, &SolverOptions::default());
    let mut g = f0;
    for (k, d) in delta.iter().enumerate() {
        g[(k / 3, k % 3)] += d;
    }
    let f_std = g / g.norm();
    let sampson_cost = (0..problem.groups())
        .map(|i| problem.group_cost(&f_std, i))
        .sum();
    let f = super::normalize_fundamental(&(data.tj.t.transpose() * f_std * data.ti.t));
    Ok(FundamentalUpdate {
        f,
        det_residual: f_std.determinant().abs(),
        sampson_cost,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::fundamental::{fundamental_optimal, OptimalOptions};
    use crate::metrics::gfr_fundamental;
    use crate::synth::protocol_j::{trial, Geometry, Motion};

    #[test]
    fn repeated_updates_converge_to_consistency_and_optimality() {
        let t = trial(2, Geometry::Strong, Motion::Forward, 60, 1.0, 21).unwrap();
        let opt =
            fundamental_optimal(&t.noisy[0], &t.noisy[1], 1.0, &OptimalOptions::default()).unwrap();
        // Start from a perturbed, inconsistent F.
        let mut f = opt.f.component_mul(&Mat3::from_fn(|a, b| {
            1.0 + 1e-3 * ((a * 3 + b) as f64 - 4.0)
        }));
        let mut dets = Vec::new();
        for _ in 0..4 {
            let up = fundamental_update(&f, &t.noisy[0], &t.noisy[1], 1.0).unwrap();
            dets.push(up.det_residual);
            f = up.f;
        }
        assert!(dets[3] < 1e-10, "{dets:?}");
        assert!(dets[1] < 1e-2 * dets[0] || dets[0] < 1e-12, "{dets:?}");
        let g_opt = gfr_fundamental(&opt.f, &t.clean[0], &t.clean[1], 1.0);
        let g_up = gfr_fundamental(&f, &t.clean[0], &t.clean[1], 1.0);
        assert!(
            (g_up - g_opt).abs() < 0.05 * g_opt.max(1.0),
            "{g_up} vs {g_opt}"
        );
    }

    /// Tracking F along a sequence of small motions with one update per frame stays near the
    /// per-frame optimal estimate.
    #[test]
    fn tracks_f_along_a_sequence() {
        let base = trial(2, Geometry::Strong, Motion::Lateral, 80, 0.5, 4).unwrap();
        let cam0 = base.cameras[0];
        let mut f = fundamental_optimal(
            &base.noisy[0],
            &base.noisy[1],
            0.5,
            &OptimalOptions::default(),
        )
        .unwrap()
        .f;
        let pts = base.points.clone();
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(9);
        for frame in 1..=10 {
            let mut cam = base.cameras[1];
            cam.t += nalgebra::Vector3::new(0.02 * frame as f64, 0.01, 0.0);
            let xi: Vec<Vec2> = pts
                .iter()
                .map(|x| project(&cam0, x, &mut rng, 0.5))
                .collect();
            let xj: Vec<Vec2> = pts
                .iter()
                .map(|x| project(&cam, x, &mut rng, 0.5))
                .collect();
            let clean_i: Vec<Vec2> = pts
                .iter()
                .map(|x| project(&cam0, x, &mut rng, 0.0))
                .collect();
            let clean_j: Vec<Vec2> = pts
                .iter()
                .map(|x| project(&cam, x, &mut rng, 0.0))
                .collect();
            f = fundamental_update(&f, &xi, &xj, 0.5).unwrap().f;
            let opt = fundamental_optimal(&xi, &xj, 0.5, &OptimalOptions::default()).unwrap();
            let g_up = gfr_fundamental(&f, &clean_i, &clean_j, 0.5);
            let g_opt = gfr_fundamental(&opt.f, &clean_i, &clean_j, 0.5);
            assert!(
                g_up < 2.0 * g_opt + 10.0,
                "frame {frame}: {g_up} vs {g_opt}"
            );
        }
    }

    fn project(
        cam: &crate::camera::MetricCamera,
        x: &nalgebra::Vector3<f64>,
        rng: &mut rand_chacha::ChaCha8Rng,
        sigma: f64,
    ) -> Vec2 {
        use rand::RngExt;
        let p = cam.projection() * crate::geom::Vec4::new(x.x, x.y, x.z, 1.0);
        let n: f64 = rng.sample(rand_distr::StandardNormal);
        let m: f64 = rng.sample(rand_distr::StandardNormal);
        Vec2::new(p.x / p.z + sigma * n, p.y / p.z + sigma * m)
    }
}
