//! [`RunTable`]: a run's per-iteration series, read from the CSV table that
//! `run --csv` writes or from the `.rrd` recording (which also holds the
//! joint and detection series).

use crate::scenario::InputError;
use std::collections::BTreeMap;
use std::path::Path;

/// The series of one run, by column name, each `(iteration, value)` with
/// finite values only.
///
/// Column names are those of the CSV table (`U`, `V`, `W`, `A`, `B`,
/// `task_error`, `angle_deg`, `foe_x`, `foe_y`, `foe_true_x`, `foe_true_y`,
/// `a1`…`a6`, `inv_tau`) plus `tau_c`, `tau_c_true`, `q0`…, `dq0`…, `iou`
/// and `false_positive_fraction`, where the source holds them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunTable {
    /// The file read (for titles and error messages).
    pub source: String,
    /// Simulated time (seconds) of each iteration.
    pub sim_time: BTreeMap<i64, f64>,
    /// The series.
    pub columns: BTreeMap<String, Vec<(i64, f64)>>,
}

/// The column name of a recording's entity path (`plots/angle/deg` →
/// `angle_deg`); `None` for entities that are not plotted.
#[cfg_attr(not(feature = "rerun"), allow(dead_code))]
fn column_of_entity(path: &str) -> Option<String> {
    let rest = path.strip_prefix("plots/")?;
    let (group, leaf) = rest.split_once('/')?;
    Some(match (group, leaf) {
        ("task", "norm") => "task_error".into(),
        ("angle", "deg") => "angle_deg".into(),
        ("foe", axis) => format!("foe_{axis}"),
        ("foe_true", axis) => format!("foe_true_{axis}"),
        (_, leaf) => leaf.into(),
    })
}

impl RunTable {
    /// A series by column name.
    pub fn column(&self, name: &str) -> Option<&[(i64, f64)]> {
        self.columns
            .get(name)
            .map(Vec::as_slice)
            .filter(|s| !s.is_empty())
    }

    /// Whether simulated time is the iteration count (the kinematic world
    /// of §6.1, one time-step per iteration): figures then use iterations
    /// on the x axis, as the report's Figs. 7–10 do; otherwise seconds.
    pub fn time_is_iterations(&self) -> bool {
        self.sim_time
            .iter()
            .all(|(k, t)| (*k as f64 - t).abs() < 1e-9)
    }

    /// The x coordinate of iteration `k`: the iteration, or its simulated
    /// time (see [`RunTable::time_is_iterations`]).
    pub fn x_of(&self, k: i64) -> f64 {
        if self.time_is_iterations() {
            k as f64
        } else {
            self.sim_time.get(&k).copied().unwrap_or(k as f64)
        }
    }

    /// The joint indices with a position series (`q0`, `q1`, …).
    pub fn joints(&self) -> Vec<usize> {
        (0..64)
            .filter(|i| self.column(&format!("q{i}")).is_some())
            .collect()
    }

    /// Parses the CSV table of `run --csv` (header line first; empty cells
    /// where a value does not apply). `source` names the file in errors.
    pub fn from_csv(text: &str, source: &str) -> Result<Self, InputError> {
        let mut lines = text.lines().enumerate();
        let header: Vec<&str> = match lines.next() {
            Some((_, h)) => h.split(',').map(str::trim).collect(),
            None => return Err(InputError::plain(source, "empty CSV file")),
        };
        let col = |name: &str| header.iter().position(|h| *h == name);
        let (Some(it_col), Some(t_col)) = (col("iteration"), col("sim_time")) else {
            return Err(InputError::plain(
                source,
                "not a dynservo run table: the header has no `iteration` and `sim_time` columns \
                 (write one with `dynservo run --csv FILE`)",
            ));
        };
        let mut table = RunTable {
            source: source.to_string(),
            ..Self::default()
        };
        for (n, line) in lines {
            if line.trim().is_empty() {
                continue;
            }
            let cells: Vec<&str> = line.split(',').collect();
            let bad = |what: &str| {
                InputError::plain(format!("{source}:{}", n + 1), format!("{what}: `{line}`"))
            };
            if cells.len() != header.len() {
                return Err(bad(&format!(
                    "{} cells where the header has {}",
                    cells.len(),
                    header.len()
                )));
            }
            let k: i64 = cells[it_col]
                .trim()
                .parse()
                .map_err(|_| bad("the iteration is not an integer"))?;
            let t: f64 = cells[t_col]
                .trim()
                .parse()
                .map_err(|_| bad("sim_time is not a number"))?;
            table.sim_time.insert(k, t);
            for (name, cell) in header.iter().zip(&cells) {
                if matches!(*name, "iteration" | "sim_time" | "degeneracy") || cell.is_empty() {
                    continue;
                }
                let v: f64 = cell
                    .trim()
                    .parse()
                    .map_err(|_| bad(&format!("column `{name}` is not a number")))?;
                if v.is_finite() {
                    table
                        .columns
                        .entry((*name).to_string())
                        .or_default()
                        .push((k, v));
                }
            }
        }
        table.derive_tau();
        Ok(table)
    }

    /// The series of a decoded recording.
    #[cfg(feature = "rerun")]
    pub fn from_inspection(ins: &crate::record::inspect::Inspection, source: &str) -> Self {
        let mut table = RunTable {
            source: source.to_string(),
            sim_time: ins.sim_time.clone(),
            ..Self::default()
        };
        for (path, points) in &ins.series {
            if let Some(name) = column_of_entity(path) {
                let finite = points.iter().copied().filter(|p| p.1.is_finite());
                table.columns.entry(name).or_default().extend(finite);
            }
        }
        table.derive_tau();
        table
    }

    /// Reads a `.csv` run table or a `.rrd` recording (by content: a
    /// recording starts with rerun's magic bytes).
    pub fn read(path: &Path) -> Result<Self, InputError> {
        let source = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| InputError::plain(&source, e.to_string()))?;
        if bytes.starts_with(b"RRF") {
            #[cfg(feature = "rerun")]
            {
                let ins = crate::record::inspect::read(path)
                    .map_err(|e| InputError::plain(&source, e.message()))?;
                return Ok(Self::from_inspection(&ins, &source));
            }
            #[cfg(not(feature = "rerun"))]
            return Err(InputError::plain(
                &source,
                "reading a recording needs the `rerun` feature; plot the CSV table instead",
            ));
        }
        let text = std::str::from_utf8(&bytes).map_err(|_| {
            InputError::plain(
                &source,
                "neither a Rerun recording (.rrd) nor a CSV run table (not UTF-8 text)",
            )
        })?;
        Self::from_csv(text, &source)
    }

    /// Fills in `tau_c` from `inv_tau` (CSV) or `inv_tau` from `tau_c`
    /// (recording), whichever is missing.
    fn derive_tau(&mut self) {
        let invert = |s: &[(i64, f64)]| -> Vec<(i64, f64)> {
            s.iter()
                .filter(|p| p.1 != 0.0)
                .map(|&(k, v)| (k, 1.0 / v))
                .filter(|p| p.1.is_finite())
                .collect()
        };
        if let (Some(inv), None) = (self.column("inv_tau"), self.column("tau_c")) {
            let tau = invert(inv);
            self.columns.insert("tau_c".into(), tau);
        } else if let (Some(tau), None) = (self.column("tau_c"), self.column("inv_tau")) {
            let inv = invert(tau);
            self.columns.insert("inv_tau".into(), inv);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_tables_read_with_located_errors() {
        let text = "iteration,sim_time,U,angle_deg,inv_tau,degeneracy\n0,0,2,30,0.5,\n1,1,,20,0,no_texture\n";
        let t = RunTable::from_csv(text, "r.csv").unwrap();
        assert_eq!(t.column("U"), Some(&[(0, 2.0)][..]));
        assert_eq!(t.column("angle_deg").map(<[_]>::len), Some(2));
        assert_eq!(t.column("tau_c"), Some(&[(0, 2.0)][..]));
        assert!(t.time_is_iterations());
        let e = RunTable::from_csv("a,b\n1,2\n", "x.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.csv") && e.contains("iteration"), "{e}");
        let e = RunTable::from_csv("iteration,sim_time,U\n0,0,abc\n", "y.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("y.csv:2") && e.contains("`U`"), "{e}");
        let e = RunTable::from_csv("iteration,sim_time,U\n0,0\n", "z.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("z.csv:2") && e.contains("2 cells"), "{e}");
    }

    #[test]
    fn entity_paths_map_to_csv_columns() {
        for (p, c) in [
            ("plots/translation/U", "U"),
            ("plots/task/norm", "task_error"),
            ("plots/angle/deg", "angle_deg"),
            ("plots/foe_true/x", "foe_true_x"),
            ("plots/joints/q3", "q3"),
            ("plots/detection/iou", "iou"),
        ] {
            assert_eq!(column_of_entity(p).as_deref(), Some(c));
        }
        assert_eq!(column_of_entity("world/camera"), None);
    }
}
