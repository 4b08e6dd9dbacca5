//! Per-sample data energies: the measured normal flow against the radial
//! expansion of a static scene under translation (§4, Eq. 3 with no rotation).
//!
//! For a static point at depth `Z` and a camera translating with `(U, V, W)`,
//! the image motion per frame is `(p − FOE) · W Δt / Z` with
//! `FOE = (U/W, V/W)` (focal units). Along the unit gradient `n` the normal
//! flow is therefore `k · n·(p − FOE)` with `k = W Δt / Z > 0`: its sign must
//! be that of `n·(p − FOE)` and, with `Z ∈ [Z_min, Z_max]`, `k` must lie in
//! `[W Δt / Z_max, W Δt / Z_min]` ([`RadialModel`]). In gray levels this reads
//! `−It ∈ [k_lo, k_hi] · s` with `s = g·(p − FOE)` and `g` the gradient in gray
//! levels per focal unit; the distance `e` of `−It` to that interval, divided by
//! the pixel gradient magnitude, is the normal-flow residual `r` in pixels per
//! frame.
//!
//! The data energies of the two labels are `U_static = w · min((r/r₀)², c)`
//! and `U_moving = w` (`r₀` = residual threshold, `c` = energy cap,
//! `w = |∇I|² / (|∇I|² + g_c²)` the gradient confidence); only their
//! difference `ΔU = U_moving − U_static` is stored. Samples with a weak
//! gradient, too close to the FOE or with `n` nearly perpendicular to
//! `p − FOE` take no decision (`ΔU = 0`).

use crate::camera::{FocalPoint, Intrinsics};
use crate::detect::config::DetectionConfig;
use crate::motion::Derivatives;

/// The static-scene model of one frame pair: FOE and the interval of `k = WΔt/Z`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RadialModel {
    /// Focus of expansion (focal units).
    pub foe: FocalPoint,
    /// Smallest `k` of a static point per frame (0 without magnitude bound).
    pub k_lo: f64,
    /// Largest `k` per frame (`+∞` without magnitude bound).
    pub k_hi: f64,
}

impl RadialModel {
    /// The sign-only model: any `k > 0`.
    pub fn sign_only(foe: FocalPoint) -> Self {
        Self {
            foe,
            k_lo: 0.0,
            k_hi: f64::INFINITY,
        }
    }

    /// The bounded model from the whole-image divergence per frame
    /// `inv_tau_frame = WΔt / Z_ref` (Eq. 17, `(a2 + a6)/2`): `W Δt ≈
    /// inv_tau_frame · Z_ref`, the interval `[WΔt/Z_max, WΔt/Z_min]`, widened by
    /// the configured margin.
    pub fn bounded(foe: FocalPoint, inv_tau_frame: f64, cfg: &DetectionConfig) -> Self {
        let w = inv_tau_frame * cfg.reference_depth;
        let m = cfg.magnitude_margin;
        Self {
            foe,
            k_lo: (w / cfg.max_depth * (1.0 - m)).max(0.0),
            k_hi: w / cfg.min_depth * (1.0 + m),
        }
    }
}

/// Counts of what the data term saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DataCounts {
    /// Samples that took a decision (non-zero data energy).
    pub decided: usize,
    /// Decided samples whose data term alone prefers "moving".
    pub violations: usize,
}

/// Fills `du` (one value per derivative sample) with `ΔU = U_moving − U_static`
/// as described in the module documentation.
pub fn data_energies(d: &Derivatives, cam: &Intrinsics, model: &RadialModel, cfg: &DetectionConfig, du: &mut Vec<f32>) -> DataCounts {
    du.clear();
    du.resize(d.len(), 0.0);
    let mut counts = DataCounts::default();
    let thr2 = (cfg.gradient_threshold * cfg.gradient_threshold) as f32;
    let gc2 = (cfg.confidence_gradient * cfg.confidence_gradient) as f32;
    let inv_r0 = (1.0 / cfg.residual_threshold_px) as f32;
    let cap = cfg.max_energy as f32;
    let cos2 = (cfg.min_alignment_cos * cfg.min_alignment_cos) as f32;
    let rmin = (cfg.min_foe_distance_px / cam.fx) as f32;
    let (fx, fy) = (cam.fx as f32, cam.fy as f32);
    let (k_lo, k_hi) = (model.k_lo as f32, model.k_hi.min(1e30) as f32);
    let off = d.offset();
    let (ex, ey) = (model.foe.x, model.foe.y);
    for j in 0..d.height {
        let dy = ((j as f64 + off - cam.cy) / cam.fy - ey) as f32;
        let base = j * d.width;
        let row = base..base + d.width;
        let (rx, ry, rt) = (&d.ix[row.clone()], &d.iy[row.clone()], &d.it[row]);
        let out = &mut du[base..base + d.width];
        for (i, ((((o, &ix), &iy), &it), _)) in out.iter_mut().zip(rx).zip(ry).zip(rt).zip(0..d.width).enumerate() {
            let gp2 = ix * ix + iy * iy;
            if gp2.partial_cmp(&thr2) != Some(std::cmp::Ordering::Greater) || !gp2.is_finite() || !it.is_finite() {
                continue;
            }
            let dx = ((i as f64 + off - cam.cx) / cam.fx - ex) as f32;
            let rho2 = dx * dx + dy * dy;
            if rho2 < rmin * rmin {
                continue;
            }
            let (gx, gy) = (fx * ix, fy * iy);
            let s = gx * dx + gy * dy;
            if s * s < cos2 * (gx * gx + gy * gy) * rho2 {
                continue;
            }
            let (lo, hi) = if s > 0.0 { (k_lo * s, k_hi * s) } else { (k_hi * s, k_lo * s) };
            let m = -it;
            let e = if m < lo {
                lo - m
            } else if m > hi {
                m - hi
            } else {
                0.0
            };
            let r = e / gp2.sqrt() * inv_r0;
            let w = gp2 / (gp2 + gc2);
            let v = w * (1.0 - (r * r).min(cap));
            *o = v;
            counts.decided += 1;
            counts.violations += (v < 0.0) as usize;
        }
    }
    counts
}

/// Sums `du` over the `(2r + 1)²` window around every sample (clipped at
/// the borders) into `out`, with `tmp` as the row-pass buffer: the data
/// evidence of a sample's neighbourhood (local likelihood aggregation, so that
/// samples without a decision of their own, e.g. with `n ⟂ p − FOE`, inherit
/// the decision of their textured neighbours). `r = 0` copies.
pub fn aggregate(du: &[f32], w: usize, h: usize, r: usize, tmp: &mut Vec<f32>, out: &mut Vec<f32>) {
    out.clear();
    out.resize(w * h, 0.0);
    tmp.clear();
    tmp.resize(w * h, 0.0);
    if du.len() < w * h || w == 0 {
        return;
    }
    // Rows: direct window sums (not a running sum, so that a window of
    // undecided samples sums to exactly 0 and stays undecided).
    for j in 0..h {
        let src = &du[j * w..(j + 1) * w];
        let dst = &mut tmp[j * w..(j + 1) * w];
        for (i, o) in dst.iter_mut().enumerate() {
            *o = src[i.saturating_sub(r)..=(i + r).min(w - 1)].iter().sum();
        }
    }
    // Columns: sums over rows, row-wise for contiguous access.
    for j in 0..h {
        let lo = j.saturating_sub(r);
        let hi = (j + r).min(h - 1);
        let dst = &mut out[j * w..(j + 1) * w];
        for jj in lo..=hi {
            for (o, v) in dst.iter_mut().zip(&tmp[jj * w..(jj + 1) * w]) {
                *o += v;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_sample(ix: f32, iy: f32, it: f32) -> Derivatives {
        // A 1×1 grid whose sample sits at pixel (2, 2) for cell 4.
        Derivatives {
            width: 1,
            height: 1,
            cell: 4,
            ix: vec![ix],
            iy: vec![iy],
            it: vec![it],
        }
    }

    #[test]
    fn sign_and_magnitude_tests() {
        // Principal point at (0, 2): the sample is 2 px right of the FOE.
        let cam = Intrinsics::new(10, 10, 100.0, 100.0, 0.0, 2.0).unwrap();
        let cfg = DetectionConfig {
            confidence_gradient: 0.0,
            min_foe_distance_px: 1.0,
            ..Default::default()
        };
        let foe = FocalPoint { x: 0.0, y: 0.0 };
        let mut du = Vec::new();
        // Gradient +x (10 gray/px); outward flow 0.3 px/frame → It = −3: consistent.
        let c = data_energies(&one_sample(10.0, 0.0, -3.0), &cam, &RadialModel::sign_only(foe), &cfg, &mut du);
        assert_eq!(c, DataCounts { decided: 1, violations: 0 });
        assert!((du[0] - 1.0).abs() < 1e-6);
        // Inward flow 0.5 px/frame: residual 0.5 px = 2.5 r₀ → ΔU = 1 − 6.25 capped at −3.
        data_energies(&one_sample(10.0, 0.0, 5.0), &cam, &RadialModel::sign_only(foe), &cfg, &mut du);
        assert!((du[0] + 3.0).abs() < 1e-6, "{}", du[0]);
        // Magnitude: k ∈ [0.1, 0.2] per frame at 0.02 focal → normal flow in
        // [0.2, 0.4] px; measured 0.5 px outward is 0.1 px too fast.
        let m = RadialModel { foe, k_lo: 0.1, k_hi: 0.2 };
        data_energies(&one_sample(10.0, 0.0, -5.0), &cam, &m, &cfg, &mut du);
        assert!((du[0] - (1.0 - 0.25)).abs() < 1e-5, "{}", du[0]);
        // Gradient perpendicular to p − FOE: no decision.
        let c = data_energies(&one_sample(0.0, 10.0, 5.0), &cam, &m, &cfg, &mut du);
        assert_eq!((c.decided, du[0]), (0, 0.0));
        // Weak gradient: no decision.
        let c = data_energies(&one_sample(1.0, 0.0, 5.0), &cam, &m, &cfg, &mut du);
        assert_eq!(c.decided, 0);
    }

    #[test]
    fn aggregation_is_a_clipped_box_sum() {
        let (w, h) = (6, 4);
        let du: Vec<f32> = (0..w * h).map(|k| k as f32).collect();
        let (mut tmp, mut out) = (Vec::new(), Vec::new());
        aggregate(&du, w, h, 1, &mut tmp, &mut out);
        for j in 0..h {
            for i in 0..w {
                let mut s = 0.0;
                for jj in j.saturating_sub(1)..=(j + 1).min(h - 1) {
                    for ii in i.saturating_sub(1)..=(i + 1).min(w - 1) {
                        s += du[jj * w + ii];
                    }
                }
                assert_eq!(out[j * w + i], s, "({i}, {j})");
            }
        }
        aggregate(&du, w, h, 0, &mut tmp, &mut out);
        assert_eq!(out, du);
    }
}
