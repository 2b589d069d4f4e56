//! `mvg.factorize`: projective factorization of complete tracks.

use crate::cameras::tracks_from;
use crate::convert::{array, column_major_array, read, read_layout, rows, Arr, ArrayIn, OrPy};
use mvg_core::factorize::{factorize_with_lines, FactorizeInfo, FactorizeNames, FactorizeOptions};
use mvg_core::geom::Vec2;
use mvg_core::tracks::complete_views_from_dense;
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
    d.set_item("rank4_method", i.rank4_method)?;
    d.set_item("conditioning", finite(i.conditioning))?;
    d.set_item("rank_gap", finite(i.rank_gap))?;
    d.set_item("relative_residual", i.relative_residual)?;
    d.set_item("factorizations", i.factorizations)?;
    d.set_item("best_factorization", i.best_factorization)?;
    d.set_item("stop", format!("{:?}", i.stop))?;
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
/// diagnostics (`depths (m, n)`, `conditioning` σ1/σ4, `rank_gap` σ4/σ5,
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
    // The reader of complete views checks every value (NaN and infinity, naming the entry). It
    // reads the array in place, so the interpreter stays locked meanwhile.
    let (shape, data) = read_layout("x", &x, &[None, None, Some(2)])?;
    let views = complete_views_from_dense(shape[0], shape[1], &data).or_py()?;
    drop(data);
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
    let f = py
        .detach(|| mvg_core::factorize::factorize(&views, &opts))
        .or_py()?;
    let (m, n) = (f.cameras.len(), f.points.len());
    let p: Vec<f64> = f.cameras.iter().flat_map(rows).collect();
    let xs: Vec<f64> = f.points.iter().flat_map(|v| v.iter().copied()).collect();
    let info = info_dict(py, &f.info)?;
    let mut depths = Vec::with_capacity(m * n);
    for p in 0..n {
        depths.extend_from_slice(f.depths.col_as_slice(p));
    }
    info.set_item("depths", column_major_array(py, m, n, depths))?;
    Ok((array(py, &[m, 3, 4], p), array(py, &[n, 4], xs), info))
}

/// Joint projective factorization of complete point tracks `x (m, n, 2)` and complete line
/// tracks `segments (m, L, 4)` (each row `x0, y0, x1, y1`: two pixel points of the line's
/// image segment), Triggs CVPR'96.
///
/// Returns `(P (m, 3, 4), X (n, 4), L (L, 2, 4), info)`: each 3D line as two homogeneous
/// points spanning it; `info`: `point_error_px`, `line_error_px` (mean distance of the segment
/// ends from the reprojected lines), `flagged` (list of `(line, reason)` for lines transferred
/// through a near-epipolar plane), `links`, `factorizations`, `warnings` (an iteration stopped
/// by the false-solution guard). Options as [`factorize`] (the chain start only; balancing is
/// the joint one).
#[pyfunction]
#[pyo3(signature = (x, segments, *, standardization="hartley", chain="serial", key=0, pair_method="8point", sigma=1.0, seed=0, rank4="auto", iterations=0))]
#[allow(clippy::too_many_arguments)]
pub fn factorize_lines<'py>(
    py: Python<'py>,
    x: ArrayIn<'py>,
    segments: ArrayIn<'py>,
    standardization: &str,
    chain: &str,
    key: usize,
    pair_method: &str,
    sigma: f64,
    seed: u64,
    rank4: &str,
    iterations: usize,
) -> PyResult<(Arr<'py>, Arr<'py>, Arr<'py>, Bound<'py, PyDict>)> {
    let tracks = tracks_from("x", &x)?;
    let (m, n) = (tracks.views(), tracks.tracks());
    let (shape, seg) = read("segments", &segments, &[Some(m), None, Some(4)], false)?;
    let nl = shape[1];
    let pts = tracks.complete_views().or_py()?;
    let segs: Vec<Vec<[Vec2; 2]>> = (0..m)
        .map(|i| {
            (0..nl)
                .map(|l| {
                    let s = &seg[(i * nl + l) * 4..(i * nl + l) * 4 + 4];
                    [Vec2::new(s[0], s[1]), Vec2::new(s[2], s[3])]
                })
                .collect()
        })
        .collect();
    let mut opts = FactorizeOptions {
        sigma_px: sigma,
        seed,
        iterations,
        ..FactorizeOptions::default()
    };
    FactorizeNames {
        standardization,
        chain,
        key,
        rank4,
        pair: pair_method,
        ..FactorizeNames::default()
    }
    .resolve(&mut opts)
    .or_py()?;
    let f = py
        .detach(|| factorize_with_lines(&pts, &segs, &opts))
        .or_py()?;
    let p: Vec<f64> = f.cameras.iter().flat_map(rows).collect();
    let xs: Vec<f64> = f.points.iter().flat_map(|v| v.iter().copied()).collect();
    let ls: Vec<f64> = f
        .lines
        .iter()
        .flat_map(|l| l.iter().flat_map(|v| v.iter().copied()).collect::<Vec<_>>())
        .collect();
    let d = PyDict::new(py);
    d.set_item("point_error_px", f.point_error_px)?;
    d.set_item("line_error_px", f.line_error_px)?;
    let flagged = f.flagged_reasons(None);
    d.set_item("flagged", PyList::new(py, &flagged)?)?;
    d.set_item("links", PyList::new(py, &f.links)?)?;
    d.set_item("factorizations", f.factorizations)?;
    d.set_item("warnings", PyList::new(py, &f.warnings)?)?;
    Ok((
        array(py, &[m, 3, 4], p),
        array(py, &[n, 4], xs),
        array(py, &[nl, 2, 4], ls),
        d,
    ))
}
