//! Linear estimation of the trifocal tensor from points, lines and point–line–line incidences,
//! and the exact change-of-coordinates rule that un-standardizes it.
//!
//! Every feature contributes rows of one form, `Σ u^a v^b w^c T[a][b][c] = 0` with `u` a point of
//! view `i` and `v`, `w` lines of views `j`, `k` (a trilinear "point–line–line" incidence):
//! - a point triple gives the four incidences of `x_i` with the lines `e_r × x_j` and
//!   `x_k × e_s` (rows `r`, columns `s` of `[x_j]× M(x_i) [x_k]×`), for the two components
//!   `r`, `s` other than the pivots ([`crate::tensor::pivot_index`]) of `x_j`, `x_k`: the two
//!   lines kept through each point are the `x = u` and `y = v` lines of a finite point, never
//!   the line through the origin that the pivot row would give (which degenerates for points
//!   near the origin of standardized coordinates);
//! - a line triple gives `(e_r × l_i) · T(l_j, l_k) = 0`, the components of
//!   `l_i × T(l_j, l_k) = 0` for the two `r` other than the largest component of `l_i`;
//! - a point–line–line triple gives its one incidence.
//!
//! The tensor has 27 entries and one scale, so 26 independent rows are needed: 7 point
//! triples, 13 line triples, 26 point–line–line triples, or any mixture.

use crate::error::{MvgError, Result};
use crate::geom::{hom, other_two, Mat3, Vec2, Vec3};
use crate::linalg::null_vector;
use crate::standardize::{hartley, ImageTransform};
use crate::tensor::{pivot_index, Trifocal};
use nalgebra::DMatrix;

/// Correspondences across views (i, j, k) for the trifocal tensor, in pixels. Lines are
/// homogeneous 3-vectors `l` with `l · (u, v, 1) = 0` for the pixels `(u, v)` on them (any
/// scale; they are scaled to unit norm internally).
#[derive(Debug, Clone, Default)]
pub struct TrifocalFeatures {
    /// Point triples `(x_i, x_j, x_k)`: 4 independent equations each.
    pub points: Vec<[Vec2; 3]>,
    /// Line triples `(l_i, l_j, l_k)`: 2 independent equations each.
    pub lines: Vec<[Vec3; 3]>,
    /// A point of view `i` on the images `l_j`, `l_k` of one world line: 1 equation each.
    pub point_line_line: Vec<(Vec2, Vec3, Vec3)>,
}

impl TrifocalFeatures {
    /// Number of features (points, then lines, then point–line–line: the order of the
    /// per-feature weights of [`trifocal_linear_raw`]).
    pub fn len(&self) -> usize {
        self.points.len() + self.lines.len() + self.point_line_line.len()
    }

    /// True when there is no feature at all.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of independent trilinear equations: `4 · points + 2 · lines + 1 · point_line_line`.
    pub fn equation_count(&self) -> usize {
        4 * self.points.len() + 2 * self.lines.len() + self.point_line_line.len()
    }
}

/// Fewest independent equations that fix the 27 entries up to scale.
pub(crate) const MIN_EQUATIONS: usize = 26;

/// Relative size `σ₂₆ / σ₁` of the design below which the tensor is not determined.
const RANK_TOLERANCE: f64 = 1e-10;

/// Why a design does not determine the tensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Deficiency {
    /// Fewer than 26 rows (with non-zero weight).
    TooFewEquations(usize),
    /// Rank below 26: `σ₂₆ / σ₁`.
    RankDeficient(f64),
}

impl Deficiency {
    /// The [`MvgError::Degenerate`] that explains this deficiency.
    pub(crate) fn to_error(self) -> MvgError {
        match self {
            Deficiency::TooFewEquations(n) => {
                let missing = MIN_EQUATIONS.saturating_sub(n);
                MvgError::degenerate(
                    format!(
                        "only {n} independent trilinear equations (4 per point triple, 2 per line \
                         triple, 1 per point–line–line triple); the trifocal tensor needs {MIN_EQUATIONS}"
                    ),
                    format!(
                        "add at least {} point triples, or {} line triples, or {} point–line–line triples",
                        missing.div_ceil(4),
                        missing.div_ceil(2),
                        missing
                    ),
                )
            }
            Deficiency::RankDeficient(ratio) => MvgError::degenerate(
                format!(
                    "the correspondences do not determine the trifocal tensor (design rank < 26, \
                     σ26/σ1 = {ratio:.2e}): repeated features, all world points on one plane, or \
                     lines through one point"
                ),
                "add correspondences of world points off the plane (or lines in general position)",
            ),
        }
    }
}

/// The row `r[9a + 3b + c] = u^a v^b w^c` of the incidence `Σ u^a v^b w^c T[a][b][c] = 0`:
/// the Kronecker product `u ⊗ v ⊗ w`.
#[inline]
fn incidence_row(u: &Vec3, v: &Vec3, w: &Vec3) -> [f64; 27] {
    let mut r = [0.0; 27];
    r.copy_from_slice(u.kronecker(v).kronecker(w).as_slice());
    r
}

/// Scale a homogeneous line to unit norm (zero stays zero).
#[inline]
fn unit_line(l: &Vec3) -> Vec3 {
    l.try_normalize(0.0).unwrap_or(*l)
}

/// The four incidence rows of a point triple (see the module documentation).
fn point_rows(x_i: &Vec3, x_j: &Vec3, x_k: &Vec3) -> [[f64; 27]; 4] {
    let lj = other_two(pivot_index(x_j)).map(|r| Vec3::ith(r, 1.0).cross(x_j));
    let lk = other_two(pivot_index(x_k)).map(|s| x_k.cross(&Vec3::ith(s, 1.0)));
    [
        incidence_row(x_i, &lj[0], &lk[0]),
        incidence_row(x_i, &lj[0], &lk[1]),
        incidence_row(x_i, &lj[1], &lk[0]),
        incidence_row(x_i, &lj[1], &lk[1]),
    ]
}

/// The two incidence rows of a line triple: `(e_r × l_i)` is a point on `l_i`.
fn line_rows(l_i: &Vec3, l_j: &Vec3, l_k: &Vec3) -> [[f64; 27]; 2] {
    let (l_i, l_j, l_k) = (unit_line(l_i), unit_line(l_j), unit_line(l_k));
    other_two(l_i.iamax()).map(|r| incidence_row(&Vec3::ith(r, 1.0).cross(&l_i), &l_j, &l_k))
}

/// True when every coordinate of every feature is finite and no line is zero.
pub(crate) fn features_are_valid(f: &TrifocalFeatures) -> bool {
    let finite2 = |p: &Vec2| p.iter().all(|v| v.is_finite());
    let line_ok = |l: &Vec3| l.iter().all(|v| v.is_finite()) && l.norm() > 0.0;
    f.points.iter().all(|t| t.iter().all(finite2))
        && f.lines.iter().all(|t| t.iter().all(line_ok))
        && f.point_line_line
            .iter()
            .all(|(x, lj, lk)| finite2(x) && line_ok(lj) && line_ok(lk))
}

/// The design matrix of all features in the coordinates given, each feature's rows multiplied
/// by its weight; rows of zero-weight features are left out. `None` for weights of the wrong
/// length or not finite.
pub(crate) fn design_matrix(f: &TrifocalFeatures, weights: Option<&[f64]>) -> Option<DMatrix<f64>> {
    if let Some(w) = weights {
        if w.len() != f.len() || !w.iter().all(|v| v.is_finite()) {
            return None;
        }
    }
    let weight = |n: usize| weights.map_or(1.0, |w| w[n]);
    let mut rows: Vec<[f64; 27]> = Vec::with_capacity(f.equation_count());
    let mut push = |w: f64, rs: &[[f64; 27]]| {
        if w != 0.0 {
            rows.extend(rs.iter().map(|r| r.map(|v| v * w)));
        }
    };
    for (n, [xi, xj, xk]) in f.points.iter().enumerate() {
        push(weight(n), &point_rows(&hom(xi), &hom(xj), &hom(xk)));
    }
    let offset = f.points.len();
    for (n, [li, lj, lk]) in f.lines.iter().enumerate() {
        push(weight(offset + n), &line_rows(li, lj, lk));
    }
    let offset = offset + f.lines.len();
    for (n, (xi, lj, lk)) in f.point_line_line.iter().enumerate() {
        let row = incidence_row(&hom(xi), &unit_line(lj), &unit_line(lk));
        push(weight(offset + n), &[row]);
    }
    Some(DMatrix::from_fn(rows.len(), 27, |r, c| rows[r][c]))
}

/// The unit null vector of a trifocal design, or why there is none.
pub(crate) fn solve_design(d: &DMatrix<f64>) -> std::result::Result<[f64; 27], Deficiency> {
    if d.nrows() < MIN_EQUATIONS {
        return Err(Deficiency::TooFewEquations(d.nrows()));
    }
    let (v, sv) = null_vector(d).map_err(|_| Deficiency::RankDeficient(f64::NAN))?;
    let ratio = sv[MIN_EQUATIONS - 1] / sv[0];
    if ratio.is_nan() || ratio <= RANK_TOLERANCE {
        return Err(Deficiency::RankDeficient(ratio));
    }
    let mut t = [0.0; 27];
    t.copy_from_slice(v.as_slice());
    Ok(t)
}

/// Scale a homogeneous array to unit norm and fix its sign so that the entry of largest
/// magnitude is positive (the first such entry on ties): the sign convention of every tensor
/// this module returns, since a tensor estimated from images has no intrinsic sign.
pub(crate) fn unit_with_sign(v: &mut [f64]) {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    if !(n > 0.0 && n.is_finite()) {
        return;
    }
    let big = v
        .iter()
        .copied()
        .fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
    let s = if big < 0.0 { -1.0 / n } else { 1.0 / n };
    v.iter_mut().for_each(|x| *x *= s);
}

/// A tensor scaled to unit Frobenius norm with the sign convention of [`unit_with_sign`].
pub(crate) fn normalized(t: &Trifocal) -> Trifocal {
    let mut a = t.to_array();
    unit_with_sign(&mut a);
    Trifocal::from_array(&a)
}

/// Linear estimate in the given coordinates (no standardization).
///
/// Stacks the independent incidence rows of every feature (4 per point triple, 2 per line
/// triple, 1 per point–line–line triple; see the module documentation for which rows) and
/// returns the unit null vector of the design as a tensor of unit Frobenius norm, the entry of
/// largest magnitude positive. Lines are scaled to unit norm first, points are `(u, v, 1)`.
///
/// `weights`, when given, holds one finite weight per feature in the order points, lines,
/// point–line–line ([`TrifocalFeatures::len`] of them); each of a feature's rows is multiplied
/// by it (the algebraic cost is `Σ w² r²`), and zero-weight features are left out.
///
/// `None` when the weights have the wrong length or are not finite, a coordinate is not
/// finite or a line is zero, there are fewer than 26 rows, or the design has rank below 26
/// (`σ₂₆ ≤ 10⁻¹⁰ σ₁`). Without standardization the result in pixel coordinates is poorly
/// conditioned; use [`trifocal_linear`] unless the coordinates are already standardized.
pub fn trifocal_linear_raw(
    features: &TrifocalFeatures,
    weights: Option<&[f64]>,
) -> Option<Trifocal> {
    if !features_are_valid(features) {
        return None;
    }
    let d = design_matrix(features, weights)?;
    let mut t = solve_design(&d).ok()?;
    unit_with_sign(&mut t);
    Some(Trifocal::from_array(&t))
}

/// Hartley frame of one view from its points, else from the intersections of its lines, else
/// the identity (a view whose features fix no frame cannot be standardized; the rank test
/// then decides).
fn view_frame(points: &[Vec2], lines: &[Vec3]) -> ImageTransform {
    if points.len() >= 2 {
        if let Ok(t) = hartley(points.iter().copied()) {
            return t;
        }
    }
    line_frame(lines).unwrap_or_else(ImageTransform::identity)
}

/// Most lines whose pairwise intersections [`line_frame`] uses (`C(64, 2) = 2016` points).
const LINE_FRAME_LINES: usize = 64;

/// A Hartley-like frame for a view seen only through lines: centre at the coordinate-wise
/// median of the pairwise intersections of (at most 64 of) the lines, scaled so that the
/// median distance of the intersections from it is √2.
///
/// Medians, not means: nearly parallel lines meet far away. Both statistics are covariant
/// under image translation and scaling, so the estimate stays independent of the pixel frame.
fn line_frame(lines: &[Vec3]) -> Option<ImageTransform> {
    let ls: Vec<Vec3> = lines.iter().take(LINE_FRAME_LINES).map(unit_line).collect();
    let mut pts = Vec::new();
    for (n, a) in ls.iter().enumerate() {
        for b in &ls[n + 1..] {
            let x = a.cross(b);
            if x.z.abs() > 1e-12 * x.norm() {
                pts.push(Vec2::new(x.x / x.z, x.y / x.z));
            }
        }
    }
    if pts.is_empty() {
        return None;
    }
    use crate::linalg::median;
    let c = Vec2::new(
        median(pts.iter().map(|p| p.x).collect()),
        median(pts.iter().map(|p| p.y).collect()),
    );
    let r = median(pts.iter().map(|p| (p - c).norm()).collect());
    (r > 0.0 && r.is_finite()).then(|| ImageTransform::scale_about(std::f64::consts::SQRT_2 / r, c))
}

/// The standardizing frames of views `i`, `j`, `k` (see [`trifocal_linear`]).
pub(crate) fn feature_frames(f: &TrifocalFeatures) -> [ImageTransform; 3] {
    [0, 1, 2].map(|v| {
        let mut pts: Vec<Vec2> = f.points.iter().map(|t| t[v]).collect();
        let mut lines: Vec<Vec3> = f.lines.iter().map(|t| t[v]).collect();
        for (x, lj, lk) in &f.point_line_line {
            match v {
                0 => pts.push(*x),
                1 => lines.push(*lj),
                _ => lines.push(*lk),
            }
        }
        view_frame(&pts, &lines)
    })
}

/// The features in standardized coordinates: points `x' = H x`, lines `l' = H⁻ᵀ l`.
pub(crate) fn standardize_features(
    f: &TrifocalFeatures,
    h: &[ImageTransform; 3],
) -> TrifocalFeatures {
    TrifocalFeatures {
        points: f
            .points
            .iter()
            .map(|t| [0, 1, 2].map(|v| h[v].apply_point(&t[v])))
            .collect(),
        lines: f
            .lines
            .iter()
            .map(|t| [0, 1, 2].map(|v| unit_line(&h[v].apply_line(&t[v]))))
            .collect(),
        point_line_line: f
            .point_line_line
            .iter()
            .map(|(x, lj, lk)| {
                (
                    h[0].apply_point(x),
                    unit_line(&h[1].apply_line(lj)),
                    unit_line(&h[2].apply_line(lk)),
                )
            })
            .collect(),
    }
}

/// Refuse non-finite coordinates and zero lines.
pub(crate) fn validate_features(f: &TrifocalFeatures) -> Result<()> {
    if features_are_valid(f) {
        Ok(())
    } else {
        Err(MvgError::argument(
            "features",
            "every coordinate must be finite and every line non-zero",
        ))
    }
}

/// Normalized linear estimate of the trifocal tensor (based in view `i`, the convention of
/// [`crate::tensor::trifocal_from_cameras`]) from any mixture of point, line and
/// point–line–line correspondences.
///
/// Each view is Hartley-standardized (`x' = H x`, centroid 0, mean distance √2) from its
/// points — views `j`, `k` of point–line–line features and views seen only through lines use
/// the median of their lines' pairwise intersections instead — lines map by `l' = H⁻ᵀ l`;
/// [`trifocal_linear_raw`] solves in those coordinates, and the tensor is returned to pixels
/// exactly by [`transform_trifocal`] with `H_i⁻¹, H_j⁻¹, H_k⁻¹`. Unit Frobenius norm, sign such
/// that the entry of largest magnitude is positive. Because every frame is covariant, the
/// result does not depend on the pixel scale or origin. No internal constraint is enforced
/// (the 27 entries fit 26 equations; a consistent tensor has 18 degrees of freedom): see
/// [`crate::estimate::trifocal::trifocal_algebraic`] for a consistent one.
///
/// Errors: [`MvgError::InvalidInput`] for a non-finite coordinate or a zero line;
/// [`MvgError::Degenerate`] when the features give fewer than 26 equations (7 point triples'
/// worth) or a design of rank below 26 (coplanar world points, repeated features), saying what
/// to add.
pub fn trifocal_linear(features: &TrifocalFeatures) -> Result<Trifocal> {
    validate_features(features)?;
    let frames = feature_frames(features);
    let standardized = standardize_features(features, &frames);
    let d = design_matrix(&standardized, None).expect("no weights to check");
    let t = solve_design(&d).map_err(Deficiency::to_error)?;
    let t_std = Trifocal::from_array(&t);
    let t_pix = transform_trifocal(&t_std, &frames[0].t_inv, &frames[1].t_inv, &frames[2].t_inv);
    Ok(normalized(&t_pix))
}

/// The adjugate `adj(M) = det(M) M⁻¹` (defined for singular `M` too): its columns are the
/// cross products of pairs of rows of `M`.
pub(crate) fn adjugate(m: &Mat3) -> Mat3 {
    let r = |k: usize| -> Vec3 { m.row(k).transpose() };
    Mat3::from_columns(&[r(1).cross(&r(2)), r(2).cross(&r(0)), r(0).cross(&r(1))])
}

/// Change of image coordinates: the tensor of the cameras `A P_i, B P_j, C P_k`, i.e. for the
/// image coordinates `x_i' = A x_i`, `x_j' = B x_j`, `x_k' = C x_k`:
///
/// `T'[a'][b'][c'] = Σ_{a,b,c} adj(A)[a][a'] B[b'][b] C[c'][c] T[a][b][c]`, `adj(A) = det(A) A⁻¹`.
///
/// The index of view `i` contracts with points, so it transforms with `A⁻¹` (transposed); the
/// indices of views `j`, `k` contract with lines (`l' = B⁻ᵀ l`), so they transform with `B`, `C`.
/// The factor `det A` comes from the two rows of `P_i` in each minor (their 2×2 compounds
/// transform by `adj(A)ᵀ`), so the result equals
/// [`crate::tensor::trifocal_from_cameras`]`(A P_i, B P_j, C P_k)` exactly, scale included.
/// Undo a change `x' = H x` with `H⁻¹` (the result is then off by `det(H)⁻¹ · det(H) = 1`).
pub fn transform_trifocal(t: &Trifocal, a: &Mat3, b: &Mat3, c: &Mat3) -> Trifocal {
    let adj = adjugate(a);
    let moved: [Mat3; 3] = t.slices.map(|s| b * s * c.transpose());
    let slices =
        [0, 1, 2].map(|ap| (0..3).fold(Mat3::zeros(), |acc, a| acc + moved[a] * adj[(a, ap)]));
    Trifocal { slices }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::{projective_distance, Mat34};
    use crate::synth::ball::{scene, TestScene};
    use crate::tensor::{trifocal_from_cameras, trifocal_line_residual, trifocal_point_residuals};
    use crate::testing::assert_per_trial;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn truth(s: &TestScene) -> Trifocal {
        trifocal_from_cameras(&s.cameras[0], &s.cameras[1], &s.cameras[2])
    }

    fn point_features(s: &TestScene) -> TrifocalFeatures {
        TrifocalFeatures {
            points: (0..s.points.len())
                .map(|p| [0, 1, 2].map(|v| s.project(v, p)))
                .collect(),
            ..Default::default()
        }
    }

    fn line_features(s: &TestScene) -> TrifocalFeatures {
        TrifocalFeatures {
            lines: (0..s.lines.len())
                .map(|l| [0, 1, 2].map(|v| s.line_image(v, l)))
                .collect(),
            ..Default::default()
        }
    }

    fn dist(a: &Trifocal, b: &Trifocal) -> f64 {
        projective_distance(&a.to_array(), &b.to_array())
    }

    #[test]
    fn seven_points_recover_the_tensor_exactly() {
        for seed in 0..50 {
            let s = scene(seed, 3, 7, 0);
            let t = trifocal_linear(&point_features(&s)).unwrap();
            let d = dist(&t, &truth(&s));
            assert!(d < 1e-9, "seed {seed}: distance {d}");
            assert!((t.norm() - 1.0).abs() < 1e-12);
            // Residuals of the estimate on its own data vanish.
            for p in 0..7 {
                let x = [0, 1, 2].map(|v| hom(&s.project(v, p)));
                let r = trifocal_point_residuals(&t, &x[0], &x[1], &x[2]);
                assert!(r.norm() < 1e-9 * x[0].norm() * x[1].norm() * x[2].norm());
            }
        }
    }

    #[test]
    fn thirteen_lines_recover_the_tensor_exactly() {
        for seed in 0..50 {
            let s = scene(100 + seed, 3, 0, 13);
            let f = line_features(&s);
            let t = trifocal_linear(&f).unwrap();
            let d = dist(&t, &truth(&s));
            assert!(d < 1e-9, "seed {seed}: distance {d}");
            for l in &f.lines {
                let r = trifocal_line_residual(&t, &l[0], &l[1], &l[2]);
                assert!(r.norm() < 1e-8, "line residual {}", r.norm());
            }
        }
    }

    #[test]
    fn mixed_features_recover_the_tensor_exactly() {
        for seed in 0..50 {
            // 3 points (12) + 5 lines (10) + 4 point–line–line (4) = 26 equations.
            let s = scene(200 + seed, 3, 3, 9);
            let mut f = point_features(&s);
            let lf = line_features(&s);
            f.lines = lf.lines[..5].to_vec();
            // A point–line–line feature: a point on world line l seen in view i, the line's
            // images in views j and k.
            f.point_line_line = (5..9)
                .map(|l| {
                    let (a, b) = s.lines[l];
                    let x = s.cameras[0] * (a * 0.3 + b * 0.7);
                    (
                        Vec2::new(x.x / x.z, x.y / x.z),
                        s.line_image(1, l),
                        s.line_image(2, l),
                    )
                })
                .collect();
            assert_eq!(f.equation_count(), 26);
            let t = trifocal_linear(&f).unwrap();
            let d = dist(&t, &truth(&s));
            assert!(d < 1e-9, "seed {seed}: distance {d}");
        }
    }

    /// 30 point–line–line features (a point on the line in view `i`, the line in `j` and `k`)
    /// recover the tensor exactly on each of 50 scenes.
    #[test]
    fn point_line_line_only_recovers_the_tensor() {
        let distances: Vec<f64> = (0..50)
            .map(|seed| {
                let s = scene(300 + seed, 3, 0, 30);
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let f = TrifocalFeatures {
                    point_line_line: (0..30)
                        .map(|l| {
                            let (a, b) = s.lines[l];
                            let w = rng.random_range(0.0..1.0);
                            let x = s.cameras[0] * (a * w + b * (1.0 - w));
                            (
                                Vec2::new(x.x / x.z, x.y / x.z),
                                s.line_image(1, l),
                                s.line_image(2, l),
                            )
                        })
                        .collect(),
                    ..Default::default()
                };
                dist(&trifocal_linear(&f).unwrap(), &truth(&s))
            })
            .collect();
        assert_per_trial(&distances, 1e-9, 0, "point-line-line distance to the truth");
    }

    fn random_transform(rng: &mut ChaCha8Rng) -> Mat3 {
        Mat3::from_fn(|r, c| if r == c { 1.0 } else { 0.0 } + rng.random_range(-0.5..0.5))
    }

    #[test]
    fn transform_rule_matches_transformed_cameras_exactly() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for seed in 0..50 {
            let s = scene(400 + seed, 3, 0, 0);
            let (a, b, c) = (
                random_transform(&mut rng),
                random_transform(&mut rng),
                random_transform(&mut rng),
            );
            let p: Vec<Mat34> = s.cameras.iter().map(|p| p / p.norm()).collect();
            let t = trifocal_from_cameras(&p[0], &p[1], &p[2]);
            let expected = trifocal_from_cameras(&(a * p[0]), &(b * p[1]), &(c * p[2]));
            let got = transform_trifocal(&t, &a, &b, &c);
            let err = (got.to_array().iter())
                .zip(expected.to_array().iter())
                .map(|(x, y)| (x - y).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(err < 1e-12 * expected.norm(), "seed {seed}: {err}");
            // Round trip with the inverses restores the tensor, scale included.
            let back = transform_trifocal(
                &got,
                &a.try_inverse().unwrap(),
                &b.try_inverse().unwrap(),
                &c.try_inverse().unwrap(),
            );
            let err = (back.to_array().iter())
                .zip(t.to_array().iter())
                .map(|(x, y)| (x - y).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(err < 1e-10 * t.norm());
        }
    }

    /// Pixels mapped by `x → 1000 x + (−3e4, 5e3)`.
    fn rescale() -> ImageTransform {
        let s = 1000.0;
        ImageTransform::scale_about(s, Vec2::new(30.0, -5.0))
    }

    fn rescale_features(f: &TrifocalFeatures, h: &ImageTransform) -> TrifocalFeatures {
        standardize_features(f, &[*h, *h, *h])
    }

    #[test]
    fn noisy_estimate_does_not_depend_on_pixel_scale() {
        let h = rescale();
        for seed in 0..50 {
            let s = scene(500 + seed, 3, 20, 15);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut f = point_features(&s);
            for t in f.points.iter_mut() {
                for x in t.iter_mut() {
                    *x += Vec2::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
                }
            }
            let lf = line_features(&s);
            for (variant, feats) in [
                f.clone(),
                TrifocalFeatures {
                    lines: lf
                        .lines
                        .iter()
                        .map(|t| t.map(|l| l + Vec3::new(1e-3, -1e-3, 0.2)))
                        .collect(),
                    ..Default::default()
                },
            ]
            .into_iter()
            .enumerate()
            {
                let t = trifocal_linear(&feats).unwrap();
                let t_scaled = trifocal_linear(&rescale_features(&feats, &h)).unwrap();
                let expected = transform_trifocal(&t, &h.t, &h.t, &h.t);
                let d = dist(&t_scaled, &expected);
                assert!(d < 1e-8, "seed {seed} variant {variant}: {d}");
                // And the noise really moved the estimate (the test is not vacuous).
                assert!(dist(&t, &truth(&s)) > 1e-6);
            }
        }
    }

    #[test]
    fn raw_estimate_matches_on_standardized_data_and_weights_act() {
        let s = scene(600, 3, 12, 0);
        let f = point_features(&s);
        let raw = trifocal_linear_raw(&f, None).unwrap();
        assert!(dist(&raw, &truth(&s)) < 1e-6);
        assert!((raw.norm() - 1.0).abs() < 1e-12);
        // Unit weights change nothing; a zero weight removes a feature; bad weights refuse.
        let ones = vec![1.0; 12];
        let w1 = trifocal_linear_raw(&f, Some(&ones)).unwrap();
        assert_eq!(w1, raw);
        let mut few = vec![0.0; 12];
        few[..6].iter_mut().for_each(|w| *w = 1.0);
        assert!(
            trifocal_linear_raw(&f, Some(&few)).is_none(),
            "6 points = 24 rows < 26"
        );
        assert!(trifocal_linear_raw(&f, Some(&ones[..5])).is_none());
        let mut nan = ones.clone();
        nan[0] = f64::NAN;
        assert!(trifocal_linear_raw(&f, Some(&nan)).is_none());
        // Down-weighting a corrupted feature brings the estimate back.
        let mut bad = f.clone();
        bad.points[0][2] += Vec2::new(40.0, -25.0);
        let frames = feature_frames(&bad);
        let std_bad = standardize_features(&bad, &frames);
        let unweighted = trifocal_linear_raw(&std_bad, None).unwrap();
        let mut w = ones.clone();
        w[0] = 0.0;
        let weighted = trifocal_linear_raw(&std_bad, Some(&w)).unwrap();
        let t_std = |t: &Trifocal| {
            transform_trifocal(t, &frames[0].t_inv, &frames[1].t_inv, &frames[2].t_inv)
        };
        assert!(dist(&t_std(&weighted), &truth(&s)) < 1e-9);
        assert!(dist(&t_std(&unweighted), &truth(&s)) > 1e-4);
    }

    #[test]
    fn sign_convention_is_largest_entry_positive() {
        let s = scene(700, 3, 9, 0);
        let t = trifocal_linear(&point_features(&s)).unwrap().to_array();
        let big = t
            .iter()
            .copied()
            .fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
        assert!(big > 0.0);
    }

    #[test]
    fn bad_inputs_are_invalid() {
        let s = scene(800, 3, 8, 0);
        let mut f = point_features(&s);
        f.points[3][1].x = f64::NAN;
        let e = trifocal_linear(&f).unwrap_err();
        assert!(matches!(e, MvgError::InvalidInput { .. }), "{e}");
        assert!(trifocal_linear_raw(&f, None).is_none());
        let mut f = line_features(&scene(801, 3, 0, 14));
        f.lines[0][2] = Vec3::zeros();
        assert!(matches!(
            trifocal_linear(&f).unwrap_err(),
            MvgError::InvalidInput { .. }
        ));
    }

    #[test]
    fn too_few_or_degenerate_features_are_degenerate() {
        let s = scene(900, 3, 7, 12);
        let f = point_features(&s);
        let six = TrifocalFeatures {
            points: f.points[..6].to_vec(),
            ..Default::default()
        };
        let e = trifocal_linear(&six).unwrap_err();
        assert!(
            e.is_degenerate() && e.to_string().contains("add at least 1 point"),
            "{e}"
        );
        assert!(
            trifocal_linear(&line_features(&s))
                .unwrap_err()
                .is_degenerate(),
            "12 lines"
        );
        assert!(trifocal_linear(&TrifocalFeatures::default())
            .unwrap_err()
            .is_degenerate());
        // Seven triples of which two repeat: 28 rows but rank < 26.
        let mut rep = f.clone();
        rep.points[6] = rep.points[0];
        rep.points[5] = rep.points[1];
        let e = trifocal_linear(&rep).unwrap_err();
        assert!(e.is_degenerate() && e.to_string().contains("rank"), "{e}");
        // Many points on one world plane do not determine the tensor.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let planar: Vec<[Vec2; 3]> = (0..30)
            .map(|_| {
                let x = crate::geom::Vec4::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    0.0,
                    1.0,
                );
                [0, 1, 2].map(|v| {
                    let y = s.cameras[v] * x;
                    Vec2::new(y.x / y.z, y.y / y.z)
                })
            })
            .collect();
        let e = trifocal_linear(&TrifocalFeatures {
            points: planar,
            ..Default::default()
        })
        .unwrap_err();
        assert!(e.is_degenerate(), "{e}");
        // Identical points everywhere.
        let same = TrifocalFeatures {
            points: vec![[Vec2::new(3.0, 4.0); 3]; 9],
            ..Default::default()
        };
        assert!(trifocal_linear(&same).unwrap_err().is_degenerate());
    }
}
