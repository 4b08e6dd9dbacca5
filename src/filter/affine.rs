//! The Kalman filter of the affine parameters `a1 … a6` (see the model in
//! [`super`]): state `s = a − r(Ω_obs)`, the parameters without the
//! rotation present while they were measured (Eq. 13), predicted with the
//! kinematics of Eq. 15 under the commanded rotation.

use super::{FilterConfig, Update};
use crate::observation::{AffineParams, PanTilt};
use nalgebra::{Matrix6, SMatrix, SVector, Vector6};

/// The state: `s1 … s6` and the rotation gain `κ`.
type State = SVector<f64, 7>;
/// Its covariance.
type Cov = SMatrix<f64, 7, 7>;

/// Runge–Kutta sub-steps of one prediction (the rates are ~0.04 /s: four
/// keep the error far below 10⁻⁶ over a command period).
const SUBSTEPS: usize = 4;

/// `r(Ω)`: what the rotation `(A, B)` adds to `a1 … a6` (Eq. 13:
/// `a1 = −U/Z0 − B`, `a4 = −V/Z0 + A`; `C = 0`).
pub fn rotation_part(w: PanTilt) -> Vector6<f64> {
    Vector6::new(-w.b, 0.0, 0.0, w.a, 0.0, 0.0)
}

/// The time derivative of the state under the commanded rotation `w` and
/// its Jacobian. With `(A, B) = (1 + κ) w` the actual rotation,
/// `ν = W/Z0 ≈ (a2 + a6)/2` (Eq. 17), Eq. 15 (`Ṫ = −Ω × T`, `C = 0`) and
/// the approach `Ż0 = −W`:
///
/// ```text
/// ṡ1 = (B + s1) ν      ṡ4 = (s4 − A) ν      ṡ2 = ṡ6 = ν̇ = ν² − B s1 + A s4      ṡ3 = ṡ5 = κ̇ = 0
/// ```
///
/// The change of `Z0` as the rotating axis sweeps the scene is left to the
/// process noise ([`FilterConfig::depth_rate_per_rotation`]): for a plane
/// it would add `(a2 − ν) B − a3 A` to `ṡ1` (and `a5 B + (ν − a6) A` to
/// `ṡ4`), but on the robot scenes, whose `a2, a3, a5, a6` are noisier than
/// this term is large, that made the runs worse (measured, issue 13).
pub fn rate(x: &State, w: PanTilt) -> (State, Cov) {
    let g = 1.0 + x[6];
    let (a, b) = (g * w.a, g * w.b);
    let nu = 0.5 * (x[1] + x[5]);
    let nudot = nu * nu - b * x[0] + a * x[3];
    let mut f = State::zeros();
    f[0] = (b + x[0]) * nu;
    f[1] = nudot;
    f[3] = (x[3] - a) * nu;
    f[5] = nudot;
    let mut j = Cov::zeros();
    j[(0, 0)] = nu;
    j[(0, 1)] = 0.5 * (b + x[0]);
    j[(0, 5)] = 0.5 * (b + x[0]);
    j[(0, 6)] = w.b * nu;
    j[(3, 3)] = nu;
    j[(3, 1)] = 0.5 * (x[3] - a);
    j[(3, 5)] = 0.5 * (x[3] - a);
    j[(3, 6)] = -w.a * nu;
    for r in [1, 5] {
        j[(r, 0)] = -b;
        j[(r, 3)] = a;
        j[(r, 1)] = nu;
        j[(r, 5)] = nu;
        j[(r, 6)] = -w.b * x[0] + w.a * x[3];
    }
    (f, j)
}

/// The filter's state: estimate, covariance and the run of gated
/// measurements.
#[derive(Debug, Clone, PartialEq)]
pub struct AffineFilter {
    cfg: FilterConfig,
    /// `(x̂, P)` over `(s1 … s6, κ)`, `None` before the first measurement.
    state: Option<(State, Cov)>,
    gated_run: u32,
}

/// What one measurement did to the affine filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AffineStep {
    /// What happened.
    pub update: Update,
    /// The innovation `z − H x̂⁻` (rotation-free parameters), focal units
    /// per second (zeros when the filter started from this measurement).
    pub innovation: [f64; 6],
    /// Its squared Mahalanobis distance `yᵀ S⁻¹ y`, `S = H P⁻ Hᵀ + R`.
    pub distance2: f64,
    /// The filtered parameters handed to the law, `ŝ + r(Ω_obs)`: the law's
    /// `−a1 − B_obs`, `−a4 + A_obs` (Eq. 22) are the filtered `−U/Z0`,
    /// `−V/Z0`, focal units per second.
    pub filtered: AffineParams,
    /// Standard deviations of the filtered parameters, `sqrt(diag P)`.
    pub std: [f64; 6],
    /// The estimated rotation gain `κ`: the images show `(1 + κ)` times
    /// the commanded rotation.
    pub rotation_gain: f64,
}

impl AffineFilter {
    /// A filter with no state yet.
    pub fn new(cfg: &FilterConfig) -> Self {
        Self {
            cfg: cfg.clone(),
            state: None,
            gated_run: 0,
        }
    }

    /// Forgets the state (a new run).
    pub fn reset(&mut self) {
        self.state = None;
        self.gated_run = 0;
    }

    /// The estimate `(s1 … s6, κ)` and its covariance, if any.
    pub fn state(&self) -> Option<(State, Cov)> {
        self.state
    }

    /// Propagates the state over `dt` seconds during which the camera was
    /// commanded to rotate at `w` (Eq. 15; random walk only without
    /// [`FilterConfig::kinematics`]), adding the process noise of
    /// [`FilterConfig::process_noise`] and
    /// [`FilterConfig::depth_rate_per_rotation`].
    pub fn predict(&mut self, w: PanTilt, dt: f64) {
        let Some((x, p)) = &mut self.state else {
            return;
        };
        if dt <= 0.0 || !dt.is_finite() {
            return;
        }
        if self.cfg.kinematics {
            let phi = super::runge_kutta(x, dt, SUBSTEPS, |s| rate(s, w));
            *p = phi * *p * phi.transpose();
        }
        let [qt, ql] = self.cfg.process_noise;
        // The unpredicted relative change of Z0 while the axis sweeps the
        // scene scales s1, s4 and ν together.
        let rel = self.cfg.depth_rate_per_rotation * w.norm();
        let nu = 0.5 * (x[1] + x[5]);
        let g = State::from_column_slice(&[x[0], nu, 0.0, x[3], 0.0, nu, 0.0]);
        *p += g * g.transpose() * (rel * rel * dt);
        for k in 0..6 {
            let q = if k == 0 || k == 3 { qt } else { ql };
            p[(k, k)] += q * q * dt;
        }
        let qk = self.cfg.rotation_gain_noise;
        p[(6, 6)] += qk * qk * dt;
    }

    /// Folds in the measured parameters `a` (taken while rotating at
    /// `during`) with the estimator's covariance `cov` (focal units² per
    /// second², before [`FilterConfig::measurement_inflation`]):
    /// `z = a − r(Ω_obs) = s + κ r(Ω_obs) + noise`. Gated measurements
    /// leave the prediction; [`FilterConfig::reset_after`] consecutive ones
    /// restart the filter from the measurement.
    pub fn update(&mut self, a: &AffineParams, during: PanTilt, cov: &Matrix6<f64>) -> AffineStep {
        let r = rotation_part(during);
        let z = Vector6::from_column_slice(&a.0) - r;
        let rm = cov * self.cfg.measurement_inflation;
        let Some((x, p)) = self.state else {
            self.start(&z, &rm);
            return self.step(Update::Started, Vector6::zeros(), 0.0, during);
        };
        let mut hm = SMatrix::<f64, 6, 7>::zeros();
        hm.fixed_view_mut::<6, 6>(0, 0).fill_with_identity();
        hm.set_column(6, &r);
        let y = z - hm * x;
        let sm = hm * p * hm.transpose() + rm;
        let Some(ch) = sm.cholesky() else {
            self.start(&z, &rm);
            return self.step(Update::Reset, y, f64::INFINITY, during);
        };
        let d2 = y.dot(&ch.solve(&y));
        if d2.is_nan() || d2 > self.cfg.gate {
            self.gated_run += 1;
            if self.gated_run >= self.cfg.reset_after || !d2.is_finite() {
                self.start(&z, &rm);
                return self.step(Update::Reset, y, d2, during);
            }
            return self.step(Update::Gated, y, d2, during);
        }
        // K = P Hᵀ S⁻¹ (S symmetric); Joseph form keeps P symmetric, positive.
        let k = ch.solve(&(hm * p)).transpose();
        let ikh = Cov::identity() - k * hm;
        let pn = ikh * p * ikh.transpose() + k * rm * k.transpose();
        self.state = Some((x + k * y, 0.5 * (pn + pn.transpose())));
        self.gated_run = 0;
        self.step(Update::Accepted, y, d2, during)
    }

    /// Starts (or restarts) from a measurement; the rotation gain keeps its
    /// estimate when there is one.
    fn start(&mut self, z: &Vector6<f64>, rm: &Matrix6<f64>) {
        let (kappa, pk) = match self.state {
            Some((x, p)) => (x[6], p[(6, 6)]),
            None => (0.0, self.cfg.rotation_gain_sigma.powi(2)),
        };
        let mut x = State::zeros();
        x.fixed_rows_mut::<6>(0).copy_from(z);
        x[6] = kappa;
        let mut p = Cov::zeros();
        p.fixed_view_mut::<6, 6>(0, 0).copy_from(rm);
        p[(6, 6)] = pk;
        self.state = Some((x, p));
        self.gated_run = 0;
    }

    /// The filtered parameters for an observation taken while rotating at
    /// `during`: `ŝ + r(during)`.
    pub fn filtered(&self, during: PanTilt) -> Option<AffineParams> {
        self.state.map(|(x, _)| {
            let a = x.fixed_rows::<6>(0) + rotation_part(during);
            AffineParams(std::array::from_fn(|i| a[i]))
        })
    }

    fn step(&self, update: Update, y: Vector6<f64>, d2: f64, during: PanTilt) -> AffineStep {
        let (x, p) = self.state.expect("set before");
        AffineStep {
            update,
            innovation: std::array::from_fn(|i| y[i]),
            distance2: d2,
            filtered: self.filtered(during).expect("set before"),
            std: std::array::from_fn(|i| p[(i, i)].max(0.0).sqrt()),
            rotation_gain: x[6],
        }
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // parameter index loops, a1…a6 named in messages
mod tests {
    use super::*;
    use crate::motion::planar_parameters;

    fn cfg() -> FilterConfig {
        FilterConfig {
            enabled: true,
            ..FilterConfig::default()
        }
    }

    /// A deterministic pseudo-normal sequence (sum of 12 uniforms − 6).
    fn noise(k: &mut u64) -> f64 {
        let mut s = 0.0;
        for _ in 0..12 {
            *k = k
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            s += (*k >> 11) as f64 / (1u64 << 53) as f64;
        }
        s - 6.0
    }

    #[test]
    fn converges_to_a_constant_truth_and_its_variance_shrinks() {
        let truth = [0.01, 0.03, 0.002, -0.008, 0.001, 0.04];
        let sigma = 1e-3;
        let cov = Matrix6::identity() * (sigma * sigma / 16.0);
        let mut f = AffineFilter::new(&FilterConfig {
            kinematics: false,
            process_noise: [1e-6, 1e-6],
            rotation_gain_noise: 1e-9,
            ..cfg()
        });
        let mut seed = 7;
        let mut var = Vec::new();
        let mut last = None;
        for _ in 0..200 {
            f.predict(PanTilt::ZERO, 0.3);
            let a = AffineParams(truth.map(|t| t + sigma * noise(&mut seed)));
            let st = f.update(&a, PanTilt::ZERO, &cov);
            var.push(st.std[0]);
            last = Some(st);
        }
        let st = last.unwrap();
        assert!(var[199] < 0.2 * var[0], "{} vs {}", var[199], var[0]);
        for i in 0..6 {
            assert!(
                (st.filtered.0[i] - truth[i]).abs() < 3e-4,
                "a{} = {} vs {}",
                i + 1,
                st.filtered.0[i],
                truth[i]
            );
        }
    }

    #[test]
    fn an_injected_outlier_is_gated_and_repeated_ones_reset() {
        let cov = Matrix6::identity() * 1e-8;
        let mut f = AffineFilter::new(&cfg());
        let a = AffineParams([0.01, 0.03, 0.0, -0.01, 0.0, 0.03]);
        for _ in 0..5 {
            f.predict(PanTilt::ZERO, 0.3);
            assert_ne!(f.update(&a, PanTilt::ZERO, &cov).update, Update::Gated);
        }
        let mut bad = a;
        bad.0[0] += 0.05;
        f.predict(PanTilt::ZERO, 0.3);
        let before = f.filtered(PanTilt::ZERO).unwrap();
        let st = f.update(&bad, PanTilt::ZERO, &cov);
        assert_eq!(st.update, Update::Gated);
        assert!(st.distance2 > cfg().gate);
        // The prediction is kept.
        assert!(
            st.filtered == before,
            "{} vs {}",
            st.filtered.a1(),
            before.a1()
        );
        f.predict(PanTilt::ZERO, 0.3);
        assert_eq!(f.update(&bad, PanTilt::ZERO, &cov).update, Update::Gated);
        f.predict(PanTilt::ZERO, 0.3);
        let st = f.update(&bad, PanTilt::ZERO, &cov);
        assert_eq!(st.update, Update::Reset);
        assert!((st.filtered.a1() - bad.a1()).abs() < 1e-12);
    }

    #[test]
    fn prediction_with_the_known_rotation_is_exact_on_noise_free_eq13_data() {
        // Camera translating at T with a rotation Ω held for 0.3 s: integrate
        // Eq. 15 (and Ż0 = −W, a fronto-parallel plane) finely, measure the
        // exact a1…a6 (Eq. 13) after, with the rotation present.
        let z0 = 1.4;
        let mut t = [0.016, -0.017, 0.044];
        let mut z = z0;
        let w = PanTilt::new(0.07, 0.06);
        let mut f = AffineFilter::new(&FilterConfig {
            process_noise: [1e-12, 1e-12],
            depth_rate_per_rotation: 0.0,
            ..cfg()
        });
        let exact = |t: [f64; 3], z: f64, w: PanTilt| {
            let (a, _) = planar_parameters(t, [w.a, w.b, 0.0], z, [0.0, 0.0]);
            a
        };
        let cov = Matrix6::identity() * 1e-10;
        f.update(&exact(t, z, PanTilt::ZERO), PanTilt::ZERO, &cov);
        let n = 30_000;
        let h = 0.3 / n as f64;
        for _ in 0..n {
            let [u, v, ww] = t;
            t = [
                u + h * (-w.b * ww),
                v + h * (w.a * ww),
                ww + h * (w.b * u - w.a * v),
            ];
            z -= h * ww;
        }
        f.predict(w, 0.3);
        let want = exact(t, z, w);
        let got = f.filtered(w).unwrap();
        for i in 0..6 {
            assert!(
                (got.0[i] - want.0[i]).abs() < 1e-6,
                "a{}: predicted {} vs exact {}",
                i + 1,
                got.0[i],
                want.0[i]
            );
        }
        // Without the kinematics a1 would be off by the rotation's effect.
        let mut rw = AffineFilter::new(&FilterConfig {
            kinematics: false,
            ..cfg()
        });
        rw.update(
            &exact([0.016, -0.017, 0.044], z0, PanTilt::ZERO),
            PanTilt::ZERO,
            &cov,
        );
        rw.predict(w, 0.3);
        assert!((rw.filtered(w).unwrap().a1() - want.a1()).abs() > 1e-4);
    }
}
