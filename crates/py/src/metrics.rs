//! Reprojection figures, alignment to ground truth, statistical floors.

use crate::cameras::tracks_from;
use crate::convert::{optional_cameras, out_mat3, out_mat4, out_vec, read, ArrayIn, OrPy};
use mvg_core::geom::Vec4;
use mvg_core::metrics::{self, Alignment};
use nalgebra::Vector3;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::Arr;

/// Homogeneous points `(n, 4)`; a row of NaN is an unreconstructed track.
pub(crate) fn points4(name: &str, x: &ArrayIn<'_>) -> PyResult<Vec<Option<Vec4>>> {
    let (_, d) = read(name, x, &[None, Some(4)], true)?;
    d.chunks(4)
        .enumerate()
        .map(|(j, c)| match (c.iter().all(|v| v.is_nan()), c.iter().any(|v| v.is_nan())) {
            (true, _) => Ok(None),
            (false, false) => Ok(Some(Vec4::new(c[0], c[1], c[2], c[3]))),
            _ => Err(PyValueError::new_err(format!("{name}: row {j} is partly NaN (a whole NaN row marks an unreconstructed track)"))),
        })
        .collect()
}

fn points3(name: &str, x: &ArrayIn<'_>) -> PyResult<Vec<Vector3<f64>>> {
    let (_, d) = read(name, x, &[None, Some(3)], false)?;
    Ok(d.chunks(3)
        .map(|c| Vector3::new(c[0], c[1], c[2]))
        .collect())
}

pub(crate) fn stats_dict<'py>(
    py: Python<'py>,
    s: &metrics::ReprojectionStats,
) -> PyResult<Bound<'py, PyDict>> {
    // The same names as the reconstruction file's stats (`ReprojectionStats::to_stats`).
    let d = PyDict::new(py);
    for (k, v) in s.to_stats() {
        match v.as_u64() {
            Some(n) => d.set_item(k, n)?,
            None => d.set_item(k, v.as_f64())?,
        }
    }
    Ok(d)
}

/// The figures of cameras `P`, points `X` and tracks `x` (see [`reprojection_stats`]).
fn figures(
    p: &ArrayIn<'_>,
    x3d: &ArrayIn<'_>,
    x: &ArrayIn<'_>,
) -> PyResult<metrics::ReprojectionStats> {
    let cams = optional_cameras("P", p)?;
    let pts = points4("X", x3d)?;
    let tracks = tracks_from("x", x)?;
    metrics::reprojection_stats_of(&cams, &pts, &tracks).or_py()
}

/// Reprojection figures of cameras `P (m, 3, 4)` (NaN blocks = not reconstructed) and points
/// `X (n, 4)` (NaN rows = not reconstructed) against tracks `x (m, n, 2)`: a dict with
/// `observations`, `normalized_cost_px = sqrt(E / 2V)`, `rms_point_px = sqrt(E / V)`,
/// `mean_error_px`, `median_error_px`, `max_error_px`, `sum_squared_px2`, `at_infinity`.
#[pyfunction]
pub fn reprojection_stats<'py>(
    py: Python<'py>,
    p: ArrayIn<'py>,
    x3d: ArrayIn<'py>,
    x: ArrayIn<'py>,
) -> PyResult<Bound<'py, PyDict>> {
    stats_dict(py, &figures(&p, &x3d, &x)?)
}

/// `sqrt(E / 2V)`: the per-coordinate RMS reprojection error in px (docs/conventions.md,
/// “Reprojection figures”).
#[pyfunction]
pub fn normalized_cost(p: ArrayIn<'_>, x3d: ArrayIn<'_>, x: ArrayIn<'_>) -> PyResult<f64> {
    Ok(figures(&p, &x3d, &x)?.normalized_cost_px)
}

/// `sqrt(E / V)`: the per-point Euclidean RMS reprojection error in px (√2 × normalized_cost).
#[pyfunction]
pub fn rms_point(p: ArrayIn<'_>, x3d: ArrayIn<'_>, x: ArrayIn<'_>) -> PyResult<f64> {
    Ok(figures(&p, &x3d, &x)?.rms_point_px)
}

/// Least-squares similarity `dst ≈ s R src + t` (Umeyama), `det R = +1`. Returns `(s, R, t)`.
#[pyfunction]
pub fn align_similarity<'py>(
    py: Python<'py>,
    src: ArrayIn<'py>,
    dst: ArrayIn<'py>,
) -> PyResult<(f64, Arr<'py>, Arr<'py>)> {
    let sim = metrics::align_similarity(&points3("src", &src)?, &points3("dst", &dst)?).or_py()?;
    Ok((sim.s, out_mat3(py, &sim.r), out_vec(py, sim.t.as_slice())))
}

/// Least-squares projective alignment: the 4×4 `H` with `dehom(H src) ≈ dst` in 3D distance
/// (standardized DLT, then Levenberg–Marquardt). `src (n, 4)` homogeneous, `dst (n, 3)`.
#[pyfunction]
pub fn align_projective<'py>(
    py: Python<'py>,
    src: ArrayIn<'py>,
    dst: ArrayIn<'py>,
) -> PyResult<Arr<'py>> {
    let s: Option<Vec<Vec4>> = points4("src", &src)?.into_iter().collect();
    let s = s.ok_or_else(|| PyValueError::new_err("src: NaN rows are not allowed here"))?;
    Ok(out_mat4(
        py,
        &metrics::align_projective(&s, &points3("dst", &dst)?).or_py()?,
    ))
}

/// 3D error of points `X (n, 4)` (NaN rows skipped) against true points `X_true (n, 3)` after
/// `alignment` ("projective" or "similarity"): a dict with `rms_3d`, `max_3d`, `scene_size`
/// (diameter of the centroid-centred sphere enclosing the truth), `error_3d_percent`,
/// `points_used`, `aligned_by`, `transform`.
#[pyfunction]
#[pyo3(signature = (x3d, x_true, alignment="projective"))]
pub fn compare_to_truth<'py>(
    py: Python<'py>,
    x3d: ArrayIn<'py>,
    x_true: ArrayIn<'py>,
    alignment: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let how = match alignment {
        "projective" => Alignment::Projective,
        "similarity" => Alignment::Similarity,
        other => {
            return Err(PyValueError::new_err(format!(
                "alignment: expected \"projective\" or \"similarity\", got {other:?}"
            )))
        }
    };
    let truth: Vec<_> = points3("X_true", &x_true)?.into_iter().map(Some).collect();
    let c = metrics::compare_points(&points4("X", &x3d)?, &truth, how).or_py()?;
    let d = PyDict::new(py);
    d.set_item("aligned_by", c.aligned_by.as_str())?;
    d.set_item("transform", out_mat4(py, &c.transform))?;
    d.set_item("rms_3d", c.rms_3d)?;
    d.set_item("max_3d", c.max_3d)?;
    d.set_item("scene_size", c.scene_size)?;
    d.set_item("error_3d_percent", c.error_3d_percent)?;
    d.set_item("points_used", c.points_used)?;
    Ok(d)
}

/// Maximum-likelihood residual floor `σ sqrt(1 − d/N)` for `d` essential parameters and `N`
/// measurements (Hartley–Zisserman Result 5.2).
#[pyfunction]
pub fn ml_residual_floor(sigma: f64, d: usize, n: usize) -> f64 {
    metrics::ml_residual_floor(sigma, d, n)
}

/// Essential parameters of an m-view projective reconstruction of n points: `11m + 3n − 15`.
#[pyfunction]
pub fn projective_dof(m: usize, n: usize) -> usize {
    metrics::projective_dof(m, n)
}
