//! Tests of the VGG folder reader: points and lines, folders and files, every refusal.

use super::*;
use crate::geom::Vec3;
use crate::io::test_util::{assert_err, write};
use std::path::PathBuf;

/// A 3-view set with prefix `toy.` and 3 tracks.
fn toy(dir: &Path) -> PathBuf {
    write(dir, "toy.000.corners", "10 20\n11 21\n12 22\n");
    write(dir, "toy.001.corners", "30 40\n31 41\n");
    write(dir, "toy.002.corners", "50 60\n");
    write(dir, "toy.nview-corners", "0 1 *\n1 * 0\n2   0   *   \n")
}

#[test]
fn reads_folder_or_file_with_prefix() {
    let dir = tempfile::tempdir().unwrap();
    let nview = toy(dir.path());
    // Noise that must be ignored: other prefixes and suffixes.
    write(dir.path(), "toy.000.lines", "1 2 3 4\n");
    write(dir.path(), "other.000.corners.bak", "1 2\n");
    for p in [dir.path().to_path_buf(), nview] {
        let t = read_vgg(&p).unwrap();
        assert_eq!((t.views(), t.tracks(), t.observations()), (3, 3, 6));
        assert_eq!(t.get(1, 0), Some(Vec2::new(31.0, 41.0)));
        assert_eq!(t.get(2, 1), Some(Vec2::new(50.0, 60.0)));
        assert_eq!(t.get(1, 1), None);
        assert_eq!(t.get(0, 2), Some(Vec2::new(12.0, 22.0)));
    }
}

#[test]
fn views_follow_file_numbers_without_prefix() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "010.corners", "3 3\n");
    write(dir.path(), "002.corners", "2 2\n");
    write(dir.path(), "001.corners", "1 1\n");
    write(dir.path(), "nview-corners", "0 0 0\n");
    let t = read_vgg(dir.path()).unwrap();
    let xs: Vec<f64> = (0..3).map(|i| t.get(i, 0).unwrap().x).collect();
    assert_eq!(xs, vec![1.0, 2.0, 3.0]);
}

#[test]
fn errors_name_file_line_reason() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let nview = toy(d);
    let case = |body: &str, needles: &[&str]| {
        std::fs::write(&nview, body).unwrap();
        assert_err(read_vgg(&nview), needles);
    };
    case(
        "0 1 *\n1 0 5\n",
        &[
            "toy.nview-corners:2",
            "out of range",
            "view 2",
            "toy.002.corners has 1 corners",
        ],
    );
    case("0 1 *\n1 0\n", &["toy.nview-corners:2", "2 columns"]);
    case(
        "0 1 * *\n",
        &[
            "toy.nview-corners:1",
            "4 columns",
            "3 `toy.NNN.corners` files",
        ],
    );
    case(
        "0 1 *\n1.5 0 *\n",
        &["toy.nview-corners:2", "not a non-negative integer"],
    );
    case(
        "0 -1 *\n",
        &["toy.nview-corners:1", "negative corner index"],
    );
    case(
        "0 x *\n",
        &["toy.nview-corners:1", "not a non-negative integer"],
    );
    case(
        "0 1 *\n2 0 *\n1 0 0\n",
        &[
            "toy.nview-corners:3",
            "duplicate",
            "corner 0 of view 1",
            "track 1 (line 2)",
        ],
    );
    case("0 1 *\n\n2 0 *\n", &["toy.nview-corners:2", "blank line"]);

    std::fs::write(&nview, "0 1 *\n").unwrap();
    write(d, "toy.001.corners", "30 40\nnan 41\n");
    assert_err(read_vgg(d), &["toy.001.corners:2", "NaN"]);
    write(d, "toy.001.corners", "30 40\n31 inf\n");
    assert_err(read_vgg(d), &["toy.001.corners:2", "non-finite"]);
    write(d, "toy.001.corners", "30 40 7\n");
    assert_err(read_vgg(d), &["toy.001.corners:1", "3 columns, expected 2"]);
    std::fs::remove_file(d.join("toy.001.corners")).unwrap();
    assert_err(
        read_vgg(d),
        &[
            "toy.nview-corners:1",
            "missing corners file: toy.001.corners",
        ],
    );
    std::fs::remove_file(d.join("toy.002.corners")).unwrap();
    assert_err(
        read_vgg(d),
        &[
            "toy.nview-corners:1",
            "missing corners file: toy.001.corners",
        ],
    );
    std::fs::remove_file(d.join("toy.000.corners")).unwrap();
    assert_err(read_vgg(d), &["toy.nview-corners", "no corners files"]);
    std::fs::remove_file(&nview).unwrap();
    assert_err(read_vgg(d), &["no `*nview-corners` file"]);
    assert_err(read_vgg(&nview), &["toy.nview-corners"]);
}

#[test]
fn ambiguous_folders() {
    let dir = tempfile::tempdir().unwrap();
    toy(dir.path());
    write(dir.path(), "b.nview-corners", "0\n");
    assert_err(read_vgg(dir.path()), &["several `*nview-corners` files"]);
    write(dir.path(), "toy.0.corners", "1 1\n");
    let e = numbered_files(dir.path(), Some("toy."), CORNERS_SUFFIX)
        .unwrap_err()
        .to_string();
    assert!(e.contains("same file number 0"), "{e}");
    write(dir.path(), "x001.P", "");
    write(dir.path(), "y002.P", "");
    let e = numbered_files(dir.path(), None, ".P")
        .unwrap_err()
        .to_string();
    assert!(e.contains("different prefixes"), "{e}");
}

/// A 3-view set with prefix `toy.` and 3 line tracks (and one corners file).
fn line_toy(dir: &Path) -> PathBuf {
    write(dir, "toy.000.lines", "0 0 10 0 1.5 2\n0 0 0 10\n5 5 6 7\n");
    write(dir, "toy.001.lines", "1 1 11 1\n2 2 2 12 7 7 7\n");
    write(dir, "toy.002.lines", "3 3 3 4\n");
    write(dir, "toy.000.corners", "1 1\n");
    write(dir, "toy.nview-lines", "0 1 *\n1 * 0\n2   1   0   \n")
}

#[test]
fn reads_segments_and_lines() {
    let dir = tempfile::tempdir().unwrap();
    let nview = line_toy(dir.path());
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
fn line_errors_name_file_line_reason() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let nview = line_toy(d);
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
fn points_and_lines_of_one_folder_share_the_views() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    toy(d);
    write(d, "toy.000.lines", "0 0 10 0\n");
    write(d, "toy.001.lines", "1 1 11 1\n");
    write(d, "toy.002.lines", "3 3 3 4\n");
    write(d, "toy.nview-lines", "0 * 0\n");
    let (points, lines) = (read_vgg(d).unwrap(), read_vgg_lines(d).unwrap());
    assert_eq!((points.views(), lines.views()), (3, 3));
    assert_eq!(
        (points.get(2, 1), lines.segment(2, 0)),
        (
            Some(Vec2::new(50.0, 60.0)),
            Some([Vec2::new(3.0, 3.0), Vec2::new(3.0, 4.0)])
        )
    );
}
