//! The randomized subspace iteration of [`super::Rank4Method::Subspace`]: the top `k`
//! singular triplets of `W` (`rows × cols`) from a few products with `W` and `Wᵀ`.
//!
//! ```text
//!   Q ← orth(W Ω)                                   (seeded Gaussian start block Ω, cols × k)
//!   pass p = 0, 1, …:
//!     Bᵀ = Wᵀ Q = Ũ S Ṽᵀ                            (thin SVD, cols × k)
//!     stop if p = q or the Ritz values S predict an excess ≤ SUBSPACE_TOLERANCE:
//!         W ≈ (Q Ṽ) S Ũᵀ
//!     Q ← orth(W orth(Bᵀ))
//! ```
//!
//! `orth` takes the left singular vectors of a thin SVD (an orthonormal basis of the span).
//! Every product and decomposition runs with faer's sequential kernels, so the result does not
//! depend on the number of threads.

use super::{predicted_excess, START_SEED, SUBSPACE_TOLERANCE};
use crate::error::Result;
use crate::linalg::{product, thin_svd};
use faer::{Mat, MatRef};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// The top `k` singular triplets found by [`subspace_svd`].
pub(super) struct RitzTriplets {
    /// `rows × k`.
    pub u: Mat<f64>,
    /// The Ritz values, decreasing.
    pub s: Vec<f64>,
    /// `cols × k`.
    pub v: Mat<f64>,
    /// Power iterations run.
    pub passes: usize,
}

/// An orthonormal basis of the columns of `a` (full column rank), from the SVD of `a` at unit
/// scale (faer's SVD iteration does not converge at the extremes of the exponent range).
fn orth(a: MatRef<'_, f64>) -> Result<Mat<f64>> {
    let scale = a.norm_max();
    Ok(thin_svd(Mat::from_fn(a.nrows(), a.ncols(), |r, c| a[(r, c)] / scale).as_ref())?.0)
}

/// Randomized subspace iteration for the top `k` singular triplets of `W` (module
/// documentation), with at most `power_iterations` power iterations; `w_fro = ‖W‖_F > 0`.
pub(super) fn subspace_svd(
    w: MatRef<'_, f64>,
    w_fro: f64,
    k: usize,
    power_iterations: usize,
) -> Result<RitzTriplets> {
    let (rows, cols) = w.shape();
    let n = rows.min(cols);
    let k = k.min(n);
    let mut rng = ChaCha8Rng::seed_from_u64(START_SEED);
    // Scaled by 1 / ‖W‖_F, so that `W Ω` cannot leave the exponent range (the later
    // products are with orthonormal bases).
    let omega = Mat::<f64>::from_fn(cols, k, |_, _| rng.sample::<f64, _>(StandardNormal) / w_fro);
    let mut q = orth(product(w, omega.as_ref()).as_ref())?;
    let mut passes = 0;
    loop {
        let bt = product(w.transpose(), q.as_ref());
        // faer's SVD iteration does not converge at the extremes of the exponent range: it
        // is taken at unit scale and the singular values scaled back.
        let scale = bt.norm_max();
        let unit = Mat::from_fn(bt.nrows(), bt.ncols(), |r, c| bt[(r, c)] / scale);
        let (ur, mut s, vr) = thin_svd(unit.as_ref())?;
        s.iter_mut().for_each(|v| *v *= scale);
        if passes == power_iterations || predicted_excess(&s, passes, n) <= SUBSPACE_TOLERANCE {
            return Ok(RitzTriplets {
                u: product(q.as_ref(), vr.as_ref()),
                s,
                v: ur,
                passes,
            });
        }
        // `ur` is `orth(Bᵀ)`: the left singular vectors of `Bᵀ` at unit scale.
        q = orth(product(w, ur.as_ref()).as_ref())?;
        passes += 1;
    }
}
