//! Ground-truth files shipped with the public data sets: VGG `*.P` cameras and `p3d` points,
//! and the dinosaur `dino_Ps.txt` cameras. They are what the tests of later stages compare to.

use super::parse::{folder_of, read_text, rows, Row, Source};
use super::vgg::{files_ending_in, numbered_files, prefix_before, NVIEW_SUFFIX};
use crate::error::{Location, MvgError, Result};
use crate::geom::Mat34;
use nalgebra::Vector3;
use std::path::Path;

/// Build a 3×4 matrix from three rows of four numbers.
fn mat34(rows: &[Vec<f64>]) -> Mat34 {
    Mat34::from_fn(|r, c| rows[r][c])
}

/// Parse one 3×4 camera from rows that must be exactly 3 rows of 4 numbers.
fn parse_camera(src: &Source<'_>, data: &[Row<'_>]) -> Result<Mat34> {
    if data.len() != 3 {
        return Err(src.file_error(format!(
            "{} rows, expected a 3×4 camera matrix (3 rows of 4 numbers)",
            data.len()
        )));
    }
    let rows = data
        .iter()
        .map(|r| src.numbers(r, 4, "a camera row has 4 numbers"))
        .collect::<Result<Vec<_>>>()?;
    Ok(mat34(&rows))
}

/// Read the VGG ground-truth cameras of a data-set folder: the `<prefix>NNN.P` files (3 rows of
/// 4 numbers each), in the order of their file numbers, i.e. the view order of
/// [`read_vgg`](super::read_vgg). `folder` may also be the `*nview-corners` file.
///
/// The prefix is that of the folder's `*nview-corners` file when there is exactly one;
/// otherwise all `*NNN.P` files must share one prefix. Errors: no `*.P` files, a file that is
/// not 3 rows of 4 finite numbers (naming it, the line and the reason).
pub fn read_vgg_cameras(folder: &Path) -> Result<Vec<Mat34>> {
    let folder = if folder.is_file() {
        folder_of(folder)
    } else {
        folder
    };
    let nviews = files_ending_in(folder, NVIEW_SUFFIX)?;
    let prefix = if nviews.len() == 1 {
        Some(prefix_before(&nviews[0], NVIEW_SUFFIX))
    } else {
        None
    };
    let files = numbered_files(folder, prefix.as_deref(), ".P")?;
    if files.is_empty() {
        return Err(MvgError::invalid(
            Location::file(folder.display().to_string()),
            format!(
                "no camera files `{}NNN.P` in this folder",
                prefix.unwrap_or_default()
            ),
        ));
    }
    files
        .iter()
        .map(|f| {
            let name = f.path.display().to_string();
            let text = read_text(&f.path)?;
            parse_camera(&Source::new(&name), &rows(&text).collect::<Vec<_>>())
        })
        .collect()
}

/// Read the dinosaur cameras `dino_Ps.txt`: lines starting with `#` are comments, then blocks of
/// 3 rows × 4 numbers, one block per frame in frame order (36 for the dinosaur).
///
/// Errors: a row that is not 4 finite numbers, a row count that is not a multiple of 3, no
/// cameras at all (naming the file, the line and the reason).
pub fn read_dino_cameras(path: &Path) -> Result<Vec<Mat34>> {
    let name = path.display().to_string();
    let src = Source::new(&name);
    let text = read_text(path)?;
    let data: Vec<Row<'_>> = rows(&text)
        .filter(|r| !r.text.trim_start().starts_with('#'))
        .collect();
    if data.is_empty() {
        return Err(src.file_error("no camera rows"));
    }
    if !data.len().is_multiple_of(3) {
        let last = data[data.len() - 1].line;
        return Err(src.error(
            last,
            format!(
                "{} camera rows, not a multiple of 3 (each camera is 3 rows of 4 numbers)",
                data.len()
            ),
        ));
    }
    data.chunks(3)
        .map(|block| {
            let rows = block
                .iter()
                .map(|r| src.numbers(r, 4, "a camera row has 4 numbers"))
                .collect::<Result<Vec<_>>>()?;
            Ok(mat34(&rows))
        })
        .collect()
}

/// Read a VGG `p3d` / `*.p3d` file: one 3D point `X Y Z` per line, row `j` belonging to track `j`
/// of the `*nview-corners` file.
///
/// Errors: a row that is not 3 finite numbers, a blank line inside the file (naming the file,
/// the line and the reason).
pub fn read_points3d(path: &Path) -> Result<Vec<Vector3<f64>>> {
    let name = path.display().to_string();
    let src = Source::new(&name);
    let text = read_text(path)?;
    src.positional_rows(&text)?
        .iter()
        .map(|r| {
            let v = src.numbers(r, 3, "a 3D point is `X Y Z`")?;
            Ok(Vector3::new(v[0], v[1], v[2]))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_util::{assert_err, write};

    #[test]
    fn vgg_cameras_in_file_order() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        write(d, "h.nview-corners", "0\n");
        write(d, "h.001.P", "2 0 0 0\n0 2 0 0\n0 0 1 0\n");
        write(d, "h.000.P", "  1.0e+00 0 0 0\n0 1 0 0\n\n0 0 1 0\n");
        write(d, "other.000.P", "garbage");
        let ps = read_vgg_cameras(d).unwrap();
        assert_eq!(ps.len(), 2);
        assert_eq!(ps[0][(0, 0)], 1.0);
        assert_eq!(ps[1][(1, 1)], 2.0);
        assert_eq!(
            read_vgg_cameras(&d.join("h.nview-corners")).unwrap().len(),
            2
        );
        write(d, "h.002.P", "1 0 0 0\n0 1 0 0\n");
        assert_err(read_vgg_cameras(d), &["h.002.P", "2 rows, expected a 3×4"]);
        write(d, "h.002.P", "1 0 0 0\n0 1 0\n0 0 1 0\n");
        assert_err(read_vgg_cameras(d), &["h.002.P:2", "3 columns, expected 4"]);
        write(d, "h.002.P", "1 0 0 0\n0 1 0 NaN\n0 0 1 0\n");
        assert_err(read_vgg_cameras(d), &["h.002.P:2", "NaN"]);
        let empty = tempfile::tempdir().unwrap();
        assert_err(read_vgg_cameras(empty.path()), &["no camera files"]);
    }

    #[test]
    fn dino_cameras_blocks() {
        let dir = tempfile::tempdir().unwrap();
        let body =
            "# comment\n1 2 3 4\n5 6 7 8\n9 10 11 12\n13 14 15 16\n17 18 19 20\n21 22 23 24\n";
        let p = write(dir.path(), "Ps.txt", body);
        let ps = read_dino_cameras(&p).unwrap();
        assert_eq!(ps.len(), 2);
        assert_eq!(ps[0][(1, 2)], 7.0);
        assert_eq!(ps[1][(2, 3)], 24.0);
        let p = write(dir.path(), "short.txt", "# c\n1 2 3 4\n5 6 7 8\n");
        assert_err(
            read_dino_cameras(&p),
            &["short.txt:3", "not a multiple of 3"],
        );
        let p = write(dir.path(), "inf.txt", "1 2 3 4\n5 6 7 8\n9 inf 11 12\n");
        assert_err(read_dino_cameras(&p), &["inf.txt:3", "non-finite"]);
        let p = write(dir.path(), "none.txt", "# only a comment\n");
        assert_err(read_dino_cameras(&p), &["none.txt", "no camera rows"]);
        assert_err(
            read_dino_cameras(&dir.path().join("absent.txt")),
            &["absent.txt"],
        );
    }

    #[test]
    fn points3d() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(dir.path(), "p3d", "  -7.39e-01 1 2\n3 4 5\n");
        let x = read_points3d(&p).unwrap();
        assert_eq!(
            x,
            vec![Vector3::new(-0.739, 1.0, 2.0), Vector3::new(3.0, 4.0, 5.0)]
        );
        let p = write(dir.path(), "bad.p3d", "1 2 3\n4 5\n");
        assert_err(read_points3d(&p), &["bad.p3d:2", "2 columns, expected 3"]);
        let p = write(dir.path(), "nan.p3d", "1 2 nan\n");
        assert_err(read_points3d(&p), &["nan.p3d:1", "NaN"]);
    }
}
