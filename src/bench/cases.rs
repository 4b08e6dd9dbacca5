//! The benchmark cases.

use super::Case;
use crate::camera::Intrinsics;
use crate::image::GrayImage;
use crate::motion::synth::{affine_pair, PairOptions, Texture};
use crate::motion::{smooth, Estimator, EstimatorConfig, Method};
use crate::observation::{AffineParams, PanTilt};
use crate::render::{Frame, Renderer};
use crate::scene::{default_camera_pose, Scene, SceneConfig};

const SIZES: [(usize, usize); 3] = [(182, 128), (320, 240), (640, 480)];

/// A setup step's error, naming the step.
fn setup<T, E: std::fmt::Display>(what: &str, r: Result<T, E>) -> Result<T, String> {
    r.map_err(|e| format!("{what}: {e}"))
}

/// A timed call's error, as text.
fn ok<T, E: std::fmt::Display>(r: Result<T, E>) -> Result<(), String> {
    r.map(|_| ()).map_err(|e| e.to_string())
}

fn camera(w: usize, h: usize) -> Result<Intrinsics, String> {
    setup("camera", Intrinsics::from_hfov(w, h, 35f64.to_radians()))
}

fn pair(k: &Intrinsics) -> Result<(GrayImage, GrayImage), String> {
    let a = AffineParams([0.5 / k.fx, 0.002, 0.001, -0.3 / k.fx, -0.001, 0.002]);
    let opt = PairOptions {
        noise_sigma: 1.0,
        noise_seed: 7,
        ..PairOptions::default()
    };
    setup(
        "synthetic pair",
        affine_pair(k, &Texture::standard(1), &a, &opt).ok_or("the motion is not invertible"),
    )
}

fn motion_cases(out: &mut Vec<Case>) -> Result<(), String> {
    for (w, h) in SIZES {
        let k = camera(w, h)?;
        let (f0, f1) = pair(&k)?;
        let (a0, a1) = (f0.clone(), f1.clone());
        let mut sm = smooth::Smoother::new();
        let (mut s0, mut s1) = (GrayImage::default(), GrayImage::default());
        out.push(Case {
            group: "motion",
            name: "smoothing (both frames)".into(),
            size: Some((w, h)),
            target_ms: None,
            run: Box::new(move || {
                sm.smooth(&a0, &mut s0);
                sm.smooth(&a1, &mut s1);
                Ok(())
            }),
        });
        for (method, name, target) in [
            (Method::Foe, "estimator: smoothing+derivatives+FOE", None),
            (
                Method::Affine,
                "estimator: smoothing+derivatives+FOE+plain affine",
                Some(0.5),
            ),
            (
                Method::Robust,
                "estimator: robust multiresolution",
                Some(3.0),
            ),
        ] {
            let cfg = EstimatorConfig {
                method,
                ..EstimatorConfig::default()
            };
            let mut est = setup("estimator", Estimator::new(k, cfg))?;
            let (b0, b1) = (f0.clone(), f1.clone());
            out.push(Case {
                group: "motion",
                name: name.into(),
                size: Some((w, h)),
                target_ms: if (w, h) == (320, 240) { target } else { None },
                run: Box::new(move || ok(est.estimate(&b0, &b1, 1.0, PanTilt::ZERO))),
            });
        }
    }
    Ok(())
}

/// The robust estimator on a real-photograph pair (issue 13: ≤ 0.7 ms at
/// 182 × 128, ≤ 1.5 ms at 320 × 240): `camera` with its FOE outside the
/// image at (−0.3, −0.7), from `crate::motion::photo`.
fn photo_cases(out: &mut Vec<Case>) -> Result<(), String> {
    use crate::motion::photo::{motion_specs, photo, photo_pair, test_camera};
    let src = setup("photograph", photo("camera"))?;
    for ((w, h), target) in [((182, 128), 0.7), ((320, 240), 1.5)] {
        let k = setup("camera", test_camera(w, h))?;
        let spec = motion_specs(k.fx)
            .into_iter()
            .find(|s| s.name == "foe(-0.3,-0.7)")
            .ok_or("no foe(-0.3,-0.7) motion")?;
        let p = setup("photo pair", photo_pair("camera", &src, &spec, &k))?;
        let cfg = EstimatorConfig {
            method: Method::Robust,
            ..EstimatorConfig::default()
        };
        let mut est = setup("estimator", Estimator::new(k, cfg))?;
        out.push(Case {
            group: "motion",
            name: "robust multiresolution, photograph (camera, FOE (−0.3, −0.7))".into(),
            size: Some((w, h)),
            target_ms: Some(target),
            run: Box::new(move || ok(est.estimate(&p.f0, &p.f1, 1.0, PanTilt::ZERO))),
        });
    }
    Ok(())
}

fn render_cases(out: &mut Vec<Case>) -> Result<(), String> {
    let scene = setup("default scene", Scene::from_config(&SceneConfig::default()))?;
    for ((w, h), target) in [((182, 128), 0.3), ((640, 480), 3.0)] {
        let k = camera(w, h)?;
        let mut r = setup("renderer", Renderer::new(k, &scene))?;
        let mut f = Frame::new(&k);
        let pose = default_camera_pose();
        out.push(Case {
            group: "render",
            name: "default cluttered scene".into(),
            size: Some((w, h)),
            target_ms: Some(target),
            run: Box::new(move || ok(r.render(&pose, None, &mut f))),
        });
    }
    Ok(())
}

/// Detection on the rendered pair, from the estimator's derivatives: the
/// aligned pair with the FOE assumed at the centre (the row of earlier
/// versions), and the pair 10° off axis against the FOE the estimator
/// found, refined (issue 13, part 3: the default).
fn detection_cases(out: &mut Vec<Case>) -> Result<(), String> {
    use crate::detect::sweep::{default_scene_renderer, render_pair, PairSpec};
    use crate::detect::{Background, DetectionConfig, Detector};
    let (scene, mut r) = setup("detection scene", default_scene_renderer())?;
    let k = *r.intrinsics();
    for (tilt, name) in [
        (
            0.0,
            "detection from the estimator's derivatives (rendered pair, pulled box)",
        ),
        (
            10.0,
            "detection against the estimated FOE, refined (10° off axis, pulled box)",
        ),
    ] {
        let spec = PairSpec {
            tilt_deg: tilt,
            ..Default::default()
        };
        let pair = setup("detection pair", render_pair(&mut r, &scene, &spec))?;
        let cfg = EstimatorConfig::default();
        let mut est = setup("estimator", Estimator::new(k, cfg.clone()))?;
        let e = setup(
            "estimate of the detection pair",
            est.estimate(&pair.f0, &pair.f1, spec.frame_interval, PanTilt::ZERO),
        )?;
        let dc = DetectionConfig::default();
        let bg = if tilt == 0.0 {
            Background::CENTRE
        } else {
            setup(
                "background of the detection pair",
                Background::from_estimate(&e, cfg.method, PanTilt::ZERO, dc.foe.max_distance),
            )?
        };
        let mut det = setup("detector", Detector::new(k, dc))?;
        let dt = spec.frame_interval;
        out.push(Case {
            group: "detect",
            name: name.into(),
            size: Some((k.width, k.height)),
            target_ms: Some(0.5),
            run: Box::new(move || ok(det.detect_background(est.derivatives(), dt, &bg))),
        });
    }
    // The tracker's update on that pair's regions (one live track, fed the
    // same regions pair after pair, plus a spurious small region).
    let spec = PairSpec::default();
    let pair = setup("detection pair", render_pair(&mut r, &scene, &spec))?;
    let dt = spec.frame_interval;
    let centre = crate::camera::FocalPoint::new(0.0, 0.0);
    let mut det = setup("detector", Detector::new(k, DetectionConfig::default()))?;
    setup(
        "detection of the pair",
        det.detect(&pair.f0, &pair.f1, dt, centre),
    )?;
    let mut regions = det.regions().to_vec();
    if let Some(r) = regions.first() {
        let mut spur = r.clone();
        spur.bbox = [10.0, 10.0, 18.0, 18.0];
        regions.push(spur);
    }
    let ious = vec![Some(0.8); regions.len()];
    let cfg = DetectionConfig::default();
    let th = crate::detect::track::Thresholds {
        ratio: cfg.verdict.divergence_ratio,
        min_difference: cfg.verdict.min_divergence_difference,
    };
    let mut tracker = crate::detect::Tracker::new(k, cfg.tracking, th);
    let (_, gw, gh) = det.region_samples();
    let grid = crate::detect::track::grid_box(&k, gw, gh);
    let mut it = 0u32;
    out.push(Case {
        group: "detect",
        name: format!("tracker update ({} regions, steady state)", regions.len()),
        size: Some((k.width, k.height)),
        target_ms: None,
        run: Box::new(move || {
            if it.is_multiple_of(1024) {
                tracker.reset();
            }
            tracker.update(it, it as f64 * 0.25, &regions, &ious, &grid);
            it = it.wrapping_add(1);
            Ok(())
        }),
    });
    Ok(())
}

/// The UR5 of the URDF corpus (`tests/fixtures/robots/corpus/ur5.urdf`:
/// six revolute joints with the published UR5 kinematics, primitive
/// geometry), embedded so that the bench runs from any directory.
const UR5_URDF: &str = include_str!("../../tests/fixtures/robots/corpus/ur5.urdf");

/// The starter scenario `dynservo robot` writes for that UR5 (`urdf`
/// relative to the folder the bench writes both files into): Eq. 22,
/// affine estimator, discrete control, 182×128, the camera 1.2 m above the
/// floor looking 70° down, the arm on a 0.5 m pedestal.
const UR5_SCENARIO: &str = r#"[scenario]
name = "robot-ur5-vel22-discrete"
description = "Robot (§6.2.2) on the 6-joint arm `ur5` standing on a 0.5 m pedestal (bench)."
world = "robot"
seed = 1

[law]
name = "vel22"
lambda = 1.0

[control]
mode = "discrete"
iterations = 80
converged_deg = 0.5
converged_iterations = 5
stop_when_converged = true

[camera]
width = 182
height = 128
fov_deg = 35.0

[robot]
urdf = "ur5.urdf"
camera_link = "camera"
base_xyz = [0.0, 0.0, 0.5]
drive = "motor"

[robot.start]
camera_position = [-0.3, 0.0, 1.2]
look_down_deg = 70.0
heading_deg = 180.0
roll_deg = 0.0

[robot_loop]
speed = 0.05
offset_deg = [20.0, 20.0]
frame_interval = 0.1
control_period = 0.1

[estimator]
method = "affine"

[scene.moving_box]
enabled = false
"#;

/// Writes [`UR5_URDF`] and [`UR5_SCENARIO`] into a folder of this process
/// under the temporary directory; returns the scenario's path.
fn ur5_scenario() -> Result<String, String> {
    let dir = std::env::temp_dir().join(format!("dynservo-bench-ur5-{}", std::process::id()));
    setup("UR5 folder", std::fs::create_dir_all(&dir))?;
    setup("UR5 URDF", std::fs::write(dir.join("ur5.urdf"), UR5_URDF))?;
    let path = dir.join("robot-ur5-vel22-discrete.toml");
    setup("UR5 scenario", std::fs::write(&path, UR5_SCENARIO))?;
    path.to_str()
        .map(str::to_string)
        .ok_or_else(|| "UR5 scenario: the temporary path is not UTF-8".to_string())
}

/// One closed-loop iteration of a robot scenario: the AFMA6 (target 1 ms),
/// a six-joint articulated arm (the corpus UR5, [`UR5_SCENARIO`]) and the
/// seven-joint Panda (target: at most 1.5× the AFMA6 row of the same run,
/// issue 11; compared in docs/PERFORMANCE.md).
/// The AFMA6 also at 320×240, the image size of ViSP's dense
/// visual-servoing example (issue 12).
fn robot_cases(out: &mut Vec<Case>) -> Result<(), String> {
    let ur5 = ur5_scenario()?;
    for (scenario, label, target, size) in [
        ("robot-vel22-discrete", "AFMA6", Some(1.0), None),
        (ur5.as_str(), "UR5 (6-joint articulated)", None, None),
        ("robot-vel22-discrete", "AFMA6", None, Some((320, 240))),
        ("robot-panda-vel22-discrete", "Panda", None, None),
    ] {
        let mut loaded = setup("scenario", crate::scenario::load(scenario))?;
        if let Some((w, h)) = size {
            loaded.scenario.camera.width = w;
            loaded.scenario.camera.height = h;
        }
        let (v, world) = setup("scenario", crate::run::prepare(loaded))?;
        let crate::run::BuiltWorld::Robot(mut exp) = world else {
            return Err(format!("{scenario} is not a robot scenario"));
        };
        let k = v.camera();
        let mut lp = crate::servo::ControlLoop::new(v.law(), &v.scenario().control);
        let mut i = 0;
        out.push(Case {
            group: "robot",
            name: format!("{label} closed-loop iteration (2 renders, estimate, law, physics)"),
            size: Some((k.width, k.height)),
            target_ms: target,
            run: Box::new(move || {
                // Back to the start pose every 40 ticks, before the camera
                // reaches the floor or the arm the end of its reach (cheap:
                // rebuilding the experiment would bake its textures inside
                // the timed call).
                if i % 40 == 0 && i > 0 {
                    ok(exp.restart_arm())?;
                    lp.restart();
                }
                i += 1;
                ok(lp.tick(exp.as_mut(), &mut ()))
            }),
        });
    }
    Ok(())
}

/// One 0.1 s control period of the arm alone (12 physics steps at 120 Hz,
/// the commanded twist alternating in sign so that the arm stays put), for
/// the AFMA6 (both drives) and the Panda (motor drive).
fn physics_cases(out: &mut Vec<Case>) -> Result<(), String> {
    for (scenario, label, drives) in [
        (
            "robot-vel22-discrete",
            "AFMA6",
            &[crate::robot::Drive::Motor, crate::robot::Drive::Kinematic][..],
        ),
        (
            "robot-panda-vel22-discrete",
            "Panda",
            &[crate::robot::Drive::Motor][..],
        ),
    ] {
        let loaded = setup("scenario", crate::scenario::load(scenario))?;
        let sc = loaded.scenario.clone();
        for &drive in drives {
            let cfg = crate::robot::RobotConfig {
                drive,
                ..sc.robot.clone()
            };
            let mut w = setup(
                "robot",
                crate::robot::RobotWorld::new(&cfg, &loaded.base_dir),
            )?;
            let mut sign = 1.0;
            out.push(Case {
                group: "robot",
                name: format!(
                    "{label} {drive:?} drive: one 0.1 s control period (12 physics steps)"
                ),
                size: None,
                target_ms: None,
                run: Box::new(move || {
                    sign = -sign;
                    let twist = crate::robot::CameraTwist {
                        linear_world: [0.02 * sign, 0.01 * sign, -0.02 * sign],
                        angular_camera: [0.01 * sign, -0.01 * sign, 0.0],
                    };
                    ok(w.step(twist, 0.1))
                }),
            });
        }
    }
    Ok(())
}

fn scenario_case(out: &mut Vec<Case>, name: &'static str, target: f64) -> Result<(), String> {
    let loaded = setup("scenario", crate::scenario::load(name))?;
    let dir = std::env::temp_dir().join(format!("dynservo-bench-{}", std::process::id()));
    out.push(Case {
        group: "scenario",
        name: format!("{name} (whole run, recording included)"),
        size: None,
        target_ms: Some(target),
        run: Box::new(move || {
            let opts = crate::run::RunOptions {
                out: Some(dir.join(format!("{name}.rrd"))),
                ..Default::default()
            };
            ok(crate::run::run_scenario(&loaded, &opts, |_| {}))
        }),
    });
    Ok(())
}

/// The cases of the sweep rows: `robot-vel22-discrete` from random starts
/// 20–35° off, 70 iterations each, one experiment reused per worker.
#[cfg(feature = "study")]
pub const SWEEP_RUNS: u32 = 24;

/// A sweep of [`SWEEP_RUNS`] robot runs on 1 and on 2 worker threads (the
/// issue 12 target: ≥ 20 runs/s, i.e. ≤ 1200 ms, with 2; speed-up ≥ 1.8).
#[cfg(feature = "study")]
fn sweep_cases(out: &mut Vec<Case>) -> Result<(), String> {
    let text = format!(
        r#"[sweep]
name = "bench-robot"
base = "robot-vel22-discrete"
samples = {SWEEP_RUNS}
set = {{ "control.iterations" = 70, "control.stop_when_converged" = false }}
[[random]]
field = "robot_loop.offset_deg"
misalignment_deg = [20.0, 35.0]
"#
    );
    let file = setup("sweep", crate::study::file::parse_sweep(&text, "bench"))?;
    let plan = std::sync::Arc::new(setup(
        "sweep",
        crate::study::Plan::new(crate::study::LoadedSweep {
            file,
            source: "bench".into(),
            base_dir: std::env::temp_dir(),
            text,
        }),
    )?);
    for jobs in [1usize, 2] {
        let plan = plan.clone();
        out.push(Case {
            group: "sweep",
            name: format!("{SWEEP_RUNS} robot-vel22-discrete runs (70 iterations), {jobs} job(s)"),
            size: Some((182, 128)),
            target_ms: (jobs == 2).then_some(SWEEP_RUNS as f64 / 20.0 * 1e3),
            run: Box::new(move || {
                let rows = crate::study::runner::run_in_memory(&plan, jobs);
                match rows.iter().find_map(|r| r.error.clone()) {
                    Some(e) => Err(e),
                    None => Ok(()),
                }
            }),
        });
    }
    Ok(())
}

/// The temporal filter of issue 13 (src/filter): one prediction over a
/// command period and one measurement update, the affine filter (7
/// states: a1…a6 without the rotation and the rotation gain) and the FOE
/// filter; the measurement alternates between two values so that the
/// state keeps moving.
fn filter_cases(out: &mut Vec<Case>) -> Result<(), String> {
    use crate::camera::FocalPoint;
    use crate::filter::{AffineFilter, FilterConfig, FoeFilter};
    use crate::observation::FoeObservation;
    let cfg = FilterConfig {
        enabled: true,
        ..FilterConfig::default()
    };
    let mut f = AffineFilter::new(&cfg);
    let cov = nalgebra::Matrix6::<f64>::identity() * 1e-9;
    let w = PanTilt::new(0.02, -0.01);
    let a = [
        AffineParams([0.0101, 0.034, 0.001, -0.0198, 0.0007, 0.043]),
        AffineParams([0.0099, 0.035, 0.0012, -0.0202, 0.0008, 0.042]),
    ];
    let mut k = 0usize;
    out.push(Case {
        group: "filter",
        name: "affine Kalman filter: predict + update".into(),
        size: None,
        target_ms: None,
        run: Box::new(move || {
            f.predict(w, 0.3);
            k += 1;
            std::hint::black_box(f.update(&a[k % 2], w, &cov));
            Ok(())
        }),
    });
    let mut g = FoeFilter::new(&cfg);
    let m = [0.05, 0.051].map(|x| FoeObservation {
        foe: FocalPoint::new(x, -0.02),
        outside: false,
    });
    let mut j = 0usize;
    out.push(Case {
        group: "filter",
        name: "FOE Kalman filter: predict + update".into(),
        size: None,
        target_ms: None,
        run: Box::new(move || {
            g.predict(w, 0.3);
            j += 1;
            std::hint::black_box(g.update(&m[j % 2]));
            Ok(())
        }),
    });
    Ok(())
}

/// Every benchmark case, in table order; the first setup step that fails.
pub fn cases() -> Result<Vec<Case>, String> {
    let mut out = Vec::new();
    motion_cases(&mut out)?;
    filter_cases(&mut out)?;
    photo_cases(&mut out)?;
    render_cases(&mut out)?;
    detection_cases(&mut out)?;
    robot_cases(&mut out)?;
    physics_cases(&mut out)?;
    scenario_case(&mut out, "paper-fig10-vel22", 1000.0)?;
    scenario_case(&mut out, "robot-vel22-discrete", 2000.0)?;
    #[cfg(feature = "study")]
    sweep_cases(&mut out)?;
    Ok(out)
}
