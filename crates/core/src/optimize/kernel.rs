//! Robust kernels `ρ(z)` of the squared normalized residual `z = ‖e‖²`, and Triggs' second-order
//! correction that lets a plain Gauss–Newton step account for them (Triggs, SMILE'98, §4.4).
//!
//! Each feature group contributes `ρ(‖e_i‖²)` to the cost, where `e_i` is its normalized
//! (covariance-whitened) residual, so `ρ(z) = z` is the Gaussian negative log likelihood up to
//! a factor 2. With `ρ' = dρ/dz` and `ρ'' = d²ρ/dz²`, the **effective residual and Jacobian**
//!
//! `ẽ = √ρ' / (1 − α) · e`,  `J̃ = √ρ' (I − α e eᵀ / ‖e‖²) J`,
//! with `α` the root of `½α² − α − (ρ''/ρ') ‖e‖² = 0` in `[0, 1)`,
//!
//! make the naive squared error `‖ẽ + J̃ δ‖²` agree with the true robust cost
//! `ρ(‖e + J δ‖²)` to second order in `δ` (up to a constant), so the same step is generated.
//! When `1 + 2 (ρ''/ρ') ‖e‖² < 0` the robust Hessian has negative curvature along `e` and no real
//! `α` exists; `α` is then limited to below 1 (Triggs, SMILE'98, §4.4, footnote 3), which regularizes that case.

/// A robust cost `ρ(z)` of the squared normalized residual `z ≥ 0`, with `ρ(z) ≈ z` near 0.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Loss {
    /// `ρ(z) = z`: least squares (Gaussian errors). The default.
    #[default]
    Squared,
    /// Huber: `ρ(z) = z` for `z ≤ s²`, `2 s √z − s²` beyond (`s` in normalized units, i.e. σ).
    Huber {
        /// Transition point `s` of the residual norm.
        scale: f64,
    },
    /// Cauchy (Lorentzian): `ρ(z) = s² ln(1 + z / s²)`.
    Cauchy {
        /// Scale `s` of the residual norm.
        scale: f64,
    },
    /// The total-distribution cost of a Gaussian inlier peak on a uniform outlier background,
    /// `ρ(z) = −2 ln((e^{−z/2} + β) / (1 + β))` (Triggs, SMILE'98, §4.4), shifted so that `ρ(0) = 0`.
    /// `β` is the outlier density relative to the inlier peak; large residuals cost at most
    /// `2 ln((1 + β)/β)`.
    TotalDistribution {
        /// Relative outlier density `β > 0`.
        beta: f64,
    },
}

impl Loss {
    /// `(ρ(z), ρ'(z), ρ''(z))`.
    pub fn evaluate(&self, z: f64) -> (f64, f64, f64) {
        let z = z.max(0.0);
        match *self {
            Loss::Squared => (z, 1.0, 0.0),
            Loss::Huber { scale } => {
                let s2 = scale * scale;
                if z <= s2 {
                    (z, 1.0, 0.0)
                } else {
                    let r = z.sqrt();
                    (2.0 * scale * r - s2, scale / r, -0.5 * scale / (r * z))
                }
            }
            Loss::Cauchy { scale } => {
                let s2 = scale * scale;
                let u = 1.0 + z / s2;
                (s2 * u.ln(), 1.0 / u, -1.0 / (s2 * u * u))
            }
            Loss::TotalDistribution { beta } => {
                let g = (-0.5 * z).exp();
                let d = g + beta;
                let rho = -2.0 * (d / (1.0 + beta)).ln();
                let d1 = g / d;
                // d/dz (g / (g + β)) = −½ g β / (g + β)².
                let d2 = -0.5 * g * beta / (d * d);
                (rho, d1, d2)
            }
        }
    }

    /// `ρ(z)` alone.
    pub fn rho(&self, z: f64) -> f64 {
        self.evaluate(z).0
    }

    /// Checks the parameters: scales and `β` finite and positive.
    pub fn validate(&self) -> crate::Result<()> {
        let (name, v) = match *self {
            Loss::Squared => return Ok(()),
            Loss::Huber { scale } => ("huber scale", scale),
            Loss::Cauchy { scale } => ("cauchy scale", scale),
            Loss::TotalDistribution { beta } => ("total-distribution beta", beta),
        };
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(crate::MvgError::argument(
                "loss",
                format!("the {name} must be finite and > 0, got {v}"),
            ))
        }
    }
}

/// Triggs' correction coefficient `α` for a residual of squared norm `z`, given `ρ'` and `ρ''`:
/// the exact root where it is real, limited to `max_alpha` (clamped to `[0, 1 − 10⁻⁶]`). A limit
/// below 1 is better conditioned and a little slower to converge on strongly curved (outlying)
/// features; `max_alpha = 0` is iteratively reweighted least squares (`ẽ = √ρ' e`, `J̃ = √ρ' J`).
pub fn correction_alpha(max_alpha: f64, z: f64, d1: f64, d2: f64) -> f64 {
    let limit = max_alpha.clamp(0.0, 1.0 - 1e-6);
    if z <= 0.0 || d1 <= 0.0 {
        return 0.0;
    }
    let disc = 1.0 + 2.0 * z * d2 / d1;
    // The smaller root of α² − 2α − 2(ρ''/ρ')z = 0 is 1 − √disc, in [0, 1) for ρ'' ≤ 0.
    let a = if disc > 0.0 { 1.0 - disc.sqrt() } else { limit };
    a.clamp(0.0, limit)
}

/// Replaces a group's residual `e` and Jacobian rows `jac` (row-major, `e.len()` rows of `cols`)
/// by their effective versions for `loss`, with `α` limited to `max_alpha`
/// ([`correction_alpha`]). Returns `ρ(‖e‖²)`.
///
/// Groups with `ρ' = 0` (fully rejected) get zero rows.
pub fn apply_robust(
    loss: &Loss,
    max_alpha: f64,
    e: &mut [f64],
    jac: &mut [f64],
    cols: usize,
) -> f64 {
    let z: f64 = e.iter().map(|v| v * v).sum();
    let (rho, d1, d2) = loss.evaluate(z);
    if matches!(loss, Loss::Squared) {
        return rho;
    }
    if d1 <= 0.0 {
        e.iter_mut().for_each(|v| *v = 0.0);
        jac.iter_mut().for_each(|v| *v = 0.0);
        return rho;
    }
    let alpha = correction_alpha(max_alpha, z, d1, d2);
    let w = d1.sqrt();
    if alpha > 0.0 {
        // J̃ = √ρ' (J − α e (eᵀJ)/‖e‖²).
        let k = e.len();
        for c in 0..cols {
            let etj: f64 = (0..k).map(|r| e[r] * jac[r * cols + c]).sum();
            let f = alpha * etj / z;
            for r in 0..k {
                jac[r * cols + c] = w * (jac[r * cols + c] - f * e[r]);
            }
        }
    } else {
        jac.iter_mut().for_each(|v| *v *= w);
    }
    let s = w / (1.0 - alpha);
    e.iter_mut().for_each(|v| *v *= s);
    rho
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOSSES: [Loss; 4] = [
        Loss::Squared,
        Loss::Huber { scale: 1.5 },
        Loss::Cauchy { scale: 2.0 },
        Loss::TotalDistribution { beta: 0.05 },
    ];

    #[test]
    fn derivatives_match_finite_differences() {
        for loss in LOSSES {
            for &z in &[0.3, 1.0, 4.0, 9.0, 30.0] {
                let (_, d1, d2) = loss.evaluate(z);
                let h = 1e-5 * z;
                let fd1 = (loss.rho(z + h) - loss.rho(z - h)) / (2.0 * h);
                let fd2 = (loss.evaluate(z + h).1 - loss.evaluate(z - h).1) / (2.0 * h);
                assert!((d1 - fd1).abs() < 1e-7 * (1.0 + d1.abs()), "{loss:?} z={z}");
                assert!((d2 - fd2).abs() < 1e-6 * (1.0 + d2.abs()), "{loss:?} z={z}");
            }
            let (r0, d0, _) = loss.evaluate(0.0);
            assert_eq!(r0, 0.0);
            assert!((d0 - 1.0).abs() < 1e-12 || matches!(loss, Loss::TotalDistribution { .. }));
        }
    }

    /// The corrected quadratic model reproduces the robust cost to second order in a step.
    #[test]
    fn full_correction_matches_second_order_cost() {
        let e0 = [0.8, -1.1];
        let jac0 = [0.5, -0.2, 1.0, 0.3, 0.1, -0.7]; // 2×3
        for loss in &LOSSES[1..] {
            let mut e = e0;
            let mut jac = jac0;
            let z: f64 = e0.iter().map(|v| v * v).sum();
            let (_, d1, d2) = loss.evaluate(z);
            if 1.0 + 2.0 * z * d2 / d1 <= 0.0 {
                continue;
            }
            apply_robust(loss, 1.0, &mut e, &mut jac, 3);
            let model = |d: [f64; 3]| -> f64 {
                (0..2)
                    .map(|r| {
                        let v = e[r] + (0..3).map(|c| jac[r * 3 + c] * d[c]).sum::<f64>();
                        v * v
                    })
                    .sum()
            };
            let truth = |d: [f64; 3]| -> f64 {
                let z: f64 = (0..2)
                    .map(|r| {
                        let v = e0[r] + (0..3).map(|c| jac0[r * 3 + c] * d[c]).sum::<f64>();
                        v * v
                    })
                    .sum();
                loss.rho(z)
            };
            // Compare the first and second differences along a few directions.
            for dir in [[1.0, 0.0, 0.0], [0.3, -0.5, 0.8], [0.0, 1.0, -1.0]] {
                let h = 1e-3;
                let at = |s: f64| dir.map(|v| v * s);
                let g_m = (model(at(h)) - model(at(-h))) / (2.0 * h);
                let g_t = (truth(at(h)) - truth(at(-h))) / (2.0 * h);
                let c_m = (model(at(h)) - 2.0 * model(at(0.0)) + model(at(-h))) / (h * h);
                let c_t = (truth(at(h)) - 2.0 * truth(at(0.0)) + truth(at(-h))) / (h * h);
                assert!((g_m - g_t).abs() < 1e-6, "{loss:?} gradient {g_m} vs {g_t}");
                assert!(
                    (c_m - c_t).abs() < 1e-4,
                    "{loss:?} curvature {c_m} vs {c_t}"
                );
            }
        }
    }

    #[test]
    fn alpha_is_limited_without_real_root() {
        let loss = Loss::TotalDistribution { beta: 0.01 };
        let z = 12.0;
        let (_, d1, d2) = loss.evaluate(z);
        assert!(1.0 + 2.0 * z * d2 / d1 < 0.0);
        assert_eq!(correction_alpha(0.5, z, d1, d2), 0.5);
        assert_eq!(correction_alpha(0.0, z, d1, d2), 0.0);
        assert!(Loss::Huber { scale: -1.0 }.validate().is_err());
    }
}
