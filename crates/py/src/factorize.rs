//! `mvg.factorize`: projective factorization of complete tracks.

use crate::cameras::tracks_from;
use crate::convert::{array, rows, Arr, ArrayIn, OrPy};
use mvg_core::factorize::{factorize_tracks, FactorizeInfo, FactorizeNames, FactorizeOptions};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// `None` for a non-finite figure (σ4/σ5 is `+∞` when `σ5 = 0`).
fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

fn info_dict<'py>(py: Python<'py>, i: &FactorizeInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("views", i.views)?;
    d.set_item("points", i.points)?;
    d.set_item("standardization", i.standardization)?;
    d.set_item("start", i.start)?;
    d.set_item("chain", i.chain)?;
    d.set_item("links", PyList::new(py, &i.links)?)?;
    d.set_item("tree_height", i.tree_height)?;
    d.set_item("joint_links", i.joint_links)?;
    d.set_item("ill_conditioned_transfers", i.ill_conditioned_transfers)?;
    d.set_item("balancing", i.balancing)?;
    let b = PyDict::new(py);
    b.set_item("sweeps", i.balance.sweeps)?;
    b.set_item("last_change", i.balance.last_change)?;
    b.set_item("converged", i.balance.converged)?;
    d.set_item("balance", b)?;
    d.set_item("rank4_method", i.rank4_method)?;
    d.set_item(
        "singular_values",
        array(py, &[i.singular_values.len()], i.singular_values.clone()),
    )?;
    d.set_item("conditioning", finite(i.conditioning))?;
    d.set_item("rank_gap", finite(i.rank_gap))?;
    d.set_item("relative_residual", i.relative_residual)?;
    d.set_item("factorizations", i.factorizations)?;
    d.set_item(
        "history_px",
        array(py, &[i.history_px.len()], i.history_px.clone()),
    )?;
    d.set_item("mean_error_px", i.mean_error_px)?;
    d.set_item("normalized_cost_px", i.normalized_cost_px)?;
    d.set_item("rms_point_px", i.rms_point_px)?;
    d.set_item("negative_depths", i.negative_depths)?;
    d.set_item("warnings", PyList::new(py, &i.warnings)?)?;
    Ok(d)
}

/// Projective factorization (Sturm–Triggs) of complete tracks `x (m, n, 2)` in pixels.
///
/// Returns `(P, X, info)`: cameras `P (m, 3, 4)` (unit Frobenius norm) and points `X (n, 4)`
/// (unit norm) with `λ (u, v, 1)ᵀ = P_i X_p` in the input's pixel frame, up to a 4×4
/// homography, oriented so that most projective depths are positive; `info` holds the
/// diagnostics (`depths (m, n)`, `singular_values`, `conditioning` σ1/σ4, `rank_gap` σ4/σ5,
/// `mean_error_px`, `normalized_cost_px`, `history_px`, `warnings`, …).
///
/// Options: `standardization` ("hartley", "unit_box", "none"), `chain` ("serial",
/// "parallel" from view `key`, "tree": a maximum-quality spanning tree of the view pairs),
/// `pair_method` of each chained F ("8point", "optimal", "robust"; `sigma`, `seed` for the
/// latter two), `joint` (re-solve the depths from all candidate pairs with scale-consistent
/// links), `start` ("chain" or "affine": λ = 1, no F),
/// `balancing` ("measurement" of W, "depths", "none"), `rank4` ("auto", "svd", "subspace"),
/// `iterations` of depth re-estimation after the first factorization and their relative
/// `tolerance`. A track missing in some view raises `ValueError`; degenerate data (W of rank
/// below 4, a failed pair) raise `mvg.DegenerateError`.
#[pyfunction]
#[pyo3(signature = (x, *, standardization="hartley", chain="serial", key=0, pair_method="8point", joint=false, sigma=1.0, seed=0, start="chain", balancing="measurement", rank4="auto", iterations=0, tolerance=1e-6))]
#[allow(clippy::too_many_arguments)]
pub fn factorize<'py>(
    py: Python<'py>,
    x: ArrayIn<'py>,
    standardization: &str,
    chain: &str,
    key: usize,
    pair_method: &str,
    joint: bool,
    sigma: f64,
    seed: u64,
    start: &str,
    balancing: &str,
    rank4: &str,
    iterations: usize,
    tolerance: f64,
) -> PyResult<(Arr<'py>, Arr<'py>, Bound<'py, PyDict>)> {
    let tracks = tracks_from("x", &x)?;
    let mut opts = FactorizeOptions {
        joint,
        sigma_px: sigma,
        seed,
        iterations,
        tolerance,
        ..FactorizeOptions::default()
    };
    FactorizeNames {
        standardization,
        chain,
        key,
        start,
        balancing,
        rank4,
        pair: pair_method,
    }
    .resolve(&mut opts)
    .or_py()?;
    let f = py.detach(|| factorize_tracks(&tracks, &opts)).or_py()?;
    let (m, n) = (f.cameras.len(), f.points.len());
    let p: Vec<f64> = f.cameras.iter().flat_map(rows).collect();
    let xs: Vec<f64> = f.points.iter().flat_map(|v| v.iter().copied()).collect();
    let info = info_dict(py, &f.info)?;
    info.set_item("depths", array(py, &[m, n], rows(&f.depths)))?;
    Ok((array(py, &[m, 3, 4], p), array(py, &[n, 4], xs), info))
}
