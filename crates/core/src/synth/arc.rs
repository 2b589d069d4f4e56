//! Protocols C and D (Triggs CVPR'96, IVC'97): a 90° arc of cameras around the unit cube.

use super::build::{add_lines, finish, Geometry};
use super::options::{Limits, Noise, SynthOptions};
use super::sample::{in_cube, linspace, look_at, stream, Stage};
use super::scene::Scene;
use crate::camera::intrinsics;
use crate::error::{MvgError, Result};
use nalgebra::Vector3;

/// Geometry of the arc protocols (C, D).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArcParams {
    /// Number of 3D line segments (protocol C). Default 50; use 0 for protocol D (points only).
    pub lines: usize,
    /// Focal length (px) of the identical cameras. Default 140: the cube `[−1, 1]³` seen from
    /// distance 2 spans up to `tan θ ≈ 1.71`, so 140 px keeps every point (cube corners
    /// included) inside the 512×512 image.
    pub focal: f64,
    /// Radius of the arc (world units). Default 2.
    pub radius: f64,
    /// Angle spanned by the arc (degrees). Default 90; views are spaced evenly over it, so the
    /// spacing shrinks as views are added.
    pub arc_degrees: f64,
}

impl Default for ArcParams {
    fn default() -> Self {
        Self {
            lines: 50,
            focal: 140.0,
            radius: 2.0,
            arc_degrees: 90.0,
        }
    }
}

/// Image side (px) of protocols C/D.
pub const ARC_IMAGE_SIDE: f64 = 512.0;

/// Protocols C (Triggs, CVPR'96, §5) and D (Triggs, IVC'97, §4); docs/protocols.md.
///
/// Geometry: points (and the endpoints of `params.lines` segments) uniform in the cube
/// `[−1, 1]³`; identical cameras `K = [[f, 0, 256], [0, f, 256], [0, 0, 1]]` (`f =
/// params.focal`, default 140 px) on 512×512 images, with centres evenly spaced on an arc of
/// `params.arc_degrees` (default 90°) and radius `params.radius` (default 2) in the equatorial
/// plane `z = 0`, centred on the `−y` axis, all looking at the origin with world `+z` up.
///
/// Defaults: 10 views (≥ 2), 50 points (≥ 6), uniform noise ±1 px (applied to points and to
/// line endpoints). Random draws: the points (geometry stream); the segments, endpoint A then B
/// (lines stream, then their endpoint noise).
pub fn arc(params: &ArcParams, opts: &SynthOptions) -> Result<Scene> {
    let r = opts.resolve(
        Limits::at_least(10, 2),
        Limits::at_least(50, 6),
        Noise::Uniform { half_width: 1.0 },
    )?;
    if !(params.focal.is_finite() && params.focal > 0.0) {
        return Err(MvgError::argument(
            "focal",
            format!("must be finite and > 0, got {}", params.focal),
        ));
    }
    if !(params.radius.is_finite() && params.radius > 3f64.sqrt()) {
        return Err(MvgError::argument(
            "radius",
            format!(
                "must exceed √3 so the cube is in front, got {}",
                params.radius
            ),
        ));
    }
    if !(params.arc_degrees.is_finite() && params.arc_degrees >= 0.0 && params.arc_degrees < 360.0)
    {
        return Err(MvgError::argument(
            "arc_degrees",
            format!("must be in [0, 360), got {}", params.arc_degrees),
        ));
    }
    let mut rng = stream(r.seed, Stage::Geometry);
    let points: Vec<Vector3<f64>> = (0..r.points).map(|_| in_cube(&mut rng, 1.0)).collect();
    let k = intrinsics(
        params.focal,
        params.focal,
        ARC_IMAGE_SIDE / 2.0,
        ARC_IMAGE_SIDE / 2.0,
        0.0,
    );
    let half = params.arc_degrees.to_radians() / 2.0;
    let cameras = linspace(-half, half, r.views)
        .into_iter()
        .map(|a| {
            let c = Vector3::new(a.sin(), -a.cos(), 0.0) * params.radius;
            look_at(k, c, Vector3::zeros(), Vector3::z(), 0.0)
        })
        .collect::<Result<Vec<_>>>()?;
    let geometry = Geometry {
        cameras,
        points,
        image_size: (ARC_IMAGE_SIDE, ARC_IMAGE_SIDE),
        image_origin: (0.0, 0.0),
        plane: None,
    };
    let mut scene = finish(geometry, &r)?;
    if params.lines > 0 {
        let mut rng = stream(r.seed, Stage::Lines);
        let lines = (0..params.lines)
            .map(|_| {
                let a = in_cube(&mut rng, 1.0);
                let b = in_cube(&mut rng, 1.0);
                (a, b)
            })
            .collect();
        // Endpoint noise comes from the lines stream too, after the segments.
        add_lines(&mut scene, lines, &r.noise, &mut rng)?;
    }
    Ok(scene)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::hom;
    use crate::synth::build::project;

    #[test]
    fn cube_and_arc_geometry() {
        let p = ArcParams::default();
        for views in [2, 10, 50] {
            let s = arc(
                &p,
                &SynthOptions::seeded(3).with_views(views).with_points(300),
            )
            .unwrap();
            assert!(s.points.iter().all(|x| x.amax() <= 1.0));
            assert!(s.min_depth() > 0.0);
            assert!(s.all_in_image());
            // Even the cube corners project inside the image.
            for c in &s.cameras {
                assert!((c.center().norm() - 2.0).abs() < 1e-12 && c.center().z.abs() < 1e-12);
                assert!(
                    c.depth(&Vector3::zeros()) > 0.0
                        && (c.depth(&Vector3::zeros()) - 2.0).abs() < 1e-12
                );
                for corner in 0..8 {
                    let x = Vector3::new(
                        if corner & 1 == 0 { -1.0 } else { 1.0 },
                        if corner & 2 == 0 { -1.0 } else { 1.0 },
                        if corner & 4 == 0 { -1.0 } else { 1.0 },
                    );
                    assert!(s.in_image(&project(c, &x)));
                }
            }
            let (a, b) = (s.cameras[0].center(), s.cameras[views - 1].center());
            assert!((a.normalize().dot(&b.normalize()).acos().to_degrees() - 90.0).abs() < 1e-9);
            assert_eq!(s.lines.len(), 50);
            assert_eq!(s.line_images.len(), views);
        }
    }

    #[test]
    fn lines_fit_their_noisy_endpoints() {
        let s = arc(&ArcParams::default(), &SynthOptions::seeded(8)).unwrap();
        for (i, c) in s.cameras.iter().enumerate() {
            for (l, (a, b)) in s.lines.iter().enumerate() {
                let li = s.line_images[i][l].unwrap();
                assert!((li.x.hypot(li.y) - 1.0).abs() < 1e-12);
                // ±1 px endpoint noise moves the line by at most a few px near the endpoints.
                for e in [a, b] {
                    let d = li.dot(&hom(&project(c, e))).abs();
                    assert!(d <= 2.0f64.sqrt() + 1e-9, "distance {d}");
                }
            }
        }
        let d = arc(
            &ArcParams {
                lines: 0,
                ..ArcParams::default()
            },
            &SynthOptions::seeded(8),
        )
        .unwrap();
        assert!(d.lines.is_empty());
        // Lines come last: the point part of C and D agree for a seed.
        assert_eq!(d.tracks, s.tracks);
    }

    #[test]
    fn bad_parameters() {
        assert!(arc(
            &ArcParams {
                radius: 1.5,
                ..ArcParams::default()
            },
            &SynthOptions::default()
        )
        .is_err());
        assert!(arc(
            &ArcParams {
                focal: 0.0,
                ..ArcParams::default()
            },
            &SynthOptions::default()
        )
        .is_err());
        assert!(arc(
            &ArcParams::default(),
            &SynthOptions::default().with_views(1)
        )
        .is_err());
        assert!(arc(
            &ArcParams::default(),
            &SynthOptions::default().with_points(3)
        )
        .is_err());
    }
}
