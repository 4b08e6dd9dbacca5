//! The arm's joint-space mass matrix `M(q)`, computed from the chain and
//! the links' inertials as the physics gets them (fixed joints folded,
//! held joints fixed, massless moving links given the default mass:
//! [`RobotModel::physics_robot`]), without rapier:
//! `M = Σ_b m_b J_v,bᵀ J_v,b + J_ω,bᵀ I_b J_ω,b` over the moving links `b`,
//! with `J_v,b` the Jacobian of the link's centre of mass and `J_ω,b` of its
//! angular velocity (world frame).
//!
//! The motor drive derives its per-joint armature from it ([`armature`]):
//! rapier solves each joint's motor on its own, so an arm whose joints'
//! inertias couple lets the camera drift from the commanded twist; a rotor
//! inertia on each joint (the armature of a geared motor, MuJoCo's
//! `armature`) makes the matrix diagonally dominant.

use super::chain::{pose_from_xyz_rpy, pose_mul, JointKind};
use super::model::RobotModel;
use glam::{DMat3, DVec3};
use nalgebra::DMatrix;
use rapier3d_urdf::urdf_rs;

/// `M(q)` (N × N, chain order of the actuated joints) of `model` at `q`;
/// `robot` is the model as the physics has it (the first value of
/// [`RobotModel::physics_robot`], which the world builds from once).
pub fn mass_matrix(model: &RobotModel, robot: &urdf_rs::Robot, q: &[f64]) -> DMatrix<f64> {
    let chain = &model.chain;
    let n = chain.dof();
    let mut m = DMatrix::zeros(n, n);
    // Joint frames (world axis and point) of the actuated joints so far.
    let mut axes: Vec<(JointKind, DVec3, DVec3)> = Vec::with_capacity(n);
    let mut pose = chain.base;
    let mut k = 0;
    let mut jv = DMatrix::<f64>::zeros(3, n);
    let mut jw = DMatrix::<f64>::zeros(3, n);
    for j in &chain.joints {
        if j.kind == JointKind::Fixed {
            pose = pose_mul(&pose, &j.origin);
            continue;
        }
        let frame = pose_mul(&pose, &j.origin);
        axes.push((j.kind, frame.rotation * j.axis, frame.translation));
        pose = pose_mul(&pose, &j.transform(q.get(k).copied().unwrap_or(0.0)));
        k += 1;
        // The link this joint moves, as the physics has it.
        let Some(child) = model
            .robot
            .joints
            .iter()
            .find(|u| u.name == j.name)
            .map(|u| u.child.link.as_str())
        else {
            continue;
        };
        let Some(link) = robot.links.iter().find(|l| l.name == child) else {
            continue;
        };
        let inertial: &urdf_rs::Inertial = &link.inertial;
        let mass = inertial.mass.value.max(0.0);
        let o = pose_from_xyz_rpy(inertial.origin.xyz.0, inertial.origin.rpy.0);
        let com_frame = pose_mul(&pose, &o);
        let com = com_frame.translation;
        let i = &inertial.inertia;
        let local = DMat3::from_cols_array(&[
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        ]);
        let r = DMat3::from_quat(com_frame.rotation);
        let world = r * local * r.transpose();
        jv.fill(0.0);
        jw.fill(0.0);
        for (c, &(kind, a, p)) in axes.iter().enumerate() {
            let (v, w) = match kind {
                JointKind::Prismatic => (a, DVec3::ZERO),
                _ => (a.cross(com - p), a),
            };
            for r in 0..3 {
                jv[(r, c)] = v[r];
                jw[(r, c)] = w[r];
            }
        }
        let iw = DMatrix::from_fn(3, 3, |r, c| world.col(c)[r]);
        m += (jv.transpose() * &jv) * mass + jw.transpose() * iw * &jw;
    }
    m
}

/// Armature given to each joint of an articulated arm by default, as a
/// fraction of the joint's own inertia `M_kk` at the start pose
/// ([`armature`]).
pub const ARTICULATED_ARMATURE_RATIO: f64 = 0.3;

/// Per-joint armature (kg·m² for revolute joints, kg for prismatic ones):
/// `ratio · M_kk(q)`. rapier drives each joint's motor on its own, so on an
/// arm whose joint inertias couple (every articulated arm) the camera
/// drifts from the commanded twist and keeps rotating after a rotation is
/// withdrawn; a rotor inertia on each joint, as a geared motor has, makes
/// `M + diag(a)` diagonally dominant. Measured on the built-in and corpus
/// arms (docs/PERFORMANCE.md): ratio 0.3 brings the xArm7's worst mean
/// twist error over a control period from 16.6% to 5.8% of the command and
/// the rotation during the following image pair from 0.033 to 0.001
/// rad/s; 3 makes the Panda's motors oscillate.
pub fn armature(m: &DMatrix<f64>, ratio: f64) -> Vec<f64> {
    (0..m.nrows()).map(|k| ratio * m[(k, k)]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::model::tests::urdf6;
    use std::path::Path;

    /// Physical facts of the toy arm (two prismatic joints along x and y,
    /// then four revolute ones; six links of 1 kg): moving joint 0 moves the
    /// whole arm, so `M_00` is the 6 kg beyond it and `M_11` the 5 kg beyond
    /// joint 1; orthogonal prismatic joints do not couple; `M` is symmetric
    /// positive definite; the armature is `ratio · M_kk`.
    #[test]
    fn mass_matrix_of_the_toy_arm() {
        let m =
            RobotModel::parse(&urdf6("", "revolute"), "t.urdf", Path::new("."), "camera").unwrap();
        let q = [0.1, -0.2, 0.3, 0.4, -0.5, 0.6];
        let (robot, _) = m.physics_robot();
        let mm = mass_matrix(&m, &robot, &q);
        assert!((mm[(0, 0)] - 6.0).abs() < 1e-12, "{mm}");
        assert!((mm[(1, 1)] - 5.0).abs() < 1e-12, "{mm}");
        assert!(mm[(0, 1)].abs() < 1e-12, "{mm}");
        assert!((&mm - mm.transpose()).abs().max() < 1e-12);
        assert!(mm.clone().cholesky().is_some(), "{mm}");
        let a = armature(&mm, 0.3);
        for (k, ak) in a.iter().enumerate() {
            assert!((ak - 0.3 * mm[(k, k)]).abs() < 1e-15);
        }
    }
}
