//! The angular-acceleration law, Eq. 18 (rejected by the authors, §5.2.1).
//!
//! With `s = (a1, a4)` and the approximations of Eq. 17
//! (`1/τc ≈ (a2 + a6)/2`, `C ≈ a_r = (a3 − a5)/2`), Eq. 16 becomes
//! `ṡ = L_a (A, B)ᵀ + (−Ḃ, Ȧ)ᵀ + (b1a, b2a)ᵀ` with
//!
//! ```text
//! L_a = | −a_r    2/τc |      b1a =  a4 a_r + a1/τc
//!       | −2/τc  −a_r  |      b2a = −a1 a_r + a4/τc
//! ```
//!
//! and imposing `ṡ = −λ (s − s*)` gives Eq. 18:
//! `(−Ḃ, Ȧ)ᵀ = −λ (s − s*) − L_a (A, B)ᵀ − (b1a, b2a)ᵀ`.
//! The output is an angular acceleration; the caller integrates it into
//! `(A, B)`. The law can settle in *fixation* (`a1 = a4 = 0` with `A, B ≠ 0`,
//! Appendix 2) and, pulled out of it, align the camera backwards (Fig. 8).

use super::{finite_output, Command, LawOutput};
use crate::observation::{AffineObservation, Degeneracy, PanTilt};

/// `L_a` of Eq. 17, row-major.
pub fn interaction_matrix(inv_tau: f64, a_r: f64) -> [[f64; 2]; 2] {
    [[-a_r, 2.0 * inv_tau], [-2.0 * inv_tau, -a_r]]
}

/// `(b1a, b2a)` of Eq. 17.
pub fn drift(a1: f64, a4: f64, inv_tau: f64, a_r: f64) -> [f64; 2] {
    [a4 * a_r + a1 * inv_tau, -a1 * a_r + a4 * inv_tau]
}

/// Eq. 18, with `current = (A, B)` the angular velocity being applied.
/// No division by τc occurs, so a receding camera (1/τc < 0) is still
/// computed: that is how Fig. 8 ends aligned backwards.
pub fn control(
    obs: &AffineObservation,
    current: PanTilt,
    lambda: f64,
) -> Result<LawOutput, Degeneracy> {
    let p = &obs.params;
    if !p.is_finite() {
        return Err(Degeneracy::NonFinite {
            what: "affine parameters",
        });
    }
    let (a1, a4) = (p.a1(), p.a4());
    let (it, ar) = (p.inv_tau(), p.a_r());
    let l = interaction_matrix(it, ar);
    let b = drift(a1, a4, it, ar);
    let e = [a1, a4];
    let minus_bdot = -lambda * e[0] - (l[0][0] * current.a + l[0][1] * current.b) - b[0];
    let adot = -lambda * e[1] - (l[1][0] * current.a + l[1][1] * current.b) - b[1];
    finite_output(LawOutput {
        command: Command::Acceleration(PanTilt::new(adot, -minus_bdot)),
        task: e,
    })
}

control_law! {
    /// The angular-acceleration law (Eq. 18) as a registered [`super::ControlLaw`].
    AccelLaw, name: "accel", equation: "Eq. 18", needs: Affine,
    feature: affine_of, |p, a, current| control(a, current, p.lambda)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observation::AffineParams;

    #[test]
    fn zero_command_at_goal() {
        // Aligned, no rotation: a1 = a4 = 0, a2 = a6 = 1/τc.
        let obs = AffineObservation {
            params: AffineParams([0.0, 0.05, 0.0, 0.0, 0.0, 0.05]),
            rotation_during: PanTilt::ZERO,
        };
        let out = control(&obs, PanTilt::ZERO, 0.1).unwrap();
        assert_eq!(out.command, Command::Acceleration(PanTilt::ZERO));
        assert_eq!(out.task, [0.0, 0.0]);
    }

    #[test]
    fn imposes_exponential_decay_of_the_model() {
        // ṡ predicted by Eq. 16 with the command must equal −λ s.
        let p = AffineParams([0.02, 0.04, 0.01, -0.03, -0.005, 0.06]);
        let w = PanTilt::new(0.01, -0.02);
        let obs = AffineObservation {
            params: p,
            rotation_during: w,
        };
        let out = control(&obs, w, 0.1).unwrap();
        let Command::Acceleration(acc) = out.command else {
            panic!()
        };
        let l = interaction_matrix(p.inv_tau(), p.a_r());
        let b = drift(p.a1(), p.a4(), p.inv_tau(), p.a_r());
        let s1 = l[0][0] * w.a + l[0][1] * w.b - acc.b + b[0];
        let s4 = l[1][0] * w.a + l[1][1] * w.b + acc.a + b[1];
        assert!((s1 + 0.1 * p.a1()).abs() < 1e-15 && (s4 + 0.1 * p.a4()).abs() < 1e-15);
    }
}
