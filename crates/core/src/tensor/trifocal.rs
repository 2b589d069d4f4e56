//! The trifocal tensor from cameras, contraction with points and lines, and transfer.

use super::joint_image::{complementary_pairs, meet, pair_minors};
use crate::geom::{Mat3, Mat34, Vec3};

/// A trifocal tensor based in view `i`: `T[a][b][c]`, stored as three 3×3 slices
/// `slices[a][(b, c)]`. The index `a` belongs to view `i`, `b` to view `j`, `c` to view `k`.
///
/// Equal to Hartley–Zisserman's `T_a^{bc}`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trifocal {
    /// `slices[a][(b, c)] = T[a][b][c]`.
    pub slices: [Mat3; 3],
}

impl Trifocal {
    /// The 27 entries in row-major order `T[a][b][c]` (index `9a + 3b + c`).
    pub fn to_array(&self) -> [f64; 27] {
        let mut out = [0.0; 27];
        for a in 0..3 {
            for b in 0..3 {
                for c in 0..3 {
                    out[9 * a + 3 * b + c] = self.slices[a][(b, c)];
                }
            }
        }
        out
    }

    /// From 27 entries in row-major order `T[a][b][c]`.
    pub fn from_array(v: &[f64; 27]) -> Self {
        let mut slices = [Mat3::zeros(); 3];
        for (a, s) in slices.iter_mut().enumerate() {
            for b in 0..3 {
                for c in 0..3 {
                    s[(b, c)] = v[9 * a + 3 * b + c];
                }
            }
        }
        Self { slices }
    }

    /// Entry `T[a][b][c]`.
    #[inline]
    pub fn get(&self, a: usize, b: usize, c: usize) -> f64 {
        self.slices[a][(b, c)]
    }

    /// Frobenius norm of all 27 entries.
    pub fn norm(&self) -> f64 {
        self.slices
            .iter()
            .map(|s| s.norm_squared())
            .sum::<f64>()
            .sqrt()
    }

    /// `M(x_i) = Σ_a x_i^a T[a]`: the 3×3 matrix (indices `b, c`) of a point of view `i`.
    ///
    /// For `y_i = λ_i x_i` exactly `M(y_i) = e_i^j y_kᵀ − y_j (e_i^k)ᵀ`.
    pub fn contract_point(&self, x_i: &Vec3) -> Mat3 {
        self.slices[0] * x_i[0] + self.slices[1] * x_i[1] + self.slices[2] * x_i[2]
    }

    /// Line transfer into view `i`: `l_i[a] ≃ Σ_{b,c} l_j[b] l_k[c] T[a][b][c]`.
    pub fn transfer_line(&self, l_j: &Vec3, l_k: &Vec3) -> Vec3 {
        Vec3::new(
            l_j.dot(&(self.slices[0] * l_k)),
            l_j.dot(&(self.slices[1] * l_k)),
            l_j.dot(&(self.slices[2] * l_k)),
        )
    }

    /// Point transfer into view `k`: `x_k ≃ Σ_{a,b} x_i^a l_b T[a][b][·]` with `l` the line
    /// through `x_j` perpendicular to the epipolar line of `x_i` (so never the epipolar line itself).
    ///
    /// The epipolar line of `x_i` in view `j` is the left null vector of `M(x_i)`. Returns `None`
    /// when `x_i` is an epipole (`M` of rank < 2) or the transfer vanishes.
    pub fn transfer_point(&self, x_i: &Vec3, x_j: &Vec3) -> Option<Vec3> {
        let m = self.contract_point(x_i);
        let svd = m.svd(true, false);
        let u = svd.u?;
        let sv = svd.singular_values;
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| sv[b].total_cmp(&sv[a]));
        // M has rank 2 for a proper point; rank < 2 means x_i is an epipole.
        if sv[order[0]].is_nan() || sv[order[1]] <= 1e-12 * sv[order[0]] {
            return None;
        }
        let imin = order[2];
        let le: Vec3 = u.column(imin).into_owned();
        // The line through x_j perpendicular to the epipolar line le, written without dividing
        // by x_j's last coordinate so that points at infinity are handled too.
        let l = Vec3::new(le.y * x_j.z, -le.x * x_j.z, le.x * x_j.y - le.y * x_j.x);
        let xk = m.transpose() * l;
        (xk.iter().all(|v| v.is_finite()) && xk.norm() > 0.0).then_some(xk)
    }
}

/// Trifocal tensor based in view `i`:
/// `T[a][b][c] = (−1)^a det[P_i without row a ; row b of P_j ; row c of P_k]`.
///
/// # Examples
///
/// ```
/// use mvg::geom::{skew, Mat34, Vec4};
/// use mvg::tensor::trifocal_from_cameras;
///
/// let p_i = Mat34::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0);
/// let p_j = Mat34::new(0.9, 0.1, 0.3, -1.0, -0.1, 1.0, 0.0, 0.2, -0.3, 0.0, 0.9, 0.1);
/// let p_k = Mat34::new(1.0, -0.2, 0.0, 0.1, 0.2, 1.0, 0.1, -1.0, 0.0, -0.1, 1.0, 0.3);
/// let t = trifocal_from_cameras(&p_i, &p_j, &p_k);
///
/// let x = Vec4::new(0.3, -0.2, 4.0, 1.0);
/// let (x_i, x_j, x_k) = (p_i * x, p_j * x, p_k * x);
/// // The point constraint [x_j]× (Σ_a x_i^a T[a]) [x_k]× = 0 ...
/// let c = skew(&x_j) * t.contract_point(&x_i) * skew(&x_k);
/// assert!(c.norm() < 1e-12 * t.norm() * x_i.norm() * x_j.norm() * x_k.norm());
/// // ... and the transfer of the pair (x_i, x_j) into the third view.
/// let x_k2 = t.transfer_point(&x_i, &x_j).unwrap();
/// assert!(x_k2.cross(&x_k).norm() < 1e-12 * x_k2.norm() * x_k.norm());
/// ```
pub fn trifocal_from_cameras(p_i: &Mat34, p_j: &Mat34, p_k: &Mat34) -> Trifocal {
    let si = complementary_pairs(p_i);
    let mut slices = [Mat3::zeros(); 3];
    for b in 0..3 {
        for c in 0..3 {
            let jk = pair_minors(&p_j.row(b).into_owned(), &p_k.row(c).into_owned());
            for (a, s) in slices.iter_mut().enumerate() {
                let sign = if a % 2 == 0 { 1.0 } else { -1.0 };
                s[(b, c)] = sign * meet(&si[a], &jk);
            }
        }
    }
    Trifocal { slices }
}
