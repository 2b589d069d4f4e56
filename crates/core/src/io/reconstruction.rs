//! The reconstruction file (JSON), `"format": "mvg.reconstruction"`, version 1.
//!
//! ```text
//! {
//!   "format": "mvg.reconstruction", "version": 1,
//!   "frame": "projective" | "metric",
//!   "views": m, "tracks": n,
//!   "cameras": [ {"view": i, "P": [[4 numbers], [4], [4]],
//!                 "K": [[3],[3],[3]], "R": [[3],[3],[3]], "t": [3]} ],   // K, R, t when metric
//!   "points": [ {"track": j, "X": [x, y, z, w]} ],                      // reconstructed tracks only
//!   "line_tracks": L,                                                   // only with lines
//!   "lines": [ {"line": k, "X": [[x, y, z, w], [x, y, z, w]]} ],         // reconstructed lines only
//!   "stats": { "observations": V, "normalized_cost_px": c, "rms_point_px": r, ... }
//! }
//! ```
//! A 3D line is stored as two homogeneous points spanning it. `line_tracks` is written only
//! when the reconstruction has line tracks and `lines` only when some line was
//! reconstructed; a file without them has none.
//! Matrices are lists of rows. `P` maps homogeneous world points to the input's pixel
//! coordinates, `λ (u, v, 1)ᵀ = P X`; views and tracks keep the input's 0-based numbering, and a
//! view or track that was not reconstructed has no entry (it is `None` in [`Reconstruction`]).
//! `P` is stored as given: it is not recomputed from `K, R, t` on reading, but when `K, R, t`
//! are present they must describe it: `R` a rotation (orthonormal within
//! [`ROTATION_TOLERANCE`], `det R = +1`), `K` upper triangular with a positive diagonal and
//! `K[2][2] = 1` (within [`INTRINSICS_TOLERANCE`]), and `P ≃ K [R | t]` up to scale (relative
//! [`projective_distance`] below [`PROJECTION_TOLERANCE`]). Unknown top-level fields are
//! ignored, so later versions may add some; `stats` may hold any JSON values.

use super::atomic::write_atomic;
use super::csv::MAX_ENTRIES;
use super::parse::read_text;
use crate::camera::MetricCamera;
use crate::error::{Location, MvgError, Result};
use crate::geom::{projective_distance, Mat3, Mat34, Vec4};
use crate::reconstruction::{Frame, Reconstruction, ViewCamera};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The value of the `"format"` field.
pub const FORMAT_NAME: &str = "mvg.reconstruction";

/// The file version this module reads and writes.
pub const FORMAT_VERSION: u64 = 1;

/// The largest `views` or `tracks` count accepted when reading (and `views × tracks` may not
/// exceed [`super::csv::MAX_ENTRIES`]).
pub const MAX_COUNT: usize = 10_000_001;

/// How far `RᵀR` of a metric camera may be from the identity (largest entry of `RᵀR − I`), and
/// `det R` from `+1`.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

/// How far `K[2][2]` may be from 1, and the entries below the diagonal of `K` from 0 (relative
/// to the largest entry of `K`).
pub const INTRINSICS_TOLERANCE: f64 = 1e-9;

/// The largest relative [`projective_distance`] between `P` and `K [R | t]`.
pub const PROJECTION_TOLERANCE: f64 = 1e-6;

/// A number as stored: `null` stands for a non-finite value (JSON has no NaN), which the reader
/// refuses with a clear message instead of a type error.
type Num = Option<f64>;

/// Just enough of the file to check what it is before reading the rest.
#[derive(Deserialize)]
struct Header {
    #[serde(default)]
    format: Option<serde_json::Value>,
    #[serde(default)]
    version: Option<serde_json::Value>,
}

/// The file layout, field for field.
#[derive(Serialize, Deserialize)]
struct FileLayout {
    format: String,
    version: u64,
    frame: String,
    views: usize,
    tracks: usize,
    cameras: Vec<CameraEntry>,
    points: Vec<PointEntry>,
    #[serde(default, skip_serializing_if = "is_zero")]
    line_tracks: usize,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    lines: Vec<LineEntry>,
    #[serde(default)]
    stats: BTreeMap<String, serde_json::Value>,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

#[derive(Serialize, Deserialize)]
struct CameraEntry {
    view: usize,
    #[serde(rename = "P")]
    p: Vec<Vec<Num>>,
    #[serde(rename = "K", default, skip_serializing_if = "Option::is_none")]
    k: Option<Vec<Vec<Num>>>,
    #[serde(rename = "R", default, skip_serializing_if = "Option::is_none")]
    r: Option<Vec<Vec<Num>>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    t: Option<Vec<Num>>,
}

#[derive(Serialize, Deserialize)]
struct PointEntry {
    track: usize,
    #[serde(rename = "X")]
    x: Vec<Num>,
}

#[derive(Serialize, Deserialize)]
struct LineEntry {
    line: usize,
    #[serde(rename = "X")]
    x: Vec<Vec<Num>>,
}

fn rows_of<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Vec<Vec<Num>> {
    (0..R)
        .map(|r| (0..C).map(|c| Some(m[(r, c)])).collect())
        .collect()
}

fn layout_of(rec: &Reconstruction) -> FileLayout {
    let cameras = rec
        .cameras
        .iter()
        .enumerate()
        .filter_map(|(view, c)| c.as_ref().map(|c| (view, c)))
        .map(|(view, c)| CameraEntry {
            view,
            p: rows_of(&c.p),
            k: c.metric.as_ref().map(|m| rows_of(&m.k)),
            r: c.metric.as_ref().map(|m| rows_of(&m.r)),
            t: c.metric
                .as_ref()
                .map(|m| m.t.iter().map(|v| Some(*v)).collect()),
        })
        .collect();
    let points = rec
        .points
        .iter()
        .enumerate()
        .filter_map(|(track, x)| {
            x.as_ref().map(|x| PointEntry {
                track,
                x: x.iter().map(|v| Some(*v)).collect(),
            })
        })
        .collect();
    let lines = rec
        .lines
        .iter()
        .enumerate()
        .filter_map(|(line, l)| {
            l.as_ref().map(|l| LineEntry {
                line,
                x: l.iter()
                    .map(|x| x.iter().map(|v| Some(*v)).collect())
                    .collect(),
            })
        })
        .collect();
    FileLayout {
        format: FORMAT_NAME.to_string(),
        version: FORMAT_VERSION,
        frame: rec.frame.as_str().to_string(),
        views: rec.views(),
        tracks: rec.tracks(),
        cameras,
        points,
        line_tracks: rec.line_tracks(),
        lines,
        stats: rec.stats.clone(),
    }
}

/// The reconstruction as JSON text (pretty-printed, numbers in shortest round-trip form).
///
/// This does not validate: a non-finite number is written as `null`, which
/// [`reconstruction_from_json_str`] refuses; [`write_reconstruction`] checks first.
pub fn reconstruction_to_json_string(rec: &Reconstruction) -> String {
    let mut s = serde_json::to_string_pretty(&layout_of(rec))
        .unwrap_or_else(|e| unreachable!("plain data serializes: {e}"));
    s.push('\n');
    s
}

/// `x > tol`, or `x` is NaN (huge entries can overflow the products of a check).
fn exceeds(x: f64, tol: f64) -> bool {
    x.is_nan() || x > tol
}

/// Why `m` is not a valid metric decomposition of `p`, if it is not (entries already finite).
fn check_metric(p: &Mat34, m: &MetricCamera) -> std::result::Result<(), String> {
    let ortho = (m.r.transpose() * m.r - Mat3::identity()).amax();
    if exceeds(ortho, ROTATION_TOLERANCE) {
        return Err(format!(
            "R is not orthonormal (largest entry of RᵀR − I is {ortho:.3e}, at most {ROTATION_TOLERANCE:e})"
        ));
    }
    let det = m.r.determinant();
    if exceeds((det - 1.0).abs(), ROTATION_TOLERANCE) {
        return Err(format!(
            "det R is {det}, expected +1 (R must be a rotation, not a reflection)"
        ));
    }
    let k = &m.k;
    let below = k[(1, 0)].abs().max(k[(2, 0)].abs()).max(k[(2, 1)].abs());
    if exceeds(below, INTRINSICS_TOLERANCE * k.amax()) {
        return Err(format!(
            "K is not upper triangular (K[1][0], K[2][0], K[2][1] = {}, {}, {})",
            k[(1, 0)],
            k[(2, 0)],
            k[(2, 1)]
        ));
    }
    if exceeds((k[(2, 2)] - 1.0).abs(), INTRINSICS_TOLERANCE) {
        return Err(format!(
            "K[2][2] is {}, expected 1 (K is normalized so that K[2][2] = 1)",
            k[(2, 2)]
        ));
    }
    if !(k[(0, 0)] > 0.0 && k[(1, 1)] > 0.0) {
        return Err(format!(
            "K must have a positive diagonal, got K[0][0] = {}, K[1][1] = {}",
            k[(0, 0)],
            k[(1, 1)]
        ));
    }
    let d = projective_distance(p.as_slice(), m.projection().as_slice());
    if d.is_nan() || d >= PROJECTION_TOLERANCE {
        return Err(format!(
            "P is not proportional to K [R | t] (relative distance {d:.3e}, at most {PROJECTION_TOLERANCE:e})"
        ));
    }
    Ok(())
}

/// Why `rec` cannot be written faithfully, if it cannot.
fn check_writable(rec: &Reconstruction) -> std::result::Result<(), String> {
    for (i, c) in rec.cameras.iter().enumerate() {
        let Some(c) = c else { continue };
        if !c.p.iter().all(|v| v.is_finite()) {
            return Err(format!("camera of view {i}: P has a non-finite entry"));
        }
        match &c.metric {
            Some(m)
                if !m
                    .k
                    .iter()
                    .chain(m.r.iter())
                    .chain(m.t.iter())
                    .all(|v| v.is_finite()) =>
            {
                return Err(format!(
                    "camera of view {i}: K, R or t has a non-finite entry"
                ));
            }
            Some(m) => check_metric(&c.p, m).map_err(|r| format!("camera of view {i}: {r}"))?,
            None if rec.frame == Frame::Metric => {
                return Err(format!(
                    "metric frame, but the camera of view {i} has no K, R, t"
                ));
            }
            _ => {}
        }
    }
    for (j, x) in rec.points.iter().enumerate() {
        if x.is_some_and(|x| !x.iter().all(|v| v.is_finite())) {
            return Err(format!("point of track {j} has a non-finite coordinate"));
        }
    }
    for (k, l) in rec.lines.iter().enumerate() {
        if l.is_some_and(|l| !l.iter().flat_map(|x| x.iter()).all(|v| v.is_finite())) {
            return Err(format!("line {k} has a non-finite coordinate"));
        }
    }
    Ok(())
}

/// Write the reconstruction file atomically (a temporary file in the same folder, renamed over
/// `path`), so that a failure leaves no half-written file.
///
/// Errors, with nothing written: a non-finite number anywhere, a metric frame with a camera
/// lacking `K, R, t`, a camera whose `K, R, t` are not a valid decomposition of its `P` (see
/// the [module docs](self)); an operating-system failure.
pub fn write_reconstruction(path: &Path, rec: &Reconstruction) -> Result<()> {
    check_writable(rec).map_err(|reason| {
        MvgError::invalid(
            Location::file(path.display().to_string()),
            format!("{reason}; nothing written"),
        )
    })?;
    write_atomic(path, reconstruction_to_json_string(rec).as_bytes())
}

/// Read a reconstruction file (format in the [module docs](self)).
///
/// Errors name the file and the reason (and the line, for JSON syntax and type errors): not
/// JSON, another `format` or `version`, an unknown `frame`, matrices of the wrong shape (`P`
/// 3×4, `K` and `R` 3×3, `t` 3, `X` 4), a view or track index out of range or repeated, a
/// non-finite (`null`) number, a metric camera without `K, R, t`, or only some of them, `K, R,
/// t` that are not a valid decomposition of `P` (see the [module docs](self)), `views × tracks`
/// above [`super::csv::MAX_ENTRIES`].
pub fn read_reconstruction(path: &Path) -> Result<Reconstruction> {
    let text = read_text(path)?;
    reconstruction_from_json_str(&text, &path.display().to_string())
}

/// Parse reconstruction JSON already in memory; `source_name` names it in error messages.
pub fn reconstruction_from_json_str(text: &str, source_name: &str) -> Result<Reconstruction> {
    let fail = |reason: String| MvgError::invalid(Location::file(source_name), reason);
    let json_err = |e: serde_json::Error| {
        MvgError::invalid(
            Location::line(source_name, e.line().max(1)),
            format!("not a valid reconstruction file: {e}"),
        )
    };

    let header: Header = serde_json::from_str(text).map_err(json_err)?;
    match header.format {
        Some(serde_json::Value::String(f)) if f == FORMAT_NAME => {}
        Some(other) => {
            return Err(fail(format!(
                "\"format\" is {other}, expected \"{FORMAT_NAME}\""
            )))
        }
        None => {
            return Err(fail(format!(
                "no \"format\" field: not a reconstruction file (\"format\": \"{FORMAT_NAME}\")"
            )))
        }
    }
    match header.version {
        Some(v) if v.as_u64() == Some(FORMAT_VERSION) => {}
        Some(v) => {
            return Err(fail(format!(
                "unsupported \"version\" {v}: this reader knows version {FORMAT_VERSION}"
            )))
        }
        None => return Err(fail("no \"version\" field".to_string())),
    }
    let layout: FileLayout = serde_json::from_str(text).map_err(json_err)?;
    from_layout(layout).map_err(fail)
}

/// A fixed-size matrix from a list of rows, checking shape and finiteness.
fn matrix<const R: usize, const C: usize>(
    rows: &[Vec<Num>],
    what: &str,
) -> std::result::Result<nalgebra::SMatrix<f64, R, C>, String> {
    if rows.len() != R || rows.iter().any(|r| r.len() != C) {
        let shape: Vec<String> = rows.iter().map(|r| r.len().to_string()).collect();
        return Err(format!(
            "{what} must be {R}×{C} (a list of {R} rows of {C} numbers), got {} rows of [{}] numbers",
            rows.len(),
            shape.join(", ")
        ));
    }
    let mut m = nalgebra::SMatrix::<f64, R, C>::zeros();
    for (r, row) in rows.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            m[(r, c)] = finite(*v, what)?;
        }
    }
    Ok(m)
}

fn finite(v: Num, what: &str) -> std::result::Result<f64, String> {
    match v {
        Some(x) if x.is_finite() => Ok(x),
        _ => Err(format!("{what} has a non-finite number (null)")),
    }
}

fn vector(v: &[Num], len: usize, what: &str) -> std::result::Result<Vec<f64>, String> {
    if v.len() != len {
        return Err(format!("{what} must have {len} numbers, got {}", v.len()));
    }
    v.iter().map(|x| finite(*x, what)).collect()
}

fn from_layout(l: FileLayout) -> std::result::Result<Reconstruction, String> {
    let frame = match l.frame.as_str() {
        "projective" => Frame::Projective,
        "metric" => Frame::Metric,
        other => {
            return Err(format!(
                "unknown \"frame\" \"{other}\": expected \"projective\" or \"metric\""
            ))
        }
    };
    if l.views > MAX_COUNT || l.tracks > MAX_COUNT || l.line_tracks > MAX_COUNT {
        return Err(format!(
            "huge \"views\" ({}), \"tracks\" ({}) or \"line_tracks\" ({}): at most {MAX_COUNT}",
            l.views, l.tracks, l.line_tracks
        ));
    }
    if l.views
        .checked_mul(l.tracks)
        .is_none_or(|entries| entries > MAX_ENTRIES)
    {
        return Err(format!(
            "too large: \"views\" ({}) × \"tracks\" ({}) is more than {MAX_ENTRIES} entries \
             (the limit of track files); the tracks of a reconstruction are held densely, one \
             entry per view and track, so such a file would need huge memory",
            l.views, l.tracks
        ));
    }
    let mut cameras: Vec<Option<ViewCamera>> = vec![None; l.views];
    for (k, c) in l.cameras.iter().enumerate() {
        let what = format!("cameras[{k}] (view {})", c.view);
        if c.view >= l.views {
            return Err(format!(
                "{what}: view {} out of range (\"views\" is {})",
                c.view, l.views
            ));
        }
        if cameras[c.view].is_some() {
            return Err(format!("{what}: duplicate camera for view {}", c.view));
        }
        let p: Mat34 = matrix(&c.p, &format!("{what}: P"))?;
        let metric = match (&c.k, &c.r, &c.t) {
            (Some(k), Some(r), Some(t)) => {
                let k: Mat3 = matrix(k, &format!("{what}: K"))?;
                let r: Mat3 = matrix(r, &format!("{what}: R"))?;
                let t = vector(t, 3, &format!("{what}: t"))?;
                let m = MetricCamera {
                    k,
                    r,
                    t: Vector3::new(t[0], t[1], t[2]),
                };
                check_metric(&p, &m).map_err(|r| format!("{what}: {r}"))?;
                Some(m)
            }
            (None, None, None) if frame == Frame::Metric => {
                return Err(format!(
                    "{what}: the frame is metric, but the camera has no K, R, t"
                ));
            }
            (None, None, None) => None,
            _ => {
                return Err(format!(
                    "{what}: K, R and t go together (only some are present)"
                ))
            }
        };
        cameras[c.view] = Some(ViewCamera { p, metric });
    }
    let mut points: Vec<Option<Vec4>> = vec![None; l.tracks];
    for (k, pt) in l.points.iter().enumerate() {
        let what = format!("points[{k}] (track {})", pt.track);
        if pt.track >= l.tracks {
            return Err(format!(
                "{what}: track {} out of range (\"tracks\" is {})",
                pt.track, l.tracks
            ));
        }
        if points[pt.track].is_some() {
            return Err(format!("{what}: duplicate point for track {}", pt.track));
        }
        let x = vector(&pt.x, 4, &format!("{what}: X"))?;
        points[pt.track] = Some(Vec4::new(x[0], x[1], x[2], x[3]));
    }
    let mut lines: Vec<Option<[Vec4; 2]>> = vec![None; l.line_tracks];
    for (k, ln) in l.lines.iter().enumerate() {
        let what = format!("lines[{k}] (line {})", ln.line);
        if ln.line >= l.line_tracks {
            return Err(format!(
                "{what}: line {} out of range (\"line_tracks\" is {})",
                ln.line, l.line_tracks
            ));
        }
        if lines[ln.line].is_some() {
            return Err(format!("{what}: duplicate entry for line {}", ln.line));
        }
        let x: nalgebra::SMatrix<f64, 2, 4> = matrix(&ln.x, &format!("{what}: X"))?;
        let row = |r: usize| Vec4::new(x[(r, 0)], x[(r, 1)], x[(r, 2)], x[(r, 3)]);
        lines[ln.line] = Some([row(0), row(1)]);
    }
    Ok(Reconstruction {
        frame,
        cameras,
        points,
        lines,
        stats: l.stats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::intrinsics;
    use crate::io::test_util::{assert_err, write};
    use serde_json::json;

    fn metric_rec() -> Reconstruction {
        let k = intrinsics(800.123456789, 790.5, 320.25, 240.0, 0.1);
        let r = nalgebra::Rotation3::from_euler_angles(0.1, -0.2, 0.3).into_inner();
        let c0 = MetricCamera {
            k,
            r,
            t: Vector3::new(0.1, 1.0 / 3.0, -2.0),
        };
        let c2 = MetricCamera {
            k,
            r: Mat3::identity(),
            t: Vector3::new(1e-17, 0.0, 5.0),
        };
        let mut stats = BTreeMap::new();
        stats.insert("observations".to_string(), json!(5));
        stats.insert("normalized_cost_px".to_string(), json!(0.123456789012345));
        stats.insert("extra".to_string(), json!({"list": [1, 2, 3], "name": "x"}));
        Reconstruction {
            frame: Frame::Metric,
            cameras: vec![
                Some(ViewCamera::metric(c0)),
                None,
                Some(ViewCamera::metric(c2)),
            ],
            points: vec![
                Some(Vec4::new(0.1, 0.2, 0.3, 1.0)),
                None,
                None,
                Some(Vec4::new(-1e10, 2.5e-8, 3.0, 0.999999999)),
            ],
            lines: vec![
                None,
                Some([
                    Vec4::new(0.5, -0.25, 3.0, 1.0),
                    Vec4::new(1.0, 0.0, 0.0, 0.0),
                ]),
            ],
            stats,
        }
    }

    #[test]
    fn round_trip_metric_and_projective() {
        let dir = tempfile::tempdir().unwrap();
        let rec = metric_rec();
        let p = dir.path().join("rec.json");
        write_reconstruction(&p, &rec).unwrap();
        assert_eq!(read_reconstruction(&p).unwrap(), rec);
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "temporary file left behind"
        );

        let mut proj = rec.clone();
        proj.frame = Frame::Projective;
        proj.lines.clear();
        proj.cameras = vec![
            Some(ViewCamera::projective(Mat34::from_fn(|r, c| {
                (r * 4 + c) as f64 / 7.0
            }))),
            None,
        ];
        let text = reconstruction_to_json_string(&proj);
        assert!(!text.contains("\"K\""), "{text}");
        assert!(
            !text.contains("\"lines\"") && !text.contains("line_tracks"),
            "{text}"
        );
        assert_eq!(reconstruction_from_json_str(&text, "mem").unwrap(), proj);

        // The layout of the contract.
        let v: serde_json::Value =
            serde_json::from_str(&reconstruction_to_json_string(&rec)).unwrap();
        assert_eq!(v["format"], json!("mvg.reconstruction"));
        assert_eq!(v["version"], json!(1));
        assert_eq!(v["frame"], json!("metric"));
        assert_eq!(
            (v["views"].clone(), v["tracks"].clone()),
            (json!(3), json!(4))
        );
        assert_eq!(v["cameras"].as_array().unwrap().len(), 2);
        assert_eq!(v["cameras"][1]["view"], json!(2));
        assert_eq!(v["cameras"][0]["P"].as_array().unwrap().len(), 3);
        assert_eq!(v["cameras"][0]["t"].as_array().unwrap().len(), 3);
        assert_eq!(v["points"][1]["track"], json!(3));
        assert_eq!(v["stats"]["observations"], json!(5));
        assert_eq!(v["line_tracks"], json!(2));
        assert_eq!(v["lines"].as_array().unwrap().len(), 1);
        assert_eq!(v["lines"][0]["line"], json!(1));
        assert_eq!(v["lines"][0]["X"][1], json!([1.0, 0.0, 0.0, 0.0]));
    }

    #[test]
    fn writer_refuses_unfaithful_data() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.json");
        let mut rec = metric_rec();
        rec.points[1] = Some(Vec4::new(f64::NAN, 0.0, 0.0, 1.0));
        assert_err(
            write_reconstruction(&p, &rec),
            &["bad.json", "track 1", "non-finite", "nothing written"],
        );
        let mut rec = metric_rec();
        rec.cameras[1] = Some(ViewCamera::projective(Mat34::identity()));
        assert_err(
            write_reconstruction(&p, &rec),
            &["bad.json", "view 1", "no K, R, t"],
        );
        let mut rec = metric_rec();
        rec.lines[0] = Some([
            Vec4::new(0.0, 0.0, 1.0, 1.0),
            Vec4::new(f64::INFINITY, 0.0, 0.0, 0.0),
        ]);
        assert_err(
            write_reconstruction(&p, &rec),
            &["bad.json", "line 0", "non-finite"],
        );
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    fn base() -> serde_json::Value {
        serde_json::from_str(&reconstruction_to_json_string(&metric_rec())).unwrap()
    }

    #[test]
    fn views_times_tracks_at_the_limit_is_accepted() {
        let mut v = base();
        v["views"] = json!(5_000);
        v["tracks"] = json!(10_000);
        let rec = reconstruction_from_json_str(&v.to_string(), "mem").unwrap();
        assert_eq!((rec.views(), rec.tracks()), (5_000, 10_000));
        assert_eq!(rec.views() * rec.tracks(), MAX_ENTRIES);
    }

    /// `base()` with entry `k` of camera 0 changed by `f` (`key` is "P", "K" or "R").
    fn with_entry(key: &str, r: usize, c: usize, f: impl Fn(f64) -> f64) -> serde_json::Value {
        let mut v = base();
        let x = v["cameras"][0][key][r][c].as_f64().unwrap();
        v["cameras"][0][key][r][c] = json!(f(x));
        v
    }

    #[test]
    fn reader_validates_metric_cameras() {
        let dir = tempfile::tempdir().unwrap();
        let case = |name: &str, v: serde_json::Value, needles: &[&str]| {
            let p = write(dir.path(), name, &v.to_string());
            let mut all = vec![name, "cameras[0] (view 0)"];
            all.extend_from_slice(needles);
            assert_err(read_reconstruction(&p), &all);
        };
        case(
            "ortho.json",
            with_entry("R", 0, 0, |x| x * (1.0 + 1e-5)),
            &["R is not orthonormal"],
        );
        let mut v = base();
        for r in 0..3 {
            for c in 0..3 {
                let x = v["cameras"][0]["R"][r][c].as_f64().unwrap();
                v["cameras"][0]["R"][r][c] = json!(-x);
            }
        }
        case("det.json", v, &["det R is -1", "reflection"]);
        case(
            "tri.json",
            with_entry("K", 2, 0, |_| 1e-3),
            &["K is not upper triangular"],
        );
        case(
            "k22.json",
            with_entry("K", 2, 2, |_| 1.0 + 1e-8),
            &["K[2][2] is 1.00000001", "expected 1"],
        );
        case(
            "diag.json",
            with_entry("K", 1, 1, |x| -x),
            &["positive diagonal", "K[1][1] = -790.5"],
        );
        case(
            "p.json",
            with_entry("P", 0, 3, |x| x + 1e-3 * (1.0 + x.abs())),
            &["P is not proportional to K [R | t]"],
        );
        // P may carry any non-zero scale, negative included.
        let mut v = base();
        for r in 0..3 {
            for c in 0..4 {
                let x = v["cameras"][0]["P"][r][c].as_f64().unwrap();
                v["cameras"][0]["P"][r][c] = json!(-2.5 * x);
            }
        }
        let rec = reconstruction_from_json_str(&v.to_string(), "mem").unwrap();
        let c = rec.cameras[0].as_ref().unwrap();
        assert_eq!(c.p, -2.5 * metric_rec().cameras[0].as_ref().unwrap().p);
        // Tiny rounding in R, K and P is within the tolerances.
        let mut v = with_entry("R", 1, 2, |x| x * (1.0 + 1e-9));
        v["cameras"][0]["K"][2][2] = json!(1.0 + 1e-12);
        v["cameras"][0]["P"][1][1] =
            json!(v["cameras"][0]["P"][1][1].as_f64().unwrap() * (1.0 + 1e-9));
        assert!(reconstruction_from_json_str(&v.to_string(), "mem").is_ok());
        // The checks apply to K, R, t wherever they are present, in a projective frame too.
        let mut v = with_entry("R", 0, 0, |x| x * 1.1);
        v["frame"] = json!("projective");
        assert_err(
            reconstruction_from_json_str(&v.to_string(), "mem"),
            &["mem", "cameras[0] (view 0): R is not orthonormal"],
        );
    }

    #[test]
    fn writer_refuses_invalid_metric_cameras() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.json");
        let edit = |f: &dyn Fn(&mut ViewCamera)| {
            let mut rec = metric_rec();
            f(rec.cameras[2].as_mut().unwrap());
            write_reconstruction(&p, &rec)
        };
        assert_err(
            edit(&|c| c.metric.as_mut().unwrap().r[(0, 1)] = 0.01),
            &[
                "bad.json",
                "camera of view 2",
                "R is not orthonormal",
                "nothing written",
            ],
        );
        assert_err(
            edit(&|c| c.metric.as_mut().unwrap().r = -Mat3::identity()),
            &["bad.json", "camera of view 2", "det R is -1"],
        );
        assert_err(
            edit(&|c| c.metric.as_mut().unwrap().k[(1, 0)] = 0.5),
            &["bad.json", "camera of view 2", "K is not upper triangular"],
        );
        assert_err(
            edit(&|c| c.metric.as_mut().unwrap().k *= 2.0),
            &["bad.json", "camera of view 2", "K[2][2] is 2"],
        );
        assert_err(
            edit(&|c| {
                let mut m = c.metric.unwrap();
                m.k[(0, 0)] = -m.k[(0, 0)];
                *c = ViewCamera::metric(m);
            }),
            &["bad.json", "camera of view 2", "positive diagonal"],
        );
        assert_err(
            edit(&|c| c.p[(2, 3)] += 1.0),
            &["bad.json", "camera of view 2", "P is not proportional"],
        );
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        // A consistent camera with a scaled P is written and read back.
        edit(&|c| c.p *= -3.0).unwrap();
        let back = read_reconstruction(&p).unwrap();
        assert!(back.cameras[2].as_ref().unwrap().metric.is_some());
    }

    #[test]
    fn reader_errors_name_file_and_reason() {
        let dir = tempfile::tempdir().unwrap();
        let case = |name: &str, v: serde_json::Value, needles: &[&str]| {
            let p = write(dir.path(), name, &serde_json::to_string_pretty(&v).unwrap());
            let mut all = vec![name];
            all.extend_from_slice(needles);
            assert_err(read_reconstruction(&p), &all);
        };
        let with = |f: &dyn Fn(&mut serde_json::Value)| {
            let mut v = base();
            f(&mut v);
            v
        };
        case(
            "fmt.json",
            with(&|v| v["format"] = json!("other")),
            &["\"format\" is \"other\""],
        );
        case(
            "nofmt.json",
            with(&|v| {
                v.as_object_mut().unwrap().remove("format");
            }),
            &["no \"format\""],
        );
        case(
            "ver.json",
            with(&|v| v["version"] = json!(2)),
            &["unsupported \"version\" 2"],
        );
        case(
            "frame.json",
            with(&|v| v["frame"] = json!("affine")),
            &["unknown \"frame\" \"affine\""],
        );
        case(
            "p.json",
            with(&|v| v["cameras"][0]["P"] = json!([[1, 2, 3, 4], [1, 2, 3, 4]])),
            &["cameras[0] (view 0): P must be 3×4"],
        );
        case(
            "p4.json",
            with(&|v| v["cameras"][0]["P"][1] = json!([1, 2, 3])),
            &["P must be 3×4", "[4, 3, 4]"],
        );
        case(
            "k.json",
            with(&|v| v["cameras"][1]["K"] = json!([[1, 0], [0, 1], [0, 0]])),
            &["cameras[1] (view 2): K must be 3×3"],
        );
        case(
            "r.json",
            with(&|v| v["cameras"][0]["R"] = json!([[1, 0, 0], [0, 1, 0]])),
            &["R must be 3×3"],
        );
        case(
            "t.json",
            with(&|v| v["cameras"][0]["t"] = json!([1, 2])),
            &["t must have 3 numbers, got 2"],
        );
        case(
            "x.json",
            with(&|v| v["points"][0]["X"] = json!([1, 2, 3])),
            &["points[0] (track 0): X must have 4 numbers"],
        );
        case(
            "nan.json",
            with(&|v| v["points"][1]["X"][2] = json!(null)),
            &["points[1] (track 3): X has a non-finite number"],
        );
        case(
            "pnan.json",
            with(&|v| v["cameras"][0]["P"][2][3] = json!(null)),
            &["P has a non-finite number"],
        );
        case(
            "lx.json",
            with(&|v| v["lines"][0]["X"] = json!([[1, 2, 3, 4]])),
            &["lines[0] (line 1): X must be 2×4"],
        );
        case(
            "lrange.json",
            with(&|v| v["line_tracks"] = json!(1)),
            &["line 1 out of range (\"line_tracks\" is 1)"],
        );
        case(
            "lnan.json",
            with(&|v| v["lines"][0]["X"][0][3] = json!(null)),
            &["lines[0] (line 1): X has a non-finite number"],
        );
        case(
            "view.json",
            with(&|v| v["cameras"][1]["view"] = json!(3)),
            &["view 3 out of range (\"views\" is 3)"],
        );
        case(
            "track.json",
            with(&|v| v["points"][1]["track"] = json!(4)),
            &["track 4 out of range (\"tracks\" is 4)"],
        );
        case(
            "dupv.json",
            with(&|v| v["cameras"][1]["view"] = json!(0)),
            &["cameras[1] (view 0): duplicate camera"],
        );
        case(
            "dupt.json",
            with(&|v| v["points"][1]["track"] = json!(0)),
            &["duplicate point for track 0"],
        );
        case(
            "neg.json",
            with(&|v| v["points"][1]["track"] = json!(-1)),
            &["invalid value", "line"],
        );
        case(
            "huge.json",
            with(&|v| v["tracks"] = json!(1u64 << 40)),
            &["huge"],
        );
        // Each count is allowed, their product is not (and is refused before any allocation).
        case(
            "product.json",
            with(&|v| {
                v["views"] = json!(MAX_COUNT);
                v["tracks"] = json!(MAX_COUNT);
            }),
            &[
                "too large",
                "\"views\" (10000001) × \"tracks\" (10000001)",
                "50000000",
            ],
        );
        case(
            "product2.json",
            with(&|v| {
                v["views"] = json!(10_000);
                v["tracks"] = json!(5_001);
            }),
            &["too large", "more than 50000000 entries", "huge memory"],
        );
        case(
            "nokrt.json",
            with(&|v| {
                v["cameras"][0].as_object_mut().unwrap().remove("K");
            }),
            &["K, R and t go together"],
        );
        let strip = |v: &mut serde_json::Value| {
            for key in ["K", "R", "t"] {
                v["cameras"][0].as_object_mut().unwrap().remove(key);
            }
        };
        case(
            "metric.json",
            with(&strip),
            &["frame is metric, but the camera has no K, R, t"],
        );
        // The same without K, R, t is fine in a projective frame.
        let mut v = with(&strip);
        v["frame"] = json!("projective");
        v["cameras"][1].as_object_mut().unwrap().remove("K");
        let p = write(dir.path(), "ok.json", &v.to_string());
        assert_err(
            read_reconstruction(&p),
            &["ok.json", "cameras[1] (view 2): K, R and t go together"],
        );
        v["cameras"][1].as_object_mut().unwrap().remove("R");
        v["cameras"][1].as_object_mut().unwrap().remove("t");
        let p = write(dir.path(), "ok.json", &v.to_string());
        let rec = read_reconstruction(&p).unwrap();
        assert!(rec.cameras.iter().flatten().all(|c| c.metric.is_none()));

        // Syntax and type errors carry the line.
        let p = write(
            dir.path(),
            "syntax.json",
            "{\n  \"format\": \"mvg.reconstruction\",\n  \"version\": 1,\n  oops\n}",
        );
        assert_err(
            read_reconstruction(&p),
            &["syntax.json:4", "not a valid reconstruction file"],
        );
        let mut text = serde_json::to_string_pretty(&base()).unwrap();
        text = text.replacen("\"views\": 3", "\"views\": \"three\"", 1);
        let line = text.lines().position(|l| l.contains("three")).unwrap() + 1;
        let p = write(dir.path(), "type.json", &text);
        assert_err(
            read_reconstruction(&p),
            &[&format!("type.json:{line}"), "invalid type"],
        );
        assert_err(
            read_reconstruction(&dir.path().join("absent.json")),
            &["absent.json"],
        );
        assert_err(
            reconstruction_from_json_str("[]", "mem"),
            &["mem", "no \"format\""],
        );
    }
}
