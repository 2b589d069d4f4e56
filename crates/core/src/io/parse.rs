//! Text-parsing helpers shared by the readers: numbered rows, numbers and indices that turn
//! every failure into an [`MvgError::InvalidInput`] naming the file, the 1-based line and why.

use crate::error::{Location, MvgError, Result};
use std::path::Path;

/// The UTF-8 byte-order mark some editors put at the start of text files.
const BOM: char = '\u{feff}';

/// An operating-system failure on `path`, as an [`MvgError::Io`] naming it.
pub(crate) fn io_error(path: &Path, source: std::io::Error) -> MvgError {
    MvgError::Io {
        location: Location::file(path.display().to_string()),
        source,
    }
}

/// The folder holding the file at `path`: its parent, or `.` for a bare file name (whose
/// parent is the empty path).
pub(crate) fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// Read a whole text file without its UTF-8 byte-order mark, if any (this is the only place
/// that strips it, so every parser sees clean text); an operating-system failure becomes
/// [`MvgError::Io`] naming the file.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    let mut text = std::fs::read_to_string(path).map_err(|e| io_error(path, e))?;
    if text.starts_with(BOM) {
        text.drain(..BOM.len_utf8());
    }
    Ok(text)
}

/// One non-blank line of a text file.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Row<'a> {
    /// 1-based line number in the file.
    pub line: usize,
    /// The line without its end-of-line characters.
    pub text: &'a str,
}

impl<'a> Row<'a> {
    /// Whitespace-separated tokens of the line.
    pub fn tokens(&self) -> Vec<&'a str> {
        self.text.split_whitespace().collect()
    }
}

/// The non-blank lines of `text` with their 1-based numbers (blank lines are skipped).
pub(crate) fn rows(text: &str) -> impl Iterator<Item = Row<'_>> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(k, l)| Row {
            line: k + 1,
            text: l,
        })
}

/// A named input (a file path or another source name) that builds located errors.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Source<'a> {
    /// The name printed in messages (usually the path).
    pub name: &'a str,
}

impl<'a> Source<'a> {
    /// A source called `name`.
    pub fn new(name: &'a str) -> Self {
        Self { name }
    }

    /// An invalid-input error on 1-based `line`.
    pub fn error(&self, line: usize, reason: impl Into<String>) -> MvgError {
        MvgError::invalid(Location::line(self.name, line), reason)
    }

    /// An invalid-input error about the whole source (no particular line).
    pub fn file_error(&self, reason: impl Into<String>) -> MvgError {
        MvgError::invalid(Location::file(self.name), reason)
    }

    /// The non-blank lines of `text`, refusing a blank line followed by more data: in files
    /// whose rows are identified by their position (corner ids, tracks), a blank line inside the
    /// file would silently shift every later id. Trailing blank lines are fine.
    pub fn positional_rows<'t>(&self, text: &'t str) -> Result<Vec<Row<'t>>> {
        let mut out = Vec::new();
        let mut blank: Option<usize> = None;
        for (k, l) in text.lines().enumerate() {
            if l.trim().is_empty() {
                blank.get_or_insert(k + 1);
                continue;
            }
            if let Some(b) = blank {
                return Err(
                    self.error(b, "blank line inside the file (rows are identified by their position, so every later row would shift)")
                );
            }
            out.push(Row {
                line: k + 1,
                text: l,
            });
        }
        Ok(out)
    }

    /// Parse a finite floating-point number; `what` says what the number is (for the message).
    pub fn number(&self, line: usize, token: &str, what: &str) -> Result<f64> {
        self.number_with(line, token, || what.to_string())
    }

    /// [`Source::number`] with the description built only when there is an error (the hot
    /// path of large files must not format a string per number).
    pub fn number_with(&self, line: usize, token: &str, what: impl Fn() -> String) -> Result<f64> {
        let v: f64 = match token.parse() {
            Ok(v) => v,
            Err(_) => {
                return Err(self.error(line, format!("`{token}` is not a number ({})", what())))
            }
        };
        if v.is_nan() {
            return Err(self.error(line, format!("NaN is not allowed ({})", what())));
        }
        if !v.is_finite() {
            return Err(self.error(
                line,
                format!(
                    "non-finite number `{token}` (inf) is not allowed ({})",
                    what()
                ),
            ));
        }
        Ok(v)
    }

    /// Parse a row of exactly `expected` finite numbers.
    pub fn numbers(&self, row: &Row<'_>, expected: usize, what: &str) -> Result<Vec<f64>> {
        let toks = row.tokens();
        if toks.len() != expected {
            return Err(self.error(
                row.line,
                format!("{} columns, expected {expected} ({what})", toks.len()),
            ));
        }
        toks.iter()
            .map(|t| self.number(row.line, t, what))
            .collect()
    }

    /// Parse a non-negative integer (an index or id), at most `max`; `what` names it.
    ///
    /// Negative values, fractions and values above `max` (reported as "huge") are refused.
    pub fn index(&self, line: usize, token: &str, what: &str, max: usize) -> Result<usize> {
        let t = token.strip_prefix('+').unwrap_or(token);
        if t.starts_with('-') && t.len() > 1 && t[1..].chars().all(|c| c.is_ascii_digit()) {
            return Err(self.error(
                line,
                format!("negative {what} `{token}`; {what}s are 0-based, non-negative integers"),
            ));
        }
        if t.is_empty() || !t.chars().all(|c| c.is_ascii_digit()) {
            return Err(self.error(
                line,
                format!("{what} `{token}` is not a non-negative integer"),
            ));
        }
        match t.parse::<usize>() {
            Ok(v) if v <= max => Ok(v),
            _ => Err(self.error(
                line,
                format!(
                    "huge {what} `{token}` (more than {max}); {what}s must be 0-based and dense"
                ),
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_and_indices() {
        let s = Source::new("f.txt");
        assert_eq!(s.number(1, "4.0165000e+002", "x").unwrap(), 401.65);
        let e = s.number(3, "nan", "x").unwrap_err().to_string();
        assert!(e.contains("f.txt:3") && e.contains("NaN"), "{e}");
        let e = s.number(4, "-inf", "y").unwrap_err().to_string();
        assert!(e.contains("f.txt:4") && e.contains("non-finite"), "{e}");
        let e = s.number(5, "1e400", "y").unwrap_err().to_string();
        assert!(e.contains("non-finite"), "{e}");
        let e = s.number(5, "abc", "y").unwrap_err().to_string();
        assert!(e.contains("not a number"), "{e}");
        assert_eq!(s.index(1, "17", "id", 100).unwrap(), 17);
        let e = s.index(2, "-3", "id", 100).unwrap_err().to_string();
        assert!(e.contains("f.txt:2") && e.contains("negative"), "{e}");
        let e = s.index(2, "101", "id", 100).unwrap_err().to_string();
        assert!(e.contains("huge"), "{e}");
        let e = s
            .index(2, "99999999999999999999999999", "id", 100)
            .unwrap_err()
            .to_string();
        assert!(e.contains("huge"), "{e}");
        let e = s.index(2, "1.5", "id", 100).unwrap_err().to_string();
        assert!(e.contains("not a non-negative integer"), "{e}");
    }

    #[test]
    fn positional_rows_refuse_inner_blank_lines() {
        let s = Source::new("g.txt");
        assert_eq!(s.positional_rows("1 2\n3 4\n\n\n").unwrap().len(), 2);
        let e = s.positional_rows("1 2\n\n3 4\n").unwrap_err().to_string();
        assert!(e.contains("g.txt:2") && e.contains("blank line"), "{e}");
        let r: Vec<_> = rows("\n a \r\n\nb").map(|r| r.line).collect();
        assert_eq!(r, vec![2, 4]);
    }

    #[test]
    fn folder_of_a_bare_name_is_the_current_folder() {
        assert_eq!(folder_of(Path::new("points.txt")), Path::new("."));
        assert_eq!(folder_of(Path::new("a/b/p3d")), Path::new("a/b"));
        assert_eq!(folder_of(Path::new("/p3d")), Path::new("/"));
        assert_eq!(folder_of(Path::new("")), Path::new("."));
    }

    #[test]
    fn read_text_strips_the_byte_order_mark_once() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bom.txt");
        std::fs::write(&p, "\u{feff}1 2\n").unwrap();
        assert_eq!(read_text(&p).unwrap(), "1 2\n");
        // Only a leading mark is removed, and only one.
        std::fs::write(&p, "\u{feff}\u{feff}x\u{feff}").unwrap();
        assert_eq!(read_text(&p).unwrap(), "\u{feff}x\u{feff}");
        let e = read_text(&dir.path().join("absent.txt")).unwrap_err();
        assert!(e.to_string().contains("absent.txt"), "{e}");
    }
}
