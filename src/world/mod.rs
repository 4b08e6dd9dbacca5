//! Simulation worlds: where observations come from and where commands go.
//!
//! - [`kinematic`]: the report's discrete-time simulation of §6.1 (exact
//!   observations from Eq. 13 / the FOE, Eq. 14 integrated in sub-steps).
//! - [`robot`]: the robot experiment of §6.2 (rendered images, estimators,
//!   a physically simulated arm).
//!
//! Both share the loop-level configuration ([`ControlConfig`]), the per-tick
//! record ([`TickRecord`]) and the final classification ([`RunStatus`]).

pub mod kinematic;
pub mod robot;
mod status;

pub use status::{classify, RunStatus};

use crate::error::FieldError;
use crate::observation::PanTilt;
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

/// Everything recorded about one iteration, in either world.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TickRecord {
    /// Iteration index, from 0.
    pub iteration: u32,
    /// Simulated time at the start of the iteration, seconds (kinematic: one tick = 1 s).
    pub sim_time: f64,
    /// True translation `(U, V, W)` in the camera frame when observed.
    pub translation: [f64; 3],
    /// The rotation `(A, B)` commanded at this iteration and held until the next.
    pub rotation: PanTilt,
    /// Task function `s − s*` from the observation (zeros when degenerate).
    pub task: [f64; 2],
    /// True angle between translation and optical axis, degrees.
    pub angle_deg: f64,
    /// Observed FOE (focal units), when the law uses it or it was estimated.
    pub foe: Option<[f64; 2]>,
    /// True FOE `(U/W, V/W)` when `W ≠ 0`.
    pub foe_true: Option<[f64; 2]>,
    /// Observed affine parameters, when available.
    pub affine: Option<[f64; 6]>,
    /// Observed `1/τc` (Eq. 17), when available.
    pub inv_tau: Option<f64>,
    /// Degeneracy code of this iteration (`None` when the law produced a command).
    pub degeneracy: Option<&'static str>,
}

impl TickRecord {
    /// Norm of the task function.
    pub fn task_norm(&self) -> f64 {
        self.task[0].hypot(self.task[1])
    }
}

/// Angle between a camera-frame translation and the optical axis, degrees.
/// Zero translation gives 0.
pub fn angle_to_axis_deg(t: [f64; 3]) -> f64 {
    let n = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
    if n == 0.0 || !n.is_finite() {
        return 0.0;
    }
    (t[2] / n).clamp(-1.0, 1.0).acos().to_degrees()
}
