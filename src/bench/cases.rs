//! The benchmark cases.

use super::Case;
use crate::camera::Intrinsics;
use crate::control::Law;
use crate::image::GrayImage;
use crate::motion::synth::{affine_pair, PairOptions, Texture};
use crate::motion::{smooth, Estimator, EstimatorConfig, Method};
use crate::observation::{AffineParams, PanTilt};
use crate::render::{Frame, Renderer};
use crate::scene::{default_camera_pose, Scene, SceneConfig};

const SIZES: [(usize, usize); 3] = [(182, 128), (320, 240), (640, 480)];

fn pair(k: &Intrinsics) -> (GrayImage, GrayImage) {
    let a = AffineParams([0.5 / k.fx, 0.002, 0.001, -0.3 / k.fx, -0.001, 0.002]);
    let opt = PairOptions {
        noise_sigma: 1.0,
        noise_seed: 7,
        ..PairOptions::default()
    };
    affine_pair(k, &Texture::standard(1), &a, &opt).expect("synthetic pair")
}

fn motion_cases(out: &mut Vec<Case>) {
    for (w, h) in SIZES {
        let k = Intrinsics::from_hfov(w, h, 35f64.to_radians()).expect("camera");
        let (f0, f1) = pair(&k);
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
            let mut est = Estimator::new(k, cfg).expect("estimator");
            let (b0, b1) = (f0.clone(), f1.clone());
            out.push(Case {
                group: "motion",
                name: name.into(),
                size: Some((w, h)),
                target_ms: if (w, h) == (320, 240) { target } else { None },
                run: Box::new(move || {
                    let _ = est.estimate(&b0, &b1, 1.0, PanTilt::ZERO);
                }),
            });
        }
    }
}

fn render_cases(out: &mut Vec<Case>) {
    let scene = Scene::from_config(&SceneConfig::default()).expect("default scene");
    for ((w, h), target) in [((182, 128), 0.3), ((640, 480), 3.0)] {
        let k = Intrinsics::from_hfov(w, h, 35f64.to_radians()).expect("camera");
        let mut r = Renderer::new(k, &scene).expect("renderer");
        let mut f = Frame::new(&k);
        let pose = default_camera_pose();
        out.push(Case {
            group: "render",
            name: "default cluttered scene".into(),
            size: Some((w, h)),
            target_ms: Some(target),
            run: Box::new(move || {
                let _ = r.render(&pose, None, &mut f);
            }),
        });
    }
}

fn detection_cases(out: &mut Vec<Case>) {
    use crate::detect::sweep::{default_scene_renderer, render_pair, PairSpec};
    use crate::detect::{DetectionConfig, Detector};
    let Ok((scene, mut r)) = default_scene_renderer() else {
        return;
    };
    let spec = PairSpec::default();
    let Ok(pair) = render_pair(&mut r, &scene, &spec) else {
        return;
    };
    let k = *r.intrinsics();
    let Ok(mut est) = Estimator::new(k, EstimatorConfig::default()) else {
        return;
    };
    if est
        .estimate(&pair.f0, &pair.f1, spec.frame_interval, PanTilt::ZERO)
        .is_err()
    {
        return;
    }
    let Ok(mut det) = Detector::new(k, DetectionConfig::default()) else {
        return;
    };
    let centre = crate::camera::FocalPoint::new(0.0, 0.0);
    let dt = spec.frame_interval;
    out.push(Case {
        group: "detect",
        name: "detection from the estimator's derivatives (rendered pair, pulled box)".into(),
        size: Some((k.width, k.height)),
        target_ms: Some(0.5),
        run: Box::new(move || {
            let _ = det.detect_with_derivatives(est.derivatives(), dt, centre);
        }),
    });
}

fn robot_cases(out: &mut Vec<Case>) {
    let Ok(loaded) = crate::scenario::load("robot-vel22-discrete") else {
        return;
    };
    let sc = loaded.scenario.clone();
    let Ok(k) = sc.camera.intrinsics() else {
        return;
    };
    let Ok(law) = Law::new(&sc.law) else { return };
    let Ok(mut exp) = crate::run::robot_experiment(&loaded, k) else {
        return;
    };
    let mut rot = PanTilt::ZERO;
    let mut i = 0;
    out.push(Case {
        group: "robot",
        name: "closed-loop iteration (2 renders, estimate, law, physics)".into(),
        size: Some((k.width, k.height)),
        target_ms: Some(1.0),
        run: Box::new(move || {
            // Back to the start pose before the camera reaches the floor
            // (cheap: rebuilding the experiment would bake its textures
            // inside the timed call).
            if i % 40 == 0 && i > 0 && exp.restart_arm().is_ok() {
                rot = PanTilt::ZERO;
            }
            let _ = exp.iterate(i, &law, &mut rot, None);
            i += 1;
        }),
    });
}

fn scenario_case(out: &mut Vec<Case>, name: &'static str, target: f64) {
    let Ok(loaded) = crate::scenario::load(name) else {
        return;
    };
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
            let _ = crate::run::run_scenario(&loaded, &opts, |_| {});
        }),
    });
}

/// Every benchmark case, in table order.
pub fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    motion_cases(&mut out);
    render_cases(&mut out);
    detection_cases(&mut out);
    robot_cases(&mut out);
    scenario_case(&mut out, "paper-fig10-vel22", 1000.0);
    scenario_case(&mut out, "robot-vel22-discrete", 2000.0);
    out
}
