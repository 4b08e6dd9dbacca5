//! The sweeps shipped under `scenarios/sweeps/`, embedded in the binary.

macro_rules! sweeps {
    ($($name:literal),* $(,)?) => {
        /// `(name, TOML text)` of every built-in sweep, in listing order.
        pub const BUILTIN: &[(&str, &str)] = &[
            $(($name, include_str!(concat!("../../scenarios/sweeps/", $name, ".toml")))),*
        ];
    };
}

sweeps!("basin-robot", "stability-vel20", "noise-robot");

/// The TOML text of a built-in sweep.
pub fn get(name: &str) -> Option<&'static str> {
    BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// Names of all built-in sweeps.
pub fn names() -> Vec<&'static str> {
    BUILTIN.iter().map(|(n, _)| *n).collect()
}
