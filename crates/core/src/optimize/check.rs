//! A derivative checker for any [`Problem`] (cf. Ceres' gradient checker): the analytic
//! residual Jacobian and cost gradient of every group against central differences through the
//! problem's own retraction, and the group cost against the squared residual norm; and its
//! block variant for a [`BundleProblem`] ([`check_bundle_derivatives`]).
//!
//! At a state `s`, for each direction `d` of an orthonormal basis of the steps that satisfy
//! the linearized internal constraints (`K d = 0`; gauge directions included) and a step `h`:
//! - **Jacobian**: `J_i d` against `(e_i(s ⊕ h d) − e_i(s ⊖ h d)) / 2h`;
//! - **gradient**: `2 e_iᵀ J_i d` against `(c_i(s ⊕ h d) − c_i(s ⊖ h d)) / 2h`, `c_i` the
//!   group cost;
//! - **cost**: `c_i(s)` against `‖e_i(s)‖²`;
//! - **gauge**: `J_i ĝ` against 0 for every unit gauge direction `ĝ`.
//!
//! Central differences are exact to `O(h²)`. For residuals that are explicit functions of the
//! model (the reduced / Sampson residuals, the point problems) all four hold at any state.
//! For residuals of eliminated feature systems (the direct method, the trifocal bundle), `J_i`
//! is the Gauss–Newton Jacobian of the *reduced* system: it neglects the motion of the
//! elimination basis, a term proportional to the residual, so the Jacobian test holds at zero
//! residual (noise-free data at the true model) while the gradient, cost and gauge tests hold
//! at any consistent state (features at their optimum for the model), by the envelope theorem.
//! The gradient test needs residuals of the order of the noise: at zero residual the gradient
//! vanishes and its central difference is truncation error (`O(h²)` of the cost's third
//! derivative) against nothing.

use super::dense::constraint_tangent_basis;
use super::problem::Problem;
use super::schur::{BundleProblem, BundleState};
use nalgebra::{DMatrix, DVector};

/// An absolute error and the magnitude it is measured against.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Discrepancy {
    /// Largest absolute difference found.
    pub absolute: f64,
    /// Largest magnitude of the compared quantities (the scale of the relative error).
    pub scale: f64,
}

impl Discrepancy {
    /// `absolute / scale` (0 when both vanish, infinite for an error against nothing).
    pub fn relative(&self) -> f64 {
        if self.absolute == 0.0 {
            0.0
        } else if self.scale > 0.0 {
            self.absolute / self.scale
        } else {
            f64::INFINITY
        }
    }

    /// Folds the comparison of `analytic` with `numeric` in.
    fn compare(&mut self, analytic: f64, numeric: f64) {
        self.absolute = self.absolute.max((analytic - numeric).abs());
        self.scale = self.scale.max(analytic.abs()).max(numeric.abs());
    }
}

/// A bound on a [`Discrepancy`]: it passes when its absolute error is at most `absolute` or
/// its relative error at most `relative`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Largest accepted absolute error.
    pub absolute: f64,
    /// Largest accepted relative error.
    pub relative: f64,
}

impl Tolerance {
    /// `absolute` or `relative`.
    pub const fn new(absolute: f64, relative: f64) -> Self {
        Self { absolute, relative }
    }

    /// Whether `d` is within this bound.
    pub fn accepts(&self, d: &Discrepancy) -> bool {
        d.absolute <= self.absolute || d.relative() <= self.relative
    }
}

/// The four comparisons for one feature group (module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GroupCheck {
    /// The group's index.
    pub group: usize,
    /// `J_i d` against central differences of the residual, over every row and direction.
    pub jacobian: Discrepancy,
    /// `2 e_iᵀ J_i d` against central differences of the group cost, over every direction;
    /// its scale includes the bound `2 ‖e_i‖ ‖J_i d‖`.
    pub gradient: Discrepancy,
    /// The group cost against `‖e_i‖²`.
    pub cost: Discrepancy,
    /// `J_i ĝ` against 0 over the unit gauge directions; its scale is that of `J_i d`.
    pub gauge: Discrepancy,
}

/// Which comparisons [`DerivativeReport::verify`] requires, and how closely; `None` skips one.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DerivativeTolerances {
    /// Bound on [`GroupCheck::jacobian`].
    pub jacobian: Option<Tolerance>,
    /// Bound on [`GroupCheck::gradient`].
    pub gradient: Option<Tolerance>,
    /// Bound on [`GroupCheck::cost`].
    pub cost: Option<Tolerance>,
    /// Bound on [`GroupCheck::gauge`].
    pub gauge: Option<Tolerance>,
}

impl DerivativeTolerances {
    /// Every comparison bounded by `tol`.
    pub const fn all(tol: Tolerance) -> Self {
        Self {
            jacobian: Some(tol),
            gradient: Some(tol),
            cost: Some(tol),
            gauge: Some(tol),
        }
    }

    /// The same bounds without the Jacobian comparison: what holds for the residuals of
    /// eliminated feature systems on noisy data (module documentation).
    pub const fn without_jacobian(self) -> Self {
        Self {
            jacobian: None,
            ..self
        }
    }

    /// The same bounds without the gradient comparison, for zero-residual states: there the
    /// gradient vanishes and its central difference is truncation error alone.
    pub const fn without_gradient(self) -> Self {
        Self {
            gradient: None,
            ..self
        }
    }
}

/// The result of [`check_derivatives`]: one [`GroupCheck`] per group.
#[derive(Debug, Clone, PartialEq)]
pub struct DerivativeReport {
    /// Per-group comparisons, in group order.
    pub groups: Vec<GroupCheck>,
    /// Number of tested directions (the dimension of the constraint tangent space).
    pub directions: usize,
    /// The finite-difference step `h`.
    pub step: f64,
}

impl DerivativeReport {
    /// `Ok` when every group meets every bound given; otherwise a message naming the first
    /// failing part, the worst group and its errors.
    pub fn verify(&self, tol: &DerivativeTolerances) -> Result<(), String> {
        type Part = fn(&GroupCheck) -> Discrepancy;
        let parts: [(&str, Option<Tolerance>, Part); 4] = [
            ("jacobian", tol.jacobian, |g| g.jacobian),
            ("gradient", tol.gradient, |g| g.gradient),
            ("cost", tol.cost, |g| g.cost),
            ("gauge", tol.gauge, |g| g.gauge),
        ];
        for (name, bound, part) in parts {
            let Some(bound) = bound else { continue };
            let failing = self.groups.iter().filter(|g| !bound.accepts(&part(g)));
            if let Some(g) =
                failing.max_by(|a, b| part(a).relative().total_cmp(&part(b).relative()))
            {
                let d = part(g);
                return Err(format!(
                    "{name} mismatch in group {} (h = {:e}, {} directions): absolute {:e}, \
                     relative {:e} of {:e}; allowed {:e} absolute or {:e} relative",
                    g.group,
                    self.step,
                    self.directions,
                    d.absolute,
                    d.relative(),
                    d.scale,
                    bound.absolute,
                    bound.relative
                ));
            }
        }
        Ok(())
    }
}

/// Compares the analytic derivatives of every group of `problem` at `state` with central
/// differences of step `h` through [`Problem::retract`], and the group costs with the squared
/// residual norms (module documentation).
pub fn check_derivatives<P: Problem>(problem: &P, state: &P::State, h: f64) -> DerivativeReport {
    let (p, k) = (problem.dim(), problem.group_dim());
    let basis = constraint_tangent_basis(problem, state);
    let gauge = problem.gauge(state);
    let steps: Vec<(P::State, P::State)> = basis
        .column_iter()
        .map(|d| {
            let at = |s: f64| problem.retract(state, (d * s).as_slice());
            (at(h), at(-h))
        })
        .collect();
    let linearize = |s: &P::State, i: usize| {
        let (mut e, mut jac) = (DVector::zeros(k), vec![0.0; k * p]);
        problem.linearize_group(s, i, e.as_mut_slice(), &mut jac);
        (e, DMatrix::from_row_slice(k, p, &jac))
    };
    let groups = (0..problem.groups())
        .map(|i| {
            let (e, jac) = linearize(state, i);
            let mut g = GroupCheck {
                group: i,
                ..Default::default()
            };
            for (d, (plus, minus)) in basis.column_iter().zip(&steps) {
                let jd = &jac * d;
                let numeric = (linearize(plus, i).0 - linearize(minus, i).0) / (2.0 * h);
                for (a, n) in jd.iter().zip(&numeric) {
                    g.jacobian.compare(*a, *n);
                }
                let cost_slope =
                    (problem.group_cost(plus, i) - problem.group_cost(minus, i)) / (2.0 * h);
                g.gradient.compare(2.0 * e.dot(&jd), cost_slope);
                // The gradient is measured against its Cauchy–Schwarz bound 2‖e‖‖J d‖, so that a
                // residual nearly orthogonal to J d does not make the comparison relative to 0.
                g.gradient.scale = g.gradient.scale.max(2.0 * e.norm() * jd.norm());
            }
            g.cost
                .compare(problem.group_cost(state, i), e.norm_squared());
            g.gauge.scale = g.jacobian.scale;
            for c in gauge.column_iter().filter(|c| c.norm() > 0.0) {
                g.gauge.absolute = g.gauge.absolute.max((&jac * c.normalize()).amax());
            }
            g
        })
        .collect();
    DerivativeReport {
        groups,
        directions: basis.ncols(),
        step: h,
    }
}

/// The comparisons of [`check_derivatives`] for a [`BundleProblem`], one group per
/// observation: its Jacobian `[A | B]` against central differences of its residual through
/// [`BundleProblem::retract_camera`] and [`BundleProblem::retract_point`] along every step
/// coordinate of its camera and its point, the gradient `2 eᵀ [A | B] d` against the central
/// difference of `‖e‖²`, and the residual of [`BundleProblem::residual`] against that of
/// [`BundleProblem::linearize`] (the cost comparison). A bundle's parametrization has no
/// internal constraints and its gauge is fixed by the camera dimensions, so the gauge
/// comparison is empty; [`DerivativeReport::directions`] is the whole step dimension.
pub fn check_bundle_derivatives<P: BundleProblem>(
    problem: &P,
    state: &BundleState<P::Camera, P::Point>,
    h: f64,
) -> DerivativeReport {
    let residual = |k: usize, c: &P::Camera, x: &P::Point| {
        let e = problem.residual(k, c, x);
        DVector::from_column_slice(&e)
    };
    let groups = (0..problem.observations())
        .map(|k| {
            let (i, j) = problem.observation(k);
            let (cam, pt) = (&state.cameras[i], &state.points[j]);
            let c = problem.camera_dim(i);
            let cols = c + 3;
            let mut e = [0.0; 2];
            let mut jac = vec![0.0; 2 * cols];
            problem.linearize(k, cam, pt, &mut e, &mut jac);
            let e = DVector::from_column_slice(&e);
            let jac = DMatrix::from_row_slice(2, cols, &jac);
            let mut g = GroupCheck {
                group: k,
                ..Default::default()
            };
            for d in 0..cols {
                let (plus, minus) = if d < c {
                    let step = |s: f64| {
                        let mut delta = vec![0.0; c];
                        delta[d] = s;
                        problem.retract_camera(i, cam, &delta)
                    };
                    let (p, m) = (step(h), step(-h));
                    (residual(k, &p, pt), residual(k, &m, pt))
                } else {
                    let step = |s: f64| {
                        let mut delta = [0.0; 3];
                        delta[d - c] = s;
                        problem.retract_point(j, pt, &delta)
                    };
                    let (p, m) = (step(h), step(-h));
                    (residual(k, cam, &p), residual(k, cam, &m))
                };
                let jd = jac.column(d).into_owned();
                let numeric = (&plus - &minus) / (2.0 * h);
                for (a, n) in jd.iter().zip(&numeric) {
                    g.jacobian.compare(*a, *n);
                }
                let slope = (plus.norm_squared() - minus.norm_squared()) / (2.0 * h);
                g.gradient.compare(2.0 * e.dot(&jd), slope);
                g.gradient.scale = g.gradient.scale.max(2.0 * e.norm() * jd.norm());
            }
            g.cost
                .compare(residual(k, cam, pt).norm_squared(), e.norm_squared());
            g.gauge.scale = g.jacobian.scale;
            g
        })
        .collect();
    let directions = (0..problem.cameras())
        .map(|i| problem.camera_dim(i))
        .sum::<usize>()
        + 3 * problem.points();
    DerivativeReport {
        groups,
        directions,
        step: h,
    }
}

#[cfg(test)]
mod tests {
    use super::super::toy::{circle_points, Circle};
    use super::*;

    const TIGHT: Tolerance = Tolerance::new(1e-9, 1e-7);
    const ALL: DerivativeTolerances = DerivativeTolerances::all(TIGHT);

    #[test]
    fn a_correct_problem_passes() {
        for tie_centre in [false, true] {
            let problem = Circle {
                pts: circle_points(3),
                tie_centre,
            };
            let report = check_derivatives(&problem, &[1.5, 2.5, 2.0], 1e-6);
            assert_eq!(report.directions, if tie_centre { 2 } else { 3 });
            assert_eq!(report.groups.len(), 60);
            report.verify(&ALL).unwrap();
        }
    }

    /// A wrong Jacobian entry and a cost that is not the squared residual are both reported.
    #[test]
    fn errors_are_caught_and_named() {
        struct Broken(Circle);
        impl Problem for Broken {
            type State = [f64; 3];
            fn dim(&self) -> usize {
                3
            }
            fn groups(&self) -> usize {
                self.0.groups()
            }
            fn group_dim(&self) -> usize {
                1
            }
            fn linearize_group(&self, s: &[f64; 3], i: usize, e: &mut [f64], jac: &mut [f64]) {
                self.0.linearize_group(s, i, e, jac);
                if i == 7 {
                    jac[1] *= 1.01;
                }
            }
            fn group_cost(&self, s: &[f64; 3], i: usize) -> f64 {
                self.0.group_cost(s, i) * if i == 3 { 1.5 } else { 1.0 }
            }
            fn retract(&self, s: &[f64; 3], d: &[f64]) -> [f64; 3] {
                self.0.retract(s, d)
            }
        }
        let problem = Broken(Circle {
            pts: circle_points(0),
            tie_centre: false,
        });
        let report = check_derivatives(&problem, &[1.5, 2.5, 2.0], 1e-6);
        let message = report.verify(&ALL).unwrap_err();
        assert!(
            message.starts_with("jacobian mismatch in group 7"),
            "{message}"
        );
        let cost_only = DerivativeTolerances {
            cost: Some(TIGHT),
            ..Default::default()
        };
        let message = report.verify(&cost_only).unwrap_err();
        assert!(message.starts_with("cost mismatch in group 3"), "{message}");
    }
}
