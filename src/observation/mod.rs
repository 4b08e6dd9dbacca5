//! Observations: what a control law sees of the world.
//!
//! The laws of [`crate::control`] know the world only through these types, in
//! the spirit of ViSP's visual features: the focus of expansion (§4, Eq. 8) or
//! the six 2D affine motion parameters of Eq. 11 together with the rotation
//! that was applied while the observation was taken. Whether a value is exact
//! (the kinematic world of §6.1) or estimated from images (§4.1, §5.3) is
//! invisible to the law.
//!
//! Numerical degeneracies are values of [`Degeneracy`], never NaN: the
//! producers (worlds, estimators) and the laws return them and the loops
//! record them.

use crate::camera::FocalPoint;
use std::fmt;

/// Angular velocity about the camera x and y axes, `(A, B)` of Eq. 2, in
/// radians per unit time. The roll rate `C` is not controlled (§3) and is 0.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PanTilt {
    /// `A`, rotation rate about the camera x axis.
    pub a: f64,
    /// `B`, rotation rate about the camera y axis.
    pub b: f64,
}

impl PanTilt {
    /// No rotation.
    pub const ZERO: PanTilt = PanTilt { a: 0.0, b: 0.0 };

    /// Creates a pan/tilt rate from `A` and `B`.
    pub const fn new(a: f64, b: f64) -> Self {
        Self { a, b }
    }

    /// Euclidean norm `sqrt(A² + B²)`.
    pub fn norm(&self) -> f64 {
        self.a.hypot(self.b)
    }

    /// Whether both components are finite.
    pub fn is_finite(&self) -> bool {
        self.a.is_finite() && self.b.is_finite()
    }
}

/// The focus of expansion as observed (§4, §4.1), in focal units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoeObservation {
    /// The FOE location, or the point on the image border in its direction
    /// when it is outside the image.
    pub foe: FocalPoint,
    /// True when the FOE lies outside the image and only its direction from
    /// the image centre is known.
    pub outside: bool,
}

/// The six parameters of the 2D affine motion model of Eq. 11, centred on
/// the principal point, in focal units per unit time:
/// `u = a1 + a2 x + a3 y`, `v = a4 + a5 x + a6 y`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AffineParams(pub [f64; 6]);

impl AffineParams {
    /// `a1`, horizontal flow at the image centre.
    pub fn a1(&self) -> f64 {
        self.0[0]
    }
    /// `a2 = ∂u/∂x`.
    pub fn a2(&self) -> f64 {
        self.0[1]
    }
    /// `a3 = ∂u/∂y`.
    pub fn a3(&self) -> f64 {
        self.0[2]
    }
    /// `a4`, vertical flow at the image centre.
    pub fn a4(&self) -> f64 {
        self.0[3]
    }
    /// `a5 = ∂v/∂x`.
    pub fn a5(&self) -> f64 {
        self.0[4]
    }
    /// `a6 = ∂v/∂y`.
    pub fn a6(&self) -> f64 {
        self.0[5]
    }

    /// Inverse time to contact `1/τc ≈ (a2 + a6)/2` (Eq. 17).
    pub fn inv_tau(&self) -> f64 {
        0.5 * (self.a2() + self.a6())
    }

    /// Rotation estimate `a_r = (a3 − a5)/2 ≈ C` (Eq. 17).
    pub fn a_r(&self) -> f64 {
        0.5 * (self.a3() - self.a5())
    }

    /// Whether all six parameters are finite.
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }

    /// The flow the model predicts at a focal-unit point.
    pub fn flow_at(&self, p: FocalPoint) -> (f64, f64) {
        let a = &self.0;
        (
            a[0] + a[1] * p.x + a[2] * p.y,
            a[3] + a[4] * p.x + a[5] * p.y,
        )
    }
}

/// Affine parameters together with the rotation that was applied while they
/// were observed (zero in discrete control, §6.2.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AffineObservation {
    /// The measured parameters `a1 … a6`.
    pub params: AffineParams,
    /// `(A_obs, B_obs)`: the rotation present in the images.
    pub rotation_during: PanTilt,
}

/// One observation handed to a control law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Observation {
    /// Focus of expansion (Eq. 8).
    Foe(FoeObservation),
    /// Affine motion parameters (Eqs. 18, 20, 22).
    Affine(AffineObservation),
}

impl Observation {
    /// The kind of feature this observation carries. An affine observation
    /// always carries the rotation applied while it was taken, so it serves
    /// both [`ObservationKind::Affine`] and
    /// [`ObservationKind::AffineWithRotation`].
    pub fn kind(&self) -> ObservationKind {
        match self {
            Observation::Foe(_) => ObservationKind::Foe,
            Observation::Affine(_) => ObservationKind::AffineWithRotation,
        }
    }
}

/// The visual feature a control law needs, declared by the law
/// ([`crate::control::ControlLaw::NEEDS`]) and checked against what the
/// scenario's world and estimator deliver before a run starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObservationKind {
    /// The focus of expansion (§4, Eq. 8).
    Foe,
    /// The affine parameters a1…a6 (Eq. 11).
    Affine,
    /// The affine parameters and the rotation `(A_obs, B_obs)` present while
    /// they were observed (Eq. 22 needs it for `U_z = −a1 − B`, `V_z = −a4 + A`).
    AffineWithRotation,
}

impl ObservationKind {
    /// Whether an observation of kind `have` satisfies a law needing `self`.
    pub fn satisfied_by(self, have: ObservationKind) -> bool {
        match self {
            ObservationKind::Foe => have == ObservationKind::Foe,
            ObservationKind::Affine => have != ObservationKind::Foe,
            ObservationKind::AffineWithRotation => have == ObservationKind::AffineWithRotation,
        }
    }

    /// A short name for messages.
    pub fn describe(self) -> &'static str {
        match self {
            ObservationKind::Foe => "the focus of expansion",
            ObservationKind::Affine => "the affine parameters a1…a6",
            ObservationKind::AffineWithRotation => {
                "the affine parameters a1…a6 and the rotation during the observation"
            }
        }
    }
}

/// A numerical degeneracy: a typed outcome instead of NaN.
#[derive(Debug, Clone, PartialEq)]
pub enum Degeneracy {
    /// Too few pixels above the gradient threshold: the image has no texture.
    NoTexture {
        /// Pixels that passed the threshold.
        pixels_used: usize,
    },
    /// The least-squares system is ill-conditioned.
    IllConditioned {
        /// Estimated condition number of the normal matrix.
        condition: f64,
    },
    /// The translation has no component along the optical axis (W = 0): the
    /// FOE is at infinity.
    FoeAtInfinity,
    /// The camera moves backwards (W ≤ 0) or the divergence is not positive,
    /// so the time to contact τc is not a positive finite number.
    NonPositiveW {
        /// The offending value (W, or the measured 1/τc).
        value: f64,
    },
    /// A quantity the law needs is not finite.
    NonFinite {
        /// What was not finite.
        what: &'static str,
    },
    /// The input images are unusable (different sizes, too small, non-finite pixels).
    BadInput {
        /// What is wrong.
        reason: String,
    },
    /// The robust estimate is too uncertain to be used: the predicted
    /// standard deviation of its flow at the image corners (from the robust
    /// residual scale and the weighted normal matrix, `σ̂² N⁻¹`) exceeds
    /// `[estimator.robust] max_flow_sd_px` (a nearly textureless view,
    /// e.g. sky).
    LowConfidence {
        /// The predicted standard deviation of the flow, pixels per frame.
        flow_sd_px: f64,
    },
    /// The observation is of a kind the law does not use.
    WrongObservation {
        /// The law that refused it.
        law: &'static str,
    },
}

impl Degeneracy {
    /// A short stable identifier for recordings, CSV and JSON.
    pub fn code(&self) -> &'static str {
        match self {
            Degeneracy::NoTexture { .. } => "no_texture",
            Degeneracy::IllConditioned { .. } => "ill_conditioned",
            Degeneracy::FoeAtInfinity => "foe_at_infinity",
            Degeneracy::NonPositiveW { .. } => "non_positive_w",
            Degeneracy::NonFinite { .. } => "non_finite",
            Degeneracy::BadInput { .. } => "bad_input",
            Degeneracy::LowConfidence { .. } => "low_confidence",
            Degeneracy::WrongObservation { .. } => "wrong_observation",
        }
    }
}

impl fmt::Display for Degeneracy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Degeneracy::NoTexture { pixels_used } => {
                write!(
                    f,
                    "no texture: only {pixels_used} pixels above the gradient threshold"
                )
            }
            Degeneracy::IllConditioned { condition } => {
                write!(
                    f,
                    "ill-conditioned least squares (condition {condition:.3e})"
                )
            }
            Degeneracy::FoeAtInfinity => write!(f, "focus of expansion at infinity (W = 0)"),
            Degeneracy::NonPositiveW { value } => {
                write!(
                    f,
                    "camera not approaching the scene (W or 1/τc = {value:.3e} ≤ 0)"
                )
            }
            Degeneracy::NonFinite { what } => write!(f, "{what} is not finite"),
            Degeneracy::BadInput { reason } => write!(f, "bad input: {reason}"),
            Degeneracy::LowConfidence { flow_sd_px } => write!(
                f,
                "low confidence: the flow's predicted standard deviation is {flow_sd_px:.3} px"
            ),
            Degeneracy::WrongObservation { law } => {
                write!(f, "the {law} law cannot use this kind of observation")
            }
        }
    }
}

impl std::error::Error for Degeneracy {}
