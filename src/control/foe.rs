//! The FOE law, Eq. 8: the focus of expansion treated as a geometric feature.
//!
//! Under pan `A` and tilt `B` the FOE `(x_f, y_f) = (U/W, V/W)` moves as
//! `ṡ = L (A, B)ᵀ` with (from Eq. 2, a point at infinity)
//!
//! ```text
//! L = | x_f y_f     −(1 + x_f²) |
//!     | 1 + y_f²    −x_f y_f    |
//! ```
//!
//! and the law `(A, B) = −λ L⁻¹ (s − s*)` (Eq. 8) makes the task
//! `e = s − s*` decay as `ė = −λ e`. `det L = 1 + x_f² + y_f² ≥ 1`, so `L` is
//! always invertible.

use super::{Command, LawOutput};
use crate::camera::FocalPoint;
use crate::observation::{Degeneracy, FoeObservation, PanTilt};

/// The interaction matrix `L` of the FOE under pan/tilt (Eq. 8), row-major.
pub fn interaction_matrix(f: FocalPoint) -> [[f64; 2]; 2] {
    [
        [f.x * f.y, -(1.0 + f.x * f.x)],
        [1.0 + f.y * f.y, -f.x * f.y],
    ]
}

/// `L⁻¹` as printed under Eq. 8.
pub fn interaction_inverse(f: FocalPoint) -> [[f64; 2]; 2] {
    let d = 1.0 + f.x * f.x + f.y * f.y;
    [
        [-f.x * f.y / d, (1.0 + f.x * f.x) / d],
        [-(1.0 + f.y * f.y) / d, f.x * f.y / d],
    ]
}

/// Eq. 8: `(A, B) = −λ L⁻¹ (x_f − x_f*, y_f − y_f*)`.
pub fn control(
    obs: &FoeObservation,
    target: FocalPoint,
    lambda: f64,
) -> Result<LawOutput, Degeneracy> {
    let f = obs.foe;
    if !f.is_finite() {
        return Err(Degeneracy::FoeAtInfinity);
    }
    let e = [f.x - target.x, f.y - target.y];
    let li = interaction_inverse(f);
    let a = -lambda * (li[0][0] * e[0] + li[0][1] * e[1]);
    let b = -lambda * (li[1][0] * e[0] + li[1][1] * e[1]);
    Ok(LawOutput {
        command: Command::Velocity(PanTilt::new(a, b)),
        task: e,
    })
}

control_law! {
    /// The FOE law (Eq. 8) as a registered [`super::ControlLaw`].
    FoeLaw, name: "foe", equation: "Eq. 8", needs: Foe,
    feature: foe_of, |p, f, current| control(f, p.target, p.lambda)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The FOE of translation `t` (camera frame).
    fn foe_of(t: [f64; 3]) -> FocalPoint {
        FocalPoint::new(t[0] / t[2], t[1] / t[2])
    }

    /// `T` after rotating the camera by `(A, B)` for `h` (exact, Eq. 14).
    fn rotate(t: [f64; 3], w: PanTilt, h: f64) -> [f64; 3] {
        crate::world::rotate_translation(t, w, h)
    }

    #[test]
    fn interaction_matrix_matches_finite_differences() {
        let t = [0.3, -0.2, 1.0];
        let h = 1e-6;
        let f0 = foe_of(t);
        let l = interaction_matrix(f0);
        for (col, w) in [PanTilt::new(1.0, 0.0), PanTilt::new(0.0, 1.0)]
            .into_iter()
            .enumerate()
        {
            let f1 = foe_of(rotate(t, w, h));
            let dx = (f1.x - f0.x) / h;
            let dy = (f1.y - f0.y) / h;
            assert!(
                (dx - l[0][col]).abs() < 1e-5,
                "col {col}: {dx} vs {}",
                l[0][col]
            );
            assert!(
                (dy - l[1][col]).abs() < 1e-5,
                "col {col}: {dy} vs {}",
                l[1][col]
            );
        }
    }

    #[test]
    fn inverse_is_inverse() {
        let f = FocalPoint::new(0.4, -0.7);
        let l = interaction_matrix(f);
        let li = interaction_inverse(f);
        let p = |i: usize, j: usize| l[i][0] * li[0][j] + l[i][1] * li[1][j];
        assert!((p(0, 0) - 1.0).abs() < 1e-12 && (p(1, 1) - 1.0).abs() < 1e-12);
        assert!(p(0, 1).abs() < 1e-12 && p(1, 0).abs() < 1e-12);
    }

    #[test]
    fn zero_command_at_goal_and_decay_direction() {
        let target = FocalPoint::new(0.1, -0.05);
        let out = control(
            &FoeObservation {
                foe: target,
                outside: false,
            },
            target,
            0.2,
        )
        .unwrap();
        assert_eq!(out.command, Command::Velocity(PanTilt::ZERO));
        // Off the goal, L · command = −λ e.
        let f = FocalPoint::new(0.3, 0.2);
        let out = control(
            &FoeObservation {
                foe: f,
                outside: false,
            },
            FocalPoint::default(),
            0.2,
        )
        .unwrap();
        let Command::Velocity(w) = out.command else {
            panic!("velocity law")
        };
        let l = interaction_matrix(f);
        assert!((l[0][0] * w.a + l[0][1] * w.b + 0.2 * 0.3).abs() < 1e-12);
        assert!((l[1][0] * w.a + l[1][1] * w.b + 0.2 * 0.2).abs() < 1e-12);
    }

    #[test]
    fn non_finite_foe_is_degenerate() {
        let obs = FoeObservation {
            foe: FocalPoint::new(f64::INFINITY, 0.0),
            outside: true,
        };
        assert_eq!(
            control(&obs, FocalPoint::default(), 0.2),
            Err(Degeneracy::FoeAtInfinity)
        );
    }
}
