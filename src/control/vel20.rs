//! The angular-velocity law on a1, a4, Eq. 20.
//!
//! Setting `Ȧ = Ḃ = 0` in Eq. 16 and using `C = a_r = 0` gives Eq. 20:
//!
//! ```text
//! (A, B)ᵀ = ½ | 0   −τc | ( λ (−a1, −a4)ᵀ − (a1/τc, a4/τc)ᵀ )
//!             | τc   0  |
//! ```
//!
//! i.e. `A = ½ (1 + λτc) a4`, `B = −½ (1 + λτc) a1`.
//!
//! In continuous control the rotation being applied is inside the
//! observation (`a1 = −U/Z0 − B`, Eq. 13), so the command feeds back on
//! itself with gain `½ (1 + λτc)`: the loop loses stability when `λτc > 1`
//! (see `scenarios/vel20-deep-scene.toml` and docs/scenarios.md).

use super::{checked_tau, finite_output, half_tau_rotation, Command, LawOutput};
use crate::observation::{AffineObservation, Degeneracy};

/// Eq. 20. Needs `1/τc > 0` (an approaching camera).
pub fn control(obs: &AffineObservation, lambda: f64) -> Result<LawOutput, Degeneracy> {
    let p = &obs.params;
    if !p.is_finite() {
        return Err(Degeneracy::NonFinite {
            what: "affine parameters",
        });
    }
    let tau = checked_tau(p.inv_tau())?;
    let (a1, a4) = (p.a1(), p.a4());
    let r = [-lambda * a1 - a1 / tau, -lambda * a4 - a4 / tau];
    finite_output(LawOutput {
        command: Command::Velocity(half_tau_rotation(tau, r)),
        task: [a1, a4],
    })
}

control_law! {
    /// The angular-velocity law on a1, a4 (Eq. 20) as a registered [`super::ControlLaw`].
    Vel20Law, name: "vel20", equation: "Eq. 20", needs: Affine,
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
        let out = control(&obs, 0.05).unwrap();
        assert_eq!(out.command, Command::Velocity(PanTilt::ZERO));
    }

    #[test]
    fn closed_form() {
        let p = AffineParams([0.02, 0.04, 0.0, -0.03, 0.0, 0.06]);
        let obs = AffineObservation {
            params: p,
            rotation_during: PanTilt::ZERO,
        };
        let out = control(&obs, 0.05).unwrap();
        let tau = 1.0 / p.inv_tau();
        let g = 0.5 * (1.0 + 0.05 * tau);
        assert_eq!(
            out.command,
            Command::Velocity(PanTilt::new(g * -0.03, -g * 0.02))
        );
    }

    #[test]
    fn receding_camera_is_degenerate() {
        let obs = AffineObservation {
            params: AffineParams([0.01, -0.05, 0.0, 0.0, 0.0, -0.05]),
            rotation_during: PanTilt::ZERO,
        };
        assert!(matches!(
            control(&obs, 0.05),
            Err(Degeneracy::NonPositiveW { .. })
        ));
        let flat = AffineObservation {
            params: AffineParams([0.01, 0.0, 0.0, 0.0, 0.0, 0.0]),
            ..obs
        };
        assert!(matches!(
            control(&flat, 0.05),
            Err(Degeneracy::NonPositiveW { .. })
        ));
    }
}
