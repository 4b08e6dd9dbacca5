//! Simulation worlds: where observations come from and where commands go.
//!
//! Each world implements [`crate::servo::World`] once, and
//! [`crate::servo::ControlLoop`] runs any law on either:
//!
//! - `kinematic.rs` — [`KinematicWorld`], the report's discrete-time
//!   simulation of §6.1 (exact observations from Eq. 13 / the FOE, Eq. 14
//!   integrated in sub-steps);
//! - `robot.rs` — [`RobotExperiment`], the robot experiment of §6.2
//!   (rendered images, estimators, a physically simulated arm, detection).

mod kinematic;
mod robot;

pub use kinematic::{
    affine_eq13, foe_observation, rotate_translation, DepthModel, KinematicConfig, KinematicWorld,
};
pub use robot::{
    looking_down_error, DetectionOutcome, JointLimitStop, RobotExperiment, RobotLoopConfig,
    RobotReport, RobotSetup, SetupError,
};
