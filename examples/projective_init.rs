//! Incremental projective reconstruction ([`mvg::pipeline::incremental_projective`]) of every
//! public data set, without ground truth, against the best-known projective optimum (Hong,
//! Zach, Fitzgibbon & Cipolla, ECCV 2016, Table 7, as re-derived independently), printed as a
//! markdown table.
//!
//! ```sh
//! MVG_DATA_DIR=<data folder> cargo run --release --example projective_init
//! ```
//!
//! `normalized_cost_px = sqrt(E / 2V)` over the observations of the tracks seen in ≥ 2 views,
//! squared loss. A missing set is skipped with a message.

use mvg::io::{read_tracks, TrackFormat};
use mvg::pipeline::{incremental_projective, IncrementalOptions};
use mvg_suite::{data_dir, PROJECTIVE_OPTIMA};
use std::time::Instant;

fn main() {
    let Some(base) = data_dir() else {
        eprintln!("skipping: no data folder (set MVG_DATA_DIR)");
        return;
    };
    println!("| dataset | views | tracks | final normalized_cost_px | best known | ratio | time (s) | placed order | BAs |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for (name, file, best) in PROJECTIVE_OPTIMA {
        let dir = base.join(name);
        if !dir.is_dir() {
            eprintln!("skipping {name}: {} not found", dir.display());
            continue;
        }
        let path = if file.is_empty() { dir } else { dir.join(file) };
        let (tracks, _) = match read_tracks(&path, TrackFormat::Auto) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("skipping {name}: {e}");
                continue;
            }
        };
        let start = Instant::now();
        let run = incremental_projective(&tracks, &IncrementalOptions::default());
        let secs = start.elapsed().as_secs_f64();
        match run {
            Ok(r) => {
                let costs: Vec<String> = r
                    .steps
                    .iter()
                    .map(|s| format!("{}v:{:.4}", s.views, s.final_cost_px))
                    .collect();
                println!(
                    "| {name} | {} | {} | {:.6} | {best:.6} | {:.5} | {secs:.2} | {:?} | {} |",
                    tracks.views(),
                    tracks.tracks(),
                    r.normalized_cost_px,
                    r.normalized_cost_px / best,
                    r.order,
                    costs.join(" "),
                );
                if !r.views_not_placed.is_empty() || !r.tracks_left_out.is_empty() {
                    eprintln!(
                        "{name}: views not placed {:?}, {} tracks left out",
                        r.views_not_placed,
                        r.tracks_left_out.len()
                    );
                }
            }
            Err(e) => println!(
                "| {name} | {} | {} | failed: {e} | {best:.6} | — | {secs:.2} | | |",
                tracks.views(),
                tracks.tracks()
            ),
        }
    }
}
