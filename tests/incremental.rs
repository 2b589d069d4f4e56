//! Incremental projective reconstruction of the public data sets without ground truth
//! ([`incremental_projective`]) against their best-known projective optima (Hong, Zach,
//! Fitzgibbon & Cipolla, ECCV 2016, Table 7, as re-derived independently).
//!
//! The data live outside the repository (see `mvg_suite::dataset`); a missing set is skipped
//! with a message, or fails under `CI=true`.

use mvg::io::{read_tracks, TrackFormat};
use mvg::pipeline::{incremental_projective, IncrementalOptions};
use mvg_suite::{dataset, PROJECTIVE_OPTIMA};

/// From the seed pair's fundamental matrix, resection and bundle adjustment, every set ends
/// at its best-known optimum, `normalized_cost_px = sqrt(E / 2V)` over the observations of the
/// tracks seen in ≥ 2 views (squared loss), to 10⁻⁵ relative, with every view placed.
#[test]
fn incremental_reconstruction_reaches_the_best_known_optima() {
    for (name, file, best) in PROJECTIVE_OPTIMA {
        let Some(dir) = dataset(name) else { continue };
        let path = if file.is_empty() { dir } else { dir.join(file) };
        let (tracks, _) = read_tracks(&path, TrackFormat::Auto).unwrap();
        let run = incremental_projective(&tracks, &IncrementalOptions::default()).unwrap();
        let cost = run.normalized_cost_px;
        println!(
            "{name}: {cost:.7} px (best known {best:.6}), order {:?}, {} tracks left out",
            run.order,
            run.tracks_left_out.len()
        );
        assert!(run.views_not_placed.is_empty(), "{name}: views not placed");
        assert!(
            (cost / best - 1.0).abs() < 1e-5,
            "{name}: {cost:.6} px against the best-known {best:.6}"
        );
    }
}
