//! The scene of the report's real experiments (§6.2–6.3, Fig. 12): an indoor
//! floor with clutter, seen at 45–70° between floor and optical axis, with a
//! box pulled across it by a cord.
//!
//! One description feeds both the physics (rapier bodies: floor, static
//! clutter, the dynamic box and its cord anchor) and the renderer
//! ([`crate::render`]). [`Scene::from_config`] builds it deterministically
//! from [`SceneConfig`] and its seed.
//!
//! World frame: z up, gravity −z, floor = the plane z = 0, metres.

pub(crate) mod config;
pub(crate) mod mesh;
mod query;
pub mod rng;

pub use config::{
    Acquisition, ClutterConfig, ClutterKind, FloorConfig, MovingBoxConfig, SceneConfig,
    TextureConfig,
};
pub use mesh::MeshData;
pub use query::SceneQuery;

use crate::camera::{Intrinsics, Pose};
use crate::error::FieldError;
use glam::{DQuat, DVec3};
use rng::SplitMix64;

/// Object id of the floor in the id buffer.
pub const FLOOR_ID: u16 = 0;
/// Object id of the moving box in the id buffer.
pub const MOVING_BOX_ID: u16 = 1000;
/// Id-buffer value of pixels that see no surface.
pub const BACKGROUND_ID: u16 = u16::MAX;

/// Seed-derived parameters of one procedural texture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TextureSpec {
    /// Finest feature size in metres (> 0).
    pub scale: f64,
    /// Relative contrast in [0, 1).
    pub contrast: f64,
    /// Number of octaves (1–7).
    pub octaves: u32,
    /// Amplitude ratio of each octave to the next finer one (> 0).
    pub octave_gain: f64,
    /// Seed of the noise lattice.
    pub seed: u64,
}

/// The floor square on z = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Floor {
    /// Half side of the square, metres (centred on the world origin).
    pub half_size: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// Mean gray level (0–255).
    pub gray: f64,
    /// Texture.
    pub texture: TextureSpec,
}

/// Geometry of a scene object in its local frame (centred on the origin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A box with the given half extents.
    Box {
        /// Half extents along local x, y, z (m).
        half_extents: DVec3,
    },
    /// A cylinder with its axis along local z.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Half height (m).
        half_height: f64,
    },
}

impl Shape {
    /// Half height along local z (resting height of the centre on the floor).
    pub fn half_height(&self) -> f64 {
        match *self {
            Shape::Box { half_extents } => half_extents.z,
            Shape::Cylinder { half_height, .. } => half_height,
        }
    }

    /// Radius of the footprint's bounding circle in the local xy plane.
    pub fn footprint_radius(&self) -> f64 {
        match *self {
            Shape::Box { half_extents } => half_extents.x.hypot(half_extents.y),
            Shape::Cylinder { radius, .. } => radius,
        }
    }
}

/// A static clutter object resting on the floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneObject {
    /// Id-buffer value (1..=999).
    pub id: u16,
    /// Geometry.
    pub shape: Shape,
    /// Centre in the world frame (z = half height: resting on the floor).
    pub position: DVec3,
    /// Orientation (world_from_object), a yaw about z.
    pub rotation: DQuat,
    /// Gray level (0–255).
    pub gray: f64,
    /// Selects the object's own patch of the shared clutter texture.
    pub texture_seed: u64,
    /// Coulomb friction coefficient.
    pub friction: f64,
}

impl SceneObject {
    /// The object's pose (world_from_object).
    pub fn pose(&self) -> Pose {
        Pose {
            rotation: self.rotation,
            translation: self.position,
        }
    }
}

/// The box pulled by a cord. The cord runs from `attach_local` (a point of
/// the box, local frame) to an anchor moving at constant velocity; the cord
/// can only pull (length `cord_length`, taut at start).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovingBox {
    /// Half extents (m).
    pub half_extents: DVec3,
    /// Start pose (world_from_box), resting on the floor.
    pub start_pose: Pose,
    /// Cord attachment point in the box frame (centre of the face towards the pull).
    pub attach_local: DVec3,
    /// Anchor position at t = 0 (world).
    pub anchor_start: DVec3,
    /// Anchor velocity (world, m/s).
    pub anchor_velocity: DVec3,
    /// Cord length (m).
    pub cord_length: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Friction coefficient.
    pub friction: f64,
    /// Gray level (0–255).
    pub gray: f64,
    /// The box's texture.
    pub texture: TextureSpec,
}

impl MovingBox {
    /// Anchor position at time `t` seconds.
    pub fn anchor_at(&self, t: f64) -> DVec3 {
        self.anchor_start + self.anchor_velocity * t
    }
}

/// Everything the physics and the renderer need to know about the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The seed the scene was built from (also seeds the sensor noise).
    pub seed: u64,
    /// The floor.
    pub floor: Floor,
    /// Static clutter (ids 1, 2, …).
    pub clutter: Vec<SceneObject>,
    /// Texture shared by the clutter (each object uses its own patch).
    pub clutter_texture: TextureSpec,
    /// The pulled box, if enabled.
    pub moving_box: Option<MovingBox>,
    /// Unit direction towards the light (world).
    pub light_dir: DVec3,
    /// Ambient fraction of the shading.
    pub ambient: f64,
    /// Sensor noise sigma (gray levels, 0 = off).
    pub noise_sigma: f64,
    /// Acquisition path.
    pub acquisition: Acquisition,
    /// Colour samples per pixel in direct acquisition (1 or 4).
    pub antialias_samples: u32,
}

/// Number of side facets of rendered cylinders.
pub const CYLINDER_SEGMENTS: u32 = 16;

fn spec(t: &TextureConfig, seed: u64) -> TextureSpec {
    TextureSpec {
        scale: t.scale,
        contrast: t.contrast,
        octaves: t.octaves,
        octave_gain: t.octave_gain,
        seed,
    }
}

/// Distance from point `p` to the segment `[a, b]` in the plane.
fn dist_to_segment(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 {
        ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).length()
}

impl Scene {
    /// Builds the scene from its (validated) configuration; the same config
    /// and seed always give the same scene.
    ///
    /// Clutter is placed by rejection sampling inside the placement
    /// rectangle, without overlaps and clear of the moving box's path (the
    /// first 0.6 m along the pull); objects that cannot be placed after a
    /// bounded number of tries are dropped.
    pub fn from_config(cfg: &SceneConfig) -> Result<Scene, FieldError> {
        cfg.validate()?;
        let seed = cfg.seed;
        let mb = &cfg.moving_box;
        let moving_box = if mb.enabled {
            let half = DVec3::from_array(mb.half_extents);
            let rot = DQuat::from_rotation_z(mb.yaw_deg.to_radians());
            let pos = DVec3::new(mb.start[0], mb.start[1], half.z);
            let v = DVec3::from_array(mb.pull_velocity);
            // Pull direction; with zero velocity the cord points along box +x.
            let dir = if v.length() > 0.0 {
                v.normalize()
            } else {
                rot * DVec3::X
            };
            let d_local = rot.inverse() * dir;
            let t = [d_local.x.abs() / half.x, d_local.y.abs() / half.y]
                .into_iter()
                .fold(0.0f64, f64::max);
            let attach_local = DVec3::new(d_local.x, d_local.y, 0.0) / t.max(1e-12);
            let anchor_start = pos + rot * attach_local + dir * mb.cord_length;
            Some(MovingBox {
                half_extents: half,
                start_pose: Pose {
                    rotation: rot,
                    translation: pos,
                },
                attach_local,
                anchor_start,
                anchor_velocity: v,
                cord_length: mb.cord_length,
                mass: mb.mass,
                friction: mb.friction,
                gray: mb.gray,
                texture: spec(&mb.texture, rng::mix(seed ^ 0xB0C5)),
            })
        } else {
            None
        };

        let c = &cfg.clutter;
        let mut r = SplitMix64::stream(seed, 1);
        let mut clutter: Vec<SceneObject> = Vec::with_capacity(c.count as usize);
        let path = moving_box.map(|b| {
            let a = b.start_pose.translation;
            let v = b.anchor_velocity;
            let dir = if v.length() > 0.0 {
                v.normalize()
            } else {
                DVec3::ZERO
            };
            (a, a + dir * 0.6, b.half_extents.x.hypot(b.half_extents.y))
        });
        for k in 0..c.count {
            let kind = c.kinds[r.below(c.kinds.len() as u64) as usize];
            let shape = match kind {
                ClutterKind::Box => Shape::Box {
                    half_extents: DVec3::new(
                        r.uniform(c.size_min, c.size_max) / 2.0,
                        r.uniform(c.size_min, c.size_max) / 2.0,
                        r.uniform(c.size_min, c.size_max) / 2.0,
                    ),
                },
                ClutterKind::Cylinder => Shape::Cylinder {
                    radius: r.uniform(c.size_min, c.size_max) / 2.0,
                    half_height: r.uniform(c.size_min, c.size_max) / 2.0,
                },
            };
            let gray = r.uniform(c.gray_min, c.gray_max);
            let yaw = r.uniform(0.0, std::f64::consts::TAU);
            let texture_seed = r.next_u64();
            let rad = shape.footprint_radius();
            for _try in 0..50 {
                let p = DVec3::new(
                    c.region_center[0] + r.uniform(-1.0, 1.0) * c.region_half_extents[0],
                    c.region_center[1] + r.uniform(-1.0, 1.0) * c.region_half_extents[1],
                    shape.half_height(),
                );
                let flat = DVec3::new(p.x, p.y, 0.0);
                let clear_of_path = path.is_none_or(|(a, b, br)| {
                    dist_to_segment(flat, a.with_z(0.0), b.with_z(0.0)) > rad + br + 0.02
                });
                let clear_of_others = clutter.iter().all(|o| {
                    (o.position.with_z(0.0) - flat).length()
                        > rad + o.shape.footprint_radius() + 0.01
                });
                let on_floor =
                    p.x.abs() + rad < cfg.floor.half_size && p.y.abs() + rad < cfg.floor.half_size;
                if clear_of_path && clear_of_others && on_floor {
                    clutter.push(SceneObject {
                        id: (k + 1) as u16,
                        shape,
                        position: p,
                        rotation: DQuat::from_rotation_z(yaw),
                        gray,
                        texture_seed,
                        friction: c.friction,
                    });
                    break;
                }
            }
        }
        let l = DVec3::from_array(cfg.light_dir).normalize();
        Ok(Scene {
            seed,
            floor: Floor {
                half_size: cfg.floor.half_size,
                friction: cfg.floor.friction,
                gray: cfg.floor.gray,
                texture: spec(&cfg.floor.texture, rng::mix(seed ^ 0xF100)),
            },
            clutter,
            clutter_texture: spec(&c.texture, rng::mix(seed ^ 0xC1A7)),
            moving_box,
            light_dir: l,
            ambient: cfg.ambient,
            noise_sigma: cfg.noise_sigma,
            acquisition: cfg.acquisition,
            antialias_samples: cfg.antialias_samples,
        })
    }

    /// Triangle meshes of the scene: the floor and the clutter in the world
    /// frame, then (if present) the moving box in its local frame (place it
    /// with its per-frame pose).
    pub fn triangle_meshes(&self) -> Vec<MeshData> {
        let mut out = Vec::with_capacity(self.clutter.len() + 2);
        if self.floor.half_size > 0.0 {
            let cells = ((2.0 * self.floor.half_size / 0.5).ceil() as u32).clamp(1, 64);
            out.push(mesh::floor_mesh(
                self.floor.half_size,
                cells,
                self.floor.gray,
                FLOOR_ID,
            ));
        }
        for o in &self.clutter {
            let name = format!("clutter/{}", o.id);
            let mut m = match o.shape {
                Shape::Box { half_extents } => mesh::box_mesh(&name, half_extents, o.gray, o.id),
                Shape::Cylinder {
                    radius,
                    half_height,
                } => {
                    mesh::cylinder_mesh(&name, radius, half_height, CYLINDER_SEGMENTS, o.gray, o.id)
                }
            };
            m.transform(o.rotation, o.position);
            out.push(m);
        }
        if let Some(b) = &self.moving_box {
            out.push(mesh::box_mesh(
                "moving_box",
                b.half_extents,
                b.gray,
                MOVING_BOX_ID,
            ));
        }
        out
    }
}

/// Distance (m) from the default camera to the floor along its optical axis.
pub const DEFAULT_VIEW_DISTANCE: f64 = 1.0;
/// Default angle between the optical axis and the floor (§6.2: 45–70°).
pub const DEFAULT_INCLINATION_DEG: f64 = 60.0;

/// A camera looking along world +x (azimuth 0) at `target` on the floor from
/// `distance` metres along its optical axis, with `inclination` (radians)
/// between the optical axis and the floor, image "down" towards the floor.
pub fn floor_camera_pose(target: DVec3, distance: f64, inclination: f64) -> Pose {
    let back = DVec3::new(-inclination.cos(), 0.0, inclination.sin());
    Pose::look_at(target + back * distance, target, DVec3::NEG_Z)
}

/// The `scene-floor` camera: 1 m from the floor point at the world origin
/// along the optical axis, 60° between optical axis and floor (so 0.87 m
/// above the floor), looking along +x; the moving box crosses the view.
pub fn default_camera_pose() -> Pose {
    floor_camera_pose(
        DVec3::ZERO,
        DEFAULT_VIEW_DISTANCE,
        DEFAULT_INCLINATION_DEG.to_radians(),
    )
}

/// The `scene-floor` intrinsics: the report's 182×128 camera with 35° horizontal field of view.
pub fn default_intrinsics() -> Intrinsics {
    Intrinsics::report_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_scene_is_deterministic_and_physical() {
        let cfg = SceneConfig::default();
        let a = Scene::from_config(&cfg).unwrap();
        let b = Scene::from_config(&cfg).unwrap();
        assert_eq!(a, b);
        assert!(a.clutter.len() >= 8, "placed {}", a.clutter.len());
        for o in &a.clutter {
            assert!((o.position.z - o.shape.half_height()).abs() < 1e-12);
            assert!(o.id >= 1 && o.id < MOVING_BOX_ID);
        }
        // No two clutter footprints overlap.
        for (i, p) in a.clutter.iter().enumerate() {
            for q in &a.clutter[i + 1..] {
                let d = (p.position - q.position).with_z(0.0).length();
                assert!(d > p.shape.footprint_radius() + q.shape.footprint_radius());
            }
        }
        let mb = a.moving_box.unwrap();
        // Cord taut at start: anchor at cord_length from the attachment point.
        let attach = mb.start_pose.transform_point(mb.attach_local);
        assert!(((mb.anchor_start - attach).length() - mb.cord_length).abs() < 1e-12);
        assert!((attach.y - (mb.start_pose.translation.y + mb.half_extents.y)).abs() < 1e-12);
        let other = Scene::from_config(&SceneConfig { seed: 2, ..cfg }).unwrap();
        assert_ne!(other.clutter, a.clutter);
    }

    #[test]
    fn default_camera_geometry() {
        let p = default_camera_pose();
        let axis = p.optical_axis();
        let incl = (-axis.z).asin().to_degrees();
        assert!((incl - 60.0).abs() < 1e-9);
        // Optical axis hits the floor at the origin, 1 m away.
        let t = -p.translation.z / axis.z;
        assert!((t - 1.0).abs() < 1e-12);
        assert!((p.translation + axis * t).length() < 1e-12);
        // Image "down" points towards the floor.
        assert!((p.rotation * DVec3::Y).z < 0.0);
    }

    #[test]
    fn meshes_and_errors() {
        let s = Scene::from_config(&SceneConfig::default()).unwrap();
        let m = s.triangle_meshes();
        assert_eq!(m.len(), s.clutter.len() + 2);
        assert_eq!(m.last().unwrap().object_id, MOVING_BOX_ID);
        let mut cfg = SceneConfig::default();
        cfg.floor.texture.scale = 0.0;
        assert_eq!(
            Scene::from_config(&cfg).unwrap_err().field,
            "floor.texture.scale"
        );
    }
}
