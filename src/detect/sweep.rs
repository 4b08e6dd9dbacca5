//! Rendered test pairs of the floor scene (§6.2–6.3) and the misalignment
//! sweep: how detection degrades when the camera's translation is tilted
//! away from its optical axis while the detector assumes the FOE at the
//! image centre (the report's argument for aligning first, in numbers).
//!
//! A pair: the default scene and camera ([`crate::scene::default_camera_pose`],
//! 1 m from the floor at 60°), frame 1 with the camera moved by
//! `speed · Δt` along its optical axis tilted by `tilt` about the camera's
//! y axis (true FOE at `(tan tilt, 0)`), and the moving box moved by
//! `box_velocity · Δt` (world frame). The ground truth is the box's id mask
//! in frame 1.

use crate::camera::{FocalPoint, Pose};
use crate::detect::{metrics, region_labels, DetectionConfig, Detector};
use crate::image::GrayImage;
use crate::render::{Frame, RenderError, Renderer};
use crate::scene::{default_camera_pose, default_intrinsics, Scene, SceneConfig, MOVING_BOX_ID};
use glam::DVec3;

/// The motion of one rendered pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairSpec {
    /// Frame interval Δt (s).
    pub frame_interval: f64,
    /// Camera translation speed (m/s).
    pub camera_speed: f64,
    /// Angle between translation and optical axis, about the camera y axis (degrees).
    pub tilt_deg: f64,
    /// Velocity of the moving box, world frame (m/s).
    pub box_velocity: DVec3,
}

impl Default for PairSpec {
    /// The values found to keep displacements ≤ ~1 px at 182×128: Δt = 0.1 s,
    /// camera 0.1 m/s along its axis, box pulled sideways (world +y, image
    /// right to left) at 0.03 m/s.
    fn default() -> Self {
        Self {
            frame_interval: 0.1,
            camera_speed: 0.1,
            tilt_deg: 0.0,
            box_velocity: DVec3::new(0.0, 0.03, 0.0),
        }
    }
}

/// A rendered pair and its ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct TestPair {
    /// Frame 0.
    pub f0: GrayImage,
    /// Frame 1.
    pub f1: GrayImage,
    /// The moving box's mask in frame 1 (1 = box).
    pub gt_mask: Vec<u8>,
    /// Camera pose of frame 0.
    pub camera0: Pose,
    /// The box pose of frame 0.
    pub box0: Option<Pose>,
}

/// The default scene and a renderer for the default intrinsics.
pub fn default_scene_renderer() -> Result<(Scene, Renderer), String> {
    let scene = Scene::from_config(&SceneConfig::default()).map_err(|e| e.to_string())?;
    let r = Renderer::new(default_intrinsics(), &scene).map_err(|e| e.to_string())?;
    Ok((scene, r))
}

/// Renders the pair of `spec` (see the module documentation).
pub fn render_pair(
    r: &mut Renderer,
    scene: &Scene,
    spec: &PairSpec,
) -> Result<TestPair, RenderError> {
    let cam0 = default_camera_pose();
    let t = spec.tilt_deg.to_radians();
    let dir = cam0.rotation * DVec3::new(t.sin(), 0.0, t.cos());
    let cam1 = Pose {
        rotation: cam0.rotation,
        translation: cam0.translation + dir * spec.camera_speed * spec.frame_interval,
    };
    let box0 = scene.moving_box.map(|b| b.start_pose);
    let box1 = box0.map(|p| Pose {
        rotation: p.rotation,
        translation: p.translation + spec.box_velocity * spec.frame_interval,
    });
    let mut fr = Frame::new(r.intrinsics());
    r.render(&cam0, box0.as_ref(), &mut fr)?;
    let f0 = fr.gray.clone();
    r.render(&cam1, box1.as_ref(), &mut fr)?;
    let mut gt_mask = Vec::new();
    fr.mask_into(MOVING_BOX_ID, &mut gt_mask);
    Ok(TestPair {
        f0,
        f1: fr.gray.clone(),
        gt_mask,
        camera0: cam0,
        box0,
    })
}

/// One row of the misalignment sweep.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SweepRow {
    /// Angle between translation and optical axis (degrees).
    pub tilt_deg: f64,
    /// Distance of the true FOE from the assumed one (the image centre), pixels.
    pub foe_offset_px: f64,
    /// IoU with the box (None when detection failed).
    pub iou: Option<f64>,
    /// Flagged pixels outside the box over all pixels.
    pub false_positive_fraction: f64,
    /// Region labels.
    pub labels: Vec<String>,
}

/// Detects on the pair of `spec` with its translation tilted by each of
/// `tilts_deg`, the detector assuming the FOE at the image centre.
pub fn misalignment_sweep(
    tilts_deg: &[f64],
    spec: &PairSpec,
    cfg: &DetectionConfig,
) -> Result<Vec<SweepRow>, String> {
    let (scene, mut r) = default_scene_renderer()?;
    let k = *r.intrinsics();
    let mut det = Detector::new(k, cfg.clone()).map_err(|e| e.to_string())?;
    let mut rows = Vec::new();
    for &tilt in tilts_deg {
        let p = render_pair(
            &mut r,
            &scene,
            &PairSpec {
                tilt_deg: tilt,
                ..*spec
            },
        )
        .map_err(|e| e.to_string())?;
        let row = match det.detect(
            &p.f0,
            &p.f1,
            spec.frame_interval,
            FocalPoint { x: 0.0, y: 0.0 },
        ) {
            Ok(_) => {
                let m = metrics(det.labels(), &p.gt_mask);
                SweepRow {
                    tilt_deg: tilt,
                    foe_offset_px: 0.0,
                    iou: m.iou,
                    false_positive_fraction: m.false_positive_fraction,
                    labels: region_labels(det.regions()),
                }
            }
            Err(e) => SweepRow {
                tilt_deg: tilt,
                foe_offset_px: 0.0,
                iou: None,
                false_positive_fraction: 0.0,
                labels: vec![e.code().to_string()],
            },
        };
        rows.push(SweepRow {
            foe_offset_px: tilt.to_radians().tan() * k.fx,
            ..row
        });
    }
    Ok(rows)
}

/// The sweep as a markdown table.
pub fn sweep_table(rows: &[SweepRow]) -> String {
    let mut s = String::from("| tilt (°) | FOE offset (px) | IoU | false-positive fraction | labels |\n|---:|---:|---:|---:|---|\n");
    for r in rows {
        let iou = r
            .iou
            .map(|v| format!("{v:.3}"))
            .unwrap_or_else(|| "–".into());
        s.push_str(&format!(
            "| {:.1} | {:.1} | {} | {:.4} | {} |\n",
            r.tilt_deg,
            r.foe_offset_px,
            iou,
            r.false_positive_fraction,
            r.labels.join(", ")
        ));
    }
    s
}
