//! Steady-state loops do not allocate per frame: a counting global
//! allocator around the estimator, the renderer, the detector and the robot
//! loop's iteration.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Counts allocations made by the current thread while enabled.
pub struct Counting;

thread_local! {
    static ON: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ON.with(|o| o.get()) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if ON.with(|o| o.get()) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on this thread.
fn allocations(f: impl FnOnce()) -> usize {
    COUNT.with(|c| c.set(0));
    ON.with(|o| o.set(true));
    f();
    ON.with(|o| o.set(false));
    COUNT.with(|c| c.get())
}

/// The robot loop's own work does not allocate; rapier's physics step does
/// (its island, contact and solver bookkeeping). The iteration's
/// allocations are pinned to what the physics steps alone make.
#[test]
fn robot_iteration_allocates_only_in_the_physics_step() {
    let loaded = dynservo::scenario::load("robot-detect-moving-box").unwrap();
    let sc = &loaded.scenario;
    let k = sc.camera.intrinsics().unwrap();
    let law = dynservo::control::Law::new(&sc.law).unwrap();
    let mut exp = dynservo::run::robot_experiment(&loaded, k).unwrap();
    let mut rot = dynservo::observation::PanTilt::ZERO;
    for i in 0..5 {
        exp.iterate(i, &law, &mut rot, None).unwrap();
    }
    let per_iteration = allocations(|| {
        for i in 5..10 {
            exp.iterate(i, &law, &mut rot, None).unwrap();
        }
    }) / 5;
    // The same physics alone: the arm with the same scene props, stepped for
    // the same simulated time per iteration (settle + pair + command).
    let mut arm = dynservo::robot::RobotWorld::new(&sc.robot, &loaded.base_dir).unwrap();
    let b = exp.scene().moving_box.unwrap();
    arm.add_pulled_box(
        b.half_extents.to_array(),
        b.start_pose,
        b.mass,
        b.friction,
        b.anchor_start.to_array(),
        b.anchor_velocity.to_array(),
        b.cord_length,
    )
    .unwrap();
    let rl = &sc.robot_loop;
    let period = rl.settle_time + rl.frame_interval + rl.control_period;
    let twist = dynservo::robot::CameraTwist {
        linear_world: [0.02, 0.0, -0.01],
        angular_camera: [0.01, 0.01, 0.0],
    };
    arm.step(twist, period).unwrap();
    let physics = allocations(|| {
        arm.step(twist, period).unwrap();
    });
    eprintln!("allocations per robot iteration {per_iteration}, physics alone {physics}");
    assert!(
        physics > 0,
        "rapier no longer allocates: tighten this test to zero"
    );
    assert!(
        per_iteration <= physics + physics / 5 + 10,
        "the loop allocates beyond the physics: {per_iteration} vs {physics}"
    );
}

#[test]
fn render_estimate_detect_do_not_allocate_in_steady_state() {
    use dynservo::detect::{DetectionConfig, Detector};
    use dynservo::motion::{Estimator, EstimatorConfig, Method};
    use dynservo::render::{Frame, Renderer};
    use dynservo::scene::{default_camera_pose, default_intrinsics, Scene, SceneConfig};
    let scene = Scene::from_config(&SceneConfig::default()).unwrap();
    let k = default_intrinsics();
    let mut r = Renderer::new(k, &scene).unwrap();
    let (mut f0, mut f1) = (Frame::new(&k), Frame::new(&k));
    let p0 = default_camera_pose();
    let mut p1 = p0;
    p1.translation += p0.optical_axis() * 0.01;
    let mut ests: Vec<Estimator> = [Method::Foe, Method::Affine, Method::Robust]
        .into_iter()
        .map(|method| {
            Estimator::new(
                k,
                EstimatorConfig {
                    method,
                    ..Default::default()
                },
            )
            .unwrap()
        })
        .collect();
    let mut det = Detector::new(k, DetectionConfig::default()).unwrap();
    let zero = dynservo::observation::PanTilt::ZERO;
    let centre = dynservo::camera::FocalPoint::new(0.0, 0.0);
    let mut work = |f0: &mut Frame, f1: &mut Frame| {
        r.render(&p0, None, f0).unwrap();
        r.render(&p1, None, f1).unwrap();
        for e in ests.iter_mut() {
            e.estimate(&f0.gray, &f1.gray, 0.1, zero).unwrap();
        }
        det.detect_with_derivatives(ests[1].derivatives(), 0.1, centre)
            .unwrap();
    };
    for _ in 0..3 {
        work(&mut f0, &mut f1);
    }
    let n = allocations(|| {
        for _ in 0..3 {
            work(&mut f0, &mut f1);
        }
    });
    assert_eq!(
        n, 0,
        "{n} allocations in 3 steady-state render/estimate/detect rounds"
    );
}
