//! Robust multiresolution affine estimation in the spirit of Odobez &
//! Bouthemy (ref. [30] of the report, their Motion2D).
//!
//! Both (already smoothed) frames are put in Gaussian pyramids
//! ([`crate::motion::pyramid`]). From the coarsest level to the finest, the
//! current estimate `θ` (focal units per frame, level-independent) is refined
//! incrementally: the second frame is warped by `θ` (bilinear,
//! [`crate::motion::warp`]), derivatives of the pair (first frame, warped
//! frame) give the constraint for the residual motion `δ`,
//! `Ix δu + Iy δv + It = 0`, which is solved by iteratively reweighted least
//! squares with Tukey's biweight `w(r) = (1 − (r/cσ)²)²` for `|r| < cσ`,
//! else 0, with the robust scale `σ = 1.4826 · median |r|` (MAD, from a
//! strided subsample of the samples, floored at
//! [`RobustConfig::min_scale`]); then `θ ← θ + δ`. Samples whose warped cell
//! may leave the image are excluded (a margin of the largest displacement).
//! The weights of the final residuals at full resolution are the inlier mask.
//!
//! With [`MotionModel::Quadratic`] the same loop runs on the 8-parameter
//! planar model of [`crate::motion::quadratic`] (warping, residuals and the
//! normal equations all use it); the margin is then the largest displacement
//! over a 9 × 9 grid of the image, which bounds it to within a small fraction
//! of the quadratic terms.

use crate::camera::Intrinsics;
use crate::error::FieldError;
use crate::image::GrayImage;
use crate::motion::affine::{
    accumulate, accumulate_quadratic, column_positions, AffineFit, Moments, Roi, RowWeight,
    SampleWeights, SolveLimits, UnitWeights,
};
use crate::motion::derivatives::{compute_derivatives, DerivativeScratch, Derivatives};
use crate::motion::pyramid::{level_intrinsics, Pyramid};
use crate::motion::quadratic::{quadratic_flow_at, MotionModel};
use crate::motion::warp::{warp_affine_into, warp_quadratic_into};
use crate::observation::{AffineParams, Degeneracy};

/// Options of the robust estimator (scenario section `[estimator.robust]`).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobustConfig {
    /// Pyramid levels (1 = full resolution only); fewer are used when the
    /// coarsest level would be smaller than `min_level_size`.
    pub levels: usize,
    /// Warping iterations per level, except the finest.
    pub iterations: usize,
    /// Warping iterations at full resolution (the costliest level; by then
    /// the coarser levels have brought the residual motion to a few
    /// hundredths of a pixel, default 1).
    pub finest_iterations: usize,
    /// IRLS iterations per warping iteration.
    pub irls_iterations: usize,
    /// Tukey constant `c` in units of the robust scale (4.6851: 95%
    /// efficiency for Gaussian noise).
    pub tukey_c: f64,
    /// Lower bound of the robust scale σ, gray levels per frame.
    pub min_scale: f64,
    /// Smallest width or height of a pyramid level, pixels.
    pub min_level_size: usize,
    /// Largest number of residuals used for the median (strided subsample).
    pub scale_samples: usize,
    /// A level stops iterating when the update moves no image corner by more
    /// than this many pixels.
    pub convergence_px: f64,
    /// A larger predicted standard deviation of the final flow at the image
    /// corners (pixels per frame, from `σ̂² N⁻¹`: the robust scale and the
    /// Tukey-weighted normal matrix of the last iteration) is
    /// `low_confidence` instead of an estimate (default 0.05 px; see
    /// [`RobustEstimator::flow_sd_px`]).
    pub max_flow_sd_px: f64,
}

impl Default for RobustConfig {
    fn default() -> Self {
        Self {
            levels: 3,
            iterations: 3,
            finest_iterations: 1,
            irls_iterations: 3,
            tukey_c: 4.6851,
            min_scale: 0.05,
            min_level_size: 24,
            scale_samples: 4096,
            convergence_px: 0.005,
            max_flow_sd_px: 0.05,
        }
    }
}

impl RobustConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), FieldError> {
        if !(1..=8).contains(&self.levels) {
            return Err(FieldError::new(
                "levels",
                format!("must be in 1..=8 (got {})", self.levels),
            ));
        }
        if !(1..=50).contains(&self.iterations) {
            return Err(FieldError::new(
                "iterations",
                format!("must be in 1..=50 (got {})", self.iterations),
            ));
        }
        if !(1..=50).contains(&self.finest_iterations) {
            return Err(FieldError::new(
                "finest_iterations",
                format!("must be in 1..=50 (got {})", self.finest_iterations),
            ));
        }
        if !(1..=50).contains(&self.irls_iterations) {
            return Err(FieldError::new(
                "irls_iterations",
                format!("must be in 1..=50 (got {})", self.irls_iterations),
            ));
        }
        crate::error::positive("tukey_c", self.tukey_c)?;
        crate::error::positive("min_scale", self.min_scale)?;
        crate::error::positive("convergence_px", self.convergence_px)?;
        crate::error::positive("max_flow_sd_px", self.max_flow_sd_px)?;
        if self.min_level_size < 8 {
            return Err(FieldError::new("min_level_size", "must be at least 8"));
        }
        if self.scale_samples < 16 {
            return Err(FieldError::new("scale_samples", "must be at least 16"));
        }
        Ok(())
    }
}

/// Tukey's biweight of a residual `r` for the cut-off `c` (already
/// multiplied by the scale).
#[inline(always)]
pub fn tukey_weight(r: f32, c: f32) -> f32 {
    let u = r / c;
    let t = 1.0 - u * u;
    if t > 0.0 {
        t * t
    } else {
        0.0
    }
}

/// Tukey weights of the residuals of an increment `delta` (focal units per
/// frame) on a level with intrinsics `cam`; cut-off `c` (gray levels).
#[derive(Debug, Clone, Copy)]
struct TukeyWeights {
    cam: Intrinsics,
    delta: [f64; 8],
    c: f32,
}

/// One row of [`TukeyWeights`]: `du = cu + (su + tu x) x`, `dv = cv + sv x`
/// (pixels; `tu = 0` for the affine model).
#[derive(Debug, Clone, Copy)]
struct TukeyRow {
    cu: f32,
    su: f32,
    tu: f32,
    cv: f32,
    sv: f32,
    inv_c: f32,
}

impl RowWeight for TukeyRow {
    #[inline(always)]
    fn weight(&self, x: f32, ix: f32, iy: f32, it: f32) -> f32 {
        let r = ix * (self.cu + (self.su + self.tu * x) * x) + iy * (self.cv + self.sv * x) + it;
        let u = r * self.inv_c;
        let t = (1.0 - u * u).max(0.0);
        t * t
    }
    fn tukey_coefficients(&self) -> Option<[f32; 6]> {
        Some([self.cu, self.su, self.tu, self.cv, self.sv, self.inv_c])
    }
}

/// The robust multiresolution estimator as a registered [`super::PairMethod`].
#[derive(Debug, Clone, Copy)]
pub struct RobustMultiresolution;

impl super::PairMethod for RobustMultiresolution {
    const NAME: &'static str = "robust";
    const DELIVERS: crate::observation::ObservationKind =
        crate::observation::ObservationKind::AffineWithRotation;

    fn fit(ctx: &mut super::PairContext<'_>) -> Result<super::Fitted, Degeneracy> {
        let cfg = ctx.cfg;
        let fs = FitSettings {
            cell: cfg.cell,
            threshold: cfg.gradient_threshold,
            limits: cfg.limits(),
            model: cfg.model,
        };
        let [s0, s1] = ctx.smoothed;
        let r = ctx.robust.estimate(s0, s1, ctx.cam, &fs, &cfg.robust);
        *ctx.have_weights = r.is_ok();
        Ok(super::Fitted::Affine(r?))
    }
}

/// The Tukey weights the robust estimator hands to
/// `crate::motion::affine::accumulate`, for the SIMD parity tests
/// (`src/simd_tests.rs`), which run the accumulation with them both ways.
#[cfg(test)]
pub(crate) fn tukey_weights(cam: Intrinsics, delta: [f64; 8], c: f32) -> impl SampleWeights {
    TukeyWeights { cam, delta, c }
}

impl SampleWeights for TukeyWeights {
    type Row = TukeyRow;
    fn row(&self, _j: usize, y: f64) -> TukeyRow {
        let (cu, su, tu, cv, sv) = row_disp(&self.cam, &self.delta, y);
        TukeyRow {
            cu,
            su,
            tu,
            cv,
            sv,
            inv_c: 1.0 / self.c,
        }
    }
}

/// The settings shared with the plain estimator: derivative cell size,
/// gradient threshold (gray levels per pixel) and solver limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitSettings {
    /// Derivative cell size `n`.
    pub cell: usize,
    /// Gradient-magnitude threshold, gray levels per pixel.
    pub threshold: f64,
    /// Limits that turn a fit into a degeneracy.
    pub limits: SolveLimits,
    /// The motion model fitted.
    pub model: MotionModel,
}

/// Buffers and state of the robust estimator (all reused between pairs).
#[derive(Debug, Clone, Default)]
pub struct RobustEstimator {
    pyr0: Pyramid,
    pyr1: Pyramid,
    warped: GrayImage,
    deriv: Derivatives,
    scratch: DerivativeScratch,
    xs: Vec<f32>,
    absres: Vec<f32>,
    weights: GrayImage,
    flow_sd_px: Option<f64>,
}

/// Residual of sample `(j, i)` for the increment `δ` in level pixels: the
/// row-constant parts are precomputed by the caller.
#[inline(always)]
fn residual(ix: f32, iy: f32, it: f32, du: f32, dv: f32) -> f32 {
    ix * du + iy * dv + it
}

/// Per-row coefficients of the displacement (level pixels per frame) of an
/// increment `δ = (a1 … a6, q1, q2)` (focal units; `q = 0` for the affine
/// model, which leaves the affine coefficients bit for bit):
/// `du = cu + (su + tu x) x`, `dv = cv + sv x`.
#[inline(always)]
fn row_disp(cam: &Intrinsics, d: &[f64; 8], y: f64) -> (f32, f32, f32, f32, f32) {
    (
        (cam.fx * (d[0] + d[2] * y)) as f32,
        (cam.fx * (d[1] + d[7] * y)) as f32,
        (cam.fx * d[6]) as f32,
        (cam.fy * (d[3] + d[5] * y + d[7] * y * y)) as f32,
        (cam.fy * (d[4] + d[6] * y)) as f32,
    )
}

/// The affine part and the quadratic part of a parameter vector.
fn split(t: &[f64; 8]) -> (AffineParams, [f64; 2]) {
    (
        AffineParams([t[0], t[1], t[2], t[3], t[4], t[5]]),
        [t[6], t[7]],
    )
}

impl RobustEstimator {
    /// An estimator with empty buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// The Tukey weights of the final residuals on the full-resolution
    /// derivative grid (same size and sample positions as
    /// [`crate::motion::Estimator::derivatives`]; 0 below the gradient
    /// threshold and outside the margin).
    pub fn weights(&self) -> &GrayImage {
        &self.weights
    }

    /// The predicted standard deviation (pixels per frame) of the last
    /// estimate's flow, the largest over the four image corners:
    /// `sqrt(J Σ Jᵀ)` with `Σ = σ̂² N⁻¹` (robust scale σ̂, Tukey-weighted
    /// normal matrix `N` of the final iteration at full resolution) and `J`
    /// the flow's Jacobian at the corner. `None` before an estimate or when
    /// the last one failed before the finest level.
    pub fn flow_sd_px(&self) -> Option<f64> {
        self.flow_sd_px
    }

    /// Number of pyramid levels that `cfg` allows for an image of this size.
    pub fn usable_levels(width: usize, height: usize, cfg: &RobustConfig) -> usize {
        let mut n = 1;
        while n < cfg.levels
            && (width >> n) >= cfg.min_level_size
            && (height >> n) >= cfg.min_level_size
        {
            n += 1;
        }
        n
    }

    /// Estimates the affine motion from `s0` to `s1` (smoothed frames of the
    /// size of `cam`); returns a displacement per frame.
    pub fn estimate(
        &mut self,
        s0: &GrayImage,
        s1: &GrayImage,
        cam: &Intrinsics,
        fit: &FitSettings,
        cfg: &RobustConfig,
    ) -> Result<AffineFit, Degeneracy> {
        let FitSettings {
            cell,
            threshold,
            limits,
            model,
        } = *fit;
        let quad = model == MotionModel::Quadratic;
        let n_levels = Self::usable_levels(s0.width, s0.height, cfg);
        self.pyr0.build(s0, n_levels);
        self.pyr1.build(s1, n_levels);
        let mut theta = [0f64; 8];
        let mut last: Result<AffineFit, Degeneracy> = Err(Degeneracy::NoTexture { pixels_used: 0 });
        let mut scale = f32::INFINITY;
        let mut final_state: Option<(Roi, [f64; 8])> = None;
        let mut final_level_solved = false;
        self.flow_sd_px = None;
        for level in (0..n_levels).rev() {
            let k = level_intrinsics(cam, level);
            if level == 0 {
                final_state = None;
            }
            let iterations = if level == 0 {
                cfg.finest_iterations
            } else {
                cfg.iterations
            };
            for _ in 0..iterations {
                let (ta, tq) = split(&theta);
                let dmax = if quad {
                    warp_quadratic_into(self.pyr1.level(s1, level), &k, &ta, tq, &mut self.warped)
                } else {
                    warp_affine_into(self.pyr1.level(s1, level), &k, &ta, &mut self.warped)
                };
                if !compute_derivatives(
                    self.pyr0.level(s0, level),
                    &self.warped,
                    cell,
                    &mut self.scratch,
                    &mut self.deriv,
                ) {
                    return Err(Degeneracy::BadInput {
                        reason: "image smaller than the derivative cell".into(),
                    });
                }
                column_positions(&self.deriv, &k, &mut self.xs);
                let roi = Roi::inset(&self.deriv, dmax.ceil() as usize + 1);
                let mut delta = [0f64; 8];
                let mut fit = None;
                for _ in 0..cfg.irls_iterations {
                    scale = self.robust_scale(&k, threshold, roi, &delta, cfg);
                    let c = (cfg.tukey_c as f32) * scale;
                    let mo = self.weighted_moments(&k, threshold, roi, &delta, c, quad);
                    let solved = if quad {
                        mo.solve_quadratic(&k, limits)
                    } else {
                        mo.solve(&k, limits)
                    };
                    match solved {
                        Ok(f) => {
                            final_level_solved = level == 0;
                            delta[..6].copy_from_slice(&f.params.0);
                            if let Some(q) = f.quadratic {
                                delta[6..].copy_from_slice(&q);
                            }
                            fit = Some(f);
                        }
                        Err(e) => {
                            // A failure after a success at the finest level
                            // keeps the last good estimate.
                            if level > 0 || final_state.is_none() {
                                last = Err(e);
                            }
                            fit = None;
                            break;
                        }
                    }
                }
                let Some(f) = fit else { break };
                for (t, d) in theta.iter_mut().zip(delta.iter()) {
                    *t += d;
                }
                let (ta, tq) = split(&theta);
                last = Ok(AffineFit {
                    params: ta,
                    quadratic: quad.then_some(tq),
                    ..f
                });
                final_state = Some((roi, delta));
                let moved = corner_motion_px(&k, &delta);
                if moved < cfg.convergence_px {
                    break;
                }
            }
            if level == 0 {
                if let Some((roi, delta)) = final_state {
                    let c = (cfg.tukey_c as f32) * scale;
                    self.final_weights(&k, threshold, roi, &delta, c);
                } else {
                    self.weights.reset(self.deriv.width, self.deriv.height);
                }
            }
        }
        let mut fit = last?;
        fit.scale = scale.is_finite().then_some(scale as f64);
        if !fit.params.is_finite() {
            return Err(Degeneracy::NonFinite {
                what: "robust affine parameters",
            });
        }
        if final_level_solved {
            let sd = flow_sd_px(&fit, cam, scale as f64);
            if !sd.is_finite() {
                return Err(Degeneracy::NonFinite {
                    what: "flow standard deviation",
                });
            }
            self.flow_sd_px = Some(sd);
            if sd > cfg.max_flow_sd_px {
                return Err(Degeneracy::LowConfidence { flow_sd_px: sd });
            }
        }
        Ok(fit)
    }

    /// Robust scale (1.4826 · MAD) of the residuals of `delta` over a strided
    /// subsample of the samples above threshold.
    fn robust_scale(
        &mut self,
        k: &Intrinsics,
        threshold: f64,
        roi: Roi,
        delta: &[f64; 8],
        cfg: &RobustConfig,
    ) -> f32 {
        let d = &self.deriv;
        let thr2 = (threshold * threshold) as f32;
        let total = (roi.i1 - roi.i0) * (roi.j1 - roi.j0);
        let stride = (total / cfg.scale_samples).max(1);
        // Odd strides avoid aliasing with the row length pattern.
        let stride = stride | 1;
        self.absres.clear();
        let off = d.offset();
        let mut idx = 0usize;
        for j in roi.j0..roi.j1 {
            let y = (j as f64 + off - k.cy) / k.fy;
            let (cu, su, tu, cv, sv) = row_disp(k, delta, y);
            let base = j * d.width;
            let mut i = roi.i0 + (idx % stride);
            while i < roi.i1 {
                let s = base + i;
                let (gx, gy) = (d.ix[s], d.iy[s]);
                if gx * gx + gy * gy > thr2 {
                    let x = self.xs[i];
                    let r = residual(gx, gy, d.it[s], cu + (su + tu * x) * x, cv + sv * x);
                    self.absres.push(r.abs());
                }
                i += stride;
            }
            idx += roi.i1 - roi.i0;
        }
        if self.absres.is_empty() {
            return cfg.min_scale as f32;
        }
        let mid = self.absres.len() / 2;
        let (_, m, _) = self
            .absres
            .select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
        let s = 1.4826 * *m;
        if s.is_finite() {
            s.max(cfg.min_scale as f32)
        } else {
            f32::INFINITY
        }
    }

    /// Tukey-weighted moments for the residuals of `delta`.
    fn weighted_moments(
        &self,
        k: &Intrinsics,
        threshold: f64,
        roi: Roi,
        delta: &[f64; 8],
        c: f32,
        quad: bool,
    ) -> Moments {
        let d = &self.deriv;
        match (c.is_finite(), quad) {
            (false, false) => accumulate(d, k, threshold, roi, &self.xs, &UnitWeights),
            (false, true) => accumulate_quadratic(d, k, threshold, roi, &self.xs, &UnitWeights),
            (true, q) => {
                let w = TukeyWeights {
                    cam: *k,
                    delta: *delta,
                    c,
                };
                if q {
                    accumulate_quadratic(d, k, threshold, roi, &self.xs, &w)
                } else {
                    accumulate(d, k, threshold, roi, &self.xs, &w)
                }
            }
        }
    }

    /// Stores the Tukey weights of the residuals of the increment `delta`
    /// (the last one, already added to `θ`) against the last warped pair:
    /// these are the residuals of the final estimate. Zero outside `roi`.
    fn final_weights(
        &mut self,
        k: &Intrinsics,
        threshold: f64,
        roi: Roi,
        delta: &[f64; 8],
        c: f32,
    ) {
        let d = &self.deriv;
        self.weights.reset(d.width, d.height);
        let thr2 = (threshold * threshold) as f32;
        let off = d.offset();
        for j in roi.j0..roi.j1 {
            let y = (j as f64 + off - k.cy) / k.fy;
            let (cu, su, tu, cv, sv) = row_disp(k, delta, y);
            for i in roi.i0..roi.i1 {
                let s = j * d.width + i;
                let (gx, gy) = (d.ix[s], d.iy[s]);
                if gx * gx + gy * gy > thr2 {
                    let x = self.xs[i];
                    let r = residual(gx, gy, d.it[s], cu + (su + tu * x) * x, cv + sv * x);
                    self.weights.data[s] = if c.is_finite() {
                        tukey_weight(r, c)
                    } else {
                        1.0
                    };
                }
            }
        }
    }
}

/// The predicted standard deviation of the flow at the image corners of `k`
/// (pixels per frame), `max sqrt(J Σ Jᵀ)` over the corners, `Σ` the fit's
/// covariance `σ̂² N⁻¹` of all its parameters (a1 … a6, and q1, q2 for the
/// quadratic model; [`AffineFit::normal`], `scale` the residual scale in
/// gray levels) and `J` the flow's Jacobian at the corner; NaN when `N` is
/// not positive definite (the caller turns it into a typed outcome).
fn flow_sd_px(fit: &AffineFit, k: &Intrinsics, scale: f64) -> f64 {
    let ni = crate::motion::affine::normal_inverse(&fit.normal);
    if ni[(0, 0)] <= 0.0 {
        return f64::NAN;
    }
    let quad = f64::from(u8::from(fit.quadratic.is_some()));
    let (x0, x1, y0, y1) = k.focal_bounds();
    let mut worst = 0f64;
    for (x, y) in [(x0, y0), (x1, y0), (x0, y1), (x1, y1)] {
        let ju = nalgebra::SVector::<f64, 8>::from([
            k.fx,
            k.fx * x,
            k.fx * y,
            0.0,
            0.0,
            0.0,
            quad * k.fx * x * x,
            quad * k.fx * x * y,
        ]);
        let jv = nalgebra::SVector::<f64, 8>::from([
            0.0,
            0.0,
            0.0,
            k.fy,
            k.fy * x,
            k.fy * y,
            quad * k.fy * x * y,
            quad * k.fy * y * y,
        ]);
        let var = scale * scale * ((ju.transpose() * ni * ju)[0] + (jv.transpose() * ni * jv)[0]);
        worst = worst.max(var);
    }
    worst.sqrt()
}

/// Largest displacement (pixels of the level of `k`) of an increment at the
/// image corners.
fn corner_motion_px(k: &Intrinsics, d: &[f64; 8]) -> f64 {
    let (a, q) = split(d);
    let (x0, x1, y0, y1) = k.focal_bounds();
    [(x0, y0), (x1, y0), (x0, y1), (x1, y1)]
        .iter()
        .map(|&(x, y)| {
            let (u, v) = quadratic_flow_at(&a, q, crate::camera::FocalPoint::new(x, y));
            (k.fx * u).hypot(k.fy * v)
        })
        .fold(0.0, f64::max)
}
