//! The scenario section `[robot]`: which URDF, which link is the camera, the
//! start pose, how the arm is driven and the physics step.

use crate::error::{finite, positive, FieldError};
use serde::{Deserialize, Serialize};

/// The value of `urdf` that selects the embedded `assets/afma6.urdf`.
pub const BUILTIN_AFMA6: &str = "builtin:afma6";

/// How joint velocities are carried out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Drive {
    /// rapier joint motors (PD on an integrated reference, velocity feed-forward)
    /// on dynamic links under gravity: the camera's motion comes from the
    /// physics step, with a real controller's lag.
    Motor,
    /// The joint positions are integrated exactly (f64) and imposed on the
    /// multibody: the commanded twist is carried out exactly (tests).
    Kinematic,
}

/// Section `[robot]` of a scenario.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// URDF file, relative to the scenario file's directory, or
    /// `"builtin:afma6"` (default) for the embedded AFMA6 model.
    pub urdf: String,
    /// Name of the link whose frame is the camera's optical frame (z forward,
    /// x right, y down). Default `"camera"`.
    pub camera_link: String,
    /// Start joint positions, in chain order from the root (metres for
    /// prismatic joints, radians for revolute joints). Default: camera about
    /// 0.99 m above the floor, looking 31.5° below the horizontal along +x.
    pub q_start: [f64; 6],
    /// `"motor"` (default) or `"kinematic"`.
    pub drive: Drive,
    /// Physics time step in seconds (default 1/120 s: the motors below are
    /// stable and follow the commanded twist within the tested tolerances at
    /// this step; at 1/100 s they lag a new command by one whole step, a
    /// mean error of 10% over the first 0.1 s period, the tested limit).
    pub physics_dt: f64,
    /// Motor position gain, 1/s² (acceleration-based; default 32400, i.e. a
    /// 180 rad/s natural frequency).
    pub motor_kp: f64,
    /// Motor velocity gain, 1/s (default 360: critical damping with `motor_kp`).
    pub motor_kd: f64,
    /// Largest damping λ of the damped least-squares inverse, reached at a
    /// singularity (default 0.05).
    pub pinv_damping: f64,
    /// Smallest singular value of the Jacobian below which damping is applied
    /// (default 0.05); above it the inverse is exact.
    pub pinv_threshold: f64,
    /// Whether gravity (9.81 m/s², world −z) acts (default true).
    pub gravity: bool,
    /// Motor drive only: time (s) the arm is held at `q_start` before the run
    /// starts, so that it has settled under gravity (default 0.5 s).
    pub settle_time: f64,
    /// Friction coefficient of the floor (default 0.8).
    pub floor_friction: f64,
    /// rapier solver iterations per physics step (default 1: the arm is a
    /// reduced-coordinate multibody, and one iteration already holds the
    /// motor tracking and the pulled box within their tested tolerances;
    /// each extra iteration costs about 40 % more time).
    pub solver_iterations: usize,
    /// Whether the arm's links get their URDF collision shapes (default
    /// false: nothing in the experiment touches the arm, the camera's height
    /// above the floor is watched instead, and contacts cost ~25 % per step).
    pub arm_collisions: bool,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            urdf: BUILTIN_AFMA6.to_string(),
            camera_link: "camera".to_string(),
            q_start: [-0.3, 0.0, 0.0, 0.0, 0.55, 0.0],
            drive: Drive::Motor,
            physics_dt: 1.0 / 120.0,
            motor_kp: 32400.0,
            motor_kd: 360.0,
            pinv_damping: 0.05,
            pinv_threshold: 0.05,
            gravity: true,
            settle_time: 0.5,
            floor_friction: 0.8,
            solver_iterations: 1,
            arm_collisions: false,
        }
    }
}

impl RobotConfig {
    /// Checks every field that can be checked without the URDF (joint limits
    /// are checked by [`crate::robot::RobotWorld::new`]).
    pub fn validate(&self) -> Result<(), FieldError> {
        if self.urdf.trim().is_empty() {
            return Err(FieldError::new(
                "urdf",
                "must name a URDF file or `builtin:afma6`",
            ));
        }
        if self.urdf.starts_with("builtin:") && self.urdf != BUILTIN_AFMA6 {
            return Err(FieldError::new(
                "urdf",
                format!(
                    "unknown built-in robot `{}` (known: `{BUILTIN_AFMA6}`)",
                    self.urdf
                ),
            ));
        }
        if self.camera_link.trim().is_empty() {
            return Err(FieldError::new("camera_link", "must not be empty"));
        }
        for (i, q) in self.q_start.iter().enumerate() {
            finite(&format!("q_start[{i}]"), *q)?;
        }
        positive("physics_dt", self.physics_dt)?;
        if self.physics_dt > 0.05 {
            return Err(FieldError::new(
                "physics_dt",
                format!("must be at most 0.05 s (got {})", self.physics_dt),
            ));
        }
        positive("motor_kp", self.motor_kp)?;
        positive("motor_kd", self.motor_kd)?;
        finite("pinv_damping", self.pinv_damping)?;
        if self.pinv_damping < 0.0 {
            return Err(FieldError::new("pinv_damping", "must be >= 0"));
        }
        positive("pinv_threshold", self.pinv_threshold)?;
        finite("settle_time", self.settle_time)?;
        if !(0.0..=10.0).contains(&self.settle_time) {
            return Err(FieldError::new("settle_time", "must be in [0, 10] s"));
        }
        if !(1..=32).contains(&self.solver_iterations) {
            return Err(FieldError::new("solver_iterations", "must be in 1..=32"));
        }
        finite("floor_friction", self.floor_friction)?;
        if self.floor_friction < 0.0 {
            return Err(FieldError::new("floor_friction", "must be >= 0"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip_through_toml() {
        let c = RobotConfig::default();
        c.validate().unwrap();
        let text = toml::to_string(&c).unwrap();
        let back: RobotConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, c);
        let partial: RobotConfig =
            toml::from_str("drive = \"kinematic\"\nphysics_dt = 0.002").unwrap();
        assert_eq!(partial.drive, Drive::Kinematic);
        assert_eq!(partial.physics_dt, 0.002);
        assert_eq!(partial.camera_link, "camera");
    }

    #[test]
    fn bad_fields_are_named() {
        assert!(toml::from_str::<RobotConfig>("bogus = 1").is_err());
        assert!(toml::from_str::<RobotConfig>("drive = \"teleport\"").is_err());
        let mut c = RobotConfig {
            physics_dt: 0.0,
            ..Default::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "physics_dt");
        c = RobotConfig {
            q_start: [0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0],
            ..Default::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "q_start[2]");
        c = RobotConfig {
            urdf: "builtin:puma".into(),
            ..Default::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "urdf");
        c = RobotConfig {
            pinv_damping: -1.0,
            ..Default::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "pinv_damping");
    }
}
