//! Python bindings of mvg: thin wrappers over the core crate, numpy arrays in and out.
//!
//! Errors: unusable input raises `ValueError`; degenerate data or a failed method raises
//! `mvg.DegenerateError` (a `RuntimeError`).

mod bundle;
mod cameras;
mod convert;
mod estimate;
mod factorize;
mod io;
mod metrics;
mod recon;
mod synth;
mod tensor_tools;
mod tensors;

use pyo3::prelude::*;

// The library's large working arrays (a few MB per factorization) are allocated and freed on
// every call. The system allocator hands such blocks back to the kernel and faults them in
// again, zeroed, on the next call, which cost about a tenth of a factorization; mimalloc keeps
// them for reuse.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// mvg — multi-view geometry: matching tensors, projective reconstruction, autocalibration.
#[pymodule]
fn mvg(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add(
        "DegenerateError",
        m.py().get_type::<convert::DegenerateError>(),
    )?;
    m.add_class::<recon::PyReconstruction>()?;
    m.add_function(wrap_pyfunction!(io::load_tracks, m)?)?;
    m.add_function(wrap_pyfunction!(io::save_tracks, m)?)?;
    m.add_function(wrap_pyfunction!(io::load_lines, m)?)?;
    m.add_function(wrap_pyfunction!(io::detect_track_format, m)?)?;
    m.add_function(wrap_pyfunction!(tensors::fundamental_from_cameras, m)?)?;
    m.add_function(wrap_pyfunction!(tensors::trifocal_from_cameras, m)?)?;
    m.add_function(wrap_pyfunction!(tensors::quadrifocal_from_cameras, m)?)?;
    m.add_function(wrap_pyfunction!(tensors::epipole, m)?)?;
    m.add_function(wrap_pyfunction!(tensors::homography_from_cameras, m)?)?;
    m.add_function(wrap_pyfunction!(tensors::transfer_point, m)?)?;
    m.add_function(wrap_pyfunction!(tensor_tools::py_cameras_from_trifocal, m)?)?;
    m.add_function(wrap_pyfunction!(
        tensor_tools::py_cameras_from_quadrifocal,
        m
    )?)?;
    m.add_function(wrap_pyfunction!(tensor_tools::transfer_line, m)?)?;
    m.add_function(wrap_pyfunction!(tensor_tools::py_decompose_essential, m)?)?;
    m.add_function(wrap_pyfunction!(tensor_tools::update_fundamental, m)?)?;
    m.add_function(wrap_pyfunction!(cameras::camera_center, m)?)?;
    m.add_function(wrap_pyfunction!(cameras::decompose_camera, m)?)?;
    m.add_function(wrap_pyfunction!(cameras::compose_camera, m)?)?;
    m.add_function(wrap_pyfunction!(cameras::standardizing_transform, m)?)?;
    m.add_function(wrap_pyfunction!(cameras::triangulate, m)?)?;
    m.add_function(wrap_pyfunction!(cameras::resect, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::reprojection_stats, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::normalized_cost, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::rms_point, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::align_similarity, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::align_projective, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::compare_to_truth, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::ml_residual_floor, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::projective_dof, m)?)?;
    m.add_function(wrap_pyfunction!(synth::synth, m)?)?;
    m.add_function(wrap_pyfunction!(estimate::estimate_fundamental, m)?)?;
    m.add_function(wrap_pyfunction!(estimate::estimate_homography, m)?)?;
    m.add_function(wrap_pyfunction!(estimate::estimate_essential, m)?)?;
    m.add_function(wrap_pyfunction!(estimate::estimate_trifocal, m)?)?;
    m.add_function(wrap_pyfunction!(estimate::estimate_quadrifocal, m)?)?;
    m.add_function(wrap_pyfunction!(estimate::estimate_fundamental_batch, m)?)?;
    m.add_function(wrap_pyfunction!(estimate::estimate_homography_batch, m)?)?;
    m.add_function(wrap_pyfunction!(factorize::factorize, m)?)?;
    m.add_function(wrap_pyfunction!(bundle::bundle_adjust, m)?)?;
    m.add_function(wrap_pyfunction!(factorize::factorize_lines, m)?)?;
    Ok(())
}
