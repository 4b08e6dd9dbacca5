//! `[estimator.filter]`: the options of the temporal filter of
//! [`super::ObservationFilter`] (off by default).

use crate::error::{finite, positive, FieldError};
use serde::{Deserialize, Serialize};

/// `χ²` with 6 degrees of freedom at probability 0.999: the default gate of
/// the affine filter's squared Mahalanobis innovation.
pub const CHI2_6_999: f64 = 22.458;
/// `χ²` with 2 degrees of freedom at probability 0.999: the FOE filter's gate.
pub const CHI2_2_999: f64 = 13.816;

/// The scenario section `[estimator.filter]`.
///
/// Units: the affine parameters are in focal units per second (Eq. 11), so
/// a random-walk density `q` adds `q² Δt` to a parameter's variance over
/// `Δt` seconds; the FOE is in focal units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FilterConfig {
    /// Filter the observations (default false: the laws see the raw
    /// estimates, as in the report).
    pub enabled: bool,
    /// Random-walk densities of what the Eq. 15 prediction leaves out,
    /// `[a1 and a4, a2 a3 a5 a6]`, focal units per second per √s (default
    /// `[2e-4, 2e-4]`): the drive does not hold the commanded rotation
    /// exactly (a tracking error of ~0.01 rad/s over a command period
    /// `τ` ≈ 0.3 s moves `U/Z0` by `ν · 0.01 · √τ` ≈ 2·10⁻⁴ /√s at
    /// `ν = W/Z0` ≈ 0.036 /s, the robot scenarios' approach).
    pub process_noise: [f64; 2],
    /// Relative change of the depth `Z0` per radian of rotation that the
    /// prediction leaves out (default 1.73 = tan 60°: the axis sweeping a
    /// floor seen at the report's 60° incidence). Adds
    /// `(ρ |Ω|)² Δt (s1², ν², 0, s4², 0, ν²)` to the covariance: large while
    /// the camera turns, negligible once it is aligned.
    pub depth_rate_per_rotation: f64,
    /// Prior standard deviation of the rotation gain `κ` (default 0.05):
    /// the images show `(1 + κ)` times the commanded rotation (drive
    /// tracking, the estimator's gain on the rotational flow). Observable
    /// only in continuous control, where the rotation is in the pair.
    pub rotation_gain_sigma: f64,
    /// Random-walk density of `κ`, per √s (default 0.01).
    pub rotation_gain_noise: f64,
    /// Factor on the estimator's covariance `σ̂² N⁻¹` (default 16, the
    /// derivative samples of one 4 × 4 × 2 cell): the least-squares
    /// covariance counts every derivative sample as independent, but the
    /// dense grid's samples share their cell's pixels, so the noise of
    /// `n × n` neighbours is one draw.
    pub measurement_inflation: f64,
    /// Gate on the squared Mahalanobis distance of the innovation,
    /// `yᵀ S⁻¹ y` (default 22.458 = χ²₆ at 0.999): a larger one is an
    /// outlier, the filter keeps its prediction.
    pub gate: f64,
    /// After this many consecutive gated measurements the filter restarts
    /// from the measurement (default 3), so that it never locks onto a
    /// wrong value.
    pub reset_after: u32,
    /// Propagate the state with the kinematics of Eq. 15 (the commanded
    /// rotation turning the translation in the camera frame, the approach);
    /// false: random walk only (default true).
    pub kinematics: bool,
    /// Random-walk density of the FOE, focal units per √s (default 0.02).
    pub foe_process_noise: f64,
    /// Standard deviation of one sign-count FOE measurement, focal units
    /// (default 0.03, a fifth of the 35° image's half width: the sign
    /// count gives no covariance of its own).
    pub foe_sigma: f64,
    /// Gate of the FOE innovation (default 13.816 = χ²₂ at 0.999).
    pub foe_gate: f64,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            process_noise: [2e-4, 2e-4],
            depth_rate_per_rotation: 3f64.sqrt(),
            rotation_gain_sigma: 0.05,
            rotation_gain_noise: 0.01,
            measurement_inflation: 16.0,
            gate: CHI2_6_999,
            reset_after: 3,
            kinematics: true,
            foe_process_noise: 0.02,
            foe_sigma: 0.03,
            foe_gate: CHI2_2_999,
        }
    }
}

impl FilterConfig {
    /// Whether this is the default (off) configuration: then it is left out
    /// of the resolved scenario, which stays as before the filter existed.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Checks every field; the error names it relative to `[estimator.filter]`.
    pub fn validate(&self) -> Result<(), FieldError> {
        for (i, q) in self.process_noise.iter().enumerate() {
            positive(&format!("process_noise[{i}]"), *q)?;
        }
        finite("depth_rate_per_rotation", self.depth_rate_per_rotation)?;
        if self.depth_rate_per_rotation < 0.0 {
            return Err(FieldError::new("depth_rate_per_rotation", "must be ≥ 0"));
        }
        positive("rotation_gain_sigma", self.rotation_gain_sigma)?;
        positive("rotation_gain_noise", self.rotation_gain_noise)?;
        let m = positive("measurement_inflation", self.measurement_inflation)?;
        if m < 1.0 {
            return Err(FieldError::new(
                "measurement_inflation",
                format!("must be ≥ 1 (got {m}): the covariance is a lower bound"),
            ));
        }
        positive("gate", self.gate)?;
        if self.reset_after == 0 {
            return Err(FieldError::new("reset_after", "must be ≥ 1"));
        }
        positive("foe_process_noise", self.foe_process_noise)?;
        positive("foe_sigma", self.foe_sigma)?;
        positive("foe_gate", self.foe_gate)?;
        finite("gate", self.gate)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_is_off_and_valid() {
        let c = FilterConfig::default();
        assert!(!c.enabled && c.is_default());
        c.validate().unwrap();
    }

    #[test]
    fn bad_fields_are_named() {
        let cases: [(FilterConfig, &str); 5] = [
            (
                FilterConfig {
                    process_noise: [0.0, 1e-3],
                    ..FilterConfig::default()
                },
                "process_noise[0]",
            ),
            (
                FilterConfig {
                    measurement_inflation: 0.5,
                    ..FilterConfig::default()
                },
                "measurement_inflation",
            ),
            (
                FilterConfig {
                    gate: f64::NAN,
                    ..FilterConfig::default()
                },
                "gate",
            ),
            (
                FilterConfig {
                    reset_after: 0,
                    ..FilterConfig::default()
                },
                "reset_after",
            ),
            (
                FilterConfig {
                    foe_sigma: -1.0,
                    ..FilterConfig::default()
                },
                "foe_sigma",
            ),
        ];
        for (c, field) in cases {
            assert_eq!(c.validate().unwrap_err().field, field);
        }
    }
}
