//! `mvg.bundle_adjust`: projective bundle adjustment of cameras and points against tracks.

use crate::cameras::tracks_from;
use crate::convert::{array, cameras, json_to_py, rows, Arr, ArrayIn, OrPy};
use crate::estimate::parse_loss;
use crate::metrics::{points4, stats_dict};
use mvg_core::bundle::{bundle_adjust_projective, BundleOptions};
use mvg_core::geom::Vec4;
use mvg_core::optimize::{ReducedSolver, SolverOptions};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// `reduced`: how the reduced camera system is factored (`"auto"`, `"dense"`, `"sparse"`).
fn reduced_solver(name: &str) -> PyResult<ReducedSolver> {
    match name.to_ascii_lowercase().as_str() {
        "auto" => Ok(ReducedSolver::default()),
        "dense" => Ok(ReducedSolver::Dense),
        "sparse" => Ok(ReducedSolver::Sparse),
        _ => Err(PyValueError::new_err(format!(
            "reduced: unknown solver {name:?}; use one of auto, dense, sparse"
        ))),
    }
}

/// Projective bundle adjustment: minimizes `Σ_ij ρ(‖x_ij − dehom(P_i X_j)‖² / σ²)` over the
/// cameras `P (m, 3, 4)` and homogeneous points `X (n, 4)` against the tracks `x (m, n, 2)`
/// (pixels, NaN where a track is not seen), by Levenberg–Marquardt on the reduced camera
/// system (points eliminated; dense or sparse Cholesky). The 15-dof projective gauge is fixed
/// by holding the camera of the view pair sharing the most tracks and restricting the other's
/// to 7 parameters.
///
/// Returns `(P, X, info)`: unit-norm cameras and points in the input's frame; `info` holds the
/// reprojection figures (`observations`, `normalized_cost_px = sqrt(E / 2V)`, `rms_point_px`,
/// …), `per_view_rms_px`, `iterations`, `termination`, `fixed_view`, `restricted_view` and
/// the search's `summary` (costs per iteration). `loss` is `"squared"` (the default, the
/// least-squares optimum), `"huber"` or `"cauchy"` with `loss_scale` in units of `σ`.
/// Every row of `X` must be finite and every track seen in at least two views; a view with
/// fewer than 6 observations or a search that stops unconverged raises `mvg.DegenerateError`.
#[pyfunction]
#[pyo3(signature = (P, X, x, *, loss="squared", loss_scale=1.0, sigma=1.0, max_iterations=100, reduced="auto"))]
#[allow(clippy::too_many_arguments, non_snake_case)]
pub fn bundle_adjust<'py>(
    py: Python<'py>,
    P: ArrayIn<'py>,
    X: ArrayIn<'py>,
    x: ArrayIn<'py>,
    loss: &str,
    loss_scale: f64,
    sigma: f64,
    max_iterations: usize,
    reduced: &str,
) -> PyResult<(Arr<'py>, Arr<'py>, Bound<'py, PyDict>)> {
    let cams = cameras("P", &P)?;
    let tracks = tracks_from("x", &x)?;
    let (m, n) = (tracks.views(), tracks.tracks());
    if cams.len() != m {
        return Err(PyValueError::new_err(format!(
            "P: {} cameras for tracks of {m} views",
            cams.len()
        )));
    }
    let points: Vec<Vec4> = points4("X", &X)?
        .into_iter()
        .enumerate()
        .map(|(j, p)| {
            p.ok_or_else(|| {
                PyValueError::new_err(format!("X: row {j} is NaN; every track needs a point"))
            })
        })
        .collect::<PyResult<_>>()?;
    if points.len() != n {
        return Err(PyValueError::new_err(format!(
            "X: {} points for {n} tracks",
            points.len()
        )));
    }
    let defaults = SolverOptions::default();
    let opts = BundleOptions {
        solver: SolverOptions {
            loss: parse_loss(loss, loss_scale)?,
            max_iterations,
            ..defaults
        },
        sigma,
        reduced: reduced_solver(reduced)?,
    };
    let (rec, report) = py
        .detach(|| bundle_adjust_projective(&cams, &points, &tracks, &opts))
        .or_py()?;
    let p: Vec<f64> = rec
        .cameras
        .iter()
        .flatten()
        .flat_map(|c| rows(&c.p))
        .collect();
    let xs: Vec<f64> = rec
        .points
        .iter()
        .flatten()
        .flat_map(|v| v.iter().copied())
        .collect();
    let info = stats_dict(py, &report.stats)?;
    info.set_item("per_view_rms_px", array(py, &[m], report.per_view_rms_px))?;
    info.set_item("iterations", report.optimizer.iterations)?;
    info.set_item("termination", report.optimizer.termination.as_str())?;
    info.set_item("fixed_view", report.fixed_view)?;
    info.set_item("restricted_view", report.restricted_view)?;
    let summary = serde_json::to_value(&report.optimizer)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    info.set_item("summary", json_to_py(py, &summary)?)?;
    Ok((array(py, &[m, 3, 4], p), array(py, &[n, 4], xs), info))
}
