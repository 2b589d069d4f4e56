//! Seeded synthetic scenes, one generator per experiment protocol (B–I of
//! docs/protocols.md).
//!
//! A generator takes its protocol's geometry parameters (each with the published defaults) and
//! the common [`SynthOptions`] (sizes, noise, outliers, missing data, seed) and returns a
//! [`Scene`]: the true metric cameras and points, noise-free and measured tracks, and the list
//! of gross outliers. [`generate`] runs a [`Protocol`] by name with its default geometry.
//!
//! | protocol | name | generator | defaults |
//! |---|---|---|---|
//! | B | `lateral`, `toward`, `circular` | [`sturm_triggs`] | 10 views, 50 points, Gaussian σ = 1 px |
//! | C/D | `arc` | [`arc()`] | 10 views, 50 points (+ 50 lines), uniform ±1 px |
//! | E | `cone` | [`cone()`] | 6 views, 50 points, uniform ±1 px |
//! | F | `plane` | [`plane()`] | 10 views, 40 points, Gaussian σ = 1 px |
//! | G | `critical` | [`critical()`] | 2 views, 25 points, Gaussian σ = 1 px |
//! | H | `pose` | [`pose()`] | 1 view, 6 points, Gaussian σ = 0.5 px |
//! | I | `calibrated` | [`calibrated()`] | 10 views, 20 points, Gaussian σ = 1 px |
//! | J | — | [`protocol_j::trial`] | 2–4 views, f = 1000 px, 1000 × 1000 px images |
//! | — | — | [`relative_pose::calibrated_pair`] | 2 calibrated views, normalized coordinates |
//! | — | — | [`projective_lines`] | generic projective cameras, points and lines, noise-free |
//!
//! Reproducibility: a scene depends only on its parameters and seed, never on the platform or
//! the thread count. Each stage draws from its own ChaCha8 stream of the seed (geometry, noise,
//! missing data, outliers, lines), in a fixed order documented by each generator, so that for
//! one seed the geometry does not change with the noise level, the noise offsets do not change
//! with the missing-data pattern, and so on.
//!
//! Every default scene has all points strictly in front of all cameras; generators refuse
//! parameters that would put a point behind a camera ([`crate::MvgError::InvalidInput`]).

mod arc;
#[cfg(test)]
pub(crate) mod ball;
mod build;
mod calibrated;
mod cone;
mod critical;
mod lines;
mod missing;
mod noise;
mod options;
mod plane;
mod pose;
pub mod protocol_j;
pub mod relative_pose;
mod sample;
mod scene;
mod sturm_triggs;

pub use arc::{arc, ArcParams, ARC_IMAGE_SIDE};
pub use calibrated::{calibrated, CalibratedParams, Path, CALIBRATED_IMAGE_SIZE};
pub use cone::{cone, ConeParams, CONE_IMAGE_SIDE};
pub use critical::{critical, CriticalExperiment, CriticalParams, CRITICAL_IMAGE_SIDE};
pub use lines::{line_tracks, projective_lines, ProjectiveLines};
pub use options::{Missing, Noise, Outliers, SynthOptions};
pub use plane::{plane, PlaneParams, PLANE_IMAGE_SIDE};
pub use pose::{pose, PoseParams, POSE_IMAGE_SIDE};
pub use scene::Scene;
pub use sturm_triggs::{sturm_triggs, Motion};

/// Constants of protocol B ([`sturm_triggs`]).
pub mod protocol_b {
    pub use super::sturm_triggs::{DISTANCE, FOCAL, IMAGE_SIDE, SPHERE_RADIUS};
}

use crate::error::{MvgError, Result};
use std::fmt;
use std::str::FromStr;

/// A named protocol with its default geometry (the names of `mvg synth PROTOCOL`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Protocol {
    /// B, lateral motion: `"lateral"`.
    Lateral,
    /// B, motion towards the scene: `"toward"`.
    Toward,
    /// B, quarter circle around the scene: `"circular"`.
    Circular,
    /// C/D, 90° arc around the unit cube: `"arc"`.
    Arc,
    /// E, random cameras in a ±30° cone: `"cone"`.
    Cone,
    /// F, a plane fixated from a constant distance: `"plane"`.
    Plane,
    /// G, two cameras near the critical motions: `"critical"`.
    Critical,
    /// H, one camera and a few known points: `"pose"`.
    Pose,
    /// I, calibrated cameras on a lateral path: `"calibrated"`.
    Calibrated,
}

impl Protocol {
    /// Every protocol, in the order of docs/protocols.md.
    pub const ALL: [Protocol; 9] = [
        Protocol::Lateral,
        Protocol::Toward,
        Protocol::Circular,
        Protocol::Arc,
        Protocol::Cone,
        Protocol::Plane,
        Protocol::Critical,
        Protocol::Pose,
        Protocol::Calibrated,
    ];

    /// The name used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Protocol::Lateral => "lateral",
            Protocol::Toward => "toward",
            Protocol::Circular => "circular",
            Protocol::Arc => "arc",
            Protocol::Cone => "cone",
            Protocol::Plane => "plane",
            Protocol::Critical => "critical",
            Protocol::Pose => "pose",
            Protocol::Calibrated => "calibrated",
        }
    }

    /// The protocol's default noise (kind and level).
    pub fn default_noise(&self) -> Noise {
        match self {
            Protocol::Arc | Protocol::Cone => Noise::Uniform { half_width: 1.0 },
            Protocol::Pose => Noise::Gaussian { sigma: 0.5 },
            _ => Noise::Gaussian { sigma: 1.0 },
        }
    }

    /// The protocol's kind of noise at `level` px ("±level" for uniform, σ for Gaussian), as
    /// `mvg synth --noise` means it.
    pub fn noise_with_level(&self, level: f64) -> Noise {
        self.default_noise().with_level(level)
    }
}

impl fmt::Display for Protocol {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Protocol {
    type Err = MvgError;

    /// Parse a name (case-insensitive): `lateral`, `toward`, `circular`, `arc`, `cone`, `plane`,
    /// `critical`, `pose`, `calibrated`.
    fn from_str(s: &str) -> Result<Self> {
        let lower = s.trim().to_ascii_lowercase();
        Protocol::ALL
            .into_iter()
            .find(|p| p.name() == lower)
            .ok_or_else(|| {
                let names: Vec<&str> = Protocol::ALL.iter().map(|p| p.name()).collect();
                MvgError::argument(
                    "protocol",
                    format!(
                        "unknown protocol `{s}`; expected one of {}",
                        names.join(", ")
                    ),
                )
            })
    }
}

/// Generate a scene of `protocol` with its default geometry parameters; `opts` fields left at
/// `None` take the protocol's defaults (see the table in the module documentation).
///
/// Errors with [`MvgError::InvalidInput`] for invalid options (too few views or points, a
/// negative noise level, an impossible missing fraction, …).
pub fn generate(protocol: Protocol, opts: &SynthOptions) -> Result<Scene> {
    match protocol {
        Protocol::Lateral => sturm_triggs(Motion::Lateral, opts),
        Protocol::Toward => sturm_triggs(Motion::Toward, opts),
        Protocol::Circular => sturm_triggs(Motion::Circular, opts),
        Protocol::Arc => arc(&ArcParams::default(), opts),
        Protocol::Cone => cone(&ConeParams::default(), opts),
        Protocol::Plane => plane(&PlaneParams::default(), opts),
        Protocol::Critical => critical(&CriticalParams::default(), opts),
        Protocol::Pose => pose(&PoseParams::default(), opts),
        Protocol::Calibrated => calibrated(&CalibratedParams::default(), opts),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for p in Protocol::ALL {
            assert_eq!(p.name().parse::<Protocol>().unwrap(), p);
            assert_eq!(p.to_string(), p.name());
        }
        assert_eq!("Lateral".parse::<Protocol>().unwrap(), Protocol::Lateral);
        let e = "nope".parse::<Protocol>().unwrap_err();
        assert!(!e.is_degenerate() && e.to_string().contains("calibrated"));
    }

    #[test]
    fn defaults_are_valid_and_cheiral() {
        let expected = [
            (10, 50),
            (10, 50),
            (10, 50),
            (10, 50),
            (6, 50),
            (10, 40),
            (2, 25),
            (1, 6),
            (10, 20),
        ];
        for (p, (m, n)) in Protocol::ALL.into_iter().zip(expected) {
            let s = generate(p, &SynthOptions::seeded(11)).unwrap();
            assert_eq!((s.views(), s.points.len()), (m, n), "{p}");
            assert_eq!((s.tracks.views(), s.tracks.tracks()), (m, n));
            assert!(s.tracks.is_complete() && s.outliers.is_empty());
            assert!(s.min_depth() > 0.0, "{p}: a point is behind a camera");
            assert!(s.all_in_image(), "{p}: a point projects outside the image");
            assert_eq!(s.noise, p.default_noise());
            let truth = s.truth();
            assert_eq!((truth.views(), truth.tracks()), (m, n));
            for (i, cam) in s.projective_cameras().iter().enumerate() {
                for (j, x) in s.homogeneous_points().iter().enumerate() {
                    let y = cam * x;
                    let c = s.clean.get(i, j).unwrap();
                    assert!((y.xy() / y.z - c).norm() < 1e-9);
                    assert_eq!(truth.cameras[i].unwrap().p, *cam);
                }
            }
        }
    }

    #[test]
    fn determinism() {
        let opts = SynthOptions::seeded(42)
            .with_missing(Missing::Random { fraction: 0.3 })
            .with_outliers(Outliers {
                fraction: 0.05,
                magnitude_px: 30.0,
            });
        for p in Protocol::ALL {
            let opts = if p == Protocol::Pose || p == Protocol::Critical {
                SynthOptions {
                    missing: Missing::None,
                    ..opts
                }
            } else {
                opts
            };
            let a = generate(p, &opts).unwrap();
            let b = generate(p, &opts).unwrap();
            assert_eq!(a, b, "{p}: same seed, different scenes");
            let c = generate(p, &SynthOptions { seed: 43, ..opts }).unwrap();
            assert_ne!(a.points, c.points, "{p}: different seeds, same points");
            assert_ne!(a.tracks, c.tracks);
        }
        // Threads do not matter: generating in parallel gives the same scenes.
        use rayon::prelude::*;
        let par: Vec<Scene> = (0..8u64)
            .into_par_iter()
            .map(|s| generate(Protocol::Cone, &SynthOptions::seeded(s)).unwrap())
            .collect();
        for (s, scene) in par.iter().enumerate() {
            assert_eq!(
                *scene,
                generate(Protocol::Cone, &SynthOptions::seeded(s as u64)).unwrap()
            );
        }
    }

    #[test]
    fn geometry_is_independent_of_noise_and_missing() {
        let a = generate(Protocol::Arc, &SynthOptions::seeded(5)).unwrap();
        let b = generate(
            Protocol::Arc,
            &SynthOptions::seeded(5)
                .with_noise(Noise::Uniform { half_width: 2.0 })
                .with_missing(Missing::TrackLike { mean_length: 4.0 }),
        )
        .unwrap();
        assert_eq!(a.points, b.points);
        assert_eq!(a.cameras, b.cameras);
        assert_eq!(a.lines, b.lines);
    }

    /// Empirical per-coordinate σ of `tracks − clean` over the non-outlier observations.
    fn empirical_sigma(s: &Scene) -> f64 {
        let (mut ss, mut k) = (0.0, 0usize);
        for i in 0..s.views() {
            for (j, x) in s.tracks.view_observations(i) {
                if s.outliers.binary_search(&(i, j)).is_err() {
                    ss += (x - s.clean.get(i, j).unwrap()).norm_squared();
                    k += 2;
                }
            }
        }
        (ss / k as f64).sqrt()
    }

    #[test]
    fn noise_statistics() {
        for (p, noise) in [
            (Protocol::Lateral, Noise::Gaussian { sigma: 1.5 }),
            (Protocol::Arc, Noise::Uniform { half_width: 1.0 }),
            (Protocol::Plane, Noise::Gaussian { sigma: 0.5 }),
        ] {
            let s = generate(
                p,
                &SynthOptions::seeded(1)
                    .with_views(20)
                    .with_points(500)
                    .with_noise(noise),
            )
            .unwrap();
            let sd = empirical_sigma(&s);
            assert!(
                (sd / noise.sigma() - 1.0).abs() < 0.1,
                "{p}: σ {sd} vs {}",
                noise.sigma()
            );
        }
        let s = generate(
            Protocol::Cone,
            &SynthOptions::seeded(1).with_noise(Noise::None),
        )
        .unwrap();
        assert_eq!(s.tracks, s.clean);
    }

    #[test]
    fn missing_patterns() {
        let s = generate(
            Protocol::Circular,
            &SynthOptions::seeded(2)
                .with_points(400)
                .with_missing(Missing::Random { fraction: 0.6 }),
        )
        .unwrap();
        assert!((s.tracks.missing_fraction() - 0.6).abs() < 1e-12);
        assert_eq!(s.tracks.length_histogram()[..2], [0, 0]);
        let s = generate(
            Protocol::Calibrated,
            &SynthOptions::seeded(2)
                .with_views(30)
                .with_points(2000)
                .with_missing(Missing::TrackLike { mean_length: 5.0 }),
        )
        .unwrap();
        let h = s.tracks.length_histogram();
        assert_eq!(h[..2], [0, 0]);
        let mean = s.tracks.observations() as f64 / 2000.0;
        assert!((mean - 5.0).abs() < 0.3, "mean track length {mean}");
        assert!(generate(
            Protocol::Pose,
            &SynthOptions::seeded(2).with_missing(Missing::Random { fraction: 0.1 })
        )
        .is_err());
    }

    #[test]
    fn outlier_counts() {
        let o = Outliers {
            fraction: 0.1,
            magnitude_px: 40.0,
        };
        let s = generate(
            Protocol::Lateral,
            &SynthOptions::seeded(3)
                .with_outliers(o)
                .with_missing(Missing::Random { fraction: 0.25 }),
        )
        .unwrap();
        let v = s.tracks.observations();
        assert_eq!(v, 375);
        assert_eq!(s.outliers.len(), 38); // round(37.5)
        for &(i, j) in &s.outliers {
            let d = (s.tracks.get(i, j).unwrap() - s.clean.get(i, j).unwrap()).norm();
            assert!(d >= 20.0 - 1e-9, "outlier {i},{j} off by only {d}");
        }
    }

    #[test]
    fn invalid_arguments() {
        for p in Protocol::ALL {
            assert!(
                generate(p, &SynthOptions::default().with_views(0)).is_err(),
                "{p}"
            );
            assert!(
                generate(p, &SynthOptions::default().with_points(0)).is_err(),
                "{p}"
            );
        }
        assert!(generate(Protocol::Lateral, &SynthOptions::default().with_points(5)).is_err());
        assert!(generate(
            Protocol::Lateral,
            &SynthOptions::default().with_noise(Noise::Gaussian { sigma: f64::NAN })
        )
        .is_err());
    }

    #[test]
    fn noise_levels_by_protocol() {
        assert_eq!(
            Protocol::Arc.noise_with_level(2.0),
            Noise::Uniform { half_width: 2.0 }
        );
        assert_eq!(
            Protocol::Plane.noise_with_level(2.0),
            Noise::Gaussian { sigma: 2.0 }
        );
    }
}
