//! Image motion: dynamic image parameters from frame pairs (§4.1, §5.3, §6.2).
//!
//! The pipeline for one pair of gray frames, each stage a public function so
//! that it can be timed on its own:
//!
//! 1. `smooth::smooth_into` — the report's separable 5-tap Gaussian (§6.2);
//! 2. `derivatives::compute_derivatives` — `Ix, Iy, It` averaged over an
//!    `n × n × 2` cell spanning both frames (Horn; the report's 4 × 4 × 2);
//! 3. `normal_flow` — `V_n = −It ∇I/|∇I|²` and arrows for drawing;
//! 4. `foe::foe_sign_count` — the sign-count FOE of §4.1 (signs derived for
//!    our frame, x right, y down);
//! 5. `affine::affine_ls` — plain least squares of §5.3 on the model of
//!    Eq. 11 centred on the principal point;
//! 6. `robust::RobustEstimator` — coarse-to-fine, warped, IRLS with Tukey's
//!    biweight (Odobez–Bouthemy, ref. \[30\]).
//!
//! Both affine estimators fit either the 6-parameter model of Eq. 11 (the
//! report's, default) or, with [`EstimatorConfig::model`] =
//! [`MotionModel::Quadratic`], the 8-parameter planar model of
//! `quadratic`, whose `a1 … a6` are not biased by the quadratic terms of
//! the flow of an inclined plane (Eqs. 10, 12).
//!
//! [`Estimator`] chains them behind one interface and hands the control laws
//! an [`Observation`] (or a typed [`Degeneracy`]); all its buffers are reused,
//! so no allocation happens per pair once the first pair has been processed.
//! Rates are displacements per frame divided by the frame interval, i.e.
//! focal units per unit time. [`synth`] makes test pairs with known motion,
//! [`io`] reads PNG/PGM frames and `report` serves `dynservo estimate`.
//!
//! The hot loops (smoothing, derivatives, moment accumulation, warps, sign
//! count) run an AVX2-compiled or intrinsics form when the CPU has AVX2 and
//! a portable one otherwise (or with `DYNSERVO_SIMD=portable`); the results
//! are bit-identical either way: every floating-point operation's order is
//! fixed and no fused multiply-add is requested (checked by the SIMD parity
//! tests, `src/simd_tests.rs`).

pub(crate) mod affine;
pub(crate) mod derivatives;
pub(crate) mod foe;
pub mod io;
pub(crate) mod normal_flow;
pub mod photo;
pub(crate) mod pyramid;
pub(crate) mod quadratic;
pub(crate) mod report;
pub(crate) mod robust;
pub(crate) mod smooth;
pub mod synth;
pub(crate) mod warp;

#[cfg(test)]
mod rendered_tests;
#[cfg(test)]
mod tests;

pub use affine::{affine_ls, AffineFit, PlainLeastSquares, SolveLimits};
pub use derivatives::{compute_derivatives, DerivativeScratch, Derivatives};
pub use foe::{foe_sign_count, FoeConfig, SignCountFoe, SignCounts, SignHistograms};
pub use normal_flow::{normal_flow_arrows, normal_flow_px};
pub use quadratic::{planar_parameters, quadratic_flow_at, quadratic_ls, MotionModel};
pub use report::{estimate_files, min_frame_side, EstimateReport};
pub use robust::{RobustConfig, RobustEstimator, RobustMultiresolution};
pub use smooth::{smooth_into, Smoother};
pub use warp::{warp_affine_into, warp_quadratic_into};

use crate::camera::Intrinsics;
use crate::error::FieldError;
use crate::image::GrayImage;
use crate::observation::{
    AffineObservation, AffineParams, Degeneracy, FoeObservation, Observation, ObservationKind,
    PanTilt,
};

/// One estimation method: turns the shared stages of a frame pair
/// (smoothed frames, derivatives, sign-count FOE) into the dynamic image
/// parameter a law observes. Implemented once per method, in that method's
/// file, and registered with one line in `methods!`.
pub trait PairMethod {
    /// The name used in scenario files and on the command line.
    const NAME: &'static str;
    /// The observation the method delivers to the laws.
    const DELIVERS: ObservationKind;
    /// Fits the parameter from the pair's shared stages.
    fn fit(ctx: &mut PairContext<'_>) -> Result<Fitted, Degeneracy>;
}

/// What a method sees of a frame pair: the shared stages and the buffers
/// it may reuse.
pub struct PairContext<'a> {
    /// The camera.
    pub cam: &'a Intrinsics,
    /// The estimator options.
    pub cfg: &'a EstimatorConfig,
    /// The smoothed first and second frames.
    pub smoothed: [&'a GrayImage; 2],
    /// Derivatives of the smoothed pair.
    pub deriv: &'a Derivatives,
    /// The sign-count FOE of §4.1 (computed for every method).
    pub foe: &'a Result<(FoeObservation, foe::SignCounts), Degeneracy>,
    /// Column positions scratch of the least-squares accumulation.
    pub xs: &'a mut Vec<f32>,
    /// The robust estimator's state (pyramids, weights).
    pub robust: &'a mut robust::RobustEstimator,
    /// Set when the robust estimator's weights are valid for this pair.
    pub have_weights: &'a mut bool,
}

/// A method's result, per frame (the estimator divides by the interval).
// The affine fit carries its 6 × 6 `N⁻¹`: boxing it would allocate per pair.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fitted {
    /// A focus of expansion and the samples whose signs were counted.
    Foe(FoeObservation, usize),
    /// Affine (and optionally quadratic) parameters.
    Affine(AffineFit),
}

/// The registration of every method: `Variant => file::Type`. Generates
/// [`Method`] (the closed choice of `[estimator] method` and `--method`) and
/// its dispatch to the [`PairMethod`] implementations.
macro_rules! methods {
    ($($(#[$doc:meta])* $variant:ident => $m:ty,)*) => {
        /// Which dynamic image parameter the estimator delivers (one variant
        /// per registered method).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Deserialize, serde::Serialize)]
        #[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
        #[serde(rename_all = "lowercase")]
        pub enum Method {
            $($(#[$doc])* $variant,)*
        }

        impl Method {
            /// Every registered method, in listing order.
            pub const ALL: &'static [Method] = &[$(Method::$variant,)*];

            /// The name used in scenario files and on the command line.
            pub fn name(&self) -> &'static str {
                match self { $(Method::$variant => <$m as PairMethod>::NAME,)* }
            }

            /// The observation the method delivers.
            pub fn delivers(&self) -> ObservationKind {
                match self { $(Method::$variant => <$m as PairMethod>::DELIVERS,)* }
            }

            fn fit(&self, ctx: &mut PairContext<'_>) -> Result<Fitted, Degeneracy> {
                match self { $(Method::$variant => <$m as PairMethod>::fit(ctx),)* }
            }
        }
    };
}

methods! {
    /// Sign-count focus of expansion (§4.1).
    Foe => foe::SignCountFoe,
    /// Affine parameters by plain least squares (§5.3).
    Affine => affine::PlainLeastSquares,
    /// Affine parameters by robust multiresolution estimation.
    Robust => robust::RobustMultiresolution,
}

/// Estimator options (scenario section `[estimator]`).
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// What to estimate (default `affine`).
    pub method: Method,
    /// Motion model of the `affine` and `robust` methods: `"affine"` (the
    /// 6 parameters of Eq. 11, the report's choice; default) or
    /// `"quadratic"` (the 8-parameter planar model: `a1 … a6` plus the
    /// `q1, q2` of `quadratic`, exact for the flow of a plane; use it when
    /// the camera sees an inclined floor, where the affine `a1, a4` are
    /// biased by `q1 <x²>`, `q2 <y²>`). Ignored by `foe`.
    pub model: MotionModel,
    /// Samples whose smoothed gradient magnitude does not exceed this are
    /// ignored; gray levels per pixel (default 2).
    pub gradient_threshold: f64,
    /// Derivative cell size `n` (cell `n × n × 2`, default 4 as in §6.2;
    /// 2 is Horn's cube).
    pub cell: usize,
    /// Fewer usable samples than this is `no_texture` (default 6, minimum 6).
    pub min_pixels: usize,
    /// A larger condition number of the normal equations is
    /// `ill_conditioned` (default 1e4; see `affine::solve_equilibrated`).
    pub max_condition: f64,
    /// Sign-count FOE options.
    pub foe: FoeConfig,
    /// Robust estimator options.
    pub robust: RobustConfig,
    /// The temporal filter of the observations (`[estimator.filter]`, off
    /// by default; see [`crate::filter`]). Run by the robot world between
    /// the estimator and the law.
    #[serde(skip_serializing_if = "crate::filter::FilterConfig::is_default")]
    pub filter: crate::filter::FilterConfig,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            method: Method::Affine,
            model: MotionModel::Affine,
            gradient_threshold: 2.0,
            cell: 4,
            min_pixels: 6,
            max_condition: 1e4,
            foe: FoeConfig::default(),
            robust: RobustConfig::default(),
            filter: crate::filter::FilterConfig::default(),
        }
    }
}

impl EstimatorConfig {
    /// Checks every field; the error names it relative to `[estimator]`.
    pub fn validate(&self) -> Result<(), FieldError> {
        let t = crate::error::finite("gradient_threshold", self.gradient_threshold)?;
        if t < 0.0 {
            return Err(FieldError::new(
                "gradient_threshold",
                format!("must be ≥ 0 (got {t})"),
            ));
        }
        if !(2..=8).contains(&self.cell) {
            return Err(FieldError::new(
                "cell",
                format!("must be in 2..=8 (got {})", self.cell),
            ));
        }
        if self.min_pixels < 6 {
            return Err(FieldError::new(
                "min_pixels",
                format!("must be ≥ 6 (got {})", self.min_pixels),
            ));
        }
        let c = crate::error::positive("max_condition", self.max_condition)?;
        if c < 1.0 {
            return Err(FieldError::new(
                "max_condition",
                format!("must be ≥ 1 (got {c})"),
            ));
        }
        self.foe.validate().map_err(|e| e.in_section("foe"))?;
        self.robust.validate().map_err(|e| e.in_section("robust"))?;
        self.filter.validate().map_err(|e| e.in_section("filter"))?;
        Ok(())
    }

    /// The limits handed to the least-squares solver.
    pub fn limits(&self) -> SolveLimits {
        SolveLimits {
            min_pixels: self.min_pixels,
            max_condition: self.max_condition,
        }
    }
}

/// What one frame pair yielded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The observation for the chosen method, ready for the control laws.
    pub observation: Observation,
    /// The sign-count FOE (computed for every method; `None` when it was
    /// degenerate and the method is not [`Method::Foe`]).
    pub foe: Option<FoeObservation>,
    /// The affine parameters, focal units per unit time (affine methods).
    pub affine: Option<AffineParams>,
    /// `[q1, q2]` of the quadratic planar model, focal units⁻¹ per unit time
    /// (affine methods with [`MotionModel::Quadratic`]).
    pub quadratic: Option<[f64; 2]>,
    /// Samples used by the chosen method (signs counted for the FOE).
    pub pixels_used: usize,
    /// Condition number of the normal equations (affine methods).
    pub condition: Option<f64>,
    /// Covariance `σ̂² N⁻¹` of `a1 … a6`, focal units² per unit time²
    /// (affine methods that computed the residual scale: the robust one
    /// always, plain least squares with `[estimator.filter]` on; see
    /// [`AffineFit::covariance`]).
    pub covariance: Option<nalgebra::Matrix6<f64>>,
}

/// The estimator: configuration, intrinsics and every buffer, reused.
#[derive(Debug, Clone)]
pub struct Estimator {
    cam: Intrinsics,
    cfg: EstimatorConfig,
    smoother: Smoother,
    s0: GrayImage,
    s1: GrayImage,
    deriv: Derivatives,
    scratch: DerivativeScratch,
    xs: Vec<f32>,
    robust: robust::RobustEstimator,
    have_weights: bool,
    foe_hist: foe::SignHistograms,
}

/// Whether every sample is finite, without early exit so that it
/// vectorises: `v · 0` is 0 for finite `v` and NaN otherwise.
fn all_finite(data: &[f32]) -> bool {
    let mut acc = [0f32; 8];
    let chunks = data.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for l in 0..8 {
            acc[l] += c[l] * 0.0;
        }
    }
    acc.iter().chain(rest).all(|v| (v * 0.0) == 0.0)
}

fn bad(reason: impl Into<String>) -> Degeneracy {
    Degeneracy::BadInput {
        reason: reason.into(),
    }
}

/// Checks that two frames can form a pair for camera `k`: same size as each
/// other and as the camera, consistent buffers, finite pixels. Shared by the
/// estimator and the detector of [`crate::detect`].
pub fn check_pair(f0: &GrayImage, f1: &GrayImage, k: &Intrinsics) -> Result<(), Degeneracy> {
    if f0.width != f1.width || f0.height != f1.height {
        return Err(bad(format!(
            "frames differ in size ({}×{} vs {}×{})",
            f0.width, f0.height, f1.width, f1.height
        )));
    }
    if f0.width != k.width || f0.height != k.height {
        return Err(bad(format!(
            "frame size {}×{} differs from the camera's {}×{}",
            f0.width, f0.height, k.width, k.height
        )));
    }
    if f0.data.len() != k.width * k.height || f1.data.len() != f0.data.len() {
        return Err(bad("frame buffer length does not match its size"));
    }
    if !all_finite(&f0.data) || !all_finite(&f1.data) {
        return Err(bad("non-finite pixel values"));
    }
    Ok(())
}

impl Estimator {
    /// An estimator for frames of the size of `cam`; fails on an invalid
    /// configuration or intrinsics (field `intrinsics`).
    pub fn new(cam: Intrinsics, cfg: EstimatorConfig) -> Result<Self, FieldError> {
        cam.validate()
            .map_err(|e| FieldError::new("intrinsics", e.to_string()))?;
        cfg.validate()?;
        Ok(Self {
            cam,
            cfg,
            smoother: Smoother::new(),
            s0: GrayImage::default(),
            s1: GrayImage::default(),
            deriv: Derivatives::default(),
            scratch: DerivativeScratch::default(),
            xs: Vec::new(),
            robust: robust::RobustEstimator::new(),
            have_weights: false,
            foe_hist: foe::SignHistograms::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &EstimatorConfig {
        &self.cfg
    }

    /// The intrinsics.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.cam
    }

    /// Estimates the chosen parameter from the pair `(f0, f1)` taken
    /// `frame_interval` time units apart, while the camera rotated at
    /// `rotation_during` (used to derotate the sign-count FOE and recorded in
    /// the affine observation). Bad input (sizes, non-finite pixels, frames
    /// smaller than the stencil, non-positive interval) is
    /// [`Degeneracy::BadInput`]; uniform or saturated frames are
    /// [`Degeneracy::NoTexture`].
    pub fn estimate(
        &mut self,
        f0: &GrayImage,
        f1: &GrayImage,
        frame_interval: f64,
        rotation_during: PanTilt,
    ) -> Result<Estimate, Degeneracy> {
        self.have_weights = false;
        self.deriv.width = 0;
        self.deriv.height = 0;
        let k = self.cam;
        check_pair(f0, f1, &k)?;
        let min = self.cfg.cell.max(5);
        if k.width < min || k.height < min {
            return Err(bad(format!("frames smaller than the {min}×{min} stencil")));
        }
        if !(frame_interval.is_finite() && frame_interval > 0.0) {
            return Err(bad(format!(
                "frame interval must be finite and > 0 (got {frame_interval})"
            )));
        }
        if !rotation_during.is_finite() {
            return Err(Degeneracy::NonFinite {
                what: "rotation during the frame pair",
            });
        }
        self.smoother.smooth(f0, &mut self.s0);
        self.smoother.smooth(f1, &mut self.s1);
        if !derivatives::compute_derivatives(
            &self.s0,
            &self.s1,
            self.cfg.cell,
            &mut self.scratch,
            &mut self.deriv,
        ) {
            return Err(bad("frames smaller than the derivative cell"));
        }
        let thr = self.cfg.gradient_threshold;
        let rot_frame = PanTilt::new(
            rotation_during.a * frame_interval,
            rotation_during.b * frame_interval,
        );
        let foe = foe::foe_sign_count(
            &self.deriv,
            &k,
            thr,
            &self.cfg.foe,
            self.cfg.min_pixels,
            rot_frame,
            &mut self.foe_hist,
        );
        let mut ctx = PairContext {
            cam: &k,
            cfg: &self.cfg,
            smoothed: [&self.s0, &self.s1],
            deriv: &self.deriv,
            foe: &foe,
            xs: &mut self.xs,
            robust: &mut self.robust,
            have_weights: &mut self.have_weights,
        };
        match self.cfg.method.fit(&mut ctx)? {
            Fitted::Foe(f, pixels_used) => Ok(Estimate {
                observation: Observation::Foe(f),
                foe: Some(f),
                affine: None,
                quadratic: None,
                pixels_used,
                condition: None,
                covariance: None,
            }),
            Fitted::Affine(fit) => {
                // Per unit time: a tiny interval can overflow what was
                // finite per frame. The robust method's weights then belong
                // to no estimate (found by the property tests, issue 14).
                let params = AffineParams(fit.params.0.map(|v| v / frame_interval));
                let quadratic = fit.quadratic.map(|q| q.map(|v| v / frame_interval));
                let what = if !params.is_finite() {
                    Some("affine parameters")
                } else if !quadratic.is_none_or(|q| q.iter().all(|v| v.is_finite())) {
                    Some("quadratic parameters")
                } else {
                    None
                };
                if let Some(what) = what {
                    self.have_weights = false;
                    return Err(Degeneracy::NonFinite { what });
                }
                Ok(Estimate {
                    observation: Observation::Affine(AffineObservation {
                        params,
                        rotation_during,
                    }),
                    foe: foe.ok().map(|f| f.0),
                    affine: Some(params),
                    quadratic,
                    pixels_used: fit.pixels_used,
                    condition: Some(fit.condition),
                    covariance: fit
                        .covariance()
                        .map(|c| c / (frame_interval * frame_interval))
                        .filter(|c| c.iter().all(|v| v.is_finite())),
                })
            }
        }
    }

    /// Derivatives of the last pair (of the smoothed input frames, not
    /// warped); empty before the first pair or after bad input.
    pub fn derivatives(&self) -> &Derivatives {
        &self.deriv
    }

    /// The robust estimator's final weights (inlier mask in [0, 1], on the
    /// grid of [`Estimator::derivatives`]) after a successful robust estimate.
    pub fn inlier_weights(&self) -> Option<&GrayImage> {
        self.have_weights.then(|| self.robust.weights())
    }

    /// The predicted standard deviation of the robust estimator's flow at
    /// the image corners for the last pair, pixels per frame (see
    /// `RobustEstimator::flow_sd_px`; `None` for the other methods or when
    /// the estimate failed before the finest level).
    pub fn robust_flow_sd_px(&self) -> Option<f64> {
        if self.cfg.method == Method::Robust {
            self.robust.flow_sd_px()
        } else {
            None
        }
    }

    /// Normal-flow arrows of the last pair (see
    /// `normal_flow::normal_flow_arrows`): every `step`-th sample, origin
    /// and vector in pixels (per frame).
    pub fn normal_flow_arrows(&self, step: usize, out: &mut Vec<([f32; 2], [f32; 2])>) {
        normal_flow::normal_flow_arrows(&self.deriv, self.cfg.gradient_threshold, step, out);
    }
}

#[cfg(test)]
mod registry_tests {
    use super::*;

    #[test]
    fn serde_names_are_the_registered_names() {
        for m in Method::ALL {
            let v: Method = serde_json::from_value(serde_json::json!(m.name())).unwrap();
            assert_eq!(v, *m);
        }
        assert_eq!(Method::Foe.delivers(), ObservationKind::Foe);
        assert_eq!(
            Method::Robust.delivers(),
            ObservationKind::AffineWithRotation
        );
    }
}
