//! `mvg synth PROTOCOL … --output DIR`.

use crate::output::{ensure_dir, write_all};
use crate::Failure;
use mvg::io::{write_reconstruction, write_tracks_csv};
use mvg::synth::{self, Protocol, SynthOptions};
use std::path::PathBuf;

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
    if let Some(s) = a.noise {
        if !(s >= 0.0 && s.is_finite()) {
            return Err(Failure::usage(format!(
                "--noise: expected a non-negative number of pixels, got {s}"
            )));
        }
    }
    let opts = SynthOptions {
        views: a.views,
        points: a.points,
        noise: a.noise.map(|s| protocol.noise_with_level(s)),
        seed: a.seed,
        ..SynthOptions::default()
    };
    let scene = synth::generate(protocol, &opts)?;
    let mut truth = scene.truth();
    truth
        .stats
        .insert("protocol".into(), protocol.name().into());
    truth.stats.insert("seed".into(), a.seed.into());
    truth
        .stats
        .insert("noise_px".into(), scene_noise(&opts, protocol).into());
    ensure_dir(&a.output)?;
    let files = write_all(vec![
        (
            a.output.join("tracks.csv"),
            Box::new(|p: &std::path::Path| write_tracks_csv(p, &scene.tracks)),
        ),
        (
            a.output.join("truth.json"),
            Box::new(|p: &std::path::Path| write_reconstruction(p, &truth)),
        ),
    ])?;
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

fn scene_noise(opts: &SynthOptions, protocol: Protocol) -> f64 {
    opts.noise
        .unwrap_or_else(|| protocol.default_noise())
        .sigma()
}
