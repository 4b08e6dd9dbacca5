//! The command line: argument types (clap derive) and what each subcommand does.
//!
//! Exit status: 0 on success, 2 on bad input (scenario, URDF, images,
//! arguments), 1 on a run that could not complete.

mod args;
pub mod docs;
mod estimate;
mod photos;
mod robot;
mod sweep;

pub use args::{Cli, Command, EstimateArgs, RobotArgs, RunArgs, SweepAction, SweepArgs};

use crate::run::{run_scenario, RunError, RunOptions};
use crate::scenario::{self, builtin, InputError};
use std::path::Path;

/// Exit status for success.
pub const EXIT_OK: i32 = 0;
/// Exit status for a run that failed.
pub const EXIT_FAILED: i32 = 1;
/// Exit status for bad input.
pub const EXIT_INPUT: i32 = 2;

/// Executes a parsed command line and returns the process exit status.
pub fn execute(cli: Cli) -> i32 {
    match dispatch(cli) {
        Ok(()) => EXIT_OK,
        Err(RunError::Input(e)) => {
            eprintln!("error: {e}");
            EXIT_INPUT
        }
        Err(RunError::Failed(m)) => {
            eprintln!("error: {m}");
            EXIT_FAILED
        }
    }
}

fn dispatch(cli: Cli) -> Result<(), RunError> {
    match cli.command {
        Command::List => {
            for (name, text) in builtin::BUILTIN {
                let summary = scenario::parse(text, name).map(|s| s.scenario.summary().to_string());
                println!(
                    "{name:<28} {}",
                    summary.unwrap_or_else(|e| format!("(invalid: {e})"))
                );
            }
            Ok(())
        }
        Command::Run(a) => run(&a),
        Command::Validate { scenario } => {
            if sweep::is_sweep(&scenario) {
                return sweep::validate(&scenario);
            }
            let loaded = scenario::load(&scenario)?;
            // Exactly the checks `run` makes before it writes anything.
            let (v, world) = crate::run::prepare(loaded)?;
            for w in world.warnings() {
                eprintln!("warning: {w}");
            }
            println!("{}: ok ({})", v.loaded().source, v.scenario().scenario.name);
            Ok(())
        }
        Command::Show { scenario } => {
            let loaded = scenario::load(&scenario)?;
            print!("{}", loaded.scenario.to_toml());
            if loaded.scenario.robot.start.is_some()
                && loaded.scenario.scenario.world == scenario::WorldKind::Robot
            {
                let v = scenario::validate(loaded)?;
                if let Some((model, q)) = v.robot() {
                    print!("{}", solved_start_comment(model, q));
                }
            }
            Ok(())
        }
        Command::Estimate(a) => estimate::estimate(&a),
        Command::Render {
            scenario,
            out,
            frame,
        } => estimate::render(&scenario, &out, frame),
        Command::Plot {
            input,
            out,
            what,
            title,
        } => {
            let s = crate::plot::plot_file(&input, &out, what, title.as_deref())?;
            println!(
                "figure: {} ({}×{} px, {} panels, {} points)",
                s.out, s.size.0, s.size.1, s.panels, s.points
            );
            Ok(())
        }
        Command::Sweep(a) => sweep::sweep(&a),
        Command::Photos { out } => photos::photos(&out),
        Command::Robot(a) => robot::robot(&a),
        Command::Docs { check, root, .. } => docs::docs(check, &root),
        Command::Bench { quick } => {
            crate::bench::print_table(quick).map_err(|e| RunError::Failed(format!("bench: {e}")))
        }
        Command::Inspect { recording } => {
            // A truncated or corrupt recording still shows what could be read
            // (stdout), then fails with the reason (stderr, status 2).
            let ins = crate::record::inspect::read(Path::new(&recording)).map_err(|e| {
                if let Some(partial) = e.partial() {
                    print!("{partial}");
                }
                RunError::Input(InputError::plain(recording.clone(), e.message()))
            })?;
            print!("{ins}");
            Ok(())
        }
    }
}

fn run(a: &RunArgs) -> Result<(), RunError> {
    let loaded = scenario::load(&a.scenario)?;
    let opts = RunOptions {
        out: a.out.clone(),
        csv: a.csv.clone(),
        json: a.json.clone(),
        spawn: a.spawn,
        no_recording: false,
    };
    let quiet = a.quiet;
    let summary = run_scenario(&loaded, &opts, |w| eprintln!("warning: {w}"))?;
    if !quiet {
        println!("recording: {}", summary.recording);
    }
    println!("{}", summary.one_line());
    Ok(())
}

/// The start pose solved from `[robot.start]`, as TOML comments that
/// `dynservo show` prints after the scenario: the `q_start` line to paste
/// instead of the section, the joints it drives and how close the camera
/// comes to the asked pose.
fn solved_start_comment(model: &crate::robot::RobotModel, q: &[f64]) -> String {
    let values: Vec<String> = q.iter().map(|v| format!("{v:.6}")).collect();
    let mut out = String::from("\n# [robot.start] solved by inverse kinematics:\n");
    out += &format!("# q_start = [{}]\n", values.join(", "));
    out += &format!("# joints: {}\n", model.chain.actuated_names().join(", "));
    let p = model.chain.forward(q);
    let s = crate::robot::CameraStart::from_pose(&p);
    out += &format!(
        "# camera at [{:.4}, {:.4}, {:.4}] m, {:.3}° down, heading {:.3}°, roll {:.3}°\n",
        s.camera_position[0],
        s.camera_position[1],
        s.camera_position[2],
        s.look_down_deg,
        s.heading_deg,
        s.roll_deg
    );
    out
}
