//! The synthetic scene: true cameras and structure, clean and measured tracks.

use super::options::Noise;
use crate::camera::MetricCamera;
use crate::geom::{Mat34, Vec2, Vec3, Vec4};
use crate::reconstruction::{Frame, Reconstruction, ViewCamera};
use crate::tracks::Tracks;
use nalgebra::Vector3;
use std::collections::BTreeMap;

/// A synthetic multi-view scene with its ground truth.
///
/// Units are those of the generating protocol (see each generator); image coordinates are
/// pixels, `x` right, `y` down, and `λ (u, v, 1)ᵀ = K (R X + t)` for every camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// True metric cameras, one per view (`x ≃ K (R X + t)`).
    pub cameras: Vec<MetricCamera>,
    /// True Euclidean points, one per track.
    pub points: Vec<Vector3<f64>>,
    /// Noise-free projections of the points, with the same visibility as [`Scene::tracks`]
    /// (an outlier entry holds the true projection here).
    pub clean: Tracks,
    /// Measured tracks: clean projections plus noise, outliers and missing data.
    pub tracks: Tracks,
    /// `(view, track)` of the gross outliers in `tracks`, sorted.
    pub outliers: Vec<(usize, usize)>,
    /// Nominal image size `(width, height)` in pixels.
    pub image_size: (f64, f64),
    /// Pixel coordinates of the image's top-left corner: the image is
    /// `[x0, x0 + width] × [y0, y0 + height]`. `(0, 0)` except for protocols whose principal
    /// point is the origin (protocol B: `(−width/2, −height/2)`).
    pub image_origin: (f64, f64),
    /// The scene plane `p` (all points satisfy `p · (X, 1) = 0`), for planar scenes.
    pub plane: Option<Vec4>,
    /// 3D line segments `(A, B)` (protocol C; empty otherwise).
    pub lines: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// `line_images[i][l]`: the measured image of line `l` in view `i`, the homogeneous line
    /// `a u + b v + c = 0` through the two noisy projected endpoints, scaled so `a² + b² = 1`
    /// (then `l · (u, v, 1)` is a signed distance in px). `None` when the endpoints coincide.
    pub line_images: Vec<Vec<Option<Vec3>>>,
    /// The noise that was added (per coordinate).
    pub noise: Noise,
    /// The seed the scene was drawn from.
    pub seed: u64,
}

impl Scene {
    /// Number of views `m`.
    pub fn views(&self) -> usize {
        self.cameras.len()
    }

    /// The ground truth as a metric reconstruction: every camera `K [R | t]`, every point
    /// `(X, Y, Z, 1)`. The stats hold `"views"`, `"tracks"`, `"seed"`, `"noise_sigma_px"`
    /// (per-coordinate standard deviation of the added noise) and the reprojection figures of
    /// the truth against the measured tracks (`observations`, `normalized_cost_px`,
    /// `rms_point_px`, …).
    pub fn truth(&self) -> Reconstruction {
        let mut stats = BTreeMap::new();
        stats.insert("views".to_string(), serde_json::Value::from(self.views()));
        stats.insert(
            "tracks".to_string(),
            serde_json::Value::from(self.points.len()),
        );
        stats.insert("seed".to_string(), serde_json::Value::from(self.seed));
        stats.insert(
            "noise_sigma_px".to_string(),
            serde_json::Value::from(self.noise.sigma()),
        );
        let mut rec = Reconstruction {
            frame: Frame::Metric,
            cameras: self
                .cameras
                .iter()
                .map(|c| Some(ViewCamera::metric(*c)))
                .collect(),
            points: self
                .points
                .iter()
                .map(|p| Some(Vec4::new(p.x, p.y, p.z, 1.0)))
                .collect(),
            lines: Vec::new(),
            stats,
        };
        if let Ok(figures) = crate::metrics::reprojection_stats(&rec, &self.tracks) {
            rec.stats.extend(figures.to_stats());
        }
        rec
    }

    /// The true cameras as 3×4 matrices `P_i = K_i [R_i | t_i]`.
    pub fn projective_cameras(&self) -> Vec<Mat34> {
        self.cameras.iter().map(MetricCamera::projection).collect()
    }

    /// The true points as homogeneous 4-vectors `(X, Y, Z, 1)`.
    pub fn homogeneous_points(&self) -> Vec<Vec4> {
        self.points
            .iter()
            .map(|p| Vec4::new(p.x, p.y, p.z, 1.0))
            .collect()
    }

    /// True when the pixel `p` lies in the nominal image (borders included).
    pub fn in_image(&self, p: &Vec2) -> bool {
        let (x0, y0) = self.image_origin;
        let (w, h) = self.image_size;
        p.x >= x0 && p.x <= x0 + w && p.y >= y0 && p.y <= y0 + h
    }

    /// Smallest depth `(R X + t)_z` of any point or line endpoint in any camera
    /// (`> 0` means every primitive is in front of every camera).
    pub fn min_depth(&self) -> f64 {
        let ends = self.lines.iter().flat_map(|(a, b)| [*a, *b]);
        let all: Vec<Vector3<f64>> = self.points.iter().copied().chain(ends).collect();
        self.cameras
            .iter()
            .flat_map(|c| all.iter().map(move |x| c.depth(x)))
            .fold(f64::INFINITY, f64::min)
    }

    /// True when every clean projection (seen or not) lies in the nominal image.
    pub fn all_in_image(&self) -> bool {
        self.cameras.iter().all(|c| {
            let p = c.projection();
            self.points.iter().all(|x| {
                let y = p * Vec4::new(x.x, x.y, x.z, 1.0);
                self.in_image(&Vec2::new(y.x / y.z, y.y / y.z))
            })
        })
    }
}
