//! Track and reconstruction file formats.
//!
//! Track files (input), chosen with [`TrackFormat`] and read by [`read_tracks`]:
//!
//! | format | reader | what |
//! |---|---|---|
//! | `vgg` | [`read_vgg`] | a folder holding `*nview-corners` and per-view `*.corners` files (or the `*nview-corners` file itself); `*` = not seen |
//! | `viff` | [`read_viff`] | one row per track, `x1 y1 … xm ym`, `-1 -1` = not seen (the dinosaur `points.txt`) |
//! | `matrix` | [`read_matrix`] | 2m rows × n columns, rows 2i, 2i+1 = x, y in view i, `0 0` = not seen (the trimmed dinosaur) |
//! | `csv` | [`read_tracks_csv`] | header `view,track,x,y`, one observation per row, 0-based ids (written by [`write_tracks_csv`]) |
//! | `auto` | [`detect_format`] | decided from the path and the first lines |
//!
//! Line matches of the same VGG folders (`*nview-lines` + `*.lines`) are read by
//! [`read_vgg_lines`], by the same folder reader as the points ([`vgg`]). The reconstruction
//! file (output, JSON) is read and written by [`reconstruction`]. Ground truth shipped with the
//! public data sets is read by [`read_vgg_cameras`], [`read_dino_cameras`], [`read_points3d`]
//! and [`read_lines3d`].
//!
//! The readers are the boundary where input is checked: every reader refuses unusable input
//! (a number that is not finite, a duplicate or out-of-range id, a row of the wrong shape, a
//! blank line that would renumber the rows after it) with [`MvgError::InvalidInput`] naming the
//! file, the 1-based line where there is one, and the reason; operating-system failures are
//! [`MvgError::Io`]. What they return is finite and consistent, and the stages that use it rely
//! on that. Writers replace their target atomically.

mod atomic;
pub mod csv;
pub mod lines;
pub mod matrix;
mod parse;
pub mod reconstruction;
#[cfg(test)]
mod test_util;
mod truth;
pub mod vgg;
pub mod viff;

pub use csv::{parse_tracks_csv, read_tracks_csv, write_tracks_csv};
pub use lines::{read_lines3d, CompleteBlock, LineTracks};
pub use matrix::{parse_matrix, read_matrix};
pub use reconstruction::{
    read_reconstruction, reconstruction_from_json_str, reconstruction_to_json_string,
    write_reconstruction,
};
pub use truth::{read_dino_cameras, read_points3d, read_vgg_cameras};
pub use vgg::{read_vgg, read_vgg_lines};
pub use viff::{parse_viff, read_viff};

use crate::error::{Location, MvgError, Result};
use crate::tracks::Tracks;
use parse::{read_text, rows};
use std::fmt;
use std::path::Path;
use std::str::FromStr;

/// The format of a track file (the `--format` option; `format=` in Python).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TrackFormat {
    /// VGG `*nview-corners` + `*.corners` folder ([`read_vgg`]).
    Vgg,
    /// One row per track, `-1 -1` = not seen ([`read_viff`]).
    Viff,
    /// `2m × n` measurement matrix, `0 0` = not seen ([`read_matrix`]).
    Matrix,
    /// `view,track,x,y` observations ([`read_tracks_csv`]).
    Csv,
    /// Decide from the path and the first lines ([`detect_format`]).
    Auto,
}

impl TrackFormat {
    /// Every format, in the order of the documentation.
    pub const ALL: [TrackFormat; 5] = [
        TrackFormat::Vgg,
        TrackFormat::Viff,
        TrackFormat::Matrix,
        TrackFormat::Csv,
        TrackFormat::Auto,
    ];

    /// The name used on the command line and in Python: `"vgg"`, `"viff"`, `"matrix"`, `"csv"`
    /// or `"auto"`.
    pub fn as_str(&self) -> &'static str {
        match self {
            TrackFormat::Vgg => "vgg",
            TrackFormat::Viff => "viff",
            TrackFormat::Matrix => "matrix",
            TrackFormat::Csv => "csv",
            TrackFormat::Auto => "auto",
        }
    }
}

impl fmt::Display for TrackFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for TrackFormat {
    type Err = MvgError;

    /// Parse a format name (ASCII case-insensitive); an unknown name is an
    /// [`MvgError::InvalidInput`] about the argument `format` listing the valid ones.
    fn from_str(s: &str) -> Result<Self> {
        let t = s.trim();
        TrackFormat::ALL
            .into_iter()
            .find(|f| f.as_str().eq_ignore_ascii_case(t))
            .ok_or_else(|| {
                MvgError::argument(
                    "format",
                    format!(
                        "unknown track format `{s}`; expected one of vgg, viff, matrix, csv, auto"
                    ),
                )
            })
    }
}

/// Read a track file in `format`, or in the detected format for [`TrackFormat::Auto`].
///
/// Returns the tracks and the format actually used (never `Auto`), so that callers can say
/// which one was chosen.
///
/// # Examples
///
/// ```
/// use mvg::geom::Vec2;
/// use mvg::io::{read_tracks, TrackFormat};
///
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("tracks.csv");
/// std::fs::write(&path, "view,track,x,y\n0,0,10.5,20\n1,0,11,21\n1,1,30,40\n").unwrap();
///
/// let (tracks, format) = read_tracks(&path, TrackFormat::Auto).unwrap();
/// assert_eq!(format, TrackFormat::Csv);
/// assert_eq!((tracks.views(), tracks.tracks(), tracks.observations()), (2, 2, 3));
/// assert_eq!(tracks.get(0, 0), Some(Vec2::new(10.5, 20.0)));
/// assert_eq!(tracks.get(0, 1), None); // track 1 is not seen in view 0
///
/// // A bad file is refused with its name, the line and the reason.
/// std::fs::write(&path, "view,track,x,y\n0,0,10.5,20\n0,0,11,nan\n").unwrap();
/// let e = read_tracks(&path, TrackFormat::Auto).unwrap_err().to_string();
/// assert!(e.contains("tracks.csv:3") && e.contains("NaN"), "{e}");
/// ```
pub fn read_tracks(path: &Path, format: TrackFormat) -> Result<(Tracks, TrackFormat)> {
    if format == TrackFormat::Vgg || (format == TrackFormat::Auto && is_vgg_path(path)) {
        return Ok((read_vgg(path)?, TrackFormat::Vgg));
    }
    let text = read_text(path)?;
    let used = match format {
        TrackFormat::Auto => detect_from_text(path, &text)?,
        f => f,
    };
    let name = path.display().to_string();
    let tracks = match used {
        TrackFormat::Viff => parse_viff(&text, &name)?,
        TrackFormat::Matrix => parse_matrix(&text, &name)?,
        TrackFormat::Csv => parse_tracks_csv(&text, &name)?,
        TrackFormat::Vgg | TrackFormat::Auto => {
            unreachable!("text detection answers viff, matrix or csv")
        }
    };
    Ok((tracks, used))
}

/// A folder, or a file whose name ends in `nview-corners`.
fn is_vgg_path(path: &Path) -> bool {
    path.is_dir()
        || path
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.ends_with(vgg::NVIEW_SUFFIX))
}

/// Decide the format of a track file from its path and first lines (what `auto` does).
///
/// - a folder, or a file whose name ends in `nview-corners` → `vgg`;
/// - a first line `view,track,x,y` (or a `.csv` name) → `csv`;
/// - a table of numbers: `viff` when its rows have an even number of columns and some entry is
///   the `-1 -1` marker; `matrix` when it has an even number of rows and some entry (rows 2i,
///   2i+1 of one column) is the `0 0` marker; with neither or both markers, the shape decides
///   (more rows than columns → `viff`, more columns than rows → `matrix`, as in typical use).
///
/// Errors with [`MvgError::InvalidInput`] when it cannot decide, suggesting `--format`.
pub fn detect_format(path: &Path) -> Result<TrackFormat> {
    if is_vgg_path(path) {
        return Ok(TrackFormat::Vgg);
    }
    let text = read_text(path)?;
    detect_from_text(path, &text)
}

/// How many lines the marker search looks at.
const SAMPLE_ROWS: usize = 200;

fn detect_from_text(path: &Path, text: &str) -> Result<TrackFormat> {
    let undecided = |detail: String| {
        MvgError::invalid(
            Location::file(path.display().to_string()),
            format!(
                "cannot tell the track format ({detail}); pass --format vgg, viff, matrix or csv"
            ),
        )
    };
    let Some(first) = rows(text).next() else {
        return Err(undecided("the file is empty".into()));
    };
    let head: Vec<&str> = first.text.split(',').map(str::trim).collect();
    let csv_name = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    if head == ["view", "track", "x", "y"] || csv_name {
        return Ok(TrackFormat::Csv);
    }
    if first.text.trim_start().starts_with('{') {
        return Err(undecided(
            "it looks like JSON, such as a reconstruction file, not a track file".into(),
        ));
    }
    let mut sample: Vec<Vec<f64>> = Vec::new();
    for row in rows(text).take(SAMPLE_ROWS) {
        let vals: Option<Vec<f64>> = row
            .text
            .split_whitespace()
            .map(|t| t.parse().ok())
            .collect();
        match vals {
            Some(v) => sample.push(v),
            None => {
                return Err(undecided(format!(
                    "line {} is not a row of numbers",
                    row.line
                )))
            }
        }
    }
    let cols = sample[0].len();
    let nrows = rows(text).count();
    let viff_shape = cols >= 2 && cols.is_multiple_of(2);
    let matrix_shape = nrows >= 2 && nrows.is_multiple_of(2);
    let viff_marker = viff_shape
        && sample
            .iter()
            .any(|r| r.chunks_exact(2).any(|p| p[0] == -1.0 && p[1] == -1.0));
    let matrix_marker = matrix_shape
        && sample.chunks_exact(2).any(|pair| {
            pair[0]
                .iter()
                .zip(&pair[1])
                .any(|(x, y)| *x == 0.0 && *y == 0.0)
        });
    match (viff_marker, matrix_marker) {
        (true, false) => return Ok(TrackFormat::Viff),
        (false, true) => return Ok(TrackFormat::Matrix),
        _ => {}
    }
    if viff_shape && nrows > cols {
        return Ok(TrackFormat::Viff);
    }
    if matrix_shape && cols > nrows {
        return Ok(TrackFormat::Matrix);
    }
    let markers = match (viff_marker, matrix_marker) {
        (true, true) => "both `-1 -1` and `0 0` missing-entry markers occur",
        _ => "no `-1 -1` or `0 0` missing-entry marker",
    };
    Err(undecided(format!(
        "{nrows} rows × {cols} columns of numbers, {markers}, and the shape does not decide"
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Vec2;
    use test_util::{assert_err, write};

    #[test]
    fn format_names() {
        for f in TrackFormat::ALL {
            assert_eq!(f.as_str().parse::<TrackFormat>().unwrap(), f);
            assert_eq!(f.to_string(), f.as_str());
        }
        assert_eq!(" VGG ".parse::<TrackFormat>().unwrap(), TrackFormat::Vgg);
        let e = "ply".parse::<TrackFormat>().unwrap_err().to_string();
        assert!(
            e.contains("ply") && e.contains("vgg, viff, matrix, csv, auto"),
            "{e}"
        );
    }

    #[test]
    fn auto_detection() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let detect = |name: &str, body: &str| detect_format(&write(d, name, body));
        assert_eq!(
            detect("a.txt", "view,track,x,y\n0,0,1,2\n").unwrap(),
            TrackFormat::Csv
        );
        assert_eq!(detect("b.csv", "v,t,x,y\n").unwrap(), TrackFormat::Csv);
        // viff marker
        assert_eq!(
            detect("c.txt", "1 2 -1 -1\n3 4 5 6\n").unwrap(),
            TrackFormat::Viff
        );
        // matrix marker (rows 0 and 1, column 1), odd column count
        assert_eq!(
            detect("d.txt", "1 0 3\n4 0 6\n").unwrap(),
            TrackFormat::Matrix
        );
        // complete data: shape decides
        assert_eq!(
            detect("e.txt", "1 2 3 4\n5 6 7 8\n1 2 3 4\n5 6 7 8\n9 9 9 9\n").unwrap(),
            TrackFormat::Viff
        );
        assert_eq!(
            detect("f.txt", "1 2 3 4 5\n5 6 7 8 9\n").unwrap(),
            TrackFormat::Matrix
        );
        assert_eq!(
            detect("g.nview-corners", "anything").unwrap(),
            TrackFormat::Vgg
        );
        assert_eq!(detect_format(d).unwrap(), TrackFormat::Vgg);
        // undecidable
        assert_err(
            detect("h.txt", "1 2\n3 4\n"),
            &["h.txt", "cannot tell", "--format"],
        );
        assert_err(
            detect("i.txt", "hello world\n"),
            &["i.txt", "line 1 is not a row of numbers", "--format"],
        );
        assert_err(detect("j.txt", "\n\n"), &["j.txt", "empty", "--format"]);
        assert_err(
            detect("k.json", "{\"format\": 1}"),
            &["k.json", "JSON", "--format"],
        );
        assert_err(detect_format(&d.join("absent.txt")), &["absent.txt"]);
    }

    #[test]
    fn read_tracks_dispatches_and_reports() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let p = write(d, "t.csv", "view,track,x,y\n1,0,5,6\n");
        let (t, f) = read_tracks(&p, TrackFormat::Auto).unwrap();
        assert_eq!((f, t.views(), t.tracks()), (TrackFormat::Csv, 2, 1));
        assert_eq!(t.get(1, 0), Some(Vec2::new(5.0, 6.0)));
        let p = write(d, "v.txt", "1 2 -1 -1\n");
        assert_eq!(
            read_tracks(&p, TrackFormat::Auto).unwrap().1,
            TrackFormat::Viff
        );
        assert_err(
            read_tracks(&p, TrackFormat::Matrix),
            &["v.txt:1", "odd number of rows"],
        );
        assert_err(
            read_tracks(&p, TrackFormat::Csv),
            &["v.txt:1", "bad header"],
        );
        assert_err(
            read_tracks(&p, TrackFormat::Vgg),
            &["v.txt", "no corners files"],
        );
        write(d, "x.000.corners", "7 8\n");
        let p = write(d, "x.nview-corners", "0\n");
        let (t, f) = read_tracks(&p, TrackFormat::Auto).unwrap();
        assert_eq!(
            (f, t.get(0, 0)),
            (TrackFormat::Vgg, Some(Vec2::new(7.0, 8.0)))
        );
    }

    #[test]
    fn byte_order_mark_is_ignored_by_every_format() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let bom = "\u{feff}";
        for (name, body, format) in [
            ("v.txt", "1 2 -1 -1\n", TrackFormat::Viff),
            ("m.txt", "1 0 3\n4 0 6\n", TrackFormat::Matrix),
            ("c.txt", "view,track,x,y\n0,0,1,2\n", TrackFormat::Csv),
        ] {
            let plain = write(d, name, body);
            let (expected, _) = read_tracks(&plain, format).unwrap();
            let p = write(d, &format!("bom-{name}"), &format!("{bom}{body}"));
            for f in [format, TrackFormat::Auto] {
                let (t, used) = read_tracks(&p, f).unwrap_or_else(|e| panic!("{name}: {e}"));
                assert_eq!((used, &t), (format, &expected), "{name} read as {f}");
            }
        }
        write(d, "y.000.corners", &format!("{bom}7 8\n"));
        let p = write(d, "y.nview-corners", &format!("{bom}0\n"));
        assert_eq!(
            read_tracks(&p, TrackFormat::Vgg).unwrap().0.get(0, 0),
            Some(Vec2::new(7.0, 8.0))
        );
    }
}
