//! The Oxford VGG multi-view folders (model house, corridor, Merton, library, Wadham): point
//! tracks and line tracks, read by one reader.
//!
//! For each kind of feature a folder holds one match file and one file per view:
//!
//! | feature | reader | match file | per-view files | row `c` of a per-view file |
//! |---|---|---|---|---|
//! | points | [`read_vgg`] | `<prefix>nview-corners` | `<prefix>NNN.corners` | corner `c`: `x y` |
//! | lines | [`read_vgg_lines`] | `<prefix>nview-lines` | `<prefix>NNN.lines` | segment `c`: `x0 y0 x1 y1`, then any extra columns (ignored; the house files carry two) |
//!
//! Row `j` of a match file is track `j`, with one whitespace-separated token per view: the
//! 0-based index of the track's feature in that view's file, or `*` where the track is not seen.
//! Coordinates are pixels. The prefix is whatever precedes the match file's suffix (`house.` for
//! `house.nview-corners`, empty for `nview-corners`); the per-view files are those with that
//! prefix and the feature's suffix around a file number (`house.000.corners`, `001.corners`).
//! Views are ordered by their file number, so view `i` of the points and view `i` of the lines
//! of one folder are the same image.
//!
//! The two kinds differ in one rule each: a corner belongs to at most one point track, whereas
//! one image segment may belong to several line tracks (the house data reuse segments: a long
//! image edge can be the image of two collinear 3D segments); and a matched segment must have
//! two distinct endpoints, or it has no line.
//!
//! Ground truth of the same folders (`*.P` cameras, `p3d` points, `l3d` lines) is read by
//! [`read_vgg_cameras`](super::read_vgg_cameras), [`read_points3d`](super::read_points3d) and
//! [`read_lines3d`](super::read_lines3d).

mod files;

pub(crate) use files::{files_ending_in, numbered_files, prefix_before};

use super::lines::{line_through, LineTracks};
use super::parse::{read_text, Row, Source};
use crate::error::{MvgError, Result};
use crate::geom::Vec2;
use crate::tracks::Tracks;
use files::{locate_match_file, NumberedFile};
use std::path::Path;

/// The name suffix of the VGG track (match) file.
pub const NVIEW_SUFFIX: &str = "nview-corners";

/// The name suffix of the VGG per-view corner files.
pub const CORNERS_SUFFIX: &str = ".corners";

/// The name suffix of the VGG line-match file.
pub const NVIEW_LINES_SUFFIX: &str = "nview-lines";

/// The name suffix of the VGG per-view segment files.
pub const LINES_SUFFIX: &str = ".lines";

/// One kind of VGG feature: the names of its files and how a row of a per-view file is read.
struct Feature<T> {
    /// Suffix of the match file.
    nview_suffix: &'static str,
    /// Suffix of the per-view files.
    file_suffix: &'static str,
    /// What the files hold, for the message when there is no match file.
    data: &'static str,
    /// The per-view files' kind, for messages ("corners" files).
    files: &'static str,
    /// One feature and several, for messages.
    item: &'static str,
    items: &'static str,
    /// Parse one row of a per-view file.
    parse: fn(&Source<'_>, &Row<'_>) -> Result<T>,
}

/// Point features: corners.
const CORNERS: Feature<Vec2> = Feature {
    nview_suffix: NVIEW_SUFFIX,
    file_suffix: CORNERS_SUFFIX,
    data: "VGG track data",
    files: "corners",
    item: "corner",
    items: "corners",
    parse: parse_corner,
};

/// Line features: segments.
const SEGMENTS: Feature<[Vec2; 2]> = Feature {
    nview_suffix: NVIEW_LINES_SUFFIX,
    file_suffix: LINES_SUFFIX,
    data: "VGG line data",
    files: "lines",
    item: "segment",
    items: "segments",
    parse: parse_segment,
};

/// A corner row: exactly `x y`, two finite numbers.
fn parse_corner(src: &Source<'_>, row: &Row<'_>) -> Result<Vec2> {
    let v = src.numbers(row, 2, "a corner is `x y`")?;
    Ok(Vec2::new(v[0], v[1]))
}

/// A segment row: `x0 y0 x1 y1`, four finite numbers, then any number of extra columns.
fn parse_segment(src: &Source<'_>, row: &Row<'_>) -> Result<[Vec2; 2]> {
    let toks = row.tokens();
    if toks.len() < 4 {
        return Err(src.error(
            row.line,
            format!(
                "{} columns, expected at least 4 (a segment is `x0 y0 x1 y1`, extra columns ignored)",
                toks.len()
            ),
        ));
    }
    let v = toks[..4]
        .iter()
        .map(|t| src.number(row.line, t, "a segment endpoint coordinate"))
        .collect::<Result<Vec<f64>>>()?;
    Ok([Vec2::new(v[0], v[1]), Vec2::new(v[2], v[3])])
}

/// The features of one per-view file: feature `c` is the `c`-th line.
fn read_features<T>(path: &Path, kind: &Feature<T>) -> Result<Vec<T>> {
    let name = path.display().to_string();
    let src = Source::new(&name);
    let text = read_text(path)?;
    src.positional_rows(&text)?
        .iter()
        .map(|row| (kind.parse)(&src, row))
        .collect()
}

/// A match file and the features of the per-view files it indexes.
struct MatchSet<T> {
    /// The match file's name (for messages) and text.
    nview: String,
    text: String,
    /// The per-view files in view order and their name prefix.
    files: Vec<NumberedFile>,
    prefix: String,
    /// `features[i][c]`: feature `c` of view `i`.
    features: Vec<Vec<T>>,
    /// Number of tracks (rows of the match file).
    tracks: usize,
}

/// One entry of a match file that is not `*`.
struct Match<'a, T> {
    /// The match file, and the 1-based line of the entry.
    src: &'a Source<'a>,
    line: usize,
    /// Track (row), view (column) and feature index.
    track: usize,
    view: usize,
    index: usize,
    /// The feature and the file it comes from.
    feature: &'a T,
    file: &'a NumberedFile,
}

impl<T> Match<'_, T> {
    /// An invalid-input error on the entry's line of the match file.
    fn error(&self, reason: String) -> MvgError {
        self.src.error(self.line, reason)
    }
}

impl<T> MatchSet<T> {
    /// Find the match file of `path` (the folder or the file itself) and its per-view files,
    /// and read them all. The match file's rows are checked by [`MatchSet::for_each`].
    fn open(path: &Path, kind: &Feature<T>) -> Result<Self> {
        let (folder, nview_path, prefix) = locate_match_file(path, kind.nview_suffix, kind.data)?;
        let nview = nview_path.display().to_string();
        let src = Source::new(&nview);
        let text = read_text(&nview_path)?;
        let tracks = src.positional_rows(&text)?.len();
        let files = numbered_files(&folder, Some(&prefix), kind.file_suffix)?;
        if files.is_empty() {
            return Err(src.file_error(format!(
                "no {} files `{prefix}NNN{}` beside it in {}",
                kind.files,
                kind.file_suffix,
                folder.display()
            )));
        }
        let features = files
            .iter()
            .map(|f| read_features(&f.path, kind))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            nview,
            text,
            files,
            prefix,
            features,
            tracks,
        })
    }

    /// Number of views: one per per-view file.
    fn views(&self) -> usize {
        self.files.len()
    }

    /// Check every row of the match file (one token per view, each `*` or the index of a
    /// feature of that view) and call `f` on every entry that is not `*`, in file order.
    fn for_each(
        &self,
        kind: &Feature<T>,
        mut f: impl FnMut(&Match<'_, T>) -> Result<()>,
    ) -> Result<()> {
        let src = Source::new(&self.nview);
        for (track, row) in src.positional_rows(&self.text)?.iter().enumerate() {
            let toks = row.tokens();
            if toks.len() != self.views() {
                return Err(src.error(row.line, self.count_mismatch(toks.len(), kind)));
            }
            for (view, tok) in toks.iter().enumerate() {
                if *tok == "*" {
                    continue;
                }
                let what = format!("{} index (view {view})", kind.item);
                let index = src.index(row.line, tok, &what, usize::MAX)?;
                let (file, features) = (&self.files[view], &self.features[view]);
                let Some(feature) = features.get(index) else {
                    return Err(src.error(
                        row.line,
                        format!(
                            "{} index {index} out of range for view {view}: {} has {} {} (ids 0..{})",
                            kind.item,
                            file.path.display(),
                            features.len(),
                            kind.items,
                            features.len().saturating_sub(1)
                        ),
                    ));
                };
                f(&Match {
                    src: &src,
                    line: row.line,
                    track,
                    view,
                    index,
                    feature,
                    file,
                })?;
            }
        }
        Ok(())
    }

    /// Explain why a row of `columns` tokens does not match the per-view files, naming the
    /// missing file when there is a gap in the numbers.
    fn count_mismatch(&self, columns: usize, kind: &Feature<T>) -> String {
        let (prefix, suffix, found) = (&self.prefix, kind.file_suffix, &self.files);
        let mut msg = format!(
            "{columns} columns (one per view), but {} `{prefix}NNN{suffix}` files were found",
            found.len()
        );
        if let (Some(first), Some(last)) = (found.first(), found.last()) {
            let digits = first.digits;
            let missing: Vec<String> = (first.number..=last.number)
                .filter(|k| !found.iter().any(|f| f.number == *k))
                .take(5)
                .map(|k| format!("{prefix}{k:0digits$}{suffix}"))
                .collect();
            if !missing.is_empty() {
                msg.push_str(&format!(
                    "; missing {} file: {}",
                    kind.files,
                    missing.join(", ")
                ));
            } else if found.len() < columns {
                let next = last.number + 1;
                msg.push_str(&format!(
                    "; missing {} file: {prefix}{next:0digits$}{suffix}?",
                    kind.files
                ));
            }
        }
        msg
    }
}

/// Read the point tracks of a VGG folder: `path` is the folder or its `*nview-corners` file
/// (format in the [module docs](self)).
///
/// Errors (naming the file, the 1-based line and the reason): no or several nview files in the
/// folder, no corners files or fewer/more than the nview columns (a missing corners file is
/// named), a row with the wrong number of columns, an index that is not a non-negative integer,
/// an index beyond the corners of its view, two tracks using the same corner of one view, a
/// corners line that is not two finite numbers, a blank line inside a file (it would shift every
/// later id).
///
/// # Examples
///
/// ```
/// use mvg::geom::Vec2;
/// use mvg::io::read_vgg;
///
/// let dir = tempfile::tempdir().unwrap();
/// let d = dir.path();
/// std::fs::write(d.join("toy.000.corners"), "10 20\n11 21\n").unwrap();
/// std::fs::write(d.join("toy.001.corners"), "30 40\n").unwrap();
/// // Track 0 is corner 1 of view 0 and corner 0 of view 1; track 1 is seen in view 0 only.
/// std::fs::write(d.join("toy.nview-corners"), "1 0\n0 *\n").unwrap();
///
/// let tracks = read_vgg(d).unwrap();
/// assert_eq!((tracks.views(), tracks.tracks(), tracks.observations()), (2, 2, 3));
/// assert_eq!(tracks.get(0, 0), Some(Vec2::new(11.0, 21.0)));
/// assert_eq!(tracks.get(1, 1), None);
///
/// // Bad input names the file, the line and the reason.
/// std::fs::write(d.join("toy.nview-corners"), "1 0\n0 5\n").unwrap();
/// let e = read_vgg(d).unwrap_err().to_string();
/// assert!(e.contains("toy.nview-corners:2") && e.contains("out of range"), "{e}");
/// ```
pub fn read_vgg(path: &Path) -> Result<Tracks> {
    let set = MatchSet::open(path, &CORNERS)?;
    // owner[i][c] = (track, line) that uses corner c of view i.
    let mut owner: Vec<Vec<Option<(usize, usize)>>> =
        set.features.iter().map(|c| vec![None; c.len()]).collect();
    let mut tracks = Tracks::new(set.views(), set.tracks);
    set.for_each(&CORNERS, |m| {
        let (j, i, c) = (m.track, m.view, m.index);
        if let Some((k, line)) = owner[i][c] {
            return Err(m.error(format!(
                "duplicate: track {j} uses corner {c} of view {i}, already used by track {k} (line {line})"
            )));
        }
        owner[i][c] = Some((j, m.line));
        tracks.set(i, j, *m.feature);
        Ok(())
    })?;
    Ok(tracks)
}

/// Read the line tracks of a VGG folder: `path` is the folder or its `*nview-lines` file
/// (format in the [module docs](self)).
///
/// Errors (naming the file, the 1-based line and the reason): no or several nview-lines files
/// in the folder; no lines files, or not one per nview column (a missing file is named); a row
/// with the wrong number of columns; an index that is not a non-negative integer or is beyond
/// the segments of its view; a matched segment whose endpoints coincide (it has no line); a
/// segment row with fewer than 4 columns or a coordinate that is not a finite number; a blank
/// line inside a file (it would shift every later id). A repeated segment index is accepted.
pub fn read_vgg_lines(path: &Path) -> Result<LineTracks> {
    let set = MatchSet::open(path, &SEGMENTS)?;
    let mut lines = LineTracks::new(set.views(), set.tracks);
    set.for_each(&SEGMENTS, |m| {
        if line_through(m.feature).is_none() {
            return Err(m.error(format!(
                "segment {} of view {} ({}:{}) has coinciding endpoints, so no line",
                m.index,
                m.view,
                m.file.path.display(),
                m.index + 1
            )));
        }
        lines.set(m.view, m.track, *m.feature);
        Ok(())
    })?;
    Ok(lines)
}

#[cfg(test)]
mod tests;
