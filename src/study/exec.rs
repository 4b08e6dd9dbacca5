//! Running one case on a worker: the scenario of the case, its world (a
//! robot experiment is reused between cases with the same arm, scene and
//! camera), the one control loop with no sink, and its [`Row`].

use super::plan::{CaseSpec, Plan};
use super::row::{Row, WITHIN_DEG};
use crate::run::{build_world, robot_setup, BuiltWorld};
use crate::scenario::{validate, LoadedScenario, ValidatedScenario, WorldKind};
use crate::servo::{ControlLoop, RunOutcome, World};
use crate::world::{RobotExperiment, SetupError};
use std::time::Instant;

/// A worker's state between cases: the last robot experiment it built.
#[derive(Default)]
pub struct Worker {
    robot: Option<Box<RobotExperiment>>,
    /// Experiments built (not reused) so far.
    pub builds: u64,
    /// Cases that reused an experiment.
    pub reuses: u64,
}

/// The simulated time from which the angle stays below [`WITHIN_DEG`] to
/// the end of the run (none when it ends above).
pub fn time_to_within(o: &RunOutcome) -> Option<f64> {
    if o.final_angle_deg >= WITHIN_DEG {
        return None;
    }
    let end = o.records.len();
    let k = o
        .records
        .iter()
        .rposition(|r| r.angle_deg >= WITHIN_DEG)
        .map_or(0, |i| i + 1);
    Some(if k < end {
        o.records[k].sim_time
    } else {
        // Only the final angle (after the last tick) is below.
        o.records.last().map_or(0.0, |r| r.sim_time)
    })
}

/// A row for case `case` with nothing run yet (`status = "error"`).
pub fn empty_row(plan: &Plan, case: &CaseSpec) -> Row {
    Row {
        case_id: case.index,
        group: plan.group(case),
        sample: case.sample,
        repeat: case.repeat,
        values: case.values.clone(),
        law: String::new(),
        mode: String::new(),
        world: String::new(),
        status: "error".into(),
        converged: false,
        initial_angle_deg: None,
        final_angle_deg: None,
        iterations: None,
        time_to_2deg_s: None,
        tau_c_s: None,
        degenerate_iterations: None,
        max_twist_error_linear: None,
        max_twist_error_angular: None,
        wall_time_s: 0.0,
        error: None,
    }
}

impl Worker {
    /// Forgets the cached experiment (after a panic its state is unknown).
    pub fn forget(&mut self) {
        self.robot = None;
    }

    /// Runs case `index` of `plan` and returns its row. A refused
    /// combination or a failed run is a row with `status = "error"`.
    pub fn run_case(&mut self, plan: &Plan, index: u64) -> Row {
        let t0 = Instant::now();
        let (case, scenario) = plan.case_and_scenario(index);
        let mut row = empty_row(plan, &case);
        if let Err(e) = scenario.and_then(|sc| self.run_into(sc, &mut row)) {
            row.status = "error".into();
            row.error = Some(e);
        }
        row.wall_time_s = t0.elapsed().as_secs_f64();
        row
    }

    fn run_into(&mut self, loaded: LoadedScenario, row: &mut Row) -> Result<(), String> {
        let sc = &loaded.scenario;
        row.law = sc.law.name.name().to_string();
        row.mode = format!("{:?}", sc.control.mode).to_lowercase();
        row.world = format!("{:?}", sc.scenario.world).to_lowercase();
        let v = validate(loaded).map_err(|e| e.to_string())?;
        let outcome = match v.scenario().scenario.world {
            WorldKind::Kinematic => match build_world(&v).map_err(|e| e.to_string())? {
                BuiltWorld::Kinematic(mut w) => self.run_loop(&v, &mut w)?,
                BuiltWorld::Robot(_) => {
                    unreachable!("a kinematic scenario builds a kinematic world")
                }
            },
            WorldKind::Robot => {
                let setup = robot_setup(&v).ok_or("the robot was not validated")?;
                let reuse = self.robot.as_ref().is_some_and(|e| e.can_restart(&setup));
                if reuse {
                    let exp = self.robot.as_mut().expect("checked");
                    exp.restart(&setup).map_err(|e| match e {
                        SetupError::Field(f) => f.to_string(),
                        SetupError::Robot(r) => r.to_string(),
                    })?;
                    self.reuses += 1;
                } else {
                    self.robot = None;
                    let BuiltWorld::Robot(exp) = build_world(&v).map_err(|e| e.to_string())? else {
                        unreachable!("a robot scenario builds a robot world")
                    };
                    self.robot = Some(exp);
                    self.builds += 1;
                }
                let mut exp = self.robot.take().expect("just set");
                let out = self.run_loop(&v, exp.as_mut());
                let r = exp.report();
                row.max_twist_error_linear = Some(r.max_linear_tracking_error);
                row.max_twist_error_angular = Some(r.max_angular_tracking_error);
                self.robot = Some(exp);
                out?
            }
        };
        row.status = outcome.status.to_string();
        row.converged = outcome.status.converged();
        row.initial_angle_deg = outcome.records.first().map(|r| r.angle_deg);
        row.final_angle_deg = Some(outcome.final_angle_deg).filter(|a| a.is_finite());
        row.iterations = Some(outcome.records.len() as u32);
        row.time_to_2deg_s = time_to_within(&outcome);
        row.tau_c_s = outcome.records.first().and_then(|r| r.tau_c_true);
        row.degenerate_iterations = Some(outcome.degenerate_iterations() as u32);
        Ok(())
    }

    fn run_loop<W: World>(&self, v: &ValidatedScenario, w: &mut W) -> Result<RunOutcome, String> {
        ControlLoop::new(v.law(), &v.scenario().control)
            .run(w, &mut ())
            .map_err(|e| e.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::file::{parse_sweep, LoadedSweep};

    pub(crate) fn plan_of(text: &str) -> Plan {
        let file = parse_sweep(text, "test.toml").unwrap();
        Plan::new(LoadedSweep {
            file,
            source: "test.toml".into(),
            base_dir: std::env::temp_dir(),
            text: text.into(),
        })
        .unwrap()
    }

    fn same(a: &Row, b: &Row) {
        let mut b = b.clone();
        b.wall_time_s = a.wall_time_s;
        assert_eq!(a, &b);
    }

    /// A worker that reuses its experiment gives, case for case, the rows
    /// of fresh experiments, whatever ran before (noise, offsets, laws,
    /// estimators and detection differ between the cases).
    #[test]
    fn reused_experiment_gives_fresh_numbers() {
        let plan = plan_of(
            r#"
[sweep]
name = "reuse"
base = "robot-vel22-moving-box"
seed = 3
samples = 2
set = { "control.iterations" = 6, "control.stop_when_converged" = false }
[[grid]]
fields = ["estimator.method", "law.name", "scene.noise_sigma"]
values = [["foe", "foe", 0.0], ["robust", "vel22", 3.0], ["affine", "vel20", 1.0]]
[[random]]
field = "robot_loop.offset_deg"
misalignment_deg = [5.0, 40.0]
"#,
        );
        let mut reused = Worker::default();
        let rows: Vec<Row> = (0..plan.len()).map(|i| reused.run_case(&plan, i)).collect();
        assert_eq!(reused.builds, 1, "one build, then restarts");
        assert_eq!(reused.reuses, plan.len() - 1);
        // In reverse order, each on a fresh worker.
        for i in (0..plan.len()).rev() {
            let fresh = Worker::default().run_case(&plan, i);
            assert!(fresh.error.is_none(), "{:?}", fresh.error);
            same(&rows[i as usize], &fresh);
        }
        // The rows differ between cases (the test would pass on constants).
        let finals: std::collections::BTreeSet<u64> = rows
            .iter()
            .map(|r| r.final_angle_deg.unwrap().to_bits())
            .collect();
        assert_eq!(finals.len(), rows.len());
    }

    #[test]
    fn refused_combination_is_an_error_row() {
        let plan = plan_of(
            r#"
[sweep]
name = "bad"
base = "robot-foe"
[[grid]]
field = "law.name"
values = ["foe", "vel22"]
"#,
        );
        let mut w = Worker::default();
        let ok = w.run_case(&plan, 0);
        let bad = w.run_case(&plan, 1);
        assert!(ok.error.is_none());
        assert_eq!(bad.status, "error");
        let e = bad.error.unwrap();
        assert!(e.contains("estimator.method"), "{e}");
        assert_eq!(bad.law, "vel22");
    }

    #[test]
    fn time_to_within_is_from_the_last_crossing() {
        let plan = plan_of(
            r#"
[sweep]
name = "k"
base = "paper-fig10-vel22"
"#,
        );
        let row = Worker::default().run_case(&plan, 0);
        assert!(row.converged);
        let t = row.time_to_2deg_s.unwrap();
        assert!(t > 0.0 && t < row.iterations.unwrap() as f64, "{t}");
    }
}
