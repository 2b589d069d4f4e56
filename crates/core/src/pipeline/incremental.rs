//! Incremental projective reconstruction of tracks with missing entries, without ground truth.
//!
//! 1. **Seed pair.** The view graph (views joined when they share a track) must be connected.
//!    The seed is the first pair, by decreasing count of shared tracks (at least 8; ties in
//!    lexicographic order), whose fundamental matrix `x_jᵀ F x_i = 0`, estimated by the
//!    statistically optimal fit ([`crate::estimate::FundamentalMethod::Optimal`]) at the noise
//!    level `σ`, has a lower GRIC than the optimal homography (Torr, CVPR'97: parallax), and
//!    the canonical pair `P_i = [I | 0]`, `P_j = [[e']× F | e']` (`e'` the left null vector of
//!    `F`, Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., Result 9.14) gives the first
//!    two cameras; the shared tracks are triangulated ([`triangulate_tracks`]).
//! 2. **Growth.** The unplaced view that sees the most triangulated (finite) points is
//!    resected by the DLT on homogeneous points (`resect_homogeneous`; ties broken by the
//!    lower index), then every track
//!    seen in at least 2 placed views and not yet triangulated is triangulated. A view whose
//!    resection fails (fewer than [`MIN_CAMERA_OBSERVATIONS`] known points, or a degenerate set)
//!    waits for the next round; when no view can be resected, the rest stay unplaced.
//! 3. **Refinement.** The placed part (placed views, triangulated tracks seen in ≥ 2 of them)
//!    is bundle-adjusted ([`bundle_adjust_projective`]) whenever the number of placed views has
//!    grown by the factor `1 + growth` ([`IncrementalOptions::growth`]) since the last
//!    adjustment (for the default 0.25: after each of the first views, then every quarter of
//!    the placed count), and once at the end over every placed view and every track seen in
//!    ≥ 2 of them.

use crate::bundle::{bundle_adjust_projective, BundleOptions, MIN_CAMERA_OBSERVATIONS};
use crate::error::{MvgError, Result};
use crate::estimate::residuals::{sampson_fundamental_sq, sampson_homography_sq};
use crate::estimate::robust::gric;
use crate::estimate::{
    estimate_fundamental, estimate_homography, FundamentalMethod, HomographyMethod,
};
use crate::factorize::depths::left_null_vector;
use crate::geom::{skew, Mat3, Mat34, Vec2, Vec4};
use crate::linalg::null_vector;
use crate::metrics::reprojection_stats_of;
use crate::reconstruction::{Frame, Reconstruction, ViewCamera};
use crate::standardize::hartley;
use crate::tracks::Tracks;
use crate::triangulate::{triangulate_tracks, TriangulateOptions};
use nalgebra::{DMatrix, Matrix4};

/// Options of [`incremental_projective`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IncrementalOptions {
    /// Bundle adjustment of the placed part and of the whole (loss, search, `σ`: the noise
    /// level also used for the seed pair's fundamental matrix). Default
    /// [`BundleOptions::default`] with at most 300 iterations.
    pub bundle: BundleOptions,
    /// Relative growth of the number of placed views between two intermediate bundle
    /// adjustments (`> 0`). Default 0.25.
    pub growth: f64,
}

impl Default for IncrementalOptions {
    fn default() -> Self {
        let mut bundle = BundleOptions::default();
        bundle.solver.max_iterations = 300;
        Self {
            bundle,
            growth: 0.25,
        }
    }
}

/// One bundle adjustment of the incremental path.
#[derive(Debug, Clone, PartialEq)]
pub struct IncrementalStep {
    /// Views placed when it ran.
    pub views: usize,
    /// Tracks it refined.
    pub tracks: usize,
    /// Its `normalized_cost_px = sqrt(E / 2V)` (px) before the adjustment.
    pub initial_cost_px: f64,
    /// After the adjustment.
    pub final_cost_px: f64,
}

/// The result of [`incremental_projective`].
#[derive(Debug, Clone)]
pub struct IncrementalRun {
    /// The final reconstruction, projective frame: a camera per placed view (`None` for the
    /// unplaced), a point per track seen in ≥ 2 placed views (`None` otherwise).
    pub reconstruction: Reconstruction,
    /// The views in the order they were placed (the seed pair first).
    pub order: Vec<usize>,
    /// Every bundle adjustment, the final one last.
    pub steps: Vec<IncrementalStep>,
    /// `normalized_cost_px` of the final adjustment (px).
    pub normalized_cost_px: f64,
    /// Tracks seen in fewer than 2 placed views, left out.
    pub tracks_left_out: Vec<usize>,
    /// Views that could not be resected.
    pub views_not_placed: Vec<usize>,
}

/// Connected components of the view graph (views joined when they share a track), each
/// sorted, in order of their smallest view.
pub fn view_components(tracks: &Tracks) -> Vec<Vec<usize>> {
    let m = tracks.views();
    let mut parent: Vec<usize> = (0..m).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    for j in 0..tracks.tracks() {
        let mut views = tracks.track_observations(j).map(|(i, _)| i);
        if let Some(first) = views.next() {
            for i in views {
                let (a, b) = (root(&mut parent, first), root(&mut parent, i));
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut components: Vec<Vec<usize>> = Vec::new();
    let mut index = vec![usize::MAX; m];
    for i in 0..m {
        let r = root(&mut parent, i);
        if index[r] == usize::MAX {
            index[r] = components.len();
            components.push(Vec::new());
        }
        components[index[r]].push(i);
    }
    components
}

/// The canonical cameras of `F` (`x_jᵀ F x_i = 0`): `P_i = [I | 0]`, `P_j = [[e']× F | e']`
/// with `e'` the unit left null vector of `F` (`e'ᵀ F = 0`,
/// [`crate::factorize::depths::left_null_vector`]). Errors: a zero or non-finite `F`.
pub fn canonical_cameras(f: &Mat3) -> Result<[Mat34; 2]> {
    let e = left_null_vector(f)?;
    let mut pj = Mat34::zeros();
    pj.fixed_view_mut::<3, 3>(0, 0).copy_from(&(skew(&e) * f));
    pj.set_column(3, &e);
    Ok([Mat34::identity(), pj])
}

/// Relative size of the second-smallest singular value of the resection system below which
/// its null space is not unique (rounding level of the standardized system).
const RESECTION_RANK_TOLERANCE: f64 = 1e-10;

/// Projective resection of homogeneous `world` points (`n ≥ 6`) seen at the pixels `image`:
/// the DLT rows `u (P³·Y) − P¹·Y = 0`, `v (P³·Y) − P²·Y = 0` in Hartley-standardized image
/// coordinates and the whitened world `Y = S⁻¹ Vᵀ X` (`X` the unit points as rows of
/// `U S Vᵀ`), so that points at or near the plane at infinity of the projective frame (common
/// in a frame fixed by `P_1 = [I | 0]`) are ordinary. Returns `T⁻¹ P̃ S⁻¹ Vᵀ` of unit
/// Frobenius norm.
///
/// Errors: [`MvgError::Degenerate`] when fewer than 6 points are given or the system's null
/// space is not one-dimensional (coplanar points, or points on a twisted cubic through the
/// centre).
fn resect_homogeneous(world: &[Vec4], image: &[Vec2]) -> Result<Mat34> {
    let n = world.len();
    if n < MIN_CAMERA_OBSERVATIONS {
        return Err(MvgError::degenerate(
            format!("{n} known points: projective resection needs {MIN_CAMERA_OBSERVATIONS}"),
            "triangulate more tracks seen in the view",
        ));
    }
    let t = hartley(image.iter().copied())?;
    let units = DMatrix::from_fn(n, 4, |r, c| world[r][c] / world[r].norm());
    let svd = units.svd(false, true);
    let vt = svd.v_t.expect("requested Vᵀ");
    let h = Matrix4::from_fn(|r, c| vt[(r, c)] / svd.singular_values[r].max(f64::MIN_POSITIVE));
    let mut a = DMatrix::zeros(2 * n, 12);
    for (k, (x, p)) in world.iter().zip(image).enumerate() {
        let y = h * x;
        let y = y / y.norm();
        let q = t.apply_point(p);
        for (row, coord) in [(2 * k, q.x), (2 * k + 1, q.y)] {
            let first = row - 2 * k;
            for c in 0..4 {
                a[(row, 4 * first + c)] = -y[c];
                a[(row, 8 + c)] = coord * y[c];
            }
        }
    }
    let (v, sv) = null_vector(&a)?;
    if sv[10] <= RESECTION_RANK_TOLERANCE * sv[0] {
        return Err(MvgError::degenerate(
            "the known points do not fix the camera (the resection system has a null space \
             of dimension > 1)",
            "add known points off the plane and away from the view's critical curve",
        ));
    }
    let p = t.unstandardize_camera(&Mat34::from_fn(|r, c| v[4 * r + c])) * h;
    Ok(p / p.norm())
}

/// Tracks restricted to the `views` and `kept` tracks (observation of `views[a]`, `kept[b]`
/// at `(a, b)`).
fn restrict(tracks: &Tracks, views: &[usize], kept: &[usize]) -> Tracks {
    let mut out = Tracks::new(views.len(), kept.len());
    for (b, &j) in kept.iter().enumerate() {
        for (a, &i) in views.iter().enumerate() {
            if let Some(x) = tracks.get(i, j) {
                out.set(a, b, x);
            }
        }
    }
    out
}

/// The state of the growth: cameras per view, points per track.
struct Growth<'a> {
    tracks: &'a Tracks,
    cameras: Vec<Option<Mat34>>,
    points: Vec<Option<Vec4>>,
    order: Vec<usize>,
}

impl Growth<'_> {
    fn placed_count(&self, j: usize) -> usize {
        self.tracks
            .track_observations(j)
            .filter(|&(i, _)| self.cameras[i].is_some())
            .count()
    }

    /// Triangulates every track seen in ≥ 2 placed views that has no point yet.
    fn triangulate_new(&mut self) -> Result<()> {
        let new: Vec<usize> = (0..self.tracks.tracks())
            .filter(|&j| self.points[j].is_none() && self.placed_count(j) >= 2)
            .collect();
        if new.is_empty() {
            return Ok(());
        }
        let cams: Vec<Mat34> = self
            .order
            .iter()
            .map(|&i| self.cameras[i].unwrap())
            .collect();
        let sub = restrict(self.tracks, &self.order, &new);
        let found = triangulate_tracks(&cams, &sub, &TriangulateOptions::default())?;
        for (b, t) in found.into_iter().enumerate() {
            self.points[new[b]] = t.map(|t| t.x);
        }
        Ok(())
    }

    /// Bundle-adjusts the placed views and the triangulated tracks seen in ≥ 2 of them.
    fn adjust(&mut self, opts: &BundleOptions) -> Result<IncrementalStep> {
        let kept: Vec<usize> = (0..self.tracks.tracks())
            .filter(|&j| self.points[j].is_some() && self.placed_count(j) >= 2)
            .collect();
        let cams: Vec<Mat34> = self
            .order
            .iter()
            .map(|&i| self.cameras[i].unwrap())
            .collect();
        let pts: Vec<Vec4> = kept.iter().map(|&j| self.points[j].unwrap()).collect();
        let sub = restrict(self.tracks, &self.order, &kept);
        let (rec, summary) = bundle_adjust_projective(&cams, &pts, &sub, opts)?;
        for (a, &i) in self.order.iter().enumerate() {
            self.cameras[i] = rec.cameras[a].as_ref().map(|c| c.p);
        }
        for (b, &j) in kept.iter().enumerate() {
            self.points[j] = rec.points[b];
        }
        let v = 2.0 * sub.observations() as f64;
        let to_px = |cost: f64| (cost * opts.sigma * opts.sigma / v).sqrt();
        Ok(IncrementalStep {
            views: cams.len(),
            tracks: kept.len(),
            initial_cost_px: to_px(summary.optimizer.initial_cost),
            final_cost_px: summary.stats.normalized_cost_px,
        })
    }

    /// Resects the unplaced view seeing the most triangulated points; `None` when none can be.
    fn resect_next(&mut self) -> Option<usize> {
        let mut candidates: Vec<(usize, usize)> = (0..self.tracks.views())
            .filter(|&i| self.cameras[i].is_none())
            .map(|i| {
                let known = self
                    .tracks
                    .view_observations(i)
                    .filter(|&(j, _)| self.points[j].is_some())
                    .count();
                (i, known)
            })
            .filter(|&(_, known)| known >= MIN_CAMERA_OBSERVATIONS)
            .collect();
        candidates.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
        for (i, _) in candidates {
            let (world, image): (Vec<Vec4>, Vec<Vec2>) = self
                .tracks
                .view_observations(i)
                .filter_map(|(j, x)| self.points[j].map(|w| (w, x)))
                .unzip();
            if let Ok(p) = resect_homogeneous(&world, &image) {
                self.cameras[i] = Some(p);
                self.order.push(i);
                return Some(i);
            }
        }
        None
    }
}

/// Fewest shared tracks of a seed pair: the 8-point count that fixes `F` linearly.
const MIN_SEED_TRACKS: usize = 8;

/// The seed pair and its `F`: the first pair, by decreasing count of shared tracks (`shared`,
/// row-major upper triangle; ties in lexicographic order), whose optimal `F` has a lower GRIC
/// than its optimal homography (Torr, CVPR'97: the correspondences show parallax off a
/// plane).
fn seed_pair(tracks: &Tracks, shared: &[usize], sigma: f64) -> Result<(usize, usize, Mat3)> {
    let m = tracks.views();
    let mut pairs: Vec<(usize, usize)> = (0..m)
        .flat_map(|i| (i + 1..m).map(move |k| (i, k)))
        .filter(|&(i, k)| shared[i * m + k] >= MIN_SEED_TRACKS)
        .collect();
    pairs.sort_by_key(|&(i, k)| (std::cmp::Reverse(shared[i * m + k]), i, k));
    if pairs.is_empty() {
        let best = (0..m)
            .flat_map(|i| (i + 1..m).map(move |k| shared[i * m + k]))
            .max()
            .unwrap_or(0);
        return Err(MvgError::degenerate(
            format!(
                "the pair of views sharing the most tracks shares {best}: the seed pair's \
                 fundamental matrix needs at least {MIN_SEED_TRACKS}"
            ),
            "add tracks seen in two views",
        ));
    }
    let optimal = || crate::estimate::fundamental::OptimalOptions::default();
    for &(i, k) in &pairs {
        let common: Vec<usize> = (0..tracks.tracks())
            .filter(|&j| tracks.get(i, j).is_some() && tracks.get(k, j).is_some())
            .collect();
        let xi: Vec<Vec2> = common.iter().map(|&j| tracks.get(i, j).unwrap()).collect();
        let xk: Vec<Vec2> = common.iter().map(|&j| tracks.get(k, j).unwrap()).collect();
        let Ok(f) = estimate_fundamental(&xi, &xk, sigma, &FundamentalMethod::Optimal(optimal()))
        else {
            continue;
        };
        let f = f.model;
        let scaled = |e: f64| e / (sigma * sigma);
        let ef: Vec<f64> = xi
            .iter()
            .zip(&xk)
            .map(|(a, b)| scaled(sampson_fundamental_sq(&f, a, b)))
            .collect();
        let gric_h = estimate_homography(&xi, &xk, sigma, &HomographyMethod::Optimal(optimal()))
            .map_or(f64::INFINITY, |h| {
                let eh: Vec<f64> = xi
                    .iter()
                    .zip(&xk)
                    .map(|(a, b)| scaled(sampson_homography_sq(&h.model, a, b)))
                    .collect();
                gric(&eh, 2, 8, 4)
            });
        if gric(&ef, 3, 7, 4) < gric_h {
            return Ok((i, k, f));
        }
    }
    Err(MvgError::degenerate(
        format!(
            "no pair of views sharing at least {MIN_SEED_TRACKS} tracks shows parallax: a \
             homography explains each (GRIC) of the {} pairs",
            pairs.len()
        ),
        "add views whose centres are off the baseline, or points off the dominant plane",
    ))
}

/// Incremental projective reconstruction of `tracks` (module documentation): seed pair from
/// its fundamental matrix, resection of one view at a time, triangulation of the tracks it
/// completes, bundle adjustment after growth by the factor `1 + opts.growth` and at the end.
///
/// Errors: [`MvgError::InvalidInput`] for invalid options; [`MvgError::Degenerate`] for fewer
/// than 2 views, a disconnected view graph (naming its components), a seed pair sharing
/// fewer than 8 tracks or none with parallax off a homography (GRIC), and the errors of the bundle
/// adjustments.
pub fn incremental_projective(
    tracks: &Tracks,
    opts: &IncrementalOptions,
) -> Result<IncrementalRun> {
    opts.bundle.validate()?;
    if !(opts.growth.is_finite() && opts.growth > 0.0) {
        return Err(MvgError::argument(
            "growth",
            format!("must be finite and > 0, got {}", opts.growth),
        ));
    }
    let m = tracks.views();
    if m < 2 {
        return Err(MvgError::degenerate(
            format!("{m} view(s): a projective reconstruction needs at least 2"),
            "add views",
        ));
    }
    let components = view_components(tracks);
    if components.len() > 1 {
        return Err(MvgError::degenerate(
            format!("the view graph is disconnected, components {components:?} share no track"),
            "add tracks linking the components, or reconstruct each component on its own",
        ));
    }
    let mut shared = vec![0usize; m * m];
    for j in 0..tracks.tracks() {
        let views: Vec<usize> = tracks.track_observations(j).map(|(i, _)| i).collect();
        for (a, &i) in views.iter().enumerate() {
            for &k in &views[a + 1..] {
                shared[i.min(k) * m + i.max(k)] += 1;
            }
        }
    }
    let (si, sj, f) = seed_pair(tracks, &shared, opts.bundle.sigma)?;
    let [pi, pj] = canonical_cameras(&f)?;
    let mut g = Growth {
        tracks,
        cameras: vec![None; m],
        points: vec![None; tracks.tracks()],
        order: vec![si, sj],
    };
    g.cameras[si] = Some(pi);
    g.cameras[sj] = Some(pj);
    g.triangulate_new()?;
    let mut steps = vec![g.adjust(&opts.bundle)?];
    let mut last_adjusted = 2usize;
    while g.order.len() < m {
        if g.resect_next().is_none() {
            break;
        }
        g.triangulate_new()?;
        let placed = g.order.len();
        if placed < m && placed as f64 >= (1.0 + opts.growth) * last_adjusted as f64 {
            steps.push(g.adjust(&opts.bundle)?);
            last_adjusted = placed;
        }
    }
    steps.push(g.adjust(&opts.bundle)?);
    let views_not_placed: Vec<usize> = (0..m).filter(|&i| g.cameras[i].is_none()).collect();
    let tracks_left_out: Vec<usize> = (0..tracks.tracks())
        .filter(|&j| g.placed_count(j) < 2 || g.points[j].is_none())
        .collect();
    for &j in &tracks_left_out {
        g.points[j] = None;
    }
    let stats = reprojection_stats_of(&g.cameras, &g.points, tracks)?;
    let reconstruction = Reconstruction {
        frame: Frame::Projective,
        cameras: g
            .cameras
            .iter()
            .map(|p| p.map(ViewCamera::projective))
            .collect(),
        points: g.points,
        lines: Vec::new(),
        stats: stats.to_stats(),
    };
    let normalized_cost_px = steps.last().map_or(f64::NAN, |s| s.final_cost_px);
    Ok(IncrementalRun {
        reconstruction,
        order: g.order,
        steps,
        normalized_cost_px,
        tracks_left_out,
        views_not_placed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::projective_dof;
    use crate::synth::{generate, Missing, Noise, Protocol, SynthOptions};
    use crate::testing::assert_count_failing;
    use rayon::prelude::*;

    /// `(E / σ², k, complete)` of the incremental reconstruction of a circular-motion scene of
    /// `views` × `points` with half the entries missing, σ = 1 px; `complete` when every view
    /// was placed and every track kept.
    fn chi_square(seed: u64, views: usize, points: usize) -> (f64, f64, bool) {
        let opts = SynthOptions::seeded(seed)
            .with_views(views)
            .with_points(points)
            .with_noise(Noise::Gaussian { sigma: 1.0 })
            .with_missing(Missing::Random { fraction: 0.5 });
        let s = generate(Protocol::Circular, &opts).unwrap();
        let run = incremental_projective(&s.tracks, &IncrementalOptions::default()).unwrap();
        let complete = run.views_not_placed.is_empty() && run.tracks_left_out.is_empty();
        let v = s.tracks.observations();
        let e = run.normalized_cost_px.powi(2) * (2 * v) as f64;
        let k = (2 * v - projective_dof(views, points)) as f64;
        (e, k, complete)
    }

    /// From no ground truth, the final cost lies in the χ² band of the ML optimum,
    /// `|E/σ² − k| ≤ 3.3 √(2k)` with `k = 2V − (11m + 3n − 15)`, on 50 scenes of 8 views ×
    /// 60 points with 50 % of the entries missing (σ = 1 px), every view placed and every
    /// track kept. Measured: all 50 inside, `z = (E/σ² − k)/√(2k)` from −1.9 to 2.6; one
    /// failure allowed.
    #[test]
    fn reaches_the_chi_square_band_of_the_optimum_with_half_the_entries_missing() {
        let runs: Vec<(f64, f64, bool)> = (0..50u64)
            .into_par_iter()
            .map(|seed| chi_square(seed, 8, 60))
            .collect();
        for (seed, (e, k, _)) in runs.iter().enumerate() {
            println!(
                "seed {seed}: E/σ² = {e:.1}, k = {k}, z = {:.2}",
                (e - k) / (2.0 * k).sqrt()
            );
        }
        let inside: Vec<bool> = runs
            .iter()
            .map(|&(e, k, complete)| complete && (e - k).abs() <= 3.3 * (2.0 * k).sqrt())
            .collect();
        assert_count_failing(&inside, 1, "complete, E/σ² within 3.3 √(2k) of k");
    }

    /// Track-like visibility (each track seen in consecutive views, mean length 5) over a
    /// longer sequence of 20 views × 150 points, where intermediate adjustments run on a growing
    /// part: on 50 scenes, every view left unplaced has fewer than 6 tracks seen in 2 other
    /// views (no resection could place it), and the cost lies in the χ² band of the ML optimum
    /// of the placed part (`m` placed views, the `n` kept tracks, their `V` observations in
    /// placed views). Measured: all 50 inside, z from −2.1 to 2.8, an end view (0 or 19)
    /// unplaced in 11 scenes; one failure allowed.
    #[test]
    fn reaches_the_chi_square_band_of_the_optimum_on_track_like_sequences() {
        let runs: Vec<(f64, f64, bool)> = (0..50u64)
            .into_par_iter()
            .map(|seed| {
                let opts = SynthOptions::seeded(seed)
                    .with_views(20)
                    .with_points(150)
                    .with_noise(Noise::Gaussian { sigma: 1.0 })
                    .with_missing(Missing::TrackLike { mean_length: 5.0 });
                let s = generate(Protocol::Circular, &opts).unwrap();
                let t = &s.tracks;
                match incremental_projective(t, &IncrementalOptions::default()) {
                    Ok(run) => {
                        let rec = &run.reconstruction;
                        let placed = |i: usize| rec.cameras[i].is_some();
                        // A view is resectable only if ≥ 6 of its tracks are seen in ≥ 2
                        // other views.
                        let resectable = |i: usize| {
                            t.view_observations(i)
                                .filter(|&(j, _)| t.track_length(j) >= 3)
                                .count()
                                >= MIN_CAMERA_OBSERVATIONS
                        };
                        let maximal = run.views_not_placed.iter().all(|&i| !resectable(i));
                        let kept: Vec<usize> = (0..t.tracks())
                            .filter(|&j| rec.points[j].is_some())
                            .collect();
                        let v: usize = kept
                            .iter()
                            .map(|&j| t.track_observations(j).filter(|&(i, _)| placed(i)).count())
                            .sum();
                        let m = run.order.len();
                        let e = run.normalized_cost_px.powi(2) * (2 * v) as f64;
                        let k = (2 * v - projective_dof(m, kept.len())) as f64;
                        (e, k, maximal)
                    }
                    Err(e) => {
                        println!("seed {seed}: {e}");
                        (f64::NAN, f64::NAN, false)
                    }
                }
            })
            .collect();
        for (seed, (e, k, c)) in runs.iter().enumerate() {
            println!(
                "seed {seed}: E/σ² = {e:.1}, k = {k}, z = {:.2}, maximal {c}",
                (e - k) / (2.0 * k).sqrt()
            );
        }
        let inside: Vec<bool> = runs
            .iter()
            .map(|&(e, k, maximal)| maximal && (e - k).abs() <= 3.3 * (2.0 * k).sqrt())
            .collect();
        assert_count_failing(&inside, 1, "maximal, E/σ² within 3.3 √(2k) of k");
    }

    /// Two groups of views that share no track: the error names both components.
    #[test]
    fn a_disconnected_view_graph_is_degenerate_and_named() {
        let mut t = Tracks::new(4, 20);
        for j in 0..20 {
            let x = Vec2::new(j as f64, (j * j) as f64);
            let pair = if j < 10 { [0, 1] } else { [2, 3] };
            for i in pair {
                t.set(i, j, x);
            }
        }
        assert_eq!(view_components(&t), vec![vec![0, 1], vec![2, 3]]);
        let err = incremental_projective(&t, &IncrementalOptions::default()).unwrap_err();
        let text = err.to_string();
        assert!(matches!(err, MvgError::Degenerate { .. }), "{text}");
        assert!(text.contains("[[0, 1], [2, 3]]"), "{text}");
    }

    /// A connected graph whose best pair shares fewer than 8 tracks cannot seed.
    #[test]
    fn too_few_shared_tracks_cannot_seed() {
        let mut t = Tracks::new(3, 12);
        for j in 0..12 {
            let x = Vec2::new(j as f64, (j * j) as f64);
            t.set(j % 3, j, x);
            t.set((j + 1) % 3, j, x);
        }
        let err = incremental_projective(&t, &IncrementalOptions::default()).unwrap_err();
        assert!(matches!(err, MvgError::Degenerate { .. }), "{err}");
        assert!(err.to_string().contains("shares 4"), "{err}");
    }
}
