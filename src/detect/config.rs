//! The `[detection]` scenario section: every knob of the moving-object
//! detector of §6.3, with its documented default.

use crate::error::{finite, positive, FieldError};

/// Detector options (scenario section `[detection]`).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectionConfig {
    /// Whether the run loop detects moving objects at all (default true).
    pub enabled: bool,
    /// Derivative samples whose gradient magnitude does not exceed this take
    /// no decision (gray levels per pixel, default 2, as the estimator).
    pub gradient_threshold: f64,
    /// Derivative cell size `n` (`n × n × 2`) when the detector computes the
    /// derivatives itself (default 4, as §6.2).
    pub cell: usize,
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
    /// Potts interaction β per disagreeing 8-neighbour, in units of the moving
    /// label's data energy (default 0.5).
    pub mrf_beta: f64,
    /// Maximum number of ICM sweeps (stops earlier when no label changes;
    /// default 5).
    pub icm_sweeps: usize,
    /// Connected moving regions with fewer samples are dropped (pixels,
    /// default 40).
    pub min_region_pixels: usize,
    /// Whether the magnitude bound is applied where the whole-image
    /// divergence is available (default true); without it only the sign test
    /// of `V_n` against `n · (p − FOE)` remains.
    pub magnitude_test: bool,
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
    pub magnitude_margin: f64,
    /// Whether the static scene's magnitude bound is per pixel, from the
    /// inverse-depth plane fitted on the pair
    /// ([`crate::detect::data::fit_inverse_depth`], default true); otherwise
    /// (or when that fit fails) the global `[min_depth, max_depth]` bound.
    pub depth_plane: bool,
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
    pub plane_robust_scale_px: f64,
    /// Re-weighted passes of the plane fit, the Tukey scale halving each
    /// pass down to `plane_robust_scale_px` (default 2).
    pub plane_passes: usize,
    /// Passes of the competing-model refinement of every region
    /// ([`crate::detect::refine`], default 1; 0 = off; a second pass changes
    /// the IoU by ±0.02 on the test scenes).
    pub refine_passes: usize,
    /// Margin (samples) by which a region's band grows its bounding box in
    /// the refinement (default 6).
    pub refine_margin: usize,
    /// Radius (samples) of the evidence window of the refinement (default 1).
    pub refine_support_radius: usize,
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

impl Default for DetectionConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            gradient_threshold: 2.0,
            cell: 4,
            min_alignment_cos: 0.2,
            min_foe_distance_px: 3.0,
            residual_threshold_px: 0.2,
            max_energy: 4.0,
            confidence_gradient: 4.0,
            support_radius: 2,
            mrf_beta: 0.5,
            icm_sweeps: 5,
            min_region_pixels: 40,
            magnitude_test: true,
            min_depth: 0.5,
            max_depth: 2.0,
            reference_depth: 1.0,
            magnitude_margin: 0.3,
            depth_plane: true,
            near_fraction: 0.3,
            far_fraction: 0.3,
            plane_robust_scale_px: 0.4,
            plane_passes: 2,
            refine_passes: 1,
            refine_margin: 6,
            refine_support_radius: 1,
            divergence_ratio: 1.0,
            min_divergence_difference: 0.05,
        }
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), FieldError> {
    if finite(field, v)? < 0.0 {
        return Err(FieldError::new(field, format!("must be ≥ 0 (got {v})")));
    }
    Ok(())
}

impl DetectionConfig {
    /// Checks every field; the error names it relative to `[detection]`.
    pub fn validate(&self) -> Result<(), FieldError> {
        non_negative("gradient_threshold", self.gradient_threshold)?;
        if !(2..=8).contains(&self.cell) {
            return Err(FieldError::new(
                "cell",
                format!("must be in 2..=8 (got {})", self.cell),
            ));
        }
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
        non_negative("mrf_beta", self.mrf_beta)?;
        if self.support_radius > 16 {
            return Err(FieldError::new(
                "support_radius",
                format!("must be ≤ 16 (got {})", self.support_radius),
            ));
        }
        if self.icm_sweeps > 100 {
            return Err(FieldError::new(
                "icm_sweeps",
                format!("must be ≤ 100 (got {})", self.icm_sweeps),
            ));
        }
        let zmin = positive("min_depth", self.min_depth)?;
        let zmax = positive("max_depth", self.max_depth)?;
        if zmax <= zmin {
            return Err(FieldError::new(
                "max_depth",
                format!("must exceed min_depth ({zmin}) (got {zmax})"),
            ));
        }
        positive("reference_depth", self.reference_depth)?;
        non_negative("magnitude_margin", self.magnitude_margin)?;
        non_negative("near_fraction", self.near_fraction)?;
        let f = finite("far_fraction", self.far_fraction)?;
        if !(0.0..1.0).contains(&f) {
            return Err(FieldError::new(
                "far_fraction",
                format!("must be in [0, 1) (got {f})"),
            ));
        }
        positive("plane_robust_scale_px", self.plane_robust_scale_px)?;
        if self.plane_passes > 10 {
            return Err(FieldError::new(
                "plane_passes",
                format!("must be ≤ 10 (got {})", self.plane_passes),
            ));
        }
        if self.refine_passes > 10 {
            return Err(FieldError::new(
                "refine_passes",
                format!("must be ≤ 10 (got {})", self.refine_passes),
            ));
        }
        for (f, v) in [
            ("refine_margin", self.refine_margin),
            ("refine_support_radius", self.refine_support_radius),
        ] {
            if v > 32 {
                return Err(FieldError::new(f, format!("must be ≤ 32 (got {v})")));
            }
        }
        non_negative("divergence_ratio", self.divergence_ratio)?;
        non_negative("min_divergence_difference", self.min_divergence_difference)?;
        Ok(())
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
        let partial: DetectionConfig = toml::from_str("mrf_beta = 1.0").unwrap();
        assert_eq!(partial.mrf_beta, 1.0);
        assert_eq!(partial.icm_sweeps, c.icm_sweeps);
        assert!(toml::from_str::<DetectionConfig>("bogus = 1").is_err());
    }

    #[test]
    fn bad_fields_are_named() {
        let cases: Vec<(DetectionConfig, &str)> = vec![
            (
                DetectionConfig {
                    cell: 1,
                    ..Default::default()
                },
                "cell",
            ),
            (
                DetectionConfig {
                    min_alignment_cos: 1.0,
                    ..Default::default()
                },
                "min_alignment_cos",
            ),
            (
                DetectionConfig {
                    residual_threshold_px: 0.0,
                    ..Default::default()
                },
                "residual_threshold_px",
            ),
            (
                DetectionConfig {
                    mrf_beta: f64::NAN,
                    ..Default::default()
                },
                "mrf_beta",
            ),
            (
                DetectionConfig {
                    max_depth: 0.4,
                    ..Default::default()
                },
                "max_depth",
            ),
            (
                DetectionConfig {
                    max_energy: 0.5,
                    ..Default::default()
                },
                "max_energy",
            ),
        ];
        for (c, field) in cases {
            assert_eq!(c.validate().unwrap_err().field, field);
        }
    }
}
