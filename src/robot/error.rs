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
    /// The chain root → camera link has fewer than six actuated joints.
    TooFewJoints {
        /// The file.
        file: String,
        /// The camera link.
        camera_link: String,
        /// The chain found, joint by joint (see [`super::Chain::describe`]).
        chain: String,
        /// Its number of actuated joints.
        found: usize,
    },
    /// The chain's Jacobian never has rank 6: it cannot produce the
    /// translation plus pan and tilt the laws command.
    CannotSteer {
        /// The file.
        file: String,
        /// The chain found.
        chain: String,
        /// The largest smallest-singular-value seen over sampled poses.
        sigma_min: f64,
    },
    /// `q_start` does not have one entry per actuated joint of the chain.
    StartLength {
        /// Entries given.
        found: usize,
        /// The actuated joints of the chain, in order.
        joints: Vec<String>,
    },
    /// A `hold` entry is unusable (names no joint, a joint on the chain, a
    /// fixed joint, or a value outside its limits).
    Hold {
        /// The joint named.
        joint: String,
        /// What is wrong.
        message: String,
    },
    /// The start pose is at a singularity of the camera Jacobian.
    SingularStart {
        /// Smallest singular value there.
        sigma_min: f64,
    },
    /// A start joint position is outside its joint's limits.
    StartOutsideLimits {
        /// Index in `q_start` (0..N).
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
    /// No joint positions inside the limits put the camera at the
    /// `[robot.start]` pose.
    Unreachable {
        /// The pose asked for.
        asked: Box<super::ik::CameraStart>,
        /// The closest pose found.
        closest: Box<super::ik::CameraStart>,
        /// Its position error, mm.
        position_error_mm: f64,
        /// Its orientation error, degrees.
        angle_error_deg: f64,
        /// Smallest singular value of the camera Jacobian there (a pose
        /// reached only at a singularity is refused too).
        sigma_min: f64,
    },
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
            RobotError::StartLength { .. } | RobotError::SingularStart { .. } => {
                Some(FieldError::new("q_start", self.to_string()))
            }
            RobotError::Unreachable { .. } => Some(FieldError::new("start", self.to_string())),
            RobotError::Hold { joint, .. } => {
                Some(FieldError::new(format!("hold.{joint}"), self.to_string()))
            }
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
            RobotError::TooFewJoints { file, camera_link, chain, found } => write!(
                f,
                "{file}: the chain from the root to `{camera_link}` has {found} actuated joint(s), \
                 at least 6 are needed (translation plus pan and tilt): {chain}"
            ),
            RobotError::CannotSteer { file, chain, sigma_min } => write!(
                f,
                "{file}: the chain cannot produce an arbitrary camera twist (translation plus pan \
                 and tilt) anywhere in its joint ranges (largest smallest singular value of its \
                 Jacobian {sigma_min:.2e}): {chain}"
            ),
            RobotError::StartLength { found, joints } => write!(
                f,
                "q_start has {found} entries, the chain has {} actuated joints: {}",
                joints.len(),
                joints.join(", ")
            ),
            RobotError::Hold { joint, message } => write!(f, "hold.{joint}: {message}"),
            RobotError::SingularStart { sigma_min } => write!(
                f,
                "q_start is at a singularity of the camera Jacobian (smallest singular value \
                 {sigma_min:.2e}): move a joint away from it"
            ),
            RobotError::StartOutsideLimits { index, joint, value, lower, upper } => write!(
                f,
                "q_start[{index}] = {value} is outside the limits [{lower}, {upper}] of joint `{joint}`"
            ),
            RobotError::BadCommand(m) => write!(f, "bad robot command: {m}"),
            RobotError::Unreachable { asked, closest, position_error_mm, angle_error_deg, sigma_min }
                if *position_error_mm < 1e-3 && *angle_error_deg < 1e-3 =>
            {
                let [x, y, z] = asked.camera_position;
                write!(
                    f,
                    "the arm reaches the camera pose camera_position = [{x:.4}, {y:.4}, {z:.4}], \
                     look_down_deg = {:.2} only at a singularity of its camera Jacobian (smallest \
                     singular value {sigma_min:.1e} < {:.0e}): move the camera or turn it",
                    asked.look_down_deg,
                    super::ik::MIN_SIGMA
                )
            }
            RobotError::Unreachable { asked, closest, position_error_mm, angle_error_deg, .. } => {
                let p = |s: &super::ik::CameraStart| {
                    format!(
                        "camera_position = [{:.4}, {:.4}, {:.4}], look_down_deg = {:.2}, heading_deg = {:.2}, roll_deg = {:.2}",
                        s.camera_position[0], s.camera_position[1], s.camera_position[2],
                        s.look_down_deg, s.heading_deg, s.roll_deg
                    )
                };
                write!(
                    f,
                    "the arm cannot put the camera at {} inside its joint limits; the closest pose found is {} \
                     ({position_error_mm:.1} mm and {angle_error_deg:.2}° away)",
                    p(asked),
                    p(closest)
                )
            }
        }
    }
}

impl std::error::Error for RobotError {}

impl From<FieldError> for RobotError {
    fn from(e: FieldError) -> Self {
        RobotError::Config(e)
    }
}
