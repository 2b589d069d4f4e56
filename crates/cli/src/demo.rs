//! `mvg demo [--seed S] [--output DIR]`.

use crate::output::write_all;
use crate::Failure;
use mvg::io::{write_reconstruction, write_tracks_csv};
use mvg::pipeline::{demo, DemoOptions};
use std::path::{Path, PathBuf};

/// Arguments of `mvg demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Seed of the embedded scene.
    #[arg(long, default_value_t = 11)]
    seed: u64,
    /// Also write tracks.csv, truth.json and reconstruction.json to this folder.
    #[arg(long)]
    output: Option<PathBuf>,
}

/// Run the embedded pipeline and print its summary.
pub fn run(a: Args) -> Result<(), Failure> {
    let opts = DemoOptions {
        seed: a.seed,
        ..DemoOptions::default()
    };
    let run = demo(&opts)?;
    let t = &run.scene.tracks;
    println!(
        "mvg demo: protocol B circular motion, {} views, {} points, Gaussian noise {} px, seed {}",
        t.views(),
        t.tracks(),
        opts.sigma,
        opts.seed
    );
    println!("stages: true-camera tensors vs tracks -> projective factorization of the tracks (one-shot, 10 iterations) -> DLT resection -> linear triangulation -> RQ decomposition");
    for (name, value) in &run.figures {
        println!("  {name:<40} {value:>12.6}");
    }
    if let Some(dir) = &a.output {
        let truth = run.scene.truth();
        let files = write_all(
            dir,
            vec![
                ("tracks.csv", Box::new(|p: &Path| write_tracks_csv(p, t))),
                (
                    "truth.json",
                    Box::new(|p: &Path| write_reconstruction(p, &truth)),
                ),
                (
                    "reconstruction.json",
                    Box::new(|p: &Path| write_reconstruction(p, &run.reconstruction)),
                ),
            ],
        )?;
        for f in files {
            println!("wrote {}", f.display());
        }
    }
    Ok(())
}
