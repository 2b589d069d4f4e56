//! Writing several output files so that a failure leaves none of them behind.

use crate::Failure;
use std::path::{Path, PathBuf};

/// A deferred write of one file to the path it is given.
pub type Writer<'a> = Box<dyn FnOnce(&Path) -> mvg::Result<()> + 'a>;

/// The hidden sibling a file is first written to.
fn staging_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.mvg-partial"))
}

/// Write every file of `files` into `dir` (created if needed), all or nothing.
///
/// Each writer first writes a hidden staging file; only when all of them have succeeded are
/// the staging files renamed over their targets. On failure the staging files are removed,
/// the existing outputs are left as they were, and a folder this call created is removed.
pub fn write_all(dir: &Path, files: Vec<(&str, Writer<'_>)>) -> Result<Vec<PathBuf>, Failure> {
    let created = !dir.exists();
    std::fs::create_dir_all(dir).map_err(|e| {
        Failure::usage(format!(
            "{}: cannot create the output folder: {e}",
            dir.display()
        ))
    })?;
    let mut staged: Vec<(PathBuf, PathBuf)> = Vec::new();
    let cleanup = |staged: &[(PathBuf, PathBuf)]| {
        for (tmp, _) in staged {
            let _ = std::fs::remove_file(tmp);
        }
        if created {
            let _ = std::fs::remove_dir(dir);
        }
    };
    for (name, write) in files {
        let target = dir.join(name);
        let tmp = staging_path(&target);
        if let Err(e) = write(&tmp) {
            let _ = std::fs::remove_file(&tmp);
            cleanup(&staged);
            return Err(e.into());
        }
        staged.push((tmp, target));
    }
    // A rename over a regular file cannot fail half-way; one over a folder can: refuse first.
    if let Some((_, target)) = staged.iter().find(|(_, t)| t.is_dir()) {
        cleanup(&staged);
        return Err(Failure::usage(format!(
            "{}: a folder is in the way of the output file",
            target.display()
        )));
    }
    for (k, (tmp, target)) in staged.iter().enumerate() {
        if let Err(e) = std::fs::rename(tmp, target) {
            cleanup(&staged[k..]);
            return Err(Failure::usage(format!(
                "{}: cannot write: {e}",
                target.display()
            )));
        }
    }
    Ok(staged.into_iter().map(|(_, t)| t).collect())
}
