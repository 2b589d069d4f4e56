//! The `Reconstruction` class: cameras, points and statistics, and the reconstruction file.

use crate::convert::{array, read, rows, ArrayIn, OrPy};
use mvg_core::camera::MetricCamera;
use mvg_core::geom::{Mat3, Mat34, Vec4};
use mvg_core::io::{
    read_reconstruction, reconstruction_from_json_str, reconstruction_to_json_string,
    write_reconstruction,
};
use mvg_core::{Frame, Reconstruction, ViewCamera};
use nalgebra::Vector3;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::convert::Arr;

/// A reconstruction: `P (m, 3, 4)` mapping homogeneous world points to pixels (NaN blocks for
/// unreconstructed views), `X (n, 4)` homogeneous points (NaN rows for unreconstructed
/// tracks), `K`, `R`, `t` per view when the frame is metric (else None), `L (L, 2, 4)` the 3D
/// lines, each as two homogeneous points spanning it (NaN blocks for unreconstructed lines;
/// shape `(0, 2, 4)` without line tracks), and `stats`.
#[pyclass(name = "Reconstruction", module = "mvg")]
pub struct PyReconstruction {
    inner: Reconstruction,
}

impl PyReconstruction {
    /// Wrap a core reconstruction.
    pub fn wrap(inner: Reconstruction) -> Self {
        Self { inner }
    }
}

fn metric_parts(rec: &Reconstruction) -> Option<Vec<Option<MetricCamera>>> {
    (rec.frame == Frame::Metric).then(|| {
        rec.cameras
            .iter()
            .map(|c| c.and_then(|c| c.metric))
            .collect()
    })
}

/// The rows of `width` numbers of `data`: `None` for an all-NaN row (not reconstructed); a
/// row partly NaN or infinite is an error naming it (`what {k}`).
fn entries<'a>(data: &'a [f64], width: usize, what: &str) -> PyResult<Vec<Option<&'a [f64]>>> {
    data.chunks(width)
        .enumerate()
        .map(|(k, c)| {
            if c.iter().all(|v| v.is_nan()) {
                Ok(None)
            } else if c.iter().any(|v| !v.is_finite()) {
                Err(PyValueError::new_err(format!(
                    "{what} {k} is partly NaN or infinite"
                )))
            } else {
                Ok(Some(c))
            }
        })
        .collect()
}

#[pymethods]
impl PyReconstruction {
    /// Build from arrays. Passing `K (m, 3, 3)`, `R (m, 3, 3)` and `t (m, 3)` makes a metric
    /// reconstruction (then `P` must equal `K [R | t]` up to scale); otherwise it is projective.
    /// `L (L, 2, 4)` optionally gives 3D lines, each as two homogeneous points (NaN blocks
    /// for unreconstructed lines).
    #[new]
    #[pyo3(signature = (P, X, K=None, R=None, t=None, stats=None, L=None))]
    #[allow(non_snake_case, clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        P: ArrayIn<'_>,
        X: ArrayIn<'_>,
        K: Option<ArrayIn<'_>>,
        R: Option<ArrayIn<'_>>,
        t: Option<ArrayIn<'_>>,
        stats: Option<Bound<'_, PyDict>>,
        L: Option<ArrayIn<'_>>,
    ) -> PyResult<Self> {
        let (ps, pd) = read("P", &P, &[None, Some(3), Some(4)], true)?;
        let m = ps[0];
        let (_, xd) = read("X", &X, &[None, Some(4)], true)?;
        let metric = match (K, R, t) {
            (None, None, None) => None,
            (Some(k), Some(r), Some(t)) => {
                // NaN is allowed only where the camera itself is missing (checked below).
                let (_, kd) = read("K", &k, &[Some(m), Some(3), Some(3)], true)?;
                let (_, rd) = read("R", &r, &[Some(m), Some(3), Some(3)], true)?;
                let (_, td) = read("t", &t, &[Some(m), Some(3)], true)?;
                Some((kd, rd, td))
            }
            _ => {
                return Err(PyValueError::new_err(
                    "K, R and t go together: pass all three or none",
                ))
            }
        };
        let mut cameras = Vec::with_capacity(m);
        for i in 0..m {
            let block = &pd[12 * i..12 * i + 12];
            if block.iter().all(|v| v.is_nan()) {
                cameras.push(None);
                continue;
            }
            if block.iter().any(|v| v.is_nan()) {
                return Err(PyValueError::new_err(format!(
                    "P: camera {i} is partly NaN"
                )));
            }
            let p = Mat34::from_row_slice(block);
            let metric = match metric.as_ref() {
                None => None,
                Some((kd, rd, td)) => {
                    let (k, r, t) = (
                        &kd[9 * i..9 * i + 9],
                        &rd[9 * i..9 * i + 9],
                        &td[3 * i..3 * i + 3],
                    );
                    if k.iter().chain(r).chain(t).any(|v| v.is_nan()) {
                        return Err(PyValueError::new_err(format!(
                            "K, R, t: view {i} has a camera P but NaN intrinsics or pose"
                        )));
                    }
                    Some(MetricCamera {
                        k: Mat3::from_row_slice(k),
                        r: Mat3::from_row_slice(r),
                        t: Vector3::new(t[0], t[1], t[2]),
                    })
                }
            };
            cameras.push(Some(ViewCamera { p, metric }));
        }
        let points = entries(&xd, 4, "X: row")?
            .into_iter()
            .map(|c| c.map(|c| Vec4::new(c[0], c[1], c[2], c[3])))
            .collect();
        let lines = match L {
            None => Vec::new(),
            Some(l) => {
                let (_, ld) = read("L", &l, &[None, Some(2), Some(4)], true)?;
                entries(&ld, 8, "L: line")?
                    .into_iter()
                    .map(|c| {
                        c.map(|c| {
                            [
                                Vec4::new(c[0], c[1], c[2], c[3]),
                                Vec4::new(c[4], c[5], c[6], c[7]),
                            ]
                        })
                    })
                    .collect()
            }
        };
        let stats = match stats {
            None => BTreeMap::new(),
            Some(d) => {
                let text: String = py.import("json")?.call_method1("dumps", (d,))?.extract()?;
                serde_json::from_str(&text)
                    .map_err(|e| PyValueError::new_err(format!("stats: {e}")))?
            }
        };
        let frame = if metric.is_some() {
            Frame::Metric
        } else {
            Frame::Projective
        };
        Ok(Self {
            inner: Reconstruction {
                frame,
                cameras,
                points,
                lines,
                stats,
            },
        })
    }

    /// Cameras `(m, 3, 4)`, NaN blocks for unreconstructed views.
    #[getter]
    #[allow(non_snake_case)]
    fn P<'py>(&self, py: Python<'py>) -> Arr<'py> {
        let d: Vec<f64> = self
            .inner
            .cameras
            .iter()
            .flat_map(|c| c.map_or(vec![f64::NAN; 12], |c| rows(&c.p)))
            .collect();
        array(py, &[self.inner.views(), 3, 4], d)
    }

    /// Points `(n, 4)`, NaN rows for unreconstructed tracks.
    #[getter]
    #[allow(non_snake_case)]
    fn X<'py>(&self, py: Python<'py>) -> Arr<'py> {
        let d: Vec<f64> = self
            .inner
            .points
            .iter()
            .flat_map(|x| x.map_or(vec![f64::NAN; 4], |x| x.as_slice().to_vec()))
            .collect();
        array(py, &[self.inner.tracks(), 4], d)
    }

    /// Lines `(L, 2, 4)`, each as two homogeneous points spanning it; NaN blocks for
    /// unreconstructed lines, shape `(0, 2, 4)` without line tracks.
    #[getter]
    #[allow(non_snake_case)]
    fn L<'py>(&self, py: Python<'py>) -> Arr<'py> {
        let d: Vec<f64> = self
            .inner
            .lines
            .iter()
            .flat_map(|l| {
                l.map_or(vec![f64::NAN; 8], |l| {
                    l.iter().flat_map(|x| x.iter().copied()).collect()
                })
            })
            .collect();
        array(py, &[self.inner.line_tracks(), 2, 4], d)
    }

    /// Intrinsics `(m, 3, 3)` in a metric frame, else None.
    #[getter]
    #[allow(non_snake_case)]
    fn K<'py>(&self, py: Python<'py>) -> Option<Arr<'py>> {
        metric_parts(&self.inner).map(|v| {
            array(
                py,
                &[v.len(), 3, 3],
                v.iter()
                    .flat_map(|c| c.map_or(vec![f64::NAN; 9], |c| rows(&c.k)))
                    .collect(),
            )
        })
    }

    /// Rotations `(m, 3, 3)` in a metric frame, else None.
    #[getter]
    #[allow(non_snake_case)]
    fn R<'py>(&self, py: Python<'py>) -> Option<Arr<'py>> {
        metric_parts(&self.inner).map(|v| {
            array(
                py,
                &[v.len(), 3, 3],
                v.iter()
                    .flat_map(|c| c.map_or(vec![f64::NAN; 9], |c| rows(&c.r)))
                    .collect(),
            )
        })
    }

    /// Translations `(m, 3)` in a metric frame, else None.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Option<Arr<'py>> {
        metric_parts(&self.inner).map(|v| {
            array(
                py,
                &[v.len(), 3],
                v.iter()
                    .flat_map(|c| c.map_or(vec![f64::NAN; 3], |c| c.t.as_slice().to_vec()))
                    .collect(),
            )
        })
    }

    /// "projective" or "metric".
    #[getter]
    fn frame(&self) -> &'static str {
        self.inner.frame.as_str()
    }

    /// Summary statistics (a new dict each time).
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.inner.stats).expect("JSON values serialize");
        py.import("json")?.call_method1("loads", (text,))
    }

    /// Write the reconstruction file (JSON `mvg.reconstruction`, version 1, as in
    /// `mvg::io::reconstruction`); the file appears complete or not at all.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        write_reconstruction(&path, &self.inner).or_py()
    }

    /// Read a reconstruction file.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        read_reconstruction(&path).or_py().map(Self::wrap)
    }

    /// The reconstruction file's JSON text.
    fn to_json(&self) -> String {
        reconstruction_to_json_string(&self.inner)
    }

    /// Parse the reconstruction file's JSON text.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        reconstruction_from_json_str(text, "<string>")
            .or_py()
            .map(Self::wrap)
    }

    fn __repr__(&self) -> String {
        format!(
            "Reconstruction(frame={:?}, views={}, tracks={}, cameras={}, points={}, lines={})",
            self.inner.frame.as_str(),
            self.inner.views(),
            self.inner.tracks(),
            self.inner.cameras.iter().flatten().count(),
            self.inner.points.iter().flatten().count(),
            self.inner.lines.iter().flatten().count()
        )
    }
}
