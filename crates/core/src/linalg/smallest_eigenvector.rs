//! The smallest eigenvector of a 9 × 9 symmetric positive semi-definite matrix — the normal
//! matrix `AᵀA` of a homogeneous fit of a 3 × 3 matrix (F, E, H) — with a proof of its accuracy.
//!
//! Everything here works on plain `[[f64; 9]; 9]` arrays with loops of fixed length, which the
//! compiler unrolls; nalgebra's generic small-matrix solves cost several times more per call,
//! and this runs once per linear fit (in every RANSAC refit and every factorization pair).

// The triangular factorizations and substitutions read as the formulas only with explicit
// index ranges (`k < j`, `c ≤ k < i`); iterator chains would hide the triangle.
#![allow(clippy::needless_range_loop)]

use super::NULL_VECTOR_ANGLE_TOL;
use nalgebra::{SMatrix, SVector};

const N: usize = 9;

/// `Σ a_i b_i`.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// A 9 × 9 matrix, row-major.
type Square = [[f64; N]; N];

/// Steps of the power iteration with `(M + δI)⁻⁴` that find the start of the inverse
/// iteration; each shrinks the error by `(λ_9 / λ_8)⁴`.
const POWER_STEPS: usize = 15;

/// The power iteration stops once a step moves the vector by less than this; the inverse
/// iteration then takes it to rounding level.
const POWER_STEP_TOL: f64 = 1e-9;

/// Iterations of the inverse iteration: each shrinks the error by `λ_9 / λ_8`. From the power
/// iteration's start one or two reach rounding; the limit only matters when `λ_9 / λ_8` is
/// near 1, and such cases go to the full eigen-solve.
const INVERSE_ITERATIONS: usize = 60;

/// The unit eigenvector of the smallest eigenvalue of a symmetric positive semi-definite `m`
/// when it can be shown accurate to [`NULL_VECTOR_ANGLE_TOL`], else `None`.
///
/// With the Cholesky factor `L` of `m + δI` (`δ = 10⁻¹³ tr m`, so that an exactly singular `m`
/// factors; the shift does not move eigenvectors):
/// 1. a start from the power iteration with `G⁴`, `G = L⁻ᵀL⁻¹ = (m + δI)⁻¹` formed explicitly
///    (two squarings, each rescaled to unit trace), from the column of `G⁴` with the
///    largest diagonal entry — the one with the largest component along the wanted vector;
/// 2. inverse iteration by triangular solves with `L`, which are backward stable, so the
///    vector reaches the accuracy of the factorization whatever rounding the explicit
///    inverse carried;
/// 3. the proof: for the final `v` with Rayleigh quotient `θ` and residual `r = m v − θ v`,
///    the angle to the true eigenvector is at most `‖r‖ / (λ_8 − θ)`. The required separation
///    `τ = θ + ‖r‖ / tol` is *proved* by a second Cholesky factorization:
///    `m + (tr m) v vᵀ − τ I` is positive definite only if `λ_8(m) > τ` (a rank-one positive
///    term lifts at most one eigenvalue past `λ_8`, by interlacing).
///
/// When the iteration converges too slowly (`λ_9 / λ_8` near 1) or the test fails, the
/// symmetric eigen-solver is tried with the bound `ε λ_1 / (λ_8 − λ_9)`.
pub(super) fn certified_smallest_eigenvector(m: &SMatrix<f64, 9, 9>) -> Option<SVector<f64, 9>> {
    let trace = m.trace();
    if !(trace > 0.0 && trace.is_finite()) {
        return None;
    }
    let a: Square = std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]));
    if let Some(v) = inverse_iteration(&a, 1e-13 * trace) {
        let mv = mat_vec(&a, &v);
        let theta = dot(&v, &mv);
        let residual = norm(&std::array::from_fn(|i| mv[i] - theta * v[i]));
        let tau = theta + residual / NULL_VECTOR_ANGLE_TOL;
        let lifted: Square =
            std::array::from_fn(|i| std::array::from_fn(|j| a[i][j] + trace * v[i] * v[j]));
        if tau < trace && cholesky(&lifted, -tau).is_some() {
            return Some(SVector::from(v));
        }
    }
    eigen_solver_fallback(m)
}

/// Steps 1 and 2 of [`certified_smallest_eigenvector`]: the last unit vector of the inverse
/// iteration (converged to rounding unless `λ_9 / λ_8` is near 1; the caller's certificate
/// decides), or `None` when `a + shift·I` does not factor or a vector is not finite.
fn inverse_iteration(a: &Square, shift: f64) -> Option<[f64; N]> {
    let l = cholesky(a, shift)?;
    let g4 = square_rescaled(&square_rescaled(&inverse_from_factor(&lower_inverse(&l))));
    let start = (0..N).fold(
        0,
        |best, i| if g4[i][i] > g4[best][best] { i } else { best },
    );
    let mut v = unit(g4[start])?;
    for _ in 0..POWER_STEPS {
        let w = aligned(unit(mat_vec(&g4, &v))?, &v);
        let step = distance(&w, &v);
        v = w;
        if step <= POWER_STEP_TOL {
            break;
        }
    }
    for _ in 0..INVERSE_ITERATIONS {
        let w = aligned(unit(solve_factored(&l, &v))?, &v);
        let step = distance(&w, &v);
        v = w;
        if step <= 4.0 * f64::EPSILON {
            return Some(v);
        }
    }
    // Not settled to rounding: still certified by the caller if the residual allows it.
    Some(v)
}

/// A lower Cholesky factor `L` with the reciprocals of its diagonal, so that the substitutions
/// multiply instead of dividing on their critical path.
struct Factor {
    l: Square,
    inv_diag: [f64; N],
}

/// The lower Cholesky factor of `a + shift·I` (`L Lᵀ = a + shift·I`), or `None` when a pivot
/// is not positive (or not a number): the matrix is not positive definite.
fn cholesky(a: &Square, shift: f64) -> Option<Factor> {
    let mut l = [[0.0; N]; N];
    let mut inv_diag = [0.0; N];
    for j in 0..N {
        let mut d = a[j][j] + shift;
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        // Also refuses a NaN pivot.
        if d.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let pivot = d.sqrt();
        l[j][j] = pivot;
        inv_diag[j] = 1.0 / pivot;
        for i in j + 1..N {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s * inv_diag[j];
        }
    }
    Some(Factor { l, inv_diag })
}

/// `L⁻¹` (lower triangular), row by row; the entries of one row are independent of each
/// other, which keeps the dependency chains short.
fn lower_inverse(f: &Factor) -> Square {
    let mut x = [[0.0; N]; N];
    for i in 0..N {
        x[i][i] = f.inv_diag[i];
        for c in 0..i {
            let mut s = 0.0;
            for k in c..i {
                s += f.l[i][k] * x[k][c];
            }
            x[i][c] = -s * f.inv_diag[i];
        }
    }
    x
}

/// `XᵀX` for a lower triangular `X = L⁻¹`: the inverse `(L Lᵀ)⁻¹`.
fn inverse_from_factor(x: &Square) -> Square {
    let mut g = [[0.0; N]; N];
    for i in 0..N {
        for j in i..N {
            let mut s = 0.0;
            for row in x.iter().skip(j) {
                s += row[i] * row[j];
            }
            g[i][j] = s;
            g[j][i] = s;
        }
    }
    g
}

/// `g²` divided by its trace (the powers of an inverse of a nearly singular matrix would
/// otherwise overflow); the eigenvectors are those of `g`. For the positive semi-definite
/// `g²` the trace bounds every entry (`|p_ij| ≤ √(p_ii p_jj)`), so all end up in `[−1, 1]`.
fn square_rescaled(g: &Square) -> Square {
    let mut p = [[0.0; N]; N];
    for (pi, gi) in p.iter_mut().zip(g) {
        for (k, gik) in gi.iter().enumerate() {
            for (pij, gkj) in pi.iter_mut().zip(&g[k]) {
                *pij += gik * gkj;
            }
        }
    }
    let trace: f64 = (0..N).map(|i| p[i][i]).sum();
    if trace > 0.0 && trace.is_finite() {
        let inv = 1.0 / trace;
        p.iter_mut().flatten().for_each(|v| *v *= inv);
    }
    p
}

/// `(L Lᵀ)⁻¹ b` by forward and back substitution.
fn solve_factored(f: &Factor, b: &[f64; N]) -> [f64; N] {
    let mut y = [0.0; N];
    for i in 0..N {
        let mut s = b[i];
        for k in 0..i {
            s -= f.l[i][k] * y[k];
        }
        y[i] = s * f.inv_diag[i];
    }
    for i in (0..N).rev() {
        let mut s = y[i];
        for k in i + 1..N {
            s -= f.l[k][i] * y[k];
        }
        y[i] = s * f.inv_diag[i];
    }
    y
}

fn mat_vec(a: &Square, v: &[f64; N]) -> [f64; N] {
    std::array::from_fn(|i| dot(&a[i], v))
}

fn norm(a: &[f64; N]) -> f64 {
    dot(a, a).sqrt()
}

/// `a / ‖a‖`, or `None` when that is not a finite unit vector.
fn unit(a: [f64; N]) -> Option<[f64; N]> {
    let n = norm(&a);
    (n > 0.0 && n.is_finite()).then(|| a.map(|v| v / n))
}

/// `w` or `−w`, whichever points the way of `v`.
fn aligned(w: [f64; N], v: &[f64; N]) -> [f64; N] {
    if dot(&w, v) < 0.0 {
        w.map(|x| -x)
    } else {
        w
    }
}

fn distance(a: &[f64; N], b: &[f64; N]) -> f64 {
    norm(&std::array::from_fn(|i| a[i] - b[i]))
}

/// The symmetric eigen-solver's smallest eigenvector, accepted when its bound
/// `ε λ_1 / (λ_8 − λ_9)` is below [`NULL_VECTOR_ANGLE_TOL`].
fn eigen_solver_fallback(m: &SMatrix<f64, 9, 9>) -> Option<SVector<f64, 9>> {
    let eig = nalgebra::SymmetricEigen::try_new(*m, f64::EPSILON, 100 * N)?;
    let l = &eig.eigenvalues;
    let mut order: [usize; N] = std::array::from_fn(|i| i);
    order.sort_by(|&a, &b| l[b].total_cmp(&l[a]));
    let (largest, second_smallest) = (l[order[0]], l[order[N - 2]]);
    let smallest = l[order[N - 1]];
    let separation = second_smallest - smallest;
    if !(largest > 0.0 && separation > 0.0)
        || f64::EPSILON * largest > NULL_VECTOR_ANGLE_TOL * separation
    {
        return None;
    }
    let v = eig.eigenvectors.column(order[N - 1]).into_owned();
    let n = v.norm();
    (n > 0.0).then(|| v / n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// `AᵀA` for 60 random unit-scale rows orthogonal to a random unit `w`, plus noise of size
    /// `noise` along `w` (so `λ_9 ≈ 60 noise²`), and `w`.
    fn normal_matrix(seed: u64, noise: f64) -> (SMatrix<f64, 9, 9>, SVector<f64, 9>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let w = SVector::<f64, 9>::from_fn(|_, _| rng.random::<f64>() - 0.5).normalize();
        let mut m = SMatrix::<f64, 9, 9>::zeros();
        for _ in 0..60 {
            let r = SVector::<f64, 9>::from_fn(|_, _| rng.random::<f64>() - 0.5);
            let r = r - w * w.dot(&r) + w * (noise * (rng.random::<f64>() - 0.5));
            m += r * r.transpose();
        }
        (m, w)
    }

    #[test]
    fn matches_the_eigen_solver_and_is_certified() {
        for seed in 0..50 {
            for noise in [0.0, 1e-8, 1e-3, 0.1] {
                let (m, _) = normal_matrix(seed, noise);
                let v = certified_smallest_eigenvector(&m).expect("well separated");
                let reference = eigen_solver_fallback(&m).expect("well separated");
                let d = (v - reference).norm().min((v + reference).norm());
                assert!(d < 1e-11, "seed {seed}, noise {noise:e}: {d:e}");
            }
        }
    }

    #[test]
    fn an_exact_null_vector_is_found_to_rounding() {
        for seed in 0..50 {
            let (m, w) = normal_matrix(seed, 0.0);
            let v = certified_smallest_eigenvector(&m).expect("well separated");
            let e = (v - w).norm().min((v + w).norm());
            assert!(e < 1e-12, "seed {seed}: exact null vector off by {e:e}");
        }
    }

    #[test]
    fn the_fast_path_answers_for_separated_spectra() {
        // A fallback would hide a broken iteration behind a correct answer; check the
        // iteration itself on a well separated spectrum.
        let (m, _) = normal_matrix(3, 1e-3);
        let a: Square = std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]));
        let v = inverse_iteration(&a, 1e-13 * m.trace()).expect("factors");
        let reference = eigen_solver_fallback(&m).unwrap();
        let v = SVector::from(v);
        assert!((v - reference).norm().min((v + reference).norm()) < 1e-12);
    }

    #[test]
    fn a_nearly_double_smallest_eigenvalue_is_refused_and_a_slow_one_certified() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let random = SMatrix::<f64, 9, 9>::from_fn(|_, _| rng.random::<f64>() - 0.5);
        let q = random.qr().q();
        let with_spectrum = |last_two: [f64; 2]| {
            let mut d = SVector::<f64, 9>::from([9.0, 8.0, 7.0, 6.0, 5.0, 4.0, 3.0, 0.0, 0.0]);
            d[7] = last_two[0];
            d[8] = last_two[1];
            q * SMatrix::<f64, 9, 9>::from_diagonal(&d) * q.transpose()
        };
        // λ_8 = λ_9 (1 + 10⁻¹⁴): no vector can be certified to 1e-11 rad.
        assert!(certified_smallest_eigenvector(&with_spectrum([1.0 + 1e-14, 1.0])).is_none());
        // λ_8 = 1.5 λ_9: slow but certain.
        let v = certified_smallest_eigenvector(&with_spectrum([1.5, 1.0])).expect("separated");
        let w = q.column(8);
        assert!((v - w).norm().min((v + w).norm()) < 1e-11);
    }

    #[test]
    fn refuses_indefinite_and_non_finite_input() {
        let mut a = [[0.0; N]; N];
        for (i, row) in a.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        a[4][4] = -1.0;
        assert!(cholesky(&a, 0.0).is_none());
        a[4][4] = f64::NAN;
        assert!(cholesky(&a, 0.0).is_none());
    }
}
