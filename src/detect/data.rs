//! Per-sample data energies: the measured normal flow against the radial
//! expansion of a static scene under translation (§4, Eq. 3 with no rotation).
//!
//! For a static point at depth `Z` and a camera translating with `(U, V, W)`,
//! the image motion per frame is `(p − FOE) · W Δt / Z` with
//! `FOE = (U/W, V/W)` (focal units). Along the unit gradient `n` the normal
//! flow is therefore `k · n·(p − FOE)` with `k = W Δt / Z > 0`. In gray
//! levels this reads `−It = k · s` with `s = g·(p − FOE)` and `g` the gradient
//! in gray levels per focal unit.
//!
//! **Background model.** For a planar static scene (the floor) the inverse
//! depth is affine in the image, `1/Z = (n_P · (x, y, 1))/d`, so
//! `k(p) = c0 + c1 x + c2 y` exactly; [`fit_inverse_depth`] fits these three
//! numbers by least squares on `s · k(p) = −It`, then re-weights with
//! Tukey's biweight of the normal-flow residual (so that the moving object
//! does not bias the floor). A static point may lie above the fitted plane
//! (clutter on the floor: nearer, larger `k`) by the configured
//! `magnitude.plane.near_fraction` and below it by `far_fraction`, so that its `k` lies in
//! `[k(p)(1 − far), k(p)(1 + near)]` ([`RadialModel`]). When the fit fails,
//! the whole-image divergence bounds `k` globally (`[W/Z_max, W/Z_min]`,
//! Eq. 17) and without it only the sign test remains.
//!
//! The distance `e` of `−It` to the allowed interval, divided by the pixel
//! gradient magnitude, is the normal-flow residual `r` in pixels per frame.
//! The data energies of the two labels are `U_static = w · min((r/r₀)², c)`
//! and `U_moving = w` (`r₀` = residual threshold, `c` = energy cap,
//! `w = |∇I|² / (|∇I|² + g_c²)` the gradient confidence); only their
//! difference `ΔU = U_moving − U_static` is stored. Samples with a weak
//! gradient take no decision (`ΔU = 0`); with the sign test alone, neither do
//! samples too close to the FOE or with `n` nearly perpendicular to
//! `p − FOE` (with a magnitude bound these decide: a static point there has
//! almost no normal flow, so any measured one is evidence of motion).

use crate::camera::{FocalPoint, Intrinsics};
use crate::detect::config::DetectionConfig;
use crate::motion::Derivatives;

/// The static-scene model of one frame pair: FOE and the interval of `k = WΔt/Z`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RadialModel {
    /// Focus of expansion (focal units).
    pub foe: FocalPoint,
    /// Smallest `k` of a static point per frame (0 without magnitude bound;
    /// with a plane, the smallest over the image).
    pub k_lo: f64,
    /// Largest `k` per frame (`+∞` without magnitude bound; with a plane, the
    /// largest over the image).
    pub k_hi: f64,
    /// Per-pixel bound: `k(x, y) = c0 + c1 x + c2 y` (focal `x, y`) of the
    /// fitted inverse-depth plane, static `k ∈ [k(p)·lo, k(p)·hi]` with
    /// `(c, lo, hi)` = `(plane, plane_factors)`.
    pub plane: Option<[f64; 3]>,
    /// Factors `(1 − far_fraction, 1 + near_fraction)` of the per-pixel bound.
    pub plane_factors: (f64, f64),
}

impl RadialModel {
    /// The sign-only model: any `k > 0`.
    pub fn sign_only(foe: FocalPoint) -> Self {
        Self {
            foe,
            k_lo: 0.0,
            k_hi: f64::INFINITY,
            plane: None,
            plane_factors: (0.0, f64::INFINITY),
        }
    }

    /// The bounded model from the whole-image divergence per frame
    /// `inv_tau_frame = WΔt / Z_ref` (Eq. 17, `(a2 + a6)/2`): `W Δt ≈
    /// inv_tau_frame · Z_ref`, the interval `[WΔt/Z_max, WΔt/Z_min]`, widened by
    /// the configured margin.
    pub fn bounded(foe: FocalPoint, inv_tau_frame: f64, cfg: &DetectionConfig) -> Self {
        let w = inv_tau_frame * cfg.magnitude.reference_depth;
        let m = cfg.magnitude.margin;
        Self {
            foe,
            k_lo: (w / cfg.magnitude.max_depth * (1.0 - m)).max(0.0),
            k_hi: w / cfg.magnitude.min_depth * (1.0 + m),
            plane: None,
            plane_factors: (0.0, f64::INFINITY),
        }
    }

    /// The per-pixel model of the inverse-depth plane `c` (see
    /// [`fit_inverse_depth`]); `k_lo`/`k_hi` are the extremes of the bound
    /// over the image corners.
    pub fn plane(foe: FocalPoint, c: [f64; 3], cam: &Intrinsics, cfg: &DetectionConfig) -> Self {
        let (x0, x1, y0, y1) = cam.focal_bounds();
        let ks = [(x0, y0), (x1, y0), (x0, y1), (x1, y1)]
            .map(|(x, y)| (c[0] + c[1] * x + c[2] * y).max(0.0));
        let lo = 1.0 - cfg.magnitude.plane.far_fraction;
        let hi = 1.0 + cfg.magnitude.plane.near_fraction;
        Self {
            foe,
            k_lo: ks.iter().copied().fold(f64::INFINITY, f64::min) * lo,
            k_hi: ks.iter().copied().fold(0.0, f64::max) * hi,
            plane: Some(c),
            plane_factors: (lo, hi),
        }
    }

    /// Whether a magnitude bound (global or per pixel) is applied.
    pub fn has_magnitude(&self) -> bool {
        self.plane.is_some() || self.k_lo > 0.0 || self.k_hi.is_finite()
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

/// Sample stride (both directions) of the plane fit: the `n × n` derivative
/// cells at stride 1 overlap, so every third row and column (~2 500 samples
/// for three unknowns) carries nearly all the information at a ninth of the cost.
const FIT_STRIDE: usize = 3;

/// Fits the inverse-depth plane `k(x, y) = c0 + c1 x + c2 y` (per frame, focal
/// `x, y`) of a static planar scene translating towards `foe` (module
/// documentation): weighted least squares on `s · k(p) = −It` over the
/// samples whose gradient exceeds `threshold`, each equation in normal-flow
/// units (pixels per frame) with the data term's gradient confidence, i.e.
/// weight `1/(|∇I|² + g_c²)` on the gray-level equation; then `passes`
/// re-weighted passes with Tukey's biweight of the normal-flow residual, the
/// scale halving from `2^(passes−1) · tukey_px` down to `tukey_px` pixels per
/// frame (graduated, so that the first robust pass still sees the floor when
/// the plain fit is biased), on every third sample of every third row. `xs` from
/// [`crate::motion::affine::column_positions`]. `None` when the system is
/// singular or the plane is not positive at the image centre.
#[allow(clippy::too_many_arguments)]
pub fn fit_inverse_depth(
    d: &Derivatives,
    cam: &Intrinsics,
    foe: FocalPoint,
    xs: &[f32],
    threshold: f64,
    confidence_gradient: f64,
    tukey_px: f64,
    passes: usize,
    scratch: &mut PlaneScratch,
) -> Option<[f64; 3]> {
    let thr2 = (threshold * threshold) as f32;
    let gc2 = (confidence_gradient * confidence_gradient) as f32;
    let (fx, fy) = (cam.fx as f32, cam.fy as f32);
    let (ex, ey) = (foe.x as f32, foe.y as f32);
    let off = d.offset();
    // Gather the textured samples once (compact, for tight passes).
    let sc = scratch;
    sc.clear(d.width.div_ceil(FIT_STRIDE) * d.height.div_ceil(FIT_STRIDE));
    for j in (0..d.height).step_by(FIT_STRIDE) {
        let y = ((j as f64 + off - cam.cy) / cam.fy) as f32;
        let dy = y - ey;
        let base = j * d.width;
        for i in (0..d.width.min(xs.len())).step_by(FIT_STRIDE) {
            let (ix, iy, it) = (d.ix[base + i], d.iy[base + i], d.it[base + i]);
            let gp2 = ix * ix + iy * iy;
            let ok = gp2 > thr2 && gp2 < f32::INFINITY && it.is_finite();
            if !ok {
                continue;
            }
            let x = xs[i];
            sc.x.push(x);
            sc.y.push(y);
            sc.s.push(fx * ix * (x - ex) + fy * iy * dy);
            sc.it.push(it);
            sc.ig2.push(1.0 / gp2);
            sc.w0.push(1.0 / (gp2 + gc2));
        }
    }
    let mut c: Option<[f32; 3]> = None;
    for pass in 0..=passes {
        let scale = tukey_px * (1u64 << passes.saturating_sub(pass.max(1)).min(20)) as f64;
        let inv_c2 = (1.0 / (scale * scale)) as f32;
        // Σ w s² m mᵀ (upper triangle: 1, x, y, x², xy, y²) and Σ w s (−It) m.
        let mut a = [0.0f64; 6];
        let mut b = [0.0f64; 3];
        let cc = c.unwrap_or([0.0; 3]);
        // Robust passes only: the plain one has Tukey factor 1.
        let on = c.is_some() as u32 as f32;
        let n = sc.x.len();
        // f32 sums over chunks (vectorisable), f64 across chunks.
        for start in (0..n).step_by(256) {
            let e = (start + 256).min(n);
            let (x, y, s, it, ig2, w0) = (
                &sc.x[start..e],
                &sc.y[start..e],
                &sc.s[start..e],
                &sc.it[start..e],
                &sc.ig2[start..e],
                &sc.w0[start..e],
            );
            let mut acc = [0.0f32; 9];
            for q in 0..x.len() {
                let (x, y, s, it) = (x[q], y[q], s[q], it[q]);
                let r = s * (cc[0] + cc[1] * x + cc[2] * y) + it;
                let t = (1.0 - on * r * r * ig2[q] * inv_c2).max(0.0);
                let ws = t * t * w0[q] * s;
                let ws2 = ws * s;
                let wt = -ws * it;
                acc[0] += ws2;
                acc[1] += ws2 * x;
                acc[2] += ws2 * y;
                acc[3] += ws2 * x * x;
                acc[4] += ws2 * x * y;
                acc[5] += ws2 * y * y;
                acc[6] += wt;
                acc[7] += wt * x;
                acc[8] += wt * y;
            }
            for (v, &w) in a.iter_mut().chain(b.iter_mut()).zip(&acc) {
                *v += w as f64;
            }
        }
        let sol = solve3(&a, &b)?;
        c = Some(sol.map(|v| v as f32));
    }
    let c = c?;
    let k_centre = c[0] as f64;
    (k_centre > 0.0 && c.iter().all(|v| v.is_finite())).then(|| c.map(|v| v as f64))
}

/// Reused buffers of [`fit_inverse_depth`]: the gathered textured samples.
#[derive(Debug, Clone, Default)]
pub struct PlaneScratch {
    x: Vec<f32>,
    y: Vec<f32>,
    s: Vec<f32>,
    it: Vec<f32>,
    ig2: Vec<f32>,
    w0: Vec<f32>,
}

impl PlaneScratch {
    /// Empties the buffers, with room for `capacity` samples (reserved once,
    /// so that a pair with more textured samples does not allocate).
    fn clear(&mut self, capacity: usize) {
        for v in [
            &mut self.x,
            &mut self.y,
            &mut self.s,
            &mut self.it,
            &mut self.ig2,
            &mut self.w0,
        ] {
            v.clear();
            v.reserve(capacity);
        }
    }
}

/// Solves the symmetric 3×3 system with upper triangle `a = (a00, a01, a02,
/// a11, a12, a22)` by Cholesky; `None` when not positive definite.
fn solve3(a: &[f64; 6], b: &[f64; 3]) -> Option<[f64; 3]> {
    let (a00, a01, a02, a11, a12, a22) = (a[0], a[1], a[2], a[3], a[4], a[5]);
    let above = |v: f64, t: f64| v.partial_cmp(&t) == Some(std::cmp::Ordering::Greater);
    if !above(a00, 0.0) {
        return None;
    }
    let l00 = a00.sqrt();
    let l10 = a01 / l00;
    let l20 = a02 / l00;
    let d1 = a11 - l10 * l10;
    if !above(d1, 1e-12 * a11.abs().max(1e-300)) {
        return None;
    }
    let l11 = d1.sqrt();
    let l21 = (a12 - l20 * l10) / l11;
    let d2 = a22 - l20 * l20 - l21 * l21;
    if !above(d2, 1e-12 * a22.abs().max(1e-300)) {
        return None;
    }
    let l22 = d2.sqrt();
    let z0 = b[0] / l00;
    let z1 = (b[1] - l10 * z0) / l11;
    let z2 = (b[2] - l20 * z0 - l21 * z1) / l22;
    let x2 = z2 / l22;
    let x1 = (z1 - l21 * x2) / l11;
    let x0 = (z0 - l10 * x1 - l20 * x2) / l00;
    let x = [x0, x1, x2];
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Fills `du` (one value per derivative sample) with `ΔU = U_moving − U_static`
/// as described in the module documentation; `xs` from
/// [`crate::motion::affine::column_positions`].
pub fn data_energies(
    d: &Derivatives,
    cam: &Intrinsics,
    model: &RadialModel,
    cfg: &DetectionConfig,
    xs: &[f32],
    du: &mut Vec<f32>,
) -> DataCounts {
    du.clear();
    du.resize(d.len(), 0.0);
    let mut counts = DataCounts::default();
    if xs.len() != d.width {
        return counts;
    }
    let thr2 = (cfg.gradient_threshold * cfg.gradient_threshold) as f32;
    let gc2 = (cfg.decision.confidence_gradient * cfg.decision.confidence_gradient) as f32;
    let inv_r0 = (1.0 / cfg.decision.residual_threshold_px) as f32;
    let inv_r02 = inv_r0 * inv_r0;
    let cap = cfg.decision.max_energy as f32;
    let magnitude = model.has_magnitude();
    // Gating of the sign test only (see the module documentation).
    let (cos2, rmin) = if magnitude {
        (0.0f32, 0.0f32)
    } else {
        (
            (cfg.decision.min_alignment_cos * cfg.decision.min_alignment_cos) as f32,
            (cfg.decision.min_foe_distance_px / cam.fx) as f32,
        )
    };
    let (fx, fy) = (cam.fx as f32, cam.fy as f32);
    let (k_lo, k_hi) = (model.k_lo as f32, model.k_hi.min(1e30) as f32);
    let plane = model.plane.map(|c| c.map(|v| v as f32));
    let (flo, fhi) = (
        model.plane_factors.0 as f32,
        model.plane_factors.1.min(1e30) as f32,
    );
    let off = d.offset();
    let (ex, ey) = (model.foe.x as f32, model.foe.y as f32);
    let mut decided = 0usize;
    let mut violations = 0usize;
    for j in 0..d.height {
        let y = ((j as f64 + off - cam.cy) / cam.fy) as f32;
        let dy = y - ey;
        let base = j * d.width;
        let row = base..base + d.width;
        let (rx, ry, rt) = (&d.ix[row.clone()], &d.iy[row.clone()], &d.it[row]);
        let out = &mut du[base..base + d.width];
        // Per-row bounds of k: the plane's (row part) or the global ones.
        // Without a plane: `kp = 1` and the factors are the global bounds.
        let (p0, p1, flo, fhi) = match plane {
            Some(c) => (c[0] + c[2] * y, c[1], flo, fhi),
            None => (1.0, 0.0, k_lo, k_hi),
        };
        if magnitude {
            // Branch-free (vectorisable): invalid samples get 0.
            let (mut dec, mut vio) = (0u32, 0u32);
            for ((((o, &x), &ix), &iy), &it) in out.iter_mut().zip(xs).zip(rx).zip(ry).zip(rt) {
                let gp2 = ix * ix + iy * iy;
                let s = fx * ix * (x - ex) + fy * iy * dy;
                let kp = (p0 + p1 * x).max(0.0);
                let (kl, kh) = (kp * flo, kp * fhi);
                let (lo, hi) = if s > 0.0 {
                    (kl * s, kh * s)
                } else {
                    (kh * s, kl * s)
                };
                let m = -it;
                let e = (lo - m).max(m - hi).max(0.0);
                let g = gp2.max(f32::MIN_POSITIVE);
                let v = g / (g + gc2) * (1.0 - (e * e / g * inv_r02).min(cap));
                // NaN-safe: a non-finite `it` or gradient fails the test.
                let ok = gp2 > thr2 && gp2 < f32::INFINITY && v.is_finite();
                *o = if ok { v } else { 0.0 };
                dec += ok as u32;
                vio += (ok && v < 0.0) as u32;
            }
            decided += dec as usize;
            violations += vio as usize;
            continue;
        }
        for ((((o, &x), &ix), &iy), &it) in out.iter_mut().zip(xs).zip(rx).zip(ry).zip(rt) {
            let gp2 = ix * ix + iy * iy;
            let ok = gp2 > thr2 && gp2.is_finite() && it.is_finite();
            if !ok {
                continue;
            }
            let dx = x - ex;
            let (gx, gy) = (fx * ix, fy * iy);
            let s = gx * dx + gy * dy;
            let rho2 = dx * dx + dy * dy;
            if rho2 < rmin * rmin || s * s < cos2 * (gx * gx + gy * gy) * rho2 {
                continue;
            }
            let (lo, hi) = if s > 0.0 {
                (k_lo * s, k_hi * s)
            } else {
                (k_hi * s, k_lo * s)
            };
            let m = -it;
            let e = (lo - m).max(m - hi).max(0.0);
            let r2 = e * e / gp2 * inv_r02;
            let w = gp2 / (gp2 + gc2);
            let v = w * (1.0 - r2.min(cap));
            *o = v;
            decided += 1;
            violations += (v < 0.0) as usize;
        }
    }
    counts.decided = decided;
    counts.violations = violations;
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
    // Rows: shifted-slice sums (vectorisable; a window of undecided samples
    // sums to exactly 0 and stays undecided), clipped windows at the ends.
    for j in 0..h {
        let src = &du[j * w..(j + 1) * w];
        let dst = &mut tmp[j * w..(j + 1) * w];
        if w > 2 * r {
            let inner = &mut dst[r..w - r];
            inner.copy_from_slice(&src[r..w - r]);
            for o in 1..=r {
                for ((d, &a), &b) in inner
                    .iter_mut()
                    .zip(&src[r - o..w - r - o])
                    .zip(&src[r + o..w - r + o])
                {
                    *d += a + b;
                }
            }
        }
        for i in (0..r.min(w)).chain(w.saturating_sub(r).max(r.min(w))..w) {
            dst[i] = src[i.saturating_sub(r)..=(i + r).min(w - 1)].iter().sum();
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

    fn energies(
        d: &Derivatives,
        cam: &Intrinsics,
        m: &RadialModel,
        cfg: &DetectionConfig,
        du: &mut Vec<f32>,
    ) -> DataCounts {
        let mut xs = Vec::new();
        crate::motion::affine::column_positions(d, cam, &mut xs);
        data_energies(d, cam, m, cfg, &xs, du)
    }

    #[test]
    fn sign_and_magnitude_tests() {
        // Principal point at (0, 2): the sample is 2 px right of the FOE.
        let cam = Intrinsics::new(10, 10, 100.0, 100.0, 0.0, 2.0).unwrap();
        let mut cfg = DetectionConfig::default();
        cfg.decision.confidence_gradient = 0.0;
        cfg.decision.min_foe_distance_px = 1.0;
        let foe = FocalPoint { x: 0.0, y: 0.0 };
        let sign = RadialModel::sign_only(foe);
        let mut du = Vec::new();
        // Gradient +x (10 gray/px); outward flow 0.3 px/frame → It = −3: consistent.
        let c = energies(&one_sample(10.0, 0.0, -3.0), &cam, &sign, &cfg, &mut du);
        assert_eq!(
            c,
            DataCounts {
                decided: 1,
                violations: 0
            }
        );
        assert!((du[0] - 1.0).abs() < 1e-6);
        // Inward flow 0.5 px/frame: residual 0.5 px = 2.5 r₀ → ΔU = 1 − 6.25 capped at −3.
        energies(&one_sample(10.0, 0.0, 5.0), &cam, &sign, &cfg, &mut du);
        assert!((du[0] + 3.0).abs() < 1e-6, "{}", du[0]);
        // Magnitude: k ∈ [0.1, 0.2] per frame at 0.02 focal → normal flow in
        // [0.2, 0.4] px; measured 0.5 px outward is 0.1 px too fast.
        let m = RadialModel {
            k_lo: 0.1,
            k_hi: 0.2,
            ..sign
        };
        energies(&one_sample(10.0, 0.0, -5.0), &cam, &m, &cfg, &mut du);
        assert!((du[0] - (1.0 - 0.25)).abs() < 1e-5, "{}", du[0]);
        // The same from a constant plane k = 0.15 with ±1/3 slack.
        let p = RadialModel::plane(foe, [0.15, 0.0, 0.0], &cam, &{
            let mut c = cfg.clone();
            c.magnitude.plane.near_fraction = 1.0 / 3.0;
            c.magnitude.plane.far_fraction = 1.0 / 3.0;
            c
        });
        energies(&one_sample(10.0, 0.0, -5.0), &cam, &p, &cfg, &mut du);
        assert!((du[0] - (1.0 - 0.25)).abs() < 1e-4, "{}", du[0]);
        // Gradient perpendicular to p − FOE: the sign test abstains, the
        // magnitude test sees 0.5 px of normal flow where a static point has none.
        let c = energies(&one_sample(0.0, 10.0, 5.0), &cam, &sign, &cfg, &mut du);
        assert_eq!((c.decided, du[0]), (0, 0.0));
        let c = energies(&one_sample(0.0, 10.0, 5.0), &cam, &m, &cfg, &mut du);
        assert_eq!(c.violations, 1);
        assert!((du[0] + 3.0).abs() < 1e-6, "{}", du[0]);
        // Weak gradient: no decision.
        let c = energies(&one_sample(1.0, 0.0, 5.0), &cam, &m, &cfg, &mut du);
        assert_eq!(c.decided, 0);
    }

    #[test]
    fn inverse_depth_plane_is_recovered_despite_outliers() {
        let cam = Intrinsics::new(60, 40, 80.0, 80.0, 30.0, 20.0).unwrap();
        let mut d = Derivatives {
            width: 57,
            height: 37,
            cell: 4,
            ..Default::default()
        };
        let truth = [0.01, 0.004, 0.012];
        let foe = FocalPoint { x: 0.02, y: -0.01 };
        let mut xs = Vec::new();
        column_positions_for(&d, &cam, &mut xs);
        let mut state = 7u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 33) as f64 / (1u64 << 31) as f64) as f32
        };
        for j in 0..d.height {
            let y = ((j as f64 + 2.0 - cam.cy) / cam.fy) as f32;
            for &x in &xs {
                let a = rnd() * std::f32::consts::TAU;
                let g = 4.0 + 20.0 * rnd();
                let (ix, iy) = (g * a.cos(), g * a.sin());
                let k = truth[0] as f32 + truth[1] as f32 * x + truth[2] as f32 * y;
                let s = 80.0 * ix * (x - foe.x as f32) + 80.0 * iy * (y - foe.y as f32);
                // A block of outliers moving 1 px/frame to the right.
                let it = if (10..20).contains(&j) && x > 0.05 && x < 0.15 {
                    -ix
                } else {
                    -k * s
                };
                d.ix.push(ix);
                d.iy.push(iy);
                d.it.push(it);
            }
        }
        let c = fit_inverse_depth(
            &d,
            &cam,
            foe,
            &xs,
            2.0,
            4.0,
            0.4,
            3,
            &mut PlaneScratch::default(),
        )
        .unwrap();
        for (a, b) in c.iter().zip(truth) {
            assert!((a - b).abs() < 2e-4, "{c:?} vs {truth:?}");
        }
        let plain = fit_inverse_depth(
            &d,
            &cam,
            foe,
            &xs,
            2.0,
            4.0,
            0.4,
            0,
            &mut PlaneScratch::default(),
        )
        .unwrap();
        assert!(
            (plain[0] - truth[0]).abs() > (c[0] - truth[0]).abs(),
            "{plain:?}"
        );
        // No texture: no plane.
        let flat = Derivatives {
            ix: vec![0.0; d.len()],
            iy: vec![0.0; d.len()],
            it: vec![0.0; d.len()],
            ..d.clone()
        };
        assert!(fit_inverse_depth(
            &flat,
            &cam,
            foe,
            &xs,
            2.0,
            4.0,
            0.4,
            3,
            &mut PlaneScratch::default()
        )
        .is_none());
    }

    fn column_positions_for(d: &Derivatives, cam: &Intrinsics, xs: &mut Vec<f32>) {
        crate::motion::affine::column_positions(d, cam, xs);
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
