//! Second pass: boundary refinement of each detected region by competing
//! motion models, as in Bouthemy & François (ref. [9]): once a region is
//! found, its own affine motion (Eq. 11, fitted on its samples) is a
//! hypothesis as precise as the static one, so that a sample is labelled by
//! which model explains its normal flow better rather than by whether the
//! static one fails.
//!
//! In a band around the region (its bounding box dilated by
//! `refine.margin` samples) every textured sample gets
//! `ΔU = w · (min((r_m/r₀)², c) − min((r_s/r₀)², c))`, with `r_s` the
//! normal-flow residual against the static interval ([`crate::detect::data`])
//! and `r_m = |−It − ∇I·v_a(p)| / |∇I|` against the region's affine flow
//! `v_a`. A sample both models explain equally (the aperture problem: a
//! gradient perpendicular to the region's motion) carries no evidence and
//! takes its label from its neighbours through the Potts prior; a static
//! sample next to the region, which the first pass's evidence window
//! dilated into it, now has evidence for "static". The energies are summed
//! over a `(2 r + 1)²` window (`refine.support_radius`) and ICM restarts
//! from the current labels inside the band ([`crate::detect::mrf::Icm::refine`]).

use crate::camera::Intrinsics;
use crate::detect::config::DetectionConfig;
use crate::detect::data::RadialModel;
use crate::motion::Derivatives;

/// A rectangle of the derivative grid, `[i0, j0, i1, j1)` (end exclusive).
pub type Rect = [usize; 4];

/// The band of a component with inclusive sample bounding box `bbox`,
/// dilated by `margin` samples and clipped to the `w × h` grid.
pub fn band(bbox: [usize; 4], margin: usize, w: usize, h: usize) -> Rect {
    [
        bbox[0].saturating_sub(margin),
        bbox[1].saturating_sub(margin),
        (bbox[2] + margin + 1).min(w),
        (bbox[3] + margin + 1).min(h),
    ]
}

/// Fills `out` (rectangle-local, row-major, `(i1 − i0) × (j1 − j0)`) with the
/// competing-model `ΔU` of the module documentation; `flow` is the region's
/// affine model per frame, focal units (`u = a0 + a1 x + a2 y`,
/// `v = a3 + a4 x + a5 y`); `xs` from
/// [`crate::motion::affine::column_positions`].
#[allow(clippy::too_many_arguments)]
pub fn competing_energies(
    d: &Derivatives,
    cam: &Intrinsics,
    model: &RadialModel,
    cfg: &DetectionConfig,
    xs: &[f32],
    flow: &[f64; 6],
    rect: Rect,
    out: &mut Vec<f32>,
) {
    let [i0, j0, i1, j1] = rect;
    let rw = i1.saturating_sub(i0);
    out.clear();
    out.resize(rw * j1.saturating_sub(j0), 0.0);
    if xs.len() != d.width || i1 > d.width || j1 > d.height {
        return;
    }
    let thr2 = (cfg.gradient_threshold * cfg.gradient_threshold) as f32;
    let gc2 = (cfg.decision.confidence_gradient * cfg.decision.confidence_gradient) as f32;
    let inv_r0 = (1.0 / cfg.decision.residual_threshold_px) as f32;
    let inv_r02 = inv_r0 * inv_r0;
    let cap = cfg.decision.max_energy as f32;
    let (fx, fy) = (cam.fx as f32, cam.fy as f32);
    let (k_lo, k_hi) = (model.k_lo as f32, model.k_hi.min(1e30) as f32);
    let plane = model.plane.map(|c| c.map(|v| v as f32));
    let (flo, fhi) = (
        model.plane_factors.0 as f32,
        model.plane_factors.1.min(1e30) as f32,
    );
    let (ex, ey) = (model.foe.x as f32, model.foe.y as f32);
    let a = flow.map(|v| v as f32);
    let off = d.offset();
    for j in j0..j1 {
        let y = ((j as f64 + off - cam.cy) / cam.fy) as f32;
        let dy = y - ey;
        let (p0, p1) = match plane {
            Some(c) => (c[0] + c[2] * y, c[1]),
            None => (0.0, 0.0),
        };
        let (u0, v0) = (a[0] + a[2] * y, a[3] + a[5] * y);
        let base = j * d.width;
        let o = &mut out[(j - j0) * rw..(j - j0 + 1) * rw];
        let row = base + i0..base + i1;
        let (rx, ry, rt) = (&d.ix[row.clone()], &d.iy[row.clone()], &d.it[row]);
        for ((((o, &x), &ix), &iy), &it) in o.iter_mut().zip(&xs[i0..i1]).zip(rx).zip(ry).zip(rt) {
            let gp2 = ix * ix + iy * iy;
            let ok = gp2 > thr2 && gp2.is_finite() && it.is_finite();
            if !ok {
                continue;
            }
            let (gx, gy) = (fx * ix, fy * iy);
            let s = gx * (x - ex) + gy * dy;
            let (kl, kh) = if plane.is_some() {
                let kp = (p0 + p1 * x).max(0.0);
                (kp * flo, kp * fhi)
            } else {
                (k_lo, k_hi)
            };
            let (lo, hi) = if s > 0.0 {
                (kl * s, kh * s)
            } else {
                (kh * s, kl * s)
            };
            let m = -it;
            let es = (lo - m).max(m - hi).max(0.0);
            let em = m - (gx * (u0 + a[1] * x) + gy * (v0 + a[4] * x));
            let inv = inv_r02 / gp2;
            let w = gp2 / (gp2 + gc2);
            *o = w * ((em * em * inv).min(cap) - (es * es * inv).min(cap));
        }
    }
}

/// Sums the rectangle-local `du` (`rw` wide) over `(2r + 1)²` windows
/// clipped to the rectangle into `out`.
pub fn box_sum(du: &[f32], rw: usize, r: usize, out: &mut Vec<f32>) {
    out.clear();
    out.resize(du.len(), 0.0);
    if rw == 0 {
        return;
    }
    let rh = du.len() / rw;
    for j in 0..rh {
        let (lo, hi) = (j.saturating_sub(r), (j + r).min(rh - 1));
        for i in 0..rw {
            let (a, b) = (i.saturating_sub(r), (i + r).min(rw - 1));
            let mut s = 0.0;
            for jj in lo..=hi {
                s += du[jj * rw + a..=jj * rw + b].iter().sum::<f32>();
            }
            out[j * rw + i] = s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::FocalPoint;

    #[test]
    fn the_better_model_wins_and_the_aperture_case_abstains() {
        let cam = Intrinsics::new(10, 10, 100.0, 100.0, 1.5, 1.0).unwrap();
        // Two samples at focal (∓0.005, 0), next to the FOE: static flow ≤ 0.005 px; the region
        // translates 0.5 px/frame along +x (0.005 focal).
        let d = Derivatives {
            width: 2,
            height: 1,
            cell: 2,
            ix: vec![10.0, 0.0],
            iy: vec![0.0, 10.0],
            it: vec![-5.0, 0.0],
        };
        let mut xs = Vec::new();
        crate::motion::affine::column_positions(&d, &cam, &mut xs);
        let mut cfg = DetectionConfig::default();
        cfg.decision.confidence_gradient = 0.0;
        let m = RadialModel::plane(FocalPoint { x: 0.0, y: 0.0 }, [0.01, 0.0, 0.0], &cam, &cfg);
        let mut out = Vec::new();
        competing_energies(
            &d,
            &cam,
            &m,
            &cfg,
            &xs,
            &[0.005, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0, 0, 2, 1],
            &mut out,
        );
        // Sample 0: 0.5 px of normal flow, the region explains it (ΔU = 0 − 4).
        assert!(out[0] < -3.0, "{out:?}");
        // Sample 1: gradient ⟂ motion, both models predict 0: no evidence.
        assert!(out[1].abs() < 1e-3, "{out:?}");
        assert_eq!(band([2, 3, 4, 5], 2, 6, 7), [0, 1, 6, 7]);
        let mut s = Vec::new();
        box_sum(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 3, 1, &mut s);
        assert_eq!(s, vec![12.0, 21.0, 16.0, 12.0, 21.0, 16.0]);
    }
}
