//! Typed errors of the robot: what is wrong with a URDF file, the `[robot]`
//! section, a start pose or a command. Every variant has a message naming the
//! file, link, joint or field; the caller maps them to exit status 2.

use crate::error::FieldError;
use std::fmt;

/// Why a robot could not be loaded or driven.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotError {
    /// A field of the `[robot]` section (or of a prop) is invalid.
    Config(FieldError),
    /// The URDF file could not be read (missing, unreadable).
    Io {
        /// The file.
        file: String,
        /// The operating system's message.
        message: String,
    },
    /// The URDF is not well-formed XML or not a URDF document.
    Xml {
        /// The file.
        file: String,
        /// Line of the error (1-based), when the parser gives one.
        line: Option<u32>,
        /// Column of the error, when the parser gives one.
        column: Option<u32>,
        /// The parser's message.
        message: String,
    },
    /// The URDF parses but its tree is broken (unknown link, duplicate name,
    /// several roots, a cycle, an unsupported joint type, bad limits).
    Structure {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// No link has the configured camera name.
    NoCameraLink {
        /// The file.
        file: String,
        /// The configured camera link.
        camera_link: String,
        /// The links the file has.
        available: Vec<String>,
    },
    /// The URDF does not have exactly six actuated joints.
    ActuatedJoints {
        /// The file.
        file: String,
        /// The actuated (non-fixed) joints found.
        found: Vec<String>,
    },
    /// An actuated joint does not move the camera link (it is not between the
    /// root and the camera).
    CameraNotOnChain {
        /// The file.
        file: String,
        /// The camera link.
        camera_link: String,
        /// The actuated joints that are not ancestors of the camera link.
        joints: Vec<String>,
    },
    /// A start joint position is outside its joint's limits.
    StartOutsideLimits {
        /// Index in `q_start` (0..6).
        index: usize,
        /// The joint's name.
        joint: String,
        /// The start value (metres or radians).
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// A command given to the world is not usable (non-finite twist, bad duration).
    BadCommand(String),
}

impl RobotError {
    /// The error as a field error of the `[robot]` section when it is one
    /// (`Config`, `StartOutsideLimits`), so the scenario loader can point at
    /// the field.
    pub fn as_field_error(&self) -> Option<FieldError> {
        match self {
            RobotError::Config(f) => Some(f.clone()),
            RobotError::StartOutsideLimits { index, .. } => Some(FieldError::new(
                format!("q_start[{index}]"),
                self.to_string(),
            )),
            _ => None,
        }
    }
}

impl fmt::Display for RobotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RobotError::Config(e) => write!(f, "{e}"),
            RobotError::Io { file, message } => write!(f, "cannot read URDF `{file}`: {message}"),
            RobotError::Xml { file, line, column, message } => match (line, column) {
                (Some(l), Some(c)) => write!(f, "{file}:{l}:{c}: invalid URDF: {message}"),
                (Some(l), None) => write!(f, "{file}:{l}: invalid URDF: {message}"),
                _ => write!(f, "{file}: invalid URDF: {message}"),
            },
            RobotError::Structure { file, message } => write!(f, "{file}: invalid URDF: {message}"),
            RobotError::NoCameraLink { file, camera_link, available } => write!(
                f,
                "{file}: no link named `{camera_link}` (the camera link); links are: {}",
                available.join(", ")
            ),
            RobotError::ActuatedJoints { file, found } => write!(
                f,
                "{file}: the robot must have exactly 6 actuated joints, found {} ({})",
                found.len(),
                found.join(", ")
            ),
            RobotError::CameraNotOnChain { file, camera_link, joints } => write!(
                f,
                "{file}: camera link `{camera_link}` is not moved by actuated joint(s) {} \
                 (the camera must be a descendant of all six actuated joints)",
                joints.join(", ")
            ),
            RobotError::StartOutsideLimits { index, joint, value, lower, upper } => write!(
                f,
                "q_start[{index}] = {value} is outside the limits [{lower}, {upper}] of joint `{joint}`"
            ),
            RobotError::BadCommand(m) => write!(f, "bad robot command: {m}"),
        }
    }
}

impl std::error::Error for RobotError {}

impl From<FieldError> for RobotError {
    fn from(e: FieldError) -> Self {
        RobotError::Config(e)
    }
}
