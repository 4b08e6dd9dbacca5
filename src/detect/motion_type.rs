//! Motion type of a detected region (§6.3): "lateral" versus "approaching"
//! or "receding", from the affine model of Eq. 11 fitted on the region's
//! samples against the background's.
//!
//! The least-squares moments of every region are accumulated on its samples
//! (same rows as [`crate::motion::affine`]: `φ = (gx, gx x, gx y, gy, gy x,
//! gy y)`, `φ·a = −It`), the background's are the whole-image moments minus
//! the regions', and both are solved by [`Moments::solve`]. For a static
//! surface at depth `Z` the divergence `(a2 + a6)/2` is `W/Z` (Eq. 17); a
//! region whose divergence exceeds the background's by more than
//! `max(divergence_ratio · |div_bg|, min_divergence_difference)` (the
//! `[detection.verdict]` knobs) comes
//! towards the camera faster than the scene ("approaching"), one below it by
//! as much recedes ("receding"); otherwise its independent motion is a
//! translation across the view ("lateral"). The residual translation is the
//! region's affine flow at its centroid minus the radial flow `div_bg ·
//! (c − FOE)` a static point there would have.

use crate::camera::{FocalPoint, Intrinsics, PixelPoint};
use crate::motion::affine::{Moments, SolveLimits};
#[cfg(test)]
use crate::motion::Derivatives;
use crate::observation::AffineParams;

/// Largest condition number accepted for a region's fit: regions are small,
/// so the whole-image normalisation of [`Moments::solve`] inflates it.
pub const REGION_MAX_CONDITION: f64 = 1e10;

/// The qualitative motion type of a region.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MotionType {
    /// Moves across the view (divergence as the static scene's).
    Lateral,
    /// Comes towards the camera faster than the static scene.
    Approaching,
    /// Comes towards the camera slower than the static scene, or recedes.
    Receding,
    /// The region's affine fit failed (too few textured samples).
    Unknown,
}

impl MotionType {
    /// The label used in reports and JSON.
    pub fn label(&self) -> &'static str {
        match self {
            MotionType::Lateral => "lateral",
            MotionType::Approaching => "approaching",
            MotionType::Receding => "receding",
            MotionType::Unknown => "unknown",
        }
    }
}

/// One detected moving region and the numbers behind its verdict.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Region {
    /// Area in pixels (derivative samples).
    pub area_px: usize,
    /// Bounding box `[u_min, v_min, u_max, v_max]`, continuous pixel coordinates.
    pub bbox: [f64; 4],
    /// Centroid, continuous pixel coordinates.
    pub centroid: [f64; 2],
    /// The verdict.
    pub motion: MotionType,
    /// Divergence `(a2 + a6)/2` of the region's affine fit, 1/s.
    pub divergence: Option<f64>,
    /// Least-squares standard deviation of `divergence`, 1/s (residual
    /// variance × the normal matrix's inverse, see
    /// [`crate::detect::track::divergence_std`]).
    pub divergence_std: Option<f64>,
    /// Divergence of the background (every sample outside the regions), 1/s.
    pub background_divergence: Option<f64>,
    /// Mean residual flow over the region (its affine flow at the centroid
    /// minus the static radial flow there), pixels per frame.
    pub residual_flow_px: [f64; 2],
    /// The region's affine parameters, focal units per second.
    pub affine: Option<[f64; 6]>,
    /// Textured samples used by the region's fit.
    pub pixels_used: usize,
}

/// Adds sample `k` (focal position `x, y`) to `m` as [`crate::motion::affine::accumulate`] does.
#[inline]
#[cfg(test)]
pub fn add_sample(m: &mut Moments, d: &Derivatives, k: usize, x: f64, y: f64) {
    let (gx, gy, gt) = (d.ix[k] as f64, d.iy[k] as f64, d.it[k] as f64);
    let mono = [1.0, x, y, x * x, x * y, y * y];
    let p = [gx * gx, gx * gy, gy * gy];
    for (s, pv) in m.spatial.iter_mut().zip(p) {
        for (v, mv) in s.iter_mut().zip(mono) {
            *v += pv * mv;
        }
    }
    for (t, pv) in m.temporal.iter_mut().zip([gx * gt, gy * gt]) {
        for (v, mv) in t.iter_mut().zip(&mono[..3]) {
            *v += pv * mv;
        }
    }
    m.count += 1;
}

/// `a − b` for moments (the background = whole image minus regions).
pub fn subtract(a: &Moments, b: &Moments) -> Moments {
    let mut r = *a;
    for (rs, bs) in r.spatial.iter_mut().zip(&b.spatial) {
        for (v, w) in rs.iter_mut().zip(bs) {
            *v -= w;
        }
    }
    for (rt, bt) in r.temporal.iter_mut().zip(&b.temporal) {
        for (v, w) in rt.iter_mut().zip(bt) {
            *v -= w;
        }
    }
    r.count = a.count.saturating_sub(b.count);
    r
}

/// Divergence `(a2 + a6)/2` of a fit of `m`, per frame, with its parameters.
pub fn fit_divergence(
    m: &Moments,
    cam: &Intrinsics,
    max_condition: f64,
) -> Option<(AffineParams, f64, usize)> {
    let fit = m
        .solve(
            cam,
            SolveLimits {
                min_pixels: 6,
                max_condition,
            },
        )
        .ok()?;
    Some((fit.params, fit.params.inv_tau(), fit.pixels_used))
}

/// Thresholds of the verdict.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerdictThresholds {
    /// Fraction of the background divergence.
    pub ratio: f64,
    /// Absolute floor, 1/s.
    pub min_difference: f64,
}

/// The verdict from the region's and the background's divergence (1/s).
pub fn verdict(div_region: f64, div_background: f64, t: VerdictThresholds) -> MotionType {
    let thr = (t.ratio * div_background.abs()).max(t.min_difference);
    let delta = div_region - div_background;
    if delta > thr {
        MotionType::Approaching
    } else if delta < -thr {
        MotionType::Receding
    } else {
        MotionType::Lateral
    }
}

/// Builds the [`Region`] of one component: `m` its moments, `bg` the
/// background's fit (params per frame, divergence per frame), `dt` the frame
/// interval, `centroid`/`bbox` in pixels, `foe` the FOE used for detection.
#[allow(clippy::too_many_arguments)]
pub fn characterise(
    m: &Moments,
    bg: Option<f64>,
    cam: &Intrinsics,
    dt: f64,
    foe: FocalPoint,
    area_px: usize,
    centroid: PixelPoint,
    bbox: [f64; 4],
    t: VerdictThresholds,
) -> Region {
    let mut r = Region {
        area_px,
        bbox,
        centroid: [centroid.u, centroid.v],
        motion: MotionType::Unknown,
        divergence: None,
        divergence_std: None,
        background_divergence: bg.map(|b| b / dt),
        residual_flow_px: [0.0; 2],
        affine: None,
        pixels_used: m.count,
    };
    let Some((params, div, used)) = fit_divergence(m, cam, REGION_MAX_CONDITION) else {
        return r;
    };
    r.pixels_used = used;
    r.divergence = Some(div / dt);
    r.affine = Some(params.0.map(|v| v / dt));
    let c = cam.to_focal(centroid);
    let (u, v) = params.flow_at(c);
    let kb = bg.unwrap_or(0.0);
    r.residual_flow_px = [
        (u - kb * (c.x - foe.x)) * cam.fx,
        (v - kb * (c.y - foe.y)) * cam.fy,
    ];
    if let Some(b) = bg {
        r.motion = verdict(div / dt, b / dt, t);
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verdict_thresholds() {
        let t = VerdictThresholds {
            ratio: 0.5,
            min_difference: 0.05,
        };
        assert_eq!(verdict(0.11, 0.1, t), MotionType::Lateral);
        assert_eq!(verdict(0.2, 0.1, t), MotionType::Approaching);
        assert_eq!(
            verdict(0.07, 0.1, t),
            MotionType::Lateral,
            "within the 0.05 absolute floor"
        );
        assert_eq!(verdict(-0.2, 0.1, t), MotionType::Receding);
        assert_eq!(MotionType::Approaching.label(), "approaching");
    }

    #[test]
    fn moments_match_the_motion_module_and_subtract() {
        use crate::motion::affine::{accumulate, column_positions, Roi, UnitWeights};
        let cam = Intrinsics::new(30, 20, 50.0, 50.0, 15.0, 10.0).unwrap();
        let mut d = Derivatives {
            width: 27,
            height: 17,
            cell: 4,
            ..Default::default()
        };
        for k in 0..d.len() {
            let a = k as f32 * 0.71;
            d.ix.push(8.0 * a.cos());
            d.iy.push(8.0 * a.sin());
            d.it.push(0.3 * (k % 7) as f32 - 1.0);
        }
        let mut xs = Vec::new();
        column_positions(&d, &cam, &mut xs);
        let all = accumulate(&d, &cam, 1.0, Roi::full(&d), &xs, &UnitWeights);
        let mut mine = Moments::default();
        for j in 0..d.height {
            for i in 0..d.width {
                let p = cam.to_focal(d.position(i, j));
                add_sample(&mut mine, &d, j * d.width + i, p.x, p.y);
            }
        }
        assert_eq!(mine.count, all.count);
        for (a, b) in mine
            .spatial
            .iter()
            .flatten()
            .zip(all.spatial.iter().flatten())
        {
            assert!((a - b).abs() <= 1e-4 * b.abs().max(1.0), "{a} vs {b}");
        }
        let zero = subtract(&all, &mine);
        assert_eq!(zero.count, 0);
        assert!(zero.temporal.iter().flatten().all(|v| v.abs() < 1e-2));
    }
}
