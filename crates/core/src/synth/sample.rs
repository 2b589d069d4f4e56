//! Random streams and the small geometric samplers every generator shares.
//!
//! Each stage of a scene (geometry, noise, missing data, outliers, lines) draws from its own
//! ChaCha8 stream: the same `seed`, a different stream number. The stages are therefore
//! independent of one another: changing the noise level or the missing-data pattern leaves the
//! geometry (and the other stages) of a seed unchanged.

use crate::camera::MetricCamera;
use crate::error::{MvgError, Result};
use crate::geom::Mat3;
use nalgebra::{Rotation3, Unit, Vector2, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// The independent random streams of one scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Stage {
    Geometry = 0,
    Noise = 1,
    Missing = 2,
    Outliers = 3,
    Lines = 4,
}

/// The ChaCha8 stream of `stage` for `seed`.
pub(crate) fn stream(seed: u64, stage: Stage) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stage as u64);
    rng
}

/// Uniform on `[a, b)`.
pub(crate) fn uniform(rng: &mut ChaCha8Rng, a: f64, b: f64) -> f64 {
    a + (b - a) * rng.random::<f64>()
}

/// An index uniform in `0..n` (`n > 0`).
pub(crate) fn index(rng: &mut ChaCha8Rng, n: usize) -> usize {
    rng.random_range(0..n)
}

/// Uniform on `[−h, h]`.
pub(crate) fn symmetric(rng: &mut ChaCha8Rng, h: f64) -> f64 {
    uniform(rng, -h, h)
}

/// A standard normal variate.
pub(crate) fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

/// A normal variate of standard deviation `sd`, redrawn until it lies within `±k sd`.
pub(crate) fn truncated_normal(rng: &mut ChaCha8Rng, sd: f64, k: f64) -> f64 {
    loop {
        let z = standard_normal(rng);
        if z.abs() <= k {
            return sd * z;
        }
    }
}

/// Uniform in the cube `[−h, h]³`.
pub(crate) fn in_cube(rng: &mut ChaCha8Rng, h: f64) -> Vector3<f64> {
    let x = symmetric(rng, h);
    let y = symmetric(rng, h);
    let z = symmetric(rng, h);
    Vector3::new(x, y, z)
}

/// Uniform in the ball of radius `r` about the origin (rejection from the cube).
pub(crate) fn in_ball(rng: &mut ChaCha8Rng, r: f64) -> Vector3<f64> {
    loop {
        let p = in_cube(rng, 1.0);
        if p.norm_squared() <= 1.0 {
            return p * r;
        }
    }
}

/// Uniform in the disc of radius `r` about the origin (rejection from the square).
pub(crate) fn in_disc(rng: &mut ChaCha8Rng, r: f64) -> Vector2<f64> {
    loop {
        let x = symmetric(rng, 1.0);
        let y = symmetric(rng, 1.0);
        if x * x + y * y <= 1.0 {
            return Vector2::new(x, y) * r;
        }
    }
}

/// A unit vector uniform (in area) on the spherical cap of half-angle `half_angle` (radians)
/// about the unit vector `axis`.
pub(crate) fn on_cap(rng: &mut ChaCha8Rng, axis: &Vector3<f64>, half_angle: f64) -> Vector3<f64> {
    let cos_t = uniform(rng, half_angle.cos(), 1.0);
    let phi = uniform(rng, 0.0, std::f64::consts::TAU);
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let (u, v) = orthonormal_pair(axis);
    axis * cos_t + (u * phi.cos() + v * phi.sin()) * sin_t
}

/// Two unit vectors completing the unit vector `a` to a right-handed orthonormal basis `(u, v, a)`.
pub(crate) fn orthonormal_pair(a: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if a.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let u = helper.cross(a).normalize();
    let v = a.cross(&u);
    (u, v)
}

/// The rotation by `angle` (radians, right-handed) about `axis`.
pub(crate) fn rotation(axis: &Vector3<f64>, angle: f64) -> Mat3 {
    Rotation3::from_axis_angle(&Unit::new_normalize(*axis), angle).into_inner()
}

/// World-to-camera rotation of a camera looking along `dir`, with the world direction `up`
/// appearing upwards in the image (image `x` right, `y` down, `z` forward).
///
/// Rows of `R`: `y = −(up − (up·z) z)/‖…‖`, `x = y × z`, `z = dir/‖dir‖`.
pub(crate) fn look_along(dir: &Vector3<f64>, up: &Vector3<f64>) -> Result<Mat3> {
    let z = dir
        .try_normalize(1e-12)
        .ok_or_else(|| MvgError::argument("geometry", "a camera has a zero viewing direction"))?;
    let y = (-(up - z * up.dot(&z)))
        .try_normalize(1e-9)
        .ok_or_else(|| MvgError::argument("geometry", "a camera looks along its `up` direction"))?;
    let x = y.cross(&z);
    Ok(Mat3::from_rows(&[
        x.transpose(),
        y.transpose(),
        z.transpose(),
    ]))
}

/// Camera with intrinsics `k` at `c` looking at `target`, `up` appearing upwards, then rotated
/// by `roll` radians about its optical axis (cyclotorsion; positive turns the image content
/// clockwise as seen on screen, i.e. camera `x` towards camera `y`).
pub(crate) fn look_at(
    k: Mat3,
    c: Vector3<f64>,
    target: Vector3<f64>,
    up: Vector3<f64>,
    roll: f64,
) -> Result<MetricCamera> {
    let r = look_along(&(target - c), &up)?;
    let r = if roll == 0.0 {
        r
    } else {
        rotation(&Vector3::z(), -roll) * r
    };
    Ok(MetricCamera::from_center(k, r, c))
}

/// `n` values equally spaced on `[a, b]` (`a` alone when `n = 1`).
pub(crate) fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![a],
        _ => (0..n)
            .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::intrinsics;

    #[test]
    fn streams_are_independent_and_reproducible() {
        let a: Vec<f64> = (0..4)
            .map(|_| stream(7, Stage::Geometry).random::<f64>())
            .collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        let mut g = stream(7, Stage::Geometry);
        let mut n = stream(7, Stage::Noise);
        assert_ne!(g.random::<f64>(), n.random::<f64>());
    }

    #[test]
    fn samplers_stay_in_their_sets() {
        let mut rng = stream(1, Stage::Geometry);
        for _ in 0..1000 {
            assert!(in_ball(&mut rng, 2.0).norm() <= 2.0);
            assert!(in_cube(&mut rng, 1.5).amax() <= 1.5);
            assert!(in_disc(&mut rng, 3.0).norm() <= 3.0);
            let axis = Vector3::new(1.0, 2.0, -2.0).normalize();
            let d = on_cap(&mut rng, &axis, 0.5);
            assert!((d.norm() - 1.0).abs() < 1e-12 && d.dot(&axis) >= 0.5f64.cos() - 1e-12);
            assert!(truncated_normal(&mut rng, 2.0, 1.5).abs() <= 3.0);
        }
    }

    #[test]
    fn look_at_convention() {
        let k = intrinsics(100.0, 100.0, 0.0, 0.0, 0.0);
        let up = Vector3::new(0.0, 0.0, 1.0);
        let cam = look_at(k, Vector3::new(0.0, -5.0, 0.0), Vector3::zeros(), up, 0.0).unwrap();
        assert!((cam.r.determinant() - 1.0).abs() < 1e-12);
        assert!(cam.depth(&Vector3::zeros()) > 0.0);
        // A point above the target appears above the image centre (smaller y).
        let x = cam.projection() * nalgebra::Vector4::new(0.0, 0.0, 1.0, 1.0);
        assert!(x.y / x.z < 0.0);
        // Roll keeps the optical axis and the centre.
        let rolled = look_at(k, Vector3::new(0.0, -5.0, 0.0), Vector3::zeros(), up, 0.3).unwrap();
        assert!((rolled.r.row(2) - cam.r.row(2)).norm() < 1e-12);
        assert!((rolled.center() - cam.center()).norm() < 1e-12);
        assert!(look_along(&Vector3::z(), &Vector3::z()).is_err());
        assert_eq!(linspace(0.0, 1.0, 3), vec![0.0, 0.5, 1.0]);
    }
}
