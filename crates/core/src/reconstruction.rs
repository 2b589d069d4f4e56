//! The result of a reconstruction: cameras per view, points per track, lines per line track,
//! and summary statistics.
//!
//! Cameras map homogeneous world points to the input's pixel coordinates, `λ (u, v, 1)ᵀ = P X`.
//! Views, tracks and line tracks keep the input's 0-based numbering; an entry is `None` where
//! that view, track or line was not reconstructed. The JSON form (`mvg.reconstruction`,
//! version 1) is read and written by [`crate::io::reconstruction`].

use crate::camera::MetricCamera;
use crate::geom::{Mat34, Vec4};
use std::collections::BTreeMap;

/// The frame a reconstruction is expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    /// Defined up to a 4×4 world homography.
    Projective,
    /// Defined up to a similarity; cameras carry `K, R, t`.
    Metric,
}

impl Frame {
    /// `"projective"` or `"metric"`, as in the reconstruction file.
    pub fn as_str(&self) -> &'static str {
        match self {
            Frame::Projective => "projective",
            Frame::Metric => "metric",
        }
    }
}

/// The camera of one view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewCamera {
    /// 3×4 projection to pixels.
    pub p: Mat34,
    /// `K, R, t` with `P ≃ K [R | t]`, present in a metric frame.
    pub metric: Option<MetricCamera>,
}

impl ViewCamera {
    /// A projective camera (no metric decomposition).
    pub fn projective(p: Mat34) -> Self {
        Self { p, metric: None }
    }

    /// A metric camera, `P = K [R | t]`.
    pub fn metric(m: MetricCamera) -> Self {
        Self {
            p: m.projection(),
            metric: Some(m),
        }
    }
}

/// Cameras, points and statistics of one reconstruction.
#[derive(Debug, Clone, PartialEq)]
pub struct Reconstruction {
    /// Projective or metric.
    pub frame: Frame,
    /// Indexed by view; `None` where a view was not reconstructed.
    pub cameras: Vec<Option<ViewCamera>>,
    /// Indexed by track: homogeneous world point; `None` where a track was not reconstructed.
    pub points: Vec<Option<Vec4>>,
    /// Indexed by line track: two homogeneous world points spanning the 3D line; `None` where
    /// a line was not reconstructed. Empty when the input had no line tracks.
    pub lines: Vec<Option<[Vec4; 2]>>,
    /// Summary figures (`observations`, `normalized_cost_px`, `rms_point_px`, …).
    pub stats: BTreeMap<String, serde_json::Value>,
}

impl Reconstruction {
    /// Number of views `m` (reconstructed or not).
    pub fn views(&self) -> usize {
        self.cameras.len()
    }

    /// Number of tracks `n` (reconstructed or not).
    pub fn tracks(&self) -> usize {
        self.points.len()
    }

    /// Number of line tracks (reconstructed or not); 0 for a reconstruction of points only.
    pub fn line_tracks(&self) -> usize {
        self.lines.len()
    }
}
