//! The kinematic world of §6.1: exact observations, unit ticks, Eq. 14.
//!
//! State: the translation `T = (U, V, W)` in the camera frame (focal length
//! 1) and the applied rotation `Ω = (A, B, 0)`. At tick `k`:
//!
//! 1. observe the current state — in continuous control the rotation applied
//!    during the previous tick is present in the observation, in discrete
//!    control it is withdrawn (absent);
//! 2. compute the law's command (the same [`crate::control::Law`] the robot
//!    world gets, through [`crate::servo::ControlLoop`]) and hold the new
//!    `Ω` for one unit of time;
//! 3. integrate `Ṫ = −Ω × T` (Eq. 14) over that unit in `N` equal sub-steps
//!    (default 500, as in the report).
//!
//! Depth model `steady`: the viewed surface keeps depth `Z0` on the optical
//! axis with slopes `γ1, γ2` (`Z = Z0 + γ1 X + γ2 Y`); the affine parameters
//! are exact from Eq. 13, and `1/τc`, `a_r` follow from them as in Eq. 17.
//! The FOE is observed as the sign-count method of §4.1 sees it: `(U/W, V/W)`
//! inside the image, else the point on the image border in its direction.

use crate::camera::{FocalPoint, Intrinsics, Pose};
use crate::error::{finite, positive, FieldError};
use crate::observation::{
    AffineObservation, AffineParams, Degeneracy, FoeObservation, Observation, ObservationKind,
    PanTilt,
};
use crate::servo::{ControlMode, Observed, Truth, World, WorldError};
use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// The scene depth model of the kinematic world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DepthModel {
    /// Constant depth `Z0` on the optical axis and constant slopes `γ1, γ2`.
    Steady,
}

/// The `[kinematic]` section of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KinematicConfig {
    /// Initial translation `T0 = (U, V, W)` in the camera frame, focal units per
    /// unit time (default `[2, 8, 2]`, the report's §6.1.2).
    pub t0: [f64; 3],
    /// Depth model (only `steady`).
    pub depth_model: DepthModel,
    /// Depth `Z0` of the viewed surface on the optical axis, focal units
    /// (default 100).
    pub z0: f64,
    /// Surface slopes `(γ1, γ2)` of `Z = Z0 + γ1 X + γ2 Y` (default `[0, 0]`).
    pub gamma: [f64; 2],
    /// Sub-steps of Eq. 14 per tick (default 500).
    pub substeps: u32,
}

impl Default for KinematicConfig {
    fn default() -> Self {
        Self {
            t0: [2.0, 8.0, 2.0],
            depth_model: DepthModel::Steady,
            z0: 100.0,
            gamma: [0.0, 0.0],
            substeps: 500,
        }
    }
}

impl KinematicConfig {
    /// Checks a non-zero finite `T0`, `Z0 > 0`, finite slopes, 1 … 100000 sub-steps.
    pub fn validate(&self) -> Result<(), FieldError> {
        for (i, v) in self.t0.iter().enumerate() {
            finite(&format!("t0[{i}]"), *v)?;
        }
        if self.t0.iter().all(|v| *v == 0.0) {
            return Err(FieldError::new("t0", "the translation must not be zero"));
        }
        positive("z0", self.z0)?;
        for (i, v) in self.gamma.iter().enumerate() {
            finite(&format!("gamma[{i}]"), *v)?;
        }
        if self.substeps == 0 || self.substeps > 100_000 {
            return Err(FieldError::new(
                "substeps",
                format!("must be between 1 and 100000 (got {})", self.substeps),
            ));
        }
        Ok(())
    }
}

/// Rotates the camera-frame translation for `h` units of time under the
/// constant rotation `(A, B, 0)`: the exact solution of `Ṫ = −Ω × T` (Eq. 14),
/// `T(h) = exp(−h [Ω]×) T(0)` (Rodrigues). It preserves `|T|` to rounding.
pub fn rotate_translation(t: [f64; 3], w: PanTilt, h: f64) -> [f64; 3] {
    let om = [w.a, w.b, 0.0];
    let n = (om[0] * om[0] + om[1] * om[1]).sqrt();
    if n == 0.0 {
        return t;
    }
    // Rotation by angle −n·h about the unit axis k.
    let k = [om[0] / n, om[1] / n, 0.0];
    let th = -n * h;
    let (s, c) = th.sin_cos();
    let kxt = [
        k[1] * t[2] - k[2] * t[1],
        k[2] * t[0] - k[0] * t[2],
        k[0] * t[1] - k[1] * t[0],
    ];
    let kdt = k[0] * t[0] + k[1] * t[1] + k[2] * t[2];
    [0, 1, 2].map(|i| t[i] * c + kxt[i] * s + k[i] * kdt * (1.0 - c))
}

/// The exact affine parameters of Eq. 13 for translation `t`, rotation `w`
/// (C = 0), depth `z0` and slopes `gamma`.
pub fn affine_eq13(t: [f64; 3], w: PanTilt, z0: f64, gamma: [f64; 2]) -> AffineParams {
    let [u, v, ww] = t;
    let [g1, g2] = gamma;
    AffineParams([
        -u / z0 - w.b,
        (g1 * u + ww) / z0,
        g2 * u / z0,
        -v / z0 + w.a,
        g1 * v / z0,
        (g2 * v + ww) / z0,
    ])
}

/// The FOE as the sign-count method sees it (§4.1): `(U/W, V/W)` clipped to
/// the image border along its direction. `W = 0` is an FOE at infinity and
/// `W < 0` a focus of contraction: both are degeneracies.
pub fn foe_observation(t: [f64; 3], k: &Intrinsics) -> Result<FoeObservation, Degeneracy> {
    if t[2] == 0.0 {
        return Err(Degeneracy::FoeAtInfinity);
    }
    if t[2] < 0.0 {
        return Err(Degeneracy::NonPositiveW { value: t[2] });
    }
    let (foe, outside) = k.clip_to_image(FocalPoint::new(t[0] / t[2], t[1] / t[2]));
    if !foe.is_finite() {
        return Err(Degeneracy::FoeAtInfinity);
    }
    Ok(FoeObservation { foe, outside })
}

/// The kinematic world of §6.1.
#[derive(Debug, Clone)]
pub struct KinematicWorld {
    cfg: KinematicConfig,
    camera: Intrinsics,
    t: [f64; 3],
    rotation: PanTilt,
    /// Ticks run (the clock: one tick = one unit of time).
    ticks: u32,
    /// Camera orientation in the world frame (the camera frame at tick 0),
    /// integrated alongside `t` for the ground truth pose.
    orientation: DQuat,
}

impl KinematicWorld {
    /// A world at its initial state `T0`, `Ω = 0`.
    pub fn new(cfg: &KinematicConfig, camera: Intrinsics) -> Result<Self, FieldError> {
        cfg.validate()?;
        Ok(Self {
            cfg: cfg.clone(),
            camera,
            t: cfg.t0,
            rotation: PanTilt::ZERO,
            ticks: 0,
            orientation: DQuat::IDENTITY,
        })
    }

    /// Current translation in the camera frame.
    pub fn translation(&self) -> [f64; 3] {
        self.t
    }

    /// The observation the law `kind` receives now; `rotation_present` is the
    /// rotation inside the observation (zero in discrete control).
    pub fn observation(
        &self,
        kind: ObservationKind,
        rotation_present: PanTilt,
    ) -> Result<Observation, Degeneracy> {
        if kind == ObservationKind::Foe {
            return foe_observation(self.t, &self.camera).map(Observation::Foe);
        }
        let params = affine_eq13(self.t, rotation_present, self.cfg.z0, self.cfg.gamma);
        if !params.is_finite() {
            return Err(Degeneracy::NonFinite {
                what: "affine parameters",
            });
        }
        Ok(Observation::Affine(AffineObservation {
            params,
            rotation_during: rotation_present,
        }))
    }

    /// Holds `w` for one unit of time, integrating Eq. 14 in sub-steps.
    pub fn advance(&mut self, w: PanTilt) {
        let n = self.cfg.substeps;
        let h = 1.0 / n as f64;
        for _ in 0..n {
            self.t = rotate_translation(self.t, w, h);
        }
        self.rotation = w;
        self.ticks += 1;
        // The camera frame turns at Ω (camera axes) for one unit of time:
        // R ← R · exp([Ω]×), so that T_cam = Rᵀ T0 (Eq. 14).
        let om = DVec3::new(w.a, w.b, 0.0);
        let angle = om.length();
        if angle > 0.0 {
            self.orientation =
                (self.orientation * DQuat::from_axis_angle(om / angle, angle)).normalize();
        }
    }

    /// The camera pose: orientation integrated from the applied rotations,
    /// position `k · T0` (the constant world-frame translation, focal units).
    pub fn camera_pose(&self) -> Pose {
        Pose {
            rotation: self.orientation,
            translation: DVec3::from_array(self.cfg.t0) * self.ticks as f64,
        }
    }
}

impl World for KinematicWorld {
    fn delivers(&self) -> Option<ObservationKind> {
        None
    }

    fn observe(
        &mut self,
        needs: ObservationKind,
        present: PanTilt,
        _mode: ControlMode,
    ) -> Result<Observed, WorldError> {
        Ok(Observed {
            sim_time: self.ticks as f64,
            truth: self.truth(),
            observation: self.observation(needs, present),
            foe: None,
        })
    }

    fn command_period(&self) -> f64 {
        1.0
    }

    fn apply(&mut self, w: PanTilt) -> Result<(), WorldError> {
        self.advance(w);
        Ok(())
    }

    fn truth(&self) -> Truth {
        Truth {
            translation: self.t,
            camera_pose: self.camera_pose(),
            depth: Some(self.cfg.z0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn substep_integrator_keeps_norm() {
        let mut w =
            KinematicWorld::new(&KinematicConfig::default(), Intrinsics::report_default()).unwrap();
        let n0 = w.translation().iter().map(|v| v * v).sum::<f64>().sqrt();
        for _ in 0..100 {
            w.advance(PanTilt::new(0.07, -0.11));
        }
        let n1 = w.translation().iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((n1 - n0).abs() < 1e-12 * n0, "{n0} → {n1}");
    }

    #[test]
    fn rotation_matches_eq15_for_small_steps() {
        let t = [2.0, 8.0, 2.0];
        let w = PanTilt::new(0.03, -0.05);
        let h = 1e-6;
        let t1 = rotate_translation(t, w, h);
        // Eq. 15 with C = 0: U̇ = −BW, V̇ = AW, Ẇ = BU − AV.
        let d = [-w.b * t[2], w.a * t[2], w.b * t[0] - w.a * t[1]];
        for i in 0..3 {
            assert!(((t1[i] - t[i]) / h - d[i]).abs() < 1e-6);
        }
    }

    #[test]
    fn eq13_at_alignment() {
        let p = affine_eq13([0.0, 0.0, 5.0], PanTilt::ZERO, 100.0, [0.3, -0.2]);
        assert_eq!(p.a1(), 0.0);
        assert_eq!(p.a4(), 0.0);
        assert!((p.inv_tau() - 0.05).abs() < 1e-15);
    }

    #[test]
    fn foe_outside_is_clipped_and_w_zero_is_degenerate() {
        let k = Intrinsics::report_default();
        let f = foe_observation([2.0, 8.0, 2.0], &k).unwrap();
        assert!(f.outside);
        let (_, _, _, y1) = k.focal_bounds();
        assert!((f.foe.y - y1).abs() < 1e-12 && (f.foe.x / f.foe.y - 0.25).abs() < 1e-12);
        assert_eq!(
            foe_observation([1.0, 0.0, 0.0], &k),
            Err(Degeneracy::FoeAtInfinity)
        );
        assert!(matches!(
            foe_observation([1.0, 0.0, -1.0], &k),
            Err(Degeneracy::NonPositiveW { .. })
        ));
    }
}
