//! The angular-velocity law on `U_z = U/Z0`, `V_z = V/Z0`, Eq. 22.
//!
//! The observations are recovered from the affine parameters and the
//! rotation `(A_obs, B_obs)` that was applied while they were measured
//! (Eq. 13): `U_z = −a1 − B_obs`, `V_z = −a4 + A_obs`. Imposing
//! `(U̇_z, V̇_z) = −λ (U_z, V_z)` with the approximations of Eq. 17 and `C = 0`
//! gives Eq. 22:
//!
//! ```text
//! (A, B)ᵀ = ½ | 0   −τc | ( λ (U_z, V_z)ᵀ − (a1/τc, a4/τc)ᵀ )
//!             | τc   0  |
//! ```
//!
//! In discrete control (`A_obs = B_obs = 0`) it coincides with Eq. 20.

use super::{checked_tau, finite_output, half_tau_rotation, Command, LawOutput};
use crate::observation::{AffineObservation, Degeneracy};

/// `(U_z, V_z)` from an affine observation (the relation under Eq. 22).
pub fn translation_over_depth(obs: &AffineObservation) -> [f64; 2] {
    let w = obs.rotation_during;
    [-obs.params.a1() - w.b, -obs.params.a4() + w.a]
}

/// Eq. 22. Needs `1/τc > 0` (an approaching camera).
pub fn control(obs: &AffineObservation, lambda: f64) -> Result<LawOutput, Degeneracy> {
    let p = &obs.params;
    if !p.is_finite() || !obs.rotation_during.is_finite() {
        return Err(Degeneracy::NonFinite {
            what: "affine observation",
        });
    }
    let tau = checked_tau(p.inv_tau())?;
    let [uz, vz] = translation_over_depth(obs);
    let r = [lambda * uz - p.a1() / tau, lambda * vz - p.a4() / tau];
    finite_output(LawOutput {
        command: Command::Velocity(half_tau_rotation(tau, r)),
        task: [uz, vz],
    })
}

control_law! {
    /// The angular-velocity law on U/Z0, V/Z0 (Eq. 22) as a registered [`super::ControlLaw`].
    Vel22Law, name: "vel22", equation: "Eq. 22", needs: AffineWithRotation,
    feature: affine_of, |p, a, current| control(a, p.lambda)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observation::{AffineParams, PanTilt};

    #[test]
    fn zero_command_at_goal() {
        let obs = AffineObservation {
            params: AffineParams([0.0, 0.05, 0.0, 0.0, 0.0, 0.05]),
            rotation_during: PanTilt::ZERO,
        };
        let out = control(&obs, 0.1).unwrap();
        assert_eq!(out.command, Command::Velocity(PanTilt::ZERO));
        assert_eq!(out.task, [0.0, 0.0]);
    }

    #[test]
    fn equals_eq20_in_discrete_control() {
        let p = AffineParams([0.02, 0.04, 0.0, -0.03, 0.0, 0.06]);
        let obs = AffineObservation {
            params: p,
            rotation_during: PanTilt::ZERO,
        };
        let a = control(&obs, 0.05).unwrap().command;
        let b = super::super::vel20::control(&obs, 0.05).unwrap().command;
        let (Command::Velocity(a), Command::Velocity(b)) = (a, b) else {
            panic!()
        };
        assert!((a.a - b.a).abs() < 1e-15 && (a.b - b.b).abs() < 1e-15);
    }

    #[test]
    fn removes_the_observed_rotation() {
        // U/Z0 = 0.03 observed under B_obs = 0.01: a1 = −0.03 − 0.01.
        let obs = AffineObservation {
            params: AffineParams([-0.04, 0.05, 0.0, 0.0, 0.0, 0.05]),
            rotation_during: PanTilt::new(0.0, 0.01),
        };
        let [uz, vz] = translation_over_depth(&obs);
        assert!((uz - 0.03).abs() < 1e-15 && vz == 0.0);
    }
}
