//! [`ValidatedScenario`]: a scenario whose every section, cross-field rule
//! and robot description has been checked, before any output file exists.

use super::{InputError, LoadedScenario, WorldKind};
use crate::camera::Intrinsics;
use crate::control::Law;
use crate::error::FieldError;
use crate::observation::ObservationKind;
use crate::robot::{RobotError, RobotModel};

/// A scenario that passed [`validate`]; only validation makes one.
#[derive(Debug, Clone)]
pub struct ValidatedScenario {
    loaded: LoadedScenario,
    law: Law,
    camera: Intrinsics,
    /// Robot world: the URDF as loaded and placed, and the start pose
    /// (solved from `[robot.start]`, or `q_start`, or the default), which
    /// the world is built from without reading the file again.
    robot: Option<(RobotModel, Vec<f64>)>,
}

impl ValidatedScenario {
    /// The scenario with where it came from.
    pub fn loaded(&self) -> &LoadedScenario {
        &self.loaded
    }

    /// The scenario.
    pub fn scenario(&self) -> &super::Scenario {
        &self.loaded.scenario
    }

    /// The configured law.
    pub fn law(&self) -> &Law {
        &self.law
    }

    /// The camera intrinsics.
    pub fn camera(&self) -> Intrinsics {
        self.camera
    }

    /// Robot world: the loaded, placed robot and its checked start pose
    /// (joint positions, chain order). `None` in the kinematic world.
    pub fn robot(&self) -> Option<(&RobotModel, &[f64])> {
        self.robot.as_ref().map(|(m, q)| (m, q.as_slice()))
    }
}

/// Maps a robot error to an input error located in the scenario (config
/// fields, at their dotted path under `robot`) or in the URDF (its own file
/// and position, reported at the scenario's `robot.urdf`).
pub fn robot_input_error(loaded: &LoadedScenario, e: &RobotError) -> InputError {
    let f = match e.as_field_error() {
        Some(f) => f.in_section("robot"),
        None => FieldError::new("robot.urdf", e.to_string()),
    };
    InputError::from_field(&loaded.source, &loaded.text, &f)
}

/// Checks the whole scenario: every section, the law against the world's
/// observation (the estimator's method in the robot world), and, for robot
/// scenarios, the URDF, the camera link, `q_start` against the joint limits
/// and a start pose that looks down at the floor; last, the run's
/// worst-case work against the budgets of [`super::budget`]. Opens no
/// output file.
pub fn validate(loaded: LoadedScenario) -> Result<ValidatedScenario, InputError> {
    let at = |e: FieldError| InputError::from_field(&loaded.source, &loaded.text, &e);
    let sc = &loaded.scenario;
    sc.validate().map_err(at)?;
    let law = Law::new(&sc.law).map_err(|e| at(e.in_section("law")))?;
    let camera = sc
        .camera
        .intrinsics()
        .map_err(|e| at(e.in_section("camera")))?;
    let mut robot = None;
    if sc.scenario.world == WorldKind::Robot {
        sc.robot_loop
            .validate()
            .map_err(|e| at(e.in_section("robot_loop")))?;
        sc.estimator
            .validate()
            .map_err(|e| at(e.in_section("estimator")))?;
        let kind = law.kind();
        let have = sc.estimator.method.delivers();
        if !kind.needs().satisfied_by(have) {
            let want = match kind.needs() {
                ObservationKind::Foe => "\"foe\"",
                _ => "\"affine\" or \"robust\"",
            };
            return Err(at(FieldError::new(
                "estimator.method",
                format!(
                    "the {} law ({}) needs {}, but method \"{}\" delivers {}: use method = {want}",
                    kind.name(),
                    kind.equation(),
                    kind.needs().describe(),
                    sc.estimator.method.name(),
                    have.describe()
                ),
            )));
        }
        crate::scene::Scene::from_config(&sc.scene).map_err(|e| at(e.in_section("scene")))?;
        if let Some(d) = &sc.detection {
            d.validate().map_err(|e| at(e.in_section("detection")))?;
        }
        sc.robot.validate().map_err(|e| at(e.in_section("robot")))?;
        let model = RobotModel::load(&sc.robot, &loaded.base_dir)
            .map_err(|e| robot_input_error(&loaded, &e))?;
        if let Some(st) = &sc.robot.start {
            // Checked before the inverse kinematics: the same rule as the
            // solved pose's below, on the asked one.
            if sc.robot_loop.scene_at_gaze && st.look_down_deg.to_radians().sin() <= 1e-3 {
                let mut e = crate::world::looking_down_error();
                e.field = "robot.start.look_down_deg".into();
                return Err(at(e));
            }
        }
        let q_start = model
            .start_for(&sc.robot)
            .map_err(|e| robot_input_error(&loaded, &e))?;
        if sc.robot_loop.scene_at_gaze {
            let axis = model.chain.forward(&q_start).optical_axis();
            if axis.z >= -1e-3 {
                let mut e = crate::world::looking_down_error();
                if sc.robot.start.is_some() {
                    e.field = "robot.start.look_down_deg".into();
                }
                return Err(at(e));
            }
        }
        robot = Some((model, q_start));
    }
    // The products of the fields checked above: the run's worst-case work.
    super::budget::check(sc, &loaded.text).map_err(at)?;
    Ok(ValidatedScenario {
        loaded,
        law,
        camera,
        robot,
    })
}
