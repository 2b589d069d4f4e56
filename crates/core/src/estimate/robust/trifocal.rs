//! Robust trifocal tensor from point triples: LO-MSAC over 7-triple linear minimal samples.
//!
//! **Minimal sample.** Seven triples give 28 linear equations for the 27 entries (4 each,
//! rows of `[x_j]× M(x_i) [x_k]×`), so the linear solver
//! [`trifocal_linear_raw`] fits a tensor to them exactly in the least-squares sense. It does
//! not enforce the tensor's internal constraints (the 18-dof variety inside the 26-dimensional
//! projective space), which the local optimization's least squares over many inliers does
//! not either: enforce them downstream (e.g. through cameras) if they matter.
//!
//! **Residual.** A first-order (Sampson-like) geometric error: the four incidences
//! `c_rs = l_j^rᵀ M(x_i) l_k^s` of `x_i` with the lines `u = u_j`, `v = v_j` through `x_j`
//! and `u = u_k`, `v = v_k` through `x_k`, linearized in the six pixel coordinates
//! (`J`, 4×6). A triple of images of one world point lies on a 3-dimensional variety of the
//! 6-dimensional joint image space, so the four equations have rank 3 there; the error is
//! `cᵀ (J Jᵀ)⁺ c` with the pseudo-inverse truncated to the three largest eigenvalues of
//! `J Jᵀ` (the fourth is zero on the variety and noise near it — inverting it would amplify
//! noise). It is the squared distance, to first order, that the three points must move to
//! become consistent, in px² (the Jacobian is taken with respect to pixel coordinates through
//! the standardizing scales, as in the two-view adapters), over `σ²`, ≈ χ²₃ for inliers.

use super::engine::{lo_msac, RobustOptions, RobustOutcome, RobustProblem};
use super::two_view::{row_weights, Standardized};
use crate::error::Result;
use crate::estimate::trifocal::{
    normalized, transform_trifocal, trifocal_linear_raw, TrifocalFeatures,
};
use crate::geom::{hom, Vec2, Vec3};
use crate::tensor::Trifocal;
use nalgebra::{Matrix4, SMatrix, Vector4};

/// Three views' point triples in standardized coordinates.
type ThreeViewData = Standardized<3>;

impl ThreeViewData {
    fn features(&self, idx: &[usize]) -> TrifocalFeatures {
        TrifocalFeatures {
            points: idx
                .iter()
                .map(|&k| [self.x[0][k], self.x[1][k], self.x[2][k]])
                .collect(),
            ..TrifocalFeatures::default()
        }
    }

    /// The first-order error of triple `k` under a standardized tensor (see the module
    /// documentation), in px² over `σ²`.
    fn residual(&self, t: &Trifocal, k: usize) -> f64 {
        let (xi, xj, xk) = (hom(&self.x[0][k]), self.x[1][k], self.x[2][k]);
        let m = t.contract_point(&xi);
        // The lines u = u_j, v = v_j through x_j and u = u_k, v = v_k through x_k.
        let lines_j = [Vec3::new(1.0, 0.0, -xj.x), Vec3::new(0.0, 1.0, -xj.y)];
        let lines_k = [Vec3::new(1.0, 0.0, -xk.x), Vec3::new(0.0, 1.0, -xk.y)];
        // The standardizing scales: the Jacobian in pixels.
        let [si, sj, sk] = self.s2.map(f64::sqrt);
        let mut c = Vector4::zeros();
        let mut jac = SMatrix::<f64, 4, 6>::zeros();
        for (r, lj) in lines_j.iter().enumerate() {
            let ml = lj.transpose() * m; // l_jᵀ M, a row over c
            for (s, lk) in lines_k.iter().enumerate() {
                let n = 2 * r + s;
                let mk = m * lk;
                c[n] = lj.dot(&mk);
                jac[(n, 0)] = si * lj.dot(&(t.slices[0] * lk));
                jac[(n, 1)] = si * lj.dot(&(t.slices[1] * lk));
                // ∂l/∂u = (0, 0, −1) for the line u = const, likewise for v.
                jac[(n, 2 + r)] = -sj * mk.z;
                jac[(n, 4 + s)] = -sk * ml[2];
            }
        }
        truncated_quadratic_form(&(jac * jac.transpose()), &c) * self.inv_sigma2
    }

    /// A standardized tensor in pixels: the tensor of the cameras `T⁻¹ P'`, unit norm, largest
    /// entry positive.
    fn to_pixels(&self, t: &Trifocal) -> Trifocal {
        normalized(&transform_trifocal(
            t,
            &self.t[0].t_inv,
            &self.t[1].t_inv,
            &self.t[2].t_inv,
        ))
    }
}

/// `cᵀ A⁺ c` for symmetric positive semi-definite `A` with the pseudo-inverse restricted to the
/// three largest eigenvalues; `+∞` when those are not positive but `c` is not zero.
fn truncated_quadratic_form(a: &Matrix4<f64>, c: &Vector4<f64>) -> f64 {
    if c.iter().all(|&v| v == 0.0) {
        return 0.0;
    }
    let eig = a.symmetric_eigen();
    let mut order = [0usize, 1, 2, 3];
    order.sort_by(|&p, &q| eig.eigenvalues[q].total_cmp(&eig.eigenvalues[p]));
    let mut total = 0.0;
    for &k in &order[..3] {
        let lambda = eig.eigenvalues[k];
        if !(lambda > 0.0 && lambda.is_finite()) {
            return f64::INFINITY;
        }
        let proj = eig.eigenvectors.column(k).dot(c);
        total += proj * proj / lambda;
    }
    total
}

struct TrifocalProblem<'a> {
    data: &'a ThreeViewData,
}

impl RobustProblem for TrifocalProblem<'_> {
    type Model = Trifocal;

    fn len(&self) -> usize {
        self.data.len()
    }

    fn sample_size(&self) -> usize {
        7
    }

    fn fit_sample(&self, sample: &[usize], out: &mut Vec<Trifocal>) {
        out.extend(trifocal_linear_raw(&self.data.features(sample), None));
    }

    fn fit_inliers(&self, inliers: &[usize], weights: Option<&[f64]>) -> Option<Trifocal> {
        trifocal_linear_raw(
            &self.data.features(inliers),
            row_weights(weights).as_deref(),
        )
    }

    fn residual_sq(&self, t: &Trifocal, index: usize) -> f64 {
        self.data.residual(t, index)
    }

    fn residual_dof(&self) -> usize {
        3
    }

    fn sample_is_degenerate(&self, sample: &[usize]) -> bool {
        self.data.has_repeated_point(sample)
    }

    fn sample_cost(&self) -> f64 {
        50.0
    }

    fn model_name(&self) -> &str {
        "trifocal tensor"
    }

    fn data_name(&self) -> &str {
        "point triples"
    }
}

/// Robust trifocal tensor (based in view `i`) from pixel point triples `xi[k] ↔ xj[k] ↔ xk[k]`
/// with noise `sigma_px` (px per coordinate).
///
/// LO-MSAC over 7-triple linear minimal samples in Hartley-standardized coordinates, residual
/// the first-order geometric error of the module documentation over `σ` (threshold
/// `σ √χ²₃(q)`), least squares by the weighted linear fit, tensor returned to pixels by
/// [`transform_trifocal`]. The outcome's model is the tensor in pixels, based in view `i`
/// (docs/conventions.md), unit Frobenius norm with the largest-magnitude entry positive;
/// linear: its internal constraints are not enforced.
///
/// Errors: [`crate::MvgError::InvalidInput`] for lists of different lengths, non-finite coordinates,
/// a `sigma_px` that is not finite and positive, or bad options; [`crate::MvgError::Degenerate`] when all points of a view coincide, there are
/// fewer than 7 triples, or no tensor is supported by at least `min_inliers` (default 10).
pub fn ransac_trifocal(
    xi: &[Vec2],
    xj: &[Vec2],
    xk: &[Vec2],
    sigma_px: f64,
    options: &RobustOptions,
) -> Result<RobustOutcome<Trifocal>> {
    let data = ThreeViewData::new([xi, xj, xk], sigma_px)?;
    Ok(lo_msac(&TrifocalProblem { data: &data }, options)?.map_model(|t| data.to_pixels(&t)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::{Mat3, Mat34, Vec4};
    use crate::tensor::trifocal_from_cameras;
    use nalgebra::{Rotation3, Vector3};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn camera(k: &Mat3, angles: (f64, f64, f64), t: Vector3<f64>) -> Mat34 {
        let r = Rotation3::from_euler_angles(angles.0, angles.1, angles.2).into_inner();
        let mut rt = Mat34::zeros();
        rt.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        rt.set_column(3, &t);
        k * rt
    }

    fn project(p: &Mat34, x: &Vec4) -> Vec2 {
        let y = p * x;
        Vec2::new(y.x / y.z, y.y / y.z)
    }

    struct Scene {
        cams: [Mat34; 3],
        x: [Vec<Vec2>; 3],
        inlier: Vec<bool>,
    }

    /// Three cameras around points at depths 4–10; a fraction of the triples has its view-k
    /// point replaced by a uniform pixel at least 30 px from the true projection.
    fn scene(n: usize, outliers: f64, sigma: f64, seed: u64) -> Scene {
        let k = Mat3::new(700.0, 0.0, 320.0, 0.0, 700.0, 240.0, 0.0, 0.0, 1.0);
        let cams = [
            camera(&k, (0.0, 0.0, 0.0), Vector3::zeros()),
            camera(&k, (0.03, -0.1, 0.01), Vector3::new(-0.8, 0.1, 0.1)),
            camera(&k, (-0.05, 0.12, -0.02), Vector3::new(0.7, 0.3, -0.2)),
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let normal = rand_distr::Normal::new(0.0, sigma).unwrap();
        let n_out = (outliers * n as f64).round() as usize;
        let mut sc = Scene {
            cams,
            x: [vec![], vec![], vec![]],
            inlier: vec![],
        };
        for p in 0..n {
            let u = Vec2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0));
            let z = rng.random_range(4.0..10.0);
            let w = Vec4::new((u.x - 320.0) / 700.0 * z, (u.y - 240.0) / 700.0 * z, z, 1.0);
            for (view, cam) in sc.x.iter_mut().zip(&cams) {
                let noise = Vec2::new(rng.sample(normal), rng.sample(normal));
                view.push(project(cam, &w) + noise);
            }
            let outlier = p >= n - n_out;
            if outlier {
                let truth = project(&cams[2], &w);
                sc.x[2][p] = loop {
                    let q = Vec2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0));
                    if (q - truth).norm() > 30.0 {
                        break q;
                    }
                };
            }
            sc.inlier.push(!outlier);
        }
        sc
    }

    #[test]
    fn residual_is_zero_on_exact_triples_and_chi2_3_under_noise() {
        let clean = scene(400, 0.0, 0.0, 1);
        let noisy = scene(400, 0.0, 1.0, 1);
        let t_px = trifocal_from_cameras(&clean.cams[0], &clean.cams[1], &clean.cams[2]);
        for (sc, check) in [(&clean, 0), (&noisy, 1)] {
            let data = ThreeViewData::new([&sc.x[0], &sc.x[1], &sc.x[2]], 1.0).unwrap();
            // The true tensor in standardized coordinates: cameras T P.
            let t_std = transform_trifocal(&t_px, &data.t[0].t, &data.t[1].t, &data.t[2].t);
            let r: Vec<f64> = (0..data.len()).map(|k| data.residual(&t_std, k)).collect();
            if check == 0 {
                assert!(
                    r.iter().all(|&e| e < 1e-12),
                    "{:?}",
                    r.iter().cloned().fold(0.0, f64::max)
                );
            } else {
                // Mean of χ²₃ is 3; 400 samples give a standard error of about 0.12.
                let mean = r.iter().sum::<f64>() / r.len() as f64;
                assert!((mean - 3.0).abs() < 0.45, "mean {mean}");
            }
            // The pixel-frame round trip returns the tensor of the pixel cameras.
            let back = data.to_pixels(&t_std);
            assert!(crate::geom::projective_distance(&back.to_array(), &t_px.to_array()) < 1e-10);
        }
    }

    #[test]
    fn recovers_tensor_and_inliers_with_30_percent_outliers() {
        let sc = scene(300, 0.3, 1.0, 2);
        let out =
            ransac_trifocal(&sc.x[0], &sc.x[1], &sc.x[2], 1.0, &RobustOptions::default()).unwrap();
        let tp = out
            .inliers
            .iter()
            .zip(&sc.inlier)
            .filter(|(a, b)| **a && **b)
            .count() as f64;
        let precision = tp / out.inlier_count as f64;
        let recall = tp / sc.inlier.iter().filter(|b| **b).count() as f64;
        assert!(
            precision >= 0.98 && recall >= 0.97,
            "p {precision} r {recall}"
        );
        // Point transfer of noise-free triples into view k.
        let clean = scene(100, 0.0, 0.0, 3);
        let mut s = 0.0;
        for p in 0..100 {
            let y = out
                .model
                .transfer_point(&hom(&clean.x[0][p]), &hom(&clean.x[1][p]))
                .unwrap();
            s += (Vec2::new(y.x / y.z, y.y / y.z) - clean.x[2][p]).norm_squared();
        }
        let rms = (s / 100.0).sqrt();
        assert!(rms < 1.5, "transfer RMS {rms} px");
        assert!((out.model.norm() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_input_is_refused() {
        let sc = scene(30, 0.0, 1.0, 4);
        let opts = RobustOptions::default();
        let err = ransac_trifocal(&sc.x[0], &sc.x[1], &sc.x[2][..29], 1.0, &opts).unwrap_err();
        assert!(!err.is_degenerate());
        let err =
            ransac_trifocal(&sc.x[0][..6], &sc.x[1][..6], &sc.x[2][..6], 1.0, &opts).unwrap_err();
        assert!(
            err.is_degenerate() && err.to_string().contains("point triples"),
            "{err}"
        );
    }
}
