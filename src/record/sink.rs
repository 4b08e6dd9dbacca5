//! [`RecordingSink`]: the Rerun recording as a [`Sink`] of the control loop.
//!
//! The sink logs the per-iteration series of every world and, for the robot
//! world, the camera image, normal flow, FOE points, direction arrows, the
//! arm's link poses, joint series and the detection's segmentation. It owns
//! the scratch buffers those need, so that a tick allocates nothing that
//! outlives it.

use super::Recorder;
use crate::camera::{FocalPoint, Pose};
use crate::servo::{RunOutcome, Sink, TickRecord};
use crate::world::{KinematicWorld, RobotExperiment};

/// Records a run to a Rerun `.rrd` through a [`Recorder`].
pub struct RecordingSink {
    recorder: Recorder,
    image_u8: Vec<u8>,
    arrows: Vec<([f32; 2], [f32; 2])>,
    link_poses: Vec<Pose>,
    segmentation: Vec<u8>,
}

impl RecordingSink {
    /// A sink writing through `recorder`.
    pub fn new(recorder: Recorder) -> Self {
        Self {
            recorder,
            image_u8: Vec::new(),
            arrows: Vec::new(),
            link_poses: Vec::new(),
            segmentation: Vec::new(),
        }
    }

    /// The recorder.
    pub fn recorder(&self) -> &Recorder {
        &self.recorder
    }

    /// Gives the recorder back (to finish it).
    pub fn into_recorder(self) -> Recorder {
        self.recorder
    }

    /// Logs the end of the run: the final angle at the last iteration's time
    /// and the final status as an event.
    fn log_outcome(&self, outcome: &RunOutcome) {
        let n = outcome.records.len() as u32;
        self.recorder
            .set_time(n.saturating_sub(1), outcome.last_sim_time());
        self.recorder.log_final_angle(outcome.final_angle_deg);
        self.recorder.event(&format!(
            "final status: {}, final angle {:.4}°",
            outcome.status, outcome.final_angle_deg
        ));
    }
}

impl Sink<KinematicWorld> for RecordingSink {
    fn tick(&mut self, record: &TickRecord, _: &KinematicWorld) {
        self.recorder.log_tick(record);
    }

    fn finish(&mut self, outcome: &RunOutcome, _: &KinematicWorld) {
        self.log_outcome(outcome);
    }
}

impl Sink<RobotExperiment> for RecordingSink {
    fn start(&mut self, w: &RobotExperiment) {
        let rec = &self.recorder;
        rec.log_scene(&w.scene().triangle_meshes());
        rec.log_robot_visuals(w.arm().link_visuals());
        rec.log_pedestal(&w.arm().model().chain.base);
        rec.log_pinhole(w.camera());
        let c = w.arm().camera_pose().translation;
        rec.set_view_target([c.x, c.y, c.z]);
        if w.filter().is_some() {
            rec.log_filter_styles();
        }
    }

    fn tick(&mut self, r: &TickRecord, w: &RobotExperiment) {
        let rec = &self.recorder;
        let camera = w.camera();
        let pose0 = w.pair_poses()[0].0;
        rec.log_tick(r);
        if let Some(step) = w.filter().and_then(|f| f.last()) {
            rec.log_filter(step, &w.estimator().config().filter, r.iteration);
        }
        w.frames()[0].to_u8_into(&mut self.image_u8);
        rec.log_camera(&pose0, camera, &self.image_u8);
        if let (Some(det), Some(metrics)) = (w.detector(), w.detection_metrics()) {
            // Fig. 16: the moving region rendered gray over the image.
            self.segmentation.clear();
            self.segmentation
                .extend(
                    self.image_u8
                        .iter()
                        .zip(det.labels())
                        .map(|(&p, &l)| if l == 1 { 128 } else { p }),
                );
            rec.log_segmentation(camera, &self.segmentation, det.regions(), metrics);
            if let Some(tr) = w.tracker() {
                rec.log_tracks(tr, r.iteration);
            }
        }
        w.estimator()
            .normal_flow_arrows(w.loop_config().flow_arrow_step, &mut self.arrows);
        rec.log_normal_flow(&self.arrows);
        let p = |f: Option<[f64; 2]>| f.map(|[x, y]| FocalPoint::new(x, y));
        rec.log_foe_points(camera, p(r.foe), p(r.foe_true));
        rec.log_direction_arrows(&pose0, w.velocity());
        if let Some(b) = w.arm().moving_box_pose() {
            rec.log_moving_box(&b);
        }
        w.arm().link_poses_into(&mut self.link_poses);
        rec.log_robot_pose(w.arm().link_visuals(), &self.link_poses);
        let (q, dq) = (w.arm().joint_positions(), w.arm().joint_velocities());
        for i in 0..q.len() {
            rec.log_joint(i, q[i], dq[i]);
        }
    }

    fn finish(&mut self, outcome: &RunOutcome, _: &RobotExperiment) {
        self.log_outcome(outcome);
    }
}
