//! `mvg info INPUT [--format F]`.

use crate::Failure;
use mvg::io::{read_tracks, TrackFormat};
use serde_json::json;
use std::path::PathBuf;

/// Arguments of `mvg info`.
#[derive(clap::Args)]
pub struct Args {
    /// The track file or folder.
    input: PathBuf,
    /// Track file format: vgg, viff, matrix, csv or auto.
    #[arg(long, default_value = "auto")]
    format: String,
}

/// Print one JSON object describing the tracks.
pub fn run(a: Args) -> Result<(), Failure> {
    let format: TrackFormat = a.format.parse()?;
    let (t, used) = read_tracks(&a.input, format)?;
    let out = json!({
        "format": used.as_str(),
        "views": t.views(),
        "tracks": t.tracks(),
        "observations": t.observations(),
        "missing_fraction": t.missing_fraction(),
        "track_length_histogram": t.length_histogram(),
    });
    println!(
        "{}",
        serde_json::to_string_pretty(&out).expect("serializable")
    );
    Ok(())
}
