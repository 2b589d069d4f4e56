//! Protocol B (Sturm & Triggs, ECCV'96): lateral, toward and circular camera motions.

use super::build::{finish, Geometry};
use super::options::{Limits, Noise, SynthOptions};
use super::sample::{in_ball, linspace, look_at, stream, Stage};
use super::scene::Scene;
use crate::camera::intrinsics;
use crate::error::Result;
use nalgebra::Vector3;
use std::f64::consts::PI;

/// The camera motion of protocol B. All three trajectories have the same length
/// `L = 100π` (a quarter circle of radius 200).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Centres on a segment of length `L` perpendicular to the line of sight, at distance 200
    /// from the sphere centre, all optical axes parallel (along `+z`).
    Lateral,
    /// Centres on the optical axis through the sphere centre, from distance `200 + L` (first
    /// view) to `200` (last view), looking at the centre.
    Toward,
    /// Centres on a quarter circle of radius 200 about the sphere centre (in the `y = 0`
    /// plane), looking at the centre.
    Circular,
}

/// Sphere radius (world units).
pub const SPHERE_RADIUS: f64 = 100.0;
/// Camera-to-centre distance (for `Toward`, the distance of the last view).
pub const DISTANCE: f64 = 200.0;
/// Focal length (px): `K = diag(1000, 1000, 1)`.
pub const FOCAL: f64 = 1000.0;
/// Nominal image side (px) of protocol B, centred on the principal point `(0, 0)`: the image
/// is `[−2000, 2000]²`, which holds every projection of the three motions.
pub const IMAGE_SIDE: f64 = 4000.0;

/// Protocol B (Sturm & Triggs, ECCV'96, §4.1; docs/protocols.md).
///
/// Geometry: `K = diag(1000, 1000, 1)` (principal point at the origin, so image coordinates
/// are centred: `image_origin = (−2000, −2000)`, `image_size = (4000, 4000)`); points uniform in
/// the ball of radius 100 about the world origin; the camera-to-centre distance is 200 and the
/// trajectory length `L = 100π` for every [`Motion`], views equally spaced along it (middle of
/// the trajectory on the `−z` axis, optical axes towards `+z`, world `−y` up in the images).
///
/// Defaults: 10 views (≥ 2), 50 points (≥ 6), Gaussian noise σ = 1 px.
/// Random draws (geometry stream): the points, `x, y, z` each, by rejection from the cube.
pub fn sturm_triggs(motion: Motion, opts: &SynthOptions) -> Result<Scene> {
    let r = opts.resolve(
        Limits::at_least(10, 2),
        Limits::at_least(50, 6),
        Noise::Gaussian { sigma: 1.0 },
    )?;
    let mut rng = stream(r.seed, Stage::Geometry);
    let points: Vec<Vector3<f64>> = (0..r.points)
        .map(|_| in_ball(&mut rng, SPHERE_RADIUS))
        .collect();
    let k = intrinsics(FOCAL, FOCAL, 0.0, 0.0, 0.0);
    let up = Vector3::new(0.0, -1.0, 0.0);
    let length = PI * DISTANCE / 2.0;
    let cameras = match motion {
        Motion::Lateral => linspace(-length / 2.0, length / 2.0, r.views)
            .into_iter()
            .map(|x| {
                let c = Vector3::new(x, 0.0, -DISTANCE);
                look_at(k, c, c + Vector3::z(), up, 0.0)
            })
            .collect::<Result<Vec<_>>>()?,
        Motion::Toward => linspace(DISTANCE + length, DISTANCE, r.views)
            .into_iter()
            .map(|d| look_at(k, Vector3::new(0.0, 0.0, -d), Vector3::zeros(), up, 0.0))
            .collect::<Result<Vec<_>>>()?,
        Motion::Circular => linspace(-PI / 4.0, PI / 4.0, r.views)
            .into_iter()
            .map(|a| {
                let c = Vector3::new(a.sin(), 0.0, -a.cos()) * DISTANCE;
                look_at(k, c, Vector3::zeros(), up, 0.0)
            })
            .collect::<Result<Vec<_>>>()?,
    };
    let half = IMAGE_SIDE / 2.0;
    finish(
        Geometry {
            cameras,
            points,
            image_size: (IMAGE_SIDE, IMAGE_SIDE),
            image_origin: (-half, -half),
            plane: None,
        },
        &r,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectories_have_the_stated_geometry() {
        let length = PI * DISTANCE / 2.0;
        for motion in [Motion::Lateral, Motion::Toward, Motion::Circular] {
            let s = sturm_triggs(motion, &SynthOptions::seeded(1).with_points(500)).unwrap();
            assert_eq!((s.views(), s.points.len()), (10, 500));
            assert!(s.points.iter().all(|p| p.norm() <= SPHERE_RADIUS));
            assert!(s.min_depth() > 0.0);
            assert!(s.all_in_image(), "{motion:?}");
            // Equal spacing and total trajectory length L.
            let c: Vec<Vector3<f64>> = s.cameras.iter().map(|c| c.center()).collect();
            let steps: Vec<f64> = c.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
            let total: f64 = match motion {
                Motion::Circular => {
                    let a = c[0].normalize().dot(&c[9].normalize()).acos();
                    a * DISTANCE
                }
                _ => (c[9] - c[0]).norm(),
            };
            assert!(
                (total - length).abs() < 1e-9 * length,
                "{motion:?}: {total}"
            );
            assert!(steps.iter().all(|s| (s - steps[0]).abs() < 1e-9 * steps[0]));
            match motion {
                Motion::Lateral => {
                    assert!(c.iter().all(|c| (c.z + DISTANCE).abs() < 1e-9));
                    assert!(s
                        .cameras
                        .iter()
                        .all(|cam| (cam.r.row(2).transpose() - Vector3::z()).norm() < 1e-12));
                }
                Motion::Toward => assert!(
                    (c[9].norm() - DISTANCE).abs() < 1e-9
                        && (c[0].norm() - DISTANCE - length).abs() < 1e-9
                ),
                Motion::Circular => assert!(c.iter().all(|c| (c.norm() - DISTANCE).abs() < 1e-9)),
            }
            assert_eq!(s.cameras[0].k, intrinsics(1000.0, 1000.0, 0.0, 0.0, 0.0));
        }
    }
}
