//! Tracked regions: the moving regions of successive frame pairs (§6.3)
//! associated into tracks, each with its integrated motion-type evidence
//! ([`evidence`]: a sequential test on its divergence against the
//! background's, Eq. 17) and a verdict with a stated confidence.
//!
//! **Association**, per pair: every live track predicts its box at the
//! pair's time from its own image motion, the region's affine flow at its
//! centroid (Eq. 11, pixels per second) times the time since its box was
//! measured, the box's half-sizes scaled by `1 + d Δt` (its divergence `d`:
//! an expanding region grows). Pairs (track, region) whose predicted box and
//! region box overlap with IoU ≥ `min_iou` are matched greedily, largest IoU
//! first (ties by track, then region index: deterministic); an unmatched
//! region starts a track; a track unmatched for more than `max_missed`
//! consecutive pairs ends (it coasts on its prediction meanwhile).
//!
//! **Regions cut by the image border** (box within `border_px` of the
//! derivative grid's edge) continue a track but neither start one nor add
//! to its evidence or motion: their box, centroid and affine fit describe
//! the cut, not the object (an object entering the view grows by entering,
//! which its divergence would read as approaching), and the border is where
//! the static scene's spurious regions appear (new content, derivatives of
//! the frame edge).
//!
//! [`Tracker`] keeps every track of the run (ended ones too, for the
//! report); after the first pairs no allocation happens (the track list and
//! the candidate list grow only when more regions appear).

pub mod config;
pub mod evidence;

#[cfg(test)]
mod tests;

pub use config::TrackingConfig;
pub use evidence::{divergence_std, existence, Evidence, Posterior};

use crate::camera::{Intrinsics, PixelPoint};
use crate::detect::{MotionType, Region};

/// Verdict thresholds of the per-pair rule, applied to the integrated evidence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// `[detection.verdict] divergence_ratio`.
    pub ratio: f64,
    /// `[detection.verdict] min_divergence_difference`, 1/s.
    pub min_difference: f64,
}

/// One track.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Identifier, 1, 2, … in order of creation.
    pub id: u32,
    /// Iteration of its first region.
    pub first_iteration: u32,
    /// Iteration of its last matched region.
    pub last_iteration: u32,
    /// Box `[u_min, v_min, u_max, v_max]` (pixels) of its last region.
    pub bbox: [f64; 4],
    /// Image velocity of its centre, pixels per second.
    pub velocity_px: [f64; 2],
    /// Divergence of its last region with a fit, 1/s (0 before).
    pub growth: f64,
    /// Time its box was measured, s.
    pub time: f64,
    /// Matched pairs.
    pub hits: u32,
    /// Pairs without a match since its first region.
    pub misses: u32,
    /// Consecutive pairs without a match up to now.
    pub missed: u32,
    /// Whether it has ended (more than `max_missed` consecutive misses).
    pub ended: bool,
    /// Its divergence evidence.
    pub evidence: Evidence,
    /// Verdict from the evidence (`Unknown` before any fit).
    pub verdict: MotionType,
    /// Confidence of the verdict in [0, 1] (see [`evidence`]).
    pub confidence: f64,
    /// Posterior probability of the verdict alone.
    pub verdict_probability: f64,
    /// Existence probability from hits and misses.
    pub existence: f64,
    /// First iteration since which the verdict has not changed.
    pub stable_since: u32,
    /// Sum and count of the IoU of its regions against the ground truth.
    iou_sum: f64,
    iou_n: u32,
}

impl Track {
    /// Mean IoU of its regions against the ground-truth mask (`None` without one).
    pub fn mean_iou(&self) -> Option<f64> {
        (self.iou_n > 0).then(|| self.iou_sum / self.iou_n as f64)
    }

    /// The box predicted at time `t` (pixels).
    pub fn predicted(&self, t: f64) -> [f64; 4] {
        let dt = t - self.time;
        let s = (1.0 + self.growth * dt).clamp(0.5, 2.0);
        let [u0, v0, u1, v1] = self.bbox;
        let (cu, cv) = (
            0.5 * (u0 + u1) + self.velocity_px[0] * dt,
            0.5 * (v0 + v1) + self.velocity_px[1] * dt,
        );
        let (hu, hv) = (0.5 * (u1 - u0) * s, 0.5 * (v1 - v0) * s);
        [cu - hu, cv - hv, cu + hu, cv + hv]
    }

    /// Lifetime in pairs, first to last matched iteration inclusive.
    pub fn lifetime(&self) -> u32 {
        self.last_iteration - self.first_iteration + 1
    }
}

/// The `tracks` entries of `run --json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TrackReport {
    /// Track identifier.
    pub id: u32,
    /// Iteration of its first region.
    pub first_iteration: u32,
    /// Iteration of its last region.
    pub last_iteration: u32,
    /// Verdict from the integrated evidence.
    pub verdict: MotionType,
    /// `P(verdict) · P(exists)`, in [0, 1].
    pub confidence: f64,
    /// Mean IoU of its regions against the renderer's mask (null without a moving object).
    pub mean_iou: Option<f64>,
    /// Matched pairs.
    pub pairs: u32,
    /// `P(verdict)` alone.
    pub verdict_probability: f64,
    /// `P(exists)` alone.
    pub existence: f64,
    /// Integrated `d − b` (region minus background divergence), 1/s.
    pub divergence_difference: Option<f64>,
    /// Its posterior standard deviation, 1/s.
    pub divergence_difference_std: Option<f64>,
    /// The integrated threshold `θ`, 1/s.
    pub threshold: Option<f64>,
    /// First iteration since which the verdict has not changed.
    pub stable_since_iteration: u32,
    /// Whether it ended before the run did.
    pub ended: bool,
}

/// The region tracker: configuration, tracks and reused buffers.
#[derive(Debug, Clone)]
pub struct Tracker {
    cam: Intrinsics,
    cfg: TrackingConfig,
    thresholds: Thresholds,
    tracks: Vec<Track>,
    /// `(iou, track index, region index)` candidates.
    candidates: Vec<(f64, usize, usize)>,
    /// Per region of the last pair: the index of its track.
    assigned: Vec<Option<usize>>,
    track_taken: Vec<bool>,
    next_id: u32,
}

/// Boxes' intersection over union (0 for empty boxes).
pub fn box_iou(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let iw = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let ih = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = iw * ih;
    let area = |r: &[f64; 4]| (r[2] - r[0]).max(0.0) * (r[3] - r[1]).max(0.0);
    let union = area(a) + area(b) - inter;
    if union > 0.0 && inter.is_finite() {
        inter / union
    } else {
        0.0
    }
}

impl Tracker {
    /// A tracker for frames of the camera `cam`; `thresholds` are the
    /// detector's verdict thresholds.
    pub fn new(cam: Intrinsics, cfg: TrackingConfig, thresholds: Thresholds) -> Self {
        Self {
            cam,
            cfg,
            thresholds,
            tracks: Vec::with_capacity(64),
            candidates: Vec::with_capacity(64),
            assigned: Vec::with_capacity(16),
            track_taken: Vec::with_capacity(64),
            next_id: 1,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &TrackingConfig {
        &self.cfg
    }

    /// Every track so far (ended ones too), in order of creation.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// The track of region `r` of the last pair.
    pub fn track_of(&self, r: usize) -> Option<&Track> {
        self.assigned
            .get(r)
            .copied()
            .flatten()
            .map(|i| &self.tracks[i])
    }

    /// Forgets every track (a new run).
    pub fn reset(&mut self) {
        self.tracks.clear();
        self.assigned.clear();
        self.next_id = 1;
    }

    /// Feeds the regions of the pair of `iteration` taken at `time` (s):
    /// associates them with the live tracks, starts tracks for the others,
    /// updates every track's evidence, verdict and confidence. `ious`, when
    /// not empty, holds each region's IoU against the ground truth.
    /// `grid` is the derivative grid's extent in pixels ([`grid_box`]).
    pub fn update(
        &mut self,
        iteration: u32,
        time: f64,
        regions: &[Region],
        ious: &[Option<f64>],
        grid: &[f64; 4],
    ) {
        self.candidates.clear();
        for (ti, t) in self.tracks.iter().enumerate() {
            if t.ended {
                continue;
            }
            let p = t.predicted(time);
            for (ri, r) in regions.iter().enumerate() {
                let iou = box_iou(&p, &r.bbox);
                if iou >= self.cfg.min_iou {
                    self.candidates.push((iou, ti, ri));
                }
            }
        }
        self.candidates
            .sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        self.assigned.clear();
        self.assigned.resize(regions.len(), None);
        self.track_taken.clear();
        self.track_taken.resize(self.tracks.len(), false);
        for &(_, ti, ri) in &self.candidates {
            if self.track_taken[ti] || self.assigned[ri].is_some() {
                continue;
            }
            self.track_taken[ti] = true;
            self.assigned[ri] = Some(ti);
        }
        // Tracks without a region this pair.
        for (t, &taken) in self.tracks.iter_mut().zip(&self.track_taken) {
            if t.ended || taken {
                continue;
            }
            t.missed += 1;
            t.misses += 1;
            if t.missed > self.cfg.max_missed {
                t.ended = true;
            }
            refresh(t, iteration, &self.cfg);
        }
        for (ri, r) in regions.iter().enumerate() {
            let cut = is_cut(&r.bbox, grid, self.cfg.border_px);
            let ti = match self.assigned[ri] {
                Some(ti) => ti,
                None if cut => continue,
                None => {
                    self.tracks.push(Track {
                        id: self.next_id,
                        first_iteration: iteration,
                        last_iteration: iteration,
                        bbox: r.bbox,
                        velocity_px: [0.0; 2],
                        growth: 0.0,
                        time,
                        hits: 0,
                        misses: 0,
                        missed: 0,
                        ended: false,
                        evidence: Evidence::default(),
                        verdict: MotionType::Unknown,
                        confidence: 0.0,
                        verdict_probability: 0.0,
                        existence: 0.0,
                        stable_since: iteration,
                        iou_sum: 0.0,
                        iou_n: 0,
                    });
                    self.next_id += 1;
                    self.assigned[ri] = Some(self.tracks.len() - 1);
                    self.tracks.len() - 1
                }
            };
            let iou = ious.get(ri).copied().flatten();
            let (cam, th) = (self.cam, self.thresholds);
            let t = &mut self.tracks[ti];
            absorb(t, r, cut, iou, iteration, time, &cam, th, &self.cfg);
            refresh(t, iteration, &self.cfg);
        }
    }

    /// The report of every track (`run --json`).
    pub fn reports(&self) -> Vec<TrackReport> {
        self.tracks
            .iter()
            .map(|t| {
                let p = t.evidence.posterior();
                TrackReport {
                    id: t.id,
                    first_iteration: t.first_iteration,
                    last_iteration: t.last_iteration,
                    verdict: t.verdict,
                    confidence: t.confidence,
                    mean_iou: t.mean_iou(),
                    pairs: t.hits,
                    verdict_probability: t.verdict_probability,
                    existence: t.existence,
                    divergence_difference: p.map(|p| p.mean),
                    divergence_difference_std: p.map(|p| p.std),
                    threshold: p.map(|p| p.threshold),
                    stable_since_iteration: t.stable_since,
                    ended: t.ended,
                }
            })
            .collect()
    }
}

/// Whether a region's box comes within `border` pixels of the grid's edge.
fn is_cut(b: &[f64; 4], grid: &[f64; 4], border: f64) -> bool {
    const EPS: f64 = 1e-9;
    b[0] <= grid[0] + border + EPS
        || b[1] <= grid[1] + border + EPS
        || b[2] >= grid[2] - border - EPS
        || b[3] >= grid[3] - border - EPS
}

/// The extent `[u_min, v_min, u_max, v_max]` (pixels) of the boxes of
/// samples on a `w × h` derivative grid of frames of `cam` (cell
/// `n = width − w + 1`, sample `i` at `i + n/2`).
pub fn grid_box(cam: &Intrinsics, w: usize, h: usize) -> [f64; 4] {
    let n = (cam.width + 1).saturating_sub(w) as f64;
    let off = n / 2.0;
    [
        off - 0.5,
        off - 0.5,
        w as f64 - 1.0 + off + 0.5,
        h as f64 - 1.0 + off + 0.5,
    ]
}

/// Folds region `r` into track `t`: box, IoU and, unless the region is
/// `cut` by the border, motion and evidence.
#[allow(clippy::too_many_arguments)]
fn absorb(
    t: &mut Track,
    r: &Region,
    cut: bool,
    iou: Option<f64>,
    iteration: u32,
    time: f64,
    cam: &Intrinsics,
    th: Thresholds,
    cfg: &TrackingConfig,
) {
    t.bbox = r.bbox;
    t.time = time;
    t.last_iteration = iteration;
    t.hits += 1;
    t.missed = 0;
    if let Some(i) = iou.filter(|i| i.is_finite()) {
        t.iou_sum += i;
        t.iou_n += 1;
    }
    if cut {
        return;
    }
    if let Some(a) = r.affine {
        let c = cam.to_focal(PixelPoint {
            u: r.centroid[0],
            v: r.centroid[1],
        });
        let v = [
            (a[0] + a[1] * c.x + a[2] * c.y) * cam.fx,
            (a[3] + a[4] * c.x + a[5] * c.y) * cam.fy,
        ];
        if v.iter().all(|x| x.is_finite()) {
            t.velocity_px = v;
        }
    }
    if let Some(d) = r.divergence.filter(|d| d.is_finite()) {
        t.growth = d;
    }
    if let (Some(d), Some(b)) = (r.divergence, r.background_divergence) {
        let sigma = r
            .divergence_std
            .unwrap_or(cfg.min_divergence_std)
            .max(cfg.min_divergence_std);
        let thr = (th.ratio * b.abs()).max(th.min_difference);
        t.evidence.add(d - b, sigma, thr);
    }
}

/// Recomputes a track's verdict and confidence after a hit or a miss.
fn refresh(t: &mut Track, iteration: u32, cfg: &TrackingConfig) {
    t.existence = existence(
        t.hits,
        t.misses,
        cfg.prior_existence,
        cfg.detection_probability,
        cfg.false_alarm_probability,
    );
    let (v, p) = t
        .evidence
        .posterior()
        .map_or((MotionType::Unknown, 0.0), |p| p.verdict());
    if v != t.verdict {
        t.stable_since = iteration;
    }
    t.verdict = v;
    t.verdict_probability = p;
    t.confidence = (p * t.existence).clamp(0.0, 1.0);
}

/// Per region of the last pair, the IoU of its pixels with `gt_mask`
/// (non-zero = moving object): `samples` is the detector's region index per
/// derivative sample and the grid's `w × h`
/// ([`crate::detect::Detector::region_samples`]), mapped to pixels as the detector's labels are. `None` for
/// every region when the mask has no moving pixel. `counts` is reused.
pub fn region_ious(
    cam: &Intrinsics,
    samples: (&[u32], usize, usize),
    regions: usize,
    gt_mask: &[u8],
    counts: &mut Vec<[usize; 2]>,
    out: &mut Vec<Option<f64>>,
) {
    let (index, w, h) = samples;
    out.clear();
    counts.clear();
    counts.resize(regions, [0; 2]);
    let n = cam.width + 1 - w.min(cam.width);
    if regions == 0
        || w == 0
        || h == 0
        || index.len() != w * h
        || gt_mask.len() != cam.width * cam.height
    {
        out.resize(regions, None);
        return;
    }
    // As the detector: pixel u takes sample ⌊u + 1 − n/2⌋ clamped to the grid.
    let sample_of = |p: usize, len: usize| {
        ((2 * p + 2) as isize - n as isize)
            .div_euclid(2)
            .clamp(0, len as isize - 1) as usize
    };
    let mut gt = 0usize;
    for v in 0..cam.height {
        let j = sample_of(v, h);
        for u in 0..cam.width {
            let g = gt_mask[v * cam.width + u] != 0;
            gt += g as usize;
            let id = index[j * w + sample_of(u, w)] as usize;
            if id > 0 && id <= regions {
                counts[id - 1][usize::from(!g)] += 1;
            }
        }
    }
    out.extend(counts.iter().map(|&[tp, fp]| {
        let union = gt + fp;
        (gt > 0 && union > 0).then(|| tp as f64 / union as f64)
    }));
}
