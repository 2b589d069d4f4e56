//! Image noise and gross outliers applied to clean projections.

use super::options::{Noise, Outliers};
use super::sample::{index, standard_normal, symmetric, uniform};
use crate::geom::Vec2;
use crate::tracks::Tracks;
use rand_chacha::ChaCha8Rng;

/// One noise offset (px) for one coordinate.
pub(crate) fn draw(noise: &Noise, rng: &mut ChaCha8Rng) -> f64 {
    match *noise {
        Noise::None => 0.0,
        Noise::Gaussian { sigma } => sigma * standard_normal(rng),
        Noise::Uniform { half_width } => symmetric(rng, half_width),
    }
}

/// A noise offset for an image point.
pub(crate) fn draw2(noise: &Noise, rng: &mut ChaCha8Rng) -> Vec2 {
    let x = draw(noise, rng);
    let y = draw(noise, rng);
    Vec2::new(x, y)
}

/// `clean` plus noise. The offsets are drawn for every one of the `m × n` entries in view-major
/// order, seen or not, so that the offset of an entry does not depend on the visibility pattern.
pub(crate) fn add_noise(clean: &Tracks, noise: &Noise, rng: &mut ChaCha8Rng) -> Tracks {
    let mut out = clean.clone();
    if *noise == Noise::None {
        return out;
    }
    for i in 0..clean.views() {
        for j in 0..clean.tracks() {
            let d = draw2(noise, rng);
            if let Some(p) = clean.get(i, j) {
                out.set(i, j, p + d);
            }
        }
    }
    out
}

/// Replace `round(fraction · V)` visible entries of `tracks` by gross outliers displaced from
/// their clean positions (see [`Outliers`]). Returns the corrupted `(view, track)` pairs in
/// view-major order.
pub(crate) fn add_outliers(
    tracks: &mut Tracks,
    clean: &Tracks,
    outliers: &Outliers,
    rng: &mut ChaCha8Rng,
) -> Vec<(usize, usize)> {
    let mut visible: Vec<(usize, usize)> = (0..tracks.views())
        .flat_map(|i| {
            tracks
                .view_observations(i)
                .map(move |(j, _)| (i, j))
                .collect::<Vec<_>>()
        })
        .collect();
    let count = ((outliers.fraction * visible.len() as f64).round() as usize).min(visible.len());
    // Partial Fisher–Yates: the first `count` entries become a uniform sample without replacement.
    for k in 0..count {
        let pick = k + index(rng, visible.len() - k);
        visible.swap(k, pick);
    }
    let mut chosen: Vec<(usize, usize)> = visible[..count].to_vec();
    chosen.sort_unstable();
    let m = outliers.magnitude_px;
    for &(i, j) in &chosen {
        let angle = uniform(rng, 0.0, std::f64::consts::TAU);
        let r = uniform(rng, 0.25 * m * m, m * m).sqrt();
        let base = clean
            .get(i, j)
            .expect("outliers are chosen among visible entries");
        tracks.set(i, j, base + Vec2::new(angle.cos(), angle.sin()) * r);
    }
    chosen
}

#[cfg(test)]
mod tests {
    use super::super::sample::{stream, Stage};
    use super::*;

    fn grid(m: usize, n: usize) -> Tracks {
        let mut t = Tracks::new(m, n);
        for i in 0..m {
            for j in 0..n {
                t.set(i, j, Vec2::new(i as f64, j as f64));
            }
        }
        t
    }

    #[test]
    fn noise_statistics() {
        let clean = grid(20, 1000);
        // Each law with its standard deviation and the largest offset it can give.
        for (noise, sigma, bound) in [
            (Noise::Gaussian { sigma: 0.7 }, 0.7, f64::INFINITY),
            (Noise::Uniform { half_width: 2.0 }, 2.0 / 3f64.sqrt(), 2.0),
        ] {
            let noisy = add_noise(&clean, &noise, &mut stream(5, Stage::Noise));
            let (mut s, mut s2, mut amax) = (0.0, 0.0, 0.0f64);
            for i in 0..20 {
                for j in 0..1000 {
                    let d = noisy.get(i, j).unwrap() - clean.get(i, j).unwrap();
                    s += d.x + d.y;
                    s2 += d.norm_squared();
                    amax = amax.max(d.amax());
                }
            }
            let n = 40_000.0;
            let sd = (s2 / n).sqrt();
            assert!((sd / sigma - 1.0).abs() < 0.02, "{sd} vs {sigma}");
            assert!((s / n).abs() < 0.05 * sigma);
            assert!(amax <= bound, "{amax} > {bound}");
        }
        assert_eq!(
            add_noise(&clean, &Noise::None, &mut stream(5, Stage::Noise)),
            clean
        );
    }

    #[test]
    fn outlier_count_and_size() {
        let clean = grid(5, 101);
        let mut tracks = clean.clone();
        tracks.clear(0, 0);
        let o = Outliers {
            fraction: 0.1,
            magnitude_px: 30.0,
        };
        let chosen = add_outliers(&mut tracks, &clean, &o, &mut stream(2, Stage::Outliers));
        assert_eq!(chosen.len(), 50); // round(0.1 · 504) = 50
        assert!(chosen.windows(2).all(|w| w[0] < w[1]));
        assert!(!chosen.contains(&(0, 0)));
        for i in 0..5 {
            for j in 0..101 {
                if let (Some(a), Some(b)) = (tracks.get(i, j), clean.get(i, j)) {
                    let d = (a - b).norm();
                    if chosen.contains(&(i, j)) {
                        assert!((15.0 - 1e-9..=30.0 + 1e-9).contains(&d));
                    } else {
                        assert_eq!(d, 0.0);
                    }
                }
            }
        }
    }
}
