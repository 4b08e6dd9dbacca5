//! The JSON summary of a run (`run --json`), as a [`Sink`].

use crate::servo::{RunOutcome, Sink, TickRecord, World};
use serde::Serialize;
use std::collections::BTreeMap;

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
    /// The recording written (empty when none).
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

/// Fills a [`Summary`] from the run's outcome and the world's own figures
/// ([`World::summary`]) when the run finishes.
#[derive(Debug, Clone)]
pub struct SummarySink {
    summary: Summary,
    finished: bool,
}

impl SummarySink {
    /// A sink for the run of scenario `scenario` with `law` in `world` and
    /// `mode`, recorded to `recording` (empty: none).
    pub fn new(scenario: &str, law: &str, world: &str, mode: &str, recording: &str) -> Self {
        Self {
            summary: Summary {
                scenario: scenario.into(),
                law: law.into(),
                world: world.into(),
                mode: mode.into(),
                iterations: 0,
                final_angle_deg: f64::NAN,
                converged: false,
                status: String::new(),
                final_translation: [f64::NAN; 3],
                degenerate_iterations: 0,
                recording: recording.into(),
                extra: BTreeMap::new(),
            },
            finished: false,
        }
    }

    /// The summary, once the run has finished.
    pub fn into_summary(self) -> Option<Summary> {
        self.finished.then_some(self.summary)
    }
}

impl<W: World + ?Sized> Sink<W> for SummarySink {
    fn tick(&mut self, _: &TickRecord, _: &W) {}

    fn finish(&mut self, o: &RunOutcome, world: &W) {
        let s = &mut self.summary;
        s.iterations = o.records.len();
        s.final_angle_deg = o.final_angle_deg;
        s.converged = o.status.converged();
        s.status = o.status.to_string();
        s.final_translation = o.final_translation;
        s.degenerate_iterations = o.degenerate_iterations();
        s.extra = world.summary();
        self.finished = true;
    }
}
