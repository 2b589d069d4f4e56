//! The input of the line stage: a complete block of matched segments in standardized
//! coordinates, and the choice of the root via-points.

use super::refine::{correct_onto_line, LineCorrection};
use crate::error::{MvgError, Result};
use crate::geom::{hom, Vec3};
use crate::io::LineTracks;
use crate::standardize::{unit_norm, ImageTransform};

/// Lines seen in every view of a block, in standardized coordinates (Triggs: `x' = T x`,
/// `l' = T⁻ᵀ l`, each homogeneous 3-vector then scaled to unit length).
#[derive(Debug, Clone, PartialEq)]
pub struct LineBlock {
    /// The views of the block (view numbers of the tracks), in block order.
    pub views: Vec<usize>,
    /// The lines of the block (line numbers of the tracks), in block order.
    pub lines: Vec<usize>,
    /// `image_lines[k][q]`: line `lines[q]` in view `views[k]`, standardized, unit norm.
    pub image_lines: Vec<Vec<Vec3>>,
    /// `ends[k][q]`: the two segment endpoints of the same entry, standardized, unit norm.
    pub ends: Vec<Vec<[Vec3; 2]>>,
}

impl LineBlock {
    /// Root via-points for the transfer: in block view `root`, the feet on each line of its
    /// segment's two endpoints ([`via_points_on_line`]), scaled to unit norm: two points of
    /// the line as widely spaced as the measured segment.
    ///
    /// Precondition: `root` is a block view (`root < views.len()`).
    pub fn root_via_points(&self, root: usize) -> Vec<[Vec3; 2]> {
        self.image_lines[root]
            .iter()
            .zip(&self.ends[root])
            .map(|(l, [a, b])| via_points_on_line(l, a, b).map(|y| unit_norm(&y)))
            .collect()
    }
}

/// The feet of the perpendiculars from `a` and `b` to the image line `l`
/// ([`LineCorrection::ImagePlane`]): for the endpoints of a segment, the two points of the
/// line nearest the segment's ends.
pub fn via_points_on_line(l: &Vec3, a: &Vec3, b: &Vec3) -> [Vec3; 2] {
    [
        correct_onto_line(a, l, LineCorrection::ImagePlane),
        correct_onto_line(b, l, LineCorrection::ImagePlane),
    ]
}

/// Gather and standardize the block `views × lines` of `tracks`; `transforms[k]` is the
/// standardizing image transform of view `views[k]` (for instance
/// [`unit_box_for_size`](crate::standardize::unit_box_for_size) of the image size).
///
/// Preconditions: at least 2 views and 1 line, distinct and in range of `tracks`, one
/// transform per view. Errors: a line not seen in some view of the block, or whose segment
/// has no direction there (use [`LineTracks::complete_lines`] or
/// [`LineTracks::largest_complete_block`]).
pub fn standardized_line_block(
    tracks: &LineTracks,
    views: &[usize],
    lines: &[usize],
    transforms: &[ImageTransform],
) -> Result<LineBlock> {
    let mut image_lines = Vec::with_capacity(views.len());
    let mut ends = Vec::with_capacity(views.len());
    for (&v, t) in views.iter().zip(transforms) {
        let mut ls = Vec::with_capacity(lines.len());
        let mut es = Vec::with_capacity(lines.len());
        for &l in lines {
            let (Some(seg), Some(line)) = (tracks.segment(v, l), tracks.line(v, l)) else {
                return Err(MvgError::argument(
                    "lines",
                    format!("line {l} is not seen in view {v} (or its segment has no direction): the block must be complete"),
                ));
            };
            ls.push(unit_norm(&t.apply_line(&line)));
            es.push(seg.map(|p| unit_norm(&t.apply(&hom(&p)))));
        }
        image_lines.push(ls);
        ends.push(es);
    }
    Ok(LineBlock {
        views: views.to_vec(),
        lines: lines.to_vec(),
        image_lines,
        ends,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Vec2;
    use crate::standardize::unit_box_for_size;

    #[test]
    fn block_is_standardized_and_root_via_points_lie_on_the_lines() {
        let mut t = LineTracks::new(3, 2);
        t.set(0, 0, [Vec2::new(10.0, 20.0), Vec2::new(300.0, 80.0)]);
        t.set(0, 1, [Vec2::new(5.0, 400.0), Vec2::new(5.0, 40.0)]);
        t.set(1, 0, [Vec2::new(11.0, 20.0), Vec2::new(310.0, 90.0)]);
        t.set(1, 1, [Vec2::new(7.0, 400.0), Vec2::new(9.0, 40.0)]);
        t.set(2, 0, [Vec2::new(11.0, 20.0), Vec2::new(310.0, 90.0)]);
        let tr = unit_box_for_size(640.0, 480.0).unwrap();
        let b = standardized_line_block(&t, &[1, 0], &[1, 0], &[tr, tr]).unwrap();
        assert_eq!((b.views.clone(), b.lines.clone()), (vec![1, 0], vec![1, 0]));
        for k in 0..2 {
            for q in 0..2 {
                let l = b.image_lines[k][q];
                assert!((l.norm() - 1.0).abs() < 1e-15);
                for e in b.ends[k][q] {
                    assert!((e.norm() - 1.0).abs() < 1e-15 && l.dot(&e).abs() < 1e-14);
                    assert!(e.x.abs() / e.z <= 1.0 && e.y.abs() / e.z <= 1.0);
                }
            }
        }
        let via = b.root_via_points(1);
        // Block view 1 is view 0; block line 0 is line 1, from (5, 400) to (5, 40).
        let want = unit_norm(&tr.apply(&Vec3::new(5.0, 400.0, 1.0)));
        assert!((via[0][0] - want).norm() < 1e-14);
        // Line 1 is not seen in view 2.
        assert!(standardized_line_block(&t, &[0, 2], &[0, 1], &[tr, tr]).is_err());
    }

    #[test]
    fn via_points_are_the_feet_of_the_ends() {
        let l = Vec3::new(0.0, 1.0, -1.0); // y = 1
        let [a, b] = via_points_on_line(&l, &Vec3::new(0.2, 1.3, 1.0), &Vec3::new(-1.0, 0.0, 2.0));
        assert!((a - Vec3::new(0.2, 1.0, 1.0)).norm() < 1e-15);
        assert!((b - Vec3::new(-1.0, 2.0, 2.0)).norm() < 1e-15);
    }
}
