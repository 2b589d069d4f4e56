//! Cameras from a quadrifocal tensor: through an epipole, a contraction to the trifocal tensor
//! of views 1–3, the cameras of that tensor, the fourth camera by linear least squares, and
//! alternating least squares on all four.
//!
//! Derivations, in the convention `Q[a][b][c][d] = det[P_1^a; P_2^b; P_3^c; P_4^d]` (`P_v^r`
//! row `r` of `P_v`):
//! - **Epipole `e_1^4`.** Flatten `Q` to the 9×9 matrix with rows `(a, d)` and columns
//!   `(b, c)`. Column `(b, c)` is `P_1 Ω P_4ᵀ` for the antisymmetric form
//!   `Ω(u, v) = det[u; P_2^b; P_3^c; v]`, so the column space is `{P_1 Ω P_4ᵀ : Ω ∈ so(4)}`
//!   (dimension 6). It contains `(P_1 u)(P_4 C_1)ᵀ` for every `u` (take `Ω = u ∧ C_1`), so every
//!   `N` in its 3-dimensional orthogonal complement has `N e_1^4 = 0`: `e_1^4` is the common
//!   right null vector of the three smallest left singular vectors, read as 3×3 matrices.
//! - **Trifocal tensor of views 1, 2, 3 (based in 1).** For a line `l` of view 4 through
//!   `e_1^4` the plane `lᵀ P_4` contains `C_1`, so `lᵀ P_4 = μᵀ P_1` for a line `μ` of view 1 (the
//!   corresponding epipolar line), and
//!   `Σ_d l_d Q[a][b][c][d] = Σ_p μ_p det[P_1^a; P_1^p; P_2^b; P_3^c] = Σ_r [μ]×[a][r] T[r][b][c]`,
//!   with `T` the trifocal tensor of docs/conventions.md. `μ` is the left null vector of that
//!   contraction in its first index; two lines `l, l'` through `e_1^4` give `[μ]× T = s Q(l)` and
//!   `[μ']× T = s' Q(l')`, a homogeneous linear system for `(T, s, s')` whose solution is unique
//!   when `μ ≠ μ'`.
//! - **Cameras.** [`cameras_from_trifocal`] gives `P_1 = [I | 0]`, `P_2`, `P_3` reproducing `T`.
//!   `Q` is linear in each camera, `Q[a][b][c][d] = X_abc · P_4^d` with `X_abc` the cofactor
//!   vector of the three planes `P_1^a, P_2^b, P_3^c`, so `P_4` follows by least squares
//!   (exactly, scale included, for a consistent `Q`). Alternating least squares over the four
//!   cameras then decreases `‖Q − Q(P_1, …, P_4)‖` (Frobenius, in the given coordinates), which
//!   leaves a consistent `Q` unchanged and pulls a noisy one's cameras towards its best fit.
//!
//! As for [`cameras_from_trifocal`], the fit is done in the coordinates `Q` is given in, so for
//! a `Q` estimated from noisy data extract in standardized coordinates
//! ([`cameras_from_quadrifocal_in_frames`]): the Frobenius norm of a pixel tensor weighs its
//! entries very unevenly.

use super::linear::transform_quadrifocal;
use crate::error::{MvgError, Result};
use crate::estimate::orthonormal_complement;
use crate::estimate::pairs::check_tensor;
use crate::estimate::trifocal::cameras_from_trifocal;
use crate::geom::{skew, Mat3, Mat34, Vec3, Vec4};
use crate::linalg::null_vector;
use crate::standardize::ImageTransform;
use crate::tensor::{minor, quadrifocal_from_cameras, Quadrifocal, Trifocal};
use nalgebra::{DMatrix, RowVector4};

fn not_quadrifocal(what: &str) -> MvgError {
    MvgError::degenerate(
        format!("cameras cannot be recovered from the quadrifocal tensor: {what}"),
        "estimate the tensor from four views with distinct centres and points in general position",
    )
}

/// Epipole `e_1^4` (unit, sign arbitrary) from the `(a, d) | (b, c)` flattening.
fn epipole_14(q: &Quadrifocal) -> Result<Vec3> {
    let m = DMatrix::from_fn(9, 9, |r, c| q.get(r / 3, c / 3, c % 3, r % 3));
    let svd = m.svd(true, false);
    let u = svd.u.ok_or_else(|| not_quadrifocal("SVD failed"))?;
    let sv = &svd.singular_values;
    let mut order: Vec<usize> = (0..9).collect();
    order.sort_by(|&i, &j| sv[j].total_cmp(&sv[i]));
    if sv[order[5]].is_nan() || sv[order[5]] <= 1e-10 * sv[order[0]] {
        return Err(not_quadrifocal(
            "the (1,4)|(2,3) flattening has rank below 6",
        ));
    }
    // Rows (k, a) of the stacked complement matrices N_k[a][d] = u[3a + d, k].
    let n = DMatrix::from_fn(9, 3, |r, d| u[(3 * (r % 3) + d, order[6 + r / 3])]);
    let (e, s) = null_vector(&n)?;
    if s[1].is_nan() || s[1] <= 1e-8 * s[0] {
        return Err(not_quadrifocal(
            "the epipole of view 1 in view 4 is not unique",
        ));
    }
    Ok(Vec3::new(e[0], e[1], e[2]))
}

/// `Q(·, ·, ·, l)`: the 27 entries `[a][b][c]` (row-major).
fn contract_last(q: &Quadrifocal, l: &Vec3) -> [f64; 27] {
    std::array::from_fn(|i| (0..3).map(|d| l[d] * q.q[3 * i + d]).sum())
}

/// Left null vector in the first index of a 3×3×3 array: the `μ` with `Σ_a μ_a X[a][·][·] = 0`.
fn first_index_null(x: &[f64; 27]) -> Result<Vec3> {
    let xt = DMatrix::from_fn(9, 3, |r, a| x[9 * a + r]);
    let (v, s) = null_vector(&xt)?;
    if s[1].is_nan() || s[1] <= 1e-8 * s[0] {
        return Err(not_quadrifocal(
            "a contraction with a line through the epipole has rank < 2",
        ));
    }
    Ok(Vec3::new(v[0], v[1], v[2]))
}

/// The trifocal tensor of views 1, 2, 3 (based in view 1), up to scale.
fn trifocal_123(q: &Quadrifocal) -> Result<Trifocal> {
    let e = epipole_14(q)?;
    let ls = orthonormal_complement(&e);
    // Unit contractions, so that the columns of s, s' are commensurate with those of T.
    let contractions = ls.map(|l| {
        let x = contract_last(q, &l);
        let n = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        x.map(|v| v / n)
    });
    let mus = [
        first_index_null(&contractions[0])?,
        first_index_null(&contractions[1])?,
    ];
    // Unknowns: T (27, index 9a + 3b + c), then s, s'. Rows: ([μ]× T)[r][b][c] − s Q(l)[r][b][c].
    let mut m = DMatrix::zeros(54, 29);
    for (k, (mu, x)) in mus.iter().zip(&contractions).enumerate() {
        let s = skew(mu);
        for r in 0..3 {
            for bc in 0..9 {
                let row = 27 * k + 9 * r + bc;
                for a in 0..3 {
                    m[(row, 9 * a + bc)] = s[(r, a)];
                }
                m[(row, 27 + k)] = -x[9 * r + bc];
            }
        }
    }
    let (v, sv) = null_vector(&m)?;
    if sv[27].is_nan() || sv[27] <= 1e-10 * sv[0] {
        return Err(not_quadrifocal(
            "the trifocal tensor of views 1-3 is not determined",
        ));
    }
    let mut t = [0.0; 27];
    t.copy_from_slice(&v.as_slice()[..27]);
    Ok(Trifocal::from_array(&t))
}

/// The cofactor vector `X` with `det[R with row `slot` replaced by Y] = X · Y`, for the
/// other three rows given in order.
fn cofactor(rows: &[RowVector4<f64>; 3], slot: usize) -> Vec4 {
    Vec4::from_fn(|k, _| {
        let mut full = rows.to_vec();
        full.insert(slot, Vec4::ith(k, 1.0).transpose());
        minor([full[0], full[1], full[2], full[3]])
    })
}

/// Index of `Q` for the row `r` of view `slot` and the rows `o` of the other views in order.
fn tensor_index(slot: usize, r: usize, o: [usize; 3]) -> usize {
    let mut idx = o.to_vec();
    idx.insert(slot, r);
    27 * idx[0] + 9 * idx[1] + 3 * idx[2] + idx[3]
}

/// Least-squares camera `slot` given the others: `Q[…r…] = X(others) · P_slot^r`, one 27×4
/// system shared by the three rows. `None` when the system is rank deficient.
fn best_camera(q: &Quadrifocal, cams: &[Mat34; 4], slot: usize) -> Option<Mat34> {
    let others: Vec<usize> = (0..4).filter(|&v| v != slot).collect();
    let mut m = DMatrix::zeros(27, 4);
    let mut rhs = DMatrix::zeros(27, 3);
    for o in 0..27 {
        let rows_idx = [o / 9, (o / 3) % 3, o % 3];
        let rows = [0, 1, 2].map(|k| cams[others[k]].row(rows_idx[k]).into_owned());
        m.row_mut(o).copy_from(&cofactor(&rows, slot).transpose());
        for r in 0..3 {
            rhs[(o, r)] = q.q[tensor_index(slot, r, rows_idx)];
        }
    }
    let svd = m.svd(true, true);
    let sv = &svd.singular_values;
    if sv.min().is_nan() || sv.min() <= 1e-12 * sv.max() {
        return None;
    }
    let sol = svd.solve(&rhs, 0.0).ok()?;
    Some(Mat34::from_fn(|r, c| sol[(c, r)]))
}

/// Squared Frobenius distance between `q` and the tensor of `cams`.
fn misfit(q: &Quadrifocal, cams: &[Mat34; 4]) -> f64 {
    let r = quadrifocal_from_cameras(&cams[0], &cams[1], &cams[2], &cams[3]);
    q.q.iter().zip(&r.q).map(|(a, b)| (a - b).powi(2)).sum()
}

/// Alternating least-squares sweeps over the four cameras (each update is the exact
/// least-squares camera given the others, so the misfit never increases).
const ALS_SWEEPS: usize = 50;

fn alternate(q: &Quadrifocal, cams: &mut [Mat34; 4]) {
    let mut cost = misfit(q, cams);
    for _ in 0..ALS_SWEEPS {
        let before = cost;
        for slot in 0..4 {
            if let Some(p) = best_camera(q, cams, slot) {
                let old = cams[slot];
                cams[slot] = p;
                let c = misfit(q, cams);
                if c <= cost {
                    cost = c;
                } else {
                    cams[slot] = old;
                }
            }
        }
        if before - cost <= 1e-12 * before {
            break;
        }
    }
}

/// Re-gauge so that `P_1 = [I | 0]` (world homography `[[M⁻¹, −M⁻¹ m], [0, 1]]` for
/// `P_1 = [M | m]`), `P_2`, `P_3` of unit Frobenius norm, and `P_4` scaled so the tensor of the
/// cameras matches `q` in least squares.
fn regauge(q: &Quadrifocal, cams: &mut [Mat34; 4]) -> Result<()> {
    let m: Mat3 = cams[0].fixed_view::<3, 3>(0, 0).into_owned();
    if let Some(mi) = m.try_inverse().filter(|mi| (mi.norm() * m.norm()) < 1e12) {
        let mut h = nalgebra::Matrix4::identity();
        h.fixed_view_mut::<3, 3>(0, 0).copy_from(&mi);
        h.fixed_view_mut::<3, 1>(0, 3)
            .copy_from(&(-(mi * cams[0].column(3))));
        for c in cams.iter_mut() {
            *c *= h;
        }
        cams[0].set_column(3, &Vec3::zeros());
        cams[0]
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Mat3::identity());
    }
    for c in cams[1..3].iter_mut() {
        *c /= c.norm();
    }
    let r = quadrifocal_from_cameras(&cams[0], &cams[1], &cams[2], &cams[3]);
    let rr: f64 = r.q.iter().map(|v| v * v).sum();
    let s = r.q.iter().zip(&q.q).map(|(a, b)| a * b).sum::<f64>() / rr;
    if !(s.is_finite() && s != 0.0) {
        return Err(not_quadrifocal(
            "the recovered cameras do not reproduce the tensor",
        ));
    }
    cams[3] *= s;
    Ok(())
}

/// Four cameras consistent with `q` (up to a world homography): `P_1 = [I | 0]` (unless the
/// first centre is at infinity in the recovered frame), `P_2`, `P_3` of unit Frobenius norm,
/// and `P_4` scaled so that `quadrifocal_from_cameras(P_1, …, P_4)` matches `q` in scale.
///
/// Method (module documentation): the epipole `e_1^4` from a flattening of `q`, the trifocal
/// tensor of views 1–3 from two contractions with lines through it, its cameras
/// ([`cameras_from_trifocal`]), `P_4` by linear least squares, then alternating least squares
/// over all four cameras on `‖q − Q(P)‖`. For a consistent tensor the result reproduces `q`
/// exactly (tested to 10⁻⁹); for a noisy one the cameras fit `q` in the Frobenius norm of the
/// coordinates given, which in pixel coordinates is a poor criterion (30–400 px reprojection
/// error at σ = 1 px, against about 1 px in standardized coordinates: see the measurements in
/// [`super::quadrifocal_linear`]'s module) — for a tensor estimated from data use
/// [`cameras_from_quadrifocal_in_frames`]. About 3–10 ms.
///
/// Errors: [`MvgError::InvalidInput`] for a non-finite or zero tensor;
/// [`MvgError::Degenerate`] when a step finds no unique solution (a flattening of rank < 6, no
/// unique epipole, coincident centres, or a tensor far from any quadrifocal tensor).
pub fn cameras_from_quadrifocal(q: &Quadrifocal) -> Result<[Mat34; 4]> {
    check_tensor("q", "quadrifocal tensor", &q.q)?;
    let t = trifocal_123(q)?;
    let [p1, p2, p3] = cameras_from_trifocal(&t)?;
    let mut cams = [p1, p2, p3, Mat34::zeros()];
    cams[3] = best_camera(q, &cams, 3)
        .ok_or_else(|| not_quadrifocal("the fourth camera is not determined"))?;
    alternate(q, &mut cams);
    regauge(q, &mut cams)?;
    Ok(cams)
}

/// [`cameras_from_quadrifocal`] done in standardized coordinates: the recipe for a tensor
/// estimated from noisy data (such as [`super::quadrifocal_linear`]'s).
///
/// `frames` are standardizing transforms `x' = H_v x` of the four views (for example
/// [`crate::standardize::hartley`] of each view's points, as [`super::quadrifocal_linear`]
/// uses). `q` is moved there ([`transform_quadrifocal`]), its cameras extracted (with the
/// alternating least-squares fit done where the entries are commensurate), brought back by
/// `P_v = H_v⁻¹ P_v'` and re-gauged as [`cameras_from_quadrifocal`] does. The module
/// documentation of [`super::quadrifocal_linear`] gives the accuracy measured this way.
///
/// Precondition: finite, invertible frames.
///
/// Errors: those of [`cameras_from_quadrifocal`].
pub fn cameras_from_quadrifocal_in_frames(
    q: &Quadrifocal,
    frames: &[ImageTransform; 4],
) -> Result<[Mat34; 4]> {
    let qs = transform_quadrifocal(q, [&frames[0].t, &frames[1].t, &frames[2].t, &frames[3].t]);
    let c = cameras_from_quadrifocal(&qs)?;
    let mut cams = [0, 1, 2, 3].map(|v| frames[v].unstandardize_camera(&c[v]));
    regauge(q, &mut cams)?;
    Ok(cams)
}

#[cfg(test)]
mod tests {
    use super::super::linear::quadrifocal_linear;
    use super::*;
    use crate::estimate::trifocal::{
        cameras_from_trifocal, cameras_from_trifocal_in_frames, trifocal_algebraic,
        trifocal_linear, TrifocalFeatures,
    };
    use crate::geom::{projective_distance, Vec2};
    use crate::metrics::{ml_estimation_floor, projective_dof, projective_measurements};
    use crate::standardize::hartley;
    use crate::synth::ball::{scene, TestScene};
    use crate::tensor::trifocal_from_cameras;
    use crate::testing::{assert_median_in, assert_per_trial};
    use crate::tracks::Tracks;
    use crate::triangulate::{triangulate_tracks, TriangulateOptions};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn truth(s: &TestScene) -> Quadrifocal {
        let p = &s.cameras;
        quadrifocal_from_cameras(&p[0], &p[1], &p[2], &p[3])
    }

    fn rel(a: &Quadrifocal, b: &Quadrifocal) -> f64 {
        a.q.iter()
            .zip(&b.q)
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            .sqrt()
            / b.norm()
    }

    /// Per-point reprojection RMS `sqrt(E / V)` (px) of the points triangulated from `cams`
    /// (views `0..cams.len()`) from the measurements `x`: against `x` itself (the residual)
    /// and against `clean` (the error).
    fn reprojection_rms(cams: &[Mat34], x: &[Vec<Vec2>], clean: &[Vec<Vec2>]) -> (f64, f64) {
        let n = x[0].len();
        let mut tracks = Tracks::new(cams.len(), n);
        for (v, xv) in x.iter().enumerate().take(cams.len()) {
            for (p, pt) in xv.iter().enumerate() {
                tracks.set(v, p, *pt);
            }
        }
        let pts = triangulate_tracks(cams, &tracks, &TriangulateOptions::default()).unwrap();
        let (mut e, mut f, mut obs) = (0.0, 0.0, 0usize);
        for (p, tp) in pts.iter().enumerate() {
            let tp = tp.as_ref().expect("every track triangulates");
            for (v, cam) in cams.iter().enumerate() {
                let y = cam * tp.x;
                let r = Vec2::new(y.x / y.z, y.y / y.z);
                e += (r - x[v][p]).norm_squared();
                f += (r - clean[v][p]).norm_squared();
                obs += 1;
            }
        }
        ((e / obs as f64).sqrt(), (f / obs as f64).sqrt())
    }

    /// 50 noise-free scenes of 10 points: the cameras of the linear tensor have
    /// `P_1 = [I | …]`, reproduce it (relative error below `10⁻⁹`) and reconstruct the scene
    /// (reprojection below `10⁻⁶` px), and those of the true tensor reproduce it, on each.
    #[test]
    fn noise_free_cameras_reproduce_the_tensor() {
        let mut figures: [Vec<f64>; 3] = Default::default();
        for seed in 3000..3050 {
            let s = scene(seed, 4, 10, 0);
            let x: Vec<Vec<Vec2>> = (0..4)
                .map(|v| (0..10).map(|p| s.project(v, p)).collect())
                .collect();
            let q = quadrifocal_linear([&x[0], &x[1], &x[2], &x[3]]).unwrap();
            let c = cameras_from_quadrifocal(&q).unwrap();
            assert_eq!(c[0].fixed_view::<3, 3>(0, 0).into_owned(), Mat3::identity());
            figures[0].push(rel(
                &quadrifocal_from_cameras(&c[0], &c[1], &c[2], &c[3]),
                &q,
            ));
            figures[1].push(reprojection_rms(&c, &x, &x).0);
            let t = truth(&s);
            let c = cameras_from_quadrifocal(&t).unwrap();
            figures[2].push(rel(
                &quadrifocal_from_cameras(&c[0], &c[1], &c[2], &c[3]),
                &t,
            ));
        }
        assert_per_trial(&figures[0], 1e-9, 0, "reproduction of the linear tensor");
        assert_per_trial(&figures[1], 1e-6, 0, "reprojection (px)");
        assert_per_trial(&figures[2], 1e-9, 0, "reproduction of the true tensor");
    }

    /// 50 scenes: the contraction of the true tensor is the trifocal tensor of views 1–3, and
    /// its epipole `e_1^4` that of the cameras (projective distances below `10⁻⁹` on each).
    #[test]
    fn the_contraction_gives_the_trifocal_tensor_of_views_one_to_three() {
        let mut figures: [Vec<f64>; 2] = Default::default();
        for seed in 3100..3150 {
            let s = scene(seed, 4, 0, 0);
            let t = trifocal_123(&truth(&s)).unwrap();
            let expected = trifocal_from_cameras(&s.cameras[0], &s.cameras[1], &s.cameras[2]);
            figures[0].push(projective_distance(&t.to_array(), &expected.to_array()));
            let e = epipole_14(&truth(&s)).unwrap();
            let expected = crate::tensor::epipole(&s.cameras[0], &s.cameras[3]);
            figures[1].push(projective_distance(e.as_slice(), expected.as_slice()));
        }
        assert_per_trial(&figures[0], 1e-9, 0, "trifocal tensor of views 1-3");
        assert_per_trial(&figures[1], 1e-9, 0, "epipole e_1^4");
    }

    /// Zero and rank-one tensors are refused; on each of 50 scenes, so are a tensor with a NaN
    /// entry (invalid input) and that of coincident centres 1 and 4 (degenerate).
    #[test]
    fn bad_and_degenerate_tensors_are_refused() {
        let zero = Quadrifocal { q: [0.0; 81] };
        assert!(matches!(
            cameras_from_quadrifocal(&zero).unwrap_err(),
            MvgError::InvalidInput { .. }
        ));
        // A rank-one tensor (an outer product) has no epipole structure.
        let v = [0.3, -1.0, 0.7];
        let outer = Quadrifocal {
            q: std::array::from_fn(|i| v[i / 27] * v[(i / 9) % 3] * v[(i / 3) % 3] * v[i % 3]),
        };
        assert!(cameras_from_quadrifocal(&outer)
            .unwrap_err()
            .is_degenerate());
        for seed in 3200..3250 {
            let s = scene(seed, 4, 0, 0);
            let mut q = truth(&s);
            q.q[40] = f64::NAN;
            assert!(matches!(
                cameras_from_quadrifocal(&q).unwrap_err(),
                MvgError::InvalidInput { .. }
            ));
            // Two coincident centres (views 1 and 4).
            let p = &s.cameras;
            let mut p4 = p[0];
            p4.swap_rows(0, 1);
            let q = quadrifocal_from_cameras(&p[0], &p[1], &p[2], &p4);
            let e = cameras_from_quadrifocal(&q).unwrap_err();
            assert!(e.is_degenerate(), "seed {seed}: {e}");
        }
    }

    /// At σ = 1 px, 50 scenes of 6 and of 20 points: the reprojection error (per point, px,
    /// against the noise-free projections) of the points triangulated with the cameras of the
    /// linear quadrifocal tensor extracted in Hartley frames, against the floor of a
    /// maximum-likelihood projective reconstruction `√2 σ √(d/N)`, `d = 11m + 3n − 15`,
    /// `N = 2mn` ([`ml_estimation_floor`]): at most 3 (6 points) and 1.2 (20 points) times it
    /// at the median, and 20 (two scenes of 50 may exceed it) and 1.3 (one may) times it per
    /// scene; extraction from the pixel tensor is worse on each scene and more than 5 times
    /// worse at the median; and (20 points) the cameras of the algebraic trifocal tensor of
    /// views 1–3 are no worse than those of the linear one at the median, and within 10 % of
    /// them on each scene.
    #[test]
    fn quadrifocal_accuracy_against_trifocal_at_one_pixel() {
        for (n, median_bound, trial_bound, allowed) in [(6usize, 3.0, 20.0, 2), (20, 1.2, 1.3, 1)] {
            let floor = 2f64.sqrt()
                * ml_estimation_floor(1.0, projective_dof(4, n), projective_measurements(4 * n));
            let mut figures: [Vec<f64>; 4] = Default::default();
            for seed in 0..50 {
                let s = scene(3300 + seed, 4, n, 0);
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let x: Vec<Vec<Vec2>> = (0..4).map(|v| s.noisy_view(v, 1.0, &mut rng)).collect();
                let clean: Vec<Vec<Vec2>> = (0..4)
                    .map(|v| (0..n).map(|p| s.project(v, p)).collect())
                    .collect();
                let h: Vec<ImageTransform> = x
                    .iter()
                    .map(|v| hartley(v.iter().copied()).unwrap())
                    .collect();
                let q = quadrifocal_linear([&x[0], &x[1], &x[2], &x[3]]).unwrap();
                let c = cameras_from_quadrifocal_in_frames(&q, &[h[0], h[1], h[2], h[3]]).unwrap();
                figures[0].push(reprojection_rms(&c, &x, &clean).1 / floor);
                let c = cameras_from_quadrifocal(&q).unwrap();
                figures[1].push(reprojection_rms(&c, &x, &clean).1 / floor);
                if n >= 7 {
                    let f = TrifocalFeatures {
                        points: (0..n).map(|p| [x[0][p], x[1][p], x[2][p]]).collect(),
                        ..Default::default()
                    };
                    let t = trifocal_linear(&f).unwrap();
                    let c = cameras_from_trifocal_in_frames(&t, &[h[0], h[1], h[2]]).unwrap();
                    figures[2].push(reprojection_rms(&c, &x[..3], &clean[..3]).1);
                    let c = cameras_from_trifocal(&trifocal_algebraic(&f).unwrap()).unwrap();
                    figures[3].push(reprojection_rms(&c, &x[..3], &clean[..3]).1);
                }
            }
            let what = format!("n = {n}: standardized extraction / floor");
            assert_median_in(&figures[0], 0.0, median_bound, &what);
            assert_per_trial(&figures[0], trial_bound, allowed, &what);
            let to_pixel: Vec<f64> = figures[0]
                .iter()
                .zip(&figures[1])
                .map(|(s, p)| s / p)
                .collect();
            let what = format!("n = {n}: standardized / pixel extraction");
            assert_median_in(&to_pixel, 0.0, 0.2, &what);
            assert_per_trial(&to_pixel, 1.0, 0, &what);
            if n >= 20 {
                let ratio: Vec<f64> = figures[3]
                    .iter()
                    .zip(&figures[2])
                    .map(|(a, l)| a / l)
                    .collect();
                let what = "algebraic / linear trifocal extraction";
                assert_median_in(&ratio, 0.0, 1.0, what);
                assert_per_trial(&ratio, 1.1, 0, what);
            }
        }
    }
}
