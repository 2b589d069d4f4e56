//! The relief test of the parallax gate: where a match sits along its epipolar line, read as
//! relative affine structure about the inliers' best plane.
//!
//! **Structure along the line.** With `P_i = [I | 0]` and `P_j = [H | e_j]`, where `H` is any
//! homography with `F ≃ [e_j]× H`, every world point is `X = (x̃_i; ρ)` and its images obey
//! `λ x̃_j = H x̃_i + ρ e_j` (`x̃` with last coordinate 1). Crossing with `x̃_j`,
//!
//! ```text
//!     ρ = −((x̃_j × H x̃_i) · (x̃_j × e_j)) / ‖x̃_j × e_j‖² ,
//! ```
//!
//! the relative affine structure of Shashua and Navab. Another plane, `H − e_j vᵀ`, adds
//! `vᵀ x̃_i` to every `ρ`; in a metric frame `ρ = aᵀ K_i⁻¹ x̃_i + b / Z_i`, the inverse depth up
//! to an affine function of the image position. So the residual of `ρ` after its
//! least-squares affine fit `ρ ≈ c₀ + c₁ u + c₂ v` over the inliers is the scene's relief about
//! its best plane, and the inliers fill a band of it, as wide as the scene is deep. The plane
//! used is `H = −[e_j]× F` (valid because `Fᵀ e_j = 0`); the fit removes the choice.
//!
//! **What it catches.** A gross outlier whose partner happens to fall within the threshold of
//! its epipolar line sits anywhere along that line: its `ρ` is spread over the whole image
//! width, mostly far outside the band. The depth ratio `μ` of the parallax gate misses it when
//! the epipoles are far away (lateral motion, `μ ≈ 1` for every match), where the position
//! along the line is the only trace of depth. The same rule as for `μ` applies: the band is
//! the 2–98 % range of the inliers' residuals widened on each side by its own width, and a
//! match is rejected only when it lies outside by more than `κ` standard deviations of its
//! `ρ` (first order in the image noise). The plane is fitted twice, the second time without
//! the inliers outside the first band, so that a few accepted outliers do not tilt it.
//!
//! **Only where outliers are expected.** Real scenes have tails of relief — a few near points
//! in front of a façade lie well beyond the bulk's band (three of the 344 matches of house
//! views 2–4). Such a match is rejected only when it is also more likely an accepted outlier
//! than an inlier at its relief (`Contamination`): the expected number of accepted outliers
//! there, estimated from the near misses and the outliers' own relief, exceeds the number of
//! other inliers there. Without outliers nothing is rejected; an isolated match far outside
//! the band, among many outliers, is.

use super::two_view::TwoViewData;
use crate::geom::{hom, Mat3, Vec2, Vec3};
use nalgebra::{Matrix3, Vector3};

/// Step (standardized units, coordinates of order one) of the central differences that give
/// the sensitivity of `ρ` to the image points; the truncation error is `O(step²)`.
const DIFFERENCE_STEP: f64 = 1e-6;

/// The relative affine structure of one match and its standard deviation.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Structure {
    /// The standardized view-`i` point.
    pub xi: Vec2,
    /// `ρ`.
    pub rho: f64,
    /// Its standard deviation from the image noise.
    pub sd: f64,
}

/// The epipolar geometry the structure is measured in: `H = −[e_j]× F` and `e_j`.
pub(crate) struct Plane {
    h: Mat3,
    e_j: Vec3,
}

impl Plane {
    /// The reference plane of a unit `f` with unit left epipole `e_j` (`fᵀ e_j = 0`).
    pub(crate) fn new(f: &Mat3, e_j: &Vec3) -> Self {
        Self {
            h: -e_j.cross_matrix() * f,
            e_j: *e_j,
        }
    }

    /// `ρ` of the standardized match `a ↔ b`; `None` at the epipole `e_j`.
    fn rho(&self, a: &Vec2, b: &Vec2) -> Option<f64> {
        let (a, b) = (hom(a), hom(b));
        let c = b.cross(&self.e_j);
        let c2 = c.norm_squared();
        (c2 > 0.0).then(|| -b.cross(&(self.h * a)).dot(&c) / c2)
    }

    /// `ρ` of match `k` with its standard deviation: σ per coordinate (`σ² s²` in
    /// standardized units) through the central-difference gradient in both images.
    pub(crate) fn measure(&self, data: &TwoViewData, k: usize) -> Option<Structure> {
        let (a, b) = (data.x[0][k], data.x[1][k]);
        let rho = self.rho(&a, &b)?;
        let sigma2 = 1.0 / data.inv_sigma2;
        let derivative = |shift_a: Vec2, shift_b: Vec2| -> Option<f64> {
            let up = self.rho(&(a + shift_a), &(b + shift_b))?;
            let down = self.rho(&(a - shift_a), &(b - shift_b))?;
            Some((up - down) / (2.0 * DIFFERENCE_STEP))
        };
        let h = DIFFERENCE_STEP;
        let zero = Vec2::zeros();
        let da = [
            derivative(Vec2::new(h, 0.0), zero)?,
            derivative(Vec2::new(0.0, h), zero)?,
        ];
        let db = [
            derivative(zero, Vec2::new(h, 0.0))?,
            derivative(zero, Vec2::new(0.0, h))?,
        ];
        let var = sigma2
            * (data.s2[0] * (da[0] * da[0] + da[1] * da[1])
                + data.s2[1] * (db[0] * db[0] + db[1] * db[1]));
        (rho.is_finite() && var.is_finite()).then(|| Structure {
            xi: a,
            rho,
            sd: var.sqrt(),
        })
    }
}

/// The inliers' best plane in `ρ` and the band of their relief about it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ReliefBand {
    /// `ρ ≈ c₀ + c₁ u + c₂ v` (standardized view-`i` coordinates).
    plane: Vector3<f64>,
    /// Lower end of the band of residuals.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// The quantile range of the residuals, before the margins.
    pub spread: f64,
}

impl ReliefBand {
    /// The band from the structure of the well-conditioned inliers: a least-squares plane,
    /// the band of the residuals (quantiles `q` widened by `margin` times their range), then
    /// the plane and band again from the residuals inside the first band. `None` with fewer
    /// than `min_support` samples or a singular fit (all points on one image line).
    pub(crate) fn fit(
        samples: &[Structure],
        quantiles: (f64, f64),
        margin: f64,
        min_support: usize,
    ) -> Option<Self> {
        if samples.len() < min_support {
            return None;
        }
        let first = Self::fit_once(samples.iter(), quantiles, margin)?;
        let inside: Vec<&Structure> = samples
            .iter()
            .filter(|s| (first.lo..=first.hi).contains(&first.residual(s)))
            .collect();
        if inside.len() < min_support {
            return Some(first);
        }
        Self::fit_once(inside.into_iter(), quantiles, margin)
    }

    fn fit_once<'a>(
        samples: impl Iterator<Item = &'a Structure> + Clone,
        quantiles: (f64, f64),
        margin: f64,
    ) -> Option<Self> {
        let (mut normal, mut rhs) = (Matrix3::zeros(), Vector3::zeros());
        for s in samples.clone() {
            let row = Vector3::new(1.0, s.xi.x, s.xi.y);
            normal += row * row.transpose();
            rhs += row * s.rho;
        }
        let plane = normal.cholesky()?.solve(&rhs);
        let mut band = Self {
            plane,
            lo: 0.0,
            hi: 0.0,
            spread: 0.0,
        };
        let mut residuals: Vec<f64> = samples.map(|s| band.residual(s)).collect();
        residuals.sort_by(f64::total_cmp);
        let (q_lo, q_hi) = (
            super::parallax::quantile(&residuals, quantiles.0),
            super::parallax::quantile(&residuals, quantiles.1),
        );
        band.spread = q_hi - q_lo;
        band.lo = q_lo - margin * band.spread;
        band.hi = q_hi + margin * band.spread;
        Some(band)
    }

    /// The relief of `s`: its `ρ` less the plane's at its position.
    pub(crate) fn residual(&self, s: &Structure) -> f64 {
        s.rho - self.plane.dot(&Vector3::new(1.0, s.xi.x, s.xi.y))
    }

    /// `s` lies outside the band by more than `kappa` of its standard deviations.
    pub(crate) fn excludes(&self, s: &Structure, kappa: f64) -> bool {
        let r = self.residual(s);
        r + kappa * s.sd < self.lo || r - kappa * s.sd > self.hi
    }
}

/// How likely a match at a given relief is an accepted outlier rather than an inlier: the
/// mixture of the inliers' relief and the outliers' along the epipolar lines.
///
/// Outliers that fall within the threshold of their epipolar line are as many as those just
/// beyond it: for a distance spread evenly near zero, the matches in `(t, √reach · t]` number
/// `√reach − 1` times the accepted ones. The accepted ones sit along the lines as the
/// outliers do, so their relief follows the outliers' (all non-inliers, measured the same
/// way). A match is *contaminant-dominated* at relief `r` when the expected number of accepted
/// outliers within `±w` of `r`, `c · N_out(r) / N_out`, exceeds the number of other inliers
/// there, `N_in(r)`: it is then more likely an outlier than an inlier. On data without
/// outliers `c = 0` and no match is.
pub(crate) struct Contamination {
    /// `c`, the expected number of accepted outliers.
    expected: f64,
    /// The outliers' relief, sorted.
    outliers: Vec<f64>,
    /// The inliers' relief, sorted.
    inliers: Vec<f64>,
    /// The half-width `w` of the window.
    window: f64,
}

impl Contamination {
    /// From the count of near misses (tested, not inliers, within `√reach` times the inlier
    /// threshold), the relief of the inliers and of the outliers, and the window half-width.
    pub(crate) fn new(
        near_misses: usize,
        reach: f64,
        mut inliers: Vec<f64>,
        mut outliers: Vec<f64>,
        window: f64,
    ) -> Self {
        inliers.sort_by(f64::total_cmp);
        outliers.sort_by(f64::total_cmp);
        Self {
            expected: near_misses as f64 / (reach.sqrt() - 1.0).max(f64::MIN_POSITIVE),
            outliers,
            inliers,
            window,
        }
    }

    /// Values of `sorted` within the window about `r`.
    fn around(&self, sorted: &[f64], r: f64) -> usize {
        let lo = sorted.partition_point(|v| *v < r - self.window);
        let hi = sorted.partition_point(|v| *v <= r + self.window);
        hi - lo
    }

    /// A match at relief `r` (itself among the inliers when `is_inlier`, else among the
    /// outliers) is more likely an accepted outlier than an inlier.
    pub(crate) fn dominates(&self, r: f64, is_inlier: bool) -> bool {
        let own = usize::from(is_inlier);
        let others_in = self.around(&self.inliers, r).saturating_sub(own);
        let out = self.around(&self.outliers, r).saturating_sub(1 - own);
        let total_out = self.outliers.len().saturating_sub(1 - own);
        total_out > 0 && self.expected * out as f64 / total_out as f64 > others_in as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::fundamental::normalize_fundamental;
    use crate::tensor::fundamental_from_cameras;
    use nalgebra::Matrix3x4;

    /// Another frame of the same `F` maps `(x̃_i; ρ)` to `(x̃_i; α ρ + vᵀ x̃_i)`: the measured
    /// `ρ` is affine in the true one and the image position, with one `α`, `v` for all points,
    /// and it scales with `F`.
    #[test]
    fn rho_is_the_fourth_coordinate_of_the_canonical_reconstruction_up_to_the_frame() {
        let h = Mat3::new(0.9, 0.1, 0.2, -0.05, 1.1, 0.1, 0.02, 0.01, 1.0);
        let e = Vec3::new(0.3, -0.2, 1.0);
        let pj = Matrix3x4::from_fn(|r, c| if c < 3 { h[(r, c)] } else { e[r] });
        let pi = Matrix3x4::from_fn(|r, c| if r == c { 1.0 } else { 0.0 });
        let f = normalize_fundamental(&fundamental_from_cameras(&pi, &pj));
        let svd = f.svd(true, false);
        let (u, s) = (svd.u.unwrap(), svd.singular_values);
        let k0 = (0..3).min_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap();
        let e_j: Vec3 = u.column(k0).into_owned();
        let plane = Plane::new(&f, &e_j);
        let obs: Vec<(Vec2, f64, f64)> = [
            (Vec2::new(0.1, -0.3), 0.5),
            (Vec2::new(-0.7, 0.4), -1.2),
            (Vec2::new(0.9, 0.8), 2.0),
            (Vec2::new(0.3, 0.6), 0.1),
            (Vec2::new(-0.2, -0.9), 1.4),
        ]
        .iter()
        .map(|&(x, rho)| {
            let xj = h * hom(&x) + e * rho;
            let xj = Vec2::new(xj.x / xj.z, xj.y / xj.z);
            (x, rho, plane.rho(&x, &xj).unwrap())
        })
        .collect();
        let (x, _, m) = obs[0];
        let xj = h * hom(&x) + e * obs[0].1;
        let xj = Vec2::new(xj.x / xj.z, xj.y / xj.z);
        let doubled = Plane::new(&(f * 2.0), &e_j).rho(&x, &xj).unwrap();
        assert!((doubled - 2.0 * m).abs() < 1e-12);
        // measured = α ρ + c₀ + c₁ u + c₂ v from four points; the fifth is predicted.
        let a = nalgebra::Matrix4::from_fn(|r, c| {
            let (x, rho, _) = obs[r];
            [rho, 1.0, x.x, x.y][c]
        });
        let b = nalgebra::Vector4::from_fn(|r, _| obs[r].2);
        let coef = a.lu().solve(&b).unwrap();
        assert!(coef[0].abs() > 1e-3, "ρ must carry the structure: {coef:?}");
        let (x, rho, m) = obs[4];
        let predicted = coef.dot(&nalgebra::Vector4::new(rho, 1.0, x.x, x.y));
        assert!((predicted - m).abs() < 1e-9, "{predicted} vs {m}");
    }

    #[test]
    fn the_band_ignores_a_few_far_samples_and_excludes_them() {
        // Relief in [0, 0.1] on the plane ρ = 1 + 0.5 u − 0.2 v, plus three samples far off.
        let mut samples: Vec<Structure> = (0..200)
            .map(|k| {
                let t = k as f64;
                let xi = Vec2::new((t * 0.37).sin(), (t * 0.71).cos());
                let relief = 0.1 * ((t * 0.13).sin() * 0.5 + 0.5);
                Structure {
                    xi,
                    rho: 1.0 + 0.5 * xi.x - 0.2 * xi.y + relief,
                    sd: 1e-3,
                }
            })
            .collect();
        for (k, off) in [(0usize, 3.0), (1, -2.5), (2, 4.0)] {
            samples[k].rho += off;
        }
        let band = ReliefBand::fit(&samples, (0.02, 0.98), 1.0, 20).unwrap();
        assert!(band.hi - band.lo < 0.35, "{band:?}");
        assert!((0..3).all(|k| band.excludes(&samples[k], 4.0)));
        assert!(samples[3..].iter().all(|s| !band.excludes(s, 4.0)));
        assert!(ReliefBand::fit(&samples[..10], (0.02, 0.98), 1.0, 20).is_none());
    }

    #[test]
    fn contamination_needs_outliers_and_isolation() {
        let inliers: Vec<f64> = (0..100)
            .map(|k| k as f64 * 0.01)
            .chain([3.0, 3.05])
            .collect();
        let outliers: Vec<f64> = (0..400).map(|k| -10.0 + k as f64 * 0.05).collect();
        let c = Contamination::new(10, 9.0, inliers.clone(), outliers.clone(), 0.2);
        // Isolated far from the other inliers: an accepted outlier more likely than not.
        assert!(c.dominates(-5.0, true));
        // Inside the inliers' bulk, or next to another inlier far out: an inlier.
        assert!(!c.dominates(0.5, true));
        assert!(!c.dominates(3.0, true));
        // No near misses: no outliers expected among the inliers, nothing dominated.
        let clean = Contamination::new(0, 9.0, inliers, outliers, 0.2);
        assert!(!clean.dominates(-5.0, true));
    }
}
