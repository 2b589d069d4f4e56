//! Optimal refinement of the essential matrix on its manifold: `E = [t]× R` with the minimal
//! local parametrization `R ← exp([ω]×) R`, `t ← (t + τ₁b₁ + τ₂b₂)/‖·‖` (`b₁, b₂ ⊥ t`), five
//! parameters for the five degrees of freedom — no constraints, no gauge.
//!
//! Residuals are those of the implicit-feature framework (reduced Sampson or direct
//! gold-standard) in Hartley-standardized pixel coordinates, with the intrinsics carried into
//! those coordinates (`K′ = T K`), so the noise model is σ pixels per coordinate in the images
//! as measured.

use super::decompose::RelativePose;
use crate::error::{MvgError, Result};
use crate::estimate::fundamental::OptimalMethod;
use crate::estimate::orthonormal_complement;
use crate::estimate::pairs::StandardizedPairs;
use crate::geom::{skew, Mat3, Vec2, Vec3};
use crate::optimize::{fit_implicit, ImplicitModel, SolverOptions, Summary};
use nalgebra::{Matrix1x4, Rotation3, SMatrix, Vector1, Vector4};

/// Options of [`essential_optimal`] (the image noise σ comes with the data).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EssentialOptions {
    /// Reduced (Sampson) or direct (gold standard, the default).
    pub method: OptimalMethod,
    /// Search control and robust kernel.
    pub solver: SolverOptions,
}

impl EssentialOptions {
    /// Check the options as a whole: [`MvgError::InvalidInput`] naming the solver option
    /// that is invalid (a bad loss, no iteration allowed, a negative or non-finite tolerance
    /// or damping).
    pub fn validate(&self) -> Result<()> {
        self.solver.validate()
    }
}

/// The result of [`essential_optimal`].
#[derive(Debug, Clone)]
pub struct OptimalEssential {
    /// The refined relative pose (`‖t‖ = 1`, `det R = +1`).
    pub pose: RelativePose,
    /// `E = [t]× R` (Frobenius norm √2).
    pub e: Mat3,
    /// First-order covariance of the 5 local parameters `(ω, τ)` at the solution.
    pub covariance: SMatrix<f64, 5, 5>,
    /// Squared normalized error of each pair (χ² units).
    pub residuals_sq: Vec<f64>,
    /// Corrected pixel pairs, consistent with the pose (direct method only).
    pub corrected: Option<(Vec<Vec2>, Vec<Vec2>)>,
    /// The search report.
    pub summary: Summary,
}

/// The epipolar constraint of calibrated cameras over standardized pixel features.
pub(crate) struct EssentialModel {
    /// `(T_i K_i)⁻¹`, `(T_j K_j)⁻¹`.
    pub(crate) ki_inv: Mat3,
    pub(crate) kj_inv: Mat3,
}

impl ImplicitModel<4, 1, 5> for EssentialModel {
    type Model = RelativePose;

    fn constraint(
        &self,
        pose: &RelativePose,
        x: &Vector4<f64>,
    ) -> (Vector1<f64>, Matrix1x4<f64>, SMatrix<f64, 1, 5>) {
        let ni = self.ki_inv * Vec3::new(x[0], x[1], 1.0);
        let nj = self.kj_inv * Vec3::new(x[2], x[3], 1.0);
        let e = skew(&pose.t) * pose.r;
        let c = nj.dot(&(e * ni));
        let gi = self.ki_inv.transpose() * (e.transpose() * nj);
        let gj = self.kj_inv.transpose() * (e * ni);
        let a = Matrix1x4::new(gi.x, gi.y, gj.x, gj.y);
        // x̂_jᵀ [t]× v = (x̂_j × t)·v: rotation part y × (x̂_j × t), translation (x̂_j × b)·y.
        let y = pose.r * ni;
        let jt = nj.cross(&pose.t);
        let dw = y.cross(&jt);
        let [b1, b2] = orthonormal_complement(&pose.t);
        let b = SMatrix::<f64, 1, 5>::from_row_slice(&[
            dw.x,
            dw.y,
            dw.z,
            nj.cross(&b1).dot(&y),
            nj.cross(&b2).dot(&y),
        ]);
        (Vector1::new(c), a, b)
    }

    fn retract(&self, pose: &RelativePose, delta: &[f64]) -> RelativePose {
        let w = Vec3::new(delta[0], delta[1], delta[2]);
        let r = Rotation3::new(w).matrix() * pose.r;
        let [b1, b2] = orthonormal_complement(&pose.t);
        let t = (pose.t + b1 * delta[3] + b2 * delta[4]).normalize();
        RelativePose { r, t }
    }
}

/// Statistically optimal relative pose from `n ≥ 6` pixel correspondences of two cameras with
/// known intrinsics `k_i`, `k_j` and image noise `sigma_px` (px per coordinate), started from
/// `initial` (e.g. the 5-point solution chosen by cheirality): minimizes `Σ ρ(d_i²/σ²)` over the 5-dimensional essential manifold, with `d_i`
/// the Sampson (reduced) or exact (direct) distance of each pixel pair from the epipolar
/// geometry `F = K_j⁻ᵀ [t]× R K_i⁻¹`. Its ground-truth feature residual follows `χ²_5`.
///
/// Precondition: valid options ([`EssentialOptions::validate`], checked by
/// [`crate::estimate::estimate_essential`]).
///
/// Errors: bad shapes, non-finite input, non-invertible intrinsics or a bad σ → invalid input.
pub fn essential_optimal(
    xi: &[Vec2],
    xj: &[Vec2],
    k_i: &Mat3,
    k_j: &Mat3,
    initial: &RelativePose,
    sigma_px: f64,
    options: &EssentialOptions,
) -> Result<OptimalEssential> {
    let data = StandardizedPairs::new(xi, xj, sigma_px, 6)?;
    let inv = |name: &str, k: &Mat3| {
        k.try_inverse()
            .filter(|m| m.iter().all(|v| v.is_finite()))
            .ok_or_else(|| MvgError::argument(name, "the intrinsics matrix must be invertible"))
    };
    let model = EssentialModel {
        ki_inv: inv("k_i", &(data.ti.t * k_i))?,
        kj_inv: inv("k_j", &(data.tj.t * k_j))?,
    };
    let start = RelativePose {
        r: initial.r,
        t: initial.t.try_normalize(1e-300).ok_or_else(|| {
            MvgError::argument("initial", "the initial translation must be non-zero")
        })?,
    };
    let fit = fit_implicit(
        &model,
        &data.observations(),
        start,
        options.method,
        &options.solver,
    );
    let corrected = fit.corrected.as_ref().map(|c| data.corrected_to_pixels(c));
    let (pose, summary, residuals_sq, cov) =
        (fit.model, fit.summary, fit.residuals_sq, fit.covariance);
    Ok(OptimalEssential {
        e: pose.essential(),
        pose,
        covariance: SMatrix::<f64, 5, 5>::from_fn(|r, c| cov[(r, c)]),
        residuals_sq,
        corrected,
        summary,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::essential::{calibrated_points, essential_8point, pose_from_essential};
    use crate::estimate::robust::chi2_quantile;
    use crate::metrics::gfr_fundamental;
    use crate::synth::protocol_j::{trial, Geometry, Motion};
    use crate::testing::{assert_median_in, assert_per_trial};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn pixel_f(pose: &RelativePose, k: &Mat3) -> Mat3 {
        let ki = k.try_inverse().unwrap();
        ki.transpose() * pose.essential() * ki
    }

    fn start(t: &crate::synth::protocol_j::Trial) -> RelativePose {
        let k = t.cameras[0].k;
        let ci = calibrated_points(&k, &t.noisy[0]).unwrap();
        let cj = calibrated_points(&k, &t.noisy[1]).unwrap();
        let e = essential_8point(&ci, &cj).unwrap();
        pose_from_essential(&e, &ci, &cj).unwrap().0
    }

    /// 50 noise-free protocol-J pairs (forward and lateral motion alternating), each started
    /// from the true pose rotated by up to 0.02 rad per axis and with the translation moved
    /// by up to 0.05 per coordinate: the refinement returns the true pose (entries within
    /// `10⁻⁹`) on each.
    #[test]
    fn recovers_the_true_pose_from_noise_free_data() {
        let (mut rotation, mut translation) = (vec![], vec![]);
        for seed in 0..50 {
            let motion = [Motion::Forward, Motion::Lateral][seed as usize % 2];
            let t = trial(2, Geometry::Strong, motion, 30, 0.0, 600 + seed).unwrap();
            let k = t.cameras[0].k;
            let (truth_r, truth_t) = (t.cameras[1].r, t.cameras[1].t.normalize());
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut jitter = |m: f64| Vec3::from_fn(|_, _| rng.random_range(-m..m));
            let init = RelativePose {
                r: Rotation3::new(jitter(0.02)).matrix() * truth_r,
                t: (truth_t + jitter(0.05)).normalize(),
            };
            let opts = EssentialOptions::default();
            let est =
                essential_optimal(&t.clean[0], &t.clean[1], &k, &k, &init, 1.0, &opts).unwrap();
            rotation.push((est.pose.r - truth_r).amax());
            translation.push((est.pose.t - truth_t).amax());
        }
        assert_per_trial(&rotation, 1e-9, 0, "rotation error (largest entry)");
        assert_per_trial(&translation, 1e-9, 0, "translation error (largest entry)");
    }

    #[test]
    fn optimal_essential_reaches_the_chi2_floor() {
        // An ML estimate's GFR is χ²₅: each trial below the 0.999 quantile (one of 60 may
        // exceed it), and the median of GFR/5 near χ²₅'s 0.87.
        let trials = 60;
        let mut gfr = [vec![], vec![]];
        for seed in 0..trials {
            let t = trial(2, Geometry::Strong, Motion::Forward, 100, 1.0, 300 + seed).unwrap();
            let k = t.cameras[0].k;
            let init = start(&t);
            for (m, method) in [OptimalMethod::Reduced, OptimalMethod::Direct]
                .iter()
                .enumerate()
            {
                let opts = EssentialOptions {
                    method: *method,
                    ..Default::default()
                };
                let est =
                    essential_optimal(&t.noisy[0], &t.noisy[1], &k, &k, &init, 1.0, &opts).unwrap();
                gfr[m].push(gfr_fundamental(
                    &pixel_f(&est.pose, &k),
                    &t.clean[0],
                    &t.clean[1],
                    1.0,
                ));
            }
        }
        for (m, g) in gfr.iter().enumerate() {
            assert_per_trial(g, chi2_quantile(5, 0.999), 1, &format!("method {m}: GFR"));
            let per_dof: Vec<f64> = g.iter().map(|v| v / 5.0).collect();
            assert_median_in(&per_dof, 0.6, 1.2, &format!("method {m}: GFR/5"));
        }
    }
}
