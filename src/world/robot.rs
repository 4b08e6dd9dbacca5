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
//! 3. ([`crate::servo::ControlLoop`]) compute the command with the same
//!    [`crate::control::Law`] as the kinematic world;
//! 4. apply translation + rotation for `control_period` through the arm's
//!    Jacobian and joint motors ([`crate::robot::RobotWorld`]).
//!
//! Steps 1–2 are [`World::observe`], step 4 [`World::apply`]; detection
//! (§6.3) runs on the pair's derivatives inside `observe`.
//!
//! The scene ([`crate::scene::Scene`]) is one description shared by the
//! physics (static clutter, the box pulled by a cord) and the renderer; it is
//! placed where the camera's optical axis meets the floor at the start.

use crate::camera::{Intrinsics, Pose};
use crate::detect::{
    metrics, region_labels, Background, DetectionConfig, DetectionMetrics, Detector, FoeSource,
    Region, Tracker,
};
use crate::error::{finite, positive, FieldError};
use crate::filter::ObservationFilter;
use crate::motion::{Estimate, Estimator, EstimatorConfig};
use crate::observation::{Degeneracy, ObservationKind, PanTilt};
use crate::render::{Frame, Renderer};
use crate::robot::{CameraTwist, RobotConfig, RobotError, RobotModel, RobotWorld, StepReport};
use crate::scene::{Scene, SceneConfig, SceneQuery, MOVING_BOX_ID};
use crate::servo::{ControlMode, Observed, Truth, World, WorldError, WorldStop};
use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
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
        // Every period is simulated in physics sub-steps: bounded below by
        // the smallest time step and above by what one drive step accepts.
        let (min, max) = (
            crate::scenario::budget::MIN_TIME_STEP,
            crate::scenario::budget::MAX_PERIOD,
        );
        let v = positive("frame_interval", self.frame_interval)?;
        if !(min..=max).contains(&v) {
            return Err(FieldError::new(
                "frame_interval",
                format!("must be between {min} s and {max} s (got {v:?})"),
            ));
        }
        for (f, v) in [
            ("control_period", self.control_period),
            ("settle_time", self.settle_time),
        ] {
            let v = finite(f, v)?;
            if v != 0.0 && !(min..=max).contains(&v) {
                return Err(FieldError::new(
                    f,
                    format!("must be 0 or between {min} s and {max} s (got {v:?})"),
                ));
            }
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
    /// Moving-object detection (§6.3), when enabled.
    pub detection: Option<&'a DetectionConfig>,
    /// Camera intrinsics.
    pub camera: Intrinsics,
    /// Directory relative URDF paths are resolved from.
    pub base_dir: &'a Path,
    /// The robot as validation loaded and placed it.
    pub model: &'a RobotModel,
    /// The start pose validation solved and checked (chain order).
    pub q_start: &'a [f64],
}

/// The error of a start pose whose camera does not look down at the floor
/// (the scene is placed where the optical axis meets it).
pub fn looking_down_error() -> FieldError {
    FieldError::new(
        "robot.q_start",
        "the camera must look down at the floor at the start (robot_loop.scene_at_gaze)",
    )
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

/// The robot world's own figures of a run (`run --json`).
#[derive(Debug, Clone, PartialEq)]
pub struct RobotReport {
    /// Worst linear twist-tracking error of the drive over the run, m/s.
    pub max_linear_tracking_error: f64,
    /// Worst angular twist-tracking error of the drive over the run, rad/s.
    pub max_angular_tracking_error: f64,
    /// Lowest camera height above the floor, m.
    pub min_camera_height: f64,
    /// Final joint positions, chain order.
    pub final_joints: Vec<f64>,
    /// Final `world_from_optical` pose of the camera.
    pub final_camera_pose: Pose,
    /// When the run stopped on a joint limit: which joint, and where.
    pub joint_limit: Option<JointLimitStop>,
    /// Detection at the last iteration (when enabled).
    pub detection: Option<DetectionOutcome>,
}

/// Where a run that reached a joint limit stood: the joint, how far the
/// camera was from alignment and how much travel each joint had left.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointLimitStop {
    /// Index of the joint on the chain.
    pub index: usize,
    /// Its URDF name.
    pub joint: String,
    /// Its position when the run stopped (m or rad).
    pub position: f64,
    /// The limit it reached (m or rad).
    pub limit: f64,
    /// Angle between the optical axis and the translation then, degrees.
    pub alignment_deg: f64,
    /// Simulated time of the stop, s.
    pub time: f64,
    /// Travel left to each joint's limits, `[to lower, to upper]` (m or
    /// rad, ≥ 0), by joint name.
    pub travel_left: BTreeMap<String, [f64; 2]>,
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
    /// The FOE the pixels were tested against, pixels (`None` when
    /// detection failed).
    pub foe_px: Option<[f64; 2]>,
}

/// The simulated robot experiment, ready to run.
pub struct RobotExperiment {
    arm: RobotWorld,
    /// The arm and props as built and settled: every run starts from a copy
    /// (see [`RobotExperiment::restart`]).
    pristine: RobotWorld,
    /// What the build depended on ([`RobotExperiment::reuse_key`]).
    key: String,
    scene: Scene,
    /// The scene as parry shapes, for the true depth along the optical axis.
    scene_query: SceneQuery,
    renderer: Renderer,
    estimator: Estimator,
    frames: [Frame; 2],
    pair_poses: [(Pose, Option<Pose>); 2],
    detector: Option<Detector>,
    /// Regions tracked across pairs (`[detection.tracking]`).
    tracker: Option<Tracker>,
    /// Pairs detected in this run (the tracker's iteration).
    pairs_detected: u32,
    region_ious: Vec<Option<f64>>,
    iou_counts: Vec<[usize; 2]>,
    gt_mask: Vec<u8>,
    last_detection: Option<(DetectionMetrics, Result<[f64; 2], &'static str>)>,
    velocity: DVec3,
    run: RobotLoopConfig,
    camera: Intrinsics,
    /// The rotation held since the last command.
    rotation: PanTilt,
    /// Drive figures accumulated over the run.
    max_linear_error: f64,
    max_angular_error: f64,
    min_height: f64,
    /// First joint that reached its limit.
    limit_reached: Option<usize>,
    /// Where the run stood when that happened.
    limit_stop: Option<JointLimitStop>,
    /// Joint positions at the start of the run (after the arm settled).
    q_start: Vec<f64>,
    /// The temporal filter between estimator and law (`[estimator.filter]`).
    filter: Option<ObservationFilter>,
}

/// The filter of `[estimator.filter]`, when enabled.
fn filter_of(e: &EstimatorConfig) -> Option<ObservationFilter> {
    e.filter.enabled.then(|| ObservationFilter::new(&e.filter))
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

/// The tracker of a setup whose detection and tracking are enabled.
fn make_tracker(s: &RobotSetup) -> Option<Tracker> {
    let d = s.detection.filter(|d| d.enabled && d.tracking.enabled)?;
    let t = crate::detect::track::Thresholds {
        ratio: d.verdict.divergence_ratio,
        min_difference: d.verdict.min_divergence_difference,
    };
    Some(Tracker::new(s.camera, d.tracking.clone(), t))
}

impl RobotExperiment {
    /// Loads the arm, builds the scene in physics and renderer, and the estimator.
    pub fn new(s: &RobotSetup) -> Result<Self, SetupError> {
        fn field(sec: &'static str) -> impl Fn(FieldError) -> SetupError {
            move |e| SetupError::Field(e.in_section(sec))
        }
        s.run.validate().map_err(field("robot_loop"))?;
        s.estimator.validate().map_err(field("estimator"))?;
        let mut arm = RobotWorld::from_parts(s.robot, s.model.clone(), s.q_start.to_vec())?;
        let start = arm.camera_pose();
        let mut scene = Scene::from_config(s.scene).map_err(field("scene"))?;
        if s.run.scene_at_gaze {
            let axis = start.optical_axis();
            if axis.z >= -1e-3 {
                return Err(SetupError::Field(looking_down_error()));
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
        let tracker = make_tracker(s);
        let velocity = s.run.translation_direction(&start) * s.run.speed;
        let q_start = arm.joint_positions();
        let scene_query = SceneQuery::new(&scene);
        // Every run, first or reused, starts from a copy of the built world.
        let pristine = arm;
        let arm = pristine.clone();
        Ok(Self {
            key: Self::reuse_key(s),
            pristine,
            q_start,
            scene_query,
            arm,
            scene,
            renderer,
            estimator,
            frames: [Frame::new(&s.camera), Frame::new(&s.camera)],
            pair_poses: [(start, None); 2],
            detector,
            tracker,
            pairs_detected: 0,
            region_ious: Vec::with_capacity(16),
            iou_counts: Vec::with_capacity(16),
            gt_mask: Vec::new(),
            last_detection: None,
            velocity,
            run: s.run.clone(),
            camera: s.camera,
            rotation: PanTilt::ZERO,
            max_linear_error: 0.0,
            max_angular_error: 0.0,
            min_height: f64::INFINITY,
            limit_reached: None,
            limit_stop: None,
            filter: filter_of(s.estimator),
        })
    }

    /// What building an experiment depends on beyond what
    /// [`RobotExperiment::restart`] can change: the arm, the scene (but its
    /// sensor noise), the camera, where relative paths start and whether the
    /// scene is placed at the gaze. Two setups with the same key give the
    /// same built world.
    pub fn reuse_key(s: &RobotSetup) -> String {
        let mut scene = s.scene.clone();
        scene.noise_sigma = 0.0;
        serde_json::json!({
            "robot": s.robot,
            "scene": scene,
            "camera": [s.camera.width, s.camera.height, s.camera.fx, s.camera.fy, s.camera.cx, s.camera.cy],
            "base_dir": s.base_dir,
            "scene_at_gaze": s.run.scene_at_gaze,
        })
        .to_string()
    }

    /// Whether [`RobotExperiment::restart`] can run setup `s`.
    pub fn can_restart(&self, s: &RobotSetup) -> bool {
        self.key == Self::reuse_key(s)
    }

    /// Starts a new run of setup `s` (same [`RobotExperiment::reuse_key`])
    /// on this experiment: the arm and props copied back from the built
    /// world, the translation, loop timing, sensor noise, estimator and
    /// detector of `s`, every per-run figure cleared. The renderer's
    /// textures, the scene and its ray-cast shapes are kept. The run gives
    /// the numbers a freshly built experiment gives (tested).
    pub fn restart(&mut self, s: &RobotSetup) -> Result<(), SetupError> {
        fn field(sec: &'static str) -> impl Fn(FieldError) -> SetupError {
            move |e| SetupError::Field(e.in_section(sec))
        }
        if !self.can_restart(s) {
            return Err(SetupError::Field(FieldError::new(
                "robot",
                "restart needs the arm, scene and camera the experiment was built with",
            )));
        }
        s.run.validate().map_err(field("robot_loop"))?;
        s.estimator.validate().map_err(field("estimator"))?;
        self.estimator =
            Estimator::new(s.camera, s.estimator.clone()).map_err(field("estimator"))?;
        self.detector = match s.detection.filter(|d| d.enabled) {
            Some(d) => Some(Detector::new(s.camera, d.clone()).map_err(field("detection"))?),
            None => None,
        };
        self.tracker = make_tracker(s);
        self.pairs_detected = 0;
        self.arm.clone_from(&self.pristine);
        self.renderer.set_noise_sigma(s.scene.noise_sigma);
        self.scene.noise_sigma = s.scene.noise_sigma;
        self.renderer.set_frame_index(0);
        let start = self.arm.camera_pose();
        self.velocity = s.run.translation_direction(&start) * s.run.speed;
        self.run = s.run.clone();
        self.pair_poses = [(start, None); 2];
        self.gt_mask.clear();
        self.last_detection = None;
        self.rotation = PanTilt::ZERO;
        self.max_linear_error = 0.0;
        self.max_angular_error = 0.0;
        self.min_height = f64::INFINITY;
        self.limit_reached = None;
        self.limit_stop = None;
        self.filter = filter_of(s.estimator);
        Ok(())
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

    /// The observation filter (`[estimator.filter]`), when enabled: its
    /// last step (raw and filtered estimate, innovation) and counts.
    pub fn filter(&self) -> Option<&ObservationFilter> {
        self.filter.as_ref()
    }

    /// Propagates the filter over `dt` seconds of rotation at `w`.
    fn predict(&mut self, w: PanTilt, dt: f64) {
        if let Some(f) = &mut self.filter {
            f.predict(w, dt);
        }
    }

    fn twist(&self, w: PanTilt) -> CameraTwist {
        CameraTwist {
            linear_world: self.velocity.to_array(),
            angular_camera: [w.a, w.b, 0.0],
        }
    }

    /// The truth at a camera pose: the translation in the camera frame.
    fn truth_at(&self, pose: &Pose, box_pose: Option<&Pose>) -> Truth {
        Truth {
            depth: self.scene_query.distance_along(
                pose.translation,
                pose.optical_axis(),
                box_pose,
                100.0,
            ),
            translation: (pose.rotation.inverse() * self.velocity).to_array(),
            camera_pose: *pose,
        }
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

    /// The camera intrinsics.
    pub fn camera(&self) -> &Intrinsics {
        &self.camera
    }

    /// The detector, when detection is enabled.
    pub fn detector(&self) -> Option<&Detector> {
        self.detector.as_ref()
    }

    /// The region tracker, when detection and `[detection.tracking]` are on.
    pub fn tracker(&self) -> Option<&Tracker> {
        self.tracker.as_ref()
    }

    /// Metrics of the last detection against the renderer's mask.
    pub fn detection_metrics(&self) -> Option<&DetectionMetrics> {
        self.last_detection.as_ref().map(|(m, _)| m)
    }

    /// The loop's timing and translation settings.
    pub fn loop_config(&self) -> &RobotLoopConfig {
        &self.run
    }

    /// Puts the arm back at the run's start joint positions, at rest, for
    /// repeated trials and benchmarks without rebuilding the experiment
    /// (the renderer's textures, the estimator's buffers). The pulled box
    /// and the clock are not reset; the drive figures, the joint-limit
    /// stop, the filter and the region tracks are.
    pub fn restart_arm(&mut self) -> Result<(), RobotError> {
        self.rotation = PanTilt::ZERO;
        self.limit_reached = None;
        self.limit_stop = None;
        self.min_height = f64::INFINITY;
        self.max_linear_error = 0.0;
        self.max_angular_error = 0.0;
        if let Some(f) = &mut self.filter {
            f.reset();
        }
        if let Some(t) = &mut self.tracker {
            t.reset();
        }
        self.pairs_detected = 0;
        self.arm.set_joint_positions(&self.q_start)
    }

    /// Folds one drive step's report into the run's figures. The first
    /// sub-step after a command change carries the motor's kick; the period
    /// mean is the tracking error of the drive.
    fn note(&mut self, rep: &StepReport) {
        self.max_linear_error = self.max_linear_error.max(rep.mean_linear_error);
        self.max_angular_error = self.max_angular_error.max(rep.mean_angular_error);
        self.min_height = self.min_height.min(rep.min_camera_height);
        if let (Some(j), None) = (rep.limit_reached, self.limit_reached) {
            self.limit_reached = Some(j);
            self.limit_stop = Some(self.limit_stop_at(j));
        }
    }

    fn step(&mut self, w: PanTilt, duration: f64) -> Result<(), WorldError> {
        let rep = self
            .arm
            .step(self.twist(w), duration)
            .map_err(|e| WorldError(format!("robot run failed: {e}")))?;
        self.note(&rep);
        Ok(())
    }

    /// Runs the detector on the pair just estimated (same derivatives)
    /// against the background motion of that estimate (its FOE and the
    /// rotation `present` during the pair, `[detection.foe]`; or the image
    /// centre with `source = "centre"`), and scores it against the
    /// renderer's mask of the moving box in the second frame. A failed
    /// estimate or an FOE at infinity is the detection's degeneracy. Then
    /// feeds the regions, taken at `time`, to the tracker.
    fn detect(&mut self, est: Result<&Estimate, &Degeneracy>, present: PanTilt, time: f64) {
        let Some(det) = &mut self.detector else {
            return;
        };
        let f = &det.config().foe;
        let bg = match f.source {
            FoeSource::Centre => Ok(Background::CENTRE),
            FoeSource::Estimated => est.map_err(|d| d.clone()).and_then(|e| {
                Background::from_estimate(
                    e,
                    self.estimator.config().method,
                    present,
                    f.max_distance,
                )
            }),
        };
        if bg.is_err() {
            det.clear();
        }
        let out = bg.and_then(|bg| {
            det.detect_background(self.estimator.derivatives(), self.run.frame_interval, &bg)
        });
        self.frames[1].mask_into(MOVING_BOX_ID, &mut self.gt_mask);
        let m = metrics(det.labels(), &self.gt_mask);
        let cam = self.camera;
        let foe_px = out
            .map(|s| {
                let p = cam.to_pixel(crate::camera::FocalPoint::new(s.foe[0], s.foe[1]));
                [p.u, p.v]
            })
            .map_err(|d| d.code());
        self.last_detection = Some((m, foe_px));
        if let Some(tr) = &mut self.tracker {
            let samples = det.region_samples();
            let (_, w, h) = samples;
            crate::detect::track::region_ious(
                &self.camera,
                samples,
                det.regions().len(),
                &self.gt_mask,
                &mut self.iou_counts,
                &mut self.region_ious,
            );
            let grid = crate::detect::track::grid_box(&self.camera, w, h);
            tr.update(
                self.pairs_detected,
                time,
                det.regions(),
                &self.region_ious,
                &grid,
            );
        }
        self.pairs_detected += 1;
    }

    /// The detection of the last iteration (region labels are built here,
    /// not per iteration).
    pub fn last_detection(&self) -> Option<DetectionOutcome> {
        let (det, (m, outcome)) = (self.detector.as_ref()?, self.last_detection.as_ref()?);
        Some(DetectionOutcome {
            metrics: *m,
            labels: region_labels(det.regions()),
            regions: det.regions().to_vec(),
            degeneracy: outcome.as_ref().err().copied(),
            foe_px: outcome.as_ref().ok().copied(),
        })
    }

    /// The joint-limit record of joint `j` now (once per run).
    fn limit_stop_at(&self, j: usize) -> JointLimitStop {
        let q = self.arm.joint_positions();
        let limits = self.arm.joint_limits();
        let names = self.arm.joint_names();
        let pose = self.arm.camera_pose();
        let axis = pose.optical_axis();
        let dir = self.velocity.normalize_or_zero();
        let alignment_deg = axis.dot(dir).clamp(-1.0, 1.0).acos().to_degrees();
        let (lo, hi) = limits[j];
        JointLimitStop {
            index: j,
            joint: names[j].clone(),
            position: q[j],
            limit: if (q[j] - lo).abs() < (hi - q[j]).abs() {
                lo
            } else {
                hi
            },
            alignment_deg,
            time: self.arm.time(),
            travel_left: names
                .iter()
                .zip(q.iter().zip(limits))
                .map(|(n, (&qk, &(lo, hi)))| (n.clone(), [(qk - lo).max(0.0), (hi - qk).max(0.0)]))
                .collect(),
        }
    }

    /// The robot world's figures of the run so far.
    pub fn report(&self) -> RobotReport {
        RobotReport {
            max_linear_tracking_error: self.max_linear_error,
            max_angular_tracking_error: self.max_angular_error,
            min_camera_height: self.min_height,
            final_joints: self.arm.joint_positions(),
            final_camera_pose: self.arm.camera_pose(),
            joint_limit: self.limit_stop.clone(),
            detection: self.last_detection(),
        }
    }
}

impl World for RobotExperiment {
    fn delivers(&self) -> Option<ObservationKind> {
        Some(self.estimator.config().method.delivers())
    }

    /// (Settle,) render the pair, estimate, detect.
    fn observe(
        &mut self,
        _needs: ObservationKind,
        present: PanTilt,
        mode: ControlMode,
    ) -> Result<Observed, WorldError> {
        let failed = |e: RobotError| WorldError(format!("robot run failed: {e}"));
        if mode == ControlMode::Discrete && self.run.settle_time > 0.0 && self.rotation.norm() > 0.0
        {
            self.step(PanTilt::ZERO, self.run.settle_time)?;
            self.predict(PanTilt::ZERO, self.run.settle_time);
        }
        let t0 = self.arm.time();
        let pose0 = self.render(0).map_err(failed)?;
        self.arm.allow_free_roll(false);
        let pair = self.step(present, self.run.frame_interval);
        self.arm.allow_free_roll(true);
        pair?;
        self.render(1).map_err(failed)?;
        let [f0, f1] = &self.frames;
        let est = self
            .estimator
            .estimate(&f0.gray, &f1.gray, self.run.frame_interval, present);
        let foe = est.as_ref().ok().and_then(|e| e.foe.map(|f| f.foe));
        self.detect(est.as_ref(), present, t0);
        // The filter's state is at the middle of the previous pair plus
        // what `apply` propagated: bring it to the middle of this one,
        // fold the measurement in, then on to the end of the pair.
        let half = 0.5 * self.run.frame_interval;
        let observation = match &mut self.filter {
            Some(f) => {
                f.predict(present, half);
                let o = f.observe(est, present);
                f.predict(present, half);
                o
            }
            None => est.map(|e| e.observation),
        };
        Ok(Observed {
            sim_time: t0,
            truth: self.truth_at(&pose0, self.pair_poses[0].1.as_ref()),
            observation,
            foe,
        })
    }

    fn command_period(&self) -> f64 {
        self.run.frame_interval + self.run.control_period
    }

    fn max_rotation_rate(&self) -> Option<f64> {
        Some(self.run.max_rotation_rate)
    }

    fn apply(&mut self, w: PanTilt) -> Result<(), WorldError> {
        self.rotation = w;
        if self.run.control_period > 0.0 {
            self.step(w, self.run.control_period)?;
            self.predict(w, self.run.control_period);
        }
        Ok(())
    }

    fn truth(&self) -> Truth {
        self.truth_at(&self.arm.camera_pose(), self.arm.moving_box_pose().as_ref())
    }

    fn stop(&self) -> Option<WorldStop> {
        if let Some(j) = self.limit_reached {
            return Some(WorldStop::JointLimit(j));
        }
        (self.min_height < self.run.min_camera_height).then_some(WorldStop::TooClose)
    }

    fn summary(&self) -> BTreeMap<String, serde_json::Value> {
        let r = self.report();
        let mut extra = BTreeMap::new();
        extra.insert(
            "max_twist_error_linear".into(),
            serde_json::json!(r.max_linear_tracking_error),
        );
        extra.insert(
            "max_twist_error_angular".into(),
            serde_json::json!(r.max_angular_tracking_error),
        );
        extra.insert(
            "min_camera_height".into(),
            serde_json::json!(r.min_camera_height),
        );
        extra.insert("final_joints".into(), serde_json::json!(r.final_joints));
        let p = &r.final_camera_pose;
        let q = p.rotation;
        extra.insert(
            "final_camera_pose".into(),
            serde_json::json!({
                "position": p.translation.to_array(),
                "quat_xyzw": [q.x, q.y, q.z, q.w],
            }),
        );
        extra.insert(
            "joint_names".into(),
            serde_json::json!(self.arm.joint_names()),
        );
        if let Some(stop) = &r.joint_limit {
            extra.insert("joint_limit".into(), serde_json::json!(stop));
        }
        if let Some(f) = &self.filter {
            extra.insert("filter".into(), serde_json::json!(f.counts()));
        }
        if let Some(d) = &r.detection {
            extra.insert(
                "detection".into(),
                serde_json::json!({
                    "iou": d.metrics.iou,
                    "false_positive_fraction": d.metrics.false_positive_fraction,
                    "labels": d.labels,
                    "regions": d.regions,
                    "recall": d.metrics.recall,
                    "precision": d.metrics.precision,
                    "status": d.degeneracy.unwrap_or("ok"),
                    "foe_px": d.foe_px,
                }),
            );
            if let (Some(tr), Some(serde_json::Value::Object(o))) =
                (&self.tracker, extra.get_mut("detection"))
            {
                o.insert("tracks".into(), serde_json::json!(tr.reports()));
            }
        }
        extra
    }
}
