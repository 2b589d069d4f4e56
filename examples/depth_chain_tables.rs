//! Depth and 2D errors of serial, parallel, tree and joint depth recovery on 40- and 100-view
//! arcs (protocol C geometry, 50 points; ±1 px uniform noise as in the protocol, then
//! Gaussian σ = 1 px), 10 trials each.
//!
//! ```sh
//! cargo run --release --example depth_chain_tables
//! ```

use mvg::factorize::{
    recover_depths, ChainPolicy, DepthOptions, JointEquations, PairEstimator, TreeOptions,
};
use mvg::synth::{arc, ArcParams, Noise, SynthOptions};
use mvg::testing::{factorized_reprojection_px as reprojection_px, log_depth_error, TestScene};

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
            let s = TestScene::from_synth(&sc);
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
