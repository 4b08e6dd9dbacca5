//! How a run ended: [`RunStatus`], and [`classify`] for runs the world did not stop.

use super::{ControlConfig, TickRecord};
use serde::Serialize;
use std::fmt;

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// The angle stayed below the threshold for the required iterations.
    Converged,
    /// The optical axis ended aligned with the translation backwards
    /// (angle within the threshold of 180°, W < 0): the reversal of Fig. 8.
    Reversed,
    /// `a1 = a4 ≈ 0` while the rotation is not zero and the camera is not
    /// aligned: fixation (Appendix 2).
    Fixation,
    /// The run ended on a degenerate observation (code inside).
    Degenerate(String),
    /// The camera came too close to the floor (robot world).
    TooClose,
    /// A joint reached its limit (robot world; joint index inside).
    JointLimit(usize),
    /// All iterations ran without any of the above.
    MaxIterations,
}

impl RunStatus {
    /// Whether the status counts as converged.
    pub fn converged(&self) -> bool {
        matches!(self, RunStatus::Converged)
    }
}

impl fmt::Display for RunStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RunStatus::Converged => write!(f, "converged"),
            RunStatus::Reversed => write!(f, "reversed"),
            RunStatus::Fixation => write!(f, "fixation"),
            RunStatus::Degenerate(c) => write!(f, "degenerate:{c}"),
            RunStatus::TooClose => write!(f, "too_close"),
            RunStatus::JointLimit(j) => write!(f, "joint_limit:{j}"),
            RunStatus::MaxIterations => write!(f, "max_iterations"),
        }
    }
}

/// Classifies a finished run from its records and its final true angle.
pub fn classify(records: &[TickRecord], final_angle_deg: f64, cfg: &ControlConfig) -> RunStatus {
    let n = (cfg.converged_iterations as usize).max(1);
    let thr = cfg.converged_deg;
    if let Some(last) = records.last() {
        if let Some(code) = last.degeneracy {
            if final_angle_deg >= thr {
                return RunStatus::Degenerate(code.to_string());
            }
        }
    }
    // The final angle plus the last n − 1 observed angles must be below the threshold.
    let tail_ok = records.len() + 1 >= n
        && final_angle_deg < thr
        && records[records.len() + 1 - n..]
            .iter()
            .all(|r| r.angle_deg < thr);
    if tail_ok {
        return RunStatus::Converged;
    }
    if final_angle_deg > 180.0 - thr.max(5.0) {
        return RunStatus::Reversed;
    }
    // Fixation (Appendix 2): the flow at the centre vanishes (a1 = a4 ≈ 0)
    // because a sustained rotation cancels the lateral translation,
    // A ≈ V/Z0, B ≈ −U/Z0, i.e. |Ω| ≈ |(U, V)|/Z0 = tan(angle)/τc, while the
    // camera is not aligned. (A converging run has |a1, a4| ≈ |(U, V)|/Z0.)
    if let (Some(last), Some(inv_tau)) = (records.last(), records.last().and_then(|r| r.inv_tau)) {
        let rot = last.rotation.norm();
        let lateral = final_angle_deg.to_radians().tan().abs() * inv_tau.abs();
        let a = last.affine.map_or(f64::INFINITY, |a| a[0].hypot(a[3]));
        if lateral > 0.0 && a < 0.2 * lateral && rot > 0.5 * lateral && rot < 2.0 * lateral {
            return RunStatus::Fixation;
        }
    }
    RunStatus::MaxIterations
}
