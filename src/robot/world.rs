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
//! Any serial arm: N ≥ 6 actuated joints on the chain root → camera link
//! (for N > 6 the redundancy is resolved by the damped pseudo-inverse plus
//! a joint-limit gradient projected on the task's null space), the joints
//! off the chain held still, the root placed at the base pose and the
//! optical frame at the camera mount ([`super::Chain`]).
//!
//! Precision: rapier computes in f32. The camera pose reported here is the
//! f64 forward kinematics of the physics' joint coordinates through the URDF
//! chain ([`super::chain`]); it agrees with rapier's own link pose within
//! 1e-5 (tested), and in kinematic drive it is exact.

use super::chain::{pose_mul_exact, rotation_log, JointKind};
use super::config::{Drive, RobotConfig};
use super::dls::{limit_avoidance, limit_scale, near_limits, DampedInverse};
use super::error::RobotError;
use super::model::RobotModel;
use super::props::Props;
use super::visuals::LinkVisuals;
use crate::camera::Pose;
use glam::{DQuat, DVec3};
use nalgebra::{DVector, Matrix6xX, Vector6};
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
    /// `|log(R₀ᵀR₁)/duration − ω_commanded|` over the whole step (rad/s;
    /// without its z component when the free roll is allowed, see
    /// `[robot] free_roll`).
    pub mean_angular_error: f64,
    /// Smallest factor applied to the joint velocities over the step to
    /// respect the limits (1 = none).
    pub limit_scale: f64,
    /// The actuated joint (0..N) whose position limit is reached in this step.
    pub limit_reached: Option<usize>,
    /// The actuated joint whose velocity limit slowed the motion.
    pub velocity_limited: Option<usize>,
    /// Smallest singular value of the camera Jacobian over the step's sub-steps.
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

/// Per-step buffers of [`RobotWorld::step`], kept so that the loop does
/// not allocate.
#[derive(Debug, Clone, Default)]
struct Scratch {
    jac: Matrix6xX<f64>,
    qdot: DVector<f64>,
    z: DVector<f64>,
    tmp: DVector<f64>,
}

/// The robot, its floor and props, in a rapier world.
pub struct RobotWorld {
    pub(crate) physics: PhysicsWorld,
    model: RobotModel,
    drive: Drive,
    /// Motor position gain of every actuated joint, 1/s² (acceleration-based).
    kp: f64,
    /// Motor velocity gain of every actuated joint, 1/s.
    kd: f64,
    null_space_gain: f64,
    free_roll: bool,
    /// Whether the current steps may use the free roll (off during pairs).
    free_roll_now: bool,
    physics_dt: f64,
    pinv_damping: f64,
    pinv_threshold: f64,
    /// Rigid body carrying each URDF link (its own, or the parent's it is
    /// folded into by a fixed joint), in the order of `model.robot.links`.
    link_bodies: Vec<RigidBodyHandle>,
    /// `body_from_link` of each URDF link (identity unless folded).
    link_offsets: Vec<Pose>,
    multibody: MultibodyIndex,
    camera_mb_link: usize,
    act: Vec<Actuator>,
    limits: Vec<(f64, f64)>,
    vmax: Vec<f64>,
    /// Kinematic drive: the exact joint state. Motor drive: the reference.
    q: Vec<f64>,
    /// Armature of each actuated joint (kg·m² or kg), chain order.
    armature: Vec<f64>,
    time: f64,
    scratch: Scratch,
    pub(crate) props: Props,
}

/// A deep copy of the whole simulation state (bodies, colliders, joints,
/// islands, broad and narrow phase with their contact caches, the drive's
/// reference and clock), with fresh physics and collision pipelines, which
/// hold only per-step workspaces. A run started from a copy of a world
/// gives the numbers of a run started from the world itself: this is how
/// a sweep worker reuses a built experiment.
impl Clone for RobotWorld {
    fn clone(&self) -> Self {
        let p = &self.physics;
        let physics = PhysicsWorld {
            gravity: p.gravity,
            integration_parameters: p.integration_parameters,
            physics_pipeline: Default::default(),
            collision_pipeline: Default::default(),
            islands: p.islands.clone(),
            broad_phase: p.broad_phase.clone(),
            narrow_phase: p.narrow_phase.clone(),
            bodies: p.bodies.clone(),
            colliders: p.colliders.clone(),
            impulse_joints: p.impulse_joints.clone(),
            multibody_joints: p.multibody_joints.clone(),
            soft_bodies: p.soft_bodies.clone(),
            ccd_solver: p.ccd_solver.clone(),
        };
        Self {
            physics,
            model: self.model.clone(),
            drive: self.drive,
            kp: self.kp,
            kd: self.kd,
            null_space_gain: self.null_space_gain,
            free_roll: self.free_roll,
            free_roll_now: self.free_roll_now,
            physics_dt: self.physics_dt,
            pinv_damping: self.pinv_damping,
            pinv_threshold: self.pinv_threshold,
            link_bodies: self.link_bodies.clone(),
            link_offsets: self.link_offsets.clone(),
            multibody: self.multibody,
            camera_mb_link: self.camera_mb_link,
            act: self.act.clone(),
            limits: self.limits.clone(),
            vmax: self.vmax.clone(),
            q: self.q.clone(),
            armature: self.armature.clone(),
            time: self.time,
            scratch: self.scratch.clone(),
            props: self.props.clone(),
        }
    }
}

/// Fraction of its half-range from the middle beyond which a joint counts
/// as near its limit.
const LIMIT_ZONE: f64 = 0.8;

/// The motor position gain of a Cartesian arm, 1/s² (a 180 rad/s natural
/// frequency).
pub const CARTESIAN_KP: f64 = 32400.0;

/// The motor position gain of an articulated arm, 1/s² (360 rad/s).
pub const ARTICULATED_KP: f64 = 130000.0;

/// The default armature ratio of an arm ([`super::inertia::armature`]):
/// [`super::inertia::ARTICULATED_ARMATURE_RATIO`] for an articulated arm,
/// 0 for a Cartesian one (its joints barely couple: see
/// [`default_motor_gains`]).
pub fn default_armature_ratio(chain: &super::Chain) -> f64 {
    if is_cartesian(chain) {
        0.0
    } else {
        super::inertia::ARTICULATED_ARMATURE_RATIO
    }
}

/// The default motor gain and solver iterations of an arm, from its
/// structure: Cartesian (at least three prismatic joints on the chain carry
/// the translation; the joints barely couple) gets [`CARTESIAN_KP`] and one
/// solver iteration, articulated (revolute joints carry it, and every
/// joint's inertia couples into the others') gets [`ARTICULATED_KP`] and
/// two. Measured on the AFMA6, Panda and iiwa (docs/PERFORMANCE.md): with
/// the Cartesian setting an articulated arm leaks up to 0.04 rad/s of
/// rotation into a pure translation; with its own, below 0.004.
pub fn default_motor_gains(chain: &super::Chain) -> (f64, usize) {
    if is_cartesian(chain) {
        (CARTESIAN_KP, 1)
    } else {
        (ARTICULATED_KP, 2)
    }
}

/// Whether at least three prismatic joints on the chain carry the
/// translation (the AFMA6 gantry): the joints barely couple.
pub fn is_cartesian(chain: &super::Chain) -> bool {
    (0..chain.dof())
        .filter(|&k| chain.actuated_joint(k).kind == JointKind::Prismatic)
        .count()
        >= 3
}

fn to_rapier_pose(p: &Pose) -> rapier3d::math::Pose {
    let (t, r) = (p.translation, p.rotation);
    rapier3d::math::Pose::from_parts(
        Vector::new(t.x as Real, t.y as Real, t.z as Real),
        rapier3d::math::Rotation::from_xyzw(r.x as Real, r.y as Real, r.z as Real, r.w as Real)
            .normalize(),
    )
}

fn to_pose(p: &rapier3d::math::Pose) -> Pose {
    let (t, r) = (p.translation, p.rotation);
    Pose {
        rotation: DQuat::from_xyzw(r.x as f64, r.y as f64, r.z as f64, r.w as f64).normalize(),
        translation: DVec3::new(t.x as f64, t.y as f64, t.z as f64),
    }
}

impl RobotWorld {
    /// Loads the robot of `cfg` (URDF paths relative to `base_dir`), stands
    /// its root at the base pose, puts it at `cfg.q_start` above a floor at
    /// `z = 0` and, in motor drive, lets it settle for `cfg.settle_time`
    /// under gravity (the clock restarts at 0).
    pub fn new(cfg: &RobotConfig, base_dir: &Path) -> Result<Self, RobotError> {
        cfg.validate()?;
        let model = RobotModel::load(cfg, base_dir)?;
        let q_start = model.start_for(cfg)?;
        Self::from_parts(cfg, model, q_start)
    }

    /// As [`Self::new`] with an already loaded model (placed here by `cfg`,
    /// see [`RobotModel::place`]; the start solved by
    /// [`RobotModel::start_for`]).
    pub fn from_model(cfg: &RobotConfig, mut model: RobotModel) -> Result<Self, RobotError> {
        cfg.validate()?;
        model.place(cfg)?;
        let q_start = model.start_for(cfg)?;
        Self::from_parts(cfg, model, q_start)
    }

    /// The world of a model that validation has loaded, placed and solved
    /// the start of (`q_start`, chain order): no file is read and nothing
    /// is checked again (the scenario's validation returned both).
    pub fn from_parts(
        cfg: &RobotConfig,
        model: RobotModel,
        q_start: Vec<f64>,
    ) -> Result<Self, RobotError> {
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
        let (default_kp, default_iterations) = default_motor_gains(&model.chain);
        physics.integration_parameters.num_solver_iterations =
            cfg.solver_iterations.unwrap_or(default_iterations);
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
            shift: to_rapier_pose(&model.chain.base),
            ..Default::default()
        };
        // Joints off the chain are held: they enter rapier as fixed joints
        // at their held positions (no degree of freedom, no motor); then
        // every fixed joint is folded into its parent link, so that the
        // multibody carries one link per degree of freedom.
        let (robot, hosts) = model.physics_robot();
        let urdf = UrdfRobot::from_robot(&robot, options, &model.urdf_dir);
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
        // The physics' links are a subset of the URDF's: map each URDF link
        // to the body of the link that carries it, and the fixed offset.
        let mut host_bodies = vec![RigidBodyHandle::invalid(); model.robot.links.len()];
        for (h, &i) in handles.links.iter().zip(&urdf_index) {
            if let Some(orig) = model
                .robot
                .links
                .iter()
                .position(|l| l.name == robot.links[i].name)
            {
                host_bodies[orig] = h.body;
            }
        }
        let link_bodies: Vec<RigidBodyHandle> =
            hosts.iter().map(|&(h, _)| host_bodies[h]).collect();
        let link_offsets: Vec<Pose> = hosts.iter().map(|&(_, off)| off).collect();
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
        let actuator = |child: &str, kind: JointKind| -> Result<Actuator, RobotError> {
            let (mb, link) =
                mb_link_of(child).ok_or_else(|| internal("actuated link not in the multibody"))?;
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
            let (coord, axis) = if kind == JointKind::Prismatic {
                (0, JointAxis::LinX)
            } else {
                (3, JointAxis::AngX)
            };
            Ok(Actuator {
                link,
                dof: l.assembly_id(),
                coord,
                axis,
            })
        };
        let mut act = Vec::with_capacity(model.chain.dof());
        for k in 0..model.chain.dof() {
            let cj = model.chain.actuated_joint(k);
            let child = model
                .robot
                .joints
                .iter()
                .find(|j| j.name == cj.name)
                .map(|j| j.child.link.clone())
                .ok_or_else(|| internal("actuated joint vanished"))?;
            act.push(actuator(&child, cj.kind)?);
        }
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
        let n = model.chain.dof();
        let vmax = (0..n)
            .map(|k| model.chain.actuated_joint(k).velocity)
            .collect();
        let mut world = Self {
            physics,
            drive: cfg.drive,
            kp: cfg.motor_kp.unwrap_or(default_kp),
            kd: cfg
                .motor_kd
                .unwrap_or(2.0 * cfg.motor_kp.unwrap_or(default_kp).sqrt()),
            null_space_gain: cfg.null_space_gain,
            free_roll: cfg.free_roll,
            free_roll_now: true,
            physics_dt: cfg.physics_dt,
            pinv_damping: cfg.pinv_damping,
            pinv_threshold: cfg.pinv_threshold,
            link_bodies,
            link_offsets,
            multibody,
            camera_mb_link,
            act,
            limits,
            vmax,
            q: q_start,
            armature: vec![0.0; n],
            time: 0.0,
            scratch: Scratch {
                jac: Matrix6xX::zeros(n),
                qdot: DVector::zeros(n),
                z: DVector::zeros(n),
                tmp: DVector::zeros(n),
            },
            props: Props::default(),
            model,
        };
        world.impose_q();
        // Armature from the joint-space mass matrix at the start pose
        // (`[robot] armature_ratio`, default by structure).
        let ratio = cfg
            .armature_ratio
            .unwrap_or(default_armature_ratio(&world.model.chain));
        if ratio > 0.0 {
            let m = super::inertia::mass_matrix(&world.model, &robot, &world.q);
            let a = super::inertia::armature(&m, ratio);
            let act = world.act.clone();
            let mb = Self::multibody_in(&mut world.physics.multibody_joints, world.multibody);
            let mut arm = mb.armature().clone();
            for (k, ak) in act.iter().zip(&a) {
                arm[k.dof] = *ak as Real;
            }
            mb.armature_mut().copy_from(&arm);
            world.armature = a;
        }
        if world.drive == Drive::Motor {
            let efforts: Vec<f64> = (0..n)
                .map(|k| world.model.chain.actuated_joint(k).effort)
                .collect();
            let act = world.act.clone();
            let mb = world.multibody_mut();
            for (a, effort) in act.iter().zip(efforts) {
                if let Some(l) = mb.link_mut(a.link) {
                    if effort > 0.0 {
                        l.joint.data.set_motor_max_force(a.axis, effort as Real);
                    }
                }
            }
            world.set_motors_zero();
            let n = (cfg.settle_time / cfg.physics_dt).round() as usize;
            for _ in 0..n {
                world.physics.step();
            }
        }
        world.time = 0.0;
        Ok(world)
    }

    /// The robot's multibody in `joints` (a function of the field, so that
    /// callers can borrow the other fields beside it).
    fn multibody_in(joints: &mut MultibodyJointSet, index: MultibodyIndex) -> &mut Multibody {
        joints
            .get_multibody_mut(index)
            .expect("the robot multibody exists")
    }

    fn multibody(&self) -> &Multibody {
        self.physics
            .multibody_joints
            .get_multibody(self.multibody)
            .expect("the robot multibody exists")
    }

    fn multibody_mut(&mut self) -> &mut Multibody {
        Self::multibody_in(&mut self.physics.multibody_joints, self.multibody)
    }

    /// Sets the multibody's joint coordinates to `self.q` and updates the links.
    fn impose_q(&mut self) {
        let mb = Self::multibody_in(&mut self.physics.multibody_joints, self.multibody);
        for (a, &qk) in self.act.iter().zip(&self.q) {
            if let Some(l) = mb.link_mut(a.link) {
                let cur = l.joint.coords()[a.coord];
                l.joint.apply_displacement(&[qk as Real - cur]);
            }
        }
        mb.forward_kinematics(&self.physics.bodies, false);
        mb.update_rigid_bodies(&mut self.physics.bodies, true);
    }

    /// Motor targets: position `self.q` (the reference), velocity `qdot`.
    fn set_motors(&mut self, qdot: &DVector<f64>) {
        let mb = Self::multibody_in(&mut self.physics.multibody_joints, self.multibody);
        for (k, a) in self.act.iter().enumerate() {
            if let Some(l) = mb.link_mut(a.link) {
                l.joint.data.set_motor(
                    a.axis,
                    self.q[k] as Real,
                    qdot[k] as Real,
                    self.kp as Real,
                    self.kd as Real,
                );
            }
        }
    }

    /// Motor targets at `self.q`, at rest.
    fn set_motors_zero(&mut self) {
        let mut zero = std::mem::take(&mut self.scratch.qdot);
        zero.fill(0.0);
        self.set_motors(&zero);
        self.scratch.qdot = zero;
    }

    /// Puts the arm at joint positions `q` (N entries) at rest (velocities
    /// zero, motor references and targets at `q`). Errors if `q` has the
    /// wrong length or is outside the limits.
    pub fn set_joint_positions(&mut self, q: &[f64]) -> Result<(), RobotError> {
        self.model.check_within_limits(q)?;
        self.q.copy_from_slice(q);
        self.multibody_mut().generalized_velocity_mut().fill(0.0);
        self.impose_q();
        if self.drive == Drive::Motor {
            self.set_motors_zero();
        }
        Ok(())
    }

    /// Allows or forbids, for the next steps, the free rotation about the
    /// optical axis of `[robot] free_roll` (the robot world forbids it
    /// while it takes an image pair).
    pub fn allow_free_roll(&mut self, allow: bool) {
        self.free_roll_now = allow;
    }

    /// Number of actuated joints on the camera chain.
    pub fn dof(&self) -> usize {
        self.act.len()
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

    /// Names of the actuated joints, root first.
    pub fn joint_names(&self) -> Vec<String> {
        self.model.chain.actuated_names()
    }

    /// Armature of each actuated joint (kg·m² revolute, kg prismatic),
    /// chain order: `[robot] armature_ratio` × the joint's own inertia at
    /// the start pose (zero on a Cartesian arm by default).
    pub fn armature(&self) -> &[f64] {
        &self.armature
    }

    /// Joint limits `(lower, upper)` of the actuated joints.
    pub fn joint_limits(&self) -> &[(f64, f64)] {
        &self.limits
    }

    /// Position of actuated joint `k`: the exact state in kinematic drive,
    /// the physics' joint coordinate in motor drive.
    fn joint_position(&self, k: usize) -> f64 {
        if self.drive == Drive::Kinematic {
            return self.q[k];
        }
        let a = self.act[k];
        self.multibody()
            .link(a.link)
            .map_or(0.0, |l| l.joint().coords()[a.coord] as f64)
    }

    /// Joint positions (m, rad), chain order: the exact state in kinematic
    /// drive, the physics' joint coordinates in motor drive.
    pub fn joint_positions(&self) -> Vec<f64> {
        (0..self.dof()).map(|k| self.joint_position(k)).collect()
    }

    /// Joint velocities (m/s, rad/s) from the physics.
    pub fn joint_velocities(&self) -> Vec<f64> {
        let v = self.multibody().generalized_velocity();
        self.act
            .iter()
            .map(|a| v.get(a.dof).copied().unwrap_or(0.0) as f64)
            .collect()
    }

    /// The held joints (off the chain) and their positions: fixed in the
    /// physics at these values.
    pub fn held_positions(&self) -> Vec<(String, f64)> {
        self.model
            .held
            .iter()
            .map(|h| (h.name.clone(), h.value))
            .collect()
    }

    /// `world_from_optical`: the optical frame (camera link · mount), f64
    /// forward kinematics of the joint positions through the URDF chain.
    pub fn camera_pose(&self) -> Pose {
        self.model.chain.forward_with(|k| self.joint_position(k))
    }

    /// The optical frame as rapier has the camera link (f32 rigid-body
    /// pose, times the mount).
    pub fn camera_pose_physics(&self) -> Pose {
        self.model
            .chain
            .mounted(&self.physics_link_pose(self.model.camera_link))
    }

    /// Independent forward kinematics of the optical frame at `q` from the
    /// URDF joint chain (origins, axes, base, mount), without rapier.
    pub fn forward_kinematics_camera(&self, q: &[f64]) -> Pose {
        self.model.chain.forward(q)
    }

    /// The camera Jacobian from the rapier multibody (body Jacobian of the
    /// camera link, moved from its centre of mass to its origin): maps joint
    /// velocities (chain order) to `[v; ω]` with `v` the linear velocity of the
    /// camera origin in the **world** frame and `ω` the angular velocity in
    /// the **camera** frame — the layout of [`CameraTwist`].
    pub fn camera_jacobian(&self) -> Matrix6xX<f64> {
        let mut out = Matrix6xX::zeros(self.dof());
        self.camera_jacobian_into(&mut out);
        out
    }

    /// As [`Self::camera_jacobian`] into `out` (6 × N; no allocation when it
    /// has that shape).
    pub fn camera_jacobian_into(&self, out: &mut Matrix6xX<f64>) {
        if out.ncols() != self.dof() {
            *out = Matrix6xX::zeros(self.dof());
        }
        out.fill(0.0);
        let mb = self.multibody();
        let jac = mb.body_jacobian(self.camera_mb_link);
        let body = &self.physics.bodies[self.link_bodies[self.model.camera_link]];
        let body_pose = to_pose(body.position());
        let optical = self
            .model
            .chain
            .mounted(&self.physics_link_pose(self.model.camera_link));
        let com_local = body.local_center_of_mass();
        let com = body_pose.transform_point(DVec3::new(
            com_local.x as f64,
            com_local.y as f64,
            com_local.z as f64,
        ));
        // v_optical = v_com + ω × (p_optical − com).
        let r = optical.translation - com;
        let rinv = optical.rotation.inverse();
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
    }

    /// Joint velocities that produce `twist` now: damped least-squares
    /// inverse of [`Self::camera_jacobian`], plus for N > 6 the joint-limit
    /// gradient projected on its null space. Returns them and the smallest
    /// singular value.
    pub fn joint_velocities_for(&self, twist: &CameraTwist) -> (Vec<f64>, f64) {
        let mut s = self.scratch.clone();
        let smin = self.resolve(&twist_vector(twist), &mut s);
        (s.qdot.as_slice().to_vec(), smin)
    }

    /// Whether the task may leave ω_z free for the twist `x` now (`[robot]
    /// free_roll`, outside image pairs, no commanded rotation about z).
    fn roll_free(&self, x: &Vector6<f64>) -> bool {
        self.free_roll && self.free_roll_now && x[5] == 0.0
    }

    /// `s.qdot = J⁺ x (+ (I − J⁺J) z for N > 6)`, at the current state.
    fn resolve(&self, x: &Vector6<f64>, s: &mut Scratch) -> f64 {
        self.camera_jacobian_into(&mut s.jac);
        let inv = DampedInverse::new(&s.jac, self.pinv_damping, self.pinv_threshold);
        let sigma = inv.sigma_min();
        if self.dof() > 6 && self.null_space_gain > 0.0 {
            inv.apply(&s.jac, x, &mut s.qdot);
            limit_avoidance(&self.q, &self.limits, 0.0, self.null_space_gain, &mut s.z);
            inv.add_null_space(&s.jac, &s.z, &mut s.qdot, &mut s.tmp);
            return sigma;
        }
        if self.roll_free(x)
            && (sigma < self.pinv_threshold || near_limits(&self.q, &self.limits, LIMIT_ZONE))
        {
            // Rotation about the optical axis is free (the laws command A,
            // B only): drop the ω_z row, and use the freedom it leaves to
            // keep the joints off their limits.
            for c in 0..s.jac.ncols() {
                s.jac[(5, c)] = 0.0;
            }
            let inv5 =
                DampedInverse::for_reduced_task(&s.jac, self.pinv_damping, self.pinv_threshold);
            inv5.apply(&s.jac, x, &mut s.qdot);
            limit_avoidance(
                &self.q,
                &self.limits,
                LIMIT_ZONE,
                self.null_space_gain,
                &mut s.z,
            );
            inv5.add_null_space(&s.jac, &s.z, &mut s.qdot, &mut s.tmp);
            return sigma;
        }
        inv.apply(&s.jac, x, &mut s.qdot);
        sigma
    }

    /// Applies `twist` for `duration` seconds in physics sub-steps of at most
    /// `physics_dt`. The twist is held over the step, as a controller holds
    /// its command over a control period; the joint velocities are re-solved
    /// from the Jacobian at every sub-step (resolved-rate control).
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

        let mut scratch = std::mem::take(&mut self.scratch);
        let v_cmd = DVec3::from_array(twist.linear_world);
        let w_cmd = DVec3::from_array(twist.angular_camera);

        // With the free roll the task leaves ω_z to the arm: it is no error.
        let roll_free = self.roll_free(&x);
        let free_z = |w: DVec3| {
            if roll_free {
                DVec3::new(w.x, w.y, 0.0)
            } else {
                w
            }
        };
        let start = self.camera_pose();
        let mut prev = start;
        let mut report = StepReport {
            substeps: n,
            limit_scale: 1.0,
            sigma_min: f64::INFINITY,
            min_camera_height: start.translation.z,
            ..Default::default()
        };
        for i in 0..n {
            // Resolved-rate control at the physics rate: the Cartesian twist
            // is held over the period and the joint velocities re-solved at
            // every sub-step from the arm's configuration (holding q̇ over a
            // whole period would leak rotation into the image pair on a
            // revolute arm, whose Jacobian changes as it moves).
            let smin = self.resolve(&x, &mut scratch);
            let remaining = duration - i as f64 * h;
            let scale = limit_scale(
                &self.q,
                scratch.qdot.as_slice(),
                remaining,
                &self.limits,
                &self.vmax,
            );
            scratch.qdot *= scale.scale;
            report.sigma_min = report.sigma_min.min(smin);
            if scale.scale < report.limit_scale {
                report.limit_scale = scale.scale;
            }
            report.limit_reached = report.limit_reached.or(scale.position_limited);
            report.velocity_limited = report.velocity_limited.or(scale.velocity_limited);
            self.substep(&scratch.qdot, h);
            let pose = self.camera_pose();
            let (v, w) = achieved_twist(&prev, &pose, h);
            report.max_linear_error = report.max_linear_error.max((v - v_cmd).length());
            report.max_angular_error = report.max_angular_error.max(free_z(w - w_cmd).length());
            report.min_camera_height = report.min_camera_height.min(pose.translation.z);
            prev = pose;
        }
        let (v, w) = achieved_twist(&start, &prev, duration);
        report.mean_linear_error = (v - v_cmd).length();
        report.mean_angular_error = free_z(w - w_cmd).length();
        self.physics.integration_parameters.dt = self.physics_dt as Real;
        self.scratch = scratch;
        Ok(report)
    }

    /// One physics sub-step of length `h` with joint velocities `qdot`.
    fn substep(&mut self, qdot: &DVector<f64>, h: f64) {
        for (q, v) in self.q.iter_mut().zip(qdot.iter()) {
            *q += v * h;
        }
        match self.drive {
            Drive::Kinematic => {
                self.set_velocities(qdot);
                self.props.before_step(&mut self.physics);
                self.physics.step();
                self.impose_q();
                self.set_velocities(qdot);
            }
            Drive::Motor => {
                self.set_motors(qdot);
                self.props.before_step(&mut self.physics);
                self.physics.step();
            }
        }
        self.time += h;
    }

    /// Sets the multibody's generalized velocities of the chain to `qdot`.
    fn set_velocities(&mut self, qdot: &DVector<f64>) {
        let mb = Self::multibody_in(&mut self.physics.multibody_joints, self.multibody);
        let mut vel = mb.generalized_velocity_mut();
        for (a, v) in self.act.iter().zip(qdot.iter()) {
            vel[a.dof] = *v as Real;
        }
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
        let body = to_pose(self.physics.bodies.get(h)?.position());
        Some(pose_mul_exact(&body, &self.link_offsets[index]))
    }

    /// `world_from_link` of URDF link `index` from its carrying body (f32).
    fn physics_link_pose(&self, index: usize) -> Pose {
        let body = to_pose(self.physics.bodies[self.link_bodies[index]].position());
        pose_mul_exact(&body, &self.link_offsets[index])
    }

    /// The poses of all links, in the order of [`Self::link_visuals`], into
    /// `out` (cleared first; no allocation once `out` has the capacity).
    pub fn link_poses_into(&self, out: &mut Vec<Pose>) {
        out.clear();
        for (&h, off) in self.link_bodies.iter().zip(&self.link_offsets) {
            out.push(self.physics.bodies.get(h).map_or(Pose::IDENTITY, |b| {
                pose_mul_exact(&to_pose(b.position()), off)
            }));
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
