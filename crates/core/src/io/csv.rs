//! The project's interchange track format: comma-separated observations.
//!
//! ```text
//! view,track,x,y
//! 0,0,401.65,129.3
//! 1,0,398.2,131.07
//! ```
//! The first line is the header `view,track,x,y`; every further non-blank line is one
//! observation: 0-based integer view and track ids and the pixel coordinates. Rows may come in
//! any order; a `(view, track)` pair appears at most once. The tracks are dense: the file
//! describes `max view + 1` views and `max track + 1` tracks, and every pair not listed is
//! not seen. Spaces around fields are allowed; a UTF-8 byte-order mark at the start of the file is
//! ignored (the file readers drop it before parsing).

use super::atomic::write_atomic;
use super::parse::{read_text, rows, Source};
use crate::error::{Location, MvgError, Result};
use crate::geom::Vec2;
use crate::tracks::Tracks;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

/// The header line of a CSV track file.
pub const CSV_HEADER: &str = "view,track,x,y";

/// The largest view or track id accepted (larger ids are refused as "huge").
pub const MAX_ID: usize = 10_000_000;

/// The largest number of `views × tracks` entries a CSV file may describe (the tracks are stored
/// densely, so sparse, huge ids would need huge memory).
pub const MAX_ENTRIES: usize = 50_000_000;

/// Read a CSV track file (format described in the [module docs](self)).
///
/// Errors (naming the file, the 1-based line and the reason): a missing or wrong header, a row
/// without exactly 4 fields, a negative, fractional or huge (> [`MAX_ID`]) id, a duplicate
/// `(view, track)` pair, a coordinate that is not a finite number, ids spanning more than
/// [`MAX_ENTRIES`] entries.
pub fn read_tracks_csv(path: &Path) -> Result<Tracks> {
    let text = read_text(path)?;
    parse_tracks_csv(&text, &path.display().to_string())
}

/// Parse CSV track text already in memory; `source_name` names it in error messages.
pub fn parse_tracks_csv(text: &str, source_name: &str) -> Result<Tracks> {
    let src = Source::new(source_name);
    let mut lines = rows(text);
    let header = lines
        .next()
        .ok_or_else(|| src.file_error(format!("empty file: expected the header `{CSV_HEADER}`")))?;
    let fields: Vec<&str> = header.text.split(',').map(str::trim).collect();
    if fields != ["view", "track", "x", "y"] {
        return Err(src.error(
            header.line,
            format!(
                "bad header `{}`: expected `{CSV_HEADER}`",
                header.text.trim()
            ),
        ));
    }
    let mut obs: Vec<(usize, usize, Vec2)> = Vec::new();
    let mut seen: HashMap<(usize, usize), usize> = HashMap::new();
    let (mut m, mut n) = (0usize, 0usize);
    for row in lines {
        let f: Vec<&str> = row.text.split(',').map(str::trim).collect();
        if f.len() != 4 {
            return Err(src.error(
                row.line,
                format!("{} columns, expected 4 (`{CSV_HEADER}`)", f.len()),
            ));
        }
        let view = src.index(row.line, f[0], "view id", MAX_ID)?;
        let track = src.index(row.line, f[1], "track id", MAX_ID)?;
        let x = src.number(row.line, f[2], "x")?;
        let y = src.number(row.line, f[3], "y")?;
        if let Some(first) = seen.insert((view, track), row.line) {
            return Err(src.error(
                row.line,
                format!(
                    "duplicate observation of track {track} in view {view} (first on line {first})"
                ),
            ));
        }
        m = m.max(view + 1);
        n = n.max(track + 1);
        obs.push((view, track, Vec2::new(x, y)));
    }
    if m.saturating_mul(n) > MAX_ENTRIES {
        return Err(src.file_error(format!(
            "too large: ids span {m} views × {n} tracks, more than {MAX_ENTRIES} entries; ids must be dense and 0-based"
        )));
    }
    let mut tracks = Tracks::new(m, n);
    for (i, j, p) in obs {
        tracks.set(i, j, p);
    }
    Ok(tracks)
}

/// Write `tracks` as a CSV track file (view-major order, full `f64` precision), atomically:
/// the text goes to a temporary file in the same folder, which is then renamed over `path`,
/// so a failure never leaves a half-written file.
///
/// Errors: a non-finite coordinate (nothing is written), or an operating-system failure.
pub fn write_tracks_csv(path: &Path, tracks: &Tracks) -> Result<()> {
    let mut out = String::with_capacity(32 * tracks.observations() + 16);
    out.push_str(CSV_HEADER);
    out.push('\n');
    for i in 0..tracks.views() {
        for (j, p) in tracks.view_observations(i) {
            if !p.x.is_finite() || !p.y.is_finite() {
                return Err(MvgError::invalid(
                    Location::file(path.display().to_string()),
                    format!("view {i}, track {j}: non-finite coordinate; nothing written"),
                ));
            }
            // `{}` prints the shortest decimal that reads back to the same f64.
            let _ = writeln!(out, "{i},{j},{},{}", p.x, p.y);
        }
    }
    write_atomic(path, out.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_util::{assert_err, write};

    #[test]
    fn round_trip_full_precision() {
        let mut t = Tracks::new(3, 4);
        t.set(0, 0, Vec2::new(0.1 + 0.2, -1.0 / 3.0));
        t.set(2, 3, Vec2::new(1e300, 5e-324));
        t.set(1, 1, Vec2::new(-0.0, 123456.78901234567));
        t.set(2, 0, Vec2::new(f64::MAX, f64::MIN_POSITIVE));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("tracks.csv");
        write_tracks_csv(&p, &t).unwrap();
        let back = read_tracks_csv(&p).unwrap();
        assert_eq!(back, t);
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "temporary file left behind"
        );
    }

    #[test]
    fn dense_size_from_max_ids_and_any_order() {
        let body = "view, track, x, y\r\n2,5,1,2\r\n\r\n0,0,3,4\r\n";
        let dir = tempfile::tempdir().unwrap();
        // The byte-order mark of a file is dropped by the reader.
        let from_file =
            read_tracks_csv(&write(dir.path(), "t.csv", &format!("\u{feff}{body}"))).unwrap();
        let t = parse_tracks_csv(body, "t.csv").unwrap();
        assert_eq!(from_file, t);
        assert_eq!((t.views(), t.tracks(), t.observations()), (3, 6, 2));
        assert_eq!(t.get(2, 5), Some(Vec2::new(1.0, 2.0)));
        let t = parse_tracks_csv("view,track,x,y\n", "t.csv").unwrap();
        assert_eq!((t.views(), t.tracks()), (0, 0));
    }

    #[test]
    fn non_finite_is_not_written() {
        let mut t = Tracks::new(1, 1);
        t.set(0, 0, Vec2::new(f64::NAN, 1.0));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.csv");
        assert_err(write_tracks_csv(&p, &t), &["bad.csv", "non-finite"]);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn errors_name_file_line_reason() {
        let dir = tempfile::tempdir().unwrap();
        let case = |name: &str, body: &str, needles: &[&str]| {
            let p = write(dir.path(), name, body);
            assert_err(read_tracks_csv(&p), needles);
        };
        case(
            "nan.csv",
            "view,track,x,y\n0,0,1,2\n0,1,NaN,2\n",
            &["nan.csv:3", "NaN"],
        );
        case(
            "inf.csv",
            "view,track,x,y\n0,0,1,inf\n",
            &["inf.csv:2", "non-finite"],
        );
        case(
            "neg.csv",
            "view,track,x,y\n0,0,1,2\n-1,0,1,2\n",
            &["neg.csv:3", "negative view id"],
        );
        case(
            "negt.csv",
            "view,track,x,y\n0,-7,1,2\n",
            &["negt.csv:2", "negative track id"],
        );
        case(
            "huge.csv",
            "view,track,x,y\n0,10000001,1,2\n",
            &["huge.csv:2", "huge track id"],
        );
        case(
            "frac.csv",
            "view,track,x,y\n0.5,1,1,2\n",
            &["frac.csv:2", "not a non-negative integer"],
        );
        case(
            "dup.csv",
            "view,track,x,y\n1,2,1,2\n0,0,1,1\n1,2,3,4\n",
            &["dup.csv:4", "duplicate", "line 2"],
        );
        case(
            "cols.csv",
            "view,track,x,y\n0,0,1\n",
            &["cols.csv:2", "3 columns, expected 4"],
        );
        case(
            "cols5.csv",
            "view,track,x,y\n0,0,1,2,3\n",
            &["cols5.csv:2", "5 columns"],
        );
        case(
            "hdr.csv",
            "track,view,x,y\n0,0,1,2\n",
            &["hdr.csv:1", "bad header"],
        );
        case("nohdr.csv", "0,0,1,2\n", &["nohdr.csv:1", "bad header"]);
        case("empty.csv", "", &["empty.csv", "empty"]);
        case(
            "big.csv",
            "view,track,x,y\n10000000,10000000,1,2\n",
            &["big.csv", "too large"],
        );
        case(
            "word.csv",
            "view,track,x,y\n0,0,a,2\n",
            &["word.csv:2", "not a number"],
        );
        assert_err(
            read_tracks_csv(&dir.path().join("absent.csv")),
            &["absent.csv"],
        );
    }
}
