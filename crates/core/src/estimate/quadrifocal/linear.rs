//! Linear estimation of the quadrifocal tensor from point quadruples, and its exact change of
//! image coordinates.
//!
//! `Q[a][b][c][d] = det[row a of P_1; row b of P_2; row c of P_3; row d of P_4]` vanishes when
//! contracted with any four lines through the four images of one world point. Each point
//! gives `2⁴ = 16` such equations with two lines through each image point: the rows `e_r × x`
//! of `[x]×` for the two `r` other than the pivot ([`crate::tensor::pivot_index`]) — for a
//! finite point the lines `x = u` and `y = v`, never the line through the origin.
//!
//! ## Conditioning
//!
//! The tensor has 81 entries but only 29 degrees of freedom; the linear method enforces none
//! of its internal constraints. From 6 points the 96 equations have rank exactly 80 noise-free
//! (tested), so the minimal linear estimate interpolates the data: the noise goes into the 52
//! surplus entries and nothing averages it out. Consistency comes only afterwards, from the
//! cameras ([`super::cameras_from_quadrifocal`] fits four cameras to the tensor).
//!
//! Measured (the procedure of the test `quadrifocal_accuracy_against_trifocal_at_one_pixel`
//! in `estimate::quadrifocal::cameras`, at 20 scenes and 6–50 points): 4 cameras about 4 units from points in the unit ball,
//! f ≈ 800 px, Gaussian noise σ = 1 px; points triangulated ([`crate::triangulate`]) from the
//! recovered cameras and reprojected; per-point RMS in px as *residual* (against the
//! measurements) / *error* (against the noise-free projections), median over 20 scenes.
//! "Floor" is the error of a maximum-likelihood projective reconstruction, `√2 σ √(d/N)`,
//! `d = 11m + 3n − 15`, `N = 2mn`. The quadrifocal cameras come from
//! [`super::cameras_from_quadrifocal_in_frames`] (Hartley frames, its alternating least
//! squares included), the trifocal ones from
//! [`crate::estimate::trifocal::cameras_from_trifocal_in_frames`] applied to
//! [`crate::estimate::trifocal::trifocal_linear`] on views 1–3, and from
//! [`crate::estimate::trifocal::trifocal_algebraic`].
//!
//! | points | 4 views: floor | true cameras | Q linear | Q linear, pixel extraction | 3 views: floor | Q cameras 1–3 | T linear | T algebraic |
//! |---|---|---|---|---|---|---|---|---|
//! | 6  | 1.40 | 1.11/0.81 | 2.41/2.92 | 271 | 1.41 | 1.68/2.07 | — | — |
//! | 7  | 1.34 | 1.06/0.83 | 1.16/1.61 | 279 | 1.36 | 1.03/1.49 | 2.61/2.88 | 0.33/1.33 |
//! | 10 | 1.21 | 1.08/0.80 | 0.82/1.30 | 132 | 1.26 | 0.76/1.30 | 0.97/1.48 | 0.65/1.27 |
//! | 20 | 1.05 | 1.09/0.87 | 0.99/1.08 | 72  | 1.14 | 0.87/1.15 | 1.02/1.29 | 0.84/1.13 |
//! | 50 | 0.95 | 1.11/0.84 | 1.06/0.95 | 32  | 1.06 | 0.96/1.04 | 1.00/1.08 | 0.96/1.06 |
//!
//! Without the alternating least squares (cameras chained from the tensor alone: epipole,
//! trifocal contraction, fourth camera) the errors are 3.82, 2.34, 1.43, 1.17, 1.00 px on
//! 4 views and 3.85, 2.48, 1.50, 1.29, 1.11 px on views 1–3 — the unconstrained linear
//! quadrifocal estimate is then as accurate as the unconstrained linear trifocal one (from 10
//! points on; better at 7), and about 2.7 times the floor at the minimal 6 points. With it,
//! i.e. once four cameras are fitted to the tensor, the quadrifocal route reaches the floor
//! from 20 points, on par with the algebraic trifocal estimate. Extracting the cameras from
//! the tensor in pixel coordinates instead is useless (30–400 px): the pixel tensor's
//! Frobenius norm weighs its entries very unevenly, so always extract in standardized
//! coordinates ([`super::cameras_from_quadrifocal_in_frames`]).

use crate::error::{MvgError, Result};
use crate::estimate::trifocal::unit_with_sign;
use crate::geom::{hom, other_two, Mat3, Vec2, Vec3};
use crate::linalg::null_vector;
use crate::standardize::{hartley, ImageTransform};
use crate::tensor::{pivot_index, Quadrifocal};
use nalgebra::DMatrix;

/// Fewest point quadruples for the linear estimate (`6 · 16 = 96` equations of rank 80).
pub(crate) const MIN_POINTS: usize = 6;

/// Rank of the design that determines the 81 entries up to scale.
const FULL_RANK: usize = 80;

/// Relative size `σ₈₀ / σ₁` below which the design does not determine the tensor.
const RANK_TOLERANCE: f64 = 1e-10;

/// The row `r[27a + 9b + 3c + d] = l₁^a l₂^b l₃^c l₄^d` of `Q(l₁, l₂, l₃, l₄) = 0`: the
/// Kronecker product `l₁ ⊗ l₂ ⊗ l₃ ⊗ l₄`.
fn quadrilinear_row(l: [&Vec3; 4]) -> [f64; 81] {
    let mut r = [0.0; 81];
    r.copy_from_slice(
        l[0].kronecker(l[1])
            .kronecker(l[2])
            .kronecker(l[3])
            .as_slice(),
    );
    r
}

/// The two non-pivot lines `e_r × x` through a point.
fn lines_through(x: &Vec3) -> [Vec3; 2] {
    other_two(pivot_index(x)).map(|r| Vec3::ith(r, 1.0).cross(x))
}

/// The 16 rows of one point quadruple.
fn point_rows(x: [Vec3; 4]) -> impl Iterator<Item = [f64; 81]> {
    let l = x.map(|p| lines_through(&p));
    (0..16).map(move |m| {
        let pick = |v: usize| &l[v][(m >> (3 - v)) & 1];
        quadrilinear_row([pick(0), pick(1), pick(2), pick(3)])
    })
}

/// Linear quadrifocal tensor from `n ≥ 6` point quadruples (`x[v][p]`: point `p` in view `v`,
/// pixels).
///
/// Each view is Hartley-standardized (`x' = H_v x`), the 16 equations per point
/// (module documentation) are stacked into a `16n × 81` design, its unit null vector is the
/// tensor in standardized coordinates, and [`transform_quadrifocal`] with `H_v⁻¹` returns it to
/// pixels exactly. Unit Frobenius norm, sign such that the entry of largest magnitude is
/// positive. No internal constraint is enforced; see the module documentation for the
/// accuracy this gives.
///
/// Errors: [`MvgError::InvalidInput`] when the four slices differ in length or hold a
/// non-finite coordinate; [`MvgError::Degenerate`] for fewer than 6 quadruples, coincident
/// points in a view, or a design of rank below 80 (repeated points, points on one world
/// plane or otherwise special), saying what to add.
pub fn quadrifocal_linear(x: [&[Vec2]; 4]) -> Result<Quadrifocal> {
    let n = x[0].len();
    if x.iter().any(|v| v.len() != n) {
        return Err(MvgError::argument(
            "x",
            format!(
                "the four views hold {}, {}, {}, {} points",
                x[0].len(),
                x[1].len(),
                x[2].len(),
                x[3].len()
            ),
        ));
    }
    if x.iter()
        .any(|v| !v.iter().all(|p| p.x.is_finite() && p.y.is_finite()))
    {
        return Err(MvgError::argument("x", "every coordinate must be finite"));
    }
    if n < MIN_POINTS {
        return Err(MvgError::degenerate(
            format!("{n} point quadruples give {} quadrilinear equations; the quadrifocal tensor needs 80 independent ones (6 points)", 16 * n),
            format!("add at least {} point quadruples", MIN_POINTS - n),
        ));
    }
    let frames: Vec<ImageTransform> = x
        .iter()
        .map(|v| hartley(v.iter().copied()))
        .collect::<Result<_>>()?;
    let rows: Vec<[f64; 81]> = (0..n)
        .flat_map(|p| point_rows([0, 1, 2, 3].map(|v| hom(&frames[v].apply_point(&x[v][p])))))
        .collect();
    let d = DMatrix::from_fn(rows.len(), 81, |r, c| rows[r][c]);
    let (v, sv) = null_vector(&d)?;
    let ratio = sv[FULL_RANK - 1] / sv[0];
    if ratio.is_nan() || ratio <= RANK_TOLERANCE {
        return Err(MvgError::degenerate(
            format!(
                "the point quadruples do not determine the quadrifocal tensor (design rank < 80, \
                 σ80/σ1 = {ratio:.2e}): repeated points or points on one world plane"
            ),
            "add point quadruples of world points in general position",
        ));
    }
    let mut q = [0.0; 81];
    q.copy_from_slice(v.as_slice());
    let inv = [0, 1, 2, 3].map(|v| frames[v].t_inv);
    let mut q = transform_quadrifocal(&Quadrifocal { q }, [&inv[0], &inv[1], &inv[2], &inv[3]]).q;
    unit_with_sign(&mut q);
    Ok(Quadrifocal { q })
}

/// Stride of index `mode` (0 for view 1 … 3 for view 4) in the row-major 81-array.
const STRIDES: [usize; 4] = [27, 9, 3, 1];

/// `Q ×_mode M`: the index of view `mode` replaced by `Σ_r M[r'][r] Q[…r…]`.
pub(crate) fn mode_product(q: &[f64; 81], m: &Mat3, mode: usize) -> [f64; 81] {
    let s = STRIDES[mode];
    let mut out = [0.0; 81];
    for (idx, o) in out.iter_mut().enumerate() {
        let r_out = (idx / s) % 3;
        let base = idx - r_out * s;
        *o = (0..3).map(|r| m[(r_out, r)] * q[base + r * s]).sum();
    }
    out
}

/// Change of image coordinates: the tensor of the cameras `T_1 P_1, …, T_4 P_4`, i.e. for the
/// image coordinates `x_v' = T_v x_v`:
///
/// `Q'[a'][b'][c'][d'] = Σ T_1[a'][a] T_2[b'][b] T_3[c'][c] T_4[d'][d] Q[a][b][c][d]`.
///
/// Every index stands for one camera row, so each transforms with its view's matrix (the
/// indices contract with lines, `l' = T⁻ᵀ l`). Exact, scale included: equal to
/// [`crate::tensor::quadrifocal_from_cameras`] of the transformed cameras. Undo `x' = H x`
/// with `H⁻¹`.
pub fn transform_quadrifocal(q: &Quadrifocal, t: [&Mat3; 4]) -> Quadrifocal {
    let mut out = q.q;
    for (mode, m) in t.iter().enumerate() {
        out = mode_product(&out, m, mode);
    }
    Quadrifocal { q: out }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::{projective_distance, Mat34};
    use crate::synth::ball::{scene, TestScene};
    use crate::tensor::{quadrifocal_from_cameras, quadrifocal_point_residuals};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn truth(s: &TestScene) -> Quadrifocal {
        let p = &s.cameras;
        quadrifocal_from_cameras(&p[0], &p[1], &p[2], &p[3])
    }

    fn views(s: &TestScene) -> [Vec<Vec2>; 4] {
        [0, 1, 2, 3].map(|v| (0..s.points.len()).map(|p| s.project(v, p)).collect())
    }

    fn as_slices(x: &[Vec<Vec2>; 4]) -> [&[Vec2]; 4] {
        [&x[0][..], &x[1][..], &x[2][..], &x[3][..]]
    }

    /// The distance between the estimate from `x` mapped by a pixel rescaling and the estimate
    /// from `x` carried through the same rescaling by the transform rule.
    fn pixel_scale_change(x: &[Vec<Vec2>; 4], q: &Quadrifocal) -> f64 {
        let h = ImageTransform::scale_about(1000.0, Vec2::new(30.0, -5.0));
        let xs = x
            .clone()
            .map(|v| v.iter().map(|p| h.apply_point(p)).collect::<Vec<_>>());
        let qs = quadrifocal_linear(as_slices(&xs)).unwrap();
        let expected = transform_quadrifocal(q, [&h.t, &h.t, &h.t, &h.t]);
        projective_distance(&qs.q, &expected.q)
    }

    #[test]
    fn six_points_recover_the_tensor_exactly() {
        for seed in 0..50 {
            let s = scene(2000 + seed, 4, 6, 0);
            let x = views(&s);
            let q = quadrifocal_linear(as_slices(&x)).unwrap();
            let d = projective_distance(&q.q, &truth(&s).q);
            assert!(d < 1e-9, "seed {seed}: {d}");
            assert!((q.norm() - 1.0).abs() < 1e-12);
            for p in 0..6 {
                let xs = [0, 1, 2, 3].map(|v| hom(&x[v][p]));
                let r = quadrifocal_point_residuals(&q, [&xs[0], &xs[1], &xs[2], &xs[3]]);
                let scale: f64 = xs.iter().map(|x| x.norm()).product();
                assert!(r.iter().all(|v| v.abs() < 1e-9 * scale));
            }
        }
    }

    #[test]
    fn more_points_and_pixel_scale_do_not_change_the_exact_tensor() {
        for seed in 0..50 {
            let s = scene(2100 + seed, 4, 25, 0);
            let x = views(&s);
            let q = quadrifocal_linear(as_slices(&x)).unwrap();
            let d = projective_distance(&q.q, &truth(&s).q);
            assert!(d < 1e-9, "seed {seed}: {d}");
            let d = pixel_scale_change(&x, &q);
            assert!(d < 1e-8, "seed {seed}: {d}");
        }
    }

    #[test]
    fn noisy_estimate_does_not_depend_on_pixel_scale() {
        for seed in 0..50 {
            let s = scene(2150 + seed, 4, 12, 0);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let x = [0, 1, 2, 3].map(|v| s.noisy_view(v, 1.0, &mut rng));
            let q = quadrifocal_linear(as_slices(&x)).unwrap();
            assert!(projective_distance(&q.q, &truth(&s).q) > 1e-6);
            let d = pixel_scale_change(&x, &q);
            assert!(d < 1e-8, "seed {seed}: {d}");
        }
    }

    #[test]
    fn transform_rule_matches_transformed_cameras_exactly() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let s = scene(2200, 4, 0, 0);
        let p: Vec<Mat34> = s.cameras.iter().map(|p| p / p.norm()).collect();
        let t: [Mat3; 4] = std::array::from_fn(|_| {
            Mat3::from_fn(|r, c| f64::from(u8::from(r == c)) + rng.random_range(-0.5..0.5))
        });
        let q = quadrifocal_from_cameras(&p[0], &p[1], &p[2], &p[3]);
        let expected = quadrifocal_from_cameras(
            &(t[0] * p[0]),
            &(t[1] * p[1]),
            &(t[2] * p[2]),
            &(t[3] * p[3]),
        );
        let got = transform_quadrifocal(&q, [&t[0], &t[1], &t[2], &t[3]]);
        let err: f64 = got
            .q
            .iter()
            .zip(&expected.q)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(err < 1e-12 * expected.norm(), "{err}");
    }

    #[test]
    fn the_design_of_six_points_has_rank_eighty() {
        let s = scene(2300, 4, 6, 0);
        let x = views(&s);
        let frames: Vec<ImageTransform> = x
            .iter()
            .map(|v| hartley(v.iter().copied()).unwrap())
            .collect();
        let rows: Vec<[f64; 81]> = (0..6)
            .flat_map(|p| point_rows([0, 1, 2, 3].map(|v| hom(&frames[v].apply_point(&x[v][p])))))
            .collect();
        let d = DMatrix::from_fn(rows.len(), 81, |r, c| rows[r][c]);
        let sv = null_vector(&d).unwrap().1;
        assert!(sv[79] > 1e-6 * sv[0], "σ80/σ1 = {}", sv[79] / sv[0]);
        assert!(sv[80] < 1e-12 * sv[0], "σ81/σ1 = {}", sv[80] / sv[0]);
    }

    #[test]
    fn bad_inputs_and_degenerate_data_are_refused() {
        let s = scene(2400, 4, 8, 0);
        let x = views(&s);
        let e = quadrifocal_linear([&x[0], &x[1], &x[2], &x[3][..7]]).unwrap_err();
        assert!(matches!(e, MvgError::InvalidInput { .. }), "{e}");
        let mut bad = x.clone();
        bad[2][4].y = f64::NAN;
        let e = quadrifocal_linear(as_slices(&bad)).unwrap_err();
        assert!(matches!(e, MvgError::InvalidInput { .. }), "{e}");
        let five = x.clone().map(|v| v[..5].to_vec());
        let e = quadrifocal_linear(as_slices(&five)).unwrap_err();
        assert!(
            e.is_degenerate() && e.to_string().contains("add at least 1"),
            "{e}"
        );
        // Six quadruples, one repeated: rank < 80.
        let mut rep = x.clone().map(|v| v[..6].to_vec());
        for v in rep.iter_mut() {
            v[5] = v[0];
        }
        let e = quadrifocal_linear(as_slices(&rep)).unwrap_err();
        assert!(e.is_degenerate() && e.to_string().contains("rank"), "{e}");
        let same = vec![Vec2::new(1.0, 2.0); 8];
        assert!(quadrifocal_linear([&same, &same, &same, &same])
            .unwrap_err()
            .is_degenerate());
    }
}
