//! Protocol G (Kahl & Triggs): two cameras near the critical motions of focal-length recovery.

use super::build::{finish, Geometry};
use super::options::{Limits, Noise, SynthOptions};
use super::sample::{in_ball, look_at, stream, Stage};
use super::scene::Scene;
use crate::camera::intrinsics;
use crate::error::{MvgError, Result};
use nalgebra::Vector3;

/// The two experiments of Kahl & Triggs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CriticalExperiment {
    /// Experiment 1 (unequal focal lengths): centres `(−2, −2, 0)` and `(2, −2, 0)`, both aimed
    /// at the origin, then the left optical axis is raised by the angle (elevation, about the
    /// camera's horizontal axis) and the right one lowered by the same angle, so that the axes
    /// are skew. Critical at 0° for both methods, and near ±35.26° for the unequal-f method.
    Elevation,
    /// Experiment 2 (equal focal lengths): centres `(−1, −2, 0)` and `(1, −2, 0)`; the right
    /// camera is aimed at the origin; the left optical axis stays in the plane `z = 0` and
    /// points along `(sin φ, cos φ, 0)`, `φ` the angle (`φ = atan(1/2) ≈ 26.57°` aims it at the
    /// origin; `φ ≈ −26.57°` makes the axes parallel — both critical).
    Sweep,
}

/// Geometry of protocol G.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CriticalParams {
    /// Which experiment. Default [`CriticalExperiment::Elevation`].
    pub experiment: CriticalExperiment,
    /// The elevation (experiment 1) or sweep angle `φ` (experiment 2), degrees. Default 0
    /// (critical for experiment 1).
    pub angle_degrees: f64,
    /// Focal length (px) of both cameras. Default 256: "unit focal length" with the 512×512
    /// image spanning `[−1, 1]²`.
    pub focal: f64,
}

impl Default for CriticalParams {
    fn default() -> Self {
        Self {
            experiment: CriticalExperiment::Elevation,
            angle_degrees: 0.0,
            focal: 256.0,
        }
    }
}

/// Image side (px) of protocol G.
pub const CRITICAL_IMAGE_SIDE: f64 = 512.0;

/// Protocol G (Kahl & Triggs, CVPR'99, §6: focal lengths from F and critical motions;
/// docs/protocols.md).
///
/// Geometry: 25 points uniform in the unit ball; two cameras
/// `K = [[256, 0, 256], [0, 256, 256], [0, 0, 1]]` (`params.focal`) on 512×512 images, world `+z`
/// up, placed as [`CriticalExperiment`] describes. With the defaults the points project within
/// 100 px of the principal point; large angles turn the cameras away from the scene and the
/// points may leave the nominal image (a point behind a camera is an error).
///
/// Defaults: exactly 2 views, 25 points (≥ 7), Gaussian noise σ = 1 px. Random draws (geometry
/// stream): the points.
pub fn critical(params: &CriticalParams, opts: &SynthOptions) -> Result<Scene> {
    let r = opts.resolve(
        Limits::exactly(2),
        Limits::at_least(25, 7),
        Noise::Gaussian { sigma: 1.0 },
    )?;
    if !(params.focal.is_finite() && params.focal > 0.0) {
        return Err(MvgError::argument(
            "focal",
            format!("must be finite and > 0, got {}", params.focal),
        ));
    }
    if !(params.angle_degrees.is_finite() && params.angle_degrees.abs() < 90.0) {
        return Err(MvgError::argument(
            "angle_degrees",
            format!("must be in (−90, 90), got {}", params.angle_degrees),
        ));
    }
    let mut rng = stream(r.seed, Stage::Geometry);
    let points: Vec<Vector3<f64>> = (0..r.points).map(|_| in_ball(&mut rng, 1.0)).collect();
    let k = intrinsics(
        params.focal,
        params.focal,
        CRITICAL_IMAGE_SIDE / 2.0,
        CRITICAL_IMAGE_SIDE / 2.0,
        0.0,
    );
    let up = Vector3::z();
    let a = params.angle_degrees.to_radians();
    let cameras = match params.experiment {
        CriticalExperiment::Elevation => {
            // Raise (left, +a) or lower (right, −a) the axis towards the origin.
            let aim = |c: Vector3<f64>, e: f64| {
                let d = (-c).normalize();
                look_at(k, c, c + d * e.cos() + up * e.sin(), up, 0.0)
            };
            vec![
                aim(Vector3::new(-2.0, -2.0, 0.0), a)?,
                aim(Vector3::new(2.0, -2.0, 0.0), -a)?,
            ]
        }
        CriticalExperiment::Sweep => {
            let left = Vector3::new(-1.0, -2.0, 0.0);
            let right = Vector3::new(1.0, -2.0, 0.0);
            vec![
                look_at(k, left, left + Vector3::new(a.sin(), a.cos(), 0.0), up, 0.0)?,
                look_at(k, right, Vector3::zeros(), up, 0.0)?,
            ]
        }
    };
    finish(Geometry::square(cameras, points, CRITICAL_IMAGE_SIDE), &r)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(s: &Scene, i: usize) -> Vector3<f64> {
        s.cameras[i].r.row(2).transpose()
    }

    #[test]
    fn experiment_one_elevations() {
        let s = critical(&CriticalParams::default(), &SynthOptions::seeded(4)).unwrap();
        assert_eq!((s.views(), s.points.len()), (2, 25));
        assert!(s.min_depth() > 0.0 && s.all_in_image());
        // At 0° both axes pass through the origin.
        for i in 0..2 {
            assert!((axis(&s, i) + s.cameras[i].center().normalize()).norm() < 1e-12);
        }
        let p = CriticalParams {
            angle_degrees: 20.0,
            ..CriticalParams::default()
        };
        let s = critical(&p, &SynthOptions::seeded(4)).unwrap();
        assert!(s.min_depth() > 0.0);
        assert!((axis(&s, 0).z - 20f64.to_radians().sin()).abs() < 1e-12);
        assert!((axis(&s, 1).z + 20f64.to_radians().sin()).abs() < 1e-12);
        assert!((s.cameras[0].center() - Vector3::new(-2.0, -2.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn experiment_two_sweeps() {
        let crit = (0.5f64).atan().to_degrees();
        let p = CriticalParams {
            experiment: CriticalExperiment::Sweep,
            angle_degrees: crit,
            ..CriticalParams::default()
        };
        let s = critical(&p, &SynthOptions::seeded(5)).unwrap();
        assert!((axis(&s, 0) + s.cameras[0].center().normalize()).norm() < 1e-12);
        let p = CriticalParams {
            angle_degrees: -crit,
            ..p
        };
        let s = critical(&p, &SynthOptions::seeded(5)).unwrap();
        assert!((axis(&s, 0) - axis(&s, 1)).norm() < 1e-12);
        assert!(s.min_depth() > 0.0);
        assert!(critical(&p, &SynthOptions::seeded(5).with_views(3)).is_err());
    }
}
