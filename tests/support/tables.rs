//! Helpers of the examples that print tables: numeric command-line flags, quantiles and the
//! robust fundamental-matrix method they run.

use mvg::estimate::robust::{GateRules, RobustFundamentalOptions, RobustOptions};
use mvg::estimate::{FundamentalMethod, RobustEstimation};

/// `estimate_fundamental`'s robust method with its defaults but the search's `seed` and the
/// parallax gate's `rules`.
pub fn robust_fundamental(seed: u64, rules: GateRules) -> FundamentalMethod {
    FundamentalMethod::Robust(RobustEstimation {
        search: RobustFundamentalOptions {
            search: RobustOptions {
                seed,
                ..RobustOptions::default()
            },
            parallax_gate: rules,
        },
        ..RobustEstimation::default()
    })
}

/// The number after `--name` in `args`, or `default` when the flag is absent. Panics with the
/// flag's name on a value that is not a number.
pub fn numeric_flag(args: &[String], name: &str, default: f64) -> f64 {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(|v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name}: not a number: {v}"))
        })
        .unwrap_or(default)
}

/// The `p`-quantile (linear interpolation, as numpy's default) of `values` (not empty).
pub fn quantile(values: &[f64], p: f64) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let h = p * (v.len() - 1) as f64;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    v[lo] + (h - lo as f64) * (v[hi] - v[lo])
}
