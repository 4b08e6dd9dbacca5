//! The report's four alignment laws, one file each, behind one trait.
//!
//! Every law implements [`ControlLaw`]: it declares the observation it needs
//! ([`ControlLaw::NEEDS`], checked against the scenario's world and estimator
//! before a run starts) and maps an [`Observation`] (and, for the
//! acceleration law, the rotation being applied) to a pan/tilt [`Command`].
//! A law does not know whether its observation is exact (the kinematic world,
//! §6.1) or measured from images (§4.1, §5.3): the kinematic simulation and
//! the robot loop call exactly this code, through [`crate::servo::ControlLoop`].
//!
//! | law | file | equation | observation | output |
//! |-----|------|----------|-------------|--------|
//! | [`LawKind::Foe`] | `foe.rs` | Eq. 8 | FOE | angular velocity |
//! | [`LawKind::Accel`] | `accel.rs` | Eq. 18 | a1…a6 | angular acceleration |
//! | [`LawKind::Vel20`] | `vel20.rs` | Eq. 20 | a1…a6 | angular velocity |
//! | [`LawKind::Vel22`] | `vel22.rs` | Eq. 22 | a1…a6 + rotation during observation | angular velocity |
//!
//! Adding a law: one file with a unit struct implementing [`ControlLaw`]
//! (the `control_law!` shorthand declares both), plus one line in the
//! `laws!` registration below (docs/ARCHITECTURE.md).

/// Declares a law file's unit struct and its [`ControlLaw`] impl in one
/// place: the name, the report's equation, the observation it needs, which
/// feature of the observation it reads (`foe_of` or `affine_of`), and the
/// law itself as `|params, feature, current| expression`.
macro_rules! control_law {
    (
        $(#[$doc:meta])*
        $ty:ident, name: $name:literal, equation: $eq:literal, needs: $needs:ident,
        feature: $of:ident, |$p:ident, $f:ident, $cur:ident| $body:expr
    ) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy)]
        pub struct $ty;

        impl $crate::control::ControlLaw for $ty {
            const NAME: &'static str = $name;
            const EQUATION: &'static str = $eq;
            const NEEDS: $crate::observation::ObservationKind =
                $crate::observation::ObservationKind::$needs;

            fn compute(
                $p: &$crate::control::LawParams,
                obs: &$crate::observation::Observation,
                $cur: $crate::observation::PanTilt,
            ) -> Result<$crate::control::LawOutput, $crate::observation::Degeneracy> {
                let $f = $crate::control::$of(obs, Self::NAME)?;
                let _ = $cur;
                $body
            }
        }
    };
}

pub mod accel;
pub mod foe;
pub mod vel20;
pub mod vel22;

use crate::camera::FocalPoint;
use crate::error::{positive, FieldError};
use crate::observation::{Degeneracy, Observation, ObservationKind, PanTilt};
use serde::{Deserialize, Serialize};

/// A control law of the alignment task, ViSP-style: the law sees the world
/// only through the observation it declares.
pub trait ControlLaw {
    /// The name used in scenario files, outputs and `--law` (lower case).
    const NAME: &'static str;
    /// The report's equation, for listings and recordings.
    const EQUATION: &'static str;
    /// The observation the law needs.
    const NEEDS: ObservationKind;
    /// The command for one observation. `current` is the angular velocity
    /// being applied now. A degenerate observation, or one whose command
    /// overflows, is an error value, never a NaN or infinite command.
    fn compute(
        params: &LawParams,
        obs: &Observation,
        current: PanTilt,
    ) -> Result<LawOutput, Degeneracy>;
}

/// The gains of a configured law (from `[law]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawParams {
    /// Gain λ > 0 of `ė = −λ e`.
    pub lambda: f64,
    /// Target FOE `(x*, y*)` (FOE law).
    pub target: FocalPoint,
}

/// The registration of every law: `Variant => file::Type`. Generates
/// [`LawKind`] (the closed choice of scenario files and the command line) and
/// its dispatch to the [`ControlLaw`] implementations.
macro_rules! laws {
    ($($(#[$doc:meta])* $variant:ident => $law:ty,)*) => {
        /// Which control law a scenario uses (one variant per registered law).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
        #[serde(rename_all = "lowercase")]
        pub enum LawKind {
            $($(#[$doc])* $variant,)*
        }

        impl LawKind {
            /// Every registered law, in listing order.
            pub const ALL: &'static [LawKind] = &[$(LawKind::$variant,)*];

            /// The name used in scenario files and outputs.
            pub fn name(&self) -> &'static str {
                match self { $(LawKind::$variant => <$law as ControlLaw>::NAME,)* }
            }

            /// The report's equation.
            pub fn equation(&self) -> &'static str {
                match self { $(LawKind::$variant => <$law as ControlLaw>::EQUATION,)* }
            }

            /// The observation the law needs.
            pub fn needs(&self) -> ObservationKind {
                match self { $(LawKind::$variant => <$law as ControlLaw>::NEEDS,)* }
            }

            fn compute(
                &self,
                p: &LawParams,
                obs: &Observation,
                current: PanTilt,
            ) -> Result<LawOutput, Degeneracy> {
                match self {
                    $(LawKind::$variant => <$law as ControlLaw>::compute(p, obs, current),)*
                }
            }
        }
    };
}

laws! {
    /// FOE law, Eq. 8.
    Foe => foe::FoeLaw,
    /// Angular-acceleration law on a1, a4, Eq. 18 (rejected by the authors).
    Accel => accel::AccelLaw,
    /// Angular-velocity law on a1, a4, Eq. 20.
    Vel20 => vel20::Vel20Law,
    /// Angular-velocity law on U/Z0, V/Z0, Eq. 22.
    Vel22 => vel22::Vel22Law,
}

/// The FOE of an observation, or the refusal of law `law`.
pub(crate) fn foe_of<'a>(
    obs: &'a Observation,
    law: &'static str,
) -> Result<&'a crate::observation::FoeObservation, Degeneracy> {
    match obs {
        Observation::Foe(f) => Ok(f),
        _ => Err(Degeneracy::WrongObservation { law }),
    }
}

/// The affine parameters of an observation, or the refusal of law `law`.
pub(crate) fn affine_of<'a>(
    obs: &'a Observation,
    law: &'static str,
) -> Result<&'a crate::observation::AffineObservation, Degeneracy> {
    match obs {
        Observation::Affine(a) => Ok(a),
        _ => Err(Degeneracy::WrongObservation { law }),
    }
}

/// The `[law]` section of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LawConfig {
    /// Which law: `foe`, `accel`, `vel20` or `vel22`.
    pub name: LawKind,
    /// Gain λ > 0 of the exponential decay `ė = −λ e` (per unit time).
    pub lambda: f64,
    /// Target FOE `(x*, y*)` in focal units for the FOE law (default: the
    /// image centre, i.e. alignment). Ignored by the affine laws, whose
    /// targets are `a1* = a4* = 0` (or `U_z* = V_z* = 0`).
    #[serde(default)]
    pub target: [f64; 2],
}

impl LawConfig {
    /// Checks λ > 0 and a finite target.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("lambda", self.lambda)?;
        for (i, v) in self.target.iter().enumerate() {
            crate::error::finite(&format!("target[{i}]"), *v)?;
        }
        Ok(())
    }
}

/// What a law asks the actuator to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Hold this angular velocity `(A, B)` until the next command.
    Velocity(PanTilt),
    /// Apply this angular acceleration `(Ȧ, Ḃ)`; the caller integrates it
    /// into the angular velocity (one tick = one unit of time in the
    /// kinematic world).
    Acceleration(PanTilt),
}

impl Command {
    /// The angular velocity to hold for the next `dt`, given the one held so
    /// far: the velocity itself, or `current + acceleration · dt`.
    pub fn velocity_after(&self, current: PanTilt, dt: f64) -> PanTilt {
        match *self {
            Command::Velocity(w) => w,
            Command::Acceleration(acc) => {
                PanTilt::new(current.a + acc.a * dt, current.b + acc.b * dt)
            }
        }
    }
}

/// A law's answer for one observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawOutput {
    /// The command to carry out.
    pub command: Command,
    /// The task function `e = s − s*` (Eq. 3 with M = I) for this observation.
    pub task: [f64; 2],
}

impl LawOutput {
    /// Norm of the task function, `‖s − s*‖`.
    pub fn task_norm(&self) -> f64 {
        self.task[0].hypot(self.task[1])
    }
}

/// A configured control law, ready to be called once per observation.
#[derive(Debug, Clone, PartialEq)]
pub struct Law {
    kind: LawKind,
    params: LawParams,
}

impl Law {
    /// Builds the law of a validated configuration.
    pub fn new(cfg: &LawConfig) -> Result<Self, FieldError> {
        cfg.validate()?;
        Ok(Self {
            kind: cfg.name,
            params: LawParams {
                lambda: cfg.lambda,
                target: FocalPoint::new(cfg.target[0], cfg.target[1]),
            },
        })
    }

    /// The law's kind.
    pub fn kind(&self) -> LawKind {
        self.kind
    }

    /// The gain λ.
    pub fn lambda(&self) -> f64 {
        self.params.lambda
    }

    /// Computes the command for one observation. `current` is the angular
    /// velocity being applied now (the acceleration law needs it, Eq. 18; the
    /// other laws ignore it). A degenerate observation is an error value, never
    /// a NaN command.
    pub fn compute(&self, obs: &Observation, current: PanTilt) -> Result<LawOutput, Degeneracy> {
        // A law refuses an observation of the wrong kind itself (its
        // `foe_of`/`affine_of` accessor) and a non-finite result
        // (`finite_output`).
        self.kind.compute(&self.params, obs, current)
    }
}

/// A law's output, or [`Degeneracy::NonFinite`] when its command or task
/// is not finite: finite but huge observations, gains or rotations
/// overflow (or give ∞ − ∞) in the laws' products. Every law's `control`
/// ends with it, so that [`ControlLaw::compute`], [`Law::compute`] and the
/// laws' own functions never return NaN or ∞ (the property tests of issue
/// 14 found an infinite `vel20` command through [`ControlLaw::compute`];
/// only [`Law::compute`] checked).
pub(crate) fn finite_output(out: LawOutput) -> Result<LawOutput, Degeneracy> {
    let (Command::Velocity(w) | Command::Acceleration(w)) = out.command;
    if !w.is_finite() || !out.task.iter().all(|v| v.is_finite()) {
        return Err(Degeneracy::NonFinite {
            what: "control command",
        });
    }
    Ok(out)
}

/// The common form of Eqs. 20 and 22: `(A, B)ᵀ = ½ [[0, −τc], [τc, 0]] r`.
pub(crate) fn half_tau_rotation(tau: f64, r: [f64; 2]) -> PanTilt {
    PanTilt::new(0.5 * (-tau * r[1]), 0.5 * (tau * r[0]))
}

/// `1/τc` from an affine observation (Eq. 17), checked positive and finite:
/// the velocity laws multiply by τc, which needs an approaching camera.
pub(crate) fn checked_tau(inv_tau: f64) -> Result<f64, Degeneracy> {
    if !inv_tau.is_finite() {
        return Err(Degeneracy::NonFinite { what: "1/τc" });
    }
    if inv_tau <= 0.0 {
        return Err(Degeneracy::NonPositiveW { value: inv_tau });
    }
    let tau = 1.0 / inv_tau;
    if !tau.is_finite() {
        return Err(Degeneracy::NonFinite { what: "τc" });
    }
    Ok(tau)
}

#[cfg(test)]
mod registry_tests {
    use super::*;

    #[test]
    fn a_law_keeps_its_kind_and_gain() {
        for &kind in LawKind::ALL {
            let law = Law::new(&LawConfig {
                name: kind,
                lambda: 0.37,
                target: [0.0, 0.0],
            })
            .unwrap();
            assert_eq!((law.kind(), law.lambda()), (kind, 0.37));
        }
    }

    #[test]
    fn task_norm_is_the_euclidean_norm_of_the_task() {
        let out = LawOutput {
            command: Command::Velocity(PanTilt { a: 0.0, b: 0.0 }),
            task: [3.0, -4.0],
        };
        assert_eq!(out.task_norm(), 5.0);
    }

    #[test]
    fn serde_names_are_the_registered_names() {
        for k in LawKind::ALL {
            let v: LawKind = serde_json::from_value(serde_json::json!(k.name())).unwrap();
            assert_eq!(v, *k);
            assert!(k.equation().starts_with("Eq. "), "{}", k.equation());
        }
        assert_eq!(LawKind::ALL.len(), 4);
    }

    /// Regression (property tests, issue 14): finite observations whose
    /// command overflows gave ∞ or NaN through [`ControlLaw::compute`] and
    /// the laws' functions (only [`Law::compute`] checked); now every entry
    /// point refuses them as `non_finite`. The `vel20` case is the one the
    /// property found (shrunk); the NaN cases of `vel22` and `accel` are
    /// made by hand.
    #[test]
    fn overflowing_commands_are_refused_through_every_entry_point() {
        use crate::observation::{AffineObservation, AffineParams};
        let affine = |p: [f64; 6], w: PanTilt| {
            Observation::Affine(AffineObservation {
                params: AffineParams(p),
                rotation_during: w,
            })
        };
        let cases = [
            // The property's shrunk case: A = ½ (1 + λτc) a4 = ∞.
            (
                LawKind::Vel20,
                0.001,
                affine([0.0, 0.0, 0.0, f64::MAX, 0.0, 0.0204], PanTilt::ZERO),
                PanTilt::ZERO,
            ),
            // λ U_z − a1/τc = ∞ − ∞ (U_z = −a1 − B ≈ f64::MAX, τc = 10⁻³⁰⁰): NaN.
            (
                LawKind::Vel22,
                2.0,
                affine(
                    [1e10, 1e300, 0.0, 0.0, 0.0, 1e300],
                    PanTilt::new(0.0, -f64::MAX),
                ),
                PanTilt::ZERO,
            ),
            // 1/τc = (a2 + a6)/2 = ∞, times a1 = 0: NaN.
            (
                LawKind::Accel,
                1.0,
                affine([0.0, f64::MAX, 0.0, 0.0, 0.0, f64::MAX], PanTilt::ZERO),
                PanTilt::ZERO,
            ),
        ];
        for (kind, lambda, obs, current) in cases {
            let p = LawParams {
                lambda,
                target: FocalPoint::default(),
            };
            let law = Law::new(&LawConfig {
                name: kind,
                lambda,
                target: [0.0, 0.0],
            })
            .unwrap();
            let Observation::Affine(a) = &obs else {
                unreachable!()
            };
            let direct = match kind {
                LawKind::Vel20 => vel20::control(a, lambda),
                LawKind::Vel22 => vel22::control(a, lambda),
                _ => accel::control(a, current, lambda),
            };
            for (via, r) in [
                ("Law", law.compute(&obs, current)),
                ("ControlLaw", kind.compute(&p, &obs, current)),
                ("control", direct),
            ] {
                assert_eq!(
                    r,
                    Err(Degeneracy::NonFinite {
                        what: "control command"
                    }),
                    "{} via {via}",
                    kind.name()
                );
            }
        }
    }

    #[test]
    fn a_law_refuses_the_wrong_observation() {
        let law = Law::new(&LawConfig {
            name: LawKind::Vel22,
            lambda: 1.0,
            target: [0.0, 0.0],
        })
        .unwrap();
        let obs = Observation::Foe(crate::observation::FoeObservation {
            foe: FocalPoint::new(0.1, 0.0),
            outside: false,
        });
        assert_eq!(
            law.compute(&obs, PanTilt::ZERO),
            Err(Degeneracy::WrongObservation { law: "vel22" })
        );
    }
}
