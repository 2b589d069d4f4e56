//! Epipoles, fundamental matrices and cameras from a trifocal tensor, and Hartley's algebraic
//! estimate of a consistent tensor, all in the conventions of docs/conventions.md.
//!
//! With `P_i = [I | 0]` (centre `C_i = (0, 0, 0, −1)`), `P_j = [A | a]`, `P_k = [B | b]`, the
//! definition `T[a][b][c] = (−1)^a det[P_i without row a; row b of P_j; row c of P_k]` expands
//! (Laplace along the two unit rows of `P_i`) to
//!
//! `T[a] = A_a bᵀ − a (B_a)ᵀ`   (`A_a`, `B_a` the columns `a` of `A`, `B`),
//!
//! and the epipoles are `e_i^j = P_j C_i = −a`, `e_i^k = −b`. Hence:
//! - every slice `T[a]` has `e_i^j` in its column space and `e_i^k` in its row space, so
//!   `e_i^j` is perpendicular to the left null vectors of the three slices and `e_i^k` to their
//!   right null vectors (the common perpendicular of three vectors: an SVD);
//! - for fixed epipoles `T` is *linear* in the 18 entries of `A`, `B`; that map has rank 15
//!   (`A → A + a vᵀ`, `B → B + b vᵀ` leaves `T` unchanged: the choice of the plane at
//!   infinity), and any unit scaling of the epipole columns is absorbed by scaling `A`, `B`, so
//!   a consistent tensor is reproduced exactly, scale included;
//! - `F_ji = [e_i^j]× P_j P_i⁺ = −[a]× A` and `[a]× T[a] b = ‖b‖² [a]× A_a`, so the columns of
//!   `F_ji` are `−[e_i^j]× T[a] e_i^k`; likewise the columns of `F_ki = −[b]× B` are
//!   `[e_i^k]× T[a]ᵀ e_i^j` (both up to positive factors).
//!
//! Extraction works in the coordinates the tensor is given in. For a consistent tensor
//! (from cameras, from exact data, or from [`trifocal_algebraic`]) that is exact in any frame
//! (in pixel coordinates the epipoles are polished by a bounded Levenberg–Marquardt step to
//! remove the rounding errors of the badly scaled slices). For an inconsistent one (a linear
//! estimate from noisy data) the projection onto consistent tensors is a least-squares fit
//! in the given coordinates, and pixel coordinates weigh the entries very unevenly. Measured
//! at σ = 1 px (30 point triples, cameras 4 units from a unit ball, f ≈ 800 px; 100 held-out
//! points transferred from noise-free `x_i`, `x_j` into view `k`; mean over 20 scenes): the
//! linear tensor transfers with 1.37 px, the cameras extracted from it in Hartley coordinates
//! ([`cameras_from_trifocal_in_frames`]) with 1.77 px, extracted from the pixel tensor with
//! 53 px. No frame computed from the tensor alone helped (isotropic balancing about the
//! origin: 30–55 px; whitening its flattenings: thousands of px). For noisy data use
//! [`trifocal_algebraic`] (consistent; 1.29 px on the same scenes) or
//! [`cameras_from_trifocal_in_frames`].

use super::linear::{
    design_matrix, feature_frames, normalized, solve_design, standardize_features,
    transform_trifocal, unit_with_sign, validate_features, Deficiency, TrifocalFeatures,
};
use crate::error::{MvgError, Result};
use crate::estimate::orthonormal_complement;
use crate::estimate::pairs::check_tensor;
use crate::geom::{Mat3, Mat34, Vec3};
use crate::linalg::null_vector;
use crate::optimize::{self, Problem, SolverOptions, Summary};
use crate::standardize::ImageTransform;
use crate::tensor::{trifocal_from_cameras, Trifocal};
use nalgebra::{DMatrix, DVector};

/// The unit vector most nearly perpendicular to all of `vs` (least-squares null vector of the
/// matrix with rows `vs`); `None` when that direction is not unique (the `vs` are parallel).
fn common_perpendicular(vs: &[Vec3]) -> Option<Vec3> {
    let n = DMatrix::from_fn(vs.len().max(3), 3, |r, c| vs.get(r).map_or(0.0, |v| v[c]));
    let (e, sv) = null_vector(&n).ok()?;
    (sv[1] > 1e-8 * sv[0]).then(|| Vec3::new(e[0], e[1], e[2]))
}

/// A slice whose second singular value is below this fraction of its first has rank < 2: its
/// null vectors are ambiguous and it is left out of the epipole estimate.
const SLICE_RANK_TOLERANCE: f64 = 1e-10;

/// Epipoles `(e_i^j, e_i^k)` of a (well-scaled) tensor, unit norm, signs arbitrary: the common
/// perpendiculars of the slices' left and right null vectors.
fn epipoles_raw(t: &Trifocal) -> Result<(Vec3, Vec3)> {
    let scale = t.norm();
    let (mut left, mut right) = (Vec::new(), Vec::new());
    for s in &t.slices {
        let svd = s.svd(true, true);
        let (u, vt) = match (svd.u, svd.v_t) {
            (Some(u), Some(vt)) => (u, vt),
            _ => continue,
        };
        let sv = svd.singular_values;
        let mut order = [0usize, 1, 2];
        order.sort_by(|&p, &q| sv[q].total_cmp(&sv[p]));
        if sv[order[0]].is_nan()
            || sv[order[0]] <= 1e-12 * scale
            || sv[order[1]] <= SLICE_RANK_TOLERANCE * sv[order[0]]
        {
            continue;
        }
        left.push(u.column(order[2]).into_owned());
        right.push(vt.row(order[2]).transpose());
    }
    let none = || {
        MvgError::degenerate(
            "the epipoles cannot be found from the trifocal tensor: its slices are not of rank 2 \
             with a common column and row space (coincident camera centres, or not a trifocal tensor)",
            "estimate the tensor from views with distinct centres and features in general position",
        )
    };
    if left.len() < 2 {
        return Err(none());
    }
    let e_j = common_perpendicular(&left).ok_or_else(none)?;
    let e_k = common_perpendicular(&right).ok_or_else(none)?;
    Ok((e_j, e_k))
}

/// A unit vector with the sign convention of the epipoles: largest-magnitude component positive.
fn signed_unit(v: &Vec3) -> Vec3 {
    let mut a = [v.x, v.y, v.z];
    unit_with_sign(&mut a);
    Vec3::from(a)
}

/// Epipoles `e_i^j` and `e_i^k` (images of centre `i` in views `j` and `k`) from `t`, in the
/// coordinates of `t`.
///
/// `e_i^j` lies in the column space of every slice `T[a] = A_a bᵀ − a B_aᵀ` (module
/// documentation), so it is the common perpendicular of the slices' left null vectors;
/// `e_i^k` likewise of their right null vectors. When `t` is consistent to within `10⁻⁶`
/// (relative misfit of its projection onto the tensors with these epipoles), the pair is then
/// polished by Levenberg–Marquardt ([`crate::optimize`]) on that misfit, over the epipoles
/// and the camera entries jointly, moving each epipole by at most `10⁻⁶` rad, which removes
/// the rounding errors of badly scaled (pixel) slices. Unit norm; sign:
/// largest-magnitude component positive (a tensor fixes no sign of its epipoles: either can be
/// flipped by re-signing the cameras without changing `T`). [`cameras_from_trifocal`] returns
/// cameras whose epipoles `P_j C_i`, `P_k C_i` are exactly these.
///
/// Errors: [`MvgError::InvalidInput`] for a non-finite or zero tensor; [`MvgError::Degenerate`]
/// when fewer than two slices have rank 2 or their null vectors do not fix a unique
/// perpendicular (coincident centres; not a trifocal tensor).
pub fn trifocal_epipoles(t: &Trifocal) -> Result<(Vec3, Vec3)> {
    check_tensor("t", "trifocal tensor", &t.to_array())?;
    let (ej, ek) = epipoles_raw(t)?;
    // A polish stopped by its iteration limit is still no worse than its start: its state is
    // kept whatever the termination.
    let (ej, ek) = match polish(t, ej, ek)? {
        Some((s, _)) => (s.ej, s.ek),
        None => (ej, ek),
    };
    Ok((signed_unit(&ej), signed_unit(&ek)))
}

/// The polish of [`trifocal_epipoles`] from the raw epipoles `ej`, `ek` of `t`: the fit of the
/// consistent tensors to `t / ‖t‖` within [`EPIPOLE_POLISH`] of them, and the search's summary;
/// `None` when their misfit exceeds [`POLISH_MISFIT`] (only a nearly consistent tensor is worth
/// polishing: the bounded move cannot matter for an inconsistent one).
fn polish(t: &Trifocal, ej: Vec3, ek: Vec3) -> Result<Option<(CameraState, Summary)>> {
    let tv = DVector::from_column_slice(&t.to_array()).normalize();
    let range = camera_map_range(&-ej, &-ek)?;
    let y = range.u.transpose() * &tv;
    if (&tv - &range.u * &y).norm() > POLISH_MISFIT {
        return Ok(None);
    }
    let fit = ConsistentFit {
        weights: &DMatrix::identity(27, 27),
        target: tv,
        unit: false,
        start: (ej, ek),
        max_move: EPIPOLE_POLISH,
    };
    let start = CameraState {
        ej,
        ek,
        p: range.entries(&y),
    };
    Ok(Some(optimize::solve(&fit, start, &refine_options())))
}

/// The linear map `(A, B) ↦ T` for fixed fourth columns `a`, `b` of `P_j = [A | a]`,
/// `P_k = [B | b]` (with `P_i = [I | 0]`): `T[a][b][c] = A[b][a] b[c] − a[b] B[c][a]`.
/// Unknowns: `A` row-major in `0..9`, `B` row-major in `9..18`.
fn camera_map(a4: &Vec3, b4: &Vec3) -> DMatrix<f64> {
    let mut e = DMatrix::zeros(27, 18);
    for a in 0..3 {
        for b in 0..3 {
            for c in 0..3 {
                let r = 9 * a + 3 * b + c;
                e[(r, 3 * b + a)] += b4[c];
                e[(r, 9 + 3 * c + a)] -= a4[b];
            }
        }
    }
    e
}

/// Rank of [`camera_map`] for non-zero epipoles.
const CAMERA_MAP_RANK: usize = 15;

/// The range of [`camera_map`]: `(U_r, σ_r, V_r)` for its 15 non-zero singular values.
struct CameraMapRange {
    u: DMatrix<f64>,
    sigma: DVector<f64>,
    v: DMatrix<f64>,
}

/// From the eigenvectors of `EᵀE` (`V_r`, eigenvalues `σ²`) and `U_r = E V_r Σ_r⁻¹`: the
/// singular values of `E` are `√2` (3), `1` (12) and `0` (3) for unit epipoles, so nothing is
/// lost by squaring (the rank cut at `σ² > 10⁻⁸ σ²_max` separates them at any rounding),
/// whereas nalgebra's SVD returns factors that do not reproduce `E` for some epipoles (its
/// repeated singular values).
fn camera_map_range(a4: &Vec3, b4: &Vec3) -> Result<CameraMapRange> {
    let e = camera_map(a4, b4);
    let eig = e.tr_mul(&e).symmetric_eigen();
    let max = eig.eigenvalues.max();
    let keep: Vec<usize> = (0..18)
        .filter(|&i| eig.eigenvalues[i] > 1e-8 * max)
        .collect();
    if keep.len() != CAMERA_MAP_RANK {
        return Err(MvgError::degenerate(
            "the epipoles do not give a proper camera parametrization of the trifocal tensor",
            "use views with distinct centres",
        ));
    }
    let sigma = DVector::from_fn(keep.len(), |i, _| eig.eigenvalues[keep[i]].sqrt());
    let v = eig.eigenvectors.select_columns(&keep);
    let u = (&e * &v) * DMatrix::from_diagonal(&sigma.map(|s| 1.0 / s));
    Ok(CameraMapRange { u, sigma, v })
}

impl CameraMapRange {
    /// The camera entries `(A, B)` (minimum norm) whose tensor is `U_r y`.
    fn entries(&self, y: &DVector<f64>) -> DVector<f64> {
        &self.v * y.component_div(&self.sigma)
    }
}

/// `[I | 0]`, `[A | a4]`, `[B | b4]` from the 18 entries of `A`, `B`.
fn assemble(p: &DVector<f64>, a4: &Vec3, b4: &Vec3) -> [Mat34; 3] {
    let cam = |off: usize, col: &Vec3| {
        let mut m = Mat34::zeros();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Mat3::from_row_slice(&p.as_slice()[off..off + 9]));
        m.set_column(3, col);
        m
    };
    [Mat34::identity(), cam(0, a4), cam(9, b4)]
}

/// Cameras `P_i = [I | 0]`, `P_j`, `P_k` with `trifocal_from_cameras(P_i, P_j, P_k) = t`.
///
/// Method (module documentation): take the epipoles of [`trifocal_epipoles`], fix the fourth
/// columns `−e_i^j`, `−e_i^k`, and solve the linear system `t = f(A, B)` (27 equations,
/// rank 15) in least squares with the minimum-norm `A`, `B`. The result:
/// `P_j = [A | −e_i^j]`, `P_k = [B | −e_i^k]` with unit epipoles, so `P_j C_i = e_i^j` and
/// `P_k C_i = e_i^k` exactly (`C_i = (0, 0, 0, −1)`).
///
/// For a consistent tensor the cameras reproduce `t` exactly, scale included (any scaling of
/// the epipole columns is absorbed by `A`, `B`). For an inconsistent one they give the
/// orthogonal projection of `t`, in the given coordinates, onto the consistent tensors with
/// `t`'s epipoles — frame-dependent, see the module documentation for how much, and prefer
/// [`trifocal_algebraic`] or [`cameras_from_trifocal_in_frames`] for noisy data.
///
/// Errors: [`MvgError::InvalidInput`] for a non-finite or zero tensor; [`MvgError::Degenerate`]
/// when the epipoles cannot be found.
pub fn cameras_from_trifocal(t: &Trifocal) -> Result<[Mat34; 3]> {
    let (ej, ek) = trifocal_epipoles(t)?;
    let (a4, b4) = (-ej, -ek);
    let range = camera_map_range(&a4, &b4)?;
    let y = range.u.transpose() * DVector::from_column_slice(&t.to_array());
    if y.norm().is_nan() || y.norm() <= 1e-12 * t.norm() {
        return Err(MvgError::degenerate(
            "the trifocal tensor has no component of the form given by its epipoles",
            "check that the tensor is (close to) a trifocal tensor",
        ));
    }
    Ok(assemble(&range.entries(&y), &a4, &b4))
}

/// [`cameras_from_trifocal`] done in standardized coordinates: the recipe for a tensor
/// estimated from noisy data.
///
/// `frames` are standardizing transforms `x' = H_v x` of views `i`, `j`, `k` (for example
/// [`crate::standardize::hartley`] of each view's points, as [`super::trifocal_linear`] uses).
/// The tensor is moved there ([`transform_trifocal`]), its cameras extracted, and brought back
/// (`P_v = H_v⁻¹ P_v'`, then the world homography `diag(H_i, 1)` so that `P_i = [I | 0]`), and
/// `P_k` is scaled so that the tensor of the cameras matches `t` in least squares. For a
/// consistent tensor the result equals [`cameras_from_trifocal`]'s up to the choice of world
/// frame; for an inconsistent one the fit is done where the entries are commensurate (see
/// the module documentation for the difference this makes).
///
/// Precondition: finite, invertible frames.
///
/// Errors: those of [`cameras_from_trifocal`].
pub fn cameras_from_trifocal_in_frames(
    t: &Trifocal,
    frames: &[ImageTransform; 3],
) -> Result<[Mat34; 3]> {
    let ts = transform_trifocal(t, &frames[0].t, &frames[1].t, &frames[2].t);
    let c = cameras_from_trifocal(&ts)?;
    let mut h = nalgebra::Matrix4::identity();
    h.fixed_view_mut::<3, 3>(0, 0).copy_from(&frames[0].t);
    let mut cams = [0, 1, 2].map(|v| frames[v].unstandardize_camera(&c[v]) * h);
    cams[0] = Mat34::identity();
    let rec = trifocal_from_cameras(&cams[0], &cams[1], &cams[2]).to_array();
    let given = t.to_array();
    let rr: f64 = rec.iter().map(|v| v * v).sum();
    let s = rec.iter().zip(&given).map(|(x, y)| x * y).sum::<f64>() / rr;
    if !(s.is_finite() && s != 0.0) {
        return Err(MvgError::degenerate(
            "the cameras recovered from the trifocal tensor do not reproduce it",
            "check that the tensor is (close to) a trifocal tensor",
        ));
    }
    cams[2] *= s;
    Ok(cams)
}

/// Iteration limit of an epipole refinement.
const EPIPOLE_ITERATIONS: usize = 30;

/// Largest move of the polish of [`trifocal_epipoles`] (radians): enough to remove the
/// rounding errors of the null vectors of a consistent tensor's badly scaled pixel slices
/// (about `10⁻¹⁰` rad), far too little to let an inconsistent tensor's entries pull the
/// epipoles away (minimizing the misfit in pixel coordinates can move them arbitrarily).
const EPIPOLE_POLISH: f64 = 1e-6;

/// Relative misfit `‖t − projection‖ / ‖t‖` of the raw epipoles above which no polish is tried.
const POLISH_MISFIT: f64 = 1e-6;

/// A consistent tensor in the parametrization of [`camera_map`]: unit epipoles `e_j = e_i^j`,
/// `e_k = e_i^k` and the camera entries `p = (A, B)` of `P_j = [A | −e_j]`, `P_k = [B | −e_k]`
/// (`P_i = [I | 0]`), whose tensor is `t = E(−e_j, −e_k) p`, i.e.
/// `t[a][b][c] = e_j[b] B[c][a] − A[b][a] e_k[c]`.
#[derive(Debug, Clone)]
struct CameraState {
    ej: Vec3,
    ek: Vec3,
    p: DVector<f64>,
}

impl CameraState {
    /// The 27 entries of `t`.
    fn tensor(&self) -> DVector<f64> {
        camera_map(&-self.ej, &-self.ek) * &self.p
    }

    /// `dt/dδ` (27 × 22) for the step `δ = (α_j, α_k, δp)`: `α_j`, `α_k` move the epipoles
    /// along the orthonormal bases `(u₁, u₂)` of their tangent planes
    /// ([`orthonormal_complement`]), `δp` adds to the entries. From the entry formula of
    /// [`CameraState`]: `∂t[a][b][c]/∂α_j,m = u_j,m[b] B[c][a]`,
    /// `∂t[a][b][c]/∂α_k,m = −A[b][a] u_k,m[c]`, `∂t/∂p = E(−e_j, −e_k)`.
    fn jacobian(&self) -> DMatrix<f64> {
        let mut jac = DMatrix::zeros(27, 22);
        jac.columns_mut(4, 18)
            .copy_from(&camera_map(&-self.ej, &-self.ek));
        let (uj, uk) = (
            orthonormal_complement(&self.ej),
            orthonormal_complement(&self.ek),
        );
        for r in 0..27 {
            let (a, b, c) = (r / 9, r / 3 % 3, r % 3);
            let (ab, bc) = (self.p[3 * b + a], self.p[9 + 3 * c + a]);
            for (m, (vj, vk)) in uj.iter().zip(&uk).enumerate() {
                jac[(r, m)] = vj[b] * bc;
                jac[(r, 2 + m)] = -ab * vk[c];
            }
        }
        jac
    }
}

/// The least-squares fit of a consistent tensor to linear measurements `W t ≈ w` as a
/// [`Problem`] over [`CameraState`]s: one group per row `r` with the residual `W_r t − w_r`.
///
/// - With `unit`, the internal constraint `(‖t‖² − 1)/2 = 0` (Jacobian `tᵀ dt/dδ`), restored
///   exactly by the retraction (`p ← p / ‖t‖`): Hartley's algebraic error `min ‖D t‖` over
///   unit consistent `t` (`W = D`, `w = 0`).
/// - The gauge: `(A, B) → (A − e_j vᵀ, B − e_k vᵀ)` changes no entry of `t` (the choice of
///   the plane at infinity), 3 directions `v`.
/// - The retraction moves each epipole in its tangent plane and renormalizes it.
/// - Each epipole stays within the angle `max_move` (as `|sin|`) of its start: a state beyond
///   has infinite cost, so the search rejects the steps that reach it.
struct ConsistentFit<'a> {
    weights: &'a DMatrix<f64>,
    target: DVector<f64>,
    unit: bool,
    start: (Vec3, Vec3),
    max_move: f64,
}

/// The search options of the epipole refinements: at most [`EPIPOLE_ITERATIONS`] iterations,
/// cost and step tolerances `10⁻¹²`.
fn refine_options() -> SolverOptions {
    SolverOptions {
        max_iterations: EPIPOLE_ITERATIONS,
        ..SolverOptions::default()
    }
}

impl Problem for ConsistentFit<'_> {
    type State = CameraState;
    fn dim(&self) -> usize {
        22
    }
    fn groups(&self) -> usize {
        self.weights.nrows()
    }
    fn group_dim(&self) -> usize {
        1
    }
    fn linearize_group(&self, s: &CameraState, r: usize, e: &mut [f64], jac: &mut [f64]) {
        let w = self.weights.row(r);
        e[0] = w.dot(&s.tensor().transpose()) - self.target[r];
        jac.copy_from_slice((w * s.jacobian()).as_slice());
    }
    fn group_cost(&self, s: &CameraState, r: usize) -> f64 {
        let (j, k) = self.start;
        if s.ej.cross(&j).norm().max(s.ek.cross(&k).norm()) > self.max_move {
            return f64::INFINITY;
        }
        (self.weights.row(r).dot(&s.tensor().transpose()) - self.target[r]).powi(2)
    }
    fn constraints(&self, s: &CameraState) -> (Vec<f64>, DMatrix<f64>) {
        if !self.unit {
            return (Vec::new(), DMatrix::zeros(0, 22));
        }
        let t = s.tensor();
        (
            vec![0.5 * (t.norm_squared() - 1.0)],
            DMatrix::from_row_slice(1, 22, s.jacobian().tr_mul(&t).as_slice()),
        )
    }
    fn gauge(&self, s: &CameraState) -> DMatrix<f64> {
        let mut g = DMatrix::zeros(22, 3);
        for v in 0..3 {
            for r in 0..3 {
                g[(4 + 3 * r + v, v)] = -s.ej[r];
                g[(13 + 3 * r + v, v)] = -s.ek[r];
            }
        }
        g
    }
    fn retract(&self, s: &CameraState, d: &[f64]) -> CameraState {
        let (uj, uk) = (orthonormal_complement(&s.ej), orthonormal_complement(&s.ek));
        let mut next = CameraState {
            ej: (s.ej + uj[0] * d[0] + uj[1] * d[1]).normalize(),
            ek: (s.ek + uk[0] * d[2] + uk[1] * d[3]).normalize(),
            p: &s.p + DVector::from_column_slice(&d[4..]),
        };
        if self.unit {
            next.p /= next.tensor().norm();
        }
        next
    }
}

/// Closest consistent tensor by Hartley's algebraic method, in this project's convention.
///
/// 1. Standardize the features as [`super::trifocal_linear`] does and take the linear
///    estimate `t₀` there (design `D`, rows of [`super::trifocal_linear_raw`]).
/// 2. Fix the epipoles `e_i^j`, `e_i^k` of `t₀`. Then every consistent tensor with these
///    epipoles is `t = E p`, `E` the 27×18 map of the camera entries `p = (A, B)` of
///    `P_j = [A | −e_i^j]`, `P_k = [B | −e_i^k]` (`P_i = [I | 0]`), of rank 15.
/// 3. Minimize the algebraic error `‖D t‖` subject to `‖t‖ = 1`, `t ∈ range(E)`: with
///    `E = U Σ Vᵀ` (15 non-zero singular values), `t = U_r y` for the unit null vector `y`
///    of `D U_r`, and `p = V_r Σ_r⁻¹ y`.
/// 4. Hartley's outer iteration, over the epipoles and the camera entries jointly: minimize
///    `‖D E(−e_i^j, −e_i^k) p‖` over unit consistent tensors by Levenberg–Marquardt
///    ([`crate::optimize`], analytic derivatives, at most 30 iterations) from the solution of
///    step 3. For fixed epipoles the minimum over `p` is that of step 3, so this minimizes
///    the algebraic error of step 3 over the epipoles, never worse than those of `t₀`.
/// 5. Return the tensor of the cameras so found, after undoing the standardization on the
///    cameras (`P ← H⁻¹ P`): it is consistent by construction (it comes from cameras).
///
/// Unit Frobenius norm, entry of largest magnitude positive. Measured at σ = 1 px (30 point
/// triples, 100 held-out points transferred from noise-free `x_i`, `x_j` into view `k`, mean
/// over 20 scenes): 1.29 px against 1.37 px for [`super::trifocal_linear`]; with the epipoles
/// of `t₀` kept (no step 4) 1.38 px, which is why the outer iteration is done.
///
/// Errors: [`MvgError::InvalidInput`] for non-finite coordinates or zero lines;
/// [`MvgError::Degenerate`] as for [`super::trifocal_linear`], or when the linear estimate has
/// no proper epipoles; [`MvgError::NotConverged`] (carrying the search's summary) when the
/// refinement of step 4 stops unconverged.
pub fn trifocal_algebraic(features: &TrifocalFeatures) -> Result<Trifocal> {
    let (frames, d, t0) = algebraic_system(features)?;
    let (fit, start) = algebraic_start(&d, &t0)?;
    let (s, _) = optimize::converged(
        optimize::solve(&fit, start, &refine_options()),
        "the epipole refinement of the algebraic trifocal estimate did not converge",
    )?;
    let cams = assemble(&s.p, &-s.ej, &-s.ek);
    let [pi, pj, pk] = [0, 1, 2].map(|v| frames[v].unstandardize_camera(&cams[v]));
    Ok(normalized(&trifocal_from_cameras(&pi, &pj, &pk)))
}

/// Step 1 of [`trifocal_algebraic`]: the standardizing frames, the design `D` there (its
/// triangular factor when it has more than 27 rows: `‖D t‖ = ‖R t‖`, so the iterations cost
/// the same for any number of features) and the linear estimate `t₀`.
fn algebraic_system(
    features: &TrifocalFeatures,
) -> Result<([ImageTransform; 3], DMatrix<f64>, Trifocal)> {
    validate_features(features)?;
    let frames = feature_frames(features);
    let standardized = standardize_features(features, &frames);
    let design = design_matrix(&standardized, None).expect("no weights to check");
    let t0 = Trifocal::from_array(&solve_design(&design).map_err(Deficiency::to_error)?);
    let d = if design.nrows() > 27 {
        design.qr().r()
    } else {
        design
    };
    Ok((frames, d, t0))
}

/// Steps 2–3 of [`trifocal_algebraic`]: the algebraic fit over unit consistent tensors and its
/// start, the epipoles of `t₀` with the best unit `t` for them.
fn algebraic_start<'a>(
    d: &'a DMatrix<f64>,
    t0: &Trifocal,
) -> Result<(ConsistentFit<'a>, CameraState)> {
    let (ej, ek) = epipoles_raw(t0)?;
    let range = camera_map_range(&-ej, &-ek)?;
    let (y, _) = null_vector(&(d * &range.u))?;
    let fit = ConsistentFit {
        weights: d,
        target: DVector::zeros(d.nrows()),
        unit: true,
        start: (ej, ek),
        max_move: f64::INFINITY,
    };
    let start = CameraState {
        ej,
        ek,
        p: range.entries(&y),
    };
    Ok((fit, start))
}

#[cfg(test)]
mod tests {
    use super::super::linear::{transform_trifocal, trifocal_linear};
    use super::*;
    use crate::camera::camera_center;
    use crate::geom::{hom, projective_distance, Vec2};
    use crate::optimize::summary_checks::{
        assert_converged_run, assert_stopped_after_one, not_converged_parts,
    };
    use crate::synth::ball::{scene, TestScene};
    use crate::tensor::{epipole, fundamental_from_cameras};
    use crate::testing::{assert_median_in, assert_per_trial, quantile};
    use crate::triangulate::triangulate_point;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn truth(s: &TestScene) -> Trifocal {
        trifocal_from_cameras(&s.cameras[0], &s.cameras[1], &s.cameras[2])
    }

    fn vdist(a: &Vec3, b: &Vec3) -> f64 {
        projective_distance(a.as_slice(), b.as_slice())
    }

    fn mdist(a: &Mat3, b: &Mat3) -> f64 {
        projective_distance(a.as_slice(), b.as_slice())
    }

    fn rel(a: &Trifocal, b: &Trifocal) -> f64 {
        let (x, y) = (a.to_array(), b.to_array());
        x.iter()
            .zip(&y)
            .map(|(p, q)| (p - q).powi(2))
            .sum::<f64>()
            .sqrt()
            / b.norm()
    }

    /// The figures `f(seed)` of each seed, transposed: one list per figure, one value per seed.
    fn sweep(seeds: std::ops::Range<u64>, f: impl Fn(u64) -> Vec<f64>) -> Vec<Vec<f64>> {
        let rows: Vec<Vec<f64>> = seeds.map(f).collect();
        (0..rows[0].len())
            .map(|k| rows.iter().map(|r| r[k]).collect())
            .collect()
    }

    /// 50 scenes: the epipoles of the true pixel tensor are those of the cameras (unit norm,
    /// largest component positive), and the cameras recovered from it have the true
    /// epipolar geometries, which the true projections satisfy (each below `10⁻⁹`, relative).
    #[test]
    fn epipoles_and_epipolar_geometry_match_the_cameras() {
        let figures = sweep(1000..1050, |seed| {
            let s = scene(seed, 3, 20, 0);
            let p = &s.cameras;
            let (ej, ek) = trifocal_epipoles(&truth(&s)).unwrap();
            assert!((ej.norm() - 1.0).abs() < 1e-12 && (ek.norm() - 1.0).abs() < 1e-12);
            assert!(ej[ej.iamax()] > 0.0 && ek[ek.iamax()] > 0.0);
            let epipoles =
                vdist(&ej, &epipole(&p[0], &p[1])).max(vdist(&ek, &epipole(&p[0], &p[2])));
            let c = cameras_from_trifocal(&truth(&s)).unwrap();
            let (mut fundamental, mut epipolar) = (0.0f64, 0.0f64);
            for v in [1, 2] {
                let f = fundamental_from_cameras(&c[0], &c[v]);
                fundamental = fundamental.max(mdist(&f, &fundamental_from_cameras(&p[0], &p[v])));
                for x in &s.points {
                    let (xi, xv) = (p[0] * x, p[v] * x);
                    let r = xv.dot(&(f * xi)).abs() / (f.norm() * xi.norm() * xv.norm());
                    epipolar = epipolar.max(r);
                }
            }
            vec![epipoles, fundamental, epipolar]
        });
        assert_per_trial(&figures[0], 1e-9, 0, "epipole distance");
        assert_per_trial(&figures[1], 1e-9, 0, "fundamental matrix distance");
        assert_per_trial(&figures[2], 1e-10, 0, "relative epipolar residual");
    }

    /// 50 scenes, the true tensor at a scale far from 1: the recovered cameras have
    /// `P_i = [I | 0]`, reproduce the tensor with its scale (relative error below `10⁻⁹`), have
    /// exactly the epipoles of [`trifocal_epipoles`], and transfer the 20 points from views i
    /// and j into k to within `10⁻⁶` px, on each scene.
    #[test]
    fn cameras_reproduce_the_tensor_with_its_scale() {
        let figures = sweep(1100..1150, |seed| {
            let s = scene(seed, 3, 20, 0);
            let t = Trifocal {
                slices: truth(&s).slices.map(|m| m * -3.7e-4),
            };
            let c = cameras_from_trifocal(&t).unwrap();
            assert_eq!(c[0], Mat34::identity());
            let (ej, ek) = trifocal_epipoles(&t).unwrap();
            let ci = camera_center(&c[0]);
            let epipoles = (c[1] * ci - ej).norm().max((c[2] * ci - ek).norm());
            let transfer = (0..s.points.len())
                .map(|p| {
                    let x = [0, 1, 2].map(|v| hom(&s.project(v, p)));
                    let y = c[2] * triangulate_point(&c[..2], &x[..2]).unwrap().x;
                    (Vec2::new(y.x / y.z, y.y / y.z) - s.project(2, p)).norm()
                })
                .fold(0.0, f64::max);
            let back = trifocal_from_cameras(&c[0], &c[1], &c[2]);
            vec![rel(&back, &t), epipoles, transfer]
        });
        assert_per_trial(&figures[0], 1e-9, 0, "relative reproduction error");
        assert_per_trial(
            &figures[1],
            1e-12,
            0,
            "camera epipoles against trifocal_epipoles",
        );
        assert_per_trial(&figures[2], 1e-6, 0, "transfer error (px)");
    }

    /// 50 scenes, each with a scaling and shift of the image coordinates: the epipoles move
    /// with the images and the cameras reproduce the transformed tensor (each below `10⁻⁹`).
    #[test]
    fn extraction_is_covariant_with_image_coordinates() {
        let figures = sweep(1200..1250, |seed| {
            let t = truth(&scene(seed, 3, 0, 0));
            let h = crate::standardize::ImageTransform::scale_about(
                10f64.powf(seed as f64 % 7.0 - 3.0),
                Vec2::new(30.0, -5.0),
            );
            let ts = transform_trifocal(&t, &h.t, &h.t, &h.t);
            let (ej, ek) = trifocal_epipoles(&t).unwrap();
            let (ejs, eks) = trifocal_epipoles(&ts).unwrap();
            let c = cameras_from_trifocal(&ts).unwrap();
            vec![
                vdist(&ejs, &(h.t * ej)).max(vdist(&eks, &(h.t * ek))),
                rel(&trifocal_from_cameras(&c[0], &c[1], &c[2]), &ts),
            ]
        });
        assert_per_trial(&figures[0], 1e-9, 0, "epipoles of the transformed tensor");
        assert_per_trial(
            &figures[1],
            1e-9,
            0,
            "reproduction of the transformed tensor",
        );
    }

    /// Points `0..FRESH` are held out; `FRESH..` are measured with noise and fitted.
    const FRESH: usize = 100;

    /// Mean transfer error (px) of `t` on the held-out points: noise-free `x_i`, `x_j`
    /// transferred into view `k` against the true `x_k` — the accuracy of the tensor itself.
    pub(crate) fn transfer_error(t: &Trifocal, s: &TestScene) -> f64 {
        let total: f64 = (0..FRESH)
            .map(|p| {
                let y = t
                    .transfer_point(&hom(&s.project(0, p)), &hom(&s.project(1, p)))
                    .unwrap();
                (Vec2::new(y.x / y.z, y.y / y.z) - s.project(2, p)).norm()
            })
            .sum();
        total / FRESH as f64
    }

    /// 30 point triples with Gaussian noise σ = 1 px (plus the held-out points).
    fn noisy_features(seed: u64) -> (TestScene, TrifocalFeatures) {
        let s = scene(1300 + seed, 3, FRESH + 30, 0);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let xs = [0, 1, 2].map(|v| s.noisy_view(v, 1.0, &mut rng));
        let f = TrifocalFeatures {
            points: (FRESH..FRESH + 30)
                .map(|p| [xs[0][p], xs[1][p], xs[2][p]])
                .collect(),
            ..Default::default()
        };
        (s, f)
    }

    /// 30 triples at σ = 1 px, 50 seeds: the algebraic estimate is consistent on every seed,
    /// and the cameras extracted from the linear one leave a misfit above 1e-3; the algebraic estimate's transfer error at held-out points is
    /// at most the linear one's at the median of the paired ratios, at most 1.25 times it on
    /// each seed, and below 10 px (each: two seeds of 50 may miss).
    #[test]
    fn algebraic_estimate_is_consistent_and_no_worse_than_linear() {
        let (mut ratio, mut algebraic, mut linear_consistency) = (vec![], vec![], vec![]);
        for seed in 0..50 {
            let (s, f) = noisy_features(seed);
            let lin = trifocal_linear(&f).unwrap();
            let alg = trifocal_algebraic(&f).unwrap();
            assert!((alg.norm() - 1.0).abs() < 1e-12);
            // Consistent: the cameras extracted from it reproduce it; the linear one does not.
            let c = cameras_from_trifocal(&alg).unwrap();
            let back = trifocal_from_cameras(&c[0], &c[1], &c[2]);
            assert!(rel(&back, &alg) < 1e-9, "seed {seed}: {}", rel(&back, &alg));
            // The linear one is not: in standardized coordinates (where its entries are
            // commensurate) its extracted cameras leave a visible misfit.
            let h = feature_frames(&f);
            let lin_std = transform_trifocal(&lin, &h[0].t, &h[1].t, &h[2].t);
            let c = cameras_from_trifocal(&lin_std).unwrap();
            let back = trifocal_from_cameras(&c[0], &c[1], &c[2]);
            linear_consistency.push(1.0 / rel(&back, &lin_std));
            let (el, ea) = (transfer_error(&lin, &s), transfer_error(&alg, &s));
            ratio.push(ea / el);
            algebraic.push(ea);
        }
        assert_per_trial(
            &linear_consistency,
            1e3,
            2,
            "1 / misfit of the linear tensor",
        );
        assert_median_in(&ratio, 0.0, 1.0, "algebraic / linear transfer error");
        assert_per_trial(&ratio, 1.25, 2, "algebraic / linear transfer error");
        assert_per_trial(&algebraic, 10.0, 2, "algebraic transfer error (px)");
    }

    /// 30 triples at σ = 1 px, 50 seeds: the cameras of the linear tensor extracted in
    /// standardized coordinates reproduce a tensor whose transfer error is below 12 px (two
    /// seeds of 50 may miss); at the median it is within 25 % of the linear tensor's own and
    /// at most a quarter of that of the cameras extracted in pixels, and at the 0.9 quantile
    /// within twice the linear tensor's.
    #[test]
    fn cameras_from_a_standardized_noisy_tensor_degrade_gracefully() {
        let (mut error, mut to_linear, mut to_pixels) = (vec![], vec![], vec![]);
        for seed in 0..50 {
            let (s, f) = noisy_features(seed);
            let lin = trifocal_linear(&f).unwrap();
            let c = cameras_from_trifocal_in_frames(&lin, &feature_frames(&f)).unwrap();
            assert_eq!(c[0], Mat34::identity());
            let back = trifocal_from_cameras(&c[0], &c[1], &c[2]);
            let e = transfer_error(&back, &s);
            let c = cameras_from_trifocal(&lin).unwrap();
            let pix = transfer_error(&trifocal_from_cameras(&c[0], &c[1], &c[2]), &s);
            error.push(e);
            to_linear.push(e / transfer_error(&lin, &s));
            to_pixels.push(e / pix);
        }
        assert_per_trial(
            &error,
            12.0,
            2,
            "transfer error (px), standardized extraction",
        );
        assert_median_in(
            &to_linear,
            0.0,
            1.25,
            "standardized extraction / linear tensor",
        );
        let p90 = quantile(&to_linear, 0.9);
        assert!(
            p90 <= 2.0,
            "standardized extraction / linear tensor: 0.9 quantile {p90}"
        );
        assert_median_in(&to_pixels, 0.0, 0.25, "standardized / pixel extraction");
    }

    /// 50 scenes: the cameras extracted in Hartley frames reproduce a consistent tensor
    /// (relative error below `10⁻⁹` on each).
    #[test]
    fn cameras_in_frames_reproduce_a_consistent_tensor() {
        let errors: Vec<f64> = (1250..1300)
            .map(|seed| {
                let s = scene(seed, 3, 20, 0);
                let t = truth(&s);
                let frames = [0, 1, 2].map(|v| {
                    crate::standardize::hartley((0..20).map(|p| s.project(v, p))).unwrap()
                });
                let c = cameras_from_trifocal_in_frames(&t, &frames).unwrap();
                assert_eq!(c[0], Mat34::identity());
                rel(&trifocal_from_cameras(&c[0], &c[1], &c[2]), &t)
            })
            .collect();
        assert_per_trial(&errors, 1e-9, 0, "reproduction in Hartley frames");
    }

    /// 50 seeds of 30 noisy triples: the algebraic estimate of pixel coordinates scaled and
    /// shifted is the transformed estimate (projective distance below `10⁻⁸` on each).
    #[test]
    fn algebraic_estimate_does_not_depend_on_pixel_scale() {
        let h = crate::standardize::ImageTransform::scale_about(1000.0, Vec2::new(30.0, -5.0));
        let distances: Vec<f64> = (0..50)
            .map(|seed| {
                let (_, f) = noisy_features(seed);
                let scaled = TrifocalFeatures {
                    points: (f.points.iter())
                        .map(|t| t.map(|x| h.apply_point(&x)))
                        .collect(),
                    ..Default::default()
                };
                let t = trifocal_algebraic(&f).unwrap();
                let expected = transform_trifocal(&t, &h.t, &h.t, &h.t);
                let ts = trifocal_algebraic(&scaled).unwrap();
                projective_distance(&ts.to_array(), &expected.to_array())
            })
            .collect();
        assert_per_trial(&distances, 1e-8, 0, "algebraic estimate of scaled pixels");
    }

    /// 50 scenes of 7 points and 13 lines without noise: the algebraic estimate is the true
    /// tensor (projective distance below `10⁻⁹` on each).
    #[test]
    fn noise_free_algebraic_estimate_is_exact() {
        let distances: Vec<f64> = (1400..1450)
            .map(|seed| {
                let s = scene(seed, 3, 7, 13);
                let f = TrifocalFeatures {
                    points: (0..7).map(|p| [0, 1, 2].map(|v| s.project(v, p))).collect(),
                    lines: (0..13)
                        .map(|l| [0, 1, 2].map(|v| s.line_image(v, l)))
                        .collect(),
                    ..Default::default()
                };
                let t = trifocal_algebraic(&f).unwrap();
                projective_distance(&t.to_array(), &truth(&s).to_array())
            })
            .collect();
        assert_per_trial(&distances, 1e-9, 0, "noise-free algebraic estimate");
    }

    /// A zero tensor is invalid input; on each of 50 scenes, so is a tensor with an infinite
    /// entry, and the tensors of coincident centres i, j and of three equal slices are
    /// degenerate.
    #[test]
    fn bad_and_degenerate_tensors_are_refused() {
        let zero = Trifocal {
            slices: [Mat3::zeros(); 3],
        };
        assert!(matches!(
            cameras_from_trifocal(&zero).unwrap_err(),
            MvgError::InvalidInput { .. }
        ));
        for seed in 1500..1550 {
            let s = scene(seed, 3, 0, 0);
            let mut t = truth(&s);
            t.slices[1][(2, 0)] = f64::INFINITY;
            for r in [
                trifocal_epipoles(&t).map(|_| ()),
                cameras_from_trifocal(&t).map(|_| ()),
            ] {
                assert!(matches!(r.unwrap_err(), MvgError::InvalidInput { .. }));
            }
            // Centres i and j coincide: every slice has rank 1 and there is no epipole.
            let pi = s.cameras[0];
            let c = camera_center(&pi);
            let (cx, cy, cz) = (c.x / c.w, c.y / c.w, c.z / c.w);
            let rot = Mat3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
            let mut pj = Mat34::zeros();
            pj.fixed_view_mut::<3, 3>(0, 0).copy_from(&(rot * 800.0));
            pj.set_column(3, &(-(rot * 800.0) * Vec3::new(cx, cy, cz)));
            let t = trifocal_from_cameras(&pi, &pj, &s.cameras[2]);
            for r in [
                trifocal_epipoles(&t).map(|_| ()),
                cameras_from_trifocal(&t).map(|_| ()),
            ] {
                let e = r.unwrap_err();
                assert!(e.is_degenerate(), "seed {seed}: {e}");
            }
            // All slices equal: the left null vectors coincide and fix no epipole.
            let m = truth(&s).slices[0];
            let t = Trifocal { slices: [m, m, m] };
            assert!(cameras_from_trifocal(&t).unwrap_err().is_degenerate());
        }
    }

    /// On each of 50 scenes: six point triples are too few, and a NaN coordinate is invalid.
    #[test]
    fn algebraic_refuses_bad_and_too_few_features() {
        for seed in 1600..1650 {
            let s = scene(seed, 3, 8, 0);
            let mut f = TrifocalFeatures {
                points: (0..6).map(|p| [0, 1, 2].map(|v| s.project(v, p))).collect(),
                ..Default::default()
            };
            assert!(trifocal_algebraic(&f).unwrap_err().is_degenerate());
            f.points.push([0, 1, 2].map(|v| s.project(v, 7)));
            f.points[2][0].y = f64::NAN;
            assert!(matches!(
                trifocal_algebraic(&f).unwrap_err(),
                MvgError::InvalidInput { .. }
            ));
        }
    }

    /// The linear system of [`trifocal_algebraic`] for 30 triples at σ = 1 px.
    fn algebraic_case(seed: u64) -> (DMatrix<f64>, Trifocal) {
        let (_, f) = noisy_features(seed);
        let (_, d, t0) = algebraic_system(&f).unwrap();
        (d, t0)
    }

    /// The consistent fits' Jacobians, gradients, costs and plane-at-infinity gauge against
    /// central differences on 10 seeds: the algebraic fit (unit constraint) at its start, and
    /// the unconstrained fit to the inconsistent linear tensor (standardized coordinates) at
    /// its raw epipoles — both with residuals of the order of the noise.
    #[test]
    fn consistent_fit_derivatives_match_central_differences() {
        use crate::optimize::{check_derivatives, DerivativeTolerances, Tolerance};
        let tol = DerivativeTolerances::all(Tolerance::new(1e-9, 1e-6));
        for seed in 0..10 {
            let (d, t0) = algebraic_case(seed);
            let (fit, start) = algebraic_start(&d, &t0).unwrap();
            let report = check_derivatives(&fit, &start, 1e-6);
            assert_eq!((report.directions, report.groups.len()), (21, 27));
            report.verify(&tol).unwrap();
            let (ej, ek) = epipoles_raw(&t0).unwrap();
            let range = camera_map_range(&-ej, &-ek).unwrap();
            let target = DVector::from_column_slice(&t0.to_array());
            let p = range.entries(&(range.u.transpose() * &target));
            let free = ConsistentFit {
                weights: &DMatrix::identity(27, 27),
                target,
                unit: false,
                start: (ej, ek),
                max_move: f64::INFINITY,
            };
            let report = check_derivatives(&free, &CameraState { ej, ek, p }, 1e-6);
            assert_eq!(report.directions, 22);
            report.verify(&tol).unwrap();
        }
    }

    /// 50 seeds of 30 triples at σ = 1 px: the algebraic refinement converges on each, within
    /// 8 iterations (two seeds of 50 may take more), its summary accounting for the run (costs
    /// `‖D t‖²` of the start and of the result, the 27 rows of the triangular design, 18
    /// degrees of freedom).
    #[test]
    fn algebraic_refinement_reports_convergence() {
        let mut iterations = vec![];
        for seed in 0..50 {
            let (d, t0) = algebraic_case(seed);
            let (fit, start) = algebraic_start(&d, &t0).unwrap();
            let initial = (&d * start.tensor()).norm_squared();
            let (s, summary) = optimize::solve(&fit, start, &refine_options());
            assert_converged_run(&summary);
            iterations.push(summary.iterations as f64);
            assert!((s.tensor().norm() - 1.0).abs() < 1e-12);
            let last = (&d * s.tensor()).norm_squared();
            assert!((summary.initial_cost - initial).abs() <= 1e-12 * initial);
            assert!((summary.final_cost - last).abs() <= 1e-12 * last);
            assert_eq!((summary.groups, summary.model_dof), (27, 18));
        }
        assert_per_trial(
            &iterations,
            8.0,
            2,
            "iterations of the algebraic refinement",
        );
    }

    /// A refinement stopped after one iteration is [`MvgError::NotConverged`] carrying the
    /// summary of that one iteration.
    #[test]
    fn algebraic_refinement_stopped_early_is_not_converged() {
        let (d, t0) = algebraic_case(4);
        let (fit, start) = algebraic_start(&d, &t0).unwrap();
        let (_, full) = optimize::solve(&fit, start.clone(), &refine_options());
        let one = SolverOptions {
            max_iterations: 1,
            ..refine_options()
        };
        let err =
            optimize::converged(optimize::solve(&fit, start, &one), "an epipole pair").unwrap_err();
        let (summary, reason) = not_converged_parts(err);
        assert_eq!(reason, "an epipole pair");
        assert_stopped_after_one(&summary, &full);
    }

    /// Pixel tensors of exact cameras on 50 seeds: every polish is tried and converges, within
    /// its bound, to a misfit at rounding level (`≤ 10⁻¹³` of the tensor) on each.
    #[test]
    fn polish_of_consistent_pixel_tensors_converges() {
        let mut misfit = vec![];
        for seed in 0..50 {
            let t = truth(&scene(1700 + seed, 3, 0, 0));
            let (ej, ek) = epipoles_raw(&t).unwrap();
            let (s, summary) = polish(&t, ej, ek).unwrap().unwrap();
            assert!(summary.termination.converged(), "seed {seed}: {summary:?}");
            assert!(s.ej.cross(&ej).norm() <= EPIPOLE_POLISH);
            assert!(s.ek.cross(&ek).norm() <= EPIPOLE_POLISH);
            misfit.push(summary.final_cost.sqrt());
        }
        assert_per_trial(&misfit, 1e-13, 0, "relative misfit after the polish");
    }
}
