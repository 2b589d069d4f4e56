//! Cameras and decompositions from estimated tensors, line transfer, and the differential
//! (tracking) update of F.

use crate::convert::{array, mat3, out_mat3, out_vec, read, to_py, vec3, ArrayIn};
use crate::estimate::points2;
use mvg_core::estimate::essential::decompose_essential;
use mvg_core::estimate::fundamental::fundamental_update;
use mvg_core::estimate::quadrifocal::cameras_from_quadrifocal;
use mvg_core::estimate::trifocal::cameras_from_trifocal;
use mvg_core::geom::Mat34;
use mvg_core::tensor::{Quadrifocal, Trifocal};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::convert::Arr;

fn trifocal_arg(t: &ArrayIn<'_>) -> PyResult<Trifocal> {
    let (_, d) = read("T", t, &[Some(3), Some(3), Some(3)], false)?;
    let arr: [f64; 27] = d.try_into().expect("27 entries");
    Ok(Trifocal::from_array(&arr))
}

fn camera_stack<'py>(py: Python<'py>, cams: &[Mat34]) -> Arr<'py> {
    let mut data = Vec::with_capacity(12 * cams.len());
    for p in cams {
        for r in 0..3 {
            for c in 0..4 {
                data.push(p[(r, c)]);
            }
        }
    }
    array(py, &[cams.len(), 3, 4], data)
}

/// Cameras `(3, 3, 4)` with `P_i = [I | 0]` whose trifocal tensor (based in view i) equals `T`
/// (exactly for a consistent tensor; its projection onto consistent tensors with the same
/// epipoles otherwise).
#[pyfunction]
#[pyo3(name = "cameras_from_trifocal")]
pub fn py_cameras_from_trifocal<'py>(py: Python<'py>, t: ArrayIn<'py>) -> PyResult<Arr<'py>> {
    let cams = cameras_from_trifocal(&trifocal_arg(&t)?).map_err(to_py)?;
    Ok(camera_stack(py, &cams))
}

/// Four cameras `(4, 3, 4)` consistent with the quadrifocal tensor `Q` (up to a world
/// homography).
#[pyfunction]
#[pyo3(name = "cameras_from_quadrifocal")]
pub fn py_cameras_from_quadrifocal<'py>(py: Python<'py>, q: ArrayIn<'py>) -> PyResult<Arr<'py>> {
    let (_, d) = read("Q", &q, &[Some(3), Some(3), Some(3), Some(3)], false)?;
    let arr: [f64; 81] = d.try_into().expect("81 entries");
    let cams = cameras_from_quadrifocal(&Quadrifocal { q: arr }).map_err(to_py)?;
    Ok(camera_stack(py, &cams))
}

/// Line transfer through a trifocal tensor based in view i: `l_i ≃ T(·, l_j, l_k)`.
#[pyfunction]
pub fn transfer_line<'py>(
    py: Python<'py>,
    t: ArrayIn<'py>,
    lj: ArrayIn<'py>,
    lk: ArrayIn<'py>,
) -> PyResult<Arr<'py>> {
    let l = trifocal_arg(&t)?.transfer_line(&vec3("lj", &lj)?, &vec3("lk", &lk)?);
    Ok(out_vec(py, l.as_slice()))
}

/// The four relative poses `(R, t)` with `[t]× R ∝ E` (`X_j = R X_i + t`, `‖t‖ = 1`,
/// `det R = +1`), as a list of tuples; choose among them by cheirality
/// (`mvg.estimate_essential` does).
#[pyfunction]
#[pyo3(name = "decompose_essential")]
pub fn py_decompose_essential<'py>(
    py: Python<'py>,
    e: ArrayIn<'py>,
) -> PyResult<Bound<'py, PyList>> {
    let e = mat3("E", &e)?;
    let sv = e.singular_values();
    let poses = decompose_essential(&e);
    let rank_deficient = {
        let mut v: Vec<f64> = sv.iter().copied().collect();
        v.sort_by(|a, b| b.total_cmp(a));
        v[0].is_nan() || v[0] <= 0.0 || v[1] <= 1e-9 * v[0]
    };
    if rank_deficient || poses.iter().any(|p| p.r.iter().any(|v| !v.is_finite())) {
        return Err(crate::convert::DegenerateError::new_err(
            "E has rank < 2 and no decomposition; estimate it from correspondences with parallax",
        ));
    }
    let items: Vec<Bound<'py, PyTuple>> = poses
        .iter()
        .map(|p| {
            PyTuple::new(
                py,
                [
                    out_mat3(py, &p.r).into_any(),
                    out_vec(py, p.t.as_slice()).into_any(),
                ],
            )
        })
        .collect::<PyResult<_>>()?;
    PyList::new(py, items)
}

/// One differential (tracking) update of a previous F from correspondences of the new pair:
/// one SQP step of the optimal estimator (Sampson residuals linearized at `F`, linearized
/// `det F = 0`, scale gauge). Returns `(F, info)` with `info["det_residual"]` (|det| of the
/// unit-norm update in standardized coordinates) and `info["sampson_cost"]` (χ²).
#[pyfunction]
#[pyo3(signature = (f, xi, xj, *, sigma=1.0))]
pub fn update_fundamental<'py>(
    py: Python<'py>,
    f: ArrayIn<'py>,
    xi: ArrayIn<'py>,
    xj: ArrayIn<'py>,
    sigma: f64,
) -> PyResult<(Arr<'py>, Bound<'py, PyDict>)> {
    let f = mat3("F", &f)?;
    let a = points2("xi", &xi)?;
    let b = points2("xj", &xj)?;
    let up = py
        .detach(|| fundamental_update(&f, &a, &b, sigma))
        .map_err(to_py)?;
    let info = PyDict::new(py);
    info.set_item("det_residual", up.det_residual)?;
    info.set_item("sampson_cost", up.sampson_cost)?;
    Ok((out_mat3(py, &up.f), info))
}
