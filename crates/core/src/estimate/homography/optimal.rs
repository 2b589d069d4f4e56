//! Statistically optimal plane homographies `x_j ≃ H x_i`: the reduced (Sampson) estimator and
//! the direct (gold-standard) one over corrected point pairs, both through the implicit-feature
//! framework with the two constraints `c_r = (H x̃_i)_r − x_j^r (H x̃_i)_2`, `r = 0, 1`.
//!
//! The model is the 9 entries (row-major) of unit Frobenius norm; a step `δ ∈ ℝ⁸` moves in the
//! tangent space of that sphere, spanned by the Householder basis of `H`, and the retraction
//! renormalizes. With no gauge left, the damped normal equations of the 8 tangent parameters
//! ([`NormalCholesky`]) solve each step. Residuals are σ-normalized in Hartley-standardized
//! coordinates, so the cost is a χ² value with `2n − 8` degrees of freedom at the optimum.

use super::dlt::{homography_dlt_raw, normalize_homography};
use crate::error::{MvgError, Result};
use crate::estimate::fundamental::manifold::{scale_gauge, vec9};
use crate::estimate::fundamental::OptimalOptions;
use crate::estimate::pairs::StandardizedPairs;
use crate::geom::{Mat3, Vec2, Vec3};
use crate::optimize::{
    minimize, ImplicitModel, ImplicitProblem, ImplicitState, LocalModel, NormalCholesky,
    NumericalMethod, OptimalMethod, Problem, Summary,
};
use nalgebra::{DMatrix, Matrix2x4, SMatrix, Vector2, Vector4};

/// The result of [`homography_optimal`].
#[derive(Debug, Clone)]
pub struct OptimalHomography {
    /// H in pixels, unit Frobenius norm, `H[2][2] ≥ 0`.
    pub h: Mat3,
    /// First-order covariance of H as a row-major 9-vector in that gauge (rank 8), for σ.
    pub covariance: SMatrix<f64, 9, 9>,
    /// Squared normalized error of each pair at the solution (χ² units).
    pub residuals_sq: Vec<f64>,
    /// Corrected pairs `(x̂_i, x̂_j)` with `x̂_j ≃ H x̂_i` exactly (direct method only).
    pub corrected: Option<(Vec<Vec2>, Vec<Vec2>)>,
    /// The search report.
    pub summary: Summary,
}

/// The tangent space of the unit sphere at `h` (row-major 9-vector, `‖h‖ = 1`): with `k` the
/// entry of largest magnitude and `v = h + sign(h_k) e_k`, the reflection `Q = I − 2vvᵀ/vᵀv`
/// maps `h` to `∓e_k`, so its columns other than `k` are an orthonormal basis `T` of `h⊥`.
#[derive(Clone)]
struct Tangent {
    v: [f64; 9],
    /// `2 / vᵀv`.
    beta: f64,
    k: usize,
}

impl Tangent {
    fn at(h: &Mat3) -> Self {
        let mut v = vec9(h);
        let k = (0..9).fold(0, |b, i| if v[i].abs() > v[b].abs() { i } else { b });
        let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        v[k] += n.copysign(v[k]);
        let beta = 2.0 / v.iter().map(|x| x * x).sum::<f64>();
        Self { v, beta, k }
    }

    /// `T δ` as a row-major 9-vector: `Q` applied to `δ` placed in the slots other than `k`.
    fn lift(&self, delta: &[f64]) -> [f64; 9] {
        let mut d = [0.0; 9];
        for (j, slot) in (0..9).filter(|&j| j != self.k).enumerate() {
            d[slot] = delta[j];
        }
        let f = self.beta * self.v.iter().zip(&d).map(|(a, b)| a * b).sum::<f64>();
        std::array::from_fn(|i| d[i] - f * self.v[i])
    }

    /// `b T` for a row `b` over the 9 entries.
    fn restrict(&self, b: &[f64; 9]) -> [f64; 8] {
        let f = self.beta * self.v.iter().zip(b).map(|(a, b)| a * b).sum::<f64>();
        let mut out = [0.0; 8];
        for (j, slot) in (0..9).filter(|&j| j != self.k).enumerate() {
            out[j] = b[slot] - f * self.v[slot];
        }
        out
    }

    /// The basis `T` (9 × 8).
    fn basis(&self) -> SMatrix<f64, 9, 8> {
        let mut t = SMatrix::<f64, 9, 8>::zeros();
        for j in 0..8 {
            let mut e = [0.0; 8];
            e[j] = 1.0;
            t.set_column(j, &nalgebra::SVector::<f64, 9>::from(self.lift(&e)));
        }
        t
    }
}

/// The homography constraint as an implicit model over standardized `(x_i, y_i, x_j, y_j)`.
pub(crate) struct HomographyModel;

impl ImplicitModel<4, 2, 9> for HomographyModel {
    type Model = Mat3;

    #[inline]
    fn constraint(
        &self,
        h: &Mat3,
        x: &Vector4<f64>,
    ) -> (Vector2<f64>, Matrix2x4<f64>, SMatrix<f64, 2, 9>) {
        let pi = Vec3::new(x[0], x[1], 1.0);
        let hx = h * pi;
        let xj = [x[2], x[3]];
        let c = Vector2::new(hx.x - xj[0] * hx.z, hx.y - xj[1] * hx.z);
        let mut a = Matrix2x4::zeros();
        let mut b = SMatrix::<f64, 2, 9>::zeros();
        for r in 0..2 {
            for k in 0..2 {
                a[(r, k)] = h[(r, k)] - xj[r] * h[(2, k)];
            }
            a[(r, 2 + r)] = -hx.z;
            for q in 0..3 {
                b[(r, 3 * r + q)] = pi[q];
                b[(r, 6 + q)] = -xj[r] * pi[q];
            }
        }
        (c, a, b)
    }

    fn gauge(&self, h: &Mat3) -> DMatrix<f64> {
        scale_gauge(h)
    }

    fn retract(&self, h: &Mat3, delta: &[f64]) -> Mat3 {
        let mut g = *h;
        for (k, d) in delta.iter().enumerate() {
            g[(k / 3, k % 3)] += d;
        }
        g / g.norm()
    }
}

/// The direct or reduced problem of [`HomographyModel`] with steps in the tangent space of the
/// unit sphere at `H` ([`Tangent`]) instead of the 9 entries with their scale gauge.
struct TangentProblem<'a> {
    inner: ImplicitProblem<'a, HomographyModel, 4, 2, 9>,
}

/// A state of [`TangentProblem`]: the implicit problem's, with the tangent basis at its `H`.
#[derive(Clone)]
struct TangentState {
    inner: ImplicitState<Mat3, 4>,
    tangent: Tangent,
}

impl TangentState {
    fn new(inner: ImplicitState<Mat3, 4>) -> Self {
        let tangent = Tangent::at(&inner.model);
        Self { inner, tangent }
    }
}

impl Problem for TangentProblem<'_> {
    type State = TangentState;

    fn dim(&self) -> usize {
        8
    }

    fn groups(&self) -> usize {
        self.inner.groups()
    }

    fn group_dim(&self) -> usize {
        2
    }

    /// The direct method's reduced feature system in closed form (the generic one of
    /// [`ImplicitProblem`] with the 2 × 2 factor written out): around the corrected pair `x̂`,
    /// `e = L⁻¹(Â r − c)` and `J = −L⁻¹ B T` with `L Lᵀ = Â Âᵀ`, zero where `Â Âᵀ` is singular.
    fn linearize_group(&self, s: &TangentState, i: usize, e: &mut [f64], jac: &mut [f64]) {
        if self.inner.method == OptimalMethod::Direct {
            let Some(Whitened { z, l, b, .. }) =
                self.whitened(&s.inner.model, i, &s.inner.corrected[i])
            else {
                e.fill(0.0);
                jac.fill(0.0);
                return;
            };
            let (l00, l10, l11) = l;
            e[0] = z[0] / l00;
            e[1] = (z[1] - l10 * e[0]) / l11;
            let row = |k: usize| s.tangent.restrict(&std::array::from_fn(|j| b[(k, j)]));
            let (b0, b1) = (row(0), row(1));
            for j in 0..8 {
                let j0 = -b0[j] / l00;
                jac[j] = j0;
                jac[8 + j] = -(b1[j] + l10 * j0) / l11;
            }
            return;
        }
        let mut full = [0.0; 18];
        self.inner.linearize_group(&s.inner, i, e, &mut full);
        for (row, out) in full.chunks_exact(9).zip(jac.chunks_exact_mut(8)) {
            out.copy_from_slice(&s.tangent.restrict(row.try_into().expect("9 entries")));
        }
    }

    fn group_cost(&self, s: &TangentState, i: usize) -> f64 {
        self.inner.group_cost(&s.inner, i)
    }

    /// The renormalized `H + T δ`, with (direct method) each corrected pair projected onto it
    /// from where it was ([`TangentProblem::project`]).
    fn retract(&self, s: &TangentState, delta: &[f64]) -> TangentState {
        let model = HomographyModel.retract(&s.inner.model, &s.tangent.lift(delta));
        let corrected = s
            .inner
            .corrected
            .iter()
            .enumerate()
            .map(|(i, x)| self.project(&model, i, x))
            .collect();
        TangentState::new(ImplicitState { model, corrected })
    }
}

/// The whitened constraint of one observation at a pair `x̂` on `H`: `Â = A diag(σ)`,
/// `z = Â r − c` with `r = (x̂ − x) / σ` the whitened offset from the observation `x`, the
/// Cholesky factor `L = [[l00, 0], [l10, l11]]` of `Â Âᵀ` as `(l00, l10, l11)`, and the
/// constraint's Jacobian `B` in the entries of `H`.
struct Whitened {
    a: Matrix2x4<f64>,
    z: Vector2<f64>,
    l: (f64, f64, f64),
    b: SMatrix<f64, 2, 9>,
}

impl TangentProblem<'_> {
    /// [`Whitened`] of observation `i` at the pair `x` on `h`; `None` where `Â Âᵀ` is singular.
    fn whitened(&self, h: &Mat3, i: usize, x: &Vector4<f64>) -> Option<Whitened> {
        let obs = self.inner.obs;
        let (c, a, b) = HomographyModel.constraint(h, x);
        let r = (x - obs.observed[i]).component_div(&obs.sigma);
        let a = Matrix2x4::from_fn(|row, col| a[(row, col)] * obs.sigma[col]);
        let z = a * r - c;
        let g = a * a.transpose();
        let l00 = g[(0, 0)].sqrt();
        let l10 = g[(1, 0)] / l00;
        let l11 = (g[(1, 1)] - l10 * l10).sqrt();
        (l00 > 0.0 && l11 > 0.0).then_some(Whitened {
            a,
            z,
            l: (l00, l10, l11),
            b,
        })
    }

    /// The starting state at `h`: (direct method) every observation projected onto it.
    fn start(&self, h: Mat3) -> TangentState {
        let corrected = match self.inner.method {
            OptimalMethod::Reduced => Vec::new(),
            OptimalMethod::Direct => (self.inner.obs.observed.iter().enumerate())
                .map(|(i, x)| self.project(&h, i, x))
                .collect(),
        };
        TangentState::new(ImplicitState {
            model: h,
            corrected,
        })
    }

    /// [`ImplicitProblem::project`] with the 2 × 2 solve written out: the Mahalanobis-closest
    /// pair to observation `i` with `x_j ≃ H x_i`, by iterated first-order projection from
    /// `start` (at most 8 steps, until a step moves less than `10⁻¹²` σ).
    fn project(&self, h: &Mat3, i: usize, start: &Vector4<f64>) -> Vector4<f64> {
        let obs = self.inner.obs;
        let (observed, sigma) = (&obs.observed[i], &obs.sigma);
        let mut x = *start;
        for _ in 0..8 {
            let Some(Whitened { a, z, l, .. }) = self.whitened(h, i, &x) else {
                break;
            };
            let (l00, l10, l11) = l;
            // y = Âᵀ (ÂÂᵀ)⁻¹ (Â r − c): the whitened correction from the observation.
            let w0 = z[0] / l00;
            let w1 = (z[1] - l10 * w0) / l11 / l11;
            let w = Vector2::new((w0 - l10 * w1) / l00, w1);
            let next = observed + (a.transpose() * w).component_mul(sigma);
            let moved = (next - x).component_div(sigma).amax();
            x = next;
            if moved < 1e-12 {
                break;
            }
        }
        x
    }
}

/// Statistically optimal homography from `n ≥ 4` pairs `x_j ≃ H x_i` (pixels) with image
/// noise `sigma_px` (px per coordinate).
///
/// Minimizes `Σ ρ(d_i²/σ²)` with `d_i` the Sampson distance (reduced) or the exact distance of
/// the observed pair from the nearest pair related by H (direct, gold standard), by
/// Levenberg–Marquardt from the normalized DLT (or `options.initial`). Under Gaussian noise its
/// ground-truth feature residual follows `χ²_8` whatever `n`.
///
/// Errors: bad shapes, non-finite input, a bad σ or invalid options
/// ([`OptimalOptions::validate`]) → invalid input; collinear points → degenerate.
pub fn homography_optimal(
    xi: &[Vec2],
    xj: &[Vec2],
    sigma_px: f64,
    options: &OptimalOptions,
) -> Result<OptimalHomography> {
    options.validate()?;
    let data = StandardizedPairs::new(xi, xj, sigma_px, 4)?;
    let start = match &options.initial {
        Some(h) => {
            let g = data.tj.t * h * data.ti.t_inv;
            g / g.norm()
        }
        None => {
            let ui: Vec<Vec2> = data.ui.iter().map(|u| u.xy()).collect();
            let uj: Vec<Vec2> = data.uj.iter().map(|u| u.xy()).collect();
            homography_dlt_raw(&ui, &uj, None).ok_or_else(|| {
                MvgError::degenerate(
                    "the correspondences do not determine a homography (three or more of any four are collinear)",
                    "add correspondences spread over the plane",
                )
            })?
        }
    };
    let observations = data.observations();
    let problem = TangentProblem {
        inner: ImplicitProblem {
            model: &HomographyModel,
            obs: &observations,
            method: options.method,
        },
    };
    let normal = NormalCholesky::<_, 8>::new(&problem, &options.solver);
    let start = problem.start(start);
    let (state, summary, last) = minimize(&normal, start, &options.solver);
    let local = match last {
        Some(local) if summary.termination.converged() => local,
        _ => normal.linearize(&state),
    };
    let residuals_sq = (0..problem.groups())
        .map(|i| problem.group_cost(&state, i))
        .collect();
    let corrected = (options.method == OptimalMethod::Direct)
        .then(|| data.corrected_to_pixels(&state.inner.corrected));
    let h_std = state.inner.model;
    // The tangent covariance in the 9 entries: T C₈ Tᵀ.
    let t = state.tangent.basis();
    let cov = t * local.covariance() * t.transpose();
    // H = T_j⁻¹ H' T_i, normalized; the covariance follows by the chain rule.
    let raw = data.tj.t_inv * h_std * data.ti.t;
    let h = normalize_homography(&raw);
    let (a, b) = (&data.tj.t_inv, &data.ti.t);
    let m = SMatrix::<f64, 9, 9>::from_fn(|r, s| a[(r / 3, s / 3)] * b[(s % 3, r % 3)]);
    let norm = raw.norm();
    let hhat = SMatrix::<f64, 9, 1>::from_column_slice(&vec9(&(raw / norm)));
    let j = (SMatrix::<f64, 9, 9>::identity() - hhat * hhat.transpose()) / norm * m;
    let covariance = j * cov * j.transpose();
    Ok(OptimalHomography {
        h,
        covariance: (covariance + covariance.transpose()) * 0.5,
        residuals_sq,
        corrected,
        summary,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::robust::chi2_quantile;
    use crate::geom::projective_distance;
    use crate::metrics::gfr_homography;
    use crate::optimize::OptimalMethod;
    use crate::synth::protocol_j::{trial, Geometry, Motion};
    use crate::testing::{assert_median_in, assert_per_trial};

    fn true_h(t: &crate::synth::protocol_j::Trial) -> Mat3 {
        // Fit exactly to the noise-free planar pairs.
        homography_optimal(&t.clean[0], &t.clean[1], 1.0, &OptimalOptions::default())
            .unwrap()
            .h
    }

    #[test]
    fn noise_free_planar_pairs_are_fitted_exactly() {
        let t = trial(2, Geometry::Planar, Motion::Forward, 20, 0.0, 2).unwrap();
        let h = true_h(&t);
        for (a, b) in t.clean[0].iter().zip(&t.clean[1]) {
            let p = h * Vec3::new(a.x, a.y, 1.0);
            assert!((Vec2::new(p.x / p.z, p.y / p.z) - b).norm() < 1e-8);
        }
        let red = homography_optimal(
            &t.clean[0],
            &t.clean[1],
            1.0,
            &OptimalOptions {
                method: OptimalMethod::Reduced,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(projective_distance(red.h.as_slice(), h.as_slice()) < 1e-9);
    }

    /// Protocol J on a plane: an ML estimate's GFR is χ²₈, so each trial of both estimators
    /// stays below its 0.999 quantile (one of 60 may exceed it) and the median of GFR/8 is near
    /// χ²₈'s 0.92. The direct method's corrected points are mapped onto each other by `H`.
    #[test]
    fn optimal_homography_reaches_the_chi2_floor() {
        let trials = 60;
        let mut gfr = [vec![], vec![]];
        for seed in 0..trials {
            let t = trial(2, Geometry::Planar, Motion::Lateral, 100, 1.0, 500 + seed).unwrap();
            let [reduced, direct] = [OptimalMethod::Reduced, OptimalMethod::Direct].map(|m| {
                let opts = OptimalOptions {
                    method: m,
                    ..Default::default()
                };
                homography_optimal(&t.noisy[0], &t.noisy[1], 1.0, &opts).unwrap()
            });
            for (k, est) in [&reduced, &direct].iter().enumerate() {
                gfr[k].push(gfr_homography(&est.h, &t.clean[0], &t.clean[1], 1.0));
            }
            let (ci, cj) = direct.corrected.as_ref().unwrap();
            let p = direct.h * Vec3::new(ci[0].x, ci[0].y, 1.0);
            assert!((Vec2::new(p.x / p.z, p.y / p.z) - cj[0]).norm() < 1e-7);
        }
        for (g, name) in gfr.iter().zip(["reduced", "direct"]) {
            assert_per_trial(g, chi2_quantile(8, 0.999), 1, &format!("{name}: GFR"));
            let per_dof: Vec<f64> = g.iter().map(|v| v / 8.0).collect();
            assert_median_in(&per_dof, 0.6, 1.2, &format!("{name}: GFR/8"));
        }
    }

    #[test]
    fn collinear_points_are_degenerate() {
        let xi: Vec<Vec2> = (0..6)
            .map(|k| Vec2::new(k as f64, 2.0 * k as f64))
            .collect();
        let err = homography_optimal(&xi, &xi, 1.0, &OptimalOptions::default()).unwrap_err();
        assert!(err.is_degenerate(), "{err}");
        assert!(err.to_string().contains("collinear"), "{err}");
    }
}
