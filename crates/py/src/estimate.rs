//! Estimation of matching tensors from correspondences: fundamental matrix, plane homography,
//! essential matrix, trifocal and quadrifocal tensors, and batched two-view estimation.
//!
//! Thin wrappers over `mvg::estimate`: every function takes pixel coordinates `(n, 2)`, the
//! method's name and flat keyword options, which one parser ([`Options`] and the `*_method`
//! functions) turns into the core's typed method; an option that means nothing for that
//! function and method is refused with a `ValueError` naming it. The estimation runs with the
//! GIL released, and the `info` dict is made from the serialized info type
//! ([`crate::convert::json_to_py`]).
//! Orientation (docs/conventions.md): `x_jᵀ F x_i = 0`, `x_j ≃ H x_i`, `x̂_jᵀ E x̂_i = 0`,
//! trifocal tensors based in view i; every model is scaled to unit Frobenius norm.

use crate::convert::{array, json_to_py, mat3, read, rows, Arr, ArrayIn, OrPy};
use mvg_core::estimate::fundamental::{OptimalMethod, OptimalOptions};
use mvg_core::estimate::robust::{GateRules, RobustFundamentalOptions, RobustOptions};
use mvg_core::estimate::trifocal::TrifocalOptions;
use mvg_core::estimate::{
    self as est, EssentialMethod, Estimate, EstimationMethod, FitInfo, FundamentalMethod,
    HomographyMethod, OptimalEssentialOptions, QuadrifocalMethod, RefineOptions, RobustEstimation,
    TrifocalMethod,
};
use mvg_core::geom::{Mat3, Vec2};
use mvg_core::optimize::{Loss, SolverOptions};
use mvg_core::MvgError;
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{IntoPyArray, PyArrayDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;
use serde::Serialize;

const LOSSES: &[&str] = &["squared", "huber", "cauchy", "total"];

/// The keyword options of one call. The parser of the call's method takes those the method
/// uses, one by one; [`Options::finish`] then refuses any left over, which mean nothing for
/// that call.
struct Options<'py> {
    given: Vec<(String, Bound<'py, PyAny>)>,
    taken: Vec<&'static str>,
}

impl<'py> Options<'py> {
    fn new(kwargs: Option<&Bound<'py, PyDict>>) -> PyResult<Self> {
        let mut given = Vec::new();
        if let Some(d) = kwargs {
            for (k, v) in d.iter() {
                given.push((k.extract::<String>()?, v));
            }
        }
        Ok(Self {
            given,
            taken: Vec::new(),
        })
    }

    /// The option `name` if given, converted to `T`; a conversion error names it.
    fn take<T: FromPyObjectOwned<'py>>(&mut self, name: &'static str) -> PyResult<Option<T>> {
        self.taken.push(name);
        let Some(at) = self.given.iter().position(|(k, _)| k == name) else {
            return Ok(None);
        };
        let (_, value) = self.given.remove(at);
        value.extract::<T>().map(Some).map_err(|e| {
            let e: PyErr = e.into();
            let py = value.py();
            PyErr::from_type(e.get_type(py), format!("{name}: {}", e.value(py)))
        })
    }

    /// The option `name`, or `default` when it is not given.
    fn take_or<T: FromPyObjectOwned<'py>>(
        &mut self,
        name: &'static str,
        default: T,
    ) -> PyResult<T> {
        Ok(self.take(name)?.unwrap_or(default))
    }

    /// Refuse the options no parser took: they mean nothing for `function` with `method`.
    fn finish(self, function: &str, method: &str) -> PyResult<()> {
        match self.given.first() {
            None => Ok(()),
            Some((name, _)) => Err(PyValueError::new_err(format!(
                "{name}: not an option of {function} with method {method:?} (its options: {})",
                self.taken.join(", ")
            ))),
        }
    }
}

/// `name: reason` for an invalid option found by the core's checks.
fn option_error(e: MvgError) -> PyErr {
    match e {
        MvgError::InvalidInput { reason, location } => {
            let name = location
                .file
                .trim_start_matches("argument ")
                .replace('`', "");
            PyValueError::new_err(format!("{name}: {reason}"))
        }
        other => crate::convert::to_py(other),
    }
}

/// The noise level σ (px per coordinate) of every call, default 1.
fn sigma(o: &mut Options<'_>) -> PyResult<f64> {
    let sigma: f64 = o.take_or("sigma", 1.0)?;
    if !(sigma.is_finite() && sigma > 0.0) {
        return Err(PyValueError::new_err(format!(
            "sigma: the noise level must be finite and > 0, got {sigma}"
        )));
    }
    Ok(sigma)
}

/// A robust kernel by name; `scale` is Huber's / Cauchy's `s` or the total-distribution `β`.
pub(crate) fn parse_loss(name: &str, scale: f64) -> PyResult<Loss> {
    let loss = match name.to_ascii_lowercase().as_str() {
        "squared" => return Ok(Loss::Squared),
        "huber" => Loss::Huber { scale },
        "cauchy" => Loss::Cauchy { scale },
        "total" => Loss::TotalDistribution { beta: scale },
        _ => {
            return Err(PyValueError::new_err(format!(
                "loss: unknown loss {name:?}; use one of {}",
                LOSSES.join(", ")
            )))
        }
    };
    if !(scale.is_finite() && scale > 0.0) {
        return Err(PyValueError::new_err(format!(
            "loss_scale: must be finite and > 0 for the {name} loss, got {scale}"
        )));
    }
    Ok(loss)
}

/// `max_iterations` (default 100) and, with `loss`, the kernel (`loss`, `loss_scale`).
fn solver(o: &mut Options<'_>, loss: bool) -> PyResult<SolverOptions> {
    let defaults = SolverOptions::default();
    let mut solver = SolverOptions {
        max_iterations: o.take_or("max_iterations", defaults.max_iterations)?,
        ..defaults
    };
    if loss {
        let name: String = o.take_or("loss", "squared".to_string())?;
        solver.loss = parse_loss(&name, o.take_or("loss_scale", 1.0)?)?;
    }
    Ok(solver)
}

/// `optimal` (`"direct"` or `"reduced"`, default direct).
fn optimal_method(o: &mut Options<'_>) -> PyResult<OptimalMethod> {
    let name: String = o.take_or("optimal", "direct".to_string())?;
    name.parse().map_err(option_error)
}

/// The options of an optimal two-view fit.
fn optimal_options(o: &mut Options<'_>) -> PyResult<OptimalOptions> {
    Ok(OptimalOptions {
        method: optimal_method(o)?,
        solver: solver(o, true)?,
        initial: None,
    })
}

/// The robust search's options for `n` correspondences.
fn search_options(o: &mut Options<'_>, n: usize) -> PyResult<RobustOptions> {
    let defaults = RobustOptions::default();
    let scores = match o.take::<ArrayIn<'_>>("scores")? {
        Some(s) => Some(read("scores", &s, &[Some(n)], false)?.1),
        None => None,
    };
    Ok(RobustOptions {
        seed: o.take_or("seed", defaults.seed)?,
        confidence: o.take_or("confidence", defaults.confidence)?,
        max_trials: o.take_or("max_trials", defaults.max_trials)?,
        threshold_quantile: o.take_or("threshold_quantile", defaults.threshold_quantile)?,
        sprt: o.take_or("sprt", defaults.sprt)?,
        local_optimization: o.take_or("local_optimization", defaults.local_optimization)?,
        scores,
        ..defaults
    })
}

/// `refine` (default true) and, when on, the refit's `optimal` and `max_iterations`.
fn refine_options(o: &mut Options<'_>) -> PyResult<Option<RefineOptions>> {
    if !o.take_or("refine", true)? {
        return Ok(None);
    }
    Ok(Some(RefineOptions {
        method: optimal_method(o)?,
        solver: solver(o, false)?,
    }))
}

/// The robust search's options for `n` correspondences and the refit's.
fn robust_estimation(
    o: &mut Options<'_>,
    n: usize,
) -> PyResult<RobustEstimation<RobustOptions, RefineOptions>> {
    Ok(RobustEstimation {
        search: search_options(o, n)?,
        refine: refine_options(o)?,
    })
}

/// `parallax_gate`: the gate's rules by name (`"off"`, `"cheirality"`, `"depth_and_relief"`,
/// the default), or `True` (the default rules) / `False` (off).
fn gate_rules(o: &mut Options<'_>) -> PyResult<GateRules> {
    let Some(value) = o.take::<Bound<'_, PyAny>>("parallax_gate")? else {
        return Ok(GateRules::default());
    };
    if let Ok(on) = value.extract::<bool>() {
        return Ok(if on {
            GateRules::default()
        } else {
            GateRules::Off
        });
    }
    let name: String = value.extract().map_err(|_| {
        PyValueError::new_err(format!(
            "parallax_gate: expected one of {} or a bool, got {value}",
            GateRules::NAMES.join(", ")
        ))
    })?;
    name.parse().map_err(option_error)
}

/// A method of the core's estimation API as a Python call gives it: a name and the keyword
/// options that method takes.
trait Method: EstimationMethod {
    /// The method `name` with the options it takes for `n` correspondences.
    fn parse(name: &str, o: &mut Options<'_>, n: usize) -> PyResult<Self>;
}

impl Method for FundamentalMethod {
    fn parse(name: &str, o: &mut Options<'_>, n: usize) -> PyResult<Self> {
        Ok(match name.parse().map_err(option_error)? {
            FundamentalMethod::Optimal(_) => FundamentalMethod::Optimal(optimal_options(o)?),
            FundamentalMethod::Robust(_) => {
                let search = RobustFundamentalOptions {
                    search: search_options(o, n)?,
                    parallax_gate: gate_rules(o)?,
                };
                let refine = refine_options(o)?;
                FundamentalMethod::Robust(RobustEstimation { search, refine })
            }
            closed_form => closed_form,
        })
    }
}

impl Method for HomographyMethod {
    fn parse(name: &str, o: &mut Options<'_>, n: usize) -> PyResult<Self> {
        Ok(match name.parse().map_err(option_error)? {
            HomographyMethod::Optimal(_) => HomographyMethod::Optimal(optimal_options(o)?),
            HomographyMethod::Robust(_) => HomographyMethod::Robust(robust_estimation(o, n)?),
            closed_form => closed_form,
        })
    }
}

impl Method for EssentialMethod {
    fn parse(name: &str, o: &mut Options<'_>, n: usize) -> PyResult<Self> {
        Ok(match name.parse().map_err(option_error)? {
            EssentialMethod::Optimal(_) => {
                let (method, solver) = (optimal_method(o)?, solver(o, true)?);
                EssentialMethod::Optimal(OptimalEssentialOptions {
                    refine: mvg_core::estimate::essential::EssentialOptions { method, solver },
                    start: search_options(o, n)?,
                })
            }
            EssentialMethod::Robust(_) => EssentialMethod::Robust(robust_estimation(o, n)?),
            closed_form => closed_form,
        })
    }
}

// The trifocal optimal fit has no reduced form, so no `optimal`.
impl Method for TrifocalMethod {
    fn parse(name: &str, o: &mut Options<'_>, n: usize) -> PyResult<Self> {
        Ok(match name.parse().map_err(option_error)? {
            TrifocalMethod::Optimal(_) => TrifocalMethod::Optimal(TrifocalOptions {
                solver: solver(o, true)?,
                ..TrifocalOptions::default()
            }),
            TrifocalMethod::Robust(_) => {
                let search = search_options(o, n)?;
                let refine = if o.take_or("refine", true)? {
                    Some(TrifocalOptions {
                        solver: solver(o, false)?,
                        ..TrifocalOptions::default()
                    })
                } else {
                    None
                };
                TrifocalMethod::Robust(RobustEstimation { search, refine })
            }
            closed_form => closed_form,
        })
    }
}

// The quadrifocal method takes no options.
impl Method for QuadrifocalMethod {
    fn parse(name: &str, _o: &mut Options<'_>, _n: usize) -> PyResult<Self> {
        name.parse().map_err(option_error)
    }
}

/// The noise level and the method of a call of `function` for `n` correspondences: `sigma`,
/// the method `name` with its options, none left over, and the core's check of them.
fn sigma_and_method<M: Method>(
    function: &str,
    name: &str,
    options: Option<&Bound<'_, PyDict>>,
    n: usize,
) -> PyResult<(f64, M)> {
    let mut o = Options::new(options)?;
    let sigma = sigma(&mut o)?;
    let method = M::parse(name, &mut o, n)?;
    o.finish(function, method.name())?;
    method.validate(n).map_err(option_error)?;
    Ok((sigma, method))
}

/// One estimation call of `function` on the point lists `xs`: the noise level and the method
/// from its `name` and the options ([`sigma_and_method`]), then `run` with the GIL released, its
/// model as an array of `shape` and its info as a dict.
fn estimate<'py, M: Method + Sync, I: Serialize + Send>(
    py: Python<'py>,
    (function, name, options): (&str, &str, Option<&Bound<'py, PyDict>>),
    xs: Vec<Vec<Vec2>>,
    shape: &[usize],
    run: impl FnOnce(&[Vec<Vec2>], f64, &M) -> mvg_core::Result<(Vec<f64>, I)> + Send,
) -> PyResult<(Arr<'py>, Bound<'py, PyAny>)> {
    let (sigma, method) = sigma_and_method(function, name, options, xs[0].len())?;
    let (model, info) = py.detach(|| run(&xs, sigma, &method)).or_py()?;
    result(py, shape, model, &info)
}

/// Pixel points `(n, 2)`, finite.
pub(crate) fn points2(name: &str, x: &ArrayIn<'_>) -> PyResult<Vec<Vec2>> {
    let (_, d) = read(name, x, &[None, Some(2)], false)?;
    Ok(d.chunks(2).map(|c| Vec2::new(c[0], c[1])).collect())
}

/// Point lists that must hold as many points as the first one.
fn point_lists(named: &[(&str, &ArrayIn<'_>)]) -> PyResult<Vec<Vec<Vec2>>> {
    let lists = named
        .iter()
        .map(|(name, x)| points2(name, x))
        .collect::<PyResult<Vec<_>>>()?;
    let n = lists[0].len();
    for ((name, _), l) in named.iter().zip(&lists).skip(1) {
        if l.len() != n {
            return Err(PyValueError::new_err(format!(
                "{name}: expected {n} points like {}, got {}",
                named[0].0,
                l.len()
            )));
        }
    }
    Ok(lists)
}

fn bool_array<'py>(
    py: Python<'py>,
    shape: &[usize],
    data: Vec<bool>,
) -> Bound<'py, PyArrayDyn<bool>> {
    ArrayD::from_shape_vec(IxDyn(shape), data)
        .expect("shape matches data")
        .into_pyarray(py)
}

fn int_array<'py>(py: Python<'py>, data: Vec<i64>) -> Bound<'py, PyArrayDyn<i64>> {
    let n = data.len();
    ArrayD::from_shape_vec(IxDyn(&[n]), data)
        .expect("shape matches data")
        .into_pyarray(py)
}

/// The model as an array of `shape` and the info dict made from the serialized info.
fn result<'py>(
    py: Python<'py>,
    shape: &[usize],
    model: Vec<f64>,
    info: &impl Serialize,
) -> PyResult<(Arr<'py>, Bound<'py, PyAny>)> {
    let value = serde_json::to_value(info)
        .map_err(|e| PyValueError::new_err(format!("info: not serializable: {e}")))?;
    Ok((array(py, shape, model), json_to_py(py, &value)?))
}

/// A Python function of two point arrays `$a`, `$b`, the method name (default `$default`)
/// and its keyword options, returning a model array and an info object of type `$info`: the
/// signature the single and the batched two-view estimations share.
macro_rules! two_view_fn {
    (
        $(#[$doc:meta])*
        $name:ident($py:ident, $a:ident, $b:ident, $method:ident = $default:tt, $options:ident)
            -> $info:ty $body:block
    ) => {
        $(#[$doc])*
        #[pyfunction]
        #[pyo3(signature = ($a, $b, $method=$default, **$options))]
        pub fn $name<'py>(
            $py: Python<'py>,
            $a: ArrayIn<'py>,
            $b: ArrayIn<'py>,
            $method: &str,
            $options: Option<&Bound<'py, PyDict>>,
        ) -> PyResult<(Arr<'py>, Bound<'py, $info>)> $body
    };
}

/// A two-view `call` (function, method name, options): pixel pairs `xi`, `xj` `(n, 2)` and
/// the model (3, 3) the core's `estimator` fits to them ([`estimate`]).
fn two_view<'py, M, I>(
    py: Python<'py>,
    call: (&str, &str, Option<&Bound<'py, PyDict>>),
    (xi, xj): (ArrayIn<'py>, ArrayIn<'py>),
    estimator: impl Fn(&[Vec2], &[Vec2], f64, &M) -> mvg_core::Result<Estimate<Mat3, I>> + Sync,
) -> PyResult<(Arr<'py>, Bound<'py, PyAny>)>
where
    M: Method + Sync,
    I: Serialize + Send,
{
    let xs = point_lists(&[("xi", &xi), ("xj", &xj)])?;
    let run = |xs: &[Vec<Vec2>], sigma, method: &M| {
        estimator(&xs[0], &xs[1], sigma, method).map(|e| (rows(&e.model), e.info))
    };
    estimate(py, call, xs, &[3, 3], run)
}

two_view_fn! {
    /// Fundamental matrix `F` (3, 3) with `x_jᵀ F x_i = 0` from pixel pairs `xi`, `xj`
    /// `(n, 2)`.
    ///
    /// Methods: `"7point"` (exactly 7 pairs; `F` is the first root, `info["roots"]` holds all
    /// 1 or 3), `"8point"` (normalized, rank 2), `"optimal"` (gold standard or Sampson per
    /// `optimal`, with the 9×9 covariance of `F.ravel()`, rank 7), `"robust"` (LO-MSAC with
    /// DEGENSAC and GRIC, then the total-distribution M-estimator; `info["inliers"]`).
    /// `parallax_gate` (robust only) names the rules of the parallax gate: `"cheirality"`
    /// drops matches whose oriented epipolar constraint puts the world point behind a camera;
    /// `"depth_and_relief"` (the default, also `True`) also those whose projective depth
    /// ratio or position along the epipolar line lies far outside the scene's (a match at one
    /// epipole but far from the other, or far off the scene's relief); `"off"` (also `False`)
    /// keeps them. They are counted in `info["degeneracy"]["parallax_gated"]` (the relief
    /// ones also in `["relief_gated"]`). Options the method does not use raise `ValueError`.
    /// `F` has unit Frobenius norm and its largest-magnitude entry positive.
    estimate_fundamental(py, xi, xj, method = "8point", options) -> PyAny {
        let call = ("estimate_fundamental", method, options);
        two_view(py, call, (xi, xj), est::estimate_fundamental)
    }
}

two_view_fn! {
    /// Plane homography `H` (3, 3) with `x_j ≃ H x_i` from pixel pairs `(n, 2)`.
    ///
    /// Methods: `"dlt"` (normalized), `"optimal"` (gold standard or Sampson, with the 9×9
    /// covariance), `"robust"` (LO-MSAC, then the total-distribution M-estimator). Unit
    /// Frobenius norm, `H[2, 2] > 0`. Collinear points raise `DegenerateError`; options the
    /// method does not use raise `ValueError`.
    estimate_homography(py, xi, xj, method = "dlt", options) -> PyAny {
        let call = ("estimate_homography", method, options);
        two_view(py, call, (xi, xj), est::estimate_homography)
    }
}

/// Essential matrix `E = [t]× R` (3, 3, unit Frobenius norm) of cameras with intrinsics `K`
/// (view i) and `K2` (view j; default `K`) from pixel pairs: `x̂_jᵀ E x̂_i = 0`, `x̂ = K⁻¹ x`,
/// `X_j = R X_i + t`. `info["R"]`, `info["t"]` hold the pose chosen by cheirality.
///
/// Methods: `"5point"` (exactly 5 pairs; all roots in `info["roots"]`), `"8point"`,
/// `"optimal"` (on the essential manifold; 5×5 pose covariance; its 5-point start takes the
/// search options), `"robust"`.
#[pyfunction]
#[pyo3(signature = (xi, xj, K, method="8point", *, K2=None, **options))]
#[allow(non_snake_case)]
pub fn estimate_essential<'py>(
    py: Python<'py>,
    xi: ArrayIn<'py>,
    xj: ArrayIn<'py>,
    K: ArrayIn<'py>,
    method: &str,
    K2: Option<ArrayIn<'py>>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<(Arr<'py>, Bound<'py, PyAny>)> {
    let xs = point_lists(&[("xi", &xi), ("xj", &xj)])?;
    let ki = mat3("K", &K)?;
    let kj = match &K2 {
        Some(k) => mat3("K2", k)?,
        None => ki,
    };
    let run = |xs: &[Vec<Vec2>], sigma, method: &EssentialMethod| {
        est::estimate_essential(&xs[0], &xs[1], &ki, &kj, sigma, method)
            .map(|e| (rows(&e.model), e.info))
    };
    let call = ("estimate_essential", method, options);
    estimate(py, call, xs, &[3, 3], run)
}

/// Trifocal tensor `T` (3, 3, 3) based in view i from pixel triples `(n, 2)`, unit Frobenius
/// norm, `T[a][b][c] = (−1)^a det[P_i without row a; row b of P_j; row c of P_k]` for the
/// cameras `info["cameras"]` (3, 3, 4) that reproduce it.
///
/// Methods: `"linear"` (normalized, ≥ 7 triples, constraints not enforced), `"algebraic"`
/// (consistent, algebraic error), `"optimal"` (consistent gold standard), `"robust"` (LO-MSAC,
/// then the optimal estimator with the total-distribution kernel on the search's inliers and on
/// the triples consistent with both robust two-view geometries, the lower truncated cost
/// winning).
#[pyfunction]
#[pyo3(signature = (xi, xj, xk, method="linear", **options))]
pub fn estimate_trifocal<'py>(
    py: Python<'py>,
    xi: ArrayIn<'py>,
    xj: ArrayIn<'py>,
    xk: ArrayIn<'py>,
    method: &str,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<(Arr<'py>, Bound<'py, PyAny>)> {
    let xs = point_lists(&[("xi", &xi), ("xj", &xj), ("xk", &xk)])?;
    let run = |xs: &[Vec<Vec2>], sigma, method: &TrifocalMethod| {
        est::estimate_trifocal(&xs[0], &xs[1], &xs[2], sigma, method)
            .map(|e| (e.model.to_array().to_vec(), e.info))
    };
    let call = ("estimate_trifocal", method, options);
    estimate(py, call, xs, &[3, 3, 3], run)
}

/// Quadrifocal tensor `Q` (3, 3, 3, 3) from ≥ 6 pixel quadruples (method `"linear"`, the only
/// one): normalized linear estimate, unit Frobenius norm, internal constraints not enforced.
/// `Q[a][b][c][d] = det[row a of P1; row b of P2; row c of P3; row d of P4]` up to scale for
/// the cameras `info["cameras"]` (4, 3, 4) recovered from it (absent with a warning when
/// recovery fails).
#[pyfunction]
#[pyo3(signature = (x1, x2, x3, x4, method="linear", **options))]
pub fn estimate_quadrifocal<'py>(
    py: Python<'py>,
    x1: ArrayIn<'py>,
    x2: ArrayIn<'py>,
    x3: ArrayIn<'py>,
    x4: ArrayIn<'py>,
    method: &str,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<(Arr<'py>, Bound<'py, PyAny>)> {
    let xs = point_lists(&[("x1", &x1), ("x2", &x2), ("x3", &x3), ("x4", &x4)])?;
    let run = |xs: &[Vec<Vec2>], sigma, method: &QuadrifocalMethod| {
        est::estimate_quadrifocal([&xs[0], &xs[1], &xs[2], &xs[3]], sigma, method)
            .map(|e| (e.model.q.to_vec(), e.info))
    };
    let call = ("estimate_quadrifocal", method, options);
    estimate(py, call, xs, &[3, 3, 3, 3], run)
}

/// A batch of B two-view problems with n correspondences each.
struct PairBatch {
    xi: Vec<Vec<Vec2>>,
    xj: Vec<Vec<Vec2>>,
    n: usize,
}

/// `(B, n, 2)` stacks of pixel points, both of the same shape, as per-pair point lists.
fn point_stacks(xis: &ArrayIn<'_>, xjs: &ArrayIn<'_>) -> PyResult<PairBatch> {
    let (si, di) = read("xis", xis, &[None, None, Some(2)], false)?;
    let (sj, dj) = read("xjs", xjs, &[None, None, Some(2)], false)?;
    if si != sj {
        return Err(PyValueError::new_err(format!(
            "xjs: expected shape {si:?} like xis, got {sj:?}"
        )));
    }
    let n = si[1];
    let split = |d: &[f64]| -> Vec<Vec<Vec2>> {
        if n == 0 {
            return vec![Vec::new(); si[0]];
        }
        d.chunks(2 * n)
            .map(|pair| pair.chunks(2).map(|c| Vec2::new(c[0], c[1])).collect())
            .collect()
    };
    Ok(PairBatch {
        xi: split(&di),
        xj: split(&dj),
        n,
    })
}

/// Run the two-view estimation `estimator` of `function` on every pair of the `(B, n, 2)`
/// stacks `xis`, `xjs`, in parallel, and pack the results.
///
/// Each pair runs exactly as a single call with the same options would (same seed), and the
/// results are collected in pair order, so the output does not depend on the thread count.
/// A failing pair yields NaN entries, `ok = False` and its message in `errors`; the robust
/// method's info also holds the inlier masks.
fn run_batch<'py, M: Method + Sync>(
    py: Python<'py>,
    function: &str,
    (xis, xjs): (ArrayIn<'py>, ArrayIn<'py>),
    method: &str,
    options: Option<&Bound<'py, PyDict>>,
    estimator: impl Fn(&[Vec2], &[Vec2], f64, &M) -> mvg_core::Result<(Mat3, FitInfo)> + Sync,
) -> PyResult<(Arr<'py>, Bound<'py, PyDict>)> {
    let batch = point_stacks(&xis, &xjs)?;
    let (sigma, method) = sigma_and_method::<M>(function, method, options, batch.n)?;
    let robust = method.name() == "robust";
    let estimator = |a: &[Vec2], b: &[Vec2]| estimator(a, b, sigma, &method);
    let PairBatch { xi, xj, n } = batch;
    let results: Vec<mvg_core::Result<(Mat3, FitInfo)>> = py.detach(|| {
        xi.par_iter()
            .zip(xj.par_iter())
            .map(|(a, b)| estimator(a, b))
            .collect()
    });
    let b = results.len();
    let mut models = Vec::with_capacity(9 * b);
    let (mut cost, mut rms) = (Vec::with_capacity(b), Vec::with_capacity(b));
    let mut iterations = Vec::with_capacity(b);
    let mut ok = Vec::with_capacity(b);
    let mut inliers = Vec::with_capacity(if robust { b * n } else { 0 });
    let mut inlier_count = Vec::with_capacity(b);
    let errors = PyList::empty(py);
    for r in &results {
        match r {
            Ok((model, fit)) => {
                models.extend(rows(model));
                cost.push(fit.cost);
                rms.push(fit.rms_px);
                iterations.push(fit.iterations as i64);
                ok.push(true);
                if robust {
                    let mask = fit.inliers.clone().unwrap_or_else(|| vec![false; n]);
                    inlier_count.push(mask.iter().filter(|v| **v).count() as i64);
                    inliers.extend(mask);
                }
                errors.append(py.None())?;
            }
            Err(err) => {
                models.extend([f64::NAN; 9]);
                cost.push(f64::NAN);
                rms.push(f64::NAN);
                iterations.push(0);
                ok.push(false);
                if robust {
                    inlier_count.push(0);
                    inliers.extend(std::iter::repeat_n(false, n));
                }
                errors.append(err.to_string())?;
            }
        }
    }
    let d = PyDict::new(py);
    d.set_item("method", method.name())?;
    d.set_item("cost", array(py, &[b], cost))?;
    d.set_item("rms_px", array(py, &[b], rms))?;
    d.set_item("iterations", int_array(py, iterations))?;
    d.set_item("ok", bool_array(py, &[b], ok))?;
    d.set_item("errors", errors)?;
    if robust {
        d.set_item("inliers", bool_array(py, &[b, n], inliers))?;
        d.set_item("inlier_count", int_array(py, inlier_count))?;
    }
    Ok((array(py, &[b, 3, 3], models), d))
}

two_view_fn! {
    /// Fundamental matrices `Fs` (B, 3, 3) of B pairs `xis`, `xjs` (B, n, 2), computed in
    /// parallel with the GIL released; each equals `estimate_fundamental(xis[b], xjs[b], …)`.
    ///
    /// `info`: `method`, `cost`, `rms_px` (B,), `iterations` (B,) int, `ok` (B,) bool, `errors`
    /// (list of str or None); for `"robust"` also `inliers` (B, n) bool and `inlier_count` (B,).
    /// A failing pair does not fail the batch: its `F` is NaN. Bad arguments raise `ValueError`.
    estimate_fundamental_batch(py, xis, xjs, method = "8point", options) -> PyDict {
        let run = |a: &[Vec2], b: &[Vec2], sigma, m: &FundamentalMethod| {
            est::estimate_fundamental(a, b, sigma, m).map(|e| (e.model, e.info.fit))
        };
        run_batch(py, "estimate_fundamental_batch", (xis, xjs), method, options, run)
    }
}

two_view_fn! {
    /// Homographies `Hs` (B, 3, 3) of B pairs `xis`, `xjs` (B, n, 2), in parallel with the GIL
    /// released; each equals `estimate_homography(xis[b], xjs[b], …)`. `info` as for
    /// [`estimate_fundamental_batch`].
    estimate_homography_batch(py, xis, xjs, method = "dlt", options) -> PyDict {
        let run = |a: &[Vec2], b: &[Vec2], sigma, m: &HomographyMethod| {
            est::estimate_homography(a, b, sigma, m).map(|e| (e.model, e.info.fit))
        };
        run_batch(py, "estimate_homography_batch", (xis, xjs), method, options, run)
    }
}
