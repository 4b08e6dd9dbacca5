//! From a camera twist to joint velocities: the damped least-squares
//! (Levenberg–Marquardt) inverse of the camera Jacobian with damping only
//! near a singularity, and the scaling that keeps the joints inside their
//! position and velocity limits over one control period.

use nalgebra::{Matrix6, Vector6};

/// `q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ ẋ`, computed from the SVD as
/// `Σ σᵢ / (σᵢ² + λ²) vᵢ uᵢᵀ ẋ`, with `λ² = λ_max² (1 − (σ_min/ε)²)` when the
/// smallest singular value `σ_min < ε` and `λ = 0` otherwise (exact inverse
/// away from singularities). Returns the joint velocities and `σ_min`.
/// Never NaN: a non-finite Jacobian gives zero velocities and `σ_min = 0`.
pub fn damped_inverse(
    jac: &Matrix6<f64>,
    twist: &Vector6<f64>,
    lambda_max: f64,
    eps: f64,
) -> (Vector6<f64>, f64) {
    if !jac.iter().all(|v| v.is_finite()) || !twist.iter().all(|v| v.is_finite()) {
        return (Vector6::zeros(), 0.0);
    }
    let svd = jac.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return (Vector6::zeros(), 0.0);
    };
    let s = svd.singular_values;
    let smin = s.min();
    let lambda2 = if smin < eps {
        lambda_max * lambda_max * (1.0 - (smin / eps).powi(2))
    } else {
        0.0
    };
    let ut_x = u.transpose() * twist;
    let mut y = Vector6::zeros();
    for i in 0..6 {
        let d = s[i] * s[i] + lambda2;
        if d > 1e-300 {
            y[i] = s[i] / d * ut_x[i];
        }
    }
    (vt.transpose() * y, smin)
}

/// Result of [`limit_scale`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitScale {
    /// Factor `s ∈ [0, 1]` to apply to `q̇`.
    pub scale: f64,
    /// The joint whose position limit is reached within the period, if any.
    pub position_limited: Option<usize>,
    /// The joint whose velocity limit set the scale, if any.
    pub velocity_limited: Option<usize>,
}

/// The largest factor `s ∈ [0, 1]` such that `q + s·q̇·t` stays inside the
/// limits for all `t ∈ [0, duration]` and `|s·q̇ᵢ| ≤ vmaxᵢ` (a zero `vmax`
/// means no velocity limit), with the joints that set it. Scaling the whole
/// `q̇` keeps the direction of the camera twist.
pub fn limit_scale(
    q: &[f64; 6],
    qdot: &Vector6<f64>,
    duration: f64,
    limits: &[(f64, f64); 6],
    vmax: &[f64; 6],
) -> LimitScale {
    let mut out = LimitScale {
        scale: 1.0,
        position_limited: None,
        velocity_limited: None,
    };
    for i in 0..6 {
        if vmax[i] > 0.0 && qdot[i].abs() > vmax[i] {
            let si = vmax[i] / qdot[i].abs();
            if si < out.scale {
                out.scale = si;
                out.velocity_limited = Some(i);
            }
        }
    }
    for i in 0..6 {
        let step = qdot[i] * duration * out.scale;
        let room = if step > 0.0 {
            limits[i].1 - q[i]
        } else {
            limits[i].0 - q[i]
        };
        if step != 0.0 && room / step < 1.0 {
            out.scale *= (room / step).clamp(0.0, 1.0);
            out.position_limited = Some(i);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_away_from_singularities() {
        let j = Matrix6::from_fn(|r, c| {
            if r == c {
                1.0 + r as f64
            } else {
                0.1 * (r as f64 - c as f64)
            }
        });
        let x = Vector6::new(0.1, -0.2, 0.3, 0.05, -0.04, 0.02);
        let (q, smin) = damped_inverse(&j, &x, 0.05, 0.05);
        assert!(smin > 0.05);
        assert!((j * q - x).norm() < 1e-12);
    }

    #[test]
    fn damped_at_a_singularity_and_never_nan() {
        let mut j = Matrix6::identity();
        j[(5, 5)] = 0.0;
        let x = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let (q, smin) = damped_inverse(&j, &x, 0.05, 0.05);
        assert_eq!(smin, 0.0);
        assert!(q.iter().all(|v| v.is_finite()) && q.norm() < 1e-9);
        let (q, _) = damped_inverse(&Matrix6::from_element(f64::NAN), &x, 0.05, 0.05);
        assert_eq!(q, Vector6::zeros());
    }

    #[test]
    fn scaling_stops_at_the_nearest_limit() {
        let lim = [(-1.0, 1.0); 6];
        let q = [0.9, 0.0, 0.0, 0.0, 0.0, 0.0];
        let qd = Vector6::new(1.0, 0.5, 0.0, 0.0, 0.0, 0.0);
        let r = limit_scale(&q, &qd, 0.2, &lim, &[0.0; 6]);
        assert!((r.scale - 0.5).abs() < 1e-12 && r.position_limited == Some(0));
        let r = limit_scale(&[0.0; 6], &qd, 0.2, &lim, &[0.25; 6]);
        assert!((r.scale - 0.25).abs() < 1e-12 && r.velocity_limited == Some(0));
        assert!(r.position_limited.is_none());
        let r = limit_scale(&[0.0; 6], &qd, 0.2, &lim, &[0.0; 6]);
        assert!(r.scale == 1.0 && r.position_limited.is_none() && r.velocity_limited.is_none());
        // Both: velocity first, then the position limit on the slowed motion.
        let r = limit_scale(&q, &qd, 0.2, &lim, &[0.25; 6]);
        assert!((r.scale - 0.25).abs() < 1e-12 && r.position_limited.is_none());
        let r = limit_scale(&[0.99, 0.0, 0.0, 0.0, 0.0, 0.0], &qd, 0.2, &lim, &[0.25; 6]);
        assert!((r.scale - 0.05).abs() < 1e-12 && r.position_limited == Some(0));
    }
}
