//! Small scenario sections: `[scenario]` and `[camera]`.

use crate::camera::Intrinsics;
use crate::error::FieldError;
use serde::{Deserialize, Serialize};

/// Which world a scenario runs in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WorldKind {
    /// The kinematic simulation of §6.1.
    Kinematic,
    /// The simulated robot experiment of §6.2.
    Robot,
}

/// The `[scenario]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Meta {
    /// Scenario name (also the default recording name).
    pub name: String,
    /// One-line description shown by `dynservo list`, then any detail.
    #[serde(default)]
    pub description: String,
    /// The world (default `kinematic`).
    #[serde(default = "default_world")]
    pub world: WorldKind,
    /// Seed of every random choice (default 1).
    #[serde(default = "default_seed")]
    pub seed: u64,
}

fn default_world() -> WorldKind {
    WorldKind::Kinematic
}

fn default_seed() -> u64 {
    1
}

impl Meta {
    /// The name must be a non-empty file-name-safe string.
    pub fn validate(&self) -> Result<(), FieldError> {
        if self.name.is_empty()
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            return Err(FieldError::new(
                "name",
                format!(
                    "must be non-empty and use only letters, digits, '-' and '_' (got {:?})",
                    self.name
                ),
            ));
        }
        Ok(())
    }

    /// The first line of the description.
    pub fn summary(&self) -> &str {
        self.description.lines().next().unwrap_or("").trim()
    }
}

/// The `[camera]` section: image size and horizontal field of view, square
/// pixels, principal point at the image centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Image width in pixels (default 182, §6.2).
    pub width: usize,
    /// Image height in pixels (default 128, §6.2).
    pub height: usize,
    /// Horizontal field of view in degrees, in (0, 180) (default 35, §6.2).
    pub fov_deg: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            width: 182,
            height: 128,
            fov_deg: 35.0,
        }
    }
}

impl CameraConfig {
    /// Checks size and field of view: each side 1 … 8192 pixels, and at
    /// most [`crate::motion::io::MAX_PIXELS`] pixels in all (2²⁴, e.g.
    /// 4096 × 4096, the largest frame `dynservo estimate` reads): the robot
    /// world holds about 50 bytes per pixel (frames, estimator, detector),
    /// 0.9 GB at that size, and 3.2 GB at 8192 × 8192 (measured).
    pub fn validate(&self) -> Result<(), FieldError> {
        for (f, v) in [("width", self.width), ("height", self.height)] {
            if v == 0 || v > 8192 {
                return Err(FieldError::new(
                    f,
                    format!("must be between 1 and 8192 pixels (got {v})"),
                ));
            }
        }
        let max = crate::motion::io::MAX_PIXELS;
        if self.width * self.height > max {
            return Err(FieldError::new(
                "width",
                format!(
                    "width × height must be at most {max} pixels (e.g. 4096 × 4096; got {} × {} = {})",
                    self.width,
                    self.height,
                    self.width * self.height
                ),
            ));
        }
        let d = crate::error::finite("fov_deg", self.fov_deg)?;
        if !(d > 0.0 && d < 180.0) {
            return Err(FieldError::new(
                "fov_deg",
                format!("must be in (0°, 180°) (got {d})"),
            ));
        }
        Ok(())
    }

    /// The camera intrinsics (pixels).
    pub fn intrinsics(&self) -> Result<Intrinsics, FieldError> {
        Intrinsics::from_hfov(self.width, self.height, self.fov_deg.to_radians())
            .map_err(|e| FieldError::new("fov_deg", e.to_string()))
    }
}
