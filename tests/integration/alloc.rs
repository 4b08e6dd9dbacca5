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
    static TRACE: Cell<bool> = const { Cell::new(false) };
    static SITES: std::cell::RefCell<Sites> = const { std::cell::RefCell::new(Sites::new()) };
}

/// Where traced allocations were made.
struct Sites {
    /// Inside rapier or parry (the physics step).
    physics: usize,
    /// Elsewhere, with the first few backtraces.
    other: Vec<String>,
    /// Backtraces that named no function of ours or of the physics crates.
    unnamed: usize,
}

impl Sites {
    const fn new() -> Self {
        Self {
            physics: 0,
            other: Vec::new(),
            unnamed: 0,
        }
    }
}

/// Records the current allocation's site (counting is off meanwhile: the
/// backtrace allocates).
fn classify() {
    ON.with(|o| o.set(false));
    let bt = std::backtrace::Backtrace::force_capture().to_string();
    SITES.with(|s| {
        let mut s = s.borrow_mut();
        if bt.contains("rapier3d::") || bt.contains("parry3d::") {
            s.physics += 1;
        } else {
            if !bt.contains("dynservo::") {
                s.unnamed += 1;
            }
            if s.other.len() < 3 {
                s.other.push(bt);
            } else {
                s.other.push(String::new());
            }
        }
    });
    ON.with(|o| o.set(true));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ON.with(|o| o.get()) {
            COUNT.with(|c| c.set(c.get() + 1));
            if TRACE.with(|t| t.get()) {
                classify();
            }
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if ON.with(|o| o.get()) {
            COUNT.with(|c| c.set(c.get() + 1));
            if TRACE.with(|t| t.get()) {
                classify();
            }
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
/// (its island, contact and solver bookkeeping, and a temporary in the
/// multibody's Coriolis term once a joint moves faster than 10⁻³/dt). Every
/// allocation of steady-state iterations is traced to its call stack: all
/// of them must be inside rapier or parry.
#[test]
fn robot_iteration_allocates_only_in_the_physics_step() {
    let loaded = dynservo::scenario::load("robot-detect-moving-box").unwrap();
    let sc = &loaded.scenario;
    let law = dynservo::control::Law::new(&sc.law).unwrap();
    let mut exp = dynservo::run::robot_experiment(&loaded).unwrap();
    let mut lp = dynservo::servo::ControlLoop::new(&law, &sc.control);
    for _ in 0..5 {
        lp.tick(&mut exp, &mut ()).unwrap();
    }
    TRACE.with(|t| t.set(true));
    let total = allocations(|| {
        for _ in 5..8 {
            lp.tick(&mut exp, &mut ()).unwrap();
        }
    });
    TRACE.with(|t| t.set(false));
    let s = SITES.with(|s| std::mem::replace(&mut *s.borrow_mut(), Sites::new()));
    eprintln!(
        "allocations in 3 robot iterations: {total}, in the physics step {}",
        s.physics
    );
    assert_eq!(s.physics + s.other.len(), total);
    assert!(
        s.physics > 0,
        "rapier no longer allocates: tighten this test to zero allocations"
    );
    assert!(
        s.unnamed == 0,
        "{} backtraces named no function (symbols stripped?): the test cannot attribute them",
        s.unnamed
    );
    assert!(
        s.other.is_empty(),
        "{} allocations outside the physics step, first at:\n{}",
        s.other.len(),
        s.other[0]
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
