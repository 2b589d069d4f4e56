//! Statistical floors of maximum-likelihood fits (Hartley–Zisserman, Result 5.2).
//!
//! A maximum-likelihood fit of a model with `d` essential parameters to `N` measurements with
//! independent Gaussian noise of `σ` per coordinate leaves a residual RMS of `σ sqrt(1 − d/N)`
//! and has an estimation RMS (fitted minus true measurements) of `σ sqrt(d/N)`, to first order.
//! Compare with [`crate::metrics::ReprojectionStats::normalized_cost_px`], which is also a
//! per-coordinate RMS.

/// Expected residual RMS `σ sqrt(1 − d/N)` of an ML fit (`d/N` clamped to `[0, 1]`, so
/// `N = 0` or `d ≥ N` give 0).
pub fn ml_residual_floor(sigma: f64, d: usize, n_measurements: usize) -> f64 {
    sigma * (1.0 - ratio(d, n_measurements)).sqrt()
}

/// Expected estimation RMS `σ sqrt(d/N)` of an ML fit (`d/N` clamped to `[0, 1]`).
pub fn ml_estimation_floor(sigma: f64, d: usize, n_measurements: usize) -> f64 {
    sigma * ratio(d, n_measurements).sqrt()
}

fn ratio(d: usize, n: usize) -> f64 {
    if n == 0 {
        1.0
    } else {
        (d as f64 / n as f64).min(1.0)
    }
}

/// Essential parameters of a projective reconstruction of `m` views and `n` points:
/// `d = 11m + 3n − 15` (saturating at 0).
pub fn projective_dof(m: usize, n: usize) -> usize {
    (11 * m + 3 * n).saturating_sub(15)
}

/// Measurements of a reconstruction with `V` observations: `N = 2V`.
pub fn projective_measurements(observations: usize) -> usize {
    2 * observations
}

/// Essential parameters of a fundamental matrix fitted to `n` point pairs (the 7 of `F` plus
/// one 3D point, 3 parameters, per pair): `d = 3n + 7`.
pub fn fundamental_dof(n: usize) -> usize {
    3 * n + 7
}

/// Measurements of `n` point pairs: `N = 4n`.
pub fn fundamental_measurements(n: usize) -> usize {
    4 * n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floors_match_the_formulas() {
        let (m, n, v) = (10, 50, 500);
        let d = projective_dof(m, n);
        assert_eq!(d, 110 + 150 - 15);
        let big_n = projective_measurements(v);
        assert_eq!(big_n, 1000);
        let r = ml_residual_floor(0.5, d, big_n);
        let e = ml_estimation_floor(0.5, d, big_n);
        assert!((r - 0.5 * (1.0 - 245.0 / 1000.0f64).sqrt()).abs() < 1e-15);
        assert!((e - 0.5 * (245.0 / 1000.0f64).sqrt()).abs() < 1e-15);
        assert!((r * r + e * e - 0.25).abs() < 1e-15);
        assert_eq!(fundamental_dof(20), 67);
        assert_eq!(fundamental_measurements(20), 80);
        assert!((ml_residual_floor(1.0, 67, 80) - (13.0 / 80.0f64).sqrt()).abs() < 1e-15);
        assert_eq!(ml_residual_floor(1.0, 5, 0), 0.0);
        assert_eq!(ml_residual_floor(1.0, 90, 80), 0.0);
        assert_eq!(projective_dof(1, 1), 0);
    }
}
