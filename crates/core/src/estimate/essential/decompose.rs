//! Relative pose from an essential matrix: the four decompositions `E ≃ [t]× R` and the
//! cheirality test that picks the one placing the points in front of both cameras.
//!
//! Conventions: camera `i` is `[I | 0]`, camera `j` is `[R | t]` (world-to-camera,
//! `X_j = R X_i + t`), calibrated coordinates `x̂ = K⁻¹ x`, `x̂_jᵀ E x̂_i = 0`. With these,
//! `crate::tensor::fundamental_from_cameras(&[I|0], &[R|t]) = [−t]× R = −E`: the same
//! orientation, opposite sign (irrelevant up to scale).

use super::eight_point::svd3;
use crate::error::{MvgError, Result};
use crate::geom::{hom, skew, Mat3, Mat34, Vec2, Vec3};
use serde::Serialize;

/// The relative pose of camera `j` with respect to camera `i`: `X_j = R X_i + t`.
///
/// As produced here `‖t‖ = 1` (the scale of a translation is not observable from two views)
/// and `det R = +1`. Serialized as `{"R": rows, "t": [x, y, z]}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RelativePose {
    /// Rotation, world (camera `i`) to camera `j`.
    #[serde(rename = "R", serialize_with = "crate::estimate::serialize::matrix")]
    pub r: Mat3,
    /// Translation in camera `j`'s frame: the image of `i`'s centre is `t` (it is `e_i^j` up to sign).
    #[serde(serialize_with = "crate::estimate::serialize::vector")]
    pub t: Vec3,
}

impl RelativePose {
    /// The essential matrix `E = [t]× R`, oriented so that `x̂_jᵀ E x̂_i = 0`
    /// (unit Frobenius norm / √2 when `‖t‖ = 1`, no sign normalization).
    pub fn essential(&self) -> Mat3 {
        skew(&self.t) * self.r
    }

    /// The calibrated camera `P_j = [R | t]` (camera `i` being `[I | 0]`).
    pub fn camera_j(&self) -> Mat34 {
        let mut p = Mat34::zeros();
        p.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.r);
        p.set_column(3, &self.t);
        p
    }
}

/// The rotation by +90° about `z`: `U W Vᵀ` and `U Wᵀ Vᵀ` are the twisted pair of rotations.
fn w_matrix() -> Mat3 {
    Mat3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)
}

/// The four relative poses `(R, t)` with `[t]× R ∝ E`, `det R = +1`, `‖t‖ = 1`, in the order
/// `(R₁, t), (R₁, −t), (R₂, t), (R₂, −t)`.
///
/// With the SVD `E = U diag(s₁, s₂, s₃) Vᵀ` (the signs of `u₃`, `v₃` chosen so that
/// `det U = det V = +1`), `t = u₃` is the left null vector of `E` and `R₁ = U W Vᵀ`,
/// `R₂ = U Wᵀ Vᵀ` with `W` the rotation by 90° about `z`: `[u₃]× R₁ = −U diag(1, 1, 0) Vᵀ`
/// and `[u₃]× R₂ = +U diag(1, 1, 0) Vᵀ`. Each pose therefore reproduces the closest essential
/// matrix to `E` up to sign, so `E` and `−E` give the same four poses and a matrix that is only
/// approximately essential is decomposed as its projection.
/// A zero, rank-1 or non-finite `E` has no meaningful decomposition; for non-finite input the
/// poses are filled with NaN ([`pose_from_essential`] checks for all of these).
pub fn decompose_essential(e: &Mat3) -> [RelativePose; 4] {
    let Some((mut u, _, mut vt)) = svd3(e) else {
        let nan = RelativePose {
            r: Mat3::repeat(f64::NAN),
            t: Vec3::repeat(f64::NAN),
        };
        return [nan; 4];
    };
    // Flipping u₃ or v₃ leaves U diag(1, 1, 0) Vᵀ unchanged and makes the products rotations.
    if u.determinant() < 0.0 {
        u.set_column(2, &-u.column(2));
    }
    if vt.determinant() < 0.0 {
        vt.set_row(2, &-vt.row(2));
    }
    let w = w_matrix();
    let (r1, r2) = (u * w * vt, u * w.transpose() * vt);
    let t: Vec3 = u.column(2).into_owned();
    [
        RelativePose { r: r1, t },
        RelativePose { r: r1, t: -t },
        RelativePose { r: r2, t },
        RelativePose { r: r2, t: -t },
    ]
}

/// Relative size of `sin²` of the angle between the two rays below which a correspondence is
/// treated as having no parallax (the angle is then below about 1e-6 rad).
const MIN_PARALLAX_SIN2: f64 = 1e-12;

/// Depths `(λ_i, λ_j)` of a calibrated correspondence for `pose`, by midpoint triangulation.
///
/// The rays are `λ_i x̂_i` in camera `i` and `λ_j x̂_j` in camera `j`; in camera `j`'s frame the
/// first is `λ_i R x̂_i + t`, and `(λ_i, λ_j)` minimize `‖λ_j x̂_j − λ_i R x̂_i − t‖²` (the gap
/// between the rays, so the midpoint of the closest points is the triangulated point).
/// Because `x̂ = (u, v, 1)`, `λ_i` and `λ_j` are the `z`-depths of the two closest points in
/// their cameras: both positive means in front of both cameras. Depths are in the units of
/// `t` (unit baseline for the poses of [`decompose_essential`]).
/// `None` when the rays are (nearly) parallel — no parallax, as for a point at infinity — or
/// the input is not finite. A zero `t` gives zero depths, which do not count as in front.
pub fn triangulate_depths(pose: &RelativePose, xi: &Vec2, xj: &Vec2) -> Option<(f64, f64)> {
    let a = pose.r * hom(xi);
    let b = hom(xj);
    let (aa, bb, ab) = (a.dot(&a), b.dot(&b), a.dot(&b));
    let det = aa * bb - ab * ab;
    if det.is_nan() || det <= MIN_PARALLAX_SIN2 * aa * bb {
        return None;
    }
    let (at, bt) = (-a.dot(&pose.t), b.dot(&pose.t));
    let depths = ((bb * at + ab * bt) / det, (ab * at + aa * bt) / det);
    (depths.0.is_finite() && depths.1.is_finite()).then_some(depths)
}

/// How well one decomposition explains the correspondences.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Cheirality {
    /// Correspondences with both depths positive.
    in_front: usize,
    /// `Σ (λ_i + λ_j)` over those correspondences.
    depth_sum: f64,
}

fn cheirality(pose: &RelativePose, xi: &[Vec2], xj: &[Vec2]) -> Cheirality {
    let depths = xi
        .iter()
        .zip(xj)
        .filter_map(|(a, b)| triangulate_depths(pose, a, b));
    let in_front: Vec<f64> = depths
        .filter(|(li, lj)| *li > 0.0 && *lj > 0.0)
        .map(|(li, lj)| li + lj)
        .collect();
    Cheirality {
        in_front: in_front.len(),
        depth_sum: in_front.iter().sum(),
    }
}

/// Two decompositions are reported as ambiguous when the runner-up places at least this
/// fraction of the winner's count in front of both cameras.
const AMBIGUITY_RATIO: f64 = 0.8;

/// The relative pose encoded by `E` (`x̂_jᵀ E x̂_i = 0`, either sign) that puts the most of the
/// calibrated correspondences `x̂_i ↔ x̂_j` in front of both cameras, with that count.
///
/// The four candidates of [`decompose_essential`] are scored by the number of correspondences
/// whose two depths ([`triangulate_depths`]) are positive, and ranked by that count, ties
/// broken by the summed depth `Σ (λ_i + λ_j)` of those correspondences (this only makes the
/// ranking deterministic: an exact tie in counts is always reported as ambiguous below).
/// The returned pose has `‖t‖ = 1`, `det R = +1`.
///
/// Preconditions: `xi` and `xj` of equal length (a correspondence with a non-finite
/// coordinate counts as not in front).
///
/// Errors ([`MvgError::Degenerate`]): `E` not finite or of rank < 2 (for example `E = 0` from
/// coincident camera centres), no decomposition with any correspondence in front of both
/// cameras (no correspondences at all included), or a runner-up with at least 80 % of the
/// winner's count (the cheirality test is ambiguous: typically too little parallax, or mostly
/// outliers).
pub fn pose_from_essential(e: &Mat3, xi: &[Vec2], xj: &[Vec2]) -> Result<(RelativePose, usize)> {
    let rank_two = svd3(e).is_some_and(|(_, s, _)| s[0] > 0.0 && s[1] > 1e-8 * s[0]);
    if !rank_two {
        return Err(MvgError::degenerate(
            "the essential matrix has rank < 2 (zero translation: coincident camera centres)",
            "estimate the pose from views with a non-zero baseline",
        ));
    }
    let poses = decompose_essential(e);
    let mut ranked: Vec<(RelativePose, Cheirality)> =
        poses.iter().map(|p| (*p, cheirality(p, xi, xj))).collect();
    ranked.sort_by(|(_, a), (_, b)| {
        b.in_front
            .cmp(&a.in_front)
            .then(b.depth_sum.total_cmp(&a.depth_sum))
    });
    let (best, second) = (ranked[0].1, ranked[1].1);
    if best.in_front == 0 {
        return Err(MvgError::degenerate(
            format!(
                "no decomposition of the essential matrix puts any of the {} correspondences in \
                 front of both cameras",
                xi.len()
            ),
            "check that the essential matrix matches the correspondences (orientation x_jᵀ E x_i = 0, \
             calibrated coordinates) and that the points have parallax",
        ));
    }
    if second.in_front as f64 >= AMBIGUITY_RATIO * best.in_front as f64 {
        return Err(MvgError::degenerate(
            format!(
                "cheirality is ambiguous: two decompositions put {} and {} of the {} \
                 correspondences in front of both cameras",
                best.in_front,
                second.in_front,
                xi.len()
            ),
            "add correspondences with more parallax",
        ));
    }
    Ok((ranked[0].0, best.in_front))
}

#[cfg(test)]
pub(super) mod tests {
    //! Seeded synthetic two-view problems shared by the essential-matrix tests, and the
    //! decomposition tests.

    use super::*;
    use crate::geom::projective_distance;
    use crate::synth::relative_pose::{calibrated_pair, Baseline};
    pub use crate::synth::relative_pose::{Baseline as Motion, Structure};
    use crate::tensor::fundamental_from_cameras;
    use crate::testing::assert_count_failing;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A calibrated two-view problem with all points at depth > 0.5 in both cameras.
    #[derive(Debug, Clone)]
    pub struct Problem {
        pub pose: RelativePose,
        pub xi: Vec<Vec2>,
        pub xj: Vec<Vec2>,
    }

    /// The synthetic problem ([`calibrated_pair`]) of a seed.
    pub fn problem(seed: u64, n: usize, motion: Motion, structure: Structure) -> Problem {
        let p = calibrated_pair(n, motion, structure, seed);
        Problem {
            pose: RelativePose { r: p.r, t: p.t },
            xi: p.xi,
            xj: p.xj,
        }
    }

    /// The noise (and other test draws) of a seed's trial: a stream of the seed apart from
    /// the one that drew the scene.
    pub fn noise_rng(seed: u64) -> ChaCha8Rng {
        let mut g = ChaCha8Rng::seed_from_u64(seed);
        g.set_stream(1);
        g
    }

    pub const MOTIONS: [Motion; 3] = Baseline::ALL;

    fn same_pose(a: &RelativePose, b: &RelativePose, tol: f64) -> bool {
        (a.r - b.r).norm() < tol && (a.t - b.t).norm() < tol
    }

    #[test]
    fn essential_orientation_matches_fundamental_from_cameras() {
        for seed in 0..60 {
            let p = problem(seed, 10, MOTIONS[seed as usize % 3], Structure::Volume);
            let e = p.pose.essential();
            let f = fundamental_from_cameras(&Mat34::identity(), &p.pose.camera_j());
            assert!(projective_distance(e.as_slice(), f.as_slice()) < 1e-14);
            // Scale included it is −E (e_i^j = P_j C_i = −t).
            assert!((f + e).norm() < 1e-14, "{f} vs {e}");
            for (a, b) in p.xi.iter().zip(&p.xj) {
                assert!((hom(b).transpose() * e * hom(a))[0].abs() < 1e-14);
            }
        }
    }

    #[test]
    fn four_decompositions_are_rotations_and_contain_the_truth() {
        for trial in 0..60 {
            let p = problem(trial, 5, MOTIONS[trial as usize % 3], Structure::Volume);
            for sign in [1.0, -1.0] {
                let e = sign * 3.7 * p.pose.essential();
                let poses = decompose_essential(&e);
                for q in &poses {
                    assert!((q.r.transpose() * q.r - Mat3::identity()).norm() < 1e-12);
                    assert!((q.r.determinant() - 1.0).abs() < 1e-12);
                    assert!((q.t.norm() - 1.0).abs() < 1e-12);
                    let d = projective_distance(q.essential().as_slice(), e.as_slice());
                    assert!(d < 1e-12, "decomposition off E by {d}");
                }
                let hits = poses
                    .iter()
                    .filter(|q| same_pose(q, &p.pose, 1e-10))
                    .count();
                assert_eq!(
                    hits, 1,
                    "trial {trial}: the true pose must be among the four"
                );
            }
        }
    }

    #[test]
    fn triangulated_depths_are_the_true_depths() {
        for seed in 0..50 {
            let p = problem(seed, 20, MOTIONS[seed as usize % 3], Structure::Volume);
            for (a, b) in p.xi.iter().zip(&p.xj) {
                let (li, lj) = triangulate_depths(&p.pose, a, b).unwrap();
                let x = hom(a) * li;
                let y = p.pose.r * x + p.pose.t;
                assert!(li > 0.5 && lj > 0.5);
                assert!(
                    (y.z - lj).abs() < 1e-10 * lj,
                    "seed {seed}: {} vs {lj}",
                    y.z
                );
                assert!((y.xy() / y.z - b).norm() < 1e-12);
            }
        }
        let p = problem(0, 1, Motion::General, Structure::Volume);
        // Parallel rays (a point at infinity for a rotation-only pose) have no depth.
        let rot = RelativePose {
            r: p.pose.r,
            t: Vec3::zeros(),
        };
        let xi = Vec2::new(0.1, -0.2);
        let xj = (p.pose.r * hom(&xi)).xy() / (p.pose.r * hom(&xi)).z;
        assert_eq!(triangulate_depths(&rot, &xi, &xj), None);
        assert_eq!(
            triangulate_depths(&p.pose, &Vec2::new(f64::NAN, 0.0), &xj),
            None
        );
    }

    #[test]
    fn pose_from_essential_recovers_the_true_pose() {
        for trial in 0..90 {
            let structure = if trial % 2 == 0 {
                Structure::Volume
            } else {
                Structure::NearPlanar(0.0)
            };
            let p = problem(trial, 30, MOTIONS[trial as usize % 3], structure);
            for sign in [1.0, -1.0] {
                let e = sign * p.pose.essential();
                let (pose, count) = pose_from_essential(&e, &p.xi, &p.xj).unwrap();
                assert_eq!(count, p.xi.len(), "trial {trial}: all points in front");
                assert!(
                    same_pose(&pose, &p.pose, 1e-10),
                    "trial {trial}: {pose:?} vs {:?}",
                    p.pose
                );
            }
        }
    }

    #[test]
    fn pose_from_essential_tolerates_noise() {
        // 60 problems with uniform noise of ±1e-3 in calibrated units (about 1 px at a
        // 1000 px focal length): on each, at least 45 of 50 points in front of both cameras,
        // rotation error below 0.02 rad and baseline within 8° (one problem may miss).
        let mut ok = vec![];
        for trial in 0..60 {
            let mut p = problem(trial, 50, MOTIONS[trial as usize % 3], Structure::Volume);
            let mut g = noise_rng(trial);
            for x in p.xj.iter_mut() {
                *x += Vec2::new(g.random_range(-1e-3..1e-3), g.random_range(-1e-3..1e-3));
            }
            let e = super::super::essential_8point(&p.xi, &p.xj).unwrap();
            let (pose, count) = pose_from_essential(&e, &p.xi, &p.xj).unwrap();
            let angle = nalgebra::Rotation3::from_matrix(&(pose.r * p.pose.r.transpose())).angle();
            ok.push(count >= 45 && angle < 0.02 && pose.t.dot(&p.pose.t) > 0.99);
        }
        assert_count_failing(&ok, 1, "pose from a noisy essential matrix");
    }

    #[test]
    fn pose_from_essential_errors() {
        for seed in 0..50 {
            let p = problem(seed, 10, Motion::General, Structure::Volume);
            let mut g = noise_rng(seed);
            let e = p.pose.essential();
            let degenerate =
                |r: Result<(RelativePose, usize)>| matches!(r, Err(MvgError::Degenerate { .. }));
            assert!(degenerate(pose_from_essential(&e, &[], &[])));
            let mut bad_e = e;
            bad_e[(1, 2)] = f64::NAN;
            assert!(degenerate(pose_from_essential(&bad_e, &p.xi, &p.xj)));
            // Coincident centres: E = [0]× R = 0.
            assert!(degenerate(pose_from_essential(
                &Mat3::zeros(),
                &p.xi,
                &p.xj
            )));
            let rank1 = Vec3::new(1.0, 2.0, 3.0) * Vec3::new(0.5, -1.0, 2.0).transpose();
            assert!(degenerate(pose_from_essential(&rank1, &p.xi, &p.xj)));
            let poses = decompose_essential(&e);
            // Random pairs that no decomposition puts in front of both cameras (depths of opposite
            // signs under both rotations), and rays with no parallax under the true pose.
            let (mut xi, mut xj) = (Vec::new(), Vec::new());
            while xi.len() < 6 {
                let a = Vec2::new(g.random_range(-0.5..0.5), g.random_range(-0.5..0.5));
                let b = Vec2::new(g.random_range(-0.5..0.5), g.random_range(-0.5..0.5));
                let in_front = poses
                    .iter()
                    .any(|q| triangulate_depths(q, &a, &b).is_none_or(|(u, v)| u > 0.0 && v > 0.0));
                if !in_front {
                    xi.push(a);
                    xj.push(b);
                }
            }
            assert!(degenerate(pose_from_essential(&e, &xi, &xj)));
            // Two exact correspondences of E, each in front for a different decomposition (one
            // seen with the true pose, one with its twisted partner): ambiguous.
            let (x, y) = (0..1000)
                .flat_map(|_| {
                    // Rays up to 87° off the axis, so that a twisted pose sees some.
                    let x = Vec3::new(
                        g.random_range(-1.0..1.0),
                        g.random_range(-1.0..1.0),
                        g.random_range(0.05..1.0),
                    ) * g.random_range(0.5..5.0);
                    poses
                        .iter()
                        .filter(|q| (q.r - p.pose.r).norm() > 1e-6)
                        .map(move |q| (x, q.r * x + q.t))
                        .collect::<Vec<_>>()
                })
                .find(|(_, y)| y.z > 0.0)
                .expect("some point is in front of a twisted-pair pose");
            let (a, b) = (x.xy() / x.z, y.xy() / y.z);
            assert!((hom(&b).transpose() * e * hom(&a))[0].abs() < 1e-12);
            let r = pose_from_essential(&e, &[p.xi[0], a], &[p.xj[0], b]);
            match r {
                Err(MvgError::Degenerate { what, fix }) => {
                    assert!(what.contains("cheirality is ambiguous"), "{what}");
                    assert!(fix.contains("parallax"));
                }
                other => panic!("expected ambiguity, got {other:?}"),
            }
            // With a third point of the true pose the winner is clear again (2 vs 1 is < 80 %).
            let (pose, count) =
                pose_from_essential(&e, &[p.xi[0], a, p.xi[1]], &[p.xj[0], b, p.xj[1]]).unwrap();
            assert_eq!(count, 2);
            assert!(same_pose(&pose, &p.pose, 1e-10));
            // Non-finite E never panics in the infallible decomposition.
            let nan = decompose_essential(&bad_e);
            assert!(nan[0].r[(0, 0)].is_nan());
        }
    }
}
