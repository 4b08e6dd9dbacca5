//! Temporal filtering of the dynamic image parameters (issue 13; the
//! report's future work, §7: "Kalman filtering could be employed to predict
//! the focus of expansion or the affine motion parameters").
//!
//! # Model
//!
//! **Affine parameters** ([`affine`]). The state is the rotation-free part
//! of Eq. 13, `s = a − r(Ω_obs)` with `r(Ω) = (−B, 0, 0, A, 0, 0)`:
//! `s1 = −U/Z0`, `s4 = −V/Z0`, `s2 = a2`, `s3 = a3`, `s5 = a5`, `s6 = a6`
//! (focal units per second). A measurement taken while the camera rotated
//! at `Ω_obs` (continuous control; zero in discrete control) is
//! `z = a_meas − r(Ω_obs) = s + noise`, so the known rotation enters a1 and
//! a4 exactly. Between two measurements the state is propagated over the
//! time each rotation was held (the end of the pair, the control period,
//! the settle time, the next pair up to its middle) with Eq. 15
//! (`Ṫ = −Ω × T`, `C = 0`) and `Ż0 = −W`, `ν = W/Z0 ≈ (a2 + a6)/2`
//! (Eq. 17):
//!
//! ```text
//! ṡ1 = (B + s1) ν      ṡ4 = (s4 − A) ν      ṡ2 = ṡ6 = ν̇ = ν² − B s1 + A s4      ṡ3 = ṡ5 = 0
//! ```
//!
//! (classical Runge–Kutta sub-steps; the covariance through the Jacobian),
//! with a seventh state, the rotation gain `κ`: the images show
//! `(1 + κ) Ω_obs`, not exactly the commanded rotation (the drive's
//! tracking error; measured ≈ 0.035 on the AFMA6), so a measurement is
//! `z = s + r(κ Ω_obs) + noise`; plus a random
//! walk of density [`FilterConfig::process_noise`] for what the model
//! leaves out (the change of `Z0` as the axis sweeps an inclined scene, the
//! slopes `γ`).
//!
//! **Measurement noise** is the estimator's own: `R = m σ̂² N⁻¹`, the
//! inverse normal matrix of the (Tukey-weighted) least squares of §5.3 and
//! the residual scale (the robust 1.4826 · MAD, or the plain RMS residual),
//! see [`crate::motion::AffineFit::covariance`], times
//! [`FilterConfig::measurement_inflation`] `m` for the samples of one
//! derivative cell being one draw of the noise.
//!
//! **Gating**: a measurement whose squared Mahalanobis innovation
//! `yᵀ (P⁻ + R)⁻¹ y` exceeds [`FilterConfig::gate`] (χ²₆ at 0.999) is
//! [`Update::Gated`]: the law gets the prediction; after
//! [`FilterConfig::reset_after`] consecutive ones the filter restarts from
//! the measurement ([`Update::Reset`]). A degenerate pair (no texture,
//! ill-conditioned) is not a measurement: the filter predicts only and the
//! loop records the degeneracy as without the filter.
//!
//! **FOE** ([`foe`]): state `(U/W, V/W)`, exact Eq. 15 kinematics, a
//! configured measurement deviation (the sign count has no covariance).
//!
//! [`ObservationFilter`] is what the robot world (src/world/robot.rs) runs
//! between the estimator and the law; the laws are unchanged and receive
//! the filtered [`Observation`]. Off by default (`[estimator.filter]
//! enabled = false`).

pub mod affine;
pub mod config;
pub mod foe;

pub use affine::{AffineFilter, AffineStep};
pub use config::FilterConfig;
pub use foe::{FoeFilter, FoeStep};

use crate::motion::Estimate;
use crate::observation::{AffineObservation, Degeneracy, Observation, PanTilt};
use nalgebra::{SMatrix, SVector};

/// Propagates `x` over `dt` in `n` classical Runge–Kutta sub-steps of
/// `rate` (the state's time derivative and its Jacobian, the model of
/// either filter) and returns the transition matrix for the covariance:
/// the product of `I + J h` with `J` at the start of each sub-step.
pub(crate) fn runge_kutta<const D: usize>(
    x: &mut SVector<f64, D>,
    dt: f64,
    n: usize,
    rate: impl Fn(&SVector<f64, D>) -> (SVector<f64, D>, SMatrix<f64, D, D>),
) -> SMatrix<f64, D, D> {
    let h = dt / n as f64;
    let mut phi = SMatrix::<f64, D, D>::identity();
    for _ in 0..n {
        let (k1, j) = rate(x);
        let (k2, _) = rate(&(*x + k1 * (0.5 * h)));
        let (k3, _) = rate(&(*x + k2 * (0.5 * h)));
        let (k4, _) = rate(&(*x + k3 * h));
        phi = (SMatrix::<f64, D, D>::identity() + j * h) * phi;
        *x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    phi
}

/// What a measurement did to a filter (typed: a gated measurement is
/// recorded, never silently dropped).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Update {
    /// The first measurement: the state starts from it.
    Started,
    /// Folded in (innovation within the gate).
    Accepted,
    /// Outside the gate: the prediction is kept.
    Gated,
    /// The filter restarted from the measurement after
    /// [`FilterConfig::reset_after`] gated ones (or a singular innovation).
    Reset,
    /// An FOE outside the image (a direction only): passed on, the filter
    /// restarts from it.
    Outside,
    /// No measurement (degenerate pair, or no covariance): prediction only.
    PredictOnly,
}

impl Update {
    /// A short stable identifier for recordings and summaries.
    pub fn code(&self) -> &'static str {
        match self {
            Update::Started => "started",
            Update::Accepted => "accepted",
            Update::Gated => "gated",
            Update::Reset => "reset",
            Update::Outside => "outside",
            Update::PredictOnly => "predict_only",
        }
    }
}

/// One tick of the filter, for the records.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FilterStep {
    /// The affine filter's step and the raw measurement.
    Affine {
        /// The estimator's parameters (focal units per second).
        raw: [f64; 6],
        /// The rotation present during the pair.
        during: PanTilt,
        /// What the filter did.
        step: AffineStep,
    },
    /// The FOE filter's step and the raw FOE.
    Foe {
        /// The sign-count FOE, focal units.
        raw: [f64; 2],
        /// What the filter did.
        step: FoeStep,
    },
    /// A degenerate pair: the filter predicted only.
    PredictOnly,
}

impl FilterStep {
    /// What the filter did.
    pub fn update(&self) -> Update {
        match self {
            FilterStep::Affine { step, .. } => step.update,
            FilterStep::Foe { step, .. } => step.update,
            FilterStep::PredictOnly => Update::PredictOnly,
        }
    }

    /// The squared Mahalanobis distance of the innovation (0 when none).
    pub fn distance2(&self) -> f64 {
        match self {
            FilterStep::Affine { step, .. } => step.distance2,
            FilterStep::Foe { step, .. } => step.distance2,
            FilterStep::PredictOnly => 0.0,
        }
    }
}

/// Counts of a run's filter updates (for the JSON summary).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct FilterCounts {
    /// Measurements folded in.
    pub accepted: usize,
    /// Measurements gated out.
    pub gated: usize,
    /// Restarts (first measurement included).
    pub restarts: usize,
    /// Ticks without a measurement.
    pub predict_only: usize,
    /// Mean squared Mahalanobis innovation of the accepted and gated
    /// measurements (≈ 6 for the affine filter, 2 for the FOE, when the
    /// noise model is consistent).
    pub mean_distance2: f64,
}

/// The filter between the estimator and the law: the affine or FOE filter
/// (the estimator's method decides), the last step, and the run's counts.
#[derive(Debug, Clone, PartialEq)]
pub struct ObservationFilter {
    affine: AffineFilter,
    foe: FoeFilter,
    last: Option<FilterStep>,
    counts: FilterCounts,
    sum_d2: f64,
}

impl ObservationFilter {
    /// A filter with no state.
    pub fn new(cfg: &FilterConfig) -> Self {
        Self {
            affine: AffineFilter::new(cfg),
            foe: FoeFilter::new(cfg),
            last: None,
            counts: FilterCounts::default(),
            sum_d2: 0.0,
        }
    }

    /// Forgets everything (a new run).
    pub fn reset(&mut self) {
        self.affine.reset();
        self.foe.reset();
        self.last = None;
        self.counts = FilterCounts::default();
        self.sum_d2 = 0.0;
    }

    /// Propagates both filters over `dt` seconds of rotation at `w`.
    pub fn predict(&mut self, w: PanTilt, dt: f64) {
        self.affine.predict(w, dt);
        self.foe.predict(w, dt);
    }

    /// Filters one estimate taken while rotating at `during`: the
    /// observation the law gets. A degenerate estimate stays that
    /// degeneracy (the filter predicted only).
    pub fn observe(
        &mut self,
        est: Result<Estimate, Degeneracy>,
        during: PanTilt,
    ) -> Result<Observation, Degeneracy> {
        let (obs, step) = match est {
            Err(d) => (Err(d), FilterStep::PredictOnly),
            Ok(e) => match (e.observation, e.covariance) {
                (Observation::Affine(a), Some(cov)) => {
                    let step = self.affine.update(&a.params, during, &cov);
                    let obs = Observation::Affine(AffineObservation {
                        params: step.filtered,
                        rotation_during: a.rotation_during,
                    });
                    (
                        Ok(obs),
                        FilterStep::Affine {
                            raw: a.params.0,
                            during,
                            step,
                        },
                    )
                }
                (Observation::Affine(a), None) => {
                    (Ok(Observation::Affine(a)), FilterStep::PredictOnly)
                }
                (Observation::Foe(f), _) => {
                    let step = self.foe.update(&f);
                    (
                        Ok(Observation::Foe(step.filtered)),
                        FilterStep::Foe {
                            raw: [f.foe.x, f.foe.y],
                            step,
                        },
                    )
                }
            },
        };
        self.count(&step);
        self.last = Some(step);
        obs
    }

    fn count(&mut self, s: &FilterStep) {
        let c = &mut self.counts;
        match s.update() {
            Update::Accepted => c.accepted += 1,
            Update::Gated => c.gated += 1,
            Update::Started | Update::Reset | Update::Outside => c.restarts += 1,
            Update::PredictOnly => c.predict_only += 1,
        }
        if matches!(s.update(), Update::Accepted | Update::Gated) {
            self.sum_d2 += s.distance2();
            c.mean_distance2 = self.sum_d2 / (c.accepted + c.gated) as f64;
        }
    }

    /// The last tick's step.
    pub fn last(&self) -> Option<&FilterStep> {
        self.last.as_ref()
    }

    /// The run's counts so far.
    pub fn counts(&self) -> FilterCounts {
        self.counts
    }

    /// The affine filter.
    pub fn affine(&self) -> &AffineFilter {
        &self.affine
    }
}
