//! From a camera twist to joint velocities: the damped least-squares
//! (Levenberg–Marquardt) inverse of the camera Jacobian with damping only
//! near a singularity, and the scaling that keeps the joints inside their
//! position and velocity limits over one control period.

use nalgebra::{DVector, Matrix6, Matrix6xX, SymmetricEigen, Vector6};

/// The damped least-squares operator `J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹` of a 6 × N
/// Jacobian, factored once so that it can be applied to several vectors
/// (the twist, then the null-space projection) without allocating.
///
/// `J Jᵀ = U diag(σᵢ²) Uᵀ` (symmetric eigendecomposition of a 6 × 6
/// matrix), so `J⁺ ẋ = Jᵀ U diag(1 / (σᵢ² + λ²)) Uᵀ ẋ`. Damping is applied
/// only near a singularity: `λ² = λ_max² (1 − (σ_min/ε)²)` when the
/// smallest singular value `σ_min < ε`, `λ = 0` otherwise (exact
/// Moore–Penrose inverse away from singularities; for N = 6 it is `J⁻¹`).
#[derive(Debug, Clone)]
pub struct DampedInverse {
    /// Left singular vectors (N = 6) or eigenvectors of `J Jᵀ` (N > 6).
    u: Matrix6<f64>,
    /// N = 6: `Vᵀ` of the SVD of `J`, whose inverse is applied directly.
    vt: Option<Matrix6<f64>>,
    /// Per mode: `σᵢ / (σᵢ² + λ²)` (N = 6) or `1 / (σᵢ² + λ²)` (N > 6).
    inv: Vector6<f64>,
    sigma_min: f64,
    valid: bool,
}

/// The damping `λ²` for a smallest singular value `smin`.
fn damping2(smin: f64, lambda_max: f64, eps: f64) -> f64 {
    if smin < eps {
        lambda_max * lambda_max * (1.0 - (smin / eps).powi(2))
    } else {
        0.0
    }
}

impl DampedInverse {
    /// Factors `jac` (6 × N, N ≥ 1). A non-finite Jacobian gives an
    /// operator that returns zeros, with `σ_min = 0` (never NaN). A square
    /// Jacobian is factored by its SVD, `J⁺ = V diag(σᵢ/(σᵢ² + λ²)) Uᵀ`.
    pub fn new(jac: &Matrix6xX<f64>, lambda_max: f64, eps: f64) -> Self {
        Self::with_task_rows(jac, lambda_max, eps, false)
    }

    /// As [`Self::new`] for a task with fewer than six rows, given as a
    /// Jacobian whose unused rows are zero: the exactly-zero singular
    /// values those rows leave are not the task's (they are left out of
    /// `σ_min` and of the damping rule, and their modes get no inverse).
    pub fn for_reduced_task(jac: &Matrix6xX<f64>, lambda_max: f64, eps: f64) -> Self {
        Self::with_task_rows(jac, lambda_max, eps, true)
    }

    fn with_task_rows(jac: &Matrix6xX<f64>, lambda_max: f64, eps: f64, reduced: bool) -> Self {
        let zero = Self {
            u: Matrix6::identity(),
            vt: None,
            inv: Vector6::zeros(),
            sigma_min: 0.0,
            valid: false,
        };
        if jac.ncols() == 0 || !jac.iter().all(|v| v.is_finite()) {
            return zero;
        }
        if jac.ncols() == 6 && !reduced {
            let square = Matrix6::from_fn(|r, c| jac[(r, c)]);
            let svd = square.svd(true, true);
            let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
                return zero;
            };
            let s = svd.singular_values;
            let smin = s.min();
            let lambda2 = damping2(smin, lambda_max, eps);
            let inv = s.map(|si| {
                let d = si * si + lambda2;
                if d > 1e-300 {
                    si / d
                } else {
                    0.0
                }
            });
            return Self {
                u,
                vt: Some(vt),
                inv,
                sigma_min: smin,
                valid: true,
            };
        }
        // J Jᵀ without materialising Jᵀ (no allocation).
        let mut jjt = Matrix6::zeros();
        for c in 0..jac.ncols() {
            let col = jac.column(c);
            jjt += col * col.transpose();
        }
        let eig = SymmetricEigen::new(jjt);
        let s2 = eig.eigenvalues.map(|e| e.max(0.0));
        // A reduced task's zero rows leave exactly-zero modes (to rounding).
        let floor = if reduced {
            1e-12 * s2.max().max(1e-300)
        } else {
            -1.0
        };
        let sigma_min = if jac.ncols() < 6 && !reduced {
            0.0
        } else {
            s2.iter()
                .filter(|&&v| v > floor)
                .fold(f64::INFINITY, |m, &v| m.min(v))
                .min(s2.max())
                .sqrt()
        };
        let lambda2 = damping2(sigma_min, lambda_max, eps);
        let inv = s2.map(|s| {
            let d = s + lambda2;
            if s > floor && d > 1e-300 {
                1.0 / d
            } else {
                0.0
            }
        });
        if !eig.eigenvectors.iter().all(|v| v.is_finite()) {
            return zero;
        }
        Self {
            u: eig.eigenvectors,
            vt: None,
            inv,
            sigma_min,
            valid: true,
        }
    }

    /// Smallest singular value of the Jacobian.
    pub fn sigma_min(&self) -> f64 {
        self.sigma_min
    }

    /// `out = J⁺ x` (`out` resized to N when needed).
    pub fn apply(&self, jac: &Matrix6xX<f64>, x: &Vector6<f64>, out: &mut DVector<f64>) {
        if out.len() != jac.ncols() {
            *out = DVector::zeros(jac.ncols());
        }
        if !self.valid || !x.iter().all(|v| v.is_finite()) {
            out.fill(0.0);
            return;
        }
        let y = self.inv.component_mul(&(self.u.transpose() * x));
        match &self.vt {
            Some(vt) => {
                let q = vt.transpose() * y;
                out.copy_from(&q);
            }
            None => jac.tr_mul_to(&(self.u * y), out),
        }
    }

    /// Adds to `qdot` the projection of `z` on the null space of the
    /// damped task, `(I − J⁺J) z` (gradient projection): joint motion that
    /// leaves the camera twist unchanged (to first order, exactly when the
    /// damping is off). `scratch` holds N values.
    pub fn add_null_space(
        &self,
        jac: &Matrix6xX<f64>,
        z: &DVector<f64>,
        qdot: &mut DVector<f64>,
        scratch: &mut DVector<f64>,
    ) {
        if !self.valid || z.len() != jac.ncols() || !z.iter().all(|v| v.is_finite()) {
            return;
        }
        let jz: Vector6<f64> = jac * z;
        self.apply(jac, &jz, scratch);
        *qdot += z;
        *qdot -= &*scratch;
    }
}

/// `q̇ = J⁺ ẋ` (see [`DampedInverse`]); returns the joint velocities and
/// `σ_min`. Never NaN: a non-finite Jacobian gives zero velocities and
/// `σ_min = 0`. Allocates the result: the loop uses [`DampedInverse`].
pub fn damped_inverse(
    jac: &Matrix6xX<f64>,
    twist: &Vector6<f64>,
    lambda_max: f64,
    eps: f64,
) -> (DVector<f64>, f64) {
    let d = DampedInverse::new(jac, lambda_max, eps);
    let mut out = DVector::zeros(jac.ncols());
    d.apply(jac, twist, &mut out);
    (out, d.sigma_min())
}

/// The joint-limit avoidance velocity of the gradient projection, active
/// beyond `zone` of each joint's half-range. With `rᵢ = (qᵢ − mᵢ)/hᵢ` (`mᵢ`
/// the middle and `hᵢ` the half-range of joint `i`):
///
/// - `zone = 0`: `zᵢ = −k rᵢ`, the negative gradient of
///   `H(q) = (k/2) Σᵢ hᵢ rᵢ²` weighted by `hᵢ`, active everywhere;
/// - `0 < zone < 1`: zero while `|rᵢ| ≤ zone`, then rising linearly to `k`
///   (towards the middle) at the limit.
///
/// rad/s or m/s per unit `k`; zero for joints without finite limits. A
/// joint at a limit is pushed back at `k`.
pub fn limit_avoidance(
    q: &[f64],
    limits: &[(f64, f64)],
    zone: f64,
    gain: f64,
    z: &mut DVector<f64>,
) {
    if z.len() != q.len() {
        *z = DVector::zeros(q.len());
    }
    for (i, (&qi, &(lo, hi))) in q.iter().zip(limits).enumerate() {
        let half = 0.5 * (hi - lo);
        z[i] = 0.0;
        if !(lo.is_finite() && hi.is_finite() && half > 1e-9) {
            continue;
        }
        let d = qi - 0.5 * (hi + lo);
        let r = d / half;
        if zone <= 0.0 {
            z[i] = -gain * d / half;
        } else if r.abs() > zone {
            z[i] = -gain * r.signum() * (r.abs() - zone) / (1.0 - zone);
        }
    }
}

/// Whether any joint with finite limits is beyond `zone` of its half-range
/// from the middle (where [`limit_avoidance`] with that zone acts).
pub fn near_limits(q: &[f64], limits: &[(f64, f64)], zone: f64) -> bool {
    q.iter().zip(limits).any(|(&qi, &(lo, hi))| {
        let half = 0.5 * (hi - lo);
        lo.is_finite()
            && hi.is_finite()
            && half > 1e-9
            && ((qi - 0.5 * (hi + lo)) / half).abs() > zone
    })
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
    q: &[f64],
    qdot: &[f64],
    duration: f64,
    limits: &[(f64, f64)],
    vmax: &[f64],
) -> LimitScale {
    let mut out = LimitScale {
        scale: 1.0,
        position_limited: None,
        velocity_limited: None,
    };
    let n = q.len().min(qdot.len()).min(limits.len()).min(vmax.len());
    for i in 0..n {
        if vmax[i] > 0.0 && qdot[i].abs() > vmax[i] {
            let si = vmax[i] / qdot[i].abs();
            if si < out.scale {
                out.scale = si;
                out.velocity_limited = Some(i);
            }
        }
    }
    for i in 0..n {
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
        let j = Matrix6xX::from_fn(6, |r, c| {
            if r == c {
                1.0 + r as f64
            } else {
                0.1 * (r as f64 - c as f64)
            }
        });
        let x = Vector6::new(0.1, -0.2, 0.3, 0.05, -0.04, 0.02);
        let (q, smin) = damped_inverse(&j, &x, 0.05, 0.05);
        assert!(smin > 0.05);
        assert!((&j * q - x).norm() < 1e-12);
    }

    #[test]
    fn redundant_inverse_is_minimum_norm_and_null_space_is_invisible() {
        // 6 × 8: the exact pseudo-inverse (J⁺ = Jᵀ(JJᵀ)⁻¹) away from a
        // singularity, and the projected gradient changes no twist.
        let j = Matrix6xX::from_fn(8, |r, c| {
            ((r * 8 + c) as f64 * 0.7).sin() + if r == c { 2.0 } else { 0.0 }
        });
        let x = Vector6::new(0.1, -0.2, 0.3, 0.05, -0.04, 0.02);
        let (q, smin) = damped_inverse(&j, &x, 0.05, 0.05);
        assert!(smin > 0.05);
        assert!((&j * &q - x).norm() < 1e-12);
        let pinv = j.clone().pseudo_inverse(1e-12).unwrap();
        assert!((&pinv * x - &q).norm() < 1e-10);
        let d = DampedInverse::new(&j, 0.05, 0.05);
        let z = DVector::from_fn(8, |i, _| (i as f64 - 3.5) * 0.1);
        let (mut qd, mut scratch) = (q.clone(), DVector::zeros(8));
        d.add_null_space(&j, &z, &mut qd, &mut scratch);
        assert!((&j * &qd - x).norm() < 1e-12);
        assert!(
            (&qd - &q).norm() > 0.1,
            "the null-space term moves the joints"
        );
        // The limit gradient pushes a joint back towards the middle.
        let mut g = DVector::zeros(0);
        let lim = [(-1.0, 1.0), (-1.0, 1.0), (f64::NEG_INFINITY, f64::INFINITY)];
        limit_avoidance(&[0.9, -0.5, 0.0], &lim, 0.0, 2.0, &mut g);
        assert_eq!(g.as_slice(), &[-1.8, 1.0, 0.0]);
        // With a zone: nothing inside it, the full gain at the limit.
        limit_avoidance(&[0.9, -0.5, 0.0], &lim, 0.8, 2.0, &mut g);
        assert!(
            (g[0] + 1.0).abs() < 1e-12 && g[1] == 0.0 && g[2] == 0.0,
            "{g}"
        );
        assert!(near_limits(&[0.9, 0.0], &lim[..2], 0.8));
        assert!(!near_limits(&[0.7, -0.7], &lim[..2], 0.8));
    }

    #[test]
    fn damped_at_a_singularity_and_never_nan() {
        let mut j = Matrix6xX::from_fn(6, |r, c| if r == c { 1.0 } else { 0.0 });
        j[(5, 5)] = 0.0;
        let x = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let (q, smin) = damped_inverse(&j, &x, 0.05, 0.05);
        assert_eq!(smin, 0.0);
        assert!(q.iter().all(|v| v.is_finite()) && q.norm() < 1e-9);
        let (q, _) = damped_inverse(&Matrix6xX::from_element(6, f64::NAN), &x, 0.05, 0.05);
        assert!(q.iter().all(|v| *v == 0.0));
    }

    #[test]
    fn scaling_stops_at_the_nearest_limit() {
        let lim = [(-1.0, 1.0); 6];
        let q = [0.9, 0.0, 0.0, 0.0, 0.0, 0.0];
        let qd = [1.0, 0.5, 0.0, 0.0, 0.0, 0.0];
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
