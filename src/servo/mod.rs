//! The servo task: one control loop that runs any law on any world.
//!
//! In ViSP's terms this is `vs`: the task knows the world only through the
//! [`World`] trait (observe, apply a command for one control period, ground
//! truth) and the law only through [`crate::control::Law`]. Both worlds of
//! the report — the kinematic simulation of §6.1 and the robot experiment of
//! §6.2 ([`crate::world`]) — implement [`World`] once; [`ControlLoop`] holds
//! the tick order, the convergence and stop rules, and hands every tick to
//! a [`Sink`] (the Rerun recording, the CSV table, the JSON summary, study
//! rows).
//!
//! | file | what |
//! |------|------|
//! | `config.rs` | `[control]`: mode, iterations, convergence |
//! | `world.rs` | the [`World`] trait, [`Truth`], [`Observed`] |
//! | `control_loop.rs` | [`ControlLoop`], [`RunOutcome`] |
//! | `sink.rs` | the [`Sink`] trait |
//! | `tick.rs` | [`TickRecord`], one row per iteration |
//! | `status.rs` | [`RunStatus`] and [`classify`] |
//!
//! Fig. 10 of the report in a few lines (the example of README.md):
//!
//! ```
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use dynservo::control::{Law, LawConfig, LawKind};
//! use dynservo::servo::{ControlConfig, ControlLoop};
//! use dynservo::world::{KinematicConfig, KinematicWorld};
//!
//! let law = Law::new(&LawConfig { name: LawKind::Vel22, lambda: 0.1, target: [0.0, 0.0] })?;
//! let mut world = KinematicWorld::new(&KinematicConfig::default(), dynservo::camera::Intrinsics::report_default())?;
//! let outcome = ControlLoop::new(&law, &ControlConfig::default()).run(&mut world, &mut ())?;
//! println!("{} after {} ticks", outcome.status, outcome.records.len());
//! assert!(outcome.status.converged() && outcome.records.len() == 100);
//! # Ok(())
//! # }
//! ```

mod config;
mod control_loop;
mod sink;
mod status;
mod tick;
mod world;

pub use config::{ControlConfig, ControlMode, MAX_ITERATIONS};
pub use control_loop::{ControlLoop, RunOutcome};
pub use sink::Sink;
pub use status::{classify, RunStatus};
pub use tick::{angle_to_axis_deg, TickRecord};
pub use world::{Observed, Truth, World, WorldError, WorldStop};
