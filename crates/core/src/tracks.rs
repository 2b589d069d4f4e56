//! Point tracks: `m` views × `n` tracks of pixel observations, with visibility.
//!
//! Views and tracks keep the input's 0-based numbering: view `i` and track `j` of a file are
//! `(i, j)` here, and a track that is seen nowhere is simply empty.

use crate::error::{MvgError, Result};
use crate::geom::{Vec2, Vec3};
use rayon::prelude::*;

/// Pixel observations of `n` tracks in `m` views. Missing entries are `None`.
///
/// Stored view-major: the observation of track `j` in view `i` is at `i * n + j`.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracks {
    views: usize,
    tracks: usize,
    obs: Vec<Option<Vec2>>,
}

impl Tracks {
    /// `views × tracks` entries, all missing.
    pub fn new(views: usize, tracks: usize) -> Self {
        Self {
            views,
            tracks,
            obs: vec![None; views * tracks],
        }
    }

    /// Build from a dense array of shape `(m, n, 2)` (row-major) with NaN where not seen.
    ///
    /// Errors when the length is not `m·n·2`, when an entry is infinite, or when exactly one of
    /// the two coordinates of an entry is NaN.
    pub fn from_dense(views: usize, tracks: usize, data: &[f64]) -> Result<Self> {
        check_dense_len(views, tracks, data)?;
        let mut t = Self::new(views, tracks);
        for i in 0..views {
            for j in 0..tracks {
                let k = (i * tracks + j) * 2;
                let (u, v) = (data[k], data[k + 1]);
                match (u.is_nan(), v.is_nan()) {
                    (true, true) => {}
                    (false, false) => {
                        if !u.is_finite() || !v.is_finite() {
                            return Err(MvgError::argument(
                                "x",
                                format!("view {i}, track {j}: infinite coordinate"),
                            ));
                        }
                        t.set(i, j, Vec2::new(u, v));
                    }
                    _ => {
                        return Err(MvgError::argument(
                            "x",
                            format!("view {i}, track {j}: only one coordinate is NaN"),
                        ));
                    }
                }
            }
        }
        Ok(t)
    }

    /// Dense `(m, n, 2)` row-major array with NaN where not seen (the Python layout).
    pub fn to_dense(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.obs.len() * 2);
        for o in &self.obs {
            match o {
                Some(p) => out.extend_from_slice(&[p.x, p.y]),
                None => out.extend_from_slice(&[f64::NAN, f64::NAN]),
            }
        }
        out
    }

    /// Number of views `m`.
    pub fn views(&self) -> usize {
        self.views
    }

    /// Number of tracks `n` (including tracks seen in no view).
    pub fn tracks(&self) -> usize {
        self.tracks
    }

    /// The observation of `track` in `view`, if seen.
    #[inline]
    pub fn get(&self, view: usize, track: usize) -> Option<Vec2> {
        self.obs[view * self.tracks + track]
    }

    /// The homogeneous observation `(u, v, 1)` of `track` in `view`, if seen.
    #[inline]
    pub fn get_hom(&self, view: usize, track: usize) -> Option<Vec3> {
        self.get(view, track).map(|p| Vec3::new(p.x, p.y, 1.0))
    }

    /// Record an observation.
    #[inline]
    pub fn set(&mut self, view: usize, track: usize, p: Vec2) {
        self.obs[view * self.tracks + track] = Some(p);
    }

    /// Remove an observation.
    #[inline]
    pub fn clear(&mut self, view: usize, track: usize) {
        self.obs[view * self.tracks + track] = None;
    }

    /// Total number of observations `V`.
    pub fn observations(&self) -> usize {
        self.obs.iter().filter(|o| o.is_some()).count()
    }

    /// Fraction of the `m × n` entries that are missing.
    pub fn missing_fraction(&self) -> f64 {
        if self.obs.is_empty() {
            0.0
        } else {
            1.0 - self.observations() as f64 / self.obs.len() as f64
        }
    }

    /// Number of views in which `track` is seen.
    pub fn track_length(&self, track: usize) -> usize {
        (0..self.views)
            .filter(|&i| self.get(i, track).is_some())
            .count()
    }

    /// `hist[k]` = number of tracks seen in exactly `k` views (`k = 0..=m`).
    pub fn length_histogram(&self) -> Vec<usize> {
        let mut h = vec![0; self.views + 1];
        for j in 0..self.tracks {
            h[self.track_length(j)] += 1;
        }
        h
    }

    /// True when every track is seen in every view.
    pub fn is_complete(&self) -> bool {
        self.obs.iter().all(|o| o.is_some())
    }

    /// Complete tracks as `x[i][p]`, the point of track `p` in view `i`, as the factorizations
    /// take them.
    ///
    /// Errors: a track not seen in some view (invalid input naming the first, view by view;
    /// incomplete tracks need a missing-data method).
    pub fn complete_views(&self) -> Result<Vec<Vec<Vec2>>> {
        (0..self.views)
            .map(|i| {
                (0..self.tracks)
                    .map(|p| {
                        self.get(i, p).ok_or_else(|| {
                            MvgError::argument(
                                "tracks",
                                format!(
                                    "track {p} is not seen in view {i}: factorization needs complete tracks (drop incomplete tracks or use a missing-data method)"
                                ),
                            )
                        })
                    })
                    .collect()
            })
            .collect()
    }

    /// The observations of one view as `(track, point)` pairs, in track order.
    pub fn view_observations(&self, view: usize) -> impl Iterator<Item = (usize, Vec2)> + '_ {
        (0..self.tracks).filter_map(move |j| self.get(view, j).map(|p| (j, p)))
    }

    /// The observations of one track as `(view, point)` pairs, in view order.
    pub fn track_observations(&self, track: usize) -> impl Iterator<Item = (usize, Vec2)> + '_ {
        (0..self.views).filter_map(move |i| self.get(i, track).map(|p| (i, p)))
    }

    /// Apply `f` to every observation (for example a pixel scaling), keeping visibility.
    pub fn map_points(&self, f: impl Fn(usize, Vec2) -> Vec2) -> Self {
        let mut t = self.clone();
        for (k, o) in t.obs.iter_mut().enumerate() {
            if let Some(p) = o {
                *p = f(k / self.tracks.max(1), *p);
            }
        }
        t
    }
}

/// The length check of a dense `(views, tracks, 2)` array.
fn check_dense_len(views: usize, tracks: usize, data: &[f64]) -> Result<()> {
    if views.checked_mul(tracks).and_then(|e| e.checked_mul(2)) != Some(data.len()) {
        return Err(MvgError::argument(
            "x",
            format!(
                "expected {} values for {views} views × {tracks} tracks × 2, got {}",
                views * tracks * 2,
                data.len()
            ),
        ));
    }
    Ok(())
}

/// Complete tracks from a dense row-major array of shape `(m, n, 2)`: `views[i][p]` is track
/// `p` in view `i`. The one-pass equivalent of [`Tracks::from_dense`] followed by reading every
/// entry, for the methods that need every track in every view (factorization).
///
/// Errors (invalid input): a length that is not `m·n·2`, an infinite coordinate, or a missing
/// (NaN) entry, naming the first one in view-major order.
pub fn complete_views_from_dense(
    views: usize,
    tracks: usize,
    data: &[f64],
) -> Result<Vec<Vec<Vec2>>> {
    check_dense_len(views, tracks, data)?;
    // View by view in parallel; the first bad entry in view-major order is reported.
    let rows: Vec<Result<Vec<Vec2>>> = (0..views)
        .into_par_iter()
        .map(|i| complete_view(i, &data[2 * i * tracks..2 * (i + 1) * tracks]))
        .collect();
    rows.into_iter().collect()
}

/// View `i` of [`complete_views_from_dense`] from its row `(u, v)` pairs.
fn complete_view(i: usize, row: &[f64]) -> Result<Vec<Vec2>> {
    // A branch-free pass first (it vectorizes); the bad entry is looked for only then.
    let finite = row.iter().fold(true, |ok, v| ok & v.is_finite());
    let bad = if finite {
        None
    } else {
        row.chunks_exact(2)
            .position(|v| !(v[0].is_finite() && v[1].is_finite()))
    };
    if let Some(j) = bad {
        let (u, v) = (row[2 * j], row[2 * j + 1]);
        let what = if u.is_nan() && v.is_nan() {
            format!(
                "track {j} is not seen in view {i}: factorization needs complete tracks (drop incomplete tracks or use a missing-data method)"
            )
        } else if u.is_nan() || v.is_nan() {
            format!("view {i}, track {j}: only one coordinate is NaN")
        } else {
            format!("view {i}, track {j}: infinite coordinate")
        };
        return Err(MvgError::argument("x", what));
    }
    Ok(row.chunks_exact(2).map(|v| Vec2::new(v[0], v[1])).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn complete_views_agree_with_tracks_and_name_the_first_gap() {
        // 3 views × 4 tracks, entry (i, p) = (10 i + p, −p).
        let data: Vec<f64> = (0..3)
            .flat_map(|i| (0..4).flat_map(move |p| [(10 * i + p) as f64, -(p as f64)]))
            .collect();
        let views = complete_views_from_dense(3, 4, &data).unwrap();
        let tracks = Tracks::from_dense(3, 4, &data).unwrap();
        for (i, view) in views.iter().enumerate() {
            assert_eq!(view.len(), 4);
            for (p, v) in view.iter().enumerate() {
                assert_eq!(Some(*v), tracks.get(i, p));
            }
        }
        let mut gap = data.clone();
        gap[2 * (4 + 2)] = f64::NAN;
        gap[2 * (4 + 2) + 1] = f64::NAN;
        gap[2 * (8 + 1)] = f64::NAN;
        gap[2 * (8 + 1) + 1] = f64::NAN;
        let err = complete_views_from_dense(3, 4, &gap)
            .unwrap_err()
            .to_string();
        assert!(err.contains("track 2 is not seen in view 1"), "{err}");
        let mut half = data.clone();
        half[2 * 5] = f64::NAN;
        let err = complete_views_from_dense(3, 4, &half)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("view 1, track 1: only one coordinate"),
            "{err}"
        );
        let mut inf = data.clone();
        inf[3] = f64::INFINITY;
        let err = complete_views_from_dense(3, 4, &inf)
            .unwrap_err()
            .to_string();
        assert!(err.contains("view 0, track 1: infinite"), "{err}");
        assert!(complete_views_from_dense(3, 5, &data).is_err());
    }
}
