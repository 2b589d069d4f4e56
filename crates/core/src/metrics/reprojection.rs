//! Reprojection residuals and the figures quoted for them (docs/conventions.md, “Reprojection
//! figures”).

use crate::error::{MvgError, Result};
use crate::geom::{dehom, Mat34, Vec2, Vec4};
use crate::reconstruction::Reconstruction;
use crate::tracks::Tracks;
use std::collections::BTreeMap;

/// The reprojection residual of one observation: `r = dehom(P_i X_j) − x_ij` (px).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Residual {
    /// View `i`.
    pub view: usize,
    /// Track `j`.
    pub track: usize,
    /// Projection minus measurement (px).
    pub r: Vec2,
}

/// All residuals of a reconstruction against its tracks.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Residuals {
    /// One per observation of a reconstructed track in a reconstructed view whose projection is
    /// finite, in view-major order.
    pub residuals: Vec<Residual>,
    /// `(view, track)` of the observations skipped because `P_i X_j` is at infinity (third
    /// coordinate zero) or not finite.
    pub at_infinity: Vec<(usize, usize)>,
}

impl Residuals {
    /// `E = Σ ‖r‖²` (px²).
    pub fn sum_squared(&self) -> f64 {
        self.residuals.iter().map(|r| r.r.norm_squared()).sum()
    }
}

/// Residuals of `cameras` (per view) and homogeneous `points` (per track) against `tracks`.
///
/// Every observation `x_ij` with `cameras[i]` and `points[j]` both present is projected
/// homogeneously, `y = P_i X_j`, whatever the sign of its depth; an observation whose `y` is at
/// infinity is listed in [`Residuals::at_infinity`] instead. Errors with
/// [`MvgError::InvalidInput`] when the shapes differ from the tracks' `m × n`.
pub fn reprojection_residuals(
    cameras: &[Option<Mat34>],
    points: &[Option<Vec4>],
    tracks: &Tracks,
) -> Result<Residuals> {
    if cameras.len() != tracks.views() || points.len() != tracks.tracks() {
        return Err(MvgError::argument(
            "tracks",
            format!(
                "the reconstruction has {} views × {} tracks but the tracks have {} × {}",
                cameras.len(),
                points.len(),
                tracks.views(),
                tracks.tracks()
            ),
        ));
    }
    let mut out = Residuals::default();
    for (i, p) in cameras.iter().enumerate() {
        let Some(p) = p else { continue };
        for (j, x) in tracks.view_observations(i) {
            let Some(xw) = &points[j] else { continue };
            match dehom(&(p * xw)) {
                Some(y) => out.residuals.push(Residual {
                    view: i,
                    track: j,
                    r: y - x,
                }),
                None => out.at_infinity.push((i, j)),
            }
        }
    }
    Ok(out)
}

/// Summary figures of the reprojection residuals (docs/conventions.md, “Reprojection figures”).
///
/// With `E = Σ ‖r‖²` over the `V` counted observations:
/// `normalized_cost = sqrt(E / 2V)` (per-coordinate RMS, the figure of the best-known optima of
/// protocol A in docs/protocols.md), `rms_point = sqrt(E / V)` (per-point Euclidean RMS, `√2 ×`
/// the former), and `mean_error = (1/V) Σ ‖r‖` (the "2D error" of Sturm & Triggs, ECCV'96,
/// §4.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReprojectionStats {
    /// `V`: observations counted.
    pub observations: usize,
    /// Observations skipped because their projection is at infinity.
    pub at_infinity: usize,
    /// `E = Σ ‖r‖²` (px²).
    pub sum_squared: f64,
    /// `sqrt(E / 2V)` (px).
    pub normalized_cost_px: f64,
    /// `sqrt(E / V)` (px).
    pub rms_point_px: f64,
    /// `(1/V) Σ ‖r‖` (px).
    pub mean_error_px: f64,
    /// Median of `‖r‖` (px; the mean of the two middle values for even `V`).
    pub median_error_px: f64,
    /// `max ‖r‖` (px).
    pub max_error_px: f64,
}

impl ReprojectionStats {
    /// The figures of `residuals`. Errors with [`MvgError::Degenerate`] when no observation
    /// could be counted (`V = 0`).
    pub fn from_residuals(residuals: &Residuals) -> Result<Self> {
        let v = residuals.residuals.len();
        if v == 0 {
            return Err(MvgError::degenerate(
                "no observation of a reconstructed track in a reconstructed view",
                "check that the reconstruction and the tracks belong together",
            ));
        }
        let mut norms: Vec<f64> = residuals.residuals.iter().map(|r| r.r.norm()).collect();
        let e = residuals.sum_squared();
        if !e.is_finite() {
            return Err(MvgError::degenerate(
                "the reprojection error overflows: some points project (nearly) to infinity",
                "check the reconstruction for points at or near the plane at infinity of a camera",
            ));
        }
        let mean = norms.iter().sum::<f64>() / v as f64;
        norms.sort_by(f64::total_cmp);
        let median = if v % 2 == 1 {
            norms[v / 2]
        } else {
            0.5 * (norms[v / 2 - 1] + norms[v / 2])
        };
        Ok(Self {
            observations: v,
            at_infinity: residuals.at_infinity.len(),
            sum_squared: e,
            normalized_cost_px: (e / (2 * v) as f64).sqrt(),
            rms_point_px: (e / v as f64).sqrt(),
            mean_error_px: mean,
            median_error_px: median,
            max_error_px: norms[v - 1],
        })
    }

    /// The figures under the reconstruction-file names (`observations`, `normalized_cost_px`,
    /// `rms_point_px`, `mean_error_px`, `median_error_px`, `max_error_px`, `sum_squared_px2`,
    /// `at_infinity`), ready to merge into [`Reconstruction::stats`].
    pub fn to_stats(&self) -> BTreeMap<String, serde_json::Value> {
        let mut m = BTreeMap::new();
        let mut put = |k: &str, v: serde_json::Value| {
            m.insert(k.to_string(), v);
        };
        put("observations", self.observations.into());
        put("at_infinity", self.at_infinity.into());
        put("sum_squared_px2", self.sum_squared.into());
        put("normalized_cost_px", self.normalized_cost_px.into());
        put("rms_point_px", self.rms_point_px.into());
        put("mean_error_px", self.mean_error_px.into());
        put("median_error_px", self.median_error_px.into());
        put("max_error_px", self.max_error_px.into());
        m
    }
}

/// [`ReprojectionStats`] of a reconstruction against its tracks: every observation of a
/// reconstructed track in a reconstructed view (see [`reprojection_residuals`]).
///
/// Errors with [`MvgError::InvalidInput`] when the shapes differ, [`MvgError::Degenerate`] when
/// nothing can be counted.
pub fn reprojection_stats(rec: &Reconstruction, tracks: &Tracks) -> Result<ReprojectionStats> {
    let cameras: Vec<Option<Mat34>> = rec.cameras.iter().map(|c| c.map(|c| c.p)).collect();
    reprojection_stats_of(&cameras, &rec.points, tracks)
}

/// [`ReprojectionStats`] of bare cameras and homogeneous points against `tracks`.
pub fn reprojection_stats_of(
    cameras: &[Option<Mat34>],
    points: &[Option<Vec4>],
    tracks: &Tracks,
) -> Result<ReprojectionStats> {
    ReprojectionStats::from_residuals(&reprojection_residuals(cameras, points, tracks)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{generate, Noise, Protocol, SynthOptions};

    #[test]
    fn figures_follow_their_definitions() {
        let p = Mat34::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        let mut t = Tracks::new(2, 3);
        // Point 0 at (0, 0, 1) seen at (3, 4): |r| = 5. Point 1 at (1, 1, 1) seen exactly.
        t.set(0, 0, Vec2::new(3.0, 4.0));
        t.set(0, 1, Vec2::new(1.0, 1.0));
        t.set(1, 0, Vec2::new(0.0, 0.0)); // view 1 not reconstructed
        t.set(0, 2, Vec2::new(0.0, 0.0)); // point 2 at infinity in view 0
        let points = [
            Some(Vec4::new(0.0, 0.0, 1.0, 1.0)),
            Some(Vec4::new(1.0, 1.0, 1.0, 1.0)),
            Some(Vec4::new(1.0, 0.0, 0.0, 0.0)),
        ];
        let s = reprojection_stats_of(&[Some(p), None], &points, &t).unwrap();
        assert_eq!((s.observations, s.at_infinity), (2, 1));
        assert_eq!(s.sum_squared, 25.0);
        assert!((s.normalized_cost_px - (25.0f64 / 4.0).sqrt()).abs() < 1e-15);
        assert!((s.rms_point_px - (25.0f64 / 2.0).sqrt()).abs() < 1e-15);
        assert_eq!(
            (s.mean_error_px, s.median_error_px, s.max_error_px),
            (2.5, 2.5, 5.0)
        );
        assert_eq!(s.to_stats()["observations"], serde_json::json!(2));
        // Shapes must agree; nothing to count is degenerate.
        assert!(reprojection_stats_of(&[Some(p)], &points, &t).is_err());
        let e = reprojection_stats_of(&[None, None], &points, &t).unwrap_err();
        assert!(e.is_degenerate());
    }

    #[test]
    fn truth_cost_equals_the_noise() {
        // 10 views × 200 points = 2000 observations, σ = 0.5 px.
        let opts = SynthOptions::seeded(17)
            .with_points(200)
            .with_noise(Noise::Gaussian { sigma: 0.5 });
        let s = generate(Protocol::Circular, &opts).unwrap();
        let st = reprojection_stats(&s.truth(), &s.tracks).unwrap();
        assert_eq!(st.observations, 2000);
        assert!(
            (st.normalized_cost_px / 0.5 - 1.0).abs() < 0.1,
            "{}",
            st.normalized_cost_px
        );
        assert!((st.rms_point_px / st.normalized_cost_px - 2f64.sqrt()).abs() < 1e-12);
        // Mean Euclidean error of 2D Gaussian noise: σ √(π/2).
        assert!((st.mean_error_px / (0.5 * (std::f64::consts::PI / 2.0).sqrt()) - 1.0).abs() < 0.1);
        let clean = reprojection_stats(&s.truth(), &s.clean).unwrap();
        assert!(clean.max_error_px < 1e-9);
    }
}
