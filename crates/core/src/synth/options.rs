//! Options shared by every generator: sizes, image noise, gross outliers, missing data, seed.
//!
//! Every field that a protocol has a default for is an `Option`: `None` means "the protocol's
//! default" (see each generator's documentation), so `SynthOptions::default()` reproduces each
//! protocol's published setting.

use crate::error::{MvgError, Result};

/// Per-coordinate image noise added to the clean projections (pixels).
///
/// Noise is independent across coordinates and observations. The per-coordinate standard
/// deviation is [`Noise::sigma`]: `σ` for Gaussian noise, `h / √3` for uniform noise on `[−h, h]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Noise {
    /// No noise: the measured tracks equal the clean projections (outliers aside).
    #[default]
    None,
    /// Zero-mean Gaussian noise of standard deviation `sigma` px on each coordinate.
    Gaussian {
        /// Standard deviation per coordinate (px), `≥ 0`.
        sigma: f64,
    },
    /// Uniform noise on `[−half_width, half_width]` px on each coordinate ("±h pixel noise").
    Uniform {
        /// Half width of the interval (px), `≥ 0`.
        half_width: f64,
    },
}

impl Noise {
    /// Per-coordinate standard deviation: `σ` (Gaussian), `h/√3` (uniform), `0` (none).
    pub fn sigma(&self) -> f64 {
        match *self {
            Noise::None => 0.0,
            Noise::Gaussian { sigma } => sigma,
            Noise::Uniform { half_width } => half_width / 3f64.sqrt(),
        }
    }

    /// The level as the protocols quote it: `σ` for Gaussian, the half width `h` for uniform
    /// ("±h px"), `0` for none.
    pub fn level(&self) -> f64 {
        match *self {
            Noise::None => 0.0,
            Noise::Gaussian { sigma } => sigma,
            Noise::Uniform { half_width } => half_width,
        }
    }

    /// The same kind of noise at another [`Noise::level`] (`Noise::None` becomes Gaussian).
    pub fn with_level(&self, level: f64) -> Noise {
        match self {
            Noise::Uniform { .. } => Noise::Uniform { half_width: level },
            Noise::None | Noise::Gaussian { .. } => Noise::Gaussian { sigma: level },
        }
    }

    pub(crate) fn validate(&self) -> Result<()> {
        let l = self.level();
        if !l.is_finite() || l < 0.0 {
            return Err(MvgError::argument(
                "noise",
                format!("the noise level must be finite and ≥ 0, got {l}"),
            ));
        }
        Ok(())
    }
}

/// Gross outliers: a fraction of the observed entries is replaced by grossly displaced points.
///
/// Exactly `round(fraction · V)` of the `V` visible observations (after missing data) are chosen
/// uniformly without replacement; each is moved from its clean projection by a vector of uniform
/// direction whose length is uniform in area over the annulus `magnitude_px / 2 ≤ ‖d‖ ≤
/// magnitude_px` (so every outlier is off by at least half the magnitude). They are listed in
/// [`crate::synth::Scene::outliers`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outliers {
    /// Fraction of the visible observations to corrupt, in `[0, 1]`. Default `0`.
    pub fraction: f64,
    /// Largest displacement (px), `> 0`. Default `50`.
    pub magnitude_px: f64,
}

impl Default for Outliers {
    fn default() -> Self {
        Self {
            fraction: 0.0,
            magnitude_px: 50.0,
        }
    }
}

impl Outliers {
    /// No outliers (the default).
    pub fn none() -> Self {
        Self::default()
    }

    pub(crate) fn validate(&self) -> Result<()> {
        if !(0.0..=1.0).contains(&self.fraction) {
            return Err(MvgError::argument(
                "outliers",
                format!("fraction must be in [0, 1], got {}", self.fraction),
            ));
        }
        if !self.magnitude_px.is_finite() || self.magnitude_px <= 0.0 {
            return Err(MvgError::argument(
                "outliers",
                format!(
                    "magnitude must be finite and > 0 px, got {}",
                    self.magnitude_px
                ),
            ));
        }
        Ok(())
    }
}

/// Which observations are missing. Every pattern keeps each track in at least 2 views.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Missing {
    /// Complete tracks (the default).
    #[default]
    None,
    /// Remove exactly `round(fraction · m · n)` entries chosen uniformly at random, skipping any
    /// entry whose removal would leave its track in fewer than 2 views. Requires
    /// `fraction ≤ 1 − 2/m` (otherwise the ≥ 2 views rule cannot hold).
    Random {
        /// Fraction of the `m × n` entries to remove.
        fraction: f64,
    },
    /// Track-like visibility, as a feature tracker produces: each track has a length
    /// `L = min(m, 2 + G)` with `G` geometric of mean `mean_length − 2` (so the mean is
    /// `mean_length` before the truncation at `m`), starts at a view uniform in `0..=m−L`,
    /// is seen in the `L` consecutive views from there and in no other.
    TrackLike {
        /// Mean track length in views, `≥ 2`.
        mean_length: f64,
    },
}

impl Missing {
    /// The pattern the front ends ask for: a random `fraction` of entries, or track-like
    /// visibility with `mean_length` views per track, or none. Both at once is an error.
    pub fn from_options(fraction: Option<f64>, mean_length: Option<f64>) -> Result<Self> {
        match (fraction, mean_length) {
            (Some(_), Some(_)) => Err(MvgError::argument(
                "missing",
                "ask for random missing entries or track-like visibility, not both",
            )),
            (Some(fraction), None) => Ok(Missing::Random { fraction }),
            (None, Some(mean_length)) => Ok(Missing::TrackLike { mean_length }),
            (None, None) => Ok(Missing::None),
        }
    }

    pub(crate) fn validate(&self, views: usize) -> Result<()> {
        match *self {
            Missing::None => Ok(()),
            Missing::Random { fraction } => {
                if views < 2 {
                    return Err(MvgError::argument(
                        "missing",
                        "missing data needs at least 2 views",
                    ));
                }
                let max = 1.0 - 2.0 / views as f64;
                if !fraction.is_finite() || fraction < 0.0 || fraction > max + 1e-12 {
                    return Err(MvgError::argument(
                        "missing",
                        format!(
                            "fraction must be in [0, 1 − 2/m] = [0, {max:.4}] so that every track stays in ≥ 2 of the \
                             {views} views, got {fraction}"
                        ),
                    ));
                }
                Ok(())
            }
            Missing::TrackLike { mean_length } => {
                if views < 2 {
                    return Err(MvgError::argument(
                        "missing",
                        "missing data needs at least 2 views",
                    ));
                }
                if !mean_length.is_finite() || mean_length < 2.0 {
                    return Err(MvgError::argument(
                        "missing",
                        format!(
                            "mean track length must be finite and ≥ 2 views, got {mean_length}"
                        ),
                    ));
                }
                Ok(())
            }
        }
    }
}

/// Largest `views × points` a generator accepts (the size of a real data set is far below).
pub const MAX_SCENE_ENTRIES: usize = 50_000_000;

/// Options common to all generators.
///
/// `views`, `points` and `noise` left at `None` take the protocol's default; `outliers` and
/// `missing` default to none; `seed` defaults to 0. The same options and seed always give the
/// same scene, whatever the platform or thread count.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SynthOptions {
    /// Number of views `m` (`None`: the protocol's default).
    pub views: Option<usize>,
    /// Number of points (tracks) `n` (`None`: the protocol's default).
    pub points: Option<usize>,
    /// Image noise (`None`: the protocol's default kind and level).
    pub noise: Option<Noise>,
    /// Gross outliers (default none).
    pub outliers: Outliers,
    /// Missing data (default none: complete tracks).
    pub missing: Missing,
    /// Seed of the random streams.
    pub seed: u64,
}

impl SynthOptions {
    /// Defaults with the given seed.
    pub fn seeded(seed: u64) -> Self {
        Self {
            seed,
            ..Self::default()
        }
    }

    /// Set the number of views.
    pub fn with_views(mut self, views: usize) -> Self {
        self.views = Some(views);
        self
    }

    /// Set the number of points.
    pub fn with_points(mut self, points: usize) -> Self {
        self.points = Some(points);
        self
    }

    /// Set the noise.
    pub fn with_noise(mut self, noise: Noise) -> Self {
        self.noise = Some(noise);
        self
    }

    /// Set the outliers.
    pub fn with_outliers(mut self, outliers: Outliers) -> Self {
        self.outliers = outliers;
        self
    }

    /// Set the missing-data pattern.
    pub fn with_missing(mut self, missing: Missing) -> Self {
        self.missing = missing;
        self
    }

    /// Fill the defaults of one protocol and check every value.
    ///
    /// `views` and `points` give the protocol's defaults and smallest admissible values.
    pub(crate) fn resolve(&self, views: Limits, points: Limits, noise: Noise) -> Result<Resolved> {
        let m = self.views.unwrap_or(views.default);
        let n = self.points.unwrap_or(points.default);
        if m < views.min || views.max.is_some_and(|max| m > max) {
            let range = match views.max {
                Some(max) if max == views.min => format!("exactly {max}"),
                Some(max) => format!("{} to {max}", views.min),
                None => format!("at least {}", views.min),
            };
            return Err(MvgError::argument(
                "views",
                format!("this protocol needs {range} views, got {m}"),
            ));
        }
        if n < points.min || points.max.is_some_and(|max| n > max) {
            return Err(MvgError::argument(
                "points",
                format!(
                    "this protocol needs at least {} points, got {n}",
                    points.min
                ),
            ));
        }
        if m.checked_mul(n).is_none_or(|e| e > MAX_SCENE_ENTRIES) {
            return Err(MvgError::argument(
                "points",
                format!(
                    "{m} views × {n} points exceeds the limit of {MAX_SCENE_ENTRIES} observations"
                ),
            ));
        }
        let noise = self.noise.unwrap_or(noise);
        noise.validate()?;
        self.outliers.validate()?;
        self.missing.validate(m)?;
        Ok(Resolved {
            views: m,
            points: n,
            noise,
            outliers: self.outliers,
            missing: self.missing,
            seed: self.seed,
        })
    }
}

/// Default and admissible range of a count.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Limits {
    pub default: usize,
    pub min: usize,
    pub max: Option<usize>,
}

impl Limits {
    /// Default `default`, at least `min`, no upper bound.
    pub(crate) fn at_least(default: usize, min: usize) -> Self {
        Self {
            default,
            min,
            max: None,
        }
    }

    /// Exactly `n`.
    pub(crate) fn exactly(n: usize) -> Self {
        Self {
            default: n,
            min: n,
            max: Some(n),
        }
    }
}

/// Options with every default filled in and checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Resolved {
    pub views: usize,
    pub points: usize,
    pub noise: Noise,
    pub outliers: Outliers,
    pub missing: Missing,
    pub seed: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_limits() {
        let o = SynthOptions::seeded(3);
        let r = o
            .resolve(
                Limits::at_least(10, 2),
                Limits::at_least(50, 6),
                Noise::Gaussian { sigma: 1.0 },
            )
            .unwrap();
        assert_eq!((r.views, r.points, r.seed), (10, 50, 3));
        assert_eq!(r.noise, Noise::Gaussian { sigma: 1.0 });
        let accepts = |opts: SynthOptions| {
            opts.resolve(
                Limits::at_least(10, 2),
                Limits::at_least(50, 6),
                Noise::None,
            )
            .is_ok()
        };
        assert!(!accepts(o.with_views(0)));
        assert!(!accepts(o.with_points(5)));
        assert!(o
            .with_views(3)
            .resolve(Limits::exactly(2), Limits::at_least(50, 6), Noise::None)
            .is_err());
        assert!(!accepts(o.with_noise(Noise::Gaussian { sigma: -1.0 })));
        assert!(!accepts(o.with_missing(Missing::Random { fraction: 0.9 })));
        assert!(accepts(o.with_missing(Missing::Random { fraction: 0.8 })));
        assert!(!accepts(
            o.with_missing(Missing::TrackLike { mean_length: 1.5 })
        ));
        assert!(!accepts(o.with_outliers(Outliers {
            fraction: 1.5,
            magnitude_px: 10.0
        })));
        assert!(
            !accepts(o.with_views(100_000).with_points(100_000)),
            "too large a scene"
        );
        assert!(Missing::from_options(Some(0.1), Some(3.0)).is_err());
        assert_eq!(Missing::from_options(None, None).unwrap(), Missing::None);
    }

    #[test]
    fn noise_sigma_and_level() {
        assert_eq!(Noise::Gaussian { sigma: 2.0 }.sigma(), 2.0);
        assert!(
            (Noise::Uniform {
                half_width: 3f64.sqrt()
            }
            .sigma()
                - 1.0)
                .abs()
                < 1e-15
        );
        assert_eq!(
            Noise::Uniform { half_width: 1.0 }.with_level(2.0),
            Noise::Uniform { half_width: 2.0 }
        );
        assert_eq!(Noise::None.with_level(0.5), Noise::Gaussian { sigma: 0.5 });
        assert_eq!(Noise::None.sigma(), 0.0);
    }
}
