//! Accuracy measures of the photo test set (issue 13's targets): relative
//! errors of `a1, a4`, of `a2, a3, a5, a6` relative to the largest of them,
//! and the direction error of the affine FOE.

use crate::camera::{FocalPoint, Intrinsics};
use crate::observation::AffineParams;

/// The point where the affine flow `a` vanishes (the FOE of the affine
/// method, focal units); `None` when the linear part is singular.
pub fn affine_foe(a: &AffineParams) -> Option<FocalPoint> {
    let p = a.0;
    let det = p[1] * p[5] - p[2] * p[4];
    if det.is_nan() || det.abs() <= 1e-15 {
        return None;
    }
    let x = (-p[0] * p[5] + p[2] * p[3]) / det;
    let y = (-p[1] * p[3] + p[4] * p[0]) / det;
    let f = FocalPoint::new(x, y);
    f.is_finite().then_some(f)
}

/// Accuracy of an estimate against the truth, in the measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accuracy {
    /// `max(|â1 − a1|/|a1|, |â4 − a4|/|a4|)`.
    pub translation_rel: f64,
    /// `max |âi − ai|` over `a2, a3, a5, a6`, divided by the largest true
    /// `|ai|` of those four.
    pub linear_rel: f64,
    /// Angle between the directions (from the principal point) of the
    /// estimate's and the truth's affine FOE, degrees (`None` when either
    /// is undefined).
    pub foe_deg: Option<f64>,
}

/// Compares `est` with `truth`.
pub fn accuracy(est: &AffineParams, truth: &AffineParams) -> Accuracy {
    let (e, t) = (est.0, truth.0);
    let rel = |i: usize| (e[i] - t[i]).abs() / t[i].abs();
    let lin = [1, 2, 4, 5];
    let big = lin.iter().map(|&i| t[i].abs()).fold(0.0, f64::max);
    let foe_deg = match (affine_foe(est), affine_foe(truth)) {
        (Some(a), Some(b)) => Some(direction_error_deg(a, b)),
        _ => None,
    };
    Accuracy {
        translation_rel: rel(0).max(rel(3)),
        linear_rel: lin.iter().map(|&i| (e[i] - t[i]).abs()).fold(0.0, f64::max) / big,
        foe_deg,
    }
}

/// Angle between the directions of two image points from the principal
/// point, degrees in [0, 180].
pub fn direction_error_deg(a: FocalPoint, b: FocalPoint) -> f64 {
    let d = (a.y.atan2(a.x) - b.y.atan2(b.x))
        .to_degrees()
        .rem_euclid(360.0);
    d.min(360.0 - d)
}

/// Whether a focal point lies outside the image of `k`.
pub fn outside_image(k: &Intrinsics, p: FocalPoint) -> bool {
    let (x0, x1, y0, y1) = k.focal_bounds();
    p.x < x0 || p.x > x1 || p.y < y0 || p.y > y1
}
