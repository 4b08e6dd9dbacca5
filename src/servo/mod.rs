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
