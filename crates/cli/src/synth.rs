//! `mvg synth PROTOCOL … --output DIR`.

use crate::output::write_all;
use crate::Failure;
use mvg::io::{write_reconstruction, write_tracks_csv};
use mvg::synth::{self, Missing, Outliers, Protocol, SynthOptions};
use std::path::{Path, PathBuf};

/// Arguments of `mvg synth`.
#[derive(clap::Args)]
pub struct Args {
    /// Protocol: lateral, toward, circular (B), arc (C/D), cone (E), plane (F), critical (G), pose (H), calibrated (I).
    protocol: String,
    /// Number of views (default: the protocol's).
    #[arg(long)]
    views: Option<usize>,
    /// Number of points (default: the protocol's).
    #[arg(long)]
    points: Option<usize>,
    /// Noise level in px: σ for the Gaussian protocols, the half-width for the uniform ones (default: the protocol's).
    #[arg(long)]
    noise: Option<f64>,
    /// Fraction of the observations replaced by gross outliers (listed in truth.json's stats).
    #[arg(long, default_value_t = 0.0)]
    outliers: f64,
    /// Largest outlier displacement in px (each outlier is off by at least half of it).
    #[arg(long, default_value_t = 50.0)]
    outlier_px: f64,
    /// Fraction of the view × track entries removed at random (every track stays in ≥ 2 views).
    #[arg(long, conflicts_with = "track_length")]
    missing: Option<f64>,
    /// Track-like missing data: tracks appear, persist this many views on average, and vanish.
    #[arg(long)]
    track_length: Option<f64>,
    /// Seed of the random streams.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder (created if needed).
    #[arg(long)]
    output: PathBuf,
}

/// Generate and write the scene.
pub fn run(a: Args) -> Result<(), Failure> {
    let protocol: Protocol = a.protocol.parse()?;
    let opts = SynthOptions {
        views: a.views,
        points: a.points,
        noise: a.noise.map(|s| protocol.noise_with_level(s)),
        outliers: Outliers {
            fraction: a.outliers,
            magnitude_px: a.outlier_px,
        },
        missing: Missing::from_options(a.missing, a.track_length)?,
        seed: a.seed,
    };
    let scene = synth::generate(protocol, &opts)?;
    let mut truth = scene.truth();
    truth
        .stats
        .insert("protocol".into(), protocol.name().into());
    let outliers: Vec<[usize; 2]> = scene.outliers.iter().map(|&(i, j)| [i, j]).collect();
    truth.stats.insert(
        "outliers".into(),
        serde_json::to_value(outliers).expect("serializable"),
    );
    let files = write_all(
        &a.output,
        vec![
            (
                "tracks.csv",
                Box::new(|p: &Path| write_tracks_csv(p, &scene.tracks)),
            ),
            (
                "truth.json",
                Box::new(|p: &Path| write_reconstruction(p, &truth)),
            ),
        ],
    )?;
    println!(
        "{}: {} views, {} tracks, {} observations -> {}",
        protocol,
        scene.tracks.views(),
        scene.tracks.tracks(),
        scene.tracks.observations(),
        files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}
