//! Via-point transfer and point depths by the trifocal tensor.
//!
//! With the trifocal tensor `T` based in view `i` (docs/conventions.md: `T[a][b][c] =
//! (−1)^a det[P_i without row a; row b of P_j; row c of P_k]`) and `M(y) = Σ_a y^a T[a]`
//! (indices `b` of view `j`, `c` of view `k`), the exact depth relation for `y_v = P_v Y` is
//!
//! ```text
//!   M(y_i) = e_i^j y_kᵀ − y_j (e_i^k)ᵀ.
//! ```
//!
//! Contracting its `c` index with a line `v` of view `k` through `y_k` (`v · y_k = 0`) removes
//! the first term:
//!
//! ```text
//!   M(y_i) v = e_i^j (y_k · v) − y_j (e_i^k · v) = −(v · e_i^k) y_j,
//!   y_j = −M(y_i) v / (v · e_i^k)                                (exact, scales included).
//! ```
//!
//! For a via-point of a 3D line, `v` is the line's image `l_k` in the third view (Triggs
//! CVPR'96 §3 writes the same transfer in tensor notation). Unlike the
//! fundamental-matrix transfer, the result does not use the child's own image line, so with
//! noise it lies only near it. For a point, `v` is the line through `x_k` perpendicular to its
//! epipolar line `e_i^k × x_k`, which gives the depth ratio `λ_j / λ_i` (the least-squares
//! ratio of `y_j` to `x_j`), so points and lines transferred through the same links carry the
//! same per-view scale factors and can be factorized together.
//!
//! The transfer divides by `v · e_i^k`: for lines it vanishes when `l_k` passes through the
//! epipole `e_i^k` (the 3D line lies in an epipolar plane of views `i` and `k`); the
//! conditioning sine `|l_k · e_i^k| / (‖l_k‖ ‖e_i^k‖)` flags such lines as for the
//! fundamental links.

use super::super::depths::{chain_ratios, ChainLink, ChainPolicy, DepthChain, EPIPOLE_SINE_LIMIT};
use super::transfer::{epipolar_plane_sine, run_chain, LineTransfer, LineTransferOptions};
use crate::error::Result;
use crate::estimate::trifocal::trifocal_epipoles;
use crate::geom::Vec3;
use crate::tensor::Trifocal;

/// One trifocal link: via-points (or depths) of view `child` from those of view `parent`,
/// using the image line (or point) in a third view `other`.
#[derive(Debug, Clone, PartialEq)]
pub struct TrifocalLink {
    /// The view whose via-points are known.
    pub parent: usize,
    /// The view whose via-points this link gives.
    pub child: usize,
    /// The third view, whose image line is contracted with the tensor.
    pub other: usize,
    /// The trifocal tensor based in `parent`, with index `b` in `child` and `c` in `other`:
    /// `trifocal_from_cameras(P_parent, P_child, P_other)` up to scale.
    pub t: Trifocal,
    /// `e_parent^other`, the image of the parent's centre in the third view, at the scale
    /// that matches `t` (exact for tensors and epipoles from the same cameras).
    pub epipole: Vec3,
}

impl TrifocalLink {
    /// A link with the epipole `e_parent^other` taken from the tensor itself
    /// ([`trifocal_epipoles`]: unit norm, sign free; a wrong sign or scale only multiplies
    /// the child's via-points by one common factor).
    ///
    /// The three views must differ. Errors: those of [`trifocal_epipoles`] (a zero,
    /// non-finite or degenerate tensor).
    pub fn from_tensor(parent: usize, child: usize, other: usize, t: Trifocal) -> Result<Self> {
        let (_, epipole) = trifocal_epipoles(&t)?;
        Ok(TrifocalLink {
            parent,
            child,
            other,
            t,
            epipole,
        })
    }

    /// The rescaled via-point `y_child = −M(y_parent) l_other / (l_other · e)` and the
    /// conditioning sine `|l_other · e| / (‖l_other‖ ‖e‖)` (module documentation); not finite
    /// when `l_other · e = 0`.
    pub fn transfer(&self, y_parent: &Vec3, l_other: &Vec3) -> (Vec3, f64) {
        let y = -(self.t.contract_point(y_parent) * l_other) / l_other.dot(&self.epipole);
        (y, epipolar_plane_sine(l_other, &self.epipole))
    }

    /// The depth ratio `λ_child / λ_parent` of a point seen at `x_parent`, `x_child`,
    /// `x_other`, and whether it was ill-conditioned.
    ///
    /// The contraction line is the line through `x_other` perpendicular to the epipolar line
    /// `g = e × x_other`; the transferred `ỹ = −M(x_parent) v / (v · e)` is then `λ_child /
    /// λ_parent · x_child` exactly and the ratio is `(x_child · ỹ) / ‖x_child‖²`.
    /// Ill-conditioned (ratio `1` if not finite) when `x_other` is at the epipole, i.e.
    /// `‖g‖ ≤ EPIPOLE_SINE_LIMIT ‖e‖ ‖x_other‖`.
    pub fn point_ratio(&self, x_parent: &Vec3, x_child: &Vec3, x_other: &Vec3) -> (f64, bool) {
        let g = self.epipole.cross(x_other);
        let ill = g.norm() <= EPIPOLE_SINE_LIMIT * self.epipole.norm() * x_other.norm();
        let v = Vec3::new(
            g.y * x_other.z,
            -g.x * x_other.z,
            g.x * x_other.y - g.y * x_other.x,
        );
        let (y, _) = self.transfer(x_parent, &v);
        let r = x_child.dot(&y) / x_child.norm_squared();
        if r.is_finite() {
            (r, ill)
        } else {
            (1.0, true)
        }
    }
}

/// The `(parent, child, other)` views of a serial or parallel trifocal chain over `views`
/// views, parents before children; the root is view 0 (serial) or the key view.
///
/// - `Serial`: `(j − 1, j, j + 1)`, and `(m − 2, m − 1, m − 3)` for the last view.
/// - `Parallel { key }`: `(key, j, o)` for every `j ≠ key`, with `o` the view farthest from
///   the key in view order (the later one on ties), or the next farthest when `j` is that
///   view. The transfer intersects the ray of the key's via-point with the plane of the line
///   in view `o`, which is best conditioned for a wide key–`o` baseline; in an image sequence
///   the view distance stands in for it. (On protocol C the third view next to the child,
///   as in the serial chain, gave a median 3D line error 3.5× larger.)
///
/// Errors: fewer than 3 views, a key out of range, or [`ChainPolicy::SpanningTree`].
pub fn trifocal_chain_links(
    views: usize,
    policy: ChainPolicy,
) -> Result<Vec<(usize, usize, usize)>> {
    match policy.check(views, 3, "trifocal transfer")? {
        ChainPolicy::Parallel { key } => {
            // The third view farthest from the key (in view order, a proxy for the baseline;
            // ties to the later view), or the next farthest for that view itself.
            let mut by_distance: Vec<usize> = (0..views).filter(|&v| v != key).collect();
            by_distance.sort_by_key(|&v| std::cmp::Reverse((v.abs_diff(key), v)));
            Ok((0..views)
                .filter(|&j| j != key)
                .map(|j| {
                    let o = if by_distance[0] != j {
                        by_distance[0]
                    } else {
                        by_distance[1]
                    };
                    (key, j, o)
                })
                .collect())
        }
        _ => Ok((1..views)
            .map(|j| (j - 1, j, if j + 1 < views { j + 1 } else { j - 2 }))
            .collect()),
    }
}

/// Transfer two via-points of each line from the root to every view along a tree of trifocal
/// links ([`TrifocalLink::transfer`]), with the image line of each link's third view.
///
/// Preconditions as [`super::transfer_lines`]; each link also names a third view different
/// from parent and child. Lines are flagged where `l_other` passes near the epipole
/// `e_parent^other`.
pub fn transfer_lines_trifocal(
    lines: &[Vec<Vec3>],
    root_via: &[[Vec3; 2]],
    root: usize,
    links: &[TrifocalLink],
    opts: &LineTransferOptions,
) -> LineTransfer {
    let pairs: Vec<(usize, usize)> = links.iter().map(|k| (k.parent, k.child)).collect();
    run_chain(lines.len(), root_via, root, &pairs, opts, |k, l, y| {
        let link = &links[k];
        let (y, sine) = link.transfer(y, &lines[link.other][l]);
        (y, sine, link.other)
    })
}

/// Depths of every point in every view chained through trifocal links from `root`
/// ([`TrifocalLink::point_ratio`]), the counterpart of
/// [`chain_depths`](super::super::chain_depths) whose per-view factors match those of
/// [`transfer_lines_trifocal`] with the same links.
///
/// `x[i][p]`: standardized homogeneous image point of point `p` in view `i`. Preconditions
/// and errors as [`chain_depths`](super::super::chain_depths); each link's third view differs
/// from its parent and child.
pub fn chain_depths_trifocal(
    x: &[Vec<Vec3>],
    root: usize,
    links: &[TrifocalLink],
) -> Result<DepthChain> {
    let ratios = |l: &TrifocalLink, out: &mut [f64]| {
        let mut ill = 0;
        for (p, o) in out.iter_mut().enumerate() {
            let (r, bad) = l.point_ratio(&x[l.parent][p], &x[l.child][p], &x[l.other][p]);
            *o = r;
            ill += usize::from(bad);
        }
        ill
    };
    chain_ratios(x, root, links, ratios, "trifocal tensors")
}

impl ChainLink for TrifocalLink {
    fn ends(&self) -> (usize, usize) {
        (self.parent, self.child)
    }
}

#[cfg(test)]
mod tests {
    use super::super::matrix::via_point;
    use super::*;
    use crate::geom::Mat34;
    use crate::synth::projective_lines;
    use crate::tensor::{epipole, trifocal_from_cameras};
    use crate::testing::{assert_count_failing, assert_per_trial};

    /// Seeds of every sweep.
    const TRIALS: u64 = 50;

    fn true_links(cams: &[Mat34], triples: &[(usize, usize, usize)]) -> Vec<TrifocalLink> {
        triples
            .iter()
            .map(|&(i, j, k)| TrifocalLink {
                parent: i,
                child: j,
                other: k,
                t: trifocal_from_cameras(&cams[i], &cams[j], &cams[k]),
                epipole: epipole(&cams[i], &cams[k]),
            })
            .collect()
    }

    #[test]
    fn chain_shapes() {
        assert_eq!(
            trifocal_chain_links(4, ChainPolicy::Serial).unwrap(),
            vec![(0, 1, 2), (1, 2, 3), (2, 3, 1)]
        );
        assert_eq!(
            trifocal_chain_links(4, ChainPolicy::Parallel { key: 2 }).unwrap(),
            vec![(2, 0, 3), (2, 1, 0), (2, 3, 0)]
        );
        assert_eq!(
            trifocal_chain_links(3, ChainPolicy::Parallel { key: 0 }).unwrap(),
            vec![(0, 1, 2), (0, 2, 1)]
        );
        assert!(trifocal_chain_links(2, ChainPolicy::Serial).is_err());
        assert!(trifocal_chain_links(3, ChainPolicy::Parallel { key: 3 }).is_err());
        assert!(trifocal_chain_links(3, ChainPolicy::SpanningTree).is_err());
    }

    // Noise-free sweeps: the transfers are exact, so every bound is a rounding bound (no ML
    // floor applies); a trial may exceed it only through a line or point within rounding of an
    // epipole.

    #[test]
    fn true_tensors_transfer_via_points_exactly() {
        // Per trial (6 views, 10 lines, serial and parallel chains): the worst relative error
        // of a transferred via-point. Random lines may pass near an epipole (flagged), yet
        // transfer exactly.
        let mut errors = vec![];
        for seed in 0..TRIALS {
            let s = projective_lines(6, 10, 0, seed);
            let mut worst = 0.0f64;
            for policy in [ChainPolicy::Serial, ChainPolicy::Parallel { key: 1 }] {
                let triples = trifocal_chain_links(6, policy).unwrap();
                let root = triples[0].0;
                let links = true_links(&s.cameras, &triples);
                let t = transfer_lines_trifocal(
                    &s.lines,
                    &s.root_via(root),
                    root,
                    &links,
                    &LineTransferOptions::default(),
                );
                for i in 0..6 {
                    for l in 0..10 {
                        for c in 0..2 {
                            let want = s.via_image(i, l, c);
                            let got = via_point(t.via_points.as_ref(), i, 2 * l + c);
                            worst = worst.max((got - want).norm() / want.norm());
                        }
                    }
                }
            }
            errors.push(worst);
        }
        // Measured maximum over the 50 trials: 2.3e-10 (0.9 quantile 1.0e-11); none above the
        // bound, one allowed for margin.
        assert_per_trial(&errors, 1e-9, 1, "worst relative via-point error");
    }

    #[test]
    fn depth_relation_and_sign() {
        // Per trial: the relative error of M(y_i) = e_i^j y_kᵀ − y_j (e_i^k)ᵀ and of the
        // transfer with its minus sign, for one line in three views.
        let (mut relation, mut transfer) = (vec![], vec![]);
        let mut sines = vec![];
        for seed in 0..TRIALS {
            let s = projective_lines(3, 1, 0, seed);
            let [pi, pj, pk] = [s.cameras[0], s.cameras[1], s.cameras[2]];
            let t = trifocal_from_cameras(&pi, &pj, &pk);
            let y = s.via[0][0];
            let (yi, yj, yk) = (pi * y, pj * y, pk * y);
            let m = t.contract_point(&yi);
            let want = epipole(&pi, &pj) * yk.transpose() - yj * epipole(&pi, &pk).transpose();
            relation.push((m - want).norm() / want.norm());
            let link = &true_links(&s.cameras, &[(0, 1, 2)])[0];
            let (got, sine) = link.transfer(&yi, &s.lines[2][0]);
            transfer.push((got - yj).norm() / yj.norm());
            sines.push(sine > 0.0);
        }
        // Measured maxima over the 50 trials: 2.5e-15 and 2.0e-14; none above the bounds, one
        // allowed for margin.
        assert_per_trial(&relation, 1e-12, 1, "depth relation, relative error");
        assert_per_trial(&transfer, 1e-12, 1, "trifocal transfer, relative error");
        assert_count_failing(&sines, 0, "positive sine");
    }

    #[test]
    fn estimated_tensor_scales_give_one_factor_per_view_for_points_and_lines() {
        // Tensors at unit norm with the epipoles from the tensors (sign free), 5 views, 6
        // lines and 8 points seen at the scale 0.7. Per trial: the worst sine between a
        // transferred and a true via-point, the worst relative spread of their ratio within a
        // view, and the worst relative error of the point depths, which must carry the same
        // per-view factor (λ_i x_i = f_i P_i X with λ_root = 1).
        let (mut parallel, mut spread, mut depths) = (vec![], vec![], vec![]);
        let mut well_conditioned = vec![];
        for seed in 0..TRIALS {
            let s = projective_lines(5, 6, 8, seed);
            let triples = trifocal_chain_links(5, ChainPolicy::Parallel { key: 0 }).unwrap();
            let links: Vec<TrifocalLink> = true_links(&s.cameras, &triples)
                .into_iter()
                .map(|k| {
                    let t = Trifocal {
                        slices: k.t.slices.map(|m| m / k.t.norm()),
                    };
                    TrifocalLink::from_tensor(k.parent, k.child, k.other, t).unwrap()
                })
                .collect();
            let t = transfer_lines_trifocal(
                &s.lines,
                &s.root_via(0),
                0,
                &links,
                &LineTransferOptions::default(),
            );
            let x: Vec<Vec<Vec3>> = s
                .cameras
                .iter()
                .map(|p| s.points.iter().map(|v| p * v * 0.7).collect())
                .collect();
            let chain = chain_depths_trifocal(&x, 0, &links).unwrap();
            well_conditioned.push(chain.ill_conditioned == 0);
            let (mut sine, mut dev, mut depth) = (0.0f64, 0.0f64, 0.0f64);
            for (i, p) in s.cameras.iter().enumerate() {
                let factor = |l: usize, c: usize| {
                    let want = s.via_image(i, l, c);
                    let got = via_point(t.via_points.as_ref(), i, 2 * l + c);
                    let f = got.dot(&want) / want.norm_squared();
                    (got.cross(&want).norm() / (got.norm() * want.norm()), f)
                };
                let f0 = factor(0, 0).1;
                for l in 0..6 {
                    for c in 0..2 {
                        let (sn, f) = factor(l, c);
                        sine = sine.max(sn);
                        dev = dev.max((f - f0).abs() / f0.abs());
                    }
                }
                for (q, xq) in x[i].iter().enumerate() {
                    let y = xq * chain.depths[(i, q)];
                    let want = p * s.points[q] * 0.7 * f0;
                    depth = depth.max((y - want).norm() / want.norm());
                }
            }
            parallel.push(sine);
            spread.push(dev);
            depths.push(depth);
        }
        // Measured maxima over the 50 trials: 3.6e-12, 9.8e-12 and 3.3e-11, no ill-conditioned
        // point ratio; none above the bounds, one allowed for margin.
        assert_per_trial(&parallel, 1e-9, 1, "worst sine to the true via-point");
        assert_per_trial(&spread, 1e-9, 1, "worst spread of the per-view factor");
        assert_per_trial(&depths, 1e-9, 1, "worst relative error of the point depths");
        assert_count_failing(&well_conditioned, 1, "no ill-conditioned point ratio");
    }

    #[test]
    fn degenerate_tensors_are_refused() {
        let zero = Trifocal {
            slices: [crate::geom::Mat3::zeros(); 3],
        };
        assert!(TrifocalLink::from_tensor(0, 1, 2, zero).is_err());
    }
}
