//! `mvg fundamental | homography | essential | trifocal TRACKS --views …`: one matching tensor
//! from the tracks seen in all the given views.
//!
//! Each command prints one JSON object,
//! `{"format", "views", "tracks", "model", "F" | "H" | "E" | "T", "info"}`: `tracks` lists the
//! 0-based ids of the tracks used, in the order of the correspondences, `info` is the
//! estimate's serialized info (`FundamentalInfo`, …; its `inliers` aligned with `tracks`), and
//! the tensor is nested
//! lists in pixels, unit Frobenius norm, oriented as in docs/conventions.md (`x_jᵀ F x_i = 0`,
//! `x_j ≃ H x_i`, `x̂_jᵀ E x̂_i = 0`, trifocal based in the first view). With `--output` the
//! same text is also written to a file, atomically.

use crate::output::write_all;
use crate::Failure;
use clap::builder::PossibleValuesParser;
use mvg::estimate::fundamental::OptimalMethod;
use mvg::estimate::robust::{GateRules, RobustOptions};
use mvg::estimate::{
    self as est, EssentialMethod, FundamentalMethod, HomographyMethod, RefineOptions,
    TrifocalMethod,
};
use mvg::geom::{Mat3, Vec2};
use mvg::io::{read_tracks, TrackFormat};
use mvg::tensor::Trifocal;
use mvg::{Location, MvgError, Tracks};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// Arguments every estimation command takes.
#[derive(clap::Args)]
pub struct Common {
    /// The track file or folder.
    tracks: PathBuf,
    /// The views to relate, 0-based and comma-separated (I,J; I,J,K for the trifocal tensor).
    #[arg(long)]
    views: String,
    /// Track file format: vgg, viff, matrix, csv or auto.
    #[arg(long, default_value = "auto")]
    format: String,
    /// Image noise σ in px: scales the costs, the covariance and the robust inlier threshold.
    #[arg(long, default_value_t = 1.0)]
    sigma: f64,
    /// Seed of the robust search.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Most hypotheses (minimal samples) the robust search draws.
    #[arg(long, default_value_t = RobustOptions::default().max_trials)]
    max_trials: usize,
    /// Optimal estimator: direct (gold standard) or reduced (Sampson).
    #[arg(long, default_value = "direct", value_parser = ["direct", "reduced"])]
    optimal: String,
    /// Also write the JSON object to this file (all or nothing).
    #[arg(long)]
    output: Option<PathBuf>,
}

/// Arguments of `mvg fundamental`.
#[derive(clap::Args)]
pub struct FundamentalArgs {
    #[command(flatten)]
    common: Common,
    /// Estimator (7point uses the first 7 common tracks).
    #[arg(long, default_value = "8point", value_parser = PossibleValuesParser::new(FundamentalMethod::NAMES))]
    method: String,
    /// Then track F from view I along these views (comma-separated, 0-based): each F_{I,v} by
    /// one differential update of the previous one from the tracks seen in I and v.
    #[arg(long)]
    track: Option<String>,
    /// Robust method: the parallax gate's rules. cheirality drops the matches whose oriented
    /// epipolar constraint puts the world point behind a camera; depth_and_relief (the
    /// default) also those whose depth ratio or position along the epipolar line lies far
    /// outside the scene's; off keeps them.
    #[arg(long, default_value = "depth_and_relief", value_parser = PossibleValuesParser::new(GateRules::NAMES))]
    parallax_gate: String,
    /// Robust method: the same as --parallax-gate off.
    #[arg(long, conflicts_with = "parallax_gate")]
    no_parallax_gate: bool,
}

/// Arguments of `mvg homography`.
#[derive(clap::Args)]
pub struct HomographyArgs {
    #[command(flatten)]
    common: Common,
    /// Estimator.
    #[arg(long, default_value = "dlt", value_parser = PossibleValuesParser::new(HomographyMethod::NAMES))]
    method: String,
}

/// Arguments of `mvg trifocal`.
#[derive(clap::Args)]
pub struct TrifocalArgs {
    #[command(flatten)]
    common: Common,
    /// Estimator.
    #[arg(long, default_value = "linear", value_parser = PossibleValuesParser::new(TrifocalMethod::NAMES))]
    method: String,
}

/// Arguments of `mvg essential`.
#[derive(clap::Args)]
pub struct EssentialArgs {
    #[command(flatten)]
    common: Common,
    /// Known intrinsics shared by both views: fx,fy,cx,cy in px.
    #[arg(long)]
    intrinsics: String,
    /// Estimator (5point uses the first 5 common tracks).
    #[arg(long, default_value = "8point", value_parser = PossibleValuesParser::new(EssentialMethod::NAMES))]
    method: String,
}

/// The correspondences of the tracks seen in every one of `views`.
struct Correspondences {
    views: Vec<usize>,
    tracks: Vec<usize>,
    /// `points[v][k]`: track `tracks[k]` in view `views[v]`.
    points: Vec<Vec<Vec2>>,
    format: TrackFormat,
}

/// Parse `--views` as exactly `count` distinct 0-based view numbers.
fn parse_views(text: &str, count: usize) -> Result<Vec<usize>, Failure> {
    let example = (0..count)
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join(",");
    let views: Vec<usize> = text
        .split(',')
        .map(|s| s.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .ok()
        .filter(|v: &Vec<usize>| v.len() == count)
        .ok_or_else(|| {
            Failure::usage(format!(
                "--views: expected {count} comma-separated 0-based view numbers such as {example}, got {text:?}"
            ))
        })?;
    for (k, v) in views.iter().enumerate() {
        if views[..k].contains(v) {
            return Err(Failure::usage(format!(
                "--views: view {v} is given twice; give {count} different views"
            )));
        }
    }
    Ok(views)
}

/// Read the tracks and gather the correspondences of `views` (checked against the file).
fn gather(common: &Common, count: usize) -> Result<Correspondences, Failure> {
    let views = parse_views(&common.views, count)?;
    let format: TrackFormat = common.format.parse()?;
    let (tracks, format) = read_tracks(&common.tracks, format)?;
    if let Some(&v) = views.iter().find(|&&v| v >= tracks.views()) {
        return Err(Failure::usage(format!(
            "--views: view {v} is out of range: {} has {} views (0 to {})",
            common.tracks.display(),
            tracks.views(),
            tracks.views().saturating_sub(1)
        )));
    }
    Ok(common_tracks(&tracks, views, format))
}

fn common_tracks(tracks: &Tracks, views: Vec<usize>, format: TrackFormat) -> Correspondences {
    let ids: Vec<usize> = (0..tracks.tracks())
        .filter(|&j| views.iter().all(|&v| tracks.get(v, j).is_some()))
        .collect();
    let points = views
        .iter()
        .map(|&v| ids.iter().filter_map(|&j| tracks.get(v, j)).collect())
        .collect();
    Correspondences {
        views,
        tracks: ids,
        points,
        format,
    }
}

impl Correspondences {
    /// Check that there are at least `min` correspondences for `method` (exit 3 otherwise); a
    /// minimal method (`exact`) keeps only the first `min`, with a warning.
    fn fit_to(&mut self, method: &str, min: usize, exact: bool) -> Result<Option<String>, Failure> {
        let n = self.tracks.len();
        let list = self
            .views
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(", ");
        if n < min {
            return Err(MvgError::degenerate(
                format!("only {n} tracks are seen in all of views {list}; the {method} method needs at least {min}"),
                "choose views that share more tracks (nearer views), or a method that needs fewer",
            )
            .into());
        }
        if exact && n > min {
            self.tracks.truncate(min);
            for p in &mut self.points {
                p.truncate(min);
            }
            return Ok(Some(format!(
                "the {method} method uses exactly {min} correspondences: the first {min} of the {n} common tracks were used"
            )));
        }
        Ok(None)
    }
}

/// The options every estimation command shares: the noise σ, the numerical method of the
/// optimal fits and refits (`--optimal`) and the robust search (`--seed`, `--max-trials`).
struct Shared {
    sigma: f64,
    optimal: OptimalMethod,
    search: RobustOptions,
}

impl Shared {
    fn new(common: &Common) -> Result<Self, Failure> {
        if !(common.sigma.is_finite() && common.sigma > 0.0) {
            return Err(Failure::usage(format!(
                "--sigma: the noise level must be finite and > 0, got {}",
                common.sigma
            )));
        }
        if common.max_trials == 0 {
            return Err(Failure::usage("--max-trials: must be at least 1"));
        }
        Ok(Shared {
            sigma: common.sigma,
            optimal: common.optimal.parse()?,
            search: RobustOptions {
                seed: common.seed,
                max_trials: common.max_trials,
                ..RobustOptions::default()
            },
        })
    }

    /// The refit of a robust estimate with `--optimal`.
    fn refine(&self) -> RefineOptions {
        RefineOptions {
            method: self.optimal,
            ..RefineOptions::default()
        }
    }
}

/// The method `name` (one of the command's possible values) with its default options.
fn parse_method<M: std::str::FromStr<Err = MvgError>>(name: &str) -> Result<M, Failure> {
    Ok(name.parse::<M>()?)
}

fn mat3_json(m: &Mat3) -> Value {
    json!((0..3)
        .map(|r| (0..3).map(|c| m[(r, c)]).collect::<Vec<f64>>())
        .collect::<Vec<_>>())
}

fn trifocal_json(t: &Trifocal) -> Value {
    Value::Array(t.slices.iter().map(mat3_json).collect())
}

/// Print (and with `--output` write) the result object.
fn emit(
    common: &Common,
    c: &Correspondences,
    (model, key, tensor): (&str, &str, Value),
    info: &impl serde::Serialize,
    note: Option<String>,
    extra: Option<(&str, Value)>,
) -> Result<(), Failure> {
    let mut info = serde_json::to_value(info).expect("serializable");
    if let (Some(note), Some(Value::Array(warnings))) = (note, info.get_mut("warnings")) {
        warnings.push(Value::String(note));
    }
    let mut out = json!({
        "format": c.format.as_str(),
        "views": c.views,
        "tracks": c.tracks,
        "model": model,
        key: tensor,
        "info": info,
    });
    if let Some((k, v)) = extra {
        out[k] = v;
    }
    let text = serde_json::to_string_pretty(&out).expect("serializable") + "\n";
    if let Some(path) = &common.output {
        write_file(path, &text)?;
    }
    print!("{text}");
    Ok(())
}

/// Write `text` to `path` through the all-or-nothing output helper.
fn write_file(path: &Path, text: &str) -> Result<(), Failure> {
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| Failure::usage(format!("--output: {}: not a file name", path.display())))?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    write_all(
        dir,
        vec![(
            name,
            Box::new(|p: &Path| {
                std::fs::write(p, text).map_err(|e| MvgError::Io {
                    location: Location::file(p.display().to_string()),
                    source: e,
                })
            }),
        )],
    )?;
    Ok(())
}

/// `mvg fundamental`: `F` with `x_jᵀ F x_i = 0` from the tracks seen in views I and J.
pub fn fundamental(a: FundamentalArgs) -> Result<(), Failure> {
    let mut c = gather(&a.common, 2)?;
    let (min, exact) = match a.method.as_str() {
        "7point" => (7, true),
        _ => (8, false),
    };
    let note = c.fit_to(&a.method, min, exact)?;
    let shared = Shared::new(&a.common)?;
    let mut method: FundamentalMethod = parse_method(&a.method)?;
    match &mut method {
        FundamentalMethod::Optimal(o) => o.method = shared.optimal,
        FundamentalMethod::Robust(r) => {
            r.search.search = shared.search.clone();
            r.search.parallax_gate = if a.no_parallax_gate {
                GateRules::Off
            } else {
                a.parallax_gate.parse()?
            };
            r.refine = Some(shared.refine());
        }
        _ => {}
    }
    let e = est::estimate_fundamental(&c.points[0], &c.points[1], shared.sigma, &method)?;
    let tracked = match &a.track {
        Some(list) => Some((
            "tracked",
            track_fundamental(&a.common, list, c.views[0], &e.model, shared.sigma)?,
        )),
        None => None,
    };
    emit(
        &a.common,
        &c,
        ("fundamental", "F", mat3_json(&e.model)),
        &e.info,
        note,
        tracked,
    )
}

/// Differential tracking of `F_{base,v}` along the views of `list` (`--track`).
fn track_fundamental(
    common: &Common,
    list: &str,
    base: usize,
    start: &Mat3,
    sigma: f64,
) -> Result<Value, Failure> {
    let views: Vec<usize> = list
        .split(',')
        .map(|s| s.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            Failure::usage(format!(
                "--track: expected comma-separated 0-based view numbers, got {list:?}"
            ))
        })?;
    let format: TrackFormat = common.format.parse()?;
    let (tracks, format) = read_tracks(&common.tracks, format)?;
    let mut f = *start;
    let mut out = Vec::new();
    for v in views {
        if v >= tracks.views() || v == base {
            return Err(Failure::usage(format!(
                "--track: view {v} must differ from view {base} and be below {}",
                tracks.views()
            )));
        }
        let mut c = common_tracks(&tracks, vec![base, v], format);
        c.fit_to("differential update", 7, false)?;
        let up =
            mvg::estimate::fundamental::fundamental_update(&f, &c.points[0], &c.points[1], sigma)?;
        f = up.f;
        out.push(json!({
            "views": [base, v],
            "correspondences": c.tracks.len(),
            "F": mat3_json(&f),
            "det_residual": up.det_residual,
            "sampson_cost": up.sampson_cost,
        }));
    }
    Ok(Value::Array(out))
}

/// `mvg homography`: `H` with `x_j ≃ H x_i` from the tracks seen in views I and J.
pub fn homography(a: HomographyArgs) -> Result<(), Failure> {
    let mut c = gather(&a.common, 2)?;
    let note = c.fit_to(&a.method, 4, false)?;
    let shared = Shared::new(&a.common)?;
    let mut method: HomographyMethod = parse_method(&a.method)?;
    match &mut method {
        HomographyMethod::Optimal(o) => o.method = shared.optimal,
        HomographyMethod::Robust(r) => {
            r.search = shared.search.clone();
            r.refine = Some(shared.refine());
        }
        HomographyMethod::Dlt => {}
    }
    let e = est::estimate_homography(&c.points[0], &c.points[1], shared.sigma, &method)?;
    emit(
        &a.common,
        &c,
        ("homography", "H", mat3_json(&e.model)),
        &e.info,
        note,
        None,
    )
}

/// `mvg trifocal`: `T` based in view I from the tracks seen in views I, J and K.
pub fn trifocal(a: TrifocalArgs) -> Result<(), Failure> {
    let mut c = gather(&a.common, 3)?;
    let note = c.fit_to(&a.method, 7, false)?;
    let shared = Shared::new(&a.common)?;
    let mut method: TrifocalMethod = parse_method(&a.method)?;
    if let TrifocalMethod::Robust(r) = &mut method {
        r.search = shared.search.clone();
    }
    let e = est::estimate_trifocal(
        &c.points[0],
        &c.points[1],
        &c.points[2],
        shared.sigma,
        &method,
    )?;
    emit(
        &a.common,
        &c,
        ("trifocal", "T", trifocal_json(&e.model)),
        &e.info,
        note,
        None,
    )
}

/// Parse `--intrinsics fx,fy,cx,cy` into `K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`.
fn parse_intrinsics(text: &str) -> Result<Mat3, Failure> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .ok()
        .filter(|v: &Vec<f64>| v.len() == 4 && v.iter().all(|x| x.is_finite()))
        .ok_or_else(|| {
            Failure::usage(format!(
                "--intrinsics: expected four finite numbers fx,fy,cx,cy (px), got {text:?}"
            ))
        })?;
    if v[0] <= 0.0 || v[1] <= 0.0 {
        return Err(Failure::usage(format!(
            "--intrinsics: the focal lengths fx, fy must be > 0, got {}, {}",
            v[0], v[1]
        )));
    }
    Ok(Mat3::new(v[0], 0.0, v[2], 0.0, v[1], v[3], 0.0, 0.0, 1.0))
}

/// `mvg essential`: `E = [t]× R` of two views with known, shared intrinsics.
pub fn essential(a: EssentialArgs) -> Result<(), Failure> {
    let k = parse_intrinsics(&a.intrinsics)?;
    let mut c = gather(&a.common, 2)?;
    let (min, exact) = match a.method.as_str() {
        "5point" => (5, true),
        "8point" => (8, false),
        _ => (6, false),
    };
    let note = c.fit_to(&a.method, min, exact)?;
    let shared = Shared::new(&a.common)?;
    let mut method: EssentialMethod = parse_method(&a.method)?;
    match &mut method {
        EssentialMethod::Optimal(o) => {
            o.refine.method = shared.optimal;
            o.start = shared.search.clone();
        }
        EssentialMethod::Robust(r) => {
            r.search = shared.search.clone();
            r.refine = Some(shared.refine());
        }
        _ => {}
    }
    let e = est::estimate_essential(&c.points[0], &c.points[1], &k, &k, shared.sigma, &method)?;
    emit(
        &a.common,
        &c,
        ("essential", "E", mat3_json(&e.model)),
        &e.info,
        note,
        None,
    )
}
