//! Track files.

use crate::cameras::tracks_from;
use crate::convert::{array, Arr, ArrayIn, OrPy};
use mvg_core::io::{read_tracks, read_vgg_lines, write_tracks_csv, TrackFormat};
use pyo3::prelude::*;
use std::path::PathBuf;

/// Read a track file: `format` is "auto" (default), "vgg", "viff", "matrix" or "csv".
///
/// Returns an array `(m, n, 2)` of pixel coordinates with NaN where a track is not seen.
/// Views and tracks keep the file's 0-based numbering.
#[pyfunction]
#[pyo3(signature = (path, format="auto"))]
pub fn load_tracks<'py>(py: Python<'py>, path: PathBuf, format: &str) -> PyResult<Arr<'py>> {
    let fmt: TrackFormat = format.parse().or_py()?;
    let (t, _) = py.detach(|| read_tracks(&path, fmt)).or_py()?;
    Ok(array(py, &[t.views(), t.tracks(), 2], t.to_dense()))
}

/// The format `load_tracks(path, format="auto")` would choose: "vgg", "viff", "matrix" or "csv".
#[pyfunction]
pub fn detect_track_format(path: PathBuf) -> PyResult<&'static str> {
    Ok(mvg_core::io::detect_format(&path).or_py()?.as_str())
}

/// Write tracks `(m, n, 2)` (NaN = not seen) as the csv interchange format
/// (`view,track,x,y`, 0-based ids). The file appears complete or not at all.
#[pyfunction]
pub fn save_tracks(path: PathBuf, x: ArrayIn<'_>) -> PyResult<()> {
    let t = tracks_from("x", &x)?;
    write_tracks_csv(&path, &t).or_py()
}

/// Read matched line segments in the Oxford VGG layout: a folder holding `*nview-lines` and
/// the per-view `*.lines` files (or the `*nview-lines` file itself).
///
/// Returns an array `(m, L, 4)`: row `(i, l)` is the segment `x0, y0, x1, y1` (pixels) of line
/// track `l` in view `i`, NaN where the line is not seen. Views are numbered as the corner
/// files are, so view `i` is view `i` of `load_tracks` on the same folder.
#[pyfunction]
pub fn load_lines<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Arr<'py>> {
    let t = py.detach(|| read_vgg_lines(&path)).or_py()?;
    let mut d = Vec::with_capacity(t.views() * t.lines() * 4);
    for i in 0..t.views() {
        for l in 0..t.lines() {
            match t.segment(i, l) {
                Some([a, b]) => d.extend([a.x, a.y, b.x, b.y]),
                None => d.extend([f64::NAN; 4]),
            }
        }
    }
    Ok(array(py, &[t.views(), t.lines(), 4], d))
}
