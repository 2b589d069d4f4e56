//! Protocol F (Triggs ECCV'98): a camera roughly fixating a point of a plane.

use super::build::{finish, Geometry};
use super::options::{Limits, Noise, SynthOptions};
use super::sample::{in_disc, look_along, rotation, stream, symmetric, truncated_normal, Stage};
use super::scene::Scene;
use crate::camera::{intrinsics, MetricCamera};
use crate::error::{MvgError, Result};
use crate::geom::{Mat3, Vec4};
use nalgebra::Vector3;

/// Geometry and calibration spread of protocol F. The calibration is drawn once per scene and
/// shared by all views; every normal draw is truncated at ±`truncation` standard deviations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneParams {
    /// Nominal focal length (px). Default 1024.
    pub focal: f64,
    /// Standard deviation of `ln f` (lognormal focal length). Default 0.3 (≈ ±30 %).
    pub focal_log_sd: f64,
    /// Standard deviation of `ln a`, `a = f_y / f_x` the aspect ratio. Default 0.1 (≈ ±10 %).
    pub aspect_log_sd: f64,
    /// Standard deviation of the dimensionless skew `s` (`K[0][1] = s f_x`). Default 0.01.
    pub skew_sd: f64,
    /// Standard deviation (px) of each principal-point coordinate about (256, 256). Default 50.
    pub principal_sd: f64,
    /// Truncation of the normal draws, in standard deviations. Default 2.
    pub truncation: f64,
    /// Orientations vary uniformly by `±spread_degrees` about each of the three camera axes.
    /// Default 30.
    pub spread_degrees: f64,
    /// Radius (px) of the image of the unit disc of plane points seen head-on at the fixation
    /// distance: the distance is `f_x / footprint_px` disc radii. Default 100.
    pub footprint_px: f64,
    /// The fixated point is uniform in a disc of this radius (plane units) about the origin.
    /// Default 0.1.
    pub fixation_jitter: f64,
}

impl Default for PlaneParams {
    fn default() -> Self {
        Self {
            focal: 1024.0,
            focal_log_sd: 0.3,
            aspect_log_sd: 0.1,
            skew_sd: 0.01,
            principal_sd: 50.0,
            truncation: 2.0,
            spread_degrees: 30.0,
            footprint_px: 100.0,
            fixation_jitter: 0.1,
        }
    }
}

/// Image side (px) of protocol F.
pub const PLANE_IMAGE_SIDE: f64 = 512.0;

/// Protocol F (Triggs, ECCV'98, §5: planar autocalibration; docs/protocols.md).
///
/// Geometry: the plane `z = 0` (`plane = (0, 0, 1, 0)`), points uniform in its unit disc.
/// Calibration, drawn once and shared by all views: `f_x = 1024 · exp(0.3 z₁)`,
/// `f_y = a f_x` with `a = exp(0.1 z₂)`, skew `K[0][1] = 0.01 z₃ f_x`, principal point
/// `(256 + 50 z₄, 256 + 50 z₅)`, the `z_k` standard normals truncated at ±2 (all spreads are
/// [`PlaneParams`] fields; these are the paper's standard deviations). Each view fixates a point
/// uniform in the disc of radius 0.1 about the origin from the constant distance `D = f_x / 100`
/// (so the disc images to a radius of about 100 px); its orientation is the head-on one
/// (optical axis `−z`, world `+y` up) turned by angles uniform in ±30° about the camera's `x`,
/// `y` and `z` axes. 512×512 images; with the defaults every point stays inside them.
///
/// Defaults: 10 views (≥ 2), 40 points (≥ 4), Gaussian noise σ = 1 px. Random draws (geometry
/// stream): `z₁ … z₅`, the points, then per view the fixation point and the three angles.
pub fn plane(params: &PlaneParams, opts: &SynthOptions) -> Result<Scene> {
    let r = opts.resolve(
        Limits::at_least(10, 2),
        Limits::at_least(40, 4),
        Noise::Gaussian { sigma: 1.0 },
    )?;
    let p = params;
    let nonneg = [
        p.focal_log_sd,
        p.aspect_log_sd,
        p.skew_sd,
        p.principal_sd,
        p.fixation_jitter,
    ];
    if !nonneg.iter().all(|v| v.is_finite() && *v >= 0.0) {
        return Err(MvgError::argument(
            "plane",
            "spreads and jitter must be finite and ≥ 0",
        ));
    }
    if !(p.focal.is_finite() && p.focal > 0.0 && p.footprint_px.is_finite() && p.footprint_px > 0.0)
    {
        return Err(MvgError::argument(
            "plane",
            "focal and footprint_px must be finite and > 0",
        ));
    }
    if !(p.truncation.is_finite() && p.truncation > 0.0) {
        return Err(MvgError::argument(
            "truncation",
            format!("must be finite and > 0, got {}", p.truncation),
        ));
    }
    if !(p.spread_degrees.is_finite() && (0.0..=60.0).contains(&p.spread_degrees)) {
        return Err(MvgError::argument(
            "spread_degrees",
            format!("must be in [0, 60], got {}", p.spread_degrees),
        ));
    }
    let mut rng = stream(r.seed, Stage::Geometry);
    let mut normal = |sd: f64| truncated_normal(&mut rng, sd, p.truncation);
    let fx = p.focal * normal(p.focal_log_sd).exp();
    let fy = fx * normal(p.aspect_log_sd).exp();
    let skew = normal(p.skew_sd) * fx;
    let u0 = PLANE_IMAGE_SIDE / 2.0 + normal(p.principal_sd);
    let v0 = PLANE_IMAGE_SIDE / 2.0 + normal(p.principal_sd);
    let k = intrinsics(fx, fy, u0, v0, skew);
    let points: Vec<Vector3<f64>> = (0..r.points)
        .map(|_| {
            let q = in_disc(&mut rng, 1.0);
            Vector3::new(q.x, q.y, 0.0)
        })
        .collect();
    let distance = fx / p.footprint_px;
    let head_on = look_along(&-Vector3::z(), &Vector3::y())?;
    let spread = p.spread_degrees.to_radians();
    let cameras: Vec<MetricCamera> = (0..r.views)
        .map(|_| {
            let q = in_disc(&mut rng, p.fixation_jitter);
            let fixation = Vector3::new(q.x, q.y, 0.0);
            let ax = symmetric(&mut rng, spread);
            let ay = symmetric(&mut rng, spread);
            let az = symmetric(&mut rng, spread);
            // Turn the camera about its own axes: R = Rz Ry Rx R_head-on (camera-frame rotations).
            let turn: Mat3 = rotation(&Vector3::z(), az)
                * rotation(&Vector3::y(), ay)
                * rotation(&Vector3::x(), ax);
            let rot = turn * head_on;
            let axis = rot.row(2).transpose();
            MetricCamera::from_center(k, rot, fixation - axis * distance)
        })
        .collect();
    let geometry = Geometry {
        cameras,
        points,
        image_size: (PLANE_IMAGE_SIDE, PLANE_IMAGE_SIDE),
        image_origin: (0.0, 0.0),
        plane: Some(Vec4::new(0.0, 0.0, 1.0, 0.0)),
    };
    finish(geometry, &r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_points_and_fixation() {
        for seed in 0..200 {
            let s = plane(&PlaneParams::default(), &SynthOptions::seeded(seed)).unwrap();
            let pl = s.plane.unwrap();
            assert!(s
                .points
                .iter()
                .all(|x| pl.dot(&Vec4::new(x.x, x.y, x.z, 1.0)).abs() < 1e-15));
            assert!(s.min_depth() > 0.0);
            assert!(s.all_in_image(), "seed {seed}");
            let k = s.cameras[0].k;
            assert!(s.cameras.iter().all(|c| c.k == k));
            assert!((k[(0, 0)] / 1024.0).ln().abs() <= 0.6 + 1e-12);
            assert!((k[(1, 1)] / k[(0, 0)]).ln().abs() <= 0.2 + 1e-12);
            assert!((k[(0, 2)] - 256.0).abs() <= 100.0 && (k[(1, 2)] - 256.0).abs() <= 100.0);
            let d = k[(0, 0)] / 100.0;
            for c in &s.cameras {
                // Constant distance to a fixated point near the origin.
                let axis = c.r.row(2).transpose();
                let centre = c.center();
                let t = -centre.z / axis.z;
                let hit = centre + axis * t;
                assert!((t - d).abs() < 1e-9 * d && hit.xy().norm() <= 0.1 + 1e-12);
                // Tilt within the spread (≤ ~41° from head-on for ±30° about x and y).
                assert!(-axis.z >= 42f64.to_radians().cos());
            }
        }
    }

    #[test]
    fn spread_zero_is_head_on() {
        let p = PlaneParams {
            spread_degrees: 0.0,
            ..PlaneParams::default()
        };
        let s = plane(&p, &SynthOptions::seeded(1)).unwrap();
        assert!(s
            .cameras
            .iter()
            .all(|c| (c.r.row(2).transpose() + Vector3::z()).norm() < 1e-12));
        assert!(plane(
            &PlaneParams {
                spread_degrees: 90.0,
                ..p
            },
            &SynthOptions::default()
        )
        .is_err());
    }
}
