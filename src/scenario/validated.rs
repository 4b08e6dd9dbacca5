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
/// and a start pose that looks down at the floor. Opens no output file.
pub fn validate(loaded: LoadedScenario) -> Result<ValidatedScenario, InputError> {
    let at = |e: FieldError| InputError::from_field(&loaded.source, &loaded.text, &e);
    let sc = &loaded.scenario;
    sc.validate().map_err(at)?;
    let law = Law::new(&sc.law).map_err(|e| at(e.in_section("law")))?;
    let camera = sc
        .camera
        .intrinsics()
        .map_err(|e| at(e.in_section("camera")))?;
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
        let q_start = model
            .start_pose(sc.robot.q_start.as_deref())
            .map_err(|e| robot_input_error(&loaded, &e))?;
        if sc.robot_loop.scene_at_gaze {
            let axis = model.chain.forward(&q_start).optical_axis();
            if axis.z >= -1e-3 {
                return Err(at(crate::world::looking_down_error()));
            }
        }
    }
    Ok(ValidatedScenario {
        loaded,
        law,
        camera,
    })
}
