//! The [`Sink`] trait: where the control loop hands every tick.

use super::{RunOutcome, TickRecord};

/// Receives every tick of a run (recording, CSV, summary, study rows).
///
/// `W` is the world type, so that a sink may read world-specific state
/// (the robot's images and poses for the recording) without the world
/// knowing the sink.
pub trait Sink<W: ?Sized> {
    /// Called once before the first tick.
    fn start(&mut self, world: &W) {
        let _ = world;
    }

    /// Called once per tick, after the command is computed and before it is
    /// applied (the world still shows the observation's state).
    fn tick(&mut self, record: &TickRecord, world: &W);

    /// Called once after the last tick.
    fn finish(&mut self, outcome: &RunOutcome, world: &W) {
        let _ = (outcome, world);
    }
}

/// No sink.
impl<W: ?Sized> Sink<W> for () {
    fn tick(&mut self, _: &TickRecord, _: &W) {}
}

/// Two sinks, in order.
impl<W: ?Sized, A: Sink<W>, B: Sink<W>> Sink<W> for (A, B) {
    fn start(&mut self, world: &W) {
        self.0.start(world);
        self.1.start(world);
    }
    fn tick(&mut self, record: &TickRecord, world: &W) {
        self.0.tick(record, world);
        self.1.tick(record, world);
    }
    fn finish(&mut self, outcome: &RunOutcome, world: &W) {
        self.0.finish(outcome, world);
        self.1.finish(outcome, world);
    }
}

/// Any number of sinks, in order.
impl<W: ?Sized> Sink<W> for [&mut dyn Sink<W>] {
    fn start(&mut self, world: &W) {
        for s in self.iter_mut() {
            s.start(world);
        }
    }
    fn tick(&mut self, record: &TickRecord, world: &W) {
        for s in self.iter_mut() {
            s.tick(record, world);
        }
    }
    fn finish(&mut self, outcome: &RunOutcome, world: &W) {
        for s in self.iter_mut() {
            s.finish(outcome, world);
        }
    }
}

/// A sink behind a mutable reference.
impl<W: ?Sized, S: Sink<W> + ?Sized> Sink<W> for &mut S {
    fn start(&mut self, world: &W) {
        (**self).start(world);
    }
    fn tick(&mut self, record: &TickRecord, world: &W) {
        (**self).tick(record, world);
    }
    fn finish(&mut self, outcome: &RunOutcome, world: &W) {
        (**self).finish(outcome, world);
    }
}
