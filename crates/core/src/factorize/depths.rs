//! Projective depths from fundamental matrices and epipoles chained through the views.
//!
//! For cameras `P_i`, `P_j` and `y_i = λ_i x_i = P_i X`, the fundamental matrix of
//! docs/conventions.md (`x_jᵀ F_ji x_i = 0`) and the epipole `e_i^j = P_j C_i` satisfy exactly
//!
//! ```text
//!   F_ji y_i = e_i^j × y_j            (ratio +1, scales included)
//! ```
//!
//! so, in least squares over the three components,
//! `λ_j = ((e_i^j × x_j) · (F_ji x_i)) / ‖e_i^j × x_j‖² · λ_i` (Sturm & Triggs, ECCV'96, §2.2, eq. (3),
//! in this project's index order). With estimated tensors the scales of `F_ji` and
//! `e_i^j` are unknown; along a tree of links (each view reached once) that only rescales the
//! image's rows of `W` and is harmless. The depths of a point are then found by chaining the
//! ratios from a root view with `λ_root = 1`.
//!
//! The ratio is ill-conditioned when `x_j` lies near the epipole `e_i^j` (the point is near
//! the baseline, as for forward motion): there `e_i^j × x_j → 0`. Such transfers are counted
//! in [`DepthChain::ill_conditioned`] and given the ratio of the norms with the sign of the
//! dot product (the least-squares ratio is unreliable, the magnitude still informative).

use crate::error::{MvgError, Result};
use crate::geom::{Mat3, Mat34, Vec3};
use crate::tensor::{epipole, fundamental_from_cameras};
use faer::Mat;
use rayon::prelude::*;

/// Relative size of `‖e × x_j‖ / (‖e‖ ‖x_j‖)` (the sine of the angle between the point and
/// the epipole as homogeneous 3-vectors) below which a depth transfer counts as
/// ill-conditioned.
pub const EPIPOLE_SINE_LIMIT: f64 = 1e-6;

/// One link of a depth chain: the depths of view `child` from those of view `parent`.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthLink {
    /// The view whose depths are known.
    pub parent: usize,
    /// The view whose depths this link gives.
    pub child: usize,
    /// `F_{child,parent}`: `x_childᵀ F x_parent = 0`.
    pub f: Mat3,
    /// `e_parent^child`, the image of the parent's centre in the child view: `eᵀ F = 0`.
    pub epipole: Vec3,
}

impl DepthLink {
    /// A link with the epipole taken as the left null vector of `f` (unit norm, sign free).
    pub fn from_fundamental(parent: usize, child: usize, f: Mat3) -> Result<Self> {
        let epipole = left_null_vector(&f)?;
        Ok(DepthLink {
            parent,
            child,
            f,
            epipole,
        })
    }

    /// The exact link of two known cameras: `F_{child,parent}` and `e_parent^child = P_child
    /// C_parent` with the scales of docs/conventions.md, for which the chained depths are the true
    /// `λ` (`λ x = P X`) up to one factor per point.
    pub fn from_cameras(parent: usize, child: usize, cameras: &[Mat34]) -> Self {
        DepthLink {
            parent,
            child,
            f: fundamental_from_cameras(&cameras[parent], &cameras[child]),
            epipole: epipole(&cameras[parent], &cameras[child]),
        }
    }

    /// The ratio `λ_child / λ_parent` for one point seen at `x_parent` and `x_child`, and
    /// whether the transfer was ill-conditioned (point at the child's epipole).
    #[inline]
    pub fn ratio(&self, x_parent: &Vec3, x_child: &Vec3) -> (f64, bool) {
        let a = self.epipole.cross(x_child);
        let b = self.f * x_parent;
        let aa = a.norm_squared();
        if aa <= near_epipole(&self.epipole, x_child) {
            let sign = if a.dot(&b) < 0.0 { -1.0 } else { 1.0 };
            let mag = if aa > 0.0 { b.norm() / aa.sqrt() } else { 1.0 };
            return (sign * mag, true);
        }
        (a.dot(&b) / aa, false)
    }

    /// [`DepthLink::ratio`] of every point `p` seen at `x_parent[p]` and `x_child[p]`, into
    /// `out[p]`; returns the count of ill-conditioned transfers.
    pub fn ratios(&self, x_parent: &[Vec3], x_child: &[Vec3], out: &mut [f64]) -> usize {
        let mut ill = 0;
        for (o, (xp, xc)) in out.iter_mut().zip(x_parent.iter().zip(x_child)) {
            let (r, bad) = self.ratio(xp, xc);
            *o = r;
            ill += usize::from(bad);
        }
        ill
    }

    /// The same view pair the other way round: `parent ↔ child`, `F_{parent,child} =
    /// F_{child,parent}ᵀ` (exactly, scale included, for tensors from cameras: the minors of
    /// docs/conventions.md are unchanged when the two row pairs are swapped), and the epipole
    /// `e_child^parent` taken as the unit right null vector of `f` (`F e = 0`, sign free).
    ///
    /// The new epipole has unit norm rather than the scale of `P_parent C_child`, so a reversed
    /// link gives depths off by one factor per view, which a tree of links absorbs.
    pub fn reversed(&self) -> Result<Self> {
        let f = self.f.transpose();
        let epipole = left_null_vector(&f)?;
        Ok(DepthLink {
            parent: self.child,
            child: self.parent,
            f,
            epipole,
        })
    }
}

/// The bound `(L ‖e‖ ‖x‖)²` below which `‖e × x‖²` puts `x` at the epipole `e`
/// (`L = EPIPOLE_SINE_LIMIT`).
fn near_epipole(e: &Vec3, x: &Vec3) -> f64 {
    EPIPOLE_SINE_LIMIT * EPIPOLE_SINE_LIMIT * (e.norm_squared() * x.norm_squared())
}

/// `‖a × b‖ / (‖a‖ ‖b‖)`, the sine of the angle between two homogeneous 3-vectors (0 when
/// either is zero).
pub fn homogeneous_sine(a: &Vec3, b: &Vec3) -> f64 {
    let d = a.norm() * b.norm();
    if d > 0.0 {
        (a.cross(b).norm() / d).min(1.0)
    } else {
        0.0
    }
}

/// The unit left null vector `e` of a (rank-2) 3×3 matrix, `eᵀ F = 0`, from its SVD.
pub fn left_null_vector(f: &Mat3) -> Result<Vec3> {
    if f.iter().any(|v| !v.is_finite()) || f.norm() == 0.0 {
        return Err(MvgError::degenerate(
            "a fundamental matrix of the depth chain is zero or not finite",
            "estimate it from more, better-spread correspondences",
        ));
    }
    let svd = f.svd(true, false);
    let u = svd.u.ok_or_else(|| {
        MvgError::degenerate(
            "the SVD of a fundamental matrix failed",
            "check the correspondences of that view pair",
        )
    })?;
    Ok(u.column(svd.singular_values.imin()).into_owned())
}

/// The unit right null vector `e` of a (rank-2) 3×3 matrix, `F e = 0` (for `F_{ji}`, the
/// epipole `e_j^i` up to scale).
pub fn right_null_vector(f: &Mat3) -> Result<Vec3> {
    left_null_vector(&f.transpose())
}

/// How the views are linked for depth recovery.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ChainPolicy {
    /// `0 → 1 → 2 → … → m−1`: each view from its predecessor (ECCV'96).
    #[default]
    Serial,
    /// `key → every other view` (CVPR'96's parallel chain): the shortest chains.
    Parallel {
        /// The key view.
        key: usize,
    },
    /// A maximum-quality spanning tree over the view pairs, rooted at its centre
    /// ([`crate::factorize::tree`]).
    SpanningTree,
}

impl ChainPolicy {
    /// The lower-case name (`serial`, `parallel`, `tree`).
    pub fn as_str(&self) -> &'static str {
        match self {
            ChainPolicy::Serial => "serial",
            ChainPolicy::Parallel { .. } => "parallel",
            ChainPolicy::SpanningTree => "tree",
        }
    }
}

/// The (parent, child) links of a serial or parallel chain over `views` views, in an order in
/// which every parent precedes its children; the root is view 0 (serial) or the key view.
///
/// Errors: fewer than 2 views, a key out of range, or [`ChainPolicy::SpanningTree`] (which
/// needs pair qualities; build it with [`crate::factorize::tree::plan_links`]).
pub fn chain_links(views: usize, policy: ChainPolicy) -> Result<Vec<(usize, usize)>> {
    match policy.check(views, 2, "depth recovery")? {
        ChainPolicy::Parallel { key } => {
            Ok((0..views).filter(|&j| j != key).map(|j| (key, j)).collect())
        }
        _ => Ok((1..views).map(|j| (j - 1, j)).collect()),
    }
}

impl ChainPolicy {
    /// The one check of a chain's arguments: at least `min_views` views (`what` names the
    /// computation in the message), a key view in range, and a serial or parallel chain (a
    /// spanning tree needs the pair qualities: [`crate::factorize::tree::plan_links`]).
    /// Returns the policy.
    pub fn check(self, views: usize, min_views: usize, what: &str) -> Result<Self> {
        if views < min_views {
            return Err(MvgError::argument(
                "views",
                format!("{what} needs at least {min_views} views, got {views}"),
            ));
        }
        match self {
            ChainPolicy::Parallel { key } if key >= views => Err(MvgError::argument(
                "key",
                format!("the key view {key} is out of range for {views} views"),
            )),
            ChainPolicy::SpanningTree => Err(MvgError::argument(
                "policy",
                "a spanning tree needs the pair qualities; use the spanning-tree builder",
            )),
            other => Ok(other),
        }
    }
}

/// Depths of every point in every view from a tree of links.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthChain {
    /// `λ_ip` (`m × n`), `λ_root,p = 1` before any balancing.
    pub depths: Mat<f64>,
    /// The root view.
    pub root: usize,
    /// Transfers with the point at the child's epipole (see the module documentation).
    pub ill_conditioned: usize,
}

/// Chain the depths of `n` points through `links` from `root`.
///
/// `x[i][p]` is the (standardized, homogeneous) image point of point `p` in view `i` (complete
/// tracks of finite points, `m ≥ 2` views); `links` must form a tree over all views rooted at
/// `root`, listed so that each link's parent is the root or the child of an earlier link (as
/// [`chain_links`] and [`crate::factorize::tree::max_spanning_tree`] return them).
///
/// Errors: a depth that is not finite (degenerate: a zero or non-finite tensor).
pub fn chain_depths(x: &[Vec<Vec3>], root: usize, links: &[DepthLink]) -> Result<DepthChain> {
    let ratios = |l: &DepthLink, out: &mut [f64]| l.ratios(&x[l.parent], &x[l.child], out);
    chain_ratios(x, root, links, ratios, "fundamental matrices")
}

/// A link of a depth chain: it gives the depths of `child` from those of `parent`.
pub(crate) trait ChainLink {
    /// `(parent, child)`.
    fn ends(&self) -> (usize, usize);
}

impl ChainLink for DepthLink {
    fn ends(&self) -> (usize, usize) {
        (self.parent, self.child)
    }
}

/// The tree walk behind every depth chain: `λ_child,p = r_k(p) · λ_parent,p` along each
/// link, from `λ_root = 1`. `ratios(link, out)` writes the ratios `r_k(p)` of every point
/// into `out` and returns how many of those transfers were ill-conditioned; the links' ratios
/// are found in parallel (each reads only its two views), the walk multiplies them in link
/// order. `tensors` names what the ratios come from, for the error message.
///
/// Preconditions and errors as [`chain_depths`].
pub(crate) fn chain_ratios<L: ChainLink + Sync>(
    x: &[Vec<Vec3>],
    root: usize,
    links: &[L],
    ratios: impl Fn(&L, &mut [f64]) -> usize + Sync,
    tensors: &str,
) -> Result<DepthChain> {
    let (m, n) = (x.len(), x[0].len());
    let ratios: Vec<(Vec<f64>, usize)> = links
        .par_iter()
        .map(|link| {
            let mut row = vec![0.0; n];
            let ill = ratios(link, &mut row);
            (row, ill)
        })
        .collect();
    let ill = ratios.iter().map(|r| r.1).sum();
    // Each view's depths as one row: the child's ratios scaled by its parent's depths.
    let mut rows: Vec<Vec<f64>> = vec![Vec::new(); m];
    rows[root] = vec![1.0; n];
    for (link, (ratio, _)) in links.iter().zip(ratios) {
        let (i, j) = link.ends();
        let mut row = ratio;
        row.iter_mut().zip(&rows[i]).for_each(|(r, d)| *r *= d);
        rows[j] = row;
    }
    let depths = Mat::from_fn(m, n, |i, p| rows[i][p]);
    let bad = (0..n).find_map(|p| {
        (0..m)
            .find(|&i| !depths[(i, p)].is_finite())
            .map(|i| (i, p))
    });
    if let Some((i, p)) = bad {
        return Err(MvgError::degenerate(
            format!("the depth of point {p} in view {i} is not finite"),
            format!("check the {tensors} of the chain (a zero or non-finite one)"),
        ));
    }
    Ok(DepthChain {
        depths,
        root,
        ill_conditioned: ill,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Vec4;
    use crate::synth::{cone, ConeParams, SynthOptions};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The true cameras and points of a noise-free protocol E scene (cameras in a cone of
    /// viewing directions around the unit ball).
    fn cone_cameras_and_points(m: usize, n: usize, seed: u64) -> (Vec<Mat34>, Vec<Vec4>) {
        let opts = SynthOptions::seeded(seed).with_views(m).with_points(n);
        let s = cone(&ConeParams::default(), &opts).unwrap();
        (s.projective_cameras(), s.homogeneous_points())
    }

    #[test]
    fn true_tensors_give_the_true_depth_ratios_on_every_chain() {
        let (cams, pts) = cone_cameras_and_points(6, 25, 4);
        // Observed points with arbitrary scales: x = (P X) / s.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut x = vec![vec![Vec3::zeros(); pts.len()]; cams.len()];
        let mut truth = Mat::<f64>::zeros(cams.len(), pts.len());
        for (i, p) in cams.iter().enumerate() {
            for (k, xw) in pts.iter().enumerate() {
                let s: f64 = rng.random_range(0.5..2.0);
                x[i][k] = p * xw / s;
                truth[(i, k)] = s;
            }
        }
        for policy in [ChainPolicy::Serial, ChainPolicy::Parallel { key: 3 }] {
            let pairs = chain_links(cams.len(), policy).unwrap();
            let root = pairs[0].0;
            // Exact scales: F from the cameras and e = P_child C_parent.
            let links: Vec<DepthLink> = pairs
                .iter()
                .map(|&(i, j)| DepthLink::from_cameras(i, j, &cams))
                .collect();
            let chain = chain_depths(&x, root, &links).unwrap();
            assert_eq!(chain.ill_conditioned, 0);
            for i in 0..cams.len() {
                for k in 0..pts.len() {
                    let want = truth[(i, k)] / truth[(root, k)];
                    let got = chain.depths[(i, k)];
                    assert!(
                        (got - want).abs() < 1e-9 * want.abs(),
                        "{policy:?} view {i} point {k}: {got} vs {want}"
                    );
                }
            }
            // Estimated scales (unit-norm F, unit epipole): each view's depths are off by one
            // common factor, so λ_ip / truth_ip is constant along each row.
            let scaled: Vec<DepthLink> = pairs
                .iter()
                .map(|&(i, j)| {
                    let f = fundamental_from_cameras(&cams[i], &cams[j]);
                    DepthLink::from_fundamental(i, j, f / f.norm()).unwrap()
                })
                .collect();
            let chain = chain_depths(&x, root, &scaled).unwrap();
            for i in 0..cams.len() {
                let r0 = chain.depths[(i, 0)] * truth[(root, 0)] / truth[(i, 0)];
                for k in 1..pts.len() {
                    let r = chain.depths[(i, k)] * truth[(root, k)] / truth[(i, k)];
                    assert!((r - r0).abs() < 1e-9 * r0.abs(), "{policy:?} row {i}");
                }
            }
        }
    }

    #[test]
    fn bad_links_are_refused() {
        assert!(chain_links(1, ChainPolicy::Serial).is_err());
        assert!(chain_links(3, ChainPolicy::Parallel { key: 3 }).is_err());
        assert!(chain_links(3, ChainPolicy::SpanningTree).is_err());
        assert!(DepthLink::from_fundamental(0, 1, Mat3::zeros()).is_err());
    }
}
