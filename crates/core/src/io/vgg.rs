//! The Oxford VGG multi-view track files (model house, corridor, Merton, library, Wadham).
//!
//! A data set is a folder holding
//! - one `<prefix>nview-corners` file: row `j` is track `j`, with one whitespace-separated token
//!   per view: the 0-based index of the track's corner in that view's corners file, or `*` where
//!   the track is not seen;
//! - per view a `<prefix>NNN.corners` file: line `c` (0-based) is corner `c`, `x y` in pixels.
//!
//! The prefix is whatever precedes `nview-corners` (`house.` for `house.nview-corners`, empty
//! for `nview-corners`), and the corners files are found by that prefix and the `.corners`
//! suffix around a file number (`house.000.corners`, `001.corners`). Views are ordered by
//! their file number; view `i` of the tracks is the `i`-th corners file in that order.
//! Ground truth of the same folders (`*.P` cameras, `p3d` points) is read by
//! [`read_vgg_cameras`](super::read_vgg_cameras) and [`read_points3d`](super::read_points3d).

use super::parse::{folder_of, io_error, read_text, Source};
use crate::error::{Location, MvgError, Result};
use crate::geom::Vec2;
use crate::tracks::Tracks;
use std::path::{Path, PathBuf};

/// The name suffix of the VGG track (match) file.
pub const NVIEW_SUFFIX: &str = "nview-corners";

/// The name suffix of the VGG per-view corner files.
pub const CORNERS_SUFFIX: &str = ".corners";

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

/// The `*nview-corners` files of `folder`, sorted by name.
pub(crate) fn nview_files(folder: &Path) -> Result<Vec<PathBuf>> {
    Ok(list_files(folder)?
        .into_iter()
        .filter(|(n, _)| n.ends_with(NVIEW_SUFFIX))
        .map(|(_, p)| p)
        .collect())
}

/// The prefix of a `<prefix>nview-corners` file name (empty when the name has another form).
pub(crate) fn nview_prefix(nview: &Path) -> String {
    let name = nview
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    name.strip_suffix(NVIEW_SUFFIX).unwrap_or("").to_string()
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

/// Where the files of a VGG data set are: the folder, the nview file and the name prefix.
fn locate(path: &Path) -> Result<(PathBuf, PathBuf, String)> {
    if path.is_dir() {
        let found = nview_files(path)?;
        let loc = Location::file(path.display().to_string());
        return match found.len() {
            0 => Err(MvgError::invalid(
                loc,
                format!("no `*{NVIEW_SUFFIX}` file in this folder (VGG track data)"),
            )),
            1 => {
                let nview = found.into_iter().next().unwrap_or_default();
                let prefix = nview_prefix(&nview);
                Ok((path.to_path_buf(), nview, prefix))
            }
            _ => {
                let names: Vec<String> = found.iter().map(|p| p.display().to_string()).collect();
                Err(MvgError::invalid(
                    loc,
                    format!(
                        "several `*{NVIEW_SUFFIX}` files ({}); pass the one to read",
                        names.join(", ")
                    ),
                ))
            }
        };
    }
    Ok((
        folder_of(path).to_path_buf(),
        path.to_path_buf(),
        nview_prefix(path),
    ))
}

/// Read one corners file: corner `c` is the `c`-th line, `x y`.
fn read_corners(path: &Path) -> Result<Vec<Vec2>> {
    let name = path.display().to_string();
    let src = Source::new(&name);
    let text = read_text(path)?;
    let mut out = Vec::new();
    for row in src.positional_rows(&text)? {
        let v = src.numbers(&row, 2, "a corner is `x y`")?;
        out.push(Vec2::new(v[0], v[1]));
    }
    Ok(out)
}

/// Explain why `found` corners files do not match `columns` views.
fn count_mismatch(columns: usize, found: &[NumberedFile], prefix: &str) -> String {
    let mut msg = format!(
        "{columns} columns (one per view), but {} `{prefix}NNN{CORNERS_SUFFIX}` files were found",
        found.len()
    );
    if let (Some(first), Some(last)) = (found.first(), found.last()) {
        let digits = first.digits;
        let missing: Vec<String> = (first.number..=last.number)
            .filter(|k| !found.iter().any(|f| f.number == *k))
            .take(5)
            .map(|k| format!("{prefix}{k:0digits$}{CORNERS_SUFFIX}"))
            .collect();
        if !missing.is_empty() {
            msg.push_str(&format!("; missing corners file: {}", missing.join(", ")));
        } else if found.len() < columns {
            let next = last.number + 1;
            msg.push_str(&format!(
                "; missing corners file: {prefix}{next:0digits$}{CORNERS_SUFFIX}?"
            ));
        }
    }
    msg
}

/// Read a VGG data set: `path` is the folder or its `*nview-corners` file (format described
/// in the [module docs](self)).
///
/// Errors (naming the file, the 1-based line and the reason): no or several nview files in the
/// folder, no corners files or fewer/more than the nview columns (a missing corners file is
/// named), a row with the wrong number of columns, an index that is not a non-negative integer,
/// an index beyond the corners of its view, two tracks using the same corner of one view, a
/// corners line that is not two finite numbers, a blank line inside a file (it would shift every
/// later id).
pub fn read_vgg(path: &Path) -> Result<Tracks> {
    let (folder, nview, prefix) = locate(path)?;
    let nview_name = nview.display().to_string();
    let src = Source::new(&nview_name);
    let text = read_text(&nview)?;
    let rows = src.positional_rows(&text)?;
    let files = numbered_files(&folder, Some(&prefix), CORNERS_SUFFIX)?;
    if files.is_empty() {
        return Err(src.file_error(format!(
            "no corners files `{prefix}NNN{CORNERS_SUFFIX}` beside it in {}",
            folder.display()
        )));
    }
    let m = files.len();
    let corners = files
        .iter()
        .map(|f| read_corners(&f.path))
        .collect::<Result<Vec<_>>>()?;
    // owner[i][c] = (track, line) that uses corner c of view i.
    let mut owner: Vec<Vec<Option<(usize, usize)>>> =
        corners.iter().map(|c| vec![None; c.len()]).collect();
    let mut tracks = Tracks::new(m, rows.len());
    for (j, row) in rows.iter().enumerate() {
        let toks = row.tokens();
        if toks.len() != m {
            return Err(src.error(row.line, count_mismatch(toks.len(), &files, &prefix)));
        }
        for (i, tok) in toks.iter().enumerate() {
            if *tok == "*" {
                continue;
            }
            let c = src.index(
                row.line,
                tok,
                &format!("corner index (view {i})"),
                usize::MAX,
            )?;
            let Some(p) = corners[i].get(c) else {
                return Err(src.error(
                    row.line,
                    format!(
                        "corner index {c} out of range for view {i}: {} has {} corners (ids 0..{})",
                        files[i].path.display(),
                        corners[i].len(),
                        corners[i].len().saturating_sub(1)
                    ),
                ));
            };
            if let Some((k, line)) = owner[i][c] {
                return Err(src.error(
                    row.line,
                    format!("duplicate: track {j} uses corner {c} of view {i}, already used by track {k} (line {line})"),
                ));
            }
            owner[i][c] = Some((j, row.line));
            tracks.set(i, j, *p);
        }
    }
    Ok(tracks)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_util::{assert_err, write};

    /// A 3-view set with prefix `toy.` and 3 tracks.
    fn toy(dir: &Path) -> PathBuf {
        write(dir, "toy.000.corners", "10 20\n11 21\n12 22\n");
        write(dir, "toy.001.corners", "30 40\n31 41\n");
        write(dir, "toy.002.corners", "50 60\n");
        write(dir, "toy.nview-corners", "0 1 *\n1 * 0\n2   0   *   \n")
    }

    #[test]
    fn reads_folder_or_file_with_prefix() {
        let dir = tempfile::tempdir().unwrap();
        let nview = toy(dir.path());
        // Noise that must be ignored: other prefixes and suffixes.
        write(dir.path(), "toy.000.lines", "1 2 3 4\n");
        write(dir.path(), "other.000.corners.bak", "1 2\n");
        for p in [dir.path().to_path_buf(), nview] {
            let t = read_vgg(&p).unwrap();
            assert_eq!((t.views(), t.tracks(), t.observations()), (3, 3, 6));
            assert_eq!(t.get(1, 0), Some(Vec2::new(31.0, 41.0)));
            assert_eq!(t.get(2, 1), Some(Vec2::new(50.0, 60.0)));
            assert_eq!(t.get(1, 1), None);
            assert_eq!(t.get(0, 2), Some(Vec2::new(12.0, 22.0)));
        }
    }

    #[test]
    fn views_follow_file_numbers_without_prefix() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "010.corners", "3 3\n");
        write(dir.path(), "002.corners", "2 2\n");
        write(dir.path(), "001.corners", "1 1\n");
        write(dir.path(), "nview-corners", "0 0 0\n");
        let t = read_vgg(dir.path()).unwrap();
        let xs: Vec<f64> = (0..3).map(|i| t.get(i, 0).unwrap().x).collect();
        assert_eq!(xs, vec![1.0, 2.0, 3.0]);
    }

    #[test]
    fn errors_name_file_line_reason() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let nview = toy(d);
        let case = |body: &str, needles: &[&str]| {
            std::fs::write(&nview, body).unwrap();
            assert_err(read_vgg(&nview), needles);
        };
        case(
            "0 1 *\n1 0 5\n",
            &[
                "toy.nview-corners:2",
                "out of range",
                "view 2",
                "toy.002.corners has 1 corners",
            ],
        );
        case("0 1 *\n1 0\n", &["toy.nview-corners:2", "2 columns"]);
        case(
            "0 1 * *\n",
            &[
                "toy.nview-corners:1",
                "4 columns",
                "3 `toy.NNN.corners` files",
            ],
        );
        case(
            "0 1 *\n1.5 0 *\n",
            &["toy.nview-corners:2", "not a non-negative integer"],
        );
        case(
            "0 -1 *\n",
            &["toy.nview-corners:1", "negative corner index"],
        );
        case(
            "0 x *\n",
            &["toy.nview-corners:1", "not a non-negative integer"],
        );
        case(
            "0 1 *\n2 0 *\n1 0 0\n",
            &[
                "toy.nview-corners:3",
                "duplicate",
                "corner 0 of view 1",
                "track 1 (line 2)",
            ],
        );
        case("0 1 *\n\n2 0 *\n", &["toy.nview-corners:2", "blank line"]);

        std::fs::write(&nview, "0 1 *\n").unwrap();
        write(d, "toy.001.corners", "30 40\nnan 41\n");
        assert_err(read_vgg(d), &["toy.001.corners:2", "NaN"]);
        write(d, "toy.001.corners", "30 40\n31 inf\n");
        assert_err(read_vgg(d), &["toy.001.corners:2", "non-finite"]);
        write(d, "toy.001.corners", "30 40 7\n");
        assert_err(read_vgg(d), &["toy.001.corners:1", "3 columns, expected 2"]);
        std::fs::remove_file(d.join("toy.001.corners")).unwrap();
        assert_err(
            read_vgg(d),
            &[
                "toy.nview-corners:1",
                "missing corners file: toy.001.corners",
            ],
        );
        std::fs::remove_file(d.join("toy.002.corners")).unwrap();
        assert_err(
            read_vgg(d),
            &[
                "toy.nview-corners:1",
                "missing corners file: toy.001.corners",
            ],
        );
        std::fs::remove_file(d.join("toy.000.corners")).unwrap();
        assert_err(read_vgg(d), &["toy.nview-corners", "no corners files"]);
        std::fs::remove_file(&nview).unwrap();
        assert_err(read_vgg(d), &["no `*nview-corners` file"]);
        assert_err(read_vgg(&nview), &["toy.nview-corners"]);
    }

    #[test]
    fn ambiguous_folders() {
        let dir = tempfile::tempdir().unwrap();
        toy(dir.path());
        write(dir.path(), "b.nview-corners", "0\n");
        assert_err(read_vgg(dir.path()), &["several `*nview-corners` files"]);
        write(dir.path(), "toy.0.corners", "1 1\n");
        let e = numbered_files(dir.path(), Some("toy."), CORNERS_SUFFIX)
            .unwrap_err()
            .to_string();
        assert!(e.contains("same file number 0"), "{e}");
        write(dir.path(), "x001.P", "");
        write(dir.path(), "y002.P", "");
        let e = numbered_files(dir.path(), None, ".P")
            .unwrap_err()
            .to_string();
        assert!(e.contains("different prefixes"), "{e}");
    }
}
