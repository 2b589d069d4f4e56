//! Short names for the small fixed-size types used everywhere (nalgebra, stack-allocated).

/// A homogeneous image point or line (3-vector).
pub type Vec3 = nalgebra::Vector3<f64>;
/// A homogeneous world point or plane (4-vector).
pub type Vec4 = nalgebra::Vector4<f64>;
/// An inhomogeneous image point (pixels).
pub type Vec2 = nalgebra::Vector2<f64>;
/// A 3×3 matrix: image transforms, fundamental matrices, homographies, K, R.
pub type Mat3 = nalgebra::Matrix3<f64>;
/// A 4×4 matrix: world transforms, absolute quadric.
pub type Mat4 = nalgebra::Matrix4<f64>;
/// A 3×4 projective camera matrix.
pub type Mat34 = nalgebra::Matrix3x4<f64>;

/// The cross-product matrix `[v]×`, with `[v]× w = v × w`.
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Homogenize a pixel point: `(u, v) → (u, v, 1)`.
pub fn hom(p: &Vec2) -> Vec3 {
    Vec3::new(p.x, p.y, 1.0)
}

/// Dehomogenize an image point; `None` when it is at infinity (`|w| ≤ 1e-14 ‖x‖`).
pub fn dehom(x: &Vec3) -> Option<Vec2> {
    if x.z.abs() <= 1e-14 * x.norm() || !x.iter().all(|v| v.is_finite()) {
        None
    } else {
        Some(Vec2::new(x.x / x.z, x.y / x.z))
    }
}

/// Dehomogenize a world point; `None` when it is at infinity (`|w| ≤ 1e-14 ‖X‖`).
pub fn dehom3(x: &Vec4) -> Option<nalgebra::Vector3<f64>> {
    if x.w.abs() <= 1e-14 * x.norm() || !x.iter().all(|v| v.is_finite()) {
        None
    } else {
        Some(nalgebra::Vector3::new(x.x / x.w, x.y / x.w, x.z / x.w))
    }
}

/// The two indices of `0..3` other than `k`, in increasing order.
#[inline]
pub fn other_two(k: usize) -> [usize; 2] {
    match k {
        0 => [1, 2],
        1 => [0, 2],
        _ => [0, 1],
    }
}

/// `true` when fewer than half of `values` are positive: the sign of a homogeneous solution
/// (point or camera) should then be flipped so that most depths are positive.
pub fn mostly_negative(values: impl IntoIterator<Item = f64>) -> bool {
    let (mut pos, mut all) = (0usize, 0usize);
    for v in values {
        all += 1;
        pos += usize::from(v > 0.0);
    }
    2 * pos < all
}

/// Relative distance between two arrays up to one common scale (sign included):
/// `min_s ‖a − s b‖ / ‖a‖`. Zero when `a ≃ b`.
pub fn projective_distance(a: &[f64], b: &[f64]) -> f64 {
    let ab: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let bb: f64 = b.iter().map(|y| y * y).sum();
    let aa: f64 = a.iter().map(|x| x * x).sum();
    if aa == 0.0 || bb == 0.0 {
        return if aa == bb { 0.0 } else { 1.0 };
    }
    let s = ab / bb;
    let r: f64 = a.iter().zip(b).map(|(x, y)| (x - s * y).powi(2)).sum();
    (r / aa).sqrt()
}
