//! The work one run may ask for: the bounds on every time step and the
//! budget of a run's worst case, checked at validation ([`check`], called
//! last by [`super::validate`]).
//!
//! Each field has its own range (checked by its section's `validate`), but
//! ranges alone do not bound a run: `robot.physics_dt = 1e-4` is a sensible
//! step and `control.iterations = 100000` a sensible count, yet together
//! with the default timing they ask for 2·10⁸ physics steps. The budget
//! bounds the products, computed from the run's worst case (every
//! iteration run, `stop_when_converged` never firing, the discrete
//! settle before every pair):
//!
//! | budget | bound | what it costs at the bound (one core of the project's VM) |
//! |---|---:|---|
//! | physics steps per run (settle + every iteration's sub-steps) | 5·10⁷ | 10–20 µs a step on the AFMA6: 8–17 min |
//! | rendered frames per run (two per iteration) | 10⁶ | (not reached while `control.iterations` ≤ 10⁵: 2·10⁵ frames) |
//! | rendered pixels per run (frames × width × height) | 2.5·10¹⁰ | 20 ns a pixel for the whole loop at 182×128, 50 ns for the largest frames (measured at 8192×8192, recording included): 8–20 min |
//! | robust-estimator pixel passes per run | 10¹¹ | 6.6 ns a pixel and pass (docs/PERFORMANCE.md's robust row): 11 min |
//! | kinematic sub-steps per run (iterations × `substeps`) | 10⁹ | 31 ns a sub-step: 30 s |
//!
//! The built-in scenarios (and the 1200 cases of the built-in sweeps) use
//! at most 3·10³ physics steps, 200 frames, 4.7·10⁶ pixels, 1.4·10⁷ pixel
//! passes and 1.5·10⁵ sub-steps per run: the bounds leave 5·10³ times that
//! or more for research runs (10⁵ iterations at the default timing, or 10⁴
//! iterations at `physics_dt = 1e-4`).
//!
//! A refused scenario names one field that drives the exceeded product (the
//! first of them that the file writes, so that the error points at a line)
//! and gives the numbers behind it.

use super::{Scenario, WorldKind};
use crate::error::FieldError;
use crate::motion::{Method, RobustEstimator};
use crate::robot::Drive;
use crate::servo::ControlMode;

/// Smallest accepted time step and non-zero period of the robot world, s
/// (10 kHz): `robot.physics_dt`, `robot_loop.frame_interval`, and
/// `robot_loop.control_period` and `robot_loop.settle_time` unless 0.
pub const MIN_TIME_STEP: f64 = 1e-4;

/// Longest accepted period of the robot loop, s (`frame_interval`,
/// `control_period`, `settle_time` of `[robot_loop]`): what one call of
/// [`crate::robot::RobotWorld::step`] accepts.
pub const MAX_PERIOD: f64 = 60.0;

/// Most physics steps one run may take (the arm's settle plus every
/// iteration's sub-steps).
pub const MAX_PHYSICS_STEPS: f64 = 5e7;

/// Most frames one run may render (two per iteration in the robot world).
pub const MAX_FRAMES: f64 = 1e6;

/// Most pixels one run may render (frames × width × height): 10⁶ frames of
/// about the report's 182×128.
pub const MAX_RENDERED_PIXELS: f64 = 2.5e10;

/// Most pixel passes of the robust estimator in one run (pixels of every
/// pyramid level × warping × IRLS iterations, summed over the pairs).
pub const MAX_ROBUST_PIXEL_PASSES: f64 = 1e11;

/// Most sub-steps of Eq. 14 one kinematic run may take (iterations ×
/// `kinematic.substeps`).
pub const MAX_KINEMATIC_SUBSTEPS: f64 = 1e9;

/// The worst-case work of one run (counts as `f64`: the products of
/// unchecked fields do not overflow).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Work {
    /// Iterations of the control loop (`control.iterations`).
    pub iterations: f64,
    /// Physics steps of the arm's settle before the run (motor drive).
    pub settle_steps: f64,
    /// Physics steps of one iteration: discrete settle, image pair, command.
    pub steps_per_iteration: f64,
    /// Physics steps of the whole run.
    pub physics_steps: f64,
    /// Frames rendered.
    pub frames: f64,
    /// Pixels rendered.
    pub rendered_pixels: f64,
    /// Pixel passes of the robust estimator over one image pair (0 unless
    /// `estimator.method = "robust"`).
    pub robust_passes_per_pair: f64,
    /// Pixel passes of the robust estimator over the run.
    pub robust_pixel_passes: f64,
    /// Sub-steps of Eq. 14 (kinematic world).
    pub kinematic_substeps: f64,
}

/// Physics sub-steps [`crate::robot::RobotWorld::step`] takes for
/// `duration` seconds at step `dt` (NaN stays NaN, and is refused).
fn steps_of(duration: f64, dt: f64) -> f64 {
    let n = ((duration / dt) - 1e-9).ceil();
    if n < 1.0 {
        1.0
    } else {
        n
    }
}

/// Pixel passes of the robust estimator over one pair of `w × h` images:
/// every usable pyramid level's pixels times its warping iterations times
/// the IRLS iterations.
fn robust_passes(sc: &Scenario) -> f64 {
    let (w, h) = (sc.camera.width, sc.camera.height);
    let r = &sc.estimator.robust;
    let levels = RobustEstimator::usable_levels(w, h, r);
    (0..levels)
        .map(|l| {
            let iters = if l == 0 {
                r.finest_iterations
            } else {
                r.iterations
            };
            let px = ((w >> l) * (h >> l)) as f64;
            px * iters as f64 * r.irls_iterations as f64
        })
        .sum()
}

/// The worst-case work of a run of `sc`: every iteration run, and in
/// discrete control the rotation withdrawn before every pair.
pub fn work(sc: &Scenario) -> Work {
    let iterations = sc.control.iterations as f64;
    match sc.scenario.world {
        WorldKind::Kinematic => Work {
            iterations,
            kinematic_substeps: iterations * sc.kinematic.substeps as f64,
            ..Work::default()
        },
        WorldKind::Robot => {
            let dt = sc.robot.physics_dt;
            let lp = &sc.robot_loop;
            let settle_steps = if sc.robot.drive == Drive::Motor {
                let n = (sc.robot.settle_time / dt).round();
                if n < 0.0 {
                    0.0
                } else {
                    n
                }
            } else {
                0.0
            };
            let mut per = steps_of(lp.frame_interval, dt);
            if sc.control.mode == ControlMode::Discrete && lp.settle_time > 0.0 {
                per += steps_of(lp.settle_time, dt);
            }
            if lp.control_period > 0.0 {
                per += steps_of(lp.control_period, dt);
            }
            let frames = 2.0 * iterations;
            let pixels = (sc.camera.width * sc.camera.height) as f64;
            let robust_passes_per_pair = if sc.estimator.method == Method::Robust {
                robust_passes(sc)
            } else {
                0.0
            };
            Work {
                iterations,
                settle_steps,
                steps_per_iteration: per,
                physics_steps: settle_steps + iterations * per,
                frames,
                rendered_pixels: frames * pixels,
                robust_passes_per_pair,
                robust_pixel_passes: iterations * robust_passes_per_pair,
                kinematic_substeps: 0.0,
            }
        }
    }
}

/// A count for a message: exact below 10⁶, else in scientific notation.
fn count(x: f64) -> String {
    if x < 1e6 {
        format!("{x:.0}")
    } else {
        format!("{x:.2e}")
    }
}

/// Whether the TOML `text` writes the field at dotted `path`.
fn written(text: &toml::Table, path: &str) -> bool {
    let mut t = text;
    let segs: Vec<&str> = path.split('.').collect();
    for (i, seg) in segs.iter().enumerate() {
        match t.get(*seg) {
            None => return false,
            Some(toml::Value::Table(sub)) if i + 1 < segs.len() => t = sub,
            Some(_) => return i + 1 == segs.len(),
        }
    }
    false
}

/// Checks the run's worst-case [`work`] against the budgets. `text` is the
/// scenario's TOML (may be empty): the error names the first of the fields
/// driving the exceeded product that it writes, else the first of them.
/// Returns the work when it is within every budget.
pub fn check(sc: &Scenario, text: &str) -> Result<Work, FieldError> {
    let w = work(sc);
    let table: toml::Table = text.parse().unwrap_or_default();
    let pick = |fields: &[&str]| -> String {
        fields
            .iter()
            .find(|f| written(&table, f))
            .unwrap_or(&fields[0])
            .to_string()
    };
    // `!(x <= max)` also refuses a NaN.
    let over = |x: f64, max: f64| x > max || x.is_nan();
    let it = count(w.iterations);
    if over(w.physics_steps, MAX_PHYSICS_STEPS) {
        return Err(FieldError::new(
            pick(&[
                "robot.physics_dt",
                "control.iterations",
                "robot_loop.frame_interval",
                "robot_loop.control_period",
                "robot_loop.settle_time",
                "robot.settle_time",
            ]),
            format!(
                "the run may take {} physics steps ({it} iterations × {} steps of robot.physics_dt = {:?} s, plus {} settle steps), more than the {} a run may take: use a longer robot.physics_dt, shorter robot_loop periods or fewer control.iterations",
                count(w.physics_steps),
                count(w.steps_per_iteration),
                sc.robot.physics_dt,
                count(w.settle_steps),
                count(MAX_PHYSICS_STEPS),
            ),
        ));
    }
    if over(w.frames, MAX_FRAMES) {
        return Err(FieldError::new(
            "control.iterations",
            format!(
                "the run may render {} frames (2 per iteration), more than the {} a run may render",
                count(w.frames),
                count(MAX_FRAMES)
            ),
        ));
    }
    if over(w.rendered_pixels, MAX_RENDERED_PIXELS) {
        return Err(FieldError::new(
            pick(&["camera.width", "camera.height", "control.iterations"]),
            format!(
                "the run may render {} pixels ({} frames of {}×{}), more than the {} a run may render: use a smaller camera or fewer control.iterations",
                count(w.rendered_pixels),
                count(w.frames),
                sc.camera.width,
                sc.camera.height,
                count(MAX_RENDERED_PIXELS)
            ),
        ));
    }
    if over(w.robust_pixel_passes, MAX_ROBUST_PIXEL_PASSES) {
        return Err(FieldError::new(
            pick(&[
                "estimator.robust.finest_iterations",
                "estimator.robust.irls_iterations",
                "estimator.robust.iterations",
                "estimator.robust.levels",
                "camera.width",
                "camera.height",
                "control.iterations",
            ]),
            format!(
                "the robust estimator may make {} pixel passes ({it} pairs × {} per pair: pyramid pixels × warping × IRLS iterations), more than the {} a run may make: use fewer estimator.robust iterations, a smaller camera or fewer control.iterations",
                count(w.robust_pixel_passes),
                count(w.robust_passes_per_pair),
                count(MAX_ROBUST_PIXEL_PASSES)
            ),
        ));
    }
    if over(w.kinematic_substeps, MAX_KINEMATIC_SUBSTEPS) {
        return Err(FieldError::new(
            pick(&["kinematic.substeps", "control.iterations"]),
            format!(
                "the run may take {} sub-steps of Eq. 14 ({it} iterations × {} substeps), more than the {} a run may take",
                count(w.kinematic_substeps),
                sc.kinematic.substeps,
                count(MAX_KINEMATIC_SUBSTEPS)
            ),
        ));
    }
    Ok(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot(extra: &str) -> (Scenario, String) {
        let text = format!(
            "[scenario]\nname = \"b\"\nworld = \"robot\"\n[law]\nname = \"vel22\"\nlambda = 1.0\n{extra}"
        );
        (toml::from_str(&text).unwrap(), text)
    }

    fn kinematic(extra: &str) -> (Scenario, String) {
        let text =
            format!("[scenario]\nname = \"k\"\n[law]\nname = \"vel22\"\nlambda = 0.1\n{extra}");
        (toml::from_str(&text).unwrap(), text)
    }

    #[test]
    fn default_robot_run_is_counted_as_the_loop_runs_it() {
        let (sc, text) = robot("");
        let w = check(&sc, &text).unwrap();
        // 1/120 s steps: 0.5 s settle = 60 steps; continuous control, a
        // 0.1 s pair and a 0.1 s command = 12 + 12 steps per iteration.
        assert_eq!(w.settle_steps, 60.0);
        assert_eq!(w.steps_per_iteration, 24.0);
        assert_eq!(w.physics_steps, 60.0 + 100.0 * 24.0);
        assert_eq!(w.frames, 200.0);
        assert_eq!(w.rendered_pixels, 200.0 * 182.0 * 128.0);
        assert_eq!(w.robust_pixel_passes, 0.0);
        // Discrete control adds the 0.05 s settle (6 steps) before each pair.
        let (sc, text) = robot("[control]\nmode = \"discrete\"\n");
        assert_eq!(check(&sc, &text).unwrap().steps_per_iteration, 30.0);
        // Kinematic drive does not settle the arm.
        let (sc, text) = robot("[robot]\ndrive = \"kinematic\"\n");
        assert_eq!(check(&sc, &text).unwrap().settle_steps, 0.0);
    }

    #[test]
    fn physics_steps_over_budget_name_the_written_field() {
        // 10⁵ iterations of 0.2 s at 10⁻⁴ s: 2·10⁸ steps.
        let (sc, text) = robot("[control]\niterations = 100000\n[robot]\nphysics_dt = 0.0001\n");
        let e = check(&sc, &text).unwrap_err();
        assert_eq!(e.field, "robot.physics_dt", "{e}");
        assert!(e.message.contains("2.00e8 physics steps"), "{e}");
        assert!(e.message.contains("5.00e7"), "{e}");
        // Without physics_dt written, the next driving field that is.
        let (sc, text) =
            robot("[control]\niterations = 100000\n[robot_loop]\nframe_interval = 60.0\n");
        assert_eq!(check(&sc, &text).unwrap_err().field, "control.iterations");
        // 10⁴ iterations at 10⁻⁴ s fit (2·10⁷ steps).
        let (sc, text) = robot("[control]\niterations = 10000\n[robot]\nphysics_dt = 0.0001\n");
        assert_eq!(
            check(&sc, &text).unwrap().physics_steps,
            1e4 * 2000.0 + 5000.0
        );
    }

    #[test]
    fn rendered_pixels_over_budget() {
        // 10⁵ iterations of 4096×4096 frames: 3.4·10¹² pixels.
        let (sc, text) =
            robot("[control]\niterations = 100000\n[camera]\nwidth = 4096\nheight = 4096\n");
        let e = check(&sc, &text).unwrap_err();
        assert_eq!(e.field, "camera.width", "{e}");
        assert!(e.message.contains("pixels"), "{e}");
        // The same camera for 100 iterations fits.
        let (sc, text) = robot("[camera]\nwidth = 4096\nheight = 4096\n");
        check(&sc, &text).unwrap();
    }

    #[test]
    fn robust_passes_over_budget() {
        let slow = "[estimator]\nmethod = \"robust\"\n[estimator.robust]\nfinest_iterations = 50\nirls_iterations = 50\niterations = 50\n";
        let (sc, text) = robot(slow);
        let w = check(&sc, &text).unwrap();
        // 182×128: three usable levels, 50 warping × 50 IRLS iterations each.
        let px = 182.0 * 128.0 * 50.0 + 91.0 * 64.0 * 50.0 + 45.0 * 32.0 * 50.0;
        assert_eq!(w.robust_passes_per_pair, px * 50.0);
        let (sc, text) = robot(&format!("{slow}[control]\niterations = 10000\n"));
        let e = check(&sc, &text).unwrap_err();
        assert_eq!(e.field, "estimator.robust.finest_iterations", "{e}");
        // The default robust estimator for 10⁵ iterations fits.
        let (sc, text) =
            robot("[estimator]\nmethod = \"robust\"\n[control]\niterations = 100000\n");
        check(&sc, &text).unwrap();
    }

    #[test]
    fn kinematic_substeps_over_budget() {
        let (sc, text) =
            kinematic("[control]\niterations = 100000\n[kinematic]\nsubsteps = 100000\n");
        let e = check(&sc, &text).unwrap_err();
        assert_eq!(e.field, "kinematic.substeps", "{e}");
        assert!(e.message.contains("1.00e10"), "{e}");
        let (sc, text) =
            kinematic("[control]\niterations = 100000\n[kinematic]\nsubsteps = 10000\n");
        assert_eq!(check(&sc, &text).unwrap().kinematic_substeps, 1e9);
        // The kinematic world renders nothing and steps no physics.
        let w = check(&sc, &text).unwrap();
        assert_eq!((w.physics_steps, w.frames), (0.0, 0.0));
    }

    #[test]
    fn every_builtin_is_well_within_the_budget() {
        for name in super::super::builtin::names() {
            let l = super::super::load(name).unwrap();
            let w = check(&l.scenario, &l.text).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(w.physics_steps <= 1e4, "{name}: {w:?}");
            assert!(w.rendered_pixels <= 1e7, "{name}: {w:?}");
            assert!(w.robust_pixel_passes <= 1e8, "{name}: {w:?}");
            assert!(w.kinematic_substeps <= 1e6, "{name}: {w:?}");
        }
    }

    #[test]
    fn robot_loop_periods_are_bounded() {
        use crate::world::RobotLoopConfig;
        let ok = RobotLoopConfig::default();
        ok.validate().unwrap();
        let cases: [(&str, f64); 9] = [
            ("frame_interval", 1e-300),
            ("frame_interval", 0.0),
            ("frame_interval", 60.5),
            ("control_period", 1e-9),
            ("control_period", 1e300),
            ("control_period", -1.0),
            ("settle_time", 5e-5),
            ("settle_time", 120.0),
            ("settle_time", f64::INFINITY),
        ];
        for (f, v) in cases {
            let mut c = ok.clone();
            match f {
                "frame_interval" => c.frame_interval = v,
                "control_period" => c.control_period = v,
                _ => c.settle_time = v,
            }
            let e = c.validate().unwrap_err();
            assert_eq!(e.field, f, "{f} = {v}: {e}");
        }
        // 0 turns the command period and the settle off; the ends are in.
        RobotLoopConfig {
            frame_interval: MIN_TIME_STEP,
            control_period: 0.0,
            settle_time: 0.0,
            ..ok.clone()
        }
        .validate()
        .unwrap();
        RobotLoopConfig {
            frame_interval: MAX_PERIOD,
            control_period: MAX_PERIOD,
            settle_time: MIN_TIME_STEP,
            ..ok
        }
        .validate()
        .unwrap();
    }

    #[test]
    fn camera_size_is_bounded_per_side_and_in_all() {
        use crate::scenario::CameraConfig;
        let cam = |width: usize, height: usize| CameraConfig {
            width,
            height,
            ..Default::default()
        };
        for (w, h, field) in [
            (0, 128, "width"),
            (182, 8193, "height"),
            (8192, 8192, "width"),
            (4097, 4096, "width"),
        ] {
            let e = cam(w, h).validate().unwrap_err();
            assert_eq!(e.field, field, "{w}×{h}: {e}");
        }
        for (w, h) in [(4096, 4096), (8192, 2048), (3840, 2160), (1, 8192)] {
            cam(w, h)
                .validate()
                .unwrap_or_else(|e| panic!("{w}×{h}: {e}"));
        }
    }

    /// Every case of every built-in sweep (each runs through `validate`).
    #[cfg(feature = "study")]
    #[test]
    fn every_builtin_sweep_case_is_within_the_budget() {
        for name in crate::study::builtin::names() {
            let plan = crate::study::Plan::new(crate::study::load_sweep(name).unwrap()).unwrap();
            for i in 0..plan.len() {
                let l = plan
                    .scenario(i)
                    .unwrap_or_else(|e| panic!("{name} case {i}: {e}"));
                let w =
                    check(&l.scenario, &l.text).unwrap_or_else(|e| panic!("{name} case {i}: {e}"));
                assert!(w.robust_pixel_passes <= 1e8, "{name} case {i}: {w:?}");
            }
        }
    }

    #[test]
    fn nan_work_is_refused() {
        let (mut sc, _) = robot("");
        sc.robot.physics_dt = f64::NAN;
        assert!(check(&sc, "").is_err());
    }
}
