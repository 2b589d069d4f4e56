//! Noise-free random line scenes for the unit tests.

use crate::geom::{Mat34, Vec3, Vec4};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Random projective cameras and 3D lines, with their exact images.
pub(crate) struct LineScene {
    pub cameras: Vec<Mat34>,
    /// Two 3D points on each line (the true via-points `Y`, `Z`).
    pub via: Vec<[Vec4; 2]>,
    /// `lines[i][l] ∝ (P_i Y) × (P_i Z)`, with a random nonzero scale.
    pub lines: Vec<Vec<Vec3>>,
    /// The root via-points are `P_root Y / s` with these scales `s`.
    pub root_scale: Vec<[f64; 2]>,
    rng: ChaCha8Rng,
}

/// `m` random cameras (entries uniform in ±1) and `n` random lines through points of the cube
/// `[−1, 1]³`.
pub(crate) fn random_scene(m: usize, n: usize, seed: u64) -> LineScene {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let cameras = (0..m)
        .map(|_| Mat34::from_fn(|_, _| rng.random_range(-1.0..1.0)))
        .collect();
    let mut s = LineScene {
        cameras,
        via: Vec::new(),
        lines: vec![Vec::new(); m],
        root_scale: Vec::new(),
        rng,
    };
    for _ in 0..n {
        let mut point = || {
            Vec4::new(
                s.rng.random_range(-1.0..1.0),
                s.rng.random_range(-1.0..1.0),
                s.rng.random_range(-1.0..1.0),
                1.0,
            )
        };
        let pair = [point(), point()];
        s.via.push(pair);
        for v in s.lines.iter_mut() {
            v.push(Vec3::zeros());
        }
        s.root_scale.push([0.0; 2]);
        s.set_line(s.via.len() - 1, pair);
    }
    s
}

impl LineScene {
    /// Replace line `l` by the line through `pair`, with fresh random scales.
    pub fn set_line(&mut self, l: usize, pair: [Vec4; 2]) {
        self.via[l] = pair;
        for (i, p) in self.cameras.iter().enumerate() {
            let mag: f64 = self.rng.random_range(0.5..2.0);
            let sign = if self.rng.random::<bool>() { 1.0 } else { -1.0 };
            let li = (p * pair[0]).cross(&(p * pair[1]));
            self.lines[i][l] = li / li.norm() * mag * sign;
        }
        self.root_scale[l] = [
            self.rng.random_range(0.5..2.0),
            self.rng.random_range(-2.0..-0.5),
        ];
    }

    /// The root via-points `P_root Y / s`.
    pub fn root_via(&self, root: usize) -> Vec<[Vec3; 2]> {
        self.via
            .iter()
            .zip(&self.root_scale)
            .map(|(pair, s)| {
                [
                    self.cameras[root] * pair[0] / s[0],
                    self.cameras[root] * pair[1] / s[1],
                ]
            })
            .collect()
    }
}
