//! Protocol I (Ma, Košecká, Sastry): calibrated cameras on simple paths.

use super::build::{finish, Geometry};
use super::options::{Limits, Noise, SynthOptions};
use super::sample::{in_ball, linspace, look_at, stream, Stage};
use super::scene::Scene;
use crate::camera::intrinsics;
use crate::error::{MvgError, Result};
use nalgebra::Vector3;

/// Camera path of protocol I. Distances are to the centre of the unit ball of points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Path {
    /// Centres on a segment along `x` at distance `distance` (`z = −distance`), parallel
    /// optical axes along `+z`.
    Lateral,
    /// Centres on the optical axis `−z`, from `distance + length` (first view) to `distance`
    /// (last view), looking at the centre.
    Forward,
    /// Centres on a circular arc of radius `distance` about the centre (in the plane `y = 0`)
    /// of arc length `length`, looking at the centre.
    Orbit,
}

/// Geometry of protocol I.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibratedParams {
    /// The path. Default [`Path::Lateral`].
    pub path: Path,
    /// Focal length (px); `K = [[f, 0, 320], [0, f, 240], [0, 0, 1]]`, 640×480 images.
    /// Default 500.
    pub focal: f64,
    /// Distance from the scene centre (the points fill the unit ball). Default 3.
    pub distance: f64,
    /// Path length spanned by the views (world units, arc length for the orbit). Default 1.
    pub length: f64,
    /// Closely spaced frames for the differential case: when `Some(s)`, consecutive centres
    /// are `s` apart along the path (total `s (m − 1)`), overriding `length`; e.g. `0.005`.
    /// Default `None`.
    pub step: Option<f64>,
}

impl Default for CalibratedParams {
    fn default() -> Self {
        Self {
            path: Path::Lateral,
            focal: 500.0,
            distance: 3.0,
            length: 1.0,
            step: None,
        }
    }
}

/// Image size (px) of protocol I.
pub const CALIBRATED_IMAGE_SIZE: (f64, f64) = (640.0, 480.0);

/// Protocol I (Ma, Košecká & Sastry, 1998, §4–§5: calibrated multi-frame structure;
/// docs/protocols.md).
///
/// Geometry: points uniform in the unit ball about the origin; known, shared
/// `K = [[500, 0, 320], [0, 500, 240], [0, 0, 1]]` (`params.focal`) on 640×480 images; centres
/// on a [`Path`] at distance 3 (`params.distance`) spanning a length 1 (`params.length`, or
/// `params.step · (m − 1)` for closely spaced frames), the middle of the lateral and orbit paths
/// on the `−z` axis, world `−y` up. With the defaults every point stays inside the image.
///
/// Defaults: 10 views (≥ 2), 20 points (≥ 8, the eight-point algorithm), Gaussian noise
/// σ = 1 px. Random draws (geometry stream): the points.
pub fn calibrated(params: &CalibratedParams, opts: &SynthOptions) -> Result<Scene> {
    let r = opts.resolve(
        Limits::at_least(10, 2),
        Limits::at_least(20, 8),
        Noise::Gaussian { sigma: 1.0 },
    )?;
    let p = params;
    if !(p.focal.is_finite() && p.focal > 0.0) {
        return Err(MvgError::argument(
            "focal",
            format!("must be finite and > 0, got {}", p.focal),
        ));
    }
    if !(p.distance.is_finite() && p.distance > 1.0) {
        return Err(MvgError::argument(
            "distance",
            format!("must exceed the scene radius 1, got {}", p.distance),
        ));
    }
    let length = match p.step {
        Some(s) if s.is_finite() && s > 0.0 => s * (r.views - 1) as f64,
        Some(s) => {
            return Err(MvgError::argument(
                "step",
                format!("must be finite and > 0, got {s}"),
            ))
        }
        None if p.length.is_finite() && p.length > 0.0 => p.length,
        None => {
            return Err(MvgError::argument(
                "length",
                format!("must be finite and > 0, got {}", p.length),
            ))
        }
    };
    let mut rng = stream(r.seed, Stage::Geometry);
    let points: Vec<Vector3<f64>> = (0..r.points).map(|_| in_ball(&mut rng, 1.0)).collect();
    let (w, h) = CALIBRATED_IMAGE_SIZE;
    let k = intrinsics(p.focal, p.focal, w / 2.0, h / 2.0, 0.0);
    let up = -Vector3::y();
    let d = p.distance;
    let cameras = match p.path {
        Path::Lateral => linspace(-length / 2.0, length / 2.0, r.views)
            .into_iter()
            .map(|x| {
                let c = Vector3::new(x, 0.0, -d);
                look_at(k, c, c + Vector3::z(), up, 0.0)
            })
            .collect::<Result<Vec<_>>>()?,
        Path::Forward => linspace(d + length, d, r.views)
            .into_iter()
            .map(|z| look_at(k, Vector3::new(0.0, 0.0, -z), Vector3::zeros(), up, 0.0))
            .collect::<Result<Vec<_>>>()?,
        Path::Orbit => {
            let half = length / d / 2.0;
            linspace(-half, half, r.views)
                .into_iter()
                .map(|a| {
                    look_at(
                        k,
                        Vector3::new(a.sin(), 0.0, -a.cos()) * d,
                        Vector3::zeros(),
                        up,
                        0.0,
                    )
                })
                .collect::<Result<Vec<_>>>()?
        }
    };
    finish(
        Geometry {
            cameras,
            points,
            image_size: (w, h),
            image_origin: (0.0, 0.0),
            plane: None,
        },
        &r,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths() {
        for path in [Path::Lateral, Path::Forward, Path::Orbit] {
            let p = CalibratedParams {
                path,
                ..CalibratedParams::default()
            };
            let s = calibrated(&p, &SynthOptions::seeded(6).with_points(500)).unwrap();
            assert!(s.min_depth() > 0.0);
            assert!(s.all_in_image(), "{path:?}");
            let c: Vec<Vector3<f64>> = s.cameras.iter().map(|c| c.center()).collect();
            let span: f64 = c.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            // Chords of the orbit are a little shorter than its arc.
            assert!((span - 1.0).abs() < 1e-3, "{path:?}: {span}");
            assert_eq!(s.cameras[0].k, intrinsics(500.0, 500.0, 320.0, 240.0, 0.0));
        }
    }

    #[test]
    fn closely_spaced_frames() {
        let p = CalibratedParams {
            path: Path::Orbit,
            step: Some(0.005),
            ..CalibratedParams::default()
        };
        let s = calibrated(&p, &SynthOptions::seeded(6).with_views(5)).unwrap();
        let c: Vec<Vector3<f64>> = s.cameras.iter().map(|c| c.center()).collect();
        assert!(c
            .windows(2)
            .all(|w| ((w[1] - w[0]).norm() - 0.005).abs() < 1e-6));
        assert!(calibrated(
            &CalibratedParams {
                step: Some(0.0),
                ..p
            },
            &SynthOptions::default()
        )
        .is_err());
        assert!(calibrated(&p, &SynthOptions::default().with_points(7)).is_err());
    }
}
