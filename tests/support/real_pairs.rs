//! The real-pairs protocol of robust two-view estimation: every pair of views sharing at least
//! 30 tracks in the Oxford sets (house, corridor, merton1–3, library, wadham: 111 pairs), the
//! observed corners of the shared tracks with a seeded 30 % of the view-`j` points replaced by
//! points uniform over the image, scored by the RMS Sampson distance (px) of the ground-truth
//! correspondences — the ground-truth 3D points projected through the ground-truth cameras of
//! the two views — from the estimated `F`.
//!
//! The outlier draws use SplitMix64 (Steele, Lea & Flood, OOPSLA 2014), which
//! `benches/peers_real_pairs.py` implements too, so the Rust runs and the peers' runs see the
//! same cases for the same seeds.

use crate::dataset;
use mvg::estimate::residuals::sampson_fundamental_sq;
use mvg::geom::{Mat3, Mat34, Vec2, Vec4};
use mvg::io::{read_points3d, read_tracks, read_vgg_cameras, TrackFormat};

/// The Oxford sets of the protocol, in order, with their image sizes (docs/protocols.md, protocol A).
pub const SETS: [(&str, f64, f64); 7] = [
    ("house", 768.0, 576.0),
    ("corridor", 512.0, 512.0),
    ("merton1", 1024.0, 768.0),
    ("merton2", 1024.0, 768.0),
    ("merton3", 1024.0, 768.0),
    ("library", 1024.0, 768.0),
    ("wadham", 1024.0, 768.0),
];

/// Fewest shared tracks of a pair in the protocol.
pub const MIN_TRACKS: usize = 30;

/// Fraction of the view-`j` points replaced by outliers.
pub const OUTLIER_FRACTION: f64 = 0.3;

/// One pair of views: the observed corners of the shared tracks and their ground truth.
#[derive(Debug, Clone)]
pub struct RealPair {
    /// Index of the set in [`SETS`].
    pub set: usize,
    /// First view (0-based, file order).
    pub a: usize,
    /// Second view.
    pub b: usize,
    /// Observed corners in view `a`.
    pub xi: Vec<Vec2>,
    /// Observed corners in view `b`.
    pub xj: Vec<Vec2>,
    /// Ground-truth 3D points projected through the camera of view `a`.
    pub ci: Vec<Vec2>,
    /// The same through the camera of view `b`.
    pub cj: Vec<Vec2>,
}

impl RealPair {
    /// `"house 2-7"`.
    pub fn name(&self) -> String {
        format!("{} {}-{}", SETS[self.set].0, self.a, self.b)
    }

    /// The view-`b` points with a seeded [`OUTLIER_FRACTION`] replaced by points uniform over
    /// the image.
    pub fn contaminated(&self, seed: u64) -> Vec<Vec2> {
        let mut rng = SplitMix64::new(case_key(seed, self.set, self.a, self.b));
        let n = self.xj.len();
        let m = (OUTLIER_FRACTION * n as f64).round() as usize;
        let mut order: Vec<usize> = (0..n).collect();
        for k in 0..m {
            let r = k + (rng.next() % (n - k) as u64) as usize;
            order.swap(k, r);
        }
        let (_, w, h) = SETS[self.set];
        let mut out = self.xj.clone();
        for &k in &order[..m] {
            let u = rng.unit();
            out[k] = Vec2::new(w * u, h * rng.unit());
        }
        out
    }

    /// RMS Sampson distance (px) of the ground-truth correspondences from `f`.
    pub fn rms_sampson(&self, f: &Mat3) -> f64 {
        let sum: f64 = self
            .ci
            .iter()
            .zip(&self.cj)
            .map(|(a, b)| sampson_fundamental_sq(f, a, b))
            .sum();
        (sum / self.ci.len() as f64).sqrt()
    }
}

/// The key of case (seed, set, views) that seeds its outlier draw.
fn case_key(seed: u64, set: usize, a: usize, b: usize) -> u64 {
    ((seed * 100 + set as u64) * 100 + a as u64) * 100 + b as u64
}

/// SplitMix64: a 64-bit state advanced by the golden-ratio increment and mixed.
struct SplitMix64(u64);

impl SplitMix64 {
    fn new(seed: u64) -> Self {
        Self(seed)
    }

    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)` from the top 53 bits.
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn project(p: &Mat34, x: &Vec4) -> Vec2 {
    let y = p * x;
    Vec2::new(y.x / y.z, y.y / y.z)
}

/// The `p3d` file of a set folder.
fn p3d_file(dir: &std::path::Path) -> Option<std::path::PathBuf> {
    std::fs::read_dir(dir).ok()?.find_map(|f| {
        let p = f.ok()?.path();
        let name = p.file_name()?.to_str()?.to_owned();
        (name == "p3d" || name.ends_with(".p3d")).then_some(p)
    })
}

/// Every pair of the protocol, or `None` (with the message of [`dataset`]) when a set is
/// missing. Panics on an unreadable set: the data are the project's reference.
pub fn real_pairs() -> Option<Vec<RealPair>> {
    let mut pairs = Vec::new();
    for (set, (name, _, _)) in SETS.iter().enumerate() {
        let dir = dataset(name)?;
        let (tracks, _) =
            read_tracks(&dir, TrackFormat::Vgg).unwrap_or_else(|e| panic!("{name}: {e}"));
        let cameras = read_vgg_cameras(&dir).unwrap_or_else(|e| panic!("{name}: {e}"));
        let p3d = p3d_file(&dir).unwrap_or_else(|| panic!("{name}: no p3d file"));
        let points = read_points3d(&p3d).unwrap_or_else(|e| panic!("{name}: {e}"));
        for a in 0..tracks.views() {
            for b in a + 1..tracks.views() {
                let shared: Vec<(Vec2, Vec2, Vec4)> = (0..tracks.tracks())
                    .filter_map(|t| {
                        let x = points[t];
                        Some((
                            tracks.get(a, t)?,
                            tracks.get(b, t)?,
                            Vec4::new(x.x, x.y, x.z, 1.0),
                        ))
                    })
                    .collect();
                if shared.len() < MIN_TRACKS {
                    continue;
                }
                pairs.push(RealPair {
                    set,
                    a,
                    b,
                    xi: shared.iter().map(|s| s.0).collect(),
                    xj: shared.iter().map(|s| s.1).collect(),
                    ci: shared.iter().map(|s| project(&cameras[a], &s.2)).collect(),
                    cj: shared.iter().map(|s| project(&cameras[b], &s.2)).collect(),
                });
            }
        }
    }
    Some(pairs)
}
