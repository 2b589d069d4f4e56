//! Depth and 2D errors of serial, parallel, tree and joint depth recovery on 40- and 100-view
//! arcs (protocol C geometry, 50 points; ±1 px uniform noise as in the protocol, then
//! Gaussian σ = 1 px), 10 trials each.
//!
//! ```sh
//! cargo run --release --example depth_chain_tables
//! ```

use mvg::factorize::{
    balance_depths, rank4_factorize, recover_depths, BalanceOptions, ChainPolicy, DepthOptions,
    JointEquations, PairEstimator, Rank4Method, TreeOptions,
};
use mvg::geom::{Mat34, Vec2, Vec4};
use mvg::linalg::to_faer;
use mvg::standardize::{hartley_of, homogeneous_in_frames, ImageTransform};
use mvg::synth::{arc, ArcParams, Noise, SynthOptions};
use nalgebra::DMatrix;

/// True cameras and points of a scene with its measured pixels.
struct TestScene {
    cams: Vec<Mat34>,
    points: Vec<Vec4>,
    pixels: Vec<Vec<Vec2>>,
}

impl TestScene {
    fn transforms(&self) -> Vec<ImageTransform> {
        self.pixels.iter().map(|v| hartley_of(v).unwrap()).collect()
    }

    /// True depths of the standardized points: `(P_i X_p)_3`.
    fn true_depths(&self) -> DMatrix<f64> {
        DMatrix::from_fn(self.cams.len(), self.points.len(), |i, p| {
            (self.cams[i] * self.points[p]).z
        })
    }
}

fn from_synth(s: &mvg::synth::Scene) -> TestScene {
    let cams = s.projective_cameras();
    let points = s.homogeneous_points();
    let pixels = (0..cams.len())
        .map(|i| {
            (0..points.len())
                .map(|p| s.tracks.get(i, p).unwrap())
                .collect()
        })
        .collect();
    TestScene {
        cams,
        points,
        pixels,
    }
}

fn project(cams: &[Mat34], points: &[Vec4]) -> Vec<Vec<Vec2>> {
    cams.iter()
        .map(|p| {
            points
                .iter()
                .map(|x| {
                    let y = p * x;
                    Vec2::new(y.x / y.z, y.y / y.z)
                })
                .collect()
        })
        .collect()
}

/// RMS of `log|est/truth|` after removing the best row and column offsets, and the number of
/// entries whose sign disagrees with the majority's row/column sign pattern.
fn log_depth_error(est: &DMatrix<f64>, truth: &DMatrix<f64>) -> (f64, usize) {
    let (m, n) = est.shape();
    let r = est.component_div(truth);
    let row_sign: Vec<f64> = (0..m).map(|i| r[(i, 0)].signum()).collect();
    let col_sign: Vec<f64> = (0..n).map(|p| r[(0, p)].signum() * row_sign[0]).collect();
    let flips = (0..m)
        .flat_map(|i| (0..n).map(move |p| (i, p)))
        .filter(|&(i, p)| r[(i, p)].signum() != row_sign[i] * col_sign[p])
        .count();
    let l = r.map(|v| v.abs().ln());
    let row_mean: Vec<f64> = (0..m).map(|i| l.row(i).mean()).collect();
    let col_mean: Vec<f64> = (0..n).map(|p| l.column(p).mean()).collect();
    let all = l.mean();
    let mut ss = 0.0;
    for i in 0..m {
        for p in 0..n {
            let e = l[(i, p)] - row_mean[i] - col_mean[p] + all;
            ss += e * e;
        }
    }
    ((ss / (m * n) as f64).sqrt(), flips)
}

/// Mean 2D reprojection error (px) of the factorization of the balanced depths, against the
/// measured and against the noise-free pixels.
fn reprojection_px(s: &TestScene, ts: &[ImageTransform], depths: &DMatrix<f64>) -> (f64, f64) {
    let x = homogeneous_in_frames(&s.pixels, ts);
    let (m, n) = depths.shape();
    let mut lam = depths.clone();
    balance_depths(&mut lam, &BalanceOptions::default()).unwrap();
    let w = DMatrix::from_fn(3 * m, n, |r, p| lam[(r / 3, p)] * x[r / 3][p][r % 3]);
    let f = rank4_factorize(to_faer(&w).as_ref(), Rank4Method::Svd).unwrap();
    let clean = project(&s.cams, &s.points);
    let (mut meas, mut truth) = (0.0, 0.0);
    for i in 0..m {
        let p = Mat34::from_fn(|r, c| f.p[(3 * i + r, c)]);
        let back = ts[i].unstandardize_camera(&p);
        for (k, (seen, exact)) in s.pixels[i].iter().zip(&clean[i]).enumerate() {
            let y = back * Vec4::from_fn(|r, _| f.x[(r, k)]);
            let u = Vec2::new(y.x / y.z, y.y / y.z);
            meas += (u - seen).norm();
            truth += (u - exact).norm();
        }
    }
    (meas / (m * n) as f64, truth / (m * n) as f64)
}

fn policies(m: usize) -> Vec<(&'static str, DepthOptions)> {
    let o = |policy, joint| DepthOptions {
        policy,
        joint,
        ..DepthOptions::default()
    };
    vec![
        ("serial", o(ChainPolicy::Serial, false)),
        ("parallel", o(ChainPolicy::Parallel { key: m / 2 }, false)),
        ("tree", o(ChainPolicy::SpanningTree, false)),
        ("joint", o(ChainPolicy::SpanningTree, true)),
    ]
}

fn main() {
    let trials = 10;
    for noise in [
        Noise::Uniform { half_width: 1.0 },
        Noise::Gaussian { sigma: 1.0 },
    ] {
        println!("{noise:?}");
        measure_table(noise, trials);
    }
}

fn measure_table(noise: Noise, trials: u64) {
    println!(
        "views policy    depth_log_rms  2D_vs_measured_px  2D_vs_true_px  height  flips  time_ms"
    );
    for m in [40usize, 100] {
        let mut rows: Vec<(&str, f64, f64, f64, usize, usize, f64)> = Vec::new();
        for t in 0..trials {
            let params = ArcParams {
                lines: 0,
                ..ArcParams::default()
            };
            let sc = arc(
                &params,
                &SynthOptions::seeded(100 + t)
                    .with_views(m)
                    .with_noise(noise),
            )
            .unwrap();
            let s = from_synth(&sc);
            let ts = s.transforms();
            let truth = s.true_depths();
            let mut all = policies(m);
            let full = DepthOptions {
                equations: JointEquations::Full,
                ..all[3].1
            };
            all.push(("joint-3eq", full));
            let serial_joint = DepthOptions {
                policy: ChainPolicy::Serial,
                ..all[3].1
            };
            all.push(("ser+joint", serial_joint));
            for (window, tree_name, joint_name) in [
                (2, "tree-w2", "joint-w2"),
                (4, "tree-w4", "joint-w4"),
                (6, "tree-w6", "joint-w6"),
            ] {
                let tree = TreeOptions {
                    window,
                    ..TreeOptions::default()
                };
                all.push((tree_name, DepthOptions { tree, ..all[2].1 }));
                all.push((joint_name, DepthOptions { tree, ..all[3].1 }));
            }
            for (k, (name, opts)) in all.into_iter().enumerate() {
                let start = std::time::Instant::now();
                let r = recover_depths(&s.pixels, &ts, &opts, &PairEstimator::EightPoint).unwrap();
                let ms = start.elapsed().as_secs_f64() * 1e3;
                let (err, flips) = log_depth_error(&r.chain.depths, &truth);
                let (meas, clean) = reprojection_px(&s, &ts, &r.chain.depths);
                if t == 0 {
                    rows.push((name, 0.0, 0.0, 0.0, r.plan.height, 0, 0.0));
                }
                rows[k].1 += err / trials as f64;
                rows[k].2 += meas / trials as f64;
                rows[k].3 += clean / trials as f64;
                rows[k].5 += flips;
                rows[k].6 += ms / trials as f64;
            }
        }
        for (name, e, meas, clean, h, flips, ms) in rows {
            println!("{m:5} {name:9} {e:13.5} {meas:18.3} {clean:14.3} {h:7} {flips:6} {ms:8.1}");
        }
    }
}
