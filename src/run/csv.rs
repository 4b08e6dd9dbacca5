//! The per-iteration CSV table (`run --csv`).
//!
//! Columns: `iteration,sim_time,U,V,W,A,B,task_error,angle_deg,foe_x,foe_y,`
//! `foe_true_x,foe_true_y,a1,a2,a3,a4,a5,a6,inv_tau,degeneracy`; empty cells
//! where a value does not apply. `task_error` is `‖s − s*‖`.

use crate::world::TickRecord;
use std::io::Write;
use std::path::Path;

/// The header line.
pub const HEADER: &str = "iteration,sim_time,U,V,W,A,B,task_error,angle_deg,foe_x,foe_y,foe_true_x,foe_true_y,a1,a2,a3,a4,a5,a6,inv_tau,degeneracy";

fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x}")).unwrap_or_default()
}

/// One CSV row for a record.
pub fn row(r: &TickRecord) -> String {
    let mut cells = vec![
        r.iteration.to_string(),
        format!("{}", r.sim_time),
        format!("{}", r.translation[0]),
        format!("{}", r.translation[1]),
        format!("{}", r.translation[2]),
        format!("{}", r.rotation.a),
        format!("{}", r.rotation.b),
        format!("{}", r.task_norm()),
        format!("{}", r.angle_deg),
        opt(r.foe.map(|f| f[0])),
        opt(r.foe.map(|f| f[1])),
        opt(r.foe_true.map(|f| f[0])),
        opt(r.foe_true.map(|f| f[1])),
    ];
    for i in 0..6 {
        cells.push(opt(r.affine.map(|a| a[i])));
    }
    cells.push(opt(r.inv_tau));
    cells.push(r.degeneracy.unwrap_or("").to_string());
    cells.join(",")
}

/// Writes the table.
pub fn write(path: &Path, records: &[TickRecord]) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(f, "{HEADER}")?;
    for r in records {
        writeln!(f, "{}", row(r))?;
    }
    f.flush()
}
