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
use nalgebra::Matrix6;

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

/// The joints from the root link to the camera link, in order, with the six
/// actuated ones marked.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// All joints root → camera (fixed ones included).
    pub joints: Vec<ChainJoint>,
    /// Indices into `joints` of the six actuated joints, root first.
    pub actuated: [usize; 6],
}

/// Composition `a · b` of two rigid transforms.
pub fn pose_mul(a: &Pose, b: &Pose) -> Pose {
    Pose {
        rotation: (a.rotation * b.rotation).normalize(),
        translation: a.transform_point(b.translation),
    }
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
    /// Joint limits of the six actuated joints, `(lower, upper)`.
    pub fn limits(&self) -> [(f64, f64); 6] {
        self.actuated
            .map(|i| (self.joints[i].lower, self.joints[i].upper))
    }

    /// Names of the six actuated joints.
    pub fn actuated_names(&self) -> [String; 6] {
        self.actuated.map(|i| self.joints[i].name.clone())
    }

    /// Actuated joint `k` (0..6).
    pub fn actuated_joint(&self, k: usize) -> &ChainJoint {
        &self.joints[self.actuated[k]]
    }

    /// `root_from_camera` (= `world_from_camera`, the root being the world)
    /// at joint positions `q`.
    pub fn forward(&self, q: &[f64; 6]) -> Pose {
        let mut pose = Pose::IDENTITY;
        let mut k = 0;
        for j in &self.joints {
            let qj = if j.kind == JointKind::Fixed {
                0.0
            } else {
                k += 1;
                q[k - 1]
            };
            pose = pose_mul(&pose, &j.transform(qj));
        }
        pose
    }

    /// The camera Jacobian at `q`: rows 0..3 the linear velocity of the
    /// camera origin in the world frame, rows 3..6 the angular velocity in the
    /// camera frame; column `k` is actuated joint `k`. Geometric (exact
    /// derivative), not finite differences.
    pub fn jacobian(&self, q: &[f64; 6]) -> Matrix6<f64> {
        let cam = self.forward(q);
        let mut jac = Matrix6::zeros();
        let mut pose = Pose::IDENTITY;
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
            pose = pose_mul(&pose, &j.transform(q[k]));
            k += 1;
        }
        jac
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
            actuated: [0, 1, 3, 4, 5, 6],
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
