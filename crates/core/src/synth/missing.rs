//! Visibility patterns (missing data); see [`Missing`] for the definitions.

use super::options::Missing;
use super::sample::{index, uniform};
use crate::tracks::Tracks;
use rand_chacha::ChaCha8Rng;

/// The visibility mask of `missing` for `views × tracks` entries, view-major (`true` = seen).
/// Every track is seen in at least `min(2, views)` views.
pub(crate) fn visibility(
    missing: &Missing,
    views: usize,
    tracks: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<bool> {
    let mut seen = vec![true; views * tracks];
    match *missing {
        Missing::None => {}
        Missing::Random { fraction } => {
            let target = (fraction * (views * tracks) as f64).round() as usize;
            let mut order: Vec<usize> = (0..views * tracks).collect();
            for k in (1..order.len()).rev() {
                order.swap(k, index(rng, k + 1));
            }
            let mut length = vec![views; tracks];
            let mut removed = 0;
            for e in order {
                if removed == target {
                    break;
                }
                let j = e % tracks;
                if length[j] > 2 {
                    seen[e] = false;
                    length[j] -= 1;
                    removed += 1;
                }
            }
        }
        Missing::TrackLike { mean_length } => {
            // G geometric on {0, 1, …} with mean (1 − p)/p = mean_length − 2.
            let p = 1.0 / (mean_length - 1.0);
            for j in 0..tracks {
                let g = if p >= 1.0 {
                    0.0
                } else {
                    let u = 1.0 - uniform(rng, 0.0, 1.0); // (0, 1]
                    (u.ln() / (1.0 - p).ln()).floor()
                };
                let len = views.min(2 + g.min(views as f64) as usize);
                let start = index(rng, views - len + 1);
                for i in 0..views {
                    seen[i * tracks + j] = (start..start + len).contains(&i);
                }
            }
        }
    }
    seen
}

/// Clear the entries of `tracks` that `seen` (view-major) marks as missing.
pub(crate) fn apply(tracks: &mut Tracks, seen: &[bool]) {
    let n = tracks.tracks();
    for (e, &s) in seen.iter().enumerate() {
        if !s {
            tracks.clear(e / n, e % n);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::sample::{stream, Stage};
    use super::*;

    fn lengths(seen: &[bool], m: usize, n: usize) -> Vec<usize> {
        (0..n)
            .map(|j| (0..m).filter(|&i| seen[i * n + j]).count())
            .collect()
    }

    #[test]
    fn random_fraction_is_exact_and_keeps_two_views() {
        let (m, n) = (8, 300);
        for fraction in [0.0, 0.3, 0.5, 0.75] {
            let seen = visibility(
                &Missing::Random { fraction },
                m,
                n,
                &mut stream(3, Stage::Missing),
            );
            let missing = seen.iter().filter(|s| !**s).count();
            assert_eq!(missing, (fraction * (m * n) as f64).round() as usize);
            assert!(lengths(&seen, m, n).iter().all(|&l| l >= 2));
        }
    }

    #[test]
    fn track_like_is_consecutive_with_the_right_mean() {
        let (m, n) = (40, 4000);
        let seen = visibility(
            &Missing::TrackLike { mean_length: 6.0 },
            m,
            n,
            &mut stream(4, Stage::Missing),
        );
        let ls = lengths(&seen, m, n);
        assert!(ls.iter().all(|&l| l >= 2));
        let mean = ls.iter().sum::<usize>() as f64 / n as f64;
        assert!((mean - 6.0).abs() < 0.3, "mean length {mean}");
        for j in 0..n {
            let views: Vec<usize> = (0..m).filter(|&i| seen[i * n + j]).collect();
            assert!(
                views.windows(2).all(|w| w[1] == w[0] + 1),
                "track {j} is not consecutive"
            );
        }
        // Every view is used by some track.
        assert!((0..m).all(|i| (0..n).any(|j| seen[i * n + j])));
        // Short sequences truncate at m.
        let seen = visibility(
            &Missing::TrackLike { mean_length: 50.0 },
            3,
            100,
            &mut stream(4, Stage::Missing),
        );
        assert!(lengths(&seen, 3, 100).iter().all(|&l| (2..=3).contains(&l)));
        let seen = visibility(
            &Missing::TrackLike { mean_length: 2.0 },
            5,
            100,
            &mut stream(4, Stage::Missing),
        );
        assert!(lengths(&seen, 5, 100).iter().all(|&l| l == 2));
    }
}
