//! The parallax gate: rejecting matches that satisfy the epipolar constraint only through the
//! singular branches of the epipolar variety.
//!
//! **The branches.** The epipolar variety `x_jᵀ F x_i = 0` contains the two planes
//! `{(e_i, x_j)}` and `{(x_i, e_j)}` (`F e_i = 0`, `Fᵀ e_j = 0`): a match whose view-`i`
//! point lies within the noise of `e_i` has a small Sampson — and exact geometric — error
//! whatever its view-`j` point. No residual threshold rejects such a match, yet it pulls the
//! epipole strongly: its epipolar constraint changes by a full pixel per pixel of epipole
//! motion, while a true match changes by only the fraction `|1 − Z_j/Z_i|` of it (pure
//! translation), small when the camera moves towards the scene. A few gross outliers near
//! an epipole (forward motion, epipole inside the image) thus bias `F` markedly.
//!
//! **Relative depth.** For cameras `P_i = K_i [I | 0]`, `P_j = K_j [R | t]`, with
//! `F = K_j⁻ᵀ [t]× R K_i⁻¹` and `e_j = K_j t`, a world point `X` of depths `Z_i`, `Z_j` has
//! images `x̃_i = K_i X / Z_i`, `x̃_j = K_j (R X + t) / Z_j` (last coordinate 1), and since
//! `(K a) × (K b) = det(K) K⁻ᵀ (a × b)`,
//!
//! ```text
//!     e_j × x̃_j = det(K_j) · (Z_i / Z_j) · F x̃_i .
//! ```
//!
//! The two lines through `e_j` coincide, and the ratio of their magnitudes is the depth ratio
//! `λ = Z_i / Z_j` up to one constant common to all matches (the scales of `F` and `e_j`) —
//! the projective depth ratio of Sturm & Triggs, exact for any rotation and intrinsics. Its
//! sign is the oriented epipolar constraint (Chum, Werner & Matas 2004): the same for every
//! point in front of both cameras. The branches are its extremes: `x_i → e_i` with
//! `x_j ≠ e_j` gives `λ → ∞` (`Z_j = 0`: a world point at camera centre `j`, the only point
//! of the baseline seen away from `e_j`), `x_j → e_j` with `x_i ≠ e_i` gives `λ → 0`
//! (`Z_i = 0`). `μ = 1/λ = Z_j/Z_i = r₃ᵀ K_i⁻¹ x̃_i + t_z / Z_i` is affine in the inverse
//! depth, so over a scene of bounded depth the inliers' `μ` fill a bounded band.
//!
//! **Rules** ([`GateRules`]). [`GateRules::Cheirality`] runs only the orientation test (step
//! 3's sign condition, on the inliers whose sign is determined beyond `κ` standard deviations
//! — no band): it is principled, since no real correspondence lies behind a camera. The
//! relative-depth band (steps 2–3) and the relief test (step 4) depend on tuned constants;
//! [`GateRules::DepthAndRelief`] adds them, and is the default because a sweep on scenes
//! they were never tuned on shows their gain (the figures are in [`GateRules`]).
//!
//! **The test.** On the consensus inliers, with `N = ‖e_j × x̃_j‖`, `D = ‖F x̃_i‖` and
//! `s = sign((e_j × x̃_j)·(F x̃_i))` (standardized coordinates, `‖F‖ = ‖e_j‖ = 1`):
//! 1. uncertainties `σ_N`, `σ_D` to first order from the image noise (`σ` per coordinate)
//!    and from the covariance of `F` and of its epipole (the Gauss–Newton covariance of the
//!    σ-normalized Sampson residuals of the inliers on the manifold `‖F‖ = 1`, `det F = 0`,
//!    propagated by `δe_j = −(Fᵀ)⁺ δFᵀ e_j`);
//! 2. the band: over the well-conditioned inliers (relative uncertainty of `μ` at most 2 %,
//!    sign determined), the reference sign `s₀` is the majority sign and
//!    `[μ_lo, μ_hi] = [q₀.₀₂ − W, q₀.₉₈ + W]` with `q` the quantiles of `μ` of those with sign
//!    `s₀` and `W = q₀.₉₈ − q₀.₀₂`: the scene's relative-depth range widened on each side by
//!    its own width;
//! 3. a match is gated when, allowing `κ = 4` standard deviations on `N` and `D`, either its
//!    sign is determined (`N > κσ_N`, `D > κσ_D`) and differs from `s₀` (a point behind a
//!    camera), or no `μ` of the band is consistent with it: `N − κσ_N > D⁺ / μ_lo` or
//!    `N + κσ_N < D⁻ / μ_hi` with `D^± = D ± κσ_D` (`D⁻ ≥ 0`). Matches near **both**
//!    epipoles (points near the baseline) are consistent with every band and never gated.
//!
//! 4. the relief test ([`relief`](super::relief)): a match whose line through `e_j` is
//!    determined (`N > κσ_N`) is also gated when its relative affine structure — its position
//!    along the epipolar line — lies outside the inliers' relief band about their best plane
//!    by more than `κ` standard deviations (same quantiles and margin as for `μ`) and the match
//!    is more likely an accepted outlier than an inlier at that relief (the near misses, tested
//!    but not inliers, estimate how many outliers were accepted; with none, the test is inert).
//!
//! **Where it fires.** In forward motion on matches near an epipole whose partner is far from
//! the other epipole, and on matches whose position along the epipolar line implies a depth
//! far outside the scene's. Lateral motion (epipoles far outside the images) makes `μ ≈ 1` for
//! every match, inlier or not, so there only the relief test acts: an outlier that falls
//! within the threshold of its epipolar line does so anywhere along it, mostly far from the
//! scene's relief. A true inlier is gated only if its depth ratio or relief lies a full band
//! width beyond the 2–98 % range of the others by more than `κ` standard deviations. The gate
//! is not run on plane-dominated data, where `F` rests on a few parallax matches whose depths
//! differ from the plane's by construction, nor with fewer than [`MIN_SUPPORT`]
//! well-conditioned inliers; the relief test needs as many inliers off the epipoles.

use super::relief::{Contamination, Plane, ReliefBand, Structure};
use super::two_view::{TwoViewData, GATE_REACH};
use crate::error::Result;
use crate::estimate::fundamental::normalize_fundamental;
use crate::geom::{Mat3, Vec2, Vec3};
use nalgebra::{SMatrix, SVector};
use serde::Serialize;

/// Standard deviations allowed on `N = ‖e_j × x̃_j‖` and `D = ‖F x̃_i‖` before a match is
/// declared inconsistent with the band (one-sided tail below `4·10⁻⁵` per quantity).
pub const GATE_SIGMAS: f64 = 4.0;

/// Fewest well-conditioned inliers from which the relative-depth band is estimated.
pub const MIN_SUPPORT: usize = 20;

/// Largest relative uncertainty of `μ = D/N` for an inlier to enter the band estimate.
const MAX_RELATIVE_SD: f64 = 0.02;

/// Lower and upper quantile of the band.
const BAND_QUANTILES: (f64, f64) = (0.02, 0.98);

/// Margin on each side of the band, in units of its quantile range.
const BAND_MARGIN: f64 = 1.0;

/// Largest fraction of well-conditioned inliers with the minority orientation for which the
/// orientation test is used (beyond it the signs are not those of a physical camera pair).
const MAX_MINORITY: f64 = 0.1;

type Mat9 = SMatrix<f64, 9, 9>;
type Vec9 = SVector<f64, 9>;

/// Which tests the parallax gate applies; parsed by front ends from the names `"off"`,
/// `"cheirality"` and `"depth_and_relief"` ([`GateRules::NAMES`]).
///
/// The orientation (cheirality) test is principled: a match whose oriented epipolar sign
/// differs, beyond the noise, from the sign shared by the scene's matches puts its world point
/// behind a camera, which no real correspondence does. The relative-depth band and the relief
/// test rest on tuned constants (the band's 2–98 % quantiles and margin, `κ`, the
/// contamination model of [`relief`](super::relief)); they are on by default because a sweep
/// on scenes they were never tuned on shows a clear gain, while the real sets show no loss.
///
/// Measured (`cargo run --release --example gate_sweep -- --seeds 500 --n 200`: 500
/// protocol-J scenes per row on seeds 10⁶ … 10⁶+499, far from the seeds below 10⁴ that the
/// tests and tables use; n = 200, 30 % outliers, σ = 1 px; `estimate_fundamental`'s robust
/// method, search and M-estimator refit; off / cheirality / depth and relief):
///
/// | scene | inlier F1 (mean) | GFR/7 median | GFR/7 90 % | GFR/7 99 % |
/// |---|---|---|---|---|
/// | strong, forward | 0.9859 / 0.9918 / 0.9954 | 1.286 / 1.117 / 0.931 | 2.874 / 2.582 / 1.852 | 5.110 / 4.130 / 3.040 |
/// | strong, lateral | 0.9916 / 0.9916 / 0.9938 | 1.085 / 1.085 / 0.975 | 2.203 / 2.203 / 1.918 | 3.760 / 3.760 / 3.461 |
/// | weak, forward | 0.9798 (all three: a plane dominates, no gate runs) | 1.841 | 2.968 | 3.903 |
/// | weak, lateral | 0.9838 / 0.9838 / 0.9848 | 1.499 / 1.499 / 1.444 | 3.552 / 3.552 / 3.496 | 10.07 (all) |
///
/// Against the orientation test alone, the depth and relief rules lower the GFR/7 median by
/// 17 % (strong, forward), 10 % (strong, lateral) and 4 % (weak, lateral), and the 99 %
/// quantile by 26 % and 8 %. On the real pairs (`cargo run --release --example real_pairs`:
/// the Oxford pairs sharing ≥ 30 tracks, 30 % of one side replaced by uniform pixels, RMS
/// Sampson distance of the ground truth) the median goes from 0.094 to 0.088 px on seeds
/// 100–109 (1110 cases) and stays at 0.093 px on seeds 0–4 (555 cases); the tail is the same
/// or lighter: 18 against 18 cases above 1 px (99 % quantile 1.618 against 1.757 px), and 13
/// against 13 (99 % 1.785 against 1.914 px). On clean real matches the relief test can reject a
/// few true ones (4 of 281 on house views 0–1): [`GateRules::Cheirality`] never does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GateRules {
    /// No gate.
    Off,
    /// The orientation test alone.
    Cheirality,
    /// The orientation test, the relative-depth band (`μ = Z_j/Z_i` outside the inliers'
    /// 2–98 % range widened by its own width) and the relief test (the default).
    #[default]
    DepthAndRelief,
}

impl GateRules {
    /// The names [`GateRules::from_str`](std::str::FromStr) accepts (any case), in the order
    /// of the variants.
    pub const NAMES: &'static [&'static str] = &["off", "cheirality", "depth_and_relief"];

    /// The rules' name (one of [`GateRules::NAMES`]).
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// The depth-band and relief tests run.
    fn bounds_depth(self) -> bool {
        self == Self::DepthAndRelief
    }
}

impl std::str::FromStr for GateRules {
    type Err = crate::MvgError;

    /// The rules named `name` (any case).
    fn from_str(name: &str) -> Result<Self> {
        [Self::Off, Self::Cheirality, Self::DepthAndRelief]
            .into_iter()
            .find(|r| r.name().eq_ignore_ascii_case(name))
            .ok_or_else(|| {
                crate::MvgError::argument(
                    "parallax_gate",
                    format!(
                        "unknown gate rules {name:?}; use one of {}",
                        Self::NAMES.join(", ")
                    ),
                )
            })
    }
}

/// The outcome of the parallax gate on one fundamental matrix and its inliers.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ParallaxGate {
    /// The gate ran (false on plane-dominated data, with too few well-conditioned inliers, or
    /// when `F` or its covariance is degenerate); `note` says why not.
    pub applied: bool,
    /// `gated[k]`: correspondence `k` was among the candidates and is rejected (an empty
    /// vector when the gate did not run).
    pub gated: Vec<bool>,
    /// `behind[k]`: correspondence `k` is gated for its orientation — its oriented epipolar
    /// constraint puts the point behind a camera (a subset of `gated`).
    pub behind: Vec<bool>,
    /// `off_relief[k]`: correspondence `k` is gated only for its position along its epipolar
    /// line, far outside the inliers' relief about their best plane (see
    /// [`relief`](super::relief); disjoint from `behind` and from the depth-ratio test).
    pub off_relief: Vec<bool>,
    /// Number of gated correspondences.
    pub count: usize,
    /// Of those, the ones gated for their orientation.
    pub orientation: usize,
    /// Of those, the ones gated only for their relief.
    pub relief: usize,
    /// The band `[μ_lo, μ_hi]` of `μ = ‖F x̃_i‖ / ‖e_j × x̃_j‖ ∝ Z_j / Z_i` in standardized
    /// coordinates (`‖F‖ = ‖e_j‖ = 1`, sign of the majority); `(NaN, NaN)` when not applied,
    /// `(−∞, +∞)` when the rules have no band ([`GateRules::Cheirality`]).
    pub band: (f64, f64),
    /// Inliers the band was estimated from.
    pub support: usize,
    /// The band of relief (relative affine structure `ρ` less the inliers' least-squares
    /// plane in it, standardized units); `(NaN, NaN)` when not applied or with too few
    /// inliers off the epipoles, `(−∞, +∞)` when the rules have no relief test.
    pub relief_band: (f64, f64),
    /// The tests that ran.
    pub rules: GateRules,
    /// A plain-language summary.
    pub note: String,
}

impl ParallaxGate {
    /// A gate that did not run, with the reason.
    pub fn not_applied(reason: &str) -> Self {
        Self {
            applied: false,
            band: (f64::NAN, f64::NAN),
            relief_band: (f64::NAN, f64::NAN),
            note: format!("parallax gate not applied: {reason}"),
            ..Self::default()
        }
    }

    /// `gated[k]`, false when the gate did not run.
    pub fn is_gated(&self, k: usize) -> bool {
        self.gated.get(k).copied().unwrap_or(false)
    }

    /// This gate with the counts and the note of its verdicts.
    fn counted(mut self) -> Self {
        let count = |v: &[bool]| v.iter().filter(|g| **g).count();
        let (count, orientation, relief) = (
            count(&self.gated),
            count(&self.behind),
            count(&self.off_relief),
        );
        let support = self.support;
        self.note = if count == 0 && self.rules.bounds_depth() {
            format!(
                "parallax gate: no inlier rejected (relative-depth band from {support} inliers)"
            )
        } else if count == 0 {
            format!("parallax gate: no inlier rejected (orientation from {support} inliers)")
        } else if !self.rules.bounds_depth() {
            format!(
                "parallax gate: {count} epipolar-consistent correspondences rejected: their \
                 oriented epipolar constraint puts the point behind a camera"
            )
        } else {
            format!(
                "parallax gate: {count} epipolar-consistent correspondences rejected as \
                 physically implausible ({orientation} would put the point behind a camera, {} \
                 imply a depth ratio Z_i/Z_j outside the scene's range, such as a match at one \
                 epipole but far from the other, {relief} lie along their epipolar line far \
                 outside the scene's relief)",
                count - orientation - relief
            )
        };
        (self.count, self.orientation, self.relief) = (count, orientation, relief);
        self
    }

    /// This gate followed by `later` (a gate run on a refit without this one's rejections, on
    /// the same correspondences): the union of the rejections, with the band of `later`. A
    /// gate that did not run adds nothing.
    pub fn then(&self, later: &ParallaxGate) -> ParallaxGate {
        if !later.applied {
            return self.clone();
        }
        if !self.applied {
            return later.clone();
        }
        // A match keeps the reason of the gate that rejected it first.
        let first = |own: &[bool], theirs: &[bool]| -> Vec<bool> {
            (0..self.gated.len())
                .map(|k| own[k] || (!self.gated[k] && theirs[k]))
                .collect()
        };
        ParallaxGate {
            gated: first(&self.gated, &later.gated),
            behind: first(&self.behind, &later.behind),
            off_relief: first(&self.off_relief, &later.off_relief),
            ..later.clone()
        }
        .counted()
    }
}

/// Per-match quantities of the test.
struct Match {
    n: f64,
    d: f64,
    sd_n: f64,
    sd_d: f64,
    sign: f64,
}

/// The epipolar geometry of a standardized `F` with the first-order covariances the test
/// needs.
struct Geometry {
    /// `F / ‖F‖`.
    f: Mat3,
    /// Unit left epipole, `Fᵀ e_j = 0`.
    e_j: Vec3,
    /// Covariance of `vec(F)` (row-major) on the tangent space of `‖F‖ = 1`, `det F = 0`.
    cov_f: Mat9,
    /// Covariance of `e_j` (unit-norm gauge).
    cov_e: Mat3,
}

impl Geometry {
    /// The geometry of `f`, with covariances from the σ-normalized Sampson residuals of the
    /// `candidates` (Gauss–Newton information `Σ J Jᵀ`, `J = vec(x̃_j x̃_iᵀ) / (σ √d)` with `d`
    /// the Sampson normalizer in px²). `None` when `f` is not of rank 2 or the information
    /// is singular on the tangent space.
    fn new(data: &TwoViewData, f: &Mat3, candidates: &[bool]) -> Option<Self> {
        let norm = f.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return None;
        }
        let f = f / norm;
        let svd = f.svd(true, true);
        let (u, v_t) = (svd.u?, svd.v_t?);
        let s = svd.singular_values;
        let k0 = (0..3).min_by(|&a, &b| s[a].total_cmp(&s[b]))?;
        let others: Vec<usize> = (0..3).filter(|&k| k != k0).collect();
        if s[others[0]].min(s[others[1]]) <= 1e-9 {
            return None;
        }
        let e_i: Vec3 = v_t.row(k0).transpose();
        let e_j: Vec3 = u.column(k0).into_owned();
        // Pseudo-inverse of the rank-2 part: Σ v_k u_kᵀ / s_k.
        let mut pinv = Mat3::zeros();
        for &k in &others {
            pinv += v_t.row(k).transpose() * u.column(k).transpose() / s[k];
        }
        let sigma2 = 1.0 / data.inv_sigma2;
        let mut info = Mat9::zeros();
        let mut used = 0usize;
        for k in (0..data.len()).filter(|&k| candidates[k]) {
            let (a, b) = data.homogeneous(k);
            let lj = f * a;
            let li = f.transpose() * b;
            let d =
                data.s2[1] * (lj.x * lj.x + lj.y * lj.y) + data.s2[0] * (li.x * li.x + li.y * li.y);
            if !(d > 0.0 && d.is_finite()) {
                continue;
            }
            let jac = Vec9::from_fn(|r, _| b[r / 3] * a[r % 3]) / (d * sigma2).sqrt();
            info += jac * jac.transpose();
            used += 1;
        }
        if used < 8 {
            return None;
        }
        // Constraint directions: the scale (vec F) and the gradient of det F, which for a
        // rank-2 F is the cofactor matrix ∝ e_j e_iᵀ; both unit and mutually orthogonal.
        let g1 = Vec9::from_fn(|r, _| f[(r / 3, r % 3)]);
        let g2 = Vec9::from_fn(|r, _| e_j[r / 3] * e_i[r % 3]);
        let p = Mat9::identity() - g1 * g1.transpose() - g2 * g2.transpose();
        // (P I P + c G)⁻¹ = (P I P)⁺ + G/c on the split tangent ⊕ constraint space; P removes G.
        let c = info.trace() / 9.0;
        if !(c > 0.0 && c.is_finite()) {
            return None;
        }
        let filled = p * info * p + (g1 * g1.transpose() + g2 * g2.transpose()) * c;
        let inv = filled.cholesky()?.inverse();
        let cov_f = p * inv * p;
        // δe_j = −(Fᵀ)⁺ δFᵀ e_j: δe_j[r] = −Σ_{a,b} F⁺[a][r] e_j[b] δF[b][a].
        let jac_e = SMatrix::<f64, 3, 9>::from_fn(|r, idx| {
            let (b, a) = (idx / 3, idx % 3);
            -pinv[(a, r)] * e_j[b]
        });
        let cov_e = jac_e * cov_f * jac_e.transpose();
        Some(Self {
            f,
            e_j,
            cov_f,
            cov_e,
        })
    }

    /// `N`, `D`, their standard deviations and the orientation sign of match `k`.
    fn measure(&self, data: &TwoViewData, k: usize) -> Match {
        let sigma2 = 1.0 / data.inv_sigma2;
        let (a, b) = data.homogeneous(k);
        let l = self.f * a;
        let d = l.norm();
        let m = if d > 0.0 { l / d } else { Vec3::zeros() };
        // D: image-i noise moves l by F δx̃_i; F's own uncertainty by δF x̃_i.
        let ftm = self.f.transpose() * m;
        let g = Vec9::from_fn(|r, _| m[r / 3] * a[r % 3]);
        let var_d = sigma2 * data.s2[0] * (ftm.x * ftm.x + ftm.y * ftm.y)
            + (g.transpose() * self.cov_f * g)[(0, 0)];
        let c = self.e_j.cross(&b);
        let n = c.norm();
        let nu = if n > 0.0 { c / n } else { Vec3::zeros() };
        // N: n·(e_j × δx̃_j) = δx̃_j·(n × e_j); n·(δe_j × x̃_j) = δe_j·(x̃_j × n).
        let ne = nu.cross(&self.e_j);
        let w = b.cross(&nu);
        let var_n = sigma2 * data.s2[1] * (ne.x * ne.x + ne.y * ne.y)
            + (w.transpose() * self.cov_e * w)[(0, 0)];
        Match {
            n,
            d,
            sd_n: var_n.max(0.0).sqrt(),
            sd_d: var_d.max(0.0).sqrt(),
            sign: c.dot(&l).signum(),
        }
    }
}

/// The `p`-quantile (nearest rank) of sorted values.
pub(super) fn quantile(sorted: &[f64], p: f64) -> f64 {
    let idx = (p * (sorted.len() - 1) as f64).round() as usize;
    sorted[idx.min(sorted.len() - 1)]
}

/// The parallax gate (see the module documentation) of a **standardized** `F'`: the
/// covariance of `F` and the band come from the correspondences marked in `inliers`, and
/// those marked in `tested` (normally a superset) are tested.
pub(crate) fn gate_standardized(
    data: &TwoViewData,
    f: &Mat3,
    inliers: &[bool],
    tested: &[bool],
    rules: GateRules,
) -> ParallaxGate {
    if rules == GateRules::Off {
        return ParallaxGate {
            rules,
            ..ParallaxGate::not_applied("disabled by the options")
        };
    }
    let Some(geo) = Geometry::new(data, f, inliers) else {
        return ParallaxGate::not_applied("F is not of rank 2 or its covariance is singular");
    };
    let measured: Vec<Option<Match>> = (0..data.len())
        .map(|k| (tested[k] || inliers[k]).then(|| geo.measure(data, k)))
        .collect();
    let kappa = GATE_SIGMAS;
    let determined = |m: &Match| m.n > kappa * m.sd_n && m.d > kappa * m.sd_d;
    let conditioned: Vec<&Match> = measured
        .iter()
        .zip(inliers)
        .filter_map(|(m, &inlier)| m.as_ref().filter(|_| inlier))
        .filter(|m| {
            // The sign needs only to be determined; the depth band also a precise μ.
            determined(m)
                && (!rules.bounds_depth() || {
                    let rel = (m.sd_n / m.n).hypot(m.sd_d / m.d);
                    rel <= MAX_RELATIVE_SD
                })
        })
        .collect();
    if conditioned.len() < MIN_SUPPORT {
        return ParallaxGate::not_applied(&format!(
            "{} well-conditioned inliers, fewer than {MIN_SUPPORT}",
            conditioned.len()
        ));
    }
    let positive = conditioned.iter().filter(|m| m.sign > 0.0).count();
    let reference = if 2 * positive >= conditioned.len() {
        1.0
    } else {
        -1.0
    };
    let minority = conditioned.len() - positive.max(conditioned.len() - positive);
    let orient = (minority as f64) <= MAX_MINORITY * conditioned.len() as f64;
    let depth = rules.bounds_depth();
    let unbounded = (f64::NEG_INFINITY, f64::INFINITY);
    // The band of μ (unbounded under the orientation test alone).
    let (band, support) = if depth {
        let mut mu: Vec<f64> = conditioned
            .iter()
            .filter(|m| !orient || m.sign == reference)
            .map(|m| m.d / m.n)
            .collect();
        mu.sort_by(f64::total_cmp);
        let (q_lo, q_hi) = (
            quantile(&mu, BAND_QUANTILES.0),
            quantile(&mu, BAND_QUANTILES.1),
        );
        let margin = BAND_MARGIN * (q_hi - q_lo);
        ((q_lo - margin, q_hi + margin), mu.len())
    } else {
        (unbounded, conditioned.len())
    };
    let (mu_lo, mu_hi) = band;
    // The relief test, on the matches whose line through e_j is determined; the outliers'
    // relief (every match not an inlier) gives the density of the accepted outliers.
    let plane = Plane::new(&geo.f, &geo.e_j);
    let structure: Vec<Option<Structure>> = measured
        .iter()
        .enumerate()
        .map(|(k, m)| match m {
            _ if !depth => None,
            Some(m) if m.n > kappa * m.sd_n => plane.measure(data, k),
            Some(_) => None,
            // Neither tested nor an inlier: an outlier.
            None => plane.measure(data, k),
        })
        .collect();
    let samples: Vec<Structure> = structure
        .iter()
        .zip(inliers)
        .filter_map(|(s, &inlier)| s.filter(|_| inlier))
        .collect();
    let relief = ReliefBand::fit(&samples, BAND_QUANTILES, BAND_MARGIN, MIN_SUPPORT);
    let contamination = relief.map(|band| {
        let residuals = |inlier: bool| -> Vec<f64> {
            structure
                .iter()
                .zip(inliers)
                .filter(|(_, &i)| i == inlier)
                .filter_map(|(s, _)| s.map(|s| band.residual(&s)))
                .collect()
        };
        let near_misses = (0..data.len())
            .filter(|&k| tested[k] && !inliers[k])
            .count();
        Contamination::new(
            near_misses,
            GATE_REACH,
            residuals(true),
            residuals(false),
            band.spread / 2.0,
        )
    });
    let n = data.len();
    let mut gate = ParallaxGate {
        applied: true,
        gated: vec![false; n],
        behind: vec![false; n],
        off_relief: vec![false; n],
        band,
        support,
        relief_band: match relief {
            _ if !depth => unbounded,
            Some(b) => (b.lo, b.hi),
            None => (f64::NAN, f64::NAN),
        },
        rules,
        ..ParallaxGate::default()
    };
    for (k, m) in measured.iter().enumerate() {
        let Some(m) = m.as_ref().filter(|_| tested[k]) else {
            continue;
        };
        let d_lo = (m.d - kappa * m.sd_d).max(0.0);
        let d_hi = m.d + kappa * m.sd_d;
        let n_lo = (m.n - kappa * m.sd_n).max(0.0);
        let n_hi = m.n + kappa * m.sd_n;
        let flipped = orient && determined(m) && m.sign != reference;
        // μ = D/N in [μ_lo, μ_hi] for some N ∈ [n_lo, n_hi], D ∈ [d_lo, d_hi] ⇔
        // [μ_lo n_lo, μ_hi n_hi] meets [d_lo, d_hi] (μ_lo ≤ 0: no upper bound on N; the
        // unbounded band rejects nothing).
        let too_far = mu_lo > 0.0 && n_lo * mu_lo > d_hi;
        let too_near = n_hi * mu_hi < d_lo;
        let off_relief = relief
            .zip(contamination.as_ref())
            .zip(structure[k])
            .is_some_and(|((band, mix), s)| {
                band.excludes(&s, kappa) && mix.dominates(band.residual(&s), inliers[k])
            });
        gate.gated[k] = flipped || too_far || too_near || off_relief;
        gate.behind[k] = flipped;
        gate.off_relief[k] = off_relief && !flipped && !too_far && !too_near;
    }
    gate.counted()
}

/// The parallax gate of a pixel fundamental matrix `f` (`x_jᵀ F x_i = 0`) on the
/// correspondences `xi[k] ↔ xj[k]` marked in `candidates` (normally its inliers), with image
/// noise `sigma_px`, under `rules` (see the module documentation): the candidates whose
/// oriented epipolar constraint (the sign of `(e_j × x̃_j)·(F x̃_i)`, from
/// `e_j × x̃_j ∝ (Z_i/Z_j) F x̃_i`) differs beyond the noise from the sign the inliers share —
/// a world point behind a camera — and, with [`GateRules::DepthAndRelief`], those whose depth
/// ratio or relief lies far outside the scene's. Measured in Hartley-standardized coordinates;
/// [`GateRules::Off`] returns a gate that did not run.
///
/// Errors: [`crate::MvgError::InvalidInput`] for mismatched lengths (points or `candidates`),
/// non-finite coordinates or a bad `sigma_px`; [`crate::MvgError::Degenerate`] when all
/// points of an image coincide.
pub fn parallax_gate(
    xi: &[Vec2],
    xj: &[Vec2],
    f: &Mat3,
    candidates: &[bool],
    sigma_px: f64,
    rules: GateRules,
) -> Result<ParallaxGate> {
    let data = TwoViewData::new([xi, xj], sigma_px)?;
    if candidates.len() != data.len() {
        return Err(crate::error::MvgError::argument(
            "candidates",
            format!(
                "{} flags for {} correspondences",
                candidates.len(),
                data.len()
            ),
        ));
    }
    let f_std = normalize_fundamental(&(data.t[1].t_inv.transpose() * f * data.t[0].t_inv));
    Ok(gate_standardized(
        &data, &f_std, candidates, candidates, rules,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::robust::{ransac_fundamental, RobustFundamentalOptions, RobustOptions};
    use crate::estimate::{estimate_fundamental, FundamentalMethod, RobustEstimation};
    use crate::geom::hom;
    use crate::metrics::gfr_fundamental;
    use crate::synth::protocol_j::{trial, Geometry, Motion, IMAGE_PX};
    use crate::testing::{same_for_thread_counts, THREAD_COUNTS};

    /// The options of a robust F search with seed `seed` and the gate's `rules`.
    fn search_options(seed: u64, rules: GateRules) -> RobustFundamentalOptions {
        RobustFundamentalOptions {
            search: RobustOptions {
                seed,
                ..RobustOptions::default()
            },
            parallax_gate: rules,
        }
    }

    /// The robust F with its refit, seed `seed` and the gate's `rules`.
    fn robust_method(seed: u64, rules: GateRules) -> FundamentalMethod {
        FundamentalMethod::Robust(RobustEstimation {
            search: search_options(seed, rules),
            ..RobustEstimation::default()
        })
    }
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A protocol-J scene (strong geometry, σ = 1 px) of `n` correspondences, a fraction
    /// `outliers` of which have the point of one random view replaced by a point uniform in
    /// the image. Returns the noisy points, the noise-free ones and the true-inlier mask.
    #[allow(clippy::type_complexity)]
    fn scene(
        motion: Motion,
        n: usize,
        outliers: f64,
        seed: u64,
    ) -> (Vec<Vec2>, Vec<Vec2>, Vec<Vec2>, Vec<Vec2>, Vec<bool>) {
        let t = trial(2, Geometry::Strong, motion, n, 1.0, seed).unwrap();
        let (mut xi, mut xj) = (t.noisy[0].clone(), t.noisy[1].clone());
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6f75_746c);
        let m = (outliers * n as f64).round() as usize;
        let mut inlier = vec![true; n];
        let mut order: Vec<usize> = (0..n).collect();
        for k in 0..m {
            let r = rng.random_range(k..n);
            order.swap(k, r);
        }
        for &k in &order[..m] {
            inlier[k] = false;
            let p = Vec2::new(
                IMAGE_PX * rng.random::<f64>(),
                IMAGE_PX * rng.random::<f64>(),
            );
            if rng.random::<bool>() {
                xi[k] = p;
            } else {
                xj[k] = p;
            }
        }
        (xi, xj, t.clean[0].clone(), t.clean[1].clone(), inlier)
    }

    fn gfr_over_inliers(f: &Mat3, ci: &[Vec2], cj: &[Vec2], inlier: &[bool]) -> f64 {
        let pick = |v: &[Vec2]| -> Vec<Vec2> {
            (0..v.len()).filter(|&k| inlier[k]).map(|k| v[k]).collect()
        };
        gfr_fundamental(f, &pick(ci), &pick(cj), 1.0) / 7.0
    }

    fn gated_true_inliers(gate: &ParallaxGate, inlier: &[bool]) -> usize {
        (0..inlier.len())
            .filter(|&k| gate.is_gated(k) && inlier[k])
            .count()
    }

    #[test]
    fn forward_motion_outliers_are_gated_and_f_reaches_the_optimum() {
        // The depth and relief rules. n = 1000, 30 % outliers, epipoles inside the image. Without
        // the gate a few outliers consistent with F near an epipole (or on the wrong side of
        // one) can pull the epipole (GFR/7 ≈ 8 on seeds 0 and 1 for a single search with
        // linear local optimization); the shared robust path's second search at the
        // consensus' noise level and the Sampson polish of local optimization remove that
        // bias (mean GFR/7 0.88 over these seeds without the gate, 1.00 with it). Asserted:
        // the gate rejects outliers only, and with or without it the robust F is as good as
        // the optimum on the true inliers alone (GFR/7 ~ χ²₇/7, mean 1, sd 0.53 per trial).
        let (mut with_gate, mut without) = (0.0, 0.0);
        let seeds = 0..4u64;
        for seed in seeds.clone() {
            let (xi, xj, ci, cj, inlier) = scene(Motion::Forward, 1000, 0.3, seed);
            let search = ransac_fundamental(
                &xi,
                &xj,
                1.0,
                &search_options(seed, GateRules::DepthAndRelief),
            )
            .unwrap();
            let gate = &search.parallax;
            assert!(gate.applied, "{}", gate.note);
            assert!(gate.count >= 5, "seed {seed}: {}", gate.note);
            assert_eq!(gated_true_inliers(gate, &inlier), 0, "seed {seed}");
            assert!((0..xi.len()).all(|k| !(gate.is_gated(k) && search.outcome.inliers[k])));
            assert_eq!(
                search.outcome.inlier_count,
                search.outcome.inliers.iter().filter(|b| **b).count()
            );
            assert_eq!(search.degeneracy.parallax_gated, gate.count);
            assert!(search.degeneracy.note.contains("parallax gate: "));

            let method = robust_method(seed, GateRules::DepthAndRelief);
            let est = estimate_fundamental(&xi, &xj, 1.0, &method).unwrap();
            let mask = est.info.fit.inliers.as_ref().unwrap();
            let d = est.info.degeneracy.as_ref().unwrap();
            // The estimate's last search runs at the consensus' noise level: its gate's
            // rejections, and those of the refits, are out of the returned inliers.
            let sigma = est.info.fit.consensus_sigma_px.unwrap();
            let options = search_options(seed, GateRules::DepthAndRelief);
            let last = ransac_fundamental(&xi, &xj, sigma, &options).unwrap();
            let gate = &last.parallax;
            assert!(gate.count >= 5, "seed {seed}: {}", gate.note);
            assert!(d.parallax_gated >= gate.count);
            assert!((0..xi.len()).all(|k| !(gate.is_gated(k) && mask[k])));
            let accepted = (0..xi.len()).filter(|&k| mask[k] && !inlier[k]).count();
            assert!(accepted <= 3, "seed {seed}: {accepted} outliers accepted");
            with_gate += gfr_over_inliers(&est.model, &ci, &cj, &inlier);
            let plain =
                estimate_fundamental(&xi, &xj, 1.0, &robust_method(seed, GateRules::Off)).unwrap();
            assert_eq!(plain.info.degeneracy.unwrap().parallax_gated, 0);
            without += gfr_over_inliers(&plain.model, &ci, &cj, &inlier);
        }
        let trials = seeds.count() as f64;
        let (with_gate, without) = (with_gate / trials, without / trials);
        assert!(with_gate < 1.6, "mean GFR/7 with the gate {with_gate}");
        assert!(without < 1.6, "mean GFR/7 without the gate {without}");
    }

    #[test]
    fn no_true_inlier_is_gated_and_outlier_free_scenes_are_untouched() {
        for (motion, outliers) in [
            (Motion::Lateral, 0.0),
            (Motion::Lateral, 0.3),
            (Motion::Lateral, 0.5),
            (Motion::Forward, 0.0),
        ] {
            for seed in 10..13u64 {
                let (xi, xj, _, _, inlier) = scene(motion, 1000, outliers, seed);
                for rules in [GateRules::Cheirality, GateRules::DepthAndRelief] {
                    let search =
                        ransac_fundamental(&xi, &xj, 1.0, &search_options(seed, rules)).unwrap();
                    let gate = &search.parallax;
                    assert!(gate.applied, "{motion:?}: {}", gate.note);
                    assert_eq!(gate.rules, rules);
                    assert_eq!(gated_true_inliers(gate, &inlier), 0, "{motion:?} {seed}");
                    if outliers == 0.0 {
                        assert_eq!(gate.count, 0, "{motion:?} {seed}: {}", gate.note);
                    } else if rules == GateRules::Cheirality {
                        // Orientation only: every rejection puts a point behind a camera.
                        assert_eq!(gate.orientation, gate.count, "{seed}: {}", gate.note);
                        let unbounded = (f64::NEG_INFINITY, f64::INFINITY);
                        assert_eq!((gate.band, gate.relief_band), (unbounded, unbounded));
                    } else if motion == Motion::Lateral {
                        // Far epipoles make every depth ratio alike: only the relief test fires.
                        assert_eq!(gate.relief, gate.count, "{seed}: {}", gate.note);
                        assert!(gate.relief_band.0 < gate.relief_band.1, "{}", gate.note);
                    }
                }
                let method = robust_method(seed, GateRules::default());
                let est = estimate_fundamental(&xi, &xj, 1.0, &method).unwrap();
                let d = est.info.degeneracy.unwrap();
                if outliers == 0.0 {
                    assert_eq!(d.parallax_gated, 0, "{motion:?} {seed}: {}", d.note);
                }
            }
        }
    }

    #[test]
    fn lateral_motion_outliers_along_the_epipolar_lines_are_gated_by_relief() {
        // The depth and relief rules. n = 1000, 50 % outliers, epipoles far outside the image:
        // about 1 % of the outliers
        // fall within the threshold of their epipolar line anywhere along it. Without the
        // relief test they bias F (mean GFR/7 ≈ 2.7 over 200 trials); with it the robust F
        // comes close to the optimum on the true inliers alone (1.25 against 1.03 over 200
        // trials, `gfr_table --motion lateral --tables robust`).
        let (mut with_gate, mut without) = (0.0, 0.0);
        let seeds = 0..4u64;
        for seed in seeds.clone() {
            let (xi, xj, ci, cj, inlier) = scene(Motion::Lateral, 1000, 0.5, seed);
            let method = robust_method(seed, GateRules::DepthAndRelief);
            let est = estimate_fundamental(&xi, &xj, 1.0, &method).unwrap();
            let mask = est.info.fit.inliers.as_ref().unwrap();
            let accepted = (0..xi.len()).filter(|&k| mask[k] && !inlier[k]).count();
            assert!(accepted <= 2, "seed {seed}: {accepted} outliers accepted");
            assert!(est.info.degeneracy.unwrap().parallax_gated > 0);
            with_gate += gfr_over_inliers(&est.model, &ci, &cj, &inlier);
            let plain =
                estimate_fundamental(&xi, &xj, 1.0, &robust_method(seed, GateRules::Off)).unwrap();
            without += gfr_over_inliers(&plain.model, &ci, &cj, &inlier);
        }
        let trials = seeds.count() as f64;
        let (with_gate, without) = (with_gate / trials, without / trials);
        assert!(with_gate < 1.6, "mean GFR/7 with the gate {with_gate}");
        assert!(without > 1.5 * with_gate, "{without} vs {with_gate}");
    }

    #[test]
    fn matches_on_an_epipolar_branch_or_behind_a_camera_are_gated() {
        // Clean forward scene; then three epipolar-consistent impostors under the true F:
        // a view-i point 2 px from e_i with a view-j point 300 px from e_j, the mirror case
        // in view j, and an inlier's view-j point reflected through e_j along its epipolar
        // line (a point behind camera j).
        let t = trial(2, Geometry::Strong, Motion::Forward, 300, 1.0, 21).unwrap();
        let f = crate::tensor::fundamental_from_cameras(
            &t.cameras[0].projection(),
            &t.cameras[1].projection(),
        );
        let null = |m: &Mat3| {
            let svd = m.svd(true, true);
            let k = (0..3)
                .min_by(|&a, &b| svd.singular_values[a].total_cmp(&svd.singular_values[b]))
                .unwrap();
            let v: Vec3 = svd.v_t.unwrap().row(k).transpose();
            Vec2::new(v.x / v.z, v.y / v.z)
        };
        let (e_i, e_j) = (null(&f), null(&f.transpose()));
        for e in [e_i, e_j] {
            assert!(
                e.x > 100.0 && e.x < 900.0 && e.y > 100.0 && e.y < 900.0,
                "{e}"
            );
        }
        // The point of the epipolar line `l` at distance `r` from the epipole `e` on it.
        let along = |l: Vec3, e: Vec2, r: f64| {
            let dir = Vec2::new(-l.y, l.x).normalize();
            e + dir * r
        };
        let (mut xi, mut xj) = (t.noisy[0].clone(), t.noisy[1].clone());
        let near_i = e_i + Vec2::new(2.0, 0.0);
        xi.push(near_i);
        xj.push(along(f * hom(&near_i), e_j, 300.0));
        let near_j = e_j + Vec2::new(0.0, -2.0);
        xj.push(near_j);
        xi.push(along(f.transpose() * hom(&near_j), e_i, 300.0));
        let far = (0..t.clean[0].len())
            .max_by(|&a, &b| {
                (t.clean[1][a] - e_j)
                    .norm()
                    .total_cmp(&(t.clean[1][b] - e_j).norm())
            })
            .unwrap();
        xi.push(t.clean[0][far]);
        xj.push(e_j * 2.0 - t.clean[1][far]);
        for k in xi.len() - 3..xi.len() {
            let r = crate::estimate::residuals::sampson_fundamental_sq(&f, &xi[k], &xj[k]);
            assert!(r < 1e-12, "impostor {k} is epipolar-consistent: {r}");
        }
        let candidates = vec![true; xi.len()];
        let n = t.noisy[0].len();
        // The orientation test alone rejects only the match behind a camera.
        let gate = parallax_gate(&xi, &xj, &f, &candidates, 1.0, GateRules::Cheirality).unwrap();
        assert!(gate.applied, "{}", gate.note);
        assert_eq!(gate.gated[n..], [false, false, true], "{}", gate.note);
        assert_eq!((gate.count, gate.orientation), (1, 1), "{}", gate.note);
        let off = parallax_gate(&xi, &xj, &f, &candidates, 1.0, GateRules::Off).unwrap();
        assert!(!off.applied && off.count == 0);
        // The depth band also rejects the matches on the epipolar branches.
        let gate =
            parallax_gate(&xi, &xj, &f, &candidates, 1.0, GateRules::DepthAndRelief).unwrap();
        assert!(gate.applied, "{}", gate.note);
        assert_eq!(gate.gated[n..], [true, true, true], "{}", gate.note);
        assert_eq!(gate.behind[n..], [false, false, true], "{}", gate.note);
        assert_eq!(gate.count, 3, "{}", gate.note);
        assert_eq!(gate.orientation, 1);
        assert!(gate.band.0 > 0.0 && gate.band.0 < gate.band.1);
        // Only candidates are gated; mismatched flags are refused.
        let rules = GateRules::default();
        let none = parallax_gate(&xi, &xj, &f, &vec![false; xi.len()], 1.0, rules).unwrap();
        assert!(!none.applied && none.count == 0 && !none.is_gated(n));
        assert!(parallax_gate(&xi, &xj, &f, &candidates[1..], 1.0, rules).is_err());
    }

    #[test]
    fn gated_search_is_thread_count_independent() {
        let (xi, xj, _, _, _) = scene(Motion::Forward, 600, 0.4, 31);
        let opts = search_options(3, GateRules::default());
        let one = same_for_thread_counts(&THREAD_COUNTS, || {
            ransac_fundamental(&xi, &xj, 1.0, &opts).unwrap()
        });
        assert!(one.parallax.count > 0, "{}", one.parallax.note);
    }
}
