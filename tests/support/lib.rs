//! Shared helpers of the whole-system tests.
//!
//! The public data sets are not part of the repository: they live in `../shared/data` beside
//! the checkout, or wherever `MVG_DATA_DIR` points. Tests that need one call [`dataset`], which
//! skips (returns `None`, with a message) when it is absent, except under CI (`CI=true`), where
//! a missing data set is a failure.

pub mod real_pairs;
pub mod tables;

use std::path::{Path, PathBuf};

/// The environment variable naming the folder of the public data sets.
pub const DATA_DIR_VAR: &str = "MVG_DATA_DIR";

/// The folder of the public data sets: `$MVG_DATA_DIR` when set (and not empty), else
/// `<workspace root>/../shared/data`; `None` when that folder does not exist.
pub fn data_dir() -> Option<PathBuf> {
    let dir = match std::env::var_os(DATA_DIR_VAR) {
        Some(v) if !v.is_empty() => PathBuf::from(v),
        _ => {
            // The manifest directory of mvg-suite is the workspace root.
            let root = Path::new(env!("CARGO_MANIFEST_DIR"));
            root.parent().unwrap_or(root).join("shared").join("data")
        }
    };
    dir.is_dir().then_some(dir)
}

/// The folder of data set `name` (for example `"house"`), or `None` when it is missing.
///
/// When missing, this panics if the environment variable `CI` is `"true"`, and otherwise prints
/// `skipping: dataset NAME not found (set MVG_DATA_DIR)` to stderr and returns `None`, so the
/// calling test can return early.
pub fn dataset(name: &str) -> Option<PathBuf> {
    if let Some(path) = data_dir().map(|d| d.join(name)).filter(|p| p.exists()) {
        return Some(path);
    }
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("dataset {name} not found (set {DATA_DIR_VAR}); data sets are required under CI");
    }
    eprintln!("skipping: dataset {name} not found (set {DATA_DIR_VAR})");
    None
}

/// The best-known projective optimum of each public set (PROTOCOLS A: Hong, Zach, Fitzgibbon &
/// Cipolla, ECCV 2016, Table 7, re-derived by an independent bundle adjustment):
/// `(set, track file inside its folder ("" for the VGG folder itself), normalized_cost_px)`,
/// `normalized_cost_px = sqrt(E / 2V)` over the observations of the tracks seen in ≥ 2 views.
pub const PROJECTIVE_OPTIMA: [(&str, &str, f64); 9] = [
    ("house", "", 0.441660),
    ("corridor", "", 0.272462),
    ("merton1", "", 0.118450),
    ("merton2", "", 0.158851),
    ("merton3", "", 0.136852),
    ("library", "", 0.172830),
    ("wadham", "", 0.135711),
    ("dinosaur_trimmed", "rotdino.M_inliers.txt", 1.114493),
    ("dinosaur", "points.txt", 1.166165),
];
