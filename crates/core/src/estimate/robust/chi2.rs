//! The χ² distribution for small integer degrees of freedom: CDF and quantile, through the
//! regularized lower incomplete gamma function `P(a, x) = γ(a, x) / Γ(a)`.
//!
//! A residual `e²/σ²` of a point on an `r`-codimensional variety, under isotropic Gaussian
//! noise, is (to first order) χ²_r distributed; the inlier threshold `t²` is its `q`-quantile.

/// `ln Γ(x)` for `x > 0`, by upward recurrence to `x ≥ 15` and the Stirling series there.
///
/// Why not a table: the robust engine needs `Γ(r/2)` for any dof `r`, and the Stirling
/// series with five correction terms is accurate to ~1e-16 once `x ≥ 15` (the first omitted
/// term is `691 / (360360 x¹¹)`).
pub fn ln_gamma(x: f64) -> f64 {
    debug_assert!(x > 0.0);
    let mut shift = 0.0;
    let mut z = x;
    while z < 15.0 {
        shift += z.ln();
        z += 1.0;
    }
    let z2 = z * z;
    let series = 1.0 / (12.0 * z) - 1.0 / (360.0 * z * z2) + 1.0 / (1260.0 * z * z2 * z2)
        - 1.0 / (1680.0 * z * z2 * z2 * z2)
        + 1.0 / (1188.0 * z * z2 * z2 * z2 * z2);
    (z - 0.5) * z.ln() - z + 0.5 * (2.0 * std::f64::consts::PI).ln() + series - shift
}

/// The regularized lower incomplete gamma function `P(a, x) = γ(a, x) / Γ(a)`, `a > 0`.
///
/// Below `x < a + 1` the power series `γ(a,x) = x^a e^{−x} Σ x^n / (a (a+1) … (a+n))`
/// converges fast; above it, the continued fraction of the upper function `Q = 1 − P`
/// (evaluated by the modified Lentz method) does. Returns 0 for `x ≤ 0`, 1 for `x = ∞`.
pub fn regularized_gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x.is_infinite() {
        return 1.0;
    }
    let log_prefactor = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        let mut term = 1.0 / a;
        let mut sum = term;
        let mut denom = a;
        for _ in 0..10_000 {
            denom += 1.0;
            term *= x / denom;
            sum += term;
            if term.abs() < sum.abs() * 1e-17 {
                break;
            }
        }
        (sum * log_prefactor.exp()).clamp(0.0, 1.0)
    } else {
        (1.0 - upper_gamma_continued_fraction(a, x) * log_prefactor.exp()).clamp(0.0, 1.0)
    }
}

/// The continued fraction `Γ(a, x) e^x x^{−a}` = `1/(x+1−a− 1·(1−a)/(x+3−a− 2·(2−a)/(x+5−a− …)))`.
fn upper_gamma_continued_fraction(a: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let mut b = x + 1.0 - a;
    let mut c = 1.0 / TINY;
    let mut d = 1.0 / b;
    let mut h = d;
    for i in 1..10_000 {
        let an = -(i as f64) * (i as f64 - a);
        b += 2.0;
        d = an * d + b;
        if d.abs() < TINY {
            d = TINY;
        }
        c = b + an / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let delta = d * c;
        h *= delta;
        if (delta - 1.0).abs() < 1e-16 {
            break;
        }
    }
    h
}

/// CDF of χ² with `dof` degrees of freedom at `x`: `P(dof/2, x/2)`.
pub fn chi2_cdf(dof: usize, x: f64) -> f64 {
    regularized_gamma_p(dof as f64 / 2.0, x / 2.0)
}

/// The `q`-quantile of χ²_dof (`dof ≥ 1`, `0 < q < 1`): the `x` with `chi2_cdf(dof, x) = q`.
///
/// For `dof = 2` the distribution is exponential, `P = 1 − e^{−x/2}`, so `x = −2 ln(1 − q)`;
/// otherwise bracketing then bisection to the last bit. Returns `NaN` for arguments outside
/// the domain.
pub fn chi2_quantile(dof: usize, q: f64) -> f64 {
    if dof == 0 || !(q > 0.0 && q < 1.0) {
        return f64::NAN;
    }
    if dof == 2 {
        return -2.0 * (-q).ln_1p();
    }
    let mut lo = 0.0;
    let mut hi = dof as f64 + 10.0;
    while chi2_cdf(dof, hi) < q {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if chi2_cdf(dof, mid) < q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_gamma_matches_factorials_and_half_integers() {
        let mut fact = 1.0f64;
        for n in 1..20 {
            // Γ(n) = (n−1)!
            assert!((ln_gamma(n as f64) - fact.ln()).abs() < 1e-13, "n = {n}");
            fact *= n as f64;
        }
        // Γ(1/2) = √π, Γ(7/2) = 15√π/8.
        let sqrt_pi = std::f64::consts::PI.sqrt();
        assert!((ln_gamma(0.5) - sqrt_pi.ln()).abs() < 1e-13);
        assert!((ln_gamma(3.5) - (15.0 * sqrt_pi / 8.0).ln()).abs() < 1e-13);
    }

    #[test]
    fn cdf_matches_closed_forms() {
        for &x in &[0.01, 0.3, 1.0, 2.5, 7.0, 15.0, 40.0] {
            // dof 2: 1 − e^{−x/2}; dof 4: 1 − e^{−x/2}(1 + x/2).
            let c2 = 1.0 - (-x / 2.0f64).exp();
            let c4 = 1.0 - (-x / 2.0f64).exp() * (1.0 + x / 2.0);
            assert!(
                (chi2_cdf(2, x) - c2).abs() < 1e-14,
                "x = {x}: {}",
                chi2_cdf(2, x) - c2
            );
            assert!(
                (chi2_cdf(4, x) - c4).abs() < 1e-14,
                "x = {x}: {}",
                chi2_cdf(4, x) - c4
            );
        }
    }

    #[test]
    fn quantiles_match_tables() {
        // Standard table values of the 0.99 and 0.95 quantiles.
        let table = [
            (1, 0.99, 6.634_896_601),
            (2, 0.99, 9.210_340_372),
            (3, 0.99, 11.344_866_73),
            (4, 0.99, 13.276_704_14),
            (1, 0.95, 3.841_458_821),
            (2, 0.95, 5.991_464_547),
            (6, 0.95, 12.591_587_24),
        ];
        for (dof, q, x) in table {
            let got = chi2_quantile(dof, q);
            assert!((got - x).abs() < 1e-8, "dof {dof} q {q}: {got} vs {x}");
            assert!((chi2_cdf(dof, got) - q).abs() < 1e-12);
        }
        assert!(chi2_quantile(0, 0.5).is_nan());
        assert!(chi2_quantile(2, 1.0).is_nan());
    }
}
