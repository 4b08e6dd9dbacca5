//! The [`World`] trait: what the control loop needs of a simulation.

use super::ControlMode;
use crate::camera::{FocalPoint, Pose};
use crate::observation::{Degeneracy, Observation, ObservationKind, PanTilt};
use std::collections::BTreeMap;
use std::fmt;

/// The ground truth of a world at one instant (never shown to the law).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// The translation `T = (U, V, W)` in the camera frame (Eq. 2): focal
    /// units per unit time in the kinematic world, m/s in the robot world.
    pub translation: [f64; 3],
    /// The camera pose (optical frame: x right, y down, z along the optical
    /// axis) in the world frame. In the kinematic world the position is in
    /// focal units and the world frame is the camera frame at tick 0.
    pub camera_pose: Pose,
    /// Depth of the scene along the optical axis (the `Z0` of Eq. 13), in
    /// the units of the translation's length; `None` when the axis meets
    /// nothing.
    pub depth: Option<f64>,
}

impl Truth {
    /// Angle between the translation and the optical axis, degrees.
    pub fn angle_deg(&self) -> f64 {
        super::angle_to_axis_deg(self.translation)
    }

    /// The true time to contact `τc = Z0 / W` (Eq. 17), when the camera
    /// approaches the surface on its axis (`W > 0`).
    pub fn tau_c(&self) -> Option<f64> {
        let w = self.translation[2];
        self.depth.filter(|_| w > 0.0).map(|z| z / w)
    }

    /// The true FOE `(U/W, V/W)` in focal units, when `W ≠ 0` (for `W < 0`
    /// it is the focus of contraction).
    pub fn foe(&self) -> Option<[f64; 2]> {
        let [u, v, w] = self.translation;
        (w != 0.0).then(|| [u / w, v / w])
    }
}

/// What a world observed for one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Observed {
    /// Simulated time at the start of the observation.
    pub sim_time: f64,
    /// The truth when the observation started (first image of the pair).
    pub truth: Truth,
    /// The observation for the law, or why there is none.
    pub observation: Result<Observation, Degeneracy>,
    /// An FOE measured besides the observation (the robot world's sign-count
    /// FOE, computed for every estimator), for the records.
    pub foe: Option<FocalPoint>,
}

/// Why a world stopped the run on its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WorldStop {
    /// The camera came closer to the floor than allowed.
    TooClose,
    /// The actuated joint of this index reached a position limit.
    JointLimit(usize),
}

/// The world could not go on (physics or renderer failure): the run fails.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldError(pub String);

impl fmt::Display for WorldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for WorldError {}

/// A simulated world the alignment task runs in.
///
/// A tick of [`super::ControlLoop`] is: [`World::observe`] (the world takes
/// its observation with `present` rotation kept on), the law's command,
/// the sinks, [`World::apply`] for one control period, then
/// [`World::stop`] and [`World::truth`] for the stop and convergence rules.
pub trait World {
    /// The kind of observation this world delivers, or `None` when it
    /// computes whichever kind the law needs (the kinematic world). Checked
    /// against the law before the run starts.
    fn delivers(&self) -> Option<ObservationKind>;

    /// Takes one observation. `present` is the rotation kept on while it is
    /// taken (zero in discrete control); `mode` lets a world withdraw the
    /// rotation physically before observing (the robot's settle time).
    fn observe(
        &mut self,
        needs: ObservationKind,
        present: PanTilt,
        mode: ControlMode,
    ) -> Result<Observed, WorldError>;

    /// The time over which an acceleration command is integrated into the
    /// rotation held next (one tick in the kinematic world; the pair plus
    /// the control period in the robot world).
    fn command_period(&self) -> f64;

    /// The largest pan/tilt rate the actuator accepts, if any: larger
    /// commands are scaled down keeping their direction.
    fn max_rotation_rate(&self) -> Option<f64> {
        None
    }

    /// Holds the rotation `w` for one control period.
    fn apply(&mut self, w: PanTilt) -> Result<(), WorldError>;

    /// The ground truth now.
    fn truth(&self) -> Truth;

    /// Whether the world has stopped the run (too close, joint limit).
    fn stop(&self) -> Option<WorldStop> {
        None
    }

    /// World-specific figures for the run summary (JSON).
    fn summary(&self) -> BTreeMap<String, serde_json::Value> {
        BTreeMap::new()
    }
}
