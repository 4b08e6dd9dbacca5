//! The sign-count focus of expansion of §4.1.
//!
//! # Derivation for our frame (x right, y down)
//!
//! Under pure translation (Eq. 9) the flow is `u = (W/Z)(x − x_f)`,
//! `v = (W/Z)(y − y_f)` with `(x_f, y_f) = (U/W, V/W)`: for an approaching
//! camera (`W > 0`) the flow points away from the FOE. If the textured
//! samples are spread uniformly over the image columns `[x_min, x_max]`
//! (width `W_I = x_max − x_min` in focal units), the fraction of samples whose
//! horizontal flow points in the `+x` direction (to the *right* in our frame)
//! is `h₊ = (x_max − x_f)/W_I`, hence
//!
//! ```text
//! x_f = x_c − (h₊ − ½) · W_I,      y_f = y_c − (v₊ − ½) · H_I,
//! ```
//!
//! with `v₊` the fraction of `+y` (*downward*) vertical components and
//! `(x_c, y_c)` the focal coordinates of the image centre (0 when the
//! principal point is the centre). The signs are those of the normal flow,
//! `sign(V_n · e_x) = −sign(It · Ix)` (no division needed), which agree with
//! those of the flow with probability `1 − Φ/π` (Appendix 1); the estimate is
//! therefore biased towards the centre, most where the flow is nearly
//! perpendicular to the axis considered.
//!
//! The report prints `(−(h_p − 0.5) W_I/2, −(v_p − 0.5) H_I/2)` with `h_p`
//! the fraction "positively oriented (i.e. towards the left)" and `v_p`
//! "(upwards)". Read literally (left = −x here), the sign would put the FOE on
//! the wrong side, so "positive" must mean the `+x` (`+y`) axis direction; and
//! the factor ½ would keep the estimate within the central half of the image,
//! contradicting the report's own statement that an FOE outside the image
//! lands on the border. We therefore use scale `W_I` (`H_I`) times a
//! configurable `gain` ([`FoeConfig::gain`], default 1; 0.5 reproduces the
//! printed formula; values above 1 partly compensate the centre bias).
//!
//! Texture is rarely spread uniformly; by default
//! ([`FoeConfig::spatial_quantile`]) the estimate is instead the position
//! with `h₊` of the *counted samples* to its right (a quantile of their
//! column histogram), which is exact for exact flow signs whatever the
//! texture layout; the uniform formula above is the report's.
//!
//! When a fraction is within [`FoeConfig::border_fraction`] of 0 or 1, or the
//! gained estimate leaves the image, the FOE is declared outside and the
//! estimate is moved to the image border along the ray from the principal
//! point ([`Intrinsics::clip_to_image`]): only its direction is known.
//!
//! A known rotation during the frame pair (`A`, `B` per frame) is removed
//! before counting: `It ← It + ∇I · (u_r, v_r)` with the rotational flow of
//! Eq. 10, `u_r = A xy − B(1 + x²)`, `v_r = A(1 + y²) − B xy`.

use crate::camera::{FocalPoint, Intrinsics};
use crate::error::FieldError;
use crate::motion::derivatives::Derivatives;
use crate::observation::{Degeneracy, FoeObservation, PanTilt};

/// Options of the sign-count FOE (scenario section `[estimator.foe]`).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct FoeConfig {
    /// Scale applied to `(h₊ − ½) W_I` (default 1; 0.5 is the printed formula).
    pub gain: f64,
    /// Count a horizontal (vertical) normal-flow sign only when the gradient
    /// lies within this angle of the x (y) axis; 90 counts every sample (the
    /// report's method). Degrees.
    pub axis_cone_deg: f64,
    /// A sign fraction closer than this to 0 or 1 means the FOE is outside
    /// the image (default 0.03).
    pub border_fraction: f64,
    /// Place the FOE at the quantile of the counted samples' positions
    /// instead of assuming them uniformly spread over the image (default
    /// true; false is the report's formula).
    pub spatial_quantile: bool,
}

impl Default for FoeConfig {
    fn default() -> Self {
        Self {
            gain: 1.0,
            axis_cone_deg: 90.0,
            border_fraction: 0.03,
            spatial_quantile: true,
        }
    }
}

impl FoeConfig {
    /// Checks the ranges: `gain > 0`, `axis_cone_deg` in (0, 90],
    /// `border_fraction` in [0, 0.5).
    pub fn validate(&self) -> Result<(), FieldError> {
        crate::error::positive("gain", self.gain)?;
        let c = crate::error::finite("axis_cone_deg", self.axis_cone_deg)?;
        if !(c > 0.0 && c <= 90.0) {
            return Err(FieldError::new(
                "axis_cone_deg",
                format!("must be in (0, 90] (got {c})"),
            ));
        }
        let b = crate::error::finite("border_fraction", self.border_fraction)?;
        if !(0.0..0.5).contains(&b) {
            return Err(FieldError::new(
                "border_fraction",
                format!("must be in [0, 0.5) (got {b})"),
            ));
        }
        Ok(())
    }
}

/// The counts behind a sign-count FOE.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SignCounts {
    /// Samples with a `+x` (rightward) horizontal normal-flow component.
    pub x_pos: usize,
    /// Samples with a `−x` horizontal component.
    pub x_neg: usize,
    /// Samples with a `+y` (downward) vertical component.
    pub y_pos: usize,
    /// Samples with a `−y` vertical component.
    pub y_neg: usize,
}

impl SignCounts {
    /// `h₊`, the fraction of rightward components (0.5 when none counted).
    pub fn h_pos(&self) -> f64 {
        frac(self.x_pos, self.x_neg)
    }
    /// `v₊`, the fraction of downward components (0.5 when none counted).
    pub fn v_pos(&self) -> f64 {
        frac(self.y_pos, self.y_neg)
    }
}

fn frac(p: usize, n: usize) -> f64 {
    if p + n == 0 {
        0.5
    } else {
        p as f64 / (p + n) as f64
    }
}

/// Where the counted samples lie: per derivative-grid column, the number of
/// horizontal signs counted; per row, the number of vertical signs (reused
/// buffers).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SignHistograms {
    /// Horizontal signs counted in each grid column.
    pub cols: Vec<u32>,
    /// Vertical signs counted in each grid row.
    pub rows: Vec<u32>,
    /// Sample offset of the grid (`n/2`, pixels).
    pub offset: f64,
}

/// The pixel coordinate `p` such that `target` of the counted samples lie
/// beyond it (in the `+` direction), treating each bin's samples as spread
/// uniformly over its pixel.
fn quantile_position(hist: &[u32], target: usize, offset: f64) -> f64 {
    let mut acc = 0.0;
    let target = target as f64;
    for (i, &c) in hist.iter().enumerate().rev() {
        let c = c as f64;
        if c > 0.0 && acc + c >= target {
            let frac = (target - acc) / c;
            return i as f64 + offset + 0.5 - frac;
        }
        acc += c;
    }
    offset - 0.5
}

/// Counts the signs of the normal-flow components over the derivative grid
/// (samples with `|∇I| > threshold` gray levels per pixel), after removing
/// the rotational flow of `rotation_per_frame` (radians per frame); fills
/// `hist` with where the counted samples lie.
pub fn count_signs(
    d: &Derivatives,
    cam: &Intrinsics,
    threshold: f64,
    axis_cone_deg: f64,
    rotation_per_frame: PanTilt,
    hist: &mut SignHistograms,
) -> SignCounts {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2() {
        // SAFETY: `simd::avx2()` is true only if the CPU supports AVX2.
        return unsafe {
            count_signs_avx2(d, cam, threshold, axis_cone_deg, rotation_per_frame, hist)
        };
    }
    count_signs_impl(d, cam, threshold, axis_cone_deg, rotation_per_frame, hist)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn count_signs_avx2(
    d: &Derivatives,
    cam: &Intrinsics,
    threshold: f64,
    axis_cone_deg: f64,
    rotation_per_frame: PanTilt,
    hist: &mut SignHistograms,
) -> SignCounts {
    count_signs_impl(d, cam, threshold, axis_cone_deg, rotation_per_frame, hist)
}

#[inline(always)]
fn count_signs_impl(
    d: &Derivatives,
    cam: &Intrinsics,
    threshold: f64,
    axis_cone_deg: f64,
    rotation_per_frame: PanTilt,
    hist: &mut SignHistograms,
) -> SignCounts {
    hist.cols.clear();
    hist.cols.resize(d.width, 0);
    hist.rows.clear();
    hist.rows.resize(d.height, 0);
    hist.offset = d.offset();
    let thr2 = (threshold * threshold) as f32;
    // |Iy| ≤ t |Ix|, squared: Iy² ≤ t² Ix² (t = ∞ for 90°).
    let t2 = if axis_cone_deg >= 90.0 {
        f32::INFINITY
    } else {
        (axis_cone_deg.to_radians().tan().powi(2)) as f32
    };
    let rotate = rotation_per_frame != PanTilt::ZERO;
    let (a, b) = (rotation_per_frame.a, rotation_per_frame.b);
    let off = d.offset();
    let mut c = [0usize; 4];
    let cols = &mut hist.cols;
    for j in 0..d.height {
        let y = (j as f64 + off - cam.cy) / cam.fy;
        let row = j * d.width..(j + 1) * d.width;
        let (rx, ry, rt) = (&d.ix[row.clone()], &d.iy[row.clone()], &d.it[row]);
        // Rotational flow in pixels per frame along the row:
        // fx·u_r = fx(A x y − B(1 + x²)), fy·v_r = fy(A(1 + y²) − B x y).
        let (mut xpos, mut ypos, mut row_count) = (0u32, 0u32, 0u32);
        for i in 0..d.width {
            let (gx, gy) = (rx[i], ry[i]);
            let (gx2, gy2) = (gx * gx, gy * gy);
            let valid = gx2 + gy2 > thr2;
            let mut gt = rt[i];
            if rotate {
                let x = (i as f64 + off - cam.cx) / cam.fx;
                let ur = a * x * y - b * (1.0 + x * x);
                let vr = a * (1.0 + y * y) - b * x * y;
                gt += (gx as f64 * cam.fx * ur + gy as f64 * cam.fy * vr) as f32;
            }
            // sign(V_n·e_x) = sign(−It·Ix).
            let sx = -gt * gx;
            let sy = -gt * gy;
            let cx_ok = valid & (gy2 <= t2 * gx2) & (sx != 0.0);
            let cy_ok = valid & (gx2 <= t2 * gy2) & (sy != 0.0);
            xpos += (cx_ok & (sx > 0.0)) as u32;
            cols[i] += cx_ok as u32;
            ypos += (cy_ok & (sy > 0.0)) as u32;
            row_count += cy_ok as u32;
        }
        c[0] += xpos as usize;
        c[2] += ypos as usize;
        c[3] += (row_count - ypos) as usize;
        hist.rows[j] = row_count;
    }
    // Negative horizontal signs: counted minus positive.
    let counted_x: usize = cols.iter().map(|&v| v as usize).sum();
    c[1] = counted_x - c[0];
    SignCounts {
        x_pos: c[0],
        x_neg: c[1],
        y_pos: c[2],
        y_neg: c[3],
    }
}

/// Turns sign counts into an FOE (see the module documentation); with
/// [`FoeConfig::spatial_quantile`] the histograms place it at the quantile
/// of the counted positions. [`Degeneracy::NoTexture`] when fewer than
/// `min_pixels` signs were counted along either axis.
pub fn foe_from_counts(
    c: &SignCounts,
    hist: &SignHistograms,
    cam: &Intrinsics,
    cfg: &FoeConfig,
    min_pixels: usize,
) -> Result<FoeObservation, Degeneracy> {
    let nx = c.x_pos + c.x_neg;
    let ny = c.y_pos + c.y_neg;
    if nx < min_pixels.max(1) || ny < min_pixels.max(1) {
        return Err(Degeneracy::NoTexture {
            pixels_used: nx.min(ny),
        });
    }
    let (wi, hi) = cam.focal_size();
    let (x0, x1, y0, y1) = cam.focal_bounds();
    let (xc, yc) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let (h, v) = (c.h_pos(), c.v_pos());
    let (qx, qy) = if cfg.spatial_quantile && !hist.cols.is_empty() && !hist.rows.is_empty() {
        let u = quantile_position(&hist.cols, c.x_pos, hist.offset);
        let v = quantile_position(&hist.rows, c.y_pos, hist.offset);
        ((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy)
    } else {
        (xc - (h - 0.5) * wi, yc - (v - 0.5) * hi)
    };
    let p = FocalPoint::new(xc + cfg.gain * (qx - xc), yc + cfg.gain * (qy - yc));
    let bf = cfg.border_fraction;
    let at_border = h <= bf || h >= 1.0 - bf || v <= bf || v >= 1.0 - bf;
    let (clipped, outside_rect) = cam.clip_to_image(p);
    let (foe, outside) = if at_border && !outside_rect {
        // Push the estimate to the border along the ray from the principal point.
        let far = FocalPoint::new(p.x * 1e6, p.y * 1e6);
        if far.norm() > 0.0 {
            (cam.clip_to_image(far).0, true)
        } else {
            (p, false)
        }
    } else {
        (clipped, outside_rect)
    };
    if !foe.is_finite() {
        return Err(Degeneracy::NonFinite { what: "FOE" });
    }
    Ok(FoeObservation { foe, outside })
}

/// Sign-count FOE from derivatives: `count_signs` then `foe_from_counts`.
pub fn foe_sign_count(
    d: &Derivatives,
    cam: &Intrinsics,
    threshold: f64,
    cfg: &FoeConfig,
    min_pixels: usize,
    rotation_per_frame: PanTilt,
    hist: &mut SignHistograms,
) -> Result<(FoeObservation, SignCounts), Degeneracy> {
    let c = count_signs(
        d,
        cam,
        threshold,
        cfg.axis_cone_deg,
        rotation_per_frame,
        hist,
    );
    foe_from_counts(&c, hist, cam, cfg, min_pixels).map(|f| (f, c))
}

/// The sign-count FOE of §4.1 as a registered [`super::PairMethod`].
#[derive(Debug, Clone, Copy)]
pub struct SignCountFoe;

impl super::PairMethod for SignCountFoe {
    const NAME: &'static str = "foe";
    const DELIVERS: crate::observation::ObservationKind = crate::observation::ObservationKind::Foe;

    fn fit(ctx: &mut super::PairContext<'_>) -> Result<super::Fitted, Degeneracy> {
        let (f, counts) = ctx.foe.clone()?;
        let used = (counts.x_pos + counts.x_neg).min(counts.y_pos + counts.y_neg);
        Ok(super::Fitted::Foe(f, used))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Derivatives with the exact flow of a translation (W/Z = s) and
    /// gradient directions cycling over the circle.
    fn translation(cam: &Intrinsics, foe: FocalPoint, s: f64) -> Derivatives {
        let mut d = Derivatives {
            width: cam.width - 3,
            height: cam.height - 3,
            cell: 4,
            ..Default::default()
        };
        for j in 0..d.height {
            for i in 0..d.width {
                let ang = (i * 7 + j * 11) as f64 * 0.618;
                let (gx, gy) = (10.0 * ang.cos(), 10.0 * ang.sin());
                let q = cam.to_focal(d.position(i, j));
                let (u, v) = (s * (q.x - foe.x), s * (q.y - foe.y));
                d.ix.push(gx as f32);
                d.iy.push(gy as f32);
                d.it.push((-(gx * cam.fx * u + gy * cam.fy * v)) as f32);
            }
        }
        d
    }

    #[test]
    fn signs_follow_our_axes() {
        // FOE at the far left: all flows point right (+x), h₊ ≈ 1 → FOE on
        // the left border; with the axis cone, nearly exact.
        let cam = Intrinsics::report_default();
        let d = translation(&cam, FocalPoint::new(-5.0, 0.0), 0.01);
        let cfg = FoeConfig {
            axis_cone_deg: 30.0,
            ..Default::default()
        };
        let (f, c) = foe_sign_count(
            &d,
            &cam,
            1.0,
            &cfg,
            6,
            PanTilt::ZERO,
            &mut SignHistograms::default(),
        )
        .unwrap();
        assert!(c.h_pos() > 0.97, "h+ {}", c.h_pos());
        let (x0, ..) = cam.focal_bounds();
        assert!(f.outside && (f.foe.x - x0).abs() < 1e-9, "{f:?}");
    }

    #[test]
    fn rotation_is_removed_before_counting() {
        // Forward translation plus a pan B: without compensation the FOE moves.
        let cam = Intrinsics::report_default();
        let foe = FocalPoint::new(0.05, -0.03);
        let s = 0.01;
        let b = 0.004;
        let mut d = translation(&cam, foe, s);
        // Add the rotational flow of B to It.
        for j in 0..d.height {
            for i in 0..d.width {
                let k = j * d.width + i;
                let q = cam.to_focal(d.position(i, j));
                let (ur, vr) = (-b * (1.0 + q.x * q.x), -b * q.x * q.y);
                d.it[k] -= (d.ix[k] as f64 * cam.fx * ur + d.iy[k] as f64 * cam.fy * vr) as f32;
            }
        }
        let cfg = FoeConfig::default();
        let (raw, _) = foe_sign_count(
            &d,
            &cam,
            1.0,
            &cfg,
            6,
            PanTilt::ZERO,
            &mut SignHistograms::default(),
        )
        .unwrap();
        let (comp, _) = foe_sign_count(
            &d,
            &cam,
            1.0,
            &cfg,
            6,
            PanTilt::new(0.0, b),
            &mut SignHistograms::default(),
        )
        .unwrap();
        let (w, _) = cam.focal_size();
        assert!((comp.foe.x - foe.x).abs() < 0.1 * w, "compensated {comp:?}");
        assert!(
            (raw.foe.x - foe.x).abs() > (comp.foe.x - foe.x).abs() + 0.05 * w,
            "raw {raw:?}"
        );
    }

    #[test]
    fn no_texture_and_config_checks() {
        let cam = Intrinsics::report_default();
        let mut d = translation(&cam, FocalPoint::new(0.0, 0.0), 0.01);
        d.ix.iter_mut().for_each(|v| *v = 0.0);
        d.iy.iter_mut().for_each(|v| *v = 0.0);
        let r = foe_sign_count(
            &d,
            &cam,
            1.0,
            &FoeConfig::default(),
            6,
            PanTilt::ZERO,
            &mut SignHistograms::default(),
        );
        assert_eq!(r, Err(Degeneracy::NoTexture { pixels_used: 0 }));
        assert!(FoeConfig::default().validate().is_ok());
        let bad = FoeConfig {
            axis_cone_deg: 0.0,
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "axis_cone_deg");
        let bad = FoeConfig {
            gain: f64::NAN,
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "gain");
    }
}
