//! Recording: every run is streamed to a Rerun `.rrd` file.
//!
//! Layout of a recording (timelines `iteration`, a sequence, and `sim_time`,
//! seconds):
//!
//! | entity | what |
//! |--------|------|
//! | `scenario` | the resolved scenario, static text document |
//! | `plots/translation/{U,V,W}` | `T` in the camera frame |
//! | `plots/rotation/{A,B}` | commanded pan/tilt rate |
//! | `plots/task/norm` | `‖s − s*‖` |
//! | `plots/angle/deg` | angle between `T` and the optical axis, degrees |
//! | `plots/foe/{x,y}`, `plots/foe_true/{x,y}` | observed and true FOE (focal units) |
//! | `plots/affine/{a1…a6}`, `plots/tau/tau_c` | affine parameters and the observed τc |
//! | `plots/tau/tau_c_true` | true τc = Z0/W, Z0 the depth along the optical axis (robot world: a parry3d ray cast on the scene) |
//! | `plots/filter/{raw,filtered}_{uz,vz}` | with `[estimator.filter]`: `U/Z0 = −a1 − B_obs`, `V/Z0 = −a4 + A_obs` raw and filtered (FOE law: `{raw,filtered}_{x,y}`) |
//! | `plots/innovation/{d,gate}` | the filter's Mahalanobis innovation distance `sqrt(yᵀS⁻¹y)` and its gate `sqrt(χ²)` |
//! | `plots/innovation_uv/{uz,vz}` | the innovation of `U/Z0`, `V/Z0` (raw − predicted) |
//! | `events` | degeneracies, gated measurements and filter restarts, and the final status, as text log |
//!
//! A blueprint lays out the report's four plots (translation, rotation, task
//! function, angle). [`inspect`] reads a recording back with rerun's own
//! decoder. [`RecordingSink`] is the [`crate::servo::Sink`] that writes a run.
//!
//! The file is written under a temporary name beside the target and renamed
//! when the run completes: a failed run leaves no recording behind.
//!
//! A recording is deterministic: two runs of a scenario write byte-identical
//! files. The recording id is derived from the scenario's name and seed, the
//! start time is fixed, no wall-clock timeline is logged, the batcher never
//! flushes on a timer, and [`Recorder::finish`] rewrites the random ids the
//! SDK stamps (see `src/record/determinism.rs`). With `--spawn` the batcher keeps its
//! live-friendly timer, so chunk boundaries (and the file's bytes) may then
//! differ from run to run; the contents do not.

mod determinism;
mod filter;
pub mod inspect;
mod layout;
mod sink;
mod tracks;
mod world3d;

use crate::servo::TickRecord;
use rerun::RecordingStream;
use std::cell::{Cell, RefCell};
use std::fmt;
use std::path::{Path, PathBuf};

pub use layout::{blueprint, views, LayoutData, LayoutSpec, ViewSpec};
// The sweep comparison (`crate::study::compare`) sends its own blueprint.
#[cfg(feature = "study")]
pub(crate) use layout::{quiet_blueprint, send_with_properties, Properties};
pub use sink::RecordingSink;

/// Why a recording could not be written.
#[derive(Debug)]
pub struct RecordError {
    /// The file concerned.
    pub path: PathBuf,
    /// What went wrong.
    pub message: String,
}

impl fmt::Display for RecordError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.message)
    }
}

impl std::error::Error for RecordError {}

/// One named, coloured time series.
struct Series {
    path: &'static str,
    name: &'static str,
    color: [u8; 3],
}

const SERIES: &[Series] = &[
    Series {
        path: "plots/translation/U",
        name: "U",
        color: [228, 26, 28],
    },
    Series {
        path: "plots/translation/V",
        name: "V",
        color: [55, 126, 184],
    },
    Series {
        path: "plots/translation/W",
        name: "W",
        color: [77, 175, 74],
    },
    Series {
        path: "plots/rotation/A",
        name: "A",
        color: [228, 26, 28],
    },
    Series {
        path: "plots/rotation/B",
        name: "B",
        color: [55, 126, 184],
    },
    Series {
        path: "plots/task/norm",
        name: "‖s − s*‖",
        color: [152, 78, 163],
    },
    Series {
        path: "plots/angle/deg",
        name: "angle (deg)",
        color: [255, 127, 0],
    },
    Series {
        path: "plots/foe/x",
        name: "FOE x",
        color: [228, 26, 28],
    },
    Series {
        path: "plots/foe/y",
        name: "FOE y",
        color: [55, 126, 184],
    },
    Series {
        path: "plots/foe_true/x",
        name: "true FOE x",
        color: [251, 154, 153],
    },
    Series {
        path: "plots/foe_true/y",
        name: "true FOE y",
        color: [166, 206, 227],
    },
    Series {
        path: "plots/affine/a1",
        name: "a1",
        color: [228, 26, 28],
    },
    Series {
        path: "plots/affine/a2",
        name: "a2",
        color: [55, 126, 184],
    },
    Series {
        path: "plots/affine/a3",
        name: "a3",
        color: [77, 175, 74],
    },
    Series {
        path: "plots/affine/a4",
        name: "a4",
        color: [152, 78, 163],
    },
    Series {
        path: "plots/affine/a5",
        name: "a5",
        color: [255, 127, 0],
    },
    Series {
        path: "plots/affine/a6",
        name: "a6",
        color: [166, 86, 40],
    },
    Series {
        path: "plots/tau/tau_c",
        name: "τc",
        color: [230, 171, 2],
    },
    Series {
        path: "plots/tau/tau_c_true",
        name: "true τc (Z0/W)",
        color: [166, 206, 227],
    },
];

/// Writes a run to a `.rrd` file (and optionally a live viewer).
pub struct Recorder {
    rec: RecordingStream,
    path: PathBuf,
    /// The recording's store id (the blueprint's is derived from it).
    recording_id: String,
    /// Where the file is written until [`Recorder::finish`] renames it.
    partial: PathBuf,
    /// The messages of a file-only recording, kept in memory and encoded
    /// once, canonically, by [`Recorder::finish`] (`None` with `--spawn`:
    /// the stream writes `partial` itself).
    memory: Option<rerun::sink::MemorySinkStorage>,
    committed: bool,
    /// The first logging error, reported once as a warning.
    first_error: RefCell<Option<String>>,
    /// What the run records (set by [`Recorder::log_scenario`]); the
    /// blueprint is sent from it.
    layout: Cell<Option<LayoutSpec>>,
    /// What the blueprint learns from the data: each plot group's points
    /// (for the legend corners) and the 3D view's point of interest.
    layout_data: RefCell<LayoutData>,
    /// The current iteration and simulated time.
    now: Cell<(u32, f64)>,
}

/// The temporary name a recording is written under: `.NAME.partial` beside it.
fn partial_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "recording.rrd".into());
    path.with_file_name(format!(".{name}.partial"))
}

/// The batcher of a file-only recording: no flush on a timer, so that the
/// chunks are a pure function of what was logged. It still flushes an entity
/// whose pending rows reach the default size threshold, which bounds the
/// memory held and depends only on the data; the rest is flushed by
/// [`Recorder::finish`]. Explicit, so the `RERUN_FLUSH_*` environment
/// variables do not apply either.
fn deterministic_batcher() -> rerun::log::ChunkBatcherConfig {
    rerun::log::ChunkBatcherConfig {
        flush_tick: std::time::Duration::MAX,
        flush_num_rows: u64::MAX,
        ..rerun::log::ChunkBatcherConfig::DEFAULT
    }
}

impl Recorder {
    /// Opens `path` for writing (creating parent directories) and, with
    /// `spawn`, also streams to a Rerun viewer started for the purpose.
    /// `recording_id` names the store (derive it from the scenario's name
    /// and seed); the blueprint store is `RECORDING_ID-blueprint`. Returns
    /// the recorder and a warning when spawning failed.
    ///
    /// No wall-clock timeline (`log_time`, `log_tick`) is logged. Without
    /// `spawn` the batcher does not flush on a timer, so the file is
    /// byte-identical from run to run; with `spawn` it keeps the SDK's
    /// live-friendly default and only the contents are reproducible.
    pub fn create(
        path: &Path,
        recording_id: &str,
        spawn: bool,
    ) -> Result<(Self, Option<String>), RecordError> {
        let err = |m: String| RecordError {
            path: path.to_path_buf(),
            message: m,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| err(format!("cannot create directory: {e}")))?;
        }
        let partial = partial_path(path);
        // Fail early and clearly when the file cannot be written.
        std::fs::File::create(&partial).map_err(|e| err(format!("cannot write recording: {e}")))?;
        let builder = rerun::RecordingStreamBuilder::new("dynservo")
            .recording_id(recording_id)
            .recording_started(rerun::datatypes::TimeInt(0));
        let mut warning = None;
        let save_only = |builder: rerun::RecordingStreamBuilder| {
            builder
                .batcher_config(deterministic_batcher())
                .memory()
                .map(|(rec, storage)| (rec, Some(storage)))
                .map_err(|e| err(e.to_string()))
        };
        let (rec, memory) = if spawn {
            match rerun::spawn(&rerun::SpawnOptions::default()) {
                Ok(_) => {
                    let file =
                        rerun::sink::FileSink::new(&partial).map_err(|e| err(e.to_string()))?;
                    let rec = builder
                        .set_sinks((rerun::sink::GrpcSink::default(), file))
                        .map_err(|e| err(e.to_string()))?;
                    (rec, None)
                }
                Err(e) => {
                    warning = Some(format!(
                        "could not spawn a Rerun viewer ({e}); writing the file only"
                    ));
                    save_only(builder)?
                }
            }
        } else {
            save_only(builder)?
        };
        rec.set_log_time_enabled(false);
        rec.set_log_tick_enabled(false);
        let me = Self {
            rec,
            path: path.to_path_buf(),
            recording_id: recording_id.to_string(),
            partial,
            memory,
            committed: false,
            first_error: RefCell::new(None),
            layout: Cell::new(None),
            layout_data: RefCell::new(LayoutData::default()),
            now: Cell::new((0, 0.0)),
        };
        me.log_series_styles();
        Ok((me, warning))
    }

    /// Keeps the first error of a logging call (later ones are the same
    /// failure again); [`Recorder::finish`] reports it once.
    fn note<T>(&self, r: rerun::RecordingStreamResult<T>) {
        if let Err(e) = r {
            self.first_error
                .borrow_mut()
                .get_or_insert_with(|| e.to_string());
        }
    }

    /// Logs `what` at `path` at the current time, keeping any error.
    pub(crate) fn log(&self, path: impl Into<rerun::EntityPath>, what: &impl rerun::AsComponents) {
        self.note(self.rec.log(path, what));
    }

    /// Logs `what` at `path` as static data, keeping any error.
    pub(crate) fn log_static(
        &self,
        path: impl Into<rerun::EntityPath>,
        what: &impl rerun::AsComponents,
    ) {
        self.note(self.rec.log_static(path, what));
    }

    /// The underlying stream, for worlds that log more (images, 3D).
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    /// The output file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn log_series_styles(&self) {
        for s in SERIES {
            // No zoom-dependent aggregation: the viewer would draw pairs
            // of iterations as min/max spikes on a fast transient.
            let style = rerun::SeriesLines::new()
                .with_names([s.name])
                .with_colors([s.color])
                .with_widths([2.0])
                .with_aggregation_policy(rerun::components::AggregationPolicy::Off);
            self.log_static(s.path, &style);
        }
    }

    /// Logs the resolved scenario text and keeps what the run records
    /// (`layout`) for its blueprint. A live viewer (`--spawn`) gets the
    /// blueprint now; a file gets it from [`Recorder::finish`], placed from
    /// the data: legends in the corner the curves cross least, the 3D view
    /// aimed at the arm's camera.
    pub fn log_scenario(&self, resolved_toml: &str, layout: &LayoutSpec) {
        let doc = rerun::TextDocument::new(resolved_toml.to_string());
        self.log_static("scenario", &doc);
        self.layout.set(Some(*layout));
        if self.memory.is_none() {
            self.send_blueprint();
        }
    }

    /// The 3D view looks at `target` (world frame, metres), e.g. the camera
    /// at the start of a robot run.
    pub fn set_view_target(&self, target: [f64; 3]) {
        self.layout_data.borrow_mut().target = Some(target);
    }

    /// Sends the blueprint for the layout (if [`Recorder::log_scenario`]
    /// set one) with what is known of the data so far.
    fn send_blueprint(&self) {
        let Some(spec) = self.layout.get() else {
            return;
        };
        let data = self.layout_data.borrow();
        let r = layout::send(&self.rec, &spec, &data);
        if let Err(e) = r {
            self.first_error
                .borrow_mut()
                .get_or_insert_with(|| format!("blueprint: {e}"));
        }
    }

    /// Sets both timelines for iteration `k` at `sim_time` seconds.
    pub fn set_time(&self, k: u32, sim_time: f64) {
        self.now.set((k, sim_time));
        self.rec.set_time_sequence("iteration", k as i64);
        self.rec.set_duration_secs("sim_time", sim_time);
    }

    fn scalar(&self, path: &str, v: f64) {
        if v.is_finite() {
            self.log(path, &rerun::Scalars::single(v));
            if let Some(spec) = self.layout.get() {
                let (k, t) = self.now.get();
                let x = if spec.robot { t } else { k as f64 };
                self.layout_data.borrow_mut().add_point(path, x, v);
            }
        }
    }

    /// Logs one iteration's time series (sets the timelines first).
    pub fn log_tick(&self, r: &TickRecord) {
        self.set_time(r.iteration, r.sim_time);
        let t = r.translation;
        self.scalar("plots/translation/U", t[0]);
        self.scalar("plots/translation/V", t[1]);
        self.scalar("plots/translation/W", t[2]);
        self.scalar("plots/rotation/A", r.rotation.a);
        self.scalar("plots/rotation/B", r.rotation.b);
        self.scalar("plots/task/norm", r.task_norm());
        self.scalar("plots/angle/deg", r.angle_deg);
        if let Some([x, y]) = r.foe {
            self.scalar("plots/foe/x", x);
            self.scalar("plots/foe/y", y);
        }
        if let Some([x, y]) = r.foe_true {
            self.scalar("plots/foe_true/x", x);
            self.scalar("plots/foe_true/y", y);
        }
        if let Some(a) = r.affine {
            for (i, v) in a.iter().enumerate() {
                self.scalar(&format!("plots/affine/a{}", i + 1), *v);
            }
        }
        if let Some(it) = r.inv_tau {
            if it != 0.0 {
                self.scalar("plots/tau/tau_c", 1.0 / it);
            }
        }
        if let Some(t) = r.tau_c_true {
            self.scalar("plots/tau/tau_c_true", t);
        }
        if let Some(code) = r.degeneracy {
            self.event(&format!(
                "iteration {}: degenerate observation: {code}",
                r.iteration
            ));
        }
    }

    /// Logs the true angle after the last iteration (at the current time).
    pub fn log_final_angle(&self, angle_deg: f64) {
        self.scalar("plots/angle/deg", angle_deg);
    }

    /// Logs a text event at the current time.
    pub fn event(&self, text: &str) {
        self.log("events", &rerun::TextLog::new(text.to_string()));
    }

    /// Flushes everything to disk, rewrites the file with deterministic ids
    /// (see `src/record/determinism.rs`) and gives it its name. Returns the first logging
    /// error, if any, as a warning for the user; so is a file that could not
    /// be rewritten (it is then kept as the SDK wrote it: complete, but not
    /// byte-identical from run to run).
    pub fn finish(mut self) -> Result<Option<String>, RecordError> {
        let err = |m: String| RecordError {
            path: self.path.clone(),
            message: m,
        };
        if self.memory.is_some() {
            // The file's blueprint, from the data (`take` below flushes).
            self.send_blueprint();
        }
        let messages = match &self.memory {
            Some(storage) => Some(storage.take()),
            None => {
                self.rec.flush_blocking().map_err(|e| err(e.to_string()))?;
                None
            }
        };
        self.rec.disconnect();
        let mut warnings = Vec::new();
        if let Some(e) = self.first_error.borrow_mut().take() {
            warnings.push(format!(
                "{}: some data could not be recorded: {e}",
                self.path.display()
            ));
        }
        let bytes = match messages {
            Some(m) => determinism::canonical_rrd_from(m, &self.recording_id)
                .map_err(|e| err(format!("cannot encode recording: {e}")))?,
            None => match determinism::canonical_rrd(&self.partial, &self.recording_id) {
                Ok(bytes) => bytes,
                Err(e) => {
                    warnings.push(format!(
                        "{}: recording kept as written, not made deterministic: {e}",
                        self.path.display()
                    ));
                    std::fs::read(&self.partial)
                        .map_err(|e| err(format!("cannot write recording: {e}")))?
                }
            },
        };
        std::fs::write(&self.partial, bytes)
            .map_err(|e| err(format!("cannot write recording: {e}")))?;
        std::fs::rename(&self.partial, &self.path)
            .map_err(|e| err(format!("cannot write recording: {e}")))?;
        self.committed = true;
        Ok((!warnings.is_empty()).then(|| warnings.join("; ")))
    }
}

impl Drop for Recorder {
    /// A recorder dropped before [`Recorder::finish`] (a failed run)
    /// removes its partial file.
    fn drop(&mut self) {
        if !self.committed {
            self.rec.disconnect();
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}
