//! The quadrifocal tensor from cameras.

use super::joint_image::{meet, pair_minors};
use crate::geom::{Mat34, Vec3};

/// Quadrifocal tensor `Q[a][b][c][d]` of four views, 81 entries in row-major order
/// (index `27a + 9b + 3c + d`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quadrifocal {
    /// Entries, row-major.
    pub q: [f64; 81],
}

impl Quadrifocal {
    /// Entry `Q[a][b][c][d]`.
    #[inline]
    pub fn get(&self, a: usize, b: usize, c: usize, d: usize) -> f64 {
        self.q[27 * a + 9 * b + 3 * c + d]
    }

    /// Frobenius norm.
    pub fn norm(&self) -> f64 {
        self.q.iter().map(|v| v * v).sum::<f64>().sqrt()
    }

    /// Full contraction with one covector per view: `Q(l_1, l_2, l_3, l_4) = Σ Q[a][b][c][d] l_1^a l_2^b l_3^c l_4^d`.
    ///
    /// Zero for any four image lines through the images of one world point (the quadrilinear
    /// constraint).
    pub fn contract(&self, l1: &Vec3, l2: &Vec3, l3: &Vec3, l4: &Vec3) -> f64 {
        let mut s = 0.0;
        for a in 0..3 {
            for b in 0..3 {
                let ab = l1[a] * l2[b];
                if ab == 0.0 {
                    continue;
                }
                for c in 0..3 {
                    let abc = ab * l3[c];
                    for d in 0..3 {
                        s += abc * l4[d] * self.get(a, b, c, d);
                    }
                }
            }
        }
        s
    }
}

/// `Q[a][b][c][d] = det[row a of P_1 ; row b of P_2 ; row c of P_3 ; row d of P_4]`.
///
/// # Examples
///
/// ```
/// use mvg::geom::{Mat34, Vec3, Vec4};
/// use mvg::tensor::quadrifocal_from_cameras;
///
/// let p = [
///     Mat34::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0),
///     Mat34::new(0.9, 0.1, 0.3, -1.0, -0.1, 1.0, 0.0, 0.2, -0.3, 0.0, 0.9, 0.1),
///     Mat34::new(1.0, -0.2, 0.0, 0.1, 0.2, 1.0, 0.1, -1.0, 0.0, -0.1, 1.0, 0.3),
///     Mat34::new(0.95, 0.0, -0.3, 1.0, 0.0, 1.0, 0.0, 0.5, 0.3, 0.0, 0.95, -0.2),
/// ];
/// let q = quadrifocal_from_cameras(&p[0], &p[1], &p[2], &p[3]);
///
/// // Any four lines through the four images of one point satisfy Q(l_1, l_2, l_3, l_4) = 0.
/// let x = Vec4::new(0.3, -0.2, 4.0, 1.0);
/// let dirs = [Vec3::x(), Vec3::y(), Vec3::new(1.0, 1.0, 0.0), Vec3::new(1.0, -2.0, 0.5)];
/// let l: Vec<Vec3> = p.iter().zip(&dirs).map(|(p, d)| (p * x).cross(d)).collect();
/// let scale = q.norm() * l.iter().map(|l| l.norm()).product::<f64>();
/// assert!(q.contract(&l[0], &l[1], &l[2], &l[3]).abs() < 1e-12 * scale);
/// ```
pub fn quadrifocal_from_cameras(p1: &Mat34, p2: &Mat34, p3: &Mat34, p4: &Mat34) -> Quadrifocal {
    let pairs = |p: &Mat34, q: &Mat34| -> [[f64; 6]; 9] {
        std::array::from_fn(|k| pair_minors(&p.row(k / 3).into_owned(), &q.row(k % 3).into_owned()))
    };
    let (top, bottom) = (pairs(p1, p2), pairs(p3, p4));
    let mut q = [0.0; 81];
    for (ab, t) in top.iter().enumerate() {
        for (cd, b) in bottom.iter().enumerate() {
            q[9 * ab + cd] = meet(t, b);
        }
    }
    Quadrifocal { q }
}
