//! Estimation of matching tensors from correspondences: fundamental matrix, plane homography,
//! essential matrix, trifocal and quadrifocal tensors, and batched two-view estimation.
//!
//! Thin wrappers over `mvg::estimate`: every function takes pixel coordinates `(n, 2)`, builds
//! one [`EstimateOptions`] from its keyword options, runs with the GIL released and returns the
//! model as a numpy array with an `info` dict built field by field from [`EstimateInfo`].
//! Orientation (CONVENTIONS.md): `x_jᵀ F x_i = 0`, `x_j ≃ H x_i`, `x̂_jᵀ E x̂_i = 0`,
//! trifocal tensors based in view i; every model is scaled to unit Frobenius norm.

use crate::convert::{array, mat3, read, rows, ArrayIn, OrPy};
use mvg_core::estimate::fundamental::OptimalMethod;
use mvg_core::estimate::robust::{RobustOptions, RobustOutcome, TwoViewDegeneracy};
use mvg_core::estimate::{self as est, Estimate, EstimateInfo, EstimateOptions};
use mvg_core::geom::{Mat3, Vec2};
use mvg_core::optimize::{Loss, Summary};
use mvg_core::MvgError;
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{IntoPyArray, PyArrayDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;

use crate::convert::Arr;

const FUNDAMENTAL_METHODS: &[&str] = &["7point", "8point", "optimal", "robust"];
const HOMOGRAPHY_METHODS: &[&str] = &["dlt", "optimal", "robust"];
const LOSSES: &[&str] = &["squared", "huber", "cauchy", "total"];

/// The keyword options every estimator shares, as given in Python.
struct PyOptions<'py> {
    sigma: f64,
    optimal: &'py str,
    loss: &'py str,
    loss_scale: f64,
    max_iterations: usize,
    seed: u64,
    confidence: f64,
    max_trials: usize,
    threshold_quantile: f64,
    scores: Option<ArrayIn<'py>>,
    refine: bool,
    sprt: bool,
    local_optimization: bool,
    parallax_gate: bool,
}

/// Parse a robust kernel name; `scale` is Huber's / Cauchy's `s` or the total-distribution `β`.
fn parse_loss(name: &str, scale: f64) -> PyResult<Loss> {
    let loss = match name.to_ascii_lowercase().as_str() {
        "squared" => return Ok(Loss::Squared),
        "huber" => Loss::Huber { scale },
        "cauchy" => Loss::Cauchy { scale },
        "total" => Loss::TotalDistribution { beta: scale },
        _ => {
            return Err(PyValueError::new_err(format!(
                "loss: unknown loss {name:?}; use one of {}",
                LOSSES.join(", ")
            )))
        }
    };
    if !(scale.is_finite() && scale > 0.0) {
        return Err(PyValueError::new_err(format!(
            "loss_scale: must be finite and > 0 for the {name} loss, got {scale}"
        )));
    }
    Ok(loss)
}

fn parse_optimal(name: &str) -> PyResult<OptimalMethod> {
    match name.to_ascii_lowercase().as_str() {
        "direct" => Ok(OptimalMethod::Direct),
        "reduced" => Ok(OptimalMethod::Reduced),
        _ => Err(PyValueError::new_err(format!(
            "optimal: unknown optimal method {name:?}; use one of direct, reduced"
        ))),
    }
}

/// The accepted spelling of `method` (case-insensitive), or a `ValueError` listing them.
fn check_method(method: &str, accepted: &[&str]) -> PyResult<String> {
    accepted
        .iter()
        .find(|m| m.eq_ignore_ascii_case(method))
        .map(|m| m.to_string())
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "method: unknown method {method:?}; use one of {}",
                accepted.join(", ")
            ))
        })
}

impl PyOptions<'_> {
    /// The core options for `n` correspondences; `ValueError` naming the offending option.
    ///
    /// The robust options are validated here rather than left to the estimator, so that a bad
    /// option is an error of the call even in a batch (where estimator errors are per pair).
    fn to_core(&self, n: usize) -> PyResult<EstimateOptions> {
        if !(self.sigma.is_finite() && self.sigma > 0.0) {
            return Err(PyValueError::new_err(format!(
                "sigma: the noise level must be finite and > 0, got {}",
                self.sigma
            )));
        }
        if self.max_iterations == 0 {
            return Err(PyValueError::new_err("max_iterations: must be at least 1"));
        }
        if self.max_trials == 0 {
            return Err(PyValueError::new_err("max_trials: must be at least 1"));
        }
        let scores = match &self.scores {
            None => None,
            Some(s) => {
                let (_, d) = read("scores", s, &[Some(n)], false)?;
                Some(d)
            }
        };
        let robust = RobustOptions {
            sigma_px: self.sigma,
            confidence: self.confidence,
            max_iterations: self.max_trials,
            seed: self.seed,
            local_optimization: self.local_optimization,
            sprt: self.sprt,
            parallax_gate: self.parallax_gate,
            scores,
            threshold_quantile: self.threshold_quantile,
            ..RobustOptions::default()
        };
        robust.validate(n).map_err(|e| match e {
            MvgError::InvalidInput { reason, location } => {
                let name = location
                    .file
                    .trim_start_matches("argument ")
                    .replace('`', "");
                PyValueError::new_err(format!("{name}: {reason}"))
            }
            other => crate::convert::to_py(other),
        })?;
        Ok(EstimateOptions {
            sigma_px: self.sigma,
            optimal: parse_optimal(self.optimal)?,
            loss: parse_loss(self.loss, self.loss_scale)?,
            max_iterations: self.max_iterations,
            robust,
            refine: self.refine,
        })
    }
}

/// Pixel points `(n, 2)`, finite.
pub(crate) fn points2(name: &str, x: &ArrayIn<'_>) -> PyResult<Vec<Vec2>> {
    let (_, d) = read(name, x, &[None, Some(2)], false)?;
    Ok(d.chunks(2).map(|c| Vec2::new(c[0], c[1])).collect())
}

/// Point lists that must hold as many points as the first one.
fn point_lists(named: &[(&str, &ArrayIn<'_>)]) -> PyResult<Vec<Vec<Vec2>>> {
    let lists = named
        .iter()
        .map(|(name, x)| points2(name, x))
        .collect::<PyResult<Vec<_>>>()?;
    let n = lists[0].len();
    for ((name, _), l) in named.iter().zip(&lists).skip(1) {
        if l.len() != n {
            return Err(PyValueError::new_err(format!(
                "{name}: expected {n} points like {}, got {}",
                named[0].0,
                l.len()
            )));
        }
    }
    Ok(lists)
}

fn bool_array<'py>(
    py: Python<'py>,
    shape: &[usize],
    data: Vec<bool>,
) -> Bound<'py, PyArrayDyn<bool>> {
    ArrayD::from_shape_vec(IxDyn(shape), data)
        .expect("shape matches data")
        .into_pyarray(py)
}

fn int_array<'py>(py: Python<'py>, data: Vec<i64>) -> Bound<'py, PyArrayDyn<i64>> {
    let n = data.len();
    ArrayD::from_shape_vec(IxDyn(&[n]), data)
        .expect("shape matches data")
        .into_pyarray(py)
}

/// `None` for ±∞ / NaN, as in `EstimateInfo::to_json`.
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

fn summary_dict<'py>(py: Python<'py>, s: &Summary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("iterations", s.iterations)?;
    d.set_item("accepted_steps", s.accepted_steps)?;
    d.set_item("rejected_steps", s.rejected_steps)?;
    d.set_item("initial_cost", s.initial_cost)?;
    d.set_item("final_cost", s.final_cost)?;
    d.set_item("termination", s.termination.as_str())?;
    d.set_item("converged", s.termination.converged())?;
    d.set_item("groups", s.groups)?;
    d.set_item("model_dof", s.model_dof)?;
    Ok(d)
}

fn search_dict<'py>(py: Python<'py>, s: &RobustOutcome<()>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("iterations", s.iterations)?;
    d.set_item("models_evaluated", s.models_evaluated)?;
    d.set_item("residual_evaluations", s.residual_evaluations)?;
    d.set_item("verification_evaluations", s.verification_evaluations)?;
    d.set_item("degenerate_samples", s.degenerate_samples)?;
    d.set_item("repaired_samples", s.repaired_samples)?;
    d.set_item("model_from_repair", s.model_from_repair)?;
    d.set_item("local_optimizations", s.local_optimizations)?;
    d.set_item("sprt_rejections", s.sprt_rejections)?;
    d.set_item("consensus_inliers", s.inlier_count)?;
    d.set_item("score", s.score)?;
    d.set_item("threshold_sq", s.threshold_sq)?;
    d.set_item("termination", s.termination.as_str())?;
    Ok(d)
}

fn degeneracy_dict<'py>(py: Python<'py>, g: &TwoViewDegeneracy) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("gric_f", finite(g.gric_f))?;
    d.set_item("gric_h", finite(g.gric_h))?;
    d.set_item("homography_inliers", g.homography_inliers)?;
    d.set_item("homography", g.homography.map(|h| mat3_out(py, &h)))?;
    d.set_item("dominant_plane", g.dominant_plane)?;
    d.set_item("parallax_inliers", g.parallax_inliers)?;
    d.set_item("parallax_chance_limit", g.parallax_chance_limit)?;
    d.set_item("plane_and_parallax_used", g.plane_and_parallax_used)?;
    d.set_item("parallax_gated", g.parallax_gated)?;
    d.set_item("relief_gated", g.relief_gated)?;
    d.set_item("note", g.note.as_str())?;
    Ok(d)
}

fn mat3_out<'py>(py: Python<'py>, m: &Mat3) -> Arr<'py> {
    array(py, &[3, 3], rows(m))
}

fn points_out<'py>(py: Python<'py>, p: &[Vec2]) -> Arr<'py> {
    array(
        py,
        &[p.len(), 2],
        p.iter().flat_map(|v| [v.x, v.y]).collect(),
    )
}

/// The info dict of one estimate: the keys of `EstimateInfo::to_json`, with numpy arrays for
/// matrices and masks.
fn info_dict<'py>(py: Python<'py>, info: &EstimateInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("method", info.method.as_str())?;
    d.set_item("correspondences", info.correspondences)?;
    d.set_item("cost", info.cost)?;
    d.set_item("rms_px", info.rms_px)?;
    d.set_item("iterations", info.iterations)?;
    d.set_item("warnings", PyList::new(py, &info.warnings)?)?;
    if let Some(mask) = &info.inliers {
        d.set_item("inliers", bool_array(py, &[mask.len()], mask.clone()))?;
        d.set_item("inlier_count", mask.iter().filter(|b| **b).count())?;
    }
    if !info.roots.is_empty() {
        let roots: Vec<Arr<'py>> = info.roots.iter().map(|r| mat3_out(py, r)).collect();
        d.set_item("roots", PyList::new(py, roots)?)?;
    }
    if let Some(c) = &info.covariance {
        d.set_item("covariance", array(py, &[c.nrows(), c.ncols()], rows(c)))?;
    }
    if let Some(s) = &info.summary {
        d.set_item("summary", summary_dict(py, s)?)?;
    }
    if let Some(s) = &info.search {
        d.set_item("search", search_dict(py, s)?)?;
    }
    if let Some(g) = &info.degeneracy {
        d.set_item("degeneracy", degeneracy_dict(py, g)?)?;
    }
    if let Some((ci, cj)) = &info.corrected {
        d.set_item("corrected", (points_out(py, ci), points_out(py, cj)))?;
    }
    if let Some(p) = &info.pose {
        d.set_item("R", mat3_out(py, &p.r))?;
        d.set_item("t", array(py, &[3], p.t.as_slice().to_vec()))?;
    }
    if !info.cameras.is_empty() {
        let data: Vec<f64> = info.cameras.iter().flat_map(rows).collect();
        d.set_item("cameras", array(py, &[info.cameras.len(), 3, 4], data))?;
    }
    Ok(d)
}

fn matrix_result<'py>(
    py: Python<'py>,
    e: Estimate<Mat3>,
) -> PyResult<(Arr<'py>, Bound<'py, PyDict>)> {
    Ok((mat3_out(py, &e.model), info_dict(py, &e.info)?))
}

/// Fundamental matrix `F` (3, 3) with `x_jᵀ F x_i = 0` from pixel pairs `xi`, `xj` `(n, 2)`.
///
/// Methods: `"7point"` (exactly 7 pairs; `F` is the first root, `info["roots"]` holds all 1
/// or 3), `"8point"` (normalized, rank 2), `"optimal"` (gold standard or Sampson per
/// `optimal`, with the 9×9 covariance of `F.ravel()`, rank 7), `"robust"` (LO-MSAC with
/// DEGENSAC and GRIC, then the total-distribution M-estimator; `info["inliers"]`).
/// `parallax_gate` (robust only) drops matches whose projective depth ratio puts the world
/// point behind a camera or at a camera centre, or whose position along the epipolar line lies
/// far outside the scene's relief, counted in `info["degeneracy"]["parallax_gated"]` (the last
/// kind also in `["relief_gated"]`).
/// `F` has unit Frobenius norm and its largest-magnitude entry positive.
#[pyfunction]
#[pyo3(signature = (xi, xj, method="8point", *, sigma=1.0, optimal="direct", loss="squared", loss_scale=1.0, max_iterations=100, seed=0, confidence=0.999, max_trials=10000, threshold_quantile=0.99, scores=None, refine=true, sprt=true, local_optimization=true, parallax_gate=true))]
#[allow(clippy::too_many_arguments)]
pub fn estimate_fundamental<'py>(
    py: Python<'py>,
    xi: ArrayIn<'py>,
    xj: ArrayIn<'py>,
    method: &str,
    sigma: f64,
    optimal: &'py str,
    loss: &'py str,
    loss_scale: f64,
    max_iterations: usize,
    seed: u64,
    confidence: f64,
    max_trials: usize,
    threshold_quantile: f64,
    scores: Option<ArrayIn<'py>>,
    refine: bool,
    sprt: bool,
    local_optimization: bool,
    parallax_gate: bool,
) -> PyResult<(Arr<'py>, Bound<'py, PyDict>)> {
    let method = check_method(method, FUNDAMENTAL_METHODS)?;
    let xs = point_lists(&[("xi", &xi), ("xj", &xj)])?;
    let opts = PyOptions {
        sigma,
        optimal,
        loss,
        loss_scale,
        max_iterations,
        seed,
        confidence,
        max_trials,
        threshold_quantile,
        scores,
        refine,
        sprt,
        local_optimization,
        parallax_gate,
    }
    .to_core(xs[0].len())?;
    let e = py
        .detach(|| est::estimate_fundamental(&xs[0], &xs[1], &method, &opts))
        .or_py()?;
    matrix_result(py, e)
}

/// Plane homography `H` (3, 3) with `x_j ≃ H x_i` from pixel pairs `(n, 2)`.
///
/// Methods: `"dlt"` (normalized), `"optimal"` (gold standard or Sampson, with the 9×9
/// covariance), `"robust"` (LO-MSAC, then the total-distribution M-estimator). Unit Frobenius
/// norm, `H[2, 2] > 0`. Collinear points raise `DegenerateError`.
#[pyfunction]
#[pyo3(signature = (xi, xj, method="dlt", *, sigma=1.0, optimal="direct", loss="squared", loss_scale=1.0, max_iterations=100, seed=0, confidence=0.999, max_trials=10000, threshold_quantile=0.99, scores=None, refine=true, sprt=true, local_optimization=true, parallax_gate=true))]
#[allow(clippy::too_many_arguments)]
pub fn estimate_homography<'py>(
    py: Python<'py>,
    xi: ArrayIn<'py>,
    xj: ArrayIn<'py>,
    method: &str,
    sigma: f64,
    optimal: &'py str,
    loss: &'py str,
    loss_scale: f64,
    max_iterations: usize,
    seed: u64,
    confidence: f64,
    max_trials: usize,
    threshold_quantile: f64,
    scores: Option<ArrayIn<'py>>,
    refine: bool,
    sprt: bool,
    local_optimization: bool,
    parallax_gate: bool,
) -> PyResult<(Arr<'py>, Bound<'py, PyDict>)> {
    let method = check_method(method, HOMOGRAPHY_METHODS)?;
    let xs = point_lists(&[("xi", &xi), ("xj", &xj)])?;
    let opts = PyOptions {
        sigma,
        optimal,
        loss,
        loss_scale,
        max_iterations,
        seed,
        confidence,
        max_trials,
        threshold_quantile,
        scores,
        refine,
        sprt,
        local_optimization,
        parallax_gate,
    }
    .to_core(xs[0].len())?;
    let e = py
        .detach(|| est::estimate_homography(&xs[0], &xs[1], &method, &opts))
        .or_py()?;
    matrix_result(py, e)
}

/// Essential matrix `E = [t]× R` (3, 3, unit Frobenius norm) of cameras with intrinsics `K`
/// (view i) and `K2` (view j; default `K`) from pixel pairs: `x̂_jᵀ E x̂_i = 0`, `x̂ = K⁻¹ x`,
/// `X_j = R X_i + t`. `info["R"]`, `info["t"]` hold the pose chosen by cheirality.
///
/// Methods: `"5point"` (exactly 5 pairs; all roots in `info["roots"]`), `"8point"`,
/// `"optimal"` (on the essential manifold; 5×5 pose covariance), `"robust"`.
#[pyfunction]
#[pyo3(signature = (xi, xj, K, method="8point", *, K2=None, sigma=1.0, optimal="direct", loss="squared", loss_scale=1.0, max_iterations=100, seed=0, confidence=0.999, max_trials=10000, threshold_quantile=0.99, scores=None, refine=true, sprt=true, local_optimization=true, parallax_gate=true))]
#[allow(clippy::too_many_arguments, non_snake_case)]
pub fn estimate_essential<'py>(
    py: Python<'py>,
    xi: ArrayIn<'py>,
    xj: ArrayIn<'py>,
    K: ArrayIn<'py>,
    method: &str,
    K2: Option<ArrayIn<'py>>,
    sigma: f64,
    optimal: &'py str,
    loss: &'py str,
    loss_scale: f64,
    max_iterations: usize,
    seed: u64,
    confidence: f64,
    max_trials: usize,
    threshold_quantile: f64,
    scores: Option<ArrayIn<'py>>,
    refine: bool,
    sprt: bool,
    local_optimization: bool,
    parallax_gate: bool,
) -> PyResult<(Arr<'py>, Bound<'py, PyDict>)> {
    let method = check_method(method, &["5point", "8point", "optimal", "robust"])?;
    let xs = point_lists(&[("xi", &xi), ("xj", &xj)])?;
    let ki = mat3("K", &K)?;
    let kj = match &K2 {
        Some(k) => mat3("K2", k)?,
        None => ki,
    };
    let opts = PyOptions {
        sigma,
        optimal,
        loss,
        loss_scale,
        max_iterations,
        seed,
        confidence,
        max_trials,
        threshold_quantile,
        scores,
        refine,
        sprt,
        local_optimization,
        parallax_gate,
    }
    .to_core(xs[0].len())?;
    let e = py
        .detach(|| est::estimate_essential(&xs[0], &xs[1], &ki, &kj, &method, &opts))
        .or_py()?;
    matrix_result(py, e)
}

/// Trifocal tensor `T` (3, 3, 3) based in view i from pixel triples `(n, 2)`, unit Frobenius
/// norm, `T[a][b][c] = (−1)^a det[P_i without row a; row b of P_j; row c of P_k]` for the
/// cameras `info["cameras"]` (3, 3, 4) that reproduce it.
///
/// Methods: `"linear"` (normalized, ≥ 7 triples, constraints not enforced), `"algebraic"`
/// (consistent, algebraic error), `"optimal"` (consistent gold standard), `"robust"` (LO-MSAC,
/// then the optimal estimator with the total-distribution kernel on the search's inliers and on
/// the triples consistent with both robust two-view geometries, the lower truncated cost
/// winning).
#[pyfunction]
#[pyo3(signature = (xi, xj, xk, method="linear", *, sigma=1.0, optimal="direct", loss="squared", loss_scale=1.0, max_iterations=100, seed=0, confidence=0.999, max_trials=10000, threshold_quantile=0.99, scores=None, refine=true, sprt=true, local_optimization=true, parallax_gate=true))]
#[allow(clippy::too_many_arguments)]
pub fn estimate_trifocal<'py>(
    py: Python<'py>,
    xi: ArrayIn<'py>,
    xj: ArrayIn<'py>,
    xk: ArrayIn<'py>,
    method: &str,
    sigma: f64,
    optimal: &'py str,
    loss: &'py str,
    loss_scale: f64,
    max_iterations: usize,
    seed: u64,
    confidence: f64,
    max_trials: usize,
    threshold_quantile: f64,
    scores: Option<ArrayIn<'py>>,
    refine: bool,
    sprt: bool,
    local_optimization: bool,
    parallax_gate: bool,
) -> PyResult<(Arr<'py>, Bound<'py, PyDict>)> {
    let method = check_method(method, &["linear", "algebraic", "optimal", "robust"])?;
    let xs = point_lists(&[("xi", &xi), ("xj", &xj), ("xk", &xk)])?;
    let opts = PyOptions {
        sigma,
        optimal,
        loss,
        loss_scale,
        max_iterations,
        seed,
        confidence,
        max_trials,
        threshold_quantile,
        scores,
        refine,
        sprt,
        local_optimization,
        parallax_gate,
    }
    .to_core(xs[0].len())?;
    let e = py
        .detach(|| est::estimate_trifocal(&xs[0], &xs[1], &xs[2], &method, &opts))
        .or_py()?;
    Ok((
        array(py, &[3, 3, 3], e.model.to_array().to_vec()),
        info_dict(py, &e.info)?,
    ))
}

/// Quadrifocal tensor `Q` (3, 3, 3, 3) from ≥ 6 pixel quadruples (method `"linear"`, the only
/// one): normalized linear estimate, unit Frobenius norm, internal constraints not enforced.
/// `Q[a][b][c][d] = det[row a of P1; row b of P2; row c of P3; row d of P4]` up to scale for
/// the cameras `info["cameras"]` (4, 3, 4) recovered from it (absent with a warning when
/// recovery fails).
#[pyfunction]
#[pyo3(signature = (x1, x2, x3, x4, method="linear", *, sigma=1.0))]
pub fn estimate_quadrifocal<'py>(
    py: Python<'py>,
    x1: ArrayIn<'py>,
    x2: ArrayIn<'py>,
    x3: ArrayIn<'py>,
    x4: ArrayIn<'py>,
    method: &str,
    sigma: f64,
) -> PyResult<(Arr<'py>, Bound<'py, PyDict>)> {
    let method = check_method(method, &["linear"])?;
    if !(sigma.is_finite() && sigma > 0.0) {
        return Err(PyValueError::new_err(format!(
            "sigma: the noise level must be finite and > 0, got {sigma}"
        )));
    }
    let xs = point_lists(&[("x1", &x1), ("x2", &x2), ("x3", &x3), ("x4", &x4)])?;
    let opts = EstimateOptions {
        sigma_px: sigma,
        ..EstimateOptions::default()
    };
    let e = py
        .detach(|| est::estimate_quadrifocal([&xs[0], &xs[1], &xs[2], &xs[3]], &method, &opts))
        .or_py()?;
    Ok((
        array(py, &[3, 3, 3, 3], e.model.q.to_vec()),
        info_dict(py, &e.info)?,
    ))
}

/// A batch of B two-view problems with n correspondences each.
struct PairBatch {
    xi: Vec<Vec<Vec2>>,
    xj: Vec<Vec<Vec2>>,
    n: usize,
}

/// `(B, n, 2)` stacks of pixel points, both of the same shape, as per-pair point lists.
fn point_stacks(xis: &ArrayIn<'_>, xjs: &ArrayIn<'_>) -> PyResult<PairBatch> {
    let (si, di) = read("xis", xis, &[None, None, Some(2)], false)?;
    let (sj, dj) = read("xjs", xjs, &[None, None, Some(2)], false)?;
    if si != sj {
        return Err(PyValueError::new_err(format!(
            "xjs: expected shape {si:?} like xis, got {sj:?}"
        )));
    }
    let n = si[1];
    let split = |d: &[f64]| -> Vec<Vec<Vec2>> {
        if n == 0 {
            return vec![Vec::new(); si[0]];
        }
        d.chunks(2 * n)
            .map(|pair| pair.chunks(2).map(|c| Vec2::new(c[0], c[1])).collect())
            .collect()
    };
    Ok(PairBatch {
        xi: split(&di),
        xj: split(&dj),
        n,
    })
}

type TwoViewEstimator =
    fn(&[Vec2], &[Vec2], &str, &EstimateOptions) -> mvg_core::Result<Estimate<Mat3>>;

/// Run one two-view estimator on every pair of a batch, in parallel, and pack the results.
///
/// Each pair runs exactly as a single call with the same options would (same seed), and the
/// results are collected in pair order, so the output does not depend on the thread count.
/// A failing pair yields NaN entries, `ok = False` and its message in `errors`.
fn run_batch<'py>(
    py: Python<'py>,
    estimator: TwoViewEstimator,
    xis: &ArrayIn<'py>,
    xjs: &ArrayIn<'py>,
    method: &str,
    options: PyOptions<'py>,
) -> PyResult<(Arr<'py>, Bound<'py, PyDict>)> {
    let PairBatch { xi, xj, n } = point_stacks(xis, xjs)?;
    let opts = options.to_core(n)?;
    let results: Vec<mvg_core::Result<Estimate<Mat3>>> = py.detach(|| {
        xi.par_iter()
            .zip(xj.par_iter())
            .map(|(a, b)| estimator(a, b, method, &opts))
            .collect()
    });
    let b = results.len();
    let robust = method == "robust";
    let mut models = Vec::with_capacity(9 * b);
    let (mut cost, mut rms) = (Vec::with_capacity(b), Vec::with_capacity(b));
    let mut iterations = Vec::with_capacity(b);
    let mut ok = Vec::with_capacity(b);
    let mut inliers = Vec::with_capacity(if robust { b * n } else { 0 });
    let mut inlier_count = Vec::with_capacity(b);
    let errors = PyList::empty(py);
    for r in &results {
        match r {
            Ok(e) => {
                models.extend(rows(&e.model));
                cost.push(e.info.cost);
                rms.push(e.info.rms_px);
                iterations.push(e.info.iterations as i64);
                ok.push(true);
                if robust {
                    let mask = e.info.inliers.clone().unwrap_or_else(|| vec![false; n]);
                    inlier_count.push(mask.iter().filter(|v| **v).count() as i64);
                    inliers.extend(mask);
                }
                errors.append(py.None())?;
            }
            Err(err) => {
                models.extend([f64::NAN; 9]);
                cost.push(f64::NAN);
                rms.push(f64::NAN);
                iterations.push(0);
                ok.push(false);
                if robust {
                    inlier_count.push(0);
                    inliers.extend(std::iter::repeat_n(false, n));
                }
                errors.append(err.to_string())?;
            }
        }
    }
    let d = PyDict::new(py);
    d.set_item("method", method)?;
    d.set_item("cost", array(py, &[b], cost))?;
    d.set_item("rms_px", array(py, &[b], rms))?;
    d.set_item("iterations", int_array(py, iterations))?;
    d.set_item("ok", bool_array(py, &[b], ok))?;
    d.set_item("errors", errors)?;
    if robust {
        d.set_item("inliers", bool_array(py, &[b, n], inliers))?;
        d.set_item("inlier_count", int_array(py, inlier_count))?;
    }
    Ok((array(py, &[b, 3, 3], models), d))
}

/// Fundamental matrices `Fs` (B, 3, 3) of B pairs `xis`, `xjs` (B, n, 2), computed in
/// parallel with the GIL released; each equals `estimate_fundamental(xis[b], xjs[b], …)`.
///
/// `info`: `method`, `cost`, `rms_px` (B,), `iterations` (B,) int, `ok` (B,) bool, `errors`
/// (list of str or None); for `"robust"` also `inliers` (B, n) bool and `inlier_count` (B,).
/// A failing pair does not fail the batch: its `F` is NaN. Bad arguments raise `ValueError`.
#[pyfunction]
#[pyo3(signature = (xis, xjs, method="8point", *, sigma=1.0, optimal="direct", loss="squared", loss_scale=1.0, max_iterations=100, seed=0, confidence=0.999, max_trials=10000, threshold_quantile=0.99, scores=None, refine=true, sprt=true, local_optimization=true, parallax_gate=true))]
#[allow(clippy::too_many_arguments)]
pub fn estimate_fundamental_batch<'py>(
    py: Python<'py>,
    xis: ArrayIn<'py>,
    xjs: ArrayIn<'py>,
    method: &str,
    sigma: f64,
    optimal: &'py str,
    loss: &'py str,
    loss_scale: f64,
    max_iterations: usize,
    seed: u64,
    confidence: f64,
    max_trials: usize,
    threshold_quantile: f64,
    scores: Option<ArrayIn<'py>>,
    refine: bool,
    sprt: bool,
    local_optimization: bool,
    parallax_gate: bool,
) -> PyResult<(Arr<'py>, Bound<'py, PyDict>)> {
    let method = check_method(method, FUNDAMENTAL_METHODS)?;
    let options = PyOptions {
        sigma,
        optimal,
        loss,
        loss_scale,
        max_iterations,
        seed,
        confidence,
        max_trials,
        threshold_quantile,
        scores,
        refine,
        sprt,
        local_optimization,
        parallax_gate,
    };
    run_batch(py, est::estimate_fundamental, &xis, &xjs, &method, options)
}

/// Homographies `Hs` (B, 3, 3) of B pairs `xis`, `xjs` (B, n, 2), in parallel with the GIL
/// released; each equals `estimate_homography(xis[b], xjs[b], …)`. `info` as for
/// [`estimate_fundamental_batch`].
#[pyfunction]
#[pyo3(signature = (xis, xjs, method="dlt", *, sigma=1.0, optimal="direct", loss="squared", loss_scale=1.0, max_iterations=100, seed=0, confidence=0.999, max_trials=10000, threshold_quantile=0.99, scores=None, refine=true, sprt=true, local_optimization=true, parallax_gate=true))]
#[allow(clippy::too_many_arguments)]
pub fn estimate_homography_batch<'py>(
    py: Python<'py>,
    xis: ArrayIn<'py>,
    xjs: ArrayIn<'py>,
    method: &str,
    sigma: f64,
    optimal: &'py str,
    loss: &'py str,
    loss_scale: f64,
    max_iterations: usize,
    seed: u64,
    confidence: f64,
    max_trials: usize,
    threshold_quantile: f64,
    scores: Option<ArrayIn<'py>>,
    refine: bool,
    sprt: bool,
    local_optimization: bool,
    parallax_gate: bool,
) -> PyResult<(Arr<'py>, Bound<'py, PyDict>)> {
    let method = check_method(method, HOMOGRAPHY_METHODS)?;
    let options = PyOptions {
        sigma,
        optimal,
        loss,
        loss_scale,
        max_iterations,
        seed,
        confidence,
        max_trials,
        threshold_quantile,
        scores,
        refine,
        sprt,
        local_optimization,
        parallax_gate,
    };
    run_batch(py, est::estimate_homography, &xis, &xjs, &method, options)
}
