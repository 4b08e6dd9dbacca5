//! Rendered test pairs of the floor scene (§6.2–6.3) and the misalignment
//! sweep: detection while the camera's translation is tilted away from its
//! optical axis, once with the FOE assumed at the image centre (the
//! report's argument for aligning first, in numbers) and once against the
//! FOE the estimator found for the pair ([`crate::detect::background`]),
//! each on the pair with the pulled box (IoU, false positives) and on the
//! same pair with the box still (the static scene: every flagged pixel is
//! false).
//!
//! A pair: the default scene and camera ([`crate::scene::default_camera_pose`],
//! 1 m from the floor at 60°), frame 1 with the camera moved by
//! `speed · Δt` along its optical axis tilted by `tilt` about the camera's
//! y axis (true FOE at `(tan tilt, 0)`) and optionally turned by
//! `rotation · Δt` about its own axes, and the moving box moved by
//! `box_velocity · Δt` (world frame). The ground truth is the box's id mask
//! in frame 1.

use crate::camera::{FocalPoint, Pose};
use crate::detect::{metrics, region_labels, Background, DetectionConfig, Detector};
use crate::image::GrayImage;
use crate::motion::{Estimator, EstimatorConfig};
use crate::observation::PanTilt;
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
    /// Rotation of the camera during the pair, `(A, B)` about its own x and
    /// y axes (rad/s, Eq. 2; default none).
    pub rotation: PanTilt,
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
            rotation: PanTilt::ZERO,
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
    let turn = glam::DQuat::from_scaled_axis(DVec3::new(
        spec.rotation.a * spec.frame_interval,
        spec.rotation.b * spec.frame_interval,
        0.0,
    ));
    let cam1 = Pose {
        rotation: cam0.rotation * turn,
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

/// How detection fared on one tilt with one FOE.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SweepOutcome {
    /// IoU with the box (None when detection failed).
    pub iou: Option<f64>,
    /// Flagged pixels outside the box over all pixels.
    pub false_positive_fraction: f64,
    /// Flagged pixels over all pixels on the static pair (the box still).
    pub static_flagged_fraction: f64,
    /// Distance of the FOE the detector used from the true FOE, pixels
    /// (pair with the box; None when detection failed).
    pub foe_error_px: Option<f64>,
    /// Region labels, or the degeneracy's code.
    pub labels: Vec<String>,
}

/// One row of the misalignment sweep.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SweepRow {
    /// Angle between translation and optical axis (degrees).
    pub tilt_deg: f64,
    /// Distance of the true FOE from the image centre, pixels.
    pub foe_offset_px: f64,
    /// The detector assuming the FOE at the image centre.
    pub centre: SweepOutcome,
    /// The detector against the estimated FOE ([`Background::from_estimate`]).
    pub estimated: SweepOutcome,
}

/// Which FOE one sweep column hands the detector.
#[derive(Clone, Copy)]
enum Column {
    Centre,
    Estimated,
}

/// Detects on the pair of `spec` with its translation tilted by each of
/// `tilts_deg`, with the FOE at the image centre and with the FOE the
/// estimator of `est` computes for the pair (the same code as the robot
/// loop: [`Background::from_estimate`], then
/// [`Detector::detect_background`] on the estimator's derivatives), each
/// on the pair with the pulled box and on the static pair.
pub fn misalignment_sweep(
    tilts_deg: &[f64],
    spec: &PairSpec,
    cfg: &DetectionConfig,
    est: &EstimatorConfig,
) -> Result<Vec<SweepRow>, String> {
    let (scene, mut r) = default_scene_renderer()?;
    let k = *r.intrinsics();
    let mut det = Detector::new(k, cfg.clone()).map_err(|e| e.to_string())?;
    let mut estimator = Estimator::new(k, est.clone()).map_err(|e| e.to_string())?;
    let mut rows = Vec::new();
    for &tilt in tilts_deg {
        let moving = PairSpec {
            tilt_deg: tilt,
            ..*spec
        };
        let still = PairSpec {
            box_velocity: glam::DVec3::ZERO,
            ..moving
        };
        let pairs = [moving, still].map(|s| render_pair(&mut r, &scene, &s));
        let [Ok(pm), Ok(ps)] = pairs else {
            return Err("rendering a sweep pair failed".into());
        };
        let truth = FocalPoint {
            x: tilt.to_radians().tan(),
            y: 0.0,
        };
        let mut outcome = |col: Column| {
            let mut run = |p: &TestPair| {
                let e = estimator.estimate(&p.f0, &p.f1, spec.frame_interval, spec.rotation);
                let bg = match col {
                    Column::Centre => Ok(Background::CENTRE),
                    Column::Estimated => e.and_then(|e| {
                        Background::from_estimate(
                            &e,
                            est.method,
                            spec.rotation,
                            cfg.foe.max_distance,
                        )
                    }),
                };
                let s = bg.and_then(|bg| {
                    det.detect_background(estimator.derivatives(), spec.frame_interval, &bg)
                });
                // A failed detection flags nothing (labels are reset only
                // when the detector runs).
                let m = if s.is_ok() {
                    metrics(det.labels(), &p.gt_mask)
                } else {
                    metrics(&vec![0; p.gt_mask.len()], &p.gt_mask)
                };
                (s, m, region_labels(det.regions()))
            };
            let (s, m, labels) = run(&pm);
            let (_, ms, _) = run(&ps);
            SweepOutcome {
                iou: s.as_ref().ok().and(m.iou),
                false_positive_fraction: m.false_positive_fraction,
                static_flagged_fraction: ms.flagged_fraction,
                foe_error_px: s
                    .as_ref()
                    .ok()
                    .map(|s| (s.foe[0] - truth.x).hypot(s.foe[1] - truth.y) * k.fx),
                labels: match s {
                    Ok(_) => labels,
                    Err(e) => vec![e.code().to_string()],
                },
            }
        };
        rows.push(SweepRow {
            tilt_deg: tilt,
            foe_offset_px: truth.x * k.fx,
            centre: outcome(Column::Centre),
            estimated: outcome(Column::Estimated),
        });
    }
    Ok(rows)
}

/// The sweep as a markdown table: per tilt, the centre assumption's and the
/// estimated FOE's IoU, false-positive fraction (pair with the box) and
/// flagged fraction on the static pair, and the estimated FOE's error.
pub fn sweep_table(rows: &[SweepRow]) -> String {
    let mut s = String::from(
        "| tilt (°) | FOE offset (px) | IoU, centre | IoU, estimated FOE | false positives, centre | false positives, estimated | static scene flagged, centre | static scene flagged, estimated | FOE error (px) | labels (estimated) |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|\n",
    );
    let f = |v: Option<f64>, p: usize| v.map(|v| format!("{v:.p$}")).unwrap_or_else(|| "–".into());
    for r in rows {
        let (c, e) = (&r.centre, &r.estimated);
        s.push_str(&format!(
            "| {:.1} | {:.1} | {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {} | {} |\n",
            r.tilt_deg,
            r.foe_offset_px,
            f(c.iou, 3),
            f(e.iou, 3),
            c.false_positive_fraction,
            e.false_positive_fraction,
            c.static_flagged_fraction,
            e.static_flagged_fraction,
            f(e.foe_error_px, 1),
            e.labels.join(", ")
        ));
    }
    s
}
