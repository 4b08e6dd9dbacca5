//! [`TickRecord`]: everything recorded about one iteration, in either world.

use crate::observation::PanTilt;

/// Everything recorded about one iteration, in either world.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TickRecord {
    /// Iteration index, from 0.
    pub iteration: u32,
    /// Simulated time at the start of the iteration, seconds (kinematic: one tick = 1 s).
    pub sim_time: f64,
    /// True translation `(U, V, W)` in the camera frame when observed.
    pub translation: [f64; 3],
    /// The rotation `(A, B)` commanded at this iteration and held until the next.
    pub rotation: PanTilt,
    /// Task function `s − s*` from the observation (zeros when degenerate).
    pub task: [f64; 2],
    /// True angle between translation and optical axis, degrees.
    pub angle_deg: f64,
    /// Observed FOE (focal units), when the law uses it or it was estimated.
    pub foe: Option<[f64; 2]>,
    /// True FOE `(U/W, V/W)` when `W ≠ 0`.
    pub foe_true: Option<[f64; 2]>,
    /// Observed affine parameters, when available.
    pub affine: Option<[f64; 6]>,
    /// Observed `1/τc` (Eq. 17), when available.
    pub inv_tau: Option<f64>,
    /// True time to contact `τc = Z0/W` along the optical axis (Eq. 17), when
    /// the world knows the depth and `W > 0`; compare with the observed `1/τc`.
    pub tau_c_true: Option<f64>,
    /// Degeneracy code of this iteration (`None` when the law produced a command).
    pub degeneracy: Option<&'static str>,
}

impl TickRecord {
    /// Norm of the task function.
    pub fn task_norm(&self) -> f64 {
        self.task[0].hypot(self.task[1])
    }
}

/// Angle between a camera-frame translation and the optical axis, degrees.
/// Zero translation gives 0.
pub fn angle_to_axis_deg(t: [f64; 3]) -> f64 {
    let n = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
    if n == 0.0 || !n.is_finite() {
        return 0.0;
    }
    (t[2] / n).clamp(-1.0, 1.0).acos().to_degrees()
}
