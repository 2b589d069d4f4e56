//! Serialization of the matrices in estimation reports: a matrix as its list of rows
//! (`[[m00, m01, …], [m10, …], …]`, as the cameras of the reconstruction file), a vector as one
//! flat list, a point as `[x, y]`. Used through `#[serde(serialize_with = …)]` on the fields
//! of the report types, so that JSON and Python dicts are made from them at the edge.

use crate::geom::Vec2;
use nalgebra::{Dim, Matrix, RawStorage};
use serde::{Serialize, Serializer};

/// The rows of a matrix.
fn rows<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(m: &Matrix<f64, R, C, S>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

/// A matrix as its list of rows.
pub(crate) fn matrix<R: Dim, C: Dim, S: RawStorage<f64, R, C>, Z: Serializer>(
    m: &Matrix<f64, R, C, S>,
    s: Z,
) -> Result<Z::Ok, Z::Error> {
    rows(m).serialize(s)
}

/// An optional matrix as its list of rows.
pub(crate) fn optional_matrix<R: Dim, C: Dim, S: RawStorage<f64, R, C>, Z: Serializer>(
    m: &Option<Matrix<f64, R, C, S>>,
    s: Z,
) -> Result<Z::Ok, Z::Error> {
    m.as_ref().map(rows).serialize(s)
}

/// A list of matrices, each as its list of rows.
pub(crate) fn matrices<R: Dim, C: Dim, S: RawStorage<f64, R, C>, Z: Serializer>(
    ms: &[Matrix<f64, R, C, S>],
    s: Z,
) -> Result<Z::Ok, Z::Error> {
    s.collect_seq(ms.iter().map(rows))
}

/// An optional array of matrices, each as its list of rows.
pub(crate) fn optional_matrices<R: Dim, C: Dim, S, Z: Serializer, const N: usize>(
    ms: &Option<[Matrix<f64, R, C, S>; N]>,
    s: Z,
) -> Result<Z::Ok, Z::Error>
where
    S: RawStorage<f64, R, C>,
{
    ms.as_ref()
        .map(|ms| ms.iter().map(rows).collect::<Vec<_>>())
        .serialize(s)
}

/// A vector as one flat list.
pub(crate) fn vector<R: Dim, C: Dim, S: RawStorage<f64, R, C>, Z: Serializer>(
    v: &Matrix<f64, R, C, S>,
    s: Z,
) -> Result<Z::Ok, Z::Error> {
    s.collect_seq(v.iter())
}

/// Optional corrected correspondences `(x̂_i, x̂_j)` as two lists of `[x, y]`.
pub(crate) fn optional_point_pairs<Z: Serializer>(
    pairs: &Option<(Vec<Vec2>, Vec<Vec2>)>,
    s: Z,
) -> Result<Z::Ok, Z::Error> {
    let points = |p: &[Vec2]| p.iter().map(|v| [v.x, v.y]).collect::<Vec<_>>();
    pairs
        .as_ref()
        .map(|(a, b)| (points(a), points(b)))
        .serialize(s)
}
