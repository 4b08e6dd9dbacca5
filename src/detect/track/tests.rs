//! The tracker on synthetic region sequences (association through a gap,
//! crossing regions, a spurious one-pair region, evidence accumulating) and
//! the per-region IoU against the detector's own labels.

use super::*;

fn cam() -> Intrinsics {
    Intrinsics::new(160, 120, 100.0, 100.0, 80.0, 60.0).unwrap()
}

const T: Thresholds = Thresholds {
    ratio: 1.0,
    min_difference: 0.05,
};

/// A region with box `bbox` moving at `vel` px/s, divergence `div` against a
/// background of `bg` (1/s), standard deviation `std`.
fn region(bbox: [f64; 4], vel: [f64; 2], div: f64, bg: f64, std: f64) -> Region {
    let k = cam();
    let centroid = [0.5 * (bbox[0] + bbox[2]), 0.5 * (bbox[1] + bbox[3])];
    let c = k.to_focal(PixelPoint {
        u: centroid[0],
        v: centroid[1],
    });
    Region {
        area_px: ((bbox[2] - bbox[0]) * (bbox[3] - bbox[1])) as usize,
        bbox,
        centroid,
        motion: MotionType::Unknown,
        divergence: Some(div),
        divergence_std: Some(std),
        background_divergence: Some(bg),
        residual_flow_px: [0.0; 2],
        affine: Some([
            vel[0] / k.fx - div * c.x,
            div,
            0.0,
            vel[1] / k.fy - div * c.y,
            0.0,
            div,
        ]),
        pixels_used: 100,
    }
}

fn moved(b: [f64; 4], du: f64, dv: f64) -> [f64; 4] {
    [b[0] + du, b[1] + dv, b[2] + du, b[3] + dv]
}

const DT: f64 = 0.25;

/// The derivative grid of a 160 × 120 camera with 4-pixel cells.
const G: [f64; 4] = [1.5, 1.5, 158.5, 118.5];

#[test]
fn a_track_survives_a_gap_of_max_missed_pairs_only() {
    let run = |max_missed: u32| {
        let cfg = TrackingConfig {
            max_missed,
            ..Default::default()
        };
        let mut tr = Tracker::new(cam(), cfg, T);
        let b0 = [20.0, 50.0, 40.0, 70.0];
        let mut ids = Vec::new();
        for k in 0..10u32 {
            // 40 px/s: 10 px per pair, half the box's width.
            let r = region(moved(b0, 10.0 * k as f64, 0.0), [40.0, 0.0], 0.1, 0.1, 0.02);
            if k == 4 || k == 5 {
                tr.update(k, k as f64 * DT, &[], &[], &G);
                continue;
            }
            tr.update(k, k as f64 * DT, std::slice::from_ref(&r), &[], &G);
            ids.push(tr.track_of(0).unwrap().id);
        }
        (ids, tr)
    };
    let (ids, tr) = run(2);
    assert!(ids.iter().all(|&i| i == 1), "{ids:?}");
    assert_eq!(tr.tracks().len(), 1);
    let t = &tr.tracks()[0];
    assert_eq!(
        (t.first_iteration, t.last_iteration, t.hits, t.misses),
        (0, 9, 8, 2)
    );
    // Ending at the first miss splits it in two.
    let (ids, tr) = run(1);
    assert_eq!(tr.tracks().len(), 2, "{ids:?}");
    assert!(tr.tracks()[0].ended && !tr.tracks()[1].ended);
}

#[test]
fn crossing_regions_keep_their_tracks() {
    let mut tr = Tracker::new(cam(), TrackingConfig::default(), T);
    assert_eq!(grid_box(&cam(), 157, 117), G);
    let (a0, b0) = ([10.0, 40.0, 30.0, 60.0], [130.0, 50.0, 150.0, 70.0]);
    let (mut ta, mut tb) = (0, 0);
    for k in 0..12u32 {
        // 48 px/s each way: 12 px per pair; the boxes overlap half their
        // height and cross at pair 5.
        let a = region(moved(a0, 12.0 * k as f64, 0.0), [48.0, 0.0], 0.1, 0.1, 0.02);
        let b = region(
            moved(b0, -12.0 * k as f64, 0.0),
            [-48.0, 0.0],
            0.1,
            0.1,
            0.02,
        );
        // Alternate the order the detector lists them in.
        let (rs, ia, ib) = if k % 2 == 0 {
            ([a, b], 0, 1)
        } else {
            ([b, a], 1, 0)
        };
        tr.update(k, k as f64 * DT, &rs, &[], &G);
        let (ida, idb) = (tr.track_of(ia).unwrap().id, tr.track_of(ib).unwrap().id);
        if k == 0 {
            (ta, tb) = (ida, idb);
        }
        assert_eq!((ida, idb), (ta, tb), "pair {k}");
    }
    assert_eq!(tr.tracks().len(), 2);
}

/// A region cut by the border continues its track without evidence, and
/// never starts one.
#[test]
fn regions_cut_by_the_border_only_continue_tracks() {
    let mut tr = Tracker::new(cam(), TrackingConfig::default(), T);
    // Leaving at the right edge; a static-scene region on the left edge.
    for k in 0..6u32 {
        let u1 = (120.0 + 10.0 * k as f64).min(158.5);
        let r = region([u1 - 20.0, 50.0, u1, 70.0], [40.0, 0.0], 0.5, 0.1, 0.02);
        let edge = region([1.5, 20.0, 12.0, 40.0], [0.0; 2], 0.5, 0.1, 0.02);
        tr.update(k, k as f64 * DT, &[r, edge], &[], &G);
        assert!(tr.track_of(1).is_none(), "pair {k}");
    }
    assert_eq!(tr.tracks().len(), 1);
    let t = &tr.tracks()[0];
    // u1 reaches the edge at pair 4: pairs 4 and 5 add no evidence.
    assert_eq!((t.hits, t.evidence.pairs()), (6, 4));
}

#[test]
fn a_spurious_one_pair_region_never_becomes_confident() {
    let mut tr = Tracker::new(cam(), TrackingConfig::default(), T);
    let real = [60.0, 40.0, 90.0, 70.0];
    let mut max_spurious = 0.0f64;
    for k in 0..10u32 {
        let mut rs = vec![region(real, [0.0; 2], 0.6, 0.1, 0.02)];
        if k == 3 {
            // A strong, precise but isolated approaching region.
            rs.push(region([5.0, 5.0, 25.0, 25.0], [0.0; 2], 2.0, 0.1, 0.001));
        }
        tr.update(k, k as f64 * DT, &rs, &[], &G);
        if let Some(t) = tr.tracks().iter().find(|t| t.id == 2) {
            max_spurious = max_spurious.max(t.confidence);
        }
    }
    let s = &tr.tracks()[1];
    assert_eq!((s.id, s.lifetime(), s.hits), (2, 1, 1));
    assert!(s.ended);
    assert!(max_spurious <= 0.25 + 1e-12, "{max_spurious}");
    let r = &tr.tracks()[0];
    assert_eq!(r.verdict, MotionType::Approaching);
    assert!(r.confidence > 0.9, "{r:?}");
}

#[test]
fn confidence_rises_with_evidence() {
    let mut tr = Tracker::new(cam(), TrackingConfig::default(), T);
    let mut prev = 0.0;
    let b = [60.0, 40.0, 90.0, 70.0];
    for k in 0..8u32 {
        // δ = 0.2 ± 0.05 against θ = 0.1, σ = 0.1 per pair.
        let d = 0.3 + if k % 2 == 0 { 0.05 } else { -0.05 };
        tr.update(
            k,
            k as f64 * DT,
            &[region(b, [0.0; 2], d, 0.1, 0.1)],
            &[],
            &G,
        );
        let t = &tr.tracks()[0];
        assert_eq!(t.verdict, MotionType::Approaching, "pair {k}");
        assert!(
            t.confidence > prev,
            "pair {k}: {} after {prev}",
            t.confidence
        );
        assert!((0.0..=1.0).contains(&t.confidence));
        prev = t.confidence;
    }
    assert!(prev > 0.9, "{prev}");
    let rep = &tr.reports()[0];
    assert_eq!(
        (rep.pairs, rep.first_iteration, rep.last_iteration),
        (8, 0, 7)
    );
    let m = rep.divergence_difference.unwrap();
    assert!((m - 0.2).abs() < 0.02, "{m}");
    assert_eq!(rep.mean_iou, None);
}

#[test]
fn box_iou_and_prediction() {
    let a = [0.0, 0.0, 10.0, 10.0];
    assert_eq!(box_iou(&a, &a), 1.0);
    assert_eq!(box_iou(&a, &[20.0, 0.0, 30.0, 10.0]), 0.0);
    assert!((box_iou(&a, &[5.0, 0.0, 15.0, 10.0]) - 1.0 / 3.0).abs() < 1e-12);
    assert_eq!(box_iou(&[0.0; 4], &[0.0; 4]), 0.0);
    let mut tr = Tracker::new(cam(), TrackingConfig::default(), T);
    tr.update(
        0,
        0.0,
        &[region(moved(a, 10.0, 10.0), [8.0, -4.0], 0.2, 0.0, 0.02)],
        &[],
        &G,
    );
    let p = tr.tracks()[0].predicted(0.5);
    // Centre (15, 15) + (4, −2); half-size 5 × 1.1.
    for (g, w) in p.iter().zip([13.5, 7.5, 24.5, 18.5]) {
        assert!((g - w).abs() < 1e-9, "{p:?}");
    }
}

/// The per-region pixel counts of [`region_ious`] partition the
/// detector's own labels (same pixel-to-sample mapping).
#[test]
fn region_ious_use_the_detectors_pixel_mapping() {
    use crate::detect::sweep::{default_scene_renderer, render_pair, PairSpec};
    use crate::detect::{DetectionConfig, Detector};
    let (scene, mut r) = default_scene_renderer().unwrap();
    let spec = PairSpec::default();
    let p = render_pair(&mut r, &scene, &spec).unwrap();
    let k = *r.intrinsics();
    let mut det = Detector::new(k, DetectionConfig::default()).unwrap();
    det.detect(
        &p.f0,
        &p.f1,
        spec.frame_interval,
        crate::camera::FocalPoint::new(0.0, 0.0),
    )
    .unwrap();
    assert!(!det.regions().is_empty());
    let samples = det.region_samples();
    let (mut counts, mut out) = (Vec::new(), Vec::new());
    let labels = det.labels().to_vec();
    region_ious(
        &k,
        samples,
        det.regions().len(),
        &labels,
        &mut counts,
        &mut out,
    );
    let flagged = labels.iter().filter(|&&l| l == 1).count();
    assert_eq!(counts.iter().map(|c| c[0]).sum::<usize>(), flagged);
    assert!(counts.iter().all(|c| c[1] == 0), "{counts:?}");
    // Against the box: the regions' IoUs sum to at least the labelling's.
    region_ious(
        &k,
        samples,
        det.regions().len(),
        &p.gt_mask,
        &mut counts,
        &mut out,
    );
    let m = crate::detect::metrics(&labels, &p.gt_mask);
    let best = out.iter().flatten().fold(0.0f64, |a, &b| a.max(b));
    assert!(best > 0.5, "{out:?} {m:?}");
    if out.len() == 1 {
        assert!((best - m.iou.unwrap()).abs() < 1e-12, "{out:?} {m:?}");
    }
}
