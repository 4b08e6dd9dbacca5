//! Qualitative detection of moving objects by a camera aligned with its own
//! translation (§6.3, after Bouthemy & François, ref. [9]).
//!
//! Once the optical axis is aligned (Eq. 8: FOE at the image centre), a
//! static scene's image motion is radial from the FOE, `(p − FOE) WΔt/Z`;
//! an object that moves by itself breaks that pattern. Per frame pair:
//!
//! 1. derivatives `Ix, Iy, It` ([`crate::motion`], or supplied by the caller);
//! 2. the whole-image affine fit (§5.3) gives `1/τc = (a2 + a6)/2` (Eq. 17),
//!    hence a translation speed estimate and a bound on the normal flow of
//!    static points ([`data::RadialModel`]);
//! 3. per-sample data energies from the sign and magnitude of the normal
//!    flow against that model ([`data`]);
//! 4. a two-label Potts MRF solved by ICM ([`mrf`]);
//! 5. 8-connected regions with a minimum size ([`regions`]);
//! 6. per region an affine fit and the verdict "lateral" / "approaching" /
//!    "receding" ([`motion_type`]).
//!
//! Bad input is a typed [`Degeneracy`] (never a panic, never NaN): frames of
//! different or wrong size, non-finite pixels, a non-finite FOE or frame
//! interval are `BadInput`; a pair without texture (fewer decided samples
//! than the minimum region size) is `NoTexture`. Degraded but usable cases
//! are flagged in [`DetectionSummary`]: an FOE outside the image (the radial
//! test still holds, but half-planes of flow become nearly parallel and the
//! sign test loses power; `foe_outside_image`), and a whole-image divergence
//! that is unavailable or not positive (camera not approaching: only the sign
//! test is applied, [`MagnitudeBound::Unavailable`]).
//!
//! [`Detector`] holds every buffer; after the first pair no allocation
//! happens (region lists grow only when more regions appear).

pub mod config;
pub mod data;
pub mod metrics;
pub mod motion_type;
pub mod mrf;
pub mod regions;
pub mod sweep;

#[cfg(test)]
mod tests;

pub use config::DetectionConfig;
pub use metrics::{metrics, region_labels, DetectionMetrics, DetectionReport};
pub use motion_type::{MotionType, Region};
pub use sweep::{misalignment_sweep, SweepRow};

use crate::camera::{FocalPoint, Intrinsics, PixelPoint};
use crate::error::FieldError;
use crate::image::GrayImage;
use crate::motion::affine::{accumulate, column_positions, Moments, Roi, UnitWeights};
use crate::motion::derivatives::{compute_derivatives, DerivativeScratch};
use crate::motion::smooth::Smoother;
use crate::motion::Derivatives;
use crate::observation::Degeneracy;
use data::RadialModel;
use motion_type::VerdictThresholds;

/// Largest condition number accepted for the whole-image fit (as the estimator's default).
const GLOBAL_MAX_CONDITION: f64 = 1e4;

/// Whether the magnitude bound of the radial model was applied.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MagnitudeBound {
    /// Applied: static normal flow per frame `k · n·(p − FOE)`, `k ∈ [k_lo, k_hi]`.
    Applied {
        /// Smallest `k = WΔt/Z` per frame.
        k_lo: f64,
        /// Largest `k` per frame.
        k_hi: f64,
    },
    /// Switched off in the configuration.
    Disabled,
    /// The whole-image divergence was not available or not positive.
    Unavailable,
}

/// What one frame pair yielded (the labelling and regions are read from the
/// [`Detector`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DetectionSummary {
    /// Whole-image divergence `1/τc = (a2 + a6)/2`, 1/s (`None` when the fit failed).
    pub inv_tau: Option<f64>,
    /// The magnitude test.
    pub magnitude: MagnitudeBound,
    /// The FOE lies outside the image (detection degraded, see the module doc).
    pub foe_outside_image: bool,
    /// Derivative samples that took a decision.
    pub decided_samples: usize,
    /// Decided samples whose data term alone says "moving".
    pub data_violations: usize,
    /// ICM sweeps that changed a label.
    pub icm_sweeps: usize,
    /// Pixels labelled moving (in kept regions).
    pub flagged_pixels: usize,
    /// Number of regions.
    pub regions: usize,
}

/// The moving-object detector: configuration, intrinsics and reused buffers.
#[derive(Debug, Clone)]
pub struct Detector {
    cam: Intrinsics,
    cfg: DetectionConfig,
    smoother: Smoother,
    s0: GrayImage,
    s1: GrayImage,
    deriv: Derivatives,
    scratch: DerivativeScratch,
    xs: Vec<f32>,
    du: Vec<f32>,
    agg: Vec<f32>,
    tmp: Vec<f32>,
    icm: mrf::Icm,
    comps: regions::Components,
    moments: Vec<Moments>,
    regions: Vec<Region>,
    labels: Vec<u8>,
}

fn bad(reason: impl Into<String>) -> Degeneracy {
    Degeneracy::BadInput { reason: reason.into() }
}

impl Detector {
    /// A detector for frames of the size of `cam`; fails on an invalid
    /// configuration or intrinsics (field `intrinsics`).
    pub fn new(cam: Intrinsics, cfg: DetectionConfig) -> Result<Self, FieldError> {
        cam.validate().map_err(|e| FieldError::new("intrinsics", e.to_string()))?;
        cfg.validate()?;
        Ok(Self {
            cam,
            cfg,
            smoother: Smoother::new(),
            s0: GrayImage::default(),
            s1: GrayImage::default(),
            deriv: Derivatives::default(),
            scratch: DerivativeScratch::default(),
            xs: Vec::new(),
            du: Vec::new(),
            agg: Vec::new(),
            tmp: Vec::new(),
            icm: mrf::Icm::default(),
            comps: regions::Components::default(),
            moments: Vec::new(),
            regions: Vec::new(),
            labels: vec![0; cam.width * cam.height],
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DetectionConfig {
        &self.cfg
    }

    /// Per-pixel labelling of the last pair, row-major `width × height`,
    /// 1 = moving (in a kept region), 0 = static or undecided.
    pub fn labels(&self) -> &[u8] {
        &self.labels
    }

    /// The moving regions of the last pair.
    pub fn regions(&self) -> &[Region] {
        &self.regions
    }

    /// Detects moving objects in the pair `(f0, f1)` taken `frame_interval`
    /// seconds apart while the camera translates towards `foe` (focal units;
    /// the image centre `(0, 0)` once aligned): smooths with the report's
    /// kernel, computes the derivatives with the configured cell and calls
    /// [`Detector::detect_with_derivatives`].
    pub fn detect(&mut self, f0: &GrayImage, f1: &GrayImage, frame_interval: f64, foe: FocalPoint) -> Result<DetectionSummary, Degeneracy> {
        self.reset_outputs();
        let k = self.cam;
        if f0.width != f1.width || f0.height != f1.height {
            return Err(bad(format!(
                "frames differ in size ({}×{} vs {}×{})",
                f0.width, f0.height, f1.width, f1.height
            )));
        }
        if f0.width != k.width || f0.height != k.height {
            return Err(bad(format!(
                "frame size {}×{} differs from the camera's {}×{}",
                f0.width, f0.height, k.width, k.height
            )));
        }
        if f0.data.len() != k.width * k.height || f1.data.len() != f0.data.len() {
            return Err(bad("frame buffer length does not match its size"));
        }
        if !f0.all_finite() || !f1.all_finite() {
            return Err(bad("non-finite pixel values"));
        }
        self.smoother.smooth(f0, &mut self.s0);
        self.smoother.smooth(f1, &mut self.s1);
        let mut d = std::mem::take(&mut self.deriv);
        let ok = compute_derivatives(&self.s0, &self.s1, self.cfg.cell, &mut self.scratch, &mut d);
        let r = if ok {
            self.detect_with_derivatives(&d, frame_interval, foe)
        } else {
            Err(bad("frames smaller than the derivative cell"))
        };
        self.deriv = d;
        r
    }

    /// Detection from precomputed derivatives of the pair (e.g.
    /// [`crate::motion::Estimator::derivatives`], so that the robot loop
    /// computes them once). `d` must be on the grid of frames of the
    /// detector's intrinsics (any cell size).
    pub fn detect_with_derivatives(
        &mut self,
        d: &Derivatives,
        frame_interval: f64,
        foe: FocalPoint,
    ) -> Result<DetectionSummary, Degeneracy> {
        self.reset_outputs();
        let k = self.cam;
        if !(frame_interval.is_finite() && frame_interval > 0.0) {
            return Err(bad(format!("frame interval must be finite and > 0 (got {frame_interval})")));
        }
        if !foe.is_finite() {
            return Err(bad("the FOE is not finite"));
        }
        let n = d.cell;
        if n < 2
            || d.width + n - 1 != k.width
            || d.height + n - 1 != k.height
            || d.ix.len() != d.len()
            || d.iy.len() != d.len()
            || d.it.len() != d.len()
        {
            return Err(bad("derivatives do not match the camera's frame size"));
        }
        let cfg = &self.cfg;
        // Whole-image affine fit: 1/τc per frame (Eq. 17).
        column_positions(d, &k, &mut self.xs);
        let global = accumulate(d, &k, cfg.gradient_threshold, Roi::full(d), &self.xs, &UnitWeights);
        let inv_tau_frame = motion_type::fit_divergence(&global, &k, GLOBAL_MAX_CONDITION).map(|f| f.1);
        let (model, magnitude) = match inv_tau_frame {
            _ if !cfg.magnitude_test => (RadialModel::sign_only(foe), MagnitudeBound::Disabled),
            Some(t) if t > 0.0 => {
                let m = RadialModel::bounded(foe, t, cfg);
                (
                    m,
                    MagnitudeBound::Applied {
                        k_lo: m.k_lo,
                        k_hi: m.k_hi,
                    },
                )
            }
            _ => (RadialModel::sign_only(foe), MagnitudeBound::Unavailable),
        };
        let counts = data::data_energies(d, &k, &model, cfg, &mut self.du);
        if counts.decided < cfg.min_region_pixels.max(6) {
            return Err(Degeneracy::NoTexture {
                pixels_used: counts.decided,
            });
        }
        data::aggregate(&self.du, d.width, d.height, cfg.support_radius, &mut self.tmp, &mut self.agg);
        let sweeps = self.icm.solve(&self.agg, d.width, d.height, cfg.mrf_beta, cfg.icm_sweeps);
        self.comps.label(&mut self.icm, cfg.min_region_pixels);
        // Region moments, then the background's as the remainder.
        let nr = self.comps.list.len();
        self.moments.clear();
        self.moments.resize(nr, Moments::default());
        let thr2 = (cfg.gradient_threshold * cfg.gradient_threshold) as f32;
        let off = d.offset();
        for j in 0..d.height {
            let y = (j as f64 + off - k.cy) / k.fy;
            for i in 0..d.width {
                let kk = j * d.width + i;
                let r = self.comps.index[kk];
                if r == 0 || (d.ix[kk] * d.ix[kk] + d.iy[kk] * d.iy[kk]).partial_cmp(&thr2) != Some(std::cmp::Ordering::Greater) {
                    continue;
                }
                add_sample_at(&mut self.moments[r as usize - 1], d, kk, self.xs[i] as f64, y);
            }
        }
        let mut all_regions = Moments::default();
        for m in &self.moments {
            all_regions = add(&all_regions, m);
        }
        let bg = motion_type::subtract(&global, &all_regions);
        let bg_div = motion_type::fit_divergence(&bg, &k, GLOBAL_MAX_CONDITION)
            .map(|f| f.1)
            .or(inv_tau_frame);
        let t = VerdictThresholds {
            ratio: cfg.divergence_ratio,
            min_difference: cfg.min_divergence_difference,
        };
        for (c, m) in self.comps.list.iter().zip(&self.moments) {
            let s = c.samples as f64;
            let centroid = PixelPoint {
                u: c.sum_i / s + off,
                v: c.sum_j / s + off,
            };
            let bbox = [
                c.bbox[0] as f64 + off - 0.5,
                c.bbox[1] as f64 + off - 0.5,
                c.bbox[2] as f64 + off + 0.5,
                c.bbox[3] as f64 + off + 0.5,
            ];
            self.regions.push(motion_type::characterise(
                m,
                bg_div,
                &k,
                frame_interval,
                foe,
                c.samples,
                centroid,
                bbox,
                t,
            ));
        }
        // Pixel labels: pixel u (centre u + 0.5) takes the nearest sample,
        // i = ⌊u + 1 − n/2⌋ clamped to the grid.
        let sample_of = |p: usize, len: usize| ((2 * p + 2) as isize - n as isize).div_euclid(2).clamp(0, len as isize - 1) as usize;
        let mut flagged = 0;
        for v in 0..k.height {
            let j = sample_of(v, d.height);
            for u in 0..k.width {
                let l = (self.comps.index[j * d.width + sample_of(u, d.width)] != 0) as u8;
                self.labels[v * k.width + u] = l;
                flagged += l as usize;
            }
        }
        let (fx0, fx1, fy0, fy1) = k.focal_bounds();
        Ok(DetectionSummary {
            inv_tau: inv_tau_frame.map(|t| t / frame_interval),
            magnitude,
            foe_outside_image: !(foe.x >= fx0 && foe.x <= fx1 && foe.y >= fy0 && foe.y <= fy1),
            decided_samples: counts.decided,
            data_violations: counts.violations,
            icm_sweeps: sweeps,
            flagged_pixels: flagged,
            regions: self.regions.len(),
        })
    }

    fn reset_outputs(&mut self) {
        self.regions.clear();
        self.labels.clear();
        self.labels.resize(self.cam.width * self.cam.height, 0);
    }
}

#[inline]
fn add_sample_at(m: &mut Moments, d: &Derivatives, k: usize, x: f64, y: f64) {
    motion_type::add_sample(m, d, k, x, y)
}

fn add(a: &Moments, b: &Moments) -> Moments {
    let mut neg = *b;
    neg.spatial.iter_mut().flatten().for_each(|v| *v = -*v);
    neg.temporal.iter_mut().flatten().for_each(|v| *v = -*v);
    neg.count = 0;
    let mut r = motion_type::subtract(a, &neg);
    r.count = a.count + b.count;
    r
}
