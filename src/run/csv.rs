//! The per-iteration CSV table (`run --csv`), as a [`Sink`].
//!
//! Columns: `iteration,sim_time,U,V,W,A,B,task_error,angle_deg,foe_x,foe_y,`
//! `foe_true_x,foe_true_y,a1,a2,a3,a4,a5,a6,inv_tau,degeneracy`; empty cells
//! where a value does not apply. `task_error` is `‖s − s*‖`. Rows are kept in
//! memory and written when the run has completed, so a failed run writes no
//! table.

use crate::servo::{Sink, TickRecord};
use std::fmt::Write as _;
use std::path::Path;

/// The header line.
pub const HEADER: &str = "iteration,sim_time,U,V,W,A,B,task_error,angle_deg,foe_x,foe_y,foe_true_x,foe_true_y,a1,a2,a3,a4,a5,a6,inv_tau,degeneracy";

/// Appends one CSV row (with its newline) for a record.
pub fn push_row(out: &mut String, r: &TickRecord) {
    // Writing to a String cannot fail.
    let cell = |out: &mut String, v: Option<f64>| {
        if let Some(x) = v {
            let _ = write!(out, "{x}");
        }
        out.push(',');
    };
    let _ = write!(out, "{},{},", r.iteration, r.sim_time);
    for v in r.translation {
        let _ = write!(out, "{v},");
    }
    let _ = write!(
        out,
        "{},{},{},{},",
        r.rotation.a,
        r.rotation.b,
        r.task_norm(),
        r.angle_deg
    );
    cell(out, r.foe.map(|f| f[0]));
    cell(out, r.foe.map(|f| f[1]));
    cell(out, r.foe_true.map(|f| f[0]));
    cell(out, r.foe_true.map(|f| f[1]));
    for i in 0..6 {
        cell(out, r.affine.map(|a| a[i]));
    }
    cell(out, r.inv_tau);
    out.push_str(r.degeneracy.unwrap_or(""));
    out.push('\n');
}

/// Collects the table of a run.
#[derive(Debug, Clone)]
pub struct CsvSink {
    text: String,
}

impl Default for CsvSink {
    fn default() -> Self {
        let mut text = String::with_capacity(64 * 1024);
        text.push_str(HEADER);
        text.push('\n');
        Self { text }
    }
}

impl CsvSink {
    /// The table so far (header and one line per tick).
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Writes the table to `path`.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        std::fs::write(path, &self.text)
    }
}

impl<W: ?Sized> Sink<W> for CsvSink {
    fn tick(&mut self, record: &TickRecord, _: &W) {
        push_row(&mut self.text, record);
    }
}
