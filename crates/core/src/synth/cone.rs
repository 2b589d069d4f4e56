//! Protocol E (Triggs CVPR'97): identical wide-angle cameras in a cone of viewing directions.

use super::build::{finish, Geometry};
use super::options::{Limits, Noise, SynthOptions};
use super::sample::{in_ball, look_at, on_cap, stream, symmetric, uniform, Stage};
use super::scene::Scene;
use crate::camera::intrinsics;
use crate::error::{MvgError, Result};
use nalgebra::Vector3;

/// Geometry of protocol E.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConeParams {
    /// Focal length (px) of the identical cameras, principal point (256, 256), 512×512 images.
    /// Default 500 (a 54° field of view).
    pub focal: f64,
    /// Half-angle (degrees) of the cone of viewing directions. Default 30.
    pub cone_degrees: f64,
    /// Cyclotorsions (rotation about the optical axis) are uniform in `±torsion_degrees`.
    /// Default 30.
    pub torsion_degrees: f64,
    /// Nominal camera distance from the scene centre (the unit ball's radius is 1). Default 3.
    pub distance: f64,
    /// Relative spread of the distances: uniform in `distance · [1 − j, 1 + j]`. Default 0.1.
    pub distance_jitter: f64,
}

impl Default for ConeParams {
    fn default() -> Self {
        Self {
            focal: 500.0,
            cone_degrees: 30.0,
            torsion_degrees: 30.0,
            distance: 3.0,
            distance_jitter: 0.1,
        }
    }
}

/// Image side (px) of protocol E.
pub const CONE_IMAGE_SIDE: f64 = 512.0;

/// Protocol E (Triggs, CVPR'97, §5: absolute-quadric autocalibration; docs/protocols.md).
///
/// Geometry: points uniform in the unit ball; identical cameras
/// `K = [[500, 0, 256], [0, 500, 256], [0, 0, 1]]` (`params.focal`) on 512×512 images. Each
/// centre is at distance uniform in `3 · [0.9, 1.1]` from the origin, in a direction uniform on
/// the spherical cap of half-angle 30° about `−z` (`params.cone_degrees`), so the viewing
/// directions (towards the origin) lie within ±30° of `+z`; each camera looks at the origin
/// (world `−y` up) and is then rotated about its optical axis by a cyclotorsion uniform in ±30°
/// (`params.torsion_degrees`). With the defaults the scene fills a disc of radius ≤ 200 px
/// about the principal point.
///
/// Defaults: 6 views (≥ 2), 50 points (≥ 6), uniform noise ±1 px. Random draws (geometry
/// stream): the points, then per view: direction (2), distance, torsion.
pub fn cone(params: &ConeParams, opts: &SynthOptions) -> Result<Scene> {
    let r = opts.resolve(
        Limits::at_least(6, 2),
        Limits::at_least(50, 6),
        Noise::Uniform { half_width: 1.0 },
    )?;
    let finite_pos = |v: f64| v.is_finite() && v > 0.0;
    if !finite_pos(params.focal) {
        return Err(MvgError::argument(
            "focal",
            format!("must be finite and > 0, got {}", params.focal),
        ));
    }
    if !(params.cone_degrees.is_finite() && (0.0..=80.0).contains(&params.cone_degrees)) {
        return Err(MvgError::argument(
            "cone_degrees",
            format!("must be in [0, 80], got {}", params.cone_degrees),
        ));
    }
    if !(params.torsion_degrees.is_finite() && params.torsion_degrees >= 0.0) {
        return Err(MvgError::argument(
            "torsion_degrees",
            format!("must be finite and ≥ 0, got {}", params.torsion_degrees),
        ));
    }
    if !(params.distance_jitter.is_finite() && (0.0..1.0).contains(&params.distance_jitter)) {
        return Err(MvgError::argument(
            "distance_jitter",
            format!("must be in [0, 1), got {}", params.distance_jitter),
        ));
    }
    if !(params.distance.is_finite() && params.distance * (1.0 - params.distance_jitter) > 1.0) {
        return Err(MvgError::argument(
            "distance",
            "every camera must stay outside the unit ball",
        ));
    }
    let mut rng = stream(r.seed, Stage::Geometry);
    let points: Vec<Vector3<f64>> = (0..r.points).map(|_| in_ball(&mut rng, 1.0)).collect();
    let k = intrinsics(
        params.focal,
        params.focal,
        CONE_IMAGE_SIDE / 2.0,
        CONE_IMAGE_SIDE / 2.0,
        0.0,
    );
    let axis = -Vector3::z();
    let up = -Vector3::y();
    let cameras = (0..r.views)
        .map(|_| {
            let dir = on_cap(&mut rng, &axis, params.cone_degrees.to_radians());
            let j = params.distance_jitter;
            let d = params.distance * uniform(&mut rng, 1.0 - j, 1.0 + j);
            let torsion = symmetric(&mut rng, params.torsion_degrees.to_radians());
            look_at(k, dir * d, Vector3::zeros(), up, torsion)
        })
        .collect::<Result<Vec<_>>>()?;
    finish(Geometry::square(cameras, points, CONE_IMAGE_SIDE), &r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cameras_in_the_cone() {
        let p = ConeParams::default();
        for seed in 0..20 {
            let s = cone(&p, &SynthOptions::seeded(seed).with_points(200)).unwrap();
            assert_eq!(s.views(), 6);
            assert!(s.min_depth() > 0.0 && s.all_in_image());
            assert!(s.points.iter().all(|x| x.norm() <= 1.0));
            for c in &s.cameras {
                let centre = c.center();
                assert!((2.7 - 1e-12..=3.3 + 1e-12).contains(&centre.norm()));
                let axis = c.r.row(2).transpose();
                // Looks at the origin, within 30° of +z.
                assert!((axis + centre.normalize()).norm() < 1e-12);
                assert!(axis.z >= 30f64.to_radians().cos() - 1e-12);
                assert_eq!(c.k, s.cameras[0].k);
            }
        }
    }

    #[test]
    fn torsions_are_spread() {
        let s = cone(
            &ConeParams::default(),
            &SynthOptions::seeded(2).with_views(200),
        )
        .unwrap();
        // The camera x axis against the torsion-free one (horizontal, ⟂ world y).
        let angles: Vec<f64> = s
            .cameras
            .iter()
            .map(|c| {
                let z = c.r.row(2).transpose();
                let x0 = super::super::sample::look_along(&z, &-Vector3::y())
                    .unwrap()
                    .row(0)
                    .transpose();
                let x = c.r.row(0).transpose();
                x.dot(&x0).clamp(-1.0, 1.0).acos().to_degrees()
            })
            .collect();
        assert!(angles.iter().all(|a| *a <= 30.0 + 1e-6));
        assert!(angles.iter().any(|a| *a > 25.0));
    }
}
