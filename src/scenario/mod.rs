//! Scenario files: TOML descriptions of one experiment each.
//!
//! A scenario names a world (`kinematic` or `robot`), a control law and the
//! parameters of every part of the pipeline. Every section uses
//! `deny_unknown_fields` and documented defaults (see `docs/scenarios.md`).
//! The scenarios under `scenarios/` are embedded in the binary ([`builtin`])
//! so that running one by name works from any directory.
//!
//! Errors name the file, line, column and field ([`InputError`]).
//! [`validate`] checks a loaded scenario whole (every section, the law against
//! the estimator, the URDF and start pose) and returns the
//! [`ValidatedScenario`] that runs need, before any output file is opened.

pub mod budget;
pub mod builtin;
mod locate;
mod sections;
mod validated;

pub use locate::InputError;
pub use sections::{CameraConfig, Meta, WorldKind};
pub use validated::{robot_input_error, validate, ValidatedScenario};

use crate::control::LawConfig;
use crate::detect::DetectionConfig;
use crate::error::FieldError;
use crate::motion::EstimatorConfig;
use crate::robot::RobotConfig;
use crate::scene::SceneConfig;
use crate::servo::ControlConfig;
use crate::world::{KinematicConfig, RobotLoopConfig};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A whole scenario, as read from TOML.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// `[scenario]`: name, description, world, seed.
    pub scenario: Meta,
    /// `[law]`: which law and its gain.
    pub law: LawConfig,
    /// `[control]`: mode, iterations, convergence.
    #[serde(default)]
    pub control: ControlConfig,
    /// `[camera]`: image size and field of view.
    #[serde(default)]
    pub camera: CameraConfig,
    /// `[kinematic]`: the §6.1 world (used when `world = "kinematic"`).
    #[serde(default)]
    pub kinematic: KinematicConfig,
    /// `[robot_loop]`: translation and timing of the robot world.
    #[serde(default)]
    pub robot_loop: RobotLoopConfig,
    /// `[robot]`: the arm (URDF, start pose, drive).
    #[serde(default)]
    pub robot: RobotConfig,
    /// `[scene]`: floor, clutter and the pulled box.
    #[serde(default)]
    pub scene: SceneConfig,
    /// `[estimator]`: how the FOE or the affine parameters are measured.
    #[serde(default)]
    pub estimator: EstimatorConfig,
    /// `[detection]`: moving-object detection of §6.3 (robot world); off
    /// unless the section is present.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detection: Option<DetectionConfig>,
}

impl Scenario {
    /// Checks every section; the error's field is the full dotted path.
    pub fn validate(&self) -> Result<(), FieldError> {
        self.scenario
            .validate()
            .map_err(|e| e.in_section("scenario"))?;
        self.law.validate().map_err(|e| e.in_section("law"))?;
        self.control
            .validate()
            .map_err(|e| e.in_section("control"))?;
        self.camera.validate().map_err(|e| e.in_section("camera"))?;
        if self.scenario.world == WorldKind::Kinematic {
            self.kinematic
                .validate()
                .map_err(|e| e.in_section("kinematic"))?;
        }
        Ok(())
    }

    /// The scenario with every default filled in, as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot serialise: {e}\n"))
    }
}

/// A scenario together with where it came from.
#[derive(Debug, Clone)]
pub struct LoadedScenario {
    /// The parsed, validated scenario.
    pub scenario: Scenario,
    /// Where it came from, for messages (a path, or `builtin:NAME`).
    pub source: String,
    /// Directory that relative paths inside the scenario are resolved from
    /// (the file's directory; the crate root for built-ins).
    pub base_dir: PathBuf,
    /// The original text.
    pub text: String,
}

/// Parses and validates scenario text; `source` names it in errors.
pub fn parse(text: &str, source: &str) -> Result<Scenario, InputError> {
    let scenario: Scenario =
        toml::from_str(text).map_err(|e| InputError::from_toml(source, text, &e))?;
    scenario
        .validate()
        .map_err(|e| InputError::from_field(source, text, &e))?;
    Ok(scenario)
}

/// A built-in or a file, read as text: what the loaders of scenarios and
/// sweeps share.
#[derive(Debug, Clone)]
pub struct NamedText {
    /// The text.
    pub text: String,
    /// Where it came from, for messages (a path, or `builtin:NAME`).
    pub source: String,
    /// The directory relative paths inside it resolve from (the file's; the
    /// crate root for built-ins).
    pub base_dir: PathBuf,
}

/// Reads `name_or_path`: the built-in `get` returns, else the file. `what`
/// names the kind in the error (`scenario`, `sweep`), `list` the command
/// that lists the built-ins, `names` their names.
pub fn read_named(
    name_or_path: &str,
    get: impl Fn(&str) -> Option<&'static str>,
    names: &[&str],
    what: &str,
    list: &str,
) -> Result<NamedText, InputError> {
    if let Some(text) = get(name_or_path) {
        return Ok(NamedText {
            text: text.to_string(),
            source: format!("builtin:{name_or_path}"),
            base_dir: PathBuf::from(env!("CARGO_MANIFEST_DIR")),
        });
    }
    let path = Path::new(name_or_path);
    let text = std::fs::read_to_string(path).map_err(|e| {
        let hint = if !name_or_path.contains('/') && !name_or_path.ends_with(".toml") {
            format!(
                " (not a built-in {what} either; `{list}` shows them: {})",
                names.join(", ")
            )
        } else {
            String::new()
        };
        InputError::plain(name_or_path, format!("cannot read {what} file: {e}{hint}"))
    })?;
    Ok(NamedText {
        text,
        source: path.display().to_string(),
        base_dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
    })
}

/// Loads a scenario by built-in name or by path.
pub fn load(name_or_path: &str) -> Result<LoadedScenario, InputError> {
    let n = read_named(
        name_or_path,
        builtin::get,
        &builtin::names(),
        "scenario",
        "dynservo list",
    )?;
    let scenario = parse(&n.text, &n.source)?;
    Ok(LoadedScenario {
        scenario,
        source: n.source,
        base_dir: n.base_dir,
        text: n.text,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_parses() {
        for name in builtin::names() {
            load(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }

    #[test]
    fn every_file_in_scenarios_is_builtin() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
        for entry in std::fs::read_dir(dir).unwrap() {
            let p = entry.unwrap().path();
            if p.extension().is_some_and(|e| e == "toml") {
                let stem = p.file_stem().unwrap().to_str().unwrap().to_string();
                let text = std::fs::read_to_string(&p).unwrap();
                assert_eq!(
                    builtin::get(&stem),
                    Some(text.as_str()),
                    "{stem} not embedded"
                );
            }
        }
    }

    #[test]
    fn unknown_field_names_line_and_column() {
        let text = "[scenario]\nname = \"x\"\n\n[law]\nname = \"foe\"\nlambda = 0.2\nlamda = 3\n";
        let e = parse(text, "f.toml").unwrap_err();
        assert_eq!((e.line, e.column), (Some(7), Some(1)), "{e}");
        assert!(e.to_string().contains("lamda"), "{e}");
    }

    #[test]
    fn invalid_value_is_located() {
        let text = "[scenario]\nname = \"x\"\n[law]\nname = \"foe\"\nlambda = -1.0\n";
        let e = parse(text, "f.toml").unwrap_err();
        assert_eq!(e.field.as_deref(), Some("law.lambda"));
        assert_eq!((e.line, e.column), (Some(5), Some(10)), "{e}");
        let s = e.to_string();
        assert!(s.starts_with("f.toml:5:10:"), "{s}");
    }

    #[test]
    fn nested_array_element_is_located() {
        let text = "[scenario]\nname = \"x\"\n[law]\nname = \"vel22\"\nlambda = 0.1\n[kinematic]\nt0 = [1.0, nan, 2.0]\n";
        let e = parse(text, "f.toml").unwrap_err();
        assert_eq!(e.field.as_deref(), Some("kinematic.t0[1]"));
        assert_eq!((e.line, e.column), (Some(7), Some(12)), "{e}");
    }
}
