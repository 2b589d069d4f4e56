//! A toy problem for the framework's own tests.

use super::problem::Problem;
use nalgebra::DMatrix;

/// Fit a circle (centre, radius) to points: residual = distance − radius, with the gauge-free
/// parametrization (cx, cy, r) and, when `tie_centre`, the artificial constraint cx = cy.
pub(crate) struct Circle {
    pub pts: Vec<(f64, f64)>,
    pub tie_centre: bool,
}

impl Problem for Circle {
    type State = [f64; 3];
    fn dim(&self) -> usize {
        3
    }
    fn groups(&self) -> usize {
        self.pts.len()
    }
    fn group_dim(&self) -> usize {
        1
    }
    fn linearize_group(&self, s: &[f64; 3], i: usize, e: &mut [f64], jac: &mut [f64]) {
        let (x, y) = self.pts[i];
        let d = ((x - s[0]).powi(2) + (y - s[1]).powi(2)).sqrt();
        e[0] = d - s[2];
        jac[0] = -(x - s[0]) / d;
        jac[1] = -(y - s[1]) / d;
        jac[2] = -1.0;
    }
    fn group_cost(&self, s: &[f64; 3], i: usize) -> f64 {
        let (x, y) = self.pts[i];
        let d = ((x - s[0]).powi(2) + (y - s[1]).powi(2)).sqrt();
        (d - s[2]).powi(2)
    }
    fn constraints(&self, s: &[f64; 3]) -> (Vec<f64>, DMatrix<f64>) {
        if self.tie_centre {
            (
                vec![s[0] - s[1]],
                DMatrix::from_row_slice(1, 3, &[1.0, -1.0, 0.0]),
            )
        } else {
            (Vec::new(), DMatrix::zeros(0, 3))
        }
    }
    fn retract(&self, s: &[f64; 3], d: &[f64]) -> [f64; 3] {
        [s[0] + d[0], s[1] + d[1], s[2] + d[2]]
    }
}

/// 60 points near the circle of centre (2, 2) and radius 3, the first `outliers` multiples of
/// 5 replaced by far points.
pub(crate) fn circle_points(outliers: usize) -> Vec<(f64, f64)> {
    let mut pts: Vec<(f64, f64)> = (0..60)
        .map(|i| {
            let a = i as f64 * 0.1;
            let wobble = 0.01 * ((i * 7919) % 13) as f64 / 13.0 - 0.005;
            (
                2.0 + (3.0 + wobble) * a.cos(),
                2.0 + (3.0 + wobble) * a.sin(),
            )
        })
        .collect();
    for k in 0..outliers {
        pts[5 * k] = (9.0 + k as f64, -7.0);
    }
    pts
}
