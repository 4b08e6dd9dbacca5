//! End-to-end tests of the detector on rendered pairs of the floor scene
//! (ground truth from the renderer's object-id buffer), bad input and timing.

use super::sweep::{default_scene_renderer, render_pair, sweep_table, PairSpec};
use super::*;
use crate::scene::Scene;
use glam::DVec3;

const CENTRE: FocalPoint = FocalPoint { x: 0.0, y: 0.0 };

fn run(spec: &PairSpec) -> (DetectionMetrics, Vec<Region>, DetectionSummary) {
    let (scene, mut r) = default_scene_renderer().unwrap();
    run_with(&scene, &mut r, spec, &DetectionConfig::default())
}

fn run_with(
    scene: &Scene,
    r: &mut crate::render::Renderer,
    spec: &PairSpec,
    cfg: &DetectionConfig,
) -> (DetectionMetrics, Vec<Region>, DetectionSummary) {
    let p = render_pair(r, scene, spec).unwrap();
    let mut det = Detector::new(*r.intrinsics(), cfg.clone()).unwrap();
    let s = det
        .detect(&p.f0, &p.f1, spec.frame_interval, CENTRE)
        .unwrap();
    let m = metrics(det.labels(), &p.gt_mask);
    println!("{s:?}\n{m:?}\n{:#?}", det.regions());
    (m, det.regions().to_vec(), s)
}

#[test]
fn lateral_box_is_segmented_and_labelled_lateral() {
    let (m, regions, s) = run(&PairSpec::default());
    assert!(matches!(s.magnitude, MagnitudeBound::Applied { .. }));
    let iou = m.iou.unwrap();
    // Issue target 0.6 (measured 0.78–0.80 on seeds 1–3).
    assert!(iou >= 0.6, "IoU {iou:.3}");
    assert!(
        m.false_positive_fraction < 0.01,
        "fp {:.4}",
        m.false_positive_fraction
    );
    assert_eq!(region_labels(&regions), vec!["lateral"]);
}

#[test]
fn box_pulled_the_other_way_is_found_by_the_magnitude_bound() {
    // Moving right, i.e. with the radial flow of its side of the image: the
    // sign test alone sees nothing, the magnitude bound does.
    let spec = PairSpec {
        box_velocity: DVec3::new(0.0, -0.03, 0.0),
        ..Default::default()
    };
    let (m, regions, _) = run(&spec);
    let iou = m.iou.unwrap();
    assert!(iou >= 0.6, "IoU {iou:.3}");
    assert_eq!(region_labels(&regions), vec!["lateral"]);
}

#[test]
fn box_moving_towards_the_camera_is_approaching() {
    let (scene, mut r) = default_scene_renderer().unwrap();
    let cam0 = crate::scene::default_camera_pose();
    let b = scene.moving_box.unwrap().start_pose.translation;
    // Along the line of sight, towards the camera, at 0.3 m/s.
    let v = (cam0.translation - b).normalize() * 0.3;
    let spec = PairSpec {
        box_velocity: v,
        ..Default::default()
    };
    let (m, regions, _) = run_with(&scene, &mut r, &spec, &DetectionConfig::default());
    assert!(m.iou.unwrap() >= 0.4, "IoU {:?}", m.iou);
    // One region: no spurious one.
    assert_eq!(region_labels(&regions), vec!["approaching"]);
}

#[test]
fn static_scene_flags_at_most_one_percent() {
    let spec = PairSpec {
        box_velocity: DVec3::ZERO,
        ..Default::default()
    };
    let (m, regions, _) = run(&spec);
    assert!(
        m.flagged_fraction <= 0.01,
        "flagged {:.4}",
        m.flagged_fraction
    );
    assert!(regions.is_empty(), "{regions:?}");
}

fn robust() -> crate::motion::EstimatorConfig {
    crate::motion::EstimatorConfig {
        method: crate::motion::Method::Robust,
        ..Default::default()
    }
}

#[test]
fn misalignment_degrades_detection_with_the_centre_assumption() {
    let rows = misalignment_sweep(
        &[0.0, 5.0, 10.0, 15.0],
        &PairSpec::default(),
        &DetectionConfig::default(),
        &robust(),
    )
    .unwrap();
    println!("{}", sweep_table(&rows));
    assert!(rows[0].centre.iou.unwrap() >= 0.6);
    // At 15° the FOE is 77 px off centre: many static pixels violate the
    // assumed radial pattern.
    assert!(
        rows[3].centre.false_positive_fraction
            > 5.0 * rows[0].centre.false_positive_fraction.max(1e-3),
        "{rows:?}"
    );
}

/// The misalignment table of docs/PERFORMANCE.md ("Detection accuracy
/// against misalignment"), pinned to the precision it prints: the centre
/// assumption's IoU and false-positive fraction (the numbers of the
/// detector before it used the estimated FOE: the centre assumption is
/// unchanged), and the estimated FOE's IoU and static-scene flagged fraction.
#[test]
fn misalignment_table_of_performance_md_holds() {
    // (tilt, IoU centre, false positives centre, IoU estimated, static flagged estimated)
    let table: [(f64, f64, f64, f64, f64); 7] = [
        (0.0, 0.794, 0.0054, 0.794, 0.0000),
        (2.5, 0.803, 0.0054, 0.800, 0.0022),
        (5.0, 0.484, 0.0375, 0.802, 0.0024),
        (7.5, 0.090, 0.3871, 0.802, 0.0023),
        (10.0, 0.075, 0.4846, 0.807, 0.0023),
        (12.5, 0.058, 0.6510, 0.806, 0.0021),
        (15.0, 0.054, 0.7044, 0.805, 0.0019),
    ];
    let tilts: Vec<f64> = table.iter().map(|r| r.0).collect();
    let rows = misalignment_sweep(
        &tilts,
        &PairSpec::default(),
        &DetectionConfig::default(),
        &robust(),
    )
    .unwrap();
    let printed = sweep_table(&rows);
    println!("{printed}");
    for (row, (tilt, iou, fp, iou_e, st_e)) in rows.iter().zip(table) {
        let got = row.centre.iou.unwrap_or(0.0);
        assert!(
            (got - iou).abs() <= 5e-4,
            "{tilt}°: IoU {got} vs {iou}\n{printed}"
        );
        let f = row.centre.false_positive_fraction;
        assert!(
            (f - fp).abs() <= 5e-5,
            "{tilt}°: false positives {f} vs {fp}\n{printed}"
        );
        let got = row.estimated.iou.unwrap_or(0.0);
        assert!(
            (got - iou_e).abs() <= 5e-4,
            "{tilt}°: IoU (estimated) {got} vs {iou_e}\n{printed}"
        );
        let f = row.estimated.static_flagged_fraction;
        assert!(
            (f - st_e).abs() <= 5e-5,
            "{tilt}°: static flagged (estimated) {f} vs {st_e}\n{printed}"
        );
    }
}

/// Issue 13 (part 3) targets, on the rendered floor pair with the robust
/// estimator's FOE (refined): IoU ≥ 0.6 at 5° of misalignment, ≥ 0.5 at
/// 10°, at most 1% of the static scene flagged at 10°; and at the same
/// tilts the centre assumption misses them (so the estimated FOE is what
/// makes the difference). Measured: IoU 0.802 / 0.807, static 0.0023.
#[test]
fn off_axis_targets_hold_with_the_estimated_foe() {
    let rows = misalignment_sweep(
        &[5.0, 10.0],
        &PairSpec::default(),
        &DetectionConfig::default(),
        &robust(),
    )
    .unwrap();
    println!("{}", sweep_table(&rows));
    let (r5, r10) = (&rows[0], &rows[1]);
    assert!(r5.estimated.iou.unwrap_or(0.0) >= 0.6, "{r5:?}");
    assert!(r10.estimated.iou.unwrap_or(0.0) >= 0.5, "{r10:?}");
    assert!(r10.estimated.static_flagged_fraction <= 0.01, "{r10:?}");
    assert!(r10.estimated.false_positive_fraction <= 0.01, "{r10:?}");
    assert_eq!(r10.estimated.labels, vec!["lateral"]);
    // The FOE the detector used is the true one within a few pixels.
    assert!(r10.estimated.foe_error_px.unwrap() < 3.0, "{r10:?}");
    // The centre assumption on the same pairs.
    assert!(r5.centre.iou.unwrap_or(0.0) < 0.6, "{r5:?}");
    assert!(r10.centre.iou.unwrap_or(0.0) < 0.5, "{r10:?}");
    assert!(r10.centre.static_flagged_fraction > 0.01, "{r10:?}");
}

/// Every estimator method's FOE works once refined, and without the
/// refinement the sign-count FOE (biased towards the centre, §4.1) drifts
/// by pixels at 15° while the refined one stays within 1.5 px.
#[test]
fn every_method_foe_is_usable_and_refinement_removes_its_bias() {
    for method in crate::motion::Method::ALL {
        let est = crate::motion::EstimatorConfig {
            method: *method,
            ..Default::default()
        };
        let rows = misalignment_sweep(
            &[15.0],
            &PairSpec::default(),
            &DetectionConfig::default(),
            &est,
        )
        .unwrap();
        let e = &rows[0].estimated;
        assert!(e.iou.unwrap_or(0.0) >= 0.6, "{}: {e:?}", method.name());
        assert!(e.foe_error_px.unwrap() < 1.5, "{}: {e:?}", method.name());
    }
    let mut raw = DetectionConfig::default();
    raw.foe.refine_iterations = 0;
    let est = crate::motion::EstimatorConfig {
        method: crate::motion::Method::Foe,
        ..Default::default()
    };
    let rows = misalignment_sweep(&[15.0], &PairSpec::default(), &raw, &est).unwrap();
    assert!(rows[0].estimated.foe_error_px.unwrap() > 5.0, "{rows:?}");
}

/// In continuous control the camera turns during the pair: its rotational
/// flow (Eq. 2) must be removed before the radial test. With the rotation
/// handed to the estimator and the detector the FOE is found (within 10
/// px; measured 6.7, where a 1 px FOE error changes the static flow by
/// ~0.01 px) and the box with it; with the rotation ignored the refinement
/// explains the rotational flow by a displaced FOE (a small rotation about
/// y looks like a lateral translation; measured 99 px off).
#[test]
fn rotation_during_the_pair_is_removed() {
    let spec = PairSpec {
        tilt_deg: 5.0,
        rotation: crate::observation::PanTilt::new(0.01, 0.03),
        ..Default::default()
    };
    let (scene, mut r) = default_scene_renderer().unwrap();
    let k = *r.intrinsics();
    let p = render_pair(&mut r, &scene, &spec).unwrap();
    let mut est = crate::motion::Estimator::new(k, robust()).unwrap();
    let mut det = Detector::new(k, DetectionConfig::default()).unwrap();
    let truth = 5f64.to_radians().tan();
    let mut run = |rot: crate::observation::PanTilt| {
        let e = est.estimate(&p.f0, &p.f1, 0.1, rot).unwrap();
        let bg = Background::from_estimate(&e, crate::motion::Method::Robust, rot, 10.0).unwrap();
        let s = det.detect_background(est.derivatives(), 0.1, &bg).unwrap();
        let m = metrics(det.labels(), &p.gt_mask);
        let err = (s.foe[0] - truth).hypot(s.foe[1]) * k.fx;
        println!("rotation {rot:?}: {m:?} FOE {:?}, {err:.1} px off", s.foe);
        (m, err)
    };
    let (with, err) = run(spec.rotation);
    assert!(with.iou.unwrap_or(0.0) >= 0.6, "{with:?}");
    assert!(with.false_positive_fraction <= 0.01, "{with:?}");
    assert!(err < 10.0, "{err}");
    let (without, err0) = run(crate::observation::PanTilt::ZERO);
    assert!(err0 > 40.0, "{err0}");
    assert!(
        without.iou.unwrap_or(0.0) < with.iou.unwrap(),
        "{without:?}"
    );
}

#[test]
fn centre_background_is_never_refined_and_a_given_foe_is() {
    let (scene, mut r) = default_scene_renderer().unwrap();
    let k = *r.intrinsics();
    let spec = PairSpec {
        tilt_deg: 10.0,
        ..Default::default()
    };
    let p = render_pair(&mut r, &scene, &spec).unwrap();
    let mut det = Detector::new(k, DetectionConfig::default()).unwrap();
    let mut est = crate::motion::Estimator::new(k, robust()).unwrap();
    est.estimate(&p.f0, &p.f1, 0.1, crate::observation::PanTilt::ZERO)
        .unwrap();
    let s = det
        .detect_background(est.derivatives(), 0.1, &Background::CENTRE)
        .unwrap();
    assert_eq!((s.foe, s.foe_refined), ([0.0, 0.0], false));
    assert_eq!(s.foe_origin, FoeOrigin::Centre);
    let s = det
        .detect_with_derivatives(est.derivatives(), 0.1, CENTRE)
        .unwrap();
    assert!(s.foe_refined, "{s:?}");
    let truth = 10f64.to_radians().tan();
    assert!((s.foe[0] - truth).abs() * k.fx < 3.0, "{s:?}");
    assert!(!s.foe_outside_image);
}

#[test]
fn bad_inputs_are_typed() {
    let k = crate::scene::default_intrinsics();
    let mut det = Detector::new(k, DetectionConfig::default()).unwrap();
    let flat = GrayImage::from_vec(k.width, k.height, vec![128.0; k.width * k.height]).unwrap();
    assert!(matches!(
        det.detect(&flat, &flat, 0.1, CENTRE),
        Err(Degeneracy::NoTexture { .. })
    ));
    assert!(det.regions().is_empty() && det.labels().iter().all(|&l| l == 0));
    let small = GrayImage::new(10, 10);
    assert!(matches!(
        det.detect(&small, &flat, 0.1, CENTRE),
        Err(Degeneracy::BadInput { .. })
    ));
    assert!(matches!(
        det.detect(&small, &small, 0.1, CENTRE),
        Err(Degeneracy::BadInput { .. })
    ));
    let mut nan = flat.clone();
    nan.data[5] = f32::NAN;
    assert!(matches!(
        det.detect(&nan, &flat, 0.1, CENTRE),
        Err(Degeneracy::BadInput { .. })
    ));
    assert!(matches!(
        det.detect(&flat, &flat, 0.0, CENTRE),
        Err(Degeneracy::BadInput { .. })
    ));
    assert!(matches!(
        det.detect(
            &flat,
            &flat,
            0.1,
            FocalPoint {
                x: f64::NAN,
                y: 0.0
            }
        ),
        Err(Degeneracy::BadInput { .. })
    ));
    assert!(Detector::new(
        k,
        DetectionConfig {
            cell: 0,
            ..Default::default()
        }
    )
    .is_err());
    // An FOE outside the image, taken as it is: works, flagged.
    let (scene, mut r) = default_scene_renderer().unwrap();
    let p = render_pair(&mut r, &scene, &PairSpec::default()).unwrap();
    let mut as_given = DetectionConfig::default();
    as_given.foe.refine_iterations = 0;
    let mut det = Detector::new(k, as_given).unwrap();
    let s = det
        .detect(&p.f0, &p.f1, 0.1, FocalPoint { x: 2.0, y: 0.0 })
        .unwrap();
    assert!(s.foe_outside_image);
    assert!(!s.foe_refined);
    for reg in det.regions() {
        assert!(reg.divergence.is_none_or(|v| v.is_finite()));
        assert!(reg.residual_flow_px.iter().all(|v| v.is_finite()));
    }
    // Derivatives that do not match the camera.
    let d = crate::motion::Derivatives {
        width: 3,
        height: 3,
        cell: 4,
        ix: vec![0.0; 9],
        iy: vec![0.0; 9],
        it: vec![0.0; 9],
    };
    assert!(matches!(
        det.detect_with_derivatives(&d, 0.1, CENTRE),
        Err(Degeneracy::BadInput { .. })
    ));
}

#[test]
fn precomputed_derivatives_give_the_same_result() {
    let (scene, mut r) = default_scene_renderer().unwrap();
    let p = render_pair(&mut r, &scene, &PairSpec::default()).unwrap();
    let k = *r.intrinsics();
    let mut det = Detector::new(k, DetectionConfig::default()).unwrap();
    det.detect(&p.f0, &p.f1, 0.1, CENTRE).unwrap();
    let labels = det.labels().to_vec();
    let mut est =
        crate::motion::Estimator::new(k, crate::motion::EstimatorConfig::default()).unwrap();
    est.estimate(&p.f0, &p.f1, 0.1, crate::observation::PanTilt::ZERO)
        .unwrap();
    let mut det2 = Detector::new(k, DetectionConfig::default()).unwrap();
    det2.detect_with_derivatives(est.derivatives(), 0.1, CENTRE)
        .unwrap();
    assert_eq!(det2.labels(), &labels[..]);
}

/// The four test cases of issue 6 on one scene.
fn case_specs(scene: &Scene) -> Vec<(&'static str, PairSpec)> {
    let cam0 = crate::scene::default_camera_pose();
    let b = scene
        .moving_box
        .map(|b| b.start_pose.translation)
        .unwrap_or(DVec3::ZERO);
    vec![
        ("lateral", PairSpec::default()),
        (
            "lateral-reverse",
            PairSpec {
                box_velocity: DVec3::new(0.0, -0.03, 0.0),
                ..Default::default()
            },
        ),
        (
            "approaching",
            PairSpec {
                box_velocity: (cam0.translation - b).normalize() * 0.3,
                ..Default::default()
            },
        ),
        (
            "static",
            PairSpec {
                box_velocity: DVec3::ZERO,
                ..Default::default()
            },
        ),
    ]
}

/// Issue 6 targets on scene seeds 1–3 (clutter layout and textures differ):
/// the box pulled either way IoU ≥ 0.6 and "lateral", the approaching box
/// IoU ≥ 0.4 and one "approaching" region, the static scene ≤ 1% flagged.
#[test]
fn targets_hold_on_three_seeds() {
    for seed in [1u64, 2, 3] {
        let scene = Scene::from_config(&crate::scene::SceneConfig {
            seed,
            ..Default::default()
        })
        .unwrap();
        let mut r =
            crate::render::Renderer::new(crate::scene::default_intrinsics(), &scene).unwrap();
        let mut det = Detector::new(*r.intrinsics(), DetectionConfig::default()).unwrap();
        for (name, spec) in case_specs(&scene) {
            let p = render_pair(&mut r, &scene, &spec).unwrap();
            let s = det
                .detect(&p.f0, &p.f1, spec.frame_interval, CENTRE)
                .unwrap();
            let m = metrics(det.labels(), &p.gt_mask);
            let labels = region_labels(det.regions());
            println!(
                "seed {seed} {name:16} IoU {:.3} fp {:.4} flagged {:.4} recall {:.2} precision {:.2} labels {labels:?} decided {}",
                m.iou.unwrap_or(f64::NAN),
                m.false_positive_fraction,
                m.flagged_fraction,
                m.recall.unwrap_or(f64::NAN),
                m.precision.unwrap_or(f64::NAN),
                s.decided_samples,
            );
            let iou = m.iou.unwrap_or(0.0);
            match name {
                "static" => {
                    assert!(m.flagged_fraction <= 0.01, "seed {seed} {name}: {m:?}");
                    assert!(labels.is_empty(), "seed {seed} {name}: {labels:?}");
                }
                "approaching" => {
                    assert!(iou >= 0.4, "seed {seed} {name}: {m:?}");
                    assert_eq!(labels, vec!["approaching"], "seed {seed} {name}");
                }
                _ => {
                    assert!(iou >= 0.6, "seed {seed} {name}: {m:?}");
                    assert!(
                        m.false_positive_fraction <= 0.01,
                        "seed {seed} {name}: {m:?}"
                    );
                    assert_eq!(labels, vec!["lateral"], "seed {seed} {name}");
                }
            }
        }
    }
}

/// The figure of docs/figures/detect-offaxis.png (10° off axis): the
/// centre assumption floods the floor with false detections, the estimated
/// FOE flags about the box alone. Also writes the figure to the temporary
/// directory (`dynservo-detect-offaxis.png`), from where it is copied to docs.
#[test]
fn offaxis_figure_shows_the_box_only_with_the_estimate() {
    let img = offaxis_figure(10.0, &DetectionConfig::default(), &robust(), 1).unwrap();
    let k = crate::scene::default_intrinsics();
    let white = |x0: usize| {
        (0..k.height)
            .flat_map(|v| (0..k.width).map(move |u| (u, v)))
            .filter(|&(u, v)| img.get(x0 + u, v) == 255.0)
            .count()
    };
    let (left, right) = (white(0), white(k.width + 4));
    println!("white pixels: centre {left}, estimated {right}");
    // The box covers ~950 pixels of 23 296.
    assert!(right > 600 && right < 1500, "{right}");
    assert!(left > 5 * right, "{left} vs {right}");
    let big = offaxis_figure(10.0, &DetectionConfig::default(), &robust(), 3).unwrap();
    assert_eq!((big.width, big.height), (3 * img.width, 3 * img.height));
    let path = std::env::temp_dir().join("dynservo-detect-offaxis.png");
    crate::motion::io::write_png_gray(&path, &big).unwrap();
}
