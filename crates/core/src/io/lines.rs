//! The Oxford VGG line files (model house): matched 2D line segments and ground-truth 3D lines.
//!
//! A data set folder holds, beside the corner files read by [`read_vgg`](super::read_vgg),
//! - one `<prefix>nview-lines` file: row `j` is line track `j`, with one whitespace-separated
//!   token per view: the 0-based index of the track's segment in that view's lines file, or `*`
//!   where the line is not seen;
//! - per view a `<prefix>NNN.lines` file: line `s` (0-based) is segment `s`, `x0 y0 x1 y1`
//!   in pixels followed by any number of extra columns (the house files carry two more numbers
//!   per segment, which are ignored);
//! - optionally a `<prefix>l3d` file of ground truth: row `j` is the 3D segment of line track
//!   `j`, `X0 Y0 Z0 X1 Y1 Z1` ([`read_lines3d`]).
//!
//! Views are ordered by the file numbers of the lines files, as the corners files are, so view
//! `i` here is view `i` of the point tracks. Unlike corners, one image segment may belong to
//! several line tracks (the house data reuse segments: a long image edge can be the image of
//! two collinear 3D segments), so repeated indices are accepted.

use super::parse::{folder_of, io_error, read_text, rows, Source};
use super::vgg::numbered_files;
use crate::error::{Location, MvgError, Result};
use crate::geom::{Vec2, Vec3};
use nalgebra::Vector3;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// The name suffix of the VGG line-match file.
pub const NVIEW_LINES_SUFFIX: &str = "nview-lines";

/// The name suffix of the VGG per-view segment files.
pub const LINES_SUFFIX: &str = ".lines";

/// Matched image line segments: `m` views × `L` line tracks, each entry a segment `[a, b]`
/// (pixels, `x` right, `y` down) or missing.
///
/// Stored view-major: the segment of line `l` in view `i` is at `i * L + l`.
#[derive(Debug, Clone, PartialEq)]
pub struct LineTracks {
    views: usize,
    lines: usize,
    segments: Vec<Option<[Vec2; 2]>>,
}

/// A block of views and lines in which every line is seen in every view.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CompleteBlock {
    /// The consecutive views of the block.
    pub views: Range<usize>,
    /// The lines seen in all of them, in increasing order.
    pub lines: Vec<usize>,
}

impl CompleteBlock {
    /// Number of line observations in the block, `views × lines`.
    pub fn entries(&self) -> usize {
        self.views.len() * self.lines.len()
    }
}

impl LineTracks {
    /// `views × lines` entries, all missing.
    pub fn new(views: usize, lines: usize) -> Self {
        Self {
            views,
            lines,
            segments: vec![None; views * lines],
        }
    }

    /// Number of views `m`.
    pub fn views(&self) -> usize {
        self.views
    }

    /// Number of line tracks `L` (including lines seen in no view).
    pub fn lines(&self) -> usize {
        self.lines
    }

    /// The segment of `line` in `view`, if seen.
    #[inline]
    pub fn segment(&self, view: usize, line: usize) -> Option<[Vec2; 2]> {
        self.segments[view * self.lines + line]
    }

    /// Record a segment.
    #[inline]
    pub fn set(&mut self, view: usize, line: usize, segment: [Vec2; 2]) {
        self.segments[view * self.lines + line] = Some(segment);
    }

    /// Remove a segment.
    #[inline]
    pub fn clear(&mut self, view: usize, line: usize) {
        self.segments[view * self.lines + line] = None;
    }

    /// The homogeneous image line through the segment of `line` in `view`:
    /// `l = (a, b, c) ∝ (x0, y0, 1) × (x1, y1, 1)`, scaled so that `a² + b² = 1` and the sign
    /// of the cross product is kept; then `l · (u, v, 1)` is the signed distance (px) of the
    /// pixel `(u, v)` from the line. `None` when not seen or when the endpoints coincide.
    pub fn line(&self, view: usize, line: usize) -> Option<Vec3> {
        self.segment(view, line).and_then(|s| line_through(&s))
    }

    /// Total number of segments.
    pub fn observations(&self) -> usize {
        self.segments.iter().filter(|s| s.is_some()).count()
    }

    /// Number of views in which `line` is seen.
    pub fn track_length(&self, line: usize) -> usize {
        (0..self.views)
            .filter(|&i| self.segment(i, line).is_some())
            .count()
    }

    /// The lines seen in every one of `views`, in increasing order (all lines for no views).
    pub fn complete_lines(&self, views: &[usize]) -> Vec<usize> {
        (0..self.lines)
            .filter(|&l| views.iter().all(|&i| self.segment(i, l).is_some()))
            .collect()
    }

    /// The block of at least `min_views` consecutive views with the most line observations
    /// `views × complete lines` (ties: more views, then the earlier start); `None` when no
    /// such range holds a line seen in all its views.
    ///
    /// Consecutive ranges suit image sequences such as the house, whose lines enter and leave
    /// the field of view; for the house (10 views, 30 lines) it is views 0–4 with 26 lines.
    pub fn largest_complete_block(&self, min_views: usize) -> Option<CompleteBlock> {
        let mut best: Option<CompleteBlock> = None;
        let min_views = min_views.max(1);
        for start in 0..self.views {
            for end in start + min_views..=self.views {
                let views: Vec<usize> = (start..end).collect();
                let lines = self.complete_lines(&views);
                if lines.is_empty() {
                    break;
                }
                let cand = CompleteBlock {
                    views: start..end,
                    lines,
                };
                let better = match &best {
                    None => true,
                    Some(b) => (cand.entries(), cand.views.len()) > (b.entries(), b.views.len()),
                };
                if better {
                    best = Some(cand);
                }
            }
        }
        best
    }
}

/// The homogeneous line through the two endpoints of a segment (pixels), normalized so that
/// `a² + b² = 1`; `None` when the endpoints coincide (or are so close that the direction is
/// lost in rounding).
pub fn line_through(segment: &[Vec2; 2]) -> Option<Vec3> {
    let [p, q] = segment;
    let l = Vec3::new(p.x, p.y, 1.0).cross(&Vec3::new(q.x, q.y, 1.0));
    let s = l.x.hypot(l.y);
    let size = 1.0 + p.amax().max(q.amax());
    (s > 1e-12 * size && s.is_finite()).then(|| l / s)
}

/// Find the folder and the nview-lines file of `path` (a folder or the file itself).
fn locate(path: &Path) -> Result<(PathBuf, PathBuf, String)> {
    let file_prefix = |p: &Path| -> String {
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        name.strip_suffix(NVIEW_LINES_SUFFIX)
            .unwrap_or("")
            .to_string()
    };
    if !path.is_dir() {
        return Ok((
            folder_of(path).to_path_buf(),
            path.to_path_buf(),
            file_prefix(path),
        ));
    }
    let mut found = Vec::new();
    for entry in std::fs::read_dir(path).map_err(|e| io_error(path, e))? {
        let p = entry.map_err(|e| io_error(path, e))?.path();
        let is_nview = p
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.ends_with(NVIEW_LINES_SUFFIX));
        if p.is_file() && is_nview {
            found.push(p);
        }
    }
    found.sort();
    let loc = Location::file(path.display().to_string());
    match found.len() {
        0 => Err(MvgError::invalid(
            loc,
            format!("no `*{NVIEW_LINES_SUFFIX}` file in this folder (VGG line data)"),
        )),
        1 => {
            let nview = found.remove(0);
            let prefix = file_prefix(&nview);
            Ok((path.to_path_buf(), nview, prefix))
        }
        _ => {
            let names: Vec<String> = found.iter().map(|p| p.display().to_string()).collect();
            Err(MvgError::invalid(
                loc,
                format!(
                    "several `*{NVIEW_LINES_SUFFIX}` files ({}); pass the one to read",
                    names.join(", ")
                ),
            ))
        }
    }
}

/// Read one lines file: segment `s` is the `s`-th line, `x0 y0 x1 y1 [extra columns]`.
fn read_segments(path: &Path) -> Result<Vec<[Vec2; 2]>> {
    let name = path.display().to_string();
    let src = Source::new(&name);
    let text = read_text(path)?;
    let mut out = Vec::new();
    for row in src.positional_rows(&text)? {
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
        out.push([Vec2::new(v[0], v[1]), Vec2::new(v[2], v[3])]);
    }
    Ok(out)
}

/// Read VGG line matches: `path` is the data-set folder or its `*nview-lines` file (format in
/// the [module docs](self)).
///
/// Errors (naming the file, the 1-based line and the reason): no or several nview-lines files
/// in the folder; no lines files, or not one per nview column (a missing file is named); a row
/// with the wrong number of columns; an index that is not a non-negative integer or is beyond
/// the segments of its view; a matched segment whose endpoints coincide (it has no line); a
/// segment row with fewer than 4 columns or a coordinate that is not a finite number; a blank
/// line inside a file (it would shift every later id). A repeated segment index is accepted.
pub fn read_vgg_lines(path: &Path) -> Result<LineTracks> {
    let (folder, nview, prefix) = locate(path)?;
    let nview_name = nview.display().to_string();
    let src = Source::new(&nview_name);
    let text = read_text(&nview)?;
    let rows = src.positional_rows(&text)?;
    let files = numbered_files(&folder, Some(&prefix), LINES_SUFFIX)?;
    if files.is_empty() {
        return Err(src.file_error(format!(
            "no lines files `{prefix}NNN{LINES_SUFFIX}` beside it in {}",
            folder.display()
        )));
    }
    let m = files.len();
    let segments = files
        .iter()
        .map(|f| read_segments(&f.path))
        .collect::<Result<Vec<_>>>()?;
    let mut tracks = LineTracks::new(m, rows.len());
    for (j, row) in rows.iter().enumerate() {
        let toks = row.tokens();
        if toks.len() != m {
            let mut msg = format!(
                "{} columns (one per view), but {m} `{prefix}NNN{LINES_SUFFIX}` files were found",
                toks.len()
            );
            if let (Some(first), Some(last)) = (files.first(), files.last()) {
                let digits = first.digits;
                let missing: Vec<String> = (first.number..=last.number)
                    .filter(|k| !files.iter().any(|f| f.number == *k))
                    .take(5)
                    .map(|k| format!("{prefix}{k:0digits$}{LINES_SUFFIX}"))
                    .collect();
                if !missing.is_empty() {
                    msg.push_str(&format!("; missing lines file: {}", missing.join(", ")));
                }
            }
            return Err(src.error(row.line, msg));
        }
        for (i, tok) in toks.iter().enumerate() {
            if *tok == "*" {
                continue;
            }
            let s = src.index(
                row.line,
                tok,
                &format!("segment index (view {i})"),
                usize::MAX,
            )?;
            let Some(seg) = segments[i].get(s) else {
                return Err(src.error(
                    row.line,
                    format!(
                        "segment index {s} out of range for view {i}: {} has {} segments (ids 0..{})",
                        files[i].path.display(),
                        segments[i].len(),
                        segments[i].len().saturating_sub(1)
                    ),
                ));
            };
            if line_through(seg).is_none() {
                return Err(src.error(
                    row.line,
                    format!(
                        "segment {s} of view {i} ({}:{}) has coinciding endpoints, so no line",
                        files[i].path.display(),
                        s + 1
                    ),
                ));
            }
            tracks.set(i, j, *seg);
        }
    }
    Ok(tracks)
}

/// Read a VGG ground-truth 3D line file (`*.l3d`): one segment per row, `X0 Y0 Z0 X1 Y1 Z1`;
/// row `j` belongs to line track `j` of [`read_vgg_lines`]. `path` may also be the folder
/// holding exactly one `*l3d` file.
///
/// Errors (naming the file and line): a row that is not 6 finite numbers, a blank line inside
/// the file, no or several `*l3d` files in a folder.
pub fn read_lines3d(path: &Path) -> Result<Vec<[Vector3<f64>; 2]>> {
    let file = if path.is_dir() {
        let mut found = Vec::new();
        for entry in std::fs::read_dir(path).map_err(|e| io_error(path, e))? {
            let p = entry.map_err(|e| io_error(path, e))?.path();
            if p.is_file()
                && p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.ends_with("l3d"))
            {
                found.push(p);
            }
        }
        found.sort();
        if found.len() != 1 {
            return Err(MvgError::invalid(
                Location::file(path.display().to_string()),
                format!(
                    "expected exactly one `*l3d` file in this folder, found {}",
                    found.len()
                ),
            ));
        }
        found.remove(0)
    } else {
        path.to_path_buf()
    };
    let name = file.display().to_string();
    let src = Source::new(&name);
    let text = read_text(&file)?;
    if rows(&text).next().is_none() {
        return Err(src.file_error("no 3D lines in the file"));
    }
    src.positional_rows(&text)?
        .iter()
        .map(|row| {
            let v = src.numbers(row, 6, "a 3D line is `X0 Y0 Z0 X1 Y1 Z1`")?;
            Ok([
                Vector3::new(v[0], v[1], v[2]),
                Vector3::new(v[3], v[4], v[5]),
            ])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_util::{assert_err, write};

    /// A 3-view set with prefix `toy.` and 3 line tracks.
    fn toy(dir: &Path) -> PathBuf {
        write(dir, "toy.000.lines", "0 0 10 0 1.5 2\n0 0 0 10\n5 5 6 7\n");
        write(dir, "toy.001.lines", "1 1 11 1\n2 2 2 12 7 7 7\n");
        write(dir, "toy.002.lines", "3 3 3 4\n");
        write(dir, "toy.000.corners", "1 1\n");
        write(dir, "toy.nview-lines", "0 1 *\n1 * 0\n2   1   0   \n")
    }

    #[test]
    fn reads_segments_and_lines() {
        let dir = tempfile::tempdir().unwrap();
        let nview = toy(dir.path());
        for p in [dir.path().to_path_buf(), nview] {
            let t = read_vgg_lines(&p).unwrap();
            assert_eq!((t.views(), t.lines(), t.observations()), (3, 3, 7));
            assert_eq!(
                t.segment(1, 0),
                Some([Vec2::new(2.0, 2.0), Vec2::new(2.0, 12.0)])
            );
            assert_eq!(t.segment(1, 1), None);
            // Segment 1 of view 1 is used by lines 0 and 2, segment 0 of view 2 by 1 and 2.
            assert_eq!(t.segment(1, 2), t.segment(1, 0));
            assert_eq!(t.segment(2, 1), t.segment(2, 2));
            // y = 0 through (0,0), (10,0): l ∝ (0,0,1) × (10,0,1) = (0, 10, 0) → (0, 1, 0).
            let l = t.line(0, 0).unwrap();
            assert!((l - Vec3::new(0.0, 1.0, 0.0)).norm() < 1e-15);
            // Signed distance in pixels.
            let l = t.line(1, 0).unwrap();
            assert!((l.dot(&Vec3::new(5.0, 4.0, 1.0)).abs() - 3.0).abs() < 1e-12);
            assert_eq!(t.track_length(1), 2);
            assert_eq!(t.complete_lines(&[0, 2]), vec![1, 2]);
            assert_eq!(t.complete_lines(&[0, 1, 2]), vec![2]);
        }
    }

    #[test]
    fn largest_complete_block() {
        let mut t = LineTracks::new(4, 5);
        let s = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 1.0)];
        // Lines 0–3 in views 0–2, line 4 everywhere, line 0 also in view 3.
        for i in 0..3 {
            for l in 0..5 {
                t.set(i, l, s);
            }
        }
        t.set(3, 4, s);
        t.set(3, 0, s);
        let b = t.largest_complete_block(2).unwrap();
        assert_eq!(
            (b.views.clone(), b.lines.clone()),
            (0..3, vec![0, 1, 2, 3, 4])
        );
        assert_eq!(b.entries(), 15);
        let b = t.largest_complete_block(4).unwrap();
        assert_eq!((b.views, b.lines), (0..4, vec![0, 4]));
        assert!(t.largest_complete_block(5).is_none());
        assert!(LineTracks::new(3, 2).largest_complete_block(1).is_none());
    }

    #[test]
    fn errors_name_file_line_reason() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let nview = toy(d);
        let case = |body: &str, needles: &[&str]| {
            std::fs::write(&nview, body).unwrap();
            assert_err(read_vgg_lines(&nview), needles);
        };
        case(
            "0 1 *\n1 0 5\n",
            &[
                "toy.nview-lines:2",
                "out of range",
                "view 2",
                "has 1 segments",
            ],
        );
        case(
            "0 1\n",
            &["toy.nview-lines:1", "2 columns", "3 `toy.NNN.lines`"],
        );
        case("0 1 *\n-1 0 *\n", &["toy.nview-lines:2", "negative"]);
        case(
            "0 x *\n",
            &["toy.nview-lines:1", "not a non-negative integer"],
        );
        case("0 1 *\n\n2 0 *\n", &["toy.nview-lines:2", "blank line"]);
        std::fs::write(&nview, "0 1 *\n").unwrap();
        write(d, "toy.001.lines", "1 1 11 1\n2 2 2\n");
        assert_err(
            read_vgg_lines(d),
            &["toy.001.lines:2", "3 columns, expected at least 4"],
        );
        write(d, "toy.001.lines", "1 1 11 nan\n");
        assert_err(read_vgg_lines(d), &["toy.001.lines:1", "NaN"]);
        write(d, "toy.001.lines", "1 1 5 5\n1 1 1 1\n");
        assert_err(
            read_vgg_lines(d),
            &[
                "toy.nview-lines:1",
                "segment 1 of view 1",
                "coinciding endpoints",
            ],
        );
        // An unmatched degenerate segment is fine.
        std::fs::write(&nview, "0 0 *\n").unwrap();
        assert!(read_vgg_lines(d).is_ok());
        std::fs::remove_file(d.join("toy.001.lines")).unwrap();
        assert_err(
            read_vgg_lines(d),
            &["toy.nview-lines:1", "missing lines file: toy.001.lines"],
        );
        for f in ["toy.000.lines", "toy.002.lines"] {
            std::fs::remove_file(d.join(f)).unwrap();
        }
        assert_err(read_vgg_lines(d), &["toy.nview-lines", "no lines files"]);
        std::fs::remove_file(&nview).unwrap();
        assert_err(read_vgg_lines(d), &["no `*nview-lines` file"]);
        write(d, "a.nview-lines", "");
        write(d, "b.nview-lines", "");
        assert_err(read_vgg_lines(d), &["several `*nview-lines` files"]);
    }

    #[test]
    fn reads_3d_lines() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let p = write(d, "toy.l3d", "1 2 3 4 5 6\n-1e0 0 0 0 0 2.5\n");
        for q in [p.clone(), d.to_path_buf()] {
            let l = read_lines3d(&q).unwrap();
            assert_eq!(l.len(), 2);
            assert_eq!(l[0][1], Vector3::new(4.0, 5.0, 6.0));
            assert_eq!(l[1][0], Vector3::new(-1.0, 0.0, 0.0));
        }
        write(d, "toy.l3d", "1 2 3 4 5\n");
        assert_err(read_lines3d(&p), &["toy.l3d:1", "5 columns, expected 6"]);
        write(d, "toy.l3d", "1 2 3 4 5 inf\n");
        assert_err(read_lines3d(&p), &["toy.l3d:1", "non-finite"]);
        write(d, "toy.l3d", "\n");
        assert_err(read_lines3d(&p), &["toy.l3d", "no 3D lines"]);
        write(d, "other.l3d", "1 2 3 4 5 6\n");
        assert_err(read_lines3d(d), &["exactly one `*l3d` file", "found 2"]);
        assert_err(read_lines3d(&d.join("absent.l3d")), &["absent.l3d"]);
    }
}
