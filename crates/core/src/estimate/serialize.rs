//! Serialization of the matrices in estimation reports: a matrix as its list of rows
//! (`[[m00, m01, …], [m10, …], …]`, the row-major nesting of CONVENTIONS.md), a vector as one
//! flat list, a point as `[x, y]`. Used through `#[serde(serialize_with = …)]` on the fields
//! of the report types, so that JSON and Python dicts are made from them at the edge.

use crate::geom::Vec2;
use nalgebra::{Dim, Matrix, RawStorage};
use serde::ser::{SerializeSeq, Serializer};
use serde::Serialize;

/// A matrix seen as its rows.
struct Rows<'a, R: Dim, C: Dim, S>(&'a Matrix<f64, R, C, S>);

/// One row of a matrix.
struct Row<'a, R: Dim, C: Dim, S>(&'a Matrix<f64, R, C, S>, usize);

impl<R: Dim, C: Dim, S: RawStorage<f64, R, C>> Serialize for Row<'_, R, C, S> {
    fn serialize<Z: Serializer>(&self, s: Z) -> Result<Z::Ok, Z::Error> {
        let (m, r) = (self.0, self.1);
        let mut seq = s.serialize_seq(Some(m.ncols()))?;
        for c in 0..m.ncols() {
            seq.serialize_element(&m[(r, c)])?;
        }
        seq.end()
    }
}

impl<R: Dim, C: Dim, S: RawStorage<f64, R, C>> Serialize for Rows<'_, R, C, S> {
    fn serialize<Z: Serializer>(&self, s: Z) -> Result<Z::Ok, Z::Error> {
        let mut seq = s.serialize_seq(Some(self.0.nrows()))?;
        for r in 0..self.0.nrows() {
            seq.serialize_element(&Row(self.0, r))?;
        }
        seq.end()
    }
}

/// A matrix as its list of rows.
pub(crate) fn matrix<R: Dim, C: Dim, S: RawStorage<f64, R, C>, Z: Serializer>(
    m: &Matrix<f64, R, C, S>,
    s: Z,
) -> Result<Z::Ok, Z::Error> {
    Rows(m).serialize(s)
}

/// An optional matrix as its list of rows (or nothing).
pub(crate) fn optional_matrix<R: Dim, C: Dim, S: RawStorage<f64, R, C>, Z: Serializer>(
    m: &Option<Matrix<f64, R, C, S>>,
    s: Z,
) -> Result<Z::Ok, Z::Error> {
    m.as_ref().map(Rows).serialize(s)
}

/// A list of matrices, each as its list of rows.
pub(crate) fn matrices<R: Dim, C: Dim, S: RawStorage<f64, R, C>, Z: Serializer>(
    ms: &[Matrix<f64, R, C, S>],
    s: Z,
) -> Result<Z::Ok, Z::Error> {
    s.collect_seq(ms.iter().map(Rows))
}

/// An optional list of matrices.
pub(crate) fn optional_matrices<R: Dim, C: Dim, S, Z: Serializer, const N: usize>(
    ms: &Option<[Matrix<f64, R, C, S>; N]>,
    s: Z,
) -> Result<Z::Ok, Z::Error>
where
    S: RawStorage<f64, R, C>,
{
    match ms {
        Some(ms) => s.collect_seq(ms.iter().map(Rows)),
        None => s.serialize_none(),
    }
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
