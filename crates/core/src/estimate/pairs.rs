//! Standardized two-view correspondences shared by the two-view estimators.

use crate::error::{MvgError, Result};
use crate::geom::{Vec2, Vec3};
use crate::optimize::Observations;
use crate::standardize::{hartley, ImageTransform};
use nalgebra::Vector4;

/// Hartley-standardized correspondences with each image's noise variance in those units.
pub(crate) struct StandardizedPairs {
    pub ui: Vec<Vec3>,
    pub uj: Vec<Vec3>,
    pub ti: ImageTransform,
    pub tj: ImageTransform,
    pub var_i: f64,
    pub var_j: f64,
}

impl StandardizedPairs {
    /// Checks the pairs (at least `min`), standardizes each image and carries σ into its units.
    pub fn new(xi: &[Vec2], xj: &[Vec2], sigma_px: f64, min: usize) -> Result<Self> {
        check_pairs(xi, xj, min)?;
        check_sigma(sigma_px)?;
        let ti = hartley(xi.iter().copied())?;
        let tj = hartley(xj.iter().copied())?;
        let ui = xi
            .iter()
            .map(|p| ti.apply(&Vec3::new(p.x, p.y, 1.0)))
            .collect();
        let uj = xj
            .iter()
            .map(|p| tj.apply(&Vec3::new(p.x, p.y, 1.0)))
            .collect();
        let (si, sj) = (sigma_px * ti.scale(), sigma_px * tj.scale());
        Ok(Self {
            ui,
            uj,
            ti,
            tj,
            var_i: si * si,
            var_j: sj * sj,
        })
    }

    /// The standardized observations `(x_i, y_i, x_j, y_j)` with their σ in those units.
    pub fn observations(&self) -> Observations<4> {
        let (si, sj) = (self.var_i.sqrt(), self.var_j.sqrt());
        Observations {
            observed: self
                .ui
                .iter()
                .zip(&self.uj)
                .map(|(u, v)| Vector4::new(u.x, u.y, v.x, v.y))
                .collect(),
            sigma: Vector4::new(si, si, sj, sj),
        }
    }

    /// Corrected standardized features back to pixel pairs.
    pub fn corrected_to_pixels(&self, corrected: &[Vector4<f64>]) -> (Vec<Vec2>, Vec<Vec2>) {
        let back = |t: &ImageTransform, x: f64, y: f64| {
            let p = t.t_inv * Vec3::new(x, y, 1.0);
            Vec2::new(p.x / p.z, p.y / p.z)
        };
        corrected
            .iter()
            .map(|c| (back(&self.ti, c[0], c[1]), back(&self.tj, c[2], c[3])))
            .unzip()
    }
}

/// Checks a noise level σ (px per coordinate): finite and positive.
pub(crate) fn check_sigma(sigma_px: f64) -> Result<()> {
    if sigma_px.is_finite() && sigma_px > 0.0 {
        Ok(())
    } else {
        Err(MvgError::argument(
            "sigma",
            format!("the noise level must be finite and > 0, got {sigma_px}"),
        ))
    }
}

/// Checks that three point lists (of views `i`, `j`, `k`) have the same length.
pub(crate) fn check_triples(xi: &[Vec2], xj: &[Vec2], xk: &[Vec2]) -> Result<()> {
    if xi.len() == xj.len() && xi.len() == xk.len() {
        return Ok(());
    }
    Err(MvgError::argument(
        "xj, xk",
        format!(
            "point lists differ in length: {}, {}, {}",
            xi.len(),
            xj.len(),
            xk.len()
        ),
    ))
}

/// Checks the entries of a tensor (`name`, e.g. `"t"`, describing it as `what`): finite and
/// not all zero.
pub(crate) fn check_tensor(name: &str, what: &str, entries: &[f64]) -> Result<()> {
    if !entries.iter().all(|v| v.is_finite()) {
        return Err(MvgError::argument(
            name,
            format!("the {what} has a non-finite entry"),
        ));
    }
    if entries.iter().all(|v| *v == 0.0) {
        return Err(MvgError::argument(name, format!("the {what} is zero")));
    }
    Ok(())
}

/// Check two lists of corresponding pixel points before a two-view estimator runs: equal
/// lengths, at least `min` pairs (exactly `min` when `exact`), every coordinate finite.
///
/// `method` names the estimator in the error message. All failures are
/// [`MvgError::InvalidInput`].
pub(crate) fn check_correspondences(
    xi: &[Vec2],
    xj: &[Vec2],
    min: usize,
    exact: bool,
    method: &str,
) -> Result<()> {
    if xi.len() != xj.len() {
        return Err(MvgError::argument(
            "xj",
            format!(
                "{method}: {} points in view i but {} in view j",
                xi.len(),
                xj.len()
            ),
        ));
    }
    if exact && xi.len() != min {
        return Err(MvgError::argument(
            "xi",
            format!(
                "{method} needs exactly {min} correspondences, got {}",
                xi.len()
            ),
        ));
    }
    if xi.len() < min {
        return Err(MvgError::argument(
            "xi",
            format!(
                "{method} needs at least {min} correspondences, got {}",
                xi.len()
            ),
        ));
    }
    check_finite(&[("xi", xi), ("xj", xj)])
}

/// [`check_correspondences`] of a two-view estimator that needs at least `min` pairs.
pub(crate) fn check_pairs(xi: &[Vec2], xj: &[Vec2], min: usize) -> Result<()> {
    check_correspondences(xi, xj, min, false, "two-view estimation")
}

/// Checks that every coordinate of every named point list is finite.
pub(crate) fn check_finite(views: &[(&str, &[Vec2])]) -> Result<()> {
    for &(name, pts) in views {
        if let Some(k) = pts
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(MvgError::argument(
                name,
                format!(
                    "point {k} has a non-finite coordinate ({}, {})",
                    pts[k].x, pts[k].y
                ),
            ));
        }
    }
    Ok(())
}
