//! Matched image line segments ([`LineTracks`], read from VGG folders by
//! [`read_vgg_lines`](super::read_vgg_lines)) and the VGG ground-truth 3D lines
//! ([`read_lines3d`]).
//!
//! A `<prefix>l3d` file of ground truth holds one row per line track: row `j` is the 3D segment
//! of line track `j`, `X0 Y0 Z0 X1 Y1 Z1`.

use super::parse::{read_text, rows, Source};
use super::vgg::files_ending_in;
use crate::error::{Location, MvgError, Result};
use crate::geom::{Vec2, Vec3};
use nalgebra::Vector3;
use std::ops::Range;
use std::path::Path;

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

/// Read a VGG ground-truth 3D line file (`*.l3d`): one segment per row, `X0 Y0 Z0 X1 Y1 Z1`;
/// row `j` belongs to line track `j` of [`read_vgg_lines`](super::read_vgg_lines). `path` may also be the folder
/// holding exactly one `*l3d` file.
///
/// Errors (naming the file and line): a row that is not 6 finite numbers, a blank line inside
/// the file, no or several `*l3d` files in a folder.
pub fn read_lines3d(path: &Path) -> Result<Vec<[Vector3<f64>; 2]>> {
    let file = if path.is_dir() {
        let mut found = files_ending_in(path, "l3d")?;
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
