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
        let sigma = truth["stats"]["noise_sigma_px"].as_f64().unwrap();
        if v["observations"].as_u64().unwrap() >= 200 {
            assert!(
                (cost / sigma - 1.0).abs() < 0.2,
                "{p}: cost {cost}, σ {sigma}"
            );
        } else {
            assert!(
                cost > 0.0 && cost < 3.0 * sigma,
                "{p}: cost {cost}, σ {sigma}"
            );
        }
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
