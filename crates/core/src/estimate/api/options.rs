//! What the method enums carry beside the per-model options: the robust estimation (search and
//! refit), the refit's options, the check every options type passes before it is used, and
//! the parsing of method names.

use crate::error::{MvgError, Result};
use crate::estimate::fundamental::{OptimalMethod, OptimalOptions};
use crate::estimate::robust::{chi2_quantile, RobustFundamentalOptions, RobustOptions};
use crate::estimate::trifocal::TrifocalOptions;
use crate::optimize::{Loss, SolverOptions};
use std::str::FromStr;

/// Options that check themselves as a whole before the estimation that uses them (as Ceres'
/// `Solver::Options::IsValid`), for the `n` correspondences they will serve.
pub trait Validate {
    /// [`MvgError::InvalidInput`] naming the first invalid option.
    fn validate_for(&self, n: usize) -> Result<()>;
}

impl Validate for RobustOptions {
    fn validate_for(&self, n: usize) -> Result<()> {
        self.validate(n)
    }
}

impl Validate for RobustFundamentalOptions {
    fn validate_for(&self, n: usize) -> Result<()> {
        self.validate(n)
    }
}

impl Validate for OptimalOptions {
    fn validate_for(&self, _: usize) -> Result<()> {
        self.validate()
    }
}

impl Validate for TrifocalOptions {
    fn validate_for(&self, _: usize) -> Result<()> {
        self.validate()
    }
}

impl Validate for RefineOptions {
    fn validate_for(&self, _: usize) -> Result<()> {
        self.validate()
    }
}

/// Checks solver options: a valid loss, at least one iteration, tolerances finite and `≥ 0`,
/// initial damping finite and `> 0`.
pub(crate) fn validate_solver(solver: &SolverOptions) -> Result<()> {
    solver.loss.validate()?;
    if solver.max_iterations == 0 {
        return Err(MvgError::argument("max_iterations", "must be at least 1"));
    }
    for (name, v) in [
        ("cost_tolerance", solver.cost_tolerance),
        ("step_tolerance", solver.step_tolerance),
        ("gradient_tolerance", solver.gradient_tolerance),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(MvgError::argument(
                name,
                format!("must be finite and ≥ 0, got {v}"),
            ));
        }
    }
    if !(solver.initial_damping.is_finite() && solver.initial_damping > 0.0) {
        return Err(MvgError::argument(
            "initial_damping",
            format!("must be finite and > 0, got {}", solver.initial_damping),
        ));
    }
    Ok(())
}

/// The M-estimator refit of a robust consensus: the optimal estimator, started from the
/// search's model, over **all** correspondences under the total-distribution cost
/// `ρ(z) = −2 ln((e^{−z/2} + β)/(1 + β))` of a Gaussian inlier peak on a uniform outlier
/// background (Triggs, *Optimal estimation of matching constraints*, SMILE'98, §2.3 and
/// §4.4), with `β` set from the search's inlier share and the image extent and limited to
/// `e^{−t²/2}`, so that the cost saturates at the inlier threshold `t² = χ²_r(q)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RefineOptions {
    /// Reduced (Sampson) or direct (gold standard, the default) refit.
    pub method: OptimalMethod,
    /// Iteration limit and tolerances of the refit. Its `loss` must stay squared: the refit's
    /// kernel is the total-distribution one fitted to the consensus.
    pub solver: SolverOptions,
}

impl RefineOptions {
    /// Check the options as a whole: [`MvgError::InvalidInput`] for an invalid solver or a
    /// loss other than squared (the refit chooses its own).
    pub fn validate(&self) -> Result<()> {
        validate_refit_solver(&self.solver)
    }
}

/// Checks the solver of a robust refit: valid, and with the squared loss, which the refit
/// replaces by its total-distribution kernel.
pub(super) fn validate_refit_solver(solver: &SolverOptions) -> Result<()> {
    validate_solver(solver)?;
    if solver.loss != Loss::Squared {
        return Err(MvgError::argument(
            "loss",
            "the refit of a robust estimate uses the total-distribution kernel; leave the \
             solver's loss squared",
        ));
    }
    Ok(())
}

/// A robust estimation: the hypothesize-and-verify search (options `S`) and, unless `refine`
/// is `None`, the M-estimator refit of its consensus (options `R`; [`RefineOptions`]).
#[derive(Debug, Clone, PartialEq)]
pub struct RobustEstimation<S, R = RefineOptions> {
    /// The search (seed, confidence, `max_trials`, threshold quantile, PROSAC scores…).
    pub search: S,
    /// The refit of the consensus (default on); `None` returns the search's model and mask.
    pub refine: Option<R>,
}

impl<S: Default, R: Default> Default for RobustEstimation<S, R> {
    fn default() -> Self {
        Self {
            search: S::default(),
            refine: Some(R::default()),
        }
    }
}

impl<S: Validate, R: Validate> Validate for RobustEstimation<S, R> {
    fn validate_for(&self, n: usize) -> Result<()> {
        self.search.validate_for(n)?;
        self.refine.as_ref().map_or(Ok(()), |r| r.validate_for(n))
    }
}

/// The total-distribution kernel of a Gaussian inlier peak on a uniform outlier background:
/// for `r`-dimensional σ-normalized residuals, an outlier fraction `ε` and outliers spread
/// over an extent `W` px, `β = (2π)^{r/2} ε σʳ / ((1 − ε) Wʳ)` (the outlier density over the
/// inlier peak density), limited to `e^{−t²/2}` (`t²` the χ²_r threshold at `quantile`) so that
/// it never weighs inliers less than a hard threshold would.
pub(super) fn total_distribution(
    dof: usize,
    quantile: f64,
    sigma_px: f64,
    inlier_fraction: f64,
    extent_px: f64,
) -> Loss {
    let t2 = chi2_quantile(dof, quantile);
    let eps = (1.0 - inlier_fraction).clamp(1e-3, 0.99);
    let r = dof as f64;
    let ratio = (sigma_px / extent_px.max(sigma_px)).powf(r);
    let beta = (2.0 * std::f64::consts::PI).powf(0.5 * r) * eps / (1.0 - eps) * ratio;
    Loss::TotalDistribution {
        beta: beta.clamp(1e-12, (-0.5 * t2).exp()),
    }
}

/// Defines a method enum from its variants, the options type each carries (if any) and
/// their names: the enum, `NAMES`, `name()`, `validate(n)` (each carried options type's
/// [`Validate`]) and a `FromStr` that gives the method of a name (any case) with its default
/// options.
macro_rules! method_enum {
    (
        $(#[$meta:meta])*
        pub enum $enum:ident {
            $(
                $(#[$vmeta:meta])*
                $variant:ident $(($options:ty))? = $name:literal
            ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        pub enum $enum {
            $( $(#[$vmeta])* $variant $(($options))? ),+
        }

        impl $enum {
            /// The names [`std::str::FromStr`] accepts (any case), in the order of the
            /// variants.
            pub const NAMES: &'static [&'static str] = &[$($name),+];

            /// The method's name (one of `NAMES`).
            pub fn name(&self) -> &'static str {
                match self {
                    $( Self::$variant { .. } => $name ),+
                }
            }

            /// Check the options the method carries for `n` correspondences
            /// ([`crate::estimate::Validate`]).
            #[allow(unused_variables)]
            pub fn validate(&self, n: usize) -> crate::error::Result<()> {
                #[allow(unreachable_patterns)]
                match self {
                    $( $( Self::$variant(options) => {
                        <$options as crate::estimate::Validate>::validate_for(options, n)
                    } )? )+
                    _ => Ok(()),
                }
            }
        }

        impl std::str::FromStr for $enum {
            type Err = crate::MvgError;

            /// The method named `name` (any case) with its default options.
            fn from_str(name: &str) -> crate::error::Result<Self> {
                $(
                    if name.eq_ignore_ascii_case($name) {
                        return Ok(Self::$variant $((<$options>::default()))?);
                    }
                )+
                Err(crate::MvgError::argument(
                    "method",
                    format!("unknown method {name:?}; use one of {}", Self::NAMES.join(", ")),
                ))
            }
        }
    };
}
pub(super) use method_enum;

/// `"direct"` or `"reduced"` (any case), the names front ends use for the numerical method of
/// the optimal estimators; [`MvgError::InvalidInput`] on `optimal` otherwise.
impl FromStr for OptimalMethod {
    type Err = MvgError;

    fn from_str(name: &str) -> Result<Self> {
        let name_of = |m: &OptimalMethod| match m {
            OptimalMethod::Direct => "direct",
            OptimalMethod::Reduced => "reduced",
        };
        [OptimalMethod::Direct, OptimalMethod::Reduced]
            .into_iter()
            .find(|m| name_of(m).eq_ignore_ascii_case(name))
            .ok_or_else(|| {
                MvgError::argument(
                    "optimal",
                    format!("unknown optimal method {name:?}; use one of direct, reduced"),
                )
            })
    }
}
