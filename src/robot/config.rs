//! The scenario section `[robot]`: which URDF, which link is the camera, the
//! start pose, how the arm is driven and the physics step.

use crate::error::{finite, positive, FieldError};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The value of `urdf` that selects the embedded `assets/afma6.urdf`.
pub const BUILTIN_AFMA6: &str = "builtin:afma6";

/// Where the optical frame (z forward, x right, y down) sits on the camera
/// link: `camera_link_from_optical`, as a URDF `<origin>` would place it.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct CameraMount {
    /// Translation in the camera link's frame, m.
    pub xyz: [f64; 3],
    /// Fixed-axis roll, pitch, yaw in degrees (URDF `rpy`, here in degrees).
    pub rpy_deg: [f64; 3],
}

impl CameraMount {
    /// Checks that every number is finite.
    pub fn validate(&self) -> Result<(), FieldError> {
        for (i, v) in self.xyz.iter().enumerate() {
            finite(&format!("camera_mount.xyz[{i}]"), *v)?;
        }
        for (i, v) in self.rpy_deg.iter().enumerate() {
            finite(&format!("camera_mount.rpy_deg[{i}]"), *v)?;
        }
        Ok(())
    }

    /// The mount as a pose (`camera_link_from_optical`).
    pub fn pose(&self) -> crate::camera::Pose {
        super::chain::pose_from_xyz_rpy(self.xyz, self.rpy_deg.map(f64::to_radians))
    }
}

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
    /// Start joint positions, one per actuated joint on the chain root →
    /// camera link, in chain order (metres for prismatic joints, radians for
    /// revolute joints). Default: the built-in robot's start pose (AFMA6:
    /// camera about 0.99 m above the floor, looking 31.5° below the
    /// horizontal along +x), or the middle of each joint's range for a file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q_start: Option<Vec<f64>>,
    /// `[robot.start]`: the optical frame's start pose (position, look-down
    /// angle, heading, roll), solved for joint positions by inverse
    /// kinematics at validation ([`super::ik::solve_start`]). Exactly one of
    /// `q_start` and `start` may be given; with neither, the robot's
    /// default start is used.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start: Option<super::ik::CameraStart>,
    /// Positions at which joints **off** the camera chain (grippers,
    /// fingers) are held, by joint name; unnamed ones are held at 0.
    pub hold: BTreeMap<String, f64>,
    /// Where the URDF root stands in the world, m (default the origin).
    pub base_xyz: [f64; 3],
    /// Orientation of the URDF root in the world: fixed-axis roll, pitch,
    /// yaw, degrees (default 0).
    pub base_rpy_deg: [f64; 3],
    /// Where the optical frame sits on `camera_link` (default identity: the
    /// link frame is the optical frame).
    pub camera_mount: CameraMount,
    /// `"motor"` (default) or `"kinematic"`.
    pub drive: Drive,
    /// Physics time step in seconds (default 1/120 s: the motors below are
    /// stable and follow the commanded twist within the tested tolerances at
    /// this step; at 1/100 s they lag a new command by one whole step, a
    /// mean error of 10% over the first 0.1 s period, the tested limit).
    pub physics_dt: f64,
    /// Motor position gain, 1/s² (acceleration-based), for every actuated
    /// joint. Default: derived from the arm's structure. A Cartesian arm
    /// (three or more prismatic joints carry the translation, as on the
    /// AFMA6) has nearly decoupled joints: 32400 (a 180 rad/s natural
    /// frequency). An articulated arm (revolute joints carry the
    /// translation: Panda, iiwa, UR, ...) couples every joint's inertia to
    /// the others', and rapier's per-joint motors then let the camera
    /// rotate by several 10⁻² rad/s while it should only translate: 130000
    /// (360 rad/s) with 2 solver iterations brings that below 4·10⁻³ rad/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motor_kp: Option<f64>,
    /// Motor velocity gain, 1/s. Default: critical damping with the
    /// position gain, `2 √kp`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motor_kd: Option<f64>,
    /// Gain of the joint-limit avoidance term projected on the null space
    /// of the camera task, rad/s at a limit (default 0.5): always for N > 6
    /// joints, and for six joints near a limit when `free_roll` frees ω_z.
    pub null_space_gain: f64,
    /// Whether, while a command is applied, the rotation about the optical
    /// axis is left free when the arm is near a singularity or a joint is
    /// in the last 10% of its range (default true). The laws command pan
    /// and tilt only (A, B); freeing C turns a six-joint arm into a
    /// redundant one for the task, and that freedom keeps the joints off
    /// their limits. A pan-tilt-roll wrist otherwise has to swing its pan
    /// and roll by up to 180° to look past the vertical with C = 0. Never
    /// during an image pair: the estimators assume C = 0 there.
    pub free_roll: bool,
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
    /// rapier solver iterations per physics step. Default: derived from
    /// the arm (see `motor_kp`): 1 for a Cartesian arm (the AFMA6: one
    /// iteration holds the motor tracking and the pulled box within their
    /// tested tolerances; each extra iteration costs about 40 % more time),
    /// 2 for an articulated one, whose coupled joints need a second pass.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solver_iterations: Option<usize>,
    /// Rotor inertia added to every actuated joint, as a fraction of the
    /// joint's own inertia `M_kk` in the joint-space mass matrix at the
    /// start pose (MuJoCo's `armature`). Default: derived from the arm's
    /// structure, 0.3 for an articulated arm (its joints' inertias couple,
    /// and rapier's per-joint motors then let the camera drift off the
    /// commanded twist), 0 for a Cartesian one. 0 … 2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub armature_ratio: Option<f64>,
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
            q_start: None,
            start: None,
            hold: BTreeMap::new(),
            base_xyz: [0.0; 3],
            base_rpy_deg: [0.0; 3],
            camera_mount: CameraMount::default(),
            drive: Drive::Motor,
            physics_dt: 1.0 / 120.0,
            motor_kp: None,
            motor_kd: None,
            null_space_gain: 0.5,
            free_roll: true,
            pinv_damping: 0.05,
            pinv_threshold: 0.05,
            gravity: true,
            settle_time: 0.5,
            floor_friction: 0.8,
            solver_iterations: None,
            armature_ratio: None,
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
        if self.urdf.starts_with("builtin:") && super::builtin::find(&self.urdf).is_none() {
            return Err(FieldError::new(
                "urdf",
                format!(
                    "unknown built-in robot `{}` (known: {})",
                    self.urdf,
                    super::builtin::names().join(", ")
                ),
            ));
        }
        if self.camera_link.trim().is_empty() {
            return Err(FieldError::new("camera_link", "must not be empty"));
        }
        for (i, q) in self.q_start.iter().flatten().enumerate() {
            finite(&format!("q_start[{i}]"), *q)?;
        }
        if let Some(start) = &self.start {
            start.validate().map_err(|e| e.in_section("start"))?;
            if self.q_start.is_some() {
                return Err(FieldError::new(
                    "start",
                    "give either q_start (joint positions) or [robot.start] (the camera's pose), not both",
                ));
            }
        }
        for (name, v) in &self.hold {
            finite(&format!("hold.{name}"), *v)?;
        }
        for (i, v) in self.base_xyz.iter().enumerate() {
            finite(&format!("base_xyz[{i}]"), *v)?;
        }
        for (i, v) in self.base_rpy_deg.iter().enumerate() {
            finite(&format!("base_rpy_deg[{i}]"), *v)?;
        }
        self.camera_mount.validate()?;
        positive("physics_dt", self.physics_dt)?;
        // Below 10⁻⁴ s the settle alone (`settle_time / physics_dt` steps)
        // and every period's sub-steps grow without bound.
        let min_dt = crate::scenario::budget::MIN_TIME_STEP;
        if !(min_dt..=0.05).contains(&self.physics_dt) {
            return Err(FieldError::new(
                "physics_dt",
                format!(
                    "must be between {min_dt} s and 0.05 s (got {:?})",
                    self.physics_dt
                ),
            ));
        }
        if let Some(kp) = self.motor_kp {
            positive("motor_kp", kp)?;
        }
        if let Some(kd) = self.motor_kd {
            positive("motor_kd", kd)?;
        }
        finite("null_space_gain", self.null_space_gain)?;
        if !(0.0..=10.0).contains(&self.null_space_gain) {
            return Err(FieldError::new(
                "null_space_gain",
                "must be in [0, 10] rad/s",
            ));
        }
        finite("pinv_damping", self.pinv_damping)?;
        if self.pinv_damping < 0.0 {
            return Err(FieldError::new("pinv_damping", "must be >= 0"));
        }
        positive("pinv_threshold", self.pinv_threshold)?;
        finite("settle_time", self.settle_time)?;
        if !(0.0..=10.0).contains(&self.settle_time) {
            return Err(FieldError::new("settle_time", "must be in [0, 10] s"));
        }
        if self
            .solver_iterations
            .is_some_and(|n| !(1..=32).contains(&n))
        {
            return Err(FieldError::new("solver_iterations", "must be in 1..=32"));
        }
        if let Some(r) = self.armature_ratio {
            finite("armature_ratio", r)?;
            if !(0.0..=2.0).contains(&r) {
                return Err(FieldError::new(
                    "armature_ratio",
                    format!("must be in [0, 2] (got {r})"),
                ));
            }
        }
        finite("floor_friction", self.floor_friction)?;
        if self.floor_friction < 0.0 {
            return Err(FieldError::new("floor_friction", "must be >= 0"));
        }
        Ok(())
    }

    /// `world_from_root`, from `base_xyz` and `base_rpy_deg`.
    pub fn base_pose(&self) -> crate::camera::Pose {
        super::chain::pose_from_xyz_rpy(self.base_xyz, self.base_rpy_deg.map(f64::to_radians))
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
            q_start: Some(vec![0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0]),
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
        c = RobotConfig {
            camera_mount: CameraMount {
                xyz: [0.0, f64::INFINITY, 0.0],
                ..Default::default()
            },
            ..Default::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "camera_mount.xyz[1]");
        let c: RobotConfig =
            toml::from_str("hold = { finger = 0.02 }\nbase_xyz = [1, 2, 3]").unwrap();
        assert_eq!(c.hold["finger"], 0.02);
        assert_eq!(c.base_pose().translation.to_array(), [1.0, 2.0, 3.0]);
    }

    #[test]
    fn physics_dt_is_bounded_below_and_above() {
        let with = |dt: f64| RobotConfig {
            physics_dt: dt,
            ..Default::default()
        };
        for dt in [1e-308, 5e-324, 9.99e-5, 0.0501, f64::INFINITY, f64::NAN] {
            let e = with(dt).validate().unwrap_err();
            assert_eq!(e.field, "physics_dt", "{dt}: {e}");
        }
        let e = with(1e-308).validate().unwrap_err();
        assert!(e.message.contains("between 0.0001 s and 0.05 s"), "{e}");
        for dt in [1e-4, 1e-3, 1.0 / 120.0, 0.05] {
            with(dt).validate().unwrap_or_else(|e| panic!("{dt}: {e}"));
        }
    }
}
