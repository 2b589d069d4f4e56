//! Protocol J (docs/protocols.md; Triggs, SMILE'98, §5): the ground-truth feature residual of the matching-tensor
//! estimators, printed as markdown tables.
//!
//! ```sh
//! cargo run --release --example gfr_table -- [--trials 1000] [--motion forward|lateral]
//!     [--trifocal-trials 400] [--large-trifocal-trials 100] [--robust-trials 1000]
//!     [--robust-trifocal-trials 300] [--robust-n 100] [--tables f,h,e,t,robust] [--threads N]
//! ```
//!
//! The trifocal estimators are far slower than the two-view ones (camera extraction, the
//! algebraic fit and the optimal fit take milliseconds to a second per trial), so the trifocal
//! rows default to fewer trials — 400, and 100 at n = 1000 — and so do the robust trifocal
//! rows (300); the output says so. With those defaults the whole run takes about 9 CPU
//! minutes (8–11 minutes of wall time measured on 2 cores shared with other builds).
//!
//! GFR is the squared Mahalanobis distance (σ units) of the *noise-free* features from the
//! *estimated* relation, summed over the features used. For a statistically optimal estimator
//! it follows `χ²_ν` whatever the number of features `n` (`ν` = 7 for F, 8 for H, 5 for E, 18
//! for the trifocal tensor), so mean GFR/ν ≈ 1 and a Kolmogorov–Smirnov test against `χ²_ν`
//! does not reject; a biased estimator's GFR grows with `n`.
//!
//! Scenes come from [`mvg::synth::protocol_j::trial`] (f = 1000 px, 1000 × 1000 px images,
//! scene ~10 units away, σ = 1 px). Trial `s` of every row uses seed `s`, so the methods of a
//! row are compared on the same data and the tables do not depend on the thread count.
//!
//! Geometries:
//! - F, E, T: *strong* = points filling a depth volume (8–12 units), *weak* = a slanted plane
//!   with 1 % out-of-plane scatter (near-degenerate for F and T);
//! - H: *strong* = a slanted plane filling the image, *weak* = the same plane seen through a
//!   narrow window — only points whose noise-free image in view i lies in the central 20 % ×
//!   20 % of the image (200 × 200 px) are kept, so the perspective part of H is weakly
//!   determined (the fit is close to affine-degenerate).
//!
//! GFR of each method:
//! - F, H: first-order (Sampson) distances of the noise-free pairs from the estimate;
//! - E: the same for the pixel fundamental matrix `K⁻ᵀ E K⁻¹`;
//! - T: optimal 3-view reprojection error of each noise-free triple for the cameras of the
//!   estimate — those `estimate_trifocal` returns in `info.cameras`. The linear tensor is not
//!   consistent; its cameras are the library's extraction from it (in standardized or pixel
//!   coordinates, whichever reprojects the noisy triples better), so the "linear" column
//!   measures the linear tensor projected onto consistent ones that way.
//!
//! Per method the columns are: mean GFR/ν; `bulk`, the mean GFR/ν of the trials with
//! GFR ≤ 10 ν; the KS statistic `D` and its p-value; `>10ν` (trials with GFR > 10 ν — far in the
//! χ² tail, where χ²_ν has probability < 1e-8 for these ν: a wrong local minimum or a
//! breakdown, which dominates the mean); `warn` (trials whose estimator returned a warning,
//! e.g. the refinement stopped without converging) and `fail` (an error or a non-finite GFR;
//! left out of the mean and the KS test).
//!
//! The last table runs the robust F (n = 100 and 1000) and T (n = 100) estimators with 0 %,
//! 30 % and 50 % gross outliers (an outlier replaces the point of one randomly chosen view of a
//! correspondence by a point uniform in the image; `--robust-n` sets the smaller n) and reports
//! GFR/ν over the true inliers' noise-free features, next to the optimal (direct) estimator run
//! on the true inliers alone, with the inlier recall and the fraction of outliers accepted.

use mvg::estimate::fundamental::{OptimalMethod, OptimalOptions};
use mvg::estimate::robust::chi2_cdf;
use mvg::estimate::robust::{RobustFundamentalOptions, RobustOptions};
use mvg::estimate::trifocal::triple_distance_sq;
use mvg::estimate::{
    estimate_essential, estimate_fundamental, estimate_homography, estimate_trifocal,
    EssentialMethod, Estimate, FitInfo, FundamentalMethod, HomographyMethod, RobustEstimation,
    TrifocalInfo, TrifocalMethod,
};
use mvg::geom::{Mat3, Mat34, Vec2};
use mvg::metrics::{gfr_fundamental, gfr_homography};
use mvg::synth::protocol_j::{inject_outliers, trial, Geometry, Motion, Trial, IMAGE_PX};
use mvg::tensor::Trifocal;
use mvg::{MvgError, Result};
use rayon::prelude::*;
use std::time::Instant;

/// Image noise σ (px) of every trial.
const SIGMA: f64 = 1.0;
/// Numbers of features of the rows (9 is the smallest count every estimator here accepts).
const SIZES: [usize; 5] = [9, 20, 50, 100, 1000];
/// Half side of the narrow window of the weak homography scene, in px (20 % of the image).
const WINDOW_HALF_PX: f64 = 100.0;

/// Command-line settings.
struct Config {
    trials: usize,
    motion: Motion,
    trifocal_trials: usize,
    large_trifocal_trials: usize,
    robust_trials: usize,
    robust_trifocal_trials: usize,
    robust_n: usize,
    tables: Vec<String>,
}

fn parse_args() -> std::result::Result<Config, String> {
    let mut cfg = Config {
        trials: 1000,
        motion: Motion::Forward,
        trifocal_trials: 400,
        large_trifocal_trials: 100,
        robust_trials: 1000,
        robust_trifocal_trials: 300,
        robust_n: 100,
        tables: ["f", "h", "e", "t", "robust"].map(String::from).to_vec(),
    };
    // Trial counts given explicitly are kept; the others are capped by --trials.
    let mut explicit = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let mut value = || args.next().ok_or_else(|| format!("{flag} needs a value"));
        let count = |v: String| v.parse::<usize>().map_err(|e| format!("{flag}: {e}"));
        match flag.as_str() {
            "--trials" => cfg.trials = count(value()?)?,
            "--trifocal-trials" => cfg.trifocal_trials = count(value()?)?,
            "--large-trifocal-trials" => cfg.large_trifocal_trials = count(value()?)?,
            "--robust-trials" => cfg.robust_trials = count(value()?)?,
            "--robust-trifocal-trials" => cfg.robust_trifocal_trials = count(value()?)?,
            "--robust-n" => cfg.robust_n = count(value()?)?,
            "--motion" => {
                cfg.motion = match value()?.as_str() {
                    "forward" => Motion::Forward,
                    "lateral" => Motion::Lateral,
                    m => return Err(format!("--motion: use forward or lateral, not {m:?}")),
                }
            }
            "--tables" => {
                cfg.tables = value()?
                    .split(',')
                    .map(|s| s.trim().to_lowercase())
                    .collect()
            }
            "--threads" => {
                let n = count(value()?)?;
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build_global()
                    .map_err(|e| e.to_string())?;
            }
            "-h" | "--help" => {
                println!(
                    "gfr_table [--trials N] [--motion forward|lateral] [--trifocal-trials N] \
                     [--large-trifocal-trials N] [--robust-trials N] [--robust-trifocal-trials N] \
                     [--robust-n N] [--tables f,h,e,t,robust] [--threads N]"
                );
                std::process::exit(0);
            }
            other => return Err(format!("unknown argument {other:?} (see --help)")),
        }
        explicit.push(flag);
    }
    let given = |f: &str| explicit.iter().any(|e| e == f);
    let trials = cfg.trials;
    for (flag, count) in [
        ("--trifocal-trials", &mut cfg.trifocal_trials),
        ("--large-trifocal-trials", &mut cfg.large_trifocal_trials),
        ("--robust-trials", &mut cfg.robust_trials),
        ("--robust-trifocal-trials", &mut cfg.robust_trifocal_trials),
    ] {
        if !given(flag) {
            *count = (*count).min(trials);
        }
        if *count == 0 {
            return Err(format!("{flag}: the trial count must be positive"));
        }
    }
    if cfg.trials == 0 || cfg.robust_n < 20 {
        return Err("--trials must be positive and --robust-n at least 20".into());
    }
    Ok(cfg)
}

// ---------------------------------------------------------------------------------------------
// Statistics: mean, and the Kolmogorov–Smirnov test against χ²_ν.

/// Summary of one method over the trials of a row.
struct Stats {
    /// Mean GFR / ν over the successful trials.
    mean_over_nu: f64,
    /// Mean GFR / ν over the successful trials with GFR ≤ 10 ν (≈ 1 for χ²_ν, whose tail
    /// beyond 10 ν is negligible): the bulk of the distribution without the breakdowns.
    bulk_mean_over_nu: f64,
    /// KS statistic `D = sup |F_n(x) − F_χ²ν(x)|`.
    ks_d: f64,
    /// Asymptotic p-value of `D`.
    ks_p: f64,
    /// Trials with GFR > 10 ν.
    gross: usize,
    /// Trials whose estimate carried a warning.
    warned: usize,
    /// Trials whose estimate failed or whose GFR is not finite.
    failures: usize,
}

/// The Kolmogorov survival function `Q(λ) = P(√n D > λ) = 2 Σ_{k≥1} (−1)^{k−1} e^{−2k²λ²}`.
///
/// The alternating series converges fast for large `λ` only; below 1.18 the equivalent
/// theta-function form `1 − (√(2π)/λ) Σ_{k≥1} e^{−(2k−1)²π²/(8λ²)}` is used instead.
fn kolmogorov_q(lambda: f64) -> f64 {
    use std::f64::consts::PI;
    if lambda <= 0.0 {
        return 1.0;
    }
    if lambda < 1.18 {
        let s: f64 = (1..=8)
            .map(|k| (-((2 * k - 1) as f64).powi(2) * PI * PI / (8.0 * lambda * lambda)).exp())
            .sum();
        (1.0 - (2.0 * PI).sqrt() / lambda * s).clamp(0.0, 1.0)
    } else {
        let s: f64 = (1..=100)
            .map(|k| {
                let sign = if k % 2 == 1 { 1.0 } else { -1.0 };
                sign * (-2.0 * (k * k) as f64 * lambda * lambda).exp()
            })
            .sum();
        (2.0 * s).clamp(0.0, 1.0)
    }
}

/// KS statistic and p-value of `samples` against `χ²_ν`. The p-value is `Q(λ)` at Stephens'
/// corrected `λ = (√n + 0.12 + 0.11/√n) D`, accurate for n ≳ 5.
fn ks_chi2(samples: &[f64], nu: usize) -> (f64, f64) {
    let mut x = samples.to_vec();
    x.sort_by(f64::total_cmp);
    let n = x.len() as f64;
    let d = x
        .iter()
        .enumerate()
        .map(|(k, v)| {
            let f = chi2_cdf(nu, *v);
            (f - k as f64 / n).max((k + 1) as f64 / n - f)
        })
        .fold(0.0, f64::max);
    let sn = n.sqrt();
    (d, kolmogorov_q((sn + 0.12 + 0.11 / sn) * d))
}

fn stats(values: &[Outcome], nu: usize) -> Stats {
    let ok: Vec<f64> = values
        .iter()
        .filter_map(|o| o.gfr)
        .filter(|v| v.is_finite())
        .collect();
    let failures = values.len() - ok.len();
    let gross = ok.iter().filter(|v| **v > 10.0 * nu as f64).count();
    let warned = values.iter().filter(|o| o.warned).count();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / (v.len() as f64 * nu as f64);
    let bulk: Vec<f64> = ok
        .iter()
        .copied()
        .filter(|v| *v <= 10.0 * nu as f64)
        .collect();
    let (mean_over_nu, ks_d, ks_p) = if ok.is_empty() {
        (f64::NAN, f64::NAN, f64::NAN)
    } else {
        let (d, p) = ks_chi2(&ok, nu);
        (mean(&ok), d, p)
    };
    Stats {
        mean_over_nu,
        bulk_mean_over_nu: if bulk.is_empty() {
            f64::NAN
        } else {
            mean(&bulk)
        },
        ks_d,
        ks_p,
        gross,
        warned,
        failures,
    }
}

fn fmt_p(p: f64) -> String {
    if !p.is_finite() {
        "–".into()
    } else if p < 1e-300 {
        "<1e-300".into()
    } else if p < 1e-3 {
        format!("{p:.0e}")
    } else {
        format!("{p:.3}")
    }
}

fn fmt_mean(m: f64) -> String {
    if !m.is_finite() {
        "–".into()
    } else if m >= 100.0 {
        format!("{m:.0}")
    } else {
        format!("{m:.3}")
    }
}

// ---------------------------------------------------------------------------------------------
// Scenes.

/// Scene variants of the rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Variant {
    /// A depth volume.
    Strong,
    /// A plane with 1 % out-of-plane scatter.
    Weak,
    /// A plane filling the image.
    Plane,
    /// A plane seen through the central 200 × 200 px window of view i.
    PlaneWindow,
}

impl Variant {
    fn label(self) -> &'static str {
        match self {
            Variant::Strong => "strong",
            Variant::Weak => "weak",
            Variant::Plane => "plane (strong)",
            Variant::PlaneWindow => "plane, 200 px window (weak)",
        }
    }
}

fn scene(views: usize, variant: Variant, motion: Motion, n: usize, seed: u64) -> Result<Trial> {
    match variant {
        Variant::Strong => trial(views, Geometry::Strong, motion, n, SIGMA, seed),
        Variant::Weak => trial(views, Geometry::Weak, motion, n, SIGMA, seed),
        Variant::Plane => trial(views, Geometry::Planar, motion, n, SIGMA, seed),
        Variant::PlaneWindow => windowed_plane(views, motion, n, seed),
    }
}

/// A planar trial keeping only the points whose noise-free view-i image lies in the central
/// window. The selection looks at noise-free positions only, so the kept noise is unbiased.
fn windowed_plane(views: usize, motion: Motion, n: usize, seed: u64) -> Result<Trial> {
    let centre = IMAGE_PX / 2.0;
    let inside =
        |p: &Vec2| (p.x - centre).abs() <= WINDOW_HALF_PX && (p.y - centre).abs() <= WINDOW_HALF_PX;
    // About 1/16 of the points of the planar scene fall in the window.
    let mut generated = 24 * n + 64;
    for _ in 0..4 {
        let t = trial(views, Geometry::Planar, motion, generated, SIGMA, seed)?;
        let keep: Vec<usize> = (0..generated)
            .filter(|&k| inside(&t.clean[0][k]))
            .take(n)
            .collect();
        if keep.len() == n {
            let pick = |v: &Vec<Vec2>| keep.iter().map(|&k| v[k]).collect::<Vec<_>>();
            return Ok(Trial {
                cameras: t.cameras.clone(),
                points: keep.iter().map(|&k| t.points[k]).collect(),
                clean: t.clean.iter().map(pick).collect(),
                noisy: t.noisy.iter().map(pick).collect(),
                sigma: t.sigma,
            });
        }
        generated *= 2;
    }
    Err(MvgError::degenerate(
        "too few points fall in the window",
        "enlarge the window",
    ))
}

// ---------------------------------------------------------------------------------------------
// GFR of each estimator on one trial.

fn optimal(method: OptimalMethod) -> OptimalOptions {
    OptimalOptions {
        method,
        ..OptimalOptions::default()
    }
}

/// The robust search's options with seed `seed`.
fn search(seed: u64) -> RobustOptions {
    RobustOptions {
        seed,
        ..RobustOptions::default()
    }
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// What one estimator gave on one trial.
#[derive(Debug, Clone, Copy, Default)]
struct Outcome {
    /// The GFR, `None` when the estimate failed or the GFR is not finite.
    gfr: Option<f64>,
    /// The estimate carried a warning (no convergence, dominant plane…).
    warned: bool,
}

fn outcome<M, I: AsRef<FitInfo>>(
    result: Result<Estimate<M, I>>,
    gfr: impl Fn(&Estimate<M, I>) -> Option<f64>,
) -> Outcome {
    match result {
        Ok(e) => Outcome {
            gfr: gfr(&e),
            warned: !e.info.as_ref().warnings.is_empty(),
        },
        Err(_) => Outcome::default(),
    }
}

fn fundamental_gfrs(t: &Trial) -> Vec<Outcome> {
    let (xi, xj) = (&t.noisy[0], &t.noisy[1]);
    let gfr =
        |e: &Estimate<Mat3, _>| finite(gfr_fundamental(&e.model, &t.clean[0], &t.clean[1], SIGMA));
    let run =
        |method: FundamentalMethod| outcome(estimate_fundamental(xi, xj, SIGMA, &method), gfr);
    vec![
        run(FundamentalMethod::EightPoint),
        run(FundamentalMethod::Optimal(optimal(OptimalMethod::Reduced))),
        run(FundamentalMethod::Optimal(optimal(OptimalMethod::Direct))),
    ]
}

fn homography_gfrs(t: &Trial) -> Vec<Outcome> {
    let (xi, xj) = (&t.noisy[0], &t.noisy[1]);
    let gfr =
        |e: &Estimate<Mat3, _>| finite(gfr_homography(&e.model, &t.clean[0], &t.clean[1], SIGMA));
    let run = |method: HomographyMethod| outcome(estimate_homography(xi, xj, SIGMA, &method), gfr);
    vec![
        run(HomographyMethod::Dlt),
        run(HomographyMethod::Optimal(optimal(OptimalMethod::Reduced))),
        run(HomographyMethod::Optimal(optimal(OptimalMethod::Direct))),
    ]
}

fn essential_gfrs(t: &Trial) -> Vec<Outcome> {
    let (xi, xj) = (&t.noisy[0], &t.noisy[1]);
    let (ki, kj) = (t.cameras[0].k, t.cameras[1].k);
    let (Some(ki_inv), Some(kj_inv)) = (ki.try_inverse(), kj.try_inverse()) else {
        return vec![Outcome::default(); 2];
    };
    let gfr = |e: &Estimate<Mat3, _>| {
        let f = kj_inv.transpose() * e.model * ki_inv;
        finite(gfr_fundamental(&f, &t.clean[0], &t.clean[1], SIGMA))
    };
    let run = |method: EssentialMethod| {
        outcome(estimate_essential(xi, xj, &ki, &kj, SIGMA, &method), gfr)
    };
    vec![
        run(EssentialMethod::EightPoint),
        run(EssentialMethod::Optimal(Default::default())),
    ]
}

/// Σ over the features `idx` of the optimal reprojection error of the noise-free triples.
fn trifocal_gfr(cams: &[Mat34; 3], t: &Trial, idx: impl Iterator<Item = usize>) -> Option<f64> {
    finite(
        idx.map(|k| {
            triple_distance_sq(cams, &[t.clean[0][k], t.clean[1][k], t.clean[2][k]], SIGMA)
        })
        .sum(),
    )
}

fn trifocal_gfrs(t: &Trial) -> Vec<Outcome> {
    let x = [t.noisy[0].as_slice(), &t.noisy[1], &t.noisy[2]];
    let gfr = |e: &Estimate<Trifocal, TrifocalInfo>| {
        trifocal_gfr(&e.info.cameras, t, 0..t.clean[0].len())
    };
    let run =
        |method: TrifocalMethod| outcome(estimate_trifocal(x[0], x[1], x[2], SIGMA, &method), gfr);
    vec![
        run(TrifocalMethod::Linear),
        run(TrifocalMethod::Algebraic),
        run(TrifocalMethod::Optimal(Default::default())),
    ]
}

// ---------------------------------------------------------------------------------------------
// Table of one tensor.

/// What one tensor table runs.
struct TensorTable {
    title: &'static str,
    nu: usize,
    views: usize,
    methods: &'static [&'static str],
    variants: [Variant; 2],
    gfrs: fn(&Trial) -> Vec<Outcome>,
}

fn run_rows(table: &TensorTable, cfg: &Config, trials_for: impl Fn(usize) -> usize) {
    let start = Instant::now();
    println!(
        "\n### {} — GFR/{} (χ²_{} expected for an optimal estimator)\n",
        table.title, table.nu, table.nu
    );
    let mut header = String::from("| geometry | n | trials |");
    let mut rule = String::from("|---|---:|---:|");
    for m in table.methods {
        header += &format!(
            " {m} GFR/{} | bulk | D | p | >10ν | warn | fail |",
            table.nu
        );
        rule += "---:|---:|---:|---:|---:|---:|---:|";
    }
    println!("{header} time (s) |\n{rule}---:|");
    for variant in table.variants {
        for n in SIZES {
            let trials = trials_for(n);
            let row_start = Instant::now();
            let rows: Vec<Vec<Outcome>> = (0..trials as u64)
                .into_par_iter()
                .map(
                    |seed| match scene(table.views, variant, cfg.motion, n, seed) {
                        Ok(t) => (table.gfrs)(&t),
                        Err(_) => vec![Outcome::default(); table.methods.len()],
                    },
                )
                .collect();
            let mut line = format!("| {} | {n} | {trials} |", variant.label());
            for m in 0..table.methods.len() {
                let column: Vec<Outcome> = rows.iter().map(|r| r[m]).collect();
                let s = stats(&column, table.nu);
                line += &format!(" {} |", stats_cells(&s));
            }
            println!("{line} {:.1} |", row_start.elapsed().as_secs_f64());
        }
    }
    println!("\nwall time: {:.1} s", start.elapsed().as_secs_f64());
}

// ---------------------------------------------------------------------------------------------
// Robust table.

/// One robust trial: the robust estimate and the optimal estimate from the true inliers alone
/// (GFR over the true inliers' noise-free features), and the inlier recall / outlier
/// acceptance rates of the robust inlier mask.
#[derive(Default)]
struct RobustTrial {
    robust: Outcome,
    optimum: Outcome,
    recall: Option<f64>,
    false_accept: Option<f64>,
}

fn mask_rates(found: &[bool], truth: &[bool]) -> (Option<f64>, Option<f64>) {
    let (mut tp, mut fp) = (0usize, 0usize);
    for (f, t) in found.iter().zip(truth) {
        match (f, t) {
            (true, true) => tp += 1,
            (true, false) => fp += 1,
            _ => {}
        }
    }
    let inliers = truth.iter().filter(|t| **t).count();
    let outliers = truth.len() - inliers;
    (
        (inliers > 0).then(|| tp as f64 / inliers as f64),
        (outliers > 0).then(|| fp as f64 / outliers as f64),
    )
}

fn rates<M, I: AsRef<FitInfo>>(
    robust: &Result<Estimate<M, I>>,
    truth: &[bool],
) -> (Option<f64>, Option<f64>) {
    robust
        .as_ref()
        .ok()
        .and_then(|e| e.info.as_ref().inliers.as_deref())
        .map_or((None, None), |m| mask_rates(m, truth))
}

fn robust_fundamental_trial(motion: Motion, n: usize, fraction: f64, seed: u64) -> RobustTrial {
    let Ok(t) = scene(2, Variant::Strong, motion, n, seed) else {
        return RobustTrial::default();
    };
    let mut noisy = t.noisy.clone();
    let truth = inject_outliers(&mut noisy, fraction, seed);
    let idx: Vec<usize> = (0..n).filter(|&k| truth[k]).collect();
    let pick = |v: &[Vec2]| idx.iter().map(|&k| v[k]).collect::<Vec<_>>();
    let (ci, cj) = (pick(&t.clean[0]), pick(&t.clean[1]));
    let gfr = |e: &Estimate<Mat3, _>| finite(gfr_fundamental(&e.model, &ci, &cj, SIGMA));
    let method = FundamentalMethod::Robust(RobustEstimation {
        search: RobustFundamentalOptions {
            search: search(seed),
            ..RobustFundamentalOptions::default()
        },
        ..RobustEstimation::default()
    });
    let robust = estimate_fundamental(&noisy[0], &noisy[1], SIGMA, &method);
    let (recall, false_accept) = rates(&robust, &truth);
    let optimum = estimate_fundamental(
        &pick(&noisy[0]),
        &pick(&noisy[1]),
        SIGMA,
        &FundamentalMethod::Optimal(optimal(OptimalMethod::Direct)),
    );
    RobustTrial {
        robust: outcome(robust, gfr),
        optimum: outcome(optimum, gfr),
        recall,
        false_accept,
    }
}

fn robust_trifocal_trial(motion: Motion, n: usize, fraction: f64, seed: u64) -> RobustTrial {
    let Ok(t) = scene(3, Variant::Strong, motion, n, seed) else {
        return RobustTrial::default();
    };
    let mut noisy = t.noisy.clone();
    let truth = inject_outliers(&mut noisy, fraction, seed);
    let idx: Vec<usize> = (0..n).filter(|&k| truth[k]).collect();
    let pick = |v: &[Vec2]| idx.iter().map(|&k| v[k]).collect::<Vec<_>>();
    let gfr = |e: &Estimate<Trifocal, TrifocalInfo>| {
        trifocal_gfr(&e.info.cameras, &t, idx.iter().copied())
    };
    let method = TrifocalMethod::Robust(RobustEstimation {
        search: search(seed),
        ..RobustEstimation::default()
    });
    let robust = estimate_trifocal(&noisy[0], &noisy[1], &noisy[2], SIGMA, &method);
    let (recall, false_accept) = rates(&robust, &truth);
    let optimum = estimate_trifocal(
        &pick(&noisy[0]),
        &pick(&noisy[1]),
        &pick(&noisy[2]),
        SIGMA,
        &TrifocalMethod::Optimal(Default::default()),
    );
    RobustTrial {
        robust: outcome(robust, gfr),
        optimum: outcome(optimum, gfr),
        recall,
        false_accept,
    }
}

fn mean_of(v: impl Iterator<Item = Option<f64>>) -> f64 {
    let (s, c) = v.flatten().fold((0.0, 0usize), |(s, c), x| (s + x, c + 1));
    if c == 0 {
        f64::NAN
    } else {
        s / c as f64
    }
}

fn stats_cells(s: &Stats) -> String {
    format!(
        "{} | {} | {:.3} | {} | {} | {} | {}",
        fmt_mean(s.mean_over_nu),
        fmt_mean(s.bulk_mean_over_nu),
        s.ks_d,
        fmt_p(s.ks_p),
        s.gross,
        s.warned,
        s.failures
    )
}

fn run_robust(cfg: &Config) {
    let start = Instant::now();
    println!(
        "\n### Robust F and T, strong geometry — GFR/ν over the true inliers\n\n\
         Outliers replace the point of one random view by a point uniform in the image. \
         F rows: {} trials, T rows: {} trials (--robust-trials, --robust-trifocal-trials).\n",
        cfg.robust_trials, cfg.robust_trifocal_trials
    );
    println!(
        "| tensor | n | outliers | robust GFR/ν | bulk | D | p | >10ν | warn | fail \
         | optimum on true inliers GFR/ν | bulk | D | p | >10ν | warn | fail \
         | robust − optimum | robust / optimum | inlier recall | outliers accepted | time (s) |"
    );
    println!("|---|{}", "---:|".repeat(21));
    type TrialFn = fn(Motion, usize, f64, u64) -> RobustTrial;
    let jobs: [(&str, usize, TrialFn, usize, usize); 3] = [
        (
            "F",
            7,
            robust_fundamental_trial,
            cfg.robust_n,
            cfg.robust_trials,
        ),
        ("F", 7, robust_fundamental_trial, 1000, cfg.robust_trials),
        (
            "T",
            18,
            robust_trifocal_trial,
            cfg.robust_n,
            cfg.robust_trifocal_trials,
        ),
    ];
    for (name, nu, run, n, count) in jobs {
        for fraction in [0.0, 0.3, 0.5] {
            let row_start = Instant::now();
            let trials: Vec<RobustTrial> = (0..count as u64)
                .into_par_iter()
                .map(|seed| run(cfg.motion, n, fraction, seed))
                .collect();
            let r = stats(&trials.iter().map(|t| t.robust).collect::<Vec<_>>(), nu);
            let o = stats(&trials.iter().map(|t| t.optimum).collect::<Vec<_>>(), nu);
            let recall = mean_of(trials.iter().map(|t| t.recall));
            let accepted = mean_of(trials.iter().map(|t| t.false_accept));
            let pct = |v: f64| {
                if v.is_finite() {
                    format!("{:.1} %", 100.0 * v)
                } else {
                    "–".into()
                }
            };
            println!(
                "| {name} | {n} | {:.0} % | {} | {} | {:.3} | {:.2} | {} | {} | {:.1} |",
                100.0 * fraction,
                stats_cells(&r),
                stats_cells(&o),
                r.mean_over_nu - o.mean_over_nu,
                r.mean_over_nu / o.mean_over_nu,
                pct(recall),
                pct(accepted),
                row_start.elapsed().as_secs_f64()
            );
        }
    }
    println!("\nwall time: {:.1} s", start.elapsed().as_secs_f64());
}

fn main() {
    let cfg = match parse_args() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("gfr_table: {e}");
            std::process::exit(2);
        }
    };
    let total = Instant::now();
    let motion = match cfg.motion {
        Motion::Forward => "forward (epipoles inside the image)",
        Motion::Lateral => "lateral (epipoles far outside the image)",
    };
    println!("## Protocol J: ground-truth feature residual");
    println!(
        "\nσ = {SIGMA} px, motion {motion}, {} trials per row (trial s uses seed s), {} threads.",
        cfg.trials,
        rayon::current_num_threads()
    );
    println!(
        "bulk: mean GFR/ν of the trials with GFR ≤ 10ν; D, p: Kolmogorov–Smirnov statistic \
         against χ²_ν and its asymptotic p-value; >10ν: trials with GFR > 10ν (breakdowns); warn: \
         trials whose estimator warned (e.g. no convergence); fail: trials whose estimate failed \
         (left out). H weak = the plane seen through a 200 × 200 px window."
    );
    let want = |t: &str| cfg.tables.iter().any(|x| x == t);
    let all = |_: usize| cfg.trials;
    if want("f") {
        run_rows(
            &TensorTable {
                title: "Fundamental matrix",
                nu: 7,
                views: 2,
                methods: &["8point", "optimal reduced", "optimal direct"],
                variants: [Variant::Strong, Variant::Weak],
                gfrs: fundamental_gfrs,
            },
            &cfg,
            all,
        );
    }
    if want("h") {
        run_rows(
            &TensorTable {
                title: "Homography (planar scenes)",
                nu: 8,
                views: 2,
                methods: &["dlt", "optimal reduced", "optimal direct"],
                variants: [Variant::Plane, Variant::PlaneWindow],
                gfrs: homography_gfrs,
            },
            &cfg,
            all,
        );
    }
    if want("e") {
        run_rows(
            &TensorTable {
                title: "Essential matrix",
                nu: 5,
                views: 2,
                methods: &["8point", "optimal"],
                variants: [Variant::Strong, Variant::Weak],
                gfrs: essential_gfrs,
            },
            &cfg,
            all,
        );
    }
    if want("t") {
        if cfg.trifocal_trials < cfg.trials || cfg.large_trifocal_trials < cfg.trials {
            println!(
                "\n(To keep the run short the trifocal rows use {} trials, {} at n = 1000; \
                 --trifocal-trials N and --large-trifocal-trials N change that.)",
                cfg.trifocal_trials, cfg.large_trifocal_trials
            );
        }
        run_rows(
            &TensorTable {
                title: "Trifocal tensor",
                nu: 18,
                views: 3,
                methods: &["linear", "algebraic", "optimal"],
                variants: [Variant::Strong, Variant::Weak],
                gfrs: trifocal_gfrs,
            },
            &cfg,
            |n| {
                if n >= 1000 {
                    cfg.large_trifocal_trials
                } else {
                    cfg.trifocal_trials
                }
            },
        );
    }
    if want("robust") {
        run_robust(&cfg);
    }
    println!("\ntotal wall time: {:.1} s", total.elapsed().as_secs_f64());
}
