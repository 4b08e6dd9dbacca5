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
//!
//! A far FOE (a nearly sideways translation, `W → 0`) is computed without
//! loss: `L⁻¹ s = (y_f, −x_f)/det L` exactly, so the law is
//! `(A, B) = −λ ((y_f, −x_f)/det L − L⁻¹ s*)`, whose terms are small,
//! where the printed product `L⁻¹ (s − s*)` cancels terms of order `|s|`
//! (a command of 10⁴ rad per unit time, all rounding error, for an FOE at
//! 10²⁰) and overflows beyond `|s| ≈ 10¹⁵⁴` (NaN). Within
//! [`PRINTED_FORM_LIMIT`] the printed form is used, bit for bit as before.

use super::{finite_output, Command, LawOutput};
use crate::camera::FocalPoint;
use crate::observation::{Degeneracy, FoeObservation, PanTilt};

/// The interaction matrix `L` of the FOE under pan/tilt (Eq. 8), row-major.
pub fn interaction_matrix(f: FocalPoint) -> [[f64; 2]; 2] {
    [
        [f.x * f.y, -(1.0 + f.x * f.x)],
        [1.0 + f.y * f.y, -f.x * f.y],
    ]
}

/// Largest `|x_f|`, `|y_f|` for which the law uses the printed forms of
/// `L⁻¹` and of Eq. 8 (their relative rounding error grows as `|s|² ε`:
/// 10⁻¹⁰ here); beyond it, the rearranged forms of the module
/// documentation.
pub const PRINTED_FORM_LIMIT: f64 = 1e3;

/// `L⁻¹` as printed under Eq. 8; for an FOE beyond [`PRINTED_FORM_LIMIT`],
/// numerators and `det L` divided by the larger of `x_f²`, `y_f²` (the
/// same matrix, without the overflow of `x_f²` beyond 10¹⁵⁴). Every entry
/// lies in `[−1, 1]`.
pub fn interaction_inverse(f: FocalPoint) -> [[f64; 2]; 2] {
    let m = f.x.abs().max(f.y.abs());
    if m <= PRINTED_FORM_LIMIT {
        let d = 1.0 + f.x * f.x + f.y * f.y;
        return [
            [-f.x * f.y / d, (1.0 + f.x * f.x) / d],
            [-(1.0 + f.y * f.y) / d, f.x * f.y / d],
        ];
    }
    let (x, y, u2) = scaled(f, m);
    let d = u2 + x * x + y * y;
    [
        [-x * y / d, (u2 + x * x) / d],
        [-(u2 + y * y) / d, x * y / d],
    ]
}

/// `(x_f/m, y_f/m, 1/m²)` for `m = max(|x_f|, |y_f|) > 0`.
fn scaled(f: FocalPoint, m: f64) -> (f64, f64, f64) {
    let u = 1.0 / m;
    (f.x / m, f.y / m, u * u)
}

/// Eq. 8: `(A, B) = −λ L⁻¹ (x_f − x_f*, y_f − y_f*)` (for an FOE beyond
/// [`PRINTED_FORM_LIMIT`], `−λ ((y_f, −x_f)/det L − L⁻¹ s*)`, the same
/// without cancellation). A command or task function that overflows is
/// [`Degeneracy::NonFinite`].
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
    let m = f.x.abs().max(f.y.abs());
    let (a, b) = if m <= PRINTED_FORM_LIMIT {
        (
            -lambda * (li[0][0] * e[0] + li[0][1] * e[1]),
            -lambda * (li[1][0] * e[0] + li[1][1] * e[1]),
        )
    } else {
        // (y_f, −x_f)/det L with det L = m² (1/m² + x² + y²) in scaled terms.
        let (x, y, u2) = scaled(f, m);
        let d = u2 + x * x + y * y;
        let g = [y / d / m, -x / d / m];
        let t = [target.x, target.y];
        (
            -lambda * (g[0] - (li[0][0] * t[0] + li[0][1] * t[1])),
            -lambda * (g[1] - (li[1][0] * t[0] + li[1][1] * t[1])),
        )
    };
    finite_output(LawOutput {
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

    /// Regression (property tests, issue 14): an FOE far outside the image
    /// (`W → 0`) gave a command of pure rounding error (the printed
    /// product cancels terms of order `|s|`), then NaN once `x_f²`
    /// overflowed; it is `−λ (y_f, −x_f)/det L` for `s* = 0`.
    #[test]
    fn far_foe_gives_the_exact_small_command() {
        let lambda = 0.3;
        for (x, y) in [(1e20, 1e20), (-3e5, 2e4), (1e200, -3e250), (f64::MAX, 1.0)] {
            let obs = FoeObservation {
                foe: FocalPoint::new(x, y),
                outside: true,
            };
            let out = control(&obs, FocalPoint::default(), lambda).unwrap();
            let Command::Velocity(w) = out.command else {
                panic!("velocity law")
            };
            // det L = 1 + x² + y², evaluated without overflow.
            let m = f64::max(x.abs(), y.abs());
            let d = (1.0 / m).powi(2) + (x / m).powi(2) + (y / m).powi(2);
            let (a, b) = (-lambda * (y / m) / d / m, lambda * (x / m) / d / m);
            assert!(
                (w.a - a).abs() <= 1e-12 * a.abs() && (w.b - b).abs() <= 1e-12 * b.abs(),
                "FOE ({x}, {y}): {w:?}, expected ({a}, {b})"
            );
        }
        // A target: the command stays −λ L⁻¹ (s − s*), finite.
        let obs = FoeObservation {
            foe: FocalPoint::new(1e200, 1e200),
            outside: true,
        };
        let out = control(&obs, FocalPoint::new(0.1, -0.2), lambda).unwrap();
        let Command::Velocity(w) = out.command else {
            panic!("velocity law")
        };
        assert!(w.is_finite() && w.norm() < lambda * 0.3, "{w:?}");
        // Through the trait, the case the property found: NaN before.
        let p = crate::control::LawParams {
            lambda,
            target: FocalPoint::default(),
        };
        let r = <FoeLaw as crate::control::ControlLaw>::compute(
            &p,
            &crate::observation::Observation::Foe(obs),
            PanTilt::ZERO,
        );
        assert!(matches!(r, Ok(o) if o.task == [1e200, 1e200]), "{r:?}");
    }

    #[test]
    fn the_two_forms_agree_at_the_limit() {
        let t = FocalPoint::new(0.05, -0.02);
        let at = |x: f64| {
            let obs = FoeObservation {
                foe: FocalPoint::new(x, -0.6 * x),
                outside: true,
            };
            match control(&obs, t, 0.2).unwrap().command {
                Command::Velocity(w) => w,
                Command::Acceleration(_) => panic!("velocity law"),
            }
        };
        let (below, above) = (
            at(PRINTED_FORM_LIMIT),
            at(PRINTED_FORM_LIMIT * (1.0 + 1e-15)),
        );
        assert!(
            (below.a - above.a).abs() <= 1e-9 * below.norm()
                && (below.b - above.b).abs() <= 1e-9 * below.norm(),
            "{below:?} vs {above:?}"
        );
        // The scaled inverse is still L's inverse.
        let f = FocalPoint::new(3e4, -2e4);
        let l = interaction_matrix(f);
        let li = interaction_inverse(f);
        let p = |i: usize, j: usize| l[i][0] * li[0][j] + l[i][1] * li[1][j];
        assert!((p(0, 0) - 1.0).abs() < 1e-6 && (p(1, 1) - 1.0).abs() < 1e-6);
        assert!(p(0, 1).abs() < 1e-6 && p(1, 0).abs() < 1e-6);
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
