//! 3D and image entities of robot runs (§6.2): the arm from its URDF
//! visuals, the scene, the camera with its Pinhole and image, normal-flow
//! arrows, FOE estimate against truth, and arrows for the translation and the
//! optical axis.
//!
//! | entity | what |
//! |--------|------|
//! | `world/scene/<name>` | static meshes of floor and clutter |
//! | `world/scene/moving_box` | the pulled box: static mesh, transform per frame |
//! | `world/robot/<link>` | transform per step; `…/visual_<i>` static solid meshes (URDF boxes, cylinders, capsules, spheres, mesh files) |
//! | `world/camera` | camera pose per iteration |
//! | `world/camera/image` | Pinhole (static) and the gray image |
//! | `world/camera/image/normal_flow` | subsampled normal-flow arrows (pixels, ×10) |
//! | `world/camera/image/foe`, `…/foe_true` | FOE estimate and truth (pixels) |
//! | `world/translation`, `world/optical_axis` | arrows from the camera centre |
//! | `detection/segmentation` | the image with moving pixels gray (Fig. 16), region boxes and labels |
//! | `plots/detection/{iou,false_positive_fraction}` | detection metrics |

use super::Recorder;
use crate::camera::{FocalPoint, Intrinsics, Pose};
use crate::robot::LinkVisuals;
use crate::scene::MeshData;

fn transform(p: &Pose) -> rerun::Transform3D {
    let q = p.rotation;
    let t = p.translation;
    rerun::Transform3D::from_translation_rotation(
        [t.x as f32, t.y as f32, t.z as f32],
        rerun::Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32]),
    )
}

fn gray_rgb(g: f32) -> [u8; 3] {
    let v = g.round().clamp(0.0, 255.0) as u8;
    [v, v, v]
}

impl Recorder {
    /// Logs the static scene meshes; the moving box mesh goes to
    /// `world/scene/moving_box` in its local frame.
    pub fn log_scene(&self, meshes: &[MeshData]) {
        for m in meshes {
            let colors: Vec<[u8; 3]> = m.gray.iter().map(|g| gray_rgb(*g)).collect();
            let mesh = rerun::Mesh3D::new(m.positions.clone())
                .with_triangle_indices(m.triangles.clone())
                .with_vertex_normals(m.normals.clone())
                .with_vertex_colors(colors);
            self.log_static(format!("world/scene/{}", m.name), &mesh);
        }
    }

    /// Logs the robot's link visuals once (static, in link frames), as
    /// solid meshes with normals in the URDF material colour. A mesh file
    /// that cannot be read is reported as an event and left out.
    pub fn log_robot_visuals(&self, links: &[LinkVisuals]) {
        for link in links {
            for (i, v) in link.visuals.iter().enumerate() {
                let path = format!("world/robot/{}/visual_{i}", link.name);
                self.log_static(path.as_str(), &transform(&v.origin));
                match v.shape.tessellate() {
                    Ok(m) => {
                        // The URDF material first, then the file's own (MTL) colour.
                        let color = v.rgba.or(m.rgba).map_or([160, 160, 170, 255], |c| {
                            c.map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8)
                        });
                        let mesh = rerun::Mesh3D::new(m.positions)
                            .with_triangle_indices(m.triangles)
                            .with_vertex_normals(m.normals)
                            .with_albedo_factor(rerun::datatypes::Rgba32::from_unmultiplied_rgba(
                                color[0], color[1], color[2], color[3],
                            ));
                        self.log_static(path.as_str(), &mesh);
                    }
                    Err(e) => self.event(&format!("link `{}`: {e}", link.name)),
                }
            }
        }
    }

    /// Logs a pedestal under a robot whose root stands above the floor
    /// (`[robot] base_xyz` with z > 0): a solid 0.25 m square column from
    /// the floor to the root, so that the arm does not float in the view.
    pub fn log_pedestal(&self, base: &Pose) {
        let h = base.translation.z;
        if h <= 0.01 {
            return;
        }
        let m = crate::robot::VisualMesh::cuboid([0.25, 0.25, h]);
        let at = Pose {
            rotation: glam::DQuat::IDENTITY,
            translation: glam::DVec3::new(base.translation.x, base.translation.y, 0.5 * h),
        };
        self.log_static("world/pedestal", &transform(&at));
        let mesh = rerun::Mesh3D::new(m.positions)
            .with_triangle_indices(m.triangles)
            .with_vertex_normals(m.normals)
            .with_albedo_factor(rerun::datatypes::Rgba32::from_unmultiplied_rgba(
                90, 90, 100, 255,
            ));
        self.log_static("world/pedestal", &mesh);
    }

    /// Logs the link poses of this step (same order as the visuals).
    pub fn log_robot_pose(&self, links: &[LinkVisuals], poses: &[Pose]) {
        for (link, pose) in links.iter().zip(poses) {
            self.log(format!("world/robot/{}", link.name), &transform(pose));
        }
    }

    /// Logs the Pinhole of the camera image (static).
    pub fn log_pinhole(&self, k: &Intrinsics) {
        let pinhole = rerun::Pinhole::from_focal_length_and_resolution(
            [k.fx as f32, k.fy as f32],
            [k.width as f32, k.height as f32],
        )
        .with_principal_point([k.cx as f32, k.cy as f32])
        // The frustum reaches 0.25 m ahead of the camera, drawn in yellow
        // with a thick line, so the view direction reads from afar.
        .with_image_plane_distance(0.25)
        .with_color(rerun::Color::from_rgb(255, 200, 0))
        .with_line_width(rerun::Radius::new_ui_points(2.0));
        self.log_static("world/camera/image", &pinhole);
    }

    /// Logs the camera pose and its gray image (8-bit).
    pub fn log_camera(&self, pose: &Pose, k: &Intrinsics, image_u8: &[u8]) {
        self.log("world/camera", &transform(pose));
        let img = rerun::Image::from_l8(image_u8.to_vec(), [k.width as u32, k.height as u32]);
        self.log("world/camera/image", &img);
    }

    /// Logs the pulled box's pose.
    pub fn log_moving_box(&self, pose: &Pose) {
        self.log("world/scene/moving_box", &transform(pose));
    }

    /// Logs normal-flow arrows (`(origin_px, vector_px)` pairs).
    pub fn log_normal_flow(&self, arrows: &[([f32; 2], [f32; 2])]) {
        let a = rerun::Arrows2D::from_vectors(arrows.iter().map(|a| a.1))
            .with_origins(arrows.iter().map(|a| a.0))
            .with_colors([[255, 200, 0]]);
        self.log("world/camera/image/normal_flow", &a);
    }

    /// Logs the estimated and the true FOE on the image (pixels).
    pub fn log_foe_points(
        &self,
        k: &Intrinsics,
        estimate: Option<FocalPoint>,
        truth: Option<FocalPoint>,
    ) {
        for (path, p, color) in [
            ("world/camera/image/foe", estimate, [255, 60, 60]),
            ("world/camera/image/foe_true", truth, [60, 220, 60]),
        ] {
            match p.filter(|p| p.is_finite()) {
                Some(p) => {
                    let px = k.to_pixel(p);
                    let pts = rerun::Points2D::new([[px.u as f32, px.v as f32]])
                        .with_radii([3.0])
                        .with_colors([color]);
                    self.log(path, &pts);
                }
                None => {
                    self.log(path, &rerun::Clear::flat());
                }
            }
        }
    }

    /// Logs arrows for the translation direction and the optical axis from
    /// the camera centre (0.3 m long).
    pub fn log_direction_arrows(&self, pose: &Pose, translation_dir: glam::DVec3) {
        let o = pose.translation;
        let origin = [o.x as f32, o.y as f32, o.z as f32];
        for (path, d, color) in [
            ("world/translation", translation_dir, [60, 220, 60]),
            ("world/optical_axis", pose.optical_axis(), [255, 60, 60]),
        ] {
            let v = d.normalize_or_zero() * 0.3;
            let a = rerun::Arrows3D::from_vectors([[v.x as f32, v.y as f32, v.z as f32]])
                .with_origins([origin])
                .with_colors([color]);
            self.log(path, &a);
        }
    }

    /// Logs the segmentation image (moving pixels gray, Fig. 16), the region
    /// boxes with their motion type, and the detection metrics as series.
    pub fn log_segmentation(
        &self,
        k: &Intrinsics,
        image_u8: &[u8],
        regions: &[crate::detect::Region],
        m: &crate::detect::DetectionMetrics,
    ) {
        let img = rerun::Image::from_l8(image_u8.to_vec(), [k.width as u32, k.height as u32]);
        self.log("detection/segmentation", &img);
        let boxes = rerun::Boxes2D::from_mins_and_sizes(
            regions.iter().map(|r| [r.bbox[0] as f32, r.bbox[1] as f32]),
            regions.iter().map(|r| {
                [
                    (r.bbox[2] - r.bbox[0]) as f32,
                    (r.bbox[3] - r.bbox[1]) as f32,
                ]
            }),
        )
        .with_labels(regions.iter().map(|r| r.motion.label()))
        .with_colors([[255, 80, 80]]);
        self.log("detection/segmentation/regions", &boxes);
        if let Some(iou) = m.iou {
            self.log("plots/detection/iou", &rerun::Scalars::single(iou));
        }
        self.log(
            "plots/detection/false_positive_fraction",
            &rerun::Scalars::single(m.false_positive_fraction),
        );
    }

    /// Logs a joint-state time series value.
    pub fn log_joint(&self, index: usize, q: f64, dq: f64) {
        if q.is_finite() {
            self.log(format!("plots/joints/q{index}"), &rerun::Scalars::single(q));
        }
        if dq.is_finite() {
            self.log(
                format!("plots/joint_velocities/dq{index}"),
                &rerun::Scalars::single(dq),
            );
        }
    }
}
