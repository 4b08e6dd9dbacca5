//! Qualitative detection of moving objects by a translating camera (§6.3,
//! after Bouthemy & François, ref. \[9\]).
//!
//! A static scene's image motion is radial from the FOE, `(p − FOE) WΔt/Z`,
//! plus the rotational flow of Eq. 2 when the camera turns; an object that
//! moves by itself breaks that pattern. The FOE is not assumed at the image
//! centre (the aligned camera of Eq. 8; [`Background::CENTRE`] keeps that
//! assumption): it is the estimator's for the pair, refined jointly with
//! the floor's inverse-depth plane, and the rotation during the pair is
//! removed first ([`background`], [`Detector::detect_background`]). Per
//! frame pair:
//!
//! 1. derivatives `Ix, Iy, It` ([`crate::motion`], or supplied by the
//!    caller), the rotational flow removed from `It`;
//! 2. the whole-image affine fit (§5.3) gives `1/τc = (a2 + a6)/2` (Eq. 17);
//!    the FOE is refined with the inverse-depth plane (`background::refine_foe`);
//!    the static scene's magnitude bound is per pixel, from the inverse-depth
//!    plane `WΔt/Z = c0 + c1 x + c2 y` fitted robustly on the pair (exact for
//!    the floor under translation towards the FOE), or global from `1/τc`
//!    when that fit fails (`data::RadialModel`, `data::fit_inverse_depth`);
//! 3. per-sample data energies from the sign and magnitude of the normal
//!    flow against that model, summed over a small window (`data`);
//! 4. a two-label Potts MRF solved by ICM (`mrf`);
//! 5. 8-connected regions with a minimum size (`regions`), each refined by
//!    competing motion models (its own affine flow against the static one,
//!    `refine`);
//! 6. per region an affine fit and the verdict "lateral" / "approaching" /
//!    "receding" (`motion_type`).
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

pub(crate) mod background;
pub(crate) mod config;
pub(crate) mod data;
pub(crate) mod figure;
pub(crate) mod metrics;
pub(crate) mod motion_type;
pub(crate) mod mrf;
pub(crate) mod refine;
pub(crate) mod regions;
pub(crate) mod sweep;
pub(crate) mod track;

#[cfg(test)]
mod tests;

pub use background::{foe_of_affine, Background, DetectionFoe, FoeOrigin, FoeSource};
pub use config::DetectionConfig;
pub use figure::offaxis_figure;
pub use metrics::{metrics, region_labels, DetectionMetrics, DetectionReport};
pub use motion_type::{MotionType, Region};
pub use sweep::{misalignment_sweep, sweep_table, SweepOutcome, SweepRow};
pub use track::{Evidence, Posterior, Track, TrackReport, Tracker, TrackingConfig};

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
    /// The fitted inverse-depth plane `k = c0 + c1 x + c2 y` per frame
    /// (focal `x, y`) behind the per-pixel magnitude bound, when used.
    pub inverse_depth_plane: Option<[f64; 3]>,
    /// The FOE the samples were tested against (focal units): the
    /// background's, refined when [`DetectionSummary::foe_refined`].
    pub foe: [f64; 2],
    /// Where the background's FOE came from.
    pub foe_origin: FoeOrigin,
    /// Whether the joint FOE and plane refinement moved the FOE
    /// ([`background::refine_foe`]).
    pub foe_refined: bool,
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
    plane_scratch: data::PlaneScratch,
    refine_scratch: background::RefineScratch,
    derot: Derivatives,
    icm: mrf::Icm,
    comps: regions::Components,
    moments: Vec<Moments>,
    regions: Vec<Region>,
    labels: Vec<u8>,
    /// `Σ It²` per region (its divergence's standard deviation).
    sum_it2: Vec<f64>,
}

fn bad(reason: impl Into<String>) -> Degeneracy {
    Degeneracy::BadInput {
        reason: reason.into(),
    }
}

impl Detector {
    /// A detector for frames of the size of `cam`; fails on an invalid
    /// configuration or intrinsics (field `intrinsics`).
    pub fn new(cam: Intrinsics, cfg: DetectionConfig) -> Result<Self, FieldError> {
        cam.validate()
            .map_err(|e| FieldError::new("intrinsics", e.to_string()))?;
        cfg.validate()?;
        // At most one region per `min_pixels` samples: reserved once, so
        // that more regions than in any earlier pair never allocate.
        let max_regions = cam.width * cam.height / cfg.regions.min_pixels.max(1) + 1;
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
            plane_scratch: data::PlaneScratch::default(),
            refine_scratch: background::RefineScratch::default(),
            derot: Derivatives::default(),
            icm: mrf::Icm::default(),
            comps: regions::Components::default(),
            moments: Vec::with_capacity(max_regions),
            regions: Vec::with_capacity(max_regions),
            labels: vec![0; cam.width * cam.height],
            sum_it2: Vec::with_capacity(max_regions),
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

    /// Per derivative sample of the last pair, 0 = in no region, `r + 1` =
    /// in region `r`, with the grid's width and height (stale after a
    /// failed pair, when there are no regions).
    pub fn region_samples(&self) -> (&[u32], usize, usize) {
        let (w, h) = self.icm.size();
        (&self.comps.index, w, h)
    }

    /// Detects moving objects in the pair `(f0, f1)` taken `frame_interval`
    /// seconds apart while the camera translates towards `foe` (focal units;
    /// the image centre `(0, 0)` once aligned): smooths with the report's
    /// kernel, computes the derivatives with the configured cell and calls
    /// [`Detector::detect_with_derivatives`].
    pub fn detect(
        &mut self,
        f0: &GrayImage,
        f1: &GrayImage,
        frame_interval: f64,
        foe: FocalPoint,
    ) -> Result<DetectionSummary, Degeneracy> {
        self.reset_outputs();
        let k = self.cam;
        crate::motion::check_pair(f0, f1, &k)?;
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
    /// computes them once) while the camera translated towards `foe`, an
    /// estimate refined as configured (`[detection.foe]`), without rotation:
    /// [`Detector::detect_background`] with [`Background::given`]. `d` must
    /// be on the grid of frames of the detector's intrinsics (any cell size).
    pub fn detect_with_derivatives(
        &mut self,
        d: &Derivatives,
        frame_interval: f64,
        foe: FocalPoint,
    ) -> Result<DetectionSummary, Degeneracy> {
        self.detect_background(d, frame_interval, &Background::given(foe))
    }

    /// Detection from precomputed derivatives against the background motion
    /// `bg` (its FOE and the rotation during the pair, see
    /// [`background`]): the rotational flow is removed from `It`, the FOE
    /// refined jointly with the inverse-depth plane unless it is the
    /// centre assumption or `[detection.foe] refine_iterations = 0`, then
    /// every sample is tested against the radial field of that FOE.
    pub fn detect_background(
        &mut self,
        d: &Derivatives,
        frame_interval: f64,
        bg: &Background,
    ) -> Result<DetectionSummary, Degeneracy> {
        self.reset_outputs();
        if !(frame_interval.is_finite() && frame_interval > 0.0) {
            return Err(bad(format!(
                "frame interval must be finite and > 0 (got {frame_interval})"
            )));
        }
        if !bg.foe.is_finite() {
            return Err(bad("the FOE is not finite"));
        }
        if !bg.rotation.is_finite() {
            return Err(bad("the rotation during the pair is not finite"));
        }
        if bg.rotation == crate::observation::PanTilt::ZERO {
            return self.detect_inner(d, frame_interval, bg);
        }
        let rot = crate::observation::PanTilt::new(
            bg.rotation.a * frame_interval,
            bg.rotation.b * frame_interval,
        );
        let mut derot = std::mem::take(&mut self.derot);
        let r = if d.ix.len() == d.len() && d.iy.len() == d.len() && d.it.len() == d.len() {
            background::derotate(d, &self.cam, rot, &mut derot);
            self.detect_inner(&derot, frame_interval, bg)
        } else {
            self.detect_inner(d, frame_interval, bg)
        };
        self.derot = derot;
        r
    }

    fn detect_inner(
        &mut self,
        d: &Derivatives,
        frame_interval: f64,
        bg: &Background,
    ) -> Result<DetectionSummary, Degeneracy> {
        let k = self.cam;
        let (mut foe, origin) = (bg.foe, bg.origin);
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
        let global = accumulate(
            d,
            &k,
            cfg.gradient_threshold,
            Roi::full(d),
            &self.xs,
            &UnitWeights,
        );
        let inv_tau_frame =
            motion_type::fit_divergence(&global, &k, GLOBAL_MAX_CONDITION).map(|f| f.1);
        let fit_plane = |foe: FocalPoint, xs: &[f32], sc: &mut data::PlaneScratch| {
            data::fit_inverse_depth(
                d,
                &k,
                foe,
                xs,
                cfg.gradient_threshold,
                cfg.decision.confidence_gradient,
                cfg.magnitude.plane.robust_scale_px,
                cfg.magnitude.plane.passes,
                sc,
            )
        };
        let mut plane = if cfg.magnitude.enabled && cfg.magnitude.plane.enabled {
            fit_plane(foe, &self.xs, &mut self.plane_scratch)
        } else {
            None
        };
        let mut foe_refined = false;
        if let (Some(c), true) = (
            plane,
            origin != FoeOrigin::Centre && cfg.foe.refine_iterations > 0,
        ) {
            let refined = background::refine_foe(
                d,
                &k,
                &self.xs,
                foe,
                c,
                cfg.gradient_threshold,
                cfg.decision.confidence_gradient,
                cfg.magnitude.plane.robust_scale_px,
                cfg.foe.refine_iterations,
                cfg.foe.max_distance,
                &mut self.refine_scratch,
            );
            if let Some(e) = refined {
                if let Some(c) = fit_plane(e, &self.xs, &mut self.plane_scratch) {
                    (foe, plane, foe_refined) = (e, Some(c), true);
                }
            }
        }
        let model = match (plane, inv_tau_frame) {
            _ if !cfg.magnitude.enabled => RadialModel::sign_only(foe),
            (Some(c), _) => RadialModel::plane(foe, c, &k, cfg),
            (None, Some(t)) if t > 0.0 => RadialModel::bounded(foe, t, cfg),
            _ => RadialModel::sign_only(foe),
        };
        let magnitude = if !cfg.magnitude.enabled {
            MagnitudeBound::Disabled
        } else if model.has_magnitude() {
            MagnitudeBound::Applied {
                k_lo: model.k_lo,
                k_hi: model.k_hi,
            }
        } else {
            MagnitudeBound::Unavailable
        };
        let counts = data::data_energies(d, &k, &model, cfg, &self.xs, &mut self.du);
        if counts.decided < cfg.regions.min_pixels.max(6) {
            return Err(Degeneracy::NoTexture {
                pixels_used: counts.decided,
            });
        }
        data::aggregate(
            &self.du,
            d.width,
            d.height,
            cfg.decision.support_radius,
            &mut self.tmp,
            &mut self.agg,
        );
        let sweeps = self.icm.solve(
            &self.agg,
            d.width,
            d.height,
            cfg.mrf.beta,
            cfg.mrf.icm_sweeps,
        );
        self.comps.label(&mut self.icm, cfg.regions.min_pixels);
        // Competing-model refinement of every region (second pass).
        for _ in 0..cfg.refine.passes {
            if self.comps.list.is_empty() {
                break;
            }
            region_moments(
                &self.comps,
                &mut self.moments,
                &self.xs,
                cfg.gradient_threshold,
                d,
                &k,
            );
            for r in 0..self.comps.list.len() {
                let Some((params, _, _)) = motion_type::fit_divergence(
                    &self.moments[r],
                    &k,
                    motion_type::REGION_MAX_CONDITION,
                ) else {
                    continue;
                };
                let rect = refine::band(
                    self.comps.list[r].bbox,
                    cfg.refine.margin,
                    d.width,
                    d.height,
                );
                refine::competing_energies(
                    d,
                    &k,
                    &model,
                    cfg,
                    &self.xs,
                    &params.0,
                    rect,
                    &mut self.tmp,
                );
                refine::box_sum(
                    &self.tmp,
                    rect[2] - rect[0],
                    cfg.refine.support_radius,
                    &mut self.agg,
                );
                self.icm
                    .refine(&self.agg, rect, cfg.mrf.beta, cfg.mrf.icm_sweeps);
            }
            self.comps.label(&mut self.icm, cfg.regions.min_pixels);
        }
        region_moments(
            &self.comps,
            &mut self.moments,
            &self.xs,
            cfg.gradient_threshold,
            d,
            &k,
        );
        let off = d.offset();
        let mut all_regions = Moments::default();
        for m in &self.moments {
            all_regions = add(&all_regions, m);
        }
        let bg = motion_type::subtract(&global, &all_regions);
        let bg_div = motion_type::fit_divergence(&bg, &k, GLOBAL_MAX_CONDITION)
            .map(|f| f.1)
            .or(inv_tau_frame);
        let t = VerdictThresholds {
            ratio: cfg.verdict.divergence_ratio,
            min_difference: cfg.verdict.min_divergence_difference,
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
        // Each region's divergence uncertainty, for the tracker (§6.3 tracks).
        track::evidence::region_sum_it2(&self.comps, cfg.gradient_threshold, d, &mut self.sum_it2);
        for ((r, m), &tt) in self
            .regions
            .iter_mut()
            .zip(&self.moments)
            .zip(&self.sum_it2)
        {
            if let Some(a) = r.affine {
                let per_frame = a.map(|v| v * frame_interval);
                r.divergence_std = track::divergence_std(m, tt, &per_frame, &k, n, frame_interval);
            }
        }
        // Pixel labels: pixel u (centre u + 0.5) takes the nearest sample,
        // i = ⌊u + 1 − n/2⌋ clamped to the grid.
        let sample_of = |p: usize, len: usize| {
            ((2 * p + 2) as isize - n as isize)
                .div_euclid(2)
                .clamp(0, len as isize - 1) as usize
        };
        // Only pixels near the regions' bounding boxes can be flagged (the
        // labels were reset to 0); the range is a superset, the lookup exact.
        let mut flagged = 0;
        if let Some(b) = self.comps.list.iter().map(|c| c.bbox).reduce(|a, b| {
            [
                a[0].min(b[0]),
                a[1].min(b[1]),
                a[2].max(b[2]),
                a[3].max(b[3]),
            ]
        }) {
            let lo = |i: usize| (i + n / 2).saturating_sub(1);
            let (u0, u1) = (
                if b[0] == 0 { 0 } else { lo(b[0]) },
                (b[2] + n + 1).min(k.width),
            );
            let (v0, v1) = (
                if b[1] == 0 { 0 } else { lo(b[1]) },
                (b[3] + n + 1).min(k.height),
            );
            for v in v0..v1 {
                let j = sample_of(v, d.height);
                for u in u0..u1 {
                    let l = (self.comps.index[j * d.width + sample_of(u, d.width)] != 0) as u8;
                    self.labels[v * k.width + u] = l;
                    flagged += l as usize;
                }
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
            inverse_depth_plane: model.plane,
            foe: [foe.x, foe.y],
            foe_origin: origin,
            foe_refined,
        })
    }

    /// Clears the labels and regions, for a pair that could not be tested
    /// (e.g. its FOE is at infinity), so that nothing of the previous pair
    /// is reported.
    pub fn clear(&mut self) {
        self.reset_outputs();
    }

    fn reset_outputs(&mut self) {
        self.regions.clear();
        self.labels.clear();
        self.labels.resize(self.cam.width * self.cam.height, 0);
    }
}

/// Fills `moments` with the affine moments of every kept component of
/// `comps` (samples whose gradient exceeds `threshold`), as
/// [`motion_type::add_sample`] would, scanning only each component's
/// bounding box: per row, `f32` sums of `p, p x, p x²` and `t, t x`, then the
/// row's powers of `y` in `f64`.
fn region_moments(
    comps: &regions::Components,
    moments: &mut Vec<Moments>,
    xs: &[f32],
    threshold: f64,
    d: &Derivatives,
    k: &Intrinsics,
) {
    moments.clear();
    moments.resize(comps.list.len(), Moments::default());
    let thr2 = (threshold * threshold) as f32;
    let off = d.offset();
    for (r, (c, m)) in comps.list.iter().zip(moments.iter_mut()).enumerate() {
        let id = r as u32 + 1;
        let [i0, j0, i1, j1] = c.bbox;
        if i1 >= d.width || j1 >= d.height || i0 > i1 || j0 > j1 {
            continue;
        }
        for j in j0..=j1 {
            let y = (j as f64 + off - k.cy) / k.fy;
            let row = j * d.width + i0..j * d.width + i1 + 1;
            let mut acc = [0.0f32; 13];
            let mut n = 0u32;
            for ((((&l, &x), &ix), &iy), &it) in comps.index[row.clone()]
                .iter()
                .zip(&xs[i0..=i1])
                .zip(&d.ix[row.clone()])
                .zip(&d.iy[row.clone()])
                .zip(&d.it[row])
            {
                let ok = l == id && ix * ix + iy * iy > thr2;
                let f = ok as u32 as f32;
                let p = [ix * ix * f, ix * iy * f, iy * iy * f];
                let t = [ix * it * f, iy * it * f];
                for q in 0..3 {
                    acc[3 * q] += p[q];
                    acc[3 * q + 1] += p[q] * x;
                    acc[3 * q + 2] += p[q] * x * x;
                }
                for q in 0..2 {
                    acc[9 + 2 * q] += t[q];
                    acc[10 + 2 * q] += t[q] * x;
                }
                n += ok as u32;
            }
            let a = acc.map(|v| v as f64);
            for q in 0..3 {
                let (s0, s1, s2) = (a[3 * q], a[3 * q + 1], a[3 * q + 2]);
                let sp = &mut m.spatial[q];
                sp[0] += s0;
                sp[1] += s1;
                sp[2] += s0 * y;
                sp[3] += s2;
                sp[4] += s1 * y;
                sp[5] += s0 * y * y;
            }
            for q in 0..2 {
                let (t0, t1) = (a[9 + 2 * q], a[10 + 2 * q]);
                let tp = &mut m.temporal[q];
                tp[0] += t0;
                tp[1] += t1;
                tp[2] += t0 * y;
            }
            m.count += n as usize;
        }
    }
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
