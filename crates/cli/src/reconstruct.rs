//! `mvg reconstruct INPUT [--format F] [--frame projective|metric] [--output OUT.json] …`.
//!
//! The projective frame is reconstructed by projective factorization (Sturm–Triggs) of the
//! complete tracks.

use crate::Failure;
use mvg::factorize::{factorize_tracks, FactorizeNames, FactorizeOptions};
use mvg::io::{read_tracks, write_reconstruction, TrackFormat};
use mvg::Tracks;
use std::path::PathBuf;

/// Arguments of `mvg reconstruct`.
#[derive(clap::Args)]
pub struct Args {
    /// The track file or folder.
    input: PathBuf,
    /// Track file format: vgg, viff, matrix, csv or auto.
    #[arg(long, default_value = "auto")]
    format: String,
    /// The frame of the result. Only `projective` is available so far (the metric upgrade
    /// needs autocalibration).
    #[arg(long, default_value = "metric", value_parser = ["projective", "metric"])]
    frame: String,
    /// Write the reconstruction file (JSON) here; nothing is written on failure.
    #[arg(long)]
    output: Option<PathBuf>,
    /// Seed of the robust pair estimator.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print only errors.
    #[arg(long)]
    quiet: bool,
    /// Use only the tracks seen in every view (the others are left out of the result);
    /// without it, an incomplete track is an error.
    #[arg(long)]
    complete_only: bool,
    /// Per-image standardization.
    #[arg(long, default_value = "hartley", value_parser = ["hartley", "unit_box", "none"])]
    standardization: String,
    /// How the views are chained for depth recovery.
    #[arg(long, default_value = "serial", value_parser = ["serial", "parallel", "tree"])]
    chain: String,
    /// The key view of the parallel chain.
    #[arg(long, default_value_t = 0)]
    key: usize,
    /// Re-solve the depths jointly from all candidate view pairs (scale-consistent links).
    #[arg(long)]
    joint: bool,
    /// Estimator of each chained fundamental matrix.
    #[arg(long, default_value = "8point", value_parser = ["8point", "optimal", "robust"])]
    pair_method: String,
    /// Image noise σ in px, for the optimal and robust pair estimators.
    #[arg(long, default_value_t = 1.0)]
    sigma: f64,
    /// Depth start: chained from the F's, or affine (λ = 1, needs --iterations).
    #[arg(long, default_value = "chain", value_parser = ["chain", "affine"])]
    start: String,
    /// Balancing before each factorization.
    #[arg(long, default_value = "measurement", value_parser = ["measurement", "depths", "none"])]
    balancing: String,
    /// Rank-4 factorization method.
    #[arg(long, default_value = "auto", value_parser = ["auto", "svd", "subspace"])]
    rank4: String,
    /// Depth re-estimation iterations after the first factorization.
    #[arg(long, default_value_t = 0)]
    iterations: usize,
}

/// The tracks seen in every view, with their original numbers.
fn complete_tracks(t: &Tracks) -> (Tracks, Vec<usize>) {
    let keep: Vec<usize> = (0..t.tracks())
        .filter(|&j| (0..t.views()).all(|i| t.get(i, j).is_some()))
        .collect();
    let mut out = Tracks::new(t.views(), keep.len());
    for (k, &j) in keep.iter().enumerate() {
        for i in 0..t.views() {
            if let Some(p) = t.get(i, j) {
                out.set(i, k, p);
            }
        }
    }
    (out, keep)
}

/// Reconstruct, print a summary, and with `--output` write the reconstruction file.
pub fn run(a: Args) -> Result<(), Failure> {
    if a.frame == "metric" {
        return Err(Failure::usage(
            "--frame metric: the metric upgrade (autocalibration) is not available yet; use --frame projective",
        ));
    }
    let format: TrackFormat = a.format.parse()?;
    let (tracks, used) = read_tracks(&a.input, format)?;
    let (work, kept) = if a.complete_only {
        complete_tracks(&tracks)
    } else {
        let all = (0..tracks.tracks()).collect();
        (tracks.clone(), all)
    };
    if !a.complete_only && !work.is_complete() {
        let (_, complete) = complete_tracks(&tracks);
        return Err(Failure {
            code: 3,
            message: format!(
                "{}: {} of {} tracks are not seen in every view; projective factorization needs complete tracks: pass --complete-only to use the {} complete ones",
                a.input.display(),
                tracks.tracks() - complete.len(),
                tracks.tracks(),
                complete.len()
            ),
        });
    }
    let mut opts = FactorizeOptions {
        joint: a.joint,
        sigma_px: a.sigma,
        seed: a.seed,
        iterations: a.iterations,
        ..FactorizeOptions::default()
    };
    FactorizeNames {
        standardization: &a.standardization,
        chain: &a.chain,
        key: a.key,
        start: &a.start,
        balancing: &a.balancing,
        rank4: &a.rank4,
        pair: &a.pair_method,
    }
    .resolve(&mut opts)?;
    let f = factorize_tracks(&work, &opts)?;
    let mut rec = f.to_reconstruction();
    // Back to the input's numbering: tracks left out are unreconstructed.
    let mut points = vec![None; tracks.tracks()];
    for (k, &j) in kept.iter().enumerate() {
        points[j] = rec.points[k];
    }
    rec.points = points;
    rec.stats.insert(
        "rank_gap".into(),
        serde_json::json!(f.info.rank_gap.is_finite().then_some(f.info.rank_gap)),
    );
    rec.stats.insert(
        "conditioning".into(),
        serde_json::json!(f.info.conditioning),
    );
    rec.stats
        .insert("warnings".into(), serde_json::json!(f.info.warnings));
    if let Some(path) = &a.output {
        write_reconstruction(path, &rec)?;
    }
    if !a.quiet {
        println!(
            "mvg reconstruct: {} ({}), {} views, {} of {} tracks, projective factorization ({} start, {} chain, {} balancing, {})",
            a.input.display(),
            used.as_str(),
            f.info.views,
            f.info.points,
            tracks.tracks(),
            f.info.start,
            f.info.chain.unwrap_or("no"),
            f.info.balancing,
            f.info.rank4_method
        );
        println!(
            "  mean 2D error {:.6} px, normalized cost {:.6} px, sigma1/sigma4 {:.3}, sigma4/sigma5 {:.3}, factorizations {}",
            f.info.mean_error_px,
            f.info.normalized_cost_px,
            f.info.conditioning,
            f.info.rank_gap,
            f.info.factorizations
        );
        for w in &f.info.warnings {
            println!("  warning: {w}");
        }
        if let Some(path) = &a.output {
            println!("wrote {}", path.display());
        }
    }
    Ok(())
}
