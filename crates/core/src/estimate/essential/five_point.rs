//! Minimal relative pose: every essential matrix through five calibrated correspondences.
//!
//! The five epipolar equations `x̂_jᵀ E x̂_i = 0` leave a 4-dimensional space of matrices,
//! `E = x X + y Y + z Z + W` (an orthonormal basis of the null space of the 5×9 design). The
//! essential constraints — `det E = 0` and the nine entries of `2 E Eᵀ E − tr(E Eᵀ) E = 0` —
//! are ten cubics in `(x, y, z)` over the 20 monomials of degree ≤ 3. Ordering the monomials
//! graded-reverse-lexicographically with the ten cubics first, Gauss–Jordan elimination of the
//! 10×20 coefficient matrix expresses every cubic in the basis
//! `B = (x², xy, y², xz, yz, z², x, y, z, 1)` of the quotient ring (generically the ten cubics'
//! coefficient block is invertible). Multiplication by `x` maps `B` into cubics and elements of
//! `B`, which gives the 10×10 action matrix `M` with `M b(s) = x(s) b(s)` at every solution
//! `s`: its eigenvalues are the `x` of the (up to ten, complex included) solutions and its
//! eigenvectors are `b(s)`, from which `y = b₈ / b₁₀`, `z = b₉ / b₁₀`. The eigenvalues come from
//! the real Schur form (Hessenberg reduction and Francis double-shift QR); for each real one the eigenvector follows from a 6×5 linear
//! system that uses the structure of `b`, and the root `(x, y, z)` is then polished by
//! Gauss–Newton on the ten cubics, which brings the constraint residuals to rounding level.
//!
//! Everything is on the stack: the only allocation is the caller's output vector.

use super::eight_point::unit_essential;
use crate::error::{MvgError, Result};
use crate::estimate::fundamental::eight_point::epipolar_row;
use crate::geom::{projective_distance, Mat3, Vec2};
use nalgebra::{Matrix3, SMatrix, SVector, Schur, Vector3};
use std::ops::Range;

/// Monomials of degree ≤ 3 in three variables.
const N_MONO: usize = 20;
/// The number of constraints, of cubic monomials, of basis monomials and of complex solutions.
const N_SOL: usize = 10;

/// A polynomial of degree ≤ 3 in `(x, y, z)`: coefficients on [`MONOMIALS`].
type Poly = [f64; N_MONO];

/// Exponents of `(x, y, z)`: the cubics in graded reverse lexicographic order, then the
/// quotient basis `B = (x², xy, y², xz, yz, z², x, y, z, 1)`.
const MONOMIALS: [[u8; 3]; N_MONO] = [
    [3, 0, 0],
    [2, 1, 0],
    [1, 2, 0],
    [0, 3, 0],
    [2, 0, 1],
    [1, 1, 1],
    [0, 2, 1],
    [1, 0, 2],
    [0, 1, 2],
    [0, 0, 3],
    [2, 0, 0],
    [1, 1, 0],
    [0, 2, 0],
    [1, 0, 1],
    [0, 1, 1],
    [0, 0, 2],
    [1, 0, 0],
    [0, 1, 0],
    [0, 0, 1],
    [0, 0, 0],
];

/// Where the monomials of degree ≤ 1 and ≤ 2 sit in [`MONOMIALS`].
const LINEAR: Range<usize> = 16..20;
const QUADRATIC: Range<usize> = 10..20;

/// Position in [`MONOMIALS`] of the basis monomials `x`, `y`, `z`, `1`.
const MONO_X: usize = 16;

const fn monomial_index(e: [u8; 3]) -> u8 {
    let mut i = 0;
    while i < N_MONO {
        let m = MONOMIALS[i];
        if m[0] == e[0] && m[1] == e[1] && m[2] == e[2] {
            return i as u8;
        }
        i += 1;
    }
    u8::MAX
}

/// `PRODUCT[a][b]`: the index of monomial `a` times monomial `b` (`u8::MAX` above degree 3).
const PRODUCT: [[u8; N_MONO]; N_MONO] = {
    let mut t = [[u8::MAX; N_MONO]; N_MONO];
    let mut a = 0;
    while a < N_MONO {
        let mut b = 0;
        while b < N_MONO {
            let (p, q) = (MONOMIALS[a], MONOMIALS[b]);
            let e = [p[0] + q[0], p[1] + q[1], p[2] + q[2]];
            if e[0] + e[1] + e[2] <= 3 {
                t[a][b] = monomial_index(e);
            }
            b += 1;
        }
        a += 1;
    }
    t
};

/// The rows of the action matrix of `x` that come from the eliminated cubics: `(b, r)` with
/// `b` a position in the basis `B` and `r` the cubic `x·B_b`, an index into [`MONOMIALS`] that is
/// also the row of the reduced template with that pivot.
const ACTION_CUBIC: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (3, 4), (4, 5), (5, 7)];
/// The rows where `x·b` is itself a basis element: `(b, x·b)`, both basis positions.
const ACTION_SHIFT: [(usize, usize); 4] = [(6, 0), (7, 1), (8, 3), (9, 6)];

/// Smallest `|R_kk|` of the QR factorization of the (row-normalized) 5×9 design accepted as
/// full rank.
const DESIGN_RANK_TOLERANCE: f64 = 1e-9;
/// Smallest Gauss–Jordan pivot of the (row-normalized) 10×20 system accepted.
const PIVOT_TOLERANCE: f64 = 1e-12;
/// Eigenvalues with `|Im λ| ≤ IMAG_TOLERANCE · (1 + |Re λ|)` count as real (their real part is
/// used): a double real root
/// splits into a complex pair of size √ε under rounding.
const IMAG_TOLERANCE: f64 = 1e-7;
/// Two solutions closer than this (projective distance) are reported once.
const DUPLICATE_TOLERANCE: f64 = 1e-10;
/// Gauss–Newton steps on each root (quadratic convergence: the second one is mostly a check).
const POLISH_STEPS: usize = 2;

/// Why the solver produced no solutions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Failure {
    /// Fewer than five independent epipolar equations.
    RankDeficientDesign,
    /// The cubic block of the elimination template is singular: a positive-dimensional
    /// solution set, as for pure rotation.
    SingularTemplate,
    /// Non-finite intermediate values or a non-converging eigenvalue iteration.
    Numerical,
}

/// `acc += s · p · q`, with `p` and `q` supported on the monomial ranges `pr`, `qr` whose
/// products must have degree ≤ 3.
fn mul_acc(acc: &mut Poly, s: f64, p: &Poly, pr: Range<usize>, q: &Poly, qr: Range<usize>) {
    for a in pr {
        let pa = s * p[a];
        if pa == 0.0 {
            continue;
        }
        for b in qr.clone() {
            acc[PRODUCT[a][b] as usize] += pa * q[b];
        }
    }
}

/// Orthonormal basis `(X, Y, Z, W)` (row-major 9-vectors) of the null space of the 5×9
/// epipolar design, by Householder QR of its transpose; `None` if the design has rank < 5.
fn epipolar_null_space(xi: &[Vec2], xj: &[Vec2]) -> Option<[[f64; 9]; 4]> {
    // cols[c] is column c of Aᵀ, i.e. row c of the design, normalized (this leaves the null
    // space unchanged and makes the rank test scale-free).
    let mut cols = [[0.0f64; 9]; 5];
    for (c, col) in cols.iter_mut().enumerate() {
        let row = epipolar_row(&xi[c], &xj[c]);
        let n = row.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(n > 0.0 && n.is_finite()) {
            return None;
        }
        *col = row.map(|v| v / n);
    }
    // Householder vectors u_c (unit, supported on c..9): H_c = I − 2 u_c u_cᵀ.
    let mut us = [[0.0f64; 9]; 5];
    for c in 0..5 {
        let norm = cols[c][c..].iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm <= DESIGN_RANK_TOLERANCE {
            return None;
        }
        let alpha = if cols[c][c] > 0.0 { -norm } else { norm };
        let mut u = [0.0f64; 9];
        u[c..].copy_from_slice(&cols[c][c..]);
        u[c] -= alpha;
        let un = u.iter().map(|v| v * v).sum::<f64>().sqrt();
        if un <= 0.0 {
            return None;
        }
        u.iter_mut().for_each(|v| *v /= un);
        for col in cols.iter_mut().skip(c + 1) {
            reflect(&u, col);
        }
        us[c] = u;
    }
    // Q = H_0 ⋯ H_4; its last four columns Q e_k (k = 5..8) span the null space of the design.
    let mut basis = [[0.0f64; 9]; 4];
    for (k, b) in basis.iter_mut().enumerate() {
        b[5 + k] = 1.0;
        for u in us.iter().rev() {
            reflect(u, b);
        }
    }
    Some(basis)
}

/// `v ← (I − 2 u uᵀ) v`.
fn reflect(u: &[f64; 9], v: &mut [f64; 9]) {
    let d = 2.0 * u.iter().zip(v.iter()).map(|(a, b)| a * b).sum::<f64>();
    v.iter_mut().zip(u).for_each(|(vi, ui)| *vi -= d * ui);
}

/// The ten cubic constraints on `E = x X + y Y + z Z + W`: `det E` (row 0) and the entries of
/// `2 E Eᵀ E − tr(E Eᵀ) E` (rows `1 + 3a + b`), each row scaled to unit norm.
fn cubic_constraints(basis: &[[f64; 9]; 4]) -> Option<[Poly; N_SOL]> {
    let mut e = [[0.0f64; N_MONO]; 9];
    for (k, entry) in e.iter_mut().enumerate() {
        for (v, b) in basis.iter().enumerate() {
            entry[MONO_X + v] = b[k];
        }
    }
    let at = |r: usize, c: usize| &e[3 * r + c];
    let mut rows = [[0.0f64; N_MONO]; N_SOL];
    // det E along the first row, with cyclic cofactors e_{1,c+1} e_{2,c+2} − e_{1,c+2} e_{2,c+1}.
    for c in 0..3 {
        let (c1, c2) = ((c + 1) % 3, (c + 2) % 3);
        let mut cofactor = [0.0f64; N_MONO];
        mul_acc(&mut cofactor, 1.0, at(1, c1), LINEAR, at(2, c2), LINEAR);
        mul_acc(&mut cofactor, -1.0, at(1, c2), LINEAR, at(2, c1), LINEAR);
        mul_acc(&mut rows[0], 1.0, at(0, c), LINEAR, &cofactor, QUADRATIC);
    }
    let eet: [[Poly; 3]; 3] = std::array::from_fn(|a| {
        std::array::from_fn(|b| {
            let mut p = [0.0f64; N_MONO];
            for k in 0..3 {
                mul_acc(&mut p, 1.0, at(a, k), LINEAR, at(b, k), LINEAR);
            }
            p
        })
    });
    let mut trace = [0.0f64; N_MONO];
    for (a, row) in eet.iter().enumerate() {
        for m in QUADRATIC {
            trace[m] += row[a][m];
        }
    }
    for a in 0..3 {
        for b in 0..3 {
            let row = &mut rows[1 + 3 * a + b];
            for (k, eet_ak) in eet[a].iter().enumerate() {
                mul_acc(row, 2.0, eet_ak, QUADRATIC, at(k, b), LINEAR);
            }
            mul_acc(row, -1.0, &trace, QUADRATIC, at(a, b), LINEAR);
        }
    }
    for row in rows.iter_mut() {
        let n = row.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(n > 0.0 && n.is_finite()) {
            return None;
        }
        row.iter_mut().for_each(|v| *v /= n);
    }
    Some(rows)
}

/// Gauss–Jordan elimination (partial pivoting) of the ten cubic columns: afterwards row `i`
/// reads `m_i + Σ_k c[i][10 + k] B_k = 0`. `false` if a pivot is (numerically) zero.
fn eliminate_cubics(c: &mut [Poly; N_SOL]) -> bool {
    for col in 0..N_SOL {
        let mut p = col;
        for r in col + 1..N_SOL {
            if c[r][col].abs() > c[p][col].abs() {
                p = r;
            }
        }
        if c[p][col].is_nan() || c[p][col].abs() <= PIVOT_TOLERANCE {
            return false;
        }
        c.swap(col, p);
        let inv = 1.0 / c[col][col];
        c[col][col..].iter_mut().for_each(|v| *v *= inv);
        let pivot = c[col];
        for (r, row) in c.iter_mut().enumerate() {
            let f = row[col];
            if r != col && f != 0.0 {
                for m in col..N_MONO {
                    row[m] -= f * pivot[m];
                }
            }
        }
    }
    true
}

/// The action matrix of multiplication by `x` on the basis `B`, from the reduced template.
fn action_matrix(c: &[Poly; N_SOL]) -> Square {
    let mut m = [[0.0f64; N_SOL]; N_SOL];
    for &(b, cubic) in &ACTION_CUBIC {
        for k in 0..N_SOL {
            m[b][k] = -c[cubic][N_SOL + k];
        }
    }
    for &(b, target) in &ACTION_SHIFT {
        m[b][target] = 1.0;
    }
    m
}

/// A dense 10×10 matrix, row-major (`a[row][col]`).
type Square = [[f64; N_SOL]; N_SOL];

/// Iteration cap of the Schur decomposition of the action matrix: it converges in a few
/// sweeps per eigenvalue, and the cap turns a pathological input into `None`.
const SCHUR_MAX_ITERATIONS: usize = 300;

/// All eigenvalues `(re, im)` of a 10×10 matrix, from its real Schur form (Hessenberg
/// reduction and Francis double-shift QR). `None` if the input is not finite or the iteration
/// does not converge.
///
/// Francis' shifts stall when eigenvalues of equal modulus sit symmetrically about the
/// origin (the cyclic shift, whose spectrum is the roots of unity, is the classic case). The
/// spectrum of `M + sI` is that of `M` moved by `s`, which separates the moduli, so a stalled
/// decomposition is retried once on the shifted matrix with `s` a fixed irrational fraction of
/// `M`'s largest entry.
fn eigenvalues_10(a: &Square) -> Option<[(f64, f64); N_SOL]> {
    let m = SMatrix::<f64, N_SOL, N_SOL>::from_fn(|r, c| a[r][c]);
    if !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    let schur = |shift: f64| {
        let shifted = m + SMatrix::<f64, N_SOL, N_SOL>::identity() * shift;
        let eig =
            Schur::try_new(shifted, f64::EPSILON, SCHUR_MAX_ITERATIONS)?.complex_eigenvalues();
        Some(std::array::from_fn(|k| (eig[k].re - shift, eig[k].im)))
    };
    schur(0.0).or_else(|| schur(std::f64::consts::FRAC_1_SQRT_2 * m.amax()))
}

/// `(y, z)` of the solution whose `x` is the eigenvalue `lambda` of the action matrix `m`.
///
/// The eigenvector is `b = (x², xy, y², xz, yz, z², x, y, z, 1)`. Normalizing `b₁₀ = 1`, the
/// four shift rows of `(M − λ) b = 0` say exactly `b₇ = λ`, `b₁ = λ²`, `b₂ = λ b₈`,
/// `b₄ = λ b₉`, so `b` is affine in `u = (y², yz, z², y, z)`, and the six remaining rows are a
/// 6×5 linear system in `u`, solved in least squares (Householder QR). `None` if that system
/// is rank deficient — an eigenvector without its `1` component, a solution at infinity.
fn root_from_eigenvalue(m: &Square, lambda: f64) -> Option<(f64, f64)> {
    let mr = |r: usize, k: usize| m[r][k] - if k == r { lambda } else { 0.0 };
    let a = SMatrix::<f64, 6, 5>::from_fn(|r, c| match c {
        0 => mr(r, 2),
        1 => mr(r, 4),
        2 => mr(r, 5),
        3 => mr(r, 7) + lambda * mr(r, 1),
        _ => mr(r, 8) + lambda * mr(r, 3),
    });
    let rhs = SVector::<f64, 6>::from_fn(|r, _| {
        -(lambda * lambda * mr(r, 0) + lambda * mr(r, 6) + mr(r, 9))
    });
    let scale = a.amax();
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    let qr = a.qr();
    let r = qr.r();
    if r.diagonal()
        .iter()
        .any(|d| d.is_nan() || d.abs() <= 1e-13 * scale)
    {
        return None;
    }
    let u = r.solve_upper_triangular(&(qr.q().transpose() * rhs))?;
    (u[3].is_finite() && u[4].is_finite()).then_some((u[3], u[4]))
}

/// `DERIVATIVE[d][m] = (n, k)`: `∂ monomial_m / ∂ variable_d = n · monomial_k` (`n = 0` when
/// the variable does not occur; `k` then is 0 and unused).
const DERIVATIVE: [[(u8, u8); N_MONO]; 3] = {
    let mut t = [[(0u8, 0u8); N_MONO]; 3];
    let mut d = 0;
    while d < 3 {
        let mut m = 0;
        while m < N_MONO {
            let mut e = MONOMIALS[m];
            if e[d] > 0 {
                let n = e[d];
                e[d] -= 1;
                t[d][m] = (n, monomial_index(e));
            }
            m += 1;
        }
        d += 1;
    }
    t
};

/// The ten cubics and their partial derivatives (quadrics), both stored by monomial:
/// `value[m][i]` is the coefficient of monomial `m` in constraint `i`, `partial[d][m][i]` that
/// of monomial `m` in `∂ constraint_i / ∂ variable_d`. This layout makes each evaluation a sum
/// of short vectors.
struct CubicSystem {
    value: [[f64; N_SOL]; N_MONO],
    partial: [[[f64; N_SOL]; N_MONO]; 3],
}

impl CubicSystem {
    fn new(c: &[Poly; N_SOL]) -> Self {
        let value: [[f64; N_SOL]; N_MONO] =
            std::array::from_fn(|m| std::array::from_fn(|i| c[i][m]));
        let mut partial = [[[0.0; N_SOL]; N_MONO]; 3];
        for (d, table) in DERIVATIVE.iter().enumerate() {
            for (m, &(n, k)) in table.iter().enumerate() {
                if n > 0 {
                    for i in 0..N_SOL {
                        partial[d][k as usize][i] += f64::from(n) * value[m][i];
                    }
                }
            }
        }
        Self { value, partial }
    }

    /// Residuals and Jacobian (by columns `∂/∂x, ∂/∂y, ∂/∂z`) at `s`.
    fn residuals(&self, s: &Vector3<f64>) -> ([f64; N_SOL], [[f64; N_SOL]; 3]) {
        let pow = |v: f64| [1.0, v, v * v, v * v * v];
        let (px, py, pz) = (pow(s.x), pow(s.y), pow(s.z));
        let val: [f64; N_MONO] = std::array::from_fn(|m| {
            let [a, b, c] = MONOMIALS[m];
            px[a as usize] * py[b as usize] * pz[c as usize]
        });
        let combine = |cols: &[[f64; N_SOL]; N_MONO], range: Range<usize>| {
            let mut out = [0.0; N_SOL];
            for m in range {
                for (o, c) in out.iter_mut().zip(&cols[m]) {
                    *o += c * val[m];
                }
            }
            out
        };
        let r = combine(&self.value, 0..N_MONO);
        let j = std::array::from_fn(|d| combine(&self.partial[d], QUADRATIC));
        (r, j)
    }
}

fn squared_norm(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

/// Gauss–Newton on the ten cubics from the root `s`, keeping only steps that reduce the
/// residual: the eigenvalue route loses a few digits on ill-conditioned problems, and two steps
/// bring the constraints back to rounding level.
fn polish(c: &CubicSystem, mut s: Vector3<f64>) -> Vector3<f64> {
    let (mut r, mut j) = c.residuals(&s);
    let mut cost = squared_norm(&r);
    for _ in 0..POLISH_STEPS {
        if cost == 0.0 {
            break;
        }
        let dot = |a: &[f64; N_SOL], b: &[f64; N_SOL]| a.iter().zip(b).map(|(x, y)| x * y).sum();
        let jtj = Matrix3::from_fn(|p, q| dot(&j[p], &j[q]));
        let jtr = Vector3::from_fn(|p, _| dot(&j[p], &r));
        let Some(step) = jtj.lu().solve(&-jtr) else {
            break;
        };
        let candidate = s + step;
        let (rn, jn) = c.residuals(&candidate);
        let cn = squared_norm(&rn);
        if cn.is_nan() || cn >= cost {
            break;
        }
        (s, r, j, cost) = (candidate, rn, jn, cn);
    }
    s
}

/// The five-point solver proper: all real solutions pushed into `out` (not cleared here).
fn solve(xi: &[Vec2], xj: &[Vec2], out: &mut Vec<Mat3>) -> std::result::Result<(), Failure> {
    let basis = epipolar_null_space(xi, xj).ok_or(Failure::RankDeficientDesign)?;
    let constraints = cubic_constraints(&basis).ok_or(Failure::Numerical)?;
    let mut reduced = constraints;
    if !eliminate_cubics(&mut reduced) {
        return Err(Failure::SingularTemplate);
    }
    let action = action_matrix(&reduced);
    let eigenvalues = eigenvalues_10(&action).ok_or(Failure::Numerical)?;
    let system = CubicSystem::new(&constraints);
    let first = out.len();
    for &(re, im) in &eigenvalues {
        // Of a conjugate pair with a tiny imaginary part (a split double root) keep one.
        if im < 0.0 || im > IMAG_TOLERANCE * (1.0 + re.abs()) {
            continue;
        }
        let Some((y, z)) = root_from_eigenvalue(&action, re) else {
            continue;
        };
        let root = Vector3::new(re, y, z);
        let root = polish(&system, root);
        let mut e = Mat3::zeros();
        for k in 0..9 {
            e[(k / 3, k % 3)] =
                root.x * basis[0][k] + root.y * basis[1][k] + root.z * basis[2][k] + basis[3][k];
        }
        let Some(e) = unit_essential(&e) else {
            continue;
        };
        let duplicate = out[first..]
            .iter()
            .any(|f| projective_distance(f.as_slice(), e.as_slice()) < DUPLICATE_TOLERANCE);
        if !duplicate {
            out.push(e);
        }
    }
    Ok(())
}

/// Every real essential matrix through exactly five calibrated correspondences
/// `x̂_i ↔ x̂_j` (`x̂ = K⁻¹ x`, orientation `x̂_jᵀ E x̂_i = 0`, `E = [t]× R` for `X_j = R X_i + t`).
///
/// Method (see the module documentation): 4-dimensional null space of the 5×9 design,
/// the ten cubic constraints `det E = 0`, `2 E Eᵀ E − tr(E Eᵀ) E = 0`, Gauss–Jordan on the
/// 10×20 template, real eigenvalues of the 10×10 action matrix of `x`, Gauss–Newton polish.
/// There are at most 10 solutions (the system has 10 complex ones; complex conjugate pairs are
/// dropped, and numerically coincident real ones reported once); each is scaled to unit Frobenius norm with its largest-magnitude entry positive.
/// `out` is cleared first; the count pushed is returned. Zero solutions when the input does not
/// have exactly five pairs, is not finite, or is degenerate (repeated points, fewer than five
/// independent equations, a positive-dimensional solution set as for pure rotation).
/// Allocation-free apart from `out`.
pub fn essential_5point_raw(xi: &[Vec2], xj: &[Vec2], out: &mut Vec<Mat3>) -> usize {
    out.clear();
    if xi.len() != 5 || xj.len() != 5 {
        return 0;
    }
    if solve_any_frame(xi, xj, out).is_err() {
        out.clear();
    }
    out.len()
}

/// [`solve`], retried in rotated calibrated frames when the elimination template is singular.
///
/// Special motions (a pure translation along an image axis with `R = I`, for example) give
/// null-space bases whose zero pattern makes the 10×20 template singular although the system
/// has finitely many solutions. Rotating both calibrated frames (`x̂′ = Q x̂`, so
/// `E′ = Q_j E Q_iᵀ`) removes the accidental structure; a genuinely positive-dimensional
/// solution set (pure rotation) stays singular in every frame.
fn solve_any_frame(
    xi: &[Vec2],
    xj: &[Vec2],
    out: &mut Vec<Mat3>,
) -> std::result::Result<(), Failure> {
    match solve(xi, xj, out) {
        Err(Failure::SingularTemplate) => {}
        other => return other,
    }
    let frames = [
        (
            Vector3::new(0.31, -0.17, 0.23),
            Vector3::new(-0.19, 0.27, 0.11),
        ),
        (
            Vector3::new(-0.41, 0.13, 0.37),
            Vector3::new(0.29, 0.33, -0.21),
        ),
    ];
    let mut last = Failure::SingularTemplate;
    for (wi, wj) in frames {
        let qi = *nalgebra::Rotation3::new(wi).matrix();
        let qj = *nalgebra::Rotation3::new(wj).matrix();
        let rotate = |q: &Mat3, p: &Vec2| -> Option<Vec2> {
            let v = q * Vector3::new(p.x, p.y, 1.0);
            (v.z.abs() > 1e-12).then(|| Vec2::new(v.x / v.z, v.y / v.z))
        };
        let ri: Option<Vec<Vec2>> = xi.iter().map(|p| rotate(&qi, p)).collect();
        let rj: Option<Vec<Vec2>> = xj.iter().map(|p| rotate(&qj, p)).collect();
        let (Some(ri), Some(rj)) = (ri, rj) else {
            continue;
        };
        let first = out.len();
        match solve(&ri, &rj, out) {
            Ok(()) => {
                for e in &mut out[first..] {
                    let back = qj.transpose() * *e * qi;
                    *e = unit_essential(&back).unwrap_or(back);
                }
                return Ok(());
            }
            Err(f) => {
                out.truncate(first);
                last = f;
            }
        }
    }
    Err(last)
}

/// Checked [`essential_5point_raw`]: every real essential matrix through exactly five
/// calibrated correspondences (possibly none: the degree-10 system can have no real root for
/// noisy data).
///
/// Errors: [`MvgError::InvalidInput`] unless there are exactly five finite pairs;
/// [`MvgError::Degenerate`] when the five epipolar equations are dependent (repeated or
/// coincident points) or the solution set is not finite (pure rotation, `t = 0`, and other
/// critical configurations).
pub fn essential_5point(xi: &[Vec2], xj: &[Vec2]) -> Result<Vec<Mat3>> {
    if xi.len() != 5 || xj.len() != 5 {
        return Err(MvgError::argument(
            "xi, xj",
            format!(
                "the 5-point solver needs exactly 5 correspondences, got {} and {}",
                xi.len(),
                xj.len()
            ),
        ));
    }
    if !xi.iter().chain(xj).all(|p| p.iter().all(|v| v.is_finite())) {
        return Err(MvgError::argument("xi, xj", "non-finite coordinate"));
    }
    let mut out = Vec::with_capacity(N_SOL);
    match solve_any_frame(xi, xj, &mut out) {
        Ok(()) => Ok(out),
        Err(Failure::RankDeficientDesign) => Err(MvgError::degenerate(
            "the five epipolar equations are linearly dependent (repeated or coincident points)",
            "use five distinct correspondences in general position",
        )),
        Err(Failure::SingularTemplate) => Err(MvgError::degenerate(
            "the five correspondences admit a continuum of essential matrices (no translation \
             between the views, or a critical configuration)",
            "use views with a baseline, or other correspondences",
        )),
        Err(Failure::Numerical) => Err(MvgError::degenerate(
            "the 5-point elimination is numerically singular",
            "use other correspondences",
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::super::decompose::tests::{noise_rng, problem, Structure, MOTIONS};
    use super::*;
    use crate::testing::{assert_median_in, quantile};

    /// A pure translation along an image axis with `R = I` makes the elimination template
    /// singular in the given frame; the solver must still find `E = [t]×`.
    #[test]
    fn pure_axis_translation_is_solved() {
        for t in [
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(0.0, 0.0, 1.0),
        ] {
            let pts = [
                Vector3::new(-0.85, -0.04, 3.25),
                Vector3::new(-0.33, 0.53, 2.35),
                Vector3::new(-0.81, 0.46, 2.84),
                Vector3::new(-0.04, -0.97, 3.02),
                Vector3::new(0.28, -0.56, 3.32),
            ];
            let xi: Vec<Vec2> = pts
                .iter()
                .map(|x| Vec2::new(x.x / x.z, x.y / x.z))
                .collect();
            let xj: Vec<Vec2> = pts
                .iter()
                .map(|x| {
                    let y = x + t;
                    Vec2::new(y.x / y.z, y.y / y.z)
                })
                .collect();
            let sols = essential_5point(&xi, &xj).unwrap();
            let truth = crate::geom::skew(&t);
            assert!(
                sols.iter()
                    .any(|e| projective_distance(e.as_slice(), truth.as_slice()) < 1e-8),
                "t = {t:?}: {} solutions",
                sols.len()
            );
        }
    }
    use crate::geom::hom;
    use rand::RngExt;

    /// Largest violations by a unit-norm `e` of the defining equations: the five epipolar
    /// residuals `x̂_jᵀ E x̂_i / (‖x̂_i‖ ‖x̂_j‖)`, `det E` and `‖2 E Eᵀ E − tr(E Eᵀ) E‖`.
    fn violations(e: &Mat3, xi: &[Vec2], xj: &[Vec2]) -> [f64; 3] {
        let epipolar = xi
            .iter()
            .zip(xj)
            .map(|(a, b)| {
                (hom(b).transpose() * e * hom(a))[0].abs() / (hom(a).norm() * hom(b).norm())
            })
            .fold(0.0, f64::max);
        let eet = e * e.transpose();
        let trace = (2.0 * eet * e - eet.trace() * e).norm();
        [epipolar, e.determinant().abs(), trace]
    }

    fn distance_to(sols: &[Mat3], truth: &Mat3) -> f64 {
        sols.iter()
            .map(|e| projective_distance(e.as_slice(), truth.as_slice()))
            .fold(f64::INFINITY, f64::min)
    }

    fn is_unit_and_sign_normalized(e: &Mat3) -> bool {
        let largest = e
            .iter()
            .fold(0.0f64, |m, &v| if v.abs() > m.abs() { v } else { m });
        (e.norm() - 1.0).abs() < 1e-12 && largest > 0.0
    }

    const STRUCTURES: [Structure; 4] = [
        Structure::Volume,
        Structure::NearPlanar(1e-2),
        Structure::NearPlanar(1e-4),
        Structure::NearPlanar(0.0),
    ];

    #[test]
    fn finds_the_true_essential_matrix_in_random_problems() {
        let mut seed = 0;
        let (mut found, mut total, mut max_roots) = (0usize, 0usize, 0usize);
        let mut worst = [0.0f64; 3];
        let mut out = Vec::new();
        for structure in STRUCTURES {
            for motion in MOTIONS {
                for _ in 0..100 {
                    seed += 1;
                    let p = problem(seed, 5, motion, structure);
                    let n = essential_5point_raw(&p.xi, &p.xj, &mut out);
                    assert_eq!(n, out.len());
                    assert!(n <= 10);
                    max_roots = max_roots.max(n);
                    for e in &out {
                        assert!(is_unit_and_sign_normalized(e), "{e}");
                        let v = violations(e, &p.xi, &p.xj);
                        for k in 0..3 {
                            worst[k] = worst[k].max(v[k]);
                        }
                    }
                    total += 1;
                    found += usize::from(distance_to(&out, &p.pose.essential()) < 1e-8);
                }
            }
        }
        let rate = found as f64 / total as f64;
        println!(
            "5-point: true E found in {found}/{total} ({:.2} %), max {max_roots} roots, \
             worst epipolar / det / trace residuals {:.1e} / {:.1e} / {:.1e}",
            100.0 * rate,
            worst[0],
            worst[1],
            worst[2]
        );
        assert!(rate >= 0.999, "true solution found in only {found}/{total}");
        assert!(worst.iter().all(|v| *v < 1e-12), "{worst:?}");
    }

    #[test]
    fn swapping_the_views_transposes_the_solutions() {
        for trial in 0..60 {
            let p = problem(trial, 5, MOTIONS[trial as usize % 3], Structure::Volume);
            let ij = essential_5point(&p.xi, &p.xj).unwrap();
            let ji = essential_5point(&p.xj, &p.xi).unwrap();
            assert_eq!(ij.len(), ji.len(), "trial {trial}");
            for e in &ij {
                let d = distance_to(&ji, &e.transpose());
                assert!(d < 1e-9, "trial {trial}: {d}");
            }
        }
    }

    #[test]
    fn the_order_of_the_correspondences_does_not_matter() {
        for trial in 0..60 {
            let p = problem(trial, 5, MOTIONS[trial as usize % 3], Structure::Volume);
            let order = [3, 0, 4, 1, 2];
            let xi: Vec<Vec2> = order.iter().map(|&k| p.xi[k]).collect();
            let xj: Vec<Vec2> = order.iter().map(|&k| p.xj[k]).collect();
            let a = essential_5point(&p.xi, &p.xj).unwrap();
            let b = essential_5point(&xi, &xj).unwrap();
            assert_eq!(a.len(), b.len(), "trial {trial}");
            for e in &a {
                assert!(distance_to(&b, e) < 1e-9, "trial {trial}");
            }
        }
    }

    #[test]
    fn noisy_correspondences_give_a_nearby_solution_scaling_with_the_noise() {
        // Uniform noise of standard deviation σ in calibrated units (σ = 1e-4 is 0.1 px at a
        // 1000 px focal length) on the same 300 problems and noise pattern at both levels. A
        // minimal solver's error is linear in σ; the factor (about 60 at the median for this
        // geometry) is the conditioning of 5 points in a 53° view.
        for sigma in [1e-4, 1e-6] {
            let half_width = sigma * 3f64.sqrt();
            let mut distances = Vec::new();
            for trial in 0..300 {
                let mut p = problem(trial, 5, MOTIONS[trial as usize % 3], Structure::Volume);
                let mut noise = noise_rng(trial);
                for x in p.xi.iter_mut().chain(p.xj.iter_mut()) {
                    *x += Vec2::new(
                        noise.random_range(-half_width..half_width),
                        noise.random_range(-half_width..half_width),
                    );
                }
                let sols = essential_5point(&p.xi, &p.xj).unwrap();
                for e in &sols {
                    let v = violations(e, &p.xi, &p.xj);
                    assert!(v.iter().all(|r| *r < 1e-12), "trial {trial}: {v:?}");
                }
                distances.push(distance_to(&sols, &p.pose.essential()) / sigma);
            }
            let what = format!("5-point, noise σ = {sigma:.0e}: distance / σ");
            assert_median_in(&distances, 0.0, 200.0, &what);
            let p90 = quantile(&distances, 0.9);
            assert!(p90 < 1500.0, "{what}: 0.9 quantile {p90}");
        }
    }

    #[test]
    fn invalid_input_is_refused() {
        for seed in 0..50 {
            let p = problem(seed, 6, MOTIONS[seed as usize % 3], Structure::Volume);
            let invalid = |r: Result<Vec<Mat3>>| matches!(r, Err(MvgError::InvalidInput { .. }));
            assert!(invalid(essential_5point(&p.xi[..4], &p.xj[..4])));
            assert!(invalid(essential_5point(&p.xi, &p.xj)));
            assert!(invalid(essential_5point(&p.xi[..5], &p.xj)));
            let mut bad = p.xi[..5].to_vec();
            bad[2].y = f64::NAN;
            assert!(invalid(essential_5point(&bad, &p.xj[..5])));
            let mut out = vec![Mat3::identity()];
            assert_eq!(essential_5point_raw(&p.xi, &p.xj, &mut out), 0);
            assert!(out.is_empty(), "the output is cleared");
            assert_eq!(essential_5point_raw(&bad, &p.xj[..5], &mut out), 0);
        }
    }

    #[test]
    fn degenerate_input_gives_no_solutions() {
        let degenerate = |r: Result<Vec<Mat3>>| match r {
            Err(e @ MvgError::Degenerate { .. }) => {
                assert!(e.is_degenerate());
                true
            }
            Ok(v) => v.is_empty(),
            _ => false,
        };
        let mut out = Vec::new();
        for trial in 0..60 {
            let p = problem(trial, 5, MOTIONS[trial as usize % 3], Structure::Volume);
            // All five correspondences identical.
            let same_i = vec![p.xi[0]; 5];
            let same_j = vec![p.xj[0]; 5];
            assert!(degenerate(essential_5point(&same_i, &same_j)));
            assert_eq!(essential_5point_raw(&same_i, &same_j, &mut out), 0);
            // Two of them coincide.
            let (mut xi, mut xj) = (p.xi.clone(), p.xj.clone());
            (xi[4], xj[4]) = (xi[1], xj[1]);
            assert!(degenerate(essential_5point(&xi, &xj)));
            // Coincident camera centres (t = 0): every [a]× R fits.
            let xj_rot: Vec<Vec2> =
                p.xi.iter()
                    .map(|a| {
                        let y = p.pose.r * hom(a);
                        y.xy() / y.z
                    })
                    .collect();
            assert!(
                degenerate(essential_5point(&p.xi, &xj_rot)),
                "trial {trial}"
            );
            assert_eq!(essential_5point_raw(&p.xi, &xj_rot, &mut out), 0);
            // Points at the origin of both images with zeros elsewhere never panic.
            let zeros = vec![Vec2::zeros(); 5];
            assert!(degenerate(essential_5point(&zeros, &zeros)));
        }
    }

    #[test]
    fn eigenvalues_of_known_spectra() {
        // Well separated eigenvalues 1..10 with the action-matrix structure of a shift.
        let mut d: Square = [[0.0; N_SOL]; N_SOL];
        for (k, row) in d.iter_mut().enumerate() {
            row[k] = (k + 1) as f64;
            if k + 1 < N_SOL {
                row[k + 1] = 0.5;
            }
        }
        let mut eig: Vec<f64> = eigenvalues_10(&d).unwrap().iter().map(|e| e.0).collect();
        eig.sort_by(f64::total_cmp);
        for (k, e) in eig.iter().enumerate() {
            assert!((e - (k + 1) as f64).abs() < 1e-12, "{eig:?}");
        }
        let mut nan = d;
        nan[3][4] = f64::NAN;
        assert_eq!(eigenvalues_10(&nan), None);
        // The cyclic shift, on which Francis' shifts stall: the 10th roots of unity.
        let mut cyclic: Square = [[0.0; N_SOL]; N_SOL];
        for (k, row) in cyclic.iter_mut().enumerate() {
            row[(k + 1) % N_SOL] = 1.0;
        }
        let eig = eigenvalues_10(&cyclic).expect("the shifted retry converges");
        for k in 0..N_SOL {
            let w = std::f64::consts::TAU * k as f64 / N_SOL as f64;
            let d = eig
                .iter()
                .map(|(re, im)| (re - w.cos()).hypot(im - w.sin()))
                .fold(f64::INFINITY, f64::min);
            assert!(d < 1e-12, "root of unity {k} off by {d}: {eig:?}");
        }
    }

    #[test]
    fn jacobian_of_the_cubics_matches_finite_differences() {
        for seed in 0..50 {
            let p = problem(seed, 5, MOTIONS[seed as usize % 3], Structure::Volume);
            let basis = epipolar_null_space(&p.xi, &p.xj).unwrap();
            let system = CubicSystem::new(&cubic_constraints(&basis).unwrap());
            let s = Vector3::new(0.3, -0.7, 1.1);
            let (_, j) = system.residuals(&s);
            for d in 0..3 {
                let h = 1e-6;
                let mut step = Vector3::zeros();
                step[d] = h;
                let (rp, _) = system.residuals(&(s + step));
                let (rm, _) = system.residuals(&(s - step));
                for i in 0..N_SOL {
                    let fd = (rp[i] - rm[i]) / (2.0 * h);
                    assert!(
                        (fd - j[d][i]).abs() < 1e-7 * (1.0 + fd.abs()),
                        "{d} {i}: {fd} vs {}",
                        j[d][i]
                    );
                }
            }
        }
    }
}
