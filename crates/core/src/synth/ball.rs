//! Seeded scenes of the tensor-estimation tests (trifocal and quadrifocal): cameras looking
//! at a unit ball of points and lines from about 4 units.

use crate::camera::{intrinsics, MetricCamera};
use crate::geom::{Mat34, Vec2, Vec3, Vec4};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A scene: cameras, world points, world lines (pairs of points).
pub struct TestScene {
    pub cameras: Vec<Mat34>,
    pub points: Vec<Vec4>,
    pub lines: Vec<(Vec4, Vec4)>,
}

fn in_ball(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    loop {
        let p = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if p.norm() <= 1.0 {
            return p;
        }
    }
}

/// `views` cameras (focal 800 px, 640×480 images, principal point jittered), centres at
/// distance 3.5–4.5 in directions within about 40° of −z, each looking at a point near the
/// origin; `n` points and `nl` lines in the unit ball.
pub fn scene(seed: u64, views: usize, n: usize, nl: usize) -> TestScene {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let points = (0..n)
        .map(|_| in_ball(&mut rng).push(1.0))
        .collect::<Vec<_>>();
    let lines = (0..nl)
        .map(|_| (in_ball(&mut rng).push(1.0), in_ball(&mut rng).push(1.0)))
        .collect();
    let cameras = (0..views)
        .map(|_| {
            let dir = Vector3::new(
                rng.random_range(-0.8..0.8),
                rng.random_range(-0.8..0.8),
                -1.0,
            )
            .normalize();
            let c = dir * rng.random_range(3.5..4.5);
            let target = in_ball(&mut rng) * 0.2;
            let k = intrinsics(
                800.0 * rng.random_range(0.9..1.1),
                800.0 * rng.random_range(0.9..1.1),
                320.0 + rng.random_range(-20.0..20.0),
                240.0 + rng.random_range(-20.0..20.0),
                0.0,
            );
            MetricCamera::look_at(k, c, target, -Vector3::y())
                .expect("the viewing direction is never vertical")
                .projection()
        })
        .collect();
    TestScene {
        cameras,
        points,
        lines,
    }
}

impl TestScene {
    /// Pixel projection of point `p` in view `v`.
    pub fn project(&self, v: usize, p: usize) -> Vec2 {
        let y = self.cameras[v] * self.points[p];
        Vec2::new(y.x / y.z, y.y / y.z)
    }

    /// Noise-free image of line `l` in view `v`, unit norm.
    pub fn line_image(&self, v: usize, l: usize) -> Vec3 {
        let (a, b) = self.lines[l];
        let l = (self.cameras[v] * a).cross(&(self.cameras[v] * b));
        l / l.norm()
    }

    /// Projections of every point in view `v`, plus Gaussian noise of `sigma` px.
    pub fn noisy_view(&self, v: usize, sigma: f64, rng: &mut ChaCha8Rng) -> Vec<Vec2> {
        (0..self.points.len())
            .map(|p| self.project(v, p) + Vec2::new(gauss(rng), gauss(rng)) * sigma)
            .collect()
    }
}

/// A standard normal variate (Box–Muller).
pub fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let u: f64 = rng.random_range(f64::EPSILON..1.0);
    let v: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}
