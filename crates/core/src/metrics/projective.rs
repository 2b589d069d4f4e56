//! Least-squares projective alignment of a reconstruction to Euclidean ground truth.
//!
//! Find the 4×4 homography `H` minimizing the Euclidean 3D error
//! `Σ_k ‖dehom(H X_k) − Y_k‖²` between homogeneous points `X_k` (a projective reconstruction)
//! and Euclidean points `Y_k` (the truth): a linear DLT on standardized points, then
//! Levenberg–Marquardt on the true 3D error ([`crate::optimize`]).

use crate::error::{MvgError, Result};
use crate::geom::{dehom3, Mat4, Vec4};
use crate::optimize::{self, Problem, SolverOptions, Summary};
use nalgebra::{DMatrix, SVector, Vector3};

type Vec16 = SVector<f64, 16>;

/// `dehom(H X)`, `None` when `H X` is at infinity.
pub fn transform_point(h: &Mat4, x: &Vec4) -> Option<Vector3<f64>> {
    dehom3(&(h * x))
}

/// `Σ_k ‖dehom(H X_k) − Y_k‖²`; infinite when some `H X_k` is at infinity.
pub fn projective_alignment_cost(h: &Mat4, src: &[Vec4], dst: &[Vector3<f64>]) -> f64 {
    src.iter()
        .zip(dst)
        .map(|(x, y)| transform_point(h, x).map_or(f64::INFINITY, |p| (p - y).norm_squared()))
        .sum()
}

/// The least-squares projective alignment `H` (unit Frobenius norm) with `dehom(H X_k) ≈ Y_k`.
///
/// Method: both sets are standardized (translated to centroid 0 and scaled isotropically to a
/// mean distance of √3 from it; source points at infinity are transformed but do not enter the
/// centroid, and each standardized source vector is scaled to unit norm); the linear DLT
/// `(H X)_i − Y_i (H X)_4 = 0` (`i = 1, 2, 3`) gives the initial `H`; Levenberg–Marquardt
/// ([`crate::optimize`], scale of `H` as the gauge) then minimizes `Σ ‖dehom(H X_k) − Y_k‖²`
/// over the 15 degrees of freedom of `H` (renormalized to unit Frobenius norm after each step)
/// until the relative cost change or the step falls below `1e-14` (at most 200 iterations).
/// The standardization of `Y` is a similarity, so this is the true Euclidean 3D error.
///
/// Errors with [`MvgError::InvalidInput`] when the lengths differ, a coordinate is not finite or
/// a source vector is zero; with [`MvgError::Degenerate`] for fewer than 5 points or points not
/// in general position (the DLT null space is not one-dimensional, e.g. 4 of 5 coplanar); with
/// [`MvgError::NotConverged`] (carrying the search's summary) when the refinement does not
/// converge.
pub fn align_projective(src: &[Vec4], dst: &[Vector3<f64>]) -> Result<Mat4> {
    let std = Standardized::new(src, dst)?;
    let h0 = dlt(&std.xs, &std.ys)?;
    let (h, _) = refine(h0, &std.xs, &std.ys, &refine_options())?;
    Ok(std.unstandardize(&h))
}

/// The linear (DLT) estimate of [`align_projective`] alone, without the nonlinear refinement.
pub fn align_projective_linear(src: &[Vec4], dst: &[Vector3<f64>]) -> Result<Mat4> {
    let std = Standardized::new(src, dst)?;
    let h0 = dlt(&std.xs, &std.ys)?;
    Ok(std.unstandardize(&h0))
}

/// Standardized copies of the two point sets and the transforms that made them.
struct Standardized {
    xs: Vec<Vec4>,
    ys: Vec<Vector3<f64>>,
    ts: Mat4,
    td: Mat4,
}

/// The Hartley 3D standardization `[[s I, −s c], [0, 1]]` (centroid 0, mean distance √3) of
/// `points` ([`crate::standardize::hartley_3d`]); the identity for no points.
fn standardizing(points: &[Vector3<f64>]) -> Option<Mat4> {
    if points.is_empty() {
        return Some(Mat4::identity());
    }
    crate::standardize::hartley_3d(points.iter().copied())
        .ok()
        .map(|w| w.h)
}

impl Standardized {
    fn new(src: &[Vec4], dst: &[Vector3<f64>]) -> Result<Self> {
        super::check_matched(src, dst)?;
        if src.iter().any(|x| x.norm() == 0.0) {
            return Err(MvgError::argument("points", "a homogeneous point is zero"));
        }
        let degenerate = || {
            MvgError::degenerate(
                "projective alignment needs at least 5 points in general position",
                "use more points, no 4 of them coplanar",
            )
        };
        if src.len() < 5 {
            return Err(degenerate());
        }
        let finite: Vec<Vector3<f64>> = src
            .iter()
            .filter(|x| x.w.abs() > 1e-12 * x.norm())
            .filter_map(dehom3)
            .collect();
        let ts = standardizing(&finite).ok_or_else(degenerate)?;
        let td = standardizing(dst).ok_or_else(degenerate)?;
        let xs = src.iter().map(|x| (ts * x).normalize()).collect();
        let ys = dst
            .iter()
            .map(|y| (td * Vec4::new(y.x, y.y, y.z, 1.0)).xyz())
            .collect();
        Ok(Self { xs, ys, ts, td })
    }

    /// `H = T_d⁻¹ H_std T_s`, scaled to unit Frobenius norm.
    fn unstandardize(&self, h: &Mat4) -> Mat4 {
        let td_inv = self
            .td
            .try_inverse()
            .expect("a standardizing similarity is invertible");
        let full = td_inv * h * self.ts;
        full / full.norm()
    }
}

fn to_vec(h: &Mat4) -> Vec16 {
    Vec16::from_fn(|k, _| h[(k / 4, k % 4)])
}

fn to_mat(v: &Vec16) -> Mat4 {
    Mat4::from_fn(|r, c| v[4 * r + c])
}

/// The DLT: `h` = the right singular vector of the smallest singular value of the stacked
/// equations `(H X)_i − Y_i (H X)_4 = 0`.
fn dlt(xs: &[Vec4], ys: &[Vector3<f64>]) -> Result<Mat4> {
    let rows = (3 * xs.len()).max(16);
    let mut a = DMatrix::<f64>::zeros(rows, 16);
    for (k, (x, y)) in xs.iter().zip(ys).enumerate() {
        for i in 0..3 {
            let row = 3 * k + i;
            for l in 0..4 {
                a[(row, 4 * i + l)] = x[l];
                a[(row, 12 + l)] = -y[i] * x[l];
            }
        }
    }
    let svd = a.svd(false, true);
    let vt = svd.v_t.as_ref().expect("V was requested");
    let sv = &svd.singular_values; // sorted in descending order
    if sv[14].is_nan() || sv[14] <= 1e-9 * sv[0] {
        return Err(MvgError::degenerate(
            "the points are not in general position for projective alignment (the homography is not unique)",
            "use at least 5 points with no 4 coplanar",
        ));
    }
    let h = Vec16::from_fn(|k, _| vt[(15, k)]);
    Ok(to_mat(&h))
}

/// The alignment as a least-squares [`Problem`]: the state is `H` with `‖H‖_F = 1`, the step
/// `δ ∈ ℝ¹⁶` its row-major entries, and each point a group with the residual
/// `dehom(H X_k) − Y_k` (3 rows). `dehom(H X)` does not change with the scale of `H`, which
/// is the gauge; the retraction is `(H + δ)/‖H + δ‖_F`.
struct Alignment<'a> {
    xs: &'a [Vec4],
    ys: &'a [Vector3<f64>],
}

impl Alignment<'_> {
    /// `H X_k`, or `None` when it is at infinity (`|w| ≤ 10⁻¹² ‖H‖_F`).
    fn image(&self, h: &Mat4, k: usize) -> Option<Vec4> {
        let u = h * self.xs[k];
        (u.w.abs() > 1e-12 * h.norm()).then_some(u)
    }
}

impl Problem for Alignment<'_> {
    type State = Mat4;
    fn dim(&self) -> usize {
        16
    }
    fn groups(&self) -> usize {
        self.xs.len()
    }
    fn group_dim(&self) -> usize {
        3
    }
    /// With `u = H X`, `p = u₁₂₃ / w`: `∂p_i/∂H_il = X_l / w`, `∂p_i/∂H_4l = −p_i X_l / w`.
    fn linearize_group(&self, h: &Mat4, k: usize, e: &mut [f64], jac: &mut [f64]) {
        jac.fill(0.0);
        let Some(u) = self.image(h, k) else {
            e.fill(0.0);
            return;
        };
        let (x, w) = (&self.xs[k], u.w);
        let p = u.xyz() / w;
        for i in 0..3 {
            e[i] = p[i] - self.ys[k][i];
            for l in 0..4 {
                jac[16 * i + 4 * i + l] = x[l] / w;
                jac[16 * i + 12 + l] = -p[i] * x[l] / w;
            }
        }
    }
    fn group_cost(&self, h: &Mat4, k: usize) -> f64 {
        self.image(h, k).map_or(f64::INFINITY, |u| {
            (u.xyz() / u.w - self.ys[k]).norm_squared()
        })
    }
    fn gauge(&self, h: &Mat4) -> DMatrix<f64> {
        DMatrix::from_iterator(16, 1, to_vec(h).iter().copied())
    }
    fn retract(&self, h: &Mat4, delta: &[f64]) -> Mat4 {
        let v = to_vec(h) + Vec16::from_column_slice(delta);
        to_mat(&v) / v.norm()
    }
}

/// The search options of [`align_projective`]: at most 200 iterations, until the relative
/// decrease or the step is at rounding level (`1e-14`).
fn refine_options() -> SolverOptions {
    SolverOptions {
        max_iterations: 200,
        cost_tolerance: 1e-14,
        step_tolerance: 1e-14,
        ..SolverOptions::default()
    }
}

/// Levenberg–Marquardt on `Σ ‖dehom(H X) − Y‖²` from `h0`, `‖H‖_F = 1` after every step;
/// [`MvgError::NotConverged`] when the search stops unconverged.
fn refine(
    h0: Mat4,
    xs: &[Vec4],
    ys: &[Vector3<f64>],
    opts: &SolverOptions,
) -> Result<(Mat4, Summary)> {
    optimize::converged(
        optimize::solve(&Alignment { xs, ys }, h0 / h0.norm(), opts),
        "the projective alignment did not converge; check that the points correspond",
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optimize::summary_checks::{
        assert_converged_run, assert_stopped_after_one, not_converged_parts,
    };
    use approx::assert_relative_eq;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_h(rng: &mut ChaCha8Rng) -> Mat4 {
        // Identity plus a moderate perturbation: well conditioned, points stay finite.
        let mut h = Mat4::identity();
        for r in 0..4 {
            for c in 0..4 {
                h[(r, c)] += rng.random_range(-0.3..0.3);
            }
        }
        h
    }

    fn cloud(rng: &mut ChaCha8Rng, n: usize) -> Vec<Vec4> {
        (0..n)
            .map(|_| {
                Vec4::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    1.0,
                )
            })
            .collect()
    }

    fn same_up_to_scale(a: &Mat4, b: &Mat4) -> f64 {
        let (a, b) = (a / a.norm(), b / b.norm());
        (a - b).norm().min((a + b).norm())
    }

    #[test]
    fn recovers_an_exact_homography() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for n in [5, 6, 50] {
            for _ in 0..20 {
                let g = random_h(&mut rng);
                let src: Vec<Vec4> = cloud(&mut rng, n)
                    .into_iter()
                    .map(|x| x * rng.random_range(0.5..2.0))
                    .collect();
                let Some(dst) = src
                    .iter()
                    .map(|x| transform_point(&g, x))
                    .collect::<Option<Vec<_>>>()
                else {
                    continue;
                };
                if dst.iter().any(|y| y.norm() > 100.0) {
                    continue; // a point sent near infinity: badly conditioned draw
                }
                let h = align_projective(&src, &dst).unwrap();
                assert!(
                    same_up_to_scale(&h, &g) < 1e-9,
                    "n = {n}: {}",
                    same_up_to_scale(&h, &g)
                );
                assert!((h.norm() - 1.0).abs() < 1e-12);
                assert!(projective_alignment_cost(&h, &src, &dst) < 1e-18);
            }
        }
    }

    #[test]
    fn refinement_beats_the_linear_estimate() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut wins = 0;
        for _ in 0..20 {
            let g = random_h(&mut rng);
            let src = cloud(&mut rng, 30);
            let truth: Vec<Vector3<f64>> = src
                .iter()
                .map(|x| transform_point(&g, x).unwrap())
                .collect();
            let scale = crate::metrics::scene_size(&truth);
            let dst: Vec<Vector3<f64>> = truth
                .iter()
                .map(|y| {
                    y + Vector3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    ) * 0.02
                        * scale
                })
                .collect();
            let lin = align_projective_linear(&src, &dst).unwrap();
            let full = align_projective(&src, &dst).unwrap();
            let (cl, cf) = (
                projective_alignment_cost(&lin, &src, &dst),
                projective_alignment_cost(&full, &src, &dst),
            );
            assert!(cf <= cl * (1.0 + 1e-12), "refined {cf} > linear {cl}");
            if cf < cl * 0.999 {
                wins += 1;
            }
            // Stationary: small perturbations of H do not lower the cost.
            for k in 0..16 {
                for s in [-1.0, 1.0] {
                    let mut p = full;
                    p[(k / 4, k % 4)] += s * 1e-6;
                    assert!(projective_alignment_cost(&p, &src, &dst) >= cf * (1.0 - 1e-9));
                }
            }
        }
        assert!(
            wins >= 15,
            "the refinement improved only {wins}/20 alignments"
        );
    }

    /// 25 points through a random homography with 3D noise of 0.02, standardized, and the
    /// linear start of the refinement.
    fn noisy_case(seed: u64) -> (Standardized, Mat4) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let g = random_h(&mut rng);
        let src = cloud(&mut rng, 25);
        let dst: Vec<Vector3<f64>> = src
            .iter()
            .map(|x| {
                let noise = Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                transform_point(&g, x).unwrap() + noise * 0.02
            })
            .collect();
        let std = Standardized::new(&src, &dst).unwrap();
        let h0 = dlt(&std.xs, &std.ys).unwrap();
        (std, h0)
    }

    /// The alignment problem's Jacobian, gradient, cost and scale gauge against central
    /// differences, at the linear start on noisy points.
    #[test]
    fn alignment_derivatives_match_central_differences() {
        use crate::optimize::{check_derivatives, DerivativeTolerances, Tolerance};
        let (std, h0) = noisy_case(5);
        let problem = Alignment {
            xs: &std.xs,
            ys: &std.ys,
        };
        let report = check_derivatives(&problem, &(h0 / h0.norm()), 1e-6);
        assert_eq!(report.directions, 16);
        let tol = DerivativeTolerances::all(Tolerance::new(1e-9, 1e-6));
        report.verify(&tol).unwrap();
    }

    /// From the linear start, the refinement converges within 6 iterations on every one of 50
    /// seeded noisy cases; its summary's costs are the alignment costs of the start and of
    /// the result, with one record per iteration and the 15 degrees of freedom of `H`.
    #[test]
    fn alignment_summary_reports_convergence() {
        for seed in 0..50 {
            let (std, h0) = noisy_case(100 + seed);
            let (h, summary) = refine(h0, &std.xs, &std.ys, &refine_options()).unwrap();
            assert_converged_run(&summary);
            assert!(summary.iterations <= 6, "{seed}: {summary:?}");
            let start = h0 / h0.norm();
            let initial = projective_alignment_cost(&start, &std.xs, &std.ys);
            assert_relative_eq!(summary.initial_cost, initial, max_relative = 1e-12);
            let last = projective_alignment_cost(&h, &std.xs, &std.ys);
            assert_relative_eq!(summary.final_cost, last, max_relative = 1e-12);
            assert_eq!((summary.groups, summary.model_dof), (25, 15));
        }
    }

    /// A search stopped after one iteration is an error (exit status of a degenerate result)
    /// carrying the summary of that one iteration.
    #[test]
    fn alignment_stopped_early_is_not_converged() {
        let (std, h0) = noisy_case(5);
        let (_, full) = refine(h0, &std.xs, &std.ys, &refine_options()).unwrap();
        let one = SolverOptions {
            max_iterations: 1,
            ..refine_options()
        };
        let err = refine(h0, &std.xs, &std.ys, &one).unwrap_err();
        assert!(err.is_degenerate());
        let (summary, reason) = not_converged_parts(err);
        assert!(reason.contains("projective alignment"), "{reason}");
        assert_stopped_after_one(&summary, &full);
    }

    #[test]
    fn degenerate_inputs() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let src = cloud(&mut rng, 4);
        let dst: Vec<Vector3<f64>> = src.iter().map(|x| x.xyz()).collect();
        assert!(align_projective(&src, &dst).unwrap_err().is_degenerate());
        // Five points, four of them coplanar.
        let mut src = cloud(&mut rng, 5);
        for x in src.iter_mut().take(4) {
            x.z = 0.0;
        }
        let dst: Vec<Vector3<f64>> = src.iter().map(|x| x.xyz()).collect();
        assert!(align_projective(&src, &dst).unwrap_err().is_degenerate());
        assert!(!align_projective(&src, &dst[..4])
            .unwrap_err()
            .is_degenerate());
    }

    #[test]
    fn points_at_infinity_are_usable() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let g = random_h(&mut rng);
        let gi = g.try_inverse().unwrap();
        // Truth points, and source points X = G⁻¹ Y: some land at or near infinity.
        let mut dst: Vec<Vector3<f64>> = cloud(&mut rng, 12).iter().map(|x| x.xyz()).collect();
        // A truth point whose preimage is exactly at infinity.
        let row = gi.row(3);
        let mut y = Vector3::new(0.3, -0.2, 0.0);
        y.z = -(row[0] * y.x + row[1] * y.y + row[3]) / row[2];
        dst.push(y);
        let src: Vec<Vec4> = dst
            .iter()
            .map(|y| gi * Vec4::new(y.x, y.y, y.z, 1.0))
            .collect();
        assert!(src.last().unwrap().w.abs() < 1e-12 * src.last().unwrap().norm());
        let h = align_projective(&src, &dst).unwrap();
        assert!(same_up_to_scale(&h, &g) < 1e-9);
    }
}
