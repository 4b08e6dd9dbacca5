//! The robot of the report's real experiment (§6.2): a serial arm with N ≥ 6
//! actuated joints between its root and the camera (the AFMA6 gantry of
//! `assets/afma6.urdf`, the Franka Panda and KUKA iiwa of `assets/robots/`,
//! or any URDF) simulated in rapier3d as a multibody with a fixed root,
//! carrying the camera on its wrist.
//!
//! - `builtin`: the robots embedded in the binary (`builtin:NAME`).
//! - `config`: the scenario section `[robot]` ([`RobotConfig`]).
//! - `error`: typed loading errors ([`RobotError`]).
//! - `model`: URDF parsing, validation and the actuated chain ([`RobotModel`]).
//! - `chain`: f64 forward kinematics and Jacobian straight from the URDF
//!   joint chain, independent of rapier.
//! - `visuals`: the links' visual geometry for recording, mesh paths resolved
//!   without ROS.
//! - `visual_mesh`: those visuals as solid triangle meshes ([`VisualMesh`]):
//!   primitives tessellated, STL/COLLADA/OBJ files read.
//! - `ik`: the start pose from the camera (`[robot.start]`, [`CameraStart`]),
//!   solved by damped least squares from deterministic seeds.
//! - `dls`: damped least-squares inverse of the camera Jacobian, the
//!   null-space joint-limit avoidance (N > 6) and the joint-limit scaling.
//! - `world`: [`RobotWorld`], the rapier world (arm, floor, gravity) driven by
//!   camera twists.
//! - `props`: floor clutter and the box pulled by a cord (§6.3).
//!
//! Twist convention everywhere: [`CameraTwist`] holds the linear velocity of
//! the camera origin in the **world** frame (the report's translation `T`,
//! fixed in the world) and the angular velocity in the **camera** frame (the
//! law's rotation, Eqs. 8, 20, 22, about the camera x and y axes).

pub(crate) mod builtin;
pub(crate) mod chain;
pub(crate) mod config;
pub(crate) mod dls;
pub(crate) mod error;
pub(crate) mod ik;
pub(crate) mod inertia;
pub(crate) mod model;
pub(crate) mod props;
pub(crate) mod visual_mesh;
pub(crate) mod visuals;
pub(crate) mod world;

pub use builtin::{BuiltinRobot, BUILTINS};
pub use chain::{pose_from_xyz_rpy, Chain, ChainJoint, JointKind};
pub use config::{CameraMount, Drive, RobotConfig};
pub use dls::{damped_inverse, limit_avoidance, DampedInverse};
pub use error::RobotError;
pub use ik::{solve_start, CameraStart, StartSolution};
pub use model::{HeldJoint, RobotModel};
pub use visual_mesh::VisualMesh;
pub use visuals::{LinkVisuals, VisualGeom, VisualShape};
pub use world::{CameraTwist, RobotWorld, StepReport};
