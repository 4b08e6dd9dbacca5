//! The `[detection]` scenario section: every knob of the moving-object
//! detector of §6.3, with its documented default, grouped by the stage it
//! tunes:
//!
//! - `[detection]`: `enabled` and the derivative samples (`gradient_threshold`,
//!   `cell`, the same names and meaning as in `[estimator]`);
//! - `[detection.decision]`: how each sample votes static or moving (the sign
//!   test, the normal-flow residual and its data energy);
//! - `[detection.magnitude]`: the bound on the normal flow's magnitude from the
//!   static scene's depth, and `[detection.magnitude.plane]`, its per-pixel
//!   version from an inverse-depth plane fitted on the pair;
//! - `[detection.mrf]`: the Potts smoothing of the labels;
//! - `[detection.regions]`: which connected moving regions are kept;
//! - `[detection.refine]`: the competing-model refinement of each region;
//! - `[detection.verdict]`: when a region is `approaching` or `receding`;
//! - `[detection.tracking]`: regions associated across pairs into tracks
//!   with an integrated verdict ([`crate::detect::track`]).
//! - `[detection.foe]`: where the FOE of the per-pixel test comes from (the
//!   estimator's, refined, or the image centre; [`crate::detect::background`]).
//!
//! The knobs were flat `[detection]` fields before; an old flat name is an
//! error that names its new place ([`moved_to`]).

use crate::error::{finite, positive, FieldError};
use serde::de::{self, Deserializer, MapAccess, Visitor};
use std::fmt;

/// Detector options (scenario section `[detection]`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DetectionConfig {
    /// Whether the run loop detects moving objects at all (default true).
    pub enabled: bool,
    /// Derivative samples whose gradient magnitude does not exceed this take
    /// no decision (gray levels per pixel, default 2, as the estimator).
    pub gradient_threshold: f64,
    /// Derivative cell size `n` (`n × n × 2`) when the detector computes the
    /// derivatives itself (default 4, as §6.2).
    pub cell: usize,
    /// How each sample votes static or moving.
    pub decision: DecisionConfig,
    /// The magnitude bound on the static scene's normal flow.
    pub magnitude: MagnitudeConfig,
    /// The Potts MRF on the labels.
    pub mrf: MrfConfig,
    /// Which connected moving regions are kept.
    pub regions: RegionsConfig,
    /// The competing-model refinement of every region.
    pub refine: RefineConfig,
    /// When a region is approaching or receding.
    pub verdict: VerdictConfig,
    /// Tracks across pairs.
    pub tracking: crate::detect::track::TrackingConfig,
    /// Where the FOE of the per-pixel test comes from (`[detection.foe]`).
    pub foe: crate::detect::DetectionFoe,
}

/// `[detection.decision]`: the sign test, the normal-flow residual and the
/// data energies each sample contributes.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct DecisionConfig {
    /// Sign test only (no magnitude bound): samples where
    /// `|cos∠(n, p − FOE)|` is below this take no decision: the radial model
    /// predicts almost no normal flow there and a small FOE error flips its
    /// sign (default 0.2). With a magnitude bound these samples decide.
    pub min_alignment_cos: f64,
    /// Sign test only: samples closer than this to the FOE take no decision
    /// (pixels, default 3).
    pub min_foe_distance_px: f64,
    /// Normal-flow residual (distance of the measured normal flow to the
    /// interval allowed for a static point) at which the two labels have equal
    /// data energy, pixels per frame (default 0.2).
    pub residual_threshold_px: f64,
    /// Cap of the static label's data energy, in units of the moving label's
    /// (default 4): one sample cannot outvote its neighbourhood forever.
    pub max_energy: f64,
    /// Gradient magnitude (gray levels per pixel) at which a sample's data
    /// energies carry half their weight: weight `g² / (g² + g_c²)` (default 4).
    pub confidence_gradient: f64,
    /// Radius (samples) of the window over which the data energies are summed
    /// before the MRF (default 2, a 5 × 5 window; 0 = per sample), see
    /// [`crate::detect::data::aggregate`].
    pub support_radius: usize,
}

/// `[detection.magnitude]`: the interval a static point's normal flow must
/// lie in, from the whole-image divergence and the scene's depth.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MagnitudeConfig {
    /// Whether the magnitude bound is applied where the whole-image
    /// divergence is available (default true); without it only the sign test
    /// of `V_n` against `n · (p − FOE)` remains.
    pub enabled: bool,
    /// Nearest plausible depth of the static scene (m, default 0.5; the
    /// `scene-floor` view spans 0.89–1.14 m).
    pub min_depth: f64,
    /// Farthest plausible depth of the static scene (m, default 2.0).
    pub max_depth: f64,
    /// Depth along the optical axis at which the whole-image divergence
    /// `1/τc = W/Z` is taken to be measured (m, default 1.0): the translation
    /// speed estimate is `W ≈ reference_depth / τc`.
    pub reference_depth: f64,
    /// Relative slack on the magnitude interval `[W/Z_max, W/Z_min]`
    /// (default 0.3: the interval is widened by 30% on both ends).
    pub margin: f64,
    /// The per-pixel bound from a fitted inverse-depth plane.
    pub plane: PlaneConfig,
}

/// `[detection.magnitude.plane]`: the per-pixel magnitude bound from the
/// inverse-depth plane fitted on the pair.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlaneConfig {
    /// Whether the static scene's magnitude bound is per pixel, from the
    /// inverse-depth plane fitted on the pair
    /// ([`crate::detect::data::fit_inverse_depth`], default true); otherwise
    /// (or when that fit fails) the global `[min_depth, max_depth]` bound
    /// of `[detection.magnitude]`.
    pub enabled: bool,
    /// How much nearer than the fitted plane a static point may be, as a
    /// fraction of the plane's inverse depth (default 0.3: clutter on the
    /// floor, whose top is at most ~15% nearer at 1 m, plus the derivative
    /// errors of ~1 px displacements).
    pub near_fraction: f64,
    /// How much farther than the fitted plane a static point may be, as a
    /// fraction of its inverse depth (default 0.3).
    pub far_fraction: f64,
    /// Scale of Tukey's biweight on the normal-flow residual in the robust
    /// passes of the plane fit, pixels per frame (default 0.4).
    pub robust_scale_px: f64,
    /// Re-weighted passes of the plane fit, the Tukey scale halving each
    /// pass down to `robust_scale_px` (default 2).
    pub passes: usize,
}

/// `[detection.mrf]`: the Potts MRF on the static/moving labels, solved by ICM.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MrfConfig {
    /// Potts interaction β per disagreeing 8-neighbour, in units of the moving
    /// label's data energy (default 0.5).
    pub beta: f64,
    /// Maximum number of ICM sweeps (stops earlier when no label changes;
    /// default 5).
    pub icm_sweeps: usize,
}

/// `[detection.regions]`: the connected moving regions kept.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RegionsConfig {
    /// Connected moving regions with fewer samples are dropped (pixels,
    /// default 40).
    pub min_pixels: usize,
}

/// `[detection.refine]`: the competing-model refinement of every region
/// ([`crate::detect::refine`]).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RefineConfig {
    /// Passes of the refinement (default 1; 0 = off; a second pass changes
    /// the IoU by ±0.02 on the test scenes).
    pub passes: usize,
    /// Margin (samples) by which a region's band grows its bounding box
    /// (default 6).
    pub margin: usize,
    /// Radius (samples) of the evidence window (default 1).
    pub support_radius: usize,
}

/// `[detection.verdict]`: a region's motion type from its divergence.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct VerdictConfig {
    /// A region is `approaching` (`receding`) when its divergence exceeds
    /// (falls below) the background's by more than this fraction of the
    /// background divergence (default 1: approaching means expanding at least
    /// twice as fast as the static scene, i.e. closing in on the camera at
    /// least as fast as the camera advances; a small region's divergence
    /// carries an error of ~0.005 per frame per 0.1 px of flow error over
    /// 20 px, too much for a finer verdict) …
    pub divergence_ratio: f64,
    /// … and by more than this absolute amount, 1/s (default 0.05).
    pub min_divergence_difference: f64,
}

impl Default for DecisionConfig {
    fn default() -> Self {
        Self {
            min_alignment_cos: 0.2,
            min_foe_distance_px: 3.0,
            residual_threshold_px: 0.2,
            max_energy: 4.0,
            confidence_gradient: 4.0,
            support_radius: 2,
        }
    }
}

impl Default for MagnitudeConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            min_depth: 0.5,
            max_depth: 2.0,
            reference_depth: 1.0,
            margin: 0.3,
            plane: PlaneConfig::default(),
        }
    }
}

impl Default for PlaneConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            near_fraction: 0.3,
            far_fraction: 0.3,
            robust_scale_px: 0.4,
            passes: 2,
        }
    }
}

impl Default for MrfConfig {
    fn default() -> Self {
        Self {
            beta: 0.5,
            icm_sweeps: 5,
        }
    }
}

impl Default for RegionsConfig {
    fn default() -> Self {
        Self { min_pixels: 40 }
    }
}

impl Default for RefineConfig {
    fn default() -> Self {
        Self {
            passes: 1,
            margin: 6,
            support_radius: 1,
        }
    }
}

impl Default for VerdictConfig {
    fn default() -> Self {
        Self {
            divergence_ratio: 1.0,
            min_divergence_difference: 0.05,
        }
    }
}

impl Default for DetectionConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            gradient_threshold: 2.0,
            cell: 4,
            decision: DecisionConfig::default(),
            magnitude: MagnitudeConfig::default(),
            mrf: MrfConfig::default(),
            regions: RegionsConfig::default(),
            refine: RefineConfig::default(),
            verdict: VerdictConfig::default(),
            tracking: Default::default(),
            foe: crate::detect::DetectionFoe::default(),
        }
    }
}

/// The flat `[detection]` names of earlier versions and where each went
/// (relative to `[detection]`).
const MOVED: &[(&str, &str)] = &[
    ("min_alignment_cos", "decision.min_alignment_cos"),
    ("min_foe_distance_px", "decision.min_foe_distance_px"),
    ("residual_threshold_px", "decision.residual_threshold_px"),
    ("max_energy", "decision.max_energy"),
    ("confidence_gradient", "decision.confidence_gradient"),
    ("support_radius", "decision.support_radius"),
    ("magnitude_test", "magnitude.enabled"),
    ("min_depth", "magnitude.min_depth"),
    ("max_depth", "magnitude.max_depth"),
    ("reference_depth", "magnitude.reference_depth"),
    ("magnitude_margin", "magnitude.margin"),
    ("depth_plane", "magnitude.plane.enabled"),
    ("near_fraction", "magnitude.plane.near_fraction"),
    ("far_fraction", "magnitude.plane.far_fraction"),
    ("plane_robust_scale_px", "magnitude.plane.robust_scale_px"),
    ("plane_passes", "magnitude.plane.passes"),
    ("mrf_beta", "mrf.beta"),
    ("icm_sweeps", "mrf.icm_sweeps"),
    ("min_region_pixels", "regions.min_pixels"),
    ("refine_passes", "refine.passes"),
    ("refine_margin", "refine.margin"),
    ("refine_support_radius", "refine.support_radius"),
    ("divergence_ratio", "verdict.divergence_ratio"),
    (
        "min_divergence_difference",
        "verdict.min_divergence_difference",
    ),
];

/// Where a flat `[detection]` field of earlier versions lives now (path
/// relative to `[detection]`), if `old` is one.
pub fn moved_to(old: &str) -> Option<&'static str> {
    MOVED.iter().find(|(o, _)| *o == old).map(|(_, n)| *n)
}

/// The keys `[detection]` accepts.
const FIELDS: &[&str] = &[
    "enabled",
    "gradient_threshold",
    "cell",
    "decision",
    "magnitude",
    "mrf",
    "regions",
    "refine",
    "verdict",
    "tracking",
    "foe",
];

/// A key of `[detection]`; an old flat name or an unknown key is an error
/// raised while the key is read, so that the TOML reader locates it.
#[derive(Clone, Copy)]
enum Key {
    Enabled,
    GradientThreshold,
    Cell,
    Decision,
    Magnitude,
    Mrf,
    Regions,
    Refine,
    Verdict,
    Tracking,
    Foe,
}

impl<'de> serde::Deserialize<'de> for Key {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct KeyVisitor;
        impl Visitor<'_> for KeyVisitor {
            type Value = Key;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a `[detection]` field name")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Key, E> {
                Ok(match v {
                    "enabled" => Key::Enabled,
                    "gradient_threshold" => Key::GradientThreshold,
                    "cell" => Key::Cell,
                    "decision" => Key::Decision,
                    "magnitude" => Key::Magnitude,
                    "mrf" => Key::Mrf,
                    "regions" => Key::Regions,
                    "refine" => Key::Refine,
                    "verdict" => Key::Verdict,
                    "tracking" => Key::Tracking,
                    "foe" => Key::Foe,
                    _ => {
                        return Err(match moved_to(v) {
                            Some(new) => E::custom(format!(
                                "`detection.{v}` moved to `detection.{new}` (the detection knobs are grouped in sub-tables, see docs/scenarios.md)"
                            )),
                            None => E::unknown_field(v, FIELDS),
                        })
                    }
                })
            }
        }
        d.deserialize_identifier(KeyVisitor)
    }
}

impl<'de> serde::Deserialize<'de> for DetectionConfig {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct ConfigVisitor;
        impl<'de> Visitor<'de> for ConfigVisitor {
            type Value = DetectionConfig;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("the `[detection]` table")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut c = DetectionConfig::default();
                let mut seen = [false; FIELDS.len()];
                while let Some(key) = map.next_key::<Key>()? {
                    let i = key as usize;
                    if std::mem::replace(&mut seen[i], true) {
                        return Err(de::Error::duplicate_field(FIELDS[i]));
                    }
                    match key {
                        Key::Enabled => c.enabled = map.next_value()?,
                        Key::GradientThreshold => c.gradient_threshold = map.next_value()?,
                        Key::Cell => c.cell = map.next_value()?,
                        Key::Decision => c.decision = map.next_value()?,
                        Key::Magnitude => c.magnitude = map.next_value()?,
                        Key::Mrf => c.mrf = map.next_value()?,
                        Key::Regions => c.regions = map.next_value()?,
                        Key::Refine => c.refine = map.next_value()?,
                        Key::Verdict => c.verdict = map.next_value()?,
                        Key::Tracking => c.tracking = map.next_value()?,
                        Key::Foe => c.foe = map.next_value()?,
                    }
                }
                Ok(c)
            }
        }
        d.deserialize_struct("DetectionConfig", FIELDS, ConfigVisitor)
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), FieldError> {
    if finite(field, v)? < 0.0 {
        return Err(FieldError::new(field, format!("must be ≥ 0 (got {v})")));
    }
    Ok(())
}

fn at_most(field: &str, v: usize, max: usize) -> Result<(), FieldError> {
    if v > max {
        return Err(FieldError::new(field, format!("must be ≤ {max} (got {v})")));
    }
    Ok(())
}

impl DecisionConfig {
    /// Checks every field; the error names it relative to the table.
    pub fn validate(&self) -> Result<(), FieldError> {
        let c = finite("min_alignment_cos", self.min_alignment_cos)?;
        if !(0.0..1.0).contains(&c) {
            return Err(FieldError::new(
                "min_alignment_cos",
                format!("must be in [0, 1) (got {c})"),
            ));
        }
        non_negative("min_foe_distance_px", self.min_foe_distance_px)?;
        positive("residual_threshold_px", self.residual_threshold_px)?;
        if positive("max_energy", self.max_energy)? < 1.0 {
            return Err(FieldError::new(
                "max_energy",
                format!("must be ≥ 1 (got {})", self.max_energy),
            ));
        }
        non_negative("confidence_gradient", self.confidence_gradient)?;
        at_most("support_radius", self.support_radius, 16)
    }
}

impl MagnitudeConfig {
    /// Checks every field; the error names it relative to the table.
    pub fn validate(&self) -> Result<(), FieldError> {
        let zmin = positive("min_depth", self.min_depth)?;
        let zmax = positive("max_depth", self.max_depth)?;
        if zmax <= zmin {
            return Err(FieldError::new(
                "max_depth",
                format!("must exceed min_depth ({zmin}) (got {zmax})"),
            ));
        }
        positive("reference_depth", self.reference_depth)?;
        non_negative("margin", self.margin)?;
        self.plane.validate().map_err(|e| e.in_section("plane"))
    }
}

impl PlaneConfig {
    /// Checks every field; the error names it relative to the table.
    pub fn validate(&self) -> Result<(), FieldError> {
        non_negative("near_fraction", self.near_fraction)?;
        let f = finite("far_fraction", self.far_fraction)?;
        if !(0.0..1.0).contains(&f) {
            return Err(FieldError::new(
                "far_fraction",
                format!("must be in [0, 1) (got {f})"),
            ));
        }
        positive("robust_scale_px", self.robust_scale_px)?;
        at_most("passes", self.passes, 10)
    }
}

impl MrfConfig {
    /// Checks every field; the error names it relative to the table.
    pub fn validate(&self) -> Result<(), FieldError> {
        non_negative("beta", self.beta)?;
        at_most("icm_sweeps", self.icm_sweeps, 100)
    }
}

impl RefineConfig {
    /// Checks every field; the error names it relative to the table.
    pub fn validate(&self) -> Result<(), FieldError> {
        at_most("passes", self.passes, 10)?;
        at_most("margin", self.margin, 32)?;
        at_most("support_radius", self.support_radius, 32)
    }
}

impl VerdictConfig {
    /// Checks every field; the error names it relative to the table.
    pub fn validate(&self) -> Result<(), FieldError> {
        non_negative("divergence_ratio", self.divergence_ratio)?;
        non_negative("min_divergence_difference", self.min_divergence_difference)
    }
}

impl DetectionConfig {
    /// Checks every field; the error names it by its path relative to
    /// `[detection]` (`cell`, `mrf.beta`, `magnitude.plane.passes`).
    pub fn validate(&self) -> Result<(), FieldError> {
        non_negative("gradient_threshold", self.gradient_threshold)?;
        if !(2..=8).contains(&self.cell) {
            return Err(FieldError::new(
                "cell",
                format!("must be in 2..=8 (got {})", self.cell),
            ));
        }
        self.decision
            .validate()
            .map_err(|e| e.in_section("decision"))?;
        self.magnitude
            .validate()
            .map_err(|e| e.in_section("magnitude"))?;
        self.mrf.validate().map_err(|e| e.in_section("mrf"))?;
        self.refine.validate().map_err(|e| e.in_section("refine"))?;
        self.verdict
            .validate()
            .map_err(|e| e.in_section("verdict"))?;
        self.tracking
            .validate()
            .map_err(|e| e.in_section("tracking"))?;
        self.foe.validate().map_err(|e| e.in_section("foe"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_round_trip() {
        let c = DetectionConfig::default();
        c.validate().unwrap();
        let s = toml::to_string(&c).unwrap();
        let back: DetectionConfig = toml::from_str(&s).unwrap();
        assert_eq!(back, c);
        let partial: DetectionConfig = toml::from_str("[mrf]\nbeta = 1.0").unwrap();
        assert_eq!(partial.mrf.beta, 1.0);
        assert_eq!(partial.mrf.icm_sweeps, c.mrf.icm_sweeps);
        assert_eq!(partial.refine, c.refine);
        let partial: DetectionConfig =
            toml::from_str("cell = 3\nmagnitude = { plane = { passes = 4 } }").unwrap();
        assert_eq!((partial.cell, partial.magnitude.plane.passes), (3, 4));
        assert_eq!(partial.magnitude.min_depth, c.magnitude.min_depth);
        assert!(partial.enabled);
        assert!(toml::from_str::<DetectionConfig>("bogus = 1").is_err());
        assert!(toml::from_str::<DetectionConfig>("[mrf]\nbogus = 1").is_err());
        assert!(toml::from_str::<DetectionConfig>("cell = 3\ncell = 4").is_err());
    }

    /// The defaults of the grouped tables are those of the flat fields they
    /// replaced (so that scenarios give the same results).
    #[test]
    fn defaults_are_the_former_flat_defaults() {
        let c = DetectionConfig::default();
        let flat: [(&str, f64); 27] = [
            ("enabled", 1.0),
            ("gradient_threshold", 2.0),
            ("cell", 4.0),
            ("min_alignment_cos", 0.2),
            ("min_foe_distance_px", 3.0),
            ("residual_threshold_px", 0.2),
            ("max_energy", 4.0),
            ("confidence_gradient", 4.0),
            ("support_radius", 2.0),
            ("mrf_beta", 0.5),
            ("icm_sweeps", 5.0),
            ("min_region_pixels", 40.0),
            ("magnitude_test", 1.0),
            ("min_depth", 0.5),
            ("max_depth", 2.0),
            ("reference_depth", 1.0),
            ("magnitude_margin", 0.3),
            ("depth_plane", 1.0),
            ("near_fraction", 0.3),
            ("far_fraction", 0.3),
            ("plane_robust_scale_px", 0.4),
            ("plane_passes", 2.0),
            ("refine_passes", 1.0),
            ("refine_margin", 6.0),
            ("refine_support_radius", 1.0),
            ("divergence_ratio", 1.0),
            ("min_divergence_difference", 0.05),
        ];
        let shown: toml::Table = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        for (old, v) in flat {
            let path = moved_to(old).unwrap_or(old);
            let mut cur = &toml::Value::Table(shown.clone());
            for seg in path.split('.') {
                cur = &cur.as_table().unwrap()[seg];
            }
            let got = match cur {
                toml::Value::Boolean(b) => f64::from(u8::from(*b)),
                toml::Value::Integer(i) => *i as f64,
                toml::Value::Float(f) => *f,
                other => panic!("{path}: {other:?}"),
            };
            assert_eq!(got, v, "{old} → {path}");
        }
    }

    #[test]
    fn old_flat_names_say_where_they_moved() {
        for (old, new) in MOVED {
            let e = toml::from_str::<DetectionConfig>(&format!("{old} = 1")).unwrap_err();
            let want = format!("`detection.{old}` moved to `detection.{new}`");
            assert!(e.message().contains(&want), "{old}: {e}");
            // The new place exists and accepts a value of that key's type.
            let (table, key) = new.rsplit_once('.').unwrap();
            let shown = toml::to_string(&DetectionConfig::default()).unwrap();
            let t: toml::Table = toml::from_str(&shown).unwrap();
            let mut cur = &t;
            for seg in table.split('.') {
                cur = cur[seg].as_table().unwrap();
            }
            assert!(cur.contains_key(key), "{new}");
        }
        let e = toml::from_str::<DetectionConfig>("mrf_betta = 1").unwrap_err();
        assert!(e.message().contains("unknown field `mrf_betta`"), "{e}");
        assert!(!e.message().contains("moved"), "{e}");
    }

    #[test]
    fn bad_fields_are_named_by_their_path() {
        let d = DetectionConfig::default;
        let cases: Vec<(DetectionConfig, &str)> = vec![
            (DetectionConfig { cell: 1, ..d() }, "cell"),
            (
                DetectionConfig {
                    decision: DecisionConfig {
                        min_alignment_cos: 1.0,
                        ..Default::default()
                    },
                    ..d()
                },
                "decision.min_alignment_cos",
            ),
            (
                DetectionConfig {
                    decision: DecisionConfig {
                        residual_threshold_px: 0.0,
                        ..Default::default()
                    },
                    ..d()
                },
                "decision.residual_threshold_px",
            ),
            (
                DetectionConfig {
                    mrf: MrfConfig {
                        beta: f64::NAN,
                        ..Default::default()
                    },
                    ..d()
                },
                "mrf.beta",
            ),
            (
                DetectionConfig {
                    magnitude: MagnitudeConfig {
                        max_depth: 0.4,
                        ..Default::default()
                    },
                    ..d()
                },
                "magnitude.max_depth",
            ),
            (
                DetectionConfig {
                    decision: DecisionConfig {
                        max_energy: 0.5,
                        ..Default::default()
                    },
                    ..d()
                },
                "decision.max_energy",
            ),
            (
                DetectionConfig {
                    magnitude: MagnitudeConfig {
                        plane: PlaneConfig {
                            passes: 11,
                            ..Default::default()
                        },
                        ..Default::default()
                    },
                    ..d()
                },
                "magnitude.plane.passes",
            ),
            (
                DetectionConfig {
                    refine: RefineConfig {
                        margin: 33,
                        ..Default::default()
                    },
                    ..d()
                },
                "refine.margin",
            ),
            (
                DetectionConfig {
                    verdict: VerdictConfig {
                        divergence_ratio: -1.0,
                        ..Default::default()
                    },
                    ..d()
                },
                "verdict.divergence_ratio",
            ),
        ];
        for (c, field) in cases {
            assert_eq!(c.validate().unwrap_err().field, field);
        }
    }
}
