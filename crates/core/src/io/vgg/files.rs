//! Finding the files of a VGG folder: the match files by suffix, the per-view files by prefix,
//! file number and suffix.

use crate::error::{Location, MvgError, Result};
use crate::io::parse::{folder_of, io_error};
use std::path::{Path, PathBuf};

/// A file named `<prefix><number><suffix>`.
#[derive(Debug, Clone)]
pub(crate) struct NumberedFile {
    /// The file number (view order).
    pub number: u64,
    /// How many digits the number is written with (for naming a missing file).
    pub digits: usize,
    /// The part before the number.
    pub prefix: String,
    /// The full path.
    pub path: PathBuf,
}

/// The regular files of `folder` as `(name, path)`, sorted by name.
fn list_files(folder: &Path) -> Result<Vec<(String, PathBuf)>> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(folder).map_err(|e| io_error(folder, e))? {
        let entry = entry.map_err(|e| io_error(folder, e))?;
        let path = entry.path();
        if path.is_file() {
            if let Some(name) = path.file_name().and_then(|n| n.to_str()) {
                out.push((name.to_string(), path));
            }
        }
    }
    out.sort();
    Ok(out)
}

/// The files of `folder` whose name ends in `suffix`, sorted by name.
pub(crate) fn files_ending_in(folder: &Path, suffix: &str) -> Result<Vec<PathBuf>> {
    Ok(list_files(folder)?
        .into_iter()
        .filter(|(n, _)| n.ends_with(suffix))
        .map(|(_, p)| p)
        .collect())
}

/// The prefix of a `<prefix><suffix>` file name (empty when the name has another form).
pub(crate) fn prefix_before(path: &Path, suffix: &str) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    name.strip_suffix(suffix).unwrap_or("").to_string()
}

/// The files `<prefix><digits><suffix>` of `folder` in numeric order.
///
/// With `prefix = None` any prefix is accepted, but all files must share one. Two files with the
/// same number (`1.P`, `001.P`) are an error.
pub(crate) fn numbered_files(
    folder: &Path,
    prefix: Option<&str>,
    suffix: &str,
) -> Result<Vec<NumberedFile>> {
    let mut out: Vec<NumberedFile> = Vec::new();
    for (name, path) in list_files(folder)? {
        let Some(stem) = name.strip_suffix(suffix) else {
            continue;
        };
        let digits_at = stem.trim_end_matches(|c: char| c.is_ascii_digit()).len();
        let (pre, num) = stem.split_at(digits_at);
        if num.is_empty() || prefix.is_some_and(|p| p != pre) {
            continue;
        }
        let Ok(number) = num.parse::<u64>() else {
            continue;
        };
        out.push(NumberedFile {
            number,
            digits: num.len(),
            prefix: pre.to_string(),
            path,
        });
    }
    let folder_name = folder.display().to_string();
    if let Some(first) = out.first() {
        if let Some(other) = out.iter().find(|f| f.prefix != first.prefix) {
            return Err(MvgError::invalid(
                Location::file(folder_name),
                format!(
                    "`*NNN{suffix}` files with different prefixes (`{}`, `{}`): cannot tell which belong together",
                    first.path.display(),
                    other.path.display()
                ),
            ));
        }
    }
    out.sort_by_key(|f| f.number);
    for w in out.windows(2) {
        if w[0].number == w[1].number {
            return Err(MvgError::invalid(
                Location::file(folder_name),
                format!(
                    "`{}` and `{}` have the same file number {}",
                    w[0].path.display(),
                    w[1].path.display(),
                    w[0].number
                ),
            ));
        }
    }
    Ok(out)
}

/// Where a match file is: its folder, its path and its name prefix. `path` is the match file
/// itself, or a folder holding exactly one file ending in `suffix`; `what` names the data for
/// the message when there is none ("VGG track data").
pub(crate) fn locate_match_file(
    path: &Path,
    suffix: &str,
    what: &str,
) -> Result<(PathBuf, PathBuf, String)> {
    if !path.is_dir() {
        return Ok((
            folder_of(path).to_path_buf(),
            path.to_path_buf(),
            prefix_before(path, suffix),
        ));
    }
    let mut found = files_ending_in(path, suffix)?;
    let loc = Location::file(path.display().to_string());
    match found.len() {
        0 => Err(MvgError::invalid(
            loc,
            format!("no `*{suffix}` file in this folder ({what})"),
        )),
        1 => {
            let file = found.remove(0);
            let prefix = prefix_before(&file, suffix);
            Ok((path.to_path_buf(), file, prefix))
        }
        _ => {
            let names: Vec<String> = found.iter().map(|p| p.display().to_string()).collect();
            Err(MvgError::invalid(
                loc,
                format!(
                    "several `*{suffix}` files ({}); pass the one to read",
                    names.join(", ")
                ),
            ))
        }
    }
}
