//! The best spanning tree of view pairs for depth recovery, and the pair quality that ranks
//! the pairs.
//!
//! Serial chains (`0 → 1 → … → m−1`) get ill-conditioned past 30–40 views (Triggs, CVPR'96):
//! the depth errors of the links add up along the chain, and closely spaced views give
//! small-baseline pairs whose `F` is poorly determined. Here every candidate pair gets a
//! quality `q ∈ [0, 1]` of its depth transfer ([`pair_quality`]), the views are linked by a
//! maximum-quality spanning tree, and the tree is rooted at its centre so that the longest
//! chain is as short as the tree allows.
//!
//! # Pair quality
//!
//! A link transfers depths by `F x_i λ_i = e × x_j λ_j` (standardized frames,
//! [`super::depths`]): `λ_j/λ_i = ((e × x_j)·(F x_i)) / ‖e × x_j‖²`. Three things spoil it,
//! and `q` is the product of one factor in `[0, 1]` for each (and of the inlier fraction,
//! for robust fits):
//!
//! 1. **Points near the epipoles** ([`PairQuality::epipole_sine`]). Image noise `δx` moves
//!    `e × x_j` by `e × δx`, so the relative error of the ratio grows like
//!    `‖δx‖ / ‖e × x_j‖`; for unit vectors that is `1/sin∠(e, x_j)`. The factor is the median
//!    over the points of `min(sin∠(e_i^j, x_j), sin∠(e_j^i, x_i))`, both images, so that the
//!    measure is the same for either direction of the link (a tree edge may be used either
//!    way). It is small for motion towards the scene, where the epipole lies among the points.
//! 2. **Disagreement of the depth equation** ([`PairQuality::agreement`]). Exactly,
//!    `F x_i ∥ e × x_j`; the angle between the two lines is about the point's epipolar
//!    residual over its distance from the epipole. The factor is the median of
//!    `min(|cos∠(F x_i, e_i^j × x_j)|, |cos∠(Fᵀ x_j, e_j^i × x_i)|)`; it is 1 on exact data and
//!    falls when `F` does not explain the points.
//! 3. **A baseline too small to determine `F`** ([`PairQuality::baseline`]). When the two
//!    centres (nearly) coincide, or the scene is a plane, a homography explains the
//!    correspondences as well as `F` does and `F` — above all its epipole — is fixed by the
//!    noise. With `σ̂²_F = median(d²_F)/med χ²₁` and `σ̂²_H = median(d²_H)/med χ²₂` the noise
//!    variances implied by the Sampson distances of `F` (one constraint per point) and of a
//!    DLT homography `H` (two constraints), the factor is `g = 1 − σ̂²_F/σ̂²_H` clamped to
//!    `[0, 1]`: about `π²/(π² + σ²)` for a parallax `π` (the part of the motion no homography
//!    explains), near 0 for pure rotation or duplicated views and 1 on exact data with any
//!    parallax. It needs no σ and is invariant to the pixel scale.
//!
//! All three factors are invariant to image similarities and to the scales of `F` and `e`.
//!
//! # The tree
//!
//! [`max_spanning_tree`] runs Kruskal's algorithm on the candidate pairs sorted by decreasing
//! quality, ties broken by the smaller then the larger view index, so the tree is unique and
//! independent of the thread count. A maximum spanning tree also maximizes, for every two
//! views, the worst link on the path between them (the bottleneck property), and it depends
//! only on the order of the qualities, so any monotone rescaling of `q` gives the same tree.
//! It is rooted at a centre (a view of least eccentricity, the smaller index of the two
//! centres a tree may have), which minimizes the tree's height, the longest chain of depth
//! transfers.
//!
//! Candidates ([`candidate_pairs`]): all `m(m−1)/2` pairs for `m ≤`
//! [`TreeOptions::all_pairs_max_views`], otherwise the pairs with `|i − j| ≤`
//! [`TreeOptions::window`] (views in sequence order), so that the estimation costs
//! `O(m · w · n)`.

use super::depths::{chain_links, homogeneous_sine, right_null_vector, ChainPolicy, DepthLink};
use super::pairs::{try_estimate_links, EstimatedLink, PairFundamental, PairViews};
use crate::error::{MvgError, Result};
use crate::estimate::homography::homography_dlt;
use crate::estimate::residuals::{sampson_fundamental_sq, sampson_homography_sq};
use crate::geom::{Vec2, Vec3};
use crate::linalg::median;
use crate::standardize::{homogeneous_in_frames, ImageTransform};
use rayon::prelude::*;
use std::collections::{BTreeMap, VecDeque};

/// Default of [`TreeOptions::window`]. On 100-view arcs (protocol C geometry, ±1 px) the
/// tree's depth error falls by 2.4× from a window of 2 to one of 6 and by another 5% up to
/// 10, where it is within 3% of the parallel chain's, which uses baselines up to 45° there
/// (`measure_policies_on_long_arcs` in [`super::joint`]'s tests). The estimation cost grows
/// linearly with the window.
pub const DEFAULT_WINDOW: usize = 10;

/// Default of [`TreeOptions::all_pairs_max_views`].
pub const DEFAULT_ALL_PAIRS_MAX_VIEWS: usize = 12;

/// Median of the χ² distribution with one degree of freedom.
const MEDIAN_CHI2_1: f64 = 0.454_936_423_119_572_8;
/// Median of the χ² distribution with two degrees of freedom, `2 ln 2`.
const MEDIAN_CHI2_2: f64 = 1.386_294_361_119_890_6;

/// Which view pairs are candidates for the spanning tree.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TreeOptions {
    /// For more than [`TreeOptions::all_pairs_max_views`] views, the pairs `|i − j| ≤ window`
    /// (`≥ 1`). Default [`DEFAULT_WINDOW`].
    pub window: usize,
    /// Up to this many views, every pair is a candidate. Default
    /// [`DEFAULT_ALL_PAIRS_MAX_VIEWS`] (66 pairs).
    pub all_pairs_max_views: usize,
}

impl Default for TreeOptions {
    fn default() -> Self {
        TreeOptions {
            window: DEFAULT_WINDOW,
            all_pairs_max_views: DEFAULT_ALL_PAIRS_MAX_VIEWS,
        }
    }
}

/// The candidate pairs `(i, j)`, `i < j`, in lexicographic order: all pairs for
/// `views ≤ opts.all_pairs_max_views`, else those with `j − i ≤ opts.window` (`window ≥ 1`).
pub fn candidate_pairs(views: usize, opts: &TreeOptions) -> Vec<(usize, usize)> {
    let w = if views <= opts.all_pairs_max_views {
        views
    } else {
        opts.window
    };
    (0..views)
        .flat_map(|i| (i + 1..views.min(i + w + 1)).map(move |j| (i, j)))
        .collect()
}

/// How good one view pair is for depth transfer (see the module documentation).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PairQuality {
    /// The view the pair was estimated from (`F_{child,parent}`).
    pub parent: usize,
    /// The other view.
    pub child: usize,
    /// `epipole_sine · agreement · baseline · inlier_fraction`, in `[0, 1]`; 0 when the pair
    /// failed.
    pub quality: f64,
    /// Median over the kept points of the smaller sine between a point and its image's
    /// epipole.
    pub epipole_sine: f64,
    /// Median over the kept points of the smaller `|cos|` between the two sides of the depth
    /// equation.
    pub agreement: f64,
    /// `1 − σ̂²_F/σ̂²_H` clamped to `[0, 1]`: 0 when a homography explains the pair.
    pub baseline: f64,
    /// Kept correspondences over all of them (1 for non-robust estimators).
    pub inlier_fraction: f64,
    /// Whether the chosen tree (or chain) uses this pair.
    pub in_tree: bool,
    /// Why the pair could not be estimated.
    pub failure: Option<String>,
}

impl PairQuality {
    /// A pair estimated but not assessed (serial and parallel chains do not need the quality
    /// measures): `quality` and its factors are NaN.
    fn unassessed(parent: usize, child: usize) -> Self {
        PairQuality::with_factors(parent, child, f64::NAN, None)
    }

    fn failed(parent: usize, child: usize, why: String) -> Self {
        PairQuality::with_factors(parent, child, 0.0, Some(why))
    }

    /// Every factor and the quality set to `value`, not in the tree.
    fn with_factors(parent: usize, child: usize, value: f64, failure: Option<String>) -> Self {
        PairQuality {
            parent,
            child,
            quality: value,
            epipole_sine: value,
            agreement: value,
            baseline: value,
            inlier_fraction: value,
            in_tree: false,
            failure,
        }
    }
}

/// `|cos|` of the angle between two 3-vectors (0 when either is zero).
fn abs_cosine(a: &Vec3, b: &Vec3) -> f64 {
    let d = a.norm() * b.norm();
    if d > 0.0 {
        (a.dot(b).abs() / d).min(1.0)
    } else {
        0.0
    }
}

/// The baseline factor `1 − σ̂²_F/σ̂²_H` over the pixel correspondences `xi ↔ xj`.
fn baseline_factor(f: &crate::geom::Mat3, xi: &[Vec2], xj: &[Vec2]) -> f64 {
    let Ok(h) = homography_dlt(xi, xj) else {
        // No homography through the points (for example all on a line): F is no better
        // determined.
        return 0.0;
    };
    let var_f = median(
        xi.iter()
            .zip(xj)
            .map(|(a, b)| sampson_fundamental_sq(f, a, b))
            .collect(),
    ) / MEDIAN_CHI2_1;
    let var_h = median(
        xi.iter()
            .zip(xj)
            .map(|(a, b)| sampson_homography_sq(&h, a, b))
            .collect(),
    ) / MEDIAN_CHI2_2;
    let mut lo = Vec2::repeat(f64::INFINITY);
    let mut hi = Vec2::repeat(f64::NEG_INFINITY);
    for p in xi.iter().chain(xj) {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let extent = (hi - lo).max();
    // A homography through every point to rounding: no parallax at all.
    if var_h.is_nan() || var_h <= (1e-9 * extent).powi(2) || !var_f.is_finite() {
        return 0.0;
    }
    (1.0 - var_f / var_h).clamp(0.0, 1.0)
}

/// The quality of one estimated pair (see the module documentation).
///
/// `pixels_*` are the pair's pixel points, `x_*` the same points standardized
/// (`T (u, v, 1)ᵀ`, or any other scaling of those homogeneous vectors), `est` the pair's link
/// as [`super::pairs::estimate_links`] returns it; only the correspondences its fit kept are
/// used.
pub fn pair_quality(
    pixels_parent: &[Vec2],
    pixels_child: &[Vec2],
    x_parent: &[Vec3],
    x_child: &[Vec3],
    est: &EstimatedLink,
) -> PairQuality {
    let link = &est.link;
    let (i, j) = (link.parent, link.child);
    let n = x_parent.len();
    let kept: Vec<usize> = match &est.fit.inliers {
        Some(mask) => (0..n).filter(|&p| mask.get(p) == Some(&true)).collect(),
        None => (0..n).collect(),
    };
    let e_parent = match right_null_vector(&link.f) {
        Ok(e) => e,
        Err(e) => return PairQuality::failed(i, j, e.to_string()),
    };
    let e_child = link.epipole;
    let ft = link.f.transpose();
    let sines = kept
        .iter()
        .map(|&p| {
            homogeneous_sine(&e_child, &x_child[p]).min(homogeneous_sine(&e_parent, &x_parent[p]))
        })
        .collect();
    let agreements = kept
        .iter()
        .map(|&p| {
            let forward = abs_cosine(&(link.f * x_parent[p]), &e_child.cross(&x_child[p]));
            let backward = abs_cosine(&(ft * x_child[p]), &e_parent.cross(&x_parent[p]));
            forward.min(backward)
        })
        .collect();
    let (pi, pj): (Vec<Vec2>, Vec<Vec2>) = kept
        .iter()
        .map(|&p| (pixels_parent[p], pixels_child[p]))
        .unzip();
    let epipole_sine = median(sines);
    let agreement = median(agreements);
    let baseline = baseline_factor(&est.fit.f, &pi, &pj);
    let inlier_fraction = kept.len() as f64 / n.max(1) as f64;
    let quality = epipole_sine * agreement * baseline * inlier_fraction;
    PairQuality {
        parent: i,
        child: j,
        quality: if quality.is_finite() { quality } else { 0.0 },
        epipole_sine,
        agreement,
        baseline,
        inlier_fraction,
        in_tree: false,
        failure: None,
    }
}

/// One estimated (or failed) candidate pair with its quality.
#[derive(Debug, Clone, PartialEq)]
pub struct AssessedPair {
    /// The standardized link `parent → child` as estimated; `None` when the estimation failed.
    pub link: Option<DepthLink>,
    /// Its quality (and the failure, if any).
    pub quality: PairQuality,
}

/// Estimate each pair ([`try_estimate_links`]: preconditions as there) in parallel, in the
/// order of `pairs`, and with `assess` measure its quality ([`pair_quality`]; `x` are the
/// standardized points `homogeneous_in_frames(pixels, transforms)`). Without, the quality is
/// NaN: fixed chains need none, and the measures sort the points of each pair and fit a
/// homography, several times the cost of the `F`. A pair that cannot be estimated is kept
/// with quality 0 and its error message.
pub(crate) fn assess_pairs(
    views: &PairViews<'_>,
    x: &[Vec<Vec3>],
    transforms: &[ImageTransform],
    pairs: &[(usize, usize)],
    estimator: &dyn PairFundamental,
    assess: bool,
) -> Vec<AssessedPair> {
    let pixels = views.pixels;
    try_estimate_links(views, transforms, pairs, estimator)
        .into_par_iter()
        .zip(pairs.par_iter())
        .map(|(r, &(i, j))| match r {
            Ok(est) => AssessedPair {
                quality: if assess {
                    pair_quality(&pixels[i], &pixels[j], &x[i], &x[j], &est)
                } else {
                    PairQuality::unassessed(i, j)
                },
                link: Some(est.link),
            },
            Err(e) => AssessedPair {
                link: None,
                quality: PairQuality::failed(i, j, e.to_string()),
            },
        })
        .collect()
}

/// A spanning tree of the views, rooted and ordered for [`super::depths::chain_depths`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SpanningTree {
    /// The root (a centre of the tree).
    pub root: usize,
    /// `(parent, child)` edges in breadth-first order from the root (children of a view in
    /// increasing index order): every parent is the root or an earlier child.
    pub links: Vec<(usize, usize)>,
    /// The longest root-to-leaf chain, in links.
    pub height: usize,
}

/// A breadth-first search from `start` over `adj` (sorted neighbour lists).
struct Search {
    /// Links from `start` (`usize::MAX` when not reached).
    dist: Vec<usize>,
    /// The view each one was reached from.
    parent: Vec<usize>,
    /// The views in the order they were reached (`start` first).
    order: Vec<usize>,
}

fn bfs(adj: &[Vec<usize>], start: usize) -> Search {
    let mut dist = vec![usize::MAX; adj.len()];
    let mut parent = vec![usize::MAX; adj.len()];
    let mut order = Vec::with_capacity(adj.len());
    let mut queue = VecDeque::from([start]);
    dist[start] = 0;
    while let Some(v) = queue.pop_front() {
        order.push(v);
        for &w in &adj[v] {
            if dist[w] == usize::MAX {
                dist[w] = dist[v] + 1;
                parent[w] = v;
                queue.push_back(w);
            }
        }
    }
    Search {
        dist,
        parent,
        order,
    }
}

/// The last view reached (farthest from the start; among ties, the last reached).
fn farthest(search: &Search) -> usize {
    search.order[search.order.len() - 1]
}

/// Root an (undirected, connected) tree at its centre and order its edges breadth first.
fn root_at_centre(views: usize, edges: &[(usize, usize)]) -> SpanningTree {
    let mut adj = vec![Vec::new(); views];
    for &(a, b) in edges {
        adj[a].push(b);
        adj[b].push(a);
    }
    for l in &mut adj {
        l.sort_unstable();
    }
    // The centres of a tree are the middle one or two views of any longest path, and a
    // farthest view from any view is an end of a longest path.
    let a = farthest(&bfs(&adj, 0));
    let from_a = bfs(&adj, a);
    let mut path = vec![farthest(&from_a)];
    while path[path.len() - 1] != a {
        path.push(from_a.parent[path[path.len() - 1]]);
    }
    let d = path.len() - 1;
    let root = path[d / 2].min(path[d.div_ceil(2)]);
    let search = bfs(&adj, root);
    SpanningTree {
        root,
        links: search.order[1..]
            .iter()
            .map(|&v| (search.parent[v], v))
            .collect(),
        height: search.dist.iter().copied().max().unwrap_or(0),
    }
}

/// The maximum-quality spanning tree of `views` views over the undirected weighted edges
/// `(a, b, quality)`, rooted at its centre (see the module documentation).
///
/// Preconditions: `views ≥ 2`; each edge between two different views below `views`, with a
/// finite quality. Errors: edges that do not connect all views (degenerate: the message lists
/// the views not connected to view 0).
pub fn max_spanning_tree(views: usize, edges: &[(usize, usize, f64)]) -> Result<SpanningTree> {
    let key = |&(a, b, _): &(usize, usize, f64)| (a.min(b), a.max(b));
    let mut order: Vec<usize> = (0..edges.len()).collect();
    order.sort_by(|&x, &y| {
        edges[y]
            .2
            .total_cmp(&edges[x].2)
            .then_with(|| key(&edges[x]).cmp(&key(&edges[y])))
    });
    // Union–find with path halving and union by index (deterministic).
    let mut up: Vec<usize> = (0..views).collect();
    fn find(up: &mut [usize], mut v: usize) -> usize {
        while up[v] != v {
            up[v] = up[up[v]];
            v = up[v];
        }
        v
    }
    let mut chosen = Vec::with_capacity(views - 1);
    for k in order {
        let (a, b, _) = edges[k];
        let (ra, rb) = (find(&mut up, a), find(&mut up, b));
        if ra != rb {
            up[ra.max(rb)] = ra.min(rb);
            chosen.push((a, b));
            if chosen.len() == views - 1 {
                break;
            }
        }
    }
    if chosen.len() < views - 1 {
        let r0 = find(&mut up, 0);
        let cut: Vec<String> = (0..views)
            .filter(|&v| find(&mut up, v) != r0)
            .map(|v| v.to_string())
            .collect();
        return Err(MvgError::degenerate(
            format!(
                "the estimated view pairs do not connect views {} to view 0",
                cut.join(", ")
            ),
            "widen the pair window, or add correspondences so that more pairs can be estimated",
        ));
    }
    Ok(root_at_centre(views, &chosen))
}

/// The links for [`super::depths::chain_depths`], with what was estimated on the way.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkPlan {
    /// The root view (`λ_root = 1`).
    pub root: usize,
    /// The tree's links, parent before child, each oriented from parent to child.
    pub links: Vec<DepthLink>,
    /// Every pair estimated (in estimation order), with its quality and whether it is used.
    pub pairs: Vec<AssessedPair>,
    /// The longest chain from the root, in links.
    pub height: usize,
}

impl LinkPlan {
    /// The qualities of every estimated pair (the per-pair report).
    pub fn report(&self) -> Vec<PairQuality> {
        self.pairs.iter().map(|p| p.quality.clone()).collect()
    }
}

/// The link of an undirected tree edge `(parent, child)` from an estimated pair of either
/// orientation.
fn oriented(pair: &AssessedPair, parent: usize, child: usize) -> Result<DepthLink> {
    let q = &pair.quality;
    let link = pair.link.as_ref().ok_or_else(|| {
        MvgError::degenerate(
            format!(
                "view pair ({} → {}) is needed but could not be estimated: {}",
                q.parent,
                q.child,
                q.failure.as_deref().unwrap_or("unknown failure")
            ),
            "use the spanning-tree policy, which routes around failed pairs, or add \
             correspondences for that pair",
        )
    })?;
    if link.parent == parent && link.child == child {
        Ok(link.clone())
    } else {
        link.reversed()
    }
}

/// Choose the tree for `policy` among already assessed pairs (see [`plan_links`]): the serial
/// or parallel chain (whose pairs must all be present and estimated, in either orientation),
/// or the maximum-quality spanning tree over the estimated pairs. Marks the used pairs
/// ([`PairQuality::in_tree`]).
pub fn plan_from_pairs(
    views: usize,
    policy: ChainPolicy,
    mut pairs: Vec<AssessedPair>,
) -> Result<LinkPlan> {
    let mut index = BTreeMap::new();
    for (k, p) in pairs.iter().enumerate() {
        let (a, b) = (p.quality.parent, p.quality.child);
        index.entry((a.min(b), a.max(b))).or_insert(k);
    }
    let tree = match policy {
        ChainPolicy::Serial | ChainPolicy::Parallel { .. } => {
            let chain = chain_links(views, policy)?;
            let root = chain[0].0;
            let height = match policy {
                ChainPolicy::Serial => views - 1,
                _ => 1,
            };
            SpanningTree {
                root,
                links: chain,
                height,
            }
        }
        ChainPolicy::SpanningTree => {
            let edges: Vec<(usize, usize, f64)> = pairs
                .iter()
                .filter(|p| p.link.is_some())
                .map(|p| (p.quality.parent, p.quality.child, p.quality.quality))
                .collect();
            max_spanning_tree(views, &edges)?
        }
    };
    let mut links = Vec::with_capacity(tree.links.len());
    for &(i, j) in &tree.links {
        let k = *index.get(&(i.min(j), i.max(j))).ok_or_else(|| {
            MvgError::argument(
                "pairs",
                format!(
                    "the {} chain needs view pair ({i}, {j}), which was not estimated",
                    policy.as_str()
                ),
            )
        })?;
        links.push(oriented(&pairs[k], i, j)?);
        pairs[k].quality.in_tree = true;
    }
    Ok(LinkPlan {
        root: tree.root,
        links,
        pairs,
        height: tree.height,
    })
}

/// The pairs [`plan_links`] estimates for `policy`: the chain's own pairs for serial and
/// parallel chains, [`candidate_pairs`] for the spanning tree.
pub fn pairs_for_policy(
    views: usize,
    policy: ChainPolicy,
    opts: &TreeOptions,
) -> Result<Vec<(usize, usize)>> {
    match policy {
        ChainPolicy::SpanningTree => Ok(candidate_pairs(views, opts)),
        _ => chain_links(views, policy),
    }
}

/// One call from pixels to the links of a depth chain: estimate the pairs `policy` needs (in
/// parallel, by `estimator`), assess them, and return the root, the links in parent-before-
/// child order for [`super::depths::chain_depths`], and the per-pair quality report.
///
/// `pixels[i][p]`: point `p` in view `i` (complete tracks, pixels); `transforms[i]`: view
/// `i`'s standardization `T_i`; the links are in the standardized frames, for the points
/// [`crate::standardize::homogeneous_in_frames`]. Serial and parallel chains fail on the first pair
/// that cannot be estimated (naming it); the spanning tree leaves such pairs out and fails
/// only when the rest do not connect the views.
pub fn plan_links(
    pixels: &[Vec<Vec2>],
    transforms: &[ImageTransform],
    policy: ChainPolicy,
    opts: &TreeOptions,
    estimator: &dyn PairFundamental,
) -> Result<LinkPlan> {
    let x = homogeneous_in_frames(pixels, transforms);
    let views = PairViews::new(pixels)?;
    plan_checked_links(&views, &x, transforms, policy, opts, estimator)
}

/// [`plan_links`] for the views of the pixels, with their standardized points
/// `x = homogeneous_in_frames(pixels, transforms)`.
pub(crate) fn plan_checked_links(
    views: &PairViews<'_>,
    x: &[Vec<Vec3>],
    transforms: &[ImageTransform],
    policy: ChainPolicy,
    opts: &TreeOptions,
    estimator: &dyn PairFundamental,
) -> Result<LinkPlan> {
    let m = views.pixels.len();
    let pairs = pairs_for_policy(m, policy, opts)?;
    let tree = policy == ChainPolicy::SpanningTree;
    let assessed = assess_pairs(views, x, transforms, &pairs, estimator, tree);
    plan_from_pairs(m, policy, assessed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::factorize::depths::chain_depths;
    use crate::factorize::pairs::tests::{
        cone_scene, from_synth, log_depth_error, project, scale_mismatch, TestScene,
    };
    use crate::factorize::pairs::{PairEstimation, PairEstimator};
    use crate::synth::{arc, ArcParams, Noise, SynthOptions};
    use crate::testing::{assert_count_failing, assert_per_trial};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn candidates_are_all_pairs_or_a_window() {
        let opts = TreeOptions::default();
        assert_eq!(candidate_pairs(4, &opts).len(), 6);
        assert_eq!(candidate_pairs(12, &opts).len(), 66);
        let w = TreeOptions {
            window: 2,
            all_pairs_max_views: 3,
        };
        assert_eq!(
            candidate_pairs(5, &w),
            vec![(0, 1), (0, 2), (1, 2), (1, 3), (2, 3), (2, 4), (3, 4)]
        );
        // m·w − w(w+1)/2 pairs in a window.
        assert_eq!(candidate_pairs(100, &opts).len(), 100 * 10 - 55);
    }

    #[test]
    fn spanning_tree_is_maximal_centred_and_ordered() {
        // A path 0–1–2–3–4 of strong edges plus weak shortcuts: the tree is the path, rooted
        // at its middle.
        let mut edges = vec![(0, 1, 0.9), (1, 2, 0.8), (3, 2, 0.95), (3, 4, 0.7)];
        edges.extend([(0, 2, 0.1), (0, 4, 0.2), (1, 4, 0.3)]);
        let t = max_spanning_tree(5, &edges).unwrap();
        assert_eq!(t.root, 2);
        assert_eq!(t.height, 2);
        assert_eq!(t.links, vec![(2, 1), (2, 3), (1, 0), (3, 4)]);
        // Equal qualities: ties go to the smaller indices, so a complete graph gives the star
        // of view 0, rooted at 0.
        let all: Vec<(usize, usize, f64)> = (0..5)
            .flat_map(|i| (i + 1..5).map(move |j| (j, i, 0.5)))
            .collect();
        let star = max_spanning_tree(5, &all).unwrap();
        assert_eq!(star.root, 0);
        assert_eq!(star.links, vec![(0, 1), (0, 2), (0, 3), (0, 4)]);
        // An even path has two centres: the smaller index is the root.
        let path = max_spanning_tree(4, &[(0, 1, 1.0), (1, 2, 1.0), (2, 3, 1.0)]).unwrap();
        assert_eq!((path.root, path.height), (1, 2));
        // Every parent precedes its children.
        let mut known = [false; 5];
        known[t.root] = true;
        for &(p, c) in &t.links {
            assert!(known[p] && !known[c]);
            known[c] = true;
        }
        let err = max_spanning_tree(4, &[(0, 1, 1.0), (2, 3, 1.0)]).unwrap_err();
        assert!(
            err.is_degenerate() && err.to_string().contains("views 2, 3"),
            "{err}"
        );
    }

    /// The plan of `policy` on a noise-free 7-view cone scene, and the largest mismatch of its
    /// chained depths to the true ones (up to one factor per view and per point).
    fn exact_plan(policy: ChainPolicy, seed: u64) -> (LinkPlan, f64) {
        let s = cone_scene(7, 30, seed);
        let ts = s.transforms();
        let x = homogeneous_in_frames(&s.pixels, &ts);
        let plan = s.eight_point_plan(policy);
        let chain = chain_depths(&x, plan.root, &plan.links).unwrap();
        let err = scale_mismatch(&chain.depths, &s.true_depths());
        (plan, err)
    }

    /// Seeds of the noise-free sweeps.
    const SEEDS: std::ops::Range<u64> = 0..50;

    /// A plan over all 7 views with exact depths, whose used pairs are exactly its links.
    fn exact_tree(plan: &LinkPlan, err: f64) -> bool {
        let used = plan.pairs.iter().filter(|p| p.quality.in_tree).count();
        plan.links.len() == 6 && used == 6 && err < 1e-9
    }

    #[test]
    fn fixed_chains_recover_exact_depths_without_assessing_the_pairs() {
        // Per trial: exact depths, every pair estimated, none assessed (the quality is NaN);
        // the serial chain has height 6 from view 0, the parallel one height 1 from its key.
        for (policy, root, height) in [
            (ChainPolicy::Serial, 0, 6),
            (ChainPolicy::Parallel { key: 4 }, 4, 1),
        ] {
            let ok: Vec<bool> = SEEDS
                .map(|seed| {
                    let (plan, err) = exact_plan(policy, seed);
                    exact_tree(&plan, err)
                        && (plan.root, plan.height) == (root, height)
                        && plan
                            .report()
                            .iter()
                            .all(|q| q.failure.is_none() && q.quality.is_nan())
                })
                .collect();
            assert_count_failing(&ok, 0, &format!("{policy:?}: exact, unassessed"));
        }
    }

    #[test]
    fn the_spanning_tree_recovers_exact_depths_from_assessed_pairs() {
        // Per trial: exact depths, and every pair assessed with a quality in (0, 1], its
        // agreement and baseline factors 1 on exact data.
        let ok: Vec<bool> = SEEDS
            .map(|seed| {
                let (plan, err) = exact_plan(ChainPolicy::SpanningTree, seed);
                exact_tree(&plan, err)
                    && plan.report().iter().all(|q| {
                        q.failure.is_none()
                            && q.quality > 0.0
                            && q.quality <= 1.0
                            && (q.agreement - 1.0).abs() < 1e-9
                            && (q.baseline - 1.0).abs() < 1e-6
                    })
            })
            .collect();
        assert_count_failing(&ok, 0, "spanning tree: exact, assessed");
    }

    /// A 10-view arc with view 10 a second, independently noisy shot from view 3's camera.
    fn arc_with_duplicate(seed: u64) -> TestScene {
        let opts = SynthOptions::seeded(seed)
            .with_views(10)
            .with_noise(Noise::Gaussian { sigma: 0.5 });
        let params = ArcParams {
            lines: 0,
            ..ArcParams::default()
        };
        let mut s = from_synth(&arc(&params, &opts).unwrap());
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 1);
        let noise = Normal::new(0.0, 0.5).unwrap();
        s.cams.push(s.cams[3]);
        let clean = project(&s.cams[3..4], &s.points).remove(0);
        s.pixels.push(
            clean
                .iter()
                .map(|p| p + Vec2::new(noise.sample(&mut rng), noise.sample(&mut rng)))
                .collect(),
        );
        s
    }

    #[test]
    fn the_tree_avoids_a_duplicated_view() {
        // Seeds 0..50, σ = 0.5 px. Per trial: the duplicate pair (3, 10) is the worst of all
        // 55 pairs and stays out of the tree, a pair with parallax (0, 5) has a baseline
        // factor near 1, and the tree's depths are accurate for every view, 10 included
        // (log-depth error below 0.01, no sign flips); no trial may fail these. The
        // duplicate's baseline factor is below 0.5 on all but at most 5 trials (the
        // independent noise of the two shots leaves some apparent parallax).
        let (mut avoided, mut baselines, mut parallax, mut accurate) =
            (vec![], vec![], vec![], vec![]);
        for seed in SEEDS {
            let s = arc_with_duplicate(seed);
            let (ts, plan) = (
                s.transforms(),
                s.eight_point_plan(ChainPolicy::SpanningTree),
            );
            let pair = |ends| {
                let mut q = plan.pairs.iter().map(|p| &p.quality);
                q.find(|q| (q.parent, q.child) == ends).unwrap()
            };
            let bad = pair((3, 10));
            let worst = plan
                .pairs
                .iter()
                .map(|p| &p.quality)
                .min_by(|a, b| a.quality.total_cmp(&b.quality))
                .unwrap();
            avoided.push(!bad.in_tree && (worst.parent, worst.child) == (3, 10));
            baselines.push(bad.baseline);
            parallax.push(pair((0, 5)).baseline > 0.99);
            let x = homogeneous_in_frames(&s.pixels, &ts);
            let chain = chain_depths(&x, plan.root, &plan.links).unwrap();
            let (err, flips) = log_depth_error(&chain.depths, &s.true_depths());
            accurate.push(flips == 0 && err < 0.01);
        }
        assert_count_failing(&avoided, 0, "the duplicate pair is the worst and left out");
        assert_per_trial(&baselines, 0.5, 5, "baseline factor of the duplicate pair");
        assert_count_failing(&parallax, 0, "a pair with parallax has a baseline near 1");
        assert_count_failing(&accurate, 0, "the tree's depths are accurate");
    }

    #[test]
    fn failed_pairs_are_left_out_of_the_tree_but_stop_a_chain() {
        let mut s = cone_scene(5, 20, 5);
        // View 4's points on a line: every pair with view 4 fails, so nothing reaches it.
        for (k, p) in s.pixels[4].iter_mut().enumerate() {
            *p = crate::geom::Vec2::new(k as f64, 3.0 * k as f64 + 1.0);
        }
        let ts = s.transforms();
        let e = PairEstimation::new(PairEstimator::EightPoint, 1.0, 0);
        let err = plan_links(
            &s.pixels,
            &ts,
            ChainPolicy::SpanningTree,
            &TreeOptions::default(),
            &e,
        )
        .unwrap_err();
        assert!(
            err.is_degenerate() && err.to_string().contains("views 4"),
            "{err}"
        );
        let err = plan_links(
            &s.pixels,
            &ts,
            ChainPolicy::Serial,
            &TreeOptions::default(),
            &e,
        )
        .unwrap_err();
        assert!(err.to_string().contains("(3 → 4)"), "{err}");
        // The assessment reports the failures and keeps the rest.
        let pairs = candidate_pairs(5, &TreeOptions::default());
        let x = homogeneous_in_frames(&s.pixels, &ts);
        let views = PairViews::new(&s.pixels).unwrap();
        let assessed = assess_pairs(&views, &x, &ts, &pairs, &e, true);
        for a in &assessed {
            let with_4 = a.quality.child == 4;
            assert_eq!(a.link.is_none(), with_4);
            assert_eq!(a.quality.failure.is_some(), with_4);
        }
    }
}
