//! The Kalman filter of the focus of expansion (for the FOE law, Eq. 8):
//! state `(x, y) = (U/W, V/W)` in focal units, predicted exactly by Eq. 15
//! under the commanded rotation (`C = 0`):
//! `ẋ = −B − x (B x − A y)`, `ẏ = A − y (B x − A y)`, independent of the
//! depth. The sign-count FOE (§4.1) has no covariance of its own: its
//! standard deviation is [`FilterConfig::foe_sigma`]. An FOE outside the
//! image is only a direction (§4.1 clipping): the filter restarts from it
//! and hands it on unfiltered.

use super::{FilterConfig, Update};
use crate::camera::FocalPoint;
use crate::observation::{FoeObservation, PanTilt};
use nalgebra::{Matrix2, Vector2};

const SUBSTEPS: usize = 4;

/// `(ẋ, ẏ)` of the FOE under rotation `w` and its Jacobian.
pub fn rate(x: &Vector2<f64>, w: PanTilt) -> (Vector2<f64>, Matrix2<f64>) {
    let m = w.b * x[0] - w.a * x[1];
    let f = Vector2::new(-w.b - x[0] * m, w.a - x[1] * m);
    let j = Matrix2::new(-m - x[0] * w.b, x[0] * w.a, -x[1] * w.b, -m + x[1] * w.a);
    (f, j)
}

/// What one FOE measurement did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoeStep {
    /// What happened.
    pub update: Update,
    /// The innovation `z − x̂⁻`, focal units.
    pub innovation: [f64; 2],
    /// Its squared Mahalanobis distance.
    pub distance2: f64,
    /// The observation handed to the law.
    pub filtered: FoeObservation,
    /// Standard deviations of the filtered FOE, focal units.
    pub std: [f64; 2],
}

/// The FOE filter's state.
#[derive(Debug, Clone, PartialEq)]
pub struct FoeFilter {
    cfg: FilterConfig,
    state: Option<(Vector2<f64>, Matrix2<f64>)>,
    gated_run: u32,
}

impl FoeFilter {
    /// A filter with no state yet.
    pub fn new(cfg: &FilterConfig) -> Self {
        Self {
            cfg: cfg.clone(),
            state: None,
            gated_run: 0,
        }
    }

    /// Forgets the state.
    pub fn reset(&mut self) {
        self.state = None;
        self.gated_run = 0;
    }

    /// Propagates over `dt` seconds of rotation at `w`.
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
        let q = self.cfg.foe_process_noise;
        *p += Matrix2::identity() * (q * q * dt);
    }

    /// Folds in a measured FOE.
    pub fn update(&mut self, m: &FoeObservation) -> FoeStep {
        let z = Vector2::new(m.foe.x, m.foe.y);
        let s2 = self.cfg.foe_sigma * self.cfg.foe_sigma;
        let r = Matrix2::identity() * s2;
        let start = |me: &mut Self, update| {
            me.state = Some((z, r));
            me.gated_run = 0;
            me.step(update, Vector2::zeros(), 0.0, m.outside)
        };
        if m.outside {
            return start(self, Update::Outside);
        }
        let Some((x, p)) = self.state else {
            return start(self, Update::Started);
        };
        let y = z - x;
        let s = p + r;
        let Some(ch) = s.cholesky() else {
            return start(self, Update::Reset);
        };
        let d2 = y.dot(&ch.solve(&y));
        if !d2.is_finite() {
            return start(self, Update::Reset);
        }
        if d2 > self.cfg.foe_gate {
            self.gated_run += 1;
            if self.gated_run >= self.cfg.reset_after {
                self.state = Some((z, r));
                self.gated_run = 0;
                return self.step(Update::Reset, y, d2, false);
            }
            return self.step(Update::Gated, y, d2, false);
        }
        let k = ch.solve(&p).transpose();
        let ikh = Matrix2::identity() - k;
        let pn = ikh * p * ikh.transpose() + k * r * k.transpose();
        self.state = Some((x + k * y, 0.5 * (pn + pn.transpose())));
        self.gated_run = 0;
        self.step(Update::Accepted, y, d2, false)
    }

    fn step(&self, update: Update, y: Vector2<f64>, d2: f64, outside: bool) -> FoeStep {
        let (x, p) = self.state.expect("set before");
        FoeStep {
            update,
            innovation: [y[0], y[1]],
            distance2: d2,
            filtered: FoeObservation {
                foe: FocalPoint::new(x[0], x[1]),
                outside,
            },
            std: [p[(0, 0)].sqrt(), p[(1, 1)].sqrt()],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_prediction_follows_eq15_exactly() {
        let cfg = FilterConfig {
            enabled: true,
            foe_process_noise: 1e-9,
            ..FilterConfig::default()
        };
        let mut f = FoeFilter::new(&cfg);
        let mut t = [0.016, -0.017, 0.044];
        let w = PanTilt::new(0.07, 0.06);
        let foe = |t: [f64; 3]| FoeObservation {
            foe: FocalPoint::new(t[0] / t[2], t[1] / t[2]),
            outside: false,
        };
        f.update(&foe(t));
        let n = 30_000;
        let h = 0.3 / n as f64;
        for _ in 0..n {
            let [u, v, ww] = t;
            t = [
                u - h * w.b * ww,
                v + h * w.a * ww,
                ww + h * (w.b * u - w.a * v),
            ];
        }
        f.predict(w, 0.3);
        let (x, _) = f.state.unwrap();
        let want = foe(t).foe;
        assert!(
            (x[0] - want.x).abs() < 1e-6 && (x[1] - want.y).abs() < 1e-6,
            "predicted {x:?} vs exact {want:?}"
        );
    }

    #[test]
    fn an_outlier_is_gated_and_an_outside_foe_restarts() {
        let cfg = FilterConfig {
            enabled: true,
            ..FilterConfig::default()
        };
        let mut f = FoeFilter::new(&cfg);
        let at = |x, y, outside| FoeObservation {
            foe: FocalPoint::new(x, y),
            outside,
        };
        for _ in 0..4 {
            f.predict(PanTilt::ZERO, 0.3);
            f.update(&at(0.05, -0.02, false));
        }
        f.predict(PanTilt::ZERO, 0.3);
        let st = f.update(&at(0.5, 0.3, false));
        assert_eq!(st.update, Update::Gated);
        assert!((st.filtered.foe.x - 0.05).abs() < 1e-3);
        let st = f.update(&at(0.2, 0.2, true));
        assert_eq!(st.update, Update::Outside);
        assert!(st.filtered.outside && st.filtered.foe.x == 0.2);
    }
}
