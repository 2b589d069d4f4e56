//! Cameras, standardization, triangulation and resection.

use crate::convert::{
    array, cameras, mat3, mat34, out_mat3, out_mat34, out_vec, read, rows, Arr, ArrayIn, OrPy,
};
use crate::estimate::points2;
use mvg_core::camera::{self, MetricCamera};
use mvg_core::standardize;
use mvg_core::triangulate::{triangulate_tracks, TriangulateOptions};
use mvg_core::Tracks;
use nalgebra::Vector3;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Centre of a camera by cofactors, `C[k] = (−1)^k det(P without column k)`, so `P C = 0`.
#[pyfunction]
pub fn camera_center<'py>(py: Python<'py>, p: ArrayIn<'py>) -> PyResult<Arr<'py>> {
    Ok(out_vec(
        py,
        camera::camera_center(&mat34("P", &p)?).as_slice(),
    ))
}

/// Decompose `P = s K [R | t]` (RQ, `det R = +1`, `diag K > 0`, `K[2,2] = 1`).
/// Returns `(K, R, t, s)`.
#[pyfunction]
pub fn decompose_camera<'py>(
    py: Python<'py>,
    p: ArrayIn<'py>,
) -> PyResult<(Arr<'py>, Arr<'py>, Arr<'py>, f64)> {
    let (m, s) = camera::decompose(&mat34("P", &p)?).or_py()?;
    Ok((
        out_mat3(py, &m.k),
        out_mat3(py, &m.r),
        out_vec(py, m.t.as_slice()),
        s,
    ))
}

/// `P = K [R | t]`.
#[pyfunction]
pub fn compose_camera<'py>(
    py: Python<'py>,
    k: ArrayIn<'py>,
    r: ArrayIn<'py>,
    t: ArrayIn<'py>,
) -> PyResult<Arr<'py>> {
    let t = crate::convert::vec3("t", &t)?;
    let m = MetricCamera {
        k: mat3("K", &k)?,
        r: mat3("R", &r)?,
        t: Vector3::new(t.x, t.y, t.z),
    };
    Ok(out_mat34(py, &m.projection()))
}

/// Standardizing image transform `T` (3×3) of pixel points `(n, 2)`:
/// `scheme="hartley"` (centroid 0, mean distance √2) or `"unit_box"` (bounding box into [−1, 1]²).
#[pyfunction]
#[pyo3(signature = (points, scheme="hartley"))]
pub fn standardizing_transform<'py>(
    py: Python<'py>,
    points: ArrayIn<'py>,
    scheme: &str,
) -> PyResult<Arr<'py>> {
    let pts = points2("points", &points)?;
    let t = match scheme {
        "hartley" => standardize::hartley(pts),
        "unit_box" => standardize::unit_box(pts),
        other => {
            return Err(PyValueError::new_err(format!(
                "scheme: expected \"hartley\" or \"unit_box\", got {other:?}"
            )))
        }
    }
    .or_py()?;
    Ok(out_mat3(py, &t.t))
}

/// Dense tracks `(m, n, 2)` with NaN where not seen.
pub fn tracks_from(name: &str, x: &ArrayIn<'_>) -> PyResult<Tracks> {
    let (shape, d) = read(name, x, &[None, None, Some(2)], true)?;
    Tracks::from_dense(shape[0], shape[1], &d).or_py()
}

/// Linear triangulation of every track from cameras `P (m, 3, 4)` and observations
/// `x (m, n, 2)` (NaN = not seen), in coordinates standardized by one transform of all the
/// images, with two depth-reweighted passes.
///
/// Returns `(X, depths)`: `X (n, 4)` homogeneous unit-norm points with NaN rows for tracks seen
/// in fewer than two views, `depths (m, n)` with `λ x = P X` for `x = (u, v, 1)` (NaN where not
/// seen).
#[pyfunction]
pub fn triangulate<'py>(
    py: Python<'py>,
    p: ArrayIn<'py>,
    x: ArrayIn<'py>,
) -> PyResult<(Arr<'py>, Arr<'py>)> {
    let cams = cameras("P", &p)?;
    let tracks = tracks_from("x", &x)?;
    let (m, n) = (tracks.views(), tracks.tracks());
    let out = py
        .detach(|| triangulate_tracks(&cams, &tracks, &TriangulateOptions::default()))
        .or_py()?;
    let mut xs = vec![f64::NAN; 4 * n];
    let mut depths = vec![f64::NAN; m * n];
    for (j, t) in out.iter().enumerate() {
        if let Some(t) = t {
            xs[4 * j..4 * j + 4].copy_from_slice(t.x.as_slice());
            for &(i, l) in &t.depths {
                depths[i * n + j] = l;
            }
        }
    }
    Ok((array(py, &[n, 4], xs), array(py, &[m, n], depths)))
}

/// DLT resection from `n ≥ 6` non-coplanar world points `X (n, 3)` and pixels `x (n, 2)`.
/// Returns `(P, depths)` with `P` of unit Frobenius norm and positive depths for points in front.
#[pyfunction]
pub fn resect<'py>(
    py: Python<'py>,
    world: ArrayIn<'py>,
    image: ArrayIn<'py>,
) -> PyResult<(Arr<'py>, Arr<'py>)> {
    let (_, w) = read("X", &world, &[None, Some(3)], false)?;
    let w: Vec<Vector3<f64>> = w
        .chunks(3)
        .map(|c| Vector3::new(c[0], c[1], c[2]))
        .collect();
    let x = points2("x", &image)?;
    let r = mvg_core::resect::resect_dlt(&w, &x).or_py()?;
    Ok((array(py, &[3, 4], rows(&r.p)), out_vec(py, &r.depths)))
}
