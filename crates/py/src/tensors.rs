//! Matching tensors from cameras.

use crate::convert::{array, mat34, out_mat3, out_vec, rows, vec4, Arr, ArrayIn};
use mvg_core::tensor;
use pyo3::prelude::*;

/// Fundamental matrix `F_ji` from cameras `P_i`, `P_j`: `x_jᵀ F x_i = 0`.
///
/// `F[b][a] = (−1)^(a+b) det[P_i without row a; P_j without row b]`, equal to
/// `[e_i^j]× P_j P_i⁺` with the scale included.
#[pyfunction]
#[pyo3(name = "fundamental_from_cameras")]
pub fn fundamental_from_cameras<'py>(
    py: Python<'py>,
    pi: ArrayIn<'py>,
    pj: ArrayIn<'py>,
) -> PyResult<Arr<'py>> {
    Ok(out_mat3(
        py,
        &tensor::fundamental_from_cameras(&mat34("Pi", &pi)?, &mat34("Pj", &pj)?),
    ))
}

/// Trifocal tensor `T[a][b][c] = (−1)^a det[P_i without row a; row b of P_j; row c of P_k]`,
/// shape (3, 3, 3), based in view i.
#[pyfunction]
pub fn trifocal_from_cameras<'py>(
    py: Python<'py>,
    pi: ArrayIn<'py>,
    pj: ArrayIn<'py>,
    pk: ArrayIn<'py>,
) -> PyResult<Arr<'py>> {
    let t =
        tensor::trifocal_from_cameras(&mat34("Pi", &pi)?, &mat34("Pj", &pj)?, &mat34("Pk", &pk)?);
    Ok(array(py, &[3, 3, 3], t.to_array().to_vec()))
}

/// Quadrifocal tensor `Q[a][b][c][d] = det[row a of P1; row b of P2; row c of P3; row d of P4]`,
/// shape (3, 3, 3, 3).
#[pyfunction]
pub fn quadrifocal_from_cameras<'py>(
    py: Python<'py>,
    p1: ArrayIn<'py>,
    p2: ArrayIn<'py>,
    p3: ArrayIn<'py>,
    p4: ArrayIn<'py>,
) -> PyResult<Arr<'py>> {
    let q = tensor::quadrifocal_from_cameras(
        &mat34("P1", &p1)?,
        &mat34("P2", &p2)?,
        &mat34("P3", &p3)?,
        &mat34("P4", &p4)?,
    );
    Ok(array(py, &[3, 3, 3, 3], q.q.to_vec()))
}

/// Epipole `e_i^j = P_j C_i`: the image of the centre of camera i in camera j.
#[pyfunction]
pub fn epipole<'py>(py: Python<'py>, pi: ArrayIn<'py>, pj: ArrayIn<'py>) -> PyResult<Arr<'py>> {
    Ok(out_vec(
        py,
        tensor::epipole(&mat34("Pi", &pi)?, &mat34("Pj", &pj)?).as_slice(),
    ))
}

/// Homography `x_j ≃ H x_i` induced by the world plane `plane · X = 0`.
#[pyfunction]
pub fn homography_from_cameras<'py>(
    py: Python<'py>,
    pi: ArrayIn<'py>,
    pj: ArrayIn<'py>,
    plane: ArrayIn<'py>,
) -> PyResult<Arr<'py>> {
    Ok(out_mat3(
        py,
        &tensor::homography_from_cameras(
            &mat34("Pi", &pi)?,
            &mat34("Pj", &pj)?,
            &vec4("plane", &plane)?,
        ),
    ))
}

/// Transfer a point pair `(x_i, x_j)` (homogeneous 3-vectors) into view k through a trifocal
/// tensor based in view i. Returns the homogeneous point in view k.
#[pyfunction]
pub fn transfer_point<'py>(
    py: Python<'py>,
    t: ArrayIn<'py>,
    xi: ArrayIn<'py>,
    xj: ArrayIn<'py>,
) -> PyResult<Arr<'py>> {
    let (_, d) = crate::convert::read("T", &t, &[Some(3), Some(3), Some(3)], false)?;
    let arr: [f64; 27] = d.try_into().expect("27 entries");
    let tt = tensor::Trifocal::from_array(&arr);
    let xi = crate::convert::vec3("xi", &xi)?;
    let xj = crate::convert::vec3("xj", &xj)?;
    let x = tt.transfer_point(&xi, &xj).ok_or_else(|| {
        crate::convert::DegenerateError::new_err(
            "transfer undefined: x_i is an epipole or the points do not match; move the point off the epipole",
        )
    })?;
    Ok(out_vec(py, &rows(&x)))
}
