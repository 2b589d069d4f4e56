//! `mvg`: the command-line front end of the mvg library.
//!
//! Exit status: 0 done; 2 unusable input or arguments (the message names the file, line and
//! reason); 3 the data are degenerate or the method failed (the message says what and what
//! to try). Nothing is written on failure.

mod demo;
mod estimate;
mod eval;
mod info;
mod output;
mod reconstruct;
mod synth;

use clap::{Parser, Subcommand};
use mvg::MvgError;
use std::process::ExitCode;

/// Multi-view geometry: matching tensors, projective reconstruction, autocalibration.
#[derive(Parser)]
#[command(name = "mvg", version, about, long_about = None, propagate_version = true)]
struct Cli {
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the whole pipeline on an embedded, seeded synthetic scene and print a summary.
    Demo(demo::Args),
    /// Reconstruct cameras and points from tracks (projective factorization of complete tracks).
    Reconstruct(reconstruct::Args),
    /// Write a seeded synthetic scene of one experiment protocol: DIR/tracks.csv and DIR/truth.json.
    Synth(synth::Args),
    /// Score a reconstruction file against tracks (and, with --truth, against ground truth).
    Eval(eval::Args),
    /// Read a track file and print its views, tracks, observations and track lengths.
    Info(info::Args),
    /// Estimate the fundamental matrix of two views from their common tracks (JSON).
    Fundamental(estimate::FundamentalArgs),
    /// Estimate the plane homography between two views from their common tracks (JSON).
    Homography(estimate::HomographyArgs),
    /// Estimate the essential matrix of two calibrated views from their common tracks (JSON).
    Essential(estimate::EssentialArgs),
    /// Estimate the trifocal tensor of three views from their common tracks (JSON).
    Trifocal(estimate::TrifocalArgs),
}

/// What a command failed with: an exit status and a message.
pub struct Failure {
    /// The exit status (2 unusable input, 3 degenerate data or failed method).
    pub code: u8,
    /// What went wrong and what to try.
    pub message: String,
}

impl From<MvgError> for Failure {
    fn from(e: MvgError) -> Self {
        Failure {
            code: if e.is_degenerate() { 3 } else { 2 },
            message: e.to_string(),
        }
    }
}

impl Failure {
    /// Unusable arguments (exit 2).
    pub fn usage(message: impl Into<String>) -> Self {
        Failure {
            code: 2,
            message: message.into(),
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Some(t) = cli.threads {
        if t == 0 {
            eprintln!("mvg: error: --threads must be at least 1");
            return ExitCode::from(2);
        }
        // Only fails if a pool already exists, which cannot happen this early.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global();
    }
    let result = match cli.command {
        Command::Demo(a) => demo::run(a),
        Command::Reconstruct(a) => reconstruct::run(a),
        Command::Synth(a) => synth::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Info(a) => info::run(a),
        Command::Fundamental(a) => estimate::fundamental(a),
        Command::Homography(a) => estimate::homography(a),
        Command::Essential(a) => estimate::essential(a),
        Command::Trifocal(a) => estimate::trifocal(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("mvg: error: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}
