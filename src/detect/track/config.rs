//! The `[detection.tracking]` scenario section: how detected regions are
//! associated across frame pairs into tracks and how a track's evidence
//! becomes a verdict ([`crate::detect::track`]), with documented defaults.

use crate::error::{finite, positive, FieldError};

/// Tracker options (scenario section `[detection.tracking]`).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingConfig {
    /// Whether regions are tracked across pairs (default true). Tracking
    /// only adds output: the per-pair detections are the same either way.
    pub enabled: bool,
    /// A region continues a track when the IoU of its box with the track's
    /// predicted box is at least this (default 0.1, in (0, 1]).
    pub min_iou: f64,
    /// A track ends after this many consecutive pairs without a matching
    /// region (default 2; 0 ends it at its first miss).
    pub max_missed: u32,
    /// A region whose box comes within this distance (pixels) of the
    /// derivative grid's edge is cut by the image border: it continues a
    /// track but neither starts one nor adds to its evidence (default 0:
    /// touching the edge).
    pub border_px: f64,
    /// Floor of a pair's divergence standard deviation, 1/s (default 0.02):
    /// the least-squares figure ignores the model error of the affine fit
    /// (derivatives of ~1 px displacements), so one pair never counts as
    /// more than a `0.02 1/s` measurement.
    pub min_divergence_std: f64,
    /// Probability that a real moving object yields a matching region in a
    /// pair (default 0.9), for the track's existence probability.
    pub detection_probability: f64,
    /// Probability that a pair yields a spurious region where a track is
    /// predicted (default 0.3); must be below `detection_probability`.
    pub false_alarm_probability: f64,
    /// Existence probability of a track before its first region (default
    /// 0.1): one region gives 0.25, three consecutive ones 0.75 with the
    /// default probabilities.
    pub prior_existence: f64,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            min_iou: 0.1,
            max_missed: 2,
            border_px: 0.0,
            min_divergence_std: 0.02,
            detection_probability: 0.9,
            false_alarm_probability: 0.3,
            prior_existence: 0.1,
        }
    }
}

fn probability(field: &str, v: f64) -> Result<f64, FieldError> {
    let p = finite(field, v)?;
    if !(p > 0.0 && p < 1.0) {
        return Err(FieldError::new(
            field,
            format!("must be in (0, 1) (got {p})"),
        ));
    }
    Ok(p)
}

impl TrackingConfig {
    /// Checks every field; the error names it relative to the table.
    pub fn validate(&self) -> Result<(), FieldError> {
        let iou = finite("min_iou", self.min_iou)?;
        if !(iou > 0.0 && iou <= 1.0) {
            return Err(FieldError::new(
                "min_iou",
                format!("must be in (0, 1] (got {iou})"),
            ));
        }
        if self.max_missed > 100 {
            return Err(FieldError::new(
                "max_missed",
                format!("must be ≤ 100 (got {})", self.max_missed),
            ));
        }
        let b = finite("border_px", self.border_px)?;
        if !(0.0..=64.0).contains(&b) {
            return Err(FieldError::new(
                "border_px",
                format!("must be in [0, 64] (got {b})"),
            ));
        }
        positive("min_divergence_std", self.min_divergence_std)?;
        let pd = probability("detection_probability", self.detection_probability)?;
        let pf = probability("false_alarm_probability", self.false_alarm_probability)?;
        if pf >= pd {
            return Err(FieldError::new(
                "false_alarm_probability",
                format!("must be below detection_probability ({pd}) (got {pf})"),
            ));
        }
        probability("prior_existence", self.prior_existence)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_fields_are_named() {
        TrackingConfig::default().validate().unwrap();
        let d = TrackingConfig::default;
        for (c, field) in [
            (
                TrackingConfig {
                    min_iou: 0.0,
                    ..d()
                },
                "min_iou",
            ),
            (
                TrackingConfig {
                    min_iou: f64::NAN,
                    ..d()
                },
                "min_iou",
            ),
            (
                TrackingConfig {
                    max_missed: 101,
                    ..d()
                },
                "max_missed",
            ),
            (
                TrackingConfig {
                    min_divergence_std: 0.0,
                    ..d()
                },
                "min_divergence_std",
            ),
            (
                TrackingConfig {
                    detection_probability: 1.0,
                    ..d()
                },
                "detection_probability",
            ),
            (
                TrackingConfig {
                    false_alarm_probability: 0.95,
                    ..d()
                },
                "false_alarm_probability",
            ),
            (
                TrackingConfig {
                    prior_existence: 0.0,
                    ..d()
                },
                "prior_existence",
            ),
        ] {
            assert_eq!(c.validate().unwrap_err().field, field);
        }
    }
}
