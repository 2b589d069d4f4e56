//! Python bindings of mvg: thin wrappers over the core crate, numpy arrays in and out.
//!
//! Errors: unusable input raises `ValueError`; degenerate data or a failed method raises
//! `mvg.DegenerateError` (a `RuntimeError`).

mod cameras;
mod convert;
mod tensors;

use pyo3::prelude::*;

/// mvg — multi-view geometry: matching tensors, projective reconstruction, autocalibration.
#[pymodule]
fn mvg(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("DegenerateError", m.py().get_type::<convert::DegenerateError>())?;
    m.add_function(wrap_pyfunction!(tensors::fundamental_from_cameras, m)?)?;
    m.add_function(wrap_pyfunction!(tensors::trifocal_from_cameras, m)?)?;
    m.add_function(wrap_pyfunction!(tensors::quadrifocal_from_cameras, m)?)?;
    m.add_function(wrap_pyfunction!(tensors::epipole, m)?)?;
    m.add_function(wrap_pyfunction!(tensors::homography_from_cameras, m)?)?;
    m.add_function(wrap_pyfunction!(tensors::transfer_point, m)?)?;
    m.add_function(wrap_pyfunction!(cameras::camera_center, m)?)?;
    m.add_function(wrap_pyfunction!(cameras::decompose_camera, m)?)?;
    m.add_function(wrap_pyfunction!(cameras::compose_camera, m)?)?;
    m.add_function(wrap_pyfunction!(cameras::standardizing_transform, m)?)?;
    m.add_function(wrap_pyfunction!(cameras::triangulate, m)?)?;
    m.add_function(wrap_pyfunction!(cameras::resect, m)?)?;
    Ok(())
}
