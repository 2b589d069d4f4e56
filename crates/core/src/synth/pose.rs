//! Protocol H (Triggs ICCV'99): pose and focal length from 4–6 known points.

use super::build::{finish, Geometry};
use super::options::{Limits, Noise, SynthOptions};
use super::sample::{in_ball, look_at, orthonormal_pair, stream, uniform, Stage};
use super::scene::Scene;
use crate::camera::intrinsics;
use crate::error::{MvgError, Result};
use nalgebra::Vector3;
use std::f64::consts::TAU;

/// Geometry of protocol H.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseParams {
    /// Relative thickness of the point cloud: the points are uniform in the unit ball squashed
    /// by this factor along the cloud's normal `+z` (1 = a ball, 0 = a flat disc, 0.1 = "10 %
    /// non-planarity"). Default 1.
    pub non_planarity: f64,
    /// Focal lengths are uniform in `focal ± focal_spread` (px). Default 1000.
    pub focal: f64,
    /// Default 400.
    pub focal_spread: f64,
    /// Camera distance in scene diameters (the diameter is 2, the unit ball's). Default 5.
    pub diameters: f64,
    /// The angle between the optical axis and the cloud's normal is uniform in
    /// `tilt_degrees ± tilt_spread_degrees` (avoids the fronto-parallel degeneracy of flat
    /// scenes). Default 30 ± 15.
    pub tilt_degrees: f64,
    /// Default 15.
    pub tilt_spread_degrees: f64,
}

impl Default for PoseParams {
    fn default() -> Self {
        Self {
            non_planarity: 1.0,
            focal: 1000.0,
            focal_spread: 400.0,
            diameters: 5.0,
            tilt_degrees: 30.0,
            tilt_spread_degrees: 15.0,
        }
    }
}

/// Image side (px) of protocol H.
pub const POSE_IMAGE_SIDE: f64 = 512.0;

/// Protocol H (Triggs, ICCV'99, pose and calibration from 4 or 5 known points, §5;
/// docs/protocols.md).
///
/// Geometry: points uniform in the unit ball, then `z` scaled by `params.non_planarity`
/// (relative thickness along the normal `+z`; the points are exactly coplanar at 0). Each view
/// has its own focal length uniform in `1000 ± 400` px (principal point (256, 256), unit aspect,
/// zero skew, 512×512 images) and looks at the origin from `5` scene diameters (distance 10),
/// its optical axis at an angle uniform in `30 ± 15°` from the normal `−z`, azimuth uniform,
/// and a uniform random roll about the optical axis. The scene spans at most ±140 px.
///
/// Defaults: 1 view (≥ 1; several views are independent draws), 6 points (≥ 4), Gaussian noise
/// σ = 0.5 px. Random draws (geometry stream): the points, then per view focal, tilt, azimuth,
/// roll.
pub fn pose(params: &PoseParams, opts: &SynthOptions) -> Result<Scene> {
    let r = opts.resolve(
        Limits::at_least(1, 1),
        Limits::at_least(6, 4),
        Noise::Gaussian { sigma: 0.5 },
    )?;
    let p = params;
    if !(p.non_planarity.is_finite() && (0.0..=1.0).contains(&p.non_planarity)) {
        return Err(MvgError::argument(
            "non_planarity",
            format!("must be in [0, 1], got {}", p.non_planarity),
        ));
    }
    if !(p.focal_spread.is_finite()
        && p.focal_spread >= 0.0
        && p.focal.is_finite()
        && p.focal - p.focal_spread > 0.0)
    {
        return Err(MvgError::argument(
            "focal",
            "focal − focal_spread must be > 0",
        ));
    }
    if !(p.diameters.is_finite() && p.diameters > 0.5) {
        return Err(MvgError::argument(
            "diameters",
            format!("the camera must be outside the scene, got {}", p.diameters),
        ));
    }
    let (t0, dt) = (p.tilt_degrees, p.tilt_spread_degrees);
    if !(t0.is_finite() && dt.is_finite() && dt >= 0.0 && t0 - dt >= 0.0 && t0 + dt < 90.0) {
        return Err(MvgError::argument(
            "tilt_degrees",
            "the tilt range must lie in [0, 90)",
        ));
    }
    let mut rng = stream(r.seed, Stage::Geometry);
    let points: Vec<Vector3<f64>> = (0..r.points)
        .map(|_| {
            let q = in_ball(&mut rng, 1.0);
            Vector3::new(q.x, q.y, q.z * p.non_planarity)
        })
        .collect();
    let distance = 2.0 * p.diameters;
    let cameras = (0..r.views)
        .map(|_| {
            let f = uniform(&mut rng, p.focal - p.focal_spread, p.focal + p.focal_spread);
            let tilt = uniform(&mut rng, t0 - dt, t0 + dt).to_radians();
            let azimuth = uniform(&mut rng, 0.0, TAU);
            let roll = uniform(&mut rng, 0.0, TAU);
            let k = intrinsics(f, f, POSE_IMAGE_SIDE / 2.0, POSE_IMAGE_SIDE / 2.0, 0.0);
            let c = Vector3::new(
                tilt.sin() * azimuth.cos(),
                tilt.sin() * azimuth.sin(),
                tilt.cos(),
            ) * distance;
            // Any up direction ⟂ the axis will do: the roll randomizes it.
            let (up, _) = orthonormal_pair(&c.normalize());
            look_at(k, c, Vector3::zeros(), up, roll)
        })
        .collect::<Result<Vec<_>>>()?;
    finish(Geometry::square(cameras, points, POSE_IMAGE_SIDE), &r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_geometry() {
        for seed in 0..100 {
            let s = pose(
                &PoseParams::default(),
                &SynthOptions::seeded(seed).with_views(3),
            )
            .unwrap();
            assert_eq!((s.views(), s.points.len()), (3, 6));
            assert!(s.min_depth() > 0.0 && s.all_in_image());
            for c in &s.cameras {
                let f = c.k[(0, 0)];
                assert!((600.0..=1400.0).contains(&f));
                assert!((c.center().norm() - 10.0).abs() < 1e-9);
                let tilt = (c.center().z / 10.0).acos().to_degrees();
                assert!((15.0 - 1e-9..=45.0 + 1e-9).contains(&tilt));
            }
        }
    }

    #[test]
    fn flat_scenes() {
        let p = PoseParams {
            non_planarity: 0.0,
            ..PoseParams::default()
        };
        let s = pose(&p, &SynthOptions::seeded(2)).unwrap();
        assert!(s.points.iter().all(|x| x.z == 0.0));
        let p = PoseParams {
            non_planarity: 0.1,
            ..PoseParams::default()
        };
        let s = pose(&p, &SynthOptions::seeded(2).with_points(100)).unwrap();
        assert!(s.points.iter().all(|x| x.z.abs() <= 0.1));
        assert!(pose(
            &PoseParams::default(),
            &SynthOptions::default().with_points(3)
        )
        .is_err());
    }
}
