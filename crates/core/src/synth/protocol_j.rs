//! Protocol J (docs/protocols.md; Triggs, SMILE'98, §5): the two- to four-view scenes of the ground-truth feature
//! residual experiment ([`crate::metrics::gfr_fundamental`]), and its gross outliers.
//!
//! Cameras with `f = 1000 px` view a `1000 × 1000` px image, the scene about 10 units away.
//! *Strong* geometry fills a depth volume (depth 8–12 units across the field of view); *weak*
//! geometry puts the points on a plane at depth 10 with an out-of-plane scatter of 1 % of the
//! depth; *planar* puts them exactly on that (slanted) plane. *Forward* motion moves the second
//! (and third) camera 1.5 units towards the scene (epipoles inside the image); *lateral*
//! motion moves it 1.5 units sideways.
//!
//! One ChaCha8 stream of the seed draws, in order, the camera jitters and rolls, the points
//! (rejecting those out of any view) and the noise; [`inject_outliers`] draws from its own
//! stream of the seed.

use crate::camera::{intrinsics, MetricCamera};
use crate::error::{MvgError, Result};
use crate::geom::{Mat3, Vec2};
use nalgebra::{Rotation3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Scene depth structure of a protocol-J trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Geometry {
    /// Points filling a depth volume.
    Strong,
    /// Points on a plane with 1 % out-of-plane scatter (near-degenerate for F).
    Weak,
    /// Points exactly on a plane (the homography case).
    Planar,
}

/// Camera motion between the views of a protocol-J trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Towards the scene: epipoles inside the image.
    Forward,
    /// Sideways: epipoles far outside the image.
    Lateral,
}

/// One seeded protocol-J trial: the cameras, the noise-free and the noisy image points.
#[derive(Debug, Clone)]
pub struct Trial {
    /// The metric cameras (first at the origin looking down +z).
    pub cameras: Vec<MetricCamera>,
    /// The 3D points (world = first camera frame).
    pub points: Vec<Vector3<f64>>,
    /// Noise-free projections, `clean[view][point]`.
    pub clean: Vec<Vec<Vec2>>,
    /// Projections with Gaussian noise of σ px per coordinate.
    pub noisy: Vec<Vec<Vec2>>,
    /// The noise level σ (px).
    pub sigma: f64,
}

/// Focal length and image size of the protocol-J cameras.
pub const FOCAL_PX: f64 = 1000.0;
/// Image side (px); the principal point is at the centre.
pub const IMAGE_PX: f64 = 1000.0;

/// A seeded trial with `views` (2 to 4) cameras and `n` points visible in all of them, with
/// Gaussian noise of `sigma` px per coordinate.
///
/// Errors: [`MvgError::InvalidInput`] for another number of views or a negative or
/// non-finite `sigma`; [`MvgError::Degenerate`] when the points keep falling out of view.
pub fn trial(
    views: usize,
    geometry: Geometry,
    motion: Motion,
    n: usize,
    sigma: f64,
    seed: u64,
) -> Result<Trial> {
    if !(2..=4).contains(&views) {
        return Err(MvgError::argument("views", "protocol J uses 2 to 4 views"));
    }
    if !(sigma.is_finite() && sigma >= 0.0) {
        return Err(MvgError::argument(
            "sigma",
            "the noise level must be finite and ≥ 0",
        ));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let k = intrinsics(FOCAL_PX, FOCAL_PX, IMAGE_PX / 2.0, IMAGE_PX / 2.0, 0.0);
    let mut cameras = vec![MetricCamera {
        k,
        r: Mat3::identity(),
        t: Vector3::zeros(),
    }];
    for v in 1..views {
        let step = 1.5 * v as f64;
        let jitter = Vector3::new(
            0.1 * rng.random::<f64>() - 0.05,
            0.1 * rng.random::<f64>() - 0.05,
            0.1 * rng.random::<f64>() - 0.05,
        );
        let (c, target) = match motion {
            Motion::Forward => (
                Vector3::new(0.0, 0.0, step) + jitter,
                Vector3::new(0.0, 0.0, 10.0),
            ),
            Motion::Lateral => (
                Vector3::new(step, 0.0, 0.0) + jitter,
                Vector3::new(step * 0.5, 0.0, 10.0),
            ),
        };
        let roll =
            Rotation3::from_axis_angle(&Vector3::z_axis(), 0.05 * (rng.random::<f64>() - 0.5));
        let cam = MetricCamera::look_at(k, c, target, -Vector3::y())
            .ok_or_else(|| MvgError::argument("motion", "degenerate camera placement"))?;
        cameras.push(MetricCamera {
            k,
            r: roll.matrix() * cam.r,
            t: roll.matrix() * cam.t,
        });
    }
    let half_fov = 0.4 * IMAGE_PX / FOCAL_PX;
    let mut clean = vec![Vec::with_capacity(n); views];
    let mut world = Vec::with_capacity(n);
    let mut points = 0;
    let mut attempts = 0;
    while points < n {
        attempts += 1;
        if attempts > 1000 * n.max(1) {
            return Err(MvgError::degenerate(
                "the protocol-J scene keeps points out of view",
                "use fewer views or lateral motion",
            ));
        }
        let depth = match geometry {
            Geometry::Strong => 8.0 + 4.0 * rng.random::<f64>(),
            Geometry::Weak => 10.0 + 0.1 * rng.sample::<f64, _>(StandardNormal),
            Geometry::Planar => 10.0,
        };
        let (u, v) = (
            half_fov * (2.0 * rng.random::<f64>() - 1.0),
            half_fov * (2.0 * rng.random::<f64>() - 1.0),
        );
        // The plane of the weak and planar scenes is slanted, so the homography is general.
        let z = match geometry {
            Geometry::Strong => depth,
            _ => depth / (1.0 + 0.3 * u),
        };
        let x = Vector3::new(u * z, v * z, z);
        let projected: Option<Vec<Vec2>> = cameras
            .iter()
            .map(|c| {
                let p = c.k * (c.r * x + c.t);
                (p.z > 0.0).then(|| Vec2::new(p.x / p.z, p.y / p.z))
            })
            .collect();
        if let Some(px) = projected {
            if px
                .iter()
                .all(|p| p.x >= 0.0 && p.y >= 0.0 && p.x <= IMAGE_PX && p.y <= IMAGE_PX)
            {
                for (view, p) in px.into_iter().enumerate() {
                    clean[view].push(p);
                }
                world.push(x);
                points += 1;
            }
        }
    }
    let noisy = clean
        .iter()
        .map(|view| {
            view.iter()
                .map(|p| {
                    let dx: f64 = rng.sample(StandardNormal);
                    let dy: f64 = rng.sample(StandardNormal);
                    Vec2::new(p.x + sigma * dx, p.y + sigma * dy)
                })
                .collect()
        })
        .collect();
    Ok(Trial {
        cameras,
        points: world,
        clean,
        noisy,
        sigma,
    })
}

/// Gross outliers for the robust rows of protocol J: for a seeded random `fraction` of the
/// correspondences (rounded, at most all), the point of one randomly chosen view is replaced
/// by a point uniform in the `IMAGE_PX` square. Returns the true-inlier mask.
pub fn inject_outliers(noisy: &mut [Vec<Vec2>], fraction: f64, seed: u64) -> Vec<bool> {
    let n = noisy.first().map_or(0, Vec::len);
    let m = ((fraction * n as f64).round() as usize).min(n);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6f75_746c_6965_7273);
    let mut order: Vec<usize> = (0..n).collect();
    for k in 0..m {
        let r = rng.random_range(k..n);
        order.swap(k, r);
    }
    let mut inlier = vec![true; n];
    for &k in &order[..m] {
        inlier[k] = false;
        let view = rng.random_range(0..noisy.len());
        noisy[view][k] = Vec2::new(
            IMAGE_PX * rng.random::<f64>(),
            IMAGE_PX * rng.random::<f64>(),
        );
    }
    inlier
}
