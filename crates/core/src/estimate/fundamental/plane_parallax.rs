//! Plane-plus-parallax estimate of F for near-planar scenes: a start for the optimal
//! estimator that does not depend on the conditioning of the 8-point system.
//!
//! When the scene is close to a plane, `x_j ≃ H x_i + ρ e_j` with `H` the homography of the
//! dominant plane, `e_j` the epipole and `ρ` a small per-point parallax. Every rank-2 F can be
//! written `F = [e_j]× M` (`M` any homography compatible with F), and
//! `x_jᵀ [e_j]× H x_i = e_j · (H x_i × x_j)`: once `H` is known, the epipolar constraint is
//! linear in the epipole. On near-planar data the epipole is the weakly determined part of F —
//! the parallax is of the order of the noise — and its cost profile has several basins; the
//! normalized 8-point estimate fixes it by the rank-2 projection of an unconstrained algebraic
//! fit and regularly lands in the wrong basin (at 1 % relief, 1 px noise and forward motion,
//! 60–90° away from the truth on the sphere of standardized epipoles), from which
//! Levenberg–Marquardt converges to a local minimum well above the global one. So the
//! epipole is searched globally here, on a profile that is cheap to evaluate:
//!
//! 1. `H` by the linear DLT over all pairs;
//! 2. for an epipole `e` (unit 3-vector, `e ~ −e`), the profile
//!    `P(e) = min_{eᵀF = 0, ‖F‖ = 1} Σ_k w_k(e) (x_jᵀ F x_i)²`, with `w_k(e)` the Sampson
//!    weight `1/(σ_j²‖(F₀x_i)₁₂‖² + σ_i²‖(F₀ᵀx_j)₁₂‖²)` of `F₀ = [e]× H / ‖[e]× H‖` — the
//!    first-order χ² of the best F with that epipole, the weights taken at the plane's F.
//!    The admissible F are `F = U Y` (`U = (u₁ u₂)` an orthonormal basis of `e⊥`, `Y` 2 × 3,
//!    `‖F‖ = ‖Y‖`), so `P(e)` is the smallest eigenvalue of a 6 × 6 weighted normal matrix
//!    with rows `(u₁·x_j) x_iᵀ, (u₂·x_j) x_iᵀ`; the weight's denominator is a quadratic form
//!    `eᵀA_k e` (both `F₀x_i = e × H x_i` and `F₀ᵀx_j = Hᵀ[x_j]× e` are linear in `e`),
//!    precomputed per pair;
//! 3. `P` on [`GRID`] directions of the hemisphere (spacing ≈ 8°, wide enough for the
//!    basins, whose minima lie up to ≈ 25° from the truth at 1 % relief); the best
//!    [`CANDIDATES`] directions at least [`SEPARATION`] apart are refined by
//!    Levenberg–Marquardt ([`crate::optimize`]) on the residuals `√w_k(e) x_jᵀ F x_i` over
//!    the epipole and F jointly (constraints `eᵀF = 0`, `‖F‖ = 1`; analytic Jacobian, the
//!    weights' gradient included), starting from the best F of each direction; the best F
//!    of each refined epipole (an accurate QR/SVD solve) is recomputed, and the lowest `P`
//!    gives the estimate.
//!
//! `P` is zero at the true epipole on noise-free data whatever the weights, so the estimate is
//! exact there (with any relief that makes the epipole unique). The cost is `O(n · GRID)`
//! multiply-adds plus a few dozen `O(n)` refinement passes, independent of the noise.

use crate::error::{MvgError, Result};
use crate::estimate::homography::homography_dlt_raw;
use crate::estimate::orthonormal_complement;
use crate::estimate::pairs::StandardizedPairs;
use crate::estimate::residuals::sampson_homography_scaled_sq;
use crate::geom::{skew, Mat3, Vec2, Vec3};
use crate::linalg::TriangularAccumulator;
use crate::optimize::{self, Problem, SolverOptions, Summary};
use nalgebra::{DMatrix, Matrix6, SMatrix, Vector6};

/// Directions of the epipole grid on the hemisphere.
const GRID: usize = 300;
/// Grid minima refined locally; the best refined one is returned.
const CANDIDATES: usize = 2;
/// Smallest angle (radians, ≈ 17°) between two refined grid directions.
const SEPARATION: f64 = 0.3;
/// Largest homography χ² per pair of data without parallax — every pair on the homography up
/// to rounding (about 1e-27 per pair at 1 px noise in standardized units), so that every
/// epipole fits.
const NO_PARALLAX: f64 = 1e-20;
/// The refinement stops when an iteration lowers `P` by less than this fraction: on noisy data
/// the start need only lie in the right basin (1e-4 of a χ² near `n` is far below one unit),
/// while on noise-free data `P` falls to rounding level within a few Gauss–Newton steps.
const REFINE_TOLERANCE: f64 = 1e-4;

/// The dominant-plane homography and how well it explains the data.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DominantPlane {
    /// `x_j ≃ H x_i` by the linear DLT in the coordinates given, unit Frobenius norm.
    pub h: Mat3,
    /// `Σ_k d_k²`: the first-order (Sampson) χ² of the pairs under `H`, two degrees of
    /// freedom per pair, in σ units.
    pub cost: f64,
}

/// The DLT homography of all pairs (coordinates given, homogeneous with third coordinate 1)
/// and its Sampson χ² with the per-image variances
/// ([`crate::estimate::residuals::sampson_homography_scaled_sq`]); `None` when the DLT is rank
/// deficient.
pub(crate) fn dominant_plane(
    ui: &[Vec3],
    uj: &[Vec3],
    var_i: f64,
    var_j: f64,
) -> Option<DominantPlane> {
    let pi: Vec<Vec2> = ui.iter().map(|u| u.xy()).collect();
    let pj: Vec<Vec2> = uj.iter().map(|u| u.xy()).collect();
    let h = homography_dlt_raw(&pi, &pj, None)?;
    let cost = ui
        .iter()
        .zip(uj)
        .map(|(a, b)| sampson_homography_scaled_sq(&h, &a.xy(), &b.xy(), (var_i, var_j)))
        .sum();
    Some(DominantPlane { h, cost })
}

/// `m` nearly uniform directions on the upper hemisphere (a Fibonacci spiral); with `e ~ −e`
/// they cover every epipole, at infinity included.
fn hemisphere(m: usize) -> Vec<Vec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..m)
        .map(|k| {
            let z = 1.0 - (k as f64 + 0.5) / m as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let th = golden * k as f64;
            Vec3::new(r * th.cos(), r * th.sin(), z)
        })
        .collect()
}

/// The epipole profile `P(e)` of the module documentation, with its per-pair data.
struct Profile<'a> {
    ui: &'a [Vec3],
    uj: &'a [Vec3],
    /// `A_k`, the Sampson denominator of `[e]× H` as the quadratic form `eᵀA_k e`.
    forms: Vec<Mat3>,
    h: Mat3,
}

impl<'a> Profile<'a> {
    fn new(h: &Mat3, ui: &'a [Vec3], uj: &'a [Vec3], var_i: f64, var_j: f64) -> Self {
        let forms: Vec<Mat3> = ui
            .iter()
            .zip(uj)
            .map(|(pi, pj)| {
                let p = h * pi;
                // (e × p)₁ = (0, p_z, −p_y)·e, (e × p)₂ = (−p_z, 0, p_x)·e.
                let a1 = Vec3::new(0.0, p.z, -p.y);
                let a2 = Vec3::new(-p.z, 0.0, p.x);
                // Fᵀx_j = Hᵀ[x_j]× e: its first two rows.
                let m = h.transpose() * skew(pj);
                let b1: Vec3 = m.row(0).transpose();
                let b2: Vec3 = m.row(1).transpose();
                (a1 * a1.transpose() + a2 * a2.transpose()) * var_j
                    + (b1 * b1.transpose() + b2 * b2.transpose()) * var_i
            })
            .collect();
        Self {
            ui,
            uj,
            forms,
            h: *h,
        }
    }

    /// `‖[e]× H‖²` for a unit `e`: `‖H‖² − ‖Hᵀe‖²`.
    fn plane_norm_sq(&self, e: &Vec3) -> f64 {
        self.h.norm_squared() - (self.h.transpose() * e).norm_squared()
    }

    /// Squared Sampson weight of pair `k` for the unit-norm `[e]× H` (0 when undefined).
    #[inline]
    fn weight(&self, k: usize, e: &Vec3, norm_sq: f64) -> f64 {
        let q = e.dot(&(self.forms[k] * e));
        if q > 0.0 && q.is_finite() {
            norm_sq / q
        } else {
            0.0
        }
    }

    /// The 6-vector row `((u₁·x_j) x_iᵀ, (u₂·x_j) x_iᵀ)` of pair `k`.
    #[inline]
    fn row(&self, k: usize, u1: &Vec3, u2: &Vec3) -> Vector6<f64> {
        let (pi, pj) = (&self.ui[k], &self.uj[k]);
        let (s1, s2) = (u1.dot(pj), u2.dot(pj));
        Vector6::new(
            s1 * pi.x,
            s1 * pi.y,
            s1 * pi.z,
            s2 * pi.x,
            s2 * pi.y,
            s2 * pi.z,
        )
    }

    /// `P(e)`: the smallest eigenvalue of the weighted normal matrix `Σ_k w_k r_k r_kᵀ` of the
    /// rows of [`Self::row`] (for ranking the grid).
    fn profile(&self, e: &Vec3) -> f64 {
        let [u1, u2] = orthonormal_complement(e);
        let norm_sq = self.plane_norm_sq(e);
        let s = (0..self.ui.len()).fold(Matrix6::zeros(), |s, k| {
            let r = self.row(k, &u1, &u2);
            s + r * r.transpose() * self.weight(k, e, norm_sq)
        });
        s.symmetric_eigenvalues().min()
    }

    /// The minimizing F for epipole `e` (unit norm, `eᵀF = 0`) from the QR factor of the
    /// weighted rows and its SVD, and the residuals `√w_k x_jᵀ F x_i`; the sign of F is
    /// chosen to agree with `reference` when given.
    fn fit(&self, e: &Vec3, reference: Option<&Mat3>) -> Option<(Mat3, Vec<f64>)> {
        let [u1, u2] = orthonormal_complement(e);
        let norm_sq = self.plane_norm_sq(e);
        let weights: Vec<f64> = (0..self.ui.len())
            .map(|k| self.weight(k, e, norm_sq).sqrt())
            .collect();
        let mut acc = TriangularAccumulator::<6>::new();
        for (k, w) in weights.iter().enumerate() {
            if *w > 0.0 {
                acc.push(&(self.row(k, &u1, &u2).transpose() * *w));
            }
        }
        let r: &SMatrix<f64, 6, 6> = acc.factor();
        if !r.iter().all(|v| v.is_finite()) {
            return None;
        }
        let svd = r.svd(false, true);
        let vt = svd.v_t?;
        let y = vt.row(svd.singular_values.imin());
        let mut f = Mat3::zeros();
        for q in 0..3 {
            for a in 0..3 {
                f[(a, q)] = u1[a] * y[q] + u2[a] * y[3 + q];
            }
        }
        if reference.is_some_and(|g| g.dot(&f) < 0.0) {
            f = -f;
        }
        let res = weights
            .iter()
            .enumerate()
            .map(|(k, w)| w * self.uj[k].dot(&(f * self.ui[k])))
            .collect();
        Some((f, res))
    }

    /// The Sampson weight `√w_k(e)` of pair `k` and its gradient in `e ∈ ℝ³` (taken along the
    /// sphere's tangents by the caller).
    ///
    /// With `N(e) = ‖H‖² − ‖Hᵀe‖²` and `q = eᵀA_k e`, `w = N/q` and
    /// `∇√w = −(HHᵀe + w A_k e) / (q √w)`; both are zero where the weight is undefined.
    fn weight_and_gradient(&self, k: usize, e: &Vec3) -> (f64, Vec3) {
        let norm_sq = self.plane_norm_sq(e);
        let w = self.weight(k, e, norm_sq);
        if w <= 0.0 {
            return (0.0, Vec3::zeros());
        }
        let ae = self.forms[k] * e;
        let q = e.dot(&ae);
        let sw = w.sqrt();
        let hhe = self.h * (self.h.transpose() * e);
        (sw, -(hhe + ae * w) / (q * sw))
    }

    /// Levenberg–Marquardt refinement of `P` from the epipole `e0` ([`crate::optimize`], over
    /// the epipole and F jointly, see [`EpipoleState`]) with the search options `opts`
    /// ([`refine_options`] in the library), then the best F for the refined epipole. Returns
    /// `(P, F, summary)`, `None` when no F fits an epipole. The result of a search stopped by
    /// its iteration limit is returned too: it is a start for the optimal estimator, which
    /// needs it only in the right basin (its own summary reports the convergence), and
    /// [`optimize::converged`] turns it into [`MvgError::NotConverged`] for a caller that
    /// needs a stationary point.
    fn refine(&self, e0: &Vec3, opts: &SolverOptions) -> Option<(f64, Mat3, Summary)> {
        let e = e0.normalize();
        let (f, _) = self.fit(&e, None)?;
        let (state, summary) = optimize::solve(self, EpipoleState { e, f }, opts);
        let (f, res) = self.fit(&state.e, Some(&state.f))?;
        Some((res.iter().map(|r| r * r).sum(), f, summary))
    }
}

/// The search options of [`Profile::refine`]: at most 20 iterations, until an iteration lowers
/// `P` by less than [`REFINE_TOLERANCE`].
fn refine_options() -> SolverOptions {
    SolverOptions {
        max_iterations: 20,
        cost_tolerance: REFINE_TOLERANCE,
        ..SolverOptions::default()
    }
}

/// A point of the refinement of [`Profile`]: a unit epipole `e` and a unit F with `eᵀF = 0`.
#[derive(Debug, Clone, Copy)]
struct EpipoleState {
    e: Vec3,
    f: Mat3,
}

/// The profile's minimization over `(e, F)` jointly: the cost `Σ_k w_k(e) (x_jᵀ F x_i)²`, one
/// group per pair with the residual `√w_k(e) x_jᵀ F x_i`, whose minimum over F for a fixed `e`
/// is `P(e)`. The step `δ = (a₁, a₂, δF)` moves `e` along the orthonormal basis `(t₁, t₂)` of
/// `e⊥` and F by its 9 entries (row-major); the internal constraints `Fᵀe = 0` (3) and
/// `‖F‖² = 1` leave the 7 degrees of freedom of a rank-2 F. The retraction normalizes `e`,
/// projects `F + δF` onto `e⊥` on the left and normalizes it, so every state is exact.
impl Problem for Profile<'_> {
    type State = EpipoleState;
    fn dim(&self) -> usize {
        11
    }
    fn groups(&self) -> usize {
        self.ui.len()
    }
    fn group_dim(&self) -> usize {
        1
    }
    /// `∂r/∂a_c = (x_jᵀ F x_i) ∇√w · t_c`, `∂r/∂F_ab = √w x_j[a] x_i[b]`.
    fn linearize_group(&self, s: &EpipoleState, k: usize, e: &mut [f64], jac: &mut [f64]) {
        let (pi, pj) = (&self.ui[k], &self.uj[k]);
        let (sw, grad) = self.weight_and_gradient(k, &s.e);
        let c = pj.dot(&(s.f * pi));
        let [t1, t2] = orthonormal_complement(&s.e);
        e[0] = sw * c;
        jac[0] = c * grad.dot(&t1);
        jac[1] = c * grad.dot(&t2);
        for a in 0..3 {
            for b in 0..3 {
                jac[2 + 3 * a + b] = sw * pj[a] * pi[b];
            }
        }
    }
    fn group_cost(&self, s: &EpipoleState, k: usize) -> f64 {
        let w = self.weight(k, &s.e, self.plane_norm_sq(&s.e));
        w * self.uj[k].dot(&(s.f * self.ui[k])).powi(2)
    }
    /// `Fᵀe` with `d(Fᵀe) = Fᵀ(a₁t₁ + a₂t₂) + δFᵀe`, and `(‖F‖² − 1)/2` with gradient `vec F`.
    fn constraints(&self, s: &EpipoleState) -> (Vec<f64>, DMatrix<f64>) {
        let [t1, t2] = orthonormal_complement(&s.e);
        let fte = s.f.transpose() * s.e;
        let mut k = DMatrix::zeros(4, 11);
        for q in 0..3 {
            k[(q, 0)] = s.f.column(q).dot(&t1);
            k[(q, 1)] = s.f.column(q).dot(&t2);
            for a in 0..3 {
                k[(q, 2 + 3 * a + q)] = s.e[a];
            }
        }
        for a in 0..3 {
            for b in 0..3 {
                k[(3, 2 + 3 * a + b)] = s.f[(a, b)];
            }
        }
        let values = vec![fte.x, fte.y, fte.z, 0.5 * (s.f.norm_squared() - 1.0)];
        (values, k)
    }
    fn retract(&self, s: &EpipoleState, delta: &[f64]) -> EpipoleState {
        let [t1, t2] = orthonormal_complement(&s.e);
        let e = (s.e + t1 * delta[0] + t2 * delta[1]).normalize();
        let mut f = s.f + Mat3::from_row_slice(&delta[2..11]);
        f -= e * (e.transpose() * f);
        EpipoleState { e, f: f / f.norm() }
    }
}

/// The plane-plus-parallax F (module documentation) for pairs in the coordinates given
/// (standardized, homogeneous with third coordinate 1) with the per-image noise variances in
/// those units, from their dominant plane: rank 2, unit Frobenius norm. `None` when there is
/// no parallax (the homography's χ² is at rounding level) or no epipole could be fitted.
pub(crate) fn plane_parallax_raw(
    plane: &DominantPlane,
    ui: &[Vec3],
    uj: &[Vec3],
    var_i: f64,
    var_j: f64,
) -> Option<Mat3> {
    if plane.cost.is_nan() || plane.cost <= NO_PARALLAX * ui.len() as f64 {
        return None;
    }
    let profile = Profile::new(&plane.h, ui, uj, var_i, var_j);
    let mut scored: Vec<(f64, Vec3)> = hemisphere(GRID)
        .into_iter()
        .map(|e| (profile.profile(&e), e))
        .filter(|(p, _)| p.is_finite())
        .collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    let cos_sep = SEPARATION.cos();
    let mut picked: Vec<Vec3> = Vec::with_capacity(CANDIDATES);
    for (_, e) in &scored {
        if picked.len() == CANDIDATES {
            break;
        }
        if picked.iter().all(|p| p.dot(e).abs() < cos_sep) {
            picked.push(*e);
        }
    }
    let (_, f, _) = picked
        .iter()
        .filter_map(|e| profile.refine(e, &refine_options()))
        .min_by(|a, b| a.0.total_cmp(&b.0))?;
    let norm = f.norm();
    (norm > 0.0 && norm.is_finite()).then(|| f / norm)
}

/// Plane-plus-parallax fundamental matrix from `n ≥ 8` pixel correspondences,
/// `x_jᵀ F x_i = 0`, for near-planar scenes: the dominant-plane homography `H` (normalized
/// DLT), then a global search over the epipole of the first-order χ² of the best F with that
/// epipole, Sampson-weighted at `[e]× H` (see the module documentation; Hartley-standardized
/// coordinates, equal noise in both images). Exact on noise-free data that determine F; with
/// noise, a starting point for [`super::fundamental_optimal`], which uses it internally.
/// Unit Frobenius norm, largest-magnitude entry positive, `det F = 0`.
///
/// Errors: bad shapes or non-finite input → invalid input; collinear points, or no epipole
/// fitted → degenerate.
pub fn fundamental_plane_parallax(xi: &[Vec2], xj: &[Vec2]) -> Result<Mat3> {
    let data = StandardizedPairs::new(xi, xj, 1.0, 8)?;
    let degenerate = || {
        MvgError::degenerate(
            "the correspondences do not determine a plane-plus-parallax fundamental matrix \
             (no homography, or no epipole)",
            "add correspondences spread over the image and off the dominant plane",
        )
    };
    let plane =
        dominant_plane(&data.ui, &data.uj, data.var_i, data.var_j).ok_or_else(degenerate)?;
    let f = plane_parallax_raw(&plane, &data.ui, &data.uj, data.var_i, data.var_j)
        .ok_or_else(degenerate)?;
    Ok(data.to_pixels(&f))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::residuals::sampson_homography_sq;
    use crate::geom::projective_distance;
    use crate::optimize::summary_checks::{
        assert_converged_run, assert_stopped_after_one, not_converged_parts,
    };
    use crate::synth::protocol_j::{trial, Geometry, Motion};
    use crate::tensor::fundamental_from_cameras;
    use approx::assert_relative_eq;

    fn truth(t: &crate::synth::protocol_j::Trial) -> Mat3 {
        fundamental_from_cameras(&t.cameras[0].projection(), &t.cameras[1].projection())
    }

    /// Noise-free scenes with relief — the 1 % weak one and the depth volume, both motions:
    /// the estimate is the true F, although the DLT homography of such a scene is not
    /// compatible with it.
    #[test]
    fn noise_free_data_with_relief_give_the_true_f() {
        for geometry in [Geometry::Weak, Geometry::Strong] {
            for motion in [Motion::Forward, Motion::Lateral] {
                let t = trial(2, geometry, motion, 60, 0.0, 11).unwrap();
                let f = fundamental_plane_parallax(&t.clean[0], &t.clean[1]).unwrap();
                let d = projective_distance(f.as_slice(), truth(&t).as_slice());
                assert!(d < 1e-11, "{geometry:?} {motion:?}: {d}");
                assert!(f.determinant().abs() < 1e-12);
            }
        }
    }

    /// The profile from the normal matrix equals the accurate one (QR, SVD, explicit
    /// residuals) on noisy data, for epipoles all over the sphere.
    #[test]
    fn normal_matrix_profile_matches_the_accurate_fit() {
        let t = trial(2, Geometry::Weak, Motion::Forward, 80, 1.0, 4).unwrap();
        let data = StandardizedPairs::new(&t.noisy[0], &t.noisy[1], 1.0, 8).unwrap();
        let plane = dominant_plane(&data.ui, &data.uj, data.var_i, data.var_j).unwrap();
        let profile = Profile::new(&plane.h, &data.ui, &data.uj, data.var_i, data.var_j);
        for e in hemisphere(25) {
            let normal = profile.profile(&e);
            let (f, res) = profile.fit(&e, None).unwrap();
            let accurate: f64 = res.iter().map(|r| r * r).sum();
            assert!(
                (normal - accurate).abs() <= 1e-8 * accurate,
                "{e:?}: {normal} vs {accurate}"
            );
            assert!((f.transpose() * e).norm() < 1e-12, "eᵀF = 0");
            assert!((f.norm() - 1.0).abs() < 1e-12);
        }
    }

    /// The standardized pairs of a seeded near-planar scene (1 % relief, forward motion,
    /// 50 pairs, 1 px noise) and their dominant plane.
    fn weak_case(seed: u64) -> (StandardizedPairs, DominantPlane) {
        let t = trial(2, Geometry::Weak, Motion::Forward, 50, 1.0, seed).unwrap();
        let data = StandardizedPairs::new(&t.noisy[0], &t.noisy[1], 1.0, 8).unwrap();
        let plane = dominant_plane(&data.ui, &data.uj, data.var_i, data.var_j).unwrap();
        (data, plane)
    }

    /// The grid direction of lowest profile: the first start the estimator refines.
    fn best_grid_direction(profile: &Profile) -> Vec3 {
        hemisphere(GRID)
            .into_iter()
            .min_by(|a, b| profile.profile(a).total_cmp(&profile.profile(b)))
            .unwrap()
    }

    /// The joint epipole-and-F problem: Jacobian (with the weights' gradient), cost gradient
    /// and cost against central differences through its retraction, on noisy weak data at a
    /// few epipoles with their best F.
    #[test]
    fn profile_problem_derivatives_match_central_differences() {
        use crate::optimize::{check_derivatives, DerivativeTolerances, Tolerance};
        let (data, plane) = weak_case(9);
        let profile = Profile::new(&plane.h, &data.ui, &data.uj, data.var_i, data.var_j);
        let tol = DerivativeTolerances::all(Tolerance::new(1e-9, 1e-6));
        for e in hemisphere(4) {
            let (f, _) = profile.fit(&e, None).unwrap();
            let report = check_derivatives(&profile, &EpipoleState { e, f }, 1e-6);
            assert_eq!(report.directions, 7);
            report
                .verify(&tol)
                .map_err(|m| format!("{e:?}: {m}"))
                .unwrap();
        }
    }

    /// From the best grid direction of each of 50 seeded near-planar scenes, the refinement
    /// converges, within 7 iterations for all but 3 of them; its initial cost is the profile
    /// at the start, and the best F of the refined epipole is at most the search's final cost.
    #[test]
    fn profile_refinement_reports_convergence() {
        let mut slow = 0;
        for seed in 0..50 {
            let (data, plane) = weak_case(200 + seed);
            let profile = Profile::new(&plane.h, &data.ui, &data.uj, data.var_i, data.var_j);
            let e = best_grid_direction(&profile);
            let (p, _, summary) = profile.refine(&e, &refine_options()).unwrap();
            assert_converged_run(&summary);
            slow += usize::from(summary.iterations > 7);
            let start: f64 = profile.fit(&e, None).unwrap().1.iter().map(|r| r * r).sum();
            assert_relative_eq!(summary.initial_cost, start, max_relative = 1e-9);
            assert!(p <= summary.final_cost * (1.0 + 1e-9), "{seed}: {p}");
            assert_eq!((summary.groups, summary.model_dof), (50, 7), "{seed}");
        }
        assert!(
            slow <= 3,
            "{slow} of 50 refinements took more than 7 iterations"
        );
    }

    /// A refinement stopped after one iteration returns its state with a summary that says
    /// so, and that summary is the one [`optimize::converged`] puts in
    /// [`MvgError::NotConverged`].
    #[test]
    fn profile_refinement_stopped_early_is_not_converged() {
        let (data, plane) = weak_case(9);
        let profile = Profile::new(&plane.h, &data.ui, &data.uj, data.var_i, data.var_j);
        let e = best_grid_direction(&profile);
        let (_, _, full) = profile.refine(&e, &refine_options()).unwrap();
        let one = SolverOptions {
            max_iterations: 1,
            ..refine_options()
        };
        let (p, f, summary) = profile.refine(&e, &one).unwrap();
        assert_stopped_after_one(&summary, &full);
        assert!(p <= summary.final_cost * (1.0 + 1e-9), "{p}");
        let err = optimize::converged((f, summary.clone()), "an epipole").unwrap_err();
        assert_eq!(not_converged_parts(err).0, summary);
    }

    /// With equal variances the homography χ² is the pixel Sampson error over σ², and it is
    /// invariant to the standardization.
    #[test]
    fn homography_cost_matches_the_pixel_sampson_error() {
        let t = trial(2, Geometry::Weak, Motion::Lateral, 40, 1.0, 2).unwrap();
        let sigma = 0.7;
        let data = StandardizedPairs::new(&t.noisy[0], &t.noisy[1], sigma, 8).unwrap();
        let plane = dominant_plane(&data.ui, &data.uj, data.var_i, data.var_j).unwrap();
        let h_px = data.tj.t_inv * plane.h * data.ti.t;
        let pixel: f64 = t.noisy[0]
            .iter()
            .zip(&t.noisy[1])
            .map(|(a, b)| sampson_homography_sq(&h_px, a, b))
            .sum::<f64>()
            / (sigma * sigma);
        assert!(
            (plane.cost - pixel).abs() < 1e-9 * pixel,
            "{} vs {pixel}",
            plane.cost
        );
        // On the plane's own noise-free image pairs the cost vanishes.
        let pj: Vec<Vec3> = data
            .ui
            .iter()
            .map(|u| plane.h * u)
            .map(|v| v / v.z)
            .collect();
        let exact = dominant_plane(&data.ui, &pj, data.var_i, data.var_j).unwrap();
        assert!(exact.cost < 1e-20, "{}", exact.cost);
    }

    /// Exactly planar noise-free pairs leave the epipole free: refused as degenerate.
    #[test]
    fn exactly_planar_noise_free_data_are_degenerate() {
        let t = trial(2, Geometry::Planar, Motion::Forward, 40, 0.0, 6).unwrap();
        let err = fundamental_plane_parallax(&t.clean[0], &t.clean[1]).unwrap_err();
        assert!(err.is_degenerate(), "{err:?}");
        let q = vec![Vec2::new(1.0, 2.0); 7];
        assert!(!fundamental_plane_parallax(&q, &q)
            .unwrap_err()
            .is_degenerate());
    }
}
