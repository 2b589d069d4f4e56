//! The VIFF track table (the VGG dinosaur `viff.xy`, shipped as `points.txt`).
//!
//! One row per track, `2m` whitespace-separated numbers `x1 y1 x2 y2 … xm ym`: the pixel position
//! of the track in each of the `m` views, `-1 -1` where it is not seen. Row `j` (0-based) is
//! track `j`, column pair `i` is view `i`. Every row has the same number of columns. A pair is
//! missing only when both numbers are `-1`. Tracks are numbered by their row, so a blank line
//! inside the file is refused (it would renumber every later track); trailing blank lines are
//! fine.

use super::parse::{read_text, Source};
use crate::error::Result;
use crate::geom::Vec2;
use crate::tracks::Tracks;
use std::path::Path;

/// The missing-entry marker of a coordinate.
const MISSING: f64 = -1.0;

/// Read a VIFF track table (format described in the [module docs](self)).
///
/// Errors (naming the file, the 1-based line and the reason): a row whose column count differs
/// from the first row's (ragged), an odd column count, a token that is not a number, NaN or
/// infinite values, a blank line followed by more rows, an empty file.
pub fn read_viff(path: &Path) -> Result<Tracks> {
    let text = read_text(path)?;
    parse_viff(&text, &path.display().to_string())
}

/// Parse VIFF text already in memory; `source_name` names it in error messages.
pub fn parse_viff(text: &str, source_name: &str) -> Result<Tracks> {
    let src = Source::new(source_name);
    let mut table: Vec<Vec<f64>> = Vec::new();
    let mut cols = 0usize;
    let mut first_line = 0usize;
    for row in src.positional_rows(text)? {
        let toks = row.tokens();
        if table.is_empty() {
            if !toks.len().is_multiple_of(2) {
                return Err(src.error(
                    row.line,
                    format!(
                        "odd number of columns ({}): a VIFF row holds x y pairs, one per view",
                        toks.len()
                    ),
                ));
            }
            cols = toks.len();
            first_line = row.line;
        } else if toks.len() != cols {
            return Err(src.error(
                row.line,
                format!(
                    "ragged row: {} columns, but line {first_line} has {cols} (every track row holds one x y pair per view)",
                    toks.len()
                ),
            ));
        }
        let mut vals = Vec::with_capacity(cols);
        for (k, t) in toks.iter().enumerate() {
            let what = || {
                format!(
                    "{} of view {}",
                    if k.is_multiple_of(2) { "x" } else { "y" },
                    k / 2
                )
            };
            vals.push(src.number_with(row.line, t, what)?);
        }
        table.push(vals);
    }
    if table.is_empty() {
        return Err(src.file_error("empty file: no track rows"));
    }
    let (m, n) = (cols / 2, table.len());
    let mut tracks = Tracks::new(m, n);
    for (j, vals) in table.iter().enumerate() {
        for i in 0..m {
            let (x, y) = (vals[2 * i], vals[2 * i + 1]);
            if !(x == MISSING && y == MISSING) {
                tracks.set(i, j, Vec2::new(x, y));
            }
        }
    }
    Ok(tracks)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_util::{assert_err, write};

    #[test]
    fn reads_pairs_with_missing_marker() {
        let t = parse_viff("1 2 -1 -1 5 6\n-1 -1 3.5 4 -1 7\n\n\n", "p.txt").unwrap();
        assert_eq!((t.views(), t.tracks(), t.observations()), (3, 2, 4));
        assert_eq!(t.get(0, 0), Some(Vec2::new(1.0, 2.0)));
        assert_eq!(t.get(1, 0), None);
        assert_eq!(t.get(1, 1), Some(Vec2::new(3.5, 4.0)));
        // A lone -1 is a coordinate, not a marker.
        assert_eq!(t.get(2, 1), Some(Vec2::new(-1.0, 7.0)));
    }

    #[test]
    fn errors_name_file_line_reason() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(dir.path(), "points.txt", "1 2 3 4\n5 6 7\n");
        assert_err(read_viff(&p), &["points.txt:2", "ragged", "3 columns"]);
        let p = write(dir.path(), "odd.txt", "1 2 3\n");
        assert_err(read_viff(&p), &["odd.txt:1", "odd number of columns"]);
        let p = write(dir.path(), "nan.txt", "1 2 3 4\n5 6 NaN 8\n");
        assert_err(read_viff(&p), &["nan.txt:2", "NaN", "x of view 1"]);
        let p = write(dir.path(), "inf.txt", "1 2 3 4\n5 6 7 inf\n");
        assert_err(read_viff(&p), &["inf.txt:2", "non-finite", "y of view 1"]);
        // A blank line inside the file would renumber every later track.
        let p = write(dir.path(), "blank.txt", "1 2 3 4\n\n \n5 6 7 8\n");
        assert_err(read_viff(&p), &["blank.txt:2", "blank line"]);
        let p = write(dir.path(), "word.txt", "1 2 3 x\n");
        assert_err(read_viff(&p), &["word.txt:1", "not a number"]);
        let p = write(dir.path(), "empty.txt", "\n\n");
        assert_err(read_viff(&p), &["empty.txt", "empty"]);
        assert_err(read_viff(&dir.path().join("missing.txt")), &["missing.txt"]);
    }
}
