//! What the method enums carry beside the per-model options: the robust estimation (search and
//! refit), the refit's options, the check every options type passes before it is used, and
//! the parsing of method names.

use crate::error::{MvgError, Result};
use crate::estimate::fundamental::{OptimalMethod, OptimalOptions};
use crate::estimate::robust::{
    RefineOptions, RobustEstimation, RobustFundamentalOptions, RobustOptions,
};
use crate::estimate::trifocal::TrifocalOptions;
use crate::optimize::{Loss, SolverOptions};
use std::str::FromStr;

/// Options that check themselves as a whole before the estimation that uses them (as Ceres'
/// `Solver::Options::IsValid`), for the `n` correspondences they will serve.
pub trait Validate {
    /// [`MvgError::InvalidInput`] naming the first invalid option.
    fn validate_for(&self, n: usize) -> Result<()>;
}

/// [`Validate`] by the options type's own check: `validate(n)` for those that depend on the
/// number of correspondences (`per n`), `validate()` for the others.
macro_rules! validate_by_own_check {
    (per n: $($t:ty),+) => {
        $(impl Validate for $t {
            fn validate_for(&self, n: usize) -> Result<()> {
                self.validate(n)
            }
        })+
    };
    ($($t:ty),+) => {
        $(impl Validate for $t {
            fn validate_for(&self, _: usize) -> Result<()> {
                self.validate()
            }
        })+
    };
}

validate_by_own_check!(per n: RobustOptions, RobustFundamentalOptions);
validate_by_own_check!(OptimalOptions, TrifocalOptions, RefineOptions);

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
    solver.validate()?;
    if solver.loss != Loss::Squared {
        return Err(MvgError::argument(
            "loss",
            "the refit of a robust estimate uses the total-distribution kernel; leave the \
             solver's loss squared",
        ));
    }
    Ok(())
}

impl<S: Validate, R: Validate> Validate for RobustEstimation<S, R> {
    fn validate_for(&self, n: usize) -> Result<()> {
        self.search.validate_for(n)?;
        self.refine.as_ref().map_or(Ok(()), |r| r.validate_for(n))
    }
}

/// What every method enum of the estimation API has beside its `FromStr` (the method of a name
/// with its default options): its name and the check of the options it carries.
pub trait EstimationMethod: FromStr<Err = MvgError> {
    /// The method's name (one of the enum's `NAMES`).
    fn name(&self) -> &'static str;

    /// Check the options the method carries for `n` correspondences ([`Validate`]).
    fn validate(&self, n: usize) -> Result<()>;
}

/// Defines a method enum from its variants, the options type each carries (if any) and their names:
/// the enum, `NAMES`, its [`EstimationMethod`] (`validate` is each carried options type's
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
        }

        impl crate::estimate::EstimationMethod for $enum {
            fn name(&self) -> &'static str {
                match self {
                    $( Self::$variant { .. } => $name ),+
                }
            }

            #[allow(unused_variables)]
            fn validate(&self, n: usize) -> crate::error::Result<()> {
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
