//! Writing several output files so that a failure leaves none of them behind.

use crate::Failure;
use std::path::{Path, PathBuf};

/// Create `dir` (and parents) if needed.
pub fn ensure_dir(dir: &Path) -> Result<(), Failure> {
    std::fs::create_dir_all(dir).map_err(|e| {
        Failure::usage(format!(
            "{}: cannot create the output folder: {e}",
            dir.display()
        ))
    })
}

/// A deferred write of one file to the path it is given.
pub type Writer<'a> = Box<dyn FnOnce(&Path) -> mvg::Result<()> + 'a>;

/// Run each writer in turn; if one fails, remove the files the earlier ones wrote.
///
/// Each writer is expected to be atomic on its own (temporary file, then rename), so only
/// completed files can need removing.
pub fn write_all(files: Vec<(PathBuf, Writer<'_>)>) -> Result<Vec<PathBuf>, Failure> {
    let mut done: Vec<PathBuf> = Vec::new();
    for (path, write) in files {
        if let Err(e) = write(&path) {
            for p in &done {
                let _ = std::fs::remove_file(p);
            }
            return Err(e.into());
        }
        done.push(path);
    }
    Ok(done)
}
