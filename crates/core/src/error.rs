//! The one error type of the library.
//!
//! Three kinds of failure reach a user: the input cannot be used (a file, a line, a shape),
//! the data are degenerate for the method (what is degenerate and what would fix it), or an
//! iterative method did not converge. Front ends map them to exit codes 2 / 3 / 3 (CLI) and
//! to `ValueError` / `mvg.DegenerateError` (Python).

use crate::optimize::Summary;
use std::fmt;

/// Where in the input a problem was found: a file and, when known, a 1-based line.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Location {
    /// The file (or other named source, such as `"argument x"`).
    pub file: String,
    /// 1-based line number, when the problem is on one line.
    pub line: Option<usize>,
}

impl Location {
    /// A location in `file`, on no particular line.
    pub fn file(file: impl Into<String>) -> Self {
        Self {
            file: file.into(),
            line: None,
        }
    }

    /// A location on a 1-based `line` of `file`.
    pub fn line(file: impl Into<String>, line: usize) -> Self {
        Self {
            file: file.into(),
            line: Some(line),
        }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}", self.file, l),
            None => write!(f, "{}", self.file),
        }
    }
}

/// Every failure the library reports.
#[derive(Debug, thiserror::Error)]
pub enum MvgError {
    /// The input cannot be used: bad file contents, wrong shapes, non-finite numbers.
    #[error("{location}: {reason}")]
    InvalidInput {
        /// The file (and line) at fault.
        location: Location,
        /// Why the input was refused.
        reason: String,
    },
    /// The data are degenerate for the requested method.
    #[error("degenerate data: {what}; {fix}")]
    Degenerate {
        /// What is degenerate (for example "all points are collinear").
        what: String,
        /// What would fix it (for example "add points off the line").
        fix: String,
    },
    /// An iterative method stopped before meeting its convergence test.
    #[error(
        "not converged after {} iterations ({}, cost {:e} from {:e}): {reason}",
        .summary.iterations,
        .summary.termination.as_str(),
        .summary.final_cost,
        .summary.initial_cost
    )]
    NotConverged {
        /// The search report: iterations, costs, termination and per-iteration records.
        summary: Box<Summary>,
        /// What the method was computing, and what might help.
        reason: String,
    },
    /// An operating-system error while reading or writing a file.
    #[error("{location}: {source}")]
    Io {
        /// The file concerned.
        location: Location,
        /// The underlying error.
        source: std::io::Error,
    },
}

impl MvgError {
    /// An [`MvgError::InvalidInput`] at `location`.
    pub fn invalid(location: Location, reason: impl Into<String>) -> Self {
        MvgError::InvalidInput {
            location,
            reason: reason.into(),
        }
    }

    /// An [`MvgError::InvalidInput`] about a named argument (no file involved).
    pub fn argument(name: &str, reason: impl Into<String>) -> Self {
        MvgError::InvalidInput {
            location: Location::file(format!("argument `{name}`")),
            reason: reason.into(),
        }
    }

    /// An [`MvgError::Degenerate`] saying what is degenerate and what would fix it.
    pub fn degenerate(what: impl Into<String>, fix: impl Into<String>) -> Self {
        MvgError::Degenerate {
            what: what.into(),
            fix: fix.into(),
        }
    }

    /// An [`MvgError::NotConverged`] carrying the search's `summary`.
    pub fn not_converged(summary: Summary, reason: impl Into<String>) -> Self {
        MvgError::NotConverged {
            summary: Box::new(summary),
            reason: reason.into(),
        }
    }

    /// True for the errors that mean "the data are degenerate or the method failed"
    /// (exit status 3 / `mvg.DegenerateError`), false for unusable input (exit 2 / `ValueError`).
    pub fn is_degenerate(&self) -> bool {
        matches!(
            self,
            MvgError::Degenerate { .. } | MvgError::NotConverged { .. }
        )
    }
}

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, MvgError>;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optimize::{Summary, Termination};

    #[test]
    fn not_converged_carries_the_summary_and_says_why() {
        let summary = Summary {
            iterations: 30,
            accepted_steps: 12,
            rejected_steps: 18,
            initial_cost: 40.0,
            final_cost: 12.5,
            termination: Termination::MaxIterations,
            groups: 20,
            model_dof: 3,
            history: Vec::new(),
        };
        let err = MvgError::not_converged(summary.clone(), "refining a point");
        assert!(err.is_degenerate());
        assert_eq!(
            err.to_string(),
            "not converged after 30 iterations (max_iterations, cost 1.25e1 from 4e1): \
             refining a point"
        );
        let MvgError::NotConverged {
            summary: carried, ..
        } = err
        else {
            unreachable!("built as NotConverged")
        };
        assert_eq!(*carried, summary);
    }
}
