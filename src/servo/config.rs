//! The `[control]` section: control mode, iterations and convergence rule.

use crate::error::FieldError;
use serde::{Deserialize, Serialize};

/// Whether the rotation is withdrawn while the observation is taken (§6.2.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControlMode {
    /// Rotation withdrawn while observing: the observation holds translation only.
    Discrete,
    /// Rotation kept on: the observation contains the rotation applied during the previous tick.
    Continuous,
}

/// The `[control]` section: how long to run and what counts as converged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    /// `discrete` or `continuous` (default `continuous`).
    pub mode: ControlMode,
    /// Number of iterations (ticks), 1 … 100000 (default 100).
    pub iterations: u32,
    /// Angle between optical axis and translation (degrees) under which the
    /// camera counts as aligned (default 0.5).
    pub converged_deg: f64,
    /// Consecutive iterations below `converged_deg` needed to count as
    /// converged (default 5).
    pub converged_iterations: u32,
    /// Stop the run as soon as it has converged (default false: run all
    /// iterations, as the report's plots do).
    pub stop_when_converged: bool,
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            mode: ControlMode::Continuous,
            iterations: 100,
            converged_deg: 0.5,
            converged_iterations: 5,
            stop_when_converged: false,
        }
    }
}

/// Largest accepted iteration count.
pub const MAX_ITERATIONS: u32 = 100_000;

impl ControlConfig {
    /// Checks the iteration count and thresholds.
    pub fn validate(&self) -> Result<(), FieldError> {
        if self.iterations == 0 || self.iterations > MAX_ITERATIONS {
            return Err(FieldError::new(
                "iterations",
                format!(
                    "must be between 1 and {MAX_ITERATIONS} (got {})",
                    self.iterations
                ),
            ));
        }
        let d = crate::error::positive("converged_deg", self.converged_deg)?;
        if d >= 90.0 {
            return Err(FieldError::new(
                "converged_deg",
                format!("must be below 90° (got {d})"),
            ));
        }
        if self.converged_iterations == 0 || self.converged_iterations > self.iterations {
            return Err(FieldError::new(
                "converged_iterations",
                format!(
                    "must be between 1 and `iterations` (got {})",
                    self.converged_iterations
                ),
            ));
        }
        Ok(())
    }
}
