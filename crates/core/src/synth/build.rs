//! Assemble a [`Scene`] from true geometry: project, check cheirality, then apply noise, missing
//! data and outliers, each from its own random stream.

use super::missing;
use super::noise::{add_noise, add_outliers, draw2};
use super::options::{Noise, Resolved};
use super::sample::{stream, Stage};
use super::scene::Scene;
use crate::camera::MetricCamera;
use crate::error::{MvgError, Result};
use crate::geom::{hom, Vec2, Vec3, Vec4};
use crate::tracks::Tracks;
use nalgebra::Vector3;
use rand_chacha::ChaCha8Rng;

/// The true geometry a generator produces.
pub(crate) struct Geometry {
    pub cameras: Vec<MetricCamera>,
    pub points: Vec<Vector3<f64>>,
    pub image_size: (f64, f64),
    /// Top-left corner of the image; `(0, 0)` for the usual pixel frame.
    pub image_origin: (f64, f64),
    pub plane: Option<Vec4>,
}

impl Geometry {
    /// Cameras and points seen on a `side × side` image in the usual pixel frame, no plane.
    pub fn square(cameras: Vec<MetricCamera>, points: Vec<Vector3<f64>>, side: f64) -> Self {
        Self {
            cameras,
            points,
            image_size: (side, side),
            image_origin: (0.0, 0.0),
            plane: None,
        }
    }
}

/// The pixel projection of `x` by `camera`.
pub(crate) fn project(camera: &MetricCamera, x: &Vector3<f64>) -> Vec2 {
    let y = camera.k * (camera.r * x + camera.t);
    Vec2::new(y.x / y.z, y.y / y.z)
}

/// Complete clean tracks: every point projected into every camera.
pub(crate) fn project_all(cameras: &[MetricCamera], points: &[Vector3<f64>]) -> Tracks {
    let mut t = Tracks::new(cameras.len(), points.len());
    for (i, c) in cameras.iter().enumerate() {
        for (j, x) in points.iter().enumerate() {
            t.set(i, j, project(c, x));
        }
    }
    t
}

/// Error unless every point lies strictly in front of every camera.
pub(crate) fn check_cheirality(
    cameras: &[MetricCamera],
    points: &[Vector3<f64>],
    what: &str,
) -> Result<()> {
    for (i, c) in cameras.iter().enumerate() {
        for (j, x) in points.iter().enumerate() {
            let d = c.depth(x);
            if d.is_nan() || d <= 0.0 {
                return Err(MvgError::argument(
                    "geometry",
                    format!("{what} {j} is behind camera {i} (depth {d:.3e}); reduce the angles or move the cameras back"),
                ));
            }
        }
    }
    Ok(())
}

/// Project `geometry` and apply the noise, missing-data and outlier stages of `opts`.
pub(crate) fn finish(geometry: Geometry, opts: &Resolved) -> Result<Scene> {
    check_cheirality(&geometry.cameras, &geometry.points, "point")?;
    let full = project_all(&geometry.cameras, &geometry.points);
    let mut tracks = add_noise(&full, &opts.noise, &mut stream(opts.seed, Stage::Noise));
    let seen = missing::visibility(
        &opts.missing,
        full.views(),
        full.tracks(),
        &mut stream(opts.seed, Stage::Missing),
    );
    let mut clean = full;
    missing::apply(&mut clean, &seen);
    missing::apply(&mut tracks, &seen);
    let outliers = add_outliers(
        &mut tracks,
        &clean,
        &opts.outliers,
        &mut stream(opts.seed, Stage::Outliers),
    );
    Ok(Scene {
        line_images: vec![Vec::new(); geometry.cameras.len()],
        cameras: geometry.cameras,
        points: geometry.points,
        clean,
        tracks,
        outliers,
        image_size: geometry.image_size,
        image_origin: geometry.image_origin,
        plane: geometry.plane,
        lines: Vec::new(),
        noise: opts.noise,
        seed: opts.seed,
    })
}

/// Add line segments to `scene`: each view sees every segment as the line through its two
/// projected endpoints, each endpoint perturbed by `noise` drawn from `rng` (view by view, line
/// by line, endpoint A then B).
pub(crate) fn add_lines(
    scene: &mut Scene,
    lines: Vec<(Vector3<f64>, Vector3<f64>)>,
    noise: &Noise,
    rng: &mut ChaCha8Rng,
) -> Result<()> {
    let ends: Vec<Vector3<f64>> = lines.iter().flat_map(|(a, b)| [*a, *b]).collect();
    check_cheirality(&scene.cameras, &ends, "line endpoint")?;
    scene.line_images = scene
        .cameras
        .iter()
        .map(|c| {
            lines
                .iter()
                .map(|(a, b)| {
                    let xa = project(c, a) + draw2(noise, rng);
                    let xb = project(c, b) + draw2(noise, rng);
                    let l: Vec3 = hom(&xa).cross(&hom(&xb));
                    let s = l.x.hypot(l.y);
                    (s > 1e-12 * (1.0 + l.z.abs())).then(|| l / s)
                })
                .collect()
        })
        .collect();
    scene.lines = lines;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::options::{Limits, Missing, Outliers, SynthOptions};
    use super::*;
    use crate::camera::intrinsics;
    use crate::geom::Mat3;

    fn geometry() -> Geometry {
        let k = intrinsics(100.0, 100.0, 50.0, 50.0, 0.0);
        let cameras = (0..3)
            .map(|i| {
                MetricCamera::from_center(k, Mat3::identity(), Vector3::new(i as f64, 0.0, -5.0))
            })
            .collect();
        let points = (0..40)
            .map(|j| Vector3::new((j % 7) as f64 * 0.1, (j % 5) as f64 * 0.1, (j % 3) as f64))
            .collect();
        Geometry {
            cameras,
            points,
            image_size: (100.0, 100.0),
            image_origin: (0.0, 0.0),
            plane: None,
        }
    }

    #[test]
    fn stages_compose() {
        let opts = SynthOptions::seeded(9)
            .with_noise(Noise::Gaussian { sigma: 0.5 })
            .with_missing(Missing::Random { fraction: 0.2 })
            .with_outliers(Outliers {
                fraction: 0.1,
                magnitude_px: 20.0,
            });
        let r = opts
            .resolve(Limits::at_least(3, 2), Limits::at_least(40, 6), Noise::None)
            .unwrap();
        let s = finish(geometry(), &r).unwrap();
        assert_eq!(s.tracks.observations(), 96);
        assert_eq!(s.clean.observations(), 96);
        assert_eq!(s.outliers.len(), 10);
        for i in 0..3 {
            for j in 0..40 {
                assert_eq!(s.tracks.get(i, j).is_some(), s.clean.get(i, j).is_some());
            }
        }
        // The noise stage does not depend on the missing or outlier stages.
        let plain = SynthOptions::seeded(9).with_noise(Noise::Gaussian { sigma: 0.5 });
        let p = finish(
            geometry(),
            &plain
                .resolve(Limits::at_least(3, 2), Limits::at_least(40, 6), Noise::None)
                .unwrap(),
        )
        .unwrap();
        for i in 0..3 {
            for j in 0..40 {
                if let Some(x) = s.tracks.get(i, j) {
                    if !s.outliers.contains(&(i, j)) {
                        assert_eq!(Some(x), p.tracks.get(i, j));
                    }
                }
            }
        }
    }

    #[test]
    fn behind_the_camera_is_refused() {
        let mut g = geometry();
        g.points.push(Vector3::new(0.0, 0.0, -10.0));
        let r = SynthOptions::default()
            .resolve(Limits::at_least(3, 2), Limits::at_least(41, 6), Noise::None)
            .unwrap();
        assert!(finish(g, &r).is_err());
    }

    #[test]
    fn lines_pass_through_their_endpoints() {
        let r = SynthOptions::default()
            .resolve(Limits::at_least(3, 2), Limits::at_least(40, 6), Noise::None)
            .unwrap();
        let mut s = finish(geometry(), &r).unwrap();
        let seg = (Vector3::new(0.0, 0.0, 1.0), Vector3::new(0.5, 0.3, 2.0));
        add_lines(
            &mut s,
            vec![seg],
            &Noise::None,
            &mut stream(0, Stage::Lines),
        )
        .unwrap();
        for (i, c) in s.cameras.iter().enumerate() {
            let l = s.line_images[i][0].unwrap();
            for e in [seg.0, seg.1, (seg.0 + seg.1) / 2.0] {
                assert!(l.dot(&hom(&project(c, &e))).abs() < 1e-9);
            }
        }
    }
}
