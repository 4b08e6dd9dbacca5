//! [`ControlLoop`]: the one loop of every run, kinematic or robot.

use super::WorldError;
use super::{classify, ControlConfig, ControlMode, RunStatus, Sink, TickRecord, World, WorldStop};
use crate::control::Law;
use crate::observation::{Observation, PanTilt};

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutcome {
    /// One record per iteration.
    pub records: Vec<TickRecord>,
    /// Translation in the camera frame after the last iteration.
    pub final_translation: [f64; 3],
    /// True angle between optical axis and translation at the end, degrees.
    pub final_angle_deg: f64,
    /// How the run ended.
    pub status: RunStatus,
}

impl RunOutcome {
    /// Iterations whose observation was degenerate.
    pub fn degenerate_iterations(&self) -> usize {
        self.records
            .iter()
            .filter(|r| r.degeneracy.is_some())
            .count()
    }

    /// Simulated time at the start of the last iteration (0 for no iteration).
    pub fn last_sim_time(&self) -> f64 {
        self.records.last().map_or(0.0, |r| r.sim_time)
    }
}

/// The control loop: law, configuration and the loop's own state.
///
/// One tick ([`ControlLoop::tick`]):
/// 1. the rotation present during the observation is the one held since the
///    last tick (continuous control) or none (discrete control, §6.2.2);
/// 2. the world observes ([`World::observe`]);
/// 3. the law computes its command ([`Law::compute`]); an acceleration is
///    integrated over [`World::command_period`], a rate above
///    [`World::max_rotation_rate`] is scaled down; a degenerate observation
///    is recorded and the rotation withdrawn;
/// 4. the sink receives the tick; the world holds the command for one control
///    period ([`World::apply`]);
/// 5. the run stops when the world stops it ([`World::stop`]) or, with
///    `stop_when_converged`, as soon as the run would be classified
///    converged (the angle now and the last `converged_iterations` − 1
///    observed angles below `converged_deg`).
///
/// Records are kept in a vector reserved for `iterations` ticks: a tick does
/// not allocate.
#[derive(Debug, Clone)]
pub struct ControlLoop {
    law: Law,
    cfg: ControlConfig,
    rotation: PanTilt,
    records: Vec<TickRecord>,
    stop: Option<RunStatus>,
    done: bool,
}

impl ControlLoop {
    /// A loop at its first tick, the camera not rotating.
    pub fn new(law: &Law, cfg: &ControlConfig) -> Self {
        Self {
            law: law.clone(),
            cfg: cfg.clone(),
            rotation: PanTilt::ZERO,
            records: Vec::with_capacity(cfg.iterations as usize),
            stop: None,
            done: false,
        }
    }

    /// The rotation held now.
    pub fn rotation(&self) -> PanTilt {
        self.rotation
    }

    /// The records so far.
    pub fn records(&self) -> &[TickRecord] {
        &self.records
    }

    /// Whether a stop rule has ended the run (or every iteration ran).
    pub fn is_done(&self) -> bool {
        self.done || self.records.len() >= self.cfg.iterations as usize
    }

    /// Back to the first tick: no rotation held, no records, no stop (for a
    /// world put back at its start, e.g. in benchmarks). Keeps the records'
    /// memory.
    pub fn restart(&mut self) {
        self.records.clear();
        self.rotation = PanTilt::ZERO;
        self.done = false;
        self.stop = None;
    }

    /// Runs one tick. Returns the tick's record.
    pub fn tick<W: World + ?Sized, S: Sink<W> + ?Sized>(
        &mut self,
        world: &mut W,
        sink: &mut S,
    ) -> Result<&TickRecord, WorldError> {
        let k = self.records.len() as u32;
        let present = match self.cfg.mode {
            ControlMode::Continuous => self.rotation,
            ControlMode::Discrete => PanTilt::ZERO,
        };
        let obs = world.observe(self.law.kind().needs(), present, self.cfg.mode)?;
        let t = obs.truth.translation;
        let mut rec = TickRecord {
            iteration: k,
            sim_time: obs.sim_time,
            translation: t,
            angle_deg: obs.truth.angle_deg(),
            foe_true: obs.truth.foe(),
            tau_c_true: obs.truth.tau_c(),
            foe: obs.foe.map(|f| [f.x, f.y]),
            ..TickRecord::default()
        };
        let outcome = obs.observation.and_then(|o| {
            match &o {
                Observation::Foe(f) => rec.foe = Some([f.foe.x, f.foe.y]),
                Observation::Affine(a) => {
                    rec.affine = Some(a.params.0);
                    rec.inv_tau = Some(a.params.inv_tau());
                }
            }
            self.law.compute(&o, self.rotation)
        });
        let w = match outcome {
            Ok(out) => {
                rec.task = out.task;
                let w = out
                    .command
                    .velocity_after(self.rotation, world.command_period());
                let n = w.norm();
                match world.max_rotation_rate() {
                    Some(max) if n > max => PanTilt::new(w.a * max / n, w.b * max / n),
                    _ => w,
                }
            }
            Err(d) => {
                rec.degeneracy = Some(d.code());
                PanTilt::ZERO
            }
        };
        rec.rotation = w;
        self.rotation = w;
        sink.tick(&rec, world);
        world.apply(w)?;
        self.records.push(rec);
        if let Some(s) = world.stop() {
            self.stop = Some(match s {
                WorldStop::TooClose => RunStatus::TooClose,
                WorldStop::JointLimit(j) => RunStatus::JointLimit(j),
            });
            self.done = true;
        }
        // The rule the run is classified by (status::classify): the angle
        // now and the last n − 1 observed angles below the threshold.
        let thr = self.cfg.converged_deg;
        let n = self.cfg.converged_iterations.max(1) as usize;
        let now = world.truth().angle_deg();
        let len = self.records.len();
        let converged = now < thr
            && len + 1 >= n
            && self.records[len + 1 - n..]
                .iter()
                .all(|r| r.angle_deg < thr);
        if self.cfg.stop_when_converged && converged {
            self.done = true;
        }
        Ok(self.records.last().expect("just pushed"))
    }

    /// Runs ticks until a stop rule or the last iteration, then classifies
    /// the run. The sink sees `start`, every tick and `finish`.
    pub fn run<W: World + ?Sized, S: Sink<W> + ?Sized>(
        mut self,
        world: &mut W,
        sink: &mut S,
    ) -> Result<RunOutcome, WorldError> {
        let needs = self.law.kind().needs();
        if let Some(have) = world.delivers().filter(|h| !needs.satisfied_by(*h)) {
            return Err(WorldError(format!(
                "the {} law needs {}, but the world delivers {}",
                self.law.kind().name(),
                needs.describe(),
                have.describe()
            )));
        }
        sink.start(world);
        while !self.is_done() {
            self.tick(world, sink)?;
        }
        let outcome = self.finish(world);
        sink.finish(&outcome, world);
        Ok(outcome)
    }

    /// The outcome from the records so far and the world's final truth.
    pub fn finish<W: World + ?Sized>(self, world: &W) -> RunOutcome {
        let truth = world.truth();
        let final_angle_deg = truth.angle_deg();
        let status = match self.stop {
            Some(s) => s,
            None => classify(&self.records, final_angle_deg, &self.cfg),
        };
        RunOutcome {
            records: self.records,
            final_translation: truth.translation,
            final_angle_deg,
            status,
        }
    }
}
