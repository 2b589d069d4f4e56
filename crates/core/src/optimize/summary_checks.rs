//! Assertions on a [`Summary`] shared by the tests of every problem.

use super::summary::{Summary, Termination};
use crate::error::MvgError;

/// A converged search whose records account for it: one per iteration, a cost that never
/// rises and ends at the final cost, below the initial one.
pub(crate) fn assert_converged_run(summary: &Summary) {
    assert!(summary.termination.converged(), "{summary:?}");
    assert_eq!(summary.history.len(), summary.iterations, "{summary:?}");
    let costs: Vec<f64> = summary.history.iter().map(|r| r.cost).collect();
    assert!(costs.windows(2).all(|w| w[1] <= w[0]), "{costs:?}");
    assert_eq!(costs.last(), Some(&summary.final_cost), "{summary:?}");
    assert!(summary.final_cost < summary.initial_cost, "{summary:?}");
}

/// `stopped` is the same search as `full` stopped by a limit of one iteration: one record,
/// the iteration limit as the reason, one accepted step that lowered the cost but not below
/// the converged cost, the same problem size.
pub(crate) fn assert_stopped_after_one(stopped: &Summary, full: &Summary) {
    assert!(full.iterations > 1, "{full:?}");
    assert_eq!(stopped.termination, Termination::MaxIterations);
    assert_eq!((stopped.iterations, stopped.history.len()), (1, 1));
    assert_eq!(stopped.initial_cost, full.initial_cost);
    assert_eq!(stopped.history[0].cost, stopped.final_cost);
    assert_eq!(stopped.rejected_steps, stopped.history[0].rejected_steps);
    assert_eq!(stopped.accepted_steps, 1);
    assert!(stopped.final_cost < stopped.initial_cost, "{stopped:?}");
    assert!(stopped.final_cost >= full.final_cost, "{stopped:?}");
    assert_eq!(
        (stopped.groups, stopped.model_dof),
        (full.groups, full.model_dof)
    );
}

/// The summary and reason carried by an [`MvgError::NotConverged`]; panics on any other error.
pub(crate) fn not_converged_parts(err: MvgError) -> (Summary, String) {
    match err {
        MvgError::NotConverged { summary, reason } => (*summary, reason),
        other => panic!("expected NotConverged, got {other:?}"),
    }
}
