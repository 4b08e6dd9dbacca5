//! Running a scenario end to end: world → law → recording → outputs.
//!
//! [`run_scenario`] picks the world the scenario names, streams every
//! iteration to the [`Recorder`], and returns a [`Summary`]; [`csv`] writes
//! the per-iteration table for scripts.

pub mod csv;

use crate::camera::Intrinsics;
use crate::control::Law;
use crate::record::{RecordError, Recorder};
use crate::scenario::{InputError, LoadedScenario, WorldKind};
use crate::world::kinematic::KinematicWorld;
use crate::world::robot::{RobotExperiment, RobotSetup, SetupError};
use crate::world::TickRecord;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// Where a run writes its outputs.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// The `.rrd` recording (default `recordings/<scenario>.rrd`).
    pub out: Option<PathBuf>,
    /// Per-iteration CSV.
    pub csv: Option<PathBuf>,
    /// JSON summary.
    pub json: Option<PathBuf>,
    /// Also stream to a spawned Rerun viewer.
    pub spawn: bool,
}

/// The summary of a run (`run --json`).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Law name (`foe`, `accel`, `vel20`, `vel22`).
    pub law: String,
    /// World (`kinematic` or `robot`).
    pub world: String,
    /// Control mode (`discrete` or `continuous`).
    pub mode: String,
    /// Iterations run.
    pub iterations: usize,
    /// True angle between optical axis and translation after the last iteration, degrees.
    pub final_angle_deg: f64,
    /// Whether the run converged.
    pub converged: bool,
    /// How the run ended (`converged`, `reversed`, `fixation`, `max_iterations`, `degenerate:<code>`, …).
    pub status: String,
    /// Final translation in the camera frame.
    pub final_translation: [f64; 3],
    /// Iterations whose observation was degenerate.
    pub degenerate_iterations: usize,
    /// The recording written.
    pub recording: String,
    /// World-specific extras (robot: tracking error; detection metrics).
    #[serde(flatten)]
    pub extra: BTreeMap<String, serde_json::Value>,
}

impl Summary {
    /// The one-line summary printed last by `run`.
    pub fn one_line(&self) -> String {
        format!(
            "{}: {} law, {} iterations, final angle {:.4}°, status {}",
            self.scenario, self.law, self.iterations, self.final_angle_deg, self.status
        )
    }
}

/// Why a run failed.
#[derive(Debug)]
pub enum RunError {
    /// Bad input (exit status 2).
    Input(InputError),
    /// The run could not complete (exit status 1).
    Failed(String),
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunError::Input(e) => e.fmt(f),
            RunError::Failed(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for RunError {}

impl From<InputError> for RunError {
    fn from(e: InputError) -> Self {
        RunError::Input(e)
    }
}

impl From<RecordError> for RunError {
    fn from(e: RecordError) -> Self {
        RunError::Input(InputError::plain(e.path.display().to_string(), e.message))
    }
}

/// The default recording path of a scenario.
pub fn default_recording_path(name: &str) -> PathBuf {
    PathBuf::from("recordings").join(format!("{name}.rrd"))
}

/// Checks up front that an output file can be written.
fn check_writable(path: &Path, what: &str) -> Result<(), InputError> {
    std::fs::File::create(path).map(|_| ()).map_err(|e| {
        InputError::plain(
            path.display().to_string(),
            format!("cannot write {what}: {e}"),
        )
    })
}

/// Runs a loaded scenario, writing the recording and the requested outputs.
/// `warn` receives non-fatal messages (e.g. a viewer that could not be spawned).
pub fn run_scenario(
    loaded: &LoadedScenario,
    opts: &RunOptions,
    mut warn: impl FnMut(&str),
) -> Result<Summary, RunError> {
    let sc = &loaded.scenario;
    if let Some(p) = &opts.csv {
        check_writable(p, "CSV")?;
    }
    if let Some(p) = &opts.json {
        check_writable(p, "JSON summary")?;
    }
    let out = opts
        .out
        .clone()
        .unwrap_or_else(|| default_recording_path(&sc.scenario.name));
    let (recorder, warning) = Recorder::create(&out, opts.spawn)?;
    if let Some(w) = warning {
        warn(&w);
    }
    recorder.log_scenario(&sc.to_toml(), sc.scenario.world == WorldKind::Robot);
    let src =
        |e: crate::error::FieldError| InputError::from_field(&loaded.source, &loaded.text, &e);
    let law = Law::new(&sc.law).map_err(|e| src(e.in_section("law")))?;
    let camera = sc
        .camera
        .intrinsics()
        .map_err(|e| src(e.in_section("camera")))?;
    let (records, final_t, final_angle, status, extra) = match sc.scenario.world {
        WorldKind::Kinematic => {
            let mut world = KinematicWorld::new(&sc.kinematic, camera)
                .map_err(|e| src(e.in_section("kinematic")))?;
            let run = world.run(&law, &sc.control, |r| recorder.log_tick(r));
            (
                run.records,
                run.final_translation,
                run.final_angle_deg,
                run.status,
                BTreeMap::new(),
            )
        }
        WorldKind::Robot => {
            let run = run_robot(loaded, camera, &law, &recorder)?;
            (
                run.records,
                run.final_translation,
                run.final_angle_deg,
                run.status,
                run.extra,
            )
        }
    };
    recorder.set_time(records.len() as u32, records.len() as f64);
    recorder.log_final_angle(final_angle);
    recorder.event(&format!(
        "final status: {status}, final angle {final_angle:.4}°"
    ));
    let summary = Summary {
        scenario: sc.scenario.name.clone(),
        law: law.kind().name().to_string(),
        world: format!("{:?}", sc.scenario.world).to_lowercase(),
        mode: format!("{:?}", sc.control.mode).to_lowercase(),
        iterations: records.len(),
        final_angle_deg: final_angle,
        converged: status.converged(),
        status: status.to_string(),
        final_translation: final_t,
        degenerate_iterations: records.iter().filter(|r| r.degeneracy.is_some()).count(),
        recording: out.display().to_string(),
        extra,
    };
    recorder
        .finish()
        .map_err(|e| RunError::Failed(e.to_string()))?;
    write_outputs(&records, &summary, opts)?;
    Ok(summary)
}

/// What the robot world hands back to [`run_scenario`].
struct RobotOutcome {
    records: Vec<TickRecord>,
    final_translation: [f64; 3],
    final_angle_deg: f64,
    status: crate::world::RunStatus,
    extra: BTreeMap<String, serde_json::Value>,
}

/// Maps a robot-world setup error to an input error located in the scenario
/// (config fields) or in the URDF (its own file and position).
pub fn setup_error(loaded: &LoadedScenario, e: SetupError) -> InputError {
    match e {
        SetupError::Field(f) => InputError::from_field(&loaded.source, &loaded.text, &f),
        SetupError::Robot(r) => match r.as_field_error() {
            Some(f) => InputError::from_field(&loaded.source, &loaded.text, &f.in_section("robot")),
            // The URDF's own error names its file (and line and column for
            // XML errors); it is reported at the scenario's `robot.urdf`.
            None => InputError::from_field(
                &loaded.source,
                &loaded.text,
                &crate::error::FieldError::new("robot.urdf", r.to_string()),
            ),
        },
    }
}

/// Builds the robot experiment of a loaded scenario.
pub fn robot_experiment(
    loaded: &LoadedScenario,
    camera: Intrinsics,
) -> Result<RobotExperiment, InputError> {
    let sc = &loaded.scenario;
    let setup = RobotSetup {
        robot: &sc.robot,
        scene: &sc.scene,
        estimator: &sc.estimator,
        run: &sc.robot_loop,
        control: &sc.control,
        detection: sc.detection.as_ref(),
        camera,
        base_dir: &loaded.base_dir,
    };
    RobotExperiment::new(&setup).map_err(|e| setup_error(loaded, e))
}

fn run_robot(
    loaded: &LoadedScenario,
    camera: Intrinsics,
    law: &Law,
    recorder: &Recorder,
) -> Result<RobotOutcome, RunError> {
    let mut exp = robot_experiment(loaded, camera)?;
    exp.log_static(recorder);
    let run = exp
        .run(law, Some(recorder), |_, _| {})
        .map_err(|e| RunError::Failed(format!("robot run failed: {e}")))?;
    let mut extra = BTreeMap::new();
    extra.insert(
        "max_twist_error_linear".into(),
        serde_json::json!(run.max_linear_tracking_error),
    );
    extra.insert(
        "max_twist_error_angular".into(),
        serde_json::json!(run.max_angular_tracking_error),
    );
    extra.insert(
        "min_camera_height".into(),
        serde_json::json!(run.min_camera_height),
    );
    extra.insert("final_joints".into(), serde_json::json!(run.final_joints));
    if let Some(d) = &run.detection {
        extra.insert(
            "detection".into(),
            serde_json::json!({
                "iou": d.metrics.iou,
                "false_positive_fraction": d.metrics.false_positive_fraction,
                "labels": d.labels,
                "regions": d.regions,
                "recall": d.metrics.recall,
                "precision": d.metrics.precision,
                "status": d.degeneracy.unwrap_or("ok"),
            }),
        );
    }
    Ok(RobotOutcome {
        records: run.records,
        final_translation: run.final_translation,
        final_angle_deg: run.final_angle_deg,
        status: run.status,
        extra,
    })
}

fn write_outputs(
    records: &[TickRecord],
    summary: &Summary,
    opts: &RunOptions,
) -> Result<(), RunError> {
    if let Some(p) = &opts.csv {
        csv::write(p, records).map_err(|e| RunError::Failed(format!("{}: {e}", p.display())))?;
    }
    if let Some(p) = &opts.json {
        let text =
            serde_json::to_string_pretty(summary).map_err(|e| RunError::Failed(e.to_string()))?;
        std::fs::write(p, text + "\n")
            .map_err(|e| RunError::Failed(format!("{}: {e}", p.display())))?;
    }
    Ok(())
}
