//! The `[scene]` section of a scenario file: what the floor, the clutter and
//! the pulled box look like (§6.2–6.3 of the report), the light, the sensor
//! noise and the acquisition path. Every field has a documented default; the
//! defaults are the `scene-floor` scenario.

use crate::error::{finite, positive, FieldError};
use serde::{Deserialize, Serialize};

/// How a camera frame is acquired.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Acquisition {
    /// Anti-aliased rendering at the output resolution (mipmapped textures,
    /// multisampled edges).
    #[default]
    Direct,
    /// The report's image board (§6.2): digitise at 4× the resolution and
    /// subsample by four without any filtering, i.e. aliased point samples.
    Report,
}

/// Kind of a clutter object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ClutterKind {
    /// A box resting on a face.
    Box,
    /// An upright cylinder.
    Cylinder,
}

/// A procedural value-noise texture (gray-level modulation of an albedo).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TextureConfig {
    /// Size in metres of the finest feature (lattice spacing of the finest
    /// octave). Default 0.01 on the floor (the clutter's and the moving
    /// box's textures have their own defaults).
    pub scale: f64,
    /// Relative contrast: the albedo is `gray * (1 + contrast * n)` with the
    /// noise `n` in [-1, 1]. In [0, 1). Default 0.9.
    pub contrast: f64,
    /// Number of octaves (each twice as coarse as the previous), 1–7. Default 5.
    pub octaves: u32,
    /// Amplitude of each octave relative to the next finer one, in
    /// (0, 4]. Default 0.6 ([`TextureConfig::dense_floor`]: gradient
    /// everywhere at the estimators' scale); above 1 coarse structure dominates.
    pub octave_gain: f64,
}

impl Default for TextureConfig {
    fn default() -> Self {
        Self::dense_floor()
    }
}

impl TextureConfig {
    /// A floor texture with gradient everywhere at the estimators' scale:
    /// contrast 0.9, octave gain 0.6 (finest octaves dominate), 1 cm, 5
    /// octaves. In the default 182×128 view, after the report's σ = 0.75 px
    /// smoothing, at least 3 gray levels/pixel on over 90% of the floor
    /// (the default texture: 6%). Not yet the default: see the lead's issue 4.
    pub fn dense_floor() -> Self {
        Self {
            scale: 0.01,
            contrast: 0.9,
            octaves: 5,
            octave_gain: 0.6,
        }
    }
}

impl TextureConfig {
    /// Checks the texture parameters.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("scale", self.scale)?;
        finite("contrast", self.contrast)?;
        if !(0.0..1.0).contains(&self.contrast) {
            return Err(FieldError::new("contrast", "must be in [0, 1)"));
        }
        positive("octave_gain", self.octave_gain)?;
        if self.octave_gain > 4.0 {
            return Err(FieldError::new("octave_gain", "must be in (0, 4]"));
        }
        if !(1..=7).contains(&self.octaves) {
            return Err(FieldError::new(
                "octaves",
                format!("must be in 1..=7 (got {})", self.octaves),
            ));
        }
        Ok(())
    }
}

/// The floor: a square on the plane z = 0 centred on the world origin.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct FloorConfig {
    /// Half the side of the floor square in metres. Default 3.
    pub half_size: f64,
    /// Coulomb friction coefficient (physics). Default 0.6.
    pub friction: f64,
    /// Mean gray level (0–255) under full light. Default 120.
    pub gray: f64,
    /// Floor texture. Default: 1 cm finest feature, contrast 0.4, 5 octaves,
    /// octave gain 1.5.
    pub texture: TextureConfig,
}

impl Default for FloorConfig {
    fn default() -> Self {
        Self {
            half_size: 3.0,
            friction: 0.6,
            gray: 120.0,
            texture: TextureConfig::default(),
        }
    }
}

/// Clutter: static boxes and cylinders scattered on the floor.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClutterConfig {
    /// Number of objects (0–999). Default 10.
    pub count: u32,
    /// Smallest object size (box side / cylinder diameter and height), metres. Default 0.03.
    pub size_min: f64,
    /// Largest object size, metres. Default 0.12.
    pub size_max: f64,
    /// Darkest gray level (0–255). Default 40.
    pub gray_min: f64,
    /// Brightest gray level (0–255). Default 220.
    pub gray_max: f64,
    /// Kinds drawn uniformly. Default `["box", "cylinder"]`.
    pub kinds: Vec<ClutterKind>,
    /// Centre `[x, y]` of the placement rectangle, metres. Default `[0.03, 0]`.
    pub region_center: [f64; 2],
    /// Half extents `[x, y]` of the placement rectangle, metres. Default `[0.35, 0.4]`.
    pub region_half_extents: [f64; 2],
    /// Friction coefficient of the objects (physics). Default 0.6.
    pub friction: f64,
    /// Texture of the objects (each object uses its own seeded patch).
    /// Default: 6 mm, contrast 0.3, 3 octaves.
    pub texture: TextureConfig,
}

impl Default for ClutterConfig {
    fn default() -> Self {
        Self {
            count: 10,
            size_min: 0.03,
            size_max: 0.12,
            gray_min: 40.0,
            gray_max: 220.0,
            kinds: vec![ClutterKind::Box, ClutterKind::Cylinder],
            region_center: [0.03, 0.0],
            region_half_extents: [0.35, 0.4],
            friction: 0.6,
            texture: TextureConfig {
                scale: 0.006,
                contrast: 0.3,
                octaves: 3,
                octave_gain: 1.5,
            },
        }
    }
}

/// The box pulled across the floor by a cord (§6.3, Fig. 12).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MovingBoxConfig {
    /// Whether the scene has the moving box. Default true.
    pub enabled: bool,
    /// Half extents `[x, y, z]` in metres. Default `[0.05, 0.04, 0.035]`.
    pub half_extents: [f64; 3],
    /// Start position `[x, y]` of the box centre on the floor, metres
    /// (it rests on the floor: z = half height). Default `[0.02, -0.15]`.
    pub start: [f64; 2],
    /// Start yaw about world z in degrees. Default 0.
    pub yaw_deg: f64,
    /// Velocity of the cord's anchor in the world frame, m/s (its z must be 0).
    /// Default `[0, 0.04, 0]` (right to left in the default view).
    pub pull_velocity: [f64; 3],
    /// Cord length in metres (taut at start). Default 0.25.
    pub cord_length: f64,
    /// Mass in kg. Default 0.4.
    pub mass: f64,
    /// Friction coefficient against the floor. Default 0.5.
    pub friction: f64,
    /// Gray level (0–255). Default 190.
    pub gray: f64,
    /// Texture of the box. Default: 8 mm, contrast 0.35, 3 octaves.
    pub texture: TextureConfig,
}

impl Default for MovingBoxConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            half_extents: [0.05, 0.04, 0.035],
            start: [0.02, -0.15],
            yaw_deg: 0.0,
            pull_velocity: [0.0, 0.04, 0.0],
            cord_length: 0.25,
            mass: 0.4,
            friction: 0.5,
            gray: 190.0,
            texture: TextureConfig {
                scale: 0.008,
                contrast: 0.35,
                octaves: 3,
                octave_gain: 1.5,
            },
        }
    }
}

/// The `[scene]` section.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneConfig {
    /// Seed of every random choice (layout, textures, sensor noise). Default 1.
    pub seed: u64,
    /// The floor.
    pub floor: FloorConfig,
    /// The clutter.
    pub clutter: ClutterConfig,
    /// The pulled box.
    pub moving_box: MovingBoxConfig,
    /// Direction towards the light (world frame, need not be unit). Default `[0.4, 0.3, 1]`.
    pub light_dir: [f64; 3],
    /// Ambient fraction of the Lambertian shading, in [0, 1]. Default 0.35.
    pub ambient: f64,
    /// Standard deviation of the additive Gaussian sensor noise in gray
    /// levels (0 = off). Default 0.
    pub noise_sigma: f64,
    /// Acquisition path: `"direct"` or `"report"`. Default `"direct"`.
    pub acquisition: Acquisition,
    /// Colour samples per pixel in `direct` acquisition: 1 or 4
    /// (4 = rotated-grid multisampling of edges). Default 4.
    pub antialias_samples: u32,
}

impl Default for SceneConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            floor: FloorConfig::default(),
            clutter: ClutterConfig::default(),
            moving_box: MovingBoxConfig::default(),
            light_dir: [0.4, 0.3, 1.0],
            ambient: 0.35,
            noise_sigma: 0.0,
            acquisition: Acquisition::Direct,
            antialias_samples: 4,
        }
    }
}

fn gray_level(field: &str, v: f64) -> Result<(), FieldError> {
    finite(field, v)?;
    if (0.0..=255.0).contains(&v) {
        Ok(())
    } else {
        Err(FieldError::new(
            field,
            format!("must be a gray level in [0, 255] (got {v})"),
        ))
    }
}

fn all_finite(field: &str, v: &[f64]) -> Result<(), FieldError> {
    for (i, x) in v.iter().enumerate() {
        finite(&format!("{field}[{i}]"), *x)?;
    }
    Ok(())
}

impl FloorConfig {
    /// Checks the floor parameters.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("half_size", self.half_size)?;
        finite("friction", self.friction)?;
        if self.friction < 0.0 {
            return Err(FieldError::new("friction", "must be >= 0"));
        }
        gray_level("gray", self.gray)?;
        self.texture.validate().map_err(|e| e.in_section("texture"))
    }
}

impl ClutterConfig {
    /// Checks the clutter parameters.
    pub fn validate(&self) -> Result<(), FieldError> {
        if self.count > 999 {
            return Err(FieldError::new(
                "count",
                format!("must be <= 999 (got {})", self.count),
            ));
        }
        positive("size_min", self.size_min)?;
        positive("size_max", self.size_max)?;
        if self.size_max < self.size_min {
            return Err(FieldError::new("size_max", "must be >= size_min"));
        }
        gray_level("gray_min", self.gray_min)?;
        gray_level("gray_max", self.gray_max)?;
        if self.gray_max < self.gray_min {
            return Err(FieldError::new("gray_max", "must be >= gray_min"));
        }
        if self.count > 0 && self.kinds.is_empty() {
            return Err(FieldError::new(
                "kinds",
                "must list at least one kind when count > 0",
            ));
        }
        all_finite("region_center", &self.region_center)?;
        for (i, h) in self.region_half_extents.iter().enumerate() {
            positive(&format!("region_half_extents[{i}]"), *h)?;
        }
        finite("friction", self.friction)?;
        if self.friction < 0.0 {
            return Err(FieldError::new("friction", "must be >= 0"));
        }
        self.texture.validate().map_err(|e| e.in_section("texture"))
    }
}

impl MovingBoxConfig {
    /// Checks the moving-box parameters.
    pub fn validate(&self) -> Result<(), FieldError> {
        for (i, h) in self.half_extents.iter().enumerate() {
            positive(&format!("half_extents[{i}]"), *h)?;
        }
        all_finite("start", &self.start)?;
        finite("yaw_deg", self.yaw_deg)?;
        all_finite("pull_velocity", &self.pull_velocity)?;
        if self.pull_velocity[2] != 0.0 {
            return Err(FieldError::new(
                "pull_velocity[2]",
                "the cord is pulled along the floor: z must be 0",
            ));
        }
        positive("cord_length", self.cord_length)?;
        positive("mass", self.mass)?;
        finite("friction", self.friction)?;
        if self.friction < 0.0 {
            return Err(FieldError::new("friction", "must be >= 0"));
        }
        gray_level("gray", self.gray)?;
        self.texture.validate().map_err(|e| e.in_section("texture"))
    }
}

impl SceneConfig {
    /// Checks the whole section; the error names the offending field by its
    /// dotted path inside `[scene]` (e.g. `floor.texture.scale`).
    pub fn validate(&self) -> Result<(), FieldError> {
        self.floor.validate().map_err(|e| e.in_section("floor"))?;
        self.clutter
            .validate()
            .map_err(|e| e.in_section("clutter"))?;
        if self.moving_box.enabled {
            self.moving_box
                .validate()
                .map_err(|e| e.in_section("moving_box"))?;
        }
        all_finite("light_dir", &self.light_dir)?;
        let l = self.light_dir;
        if l[0] * l[0] + l[1] * l[1] + l[2] * l[2] < 1e-12 {
            return Err(FieldError::new("light_dir", "must not be the zero vector"));
        }
        finite("ambient", self.ambient)?;
        if !(0.0..=1.0).contains(&self.ambient) {
            return Err(FieldError::new("ambient", "must be in [0, 1]"));
        }
        finite("noise_sigma", self.noise_sigma)?;
        if self.noise_sigma < 0.0 {
            return Err(FieldError::new("noise_sigma", "must be >= 0"));
        }
        if !matches!(self.antialias_samples, 1 | 4) {
            return Err(FieldError::new(
                "antialias_samples",
                format!("must be 1 or 4 (got {})", self.antialias_samples),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip_through_toml() {
        let c = SceneConfig::default();
        c.validate().unwrap();
        let s = toml::to_string(&c).unwrap();
        let back: SceneConfig = toml::from_str(&s).unwrap();
        assert_eq!(back, c);
        let partial: SceneConfig =
            toml::from_str("seed = 9\nacquisition = \"report\"\n[floor.texture]\nscale = 0.02\n")
                .unwrap();
        assert_eq!(partial.seed, 9);
        assert_eq!(partial.acquisition, Acquisition::Report);
        assert_eq!(partial.floor.texture.scale, 0.02);
        assert_eq!(partial.floor.texture.octaves, 5);
    }

    #[test]
    #[allow(clippy::field_reassign_with_default)]
    fn unknown_fields_and_bad_values_are_rejected() {
        assert!(toml::from_str::<SceneConfig>("sed = 1").is_err());
        let mut c = SceneConfig::default();
        c.floor.texture.scale = 0.0;
        assert_eq!(c.validate().unwrap_err().field, "floor.texture.scale");
        let mut c = SceneConfig::default();
        c.clutter.size_max = 0.01;
        assert_eq!(c.validate().unwrap_err().field, "clutter.size_max");
        let mut c = SceneConfig::default();
        c.moving_box.pull_velocity[2] = 0.1;
        assert_eq!(
            c.validate().unwrap_err().field,
            "moving_box.pull_velocity[2]"
        );
        let mut c = SceneConfig::default();
        c.light_dir = [0.0; 3];
        assert_eq!(c.validate().unwrap_err().field, "light_dir");
        let mut c = SceneConfig::default();
        c.antialias_samples = 2;
        assert_eq!(c.validate().unwrap_err().field, "antialias_samples");
        let mut c = SceneConfig::default();
        c.noise_sigma = f64::NAN;
        assert_eq!(c.validate().unwrap_err().field, "noise_sigma");
    }
}
