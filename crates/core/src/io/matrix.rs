//! The measurement-matrix track table (the trimmed dinosaur `rotdino.M_inliers.txt`).
//!
//! `2m` rows × `n` columns of whitespace-separated numbers (any float syntax, such as
//! `4.0165000e+002`): rows `2i` and `2i + 1` (0-based) are the `x` and `y` coordinates of every
//! track in view `i`; column `j` is track `j`. An entry whose `x` and `y` are both `0` is not
//! seen. Every row has the same number of columns. Views are numbered by their rows, so a blank
//! line inside the file is refused (it would shift every later row); trailing blank lines are
//! fine.

use super::parse::{read_text, Source};
use crate::error::Result;
use crate::geom::Vec2;
use crate::tracks::Tracks;
use std::path::Path;

/// Read a measurement-matrix track table (format described in the [module docs](self)).
///
/// Errors (naming the file, the 1-based line and the reason): a row whose column count differs
/// from the first row's (ragged), an odd number of rows, a token that is not a number, NaN or
/// infinite values, a blank line followed by more rows, an empty file.
pub fn read_matrix(path: &Path) -> Result<Tracks> {
    let text = read_text(path)?;
    parse_matrix(&text, &path.display().to_string())
}

/// Parse measurement-matrix text already in memory; `source_name` names it in error messages.
pub fn parse_matrix(text: &str, source_name: &str) -> Result<Tracks> {
    let src = Source::new(source_name);
    let mut table: Vec<Vec<f64>> = Vec::new();
    let (mut cols, mut first_line, mut last_line) = (0usize, 0usize, 0usize);
    for row in src.positional_rows(text)? {
        let toks = row.tokens();
        if table.is_empty() {
            cols = toks.len();
            first_line = row.line;
        } else if toks.len() != cols {
            return Err(src.error(
                row.line,
                format!("ragged row: {} columns, but line {first_line} has {cols} (every row holds one coordinate per track)", toks.len()),
            ));
        }
        let r = table.len();
        let what = format!(
            "{} of view {}",
            if r.is_multiple_of(2) { "x" } else { "y" },
            r / 2
        );
        let vals = toks
            .iter()
            .map(|t| src.number(row.line, t, &what))
            .collect::<Result<Vec<_>>>()?;
        table.push(vals);
        last_line = row.line;
    }
    if table.is_empty() {
        return Err(src.file_error("empty file: no matrix rows"));
    }
    if !table.len().is_multiple_of(2) {
        return Err(src.error(
            last_line,
            format!(
                "odd number of rows ({}): the matrix holds an x row and a y row per view",
                table.len()
            ),
        ));
    }
    let (m, n) = (table.len() / 2, cols);
    let mut tracks = Tracks::new(m, n);
    for i in 0..m {
        let (xs, ys) = (&table[2 * i], &table[2 * i + 1]);
        for j in 0..n {
            if !(xs[j] == 0.0 && ys[j] == 0.0) {
                tracks.set(i, j, Vec2::new(xs[j], ys[j]));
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
    fn reads_rows_per_view() {
        let text = "4.0165000e+002 0 3\n2.5e1 0 0\n1 2 3\n4 5 6\n\n";
        let t = parse_matrix(text, "m.txt").unwrap();
        assert_eq!((t.views(), t.tracks(), t.observations()), (2, 3, 5));
        assert_eq!(t.get(0, 0), Some(Vec2::new(401.65, 25.0)));
        assert_eq!(t.get(0, 1), None);
        // A lone 0 is a coordinate, not a marker.
        assert_eq!(t.get(0, 2), Some(Vec2::new(3.0, 0.0)));
        assert_eq!(t.get(1, 2), Some(Vec2::new(3.0, 6.0)));
    }

    #[test]
    fn errors_name_file_line_reason() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(dir.path(), "M.txt", "1 2 3\n4 5\n");
        assert_err(read_matrix(&p), &["M.txt:2", "ragged", "2 columns"]);
        let p = write(dir.path(), "odd.txt", "1 2\n3 4\n5 6\n");
        assert_err(read_matrix(&p), &["odd.txt:3", "odd number of rows"]);
        let p = write(dir.path(), "nan.txt", "1 2\n3 nan\n");
        assert_err(read_matrix(&p), &["nan.txt:2", "NaN", "y of view 0"]);
        let p = write(dir.path(), "inf.txt", "1 2\n3 4\n-inf 1\n2 2\n");
        assert_err(read_matrix(&p), &["inf.txt:3", "non-finite", "x of view 1"]);
        let p = write(dir.path(), "blank.txt", "1 2\n3 4\n\n5 6\n7 8\n");
        assert_err(read_matrix(&p), &["blank.txt:3", "blank line"]);
        let p = write(dir.path(), "empty.txt", "");
        assert_err(read_matrix(&p), &["empty.txt", "empty"]);
        assert_err(
            read_matrix(&dir.path().join("missing.txt")),
            &["missing.txt"],
        );
    }
}
