//! The start pose from the camera: `[robot.start]` ([`CameraStart`]) gives
//! where the optical frame starts (position, how far below the horizontal it
//! looks, its heading and roll), and [`solve_start`] finds joint positions
//! that put it there.
//!
//! The solver is damped least squares on the chain's camera Jacobian
//! ([`super::Chain::jacobian`]: world-frame linear rows, camera-frame
//! angular rows), run from several deterministic seeds (the arm's default
//! start, then seeded points spread over the joint ranges), inside the joint
//! limits less a margin. Of the seeds that reach the pose, the solution kept
//! is the one farthest from the joint limits and from singularities. The
//! same `[robot.start]` gives the same `q_start` on every run and machine
//! (no clock, no thread, one fixed random sequence).

use super::chain::{rotation_log, Chain};
use super::dls::DampedInverse;
use crate::camera::Pose;
use crate::error::{finite, FieldError};
use glam::{DMat3, DQuat, DVec3};
use nalgebra::{DVector, Matrix6, Vector6};
use serde::{Deserialize, Serialize};

/// `[robot.start]`: the optical frame's start pose, instead of `q_start`.
///
/// The optical axis (camera z) points along `heading_deg` in the floor
/// plane (0° = world +x, 90° = world +y) and `look_down_deg` below the
/// horizontal. With `roll_deg = 0` the image x axis (right) is horizontal
/// and the image y axis (down) points down and away; a positive roll turns
/// the image x axis towards the image y axis (a rotation about the optical
/// axis by `roll_deg`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraStart {
    /// Where the optical frame's origin starts, world frame, m.
    pub camera_position: [f64; 3],
    /// Angle of the optical axis below the horizontal, degrees (−90..=90;
    /// the robot experiment needs the camera to look down at the floor).
    pub look_down_deg: f64,
    /// Direction of the optical axis in the floor plane, degrees from world
    /// +x towards +y (default 0).
    #[serde(default)]
    pub heading_deg: f64,
    /// Rotation of the image about the optical axis, degrees (−180..=180,
    /// default 0: image x horizontal).
    #[serde(default)]
    pub roll_deg: f64,
}

impl CameraStart {
    /// Checks every number (finite, angles in range). Fields are named as
    /// in the section (`camera_position[1]`, `look_down_deg`, …).
    pub fn validate(&self) -> Result<(), FieldError> {
        for (i, v) in self.camera_position.iter().enumerate() {
            finite(&format!("camera_position[{i}]"), *v)?;
        }
        let ld = finite("look_down_deg", self.look_down_deg)?;
        if ld.abs() > 90.0 {
            return Err(FieldError::new(
                "look_down_deg",
                format!("must be within ±90° (got {ld})"),
            ));
        }
        finite("heading_deg", self.heading_deg)?;
        let roll = finite("roll_deg", self.roll_deg)?;
        if roll.abs() > 180.0 {
            return Err(FieldError::new(
                "roll_deg",
                format!("must be within ±180° (got {roll})"),
            ));
        }
        Ok(())
    }

    /// `world_from_optical` of this start (columns of the rotation: image x,
    /// image y, optical axis, in world coordinates).
    pub fn pose(&self) -> Pose {
        let (ld, h, r) = (
            self.look_down_deg.to_radians(),
            self.heading_deg.to_radians(),
            self.roll_deg.to_radians(),
        );
        let z = DVec3::new(ld.cos() * h.cos(), ld.cos() * h.sin(), -ld.sin());
        // Horizontal image x: z × up, which is (sin h, −cos h, 0) for any
        // look-down angle (also straight down, where z × up vanishes).
        let x0 = DVec3::new(h.sin(), -h.cos(), 0.0);
        let y0 = z.cross(x0);
        let x = x0 * r.cos() + y0 * r.sin();
        let y = z.cross(x);
        Pose {
            rotation: DQuat::from_mat3(&DMat3::from_cols(x, y, z)).normalize(),
            translation: DVec3::from_array(self.camera_position),
        }
    }

    /// The start of a camera pose: the inverse of [`Self::pose`] (roll
    /// measured from the horizontal image x; heading 0 when looking
    /// straight up or down).
    pub fn from_pose(p: &Pose) -> Self {
        let (x, z) = (p.rotation * DVec3::X, p.rotation * DVec3::Z);
        let look_down = (-z.z).clamp(-1.0, 1.0).asin();
        let heading = if z.x.hypot(z.y) > 1e-9 {
            z.y.atan2(z.x)
        } else {
            // Straight down or up: the heading is where image x is not.
            (-x.x).atan2(x.y)
        };
        let x0 = DVec3::new(heading.sin(), -heading.cos(), 0.0);
        let y0 = z.cross(x0);
        let roll = x.dot(y0).atan2(x.dot(x0));
        Self {
            camera_position: p.translation.to_array(),
            look_down_deg: look_down.to_degrees(),
            heading_deg: heading.to_degrees(),
            roll_deg: roll.to_degrees(),
        }
    }
}

/// Position error under which a pose counts as reached, m (the tested
/// bound is 1 mm; solutions converge to about 1e-12).
pub const REACH_TOLERANCE_M: f64 = 1e-6;

/// Orientation error under which a pose counts as reached, rad.
pub const REACH_TOLERANCE_RAD: f64 = 1e-6;

/// Fraction of each finite joint range kept free at both ends by the
/// solver (the start is not put on a limit).
pub const LIMIT_MARGIN: f64 = 0.02;

/// Number of seeds tried (the default start plus seeded points).
pub const SEEDS: usize = 48;

/// Smallest singular value of the camera Jacobian a solution must have.
pub const MIN_SIGMA: f64 = 1e-3;

/// A solved start: joint positions and how well and how comfortably they
/// reach the pose.
#[derive(Debug, Clone, PartialEq)]
pub struct StartSolution {
    /// Joint positions, chain order.
    pub q: Vec<f64>,
    /// Distance of the optical frame's origin from the asked position, m.
    pub position_error_m: f64,
    /// Angle between the reached and the asked orientation, rad.
    pub angle_error_rad: f64,
    /// Smallest normalised distance of a joint to its limits (0 at a limit,
    /// 0.5 in the middle; continuous joints count 0.5).
    pub limit_distance: f64,
    /// Smallest singular value of the camera Jacobian there.
    pub sigma_min: f64,
    /// Which seed it came from (0 = the arm's default start).
    pub seed: usize,
}

impl StartSolution {
    fn reached(&self) -> bool {
        self.position_error_m <= REACH_TOLERANCE_M
            && self.angle_error_rad <= REACH_TOLERANCE_RAD
            && self.sigma_min >= MIN_SIGMA
    }

    /// How far this solution is from the pose in one number (mm + degrees),
    /// to name the closest failure.
    fn miss(&self) -> f64 {
        self.position_error_m * 1e3 + self.angle_error_rad.to_degrees()
    }

    /// Preference among reached solutions: far from limits, far from
    /// singularities (each term in 0..=1).
    fn comfort(&self) -> f64 {
        2.0 * self.limit_distance + (self.sigma_min / 0.5).min(1.0)
    }
}

/// The limits the solver keeps to: each finite range less
/// [`LIMIT_MARGIN`] of its width at both ends.
fn inner_limits(limits: &[(f64, f64)]) -> Vec<(f64, f64)> {
    limits
        .iter()
        .map(|&(lo, hi)| {
            if lo.is_finite() && hi.is_finite() {
                let m = LIMIT_MARGIN * (hi - lo);
                (lo + m, hi - m)
            } else {
                (lo, hi)
            }
        })
        .collect()
}

/// The pose error `(world-frame position, camera-frame rotation vector)`
/// from `current` to `target`: the twist, in the Jacobian's frames, that
/// would carry one onto the other in unit time.
fn pose_error(current: &Pose, target: &Pose) -> Vector6<f64> {
    let dp = target.translation - current.translation;
    let dw = rotation_log(current.rotation.inverse() * target.rotation);
    Vector6::new(dp.x, dp.y, dp.z, dw.x, dw.y, dw.z)
}

/// Smallest normalised distance of `q` to the limits: 0 at a limit, 0.5
/// in the middle of every range; unbounded (continuous) joints count 0.5.
pub fn limit_distance(q: &[f64], limits: &[(f64, f64)]) -> f64 {
    q.iter()
        .zip(limits)
        .map(|(&v, &(lo, hi))| {
            if lo.is_finite() && hi.is_finite() && hi > lo {
                ((v - lo).min(hi - v) / (hi - lo)).max(0.0)
            } else {
                0.5
            }
        })
        .fold(0.5, f64::min)
}

fn evaluate(
    chain: &Chain,
    limits: &[(f64, f64)],
    q: &[f64],
    target: &Pose,
    seed: usize,
) -> StartSolution {
    let p = chain.forward(q);
    let e = pose_error(&p, target);
    let sigma_min = DampedInverse::new(&chain.jacobian(q), 0.0, 0.0).sigma_min();
    let limit_distance = limit_distance(q, limits);
    StartSolution {
        q: q.to_vec(),
        position_error_m: e.fixed_rows::<3>(0).norm(),
        angle_error_rad: e.fixed_rows::<3>(3).norm(),
        limit_distance,
        sigma_min,
        seed,
    }
}

/// Levenberg–Marquardt damped least squares from `q` (changed in place),
/// kept inside `inner`. Returns when the pose is reached or after a fixed
/// number of iterations.
fn descend(chain: &Chain, inner: &[(f64, f64)], q: &mut [f64], target: &Pose) {
    let n = q.len();
    let mut lambda = 1e-2;
    let mut trial = vec![0.0; n];
    let mut e = pose_error(&chain.forward(q), target);
    for _ in 0..300 {
        if e.fixed_rows::<3>(0).norm() < 1e-12 && e.fixed_rows::<3>(3).norm() < 1e-12 {
            return;
        }
        let jac = chain.jacobian(q);
        let jjt: Matrix6<f64> = &jac * jac.transpose() + Matrix6::identity() * (lambda * lambda);
        let Some(chol) = jjt.cholesky() else {
            lambda *= 10.0;
            continue;
        };
        let y = chol.solve(&e);
        let mut dq: DVector<f64> = jac.transpose() * y;
        // At most 0.3 rad (or m) per step on any joint.
        let big = dq.amax();
        if big > 0.3 {
            dq *= 0.3 / big;
        }
        for k in 0..n {
            trial[k] = (q[k] + dq[k]).clamp(inner[k].0, inner[k].1);
        }
        let e_new = pose_error(&chain.forward(&trial), target);
        if e_new.norm() < e.norm() {
            q.copy_from_slice(&trial);
            e = e_new;
            lambda = (lambda * 0.3).max(1e-9);
        } else {
            lambda *= 5.0;
            if lambda > 1e6 {
                return;
            }
        }
    }
}

/// Solves the start: joint positions (chain order) whose optical frame is
/// at `target`, inside the joint limits less [`LIMIT_MARGIN`], from
/// [`SEEDS`] deterministic seeds, the first being `default_q`. Returns the
/// reached solution farthest from limits and singularities, or, when no
/// seed reaches the pose, `Err` with the closest one found.
pub fn solve_start(
    chain: &Chain,
    default_q: &[f64],
    target: &Pose,
) -> Result<StartSolution, StartSolution> {
    let limits = chain.limits();
    let inner = inner_limits(&limits);
    let n = chain.dof();
    // xorshift64: one fixed sequence, the same everywhere.
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut best: Option<StartSolution> = None;
    let mut closest: Option<StartSolution> = None;
    for seed in 0..SEEDS {
        let mut q: Vec<f64> = if seed == 0 && default_q.len() == n {
            default_q
                .iter()
                .zip(&inner)
                .map(|(&v, &(lo, hi))| v.clamp(lo, hi))
                .collect()
        } else {
            inner
                .iter()
                .map(|&(lo, hi)| {
                    let (lo, hi) = (lo.max(-std::f64::consts::PI), hi.min(std::f64::consts::PI));
                    lo + (hi - lo) * next()
                })
                .collect()
        };
        descend(chain, &inner, &mut q, target);
        let s = evaluate(chain, &limits, &q, target, seed);
        if s.reached() {
            if best
                .as_ref()
                .is_none_or(|b| s.comfort() > b.comfort() + 1e-9)
            {
                best = Some(s);
            }
        } else if closest.as_ref().is_none_or(|c| s.miss() < c.miss()) {
            closest = Some(s);
        }
    }
    match (best, closest) {
        (Some(b), _) => Ok(b),
        (None, Some(c)) => Err(c),
        (None, None) => unreachable!("at least one seed is tried"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn start_pose_axes_follow_the_angles() {
        let s = CameraStart {
            camera_position: [0.1, 0.2, 1.2],
            look_down_deg: 70.0,
            heading_deg: 90.0,
            roll_deg: 0.0,
        };
        let p = s.pose();
        let z = p.rotation * DVec3::Z;
        let x = p.rotation * DVec3::X;
        let y = p.rotation * DVec3::Y;
        assert!(
            (z - DVec3::new(0.0, 70f64.to_radians().cos(), -70f64.to_radians().sin())).length()
                < 1e-12
        );
        assert!(x.z.abs() < 1e-12, "image x horizontal");
        assert!(y.z < 0.0, "image y points down");
        // Straight down: image x still from the heading.
        let d = CameraStart {
            look_down_deg: 90.0,
            heading_deg: 0.0,
            ..s
        };
        let x = d.pose().rotation * DVec3::X;
        assert!((x - DVec3::new(0.0, -1.0, 0.0)).length() < 1e-12);
        for s in [
            s,
            CameraStart {
                roll_deg: 25.0,
                heading_deg: -130.0,
                look_down_deg: 35.0,
                ..s
            },
        ] {
            let back = CameraStart::from_pose(&s.pose());
            assert!((back.look_down_deg - s.look_down_deg).abs() < 1e-9);
            assert!((back.heading_deg - s.heading_deg).abs() < 1e-9);
            assert!((back.roll_deg - s.roll_deg).abs() < 1e-9);
        }
    }

    #[test]
    fn bad_numbers_are_named() {
        let s = CameraStart {
            camera_position: [0.0, f64::NAN, 1.0],
            look_down_deg: 60.0,
            heading_deg: 0.0,
            roll_deg: 0.0,
        };
        assert_eq!(s.validate().unwrap_err().field, "camera_position[1]");
        let s = CameraStart {
            camera_position: [0.0; 3],
            look_down_deg: 95.0,
            ..s
        };
        assert_eq!(s.validate().unwrap_err().field, "look_down_deg");
    }
}

#[cfg(test)]
mod solve_tests {
    use super::*;
    use crate::robot::{RobotConfig, RobotModel};
    use std::path::Path;

    fn model(urdf: &str, link: &str) -> RobotModel {
        let cfg = RobotConfig {
            urdf: urdf.into(),
            camera_link: link.into(),
            ..Default::default()
        };
        RobotModel::load(&cfg, Path::new(".")).unwrap()
    }

    /// Every built-in arm reaches the camera pose of its own default start
    /// (from its other seeds too), and a pose 10 m away is refused with the
    /// closest pose found.
    #[test]
    fn builtin_arms_reach_their_default_camera_pose() {
        for (urdf, link) in [
            ("builtin:afma6", "camera"),
            ("builtin:panda", "panda_hand"),
            ("builtin:iiwa", "lbr_iiwa_link_7"),
        ] {
            let m = model(urdf, link);
            let target = m.chain.forward(&m.default_q_start);
            let s = solve_start(&m.chain, &m.default_q_start, &target).unwrap();
            let p = m.chain.forward(&s.q);
            assert!(
                (p.translation - target.translation).length() < 1e-6,
                "{urdf}"
            );
            assert!(rotation_log(p.rotation.inverse() * target.rotation).length() < 1e-6);
            m.check_within_limits(&s.q).unwrap();
            // Without the default seed (a far one first), still reached.
            let far: Vec<f64> = m
                .chain
                .limits()
                .iter()
                .map(|&(lo, hi)| {
                    if lo.is_finite() {
                        lo + 0.9 * (hi - lo)
                    } else {
                        2.0
                    }
                })
                .collect();
            let s = solve_start(&m.chain, &far, &target).unwrap();
            assert!(
                s.position_error_m < 1e-6 && s.angle_error_rad < 1e-6,
                "{urdf}"
            );
            let away = Pose {
                translation: target.translation + DVec3::new(10.0, 0.0, 0.0),
                ..target
            };
            let e = solve_start(&m.chain, &m.default_q_start, &away).unwrap_err();
            assert!(e.position_error_m > 5.0, "{urdf}: {}", e.position_error_m);
        }
    }

    /// The same target gives the same joint positions, bit for bit.
    #[test]
    fn solution_is_deterministic() {
        let m = model("builtin:panda", "panda_hand");
        let start = CameraStart {
            camera_position: [0.35, 0.05, 0.9],
            look_down_deg: 70.0,
            heading_deg: 10.0,
            roll_deg: 0.0,
        };
        let a = solve_start(&m.chain, &m.default_q_start, &start.pose()).unwrap();
        let b = solve_start(&m.chain, &m.default_q_start, &start.pose()).unwrap();
        assert_eq!(a, b);
    }
}
