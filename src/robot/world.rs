//! [`RobotWorld`]: the rapier world of the robot experiment (§6.2) — the arm
//! loaded from its URDF as a multibody with a fixed root, a floor at `z = 0`,
//! gravity, and whatever props are added ([`super::props`]) — driven by
//! camera twists.
//!
//! A [`CameraTwist`] (world-frame translation, the report's `T`, plus the
//! law's camera-frame rotation) becomes joint velocities through the
//! multibody's Jacobian of the camera link and its damped least-squares
//! inverse ([`super::dls`]), scaled so that no joint leaves its limits. The
//! joints are then either driven by rapier joint motors on dynamic links
//! under gravity (the camera's motion comes out of the physics step, with a
//! controller's lag) or moved exactly (kinematic drive, for exact tests).
//!
//! Precision: rapier computes in f32. The camera pose reported here is the
//! f64 forward kinematics of the physics' joint coordinates through the URDF
//! chain ([`super::chain`]); it agrees with rapier's own link pose within
//! 1e-5 (tested), and in kinematic drive it is exact.

use super::chain::{rotation_log, JointKind};
use super::config::{Drive, RobotConfig};
use super::dls::{damped_inverse, limit_scale};
use super::error::RobotError;
use super::model::RobotModel;
use super::props::Props;
use super::visuals::LinkVisuals;
use crate::camera::Pose;
use glam::{DQuat, DVec3};
use nalgebra::{Matrix6, Vector6};
use rapier3d::math::{Real, Vector};
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};
use std::path::Path;

/// A commanded camera velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CameraTwist {
    /// Linear velocity of the camera origin, world frame, m/s.
    pub linear_world: [f64; 3],
    /// Angular velocity, camera frame (x right, y down, z forward), rad/s.
    pub angular_camera: [f64; 3],
}

/// What happened during one [`RobotWorld::step`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepReport {
    /// Physics sub-steps taken.
    pub substeps: usize,
    /// Worst, over the sub-steps, of `|v_achieved − v_commanded|` (m/s).
    pub max_linear_error: f64,
    /// Worst, over the sub-steps, of `|ω_achieved − ω_commanded|` (rad/s, camera frame).
    pub max_angular_error: f64,
    /// `|Δp/duration − v_commanded|` over the whole step (m/s).
    pub mean_linear_error: f64,
    /// `|log(R₀ᵀR₁)/duration − ω_commanded|` over the whole step (rad/s).
    pub mean_angular_error: f64,
    /// Factor applied to the joint velocities to respect the limits (1 = none).
    pub limit_scale: f64,
    /// The actuated joint (0..6) whose position limit is reached in this step.
    pub limit_reached: Option<usize>,
    /// The actuated joint whose velocity limit slowed the motion.
    pub velocity_limited: Option<usize>,
    /// Smallest singular value of the camera Jacobian at the start of the step.
    pub sigma_min: f64,
    /// Lowest camera height above the floor (`z`) over the sub-steps, metres.
    pub min_camera_height: f64,
}

/// One actuated joint in rapier terms.
#[derive(Debug, Clone, Copy)]
struct Actuator {
    /// Multibody link id of the joint's child link.
    link: usize,
    /// Index in the multibody's generalized velocity vector.
    dof: usize,
    /// Index in `MultibodyJoint::coords()` (0 prismatic, 3 revolute).
    coord: usize,
    /// The rapier joint axis.
    axis: JointAxis,
}

/// The robot, its floor and props, in a rapier world.
pub struct RobotWorld {
    pub(crate) physics: PhysicsWorld,
    model: RobotModel,
    drive: Drive,
    kp: f64,
    kd: f64,
    physics_dt: f64,
    pinv_damping: f64,
    pinv_threshold: f64,
    /// Rigid body of each URDF link, in the order of `model.robot.links`.
    link_bodies: Vec<RigidBodyHandle>,
    multibody: MultibodyIndex,
    camera_mb_link: usize,
    act: [Actuator; 6],
    limits: [(f64, f64); 6],
    vmax: [f64; 6],
    /// Kinematic drive: the exact joint state. Motor drive: the reference.
    q: [f64; 6],
    time: f64,
    pub(crate) props: Props,
}

fn to_pose(p: &rapier3d::math::Pose) -> Pose {
    let (t, r) = (p.translation, p.rotation);
    Pose {
        rotation: DQuat::from_xyzw(r.x as f64, r.y as f64, r.z as f64, r.w as f64).normalize(),
        translation: DVec3::new(t.x as f64, t.y as f64, t.z as f64),
    }
}

impl RobotWorld {
    /// Loads the robot of `cfg` (URDF paths relative to `base_dir`), puts it
    /// at `cfg.q_start` above a floor at `z = 0` and, in motor drive, lets it
    /// settle for `cfg.settle_time` under gravity (the clock restarts at 0).
    pub fn new(cfg: &RobotConfig, base_dir: &Path) -> Result<Self, RobotError> {
        cfg.validate()?;
        let model = RobotModel::load(cfg, base_dir)?;
        Self::from_model(cfg, model)
    }

    /// As [`Self::new`] with an already loaded model.
    pub fn from_model(cfg: &RobotConfig, model: RobotModel) -> Result<Self, RobotError> {
        cfg.validate()?;
        model.check_within_limits(&cfg.q_start)?;
        let internal = |m: &str| RobotError::Structure {
            file: model.file.clone(),
            message: m.to_string(),
        };

        let mut physics = PhysicsWorld::new();
        physics.gravity = if cfg.gravity {
            Vector::new(0.0, 0.0, -9.81)
        } else {
            Vector::ZERO
        };
        physics.integration_parameters.dt = cfg.physics_dt as Real;
        physics.integration_parameters.num_solver_iterations = cfg.solver_iterations;
        // No continuous collision detection: nothing here moves fast enough
        // to tunnel (the pulled box moves at most about a centimetre per
        // step, when its cord first goes taut, against its centimetres of
        // thickness and the floor's 0.5 m slab), and the CCD sub-steps cost
        // a broad-phase pass per physics step.
        physics.integration_parameters.max_ccd_substeps = 0;

        let options = UrdfLoaderOptions {
            create_colliders_from_collision_shapes: cfg.arm_collisions,
            create_colliders_from_visual_shapes: false,
            apply_imported_mass_props: true,
            enable_joint_collisions: false,
            make_roots_fixed: true,
            squeeze_empty_fixed_links: false,
            rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
            ..Default::default()
        };
        let urdf = UrdfRobot::from_robot(&model.robot, options, &model.urdf_dir);
        let urdf_index: Vec<usize> = urdf.links.iter().map(|l| l.urdf_link_index).collect();
        // Kinematic drive also uses dynamic joints, whose coordinates are
        // overwritten after every step: rapier 0.36's solver panics on a
        // multibody whose joints are all kinematic (empty LU solve).
        let flags = UrdfMultibodyOptions::DISABLE_SELF_CONTACTS;
        let handles = urdf.insert_using_multibody_joints(
            &mut physics.bodies,
            &mut physics.colliders,
            &mut physics.multibody_joints,
            flags,
        );
        let mut link_bodies = vec![RigidBodyHandle::invalid(); model.robot.links.len()];
        for (h, &i) in handles.links.iter().zip(&urdf_index) {
            link_bodies[i] = h.body;
        }
        let mb_link_of = |name: &str| -> Option<(MultibodyIndex, usize)> {
            let li = model.robot.links.iter().position(|l| l.name == name)?;
            let id = physics.multibody_joints.rigid_body_link(link_bodies[li])?;
            Some((id.multibody, id.id))
        };
        let cam_name = model.robot.links[model.camera_link].name.clone();
        let (multibody, camera_mb_link) = mb_link_of(&cam_name)
            .ok_or_else(|| internal("the camera link is not part of the multibody"))?;

        // The multibody learns that its root is fixed (and drops the free
        // root's six coordinates) on its first forward kinematics.
        physics
            .multibody_joints
            .get_multibody_mut(multibody)
            .ok_or_else(|| internal("multibody"))?
            .forward_kinematics(&physics.bodies, true);
        let mb_link_of = |name: &str| -> Option<(MultibodyIndex, usize)> {
            let li = model.robot.links.iter().position(|l| l.name == name)?;
            let id = physics.multibody_joints.rigid_body_link(link_bodies[li])?;
            Some((id.multibody, id.id))
        };
        let mut act = Vec::with_capacity(6);
        for k in 0..6 {
            let cj = model.chain.actuated_joint(k);
            let child = model
                .robot
                .joints
                .iter()
                .find(|j| j.name == cj.name)
                .map(|j| j.child.link.clone())
                .ok_or_else(|| internal("actuated joint vanished"))?;
            let (mb, link) =
                mb_link_of(&child).ok_or_else(|| internal("actuated link not in the multibody"))?;
            if mb != multibody {
                return Err(internal(
                    "the camera and an actuated joint are in different multibodies",
                ));
            }
            let mbody = physics
                .multibody_joints
                .get_multibody(mb)
                .ok_or_else(|| internal("multibody"))?;
            let l = mbody.link(link).ok_or_else(|| internal("multibody link"))?;
            if l.joint().ndofs() != 1 {
                return Err(internal(
                    "an actuated joint does not have exactly one degree of freedom",
                ));
            }
            let (coord, axis) = if cj.kind == JointKind::Prismatic {
                (0, JointAxis::LinX)
            } else {
                (3, JointAxis::AngX)
            };
            act.push(Actuator {
                link,
                dof: l.assembly_id(),
                coord,
                axis,
            });
        }
        let act: [Actuator; 6] = act.try_into().map_err(|_| internal("actuators"))?;

        // The floor: the top face of a large fixed slab at z = 0.
        let floor = physics
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.5)));
        let floor_collider = ColliderBuilder::cuboid(50.0, 50.0, 0.5)
            .friction(cfg.floor_friction as Real)
            .build();
        physics
            .colliders
            .insert_with_parent(floor_collider, floor, &mut physics.bodies);

        let limits = model.chain.limits();
        let vmax = [0, 1, 2, 3, 4, 5].map(|k| model.chain.actuated_joint(k).velocity);
        let mut world = Self {
            physics,
            drive: cfg.drive,
            kp: cfg.motor_kp,
            kd: cfg.motor_kd,
            physics_dt: cfg.physics_dt,
            pinv_damping: cfg.pinv_damping,
            pinv_threshold: cfg.pinv_threshold,
            link_bodies,
            multibody,
            camera_mb_link,
            act,
            limits,
            vmax,
            q: cfg.q_start,
            time: 0.0,
            props: Props::default(),
            model,
        };
        world.impose_q();
        if world.drive == Drive::Motor {
            let efforts = [0, 1, 2, 3, 4, 5].map(|k| world.model.chain.actuated_joint(k).effort);
            let mb = world.multibody_mut();
            for (a, effort) in act.iter().zip(efforts) {
                if let Some(l) = mb.link_mut(a.link) {
                    if effort > 0.0 {
                        l.joint.data.set_motor_max_force(a.axis, effort as Real);
                    }
                }
            }
            world.set_motors(&[0.0; 6]);
            let n = (cfg.settle_time / cfg.physics_dt).round() as usize;
            for _ in 0..n {
                world.physics.step();
            }
        }
        world.time = 0.0;
        Ok(world)
    }

    fn multibody(&self) -> &Multibody {
        self.physics
            .multibody_joints
            .get_multibody(self.multibody)
            .expect("the robot multibody exists")
    }

    fn multibody_mut(&mut self) -> &mut Multibody {
        self.physics
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .expect("the robot multibody exists")
    }

    /// Sets the multibody's joint coordinates to `self.q` and updates the links.
    fn impose_q(&mut self) {
        let (q, act) = (self.q, self.act);
        let mb = self
            .physics
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .expect("multibody");
        for (a, qk) in act.iter().zip(q) {
            if let Some(l) = mb.link_mut(a.link) {
                let cur = l.joint.coords()[a.coord];
                l.joint.apply_displacement(&[qk as Real - cur]);
            }
        }
        mb.forward_kinematics(&self.physics.bodies, false);
        mb.update_rigid_bodies(&mut self.physics.bodies, true);
    }

    /// Motor targets: position `self.q` (the reference), velocity `qdot`.
    fn set_motors(&mut self, qdot: &[f64; 6]) {
        let (q, act, kp, kd) = (self.q, self.act, self.kp as Real, self.kd as Real);
        let mb = self.multibody_mut();
        for k in 0..6 {
            if let Some(l) = mb.link_mut(act[k].link) {
                l.joint
                    .data
                    .set_motor(act[k].axis, q[k] as Real, qdot[k] as Real, kp, kd);
            }
        }
    }

    /// Puts the arm at joint positions `q` at rest (velocities zero, motor
    /// references and targets at `q`). Errors if `q` is outside the limits.
    pub fn set_joint_positions(&mut self, q: [f64; 6]) -> Result<(), RobotError> {
        self.model.check_within_limits(&q)?;
        self.q = q;
        self.multibody_mut().generalized_velocity_mut().fill(0.0);
        self.impose_q();
        if self.drive == Drive::Motor {
            self.set_motors(&[0.0; 6]);
        }
        Ok(())
    }

    /// The loaded model (URDF, chain, visuals).
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The drive in use.
    pub fn drive(&self) -> Drive {
        self.drive
    }

    /// Simulated time since the start (after settling), seconds.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Names of the six actuated joints, root first.
    pub fn joint_names(&self) -> [String; 6] {
        self.model.chain.actuated_names()
    }

    /// Joint limits `(lower, upper)` of the six actuated joints.
    pub fn joint_limits(&self) -> [(f64, f64); 6] {
        self.limits
    }

    /// Joint positions (m, rad): the exact state in kinematic drive, the
    /// physics' joint coordinates in motor drive.
    pub fn joint_positions(&self) -> [f64; 6] {
        if self.drive == Drive::Kinematic {
            return self.q;
        }
        let mb = self.multibody();
        self.act.map(|a| {
            mb.link(a.link)
                .map_or(0.0, |l| l.joint().coords()[a.coord] as f64)
        })
    }

    /// Joint velocities (m/s, rad/s) from the physics.
    pub fn joint_velocities(&self) -> [f64; 6] {
        let v = self.multibody().generalized_velocity();
        self.act
            .map(|a| v.get(a.dof).copied().unwrap_or(0.0) as f64)
    }

    /// `world_from_camera` of the camera link (the optical frame), f64 forward
    /// kinematics of [`Self::joint_positions`] through the URDF chain.
    pub fn camera_pose(&self) -> Pose {
        self.model.chain.forward(&self.joint_positions())
    }

    /// The camera link's pose as rapier has it (f32 rigid-body pose).
    pub fn camera_pose_physics(&self) -> Pose {
        to_pose(self.physics.bodies[self.link_bodies[self.model.camera_link]].position())
    }

    /// Independent forward kinematics of the camera at `q` from the URDF
    /// joint chain (origins, axes), without rapier.
    pub fn forward_kinematics_camera(&self, q: &[f64; 6]) -> Pose {
        self.model.chain.forward(q)
    }

    /// The camera Jacobian from the rapier multibody (body Jacobian of the
    /// camera link, moved from its centre of mass to its origin): maps joint
    /// velocities (chain order) to `[v; ω]` with `v` the linear velocity of the
    /// camera origin in the **world** frame and `ω` the angular velocity in
    /// the **camera** frame — the layout of [`CameraTwist`].
    pub fn camera_jacobian(&self) -> Matrix6<f64> {
        let mb = self.multibody();
        let jac = mb.body_jacobian(self.camera_mb_link);
        let link_pose = self.camera_pose_physics();
        let body = &self.physics.bodies[self.link_bodies[self.model.camera_link]];
        let com_local = body.local_center_of_mass();
        let com = link_pose.transform_point(DVec3::new(
            com_local.x as f64,
            com_local.y as f64,
            com_local.z as f64,
        ));
        // v_origin = v_com + ω × (origin − com) = v_com − (origin − com) × ω.
        let r = link_pose.translation - com;
        let rinv = link_pose.rotation.inverse();
        let mut out = Matrix6::zeros();
        for (k, a) in self.act.iter().enumerate() {
            if a.dof >= jac.ncols() {
                continue;
            }
            let v = DVec3::new(
                jac[(0, a.dof)] as f64,
                jac[(1, a.dof)] as f64,
                jac[(2, a.dof)] as f64,
            );
            let w = DVec3::new(
                jac[(3, a.dof)] as f64,
                jac[(4, a.dof)] as f64,
                jac[(5, a.dof)] as f64,
            );
            let v = v + w.cross(r);
            let wc = rinv * w;
            for i in 0..3 {
                out[(i, k)] = v[i];
                out[(i + 3, k)] = wc[i];
            }
        }
        out
    }

    /// Joint velocities that produce `twist` now: damped least-squares inverse
    /// of [`Self::camera_jacobian`]. Returns them and the smallest singular value.
    pub fn joint_velocities_for(&self, twist: &CameraTwist) -> ([f64; 6], f64) {
        let x = twist_vector(twist);
        let (qd, smin) = damped_inverse(
            &self.camera_jacobian(),
            &x,
            self.pinv_damping,
            self.pinv_threshold,
        );
        ([qd[0], qd[1], qd[2], qd[3], qd[4], qd[5]], smin)
    }

    /// Applies `twist` for `duration` seconds in physics sub-steps of at most
    /// `physics_dt` (the Jacobian is evaluated once, at the start: the joint
    /// velocities are held over the step, as a controller holds its command
    /// over a control period).
    pub fn step(&mut self, twist: CameraTwist, duration: f64) -> Result<StepReport, RobotError> {
        let x = twist_vector(&twist);
        if !x.iter().all(|v| v.is_finite()) {
            return Err(RobotError::BadCommand(format!(
                "non-finite camera twist {twist:?}"
            )));
        }
        if !(duration.is_finite() && duration > 0.0 && duration <= 60.0) {
            return Err(RobotError::BadCommand(format!(
                "step duration must be in (0, 60] s (got {duration})"
            )));
        }
        let n = ((duration / self.physics_dt) - 1e-9).ceil().max(1.0) as usize;
        let h = duration / n as f64;
        self.physics.integration_parameters.dt = h as Real;

        let (qd, smin) = damped_inverse(
            &self.camera_jacobian(),
            &x,
            self.pinv_damping,
            self.pinv_threshold,
        );
        let scale = limit_scale(&self.q, &qd, duration, &self.limits, &self.vmax);
        let qdot = [0, 1, 2, 3, 4, 5].map(|i| qd[i] * scale.scale);
        let v_cmd = DVec3::from_array(twist.linear_world);
        let w_cmd = DVec3::from_array(twist.angular_camera);

        let start = self.camera_pose();
        let mut prev = start;
        let mut report = StepReport {
            substeps: n,
            limit_scale: scale.scale,
            limit_reached: scale.position_limited,
            velocity_limited: scale.velocity_limited,
            sigma_min: smin,
            min_camera_height: start.translation.z,
            ..Default::default()
        };
        for _ in 0..n {
            self.substep(&qdot, h);
            let pose = self.camera_pose();
            let (v, w) = achieved_twist(&prev, &pose, h);
            report.max_linear_error = report.max_linear_error.max((v - v_cmd).length());
            report.max_angular_error = report.max_angular_error.max((w - w_cmd).length());
            report.min_camera_height = report.min_camera_height.min(pose.translation.z);
            prev = pose;
        }
        let (v, w) = achieved_twist(&start, &prev, duration);
        report.mean_linear_error = (v - v_cmd).length();
        report.mean_angular_error = (w - w_cmd).length();
        self.physics.integration_parameters.dt = self.physics_dt as Real;
        Ok(report)
    }

    /// One physics sub-step of length `h` with joint velocities `qdot`.
    fn substep(&mut self, qdot: &[f64; 6], h: f64) {
        for (q, v) in self.q.iter_mut().zip(qdot) {
            *q += v * h;
        }
        match self.drive {
            Drive::Kinematic => {
                let act = self.act;
                let mut vel = self.multibody_mut().generalized_velocity_mut();
                for (a, v) in act.iter().zip(qdot) {
                    vel[a.dof] = *v as Real;
                }
                self.props.before_step(&mut self.physics);
                self.physics.step();
                self.impose_q();
                let mut vel = self.multibody_mut().generalized_velocity_mut();
                for (a, v) in act.iter().zip(qdot) {
                    vel[a.dof] = *v as Real;
                }
            }
            Drive::Motor => {
                self.set_motors(qdot);
                self.props.before_step(&mut self.physics);
                self.physics.step();
            }
        }
        self.time += h;
    }

    /// Problems found while loading the robot that did not stop it (a
    /// visual mesh that cannot be found), one sentence each naming the link
    /// and the file; for the user to see (`run`, `validate`, `render`).
    pub fn warnings(&self) -> &[String] {
        &self.model.warnings
    }

    /// Visual geometry of every URDF link (order of `model().robot.links`),
    /// stable over the run: log it once.
    pub fn link_visuals(&self) -> &[LinkVisuals] {
        &self.model.visuals
    }

    /// `world_from_link` of URDF link `index` (order of [`Self::link_visuals`]).
    pub fn link_pose(&self, index: usize) -> Option<Pose> {
        let h = *self.link_bodies.get(index)?;
        self.physics.bodies.get(h).map(|b| to_pose(b.position()))
    }

    /// The poses of all links, in the order of [`Self::link_visuals`], into
    /// `out` (cleared first; no allocation once `out` has the capacity).
    pub fn link_poses_into(&self, out: &mut Vec<Pose>) {
        out.clear();
        for &h in &self.link_bodies {
            out.push(
                self.physics
                    .bodies
                    .get(h)
                    .map_or(Pose::IDENTITY, |b| to_pose(b.position())),
            );
        }
    }
}

fn twist_vector(t: &CameraTwist) -> Vector6<f64> {
    let (v, w) = (t.linear_world, t.angular_camera);
    Vector6::new(v[0], v[1], v[2], w[0], w[1], w[2])
}

/// The constant twist that carries `a` to `b` in time `dt`: world-frame
/// linear velocity of the origin and camera-frame angular velocity
/// `log(Raᵀ Rb) / dt`.
pub fn achieved_twist(a: &Pose, b: &Pose, dt: f64) -> (DVec3, DVec3) {
    let v = (b.translation - a.translation) / dt;
    let w = rotation_log(a.rotation.inverse() * b.rotation) / dt;
    (v, w)
}

#[cfg(test)]
#[path = "world_tests.rs"]
mod tests;
