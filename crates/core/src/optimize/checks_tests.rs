//! The derivative checker ([`super::check_derivatives`]) on the implicit-feature problems of the
//! tensor estimators: F, H and E, each by the reduced and the direct method.
//!
//! The reduced (Sampson) residuals are explicit functions of the model, so all four checks
//! hold on noisy data. The direct method's Jacobian is that of the reduced feature system:
//! it is checked on noise-free data at the true model (with the cost and gauge), and its
//! gradient, cost and gauge on noisy data at the true model with the corrected features
//! projected onto it.

use super::check::{check_derivatives, DerivativeTolerances, Tolerance};
use super::implicit::{ImplicitModel, ImplicitProblem, Observations, OptimalMethod};
use super::problem::Problem;
use crate::estimate::essential::refine::EssentialModel;
use crate::estimate::essential::RelativePose;
use crate::estimate::fundamental::optimal::EpipolarModel;
use crate::estimate::homography::homography_dlt_raw;
use crate::estimate::homography::optimal::HomographyModel;
use crate::estimate::pairs::StandardizedPairs;
use crate::geom::{Mat3, Vec2};
use crate::synth::protocol_j::{trial, Geometry, Motion, Trial};
use crate::tensor::fundamental_from_cameras;

/// Every check; central differences of step 1e-6 on standardized data have truncation and
/// rounding errors near 1e-10.
const ALL: DerivativeTolerances = DerivativeTolerances::all(Tolerance::new(1e-9, 1e-6));

/// All but the Jacobian (for the direct method on noisy data).
const ENVELOPE: DerivativeTolerances = ALL.without_jacobian();

/// All but the gradient (at zero residual).
const EXACT: DerivativeTolerances = ALL.without_gradient();

/// A two-view trial in standardized coordinates: clean and noisy observations.
fn pairs(geometry: Geometry, seed: u64) -> (Trial, StandardizedPairs, Observations<4>) {
    let t = trial(2, geometry, Motion::Lateral, 40, 1.0, seed).unwrap();
    let data = StandardizedPairs::new(&t.noisy[0], &t.noisy[1], 1.0, 8).unwrap();
    let clean = Observations {
        observed: t.clean[0]
            .iter()
            .zip(&t.clean[1])
            .map(|(a, b)| {
                let (u, v) = (data.ti.apply_point(a), data.tj.apply_point(b));
                nalgebra::Vector4::new(u.x, u.y, v.x, v.y)
            })
            .collect(),
        sigma: data.observations().sigma,
    };
    (t, data, clean)
}

/// Runs the checks of one model at `truth`: reduced on noisy data (all), direct on clean
/// data (all but the gradient, which vanishes) and on noisy data (all but the Jacobian).
fn check_model<M, const K: usize, const P: usize>(
    model: &M,
    truth: M::Model,
    noisy: &Observations<4>,
    clean: &Observations<4>,
) where
    M: ImplicitModel<4, K, P>,
{
    let reduced = ImplicitProblem {
        model,
        obs: noisy,
        method: OptimalMethod::Reduced,
    };
    let report = check_derivatives(&reduced, &reduced.start(truth.clone()), 1e-6);
    report
        .verify(&ALL)
        .map_err(|m| format!("reduced: {m}"))
        .unwrap();
    for (obs, tol, what) in [(clean, &EXACT, "clean"), (noisy, &ENVELOPE, "noisy")] {
        let direct = ImplicitProblem {
            model,
            obs,
            method: OptimalMethod::Direct,
        };
        let state = direct.start(truth.clone());
        let report = check_derivatives(&direct, &state, 1e-6);
        assert_eq!(report.groups.len(), direct.groups());
        report
            .verify(tol)
            .map_err(|m| format!("direct, {what}: {m}"))
            .unwrap();
    }
}

#[test]
fn fundamental_problems_have_consistent_derivatives() {
    let (t, data, clean) = pairs(Geometry::Strong, 3);
    let f_px = fundamental_from_cameras(&t.cameras[0].projection(), &t.cameras[1].projection());
    let truth = data.to_standardized(&f_px);
    check_model(&EpipolarModel, truth, &data.observations(), &clean);
}

#[test]
fn homography_problems_have_consistent_derivatives() {
    let (_, data, clean) = pairs(Geometry::Planar, 4);
    let xy = |v: &[nalgebra::Vector4<f64>], o: usize| -> Vec<Vec2> {
        v.iter().map(|x| Vec2::new(x[o], x[o + 1])).collect()
    };
    // The plane's homography from the noise-free pairs (exact up to rounding).
    let truth: Mat3 =
        homography_dlt_raw(&xy(&clean.observed, 0), &xy(&clean.observed, 2), None).unwrap();
    check_model(&HomographyModel, truth, &data.observations(), &clean);
}

#[test]
fn essential_problems_have_consistent_derivatives() {
    let (t, data, clean) = pairs(Geometry::Strong, 5);
    let k = t.cameras[0].k;
    let model = EssentialModel {
        ki_inv: (data.ti.t * k).try_inverse().unwrap(),
        kj_inv: (data.tj.t * t.cameras[1].k).try_inverse().unwrap(),
    };
    let truth = RelativePose {
        r: t.cameras[1].r,
        t: t.cameras[1].t.normalize(),
    };
    check_model(&model, truth, &data.observations(), &clean);
}
