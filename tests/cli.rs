//! The `mvg` command line: commands, outputs, exit statuses and error messages.

use assert_cmd::Command;
use serde_json::Value;

fn mvg() -> Command {
    Command::cargo_bin("mvg").expect("the mvg binary is built with these tests")
}

fn stdout_json(out: &std::process::Output) -> Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

#[test]
fn help_and_version() {
    let out = mvg().arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for cmd in ["demo", "synth", "eval", "info"] {
        assert!(text.contains(cmd), "--help lacks {cmd}: {text}");
    }
    let out = mvg().arg("--version").output().unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains(env!("CARGO_PKG_VERSION")));
}

#[test]
fn synth_then_eval_reports_the_noise_level() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("scene");
    mvg()
        .args([
            "synth", "circular", "--views", "8", "--points", "40", "--noise", "0.5", "--seed",
            "11", "--output",
        ])
        .arg(&out_dir)
        .assert()
        .success();
    let tracks = out_dir.join("tracks.csv");
    let truth = out_dir.join("truth.json");
    assert!(tracks.is_file() && truth.is_file());
    let out = mvg()
        .arg("eval")
        .arg(&truth)
        .arg("--tracks")
        .arg(&tracks)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = stdout_json(&out);
    assert_eq!(v["observations"], 320);
    let cost = v["normalized_cost_px"].as_f64().unwrap();
    assert!(
        (cost / 0.5 - 1.0).abs() < 0.15,
        "normalized cost {cost} for σ = 0.5"
    );
    let rms = v["rms_point_px"].as_f64().unwrap();
    assert!((rms / cost - 2f64.sqrt()).abs() < 1e-9);
    // Against itself as truth the 3D error vanishes.
    let out = mvg()
        .arg("eval")
        .arg(&truth)
        .arg("--tracks")
        .arg(&tracks)
        .arg("--truth")
        .arg(&truth)
        .output()
        .unwrap();
    let v = stdout_json(&out);
    assert!(v["truth"]["error_3d_percent"].as_f64().unwrap() < 1e-9);
    assert_eq!(v["truth"]["aligned_by"], "similarity");
    // Same seed, same scene; other seed, other scene.
    let again = dir.path().join("again");
    mvg()
        .args([
            "synth", "circular", "--views", "8", "--points", "40", "--noise", "0.5", "--seed",
            "11", "--output",
        ])
        .arg(&again)
        .assert()
        .success();
    assert_eq!(
        std::fs::read(&tracks).unwrap(),
        std::fs::read(again.join("tracks.csv")).unwrap()
    );
}

#[test]
fn every_protocol_synthesizes() {
    let dir = tempfile::tempdir().unwrap();
    for p in [
        "lateral",
        "toward",
        "circular",
        "arc",
        "cone",
        "plane",
        "critical",
        "pose",
        "calibrated",
    ] {
        let d = dir.path().join(p);
        let out = mvg()
            .args(["synth", p, "--seed", "3", "--output"])
            .arg(&d)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{p}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let out = mvg()
            .arg("eval")
            .arg(d.join("truth.json"))
            .arg("--tracks")
            .arg(d.join("tracks.csv"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{p}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        // The truth scores at the noise level the scene was drawn with, and eval agrees with
        // the figures synth stored.
        let v = stdout_json(&out);
        let truth: Value =
            serde_json::from_slice(&std::fs::read(d.join("truth.json")).unwrap()).unwrap();
        let cost = v["normalized_cost_px"].as_f64().unwrap();
        assert!(
            (cost - truth["stats"]["normalized_cost_px"].as_f64().unwrap()).abs() < 1e-9,
            "{p}"
        );
        // With the true cameras and points the normalized cost is the RMS of 2N noise draws:
        // cost/σ has a standard deviation of about 1/(2√N), bounded here at six of them.
        let sigma = truth["stats"]["noise_sigma_px"].as_f64().unwrap();
        let n = v["observations"].as_u64().unwrap() as f64;
        assert!(
            (cost / sigma - 1.0).abs() < 3.0 / n.sqrt(),
            "{p}: cost {cost}, σ {sigma}, {n} observations"
        );
    }
}

#[test]
fn demo_runs_and_writes_on_request() {
    let out = mvg().arg("demo").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("normalized_cost_px") && text.contains("ml_floor_px"),
        "{text}"
    );
    let dir = tempfile::tempdir().unwrap();
    mvg()
        .args(["demo", "--seed", "5", "--output"])
        .arg(dir.path())
        .assert()
        .success();
    for f in ["tracks.csv", "truth.json", "reconstruction.json"] {
        assert!(dir.path().join(f).is_file(), "{f}");
    }
    // The written reconstruction scores as the demo said it would.
    let out = mvg()
        .arg("eval")
        .arg(dir.path().join("reconstruction.json"))
        .arg("--tracks")
        .arg(dir.path().join("tracks.csv"))
        .arg("--truth")
        .arg(dir.path().join("truth.json"))
        .output()
        .unwrap();
    let v = stdout_json(&out);
    assert!(v["normalized_cost_px"].as_f64().unwrap() < 0.6);
    assert!(v["truth"]["error_3d_percent"].as_f64().unwrap() < 1.0);
}

#[test]
fn info_reads_the_real_datasets() {
    for (set, views, tracks, obs) in [
        ("house", 10, 672, 2846),
        ("dinosaur/points.txt", 36, 4983, 16432),
        ("dinosaur_trimmed/rotdino.M_inliers.txt", 36, 319, 2651),
    ] {
        let Some(path) = mvg_suite::dataset(set) else {
            return;
        };
        let out = mvg().arg("info").arg(path).output().unwrap();
        assert!(
            out.status.success(),
            "{set}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v = stdout_json(&out);
        assert_eq!(
            (
                v["views"].as_u64(),
                v["tracks"].as_u64(),
                v["observations"].as_u64()
            ),
            (Some(views), Some(tracks), Some(obs)),
            "{set}"
        );
    }
}

#[test]
fn bad_input_exits_2_naming_file_line_and_reason() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nothing.csv");
    let out = mvg()
        .arg("info")
        .arg(&missing)
        .arg("--format")
        .arg("csv")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("nothing.csv"));

    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "view,track,x,y\n0,0,1.0,2.0\n0,1,nan,2.0\n").unwrap();
    let out = mvg().arg("info").arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.csv:3"), "{err}");

    let out = mvg()
        .args(["synth", "nope", "--output"])
        .arg(dir.path().join("o"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown protocol"));

    let out = mvg().args(["--threads", "0", "demo"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = mvg().args(["synth"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "clap usage errors exit 2");
}

#[test]
fn failures_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("scene");
    let out = mvg()
        .args(["synth", "circular", "--views", "1", "--output"])
        .arg(&d)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!d.exists(), "a failed run leaves no folder behind");

    // The second file cannot be written (a folder is in the way): the first must not be
    // replaced either, and no staging file may remain.
    let d = dir.path().join("busy");
    std::fs::create_dir_all(d.join("truth.json").join("x")).unwrap();
    std::fs::write(d.join("tracks.csv"), "old").unwrap();
    let out = mvg()
        .args(["synth", "circular", "--output"])
        .arg(&d)
        .output()
        .unwrap();
    assert_ne!(out.status.code(), Some(0));
    assert_eq!(
        std::fs::read_to_string(d.join("tracks.csv")).unwrap(),
        "old"
    );
    let names: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 2, "only the old entries remain: {names:?}");
}

#[test]
fn degenerate_data_exit_3() {
    // A reconstruction with no points: nothing to score.
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s");
    mvg()
        .args([
            "synth", "lateral", "--views", "3", "--points", "10", "--output",
        ])
        .arg(&scene)
        .assert()
        .success();
    let truth: Value =
        serde_json::from_slice(&std::fs::read(scene.join("truth.json")).unwrap()).unwrap();
    let mut empty = truth.clone();
    empty["points"] = Value::Array(vec![]);
    let empty_path = dir.path().join("empty.json");
    std::fs::write(&empty_path, serde_json::to_vec(&empty).unwrap()).unwrap();
    let out = mvg()
        .arg("eval")
        .arg(&empty_path)
        .arg("--tracks")
        .arg(scene.join("tracks.csv"))
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("degenerate"));
}

#[test]
fn synth_with_outliers_and_missing_data() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("s");
    mvg()
        .args([
            "synth",
            "arc",
            "--views",
            "10",
            "--points",
            "50",
            "--outliers",
            "0.1",
            "--track-length",
            "4",
            "--output",
        ])
        .arg(&d)
        .assert()
        .success();
    let out = mvg()
        .arg("info")
        .arg(d.join("tracks.csv"))
        .output()
        .unwrap();
    let v = stdout_json(&out);
    let hist: Vec<u64> = v["track_length_histogram"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect();
    assert_eq!(
        hist[0] + hist[1],
        0,
        "every track in at least 2 views: {hist:?}"
    );
    assert!(v["missing_fraction"].as_f64().unwrap() > 0.3);
    let truth: Value =
        serde_json::from_slice(&std::fs::read(d.join("truth.json")).unwrap()).unwrap();
    let obs = v["observations"].as_u64().unwrap() as f64;
    let n_out = truth["stats"]["outliers"].as_array().unwrap().len() as f64;
    assert!((n_out - (0.1 * obs).round()).abs() < 0.5);
    let out = mvg()
        .args([
            "synth",
            "arc",
            "--missing",
            "0.2",
            "--track-length",
            "3",
            "--output",
        ])
        .arg(dir.path().join("x"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let one = mvg()
        .args(["--threads", "1", "demo", "--seed", "7"])
        .output()
        .unwrap();
    let two = mvg()
        .args(["--threads", "2", "demo", "--seed", "7"])
        .output()
        .unwrap();
    assert!(one.status.success() && two.status.success());
    assert_eq!(one.stdout, two.stdout);
}

// ---------------------------------------------------------------------------------------------
// Estimation of matching tensors: `mvg fundamental | homography | essential | trifocal`.

/// A seeded synthetic scene written by `mvg synth` into `dir/name`.
fn synth_scene(dir: &std::path::Path, name: &str, args: &[&str]) -> std::path::PathBuf {
    let d = dir.join(name);
    let out = mvg()
        .arg("synth")
        .args(args)
        .arg("--output")
        .arg(&d)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    d
}

/// The true cameras of a scene's truth.json.
fn truth_cameras(scene: &std::path::Path) -> Vec<mvg::geom::Mat34> {
    let truth: Value =
        serde_json::from_slice(&std::fs::read(scene.join("truth.json")).unwrap()).unwrap();
    truth["cameras"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let rows: Vec<f64> = c["P"]
                .as_array()
                .unwrap()
                .iter()
                .flat_map(|r| r.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()))
                .collect();
            mvg::geom::Mat34::from_row_slice(&rows)
        })
        .collect()
}

/// The numbers of a JSON value of nested lists, flattened in order, with its shape.
fn nested(v: &Value) -> (Vec<usize>, Vec<f64>) {
    match v {
        Value::Array(items) => {
            let parts: Vec<_> = items.iter().map(nested).collect();
            let mut shape = vec![items.len()];
            if let Some((s, _)) = parts.first() {
                assert!(parts.iter().all(|(t, _)| t == s), "ragged array");
                shape.extend(s);
            }
            (shape, parts.into_iter().flat_map(|(_, d)| d).collect())
        }
        v => (vec![], vec![v.as_f64().expect("a number")]),
    }
}

/// Sign- and scale-free distance between two tensors given as flat entries.
fn projective_distance(a: &[f64], b: &[f64]) -> f64 {
    let na = a.iter().map(|v| v * v).sum::<f64>().sqrt();
    let nb = b.iter().map(|v| v * v).sum::<f64>().sqrt();
    let d = |s: f64| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x / na - s * y / nb).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    d(1.0).min(d(-1.0))
}

fn run_json(args: &[&std::ffi::OsStr]) -> Value {
    let out = mvg().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{:?}: {}",
        args,
        String::from_utf8_lossy(&out.stderr)
    );
    stdout_json(&out)
}

#[test]
fn fundamental_and_trifocal_recover_the_true_tensors() {
    let dir = tempfile::tempdir().unwrap();
    let s = synth_scene(
        dir.path(),
        "s",
        &[
            "circular", "--views", "4", "--points", "40", "--noise", "0", "--seed", "5",
        ],
    );
    let tracks = s.join("tracks.csv");
    let cams = truth_cameras(&s);
    // `mvg fundamental TRACKS --views 1,3 --method METHOD MORE…`.
    let fundamental = |method: &str, more: &[&str]| -> Vec<std::ffi::OsString> {
        let mut args = vec!["fundamental".into(), tracks.clone().into_os_string()];
        args.extend(["--views", "1,3", "--method", method].map(Into::into));
        args.extend(more.iter().map(Into::into));
        args
    };
    fn as_args(v: &[std::ffi::OsString]) -> Vec<&std::ffi::OsStr> {
        v.iter().map(|a| a.as_os_str()).collect()
    }
    let mut robust = Value::Null;
    for method in ["8point", "optimal", "robust"] {
        let v = run_json(&as_args(&fundamental(method, &[])));
        assert_eq!(v["model"], "fundamental");
        assert_eq!(v["views"], serde_json::json!([1, 3]));
        assert_eq!(v["tracks"].as_array().unwrap().len(), 40);
        assert_eq!(v["info"]["method"], method);
        let (shape, f) = nested(&v["F"]);
        assert_eq!(shape, [3, 3]);
        let truth = mvg::tensor::fundamental_from_cameras(&cams[1], &cams[3]);
        let t: Vec<f64> = (0..9).map(|k| truth[(k / 3, k % 3)]).collect();
        assert!(projective_distance(&f, &t) < 1e-7, "{method}");
        // Every method but the linear one reports the covariance of its estimate.
        assert_eq!(
            v["info"]["covariance"].is_null(),
            method == "8point",
            "{method}"
        );
        robust = v;
    }
    // The robust call on outlier-free data: every match is kept and nothing is gated.
    assert_eq!(robust["info"]["inliers"].as_array().unwrap().len(), 40);
    assert_eq!(robust["info"]["inlier_count"], 40);
    assert_eq!(robust["info"]["degeneracy"]["parallax_gated"], 0);
    assert_eq!(robust["info"]["degeneracy"]["relief_gated"], 0);
    // The gate can be switched off, and the hypotheses drawn stay within --max-trials.
    let off = run_json(&as_args(&fundamental(
        "robust",
        &["--no-parallax-gate", "--max-trials", "30"],
    )));
    assert_eq!(off["info"]["degeneracy"]["parallax_gated"], 0);
    let trials = off["info"]["search"]["trials"].as_u64().unwrap();
    assert!((1..=30).contains(&trials), "{trials}");
    // The gate's rules by name; an unknown name is a usage error.
    let cheirality = run_json(&as_args(&fundamental(
        "robust",
        &["--parallax-gate", "cheirality"],
    )));
    assert_eq!(cheirality["info"]["degeneracy"]["parallax_gated"], 0);
    let out = mvg()
        .args(fundamental("robust", &["--parallax-gate", "relief"]))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let v = run_json(&[
        "fundamental".as_ref(),
        tracks.as_os_str(),
        "--views".as_ref(),
        "0,1".as_ref(),
        "--method".as_ref(),
        "7point".as_ref(),
    ]);
    assert_eq!(v["tracks"], serde_json::json!([0, 1, 2, 3, 4, 5, 6]));
    let roots = v["info"]["roots"].as_array().unwrap();
    assert!(roots.len() == 1 || roots.len() == 3);
    assert!(v["info"]["warnings"][0]
        .as_str()
        .unwrap()
        .contains("first 7"));
    for method in ["linear", "algebraic", "optimal"] {
        let v = run_json(&[
            "trifocal".as_ref(),
            tracks.as_os_str(),
            "--views".as_ref(),
            "2,0,3".as_ref(),
            "--method".as_ref(),
            method.as_ref(),
        ]);
        assert_eq!(v["model"], "trifocal");
        let (shape, t) = nested(&v["T"]);
        assert_eq!(shape, [3, 3, 3]);
        let truth = mvg::tensor::trifocal_from_cameras(&cams[2], &cams[0], &cams[3]).to_array();
        assert!(projective_distance(&t, &truth) < 1e-7, "{method}");
        assert_eq!(nested(&v["info"]["cameras"]).0, [3, 3, 4]);
    }
}

#[test]
fn homography_and_essential_recover_plane_and_pose() {
    let dir = tempfile::tempdir().unwrap();
    let p = synth_scene(dir.path(), "p", &["plane", "--noise", "0", "--seed", "2"]);
    let (tracks, _) =
        mvg::io::read_tracks(&p.join("tracks.csv"), mvg::io::TrackFormat::Csv).unwrap();
    for method in ["dlt", "optimal", "robust"] {
        let csv = p.join("tracks.csv");
        let v = run_json(&[
            "homography".as_ref(),
            csv.as_os_str(),
            "--views".as_ref(),
            "0,2".as_ref(),
            "--method".as_ref(),
            method.as_ref(),
        ]);
        assert_eq!(v["model"], "homography");
        let (shape, h) = nested(&v["H"]);
        assert_eq!(shape, [3, 3]);
        let h = mvg::geom::Mat3::from_row_slice(&h);
        // On the plane, H carries every point of view 0 onto its match in view 2.
        for (j, id) in v["tracks"].as_array().unwrap().iter().enumerate() {
            let id = id.as_u64().unwrap() as usize;
            assert_eq!(id, j);
            let (a, b) = (tracks.get(0, id).unwrap(), tracks.get(2, id).unwrap());
            let y = h * nalgebra::Vector3::new(a.x, a.y, 1.0);
            assert!(
                ((y.x / y.z - b.x).powi(2) + (y.y / y.z - b.y).powi(2)).sqrt() < 1e-6,
                "{method}"
            );
        }
    }
    let c = synth_scene(
        dir.path(),
        "c",
        &["circular", "--views", "3", "--noise", "0", "--seed", "4"],
    );
    let truth: Value =
        serde_json::from_slice(&std::fs::read(c.join("truth.json")).unwrap()).unwrap();
    let m3 = |v: &Value| mvg::geom::Mat3::from_row_slice(&nested(v).1);
    let k = m3(&truth["cameras"][0]["K"]);
    assert_eq!(k, m3(&truth["cameras"][1]["K"]), "shared intrinsics");
    let intrinsics = format!("{},{},{},{}", k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)]);
    let r_true = m3(&truth["cameras"][1]["R"]) * m3(&truth["cameras"][0]["R"]).transpose();
    let csv = c.join("tracks.csv");
    let essential = |method: &str| {
        run_json(&[
            "essential".as_ref(),
            csv.as_os_str(),
            "--views".as_ref(),
            "0,1".as_ref(),
            "--intrinsics".as_ref(),
            intrinsics.as_ref(),
            "--method".as_ref(),
            method.as_ref(),
        ])
    };
    for method in ["8point", "optimal", "robust"] {
        let v = essential(method);
        assert_eq!(v["model"], "essential");
        assert_eq!(nested(&v["E"]).0, [3, 3]);
        let r = m3(&v["info"]["R"]);
        assert!(
            (r - r_true).norm() < 1e-6,
            "{method}: R off by {}",
            (r - r_true).norm()
        );
        assert_eq!(nested(&v["info"]["t"]).0, [3]);
    }
    // The minimal solver uses the first five matches.
    let v = essential("5point");
    assert_eq!(v["model"], "essential");
    assert_eq!(nested(&v["E"]).0, [3, 3]);
    assert_eq!(v["tracks"].as_array().unwrap().len(), 5);
}

#[test]
fn estimation_output_file_equals_stdout_and_failures_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let s = synth_scene(
        dir.path(),
        "s",
        &["lateral", "--views", "3", "--points", "30", "--seed", "8"],
    );
    let out_file = dir.path().join("new").join("f.json");
    let out = mvg()
        .arg("fundamental")
        .arg(s.join("tracks.csv"))
        .args([
            "--views", "0,2", "--method", "robust", "--sigma", "0.5", "--seed", "3", "--output",
        ])
        .arg(&out_file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let written: Value = serde_json::from_slice(&std::fs::read(&out_file).unwrap()).unwrap();
    assert_eq!(written, stdout_json(&out));
    assert_eq!(std::fs::read(&out_file).unwrap(), out.stdout);
    // Planar data are degenerate for F: exit 3, and no file appears.
    let p = synth_scene(dir.path(), "p", &["plane", "--noise", "0", "--seed", "1"]);
    let failed = dir.path().join("failed.json");
    let out = mvg()
        .arg("fundamental")
        .arg(p.join("tracks.csv"))
        .args(["--views", "0,1", "--output"])
        .arg(&failed)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("degenerate") && err.contains("plane"), "{err}");
    assert!(out.stdout.is_empty() && !failed.exists());
}

#[test]
fn estimation_argument_errors_exit_2_and_too_few_tracks_exit_3() {
    let help = mvg().arg("--help").output().unwrap();
    let text = String::from_utf8_lossy(&help.stdout);
    for cmd in ["fundamental", "homography", "essential", "trifocal"] {
        assert!(text.contains(cmd), "--help lacks {cmd}: {text}");
    }
    let dir = tempfile::tempdir().unwrap();
    let s = synth_scene(
        dir.path(),
        "s",
        &["circular", "--views", "3", "--points", "20", "--seed", "1"],
    );
    let tracks = s.join("tracks.csv");
    for (cmd, views, extra, needle) in [
        ("fundamental", "0,3", vec![], "view 3 is out of range"),
        ("fundamental", "0;1", vec![], "--views"),
        ("fundamental", "0,1,2", vec![], "--views"),
        ("homography", "1,1", vec![], "twice"),
        ("trifocal", "0,1", vec![], "--views"),
        (
            "essential",
            "0,1",
            vec!["--intrinsics", "800,800,320"],
            "--intrinsics",
        ),
        (
            "essential",
            "0,1",
            vec!["--intrinsics", "-1,800,320,240"],
            "--intrinsics",
        ),
        ("fundamental", "0,1", vec!["--sigma", "0"], "--sigma"),
        ("fundamental", "0,1", vec!["--method", "9point"], "9point"),
        (
            "homography",
            "0,1",
            vec!["--max-trials", "0"],
            "--max-trials",
        ),
        ("trifocal", "0,1,2", vec!["--optimal", "best"], "optimal"),
    ] {
        let out = mvg()
            .arg(cmd)
            .arg(&tracks)
            .args(["--views", views])
            .args(&extra)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd} {views} {extra:?}: {err}");
        assert!(err.contains(needle), "{cmd} {views} {extra:?}: {err}");
        assert!(out.stdout.is_empty());
    }
    // Views 0 and 1 share only 6 tracks: too few for the 8-point method, enough for a
    // homography.
    let few = dir.path().join("few.csv");
    let mut text = String::from("view,track,x,y\n");
    for j in 0..10 {
        text += &format!("0,{j},{},{}\n", 10.0 * j as f64, (j * j) as f64);
        if j % 10 < 6 {
            text += &format!("1,{j},{},{}\n", 10.0 * j as f64 + 3.0, (j * j) as f64 + 1.0);
        }
    }
    std::fs::write(&few, text).unwrap();
    let out = mvg()
        .arg("fundamental")
        .arg(&few)
        .args(["--views", "0,1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("only 6 tracks") && err.contains("at least 8") && err.contains("choose views"),
        "{err}"
    );
    let out = mvg()
        .arg("fundamental")
        .arg(&few)
        .args(["--views", "0,1", "--method", "7point"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    let out = mvg()
        .arg("homography")
        .arg(&few)
        .args(["--views", "0,1"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(stdout_json(&out)["tracks"].as_array().unwrap().len(), 6);
}

#[test]
fn fundamental_tracking_follows_the_sequence() {
    let dir = tempfile::tempdir().unwrap();
    let s = synth_scene(
        dir.path(),
        "s",
        &[
            "circular", "--views", "36", "--points", "60", "--noise", "0.3", "--seed", "9",
        ],
    );
    let tracks = s.join("tracks.csv");
    let fit = |views: &str, extra: &[&str]| {
        let mut args: Vec<&std::ffi::OsStr> = vec![
            "fundamental".as_ref(),
            tracks.as_os_str(),
            "--views".as_ref(),
            views.as_ref(),
            "--method".as_ref(),
            "optimal".as_ref(),
            "--sigma".as_ref(),
            "0.3".as_ref(),
        ];
        args.extend(extra.iter().map(|a| std::ffi::OsStr::new(*a)));
        run_json(&args)
    };
    let v = fit("0,1", &["--track", "2,3,4"]);
    let tracked = v["tracked"].as_array().unwrap();
    assert_eq!(tracked.len(), 3);
    for (k, view) in [2usize, 3, 4].iter().enumerate() {
        assert_eq!(tracked[k]["views"], serde_json::json!([0, view]));
        let optimal = fit(&format!("0,{view}"), &[]);
        let best = optimal["info"]["cost"].as_f64().unwrap();
        let got = tracked[k]["sampson_cost"].as_f64().unwrap();
        assert!(
            got <= 1.5 * best + 5.0,
            "view {view}: tracked χ² {got} vs optimal {best}"
        );
        assert!(tracked[k]["det_residual"].as_f64().unwrap() < 1e-3);
    }
    let out = mvg()
        .args([
            "fundamental".as_ref(),
            tracks.as_os_str(),
            "--views".as_ref(),
            "0,1".as_ref(),
            "--track".as_ref(),
            "0".as_ref(),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn reconstruct_projective_factorizes_complete_tracks_and_eval_scores_it() {
    let dir = tempfile::tempdir().unwrap();
    let s = synth_scene(
        dir.path(),
        "s",
        &[
            "circular", "--views", "6", "--points", "40", "--noise", "0.5", "--seed", "2",
        ],
    );
    let tracks = s.join("tracks.csv");
    let rec = dir.path().join("rec.json");
    let out = mvg()
        .arg("reconstruct")
        .arg(&tracks)
        .args(["--frame", "projective", "--iterations", "5", "--output"])
        .arg(&rec)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("projective factorization"), "{text}");
    let v = run_json(&[
        "eval".as_ref(),
        rec.as_os_str(),
        "--tracks".as_ref(),
        tracks.as_os_str(),
        "--truth".as_ref(),
        s.join("truth.json").as_os_str(),
    ]);
    assert_eq!(v["frame"], "projective");
    assert_eq!(v["observations"], 240);
    // 0.5 px noise: the fit's per-coordinate residual sits below the noise.
    let cost = v["normalized_cost_px"].as_f64().unwrap();
    assert!(cost > 0.2 && cost < 0.6, "{cost}");
    assert!(
        v["truth"]["error_3d_percent"].as_f64().unwrap() < 1.0,
        "{v}"
    );
}

#[test]
fn reconstruct_refuses_incomplete_tracks_and_unavailable_frames() {
    let dir = tempfile::tempdir().unwrap();
    let s = synth_scene(
        dir.path(),
        "s",
        &[
            "circular", "--views", "5", "--points", "30", "--noise", "0.5", "--seed", "4",
        ],
    );
    // Drop two observations: tracks 3 and 7 become incomplete.
    let csv = std::fs::read_to_string(s.join("tracks.csv")).unwrap();
    let kept: Vec<&str> = csv
        .lines()
        .filter(|l| *l != csv.lines().nth(1 + 3).unwrap() && !l.starts_with("2,7,"))
        .collect();
    let partial = dir.path().join("partial.csv");
    std::fs::write(&partial, kept.join("\n") + "\n").unwrap();
    let rec = dir.path().join("rec.json");
    let out = mvg()
        .arg("reconstruct")
        .arg(&partial)
        .args(["--frame", "projective", "--output"])
        .arg(&rec)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--complete-only") && err.contains("2 of 30"),
        "{err}"
    );
    assert!(!rec.exists(), "nothing is written on failure");
    let out = mvg()
        .arg("reconstruct")
        .arg(&partial)
        .args(["--frame", "projective", "--complete-only", "--output"])
        .arg(&rec)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&std::fs::read(&rec).unwrap()).unwrap();
    let tracks: Vec<u64> = v["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["track"].as_u64().unwrap())
        .collect();
    assert_eq!(tracks.len(), 28);
    assert!(!tracks.contains(&3) && !tracks.contains(&7));
    let out = mvg().arg("reconstruct").arg(&partial).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--frame projective"));
}

/// A homogeneous 4-vector from a JSON list.
fn vec4(v: &Value) -> mvg::geom::Vec4 {
    let x: Vec<f64> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_f64().unwrap())
        .collect();
    mvg::geom::Vec4::new(x[0], x[1], x[2], x[3])
}

#[test]
fn reconstruct_with_lines_on_the_house() {
    let Some(house) = mvg_suite::dataset("house") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.json");
    let out = mvg()
        .arg("reconstruct")
        .arg(&house)
        .args(["--frame", "projective", "--views", "0-4", "--complete-only"])
        .args(["--iterations", "1", "--lines"])
        .arg(&house)
        .arg("--output")
        .arg(&rec)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("5 of 10 views") && text.contains("line tracks"),
        "{text}"
    );
    let v: Value = serde_json::from_slice(&std::fs::read(&rec).unwrap()).unwrap();
    assert_eq!(
        (v["views"].as_u64(), v["line_tracks"].as_u64()),
        (Some(10), Some(30))
    );
    let cams: Vec<(usize, mvg::geom::Mat34)> = v["cameras"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let (_, p) = nested(&c["P"]);
            (
                c["view"].as_u64().unwrap() as usize,
                mvg::geom::Mat34::from_row_slice(&p),
            )
        })
        .collect();
    assert_eq!(
        cams.iter().map(|c| c.0).collect::<Vec<_>>(),
        vec![0, 1, 2, 3, 4]
    );
    // Every line seen in views 0-4 is reconstructed; each projects onto its measured
    // segments: the mean distance of the segment ends from the projected line, computed here
    // from the file, is sub-pixel (a wrong sign or scale gives tens of pixels).
    let segments = mvg::io::read_vgg_lines(&house).unwrap();
    let complete = segments.complete_lines(&[0, 1, 2, 3, 4]);
    let lines = v["lines"].as_array().unwrap();
    assert_eq!(lines.len(), complete.len());
    assert_eq!(complete.len(), 26);
    let (mut sum, mut count) = (0.0, 0);
    for entry in lines {
        let l = entry["line"].as_u64().unwrap() as usize;
        assert!(
            complete.contains(&l),
            "line {l} is not seen in every used view"
        );
        let (a, b) = (vec4(&entry["X"][0]), vec4(&entry["X"][1]));
        for (i, p) in &cams {
            let image = (p * a).cross(&(p * b));
            let s = image.x.hypot(image.y);
            for e in segments.segment(*i, l).unwrap() {
                sum += (image.x * e.x + image.y * e.y + image.z).abs() / s;
                count += 1;
            }
        }
    }
    let mean = sum / count as f64;
    assert!(mean < 1.0, "mean line error {mean} px");
    let stated = v["stats"]["line_error_px"].as_f64().unwrap();
    assert!(
        (stated - mean).abs() < 1e-6 * mean.max(1.0),
        "{stated} vs {mean}"
    );
    // The house has a few mismatched corners (largest error about 12 px): the mean is robust.
    assert!(
        v["stats"]["mean_error_px"].as_f64().unwrap() < 1.0,
        "{}",
        v["stats"]
    );
    assert_eq!(v["stats"]["views_used"], serde_json::json!([0, 1, 2, 3, 4]));
}

#[test]
fn reconstruct_views_and_lines_errors() {
    let Some(house) = mvg_suite::dataset("house") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec.json");
    let run = |args: &[&str], lines: Option<&std::path::Path>| {
        let mut c = mvg();
        c.arg("reconstruct")
            .arg(&house)
            .args(["--frame", "projective"]);
        c.args(args);
        if let Some(l) = lines {
            c.arg("--lines").arg(l);
        }
        let out = c.arg("--output").arg(&rec).output().unwrap();
        assert!(!rec.exists(), "nothing is written on failure");
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).to_string(),
        )
    };
    let (code, err) = run(&["--views", "3"], None);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("at least two views"), "{err}");
    let (code, err) = run(&["--views", "8-11"], None);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("view 10 out of range"), "{err}");
    let (code, err) = run(&["--views", "1,x"], None);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("\"x\" is not a view number"), "{err}");
    // A failure inside the factorization of a selection says how its views are numbered
    // (views 0 and 9 share only 7 complete tracks, too few for the 8-point F).
    let (code, err) = run(&["--views", "0,9", "--complete-only"], None);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("got 7") && err.contains("in the order of --views") && err.contains("[0, 9]"),
        "{err}"
    );
    // Incomplete point tracks in the chosen views: exit 3 with the way out.
    let (code, err) = run(&["--views", "0-4"], None);
    assert_eq!(code, Some(3), "{err}");
    assert!(
        err.contains("of views 0-4") && err.contains("--complete-only"),
        "{err}"
    );
    // Points complete in views 0-4 but some line tracks not: exit 3 for the lines.
    let corners = mvg::io::read_vgg(&house).unwrap();
    let keep: Vec<usize> = (0..corners.tracks())
        .filter(|&j| (0..5).all(|i| corners.get(i, j).is_some()))
        .collect();
    let mut complete = mvg::Tracks::new(10, keep.len());
    for (k, &j) in keep.iter().enumerate() {
        for i in 0..10 {
            if let Some(p) = corners.get(i, j) {
                complete.set(i, k, p);
            }
        }
    }
    let csv = dir.path().join("complete.csv");
    mvg::io::write_tracks_csv(&csv, &complete).unwrap();
    let out = mvg()
        .arg("reconstruct")
        .arg(&csv)
        .args(["--frame", "projective", "--views", "0-4", "--lines"])
        .arg(&house)
        .arg("--output")
        .arg(&rec)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("4 of 30 line tracks are not seen") && err.contains("--complete-only"),
        "{err}"
    );
    assert!(!rec.exists());
    // A folder without line matches: exit 2 naming it.
    let empty = dir.path().join("nolines");
    std::fs::create_dir(&empty).unwrap();
    let (code, err) = run(&["--views", "0-4", "--complete-only"], Some(&empty));
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("nolines") && err.contains("nview-lines"),
        "{err}"
    );
    let (code, err) = run(
        &["--views", "0-4", "--complete-only", "--balancing", "none"],
        Some(&house),
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("joint one"), "{err}");
}
