//! Conversions between numpy arrays and the core's types, and error mapping.
//!
//! Inputs are accepted as anything `numpy.asarray(…, dtype=float64)` accepts; shapes are
//! checked here so that a wrong shape is a `ValueError` naming the argument. Reports (info
//! dicts) are made from the core's serialized report types by [`json_to_py`].

use mvg_core::geom::{Mat3, Mat34, Mat4, Vec3, Vec4};
use mvg_core::MvgError;
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayDyn, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList, PyString};
use serde_json::Value;
use std::borrow::Cow;

pyo3::create_exception!(
    mvg,
    DegenerateError,
    PyRuntimeError,
    "The data are degenerate for the method, or the method failed; the message says what and what to try."
);

/// A float64 array result of any shape.
pub type Arr<'py> = Bound<'py, PyArrayDyn<f64>>;

/// A float64 array argument of any shape.
pub type ArrayIn<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;

/// Map a library error to the Python exception of the contract.
pub fn to_py(e: MvgError) -> PyErr {
    if e.is_degenerate() {
        DegenerateError::new_err(e.to_string())
    } else {
        PyValueError::new_err(e.to_string())
    }
}

/// `Result` of the library mapped to Python exceptions.
pub trait OrPy<T> {
    /// Convert the error.
    fn or_py(self) -> PyResult<T>;
}

impl<T> OrPy<T> for mvg_core::Result<T> {
    fn or_py(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

/// The array's data, row-major, after checking its shape (`None` in `shape` = any size)
/// and that every value is finite unless `allow_nan`.
pub fn read(
    name: &str,
    a: &ArrayIn<'_>,
    shape: &[Option<usize>],
    allow_nan: bool,
) -> PyResult<(Vec<usize>, Vec<f64>)> {
    read_borrowed(name, a, shape, allow_nan).map(|(s, d)| (s, d.into_owned()))
}

/// [`read`], borrowing the data of a C-contiguous array (the usual case) instead of copying
/// it.
pub fn read_borrowed<'a>(
    name: &str,
    a: &'a ArrayIn<'_>,
    shape: &[Option<usize>],
    allow_nan: bool,
) -> PyResult<(Vec<usize>, Cow<'a, [f64]>)> {
    let (got, data) = read_layout(name, a, shape)?;
    // One branch-free pass (it vectorizes) shows whether any value is not finite; only then
    // is each value examined (NaN may be allowed).
    if data.iter().fold(true, |ok, v| ok & v.is_finite()) {
        return Ok((got, data));
    }
    if let Some(bad) = data.iter().position(|v| {
        if allow_nan {
            v.is_infinite()
        } else {
            !v.is_finite()
        }
    }) {
        return Err(PyValueError::new_err(format!(
            "{name}: non-finite value at flat index {bad}{}",
            if allow_nan {
                " (NaN marks a missing entry; infinity is not allowed)"
            } else {
                ""
            }
        )));
    }
    Ok((got, data))
}

/// The shape check and the data of [`read_borrowed`], without looking at the values (for
/// callers whose reader checks every value itself and names the bad one better).
pub fn read_layout<'a>(
    name: &str,
    a: &'a ArrayIn<'_>,
    shape: &[Option<usize>],
) -> PyResult<(Vec<usize>, Cow<'a, [f64]>)> {
    let got = a.shape().to_vec();
    let ok = got.len() == shape.len()
        && got
            .iter()
            .zip(shape)
            .all(|(g, s)| s.is_none_or(|s| s == *g));
    if !ok {
        let want: Vec<String> = shape
            .iter()
            .map(|s| s.map_or("n".to_string(), |v| v.to_string()))
            .collect();
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape ({}), got {:?}",
            want.join(", "),
            got
        )));
    }
    // A C-contiguous array is read in place; any other layout — Fortran order, whose flat
    // slice is column-major, or strided views — is copied element by element in logical
    // (row-major) order.
    let flat = if a.is_c_contiguous() {
        a.as_slice().ok()
    } else {
        None
    };
    let data: Cow<'a, [f64]> = match flat {
        Some(flat) => Cow::Borrowed(flat),
        None => Cow::Owned(a.as_array().iter().copied().collect()),
    };
    Ok((got, data))
}

/// A 3×4 camera argument.
pub fn mat34(name: &str, a: &ArrayIn<'_>) -> PyResult<Mat34> {
    let (_, d) = read(name, a, &[Some(3), Some(4)], false)?;
    Ok(Mat34::from_row_slice(&d))
}

/// A 3×3 matrix argument.
pub fn mat3(name: &str, a: &ArrayIn<'_>) -> PyResult<Mat3> {
    let (_, d) = read(name, a, &[Some(3), Some(3)], false)?;
    Ok(Mat3::from_row_slice(&d))
}

/// A 3-vector argument.
pub fn vec3(name: &str, a: &ArrayIn<'_>) -> PyResult<Vec3> {
    let (_, d) = read(name, a, &[Some(3)], false)?;
    Ok(Vec3::from_row_slice(&d))
}

/// A 4-vector argument.
pub fn vec4(name: &str, a: &ArrayIn<'_>) -> PyResult<Vec4> {
    let (_, d) = read(name, a, &[Some(4)], false)?;
    Ok(Vec4::from_row_slice(&d))
}

/// A stack of cameras `(m, 3, 4)`.
pub fn cameras(name: &str, a: &ArrayIn<'_>) -> PyResult<Vec<Mat34>> {
    let (_, d) = read(name, a, &[None, Some(3), Some(4)], false)?;
    Ok(d.chunks(12).map(Mat34::from_row_slice).collect())
}

/// A stack of cameras `(m, 3, 4)` in which an all-NaN block marks an unreconstructed view.
pub fn optional_cameras(name: &str, a: &ArrayIn<'_>) -> PyResult<Vec<Option<Mat34>>> {
    let (_, d) = read(name, a, &[None, Some(3), Some(4)], true)?;
    d.chunks(12)
        .enumerate()
        .map(
            |(i, c)| match (c.iter().all(|v| v.is_nan()), c.iter().any(|v| v.is_nan())) {
                (true, _) => Ok(None),
                (false, false) => Ok(Some(Mat34::from_row_slice(c))),
                _ => Err(PyValueError::new_err(format!(
                "{name}: camera {i} is partly NaN (an all-NaN block marks an unreconstructed view)"
            ))),
            },
        )
        .collect()
}

/// A new numpy array of `shape` from row-major `data`.
pub fn array<'py>(py: Python<'py>, shape: &[usize], data: Vec<f64>) -> Bound<'py, PyArrayDyn<f64>> {
    ArrayD::from_shape_vec(IxDyn(shape), data)
        .expect("shape matches data")
        .into_pyarray(py)
}

/// Column-major `data` of a `rows × cols` matrix as a numpy array of that shape, without
/// copying (a Fortran-ordered array).
pub fn column_major_array<'py>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
    data: Vec<f64>,
) -> Arr<'py> {
    ArrayD::from_shape_vec(IxDyn(&[cols, rows]), data)
        .expect("shape matches data")
        .reversed_axes()
        .into_pyarray(py)
}

/// Row-major data of a nalgebra matrix.
pub fn rows<R: nalgebra::Dim, C: nalgebra::Dim, S: nalgebra::RawStorage<f64, R, C>>(
    m: &nalgebra::Matrix<f64, R, C, S>,
) -> Vec<f64> {
    let mut v = Vec::with_capacity(m.nrows() * m.ncols());
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            v.push(m[(i, j)]);
        }
    }
    v
}

/// A 3×3 matrix as a numpy array.
pub fn out_mat3<'py>(py: Python<'py>, m: &Mat3) -> Bound<'py, PyArrayDyn<f64>> {
    array(py, &[3, 3], rows(m))
}

/// A 4×4 matrix as a numpy array.
pub fn out_mat4<'py>(py: Python<'py>, m: &Mat4) -> Bound<'py, PyArrayDyn<f64>> {
    array(py, &[4, 4], rows(m))
}

/// A 3×4 matrix as a numpy array.
pub fn out_mat34<'py>(py: Python<'py>, m: &Mat34) -> Bound<'py, PyArrayDyn<f64>> {
    array(py, &[3, 4], rows(m))
}

/// A vector as a numpy array.
pub fn out_vec<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArrayDyn<f64>> {
    array(py, &[v.len()], v.to_vec())
}

/// A serialized report as a Python object: objects become dicts, strings `str`, booleans
/// `bool`, integers `int`, other numbers `float`, `null` `None`; a non-empty array nested to
/// any depth with equal lengths whose leaves are all booleans becomes a numpy `bool` array,
/// one whose leaves are numbers (or `null`, read as NaN, at least one number) a `float64`
/// array (`int64` when every leaf is an integer); any other array a list.
pub fn json_to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, Some(u)) => u.into_pyobject(py)?.into_any(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Object(map) => {
            let d = PyDict::new(py);
            for (k, item) in map {
                d.set_item(k, json_to_py(py, item)?)?;
            }
            d.into_any()
        }
        Value::Array(items) => match rectangular(v) {
            Some((shape, Leaves::Bool)) => {
                let mut data = Vec::new();
                flatten(v, &mut |x| data.push(x.as_bool().unwrap_or(false)));
                ArrayD::from_shape_vec(IxDyn(&shape), data)
                    .expect("shape matches data")
                    .into_pyarray(py)
                    .into_any()
            }
            Some((shape, Leaves::Integer)) => {
                let mut data = Vec::new();
                flatten(v, &mut |x| data.push(x.as_i64().unwrap_or(0)));
                ArrayD::from_shape_vec(IxDyn(&shape), data)
                    .expect("shape matches data")
                    .into_pyarray(py)
                    .into_any()
            }
            Some((shape, Leaves::Float)) => {
                let mut data = Vec::new();
                flatten(v, &mut |x| data.push(x.as_f64().unwrap_or(f64::NAN)));
                array(py, &shape, data).into_any()
            }
            None => {
                let list = PyList::empty(py);
                for item in items {
                    list.append(json_to_py(py, item)?)?;
                }
                list.into_any()
            }
        },
    })
}

/// The kind of the leaves of a rectangular array.
#[derive(Clone, Copy, PartialEq)]
enum Leaves {
    Bool,
    Integer,
    Float,
}

/// The shape and leaf kind of a non-empty array nested with equal lengths whose leaves are
/// all booleans, or all numbers and `null`s (at least one number); `None` otherwise.
fn rectangular(v: &Value) -> Option<(Vec<usize>, Leaves)> {
    fn walk(v: &Value, depth: usize, shape: &mut Vec<usize>, kind: &mut Option<Leaves>) -> bool {
        match v {
            Value::Array(items) => {
                if items.is_empty() {
                    return false;
                }
                if shape.len() == depth {
                    shape.push(items.len());
                } else if shape.get(depth) != Some(&items.len()) {
                    return false;
                }
                items.iter().all(|x| walk(x, depth + 1, shape, kind))
            }
            leaf => {
                if depth != shape.len() {
                    return false;
                }
                let this = match leaf {
                    Value::Bool(_) => Leaves::Bool,
                    Value::Number(n) if n.is_f64() => Leaves::Float,
                    Value::Number(_) => Leaves::Integer,
                    Value::Null => return *kind != Some(Leaves::Bool),
                    _ => return false,
                };
                *kind = match (*kind, this) {
                    (None, k) => Some(k),
                    (Some(a), b) if a == b => Some(a),
                    (Some(Leaves::Bool), _) | (_, Leaves::Bool) => return false,
                    _ => Some(Leaves::Float),
                };
                true
            }
        }
    }
    let mut shape = Vec::new();
    let mut kind = None;
    if !walk(v, 0, &mut shape, &mut kind) {
        return None;
    }
    // A null leaf makes the array a float one; no number at all makes it a list.
    let mut has_null = false;
    flatten(v, &mut |x| has_null |= x.is_null());
    match kind {
        Some(Leaves::Bool) if has_null => None,
        Some(Leaves::Integer) if has_null => Some((shape, Leaves::Float)),
        Some(k) => Some((shape, k)),
        None => None,
    }
}

/// Visit the leaves of a nested array in row-major order.
fn flatten(v: &Value, visit: &mut impl FnMut(&Value)) {
    match v {
        Value::Array(items) => items.iter().for_each(|x| flatten(x, visit)),
        leaf => visit(leaf),
    }
}
