//! Torr's Geometric Robust Information Criterion for choosing between two-view models.
//!
//! For `n` data in an `r`-dimensional space (`r = 4` for a correspondence), a model whose
//! variety has dimension `d` and which has `k` parameters scores
//!
//! `GRIC = Σ_i ρ(e_i²/σ²) + λ₁ d n + λ₂ k`, `ρ(x) = min(x, λ₃ (r − d))`,
//!
//! with `λ₁ = ln r`, `λ₂ = ln(r n)`, `λ₃ = 2` (P. Torr, *An assessment of information criteria
//! for motion model selection*, CVPR 1997). The first term is the robust fit, the second the
//! cost of coding each datum's position on the variety, the third the cost of the parameters.
//! Lower is better. A fundamental matrix has `d = 3`, `k = 7`; a homography `d = 2`, `k = 8`:
//! on planar data both fit equally well and H wins by its lower `d`; off a plane H's residuals
//! hit the cap `λ₃ (r − d) = 4` and F wins.

/// GRIC of a model from its squared, σ-normalized residuals `e_i²/σ²` (one per datum; `NaN`
/// counts as the cap), its variety dimension `d`, parameter count `k` and the data
/// dimension `r`.
///
/// Returns `NaN` when there are no residuals or `d ≥ r` (the criterion is then undefined).
pub fn gric(
    residuals_sq_over_sigma2: &[f64],
    variety_dim: usize,
    params: usize,
    data_dim: usize,
) -> f64 {
    let n = residuals_sq_over_sigma2.len();
    if n == 0 || variety_dim >= data_dim {
        return f64::NAN;
    }
    let r = data_dim as f64;
    let (lambda1, lambda2, lambda3) = (r.ln(), (r * n as f64).ln(), 2.0);
    let cap = lambda3 * (data_dim - variety_dim) as f64;
    let fit: f64 = residuals_sq_over_sigma2
        .iter()
        .map(|&e| if e < cap { e.max(0.0) } else { cap })
        .sum();
    fit + lambda1 * variety_dim as f64 * n as f64 + lambda2 * params as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_formula_and_caps_outliers() {
        let e = [0.5, 1.5, 100.0, f64::NAN];
        // F: cap 2, λ₁ = ln 4, λ₂ = ln 16.
        let expected = 0.5 + 1.5 + 2.0 + 2.0 + 4f64.ln() * 3.0 * 4.0 + 16f64.ln() * 7.0;
        assert!((gric(&e, 3, 7, 4) - expected).abs() < 1e-12);
        // H: cap 4.
        let expected = 0.5 + 1.5 + 4.0 + 4.0 + 4f64.ln() * 2.0 * 4.0 + 16f64.ln() * 8.0;
        assert!((gric(&e, 2, 8, 4) - expected).abs() < 1e-12);
        assert!(gric(&[], 3, 7, 4).is_nan());
        assert!(gric(&e, 4, 7, 4).is_nan());
    }

    #[test]
    fn prefers_h_on_planar_residuals_and_f_otherwise() {
        // Planar data: F residuals ~χ²₁ (mean 1), H residuals ~χ²₂ (mean 2).
        let n = 200;
        let f_planar = vec![1.0; n];
        let h_planar = vec![2.0; n];
        assert!(gric(&h_planar, 2, 8, 4) < gric(&f_planar, 3, 7, 4));
        // General scene: H misses every point.
        let h_general = vec![50.0; n];
        assert!(gric(&f_planar, 3, 7, 4) < gric(&h_general, 2, 8, 4));
    }
}
