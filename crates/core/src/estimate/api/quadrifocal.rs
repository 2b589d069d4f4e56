//! [`estimate_quadrifocal`]: the quadrifocal tensor of four views.

use super::info::FitInfo;
use super::options::method_enum;
use super::Estimate;
use crate::error::Result;
use crate::estimate::quadrifocal::{cameras_from_quadrifocal_in_frames, quadrifocal_linear};
use crate::estimate::serialize as ser;
use crate::estimate::trifocal::optimal_point;
use crate::geom::{Mat34, Vec2};
use crate::standardize::hartley_of;
use crate::tensor::Quadrifocal;
use serde::Serialize;

method_enum! {
    /// How [`estimate_quadrifocal`] estimates the tensor.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub enum QuadrifocalMethod {
        /// The normalized linear fit to ≥ 6 quadruples, no internal constraint enforced (the
        /// only method).
        #[default]
        Linear = "linear",
    }
}

/// What [`estimate_quadrifocal`] did and found beside the tensor.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct QuadrifocalInfo {
    /// The report common to every estimate; its errors are the optimal 4-view reprojection
    /// errors of the quadruples for [`QuadrifocalInfo::cameras`] (none when there are none).
    #[serde(flatten)]
    pub fit: FitInfo,
    /// Four cameras in pixels recovered from the tensor, when recovery succeeds (otherwise a
    /// warning says so).
    #[serde(
        skip_serializing_if = "Option::is_none",
        serialize_with = "ser::optional_matrices"
    )]
    pub cameras: Option<[Mat34; 4]>,
}

impl AsRef<FitInfo> for QuadrifocalInfo {
    fn as_ref(&self) -> &FitInfo {
        &self.fit
    }
}

/// Quadrifocal tensor from ≥ 6 pixel point quadruples `x[0][k] ↔ … ↔ x[3][k]` with image
/// noise `sigma_px` (px per coordinate), by `method` ([`QuadrifocalMethod`]): normalized
/// linear estimate, no internal constraints enforced; see [`crate::estimate::quadrifocal`]
/// for its conditioning.
///
/// # Errors
/// [`crate::MvgError::InvalidInput`] for lists of different lengths, non-finite points or a bad
/// `sigma_px`; [`crate::MvgError::Degenerate`] when the quadruples do not determine a tensor.
///
/// # Examples
/// ```
/// use mvg::estimate::{estimate_quadrifocal, QuadrifocalMethod};
/// use mvg::synth::protocol_j::{trial, Geometry, Motion};
///
/// let t = trial(4, Geometry::Strong, Motion::Lateral, 20, 0.0, 5)?;
/// let x = [&t.noisy[0][..], &t.noisy[1][..], &t.noisy[2][..], &t.noisy[3][..]];
/// let est = estimate_quadrifocal(x, 1.0, &QuadrifocalMethod::Linear)?;
/// assert!((est.model.q.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-9);
/// # Ok::<(), mvg::MvgError>(())
/// ```
pub fn estimate_quadrifocal(
    x: [&[Vec2]; 4],
    sigma_px: f64,
    method: &QuadrifocalMethod,
) -> Result<Estimate<Quadrifocal, QuadrifocalInfo>> {
    let mut fit = FitInfo::checked(method, x[0].len(), sigma_px)?;
    let q = quadrifocal_linear(x)?;
    let frame = |v: usize| hartley_of(x[v]);
    let frames = [frame(0)?, frame(1)?, frame(2)?, frame(3)?];
    let cameras = cameras_from_quadrifocal_in_frames(&q, &frames).ok();
    match &cameras {
        Some(cams) => {
            let res: Vec<f64> = (0..x[0].len())
                .map(|k| {
                    let obs = [x[0][k], x[1][k], x[2][k], x[3][k]];
                    optimal_point(cams, &obs, &[sigma_px; 4]).map_or(f64::INFINITY, |(_, c)| c)
                })
                .collect();
            fit.set_costs(&res, sigma_px);
        }
        None => fit
            .warnings
            .push("no cameras could be recovered from the tensor".into()),
    }
    Ok(Estimate {
        model: q,
        info: QuadrifocalInfo { fit, cameras },
    })
}
