//! 3D error of a reconstruction against ground truth, after alignment.

use super::projective::{align_projective, transform_point};
use super::similarity::align_similarity;
use crate::error::{MvgError, Result};
use crate::geom::{dehom3, Mat4, Vec4};
use crate::reconstruction::{Frame, Reconstruction};
use nalgebra::Vector3;

/// Size of a point set: the diameter of the smallest sphere *centred at the centroid* that
/// encloses every point, `2 max_k ‖p_k − p̄‖` (0 for an empty set). For the protocols' balls
/// this is close to the ball's diameter, the size protocol B expresses its 3D errors in
/// (docs/protocols.md).
pub fn scene_size(points: &[Vector3<f64>]) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let c = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
    2.0 * points.iter().map(|p| (p - c).norm()).fold(0.0, f64::max)
}

/// RMS distance `sqrt((1/n) Σ ‖a_k − b_k‖²)` between paired points (0 for empty sets).
pub fn rms_distance(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> f64 {
    let n = a.len().min(b.len());
    if n == 0 {
        return 0.0;
    }
    (a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).norm_squared())
        .sum::<f64>()
        / n as f64)
        .sqrt()
}

/// 3D error in percent of the scene size: `100 · rms_distance(aligned, truth) / scene_size(truth)`.
pub fn error_3d_percent(aligned: &[Vector3<f64>], truth: &[Vector3<f64>]) -> f64 {
    100.0 * rms_distance(aligned, truth) / scene_size(truth)
}

/// How a reconstruction was brought into the frame of the truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Alignment {
    /// Least-squares 4×4 homography ([`align_projective`]), for projective reconstructions.
    Projective,
    /// Least-squares similarity ([`align_similarity`]), for metric reconstructions.
    Similarity,
}

impl Alignment {
    /// `"projective"` or `"similarity"`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Alignment::Projective => "projective",
            Alignment::Similarity => "similarity",
        }
    }
}

/// The 3D error of a reconstruction after alignment to the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthComparison {
    /// The alignment used.
    pub aligned_by: Alignment,
    /// The aligning transform `T` (homogeneous points: `X_truth ≈ dehom(T X_rec)`).
    pub transform: Mat4,
    /// RMS 3D distance after alignment (truth units).
    pub rms_3d: f64,
    /// Largest 3D distance after alignment (truth units).
    pub max_3d: f64,
    /// [`scene_size`] of the truth points used.
    pub scene_size: f64,
    /// `100 · rms_3d / scene_size`.
    pub error_3d_percent: f64,
    /// Tracks used: reconstructed (finite, for a similarity) and with a truth point.
    pub points_used: usize,
}

/// Align the homogeneous `points` (per track, `None` where not reconstructed) to `truth` (per
/// track) with `alignment`, and measure the 3D error over the tracks present in both.
///
/// For [`Alignment::Similarity`] points at infinity are left out. Errors with
/// [`MvgError::InvalidInput`] when the lengths differ, and with [`MvgError::Degenerate`] when
/// the alignment is (too few points: 5 for projective, 3 for similarity; or points in special
/// position) or an aligned point lands at infinity.
pub fn compare_points(
    points: &[Option<Vec4>],
    truth: &[Option<Vector3<f64>>],
    alignment: Alignment,
) -> Result<TruthComparison> {
    if points.len() != truth.len() {
        return Err(MvgError::argument(
            "truth",
            format!(
                "the reconstruction has {} tracks but the truth has {}",
                points.len(),
                truth.len()
            ),
        ));
    }
    let pairs: Vec<(Vec4, Vector3<f64>)> = points
        .iter()
        .zip(truth)
        .filter_map(|(x, y)| match (x, y) {
            (Some(x), Some(y)) => Some((*x, *y)),
            _ => None,
        })
        .filter(|(x, _)| alignment == Alignment::Projective || dehom3(x).is_some())
        .collect();
    let dst: Vec<Vector3<f64>> = pairs.iter().map(|p| p.1).collect();
    let (transform, aligned) = match alignment {
        Alignment::Projective => {
            let src: Vec<Vec4> = pairs.iter().map(|p| p.0).collect();
            let h = align_projective(&src, &dst)?;
            let aligned = src
                .iter()
                .map(|x| transform_point(&h, x))
                .collect::<Option<Vec<_>>>()
                .ok_or_else(|| {
                    MvgError::degenerate(
                        "an aligned point lies at infinity",
                        "check the reconstruction for points at infinity",
                    )
                })?;
            (h, aligned)
        }
        Alignment::Similarity => {
            let src: Vec<Vector3<f64>> = pairs.iter().filter_map(|p| dehom3(&p.0)).collect();
            let s = align_similarity(&src, &dst)?;
            (s.to_matrix(), src.iter().map(|x| s.apply(x)).collect())
        }
    };
    let rms = rms_distance(&aligned, &dst);
    let max = aligned
        .iter()
        .zip(&dst)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    let size = scene_size(&dst);
    Ok(TruthComparison {
        aligned_by: alignment,
        transform,
        rms_3d: rms,
        max_3d: max,
        scene_size: size,
        error_3d_percent: 100.0 * rms / size,
        points_used: aligned.len(),
    })
}

/// [`compare_points`] with the alignment the frame calls for: projective for a projective
/// reconstruction, similarity for a metric one.
pub fn compare_to_truth(
    rec: &Reconstruction,
    truth_points: &[Option<Vector3<f64>>],
) -> Result<TruthComparison> {
    let alignment = match rec.frame {
        Frame::Projective => Alignment::Projective,
        Frame::Metric => Alignment::Similarity,
    };
    compare_points(&rec.points, truth_points, alignment)
}

/// [`compare_to_truth`] against a truth reconstruction (its finite points; for instance
/// [`crate::synth::Scene::truth`] or a `truth.json`).
pub fn compare_to_truth_reconstruction(
    rec: &Reconstruction,
    truth: &Reconstruction,
) -> Result<TruthComparison> {
    let pts: Vec<Option<Vector3<f64>>> = truth
        .points
        .iter()
        .map(|p| p.as_ref().and_then(dehom3))
        .collect();
    compare_to_truth(rec, &pts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reconstruction::ViewCamera;
    use crate::synth::{generate, Protocol, SynthOptions};

    #[test]
    fn scene_size_is_the_centred_diameter() {
        let pts = [
            Vector3::new(-1.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 0.5, 0.0),
        ];
        let c = Vector3::new(0.0, 0.5 / 3.0, 0.0);
        assert!((scene_size(&pts) - 2.0 * (pts[0] - c).norm()).abs() < 1e-15);
        assert_eq!(scene_size(&[]), 0.0);
        let shifted: Vec<_> = pts
            .iter()
            .map(|p| p + Vector3::new(0.0, 0.0, 0.1))
            .collect();
        assert!((error_3d_percent(&shifted, &pts) - 100.0 * 0.1 / scene_size(&pts)).abs() < 1e-12);
    }

    #[test]
    fn truth_against_itself_after_a_transform() {
        let s = generate(Protocol::Circular, &SynthOptions::seeded(1)).unwrap();
        let truth = s.truth();
        // Projective: apply a homography to the points (cameras do not enter the comparison).
        let g = Mat4::new(
            1.0, 0.1, 0.0, 3.0, 0.0, 2.0, 0.2, -1.0, 0.1, 0.0, 1.0, 0.5, 0.001, 0.002, 0.0, 1.0,
        );
        let mut proj = truth.clone();
        proj.frame = Frame::Projective;
        proj.points = truth.points.iter().map(|p| p.map(|x| g * x)).collect();
        proj.points[3] = None;
        let c = compare_to_truth_reconstruction(&proj, &truth).unwrap();
        assert_eq!((c.aligned_by, c.points_used), (Alignment::Projective, 49));
        assert!(
            c.error_3d_percent < 1e-9 && c.scene_size > 150.0 && c.scene_size <= 250.0,
            "{c:?}"
        );
        // Metric: a similarity.
        let mut met = truth.clone();
        met.points = truth
            .points
            .iter()
            .map(|p| p.map(|x| Vec4::new(2.0 * x.y, -2.0 * x.x, 2.0 * x.z + 5.0, 1.0)))
            .collect();
        met.cameras[0] = Some(ViewCamera::projective(s.projective_cameras()[0]));
        let c = compare_to_truth_reconstruction(&met, &truth).unwrap();
        assert_eq!((c.aligned_by, c.points_used), (Alignment::Similarity, 50));
        assert!(c.rms_3d < 1e-9 && c.max_3d < 1e-9);
        assert_eq!(c.aligned_by.as_str(), "similarity");
        // Shapes must agree.
        assert!(compare_to_truth(&met, &[None]).is_err());
    }
}
