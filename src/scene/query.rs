//! Geometric queries on the scene with parry3d: how far the camera looks.
//!
//! [`SceneQuery`] holds the floor (the half-space z ≤ 0) and every clutter
//! object as parry shapes, and casts rays against them and the pulled box.
//! The robot world uses it for the true depth along the optical axis, the
//! `Z0` of Eq. 13, and so the true time to contact `τc = Z0 / W` (Eq. 17)
//! that the recordings plot beside the estimated one.

use super::{Scene, Shape};
use crate::camera::Pose;
use glam::DVec3;
use parry3d::math::{Pose3, Rot3, Vec3};
use parry3d::query::{Ray, RayCast};
use parry3d::shape::{Cuboid, Cylinder, HalfSpace};

/// A parry shape of the scene.
#[derive(Debug, Clone, Copy)]
enum QueryShape {
    Cuboid(Cuboid),
    Cylinder(Cylinder),
}

impl QueryShape {
    fn of(s: &Shape) -> Self {
        match *s {
            Shape::Box { half_extents: h } => {
                QueryShape::Cuboid(Cuboid::new(Vec3::new(h.x as f32, h.y as f32, h.z as f32)))
            }
            Shape::Cylinder {
                radius,
                half_height,
            } => QueryShape::Cylinder(Cylinder::new(half_height as f32, radius as f32)),
        }
    }

    fn cast(&self, pose: &Pose3, ray: &Ray, max: f32) -> Option<f32> {
        match self {
            QueryShape::Cuboid(c) => c.cast_ray(pose, ray, max, true),
            QueryShape::Cylinder(c) => c.cast_ray(pose, ray, max, true),
        }
    }

    /// parry's cylinders stand along local y, ours along local z.
    fn local_frame(&self) -> Rot3 {
        match self {
            QueryShape::Cuboid(_) => Rot3::IDENTITY,
            QueryShape::Cylinder(_) => Rot3::from_rotation_x(std::f32::consts::FRAC_PI_2),
        }
    }
}

fn pose3(p: &Pose, local: Rot3) -> Pose3 {
    let (q, t) = (p.rotation, p.translation);
    let r = Rot3::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32) * local;
    Pose3::from_parts(Vec3::new(t.x as f32, t.y as f32, t.z as f32), r)
}

/// The static scene as parry shapes, and the pulled box's shape.
#[derive(Debug, Clone)]
pub struct SceneQuery {
    floor: HalfSpace,
    statics: Vec<(Pose3, QueryShape)>,
    moving: Option<QueryShape>,
}

impl SceneQuery {
    /// Builds the shapes of `scene` (as placed in the world).
    pub fn new(scene: &Scene) -> Self {
        let statics = scene
            .clutter
            .iter()
            .map(|o| {
                let s = QueryShape::of(&o.shape);
                (pose3(&o.pose(), s.local_frame()), s)
            })
            .collect();
        Self {
            floor: HalfSpace::new(Vec3::Z),
            statics,
            moving: scene.moving_box.as_ref().map(|b| {
                QueryShape::of(&Shape::Box {
                    half_extents: b.half_extents,
                })
            }),
        }
    }

    /// Distance along the ray from `origin` in direction `dir` (unit) to
    /// the first surface: floor, clutter, or the pulled box at `box_pose`.
    /// `None` when the ray meets nothing within `max` metres.
    pub fn distance_along(
        &self,
        origin: DVec3,
        dir: DVec3,
        box_pose: Option<&Pose>,
        max: f64,
    ) -> Option<f64> {
        let ray = Ray::new(
            Vec3::new(origin.x as f32, origin.y as f32, origin.z as f32),
            Vec3::new(dir.x as f32, dir.y as f32, dir.z as f32),
        );
        let max = max as f32;
        let mut best = self.floor.cast_ray(&Pose3::IDENTITY, &ray, max, true);
        let mut keep = |t: Option<f32>| {
            if let Some(t) = t {
                best = Some(best.map_or(t, |b| b.min(t)));
            }
        };
        for (p, s) in &self.statics {
            keep(s.cast(p, &ray, max));
        }
        if let (Some(s), Some(b)) = (&self.moving, box_pose) {
            keep(s.cast(&pose3(b, s.local_frame()), &ray, max));
        }
        best.map(f64::from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::SceneConfig;

    #[test]
    fn straight_down_meets_the_floor_or_a_clutter_top() {
        let scene = Scene::from_config(&SceneConfig::default()).unwrap();
        let q = SceneQuery::new(&scene);
        // Far from the clutter: the floor, exactly the height.
        let d = q
            .distance_along(DVec3::new(50.0, 50.0, 1.25), -DVec3::Z, None, 10.0)
            .unwrap();
        assert!((d - 1.25).abs() < 1e-5, "{d}");
        // Straight down through each clutter object's centre: a surface at
        // or above the centre (the objects are convex), nearer than the floor.
        assert!(!scene.clutter.is_empty());
        for o in &scene.clutter {
            let p = DVec3::new(o.position.x, o.position.y, 2.0);
            let d = q.distance_along(p, -DVec3::Z, None, 10.0).unwrap();
            assert!(
                d > 0.0 && d <= 2.0 - o.position.z + 1e-4,
                "{d} vs centre {}",
                o.position.z
            );
        }
        // Looking up: nothing.
        assert_eq!(
            q.distance_along(DVec3::new(0.0, 0.0, 1.0), DVec3::Z, None, 10.0),
            None
        );
    }
}
