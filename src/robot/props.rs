//! Things on the floor besides the robot: static boxes and cylinders (floor
//! clutter) and the box pulled by a cord (issue 5 item 5, the moving object
//! of §6.3): a dynamic cuboid resting on the floor with friction, tied by a
//! rapier rope joint to a kinematic anchor that moves at constant velocity.
//! [`RobotWorld::add_scene_props`] adds a scene's clutter and box; the
//! renderer draws the box where the physics puts it
//! ([`RobotWorld::moving_box_pose`]).

use super::error::RobotError;
use super::world::RobotWorld;
use crate::camera::Pose;
use crate::error::FieldError;
use crate::scene::{Scene, Shape};
use glam::DVec3;
use rapier3d::math::{Real, Rotation, Vector};
use rapier3d::prelude::*;

/// The pulled box's bodies.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PulledBox {
    body: RigidBodyHandle,
    anchor: RigidBodyHandle,
}

/// The props of a world.
#[derive(Debug, Clone, Default)]
pub(crate) struct Props {
    pulled: Option<PulledBox>,
}

impl Props {
    /// Called before every physics sub-step (the anchor moves by itself, as a
    /// velocity-based kinematic body; nothing to do yet).
    pub(crate) fn before_step(&mut self, _physics: &mut PhysicsWorld) {}
}

fn rapier_pose(p: &Pose) -> rapier3d::math::Pose {
    let (t, r) = (p.translation, p.rotation.normalize());
    rapier3d::math::Pose::from_parts(
        Vector::new(t.x as Real, t.y as Real, t.z as Real),
        Rotation::from_xyzw(r.x as Real, r.y as Real, r.z as Real, r.w as Real),
    )
}

fn check_positive(field: &str, v: f64) -> Result<(), RobotError> {
    crate::error::positive(field, v)?;
    Ok(())
}

fn check_friction(v: f64) -> Result<(), RobotError> {
    if !(v.is_finite() && v >= 0.0) {
        return Err(FieldError::new(
            "friction",
            format!("must be a finite number >= 0 (got {v})"),
        )
        .into());
    }
    Ok(())
}

fn check_vec(field: &str, v: [f64; 3]) -> Result<(), RobotError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(FieldError::new(field, format!("must be finite (got {v:?})")).into())
    }
}

fn check_pose(field: &str, p: &Pose) -> Result<(), RobotError> {
    if p.is_finite() && p.rotation.length() > 0.5 {
        Ok(())
    } else {
        Err(FieldError::new(field, "must be a finite pose").into())
    }
}

impl RobotWorld {
    /// Adds a fixed box (full half extents in metres, `world_from_box` pose).
    pub fn add_static_box(
        &mut self,
        half_extents: [f64; 3],
        pose: Pose,
        friction: f64,
    ) -> Result<(), RobotError> {
        for (i, h) in half_extents.iter().enumerate() {
            check_positive(&format!("half_extents[{i}]"), *h)?;
        }
        check_pose("pose", &pose)?;
        check_friction(friction)?;
        let [hx, hy, hz] = half_extents.map(|h| h as Real);
        let c = ColliderBuilder::cuboid(hx, hy, hz)
            .position(rapier_pose(&pose))
            .friction(friction as Real);
        self.physics.colliders.insert(c.build());
        Ok(())
    }

    /// Adds a fixed cylinder whose axis is the local z of `pose` (URDF
    /// convention; e.g. upright on the floor with `pose` at height
    /// `half_height` and identity rotation).
    pub fn add_static_cylinder(
        &mut self,
        radius: f64,
        half_height: f64,
        pose: Pose,
        friction: f64,
    ) -> Result<(), RobotError> {
        check_positive("radius", radius)?;
        check_positive("half_height", half_height)?;
        check_pose("pose", &pose)?;
        check_friction(friction)?;
        // rapier cylinders are along their local y: turn y onto z.
        let z_up = rapier3d::math::Pose::rotation(Vector::X * std::f32::consts::FRAC_PI_2);
        let c = ColliderBuilder::cylinder(half_height as Real, radius as Real)
            .position(rapier_pose(&pose) * z_up)
            .friction(friction as Real);
        self.physics.colliders.insert(c.build());
        Ok(())
    }

    /// Adds the box pulled by a cord: a dynamic cuboid (`half_extents`, `mass`
    /// kg, `friction` against the floor) at `start`, tied at its centre by a
    /// rope of length `cord_length` to an anchor point starting at
    /// `anchor_start` (world, m) and moving at the constant `anchor_velocity`
    /// (m/s). Put the anchor at the height of the box centre to pull
    /// horizontally. Only one pulled box per world: a second call replaces
    /// the first's role (both stay in the world).
    #[allow(clippy::too_many_arguments)]
    pub fn add_pulled_box(
        &mut self,
        half_extents: [f64; 3],
        start: Pose,
        mass: f64,
        friction: f64,
        anchor_start: [f64; 3],
        anchor_velocity: [f64; 3],
        cord_length: f64,
    ) -> Result<(), RobotError> {
        for (i, h) in half_extents.iter().enumerate() {
            check_positive(&format!("half_extents[{i}]"), *h)?;
        }
        check_pose("start", &start)?;
        check_positive("mass", mass)?;
        check_friction(friction)?;
        check_vec("anchor_start", anchor_start)?;
        check_vec("anchor_velocity", anchor_velocity)?;
        check_positive("cord_length", cord_length)?;
        let [hx, hy, hz] = half_extents.map(|h| h as Real);
        let body = self.physics.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(rapier_pose(&start))
                .can_sleep(false),
        );
        let collider = ColliderBuilder::cuboid(hx, hy, hz)
            .mass(mass as Real)
            .friction(friction as Real)
            .build();
        self.physics
            .colliders
            .insert_with_parent(collider, body, &mut self.physics.bodies);
        let [ax, ay, az] = anchor_start.map(|v| v as Real);
        let [vx, vy, vz] = anchor_velocity.map(|v| v as Real);
        let anchor = self.physics.bodies.insert(
            RigidBodyBuilder::kinematic_velocity_based()
                .translation(Vector::new(ax, ay, az))
                .linvel(Vector::new(vx, vy, vz))
                .can_sleep(false),
        );
        let rope = RopeJointBuilder::new(cord_length as Real)
            .local_anchor1(Vector::ZERO)
            .local_anchor2(Vector::ZERO)
            .build();
        self.physics.impulse_joints.insert(anchor, body, rope, true);
        self.props.pulled = Some(PulledBox { body, anchor });
        Ok(())
    }

    /// Adds the physical props of `scene`: its clutter as static bodies and
    /// its moving box pulled by its cord — the same scene the renderer draws.
    pub fn add_scene_props(&mut self, scene: &Scene) -> Result<(), RobotError> {
        for o in &scene.clutter {
            match o.shape {
                Shape::Box { half_extents } => {
                    self.add_static_box(half_extents.to_array(), o.pose(), o.friction)?
                }
                Shape::Cylinder {
                    radius,
                    half_height,
                } => self.add_static_cylinder(radius, half_height, o.pose(), o.friction)?,
            }
        }
        if let Some(b) = &scene.moving_box {
            self.add_pulled_box(
                b.half_extents.to_array(),
                b.start_pose,
                b.mass,
                b.friction,
                b.anchor_start.to_array(),
                b.anchor_velocity.to_array(),
                b.cord_length,
            )?;
        }
        Ok(())
    }

    /// `world_from_box` of the pulled box, if there is one.
    pub fn moving_box_pose(&self) -> Option<Pose> {
        let b = self.props.pulled?;
        self.physics.bodies.get(b.body).map(|rb| {
            let p = rb.position();
            let (t, r) = (p.translation, p.rotation);
            Pose {
                rotation: glam::DQuat::from_xyzw(r.x as f64, r.y as f64, r.z as f64, r.w as f64)
                    .normalize(),
                translation: DVec3::new(t.x as f64, t.y as f64, t.z as f64),
            }
        })
    }

    /// Current position of the pulled box's anchor (world, m), if any.
    pub fn anchor_position(&self) -> Option<[f64; 3]> {
        let b = self.props.pulled?;
        self.physics.bodies.get(b.anchor).map(|rb| {
            let t = rb.translation();
            [t.x as f64, t.y as f64, t.z as f64]
        })
    }
}
