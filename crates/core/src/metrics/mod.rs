//! Reprojection figures, alignment of reconstructions to ground truth, statistical floors.
//!
//! - [`reprojection_stats`]: `E`, `V`, `normalized_cost = sqrt(E / 2V)`, `rms_point = sqrt(E / V)`,
//!   the mean ("2D error"), median and largest residual (docs/conventions.md, “Reprojection figures”).
//! - [`ml_residual_floor`], [`ml_estimation_floor`]: `σ sqrt(1 − d/N)` and `σ sqrt(d/N)` with
//!   [`projective_dof`] `= 11m + 3n − 15` (`N = 2V`) or [`fundamental_dof`] `= 3n + 7` (`N = 4n`).
//! - [`align_similarity`] (Umeyama, with scale) and [`align_projective`] (DLT + Levenberg–Marquardt
//!   on the Euclidean 3D error), and [`compare_to_truth`], which picks the one the reconstruction's
//!   frame calls for and reports the 3D error in percent of [`scene_size`].
//! - [`gfr_fundamental`], [`gfr_homography`]: protocol J's ground-truth feature residual of an
//!   estimated relation.

mod floors;
mod gfr;
mod projective;
mod reprojection;
mod similarity;
mod truth;

pub use floors::{
    fundamental_dof, fundamental_measurements, ml_estimation_floor, ml_residual_floor,
    projective_dof, projective_measurements,
};
pub use gfr::{gfr_fundamental, gfr_homography};
pub use projective::{
    align_projective, align_projective_linear, projective_alignment_cost, transform_point,
};
pub use reprojection::{
    reprojection_residuals, reprojection_stats, reprojection_stats_of, ReprojectionStats, Residual,
    Residuals,
};
pub use similarity::{align_similarity, Similarity};

use crate::{MvgError, Result};

/// The alignments' argument check: as many targets as sources, every coordinate finite.
fn check_matched<const S: usize, const D: usize>(
    src: &[nalgebra::SVector<f64, S>],
    dst: &[nalgebra::SVector<f64, D>],
) -> Result<()> {
    if src.len() != dst.len() {
        return Err(MvgError::argument(
            "dst",
            format!("{} source points but {} targets", src.len(), dst.len()),
        ));
    }
    let finite = |c: &[f64]| c.iter().all(|v| v.is_finite());
    if !(src.iter().all(|p| finite(p.as_slice())) && dst.iter().all(|p| finite(p.as_slice()))) {
        return Err(MvgError::argument("points", "a coordinate is not finite"));
    }
    Ok(())
}
pub use truth::{
    compare_points, compare_to_truth, compare_to_truth_reconstruction, error_3d_percent,
    rms_distance, scene_size, Alignment, TruthComparison,
};
