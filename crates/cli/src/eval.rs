//! `mvg eval RECON.json --tracks INPUT [--format F] [--truth TRUTH.json]`.

use crate::Failure;
use mvg::io::{read_reconstruction, read_tracks, TrackFormat};
use mvg::metrics;
use serde_json::{json, Map, Value};
use std::path::PathBuf;

/// Arguments of `mvg eval`.
#[derive(clap::Args)]
pub struct Args {
    /// The reconstruction file (JSON).
    recon: PathBuf,
    /// The tracks it was made from.
    #[arg(long)]
    tracks: PathBuf,
    /// Track file format: vgg, viff, matrix, csv or auto.
    #[arg(long, default_value = "auto")]
    format: String,
    /// A ground-truth reconstruction: also report the 3D error after alignment.
    #[arg(long)]
    truth: Option<PathBuf>,
}

/// Print one JSON object with the reprojection figures (and the 3D error with `--truth`).
pub fn run(a: Args) -> Result<(), Failure> {
    let format: TrackFormat = a.format.parse()?;
    let rec = read_reconstruction(&a.recon)?;
    let (tracks, used) = read_tracks(&a.tracks, format)?;
    if tracks.views() > rec.views() || tracks.tracks() > rec.tracks() {
        return Err(Failure::usage(format!(
            "{}: the tracks ({} views, {} tracks) do not belong to the reconstruction {} ({} views, {} tracks)",
            a.tracks.display(),
            tracks.views(),
            tracks.tracks(),
            a.recon.display(),
            rec.views(),
            rec.tracks()
        )));
    }
    // The reconstruction may know views or tracks the file never mentions (all unseen): pad.
    let mut padded = mvg::Tracks::new(rec.views(), rec.tracks());
    for i in 0..tracks.views() {
        for (j, p) in tracks.view_observations(i) {
            padded.set(i, j, p);
        }
    }
    let stats = metrics::reprojection_stats(&rec, &padded)?;
    let mut out = Map::new();
    out.insert("format".into(), used.as_str().into());
    out.insert("frame".into(), rec.frame.as_str().into());
    for (k, v) in stats.to_stats() {
        out.insert(k, v);
    }
    if let Some(t) = &a.truth {
        let truth = read_reconstruction(t)?;
        if truth.tracks() != rec.tracks() {
            return Err(Failure::usage(format!(
                "{}: {} tracks, the reconstruction has {}",
                t.display(),
                truth.tracks(),
                rec.tracks()
            )));
        }
        let cmp = metrics::compare_to_truth_reconstruction(&rec, &truth)?;
        out.insert(
            "truth".into(),
            json!({
                "aligned_by": cmp.aligned_by.as_str(),
                "points_used": cmp.points_used,
                "rms_3d": cmp.rms_3d,
                "max_3d": cmp.max_3d,
                "scene_size": cmp.scene_size,
                "error_3d_percent": cmp.error_3d_percent,
            }),
        );
    }
    println!(
        "{}",
        serde_json::to_string_pretty(&Value::Object(out)).expect("serializable")
    );
    Ok(())
}
