//! The report's four alignment laws, one file each.
//!
//! Every law maps an [`Observation`] (and, for the acceleration law, its own
//! integrated rotation state) to a pan/tilt [`Command`]. A law does not know
//! whether its observation is exact (the kinematic world, §6.1) or measured
//! from images (§4.1, §5.3): the kinematic simulation and the robot loop call
//! exactly this code.
//!
//! | law | file | equation | observation | output |
//! |-----|------|----------|-------------|--------|
//! | [`LawKind::Foe`] | `foe.rs` | Eq. 8 | FOE | angular velocity |
//! | [`LawKind::Accel`] | `accel.rs` | Eq. 18 | a1…a6 | angular acceleration |
//! | [`LawKind::Vel20`] | `vel20.rs` | Eq. 20 | a1…a6 | angular velocity |
//! | [`LawKind::Vel22`] | `vel22.rs` | Eq. 22 | a1…a6 + rotation during observation | angular velocity |

pub mod accel;
pub mod foe;
pub mod vel20;
pub mod vel22;

use crate::camera::FocalPoint;
use crate::error::{positive, FieldError};
use crate::observation::{Degeneracy, Observation, PanTilt};
use serde::{Deserialize, Serialize};

/// Which control law a scenario uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LawKind {
    /// FOE law, Eq. 8.
    Foe,
    /// Angular-acceleration law on a1, a4, Eq. 18 (rejected by the authors).
    Accel,
    /// Angular-velocity law on a1, a4, Eq. 20.
    Vel20,
    /// Angular-velocity law on U/Z0, V/Z0, Eq. 22.
    Vel22,
}

impl LawKind {
    /// The name used in scenario files and outputs.
    pub fn name(&self) -> &'static str {
        match self {
            LawKind::Foe => "foe",
            LawKind::Accel => "accel",
            LawKind::Vel20 => "vel20",
            LawKind::Vel22 => "vel22",
        }
    }

    /// Whether the law consumes FOE observations (otherwise affine ones).
    pub fn uses_foe(&self) -> bool {
        matches!(self, LawKind::Foe)
    }
}

/// The `[law]` section of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LawConfig {
    /// Which law: `foe`, `accel`, `vel20` or `vel22`.
    pub name: LawKind,
    /// Gain λ > 0 of the exponential decay `ė = −λ e` (per unit time).
    pub lambda: f64,
    /// Target FOE `(x*, y*)` in focal units for the FOE law (default: the
    /// image centre, i.e. alignment). Ignored by the affine laws, whose
    /// targets are `a1* = a4* = 0` (or `U_z* = V_z* = 0`).
    #[serde(default)]
    pub target: [f64; 2],
}

impl LawConfig {
    /// Checks λ > 0 and a finite target.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("lambda", self.lambda)?;
        for (i, v) in self.target.iter().enumerate() {
            crate::error::finite(&format!("target[{i}]"), *v)?;
        }
        Ok(())
    }
}

/// What a law asks the actuator to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Hold this angular velocity `(A, B)` until the next command.
    Velocity(PanTilt),
    /// Apply this angular acceleration `(Ȧ, Ḃ)`; the caller integrates it
    /// into the angular velocity (one tick = one unit of time in the
    /// kinematic world).
    Acceleration(PanTilt),
}

impl Command {
    /// The angular velocity to hold for the next `dt`, given the one held so
    /// far: the velocity itself, or `current + acceleration · dt`.
    pub fn velocity_after(&self, current: PanTilt, dt: f64) -> PanTilt {
        match *self {
            Command::Velocity(w) => w,
            Command::Acceleration(acc) => {
                PanTilt::new(current.a + acc.a * dt, current.b + acc.b * dt)
            }
        }
    }
}

/// A law's answer for one observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawOutput {
    /// The command to carry out.
    pub command: Command,
    /// The task function `e = s − s*` (Eq. 3 with M = I) for this observation.
    pub task: [f64; 2],
}

impl LawOutput {
    /// Norm of the task function, `‖s − s*‖`.
    pub fn task_norm(&self) -> f64 {
        self.task[0].hypot(self.task[1])
    }
}

/// A configured control law, ready to be called once per observation.
#[derive(Debug, Clone, PartialEq)]
pub struct Law {
    kind: LawKind,
    lambda: f64,
    target: FocalPoint,
}

impl Law {
    /// Builds the law of a validated configuration.
    pub fn new(cfg: &LawConfig) -> Result<Self, FieldError> {
        cfg.validate()?;
        Ok(Self {
            kind: cfg.name,
            lambda: cfg.lambda,
            target: FocalPoint::new(cfg.target[0], cfg.target[1]),
        })
    }

    /// The law's kind.
    pub fn kind(&self) -> LawKind {
        self.kind
    }

    /// The gain λ.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// Computes the command for one observation. `current` is the angular
    /// velocity being applied now (the acceleration law needs it, Eq. 18; the
    /// other laws ignore it). A degenerate observation is an error value, never
    /// a NaN command.
    pub fn compute(&self, obs: &Observation, current: PanTilt) -> Result<LawOutput, Degeneracy> {
        let out = match (self.kind, obs) {
            (LawKind::Foe, Observation::Foe(f)) => foe::control(f, self.target, self.lambda)?,
            (LawKind::Accel, Observation::Affine(a)) => accel::control(a, current, self.lambda)?,
            (LawKind::Vel20, Observation::Affine(a)) => vel20::control(a, self.lambda)?,
            (LawKind::Vel22, Observation::Affine(a)) => vel22::control(a, self.lambda)?,
            (kind, _) => return Err(Degeneracy::WrongObservation { law: kind.name() }),
        };
        let (Command::Velocity(w) | Command::Acceleration(w)) = out.command;
        if !w.is_finite() || !out.task.iter().all(|v| v.is_finite()) {
            return Err(Degeneracy::NonFinite {
                what: "control command",
            });
        }
        Ok(out)
    }
}

/// The common form of Eqs. 20 and 22: `(A, B)ᵀ = ½ [[0, −τc], [τc, 0]] r`.
pub(crate) fn half_tau_rotation(tau: f64, r: [f64; 2]) -> PanTilt {
    PanTilt::new(0.5 * (-tau * r[1]), 0.5 * (tau * r[0]))
}

/// `1/τc` from an affine observation (Eq. 17), checked positive and finite:
/// the velocity laws multiply by τc, which needs an approaching camera.
pub(crate) fn checked_tau(inv_tau: f64) -> Result<f64, Degeneracy> {
    if !inv_tau.is_finite() {
        return Err(Degeneracy::NonFinite { what: "1/τc" });
    }
    if inv_tau <= 0.0 {
        return Err(Degeneracy::NonPositiveW { value: inv_tau });
    }
    let tau = 1.0 / inv_tau;
    if !tau.is_finite() {
        return Err(Degeneracy::NonFinite { what: "τc" });
    }
    Ok(tau)
}
