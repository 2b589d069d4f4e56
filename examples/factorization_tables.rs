//! Protocols B and C (docs/protocols.md): the experiments of Sturm & Triggs (ECCV'96) and Triggs
//! (CVPR'96) on projective factorization, printed as markdown tables beside the papers' claims.
//!
//! ```sh
//! cargo run --release --example factorization_tables -- [--trials 50] [--tables b,c]
//!     [--max-views 100] [--threads N]
//! ```
//!
//! Protocol B: `K = diag(1000, 1000, 1)`, 50 points uniform in a ball of radius 100, camera
//! distance 200, lateral / toward / circular motion over the same trajectory length, Gaussian
//! noise. 2D error = mean distance between each measured point and its reprojection (px);
//! 3D error = RMS distance after a least-squares projective alignment to the truth, in % of
//! the sphere diameter (200).
//!
//! Protocol C: 50 points uniform in `[−1, 1]³`, identical cameras (f = 140 px, 512×512) on a
//! 90° arc of radius 2 looking at the centre, ±1 px uniform noise, 10 views; 3D error after
//! projective alignment in % of the cube side (2).
//!
//! Trial `s` of every row uses seed `s`, so the columns of a row see the same data and the
//! tables do not depend on the thread count. Means over the trials; a failed trial (an error)
//! is counted in `fail` and left out of the means.

use mvg::factorize::rank4::Rank4Method;
use mvg::factorize::{
    affine_factorize, factorize_tracks, Balancing, ChainPolicy, DepthStart, Factorization,
    FactorizeOptions,
};
use mvg::metrics::{align_projective, transform_point};
use mvg::standardize::Standardization;
use mvg::synth::{arc, sturm_triggs, ArcParams, Motion, Noise, Scene, SynthOptions};
use rayon::prelude::*;
use std::time::Instant;

struct Args {
    trials: usize,
    tables: Vec<String>,
    max_views: usize,
}

fn parse_args() -> Args {
    let mut a = Args {
        trials: 50,
        tables: vec!["b".into(), "c".into()],
        max_views: 100,
    };
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < argv.len() {
        let value = argv.get(i + 1).cloned().unwrap_or_default();
        match argv[i].as_str() {
            "--trials" => a.trials = value.parse().expect("--trials N"),
            "--tables" => a.tables = value.split(',').map(|s| s.trim().to_lowercase()).collect(),
            "--max-views" => a.max_views = value.parse().expect("--max-views M"),
            "--threads" => {
                let t: usize = value.parse().expect("--threads N");
                rayon::ThreadPoolBuilder::new()
                    .num_threads(t)
                    .build_global()
                    .expect("thread pool");
            }
            other => panic!("unknown argument {other}"),
        }
        i += 2;
    }
    a
}

/// Mean 2D error (px), 3D error (% of `size`), σ1/σ4, σ4/σ5 over trials, and the failures.
#[derive(Default, Clone, Copy)]
struct Row {
    e2: f64,
    e3: f64,
    s14: f64,
    s45: f64,
    ok: usize,
    fail: usize,
}

fn error_3d(f: &Factorization, s: &Scene, size: f64) -> Option<f64> {
    let h = align_projective(&f.points, &s.points).ok()?;
    let sq: f64 = f
        .points
        .iter()
        .zip(&s.points)
        .map(|(x, t)| transform_point(&h, x).map_or(f64::INFINITY, |y| (y - t).norm_squared()))
        .sum();
    Some(100.0 * (sq / s.points.len() as f64).sqrt() / size)
}

/// Run `trials` seeded trials of `make` → factorize with `opts`, and average.
fn run<F>(trials: usize, size: f64, opts: &FactorizeOptions, make: F) -> Row
where
    F: Fn(u64) -> Scene + Sync,
{
    let out: Vec<Option<(f64, f64, f64, f64)>> = (0..trials as u64)
        .into_par_iter()
        .map(|seed| {
            let s = make(seed);
            let f = factorize_tracks(&s.tracks, opts).ok()?;
            let e3 = error_3d(&f, &s, size)?;
            let gap = if f.info.rank_gap.is_finite() {
                f.info.rank_gap
            } else {
                f64::NAN
            };
            Some((f.info.mean_error_px, e3, f.info.conditioning, gap))
        })
        .collect();
    let mut r = Row::default();
    for o in out {
        match o {
            Some((a, b, c, d)) if a.is_finite() && b.is_finite() => {
                r.e2 += a;
                r.e3 += b;
                r.s14 += c;
                r.s45 += d;
                r.ok += 1;
            }
            _ => r.fail += 1,
        }
    }
    let k = r.ok.max(1) as f64;
    r.e2 /= k;
    r.e3 /= k;
    r.s14 /= k;
    r.s45 /= k;
    r
}

fn protocol_b(motion: Motion, views: usize, sigma: f64) -> impl Fn(u64) -> Scene + Sync {
    move |seed| {
        let noise = if sigma > 0.0 {
            Noise::Gaussian { sigma }
        } else {
            Noise::None
        };
        sturm_triggs(
            motion,
            &SynthOptions::seeded(seed)
                .with_views(views)
                .with_points(50)
                .with_noise(noise),
        )
        .expect("protocol B scene")
    }
}

fn protocol_c(views: usize, half_width: f64) -> impl Fn(u64) -> Scene + Sync {
    move |seed| {
        let params = ArcParams {
            lines: 0,
            ..ArcParams::default()
        };
        arc(
            &params,
            &SynthOptions::seeded(seed)
                .with_views(views)
                .with_points(50)
                .with_noise(Noise::Uniform { half_width }),
        )
        .expect("protocol C scene")
    }
}

fn cell(r: &Row) -> String {
    if r.ok == 0 {
        return "— / —".into();
    }
    let fail = if r.fail > 0 {
        format!(" ({} fail)", r.fail)
    } else {
        String::new()
    };
    format!("{:.3} / {:.3}{fail}", r.e2, r.e3)
}

const DIAMETER: f64 = 200.0;
const CUBE: f64 = 2.0;

fn tables_b(trials: usize) {
    let base = FactorizeOptions::default();
    let motions = [
        ("lateral", Motion::Lateral),
        ("toward", Motion::Toward),
        ("circular", Motion::Circular),
    ];
    println!("## Protocol B — Sturm & Triggs, ECCV'96 ({trials} trials per cell)\n");
    println!("### B1. Sensitivity to noise, 10 views: 2D error (px) / 3D error (% of diameter)\n");
    println!("Paper: 2D error of the order of the noise and linear in it for lateral and circular motion; toward the scene the 3D error exceeds 100 % at 2 px.\n");
    println!("| σ (px) | lateral | toward | circular |");
    println!("|---|---|---|---|");
    for sigma in [0.0, 0.5, 1.0, 1.5, 2.0] {
        let cells: Vec<String> = motions
            .iter()
            .map(|(_, m)| cell(&run(trials, DIAMETER, &base, protocol_b(*m, 10, sigma))))
            .collect();
        println!("| {sigma} | {} |", cells.join(" | "));
    }

    println!("\n### B2. Number of views, σ = 1 px: 2D error (px) / 3D error (%)\n");
    println!("Paper: the 3D error falls with more views (20 views give about half the 3D error of 2); the 2D error grows towards an asymptote; toward motion stays above 5 %.\n");
    println!("| views | lateral | toward | circular |");
    println!("|---|---|---|---|");
    for views in [2, 3, 5, 10, 15, 20] {
        let cells: Vec<String> = motions
            .iter()
            .map(|(_, m)| cell(&run(trials, DIAMETER, &base, protocol_b(*m, views, 1.0))))
            .collect();
        println!("| {views} | {} |", cells.join(" | "));
    }

    println!("\n### B3. Normalization and balancing, lateral motion, 10 views: 2D error (px) / 3D error (%)\n");
    println!("Paper: without normalization the errors are off the scale already at 0.5 px; balancing improves the 3D error by up to 20 %.\n");
    let variants = [
        (
            "normalized + balanced",
            Standardization::Hartley,
            Balancing::Measurement,
        ),
        ("normalized only", Standardization::Hartley, Balancing::None),
        (
            "balanced only",
            Standardization::None,
            Balancing::Measurement,
        ),
        ("neither", Standardization::None, Balancing::None),
    ];
    println!(
        "| σ (px) | {} |",
        variants.iter().map(|v| v.0).collect::<Vec<_>>().join(" | ")
    );
    println!("|---|---|---|---|---|");
    for sigma in [0.5, 1.0, 2.0] {
        let cells: Vec<String> = variants
            .iter()
            .map(|(_, st, bal)| {
                let o = FactorizeOptions {
                    standardization: *st,
                    balancing: *bal,
                    ..base.clone()
                };
                cell(&run(
                    trials,
                    DIAMETER,
                    &o,
                    protocol_b(Motion::Lateral, 10, sigma),
                ))
            })
            .collect();
        println!("| {sigma} | {} |", cells.join(" | "));
    }

    println!("\n### B4. Singular-value ratios σ1/σ4 and σ4/σ5 of the balanced W\n");
    println!("Paper: lateral motion σ1/σ4 < 2 and σ4/σ5 > 100; toward σ1/σ4 ≈ 10 and σ4/σ5 near 1 at high noise or many views.\n");
    println!(
        "| σ (px) | lateral, 2 views | lateral, 20 views | toward, 2 views | toward, 20 views |"
    );
    println!("|---|---|---|---|---|");
    for sigma in [0.5, 1.0, 1.5, 2.0] {
        let mut cells = Vec::new();
        for m in [Motion::Lateral, Motion::Toward] {
            for views in [2, 20] {
                let r = run(trials, DIAMETER, &base, protocol_b(m, views, sigma));
                cells.push(format!("{:.2} / {:.1}", r.s14, r.s45));
            }
        }
        println!("| {sigma} | {} |", cells.join(" | "));
    }
}

/// Median seconds per call of `opts` on one scene (`reps` calls).
fn time_per_call(s: &Scene, opts: &FactorizeOptions, reps: usize) -> f64 {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let start = Instant::now();
            let _ = factorize_tracks(&s.tracks, opts);
            start.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[reps / 2]
}

fn tables_c(trials: usize, max_views: usize) {
    let base = FactorizeOptions::default();
    println!("\n## Protocol C — Triggs, CVPR'96 ({trials} trials per cell)\n");
    println!("### C1. Methods, 10 views, 50 points: 2D error (px) / 3D error (% of cube side)\n");
    println!("Paper: all point methods stable with error linear in noise; fixed-rank slightly less accurate than SVD but much faster for > 40 images and > 100 points; iterating improves slightly.\n");
    let methods: Vec<(&str, FactorizeOptions)> = vec![
        (
            "SVD",
            FactorizeOptions {
                rank4: Rank4Method::Svd,
                ..base.clone()
            },
        ),
        (
            "fast rank 4",
            FactorizeOptions {
                rank4: Rank4Method::subspace_default(),
                ..base.clone()
            },
        ),
        (
            "iterated SVD",
            FactorizeOptions {
                rank4: Rank4Method::Svd,
                iterations: 20,
                ..base.clone()
            },
        ),
        (
            "affine start, iterated",
            FactorizeOptions {
                start: DepthStart::Affine,
                iterations: 200,
                ..base.clone()
            },
        ),
    ];
    println!(
        "| noise ±px | {} |",
        methods.iter().map(|m| m.0).collect::<Vec<_>>().join(" | ")
    );
    println!("|---|---|---|---|---|");
    for h in [0.5, 1.0, 2.0] {
        let cells: Vec<String> = methods
            .iter()
            .map(|(_, o)| cell(&run(trials, CUBE, o, protocol_c(10, h))))
            .collect();
        println!("| {h} | {} |", cells.join(" | "));
    }

    println!("\n### C2. Depth chains over many views, ±1 px: 2D error (px) / 3D error (%)\n");
    println!("Paper: serial chains become ill-conditioned past 30–40 images; parallel chains (or a spanning tree) stay robust.\n");
    let chains = [
        ("serial", ChainPolicy::Serial, false),
        ("parallel (key 0)", ChainPolicy::Parallel { key: 0 }, false),
        ("spanning tree", ChainPolicy::SpanningTree, false),
        ("tree + joint solve", ChainPolicy::SpanningTree, true),
    ];
    println!(
        "| views | {} |",
        chains.iter().map(|c| c.0).collect::<Vec<_>>().join(" | ")
    );
    println!("|---|---|---|---|---|");
    for views in [10, 20, 40, 70, 100]
        .into_iter()
        .filter(|v| *v <= max_views)
    {
        let cells: Vec<String> = chains
            .iter()
            .map(|(_, c, joint)| {
                let o = FactorizeOptions {
                    chain: *c,
                    joint: *joint,
                    ..base.clone()
                };
                cell(&run(trials, CUBE, &o, protocol_c(views, 1.0)))
            })
            .collect();
        println!("| {views} | {} |", cells.join(" | "));
    }

    println!("\n### C3. Standardization, 10 views, ±1 px: 2D error (px) / 3D error (%)\n");
    println!("Paper: pixel-scale coordinates give errors hundreds of times worse. Here the pair F's are still estimated with their own internal standardization, so the ablation isolates the factorization step (B3 above shows the same ablation on protocol B's centred ±2000 px images, where it is off the scale).\n");
    println!("| Hartley | unit box (Triggs) | none (pixels) |");
    println!("|---|---|---|");
    let cells: Vec<String> = [
        Standardization::Hartley,
        Standardization::TriggsUnitBox,
        Standardization::None,
    ]
    .iter()
    .map(|st| {
        let o = FactorizeOptions {
            standardization: *st,
            ..base.clone()
        };
        cell(&run(trials, CUBE, &o, protocol_c(10, 1.0)))
    })
    .collect();
    println!("| {} |", cells.join(" | "));

    println!("\n### C4. Time per call (median of 15 calls, all worker threads; m views × n points, protocol C geometry)\n");
    println!("| m × n | SVD (ms) | fast rank 4 (ms) | ratio |");
    println!("|---|---|---|---|");
    for (m, n) in [(10, 100), (40, 1000), (100, 1000)] {
        let s = arc(
            &ArcParams {
                lines: 0,
                ..ArcParams::default()
            },
            &SynthOptions::seeded(1)
                .with_views(m)
                .with_points(n)
                .with_noise(Noise::Uniform { half_width: 1.0 }),
        )
        .expect("scene");
        let svd = FactorizeOptions {
            rank4: Rank4Method::Svd,
            ..base.clone()
        };
        let fast = FactorizeOptions {
            rank4: Rank4Method::subspace_default(),
            ..base.clone()
        };
        let (a, b) = (time_per_call(&s, &svd, 15), time_per_call(&s, &fast, 15));
        println!(
            "| {m} × {n} | {:.2} | {:.2} | {:.1}× |",
            a * 1e3,
            b * 1e3,
            a / b
        );
    }
}

/// Protocol C geometry at a larger arc radius (the focal length scaled so the image size stays).
fn protocol_c_at(radius: f64, half_width: f64) -> impl Fn(u64) -> Scene + Sync {
    move |seed| {
        let params = ArcParams {
            lines: 0,
            radius,
            focal: ArcParams::default().focal * radius / 2.0,
            ..ArcParams::default()
        };
        arc(
            &params,
            &SynthOptions::seeded(seed)
                .with_views(10)
                .with_points(50)
                .with_noise(Noise::Uniform { half_width }),
        )
        .expect("protocol C scene")
    }
}

/// Mean 2D (px) and 3D (% of the cube side, after projective alignment) errors of the affine
/// factorization over the trials.
fn run_affine<F: Fn(u64) -> Scene + Sync>(trials: usize, make: F) -> Row {
    let out: Vec<Option<(f64, f64)>> = (0..trials as u64)
        .into_par_iter()
        .map(|seed| {
            let s = make(seed);
            let x: Vec<Vec<mvg::geom::Vec2>> = (0..s.views())
                .map(|i| {
                    (0..s.tracks.tracks())
                        .map(|p| s.tracks.get(i, p).unwrap())
                        .collect()
                })
                .collect();
            let a = affine_factorize(&x, Standardization::Hartley).ok()?;
            let h = align_projective(&a.points, &s.points).ok()?;
            let sq: f64 = a
                .points
                .iter()
                .zip(&s.points)
                .map(|(p, t)| {
                    transform_point(&h, p).map_or(f64::INFINITY, |y| (y - t).norm_squared())
                })
                .sum();
            Some((
                a.reprojection.mean,
                100.0 * (sq / s.points.len() as f64).sqrt() / CUBE,
            ))
        })
        .collect();
    let mut r = Row::default();
    for (a, b) in out.into_iter().flatten() {
        r.e2 += a;
        r.e3 += b;
        r.ok += 1;
    }
    r.fail = trials - r.ok;
    let k = r.ok.max(1) as f64;
    r.e2 /= k;
    r.e3 /= k;
    r
}

fn table_affine(trials: usize) {
    println!("\n### C5. Affine vs projective factorization as the scene recedes, 10 views, ±1 px: 2D error (px) / 3D error (%)\n");
    println!("Paper: affine factorization is biased even for distant scenes (its 3D error stays well above the projective one).\n");
    println!("| arc radius (cube side 2) | affine (Tomasi–Kanade) | projective (one-shot) | projective, 10 iterations |");
    println!("|---|---|---|---|");
    let base = FactorizeOptions::default();
    let iterated = FactorizeOptions {
        iterations: 10,
        ..base.clone()
    };
    for radius in [2.0, 5.0, 10.0, 20.0] {
        let a = run_affine(trials, protocol_c_at(radius, 1.0));
        let p = run(trials, CUBE, &base, protocol_c_at(radius, 1.0));
        let q = run(trials, CUBE, &iterated, protocol_c_at(radius, 1.0));
        println!("| {radius} | {} | {} | {} |", cell(&a), cell(&p), cell(&q));
    }
}

fn main() {
    let a = parse_args();
    if a.tables.iter().any(|t| t == "b") {
        tables_b(a.trials);
    }
    if a.tables.iter().any(|t| t == "c") {
        tables_c(a.trials, a.max_views);
        table_affine(a.trials);
    }
}
