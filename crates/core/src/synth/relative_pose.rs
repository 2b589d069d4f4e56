//! Calibrated two-view problems with a random relative pose, in normalized image coordinates
//! (`x = K⁻¹ x_px`): the scenes of the minimal and linear essential-matrix solvers.
//!
//! Camera `i` is `[I | 0]`, camera `j` is `[R | t]` with `‖t‖ = 1`; a point `X` (camera `i`'s
//! frame) is seen at `x_i = (X_x/X_z, X_y/X_z)` and `x_j` likewise from `R X + t`. Every point
//! lies at depth > 0.5 in both cameras. The images are noise-free: the tests add the noise of
//! their experiment.
//!
//! One ChaCha8 stream of the seed draws, in order: the rotation angle (uniform in `[0, 0.5)`
//! rad) and axis, the baseline direction, the plane's normal and distance, then the points
//! (rejecting those at depth ≤ 0.5 in either camera).

use crate::geom::{Mat3, Vec2, Vec3};
use nalgebra::{Rotation3, Unit};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;

/// The direction of the baseline `t`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Baseline {
    /// Uniform random direction.
    General,
    /// Along the optical axis (forward or backward, within 3°): epipoles near the image centre.
    Forward,
    /// In the image plane (within 3°): epipoles at infinity.
    Sideways,
}

impl Baseline {
    /// Every baseline, in declaration order.
    pub const ALL: [Baseline; 3] = [Baseline::General, Baseline::Forward, Baseline::Sideways];
}

/// The structure of the scene points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Structure {
    /// Depths uniform in `[2, 8)` in camera `i`, inside a 53° field of view.
    Volume,
    /// A random plane facing camera `i` (normal within 30° of the optical axis) at distance
    /// 4–6, 4 × 4 units, the points scattered off it by up to ± this thickness times 2 units
    /// (0: exactly planar).
    NearPlanar(f64),
}

/// A calibrated two-view problem: the true relative pose and `n` noise-free correspondences.
#[derive(Debug, Clone)]
pub struct CalibratedPair {
    /// Rotation from camera `i`'s frame to camera `j`'s.
    pub r: Mat3,
    /// Unit translation in camera `j`'s frame (the image of `i`'s centre in `j`).
    pub t: Vec3,
    /// Normalized image points in view `i`.
    pub xi: Vec<Vec2>,
    /// Normalized image points in view `j`.
    pub xj: Vec<Vec2>,
}

/// A seeded calibrated two-view problem of `n` correspondences (see the module docs).
pub fn calibrated_pair(
    n: usize,
    baseline: Baseline,
    structure: Structure,
    seed: u64,
) -> CalibratedPair {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let angle = rng.random_range(0.0..0.5);
    let axis = Unit::new_normalize(random_unit(&mut rng));
    let r = Rotation3::from_axis_angle(&axis, angle).into_inner();
    let wobble = 0.05 * random_unit(&mut rng);
    let t = match baseline {
        Baseline::General => random_unit(&mut rng),
        Baseline::Forward => {
            let s = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            (Vec3::z() * s + wobble).normalize()
        }
        Baseline::Sideways => {
            let phi = rng.random_range(0.0..TAU);
            (Vec3::new(phi.cos(), phi.sin(), 0.0) + wobble).normalize()
        }
    };
    let normal = (Vec3::z() + 0.5 * random_unit(&mut rng)).normalize();
    let helper = if normal.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let e1 = helper.cross(&normal).normalize();
    let e2 = normal.cross(&e1);
    let centre = Vec3::new(0.0, 0.0, rng.random_range(4.0..6.0));
    let (mut xi, mut xj) = (Vec::with_capacity(n), Vec::with_capacity(n));
    while xi.len() < n {
        let p = match structure {
            Structure::Volume => {
                let d = rng.random_range(2.0..8.0);
                Vec3::new(
                    rng.random_range(-0.5..0.5) * d,
                    rng.random_range(-0.5..0.5) * d,
                    d,
                )
            }
            Structure::NearPlanar(thickness) => {
                centre
                    + rng.random_range(-2.0..2.0) * e1
                    + rng.random_range(-2.0..2.0) * e2
                    + 2.0 * thickness * rng.random_range(-1.0..1.0) * normal
            }
        };
        let q = r * p + t;
        if p.z > 0.5 && q.z > 0.5 {
            xi.push(Vec2::new(p.x / p.z, p.y / p.z));
            xj.push(Vec2::new(q.x / q.z, q.y / q.z));
        }
    }
    CalibratedPair { r, t, xi, xj }
}

/// A direction uniform on the unit sphere (rejection from the unit ball, away from 0).
fn random_unit(rng: &mut ChaCha8Rng) -> Vec3 {
    loop {
        let v = Vec3::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let n = v.norm();
        if n > 0.1 && n < 1.0 {
            return v / n;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_are_in_front_and_match_the_pose() {
        for (k, baseline) in Baseline::ALL.into_iter().enumerate() {
            for structure in [Structure::Volume, Structure::NearPlanar(0.0)] {
                let p = calibrated_pair(20, baseline, structure, k as u64);
                assert_eq!(p.xi.len(), 20);
                assert!((p.t.norm() - 1.0).abs() < 1e-12);
                assert!((p.r.transpose() * p.r - Mat3::identity()).norm() < 1e-12);
                // The epipolar constraint x_jᵀ [t]× R x_i = 0.
                let e = p.t.cross_matrix() * p.r;
                for (a, b) in p.xi.iter().zip(&p.xj) {
                    let r = Vec3::new(b.x, b.y, 1.0).dot(&(e * Vec3::new(a.x, a.y, 1.0)));
                    assert!(r.abs() < 1e-12, "{baseline:?} {structure:?}: {r}");
                }
            }
        }
        let again = calibrated_pair(20, Baseline::General, Structure::Volume, 0);
        assert_eq!(
            again.xi,
            calibrated_pair(20, Baseline::General, Structure::Volume, 0).xi
        );
    }

    #[test]
    fn the_baseline_follows_its_class() {
        for seed in 0..20 {
            let f = calibrated_pair(1, Baseline::Forward, Structure::Volume, seed);
            assert!(f.t.z.abs() > 0.998, "{}", f.t);
            let s = calibrated_pair(1, Baseline::Sideways, Structure::Volume, seed);
            assert!(s.t.z.abs() < 0.06, "{}", s.t);
        }
    }
}
