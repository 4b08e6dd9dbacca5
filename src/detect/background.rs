//! The static background's expected motion, against which every sample is
//! tested (§4, §6.3), for a camera that is not aligned with its translation.
//!
//! **Model.** A static point at depth `Z` seen by a camera translating with
//! `T = (U, V, W)` and rotating with `Ω = (A, B, 0)` moves in the image by
//! (Eq. 2 / Eq. 10, per frame of `Δt`)
//!
//! ```text
//! u = k (x − x_f) + A x y − B (1 + x²),
//! v = k (y − y_f) + A (1 + y²) − B x y,       k = W Δt / Z,  (x_f, y_f) = (U/W, V/W),
//! ```
//!
//! i.e. the translational field radial from the FOE (magnitude unknown per
//! pixel: it depends on the depth) plus the rotational field, which does not
//! depend on depth. The detector removes the rotational field from `It` (as
//! the sign-count FOE does, [`crate::motion::foe`]), then tests the sign and
//! magnitude of the remaining normal flow against the radial field of
//! [`Background::foe`] ([`crate::detect::data`]). The per-pixel `k` is the
//! inverse-depth plane `k = c0 + c1 x + c2 y` of a planar static scene (the
//! floor), fitted on the pair.
//!
//! **Where the FOE comes from** ([`Background::from_estimate`]): what the
//! estimator already computed for this pair, per method:
//!
//! - `foe`: the sign-count FOE of §4.1 (already derotated);
//! - `affine`, `robust`: the point where the fitted affine field (Eq. 11),
//!   less the rotational part of Eq. 13 (`a1 + B`, `a4 − A`), vanishes:
//!   `[a2 a3; a5 a6] e = −(a1 + B, a4 − A)`; for a plane this is the FOE
//!   only to first order (the affine model drops the quadratic terms of
//!   the planar flow, Eq. 12), so by default the detector refines it
//!   ([`refine_foe`]).
//!
//! **Refinement** ([`refine_foe`], `[detection.foe] refine_iterations`):
//! Gauss–Newton on the five numbers `(c0, c1, c2, x_f, y_f)` of the exact
//! model of a translating plane, `−It = k(p) ∇I·(p − FOE)`, every equation
//! weighted as in [`crate::detect::data::fit_inverse_depth`] and by Tukey's
//! biweight of its normal-flow residual (so that the moving object does not
//! pull the FOE), started from the estimator's FOE and plane. It is part of
//! the detector's per-pair background fit, not a second estimation of the
//! pair.
//!
//! **Degenerate cases** are typed: no divergence in the affine field
//! (`det [a2 a3; a5 a6] ≈ 0`: no forward translation) or an FOE farther than
//! `[detection.foe] max_distance` focal units from the centre is
//! [`Degeneracy::FoeAtInfinity`]; a non-finite estimate is
//! [`Degeneracy::NonFinite`]. An FOE outside the image but within that
//! distance is used as it is (and flagged in the detection summary).

use crate::camera::{FocalPoint, Intrinsics};
use crate::error::{positive, FieldError};
use crate::motion::{Derivatives, Estimate, Method};
use crate::observation::{AffineParams, Degeneracy, PanTilt};

/// Which FOE the run loop and the misalignment sweep hand the detector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FoeSource {
    /// The estimator's FOE for this pair, and its rotation (default).
    Estimated,
    /// The image centre and no rotation: the aligned configuration the
    /// detector assumed before (kept to compare).
    Centre,
}

/// `[detection.foe]`: where the detector's FOE comes from and how it is refined.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectionFoe {
    /// `"estimated"` (default) or `"centre"`.
    pub source: FoeSource,
    /// Gauss–Newton iterations of the joint FOE and inverse-depth plane fit
    /// started from the estimated FOE (default 6, at most 20; 0 uses the
    /// estimate as it is). Needs the inverse-depth plane
    /// (`magnitude.plane.enabled`); never applied to the centre.
    pub refine_iterations: usize,
    /// An FOE farther than this from the image centre (focal units, default
    /// 10, i.e. ~84° off the optical axis) is "at infinity":
    /// [`Degeneracy::FoeAtInfinity`].
    pub max_distance: f64,
}

impl Default for DetectionFoe {
    fn default() -> Self {
        Self {
            source: FoeSource::Estimated,
            refine_iterations: 6,
            max_distance: 10.0,
        }
    }
}

impl DetectionFoe {
    /// Checks every field; the error names it relative to the table.
    pub fn validate(&self) -> Result<(), FieldError> {
        if self.refine_iterations > 20 {
            return Err(FieldError::new(
                "refine_iterations",
                format!("must be ≤ 20 (got {})", self.refine_iterations),
            ));
        }
        positive("max_distance", self.max_distance).map(|_| ())
    }
}

/// Where the FOE of a [`Background`] came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FoeOrigin {
    /// Assumed at the image centre (aligned camera); never refined.
    Centre,
    /// Given by the caller.
    Given,
    /// The sign-count FOE of §4.1.
    SignCount,
    /// Where the derotated affine field vanishes.
    Affine,
}

/// The background's motion during one frame pair: FOE (focal units) and the
/// rotation during the pair (radians per unit time, as
/// [`crate::observation::AffineObservation::rotation_during`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Background {
    /// Focus of expansion of the translational field.
    pub foe: FocalPoint,
    /// Rotation `(A, B)` during the pair, radians per unit time.
    pub rotation: PanTilt,
    /// Where `foe` came from.
    pub origin: FoeOrigin,
}

impl Background {
    /// The aligned assumption: FOE at the image centre, no rotation.
    pub const CENTRE: Background = Background {
        foe: FocalPoint { x: 0.0, y: 0.0 },
        rotation: PanTilt::ZERO,
        origin: FoeOrigin::Centre,
    };

    /// A caller's FOE, no rotation (refined like an estimate).
    pub fn given(foe: FocalPoint) -> Self {
        Self {
            foe,
            rotation: PanTilt::ZERO,
            origin: FoeOrigin::Given,
        }
    }

    /// The background of a pair from what the estimator computed for it
    /// (see the module documentation), `rotation_during` the rotation
    /// present during the pair, `max_distance` the "at infinity" bound.
    pub fn from_estimate(
        est: &Estimate,
        method: Method,
        rotation_during: PanTilt,
        max_distance: f64,
    ) -> Result<Self, Degeneracy> {
        let (foe, origin) = match (method, est.affine) {
            (Method::Affine | Method::Robust, Some(a)) => {
                (foe_of_affine(&a, rotation_during)?, FoeOrigin::Affine)
            }
            _ => match est.foe {
                Some(f) => (f.foe, FoeOrigin::SignCount),
                None => return Err(Degeneracy::FoeAtInfinity),
            },
        };
        if !foe.is_finite() {
            return Err(Degeneracy::NonFinite { what: "FOE" });
        }
        if foe.x.hypot(foe.y) > max_distance {
            return Err(Degeneracy::FoeAtInfinity);
        }
        Ok(Self {
            foe,
            rotation: rotation_during,
            origin,
        })
    }
}

/// Where the affine field `params` (per unit time, Eq. 11), less the
/// rotational part of Eq. 13 (`a1 = −U/Z0 − B`, `a4 = −V/Z0 + A`),
/// vanishes. [`Degeneracy::FoeAtInfinity`] when the linear part is
/// (nearly) singular relative to its size, i.e. no divergence.
pub fn foe_of_affine(params: &AffineParams, rotation: PanTilt) -> Result<FocalPoint, Degeneracy> {
    let (a1, a4) = (params.a1() + rotation.b, params.a4() - rotation.a);
    let (a2, a3, a5, a6) = (params.a2(), params.a3(), params.a5(), params.a6());
    let det = a2 * a6 - a3 * a5;
    let scale = (a2 * a2 + a3 * a3 + a5 * a5 + a6 * a6).max(f64::MIN_POSITIVE);
    // NaN-safe: a NaN determinant is singular too.
    if det.abs().partial_cmp(&(1e-6 * scale)) != Some(std::cmp::Ordering::Greater) {
        return Err(Degeneracy::FoeAtInfinity);
    }
    let foe = FocalPoint {
        x: -(a6 * a1 - a3 * a4) / det,
        y: -(a2 * a4 - a5 * a1) / det,
    };
    if foe.is_finite() {
        Ok(foe)
    } else {
        Err(Degeneracy::FoeAtInfinity)
    }
}

/// Copies `d` into `out` with the rotational flow of `rot_frame` (radians
/// per frame) removed from `It`: `It ← It + ∇I · (u_r, v_r)` (Eq. 10, as
/// [`crate::motion::foe`]), so that the remaining normal flow is the
/// translational one. Reuses `out`'s buffers.
pub fn derotate(d: &Derivatives, cam: &Intrinsics, rot_frame: PanTilt, out: &mut Derivatives) {
    out.width = d.width;
    out.height = d.height;
    out.cell = d.cell;
    out.ix.clear();
    out.ix.extend_from_slice(&d.ix);
    out.iy.clear();
    out.iy.extend_from_slice(&d.iy);
    out.it.clear();
    out.it.extend_from_slice(&d.it);
    let (a, b) = (rot_frame.a, rot_frame.b);
    let off = d.offset();
    for j in 0..d.height {
        let y = (j as f64 + off - cam.cy) / cam.fy;
        for i in 0..d.width {
            let x = (i as f64 + off - cam.cx) / cam.fx;
            let ur = a * x * y - b * (1.0 + x * x);
            let vr = a * (1.0 + y * y) - b * x * y;
            let k = j * d.width + i;
            out.it[k] += (d.ix[k] as f64 * cam.fx * ur + d.iy[k] as f64 * cam.fy * vr) as f32;
        }
    }
}

/// Sample stride of the refinement (as the plane fit's).
const STRIDE: usize = 3;

/// Reused buffers of [`refine_foe`].
#[derive(Debug, Clone, Default)]
pub struct RefineScratch {
    x: Vec<f32>,
    y: Vec<f32>,
    gx: Vec<f32>,
    gy: Vec<f32>,
    it: Vec<f32>,
    ig2: Vec<f32>,
    w0: Vec<f32>,
}

/// Refines the FOE `foe0` and the inverse-depth plane `plane0` (per frame,
/// [`crate::detect::data::fit_inverse_depth`]) jointly by `iterations`
/// Gauss–Newton steps on `r = k(p) ∇I·(p − FOE) + It` (module
/// documentation), Tukey's scale halving from `4 · tukey_px` to `tukey_px`
/// pixels per frame; `xs` from [`crate::motion::affine::column_positions`].
/// Stops early when the FOE moves by less than 0.05 px. `None` when a step
/// is singular or leaves a non-finite or non-positive plane, or an FOE
/// beyond `max_distance` (the caller keeps `foe0`).
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
pub fn refine_foe(
    d: &Derivatives,
    cam: &Intrinsics,
    xs: &[f32],
    foe0: FocalPoint,
    plane0: [f64; 3],
    threshold: f64,
    confidence_gradient: f64,
    tukey_px: f64,
    iterations: usize,
    max_distance: f64,
    sc: &mut RefineScratch,
) -> Option<FocalPoint> {
    let thr2 = (threshold * threshold) as f32;
    let gc2 = (confidence_gradient * confidence_gradient) as f32;
    let off = d.offset();
    for v in [
        &mut sc.x,
        &mut sc.y,
        &mut sc.gx,
        &mut sc.gy,
        &mut sc.it,
        &mut sc.ig2,
        &mut sc.w0,
    ] {
        v.clear();
        // Room for every strided sample once: never grows afterwards.
        v.reserve(d.width.div_ceil(STRIDE) * d.height.div_ceil(STRIDE));
    }
    for j in (0..d.height).step_by(STRIDE) {
        let y = ((j as f64 + off - cam.cy) / cam.fy) as f32;
        let base = j * d.width;
        for i in (0..d.width.min(xs.len())).step_by(STRIDE) {
            let (ix, iy, it) = (d.ix[base + i], d.iy[base + i], d.it[base + i]);
            let gp2 = ix * ix + iy * iy;
            if !(gp2 > thr2 && gp2 < f32::INFINITY && it.is_finite()) {
                continue;
            }
            sc.x.push(xs[i]);
            sc.y.push(y);
            sc.gx.push(cam.fx as f32 * ix);
            sc.gy.push(cam.fy as f32 * iy);
            sc.it.push(it);
            sc.ig2.push(1.0 / gp2);
            sc.w0.push(1.0 / (gp2 + gc2));
        }
    }
    let mut th = [plane0[0], plane0[1], plane0[2], foe0.x, foe0.y];
    let tol = 0.05 / cam.fx;
    for it_n in 0..iterations {
        let scale = tukey_px * (1u64 << (2usize.saturating_sub(it_n))) as f64;
        let inv_c2 = 1.0 / (scale * scale);
        let mut a = [[0.0f64; 5]; 5];
        let mut b = [0.0f64; 5];
        for q in 0..sc.x.len() {
            let (x, y) = (sc.x[q] as f64, sc.y[q] as f64);
            let (gx, gy) = (sc.gx[q] as f64, sc.gy[q] as f64);
            let k = th[0] + th[1] * x + th[2] * y;
            let s = gx * (x - th[3]) + gy * (y - th[4]);
            let r = k * s + sc.it[q] as f64;
            let t = (1.0 - r * r * sc.ig2[q] as f64 * inv_c2).max(0.0);
            let w = t * t * sc.w0[q] as f64;
            if w == 0.0 {
                continue;
            }
            let jac = [s, s * x, s * y, -k * gx, -k * gy];
            for m in 0..5 {
                let wj = w * jac[m];
                b[m] -= wj * r;
                for n in m..5 {
                    a[m][n] += wj * jac[n];
                }
            }
        }
        for m in 0..5 {
            for n in 0..m {
                a[m][n] = a[n][m];
            }
        }
        let delta = solve5(a, b)?;
        for (t, dl) in th.iter_mut().zip(delta) {
            *t += dl;
        }
        if !th.iter().all(|v| v.is_finite()) || th[3].hypot(th[4]) > max_distance {
            return None;
        }
        if delta[3].hypot(delta[4]) < tol && it_n >= 2 {
            break;
        }
    }
    (th[0] > 0.0).then_some(FocalPoint { x: th[3], y: th[4] })
}

/// Solves `a x = b` (5 × 5) by Gaussian elimination with partial pivoting;
/// `None` when a pivot is negligible.
#[allow(clippy::needless_range_loop)]
fn solve5(mut a: [[f64; 5]; 5], mut b: [f64; 5]) -> Option<[f64; 5]> {
    let norm = a.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    if !(norm > 0.0 && norm.is_finite()) {
        return None;
    }
    for c in 0..5 {
        let p = (c..5).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs().partial_cmp(&(1e-14 * norm)) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..5 {
            let f = a[r][c] / a[c][c];
            for k in c..5 {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = [0.0; 5];
    for c in (0..5).rev() {
        let s: f64 = (c + 1..5).map(|k| a[c][k] * x[k]).sum();
        x[c] = (b[c] - s) / a[c][c];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn affine_foe_is_where_the_derotated_field_vanishes() {
        // u = 0.2 (x − 0.1) − B, v = 0.2 (y + 0.05) + A with A = 0.01, B = 0.03.
        let (a, b) = (0.01, 0.03);
        let p = AffineParams([-0.02 - b, 0.2, 0.0, 0.01 + a, 0.0, 0.2]);
        let e = foe_of_affine(&p, PanTilt::new(a, b)).unwrap();
        assert!(
            (e.x - 0.1).abs() < 1e-12 && (e.y + 0.05).abs() < 1e-12,
            "{e:?}"
        );
        // Ignoring the rotation puts it elsewhere.
        let e0 = foe_of_affine(&p, PanTilt::ZERO).unwrap();
        assert!((e0.x - 0.1).abs() > 0.1, "{e0:?}");
        // No divergence: at infinity.
        let lateral = AffineParams([0.05, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(
            foe_of_affine(&lateral, PanTilt::ZERO),
            Err(Degeneracy::FoeAtInfinity)
        );
    }

    #[test]
    fn far_or_missing_foe_is_at_infinity() {
        use crate::observation::{AffineObservation, Observation};
        // u = 0.01 (x − 20), v = 0.01 y: the FOE 20 focal units away.
        let params = AffineParams([-0.2, 0.01, 0.0, 0.0, 0.0, 0.01]);
        let est = Estimate {
            observation: Observation::Affine(AffineObservation {
                params,
                rotation_during: PanTilt::ZERO,
            }),
            foe: None,
            affine: Some(params),
            quadratic: None,
            pixels_used: 100,
            condition: Some(1.0),
            covariance: None,
        };
        let far = Background::from_estimate(&est, Method::Robust, PanTilt::ZERO, 10.0);
        assert_eq!(far, Err(Degeneracy::FoeAtInfinity));
        let b = Background::from_estimate(&est, Method::Affine, PanTilt::ZERO, 30.0).unwrap();
        assert!(
            (b.foe.x - 20.0).abs() < 1e-9 && b.origin == FoeOrigin::Affine,
            "{b:?}"
        );
        // The `foe` method without a sign-count FOE.
        let none = Background::from_estimate(&est, Method::Foe, PanTilt::ZERO, 10.0);
        assert_eq!(none, Err(Degeneracy::FoeAtInfinity));
    }

    #[test]
    fn refinement_recovers_an_offset_foe_on_a_synthetic_plane() {
        let cam = Intrinsics::new(60, 40, 80.0, 80.0, 30.0, 20.0).unwrap();
        let mut d = Derivatives {
            width: 57,
            height: 37,
            cell: 4,
            ..Default::default()
        };
        let plane = [0.01, 0.004, 0.012];
        let foe = FocalPoint { x: 0.2, y: -0.05 };
        let mut xs = Vec::new();
        crate::motion::affine::column_positions(&d, &cam, &mut xs);
        let mut state = 11u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as f64 / (1u64 << 31) as f64
        };
        for j in 0..d.height {
            let y = (j as f64 + d.offset() - cam.cy) / cam.fy;
            for &x in &xs {
                let x = x as f64;
                let a = rnd() * std::f64::consts::TAU;
                let g = 4.0 + 20.0 * rnd();
                let (ix, iy) = (g * a.cos(), g * a.sin());
                let k = plane[0] + plane[1] * x + plane[2] * y;
                let it = -k * (80.0 * ix * (x - foe.x) + 80.0 * iy * (y - foe.y));
                d.ix.push(ix as f32);
                d.iy.push(iy as f32);
                d.it.push(it as f32);
            }
        }
        let mut sc = RefineScratch::default();
        let e = refine_foe(
            &d,
            &cam,
            &xs,
            FocalPoint { x: 0.0, y: 0.0 },
            plane,
            2.0,
            4.0,
            0.4,
            10,
            10.0,
            &mut sc,
        )
        .unwrap();
        assert!(
            (e.x - foe.x).abs() * 80.0 < 0.5 && (e.y - foe.y).abs() * 80.0 < 0.5,
            "{e:?}"
        );
        // No iteration: no refinement (the start is returned unchanged).
        let e = refine_foe(
            &d,
            &cam,
            &xs,
            FocalPoint { x: 0.0, y: 0.0 },
            plane,
            2.0,
            4.0,
            0.4,
            0,
            10.0,
            &mut sc,
        )
        .unwrap();
        assert_eq!(e, FocalPoint { x: 0.0, y: 0.0 });
    }
}
