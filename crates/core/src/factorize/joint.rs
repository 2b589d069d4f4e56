//! Redundant depth equations solved jointly, after making the link scales consistent.
//!
//! # Scales
//!
//! With true tensors (the minors of docs/conventions.md) every link satisfies `F_ji y_i = e_i^j × y_j`
//! exactly. Estimated ones are `F̂ = α F_ji`, `ê = β e_i^j` with unknown `α, β`, so the
//! depth equation of a link holds only with its own factor `ρ = α/β`:
//! `F̂ x_i λ_i = ρ (ê × x_j) λ_j`. Rescaling camera `i` by `c_i` multiplies `F_ji` by
//! `c_i² c_j²` and `e_i^j = P_j C_i` by `c_i³ c_j`, so `ρ` changes by `c_j/c_i`: along a tree
//! the `m − 1` factors are absorbed by the `m − 1` free camera scales, which is why chains
//! need no scale consistency. Around a cycle of links, however, the product of the factors is
//! gauge invariant, and a redundant system with wrong cycle products has no exact solution.
//!
//! The papers fix the scales by the Grassmann identity `F_ki (P_i C_j) = e_i^k × e_j^k`
//! (docs/conventions.md, "Depth relations"). Here they are estimated from reference depths `d_ip` that are consistent
//! up to one factor per view and one per point — the depths of any spanning tree of the links
//! ([`super::depths::chain_depths`]): for each link, by least squares over the points,
//!
//! ```text
//!   ρ = Σ_p a_p · b_p / Σ_p ‖a_p‖²,    b_p = F̂ x_ip d_ip,   a_p = (ê × x_jp) d_jp.
//! ```
//!
//! Noise-free, the two choices are equivalent. With `d_ip = D_i k_p λ*_ip` (true depths
//! `λ*`, view factors `D_i`, point factors `k_p`), `b_p = α D_i k_p (e × y_j) =
//! (α D_i / β D_j) a_p` for every point, so `ρ = α D_i / (β D_j)`: exactly the factor that
//! makes the link hold with the tree's gauge. Every cycle product is then the one of the true
//! tensors (the `D_i` cancel around a cycle), which is all that the Grassmann scaling fixes
//! for the depth equations; the solutions of the two consistently scaled systems are
//! therefore the same (the true depths up to one factor per view and one per point), as the
//! tests check to 1e-9 against links built from the cameras with their true scales. With
//! noise the least-squares `ρ` averages over all the points, and unlike the Grassmann identity
//! it needs no triple of links with both epipoles of each.
//!
//! # The joint solve
//!
//! For each point `p` separately, with unknowns `u_i = λ_ip / d_ip` (about 1), every link
//! `l = (i → j)` gives the three equations `ω_l (b_p u_i − ρ_l a_p u_j) = 0`, or by default
//! only their component along `a_p` ([`JointEquations`]: the other two are the epipolar
//! residual times `u_i` and only bias the depths towards zero). The weight
//! `ω_l = w_l / s_l` is the caller's weight `w_l` (for example the pair quality) over the
//! link's RMS coefficient size `s_l = (Σ_p (‖b_p‖² + ‖a_p‖²) / 2n)^{1/2}`, so that no link
//! dominates through the arbitrary scale of its tensors. The homogeneous system (`m`
//! unknowns, `3L` equations) is solved in least squares with its scale fixed by
//! `u_root = 1`: the normal equations of the other `m − 1` unknowns (a Cholesky solve,
//! `O(L + m³)` per point, points in parallel). On a tree of links alone the projected
//! equations reproduce the chain exactly; with more links each depth is an average over
//! several paths.

use super::depths::{chain_depths, ChainPolicy, DepthChain, DepthLink, EPIPOLE_SINE_LIMIT};
use super::pairs::{PairFundamental, PairViews};
use super::tree::{
    assess_pairs, candidate_pairs, pairs_for_policy, plan_checked_links, plan_from_pairs, LinkPlan,
    TreeOptions,
};
use crate::error::{MvgError, Result};
use crate::geom::{Vec2, Vec3};
use crate::standardize::{homogeneous_in_frames, ImageTransform};
use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use rayon::prelude::*;
use std::collections::BTreeSet;

/// Smallest weight [`recover_depths`] gives a link in the joint solve (a pair of quality 0
/// still keeps the views it links connected).
pub const JOINT_WEIGHT_FLOOR: f64 = 1e-6;

/// How the links' relative scales are fixed before the joint solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkScales<'a> {
    /// Use the links as they are (`ρ = 1`): correct for tensors with consistent scales, such
    /// as those computed from cameras.
    AsGiven,
    /// Estimate each link's `ρ` from these reference depths (`m × n`, consistent up to one
    /// factor per view and one per point, such as a chain's), and solve for corrections to
    /// them (see the module documentation).
    FromDepths(&'a Mat<f64>),
}

/// Which equations of each link enter the joint least squares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum JointEquations {
    /// The component of `b u_i − ρ a u_j` along `a = e × x_j` (one equation per link and
    /// point): the one that carries the depth ratio. On a tree it reproduces the chain
    /// exactly, since the chain's ratio zeroes it.
    #[default]
    Projected,
    /// All three components. The two orthogonal to `a` do not involve `u_j`: they are the
    /// epipolar residual of the point times `u_i`, so with noise they pull the depths of
    /// every parent view towards zero (a shrinkage bias), and on a tree the result differs
    /// from the chain.
    Full,
}

/// The factor `ρ` with which `link` holds for the reference depths `depths` (`m × n`):
/// `ρ = Σ_p a_p · b_p / Σ_p ‖a_p‖²` with `b_p = F x_ip d_ip`, `a_p = (e × x_jp) d_jp` (see
/// the module documentation).
///
/// Preconditions: finite points `x[i][p]` of `m × n` complete tracks, `m × n` depths, a link
/// between two of the views. Errors: every point at the child's epipole (degenerate).
pub fn link_scale(x: &[Vec<Vec3>], link: &DepthLink, depths: &Mat<f64>) -> Result<f64> {
    let n = depths.ncols();
    let (i, j) = (link.parent, link.child);
    let (mut ab, mut aa) = (0.0, 0.0);
    for p in 0..n {
        let b = link.f * x[i][p] * depths[(i, p)];
        let a = link.epipole.cross(&x[j][p]) * depths[(j, p)];
        ab += a.dot(&b);
        aa += a.norm_squared();
    }
    let rho = ab / aa;
    if !(aa > 0.0 && rho.is_finite() && rho != 0.0) {
        return Err(MvgError::degenerate(
            format!("the scale of link {i} → {j} cannot be estimated: every point is at the epipole or has zero depth"),
            "leave this link out of the joint solve",
        ));
    }
    Ok(rho)
}

/// One link's coefficients for every point, with its normalized weight.
struct LinkRows {
    i: usize,
    j: usize,
    /// `ω_l b_p` (coefficient of `u_i`).
    b: Vec<Vec3>,
    /// `ω_l ρ_l a_p` (coefficient of `u_j`, with a minus sign).
    a: Vec<Vec3>,
}

/// Depths of every point in every view from a redundant set of links, solved jointly per
/// point (see the module documentation).
///
/// `x[i][p]`: the standardized homogeneous point `p` in view `i`; `links`: any set of links
/// (either orientation, any order) that connects all views through links of positive weight;
/// `weights[l] ≥ 0`: the weight of link `l`; `scales`: how the links' relative scales are
/// made consistent. The result has `λ_root,p = d_root,p` (1 for chain depths, 1 with
/// [`LinkScales::AsGiven`]); [`DepthChain::ill_conditioned`] counts the link–point equations
/// with the point at the child's epipole.
///
/// Preconditions: at least 2 views of the same `n ≥ 1` finite points, `root` a view, one
/// finite weight `≥ 0` per link, each link between two different views with finite tensors,
/// the links of positive weight connecting every view, and reference depths (if any) `m × n`,
/// finite and nonzero. Errors: a link whose scale cannot be estimated, or a point whose
/// depths the equations do not determine (degenerate, naming it).
pub fn joint_depths(
    x: &[Vec<Vec3>],
    root: usize,
    links: &[DepthLink],
    weights: &[f64],
    scales: LinkScales<'_>,
    equations: JointEquations,
) -> Result<DepthChain> {
    let (m, n) = (x.len(), x[0].len());
    let reference = match scales {
        LinkScales::AsGiven => None,
        LinkScales::FromDepths(d) => Some(d),
    };
    let d = |i: usize, p: usize| reference.map_or(1.0, |r| r[(i, p)]);
    let mut rows = Vec::with_capacity(links.len());
    let mut ill = 0;
    for (l, &w) in links.iter().zip(weights) {
        if w == 0.0 {
            continue;
        }
        let (i, j) = (l.parent, l.child);
        let rho = match reference {
            None => 1.0,
            Some(r) => link_scale(x, l, r)?,
        };
        let mut b: Vec<Vec3> = (0..n).map(|p| l.f * x[i][p] * d(i, p)).collect();
        let mut a: Vec<Vec3> = (0..n)
            .map(|p| l.epipole.cross(&x[j][p]) * (rho * d(j, p)))
            .collect();
        if equations == JointEquations::Projected {
            // Keep the component along â: (â·b) u_i − ‖a‖ u_j, stored in the first entry.
            for (bp, ap) in b.iter_mut().zip(a.iter_mut()) {
                let na = ap.norm();
                let along = if na > 0.0 { ap.dot(bp) / na } else { 0.0 };
                *bp = Vec3::new(along, 0.0, 0.0);
                *ap = Vec3::new(na, 0.0, 0.0);
            }
        }
        ill += (0..n)
            .filter(|&p| {
                l.epipole.cross(&x[j][p]).norm()
                    <= EPIPOLE_SINE_LIMIT * l.epipole.norm() * x[j][p].norm()
            })
            .count();
        let size: f64 = b
            .iter()
            .zip(&a)
            .map(|(u, v)| u.norm_squared() + v.norm_squared())
            .sum::<f64>()
            / (2 * n) as f64;
        if !(size > 0.0 && size.is_finite()) {
            return Err(MvgError::degenerate(
                format!("link {i} → {j} has no usable equations (zero or non-finite coefficients)"),
                "leave this link out of the joint solve",
            ));
        }
        let omega = w / size.sqrt();
        rows.push(LinkRows {
            i,
            j,
            b: b.into_iter().map(|v| v * omega).collect(),
            a: a.into_iter().map(|v| v * omega).collect(),
        });
    }
    let columns: Vec<Result<Vec<f64>>> = (0..n)
        .into_par_iter()
        .map(|p| solve_point(m, root, p, &rows))
        .collect();
    let mut depths = Mat::<f64>::zeros(m, n);
    for (p, col) in columns.into_iter().enumerate() {
        for (i, u) in col?.into_iter().enumerate() {
            depths[(i, p)] = u * d(i, p);
        }
    }
    Ok(DepthChain {
        depths,
        root,
        ill_conditioned: ill,
    })
}

/// The least-squares `u` of one point with `u_root = 1`.
fn solve_point(m: usize, root: usize, p: usize, rows: &[LinkRows]) -> Result<Vec<f64>> {
    // Normal matrix of the homogeneous system over all m unknowns.
    let mut normal = Mat::<f64>::zeros(m, m);
    for r in rows {
        let (b, a) = (&r.b[p], &r.a[p]);
        normal[(r.i, r.i)] += b.norm_squared();
        normal[(r.j, r.j)] += a.norm_squared();
        let ba = b.dot(a);
        normal[(r.i, r.j)] -= ba;
        normal[(r.j, r.i)] -= ba;
    }
    // Reduce to the unknowns other than the root, whose value 1 moves to the right side.
    let others: Vec<usize> = (0..m).filter(|&i| i != root).collect();
    let reduced = Mat::from_fn(m - 1, m - 1, |r, c| normal[(others[r], others[c])]);
    let mut u = Mat::from_fn(m - 1, 1, |r, _| -normal[(others[r], root)]);
    let singular = || {
        MvgError::degenerate(
            format!("the depth equations do not determine the depths of point {p} (it lies at the epipoles of the links that reach some view)"),
            "add links from other views, or leave this point out",
        )
    };
    reduced
        .llt(Side::Lower)
        .map_err(|_| singular())?
        .solve_in_place(u.as_mut());
    let u = u.col_as_slice(0);
    if u.iter().any(|v| !v.is_finite()) {
        return Err(singular());
    }
    let mut out = vec![1.0; m];
    for (k, &i) in others.iter().enumerate() {
        out[i] = u[k];
    }
    Ok(out)
}

/// How [`recover_depths`] recovers the depths.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DepthOptions {
    /// The chain (serial, parallel or spanning tree). Default serial, as in the papers.
    pub policy: ChainPolicy,
    /// The candidate pairs of the spanning tree and of the joint solve.
    pub tree: TreeOptions,
    /// Solve redundant equations jointly: every candidate pair (and the chain's own pairs),
    /// weighted by its quality (at least [`JOINT_WEIGHT_FLOOR`]), with scales from the chain's
    /// depths. Default off.
    pub joint: bool,
    /// The equations of the joint solve (default [`JointEquations::Projected`]).
    pub equations: JointEquations,
}

/// What [`recover_depths`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthRecovery {
    /// `λ_ip` for the standardized points `T_i (u, v, 1)ᵀ` ([`crate::standardize::homogeneous_in_frames`]),
    /// `λ_root,p = 1`, not yet balanced.
    pub chain: DepthChain,
    /// The chain's links and every estimated pair with its quality.
    pub plan: LinkPlan,
    /// Links used by the joint solve (0 without it).
    pub joint_links: usize,
}

/// From pixels to projective depths: estimate the pairs (in parallel, by `estimator`), choose
/// the chain of `opts.policy`, chain the depths, and, with `opts.joint`, re-solve them from
/// all candidate pairs jointly.
///
/// `pixels[i][p]`: point `p` in view `i` (complete tracks of `n ≥ 8` finite points in `m ≥ 2`
/// views, pixels); `transforms[i]`: view `i`'s standardization `T_i` (one per view).
/// `W = (λ_ip T_i (u_ip, v_ip, 1)ᵀ)` is then the rescaled measurement matrix to balance and
/// factorize. Errors as [`plan_links`](super::tree::plan_links), [`chain_depths`] and
/// [`joint_depths`].
pub fn recover_depths(
    pixels: &[Vec<Vec2>],
    transforms: &[ImageTransform],
    opts: &DepthOptions,
    estimator: &dyn PairFundamental,
) -> Result<DepthRecovery> {
    let x = homogeneous_in_frames(pixels, transforms);
    recover_checked_depths(&PairViews::new(pixels)?, &x, transforms, opts, estimator)
}

/// [`recover_depths`] for the views of the pixels, with their standardized points
/// `x = homogeneous_in_frames(pixels, transforms)`.
pub(crate) fn recover_checked_depths(
    views: &PairViews<'_>,
    x: &[Vec<Vec3>],
    transforms: &[ImageTransform],
    opts: &DepthOptions,
    estimator: &dyn PairFundamental,
) -> Result<DepthRecovery> {
    let m = x.len();
    if !opts.joint {
        let plan = plan_checked_links(views, x, transforms, opts.policy, &opts.tree, estimator)?;
        let chain = chain_depths(x, plan.root, &plan.links)?;
        return Ok(DepthRecovery {
            chain,
            plan,
            joint_links: 0,
        });
    }
    let mut pairs = candidate_pairs(m, &opts.tree);
    let mut seen: BTreeSet<(usize, usize)> = pairs.iter().copied().collect();
    for (i, j) in pairs_for_policy(m, opts.policy, &opts.tree)? {
        if seen.insert((i.min(j), i.max(j))) {
            pairs.push((i, j));
        }
    }
    let assessed = assess_pairs(views, x, transforms, &pairs, estimator, true);
    let plan = plan_from_pairs(m, opts.policy, assessed)?;
    let reference = chain_depths(x, plan.root, &plan.links)?;
    let (links, weights): (Vec<DepthLink>, Vec<f64>) = plan
        .pairs
        .iter()
        .filter_map(|p| {
            p.link
                .clone()
                .map(|l| (l, p.quality.quality.max(JOINT_WEIGHT_FLOOR)))
        })
        .unzip();
    let chain = joint_depths(
        x,
        plan.root,
        &links,
        &weights,
        LinkScales::FromDepths(&reference.depths),
        opts.equations,
    )?;
    Ok(DepthRecovery {
        chain,
        plan,
        joint_links: links.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::factorize::pairs::tests::{
        cone_scene, from_synth, log_depth_error, scale_mismatch, TestScene,
    };
    use crate::factorize::pairs::{PairEstimation, PairEstimator};

    use crate::geom::Mat34;
    use crate::metrics::{ml_estimation_floor, projective_dof, projective_measurements};
    use crate::synth::{arc, sturm_triggs, ArcParams, Motion, Noise, Outliers, SynthOptions};
    use crate::testing::{
        assert_count_failing, assert_per_trial, same_for_thread_counts, THREAD_COUNTS,
    };
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn standardized_cameras(s: &TestScene, ts: &[ImageTransform]) -> Vec<Mat34> {
        s.cams.iter().zip(ts).map(|(p, t)| t.t * p).collect()
    }

    fn all_pairs(m: usize) -> Vec<(usize, usize)> {
        (0..m)
            .flat_map(|i| (i + 1..m).map(move |j| (i, j)))
            .collect()
    }

    #[test]
    fn consistent_scales_make_the_joint_solution_exact() {
        let s = cone_scene(8, 25, 31);
        let ts = s.transforms();
        let x = homogeneous_in_frames(&s.pixels, &ts);
        let truth = s.true_depths();
        let cams = standardized_cameras(&s, &ts);
        let pairs = all_pairs(8);
        let exact: Vec<DepthLink> = pairs
            .iter()
            .map(|&(i, j)| DepthLink::from_cameras(i, j, &cams))
            .collect();
        let ones = vec![1.0; exact.len()];
        for eq in [JointEquations::Projected, JointEquations::Full] {
            exact_for(&x, &truth, &exact, &ones, eq);
        }
    }

    fn exact_for(
        x: &[Vec<Vec3>],
        truth: &Mat<f64>,
        exact: &[DepthLink],
        ones: &[f64],
        eq: JointEquations,
    ) {
        let (m, n) = truth.shape();
        // True scales as given: the true depths (over the root's), no per-view factor at all.
        let joint = joint_depths(x, 0, exact, ones, LinkScales::AsGiven, eq).unwrap();
        for i in 0..m {
            for p in 0..n {
                let want = truth[(i, p)] / truth[(0, p)];
                assert!((joint.depths[(i, p)] - want).abs() < 1e-9 * want.abs());
            }
        }
        // With the true depths as reference, every true-scale link has ρ = 1.
        for l in exact {
            assert!((link_scale(x, l, truth).unwrap() - 1.0).abs() < 1e-9);
        }
        // Unit-normalized tensors with random signs and scales: F → α F, e → β e.
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut factors = Vec::new();
        let scaled: Vec<DepthLink> = exact
            .iter()
            .map(|l| {
                let sign = |r: &mut ChaCha8Rng| if r.random::<bool>() { 1.0 } else { -1.0 };
                let alpha = sign(&mut rng) * rng.random_range(0.5..2.0) / l.f.norm();
                let beta = sign(&mut rng) * rng.random_range(0.5..2.0) / l.epipole.norm();
                factors.push(alpha / beta);
                DepthLink {
                    f: l.f * alpha,
                    epipole: l.epipole * beta,
                    ..l.clone()
                }
            })
            .collect();
        // ρ from the true depths recovers α/β: the scales that make the links consistent.
        for (l, want) in scaled.iter().zip(&factors) {
            let rho = link_scale(x, l, truth).unwrap();
            assert!((rho - want).abs() < 1e-9 * want.abs());
        }
        // As given they are inconsistent: the joint solution is wrong.
        let wrong = joint_depths(x, 0, &scaled, ones, LinkScales::AsGiven, eq).unwrap();
        assert!(scale_mismatch(&wrong.depths, truth) > 1e-3);
        // Scales from a serial chain's depths: exact again, up to a factor per view and point.
        let serial: Vec<DepthLink> = scaled
            .iter()
            .filter(|l| l.child == l.parent + 1)
            .cloned()
            .collect();
        let chain = chain_depths(x, 0, &serial).unwrap();
        let joint = joint_depths(
            x,
            0,
            &scaled,
            ones,
            LinkScales::FromDepths(&chain.depths),
            eq,
        )
        .unwrap();
        let err = scale_mismatch(&joint.depths, truth);
        assert!(err < 1e-9, "{eq:?}: {err}");
        // Links in the other orientation work the same.
        let reversed: Vec<DepthLink> = scaled.iter().map(|l| l.reversed().unwrap()).collect();
        let joint = joint_depths(
            x,
            3,
            &reversed,
            ones,
            LinkScales::FromDepths(&chain.depths),
            eq,
        )
        .unwrap();
        assert!(scale_mismatch(&joint.depths, truth) < 1e-9);
    }

    #[test]
    fn every_policy_with_and_without_the_joint_solve_is_exact_on_exact_data() {
        let s = cone_scene(9, 30, 41);
        let ts = s.transforms();
        let truth = s.true_depths();
        let small = TreeOptions {
            window: 3,
            all_pairs_max_views: 4,
        };
        for policy in [
            ChainPolicy::Serial,
            ChainPolicy::Parallel { key: 2 },
            ChainPolicy::SpanningTree,
        ] {
            for joint in [false, true] {
                let opts = DepthOptions {
                    policy,
                    tree: small,
                    joint,
                    ..DepthOptions::default()
                };
                let r = recover_depths(&s.pixels, &ts, &opts, &PairEstimator::EightPoint).unwrap();
                let err = scale_mismatch(&r.chain.depths, &truth);
                assert!(err < 1e-9, "{policy:?} joint {joint}: {err}");
                if joint {
                    // Window pairs (9·3 − 6 = 21), plus the parallel chain's long pairs.
                    let extra = match policy {
                        ChainPolicy::Parallel { .. } => 3,
                        _ => 0,
                    };
                    assert_eq!(r.joint_links, 21 + extra, "{policy:?}");
                }
            }
        }
    }

    #[test]
    fn the_joint_solve_on_a_tree_is_the_chain() {
        let sc = sturm_triggs(Motion::Circular, &SynthOptions::seeded(3)).unwrap();
        let s = from_synth(&sc);
        let ts = s.transforms();
        let x = homogeneous_in_frames(&s.pixels, &ts);
        let plan = s.eight_point_plan(ChainPolicy::SpanningTree);
        let chain = chain_depths(&x, plan.root, &plan.links).unwrap();
        let w: Vec<f64> = plan.links.iter().map(|_| 0.7).collect();
        let joint = joint_depths(
            &x,
            plan.root,
            &plan.links,
            &w,
            LinkScales::FromDepths(&chain.depths),
            JointEquations::Projected,
        )
        .unwrap();
        let rel = (&joint.depths - &chain.depths).norm_l2() / chain.depths.norm_l2();
        assert!(rel < 1e-12, "{rel}");
    }

    use crate::testing::factorized_reprojection_px as reprojection_px;

    fn policies(m: usize) -> Vec<(&'static str, DepthOptions)> {
        let o = |policy, joint| DepthOptions {
            policy,
            joint,
            ..DepthOptions::default()
        };
        vec![
            ("serial", o(ChainPolicy::Serial, false)),
            ("parallel", o(ChainPolicy::Parallel { key: m / 2 }, false)),
            ("tree", o(ChainPolicy::SpanningTree, false)),
            ("joint", o(ChainPolicy::SpanningTree, true)),
        ]
    }

    #[test]
    fn noisy_protocol_scenes_give_accurate_depths() {
        // Seeds 0..50 of protocols B (circular) and C (arc, points only), default noise. Per
        // trial and policy: no depth sign flips, log-depth error below 0.01, and the mean
        // distance of the one-shot reprojection to the clean images within `K` times the
        // per-point ML estimation floor (the chained depths are not ML); at most one trial of
        // the 50 above either bound.
        const K: f64 = 1.3;
        let params = ArcParams {
            lines: 0,
            ..ArcParams::default()
        };
        type Make<'a> = &'a dyn Fn(u64) -> crate::synth::Scene;
        let b = |seed| sturm_triggs(Motion::Circular, &SynthOptions::seeded(seed)).unwrap();
        let c = |seed| arc(&params, &SynthOptions::seeded(seed)).unwrap();
        for (name, make) in [("B circular", &b as Make), ("C arc", &c as Make)] {
            let names = policies(2).into_iter().map(|(p, _)| p);
            let mut errors: Vec<Vec<f64>> = names.clone().map(|_| Vec::new()).collect();
            let mut clean_2d = errors.clone();
            let mut no_flips: Vec<Vec<bool>> = names.clone().map(|_| Vec::new()).collect();
            for seed in 0..50 {
                let sc = make(seed);
                let (m, n) = (sc.views(), sc.points.len());
                let floor = std::f64::consts::SQRT_2
                    * ml_estimation_floor(
                        sc.noise.sigma(),
                        projective_dof(m, n),
                        projective_measurements(m * n),
                    );
                let s = from_synth(&sc);
                let ts = s.transforms();
                let truth = s.true_depths();
                for (k, (_, opts)) in policies(m).into_iter().enumerate() {
                    let r =
                        recover_depths(&s.pixels, &ts, &opts, &PairEstimator::EightPoint).unwrap();
                    let (err, flips) = log_depth_error(&r.chain.depths, &truth);
                    let (_, clean) = reprojection_px(&s, &ts, &r.chain.depths);
                    errors[k].push(err);
                    clean_2d[k].push(clean / floor);
                    no_flips[k].push(flips == 0);
                }
            }
            for (k, policy) in names.enumerate() {
                let what = format!("{name} {policy}");
                assert_count_failing(&no_flips[k], 0, &format!("{what}: no depth sign flips"));
                assert_per_trial(&errors[k], 0.01, 1, &format!("{what}: log-depth error"));
                assert_per_trial(
                    &clean_2d[k],
                    K,
                    1,
                    &format!("{what}: 2D error to the clean images / ML floor"),
                );
            }
        }
    }

    #[test]
    fn the_robust_estimator_copes_with_outliers() {
        // Seeds 0..50 of protocol D with 3 % outliers of 50 px. Per trial: the robust fits of
        // the tree's pairs reject at least 80 % of the outliers of their two views (an outlier
        // displaced along its epipolar line cannot be told from an inlier), and the
        // depths of the outlier-free points are within 0.01 (log) of the truth without sign
        // flips; at most one trial of the 50 fails. The 8-point depths are worse on at least
        // 45 of the 50.
        let params = ArcParams {
            lines: 0,
            ..ArcParams::default()
        };
        let robust = PairEstimation::new(PairEstimator::Robust, 0.5, 1);
        let tree = DepthOptions {
            policy: ChainPolicy::SpanningTree,
            ..DepthOptions::default()
        };
        let (mut caught_share, mut e_robust, mut robust_better) = (vec![], vec![], vec![]);
        let mut no_flips = vec![];
        for seed in 0..50 {
            let opts = SynthOptions::seeded(seed)
                .with_points(100)
                .with_noise(Noise::Gaussian { sigma: 0.5 })
                .with_outliers(Outliers {
                    fraction: 0.03,
                    magnitude_px: 50.0,
                });
            let sc = arc(&params, &opts).unwrap();
            let s = from_synth(&sc);
            let ts = s.transforms();
            let truth = s.true_depths();
            let m = s.cams.len();
            let r = recover_depths(&s.pixels, &ts, &tree, &robust).unwrap();
            let l = recover_depths(&s.pixels, &ts, &tree, &PairEstimator::EightPoint).unwrap();
            let links = crate::factorize::pairs::estimate_links(
                &s.pixels,
                &ts,
                &r.plan
                    .links
                    .iter()
                    .map(|l| (l.parent, l.child))
                    .collect::<Vec<_>>(),
                &robust,
            )
            .unwrap();
            let (mut caught, mut total) = (0, 0);
            for est in &links {
                let mask = est.fit.inliers.as_ref().unwrap();
                for &(v, p) in &sc.outliers {
                    if v == est.link.parent || v == est.link.child {
                        total += 1;
                        caught += !mask[p] as usize;
                    }
                }
            }
            // A trial without an outlier in the tree's pairs counts as a failure (NaN).
            caught_share.push(caught as f64 / total as f64);
            // Depth error over the points with no outlier in any view.
            let clean: Vec<usize> = (0..s.points.len())
                .filter(|p| sc.outliers.iter().all(|o| o.1 != *p))
                .collect();
            let pick = |d: &Mat<f64>| Mat::from_fn(m, clean.len(), |i, k| d[(i, clean[k])]);
            let (e, flips) = log_depth_error(&pick(&r.chain.depths), &pick(&truth));
            let (e_linear, _) = log_depth_error(&pick(&l.chain.depths), &pick(&truth));
            e_robust.push(e);
            no_flips.push(flips == 0);
            robust_better.push(e < e_linear);
        }
        let missed: Vec<f64> = caught_share.iter().map(|c| 1.0 - c).collect();
        assert_per_trial(&missed, 0.2, 1, "share of outliers the robust pairs miss");
        assert_per_trial(&e_robust, 0.01, 1, "robust log-depth error");
        assert_count_failing(&no_flips, 1, "robust depths without sign flips");
        assert_count_failing(&robust_better, 5, "robust depths better than 8-point");
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let b = from_synth(&sturm_triggs(Motion::Lateral, &SynthOptions::seeded(6)).unwrap());
        let ts = b.transforms();
        let opts = DepthOptions {
            policy: ChainPolicy::SpanningTree,
            joint: true,
            ..DepthOptions::default()
        };
        let robust = PairEstimation::new(PairEstimator::Robust, 1.0, 4);
        for est in [&PairEstimator::EightPoint as &dyn PairFundamental, &robust] {
            same_for_thread_counts(&THREAD_COUNTS, || {
                recover_depths(&b.pixels, &ts, &opts, est).unwrap()
            });
        }
    }

    #[test]
    fn undetermined_scales_and_bad_keys_are_refused() {
        let s = cone_scene(4, 12, 51);
        let ts = s.transforms();
        let x = homogeneous_in_frames(&s.pixels, &ts);
        let cams = standardized_cameras(&s, &ts);
        let link = DepthLink::from_cameras(0, 1, &cams);
        // Zero reference depths, or every point at the child's epipole: the link's scale is
        // undetermined.
        let zero = Mat::zeros(4, 12);
        assert!(link_scale(&x, &link, &zero).unwrap_err().is_degenerate());
        let mut at_epipole = x.clone();
        at_epipole[1] = vec![link.epipole; 12];
        let ones = Mat::ones(4, 12);
        assert!(link_scale(&at_epipole, &link, &ones)
            .unwrap_err()
            .is_degenerate());
        // The key of a parallel chain must be a view.
        let bad_key = DepthOptions {
            policy: ChainPolicy::Parallel { key: 9 },
            ..DepthOptions::default()
        };
        assert!(recover_depths(&s.pixels, &ts, &bad_key, &PairEstimator::EightPoint).is_err());
    }
}
