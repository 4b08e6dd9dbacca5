//! [`Row`]: the result of one case, as stored in the Parquet files, and
//! [`ResultsMeta`], what a results file says about its sweep.

use super::file::ReportConfig;
use super::value::{Cell, Column};
use serde::{Deserialize, Serialize};

/// The angle a run must stay below for [`Row::time_to_2deg_s`], degrees.
pub const WITHIN_DEG: f64 = 2.0;

/// The result of one case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Case id (its index in the sweep's case list).
    pub case_id: u64,
    /// Group label (grid values outside the report's x axis and map).
    pub group: String,
    /// Draw of the random axes.
    pub sample: u32,
    /// Repeat index.
    pub repeat: u32,
    /// One value per swept-value column.
    pub values: Vec<Cell>,
    /// Law (`foe`, `accel`, `vel20`, `vel22`); empty when the case failed
    /// before its scenario was made.
    pub law: String,
    /// Control mode (`discrete`, `continuous`).
    pub mode: String,
    /// World (`kinematic`, `robot`).
    pub world: String,
    /// Run status (`converged`, `max_iterations`, …), or `error` for a case
    /// that could not run (see `error`).
    pub status: String,
    /// Whether the run converged.
    pub converged: bool,
    /// True angle between optical axis and translation at the start, degrees.
    pub initial_angle_deg: Option<f64>,
    /// … and after the last iteration.
    pub final_angle_deg: Option<f64>,
    /// Iterations run.
    pub iterations: Option<u32>,
    /// Simulated time from which the angle stays below 2° to the end, s
    /// (none when it does not end below 2°).
    pub time_to_2deg_s: Option<f64>,
    /// True time to contact at the start (`Z0/W`), s.
    pub tau_c_s: Option<f64>,
    /// Iterations with a degenerate observation.
    pub degenerate_iterations: Option<u32>,
    /// Worst linear twist-tracking error of the drive, m/s (robot world).
    pub max_twist_error_linear: Option<f64>,
    /// Worst angular twist-tracking error of the drive, rad/s (robot world).
    pub max_twist_error_angular: Option<f64>,
    /// Wall time of the case, s (the only column that differs between runs).
    pub wall_time_s: f64,
    /// Why the case could not run: a refused combination, a caught panic,
    /// a run that failed.
    pub error: Option<String>,
}

/// What a results file records about its sweep (Parquet key-value metadata).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultsMeta {
    /// Sweep name.
    pub sweep: String,
    /// One line on what it asks.
    pub description: String,
    /// Fingerprint of the sweep file and its bases, hex.
    pub fingerprint: String,
    /// Number of cases of the whole sweep.
    pub cases: u64,
    /// Swept-value columns.
    pub columns: Vec<Column>,
    /// The `[report]` section.
    pub report: ReportConfig,
    /// The report's x column (resolved default).
    pub x: String,
}
