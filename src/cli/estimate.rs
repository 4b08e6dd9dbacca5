//! `dynservo estimate` and `dynservo render`: the estimators on a user's
//! frames, and one rendered frame of a scenario.

use super::args::EstimateArgs;
use crate::camera::Intrinsics;
use crate::motion::report::{estimate_frames, read_pair};
use crate::motion::EstimatorConfig;
use crate::run::RunError;
use crate::scenario::{self, InputError, WorldKind};
use std::path::Path;

fn input(source: &str, message: impl Into<String>) -> RunError {
    RunError::Input(InputError::plain(source, message))
}

/// Runs `dynservo estimate`. Bad input (unreadable or undecodable frames,
/// frames too small for the estimator or of different sizes, invalid
/// intrinsics) is an [`InputError`] naming the file or flag (exit status 2);
/// a numerical outcome on valid frames is the report's `status` (exit 0).
pub fn estimate(a: &EstimateArgs) -> Result<(), RunError> {
    let cfg = EstimatorConfig {
        method: a.method,
        ..EstimatorConfig::default()
    };
    let (f0, f1) = read_pair(&a.frame1, &a.frame2, &cfg)
        .map_err(|e| input(&e.path.display().to_string(), e.message))?;
    let (w, h) = (f0.width, f0.height);
    let intrinsics = match (a.fx, a.fy, a.cx, a.cy, a.fov) {
        (Some(fx), Some(fy), Some(cx), Some(cy), _) => Some(
            Intrinsics::new(w, h, fx, fy, cx, cy)
                .map_err(|e| input("--fx/--fy/--cx/--cy", e.to_string()))?,
        ),
        (_, _, _, _, Some(fov)) => Some(
            Intrinsics::from_hfov(w, h, fov.to_radians())
                .map_err(|e| input("--fov", e.to_string()))?,
        ),
        _ => None,
    };
    let report = estimate_frames((&a.frame1, &f0), (&a.frame2, &f1), intrinsics, &cfg)
        .map_err(|e| input(&e.path.display().to_string(), e.message))?;
    if a.json {
        let text = serde_json::to_string(&report).map_err(|e| RunError::Failed(e.to_string()))?;
        println!("{text}");
    } else {
        print!("{report}");
    }
    Ok(())
}

/// Runs `dynservo render`: the first image of iteration `frame` of a robot
/// scenario, computed by the same loop as `run` (without recording). A
/// `frame` the run does not reach (`control.iterations` or more) and an
/// output that cannot be written are bad input, refused before any tick.
pub fn render(scenario_name: &str, out: &Path, frame: u32) -> Result<(), RunError> {
    let loaded = scenario::load(scenario_name)?;
    let sc = &loaded.scenario;
    if sc.scenario.world != WorldKind::Robot {
        return Err(input(
            &loaded.source,
            "field `scenario.world`: `render` needs a robot-world scenario (it has a scene)",
        ));
    }
    let iterations = sc.control.iterations;
    if frame >= iterations {
        return Err(input(
            "--frame",
            format!(
                "iteration {frame} is past the run's last, {} (`control.iterations` = {iterations})",
                iterations - 1
            ),
        ));
    }
    let (v, world) = crate::run::prepare(loaded.clone())?;
    crate::run::check_output(out, "PNG", false)?;
    let crate::run::BuiltWorld::Robot(mut exp) = world else {
        return Err(input(
            &loaded.source,
            "`render` needs a robot-world scenario",
        ));
    };
    for w in exp.arm().warnings() {
        eprintln!("warning: {w}");
    }
    let camera = v.camera();
    let mut lp = crate::servo::ControlLoop::new(v.law(), &v.scenario().control);
    for _ in 0..=frame {
        lp.tick(exp.as_mut(), &mut ())
            .map_err(|e| RunError::Failed(e.0))?;
    }
    crate::motion::io::write_png_gray(out, &exp.frames()[0].gray)
        .map_err(|e| input(&e.path.display().to_string(), e.message))?;
    println!(
        "wrote {} ({}×{}, iteration {frame})",
        out.display(),
        camera.width,
        camera.height
    );
    Ok(())
}
