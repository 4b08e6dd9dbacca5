//! Running a scenario end to end: validate → build the world → open the
//! outputs → the control loop with its sinks → summary.
//!
//! [`prepare`] does everything that can fail on bad input (it is also what
//! `dynservo validate` runs), so that a run that fails on bad input has
//! opened no file. [`run_scenario`] then streams every tick to the sinks:
//! the Rerun recording ([`crate::record::RecordingSink`], feature `rerun`),
//! the CSV table ([`csv::CsvSink`]) and the JSON summary ([`SummarySink`]);
//! the table and the summary are written when the run has completed.

pub mod csv;
mod summary;

pub use summary::{Summary, SummarySink};

use crate::scenario::{InputError, LoadedScenario, ValidatedScenario, WorldKind};
use crate::servo::{ControlLoop, RunOutcome, Sink, World, WorldError};
use crate::world::{KinematicWorld, RobotExperiment, RobotSetup, SetupError};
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
    /// Write no recording at all.
    pub no_recording: bool,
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

impl From<WorldError> for RunError {
    fn from(e: WorldError) -> Self {
        RunError::Failed(e.0)
    }
}

#[cfg(feature = "rerun")]
impl From<crate::record::RecordError> for RunError {
    fn from(e: crate::record::RecordError) -> Self {
        RunError::Input(InputError::plain(e.path.display().to_string(), e.message))
    }
}

/// The default recording path of a scenario.
pub fn default_recording_path(name: &str) -> PathBuf {
    PathBuf::from("recordings").join(format!("{name}.rrd"))
}

/// A scenario's world, built and ready to run.
pub enum BuiltWorld {
    /// The kinematic world of §6.1.
    Kinematic(KinematicWorld),
    /// The robot experiment of §6.2 (boxed: it owns images and physics).
    Robot(Box<RobotExperiment>),
}

impl BuiltWorld {
    /// Non-fatal problems found while building it (e.g. URDF meshes that
    /// could not be found).
    pub fn warnings(&self) -> &[String] {
        match self {
            BuiltWorld::Kinematic(_) => &[],
            BuiltWorld::Robot(exp) => exp.arm().warnings(),
        }
    }
}

/// What the robot world needs from a validated scenario; `None` when it is
/// not a robot scenario.
pub fn robot_setup(v: &ValidatedScenario) -> Option<RobotSetup<'_>> {
    let sc = v.scenario();
    let (model, q_start) = v.robot()?;
    Some(RobotSetup {
        robot: &sc.robot,
        scene: &sc.scene,
        estimator: &sc.estimator,
        run: &sc.robot_loop,
        detection: sc.detection.as_ref(),
        camera: v.camera(),
        base_dir: &v.loaded().base_dir,
        model,
        q_start,
    })
}

/// Builds the world of a validated scenario.
pub fn build_world(v: &ValidatedScenario) -> Result<BuiltWorld, InputError> {
    let loaded = v.loaded();
    let sc = v.scenario();
    let at = |e: crate::error::FieldError| InputError::from_field(&loaded.source, &loaded.text, &e);
    Ok(match sc.scenario.world {
        WorldKind::Kinematic => BuiltWorld::Kinematic(
            KinematicWorld::new(&sc.kinematic, v.camera())
                .map_err(|e| at(e.in_section("kinematic")))?,
        ),
        WorldKind::Robot => {
            let setup = robot_setup(v)
                .ok_or_else(|| InputError::plain(&loaded.source, "the robot was not validated"))?;
            let exp = RobotExperiment::new(&setup).map_err(|e| match e {
                SetupError::Field(f) => at(f),
                SetupError::Robot(r) => crate::scenario::robot_input_error(loaded, &r),
            })?;
            BuiltWorld::Robot(Box::new(exp))
        }
    })
}

/// Validates a loaded scenario and builds its world: every check a run
/// makes before it writes anything (`dynservo validate` runs exactly this).
pub fn prepare(loaded: LoadedScenario) -> Result<(ValidatedScenario, BuiltWorld), InputError> {
    let v = crate::scenario::validate(loaded)?;
    let w = build_world(&v)?;
    Ok((v, w))
}

/// Builds the robot experiment of a loaded scenario (validated first).
pub fn robot_experiment(loaded: &LoadedScenario) -> Result<RobotExperiment, InputError> {
    match prepare(loaded.clone())? {
        (_, BuiltWorld::Robot(exp)) => Ok(*exp),
        (_, BuiltWorld::Kinematic(_)) => Err(InputError::plain(
            &loaded.source,
            "field `scenario.world`: a robot-world scenario is needed",
        )),
    }
}

/// Checks, before anything is written, that an output file can be written
/// (a path that cannot is bad input, exit status 2, naming it): not a
/// directory; its folder exists, or with `create_dir` (folders the writer
/// creates) its nearest existing ancestor is a folder; that folder is
/// writable; an existing file is writable and not read-only. Whether a
/// folder is writable is asked of the file system itself, by creating an
/// empty probe file there and removing it at once (permissions, read-only
/// mounts and ACLs alike); nothing else is created. `what` names the output
/// in the message (`CSV`, `recording`, `figure`).
pub fn check_output(path: &Path, what: &str, create_dir: bool) -> Result<(), InputError> {
    let bad = |m: String| InputError::plain(path.display().to_string(), m);
    if path.is_dir() {
        return Err(bad(format!("cannot write {what}: it is a directory")));
    }
    let here = Path::new(".");
    let nonempty = |d: &Path| !d.as_os_str().is_empty();
    let dir = path.parent().filter(|d| nonempty(d)).unwrap_or(here);
    if !create_dir && !dir.exists() {
        return Err(bad(format!(
            "cannot write {what}: folder {} does not exist",
            dir.display()
        )));
    }
    // The folder, or the nearest existing one above it that would hold the
    // folders to create.
    let existing = dir
        .ancestors()
        .map(|a| if nonempty(a) { a } else { here })
        .find(|a| a.exists())
        .unwrap_or(here);
    if !existing.is_dir() {
        return Err(bad(format!(
            "cannot write {what}: {} is not a folder",
            existing.display()
        )));
    }
    probe_writable(existing).map_err(|e| {
        bad(format!(
            "cannot write {what}: folder {} is not writable ({e})",
            existing.display()
        ))
    })?;
    if path.exists() {
        let meta = std::fs::metadata(path).map_err(|e| bad(format!("cannot write {what}: {e}")))?;
        if meta.permissions().readonly() {
            return Err(bad(format!("cannot write {what}: the file is read-only")));
        }
        // Opened for appending and closed: the file is not changed.
        std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| bad(format!("cannot write {what}: {e}")))?;
    }
    Ok(())
}

/// Creates an empty, uniquely named file in `dir` and removes it: whether
/// files can be created there.
fn probe_writable(dir: &Path) -> std::io::Result<()> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static PROBES: AtomicU64 = AtomicU64::new(0);
    let n = PROBES.fetch_add(1, Ordering::Relaxed);
    let probe = dir.join(format!(".dynservo-write-probe-{}-{n}", std::process::id()));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(f) => {
            drop(f);
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        // Someone else's file of that name: the folder takes files.
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(()),
        Err(e) => Err(e),
    }
}

/// Runs the loop of `world` with the CSV sink and, when there is one, the
/// recording sink.
fn run_world<W: World, R: Sink<W>>(
    world: &mut W,
    v: &ValidatedScenario,
    outputs: &mut (csv::CsvSink, SummarySink),
    recording: &mut Option<R>,
) -> Result<RunOutcome, WorldError> {
    let lp = ControlLoop::new(v.law(), &v.scenario().control);
    match recording {
        Some(r) => lp.run(world, &mut (outputs, r)),
        None => lp.run(world, outputs),
    }
}

/// The recording's store id: the scenario's name and seed, so that a
/// scenario's recordings are identified the same way on every run.
pub fn recording_id(v: &ValidatedScenario) -> String {
    let m = &v.scenario().scenario;
    format!("dynservo-{}-seed{}", m.name, m.seed)
}

/// Runs a loaded scenario, writing the recording and the requested outputs.
/// `warn` receives non-fatal messages (a viewer that could not be spawned,
/// data that could not be recorded). Bad input is refused before any file is
/// opened; a run that fails leaves no output behind.
pub fn run_scenario(
    loaded: &LoadedScenario,
    opts: &RunOptions,
    mut warn: impl FnMut(&str),
) -> Result<Summary, RunError> {
    let (v, mut world) = prepare(loaded.clone())?;
    for w in world.warnings() {
        warn(w);
    }
    let sc = v.scenario();
    if let Some(p) = &opts.csv {
        check_output(p, "CSV", false)?;
    }
    if let Some(p) = &opts.json {
        check_output(p, "JSON summary", false)?;
    }
    let out = (!opts.no_recording).then(|| {
        opts.out
            .clone()
            .unwrap_or_else(|| default_recording_path(&sc.scenario.name))
    });
    if let Some(p) = &out {
        check_output(p, "recording", true)?;
    }
    let recorded = if cfg!(feature = "rerun") {
        out.as_ref()
    } else {
        None
    };
    let recorded = recorded
        .map(|p| p.display().to_string())
        .unwrap_or_default();
    let mut outputs = (
        csv::CsvSink::default(),
        SummarySink::new(
            &sc.scenario.name,
            v.law().kind().name(),
            &format!("{:?}", sc.scenario.world).to_lowercase(),
            &format!("{:?}", sc.control.mode).to_lowercase(),
            &recorded,
        ),
    );
    #[cfg(feature = "rerun")]
    let mut recording = match &out {
        Some(p) => {
            let (recorder, warning) =
                crate::record::Recorder::create(p, &recording_id(&v), opts.spawn)?;
            if let Some(w) = warning {
                warn(&w);
            }
            recorder.log_scenario(&sc.to_toml(), &layout_of(&v));
            Some(crate::record::RecordingSink::new(recorder))
        }
        None => None,
    };
    // Without rerun the recording slot holds the no-op sink `()`.
    #[cfg(not(feature = "rerun"))]
    let mut recording: Option<()> = None;
    #[cfg(not(feature = "rerun"))]
    if out.is_some() {
        warn("built without the `rerun` feature: no recording is written");
    }
    match &mut world {
        BuiltWorld::Kinematic(w) => run_world(w, &v, &mut outputs, &mut recording)?,
        BuiltWorld::Robot(w) => run_world(w.as_mut(), &v, &mut outputs, &mut recording)?,
    };
    #[cfg(feature = "rerun")]
    if let Some(r) = recording {
        if let Some(w) = r
            .into_recorder()
            .finish()
            .map_err(|e| RunError::Failed(e.to_string()))?
        {
            warn(&w);
        }
    }
    let (csv, summary) = outputs;
    let summary = summary
        .into_summary()
        .ok_or_else(|| RunError::Failed("the run did not finish".into()))?;
    if let Some(p) = &opts.csv {
        csv.write(p)
            .map_err(|e| RunError::Failed(format!("{}: {e}", p.display())))?;
    }
    if let Some(p) = &opts.json {
        let text =
            serde_json::to_string_pretty(&summary).map_err(|e| RunError::Failed(e.to_string()))?;
        std::fs::write(p, text + "\n")
            .map_err(|e| RunError::Failed(format!("{}: {e}", p.display())))?;
    }
    Ok(summary)
}

/// What the recording of `v` holds, for its viewer layout.
#[cfg(feature = "rerun")]
pub fn layout_of(v: &ValidatedScenario) -> crate::record::LayoutSpec {
    let sc = v.scenario();
    let needs = v.law().kind().needs();
    crate::record::LayoutSpec {
        robot: sc.scenario.world == WorldKind::Robot,
        foe_law: needs == crate::observation::ObservationKind::Foe,
        affine: needs != crate::observation::ObservationKind::Foe,
        detection: sc.detection.is_some(),
        filter: sc.scenario.world == WorldKind::Robot && sc.estimator.filter.enabled,
    }
}
