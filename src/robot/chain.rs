//! The joint chain from the URDF root to the camera link, in f64, computed
//! straight from the URDF `<origin>`s and `<axis>`es without rapier: the
//! independent forward kinematics and Jacobian that the rapier multibody is
//! checked against, and the precise camera pose used by the world.
//!
//! URDF semantics: a joint places its child frame at
//! `parent · origin · motion(q)`, with `motion` a rotation by `q` about
//! `axis` (revolute, continuous) or a translation by `q · axis` (prismatic);
//! `rpy` is fixed-axis roll-pitch-yaw, `R = Rz(yaw) · Ry(pitch) · Rx(roll)`.

use crate::camera::Pose;
use glam::{DQuat, DVec3, EulerRot};
use nalgebra::Matrix6xX;

/// Kind of a joint on the chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Translation along the axis (metres).
    Prismatic,
    /// Rotation about the axis (radians); continuous joints have infinite limits.
    Revolute,
    /// No motion.
    Fixed,
}

/// One joint of the chain, as read from the URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainJoint {
    /// The URDF joint name.
    pub name: String,
    /// Its kind.
    pub kind: JointKind,
    /// `parent_from_joint` at `q = 0` (the URDF `<origin>`).
    pub origin: Pose,
    /// Unit axis in the joint frame.
    pub axis: DVec3,
    /// Lower position limit (−∞ for continuous joints).
    pub lower: f64,
    /// Upper position limit (+∞ for continuous joints).
    pub upper: f64,
    /// Effort limit (N or N·m; 0 when the URDF gives none).
    pub effort: f64,
    /// Velocity limit (m/s or rad/s; 0 when the URDF gives none).
    pub velocity: f64,
}

/// The joints from the root link to the camera link, in order, with the
/// actuated ones marked, plus where the root stands in the world and where
/// the optical frame sits on the camera link.
///
/// `world_from_optical(q) = base · Πⱼ origin_j · motion_j(q_j) · mount`.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// All joints root → camera link (fixed ones included).
    pub joints: Vec<ChainJoint>,
    /// Indices into `joints` of the actuated joints, root first (N ≥ 6).
    pub actuated: Vec<usize>,
    /// `world_from_root`: where the URDF root stands (`[robot] base_xyz`,
    /// `base_rpy_deg`).
    pub base: Pose,
    /// `camera_link_from_optical`: the camera mount (`[robot] camera_mount`).
    pub mount: Pose,
}

/// Composition `a · b` of two rigid transforms.
pub fn pose_mul(a: &Pose, b: &Pose) -> Pose {
    Pose {
        rotation: (a.rotation * b.rotation).normalize(),
        translation: a.transform_point(b.translation),
    }
}

/// `a · b`, and exactly `a` (not renormalised) when `b` is the identity, so
/// that an identity mount or offset leaves poses bit for bit unchanged.
pub fn pose_mul_exact(a: &Pose, b: &Pose) -> Pose {
    if *b == Pose::IDENTITY {
        *a
    } else {
        pose_mul(a, b)
    }
}

/// Writes `p` into a URDF `<origin>` (the inverse of [`pose_from_xyz_rpy`]).
pub fn set_urdf_origin(origin: &mut rapier3d_urdf::urdf_rs::Pose, p: &Pose) {
    let (yaw, pitch, roll) = p.rotation.to_euler(EulerRot::ZYX);
    origin.xyz.0 = p.translation.to_array();
    origin.rpy.0 = [roll, pitch, yaw];
}

/// The rotation vector (axis · angle, angle in [0, π]) of a unit quaternion.
pub fn rotation_log(q: DQuat) -> DVec3 {
    let q = if q.w < 0.0 { -q } else { q };
    q.normalize().to_scaled_axis()
}

/// The pose of a URDF `<origin xyz rpy>`.
pub fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Pose {
    Pose {
        rotation: DQuat::from_euler(EulerRot::ZYX, rpy[2], rpy[1], rpy[0]),
        translation: DVec3::from_array(xyz),
    }
}

impl ChainJoint {
    /// `parent_from_child` of this joint at position `q`.
    pub fn transform(&self, q: f64) -> Pose {
        let motion = match self.kind {
            JointKind::Prismatic => Pose {
                rotation: DQuat::IDENTITY,
                translation: self.axis * q,
            },
            JointKind::Revolute => Pose {
                rotation: DQuat::from_axis_angle(self.axis, q),
                translation: DVec3::ZERO,
            },
            JointKind::Fixed => Pose::IDENTITY,
        };
        pose_mul(&self.origin, &motion)
    }
}

impl Chain {
    /// Number of actuated joints N.
    pub fn dof(&self) -> usize {
        self.actuated.len()
    }

    /// Joint limits of the actuated joints, `(lower, upper)`, chain order.
    pub fn limits(&self) -> Vec<(f64, f64)> {
        self.actuated
            .iter()
            .map(|&i| (self.joints[i].lower, self.joints[i].upper))
            .collect()
    }

    /// Names of the actuated joints, chain order.
    pub fn actuated_names(&self) -> Vec<String> {
        self.actuated
            .iter()
            .map(|&i| self.joints[i].name.clone())
            .collect()
    }

    /// Names of all joints root → camera link, fixed ones marked, for messages.
    pub fn describe(&self) -> String {
        self.joints
            .iter()
            .map(|j| match j.kind {
                JointKind::Fixed => format!("{} (fixed)", j.name),
                JointKind::Prismatic => format!("{} (prismatic)", j.name),
                JointKind::Revolute => format!("{} (revolute)", j.name),
            })
            .collect::<Vec<_>>()
            .join(" → ")
    }

    /// Actuated joint `k` (0..N).
    pub fn actuated_joint(&self, k: usize) -> &ChainJoint {
        &self.joints[self.actuated[k]]
    }

    /// `world_from_optical` at joint positions `q` (N entries, chain order;
    /// missing entries count as 0).
    pub fn forward(&self, q: &[f64]) -> Pose {
        self.forward_with(|k| q.get(k).copied().unwrap_or(0.0))
    }

    /// As [`Self::forward`] with actuated joint `k`'s position given by
    /// `q(k)` (no allocation).
    pub fn forward_with(&self, q: impl Fn(usize) -> f64) -> Pose {
        self.mounted(&self.link_pose_with(&q))
    }

    /// `world_from_optical` from `world_from_camera_link` (exactly the link
    /// pose when the mount is the identity).
    pub fn mounted(&self, link: &Pose) -> Pose {
        pose_mul_exact(link, &self.mount)
    }

    /// `world_from_camera_link` (the URDF link frame, without the mount).
    pub fn link_pose_with(&self, q: impl Fn(usize) -> f64) -> Pose {
        let mut pose = self.base;
        let mut k = 0;
        for j in &self.joints {
            let qj = if j.kind == JointKind::Fixed {
                0.0
            } else {
                k += 1;
                q(k - 1)
            };
            pose = pose_mul(&pose, &j.transform(qj));
        }
        pose
    }

    /// The camera Jacobian at `q` (6 × N): rows 0..3 the linear velocity of
    /// the optical frame's origin in the world frame, rows 3..6 the angular
    /// velocity in the optical (camera) frame; column `k` is actuated joint
    /// `k`. Geometric (exact derivative), not finite differences.
    pub fn jacobian(&self, q: &[f64]) -> Matrix6xX<f64> {
        let mut jac = Matrix6xX::zeros(self.dof());
        self.jacobian_into(q, &mut jac);
        jac
    }

    /// As [`Self::jacobian`] into `jac` (resized to 6 × N when needed).
    pub fn jacobian_into(&self, q: &[f64], jac: &mut Matrix6xX<f64>) {
        if jac.ncols() != self.dof() {
            *jac = Matrix6xX::zeros(self.dof());
        }
        let qk = |k: usize| q.get(k).copied().unwrap_or(0.0);
        let cam = self.forward_with(qk);
        let mut pose = self.base;
        let mut k = 0;
        for j in &self.joints {
            if j.kind == JointKind::Fixed {
                pose = pose_mul(&pose, &j.origin);
                continue;
            }
            // Joint frame (after origin, before motion): the axis lives here.
            let frame = pose_mul(&pose, &j.origin);
            let axis = frame.rotation * j.axis;
            let (v, w) = match j.kind {
                JointKind::Prismatic => (axis, DVec3::ZERO),
                _ => (axis.cross(cam.translation - frame.translation), axis),
            };
            let w_cam = cam.rotation.inverse() * w;
            for r in 0..3 {
                jac[(r, k)] = v[r];
                jac[(r + 3, k)] = w_cam[r];
            }
            pose = pose_mul(&pose, &j.transform(qk(k)));
            k += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain_rp() -> Chain {
        let j = |name: &str, kind, xyz, axis: [f64; 3]| ChainJoint {
            name: name.into(),
            kind,
            origin: pose_from_xyz_rpy(xyz, [0.1, -0.2, 0.3]),
            axis: DVec3::from_array(axis).normalize(),
            lower: -1.0,
            upper: 1.0,
            effort: 0.0,
            velocity: 0.0,
        };
        Chain {
            joints: vec![
                j("a", JointKind::Prismatic, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
                j("b", JointKind::Revolute, [0.2, 0.0, 0.0], [0.0, 0.0, 1.0]),
                j("f", JointKind::Fixed, [0.0, 0.3, 0.0], [1.0, 0.0, 0.0]),
                j("c", JointKind::Prismatic, [0.0, 0.1, 0.0], [0.0, 1.0, 1.0]),
                j("d", JointKind::Revolute, [0.1, 0.0, 0.1], [1.0, 1.0, 0.0]),
                j("e", JointKind::Revolute, [0.0, 0.0, 0.2], [0.0, 1.0, 0.0]),
                j("g", JointKind::Revolute, [0.05, 0.0, 0.0], [1.0, 0.0, 0.0]),
            ],
            actuated: vec![0, 1, 3, 4, 5, 6],
            base: pose_from_xyz_rpy([0.3, -0.2, 0.1], [0.2, 0.1, -0.4]),
            mount: pose_from_xyz_rpy([0.01, 0.02, 0.05], [3.0, 0.1, 1.2]),
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let c = chain_rp();
        let q = [0.1, 0.4, -0.2, 0.7, -0.3, 0.5];
        let jac = c.jacobian(&q);
        let p0 = c.forward(&q);
        let h = 1e-6;
        for k in 0..6 {
            let mut qp = q;
            let mut qm = q;
            qp[k] += h;
            qm[k] -= h;
            let (pp, pm) = (c.forward(&qp), c.forward(&qm));
            let v = (pp.translation - pm.translation) / (2.0 * h);
            // Body-frame angular velocity: log(R0ᵀ R(q ± h)) / h, central.
            let wp = rotation_log(p0.rotation.inverse() * pp.rotation);
            let wm = rotation_log(p0.rotation.inverse() * pm.rotation);
            let w = (wp - wm) / (2.0 * h);
            for r in 0..3 {
                assert!((jac[(r, k)] - v[r]).abs() < 1e-7, "v col {k} row {r}");
                assert!((jac[(r + 3, k)] - w[r]).abs() < 1e-7, "w col {k} row {r}");
            }
        }
    }

    #[test]
    fn rpy_is_fixed_axis_roll_pitch_yaw() {
        let p = pose_from_xyz_rpy([0.0; 3], [0.3, 0.0, 0.0]);
        let y = p.rotation * DVec3::Y;
        assert!((y - DVec3::new(0.0, 0.3f64.cos(), 0.3f64.sin())).length() < 1e-12);
        let p = pose_from_xyz_rpy([0.0; 3], [0.0, 0.0, 0.5]);
        assert!(
            (p.rotation * DVec3::X - DVec3::new(0.5f64.cos(), 0.5f64.sin(), 0.0)).length() < 1e-12
        );
        // Roll first, then yaw (fixed axes): Rz(y)·Rx(r).
        let p = pose_from_xyz_rpy([0.0; 3], [0.3, 0.0, 0.5]);
        let expect = DQuat::from_rotation_z(0.5) * DQuat::from_rotation_x(0.3);
        assert!((p.rotation - expect).length() < 1e-12 || (p.rotation + expect).length() < 1e-12);
    }
}
