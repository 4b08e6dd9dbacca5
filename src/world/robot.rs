//! The robot world of §6.2: rendered images, estimators and a simulated arm.
//!
//! The system translates the camera at a constant velocity fixed in the
//! world (unknown to the controller); the law adds pan and tilt. Each
//! iteration, as in §6.2.1–6.2.2:
//!
//! 1. render two successive images from the camera's physically simulated
//!    pose, `frame_interval` apart (discrete control: rotation withdrawn
//!    while the pair is taken; continuous: the current rotation kept on);
//! 2. estimate the FOE or the affine parameters from the pair
//!    ([`crate::motion::Estimator`], the same code the tests and benches use);
//! 3. compute the command with the same [`Law`] as the kinematic world;
//! 4. apply translation + rotation for `control_period` through the arm's
//!    Jacobian and joint motors ([`crate::robot::RobotWorld`]).
//!
//! The scene ([`crate::scene::Scene`]) is one description shared by the
//! physics (static clutter, the box pulled by a cord) and the renderer; it is
//! placed where the camera's optical axis meets the floor at the start.

use super::{angle_to_axis_deg, classify, ControlConfig, ControlMode, RunStatus, TickRecord};
use crate::camera::{FocalPoint, Intrinsics, Pose};
use crate::control::Law;
use crate::detect::{metrics, region_labels, DetectionConfig, DetectionMetrics, Detector, Region};
use crate::error::{finite, positive, FieldError};
use crate::motion::{Estimator, EstimatorConfig};
use crate::observation::{Observation, PanTilt};
use crate::record::Recorder;
use crate::render::{Frame, Renderer};
use crate::robot::{CameraTwist, RobotConfig, RobotError, RobotWorld, StepReport};
use crate::scene::{Scene, SceneConfig, MOVING_BOX_ID};
use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The `[robot_loop]` section: the system's translation and the loop timing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotLoopConfig {
    /// Speed of the system's translation, m/s (default 0.05).
    pub speed: f64,
    /// Direction of the translation relative to the camera's initial optical
    /// axis: `[pan, tilt]` in degrees, a rotation about the camera y axis
    /// (positive: to the right) then about its x axis (positive: upwards).
    /// Default `[20, 20]`: 27.9° off the axis.
    pub offset_deg: [f64; 2],
    /// Time between the two images of a pair, s (default 0.1).
    pub frame_interval: f64,
    /// Time the command is applied after the pair, s (default 0.1).
    pub control_period: f64,
    /// Discrete control: time the rotation is withdrawn before the pair is
    /// taken, so that the arm has stopped rotating (the report's controller
    /// needed ≥ 10 ms for a command to take effect), s (default 0.05: with
    /// the default motors the residual rotation during the pair is below
    /// 2·10⁻³ rad/s).
    pub settle_time: f64,
    /// Largest pan/tilt rate the actuator accepts, rad/s; larger commands are
    /// scaled down keeping their direction (default 0.5).
    pub max_rotation_rate: f64,
    /// The run stops (`too_close`) when the camera comes this close to the
    /// floor, m (default 0.2).
    pub min_camera_height: f64,
    /// Spacing of the recorded normal-flow arrows, pixels (default 8).
    pub flow_arrow_step: usize,
    /// Place the scene where the initial optical axis meets the floor
    /// (default true); otherwise at the world origin.
    pub scene_at_gaze: bool,
}

impl Default for RobotLoopConfig {
    fn default() -> Self {
        Self {
            speed: 0.05,
            offset_deg: [20.0, 20.0],
            frame_interval: 0.1,
            control_period: 0.1,
            settle_time: 0.05,
            max_rotation_rate: 0.5,
            min_camera_height: 0.2,
            flow_arrow_step: 8,
            scene_at_gaze: true,
        }
    }
}

impl RobotLoopConfig {
    /// Checks speeds, offsets and periods.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("speed", self.speed)?;
        if self.speed > 2.0 {
            return Err(FieldError::new(
                "speed",
                format!("must be at most 2 m/s (got {})", self.speed),
            ));
        }
        for (i, v) in self.offset_deg.iter().enumerate() {
            let v = finite(&format!("offset_deg[{i}]"), *v)?;
            if v.abs() >= 90.0 {
                return Err(FieldError::new(
                    format!("offset_deg[{i}]"),
                    format!("must be within ±90° (got {v})"),
                ));
            }
        }
        positive("frame_interval", self.frame_interval)?;
        finite("control_period", self.control_period)?;
        if self.control_period < 0.0 {
            return Err(FieldError::new("control_period", "must be ≥ 0"));
        }
        finite("settle_time", self.settle_time)?;
        if self.settle_time < 0.0 {
            return Err(FieldError::new("settle_time", "must be ≥ 0"));
        }
        positive("max_rotation_rate", self.max_rotation_rate)?;
        finite("min_camera_height", self.min_camera_height)?;
        if self.flow_arrow_step == 0 {
            return Err(FieldError::new("flow_arrow_step", "must be ≥ 1"));
        }
        Ok(())
    }

    /// The translation direction in the world for an initial camera pose.
    pub fn translation_direction(&self, start: &Pose) -> DVec3 {
        let [pan, tilt] = self.offset_deg.map(f64::to_radians);
        let local = DQuat::from_rotation_y(pan) * DQuat::from_rotation_x(tilt) * DVec3::Z;
        start.rotation * local
    }
}

/// Everything the robot world needs from a scenario.
#[derive(Debug, Clone)]
pub struct RobotSetup<'a> {
    /// The arm.
    pub robot: &'a RobotConfig,
    /// The scene.
    pub scene: &'a SceneConfig,
    /// The estimator.
    pub estimator: &'a EstimatorConfig,
    /// Translation and timing.
    pub run: &'a RobotLoopConfig,
    /// Iterations, mode and convergence.
    pub control: &'a ControlConfig,
    /// Moving-object detection (§6.3), when enabled.
    pub detection: Option<&'a DetectionConfig>,
    /// Camera intrinsics.
    pub camera: Intrinsics,
    /// Directory relative URDF paths are resolved from.
    pub base_dir: &'a Path,
}

/// Why the robot world could not be set up.
#[derive(Debug)]
pub enum SetupError {
    /// A field of a section (dotted path including the section name).
    Field(FieldError),
    /// The URDF or the arm.
    Robot(RobotError),
}

impl From<RobotError> for SetupError {
    fn from(e: RobotError) -> Self {
        SetupError::Robot(e)
    }
}

/// The outcome of a robot run.
#[derive(Debug, Clone)]
pub struct RobotRun {
    /// One record per iteration.
    pub records: Vec<TickRecord>,
    /// Translation in the camera frame after the last iteration (m/s).
    pub final_translation: [f64; 3],
    /// True angle between optical axis and translation at the end, degrees.
    pub final_angle_deg: f64,
    /// How the run ended.
    pub status: RunStatus,
    /// Worst linear twist-tracking error of the drive over the run, m/s.
    pub max_linear_tracking_error: f64,
    /// Worst angular twist-tracking error of the drive over the run, rad/s.
    pub max_angular_tracking_error: f64,
    /// Lowest camera height above the floor, m.
    pub min_camera_height: f64,
    /// Final joint positions.
    pub final_joints: [f64; 6],
    /// Detection at the last iteration (when enabled).
    pub detection: Option<DetectionOutcome>,
}

/// What the detector found at one iteration, against the ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionOutcome {
    /// Metrics against the renderer's mask of the moving box.
    pub metrics: DetectionMetrics,
    /// Motion type of each detected region.
    pub labels: Vec<String>,
    /// The detected regions with the numbers behind their verdicts
    /// (divergence against the background's, residual flow).
    pub regions: Vec<Region>,
    /// Why detection failed, when it did.
    pub degeneracy: Option<&'static str>,
}

/// The simulated robot experiment, ready to run.
pub struct RobotExperiment {
    arm: RobotWorld,
    scene: Scene,
    renderer: Renderer,
    estimator: Estimator,
    frames: [Frame; 2],
    image_u8: Vec<u8>,
    arrows: Vec<([f32; 2], [f32; 2])>,
    link_poses: Vec<Pose>,
    pair_poses: [(Pose, Option<Pose>); 2],
    detector: Option<Detector>,
    gt_mask: Vec<u8>,
    segmentation: Vec<u8>,
    last_detection: Option<(DetectionMetrics, Option<&'static str>)>,
    velocity: DVec3,
    run: RobotLoopConfig,
    control: ControlConfig,
    camera: Intrinsics,
    /// Joint positions at the start of the run (after the arm settled).
    q_start: [f64; 6],
}

/// Moves every object of the scene by `offset` (the floor is unbounded in
/// practice, its texture is in world coordinates).
fn shift_scene(scene: &mut Scene, offset: DVec3) {
    for o in &mut scene.clutter {
        o.position += offset;
    }
    if let Some(b) = &mut scene.moving_box {
        b.start_pose.translation += offset;
        b.anchor_start += offset;
    }
}

impl RobotExperiment {
    /// Loads the arm, builds the scene in physics and renderer, and the estimator.
    pub fn new(s: &RobotSetup) -> Result<Self, SetupError> {
        fn field(sec: &'static str) -> impl Fn(FieldError) -> SetupError {
            move |e| SetupError::Field(e.in_section(sec))
        }
        s.run.validate().map_err(field("robot_loop"))?;
        s.estimator.validate().map_err(field("estimator"))?;
        let mut arm = RobotWorld::new(s.robot, s.base_dir)?;
        let start = arm.camera_pose();
        let mut scene = Scene::from_config(s.scene).map_err(field("scene"))?;
        if s.run.scene_at_gaze {
            let axis = start.optical_axis();
            if axis.z >= -1e-3 {
                return Err(SetupError::Field(FieldError::new(
                    "robot.q_start",
                    "the camera must look down at the floor at the start",
                )));
            }
            let t = -start.translation.z / axis.z;
            let hit = start.translation + axis * t;
            shift_scene(&mut scene, DVec3::new(hit.x, hit.y, 0.0));
        }
        arm.add_scene_props(&scene)?;
        let renderer = Renderer::new(s.camera, &scene)
            .map_err(|e| SetupError::Field(FieldError::new("scene", e.to_string())))?;
        let estimator =
            Estimator::new(s.camera, s.estimator.clone()).map_err(field("estimator"))?;
        let detector = match s.detection.filter(|d| d.enabled) {
            Some(d) => Some(Detector::new(s.camera, d.clone()).map_err(field("detection"))?),
            None => None,
        };
        let velocity = s.run.translation_direction(&start) * s.run.speed;
        let q_start = arm.joint_positions();
        Ok(Self {
            q_start,
            arm,
            scene,
            renderer,
            estimator,
            frames: [Frame::new(&s.camera), Frame::new(&s.camera)],
            image_u8: Vec::new(),
            arrows: Vec::new(),
            link_poses: Vec::new(),
            pair_poses: [(start, None); 2],
            detector,
            gt_mask: Vec::new(),
            segmentation: Vec::new(),
            last_detection: None,
            velocity,
            run: s.run.clone(),
            control: s.control.clone(),
            camera: s.camera,
        })
    }

    /// The arm.
    pub fn arm(&self) -> &RobotWorld {
        &self.arm
    }

    /// The scene as placed in the world.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The system's translation velocity in the world, m/s.
    pub fn velocity(&self) -> DVec3 {
        self.velocity
    }

    /// The last frame pair rendered.
    pub fn frames(&self) -> &[Frame; 2] {
        &self.frames
    }

    /// Camera and moving-box poses at which the last pair was rendered.
    pub fn pair_poses(&self) -> &[(Pose, Option<Pose>); 2] {
        &self.pair_poses
    }

    /// The estimator (its last derivatives, weights, normal flow).
    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }

    fn twist(&self, w: PanTilt) -> CameraTwist {
        CameraTwist {
            linear_world: self.velocity.to_array(),
            angular_camera: [w.a, w.b, 0.0],
        }
    }

    /// The true translation in the camera frame and the true angle.
    fn truth(&self, pose: &Pose) -> ([f64; 3], f64) {
        let t = pose.rotation.inverse() * self.velocity;
        let t = t.to_array();
        (t, angle_to_axis_deg(t))
    }

    /// Renders frame `i` from the arm's current camera pose.
    fn render(&mut self, i: usize) -> Result<Pose, RobotError> {
        let pose = self.arm.camera_pose();
        let b = self.arm.moving_box_pose();
        self.renderer
            .render(&pose, b.as_ref(), &mut self.frames[i])
            .map_err(|e| RobotError::BadCommand(format!("render: {e}")))?;
        self.pair_poses[i] = (pose, b);
        Ok(pose)
    }

    /// Puts the arm back at the run's start joint positions, at rest, for
    /// repeated trials and benchmarks without rebuilding the experiment
    /// (the renderer's textures, the estimator's buffers). The pulled box
    /// and the clock are not reset.
    pub fn restart_arm(&mut self) -> Result<(), RobotError> {
        self.arm.set_joint_positions(self.q_start)
    }

    /// Logs the static parts of the recording.
    pub fn log_static(&self, rec: &Recorder) {
        rec.log_scene(&self.scene.triangle_meshes());
        rec.log_robot_visuals(self.arm.link_visuals());
        rec.log_pinhole(&self.camera);
    }

    /// One iteration: (settle,) pair, estimate, law, command. Returns the
    /// record and the drive reports of its steps.
    pub fn iterate(
        &mut self,
        k: u32,
        law: &Law,
        rotation: &mut PanTilt,
        rec: Option<&Recorder>,
    ) -> Result<(TickRecord, [Option<StepReport>; 3]), RobotError> {
        let present = match self.control.mode {
            ControlMode::Continuous => *rotation,
            ControlMode::Discrete => PanTilt::ZERO,
        };
        let mut settle = None;
        if self.control.mode == ControlMode::Discrete
            && self.run.settle_time > 0.0
            && rotation.norm() > 0.0
        {
            settle = Some(
                self.arm
                    .step(self.twist(PanTilt::ZERO), self.run.settle_time)?,
            );
        }
        let t0 = self.arm.time();
        let pose0 = self.render(0)?;
        let step_pair = self
            .arm
            .step(self.twist(present), self.run.frame_interval)?;
        self.render(1)?;
        let (t, angle) = self.truth(&pose0);
        let mut r = TickRecord {
            iteration: k,
            sim_time: t0,
            translation: t,
            angle_deg: angle,
            foe_true: (t[2] > 0.0).then(|| [t[0] / t[2], t[1] / t[2]]),
            ..TickRecord::default()
        };
        let [f0, f1] = &self.frames;
        let est = self
            .estimator
            .estimate(&f0.gray, &f1.gray, self.run.frame_interval, present);
        let outcome = est.and_then(|e| {
            r.foe = e.foe.map(|f| [f.foe.x, f.foe.y]);
            if let Some(a) = e.affine {
                r.affine = Some(a.0);
                r.inv_tau = Some(a.inv_tau());
            }
            if let Observation::Foe(f) = e.observation {
                r.foe = Some([f.foe.x, f.foe.y]);
            }
            law.compute(&e.observation, *rotation)
        });
        let period = self.run.frame_interval + self.run.control_period;
        let w = match outcome {
            Ok(out) => {
                r.task = out.task;
                let w = out.command.velocity_after(*rotation, period);
                let n = w.norm();
                let max = self.run.max_rotation_rate;
                if n > max {
                    PanTilt::new(w.a * max / n, w.b * max / n)
                } else {
                    w
                }
            }
            Err(d) => {
                r.degeneracy = Some(d.code());
                PanTilt::ZERO
            }
        };
        r.rotation = w;
        *rotation = w;
        self.detect();
        if let Some(rec) = rec {
            self.log_iteration(rec, &r, &pose0);
        }
        let step_cmd = if self.run.control_period > 0.0 {
            self.arm.step(self.twist(w), self.run.control_period)?
        } else {
            step_pair
        };
        Ok((r, [settle, Some(step_pair), Some(step_cmd)]))
    }

    /// Runs the detector on the pair just estimated (same derivatives), with
    /// the FOE at the image centre (the aligned configuration), and scores it
    /// against the renderer's mask of the moving box in the second frame.
    fn detect(&mut self) {
        let Some(det) = &mut self.detector else {
            return;
        };
        let out = det.detect_with_derivatives(
            self.estimator.derivatives(),
            self.run.frame_interval,
            FocalPoint::new(0.0, 0.0),
        );
        self.frames[1].mask_into(MOVING_BOX_ID, &mut self.gt_mask);
        let m = metrics(det.labels(), &self.gt_mask);
        self.last_detection = Some((m, out.err().map(|d| d.code())));
    }

    /// The detection of the last iteration (region labels are built here,
    /// not per iteration).
    pub fn last_detection(&self) -> Option<DetectionOutcome> {
        let (det, (m, degeneracy)) = (self.detector.as_ref()?, self.last_detection.as_ref()?);
        Some(DetectionOutcome {
            metrics: *m,
            labels: region_labels(det.regions()),
            regions: det.regions().to_vec(),
            degeneracy: *degeneracy,
        })
    }

    fn log_detection(&mut self, rec: &Recorder) {
        let (Some(det), Some((metrics, _))) = (&self.detector, &self.last_detection) else {
            return;
        };
        // Fig. 16: the moving region rendered gray over the image.
        self.segmentation.clear();
        self.segmentation
            .extend(
                self.image_u8
                    .iter()
                    .zip(det.labels())
                    .map(|(&p, &l)| if l == 1 { 128 } else { p }),
            );
        rec.log_segmentation(&self.camera, &self.segmentation, det.regions(), metrics);
    }

    fn log_iteration(&mut self, rec: &Recorder, r: &TickRecord, pose0: &Pose) {
        rec.log_tick(r);
        self.frames[0].to_u8_into(&mut self.image_u8);
        rec.log_camera(pose0, &self.camera, &self.image_u8);
        self.log_detection(rec);
        self.estimator
            .normal_flow_arrows(self.run.flow_arrow_step, &mut self.arrows);
        rec.log_normal_flow(&self.arrows);
        let p = |f: Option<[f64; 2]>| f.map(|[x, y]| FocalPoint::new(x, y));
        rec.log_foe_points(&self.camera, p(r.foe), p(r.foe_true));
        rec.log_direction_arrows(pose0, self.velocity);
        if let Some(b) = self.arm.moving_box_pose() {
            rec.log_moving_box(&b);
        }
        self.arm.link_poses_into(&mut self.link_poses);
        rec.log_robot_pose(self.arm.link_visuals(), &self.link_poses);
        let (q, dq) = (self.arm.joint_positions(), self.arm.joint_velocities());
        for i in 0..6 {
            rec.log_joint(i, q[i], dq[i]);
        }
    }

    /// Runs the loop until a stop condition, calling `on_tick` after each
    /// iteration.
    pub fn run(
        &mut self,
        law: &Law,
        rec: Option<&Recorder>,
        mut on_tick: impl FnMut(&TickRecord, &Self),
    ) -> Result<RobotRun, RobotError> {
        let mut rotation = PanTilt::ZERO;
        let mut records = Vec::with_capacity(self.control.iterations as usize);
        let (mut lin, mut ang, mut min_h) = (0.0f64, 0.0f64, f64::INFINITY);
        let mut below = 0;
        let mut stop = None;
        for k in 0..self.control.iterations {
            let (r, reports) = self.iterate(k, law, &mut rotation, rec)?;
            on_tick(&r, self);
            records.push(r);
            for rep in reports.iter().flatten() {
                // The first sub-step after a command change carries the motor's
                // kick; the period mean is the tracking error of the drive.
                lin = lin.max(rep.mean_linear_error);
                ang = ang.max(rep.mean_angular_error);
                min_h = min_h.min(rep.min_camera_height);
                if let Some(j) = rep.limit_reached {
                    stop.get_or_insert(RunStatus::JointLimit(j));
                }
            }
            if min_h < self.run.min_camera_height {
                stop.get_or_insert(RunStatus::TooClose);
            }
            let (_, angle) = self.truth(&self.arm.camera_pose());
            below = if angle < self.control.converged_deg {
                below + 1
            } else {
                0
            };
            if stop.is_some()
                || (self.control.stop_when_converged && below >= self.control.converged_iterations)
            {
                break;
            }
        }
        let (t, final_angle_deg) = self.truth(&self.arm.camera_pose());
        let status = match stop {
            Some(s) => s,
            None => classify(&records, final_angle_deg, &self.control),
        };
        Ok(RobotRun {
            records,
            final_translation: t,
            final_angle_deg,
            status,
            max_linear_tracking_error: lin,
            max_angular_tracking_error: ang,
            min_camera_height: min_h,
            final_joints: self.arm.joint_positions(),
            detection: self.last_detection(),
        })
    }
}
