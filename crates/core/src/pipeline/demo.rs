//! The embedded demonstration: a seeded synthetic scene through the stages that exist.
//!
//! Steps: generate the scene (protocol B, circular motion); check the noisy tracks against the
//! matching tensors of the true cameras (epipolar distances, trifocal transfer); reconstruct
//! the scene projectively from the tracks alone by projective factorization (Sturm–Triggs,
//! one-shot and iterated) and score it after a projective alignment to the truth; resect every
//! camera by DLT from the true points; triangulate every track from the resected cameras;
//! decompose the cameras to `K, R, t`; score the result against the statistical floor and the
//! ground truth.

use crate::camera::decompose;
use crate::error::Result;
use crate::factorize::{factorize_tracks, FactorizeOptions};
use crate::geom::{dehom, hom, Vec2};
use crate::metrics::{self, Alignment};
use crate::reconstruction::{Frame, Reconstruction, ViewCamera};
use crate::resect::resect_dlt;
use crate::synth::{self, Noise, Protocol, Scene, SynthOptions};
use crate::tensor::{fundamental_from_cameras, trifocal_from_cameras};
use crate::triangulate::{triangulate_tracks, TriangulateOptions};
use std::collections::BTreeMap;

/// Options of [`demo`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemoOptions {
    /// Seed of the scene (default 11).
    pub seed: u64,
    /// Views (default 8).
    pub views: usize,
    /// Points (default 40).
    pub points: usize,
    /// Gaussian image noise σ in px (default 0.5).
    pub sigma: f64,
}

impl Default for DemoOptions {
    fn default() -> Self {
        Self {
            seed: 11,
            views: 8,
            points: 40,
            sigma: 0.5,
        }
    }
}

/// What the demonstration produced.
#[derive(Debug, Clone)]
pub struct DemoRun {
    /// The synthetic scene (truth and tracks).
    pub scene: Scene,
    /// The metric reconstruction from resection + triangulation, with its statistics.
    pub reconstruction: Reconstruction,
    /// Named figures, in the order they were computed.
    pub figures: Vec<(String, f64)>,
}

fn point_line_distance(l: &crate::geom::Vec3, p: &Vec2) -> f64 {
    (l.x * p.x + l.y * p.y + l.z).abs() / (l.x * l.x + l.y * l.y).sqrt()
}

/// Run the demonstration.
pub fn demo(opts: &DemoOptions) -> Result<DemoRun> {
    let synth_opts = SynthOptions::seeded(opts.seed)
        .with_views(opts.views)
        .with_points(opts.points)
        .with_noise(Noise::Gaussian { sigma: opts.sigma });
    let scene = synth::generate(Protocol::Circular, &synth_opts)?;
    let tracks = &scene.tracks;
    let truth_cams = scene.projective_cameras();
    let (m, n) = (tracks.views(), tracks.tracks());
    let mut figures = Vec::new();

    // Tensors of the true cameras against the noisy tracks.
    let (mut e2, mut count) = (0.0, 0usize);
    for i in 0..m - 1 {
        let f = fundamental_from_cameras(&truth_cams[i], &truth_cams[i + 1]);
        for j in 0..n {
            if let (Some(a), Some(b)) = (tracks.get(i, j), tracks.get(i + 1, j)) {
                e2 += point_line_distance(&(f * hom(&a)), &b).powi(2)
                    + point_line_distance(&(f.transpose() * hom(&b)), &a).powi(2);
                count += 2;
            }
        }
    }
    figures.push((
        "epipolar_distance_rms_px".into(),
        (e2 / count.max(1) as f64).sqrt(),
    ));
    let (mut t2, mut tcount) = (0.0, 0usize);
    for i in 0..m.saturating_sub(2) {
        let t = trifocal_from_cameras(&truth_cams[i], &truth_cams[i + 1], &truth_cams[i + 2]);
        for j in 0..n {
            if let (Some(a), Some(b), Some(c)) =
                (tracks.get(i, j), tracks.get(i + 1, j), tracks.get(i + 2, j))
            {
                if let Some(x) = t
                    .transfer_point(&hom(&a), &hom(&b))
                    .as_ref()
                    .and_then(dehom)
                {
                    t2 += (x - c).norm_squared();
                    tcount += 1;
                }
            }
        }
    }
    figures.push((
        "trifocal_transfer_rms_px".into(),
        (t2 / tcount.max(1) as f64).sqrt(),
    ));

    // Projective reconstruction from the tracks alone: factorization, one-shot and iterated.
    let truth: Vec<_> = scene.points.iter().map(|p| Some(*p)).collect();
    for (label, iterations) in [("factorization", 0), ("factorization_iterated", 10)] {
        let f = factorize_tracks(
            tracks,
            &FactorizeOptions {
                iterations,
                ..FactorizeOptions::default()
            },
        )?;
        let points: Vec<_> = f.points.iter().map(|x| Some(*x)).collect();
        let cmp = metrics::compare_points(&points, &truth, Alignment::Projective)?;
        figures.push((format!("{label}_cost_px"), f.info.normalized_cost_px));
        figures.push((format!("{label}_error_3d_percent"), cmp.error_3d_percent));
    }

    // Resection from the true points, then triangulation from the resected cameras.
    let mut cameras = Vec::with_capacity(m);
    for i in 0..m {
        let (world, image): (Vec<_>, Vec<_>) = tracks
            .view_observations(i)
            .map(|(j, p)| (scene.points[j], p))
            .unzip();
        let r = resect_dlt(&world, &image)?;
        let (metric, _) = decompose(&r.p)?;
        cameras.push(metric);
    }
    let projections: Vec<_> = cameras.iter().map(|c| c.projection()).collect();
    let points = triangulate_tracks(&projections, tracks, &TriangulateOptions::default())?;
    let mut rec = Reconstruction {
        frame: Frame::Metric,
        cameras: cameras
            .iter()
            .map(|c| Some(ViewCamera::metric(*c)))
            .collect(),
        points: points.iter().map(|p| p.as_ref().map(|t| t.x)).collect(),
        lines: Vec::new(),
        stats: BTreeMap::new(),
    };
    let stats = metrics::reprojection_stats(&rec, tracks)?;
    rec.stats = stats.to_stats();
    let d = metrics::projective_dof(m, n);
    let floor = metrics::ml_residual_floor(
        opts.sigma,
        d,
        metrics::projective_measurements(stats.observations),
    );
    let cmp = metrics::compare_points(&rec.points, &truth, Alignment::Similarity)?;
    let focal_err = cameras
        .iter()
        .map(|c| (c.k[(0, 0)] / scene.cameras[0].k[(0, 0)] - 1.0).abs())
        .fold(0.0, f64::max);
    figures.push(("normalized_cost_px".into(), stats.normalized_cost_px));
    figures.push(("ml_floor_px".into(), floor));
    figures.push(("error_3d_percent".into(), cmp.error_3d_percent));
    figures.push(("max_focal_error_percent".into(), 100.0 * focal_err));
    rec.stats.insert("ml_floor_px".into(), floor.into());
    rec.stats
        .insert("error_3d_percent".into(), cmp.error_3d_percent.into());
    Ok(DemoRun {
        scene,
        reconstruction: rec,
        figures,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn demo_reaches_the_noise_level() {
        let run = demo(&DemoOptions::default()).unwrap();
        let get = |k: &str| run.figures.iter().find(|(n, _)| n == k).unwrap().1;
        // Distances of two noisy points to each other's true epipolar lines: about σ√2.
        let expected = 0.5 * 2f64.sqrt();
        assert!((get("epipolar_distance_rms_px") / expected - 1.0).abs() < 0.2);
        // Resection + triangulation land within 10 % of the maximum-likelihood floor.
        let ratio = get("normalized_cost_px") / get("ml_floor_px");
        assert!(ratio > 0.9 && ratio < 1.1, "cost / floor = {ratio}");
        assert!(get("error_3d_percent") < 1.0);
        // The projective reconstruction from the tracks alone fits them near the floor too
        // (it has the projective freedom the metric one lacks), and iterating does not hurt.
        let once = get("factorization_cost_px") / get("ml_floor_px");
        let iterated = get("factorization_iterated_cost_px") / get("ml_floor_px");
        assert!(
            once > 0.8 && once < 1.3,
            "factorization cost / floor = {once}"
        );
        assert!(iterated <= once * (1.0 + 1e-9), "{iterated} vs {once}");
        assert!(get("factorization_error_3d_percent") < 1.0);
        assert_eq!(run.reconstruction.points.iter().flatten().count(), 40);
    }
}
