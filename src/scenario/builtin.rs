//! The scenarios shipped under `scenarios/`, embedded in the binary.

macro_rules! builtins {
    ($($name:literal),* $(,)?) => {
        /// `(name, TOML text)` of every built-in scenario, in listing order.
        pub const BUILTIN: &[(&str, &str)] = &[
            $(($name, include_str!(concat!("../../scenarios/", $name, ".toml")))),*
        ];
    };
}

builtins!(
    "paper-fig7-foe",
    "paper-fig8-accel",
    "paper-fig9-vel20",
    "paper-fig10-vel22",
    "vel20-deep-scene",
    "robot-foe",
    "robot-vel20-discrete",
    "robot-vel20-continuous",
    "robot-vel22-discrete",
    "robot-vel22-continuous",
    "robot-accel",
    "robot-vel22-moving-box",
    "robot-panda-vel22-discrete",
    "robot-iiwa-foe",
    "scene-floor",
    "robot-detect-moving-box",
    "detect-aligned-lateral",
    "detect-aligned-approaching",
    "detect-static",
    "robot-vel22-continuous-filtered",
    "robot-vel22-moving-box-filtered",
    "detect-misaligned-8deg",
);

/// The default scenario run by README's first command.
pub const DEFAULT: &str = "paper-fig10-vel22";

/// The TOML text of a built-in scenario.
pub fn get(name: &str) -> Option<&'static str> {
    BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// Names of all built-in scenarios.
pub fn names() -> Vec<&'static str> {
    BUILTIN.iter().map(|(n, _)| *n).collect()
}
