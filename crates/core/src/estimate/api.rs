//! One entry point per tensor with a method switch — the surface the command line and the
//! Python module use: [`estimate_fundamental`], [`estimate_homography`],
//! [`estimate_essential`], [`estimate_trifocal`], [`estimate_quadrifocal`].
//!
//! Every entry point takes pixel coordinates, standardizes internally, and returns the model in
//! pixels with an [`EstimateInfo`]: inliers, costs, iterations, every minimal-solver root, the
//! covariance (optimal methods), the search summary and any degeneracy warning.
//!
//! The robust methods run LO-MSAC (with SPRT and, given scores, PROSAC) and then refine the
//! consensus model by the optimal estimator under the total-distribution cost
//! `ρ(z) = −2 ln((e^{−z/2} + β)/(1 + β))` over **all** correspondences (seed l.1172–1190), with
//! `β = e^{−t²/2}` so that the cost saturates at the inlier threshold `t² = χ²_r(q)`; the
//! returned inlier mask is that of the refined model.

use super::essential::{
    calibrated_points, essential_5point, essential_8point, essential_optimal, pose_from_essential,
    ransac_essential, EssentialOptions, RelativePose,
};
use super::fundamental::{
    fundamental_7point, fundamental_8point, fundamental_optimal, OptimalMethod, OptimalOptions,
};
use super::homography::{homography_dlt, homography_optimal};
use super::quadrifocal::quadrifocal_linear;
use super::residuals::{sampson_fundamental_sq, sampson_homography_sq};
use super::robust::{
    chi2_quantile, ransac_fundamental, ransac_homography, ransac_trifocal, RobustOptions,
    RobustOutcome, TwoViewDegeneracy,
};
use super::trifocal::{
    trifocal_algebraic, trifocal_linear, trifocal_optimal, triple_distance_sq, TrifocalFeatures,
    TrifocalOptions,
};
use crate::error::{MvgError, Result};
use crate::geom::{Mat3, Mat34, Vec2};
use crate::optimize::{Loss, SolverOptions, Summary};
use crate::standardize::hartley;
use crate::tensor::{Quadrifocal, Trifocal};
use nalgebra::DMatrix;
use serde_json::{json, Value};

/// Options shared by every entry point. Each method reads the fields it needs.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimateOptions {
    /// Image noise σ (px per coordinate): scales χ² costs, covariances and the robust
    /// threshold. Default 1.
    pub sigma_px: f64,
    /// Reduced (Sampson) or direct (gold standard, default) for the optimal methods and the
    /// robust refinement.
    pub optimal: OptimalMethod,
    /// Robust kernel of the optimal methods (default squared; the robust methods use the
    /// total-distribution kernel).
    pub loss: Loss,
    /// Iteration limit of the optimal refinement. Default 100.
    pub max_iterations: usize,
    /// Options of the robust search (seed, confidence, threshold quantile, PROSAC scores…).
    pub robust: RobustOptions,
    /// Refine the robust consensus by the M-estimator (default true).
    pub refine: bool,
}

impl Default for EstimateOptions {
    fn default() -> Self {
        Self {
            sigma_px: 1.0,
            optimal: OptimalMethod::Direct,
            loss: Loss::Squared,
            max_iterations: 100,
            robust: RobustOptions::default(),
            refine: true,
        }
    }
}

impl EstimateOptions {
    fn solver(&self, loss: Loss) -> SolverOptions {
        SolverOptions {
            max_iterations: self.max_iterations,
            loss,
            ..SolverOptions::default()
        }
    }

    fn robust_options(&self) -> RobustOptions {
        RobustOptions {
            sigma_px: self.sigma_px,
            ..self.robust.clone()
        }
    }

    /// The total-distribution kernel of a Gaussian inlier peak on a uniform outlier
    /// background: for `r`-dimensional σ-normalized residuals, an outlier fraction `ε` and
    /// outliers spread over an extent `W` px, `β = (2π)^{r/2} ε σʳ / ((1 − ε) Wʳ)` (the outlier
    /// density over the inlier peak density), limited to `e^{−t²/2}` (`t²` the χ²_r threshold)
    /// so that it never weighs inliers less than a hard threshold would.
    fn total_distribution(&self, dof: usize, inlier_fraction: f64, extent_px: f64) -> Loss {
        let t2 = chi2_quantile(dof, self.robust.threshold_quantile);
        let eps = (1.0 - inlier_fraction).clamp(1e-3, 0.99);
        let r = dof as f64;
        let ratio = (self.sigma_px / extent_px.max(self.sigma_px)).powf(r);
        let beta = (2.0 * std::f64::consts::PI).powf(0.5 * r) * eps / (1.0 - eps) * ratio;
        Loss::TotalDistribution {
            beta: beta.clamp(1e-12, (-0.5 * t2).exp()),
        }
    }
}

/// The larger side of the bounding box of some image points (px).
fn extent(points: &[&[Vec2]]) -> f64 {
    let mut lo = Vec2::repeat(f64::INFINITY);
    let mut hi = Vec2::repeat(f64::NEG_INFINITY);
    for p in points.iter().flat_map(|s| s.iter()) {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (hi - lo).max()
}

fn fraction(mask: &[bool]) -> f64 {
    mask.iter().filter(|b| **b).count() as f64 / mask.len().max(1) as f64
}

/// What an estimation did and found, beside the model.
#[derive(Debug, Clone, Default)]
pub struct EstimateInfo {
    /// The method that ran (`"8point"`, `"optimal"`, …).
    pub method: String,
    /// Number of correspondences given.
    pub correspondences: usize,
    /// Inlier mask (robust methods).
    pub inliers: Option<Vec<bool>>,
    /// `Σ d_k²/σ²` over the inliers (all correspondences for non-robust methods), with `d_k`
    /// the method's error: Sampson for F, E and H from linear or reduced fits, the exact
    /// geometric error for direct fits, the optimal reprojection error for trifocal tensors.
    pub cost: f64,
    /// `√(mean d_k²)` over the same correspondences, in pixels.
    pub rms_px: f64,
    /// Iterations of the refinement (0 for closed-form methods).
    pub iterations: usize,
    /// Every real root of the minimal solver (7-point F, 5-point E), in pixels / calibrated
    /// coordinates respectively.
    pub roots: Vec<Mat3>,
    /// First-order covariance of the model entries (row-major) in the returned gauge.
    pub covariance: Option<DMatrix<f64>>,
    /// Report of the optimal refinement.
    pub summary: Option<Summary>,
    /// Report of the robust search.
    pub search: Option<RobustOutcome<()>>,
    /// H-versus-F model selection (robust F).
    pub degeneracy: Option<TwoViewDegeneracy>,
    /// Corrected, exactly consistent correspondences (direct fits of two-view relations).
    pub corrected: Option<(Vec<Vec2>, Vec<Vec2>)>,
    /// The relative pose (essential matrix).
    pub pose: Option<RelativePose>,
    /// Cameras implied by the tensor (trifocal: 3, quadrifocal: 4), in pixels.
    pub cameras: Vec<Mat34>,
    /// Plain-language warnings (dominant plane, poor conditioning, no convergence).
    pub warnings: Vec<String>,
}

fn mat_json(m: &Mat3) -> Value {
    json!([
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]]
    ])
}

impl EstimateInfo {
    /// The info as one JSON object (arrays as nested lists; the inlier mask as a list of
    /// booleans).
    pub fn to_json(&self) -> Value {
        let mut v = json!({
            "method": self.method,
            "correspondences": self.correspondences,
            "cost": self.cost,
            "rms_px": self.rms_px,
            "iterations": self.iterations,
            "warnings": self.warnings,
        });
        let o = v.as_object_mut().expect("object");
        if let Some(inl) = &self.inliers {
            o.insert("inliers".into(), json!(inl));
            o.insert(
                "inlier_count".into(),
                json!(inl.iter().filter(|b| **b).count()),
            );
        }
        if !self.roots.is_empty() {
            o.insert(
                "roots".into(),
                Value::Array(self.roots.iter().map(mat_json).collect()),
            );
        }
        if let Some(c) = &self.covariance {
            let rows: Vec<Vec<f64>> = (0..c.nrows())
                .map(|r| c.row(r).iter().copied().collect())
                .collect();
            o.insert("covariance".into(), json!(rows));
        }
        if let Some(s) = &self.summary {
            o.insert(
                "summary".into(),
                serde_json::to_value(s).unwrap_or(Value::Null),
            );
        }
        if let Some(s) = &self.search {
            o.insert(
                "search".into(),
                json!({
                    "iterations": s.iterations,
                    "models_evaluated": s.models_evaluated,
                    "residual_evaluations": s.residual_evaluations,
                    "degenerate_samples": s.degenerate_samples,
                    "local_optimizations": s.local_optimizations,
                    "sprt_rejections": s.sprt_rejections,
                    "consensus_inliers": s.inlier_count,
                    "termination": s.termination,
                }),
            );
        }
        if let Some(d) = &self.degeneracy {
            o.insert(
                "degeneracy".into(),
                json!({
                    "gric_f": finite_or_null(d.gric_f),
                    "gric_h": finite_or_null(d.gric_h),
                    "homography_inliers": d.homography_inliers,
                    "dominant_plane": d.dominant_plane,
                    "parallax_inliers": d.parallax_inliers,
                    "plane_and_parallax_used": d.plane_and_parallax_used,
                    "parallax_gated": d.parallax_gated,
                    "relief_gated": d.relief_gated,
                    "note": d.note,
                }),
            );
        }
        if let Some(p) = &self.pose {
            o.insert("R".into(), mat_json(&p.r));
            o.insert("t".into(), json!([p.t.x, p.t.y, p.t.z]));
        }
        if !self.cameras.is_empty() {
            let cams: Vec<Value> = self
                .cameras
                .iter()
                .map(|p| {
                    json!((0..3)
                        .map(|r| (0..4).map(|c| p[(r, c)]).collect::<Vec<f64>>())
                        .collect::<Vec<_>>())
                })
                .collect();
            o.insert("cameras".into(), Value::Array(cams));
        }
        v
    }
}

fn finite_or_null(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

/// A model with its [`EstimateInfo`].
#[derive(Debug, Clone)]
pub struct Estimate<M> {
    /// The estimated model, in pixels.
    pub model: M,
    /// What was done and found.
    pub info: EstimateInfo,
}

/// Parses a method name, listing the accepted ones in the error.
fn parse_method<'a>(name: &str, accepted: &[&'a str]) -> Result<&'a str> {
    accepted
        .iter()
        .find(|m| m.eq_ignore_ascii_case(name))
        .copied()
        .ok_or_else(|| {
            MvgError::argument(
                "method",
                format!(
                    "unknown method {name:?}; use one of {}",
                    accepted.join(", ")
                ),
            )
        })
}

fn sum_over(res: &[f64], mask: Option<&[bool]>) -> (f64, usize) {
    let mut s = 0.0;
    let mut n = 0;
    for (k, r) in res.iter().enumerate() {
        if mask.is_none_or(|m| m[k]) {
            s += r;
            n += 1;
        }
    }
    (s, n)
}

fn fill_costs(info: &mut EstimateInfo, res_sq: &[f64], sigma: f64) {
    let (s, n) = sum_over(res_sq, info.inliers.as_deref());
    info.cost = s;
    info.rms_px = if n > 0 {
        sigma * (s / n as f64).sqrt()
    } else {
        f64::NAN
    };
}

fn inlier_mask(res_sq: &[f64], dof: usize, quantile: f64) -> Vec<bool> {
    let t2 = chi2_quantile(dof, quantile);
    res_sq.iter().map(|r| *r <= t2).collect()
}

/// One optimal trifocal fit of the robust refinement: the subset it was fitted on, its
/// exact distances over all triples and their truncated sum.
struct TrifocalRefit {
    score: f64,
    subset: Vec<bool>,
    opt: super::trifocal::OptimalTrifocal,
    res: Vec<f64>,
    info: EstimateInfo,
}

/// The best of the optimal trifocal fits on `candidates` (subsets of the triples) by truncated
/// exact cost, each first refitted on its own model's inliers while that cost falls: this drops
/// an outlier the set carried (one consistent with both epipolar geometries) and takes in the
/// inliers its model explains. Errors only when no candidate fits (the first error).
fn best_settled_refit(
    candidates: &[Vec<bool>],
    fit_on: impl Fn(&[bool]) -> Result<TrifocalRefit>,
    threshold_quantile: f64,
) -> Result<TrifocalRefit> {
    let settle = |mut fit: TrifocalRefit| -> TrifocalRefit {
        for _ in 0..4 {
            let own = inlier_mask(&fit.res, 3, threshold_quantile);
            if own == fit.subset {
                break;
            }
            match fit_on(&own) {
                Ok(r) if r.score < fit.score => fit = r,
                _ => break,
            }
        }
        fit
    };
    let mut best: Option<TrifocalRefit> = None;
    let mut first_error = None;
    for candidate in candidates {
        match fit_on(candidate).map(settle) {
            Ok(r) if best.as_ref().is_none_or(|b| r.score < b.score) => best = Some(r),
            Ok(_) => {}
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    best.ok_or_else(|| first_error.expect("an error when no candidate fitted"))
}

/// The triples whose pairs `(x_i, x_j)` and `(x_i, x_k)` are both inliers of the robust
/// fundamental matrices `F_ij` and `F_ik` (unrefined searches with the call's options), or
/// `None` when either search fails.
fn pairwise_consistent_triples(
    xi: &[Vec2],
    xj: &[Vec2],
    xk: &[Vec2],
    options: &EstimateOptions,
) -> Option<Vec<bool>> {
    let two_view = EstimateOptions {
        refine: false,
        ..options.clone()
    };
    let fij = estimate_fundamental(xi, xj, "robust", &two_view).ok()?;
    let fik = estimate_fundamental(xi, xk, "robust", &two_view).ok()?;
    let (a, b) = (fij.info.inliers?, fik.info.inliers?);
    Some(a.iter().zip(&b).map(|(p, q)| *p && *q).collect())
}

fn not_converged_warning(summary: &Summary) -> Option<String> {
    (!summary.termination.converged()).then(|| {
        format!(
            "the refinement stopped without converging ({}) after {} iterations",
            summary.termination.as_str(),
            summary.iterations
        )
    })
}

/// Fundamental matrix `x_jᵀ F x_i = 0` by `method`: `"7point"` (exactly 7 pairs; the model is
/// the first root, `info.roots` has all), `"8point"` (normalized, rank 2), `"optimal"`
/// (`options.optimal`: direct gold standard or reduced Sampson, with covariance), or `"robust"`
/// (LO-MSAC + DEGENSAC + GRIC, then the total-distribution M-estimator).
///
/// F is scaled to unit Frobenius norm with its largest-magnitude entry positive.
pub fn estimate_fundamental(
    xi: &[Vec2],
    xj: &[Vec2],
    method: &str,
    options: &EstimateOptions,
) -> Result<Estimate<Mat3>> {
    let method = parse_method(method, &["7point", "8point", "optimal", "robust"])?;
    let sigma = options.sigma_px;
    let mut info = EstimateInfo {
        method: method.to_string(),
        correspondences: xi.len(),
        ..Default::default()
    };
    let sampson = |f: &Mat3| -> Vec<f64> {
        xi.iter()
            .zip(xj)
            .map(|(a, b)| sampson_fundamental_sq(f, a, b) / (sigma * sigma))
            .collect()
    };
    let f = match method {
        "7point" => {
            let roots = fundamental_7point(xi, xj)?;
            let f = roots[0];
            info.roots = roots;
            fill_costs(&mut info, &sampson(&f), sigma);
            f
        }
        "8point" => {
            let f = fundamental_8point(xi, xj)?;
            fill_costs(&mut info, &sampson(&f), sigma);
            f
        }
        "optimal" => {
            let opt = fundamental_optimal(
                xi,
                xj,
                &OptimalOptions {
                    method: options.optimal,
                    sigma_px: sigma,
                    solver: options.solver(options.loss),
                    initial: None,
                },
            )?;
            info.iterations = opt.summary.iterations;
            info.warnings.extend(not_converged_warning(&opt.summary));
            info.covariance = Some(DMatrix::from_fn(9, 9, |r, c| opt.covariance[(r, c)]));
            info.corrected = opt.corrected;
            fill_costs(&mut info, &opt.residuals_sq, sigma);
            info.summary = Some(opt.summary);
            opt.f
        }
        _ => {
            let mut robust = ransac_fundamental(xi, xj, &options.robust_options())?;
            let mut f = robust.f;
            let mut mask = robust.outcome.inliers.clone();
            if robust.degeneracy.dominant_plane {
                info.warnings.push(robust.degeneracy.note.clone());
            }
            if options.refine {
                let refit = refit_fundamental_gated(xi, xj, &robust, options)?;
                mask = refit.inliers;
                info.iterations = refit.iterations;
                let opt = refit.fit;
                info.warnings.extend(not_converged_warning(&opt.summary));
                info.covariance = Some(DMatrix::from_fn(9, 9, |r, c| opt.covariance[(r, c)]));
                info.inliers = Some(mask.clone());
                fill_costs(&mut info, &refit.residuals_sq, sigma);
                info.summary = Some(opt.summary);
                f = opt.f;
                if refit.gate.count > robust.parallax.count {
                    robust.degeneracy.record_parallax_gate(&refit.gate);
                }
            } else {
                info.inliers = Some(mask.clone());
                fill_costs(&mut info, &sampson(&f), sigma);
            }
            info.degeneracy = Some(robust.degeneracy);
            info.search = Some(robust.outcome.map_model(|_| ()));
            f
        }
    };
    Ok(Estimate { model: f, info })
}

/// Plane homography `x_j ≃ H x_i` by `method`: `"dlt"` (normalized), `"optimal"` (direct gold
/// standard or reduced Sampson, with covariance) or `"robust"` (LO-MSAC, then the
/// total-distribution M-estimator). Unit Frobenius norm, `H[2][2] > 0`.
pub fn estimate_homography(
    xi: &[Vec2],
    xj: &[Vec2],
    method: &str,
    options: &EstimateOptions,
) -> Result<Estimate<Mat3>> {
    let method = parse_method(method, &["dlt", "optimal", "robust"])?;
    let sigma = options.sigma_px;
    let mut info = EstimateInfo {
        method: method.to_string(),
        correspondences: xi.len(),
        ..Default::default()
    };
    let sampson = |h: &Mat3| -> Vec<f64> {
        xi.iter()
            .zip(xj)
            .map(|(a, b)| sampson_homography_sq(h, a, b) / (sigma * sigma))
            .collect()
    };
    let run_optimal =
        |initial: Option<Mat3>, loss: Loss, info: &mut EstimateInfo| -> Result<(Mat3, Vec<f64>)> {
            let opt = homography_optimal(
                xi,
                xj,
                &OptimalOptions {
                    method: options.optimal,
                    sigma_px: sigma,
                    solver: options.solver(loss),
                    initial,
                },
            )?;
            info.iterations = opt.summary.iterations;
            info.warnings.extend(not_converged_warning(&opt.summary));
            info.covariance = Some(DMatrix::from_fn(9, 9, |r, c| opt.covariance[(r, c)]));
            info.corrected = opt.corrected;
            info.summary = Some(opt.summary);
            Ok((opt.h, opt.residuals_sq))
        };
    let h = match method {
        "dlt" => {
            let h = homography_dlt(xi, xj)?;
            fill_costs(&mut info, &sampson(&h), sigma);
            h
        }
        "optimal" => {
            let (h, res) = run_optimal(None, options.loss, &mut info)?;
            fill_costs(&mut info, &res, sigma);
            h
        }
        _ => {
            let robust = ransac_homography(xi, xj, &options.robust_options())?;
            let (h, res) = if options.refine {
                let loss = options.total_distribution(
                    2,
                    fraction(&robust.outcome.inliers),
                    extent(&[xi, xj]),
                );
                let (h, res) = run_optimal(Some(robust.h), loss, &mut info)?;
                info.inliers = Some(inlier_mask(&res, 2, options.robust.threshold_quantile));
                (h, res)
            } else {
                info.inliers = Some(robust.outcome.inliers.clone());
                (robust.h, sampson(&robust.h))
            };
            fill_costs(&mut info, &res, sigma);
            info.search = Some(robust.outcome.map_model(|_| ()));
            h
        }
    };
    Ok(Estimate { model: h, info })
}

/// Essential matrix of cameras with intrinsics `k_i`, `k_j` from pixel pairs, by `method`:
/// `"5point"` (exactly 5 pairs; every root in `info.roots`, the model the first one),
/// `"8point"` (singular-value projection), `"optimal"` (refinement on the essential manifold from
/// the better-fitting of the 8-point solution and the 5-point LO-MSAC solution, with covariance
/// of the 5 pose parameters) or `"robust"` (5-point LO-MSAC, then the total-distribution M-estimator on the
/// manifold). `E = [t]× R` with `X_j = R X_i + t`, `x̂_jᵀ E x̂_i = 0` (`x̂ = K⁻¹ x`); the pose
/// (chosen by cheirality) is in `info.pose`.
pub fn estimate_essential(
    xi: &[Vec2],
    xj: &[Vec2],
    k_i: &Mat3,
    k_j: &Mat3,
    method: &str,
    options: &EstimateOptions,
) -> Result<Estimate<Mat3>> {
    let method = parse_method(method, &["5point", "8point", "optimal", "robust"])?;
    let sigma = options.sigma_px;
    let mut info = EstimateInfo {
        method: method.to_string(),
        correspondences: xi.len(),
        ..Default::default()
    };
    let ci = calibrated_points(k_i, xi)?;
    let cj = calibrated_points(k_j, xj)?;
    let (ki_inv, kj_inv) = (
        k_i.try_inverse().unwrap_or_else(Mat3::identity),
        k_j.try_inverse().unwrap_or_else(Mat3::identity),
    );
    let sampson = |e: &Mat3| -> Vec<f64> {
        let f = kj_inv.transpose() * e * ki_inv;
        xi.iter()
            .zip(xj)
            .map(|(a, b)| sampson_fundamental_sq(&f, a, b) / (sigma * sigma))
            .collect()
    };
    let refine = |pose: &RelativePose,
                  loss: Loss,
                  info: &mut EstimateInfo|
     -> Result<(RelativePose, Vec<f64>)> {
        let opt = essential_optimal(
            xi,
            xj,
            k_i,
            k_j,
            pose,
            &EssentialOptions {
                method: options.optimal,
                sigma_px: sigma,
                solver: options.solver(loss),
            },
        )?;
        info.iterations = opt.summary.iterations;
        info.warnings.extend(not_converged_warning(&opt.summary));
        info.covariance = Some(DMatrix::from_fn(5, 5, |r, c| opt.covariance[(r, c)]));
        info.corrected = opt.corrected;
        info.summary = Some(opt.summary);
        Ok((opt.pose, opt.residuals_sq))
    };
    let (e, pose) = match method {
        "5point" => {
            let roots = essential_5point(&ci, &cj)?;
            let e = *roots.first().ok_or_else(|| {
                MvgError::degenerate(
                    "the five correspondences admit no essential matrix",
                    "check the correspondences and intrinsics, or use more points",
                )
            })?;
            info.roots = roots;
            let pose = pose_from_essential(&e, &ci, &cj).ok().map(|p| p.0);
            fill_costs(&mut info, &sampson(&e), sigma);
            (e, pose)
        }
        "8point" => {
            let e = essential_8point(&ci, &cj)?;
            let pose = pose_from_essential(&e, &ci, &cj)?.0;
            fill_costs(&mut info, &sampson(&e), sigma);
            (e, Some(pose))
        }
        "optimal" => {
            // Two starts: the 8-point solution is ill-conditioned for near-planar scenes,
            // where the 5-point search (exact for planes) is not; keep the one that fits better.
            let linear = (ci.len() >= 8)
                .then(|| essential_8point(&ci, &cj).and_then(|e| pose_from_essential(&e, &ci, &cj)))
                .map(|r| r.map(|(p, _)| p));
            let minimal =
                ransac_essential(xi, xj, k_i, k_j, &options.robust_options()).map(|r| r.pose);
            let cost = |p: &RelativePose| sampson(&p.essential()).iter().sum::<f64>();
            let start = match (linear, minimal) {
                (Some(Ok(a)), Ok(b)) => {
                    if cost(&b) < cost(&a) {
                        b
                    } else {
                        a
                    }
                }
                (Some(Ok(a)), Err(_)) => a,
                (_, Ok(b)) => b,
                (Some(Err(e)), Err(_)) | (None, Err(e)) => return Err(e),
            };
            let (pose, res) = refine(&start, options.loss, &mut info)?;
            fill_costs(&mut info, &res, sigma);
            (pose.essential() / pose.essential().norm(), Some(pose))
        }
        _ => {
            let robust = ransac_essential(xi, xj, k_i, k_j, &options.robust_options())?;
            let (pose, res) = if options.refine {
                let loss = options.total_distribution(
                    1,
                    fraction(&robust.outcome.inliers),
                    extent(&[xi, xj]),
                );
                let (pose, res) = refine(&robust.pose, loss, &mut info)?;
                info.inliers = Some(inlier_mask(&res, 1, options.robust.threshold_quantile));
                (pose, res)
            } else {
                info.inliers = Some(robust.outcome.inliers.clone());
                (robust.pose, sampson(&robust.e))
            };
            fill_costs(&mut info, &res, sigma);
            info.search = Some(robust.outcome.map_model(|_| ()));
            (pose.essential() / pose.essential().norm(), Some(pose))
        }
    };
    info.pose = pose;
    Ok(Estimate { model: e, info })
}

/// Trifocal tensor (based in view `i`) from point triples, by `method`: `"linear"`
/// (normalized, 26+ equations, no constraints enforced), `"algebraic"` (consistent, algebraic
/// error with the linear epipoles), `"optimal"` (consistent gold standard over cameras and
/// points) or `"robust"` (LO-MSAC over 7-triple linear samples; then, unless
/// `options.refine` is off, the optimal estimator with the total-distribution kernel on the
/// search's inliers and — when it adds many triples — on the triples consistent with both
/// robust two-view geometries `F_ij`, `F_ik`, each refitted on its own inliers while the
/// truncated exact cost `Σ min(d², t²)` falls, the lower cost winning). Unit Frobenius norm.
/// `info.cameras` holds cameras reproducing the tensor.
pub fn estimate_trifocal(
    xi: &[Vec2],
    xj: &[Vec2],
    xk: &[Vec2],
    method: &str,
    options: &EstimateOptions,
) -> Result<Estimate<Trifocal>> {
    let method = parse_method(method, &["linear", "algebraic", "optimal", "robust"])?;
    let sigma = options.sigma_px;
    let mut info = EstimateInfo {
        method: method.to_string(),
        correspondences: xi.len(),
        ..Default::default()
    };
    if xj.len() != xi.len() || xk.len() != xi.len() {
        return Err(MvgError::argument(
            "xj, xk",
            format!(
                "point lists differ in length: {}, {}, {}",
                xi.len(),
                xj.len(),
                xk.len()
            ),
        ));
    }
    let features = || TrifocalFeatures {
        points: (0..xi.len()).map(|n| [xi[n], xj[n], xk[n]]).collect(),
        ..Default::default()
    };
    // Cameras are extracted from a tensor in standardized coordinates, where its entries are
    // commensurate: in pixels a noisy tensor gives cameras tens of pixels off.
    let frames3 = || -> Result<[crate::standardize::ImageTransform; 3]> {
        Ok([
            hartley(xi.iter().copied())?,
            hartley(xj.iter().copied())?,
            hartley(xk.iter().copied())?,
        ])
    };
    let distances = |cams: &[Mat34; 3], idx: &mut dyn Iterator<Item = usize>| -> Vec<f64> {
        idx.map(|k| triple_distance_sq(cams, &[xi[k], xj[k], xk[k]], sigma))
            .collect()
    };
    // The cameras of a (possibly inconsistent) tensor that reproject the triples best: those
    // extracted in standardized coordinates, or in pixels when the tensor is consistent enough
    // for the exact extraction to win.
    let best_cameras = |t: &Trifocal| -> Result<([Mat34; 3], Vec<f64>)> {
        let mut best: Option<([Mat34; 3], Vec<f64>, f64)> = None;
        let candidates = [
            super::trifocal::cameras_from_trifocal_in_frames(t, &frames3()?),
            super::trifocal::cameras_from_trifocal(t),
        ];
        let mut first_error = None;
        for c in candidates {
            match c {
                Ok(cams) => {
                    let res = distances(&cams, &mut (0..xi.len()));
                    let total: f64 = res.iter().map(|r| r.min(1e300)).sum();
                    if best.as_ref().is_none_or(|b| total < b.2) {
                        best = Some((cams, res, total));
                    }
                }
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        match best {
            Some((cams, res, _)) => Ok((cams, res)),
            None => Err(first_error.expect("an error when no candidate")),
        }
    };
    let optimal = |xs: [&[Vec2]; 3],
                   loss: Loss,
                   info: &mut EstimateInfo|
     -> Result<super::trifocal::OptimalTrifocal> {
        let opt = trifocal_optimal(
            xs[0],
            xs[1],
            xs[2],
            &TrifocalOptions {
                sigma_px: sigma,
                solver: options.solver(loss),
            },
        )?;
        info.iterations = opt.summary.iterations;
        info.warnings.extend(not_converged_warning(&opt.summary));
        info.summary = Some(opt.summary.clone());
        Ok(opt)
    };
    let t = match method {
        "linear" | "algebraic" => {
            let t = if method == "linear" {
                trifocal_linear(&features())?
            } else {
                trifocal_algebraic(&features())?
            };
            let (cams, res) = best_cameras(&t)?;
            fill_costs(&mut info, &res, sigma);
            info.cameras = cams.to_vec();
            t
        }
        "optimal" => {
            let opt = optimal([xi, xj, xk], options.loss, &mut info)?;
            fill_costs(&mut info, &opt.residuals_sq, sigma);
            info.cameras = opt.cameras.to_vec();
            opt.t
        }
        _ => {
            let robust = ransac_trifocal(xi, xj, xk, &options.robust_options())?;
            let mut mask = robust.outcome.inliers.clone();
            let t = if options.refine {
                // The optimal tensor on the search's inliers, and on the triples consistent
                // with both robust two-view geometries F_ij and F_ik (an outlier in one view
                // breaks at least one of them). In weak geometry (near-collinear centres of
                // forward motion) every 7-triple linear sample is poor, and the search can
                // settle on a wrong tensor that explains only part of the inliers; the
                // two-view searches are far more reliable there. The candidate with the lower
                // truncated exact cost Σ min(d², t²) over all triples wins.
                let t2 = chi2_quantile(3, options.robust.threshold_quantile);
                let mut candidates = vec![mask.clone()];
                if let Some(pairwise) = pairwise_consistent_triples(xi, xj, xk, options) {
                    // Only a set that adds many triples the search rejected is a different
                    // answer; a few borderline triples are settled by the refits below.
                    let found = mask.iter().filter(|v| **v).count();
                    let added = (0..xi.len()).filter(|&k| pairwise[k] && !mask[k]).count();
                    if added >= 3.max(found / 10) {
                        candidates.push(pairwise);
                    }
                }
                let extent_px = extent(&[xi, xj, xk]);
                let fit_on = |subset: &[bool]| -> Result<TrifocalRefit> {
                    let idx: Vec<usize> = (0..xi.len()).filter(|&k| subset[k]).collect();
                    let pick = |x: &[Vec2]| idx.iter().map(|&k| x[k]).collect::<Vec<_>>();
                    let (a, b, c) = (pick(xi), pick(xj), pick(xk));
                    let mut fit_info = EstimateInfo::default();
                    // The total-distribution kernel caps the pull of a stray outlier in the
                    // set, which would otherwise drag the squared-error fit far off.
                    let loss = options.total_distribution(
                        3,
                        idx.len() as f64 / xi.len() as f64,
                        extent_px,
                    );
                    let opt = optimal([&a, &b, &c], loss, &mut fit_info)?;
                    let res = distances(&opt.cameras, &mut (0..xi.len()));
                    Ok(TrifocalRefit {
                        score: res.iter().map(|r| r.min(t2)).sum(),
                        subset: subset.to_vec(),
                        opt,
                        res,
                        info: fit_info,
                    })
                };
                let best =
                    best_settled_refit(&candidates, fit_on, options.robust.threshold_quantile)?;
                let TrifocalRefit {
                    opt,
                    res,
                    info: fit_info,
                    ..
                } = best;
                info.iterations = fit_info.iterations;
                info.warnings.extend(fit_info.warnings);
                info.summary = fit_info.summary;
                mask = inlier_mask(&res, 3, options.robust.threshold_quantile);
                info.inliers = Some(mask.clone());
                fill_costs(&mut info, &res, sigma);
                info.cameras = opt.cameras.to_vec();
                opt.t
            } else {
                let (cams, res) = best_cameras(&robust.t)?;
                info.inliers = Some(mask.clone());
                fill_costs(&mut info, &res, sigma);
                info.cameras = cams.to_vec();
                robust.t
            };
            info.search = Some(robust.outcome.map_model(|_| ()));
            t
        }
    };
    Ok(Estimate { model: t, info })
}

/// Quadrifocal tensor from ≥ 6 point quadruples (method `"linear"`, the only one): normalized
/// linear estimate, no internal constraints enforced; `info.cameras` holds four cameras
/// recovered from it. See [`super::quadrifocal`] for its conditioning.
pub fn estimate_quadrifocal(
    x: [&[Vec2]; 4],
    method: &str,
    options: &EstimateOptions,
) -> Result<Estimate<Quadrifocal>> {
    let method = parse_method(method, &["linear"])?;
    let q = quadrifocal_linear(x)?;
    let mut info = EstimateInfo {
        method: method.to_string(),
        correspondences: x[0].len(),
        ..Default::default()
    };
    let frames = [
        hartley(x[0].iter().copied())?,
        hartley(x[1].iter().copied())?,
        hartley(x[2].iter().copied())?,
        hartley(x[3].iter().copied())?,
    ];
    if let Ok(cams) = super::quadrifocal::cameras_from_quadrifocal_in_frames(&q, &frames) {
        let res: Vec<f64> = (0..x[0].len())
            .map(|k| {
                let obs = [x[0][k], x[1][k], x[2][k], x[3][k]];
                super::trifocal::optimal_point(&cams, &obs, &[options.sigma_px; 4])
                    .map_or(f64::INFINITY, |(_, c)| c)
            })
            .collect();
        fill_costs(&mut info, &res, options.sigma_px);
        info.cameras = cams.to_vec();
    } else {
        info.warnings
            .push("no cameras could be recovered from the tensor".into());
    }
    Ok(Estimate { model: q, info })
}

/// The total-distribution refit of a robust F, see [`refit_fundamental_gated`].
struct GatedRefit {
    /// The last refit (over the correspondences not gated).
    fit: super::fundamental::OptimalFundamental,
    /// `e²/σ²` of every correspondence under the refit F: the refit's error for those it
    /// used, the Sampson error for the gated ones.
    residuals_sq: Vec<f64>,
    /// Below the χ²₁ threshold and not gated.
    inliers: Vec<bool>,
    /// The gate of the search followed by those of the refits.
    gate: super::robust::ParallaxGate,
    /// Refinement iterations over all refits.
    iterations: usize,
}

/// Refit a robust F by the optimal estimator under the total-distribution cost over every
/// correspondence the parallax gate kept (those it rejected carry no information on F beyond
/// an epipole they would pull), then gate the refit's inliers again and refit while that
/// rejects more, for at most [`super::robust::GATE_ROUNDS`] further refits.
fn refit_fundamental_gated(
    xi: &[Vec2],
    xj: &[Vec2],
    robust: &super::robust::RobustFundamental,
    options: &EstimateOptions,
) -> Result<GatedRefit> {
    let sigma = options.sigma_px;
    let n = xi.len();
    let mut gate = robust.parallax.clone();
    let mut initial = robust.f;
    let mut iterations = 0;
    let mut round = 0;
    loop {
        let keep: Vec<usize> = (0..n).filter(|&k| !gate.is_gated(k)).collect();
        let pick = |x: &[Vec2]| keep.iter().map(|&k| x[k]).collect::<Vec<_>>();
        let (ki, kj) = (pick(xi), pick(xj));
        let kept_inliers = keep.iter().filter(|&&k| robust.outcome.inliers[k]).count();
        let fit = fundamental_optimal(
            &ki,
            &kj,
            &OptimalOptions {
                method: options.optimal,
                sigma_px: sigma,
                solver: options.solver(options.total_distribution(
                    1,
                    kept_inliers as f64 / keep.len().max(1) as f64,
                    extent(&[xi, xj]),
                )),
                initial: Some(initial),
            },
        )?;
        iterations += fit.summary.iterations;
        let mut residuals_sq: Vec<f64> = (0..n)
            .map(|k| sampson_fundamental_sq(&fit.f, &xi[k], &xj[k]) / (sigma * sigma))
            .collect();
        for (r, &k) in fit.residuals_sq.iter().zip(&keep) {
            residuals_sq[k] = *r;
        }
        let mut inliers = inlier_mask(&residuals_sq, 1, options.robust.threshold_quantile);
        for (k, m) in inliers.iter_mut().enumerate() {
            *m &= !gate.is_gated(k);
        }
        let again = if gate.applied && round < super::robust::GATE_ROUNDS {
            super::robust::parallax_gate(xi, xj, &fit.f, &inliers, sigma)?
        } else {
            super::robust::ParallaxGate::not_applied("")
        };
        if !again.applied || again.count == 0 {
            return Ok(GatedRefit {
                fit,
                residuals_sq,
                inliers,
                gate,
                iterations,
            });
        }
        gate = gate.then(&again);
        initial = fit.f;
        round += 1;
    }
}
