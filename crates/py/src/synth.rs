//! Seeded synthetic scenes.

use crate::convert::{array, rows, OrPy};
use mvg_core::synth::{generate, Missing, Outliers, Protocol, SynthOptions};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Generate a seeded scene of one experiment protocol ("lateral", "toward", "circular",
/// "arc", "cone", "plane", "critical", "pose", "calibrated").
///
/// `noise` is σ (Gaussian protocols) or the half-width (uniform ones), in px; `None` keeps the
/// protocol's default, as do `views` and `points`. `outliers` is the fraction of observations
/// displaced by up to `outlier_px` (at least half of it); `missing` removes a random fraction of
/// the entries, `track_length` makes tracks appear, persist that many views on average, and
/// vanish (every track stays in ≥ 2 views). Returns a dict: `x (m, n, 2)` measured
/// tracks, `x_clean` noise-free ones, `P (m, 3, 4)`, `K`, `R (m, 3, 3)`, `t (m, 3)`,
/// `X (n, 3)` true points, `image_size (w, h)`, `plane` (4,) or None, `outliers` list of
/// `(view, track)`.
#[pyfunction]
#[pyo3(signature = (protocol, views=None, points=None, noise=None, seed=0, outliers=0.0, outlier_px=50.0, missing=None, track_length=None))]
#[allow(clippy::too_many_arguments)]
pub fn synth<'py>(
    py: Python<'py>,
    protocol: &str,
    views: Option<usize>,
    points: Option<usize>,
    noise: Option<f64>,
    seed: u64,
    outliers: f64,
    outlier_px: f64,
    missing: Option<f64>,
    track_length: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let p: Protocol = protocol.parse().or_py()?;
    let opts = SynthOptions {
        views,
        points,
        noise: noise.map(|s| p.noise_with_level(s)),
        outliers: Outliers {
            fraction: outliers,
            magnitude_px: outlier_px,
        },
        missing: Missing::from_options(missing, track_length).or_py()?,
        seed,
    };
    let scene = generate(p, &opts).or_py()?;
    let (m, n) = (scene.tracks.views(), scene.tracks.tracks());
    let cat = |f: &dyn Fn(&mvg_core::camera::MetricCamera) -> Vec<f64>| {
        scene.cameras.iter().flat_map(f).collect::<Vec<f64>>()
    };
    let d = PyDict::new(py);
    d.set_item("x", array(py, &[m, n, 2], scene.tracks.to_dense()))?;
    d.set_item("x_clean", array(py, &[m, n, 2], scene.clean.to_dense()))?;
    d.set_item("P", array(py, &[m, 3, 4], cat(&|c| rows(&c.projection()))))?;
    d.set_item("K", array(py, &[m, 3, 3], cat(&|c| rows(&c.k))))?;
    d.set_item("R", array(py, &[m, 3, 3], cat(&|c| rows(&c.r))))?;
    d.set_item("t", array(py, &[m, 3], cat(&|c| c.t.as_slice().to_vec())))?;
    d.set_item(
        "X",
        array(
            py,
            &[n, 3],
            scene
                .points
                .iter()
                .flat_map(|p| p.as_slice().to_vec())
                .collect(),
        ),
    )?;
    d.set_item("image_size", scene.image_size)?;
    d.set_item(
        "plane",
        scene.plane.map(|p| array(py, &[4], p.as_slice().to_vec())),
    )?;
    d.set_item("outliers", scene.outliers.clone())?;
    Ok(d)
}
